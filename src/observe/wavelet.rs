//! Complex Morlet continuous wavelet transform (paper eqs. 13–14):
//! C(a, b) = a^(−1/2) ∫ f(t) ψ*((t − b)/a) dt, ψ(x) = π^(−1/4) e^(i ω0 x) e^(−x²/2),
//! ω0 = 5, computed for every b at once by FFT convolution (zero padding, so values
//! within about 3a of the ends feel the edge).
//!
//! For f = sin(2π f0 t) the modulus peaks at the scale a = (ω0 + sqrt(ω0² + 2))/(4π f0)
//! (maximise sqrt(a) exp(−(2π f0 a − ω0)²/2)), 1.96 % above ω0/(2π f0).

use rustfft::num_complex::Complex;
use rustfft::FftPlanner;

pub const OMEGA0: f64 = 5.0;

/// The complex Morlet wavelet ψ(x).
pub fn morlet(x: f64) -> Complex<f64> {
    let envelope = std::f64::consts::PI.powf(-0.25) * (-0.5 * x * x).exp();
    Complex::from_polar(envelope, OMEGA0 * x)
}

/// Scale whose modulus ridge a pure sine of frequency `f` produces.
pub fn ridge_scale(f: f64) -> f64 {
    (OMEGA0 + (OMEGA0 * OMEGA0 + 2.0).sqrt()) / (4.0 * std::f64::consts::PI * f)
}

/// `count` scales spaced evenly in log from `smallest` to `largest`.
pub fn log_scales(smallest: f64, largest: f64, count: usize) -> Vec<f64> {
    let step = if count > 1 { (largest / smallest).ln() / (count - 1) as f64 } else { 0.0 };
    (0..count).map(|k| smallest * (step * k as f64).exp()).collect()
}

/// |C(a, b)| for each scale (rows) and each sample time b = k dt (columns) of a
/// signal sampled every `dt`.
pub fn modulus(signal: &[f64], dt: f64, scales: &[f64]) -> Vec<Vec<f64>> {
    let n = signal.len();
    if n == 0 {
        return scales.iter().map(|_| Vec::new()).collect();
    }
    let longest = scales.iter().cloned().fold(0.0, f64::max);
    // the wavelet is negligible (e^(−32)) beyond 8 scales
    let half = ((8.0 * longest / dt).ceil() as usize).min(4 * n);
    let size = (n + 2 * half + 1).next_power_of_two();
    let mut planner = FftPlanner::new();
    let forward = planner.plan_fft_forward(size);
    let inverse = planner.plan_fft_inverse(size);
    let mut f: Vec<Complex<f64>> = signal.iter().map(|&x| Complex::new(x, 0.0)).collect();
    f.resize(size, Complex::new(0.0, 0.0));
    forward.process(&mut f);
    scales
        .iter()
        .map(|&a| {
            // C(b_m) = dt a^(−1/2) Σ_j f[j] ψ*((j − m) dt/a) = Σ_j f[j] g[m − j]
            // with g[k] = dt a^(−1/2) ψ*(−k dt/a): a convolution
            let mut g = vec![Complex::new(0.0, 0.0); size];
            let scale = dt / a.sqrt();
            for k in -(half as isize)..=(half as isize) {
                let value = morlet(-(k as f64) * dt / a).conj() * scale;
                g[k.rem_euclid(size as isize) as usize] = value;
            }
            forward.process(&mut g);
            for (gk, fk) in g.iter_mut().zip(&f) {
                *gk *= fk;
            }
            inverse.process(&mut g);
            g[..n].iter().map(|c| c.norm() / size as f64).collect()
        })
        .collect()
}

/// For each time, the scale of largest modulus.
pub fn ridge(modulus: &[Vec<f64>], scales: &[f64]) -> Vec<f64> {
    let n = modulus.first().map_or(0, |row| row.len());
    (0..n)
        .map(|b| {
            let best = (0..scales.len()).max_by(|&i, &j| modulus[i][b].total_cmp(&modulus[j][b])).unwrap_or(0);
            scales[best]
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::PI;

    /// Direct quadrature of eq. 13 at one (a, b): the independent check.
    fn direct(signal: &[f64], dt: f64, a: f64, b: f64) -> Complex<f64> {
        signal.iter().enumerate().map(|(k, &x)| x * morlet((k as f64 * dt - b) / a).conj()).sum::<Complex<f64>>()
            * (dt / a.sqrt())
    }

    #[test]
    fn fft_transform_equals_direct_integration() {
        let dt = 0.01;
        let signal: Vec<f64> =
            (0..700).map(|k| (2.0 * PI * 3.0 * k as f64 * dt).sin() + 0.3 * (k as f64 * 0.37).cos()).collect();
        let scales = [0.02, 0.1, 0.27, 0.6];
        let m = modulus(&signal, dt, &scales);
        for (i, &a) in scales.iter().enumerate() {
            for b_index in [0, 10, 333, 699] {
                let expect = direct(&signal, dt, a, b_index as f64 * dt).norm();
                assert!(
                    (m[i][b_index] - expect).abs() < 1e-9 * (1.0 + expect),
                    "a {a} b {b_index}: {} vs {expect}",
                    m[i][b_index]
                );
            }
        }
    }

    #[test]
    fn a_pure_sine_has_its_ridge_at_the_matching_scale() {
        let (dt, f0) = (0.001, 40.0);
        let signal: Vec<f64> = (0..4000).map(|k| (2.0 * PI * f0 * k as f64 * dt).sin()).collect();
        let scales = log_scales(0.005, 0.1, 400);
        let m = modulus(&signal, dt, &scales);
        let r = ridge(&m, &scales);
        let expect = ridge_scale(f0);
        // away from the edges; the scale grid is 0.75 % apart
        for &a in &r[1000..3000] {
            assert!((a / expect - 1.0).abs() < 0.01, "ridge {a} vs {expect}");
        }
        // and not at the naive ω0/(2π f0), 1.96 % lower
        assert!(((OMEGA0 / (2.0 * PI * f0)) / expect - 1.0).abs() > 0.015);
    }

    #[test]
    fn a_frequency_slip_moves_the_ridge() {
        // the paper's fig. 9a: a wave whose period changes from 0.02 s to 0.028 s
        let dt = 0.0005;
        let (n, slip) = (8000, 4000);
        let mut phase = 0.0;
        let signal: Vec<f64> = (0..n)
            .map(|k| {
                let period = if k < slip { 0.02 } else { 0.028 };
                phase += 2.0 * PI * dt / period;
                phase.sin()
            })
            .collect();
        let scales = log_scales(0.005, 0.05, 200);
        let r = ridge(&modulus(&signal, dt, &scales), &scales);
        let before = r[1000..3000].iter().sum::<f64>() / 2000.0;
        let after = r[5000..7000].iter().sum::<f64>() / 2000.0;
        assert!((before / ridge_scale(50.0) - 1.0).abs() < 0.02);
        assert!((after / ridge_scale(1.0 / 0.028) - 1.0).abs() < 0.02);
        assert!(after / before > 1.3, "ridge moved by {}", after / before);
    }
}
