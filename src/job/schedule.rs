//! When a run stops, averages and samples: instants in whatever unit its stop counts.

use crate::engine::Stop;
use crate::scene::Sampling;

/// The stop halfway to `stop`, in whatever unit `stop` counts.
pub(super) fn halfway(stop: Stop) -> Stop {
    let half = |x: u64| if x == u64::MAX { x } else { x / 2 };
    Stop { t: 0.5 * stop.t, collisions: half(stop.collisions), events: half(stop.events) }
}

pub(super) fn fraction_done(stop: &Stop, t: f64, collisions: u64, events: u64) -> f64 {
    let mut f: f64 = 0.0;
    if stop.t.is_finite() {
        f = f.max(t / stop.t);
    }
    if stop.collisions != u64::MAX {
        f = f.max(collisions as f64 / stop.collisions as f64);
    }
    if stop.events != u64::MAX {
        f = f.max(events as f64 / stop.events as f64);
    }
    f.clamp(0.0, 1.0)
}

/// The next instant to sample at, after `now`.
pub(super) fn next_sample_stop(sampling: Sampling, t: f64, collisions: u64) -> Stop {
    match sampling {
        Sampling::Time(dt) => {
            // a t on the grid but for roundoff (0.3 / 0.1 = 2.9999999999999996) counts
            // as on it: the next instant is a whole interval on, not 4e-17 s
            let next = ((t / dt + 1e-9).floor() + 1.0) * dt;
            Stop::at_time(if next > t { next } else { next + dt })
        }
        Sampling::Collisions(every) => {
            Stop { collisions: (collisions / every + 1) * every, ..Stop::at_time(f64::INFINITY) }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Halfway halves each unit a stop counts and leaves the others unbounded.
    #[test]
    fn halfway_halves_what_the_stop_counts() {
        let by_events = Stop { events: 1001, ..Stop::at_time(f64::INFINITY) };
        let half = halfway(by_events);
        assert_eq!((half.events, half.collisions), (500, u64::MAX));
        assert!(half.t.is_infinite());
        assert_eq!(halfway(Stop::at_time(3.0)).t, 1.5);
    }

    /// The fraction done is the furthest of the units the stop counts, in [0, 1].
    #[test]
    fn the_fraction_done_is_the_furthest_unit() {
        let stop = Stop { t: 10.0, collisions: 1000, events: u64::MAX };
        assert_eq!(fraction_done(&stop, 2.0, 500, 10_000_000), 0.5);
        assert_eq!(fraction_done(&stop, 4.0, 100, 0), 0.4);
        assert_eq!(fraction_done(&stop, 20.0, 0, 0), 1.0);
        assert_eq!(fraction_done(&Stop::at_time(f64::INFINITY), 1e9, 1, 1), 0.0);
    }

    /// The next sample instant lies strictly after now on the grid of the interval,
    /// also when now sits on a grid point.
    #[test]
    fn the_next_sample_is_the_next_grid_point() {
        assert_eq!(next_sample_stop(Sampling::Time(0.5), 1.2, 0).t, 1.5);
        let on_grid = next_sample_stop(Sampling::Time(0.1), 0.3, 0).t;
        assert!(on_grid > 0.3 && (on_grid - 0.4).abs() < 1e-12, "{on_grid}");
        let by_collisions = next_sample_stop(Sampling::Collisions(100), 7.0, 250);
        assert_eq!(by_collisions.collisions, 300);
        assert!(by_collisions.t.is_infinite());
        assert_eq!(next_sample_stop(Sampling::Collisions(100), 0.0, 300).collisions, 400);
    }
}
