//! How a running job tells its caller where it is, and how the caller answers.

use serde::{Deserialize, Serialize};

use super::report::{PositionsRow, ProfileRow, Q6Row, Status, Summary};
use crate::observe::wall_stress::StressRow;

/// Where a running job is: what the CLI's bar shows, the store keeps and the
/// streams send.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Progress {
    /// simulated time, s
    pub t: f64,
    pub t_star: Option<f64>,
    pub events: u64,
    pub events_per_second: f64,
    /// of the run, 0 to 1
    pub fraction: f64,
    pub wall_seconds: f64,
    /// estimated wall seconds left (none before any progress)
    pub eta_seconds: Option<f64>,
}

impl Progress {
    /// The last word on a finished run: its own counts, all of it done if it
    /// succeeded, else the fraction it had reached.
    pub fn finished(summary: &Summary, fraction_reached: f64) -> Self {
        let done = summary.status == Status::Succeeded;
        Progress {
            t: summary.t,
            t_star: summary.t_star,
            events: summary.events,
            events_per_second: summary.events_per_second,
            fraction: if done { 1.0 } else { fraction_reached },
            wall_seconds: summary.wall_seconds,
            eta_seconds: done.then_some(0.0),
        }
    }
}

/// Estimated wall seconds left: at the recent rate where there is one (a dense
/// start is slow and then speeds up, so the average since the start overstates what
/// is left), else at the average.
pub(super) fn eta_seconds(fraction: f64, wall_seconds: f64, recent_rate: Option<f64>) -> Option<f64> {
    let left = 1.0 - fraction;
    match recent_rate.filter(|r| *r > 0.0) {
        Some(rate) => Some(left / rate),
        None => (fraction > 0.0).then(|| wall_seconds * left / fraction),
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
    /// the layers of the profile times completed since the last update
    pub profiles: &'a [ProfileRow],
    /// the latest decimated snapshot, when one was taken since the last update
    pub positions: Option<&'a PositionsRow>,
}

impl Update<'_> {
    /// While the scene is built, before the run: nothing done yet (t* = 0 for a
    /// sheared scene, as its run starts there).
    pub fn setup(wall_seconds: f64, sheared: bool) -> Self {
        let progress = Progress {
            t: 0.0,
            t_star: sheared.then_some(0.0),
            events: 0,
            events_per_second: 0.0,
            fraction: 0.0,
            wall_seconds,
            eta_seconds: None,
        };
        Update { progress, stress: &[], q6: &[], profiles: &[], positions: None }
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
        let (mut fraction, mut rate) = (0.0, None);
        for k in 1..=90 {
            fraction += if k <= 60 { 0.001 } else { 0.01 };
            rate = recent.push(k as f64, fraction);
            if k < 30 {
                assert_eq!(rate, None);
            }
        }
        // 0.64 of the run left at 0.01 per second
        assert!((rate.unwrap() - 0.01).abs() < 1e-12, "{rate:?}");
        let eta = eta_seconds(fraction, 90.0, rate).unwrap();
        assert!((eta - 64.0).abs() < 1e-9, "{eta}");
        assert!(eta_seconds(fraction, 90.0, None).unwrap() > 100.0);
        assert_eq!(eta_seconds(0.0, 5.0, None), None);
    }
}
