//! Observables computed as the run goes: collision statistics (virial, dissipation)
//! and instantaneous samples of the particle state; the modules hold the rest.

pub mod bond_order;
pub mod distribution;
pub mod free_times;
pub mod profiles;
pub mod progress;
pub mod spectrum;
pub mod wall_stress;
pub mod wavelet;

use nalgebra::Matrix3;

use crate::engine::{CollisionRecord, Observer, Particle, WallRecord};
use crate::physics::Vec3;

/// Sums over collisions since the last `reset`.
#[derive(Clone, Debug)]
pub struct CollisionStats {
    pub since: f64,
    /// Σ r_ij ⊗ Δp_i over collisions (the collisional virial), J·s.
    pub virial: Matrix3<f64>,
    pub collisions: u64,
    /// pair collisions of rough spheres that roll without slipping (β = β0)
    pub sticking: u64,
    /// Energy dissipated since the start of the run (never reset), J.
    pub dissipated_total: f64,
}

impl Default for CollisionStats {
    fn default() -> Self {
        CollisionStats { since: 0.0, virial: Matrix3::zeros(), collisions: 0, sticking: 0, dissipated_total: 0.0 }
    }
}

impl CollisionStats {
    /// Starts a new averaging window at time `t` (the dissipation total is kept).
    pub fn reset(&mut self, t: f64) {
        *self = CollisionStats { since: t, dissipated_total: self.dissipated_total, ..CollisionStats::default() };
    }
}

impl Observer for CollisionStats {
    #[inline]
    fn collision(&mut self, c: &CollisionRecord) {
        self.virial += c.r_ij * c.dp_i.transpose();
        self.collisions += 1;
        self.sticking += u64::from(c.sticks);
        self.dissipated_total += c.energy_loss;
    }

    #[inline]
    fn wall(&mut self, w: &WallRecord) {
        self.dissipated_total += w.energy_loss;
    }
}

/// The state at one instant, all particles at the same time.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Sample {
    pub t: f64,
    /// lab-frame kinetic energies and the potential energy m g Σ z, J
    pub translational: f64,
    pub rotational: f64,
    pub potential: f64,
    /// T_tr = m⟨|c|²⟩/3 with c the velocity less the streaming velocity and the
    /// centre-of-mass drift; T_rot = I⟨|ω|²⟩/3; J
    pub t_translational: f64,
    pub t_rotational: f64,
    /// Σ m c ⊗ c, J
    pub kinetic_tensor: Matrix3<f64>,
    /// total momentum, kg m/s
    pub momentum: Vec3,
}

/// Constants of the particles and the field, for sampling.
#[derive(Clone, Copy, Debug)]
pub struct Body {
    pub mass: f64,
    pub inertia: f64,
    /// acceleration along −z
    pub gravity: f64,
}

/// Samples particles that are all at time `t`.
pub fn sample(t: f64, particles: &[Particle], spins: &[Vec3], body: Body, streaming: impl Fn(f64) -> Vec3) -> Sample {
    let Body { mass, inertia, gravity } = body;
    let n = particles.len().max(1) as f64;
    let momentum = mass * particles.iter().map(|p| p.v).sum::<Vec3>();
    let peculiar: Vec<Vec3> = particles.iter().map(|p| p.v - streaming(p.r.z)).collect();
    let drift = peculiar.iter().sum::<Vec3>() / n;
    let mut kinetic_tensor = Matrix3::zeros();
    for c in &peculiar {
        let c = c - drift;
        kinetic_tensor += mass * c * c.transpose();
    }
    let translational = 0.5 * mass * particles.iter().map(|p| p.v.norm_squared()).sum::<f64>();
    let spin2 = spins.iter().map(|w| w.norm_squared()).sum::<f64>();
    Sample {
        t,
        translational,
        rotational: 0.5 * inertia * spin2,
        potential: mass * gravity * particles.iter().map(|p| p.r.z).sum::<f64>(),
        t_translational: kinetic_tensor.trace() / (3.0 * n),
        t_rotational: inertia * spin2 / (3.0 * n),
        kinetic_tensor,
        momentum,
    }
}
