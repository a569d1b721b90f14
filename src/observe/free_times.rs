//! Free times (between a particle's successive collisions): their distribution, and
//! the fraction shorter than the Hertz contact duration of the impact that ends
//! them — where that fraction is not small, the hard-sphere picture fails (paper
//! section 3, fig. 1).

/// Hertz contact duration t_c = 2.868 (m*²/(R* E*² v))^(1/5) of an impact at normal
/// speed v, R* = σ/4, E* = E/(2(1 − ν²)); m* = m/2 between two spheres, m against a
/// fixed hemisphere (Johnson, Contact Mechanics, section 11.4).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Hertz {
    pair: f64,
    wall: f64,
}

/// Bins of the histogram: the exponent and the top 3 mantissa bits of an f64, i.e.
/// 8 bins per octave (bits above this shift); from 2^-40 s (1e-12) to 2^14 s.
const SHIFT: u32 = 49;
fn key(x: f64) -> u64 {
    x.to_bits() >> SHIFT
}
fn edge(k: u64) -> f64 {
    f64::from_bits(k << SHIFT)
}

impl Hertz {
    pub fn new(mass: f64, sigma: f64, youngs_modulus: f64, poisson_ratio: f64) -> Self {
        let e_star = youngs_modulus / (2.0 * (1.0 - poisson_ratio * poisson_ratio));
        let r_star = 0.25 * sigma;
        let scale = |m_star: f64| 2.868 * (m_star * m_star / (r_star * e_star * e_star)).powf(0.2);
        Hertz { pair: scale(0.5 * mass), wall: scale(mass) }
    }

    /// Contact duration at normal speed `vn` (infinite for vn = 0).
    pub fn duration(&self, vn: f64, wall: bool) -> f64 {
        (if wall { self.wall } else { self.pair }) * vn.powf(-0.2)
    }

    /// τ < duration(vn) without the fifth root: τ⁵ vn < scale⁵.
    #[inline]
    fn shorter(&self, tau: f64, vn: f64, wall: bool) -> bool {
        let scale = if wall { self.wall } else { self.pair };
        let (t2, s2) = (tau * tau, scale * scale);
        t2 * t2 * tau * vn < s2 * s2 * scale
    }
}

/// Log-binned histogram of free times, 8 bins per octave from 2^−40 s to 2^14 s.
#[derive(Clone, Debug)]
pub struct FreeTimes {
    hertz: Hertz,
    counts: Vec<u64>,
    total: u64,
    sum: f64,
    shorter_than_contact: u64,
}

impl FreeTimes {
    pub fn new(hertz: Hertz) -> Self {
        let bins = (key(2f64.powi(14)) - key(2f64.powi(-40))) as usize;
        FreeTimes { hertz, counts: vec![0; bins], total: 0, sum: 0.0, shorter_than_contact: 0 }
    }

    fn first_key() -> u64 {
        key(2f64.powi(-40))
    }

    /// Empties the histogram (the start of the averaging window).
    pub fn reset(&mut self) {
        *self = FreeTimes::new(self.hertz);
    }

    /// A free time ended by an impact at normal speed `vn` (with a wall sphere or
    /// not); whether it was shorter than the contact duration.
    pub fn add(&mut self, tau: f64, vn: f64, wall: bool) -> bool {
        let k = (key(tau).saturating_sub(Self::first_key()) as usize).min(self.counts.len() - 1);
        self.counts[k] += 1;
        self.total += 1;
        self.sum += tau;
        let short = self.hertz.shorter(tau, vn, wall);
        self.shorter_than_contact += u64::from(short);
        short
    }

    pub fn mean(&self) -> Option<f64> {
        (self.total > 0).then(|| self.sum / self.total as f64)
    }

    /// Fraction of free times shorter than the Hertz duration of the impact ending them.
    pub fn fraction_shorter_than_contact(&self) -> Option<f64> {
        (self.total > 0).then(|| self.shorter_than_contact as f64 / self.total as f64)
    }

    /// (τ/τm, density in τ/τm) of the nonempty bins.
    pub fn density(&self) -> Vec<(f64, f64)> {
        let Some(mean) = self.mean() else { return Vec::new() };
        let first = Self::first_key();
        self.counts
            .iter()
            .enumerate()
            .filter(|(_, &c)| c > 0)
            .map(|(k, &c)| {
                let (lo, hi) = (edge(first + k as u64), edge(first + k as u64 + 1));
                ((lo * hi).sqrt() / mean, c as f64 / self.total as f64 / ((hi - lo) / mean))
            })
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Glass (E ≈ 63 GPa, ν ≈ 0.23, ρ = 2500 kg/m³), σ = 4 mm: t_c ≈ 31, 20, 12.5 µs
    /// at v = 0.01, 0.1, 1 m/s (REFERENCES.md).
    #[test]
    fn hertz_duration_of_glass_beads() {
        let sigma: f64 = 0.004;
        let mass = 2500.0 * crate::physics::kinetic::sphere_volume(sigma);
        let h = Hertz::new(mass, sigma, 63e9, 0.23);
        for (v, expect) in [(0.01, 31e-6), (0.1, 20e-6), (1.0, 12.5e-6)] {
            let t = h.duration(v, false);
            assert!((t / expect - 1.0).abs() < 0.03, "v {v}: {t:e}");
            assert!(h.shorter(0.999 * t, v, false) && !h.shorter(1.001 * t, v, false));
        }
    }

    #[test]
    fn exponential_free_times_have_the_exponential_density() {
        // τ/τm = −ln(u) for u uniform: the density of τ/τm is e^(−x)
        let mut f = FreeTimes::new(Hertz::new(1.0, 1.0, 1.0, 0.0));
        let n = 200_000;
        for k in 0..n {
            let u = (k as f64 + 0.5) / n as f64;
            f.add(-u.ln() * 1e-3, 1.0, false);
        }
        for (x, d) in f.density().into_iter().filter(|(x, _)| (0.1..3.0).contains(x)) {
            assert!((d / (-x).exp() - 1.0).abs() < 0.03, "x {x}: {d} vs {}", (-x).exp());
        }
    }
}
