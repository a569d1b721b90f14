//! The reduced units of a scene, from one place: lengths in σ, time as
//! t* = tγ/2, velocities in the plate speed U, stresses as P* = p/(ρσ²γ²).

use super::Derived;

/// What one reduced unit of a scene is in SI.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Units {
    /// σ, m
    pub length: f64,
    /// γ/2, 1/s: t* = t × this (0 for a box, which has no t*)
    pub t_star_rate: f64,
    /// U, m/s: the speed of the driven plate (Lees–Edwards: of the image box above)
    pub velocity: f64,
    /// ρσ²γ², Pa
    pub stress: f64,
}

impl Units {
    /// The units of a scene whose particles have `density` (kg/m³).
    pub fn of(derived: &Derived, density: f64) -> Units {
        let (sigma, gamma) = (derived.diameter, derived.shear_rate);
        Units {
            length: sigma,
            t_star_rate: 0.5 * gamma,
            velocity: derived.plate_speed,
            stress: density * sigma * sigma * gamma.powi(2),
        }
    }

    /// Whether the scene is sheared, so that t* and P* mean something.
    pub fn sheared(&self) -> bool {
        self.t_star_rate > 0.0
    }

    /// t* of a simulated time `t`, s.
    pub fn t_star(&self, t: f64) -> f64 {
        t * self.t_star_rate
    }

    /// t* of `t` where the scene is sheared.
    pub fn t_star_if_sheared(&self, t: f64) -> Option<f64> {
        self.sheared().then(|| self.t_star(t))
    }

    /// The simulated time, s, of a `t_star`.
    pub fn time(&self, t_star: f64) -> f64 {
        t_star / self.t_star_rate
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Each conversion is the one every part of a run used before there was one
    /// place for them, to the bit: 0.5·t·γ, t*/(0.5γ) = 2t*/γ, ρσ²γ².
    #[test]
    fn the_conversions_are_the_runs_own_to_the_bit() {
        let mut derived = crate::scene::derive(
            &crate::spec::JobSpec::from_json(r#"{"scene": {"kind": "couette"}}"#).unwrap(),
            Default::default(),
        )
        .unwrap();
        for gamma in [4.0, 1.72, 0.25, 6.0, 13.0, 1e-3, 1e4 / 3.0] {
            derived.shear_rate = gamma;
            let units = Units::of(&derived, 2500.0);
            for x in [0.1, 1.0 / 3.0, 7.25, 150.0, 1e5 + 0.123] {
                assert_eq!(units.t_star(x).to_bits(), (0.5 * x * gamma).to_bits());
                assert_eq!(units.time(x).to_bits(), (2.0 * x / gamma).to_bits());
            }
            let sigma = derived.diameter;
            assert_eq!(units.stress.to_bits(), (2500.0 * sigma * sigma * gamma.powi(2)).to_bits());
        }
    }
}
