//! Impulses of a collision between two equal spheres, or between a sphere and a
//! hemisphere fixed to a plate (infinite mass, no spin). DESIGN.md section 2.

use super::restitution::ContactLaw;
use super::Vec3;

/// What the sphere `i` hits.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Partner {
    /// Another free sphere of the same mass.
    Sphere,
    /// A sphere of infinite mass that does not spin (a wall hemisphere).
    Fixed,
}

impl Partner {
    /// Ratio of the impulse to the equal-mass pair impulse.
    fn factor(self) -> f64 {
        match self {
            Partner::Sphere => 1.0,
            Partner::Fixed => 2.0,
        }
    }
}

/// Outcome of one contact: changes of velocity and spin, and what was used.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Kick {
    /// Velocity change of `i` (J/m on i); a free partner gets −dv_i.
    pub dv_i: Vec3,
    /// Spin change of `i`; a free partner gets the same change.
    pub dw: Vec3,
    pub e: f64,
    pub beta: f64,
    /// Kinetic energy lost, per unit particle mass (J/kg).
    pub loss_per_mass: f64,
    /// Normal impact speed k·v (0 for a receding contact).
    pub vn: f64,
}

impl ContactLaw {
    /// Impulse of a contact with unit normal `k` (from the centre of `i` to its partner)
    /// and contact-point relative velocity `v` (of i relative to the partner, paper eq. 3).
    /// `elastic` forces e = 1 and β = −1 (the TC model). A contact that is not
    /// approaching (k·v ≤ 0) exchanges nothing.
    pub fn kick(&self, k: &Vec3, v: &Vec3, sigma: f64, partner: Partner, elastic: bool) -> Kick {
        let vn = k.dot(v);
        if vn <= 0.0 {
            return Kick { dv_i: Vec3::zeros(), dw: Vec3::zeros(), e: 1.0, beta: -1.0, loss_per_mass: 0.0, vn: 0.0 };
        }
        let f = partner.factor();
        let e = if elastic { 1.0 } else { self.restitution.coefficient(vn) };
        let eta1 = 0.5 * (1.0 + e);
        let normal_loss = (1.0 - e * e) * vn * vn;
        if self.is_smooth() || elastic {
            return Kick {
                dv_i: -(f * eta1 * vn) * k,
                dw: Vec3::zeros(),
                e,
                beta: -1.0,
                loss_per_mass: 0.25 * f * normal_loss,
                vn,
            };
        }
        let vt = v - vn * k;
        let vt2 = vt.norm_squared();
        let beta = self.tangential(e, vn, vt2.sqrt());
        let eta2 = 0.5 * (1.0 + beta) * self.k / (1.0 + self.k);
        let tangential_loss = self.k / (1.0 + self.k) * (1.0 - beta * beta) * vt2;
        Kick {
            dv_i: -f * (eta1 * vn * k + eta2 * vt),
            dw: -(2.0 * f * eta2 / (self.k * sigma)) * k.cross(&vt),
            e,
            beta,
            loss_per_mass: 0.25 * f * (normal_loss + tangential_loss),
            vn,
        }
    }
}

/// Contact-point velocity of `i` relative to its partner (paper eq. 3): `w_sum` is
/// ωi + ωj for a pair, ωi for a fixed partner.
pub fn contact_velocity(k: &Vec3, dv: &Vec3, w_sum: &Vec3, sigma: f64) -> Vec3 {
    dv - 0.5 * sigma * k.cross(w_sum)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::physics::restitution::Restitution;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    const SIGMA: f64 = 0.004;
    const M: f64 = 1.3e-4;

    fn law(e0: f64, mu: f64, beta0: f64, velocity_dependent: bool) -> ContactLaw {
        let restitution = if velocity_dependent {
            Restitution::VelocityDependent { e0, v0: 0.3 }
        } else {
            Restitution::Constant { e0 }
        };
        ContactLaw { restitution, friction: mu, beta0, k: 0.4 }
    }

    fn random_vec(rng: &mut ChaCha8Rng, scale: f64) -> Vec3 {
        Vec3::new(rng.gen_range(-1.0..1.0), rng.gen_range(-1.0..1.0), rng.gen_range(-1.0..1.0)) * scale
    }

    struct Pair {
        k: Vec3,
        vi: Vec3,
        vj: Vec3,
        wi: Vec3,
        wj: Vec3,
    }

    fn random_pair(rng: &mut ChaCha8Rng) -> Pair {
        let k = random_vec(rng, 1.0).normalize();
        let mut vi = random_vec(rng, 1.0);
        let vj = random_vec(rng, 1.0);
        // make it approach: k·(vi − vj) > 0
        let vn = k.dot(&(vi - vj));
        if vn < 0.0 {
            vi -= 2.0 * vn * k;
        }
        Pair { k, vi, vj, wi: random_vec(rng, 300.0), wj: random_vec(rng, 300.0) }
    }

    fn apply(law: &ContactLaw, p: &Pair) -> (Kick, Vec3, Vec3, Vec3, Vec3) {
        let v = contact_velocity(&p.k, &(p.vi - p.vj), &(p.wi + p.wj), SIGMA);
        let kick = law.kick(&p.k, &v, SIGMA, Partner::Sphere, false);
        (kick, p.vi + kick.dv_i, p.vj - kick.dv_i, p.wi + kick.dw, p.wj + kick.dw)
    }

    fn energy(v: &[Vec3], w: &[Vec3]) -> f64 {
        let inertia = 0.1 * M * SIGMA * SIGMA;
        v.iter().map(|v| 0.5 * M * v.norm_squared()).sum::<f64>()
            + w.iter().map(|w| 0.5 * inertia * w.norm_squared()).sum::<f64>()
    }

    #[test]
    fn pair_identities_hold_for_random_collisions() {
        let mut rng = ChaCha8Rng::seed_from_u64(7);
        let inertia = 0.1 * M * SIGMA * SIGMA;
        for case in 0..20_000 {
            let l = law(
                rng.gen_range(0.0..=1.0),
                [0.0, 0.123, 0.41, 1e9][case % 4],
                rng.gen_range(-1.0..=1.0),
                case % 3 == 0,
            );
            let p = random_pair(&mut rng);
            let (kick, vi, vj, wi, wj) = apply(&l, &p);
            let before = contact_velocity(&p.k, &(p.vi - p.vj), &(p.wi + p.wj), SIGMA);
            let after = contact_velocity(&p.k, &(vi - vj), &(wi + wj), SIGMA);
            let scale = before.norm();
            let (vn, vn_after) = (p.k.dot(&before), p.k.dot(&after));
            assert!((vn_after + kick.e * vn).abs() <= 1e-12 * scale, "k·V' = −e k·V");
            let (vt, vt_after) = (before - vn * p.k, after - vn_after * p.k);
            assert!((vt_after + kick.beta * vt).norm() <= 1e-12 * scale, "Vt' = −β Vt");
            assert!((vi + vj - p.vi - p.vj).norm() <= 1e-14 * scale, "linear momentum");
            // Angular momentum about the contact point c: for each sphere L = I ω + m (r − c) × v,
            // with r_i − c = −(σ/2)k and r_j − c = +(σ/2)k.
            let h = 0.5 * SIGMA * p.k;
            let l_about_c =
                |vi: Vec3, vj: Vec3, wi: Vec3, wj: Vec3| inertia * (wi + wj) + M * ((-h).cross(&vi) + h.cross(&vj));
            let l0 = l_about_c(p.vi, p.vj, p.wi, p.wj);
            let l1 = l_about_c(vi, vj, wi, wj);
            assert!((l1 - l0).norm() <= 1e-12 * (l0.norm() + M * SIGMA * scale), "angular momentum");
            let lost = energy(&[p.vi, p.vj], &[p.wi, p.wj]) - energy(&[vi, vj], &[wi, wj]);
            let e0 = energy(&[p.vi, p.vj], &[p.wi, p.wj]);
            assert!((lost - M * kick.loss_per_mass).abs() <= 1e-12 * e0, "closed-form energy loss");
            assert!((0.0..=1.0).contains(&kick.e));
            assert!(kick.beta >= -1.0 && kick.beta <= l.beta0.max(-1.0) + 1e-15);
        }
    }

    #[test]
    fn smooth_spheres_leave_spins_untouched() {
        let mut rng = ChaCha8Rng::seed_from_u64(8);
        for _ in 0..1000 {
            let p = random_pair(&mut rng);
            let (kick, ..) = apply(&law(0.7, 0.0, 0.0, true), &p);
            assert_eq!(kick.dw, Vec3::zeros());
            assert_eq!(kick.beta, -1.0);
            // only a normal impulse
            assert!(kick.dv_i.cross(&p.k).norm() <= 1e-15 * kick.dv_i.norm());
        }
    }

    #[test]
    fn zero_tangential_velocity_is_handled() {
        let k = Vec3::new(0.0, 0.0, 1.0);
        let v = Vec3::new(0.0, 0.0, 2.0);
        let kick = law(0.9, 0.41, 0.0, false).kick(&k, &v, SIGMA, Partner::Sphere, false);
        assert!(kick.dv_i.iter().all(|x| x.is_finite()));
        assert_eq!(kick.dw, Vec3::zeros());
        assert!((kick.dv_i.z + 0.95 * 2.0).abs() < 1e-15);
    }

    #[test]
    fn receding_contact_exchanges_nothing() {
        let k = Vec3::new(1.0, 0.0, 0.0);
        let kick = law(0.5, 0.3, 0.0, false).kick(&k, &Vec3::new(-1.0, 1.0, 0.0), SIGMA, Partner::Sphere, false);
        assert_eq!(kick.dv_i, Vec3::zeros());
        assert_eq!(kick.loss_per_mass, 0.0);
    }

    #[test]
    fn elastic_override_conserves_energy() {
        let mut rng = ChaCha8Rng::seed_from_u64(9);
        for _ in 0..1000 {
            let p = random_pair(&mut rng);
            let l = law(0.3, 0.5, 0.2, false);
            let v = contact_velocity(&p.k, &(p.vi - p.vj), &(p.wi + p.wj), SIGMA);
            let kick = l.kick(&p.k, &v, SIGMA, Partner::Sphere, true);
            let before = energy(&[p.vi, p.vj], &[p.wi, p.wj]);
            let after = energy(&[p.vi + kick.dv_i, p.vj - kick.dv_i], &[p.wi + kick.dw, p.wj + kick.dw]);
            assert!((before - after).abs() <= 1e-13 * before);
        }
    }

    #[test]
    fn fixed_partner_identities() {
        let mut rng = ChaCha8Rng::seed_from_u64(10);
        let inertia = 0.1 * M * SIGMA * SIGMA;
        for case in 0..5000 {
            let l = law(rng.gen_range(0.0..=1.0), [0.0, 0.2, 1e9][case % 3], rng.gen_range(-1.0..=1.0), case % 2 == 0);
            let p = random_pair(&mut rng);
            let uw = random_vec(&mut rng, 0.5); // plate velocity
            let v = contact_velocity(&p.k, &(p.vi - uw), &p.wi, SIGMA);
            let kick = l.kick(&p.k, &v, SIGMA, Partner::Fixed, false);
            let vn = p.k.dot(&v);
            if vn <= 0.0 {
                assert_eq!(kick.dv_i, Vec3::zeros(), "a receding contact gets no impulse");
                continue;
            }
            let (vi, wi) = (p.vi + kick.dv_i, p.wi + kick.dw);
            let after = contact_velocity(&p.k, &(vi - uw), &wi, SIGMA);
            assert!((p.k.dot(&after) + kick.e * vn).abs() <= 1e-12 * v.norm());
            let vt = v - vn * p.k;
            let vt_after = after - p.k.dot(&after) * p.k;
            assert!((vt_after + kick.beta * vt).norm() <= 1e-12 * v.norm());
            // energy in the plate frame falls by the closed form
            let e_rel = |v: Vec3, w: Vec3| 0.5 * M * (v - uw).norm_squared() + 0.5 * inertia * w.norm_squared();
            let lost = e_rel(p.vi, p.wi) - e_rel(vi, wi);
            assert!((lost - M * kick.loss_per_mass).abs() <= 1e-12 * e_rel(p.vi, p.wi));
        }
    }
}
