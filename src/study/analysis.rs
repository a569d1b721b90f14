//! Measures taken from a finished run's files for the study's report: block means
//! and their error bars, Q6 and the local structure of a final state, plateaus,
//! peaks, spectral lines, wavelet ridges, settling; and the numbers' formats.

use std::collections::BTreeMap;

use super::readback::Run;
use crate::engine::walls::Couette;
use crate::job::ProfileRow;
use crate::observe::bond_order::{local_order, slab_bond_order, solid_like, SolidRule};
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
    let in_slab = |z: f64| {
        let z = (z - 0.5 * state.lengths[2]) / lx;
        z >= z_star[0] && z <= z_star[1]
    };
    let q = slab_bond_order(&positions, &cell, 1.2 * sigma, in_slab);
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
/// per-particle Steinhardt q6 over their own bonds shorter than 1.2 σ, and the shares
/// whose (q4, q6) lie within 0.05 of fcc's (0.191, 0.575) and of hcp's (0.097, 0.485).
pub(super) struct Structure {
    pub(super) q6: f64,
    pub(super) fcc_like: f64,
    pub(super) hcp_like: f64,
}

pub(super) fn structure(state: &Snapshot, sigma: f64, z_star: [f64; 2]) -> Structure {
    let (positions, cell, lx) = in_box(state, sigma);
    let local = local_order(&positions, &cell, 1.2 * sigma);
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
        q6: mean(&|i| local[i].q6),
        fcc_like: mean(&|i| f64::from(u8::from(near(i, 0.191, 0.575)))),
        hcp_like: mean(&|i| f64::from(u8::from(near(i, 0.097, 0.485)))),
    }
}

/// Where a state's crystal is: the largest band of the gap in which at least half
/// of the centres within σ of every height are solid-like (ten Wolde–Frenkel, the
/// default rule of `observe.q6`: q6·q6 > 0.9 with 7 neighbours closer than 1.2 σ).
#[derive(Clone, Debug, PartialEq)]
pub(super) struct Crystal {
    /// Z* of its lowest and highest solid-like centre: the slab in which bond
    /// midpoints of the crystal lie
    pub(super) z_star: [f64; 2],
    /// the plates it rests against (its outer centres within 1.5 σ of their plane)
    pub(super) side: Side,
    /// centres in the band, and the share of them that are solid-like
    pub(super) particles: usize,
    pub(super) solid_share: f64,
    /// Q6 of the bonds whose midpoints lie in the band
    pub(super) q6: Option<f64>,
    /// the share of all the particles that are solid-like
    pub(super) solid_overall: f64,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(super) enum Side {
    Top,
    Bottom,
    /// both plates: the whole gap
    Both,
    /// neither: a crystal in the middle of the gap
    Middle,
}

impl Side {
    pub(super) fn name(self) -> &'static str {
        match self {
            Side::Top => "top",
            Side::Bottom => "bottom",
            Side::Both => "whole gap",
            Side::Middle => "middle",
        }
    }
}

/// The rule `observe.q6` applies by default.
pub(super) const SOLID_RULE: SolidRule = SolidRule { dot: 0.9, connections: 7 };

/// The crystal of a Couette state, if any band of it is crystalline.
pub(super) fn crystal(state: &Snapshot, sigma: f64) -> Option<Crystal> {
    let (positions, cell, lx) = in_box(state, sigma);
    let lz = state.lengths[2];
    let solid = solid_like(&positions, &cell, 1.2 * sigma, SOLID_RULE);
    // the share of solid-like centres within σ/2 of each height, on a grid of σ/20
    let step = 0.05 * sigma;
    let heights: Vec<f64> = (0..=(lz / step) as usize).map(|k| k as f64 * step).collect();
    let crystalline: Vec<bool> = heights
        .iter()
        .map(|&z| {
            let near: Vec<bool> =
                positions.iter().zip(&solid).filter(|(r, _)| (r.z - z).abs() <= 0.5 * sigma).map(|(_, &s)| s).collect();
            !near.is_empty() && 2 * near.iter().filter(|&&s| s).count() >= near.len()
        })
        .collect();
    // the runs of crystalline heights, the one holding the most solid-like centres
    let mut best: Option<(f64, f64, usize)> = None;
    let mut k = 0;
    while k < heights.len() {
        if !crystalline[k] {
            k += 1;
            continue;
        }
        let start = k;
        while k < heights.len() && crystalline[k] {
            k += 1;
        }
        let (lo, hi) = (heights[start] - 0.5 * sigma, heights[k - 1] + 0.5 * sigma);
        let inside = positions.iter().zip(&solid).filter(|(r, &s)| s && r.z >= lo && r.z <= hi).count();
        if best.map_or(true, |b| inside > b.2) {
            best = Some((lo, hi, inside));
        }
    }
    let (lo, hi, _) = best?;
    let members: Vec<(f64, bool)> =
        positions.iter().zip(&solid).filter(|(r, _)| r.z >= lo && r.z <= hi).map(|(r, &s)| (r.z, s)).collect();
    let solid_z: Vec<f64> = members.iter().filter(|m| m.1).map(|m| m.0).collect();
    let (bottom, top) = solid_z.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &z| (a.min(z), b.max(z)));
    let z_star = [(bottom - 0.5 * lz) / lx, (top - 0.5 * lz) / lx];
    let side = match (bottom < 1.5 * sigma, top > lz - 1.5 * sigma) {
        (true, true) => Side::Both,
        (true, false) => Side::Bottom,
        (false, true) => Side::Top,
        (false, false) => Side::Middle,
    };
    Some(Crystal {
        z_star,
        side,
        particles: members.len(),
        solid_share: solid_z.len() as f64 / members.len() as f64,
        q6: slab_q6(state, sigma, z_star).0,
        solid_overall: solid.iter().filter(|&&s| s).count() as f64 / solid.len().max(1) as f64,
    })
}

/// Thin layers of a profile (bins much thinner than σ) joined into the layers the
/// particles make (after Loose and Ciccotti, Phys. Rev. A 45, 3859 (1992)): a layer
/// ends at each least of the centres' density that is the least within 0.4 σ on
/// either side (a layer spacing is 0.8–1 σ), so a layer's bins are those between
/// two such minima. Solid fraction is the mean over the layer's height; V*x, T*,
/// Q6 and the solid-like share are means weighted by the bins' centres (Q6 so is
/// the mean of its bins' shell Q6, not Q6 of the whole layer's shells); Z* is the
/// centres' mean height. A fluid shows minima too, about σ apart.
pub(super) fn by_layers(fine: &[ProfileRow], sigma_star: f64) -> Vec<ProfileRow> {
    let n = fine.len();
    if n < 3 {
        return fine.to_vec();
    }
    let h = (fine[n - 1].z_star - fine[0].z_star) / (n - 1) as f64;
    let reach = ((0.4 * sigma_star / h).round() as usize).max(1);
    let smooth = ((0.05 * sigma_star / h).round() as usize).max(1);
    // the centres' density, smoothed over ±σ/20
    let counts: Vec<f64> = (0..n)
        .map(|k| {
            let (lo, hi) = (k.saturating_sub(smooth), (k + smooth).min(n - 1));
            fine[lo..=hi].iter().map(|r| r.centres).sum::<f64>() / (hi - lo + 1) as f64
        })
        .collect();
    let mut ends = vec![0];
    for k in 1..n - 1 {
        let (lo, hi) = (k.saturating_sub(reach), (k + reach).min(n - 1));
        let least = counts[lo..=hi].iter().all(|&c| counts[k] <= c);
        // the first bin of a flat run of minima
        if least && counts[k] < counts[k - 1] && k > *ends.last().unwrap_or(&0) + reach {
            ends.push(k);
        }
    }
    ends.push(n);
    ends.windows(2)
        .filter_map(|w| {
            let bins = &fine[w[0]..w[1]];
            let centres: f64 = bins.iter().map(|r| r.centres).sum();
            if centres <= 0.0 {
                return None;
            }
            let weighted = |f: fn(&ProfileRow) -> Option<f64>| {
                let (sum, weight) = bins.iter().fold((0.0, 0.0), |(s, w), r| match f(r) {
                    Some(x) => (s + x * r.centres, w + r.centres),
                    None => (s, w),
                });
                (weight > 0.0).then(|| sum / weight)
            };
            Some(ProfileRow {
                t_star: bins[0].t_star,
                z_star: bins.iter().map(|r| r.z_star * r.centres).sum::<f64>() / centres,
                solid_fraction: bins.iter().map(|r| r.solid_fraction).sum::<f64>() / bins.len() as f64,
                vx_star: weighted(|r| r.vx_star),
                temperature_star: weighted(|r| r.temperature_star),
                q6: weighted(|r| r.q6),
                solid_like: weighted(|r| r.solid_like),
                centres,
            })
        })
        .collect()
}

/// Whether the crystal of a run's Q6 slab melts: its solid-like share over the
/// second half below half of what it was at the start ("melts"), or not ("keeps its
/// order"); none without the share.
pub(super) fn melts(run: &Run) -> Option<&'static str> {
    let start = run.q6.first()?.solid_like?;
    let half = 0.5 * run.q6.last()?.t_star;
    let late: Vec<f64> = run.q6.iter().filter(|r| r.t_star >= half).filter_map(|r| r.solid_like).collect();
    let mean = late.iter().sum::<f64>() / late.len().max(1) as f64;
    (!late.is_empty() && start > 0.0).then_some(if mean < 0.5 * start { "melts" } else { "keeps its order" })
}

/// The solid-like share of a run's Q6 slab over the second half: block mean and
/// its standard error.
pub(super) fn solid_plateau(run: &Run) -> Option<(f64, f64)> {
    let half = 0.5 * run.q6.last()?.t_star;
    let late: Vec<f64> = run.q6.iter().filter(|r| r.t_star >= half).filter_map(|r| r.solid_like).collect();
    block_mean(&late, BLOCKS)
}

/// A window of P*, binned `k` times wider (the mean of `k` consecutive bins is the
/// stress over their span).
pub(super) fn rebinned(signal: &[f64], k: usize) -> Vec<f64> {
    signal.chunks_exact(k.max(1)).map(|c| c.iter().sum::<f64>() / c.len() as f64).collect()
}

/// Measure Q6 and the solid-like share in the slab of the start's crystal (the
/// paper measured the region that was ordered at the start, 0.01 ≤ Z* ≤ 0.2; ours
/// forms where the shear puts it, on either plate); without a crystal the spec's
/// slab stays.
pub(super) fn measure_in_start_crystal(spec: &mut crate::spec::JobSpec, start: &Snapshot) {
    if let Some(c) = crystal(start, spec.scene.diameter) {
        spec.observe.q6.z_star = c.z_star;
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

    /// An fcc slab against the top plate above a dilute random gas is found where it
    /// is: on the top, its band from its lowest to its highest layer, every centre in
    /// it solid-like, with fcc's Q6; mirrored to the bottom plate it is found there.
    #[test]
    fn the_crystal_of_a_state_is_found_where_it_is() {
        use rand::{Rng, SeedableRng};
        let (l, lz, sigma) = (0.04, 0.041, 0.004);
        let slab = crate::scene::fcc_slab(l, sigma, lz - 0.02, lz - 1.1 * sigma);
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(1);
        let gas: Vec<Vec3> = (0..60)
            .map(|_| Vec3::new(rng.gen_range(0.0..l), rng.gen_range(0.0..l), rng.gen_range(sigma..lz - 0.025)))
            .collect();
        let state = |flip: bool| {
            let z = |r: &Vec3| if flip { lz - r.z } else { r.z } - 0.5 * lz;
            let positions = slab.sites.iter().chain(&gas).map(|r| Vec3::new(r.x, r.y, z(r))).collect();
            Snapshot { lengths: [l, l, lz], positions, ..Snapshot::default() }
        };
        let top = crystal(&state(false), sigma).unwrap();
        assert_eq!(top.side, Side::Top);
        let expected = [(slab.bottom() - 0.5 * lz) / l, (slab.top() - 0.5 * lz) / l];
        assert!((top.z_star[0] - expected[0]).abs() < 1e-12 && (top.z_star[1] - expected[1]).abs() < 1e-12, "{top:?}");
        assert!(top.solid_share > 0.99 && (top.q6.unwrap() - 0.5745).abs() < 0.01, "{top:?}");
        let bottom = crystal(&state(true), sigma).unwrap();
        assert_eq!(bottom.side, Side::Bottom);
        assert!((bottom.z_star[0] + expected[1]).abs() < 1e-12 && (bottom.z_star[1] + expected[0]).abs() < 1e-12);
        let gas_only = Snapshot {
            lengths: [l, l, lz],
            positions: gas.iter().map(|r| r - Vec3::new(0.0, 0.0, 0.5 * lz)).collect(),
            ..Snapshot::default()
        };
        assert_eq!(crystal(&gas_only, sigma), None);
    }

    /// Fine bins over three layers of centres (at Z* 0.1, 0.2, 0.3, each spread over
    /// three bins) join into three layers at those heights, with the centres'
    /// weighted velocity and every centre kept.
    #[test]
    fn fine_bins_join_into_the_particles_layers() {
        let bins: Vec<ProfileRow> = (0..40)
            .map(|k| {
                let z = 0.01 * k as f64;
                let centres = [0.1f64, 0.2, 0.3].iter().map(|c| if (z - c).abs() < 0.015 { 10.0 } else { 0.0 }).sum();
                ProfileRow {
                    t_star: 1.0,
                    z_star: z,
                    solid_fraction: 0.5,
                    vx_star: (centres > 0.0).then_some(z),
                    temperature_star: None,
                    q6: None,
                    solid_like: (centres > 0.0).then_some(1.0),
                    centres,
                }
            })
            .collect();
        let layers = by_layers(&bins, 0.1);
        assert_eq!(layers.len(), 3, "{layers:?}");
        for (layer, z) in layers.iter().zip([0.1, 0.2, 0.3]) {
            assert!((layer.z_star - z).abs() < 1e-12 && (layer.vx_star.unwrap() - z).abs() < 1e-12, "{layer:?}");
            assert_eq!(layer.centres, 30.0);
        }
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
