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
            let next = ((t / dt).floor() + 1.0) * dt;
            Stop::at_time(if next > t { next } else { next + dt })
        }
        Sampling::Collisions(every) => {
            Stop { collisions: (collisions / every + 1) * every, ..Stop::at_time(f64::INFINITY) }
        }
    }
}
