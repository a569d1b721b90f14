//! Measures taken from a finished run's files for the study's report: block means
//! and their error bars, Q6 and the local structure of a final state, plateaus,
//! peaks, spectral lines, wavelet ridges, settling; and the numbers' formats.

use std::collections::BTreeMap;

use super::readback::Run;
use crate::engine::walls::Couette;
use crate::observe::bond_order::{for_each_bond, for_each_pair, local_order, BondOrder};
use crate::observe::spectrum;
use crate::physics::Vec3;
use crate::scene::Snapshot;

/// Mean and standard error of the means of `blocks` equal consecutive blocks.
pub(super) fn block_mean(values: &[f64], blocks: usize) -> Option<(f64, f64)> {
    let size = values.len() / blocks;
    if size == 0 || blocks < 2 {
        return None;
    }
    let means: Vec<f64> = values.chunks(size).take(blocks).map(|c| c.iter().sum::<f64>() / c.len() as f64).collect();
    let n = means.len() as f64;
    let mean = means.iter().sum::<f64>() / n;
    let var = means.iter().map(|m| (m - mean).powi(2)).sum::<f64>() / (n - 1.0);
    Some((mean, (var / n).sqrt()))
}

pub(super) const BLOCKS: usize = 5;

/// `mean ± se` with the digits the error bar supports.
pub(super) fn pm((mean, se): (f64, f64)) -> String {
    let digits = if se > 0.0 { (1.0 - se.log10().floor()).clamp(0.0, 6.0) as usize } else { 3 };
    format!("{mean:.digits$} ± {se:.digits$}")
}

pub(super) fn fixed(x: f64, digits: usize) -> String {
    if x.is_finite() {
        format!("{x:.digits$}")
    } else {
        "–".into()
    }
}

/// Q6 of the bonds (shorter than 1.2 σ) whose midpoints lie in a Z* range of a
/// final state, with their count.
pub(super) fn slab_q6(state: &Snapshot, sigma: f64, z_star: [f64; 2]) -> (Option<f64>, u64) {
    let (positions, cell, lx) = in_box(state, sigma);
    let mut q = BondOrder::new(6);
    for_each_bond(&positions, &cell, 1.2 * sigma, |bond, mid| {
        let z = (mid.z - 0.5 * state.lengths[2]) / lx;
        if z >= z_star[0] && z <= z_star[1] {
            q.add(bond);
        }
    });
    (q.value(), q.bonds())
}

/// The particles of a final state in box coordinates (z from the bottom plate), and
/// a boundary for their nearest images.
pub(super) fn in_box(state: &Snapshot, sigma: f64) -> (Vec<Vec3>, Couette, f64) {
    let mid = Vec3::new(0.0, 0.0, 0.5 * state.lengths[2]);
    let positions = state.positions.iter().map(|r| r + mid).collect();
    (positions, Couette::new(state.lengths, sigma, (0.0, Vec::new()), (0.0, Vec::new())), state.lengths[0])
}

/// Local structure of the particles whose centres lie in a Z* range: the mean of the
/// per-particle Steinhardt q4 and q6 over their own bonds (fcc 0.191, 0.575; hcp
/// 0.097, 0.485), the mean number of bonds shorter than 1.2 σ, and how many of them
/// lead to the layer above (3 in a close-packed stacking).
pub(super) struct Structure {
    pub(super) particles: usize,
    pub(super) q4: f64,
    pub(super) q6: f64,
    pub(super) bonds: f64,
    pub(super) above: f64,
    pub(super) fcc_like: f64,
    pub(super) hcp_like: f64,
}

pub(super) fn structure(state: &Snapshot, sigma: f64, z_star: [f64; 2]) -> Structure {
    let (positions, cell, lx) = in_box(state, sigma);
    let local = local_order(&positions, &cell, 1.2 * sigma);
    let mut above = vec![0u32; positions.len()];
    for_each_pair(&positions, &cell, 1.2 * sigma, |i, j, bond| {
        // a bond that climbs more than a third of σ joins two layers
        if bond.z.abs() > sigma / 3.0 {
            above[if bond.z > 0.0 { i } else { j }] += 1;
        }
    });
    let inside: Vec<usize> = (0..positions.len())
        .filter(|&i| {
            let z = (positions[i].z - 0.5 * state.lengths[2]) / lx;
            z >= z_star[0] && z <= z_star[1]
        })
        .collect();
    let n = inside.len().max(1) as f64;
    let mean = |f: &dyn Fn(usize) -> f64| inside.iter().map(|&i| f(i)).sum::<f64>() / n;
    let near = |i: usize, q4: f64, q6: f64| (local[i].q4 - q4).hypot(local[i].q6 - q6) < 0.05;
    Structure {
        particles: inside.len(),
        q4: mean(&|i| local[i].q4),
        q6: mean(&|i| local[i].q6),
        bonds: mean(&|i| local[i].bonds as f64),
        above: mean(&|i| above[i] as f64),
        fcc_like: mean(&|i| f64::from(u8::from(near(i, 0.191, 0.575)))),
        hcp_like: mean(&|i| f64::from(u8::from(near(i, 0.097, 0.485)))),
    }
}

/// P* of one plate over the averaging window, with its t*.
pub(super) fn window_signal(run: &Run, top: bool) -> (Vec<f64>, Vec<f64>) {
    let rows = run.window_stress();
    (
        rows.iter().map(|r| r.t_star).collect(),
        rows.iter().map(|r| if top { r.p_star_top } else { r.p_star_bottom }).collect(),
    )
}

pub(super) fn run_half_t_star(run: &Run) -> f64 {
    run.window_stress().first().map_or(0.0, |r| r.t_star)
}

pub(super) fn q6_series(run: &Run) -> Vec<(f64, f64)> {
    run.q6.iter().filter_map(|r| Some((r.t_star, r.q6?))).collect()
}

/// Q6 plateau over the second half of a run: block mean ± standard error.
pub(super) fn q6_plateau(run: &Run) -> Option<(f64, f64)> {
    let half = run.q6.last()?.t_star * 0.5;
    block_mean(&run.q6_from(half), BLOCKS)
}

/// The largest peak over the mean of one plate's window, and its block spread.
pub(super) fn peak_over_mean(signal: &[f64]) -> Option<(f64, f64)> {
    let size = signal.len() / BLOCKS;
    if size < 2 {
        return None;
    }
    let ratios: Vec<f64> = signal
        .chunks(size)
        .take(BLOCKS)
        .map(|c| c.iter().cloned().fold(f64::NEG_INFINITY, f64::max) / (c.iter().sum::<f64>() / c.len() as f64))
        .collect();
    block_mean(&ratios, BLOCKS)
}

/// The spectrum of a window and its strongest line.
pub(super) struct Spectrum {
    /// (f*, power)
    pub(super) power: Vec<(f64, f64)>,
    /// f* of the largest power above three cycles per window
    pub(super) dominant: f64,
    /// that power over the median power
    pub(super) prominence: f64,
}

pub(super) fn dominant_frequency(signal: &[f64], dt_star: f64) -> Option<Spectrum> {
    let power = spectrum::power_spectrum(signal, dt_star);
    let floor = 3.0 / (signal.len() as f64 * dt_star);
    let (dominant, peak) = power.iter().filter(|x| x.0 >= floor).copied().max_by(|a, b| a.1.total_cmp(&b.1))?;
    let mut sorted: Vec<f64> = power.iter().map(|x| x.1).collect();
    sorted.sort_by(f64::total_cmp);
    let median = sorted[sorted.len() / 2];
    Some(Spectrum { power, dominant, prominence: peak / median })
}

/// How long the ridge keeps one scale: the fraction of times whose ridge lies
/// within 10 % of its most common scale, and that scale.
pub(super) fn ridge_persistence(ridge: &[f64]) -> Option<(f64, f64)> {
    let mut counts: BTreeMap<u64, usize> = BTreeMap::new();
    for a in ridge {
        *counts.entry(a.to_bits()).or_default() += 1;
    }
    let (&mode, _) = counts.iter().max_by_key(|(_, &c)| c)?;
    let mode = f64::from_bits(mode);
    let near = ridge.iter().filter(|a| (*a / mode - 1.0).abs() < 0.1).count();
    Some((mode, near as f64 / ridge.len() as f64))
}

/// Width of the widest band of consecutive layers whose mean V*x stays within
/// ±0.05 of each other (a block moving as one), in layers of the profile.
pub(super) fn rigid_band(rows: &[crate::job::ProfileRow]) -> usize {
    let values: Vec<f64> = rows.iter().filter_map(|r| r.vx_star).collect();
    let mut best = 0;
    for i in 0..values.len() {
        let (mut lo, mut hi) = (values[i], values[i]);
        for (j, v) in values.iter().enumerate().skip(i) {
            lo = lo.min(*v);
            hi = hi.max(*v);
            if hi - lo > 0.1 {
                break;
            }
            best = best.max(j - i + 1);
        }
    }
    best
}

/// t* at which a run has made 90 % of its fall in potential energy.
pub(super) fn settling_t_star(run: &Run) -> Option<f64> {
    let (first, last) = (run.potential.first()?.1, run.potential.last()?.1);
    let target = first - 0.9 * (first - last);
    let gamma = run.spec.scene.shear_rate;
    run.potential.iter().find(|(_, u)| *u <= target).map(|(t, _)| 0.5 * t * gamma)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn block_means_of_a_ramp() {
        // blocks of 0..10 in five: means 0.5, 2.5, 4.5, 6.5, 8.5
        let (mean, se) = block_mean(&(0..10).map(f64::from).collect::<Vec<_>>(), 5).unwrap();
        assert!((mean - 4.5).abs() < 1e-12);
        assert!((se - (10.0f64 / 5.0).sqrt()).abs() < 1e-12, "{se}");
        assert_eq!(block_mean(&[1.0, 2.0], 5), None);
        assert_eq!(pm((0.43712, 0.0041)), "0.4371 ± 0.0041");
    }

    /// A ridge held at one scale persists; a ridge that wanders does not.
    #[test]
    fn ridge_persistence_tells_a_held_scale_from_a_wandering_one() {
        let held = vec![0.5; 100];
        assert_eq!(ridge_persistence(&held), Some((0.5, 1.0)));
        let wandering: Vec<f64> = (0..100).map(|k| 0.1 * 1.05f64.powi(k)).collect();
        assert!(ridge_persistence(&wandering).unwrap().1 < 0.1);
    }
}
