//! Wall normal stress: the z momentum delivered to each plate, binned in time and
//! divided by the plate area and the bin width; then its PDF with fits, its power
//! spectrum and its Morlet wavelet transform, all in the paper's units
//! (P* = P/(ρp σ² γ²) against t* = tγ/2).

use serde::Serialize;

use super::distribution;
use super::{spectrum, wavelet};
use crate::engine::boundary::Plate;

/// Momentum into each plate per time bin.
#[derive(Clone, Debug)]
pub struct WallStress {
    bin: f64,
    /// of the [bottom, top] plate, m²
    area: [f64; 2],
    /// Σ dp_z into [bottom, top] per bin
    bins: Vec<[f64; 2]>,
}

/// Bins one series holds at most (spec::MAX_STRESS_BINS, with room for the bins
/// that only partly count).
const MAX_BINS: usize = 2 * crate::spec::MAX_STRESS_BINS as usize;

/// One row of `stress.csv`.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct StressRow {
    /// bin centre, s
    pub t: f64,
    pub t_star: f64,
    /// compressive normal stress on each plate, Pa
    pub p_top: f64,
    pub p_bottom: f64,
    pub p_star_top: f64,
    pub p_star_bottom: f64,
}

impl WallStress {
    /// Bins of `bin` seconds over plates of `area` m².
    pub fn new(bin: f64, area: f64) -> Self {
        Self::with_areas(bin, [area, area])
    }

    /// Bins of `bin` seconds over a bottom and a top area of their own (m²).
    pub fn with_areas(bin: f64, area: [f64; 2]) -> Self {
        WallStress { bin, area, bins: Vec::new() }
    }

    pub fn add(&mut self, t: f64, plate: Plate, dp_z: f64) {
        let k = (t / self.bin).floor().max(0.0) as usize;
        if k >= MAX_BINS {
            return; // the run ends at `is_full`
        }
        if k >= self.bins.len() {
            self.bins.resize(k + 1, [0.0; 2]);
        }
        self.bins[k][plate as usize] += dp_z;
    }

    /// The bins that have ended by time `t`. `p_star_scale` = 1/(ρp σ² γ²),
    /// `t_star_scale` = γ/2.
    pub fn rows(&self, t: f64, p_star_scale: f64, t_star_scale: f64) -> Vec<StressRow> {
        self.rows_from(0, t, p_star_scale, t_star_scale)
    }

    /// Whether time `t` lies past the last bin a series may hold.
    pub fn is_full(&self, t: f64) -> bool {
        t / self.bin >= MAX_BINS as f64
    }

    /// Bins from index `first` on that have ended by time `t` (at most `MAX_BINS`).
    pub fn rows_from(&self, first: usize, t: f64, p_star_scale: f64, t_star_scale: f64) -> Vec<StressRow> {
        let complete = (t / self.bin).floor().clamp(0.0, MAX_BINS as f64) as usize;
        (first.min(complete)..complete)
            .map(|k| {
                let [bottom, top] = self.bins.get(k).copied().unwrap_or([0.0; 2]);
                let [bottom_area, top_area] = self.area;
                // particles push the bottom plate down (negative dp_z) and the top plate up
                let (p_bottom, p_top) = (-bottom / (bottom_area * self.bin), top / (top_area * self.bin));
                let tc = (k as f64 + 0.5) * self.bin;
                StressRow {
                    t: tc,
                    t_star: tc * t_star_scale,
                    p_top,
                    p_bottom,
                    p_star_top: p_top * p_star_scale,
                    p_star_bottom: p_bottom * p_star_scale,
                }
            })
            .collect()
    }
}

/// Statistics of one plate's P* signal.
#[derive(Clone, Debug, PartialEq, Serialize, serde::Deserialize)]
pub struct PlateStress {
    pub mean: f64,
    pub std: f64,
    pub max_over_mean: f64,
    pub best_fit: Option<distribution::Family>,
    pub gaussian: Option<distribution::GaussianFit>,
    pub exponential: Option<distribution::ExponentialFit>,
}

/// Everything derived from the P* series of both plates.
#[derive(Clone, Debug, PartialEq)]
pub struct StressAnalysis {
    pub top: PlateStress,
    pub bottom: PlateStress,
    /// (p_star, density) for each plate
    pub pdf: [Vec<(f64, f64)>; 2],
    /// (f*, power of top, power of bottom); f* in cycles per unit t*
    pub spectrum: Vec<(f64, f64, f64)>,
    /// top plate: the times (t*) of the transform's columns, its scales (in t*), and
    /// |C(a, b)| rows by scale over those columns
    pub wavelet_t_star: Vec<f64>,
    pub wavelet_scales: Vec<f64>,
    pub wavelet: Vec<Vec<f64>>,
    /// top plate: dominant scale at each column
    pub ridge: Vec<f64>,
}

/// Mean, spread, largest over mean and the fits of one plate's P* signal.
pub fn plate_stress(p: &[f64]) -> PlateStress {
    let n = p.len().max(1) as f64;
    let mean = p.iter().sum::<f64>() / n;
    let std = (p.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / n).sqrt();
    let max = p.iter().cloned().fold(f64::NEG_INFINITY, f64::max);
    let fits = distribution::fit(p);
    PlateStress {
        mean,
        std,
        max_over_mean: if mean != 0.0 { max / mean } else { 0.0 },
        best_fit: fits.as_ref().map(|f| f.best_fit),
        gaussian: fits.as_ref().map(|f| f.gaussian),
        exponential: fits.as_ref().map(|f| f.exponential),
    }
}

/// Columns of the wavelet transform at most: 48 scales of 2¹⁴ columns cost about
/// 5 MB and 0.1 s; a million bins unpooled would cost 1 GB and a minute.
const WAVELET_COLUMNS: usize = 1 << 14;

/// Fits, spectrum and wavelet transform of `rows` (bins of `dt_star` in t*).
pub fn analyse(rows: &[StressRow], dt_star: f64) -> StressAnalysis {
    let top: Vec<f64> = rows.iter().map(|r| r.p_star_top).collect();
    let bottom: Vec<f64> = rows.iter().map(|r| r.p_star_bottom).collect();
    let top_stats = plate_stress(&top);
    let bottom_stats = plate_stress(&bottom);
    let bins = ((rows.len() as f64).sqrt().ceil() as usize).clamp(5, 100);
    let s_top = spectrum::power_spectrum(&top, dt_star);
    let s_bottom = spectrum::power_spectrum(&bottom, dt_star);
    let spectrum = s_top.iter().zip(&s_bottom).map(|(a, b)| (a.0, a.1, b.1)).collect();
    // a long record is transformed on means of `pool` consecutive bins, so that its
    // cost stays bounded (the scales below two pooled bins are then left out)
    let pool = rows.len().div_ceil(WAVELET_COLUMNS);
    let dt = pool as f64 * dt_star;
    let mean = top_stats.mean;
    let centred: Vec<f64> = top.chunks(pool).map(|c| c.iter().sum::<f64>() / c.len() as f64 - mean).collect();
    let times = rows.chunks(pool).map(|c| 0.5 * (c[0].t_star + c[c.len() - 1].t_star)).collect();
    // scales from two columns to a quarter of the record, 48 per run
    let span = rows.len() as f64 * dt_star;
    let (smallest, largest) = (2.0 * dt, (0.25 * span).max(4.0 * dt));
    let scales = wavelet::log_scales(smallest, largest, 48);
    let modulus = wavelet::modulus(&centred, dt, &scales);
    let ridge = wavelet::ridge(&modulus, &scales);
    StressAnalysis {
        top: top_stats,
        bottom: bottom_stats,
        pdf: [distribution::density(&top, bins), distribution::density(&bottom, bins)],
        spectrum,
        wavelet_t_star: times,
        wavelet_scales: scales,
        wavelet: modulus,
        ridge,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A record longer than the transform's columns is pooled: the columns stay
    /// bounded, cover the record, and the ridge still sits at a sine's scale.
    #[test]
    fn a_long_record_is_pooled_and_keeps_its_ridge() {
        let (n, dt, f0) = (100_000, 0.001, 2.0);
        let rows: Vec<StressRow> = (0..n)
            .map(|k| {
                let t_star = (k as f64 + 0.5) * dt;
                let p = 1.0 + 0.5 * (2.0 * std::f64::consts::PI * f0 * t_star).sin();
                StressRow { t: t_star, t_star, p_top: p, p_bottom: p, p_star_top: p, p_star_bottom: p }
            })
            .collect();
        let a = analyse(&rows, dt);
        let columns = a.wavelet_t_star.len();
        assert!(columns <= WAVELET_COLUMNS && columns > WAVELET_COLUMNS / 2, "{columns}");
        assert!(a.wavelet.iter().all(|row| row.len() == columns));
        assert!(a.wavelet_t_star[0] < 0.01 && a.wavelet_t_star[columns - 1] > n as f64 * dt - 0.01);
        // away from the edges the ridge lies within one scale step of the sine's
        let expected = wavelet::ridge_scale(f0);
        let step = a.wavelet_scales[1] / a.wavelet_scales[0];
        let middle = &a.ridge[columns / 4..3 * columns / 4];
        assert!(middle.iter().all(|s| (s / expected).ln().abs() <= step.ln()), "{expected}");
        assert!((a.top.mean - 1.0).abs() < 1e-3);
    }

    /// A bin's stress is the momentum into the plate over its area and width, with
    /// the sign of compression on each plate; only bins that have ended are rows,
    /// and rows from an index are the tail of all the rows (what a stream sends).
    #[test]
    fn bins_are_impulse_over_area_and_width_and_end_on_time() {
        let (bin, area) = (0.5, 2.0);
        let mut w = WallStress::with_areas(bin, [area, 4.0]);
        w.add(0.1, Plate::Bottom, -3.0);
        w.add(0.4, Plate::Bottom, -1.0);
        w.add(0.2, Plate::Top, 8.0);
        w.add(1.2, Plate::Top, 2.0); // the third bin, [1.0, 1.5)
        let rows = w.rows(1.49, 10.0, 2.0);
        assert_eq!(rows.len(), 2, "the third bin has not ended");
        assert_eq!((rows[0].t, rows[0].t_star), (0.25, 0.5));
        assert_eq!(rows[0].p_bottom, 4.0 / (area * bin));
        assert_eq!(rows[0].p_top, 8.0 / (4.0 * bin));
        assert_eq!(rows[0].p_star_top, 10.0 * rows[0].p_top);
        assert_eq!((rows[1].p_top, rows[1].p_bottom), (0.0, 0.0));
        let all = w.rows(1.5, 10.0, 2.0);
        assert_eq!(all.len(), 3);
        assert_eq!(all[2].p_top, 2.0 / (4.0 * bin));
        assert_eq!(w.rows_from(1, 1.5, 10.0, 2.0), all[1..].to_vec());
        assert!(w.rows_from(5, 1.5, 10.0, 2.0).is_empty());
        assert!(!w.is_full(1.5) && w.is_full(bin * MAX_BINS as f64));
    }
}
