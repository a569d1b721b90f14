//! One-sided power spectrum of a uniformly sampled signal (mean removed).

use rustfft::num_complex::Complex;
use rustfft::FftPlanner;

/// (frequency, power) for k = 1..n/2, frequency in cycles per unit of `dt`'s time;
/// power is |F_k|² dt / n, so that Σ power × Δf ≈ the signal's variance (Parseval).
pub fn power_spectrum(signal: &[f64], dt: f64) -> Vec<(f64, f64)> {
    let n = signal.len();
    if n < 2 {
        return Vec::new();
    }
    let mean = signal.iter().sum::<f64>() / n as f64;
    let mut x: Vec<Complex<f64>> = signal.iter().map(|&s| Complex::new(s - mean, 0.0)).collect();
    FftPlanner::new().plan_fft_forward(n).process(&mut x);
    let df = 1.0 / (n as f64 * dt);
    (1..=n / 2)
        .map(|k| {
            // both signs of the frequency, except Nyquist
            let fold = if 2 * k == n { 1.0 } else { 2.0 };
            (k as f64 * df, fold * x[k].norm_sqr() * dt / n as f64)
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::PI;

    #[test]
    fn a_sine_peaks_at_its_frequency_and_parseval_holds() {
        let (n, dt) = (1000, 0.01);
        let signal: Vec<f64> = (0..n).map(|k| 3.0 + 2.0 * (2.0 * PI * 7.0 * k as f64 * dt).sin()).collect();
        let s = power_spectrum(&signal, dt);
        let peak = s.iter().max_by(|a, b| a.1.total_cmp(&b.1)).unwrap();
        assert!((peak.0 - 7.0).abs() < 1e-9);
        let df = s[0].0;
        let total: f64 = s.iter().map(|p| p.1 * df).sum();
        assert!((total - 2.0).abs() < 1e-9, "variance {total}"); // amplitude² / 2
    }
}
