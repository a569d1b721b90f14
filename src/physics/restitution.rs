//! Normal restitution e(Vn) and the Coulomb tangential restitution β (paper eqs. 2, 6).

/// Normal coefficient of restitution as a function of the normal impact speed,
/// with every constant resolved (the spec's defaults are the scene's business).
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Restitution {
    /// e = e0 for every impact.
    Constant { e0: f64 },
    /// e(Vn) = 1 − (1 − e0)(Vn/V0)^(1/5), clamped to [0, 1] (paper eq. 2), V0 in m/s.
    VelocityDependent { e0: f64, v0: f64 },
}

impl Restitution {
    /// Coefficient for a normal impact speed `vn` (≥ 0).
    pub fn coefficient(&self, vn: f64) -> f64 {
        match *self {
            Restitution::Constant { e0 } => e0.clamp(0.0, 1.0),
            Restitution::VelocityDependent { e0, v0 } => {
                (1.0 - (1.0 - e0) * (vn.max(0.0) / v0).powf(0.2)).clamp(0.0, 1.0)
            }
        }
    }
}

/// The laws of a scene's two kinds of contact: sphere with sphere, and sphere with
/// a plate (its hemispheres and the plane beneath them). They differ only in μ.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ContactLaws {
    pub spheres: ContactLaw,
    pub walls: ContactLaw,
}

impl ContactLaws {
    /// One law for both kinds of contact.
    pub fn uniform(law: ContactLaw) -> Self {
        ContactLaws { spheres: law, walls: law }
    }

    /// Whether spins play no part: the one place that decides it.
    pub fn is_smooth(&self) -> bool {
        self.spheres.is_smooth() && self.walls.is_smooth()
    }
}

/// Everything that decides the outcome of one contact.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ContactLaw {
    pub restitution: Restitution,
    /// Coulomb friction coefficient μ ≥ 0; μ = 0 is a smooth sphere (β = −1).
    pub friction: f64,
    /// Upper bound β0 of the tangential restitution, in [−1, 1]; 0 is the paper's
    /// "rolling without slipping".
    pub beta0: f64,
    /// K = 4I/(mσ²).
    pub k: f64,
}

impl ContactLaw {
    /// Whether this contact leaves spins alone.
    pub fn is_smooth(&self) -> bool {
        self.friction == 0.0
    }

    /// β = min(β0, −1 + μ(1+e)(1+1/K)|Vn|/|Vt|) (paper eq. 6). For |Vt| = 0 there is
    /// no tangential impulse whatever β is; β0 is returned.
    pub fn tangential(&self, e: f64, vn: f64, vt_norm: f64) -> f64 {
        if self.is_smooth() {
            return -1.0;
        }
        if vt_norm == 0.0 {
            return self.beta0;
        }
        let coulomb = -1.0 + self.friction * (1.0 + e) * (1.0 + 1.0 / self.k) * vn.abs() / vt_norm;
        coulomb.min(self.beta0)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn velocity_dependent_restitution_matches_eq2_and_clamps() {
        let r = Restitution::VelocityDependent { e0: 0.84, v0: 0.5 };
        assert_eq!(r.coefficient(0.0), 1.0);
        assert!((r.coefficient(0.5) - 0.84).abs() < 1e-15);
        let vn = 0.05;
        let expect = 1.0 - 0.16 * (0.1f64).powf(0.2);
        assert!((r.coefficient(vn) - expect).abs() < 1e-15);
        // (1 - e0)(Vn/V0)^(1/5) > 1 for Vn > V0 / (1 - e0)^5: clamped at 0.
        assert_eq!(r.coefficient(0.5 * 1e6), 0.0);
        assert_eq!(Restitution::Constant { e0: 1.5 }.coefficient(1.0), 1.0);
    }

    #[test]
    fn coulomb_beta_limits() {
        let law =
            |mu: f64| ContactLaw { restitution: Restitution::Constant { e0: 0.9 }, friction: mu, beta0: 0.3, k: 0.4 };
        assert_eq!(law(0.0).tangential(0.9, 1.0, 1.0), -1.0);
        assert_eq!(law(1e9).tangential(0.9, 1.0, 1.0), 0.3);
        assert_eq!(law(0.5).tangential(0.9, 1.0, 0.0), 0.3);
        let b = law(0.1).tangential(0.9, 1.0, 10.0);
        assert!((b - (-1.0 + 0.1 * 1.9 * 3.5 / 10.0)).abs() < 1e-15);
    }
}
