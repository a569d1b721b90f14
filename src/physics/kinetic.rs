//! Kinetic theory of hard spheres: the volume of one sphere, the Carnahan–Starling
//! contact value and the Enskog collision rate that scale a scene's expectations.

use std::f64::consts::PI;

/// Volume of a sphere of diameter σ, πσ³/6.
pub fn sphere_volume(sigma: f64) -> f64 {
    PI * sigma.powi(3) / 6.0
}

/// Carnahan–Starling contact value g(σ) = (1 − φ/2)/(1 − φ)³.
pub fn contact_value(phi: f64) -> f64 {
    (1.0 - 0.5 * phi) / (1.0 - phi).powi(3)
}

/// Enskog collision rate per particle ω_E = 4 n σ² g(σ) sqrt(πT/m).
pub fn enskog_rate(number_density: f64, sigma: f64, phi: f64, temperature: f64, mass: f64) -> f64 {
    4.0 * number_density * sigma * sigma * contact_value(phi) * (PI * temperature / mass).sqrt()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The dilute limit: g → 1 and ω_E → 4nσ²sqrt(πT/m), the Boltzmann rate; and
    /// g(0.5) = 0.75/0.125 = 6 exactly.
    #[test]
    fn the_enskog_rate_has_its_limits() {
        assert_eq!(contact_value(0.0), 1.0);
        assert_eq!(contact_value(0.5), 6.0);
        let (n, sigma, t, m) = (1e3, 0.01, 2.0, 0.5);
        let boltzmann = 4.0 * n * sigma * sigma * (PI * t / m).sqrt();
        assert!((enskog_rate(n, sigma, 1e-12, t, m) / boltzmann - 1.0).abs() < 1e-11);
        assert!((sphere_volume(2.0) - 4.0 * PI / 3.0).abs() < 1e-15);
    }
}
