//! How a running job tells its caller where it is, and how the caller answers.

use serde::Serialize;

use super::report::Q6Row;
use crate::observe::wall_stress::StressRow;

/// Where a running job is.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Progress {
    pub t: f64,
    pub t_star: Option<f64>,
    pub events: u64,
    pub events_per_second: f64,
    /// of the run, 0 to 1
    pub fraction: f64,
    pub wall_seconds: f64,
    /// of the run per wall second over the last `RECENT_SECONDS` (none before the
    /// run has lasted that long)
    pub recent_rate: Option<f64>,
}

impl Progress {
    /// Estimated wall seconds left: at the recent rate where there is one (a dense
    /// start is slow and then speeds up, so the average since the start overstates
    /// what is left), else at the average.
    pub fn eta_seconds(&self) -> Option<f64> {
        let left = 1.0 - self.fraction;
        match self.recent_rate.filter(|r| *r > 0.0) {
            Some(rate) => Some(left / rate),
            None => (self.fraction > 0.0).then(|| self.wall_seconds * left / self.fraction),
        }
    }
}

/// The window of wall time the recent rate of progress is measured over.
pub const RECENT_SECONDS: f64 = 30.0;

/// (wall seconds, fraction) of the updates of the last `RECENT_SECONDS`.
#[derive(Clone, Debug, Default)]
pub(super) struct RecentRate {
    samples: std::collections::VecDeque<(f64, f64)>,
}

impl RecentRate {
    /// Records an update; the fraction per wall second since the oldest one kept.
    pub(super) fn push(&mut self, wall: f64, fraction: f64) -> Option<f64> {
        self.samples.push_back((wall, fraction));
        // keep one sample at least RECENT_SECONDS old, so the rate spans the window
        while self.samples.len() > 2 && self.samples[1].0 <= wall - RECENT_SECONDS {
            self.samples.pop_front();
        }
        let (w0, f0) = self.samples[0];
        (wall - w0 >= RECENT_SECONDS).then(|| (fraction - f0) / (wall - w0))
    }
}

/// What a running job reports: where it is, and the observables completed since
/// the last update (for live streams).
#[derive(Clone, Copy, Debug)]
pub struct Update<'a> {
    pub progress: Progress,
    pub stress: &'a [StressRow],
    pub q6: &'a [Q6Row],
}

impl Update<'_> {
    /// While the scene is built, before the run: nothing done yet.
    pub fn setup(wall_seconds: f64) -> Self {
        let progress = Progress {
            t: 0.0,
            t_star: None,
            events: 0,
            events_per_second: 0.0,
            fraction: 0.0,
            wall_seconds,
            recent_rate: None,
        };
        Update { progress, stress: &[], q6: &[] }
    }
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Control {
    Continue,
    Cancel,
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A run slow for its first minute (1 % per 10 s) and then ten times faster: the
    /// estimate follows the recent rate, the average since the start would not.
    #[test]
    fn the_eta_follows_the_recent_rate() {
        let mut recent = RecentRate::default();
        let (mut fraction, mut last) = (0.0, None);
        for k in 1..=90 {
            fraction += if k <= 60 { 0.001 } else { 0.01 };
            last = Some(Progress {
                t: 0.0,
                t_star: None,
                events: 0,
                events_per_second: 0.0,
                fraction,
                wall_seconds: k as f64,
                recent_rate: recent.push(k as f64, fraction),
            });
            if k < 30 {
                assert_eq!(last.unwrap().recent_rate, None);
            }
        }
        let p = last.unwrap();
        // 0.64 of the run left at 0.01 per second
        assert!((p.recent_rate.unwrap() - 0.01).abs() < 1e-12, "{:?}", p.recent_rate);
        assert!((p.eta_seconds().unwrap() - 64.0).abs() < 1e-9, "{:?}", p.eta_seconds());
        let average = Progress { recent_rate: None, ..p };
        assert!(average.eta_seconds().unwrap() > 100.0);
    }
}
