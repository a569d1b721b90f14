//! How a run advances in time per collision, over windows of 16 N collisions (pair
//! and wall): the evidence by which a run that stops making progress fails as
//! `stalled` long before its time stops altogether (the engine's inelastic
//! collapse) or its wall-time limit, and where its collisions gather.

use std::collections::VecDeque;
use std::time::Instant;

use serde::Serialize;

use crate::physics::Vec3;

/// Windows the verdicts look back over.
pub const WINDOWS: usize = 8;

/// A run whose last windows each took less time than the one before, the last under
/// this fraction of the run's longest, is freezing: each collision buys ever less time.
/// A hot dilute gas settling into a bed at rest speeds its collisions up 10³–10⁴-fold
/// and then holds (a tested case fell 4·10⁴-fold on the way); a collapse does not hold.
pub const FREEZE_RATIO: f64 = 1e-6;

/// The share of `run.max_wall_seconds` spent before the rate is judged against it:
/// a dense random start is slow and then speeds up (the quick paper study's
/// ordering run, on a loaded machine, projected 141 s at 3 s into a 30 s budget
/// that it finishes within when the machine is idle).
pub const BUDGET_JUDGED_AFTER: f64 = 0.25;

/// How far past the wall time left the projection must reach: a run projected a
/// little past its budget may still speed up, one projected twice past it would
/// end at the limit anyway.
pub const BUDGET_OVERRUN: f64 = 2.0;

/// One completed window.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, serde::Deserialize)]
pub struct Window {
    /// time at its end, s
    pub t_end: f64,
    /// time it advanced, s
    pub dt: f64,
    /// wall time it took, s
    pub wall_seconds: f64,
    pub collisions: u64,
    /// of the free times it ended, those shorter than the Hertz contact duration
    pub shorter_than_contact: f64,
}

/// Where the collisions of the last window gather: the fewest particles that took
/// part in half of them, their count, centre and extent in z.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, serde::Deserialize)]
pub struct Cluster {
    pub particles: usize,
    pub fraction_of_particles: f64,
    pub centre: [f64; 3],
    pub z_range: [f64; 2],
}

/// Collisions per particle of the running window, and the last completed windows.
#[derive(Clone, Debug)]
pub struct ProgressWatch {
    length: u64,
    counts: Vec<u32>,
    last_counts: Vec<u32>,
    in_window: u64,
    free: u64,
    short: u64,
    start_t: f64,
    start_wall: Instant,
    longest: f64,
    windows: VecDeque<Window>,
}

impl ProgressWatch {
    pub fn new(particles: usize) -> Self {
        ProgressWatch {
            length: (16 * particles as u64).max(4096),
            counts: vec![0; particles],
            last_counts: Vec::new(),
            in_window: 0,
            free: 0,
            short: 0,
            start_t: 0.0,
            start_wall: Instant::now(),
            longest: 0.0,
            windows: VecDeque::with_capacity(WINDOWS + 1),
        }
    }

    /// A collision of particle `i` (and `j`) at time `t`, with the free times it
    /// ended (`short` of them shorter than the contact duration).
    #[inline]
    pub fn collision(&mut self, t: f64, i: usize, j: Option<usize>, free: u64, short: u64) {
        self.counts[i] += 1;
        if let Some(j) = j {
            self.counts[j] += 1;
        }
        self.free += free;
        self.short += short;
        self.in_window += 1;
        if self.in_window >= self.length {
            self.close(t);
        }
    }

    fn close(&mut self, t: f64) {
        let now = Instant::now();
        let window = Window {
            t_end: t,
            dt: t - self.start_t,
            wall_seconds: now.duration_since(self.start_wall).as_secs_f64(),
            collisions: self.in_window,
            shorter_than_contact: if self.free > 0 { self.short as f64 / self.free as f64 } else { 0.0 },
        };
        self.longest = self.longest.max(window.dt);
        if self.windows.len() == WINDOWS {
            self.windows.pop_front();
        }
        self.windows.push_back(window);
        let n = self.counts.len();
        self.last_counts = std::mem::replace(&mut self.counts, vec![0; n]);
        (self.in_window, self.free, self.short, self.start_t, self.start_wall) = (0, 0, 0, t, now);
    }

    /// The last completed windows, oldest first.
    pub fn windows(&self) -> Vec<Window> {
        self.windows.iter().copied().collect()
    }

    /// Why the run has stalled, if it has: `remaining` is the time left to its stop,
    /// and `wall` the wall time spent and the run's limit.
    pub fn stalled(&self, remaining: Option<f64>, wall: Option<(f64, f64)>) -> Option<String> {
        if self.windows.len() < WINDOWS {
            return None;
        }
        let w = &self.windows;
        let last = w[WINDOWS - 1];
        let falling = w.iter().zip(w.iter().skip(1)).all(|(a, b)| b.dt < a.dt);
        if falling && last.dt < FREEZE_RATIO * self.longest {
            return Some(format!(
                "freezing: each of the last {WINDOWS} windows of {} collisions advanced time less than the one \
                 before, the last by {:.3e} s against {:.3e} s for the longest",
                self.length, last.dt, self.longest
            ));
        }
        // the rate is judged once a share of the budget is spent, past the start's transient
        let (Some(remaining), Some((spent, limit))) = (remaining, wall) else { return None };
        if spent < BUDGET_JUDGED_AFTER * limit {
            return None;
        }
        let (dt, seconds) = w.iter().fold((0.0, 0.0), |(t, s), x| (t + x.dt, s + x.wall_seconds));
        let needed = if dt > 0.0 { remaining * seconds / dt } else { f64::INFINITY };
        let left = limit - spent;
        (needed > BUDGET_OVERRUN * left).then(|| {
            format!(
                "at the rate of the last {WINDOWS} windows ({:.3e} s of time per wall second) the run needs \
                 {needed:.3e} s more, and its wall-time limit leaves {left:.0} s",
                dt / seconds.max(1e-12)
            )
        })
    }

    /// Where the collisions of the last completed window gathered (particles at
    /// `positions`), if a window has completed.
    pub fn cluster(&self, positions: &[Vec3]) -> Option<Cluster> {
        let counts = &self.last_counts;
        let total: u64 = counts.iter().map(|&c| u64::from(c)).sum();
        if total == 0 || counts.len() != positions.len() {
            return None;
        }
        let mut order: Vec<usize> = (0..counts.len()).collect();
        order.sort_by_key(|&k| std::cmp::Reverse(counts[k]));
        let (mut taken, mut sum) = (0, 0u64);
        while 2 * sum < total {
            sum += u64::from(counts[order[taken]]);
            taken += 1;
        }
        let chosen = &order[..taken];
        let centre = chosen.iter().map(|&k| positions[k]).sum::<Vec3>() / taken as f64;
        let z = chosen.iter().map(|&k| positions[k].z);
        let z_range = [z.clone().fold(f64::INFINITY, f64::min), z.fold(f64::NEG_INFINITY, f64::max)];
        Some(Cluster {
            particles: taken,
            fraction_of_particles: taken as f64 / counts.len() as f64,
            centre: [centre.x, centre.y, centre.z],
            z_range,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn watch_with(dts: &[f64]) -> ProgressWatch {
        let mut w = ProgressWatch::new(10);
        let mut t = 0.0;
        for dt in dts {
            t += dt;
            w.close(t);
        }
        w
    }

    /// Windows that shrink a million-fold and keep shrinking are a freeze; a run that
    /// slowed as much but holds its rate is not, nor one that shrank only 10⁴-fold;
    /// too few windows never are.
    #[test]
    fn a_freeze_is_a_falling_rate_far_below_the_longest_window() {
        let falling: Vec<f64> = (0..12).map(|k| 0.2f64.powi(k)).collect();
        assert!(watch_with(&falling).stalled(None, None).unwrap().starts_with("freezing"));
        let settling: Vec<f64> = (0..12).map(|k| 0.4f64.powi(k)).collect();
        assert_eq!(watch_with(&settling).stalled(None, None), None);
        let held: Vec<f64> = (0..12).map(|k| if k < 4 { 0.2f64.powi(k) } else { 1e-7 }).collect();
        assert_eq!(watch_with(&held).stalled(None, None), None);
        assert_eq!(watch_with(&falling[..WINDOWS - 1]).stalled(None, None), None);
    }

    /// The budget verdict follows the projection: time left over the recent rate
    /// against the wall time left.
    #[test]
    fn a_run_projected_past_its_wall_limit_is_stalled() {
        let mut w = watch_with(&[1.0; WINDOWS]);
        for window in w.windows.iter_mut() {
            window.wall_seconds = 2.0; // 0.5 s of time per wall second
        }
        // 40 s spent, 80 s left
        assert!(w.stalled(Some(10.0), Some((40.0, 120.0))).is_none()); // needs 20 s
        assert!(w.stalled(Some(75.0), Some((40.0, 120.0))).is_none()); // needs 150 s: may speed up
        assert!(w.stalled(Some(100.0), Some((40.0, 120.0))).is_some()); // needs 200 s
        assert!(w.stalled(Some(100.0), Some((20.0, 120.0))).is_none()); // too early to judge
        assert!(w.stalled(Some(100.0), None).is_none());
    }

    /// Half of the collisions on two of ten particles: the cluster is those two.
    #[test]
    fn the_cluster_is_the_fewest_particles_with_half_the_collisions() {
        let mut w = ProgressWatch::new(10);
        w.length = 25;
        for k in 0..10 {
            w.collision(1.0, k, None, 1, 0);
        }
        for _ in 0..15 {
            w.collision(1.0, 3, Some(7), 2, 2);
        }
        assert_eq!(w.windows().len(), 1);
        let positions: Vec<Vec3> = (0..10).map(|k| Vec3::new(0.0, 0.0, k as f64)).collect();
        let c = w.cluster(&positions).unwrap();
        assert_eq!((c.particles, c.z_range), (2, [3.0, 7.0]));
        assert_eq!(c.centre, [0.0, 0.0, 5.0]);
        assert!((w.windows()[0].shorter_than_contact - 30.0 / 40.0).abs() < 1e-12);
    }
}
