//! Job specs (DESIGN.md section 8): serde types with documented defaults, and
//! validation that names every bad field with its path, value and allowed range.

#![warn(missing_docs)]

use serde::{Deserialize, Serialize};

mod validate;

pub use validate::{
    Capacity, FieldError, ParseError, MAX_PROFILE_BINS, MAX_PROFILE_ROWS, MAX_RANDOM_SOLID_FRACTION,
    MAX_RANDOM_SOLID_FRACTION_WITH_WALLS, MAX_SAMPLES, MAX_SNAPSHOTS, MAX_STREAMED_POSITIONS, MAX_STRESS_BINS,
};

/// A job: what to simulate, with what material, for how long, and what to measure.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct JobSpec {
    /// a label, kept in the summary
    #[serde(default)]
    pub name: Option<String>,
    /// the cell, its particles and how it is driven
    pub scene: SceneSpec,
    /// the contact law
    #[serde(default)]
    pub material: MaterialSpec,
    /// the stop, the seed and the limits
    #[serde(default)]
    pub run: RunSpec,
    /// what is measured, and how often
    #[serde(default)]
    pub observe: ObserveSpec,
}

/// The geometry of a scene.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum SceneKind {
    /// the paper's cell: periodic in x and y, between two plates of hemispheres
    Couette,
    /// a periodic cube, no shear
    Box,
    /// a periodic cube sheared by Lees–Edwards images
    LeesEdwards,
}

/// Which plates of a Couette cell move.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Drive {
    /// the plates at ±U, γ = 2U/Lz (the paper's)
    #[default]
    Both,
    /// the top plate at U over a bottom at rest, γ = U/Lz
    Top,
}

/// `scene`: the cell, its particles and how it is driven.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SceneSpec {
    /// the geometry
    pub kind: SceneKind,
    /// number of particles (the paper's 4296)
    #[serde(default = "defaults::particles")]
    pub particles: u64,
    /// sphere diameter σ, m
    #[serde(default = "defaults::diameter")]
    pub diameter: f64,
    /// material density, kg/m³
    #[serde(default = "defaults::density")]
    pub density: f64,
    /// particle volume over the box volume (couette: over the volume between the
    /// plates' hemisphere centres, Lx² × gap)
    #[serde(default = "defaults::solid_fraction")]
    pub solid_fraction: f64,
    /// couette: distance between the plates' hemisphere centres, m
    #[serde(default = "defaults::gap")]
    pub gap: f64,
    /// couette: hemispheres along each side of a plate
    /// default: as many as fit along the plate without overlapping, Lx/σ rounded
    /// down (the paper's 20 in its cell); `SceneSpec::wall_spheres_per_side`
    #[serde(default)]
    pub wall_spheres_per_side: Option<u32>,
    /// couette: the largest shift of a hemisphere from its site in the square array,
    /// in x and in y, as a fraction of the spacing (±jitter/2); within it the shifts
    /// are as large as the room between hemispheres that may not overlap allows
    #[serde(default = "defaults::wall_jitter")]
    pub wall_jitter: f64,
    /// γ, 1/s (not for `box`)
    #[serde(default = "defaults::shear_rate")]
    pub shear_rate: f64,
    /// couette: which plates move
    #[serde(default)]
    pub drive: Drive,
    /// couette: acceleration along −z, m/s²
    #[serde(default)]
    pub gravity: f64,
    /// couette: a constant load on the top plate instead of a fixed gap
    #[serde(default)]
    pub load: Option<LoadSpec>,
    /// initial velocity variance per component, m²/s²
    #[serde(default = "defaults::temperature")]
    pub temperature: f64,
    /// how the particles start
    #[serde(default)]
    pub initial: InitialSpec,
}

impl SceneSpec {
    /// couette: the plates' side Lx = Ly, m, from the particles' volume over the gap.
    pub fn plate_length(&self) -> f64 {
        (self.particles as f64 * crate::physics::kinetic::sphere_volume(self.diameter)
            / (self.solid_fraction * self.gap))
            .sqrt()
    }

    /// couette: hemispheres along each side of a plate, as given or by default as
    /// many as fit without overlapping (at least 1).
    pub fn wall_spheres_per_side(&self) -> u32 {
        self.wall_spheres_per_side.unwrap_or_else(|| {
            let fit = (self.plate_length() / self.diameter).floor();
            if fit.is_finite() {
                fit.clamp(1.0, 1000.0) as u32
            } else {
                1
            }
        })
    }

    /// Whether the scene is sheared (and t* = tγ/2 has a meaning).
    pub fn sheared(&self) -> bool {
        self.kind != SceneKind::Box && self.shear_rate > 0.0
    }

    /// couette: the fraction of the gap that the particles and the hemispheres fill,
    /// φ (1 + n_w²/N): half of each of the 2 n_w² hemispheres lies in the gap.
    pub fn gap_fill_fraction(&self) -> f64 {
        self.solid_fraction * (1.0 + (self.wall_spheres_per_side() as f64).powi(2) / self.particles.max(1) as f64)
    }
}

/// `scene.load`: the top plate pressed onto the particles by a constant force,
/// moving in z as the bed dilates (the paper's section 3.3).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LoadSpec {
    /// N, pressing the top plate onto the particles
    pub force: f64,
    /// kg; default: the mass of the particles
    #[serde(default)]
    pub plate_mass: Option<f64>,
    /// N/m; default: M (πγ)², a spring period of one unit of t*
    #[serde(default)]
    pub spring: Option<f64>,
    /// t* between plate updates; default: `defaults::load_update_t_star`, which
    /// follows from the load over the plate's mass
    #[serde(default)]
    pub update_t_star: Option<f64>,
}

/// `scene.initial`: how the particles start.
#[derive(Clone, Debug, PartialEq, Default, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum InitialSpec {
    /// a random packing
    #[default]
    Random,
    /// couette: an fcc crystal between two heights, random fluid beside it
    Layered {
        /// the crystal's range of Z* = z/Lx from mid-gap
        solid_z_star: [f64; 2],
    },
    /// the final state of an earlier run
    Restart {
        /// service: a finished job of this server
        #[serde(default)]
        job: Option<String>,
        /// CLI: a `final_state.xyz`, relative to the spec's folder
        #[serde(default)]
        path: Option<String>,
        /// replicas of one state: every velocity and spin component is multiplied
        /// by 1 + perturb·ξ, ξ uniform in [−1, 1] drawn from `run.seed`, so that runs
        /// with other seeds part (none: the state exactly as stored)
        #[serde(default, skip_serializing_if = "Option::is_none")]
        perturb: Option<f64>,
    },
}

/// The normal restitution of `material.restitution` (paper eq. 2), as a spec
/// gives it: `v0` may be left to the scene.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "model", rename_all = "snake_case", deny_unknown_fields)]
pub enum RestitutionSpec {
    /// e = e0 for every impact.
    Constant {
        /// the coefficient, in [0, 1]
        e0: f64,
    },
    /// e(Vn) = 1 − (1 − e0)(Vn/V0)^(1/5), clamped to [0, 1].
    VelocityDependent {
        /// the coefficient at Vn = V0, in [0, 1]
        e0: f64,
        /// m/s; default: half the plate speed difference of a sheared scene (U for
        /// the Couette cell), the thermal speed of a box
        #[serde(default)]
        v0: Option<f64>,
    },
}

impl RestitutionSpec {
    /// The coefficient e0 of either model.
    pub fn e0(&self) -> f64 {
        match *self {
            RestitutionSpec::Constant { e0 } | RestitutionSpec::VelocityDependent { e0, .. } => e0,
        }
    }
}

/// `material`: the contact law (paper eqs. 2–6).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MaterialSpec {
    /// the normal restitution
    #[serde(default = "defaults::restitution")]
    pub restitution: RestitutionSpec,
    /// Coulomb friction μ ≥ 0; 0 is a smooth sphere, whose spin plays no part
    #[serde(default)]
    pub friction: f64,
    /// the largest tangential restitution β0, in [−1, 1]
    #[serde(default)]
    pub beta0: f64,
    /// couette: μ of a sphere's contact with a plate (its hemispheres and the plane
    /// beneath), which the paper does not give; none: `friction`, one material
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub wall_friction: Option<f64>,
    /// the TC model's duration t_c, s: a collision within t_c of a particle's last
    /// is elastic (Luding and McNamara), none by default
    #[serde(default)]
    pub tc: Option<f64>,
    /// Young's modulus, Pa, for the Hertz contact duration only (glass)
    #[serde(default = "defaults::youngs_modulus")]
    pub youngs_modulus: f64,
    /// Poisson's ratio, for the Hertz contact duration only
    #[serde(default = "defaults::poisson_ratio")]
    pub poisson_ratio: f64,
}

impl Default for MaterialSpec {
    fn default() -> Self {
        MaterialSpec {
            restitution: defaults::restitution(),
            friction: 0.0,
            beta0: 0.0,
            wall_friction: None,
            tc: None,
            youngs_modulus: defaults::youngs_modulus(),
            poisson_ratio: defaults::poisson_ratio(),
        }
    }
}

/// When a run ends, or how often something happens.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case", deny_unknown_fields)]
pub enum Until {
    /// simulated seconds
    T(f64),
    /// t* = tγ/2 (sheared scenes)
    TStar(f64),
    /// executed events
    Events(u64),
    /// collisions per particle (2 per pair collision)
    CollisionsPerParticle(f64),
}

/// `run`: the stop, the seed and the limits.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RunSpec {
    /// when the run ends; default: `defaults::until`
    #[serde(default)]
    pub until: Option<Until>,
    /// the random start's seed: the same spec and seed give the same bits
    #[serde(default = "defaults::seed")]
    pub seed: u64,
    /// a run that executes more events fails
    #[serde(default)]
    pub max_events: Option<u64>,
    /// a run that takes longer fails, or is failed as `stalled` once it cannot make
    /// it; default: the server's `--max-job-seconds`
    #[serde(default)]
    pub max_wall_seconds: Option<f64>,
    /// largest overlap at a collision, relative to σ, before the run fails
    #[serde(default = "defaults::overlap_tolerance")]
    pub overlap_tolerance: f64,
    /// how predictions find their candidates
    #[serde(default)]
    pub search: SearchSpec,
    /// the neighbour lists' shell width s in σ; default: the fastest measured at the
    /// scene's solid fraction
    #[serde(default)]
    pub shell: Option<f64>,
}

/// `run.search`: where a prediction looks for the particles it may meet.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum SearchSpec {
    /// neighbour lists where they were measured faster (solid fraction 0.43 and up,
    /// in a box that holds their wider cells), the cells otherwise
    #[default]
    Auto,
    /// the 27 cells around the particle's own
    Cells,
    /// neighbour lists (box and couette: Lees–Edwards images move)
    Lists,
}

impl Default for RunSpec {
    fn default() -> Self {
        RunSpec {
            until: None,
            seed: defaults::seed(),
            max_events: None,
            max_wall_seconds: None,
            overlap_tolerance: defaults::overlap_tolerance(),
            search: SearchSpec::Auto,
            shell: None,
        }
    }
}

/// `observe`: what is measured, and how often.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ObserveSpec {
    /// couette: the width in t* of the bins of the plates' normal stress
    #[serde(default = "defaults::stress_bin_t_star")]
    pub stress_bin_t_star: f64,
    /// interval of the energy and temperature series; default:
    /// `defaults::sample_every`
    #[serde(default)]
    pub sample_every: Option<Until>,
    /// couette: the bond order Q6 in a slab of the gap
    #[serde(default)]
    pub q6: Q6Spec,
    /// couette: the layer profiles
    #[serde(default)]
    pub profiles: ProfilesSpec,
    /// removed (it never had an effect): only null is taken, as specs stored by
    /// earlier versions hold it
    #[serde(default, skip_serializing)]
    pub snapshot_every_t_star: Option<f64>,
    /// couette: diameter of a stress transducer at the centre of each plate, m. It
    /// moves with its plate and takes the impulses on the hemispheres whose centres
    /// lie on it (`stress_transducer.csv`, `summary.transducer`).
    #[serde(default)]
    pub transducer_diameter: Option<f64>,
}

impl Default for ObserveSpec {
    fn default() -> Self {
        ObserveSpec {
            stress_bin_t_star: defaults::stress_bin_t_star(),
            sample_every: None,
            q6: Q6Spec::default(),
            profiles: ProfilesSpec::default(),
            snapshot_every_t_star: None,
            transducer_diameter: None,
        }
    }
}

/// `observe.q6`: Q6 of the bonds whose midpoints lie in a slab of the gap.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Q6Spec {
    /// interval in t*
    #[serde(default = "defaults::q6_every")]
    pub every_t_star: f64,
    /// the slab, as a range of Z* = z/Lx from mid-gap
    #[serde(default = "defaults::q6_z_star")]
    pub z_star: [f64; 2],
    /// bond cutoff in units of σ
    #[serde(default = "defaults::q6_cutoff")]
    pub cutoff: f64,
    /// solid-like particles (ten Wolde–Frenkel): neighbours are connected when
    /// their normalised q6 vectors' dot product exceeds this
    #[serde(default = "defaults::solid_dot")]
    pub solid_dot: f64,
    /// … and a particle with at least this many connected neighbours is solid-like
    #[serde(default = "defaults::solid_connections")]
    pub solid_connections: u32,
}

impl Default for Q6Spec {
    fn default() -> Self {
        Q6Spec {
            every_t_star: defaults::q6_every(),
            z_star: defaults::q6_z_star(),
            cutoff: defaults::q6_cutoff(),
            solid_dot: defaults::solid_dot(),
            solid_connections: defaults::solid_connections(),
        }
    }
}

/// `observe.profiles`: solid fraction, velocity, temperature and Q6 by layer.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ProfilesSpec {
    /// interval in t*
    #[serde(default = "defaults::profiles_every")]
    pub every_t_star: f64,
    /// layers across the gap
    #[serde(default = "defaults::profiles_bins")]
    pub bins: u32,
    /// the most sphere centres streamed at each profile time (every k-th sphere),
    /// for a live Y–Z projection; none: no positions are streamed
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub positions: Option<u32>,
}

impl Default for ProfilesSpec {
    fn default() -> Self {
        ProfilesSpec { every_t_star: defaults::profiles_every(), bins: defaults::profiles_bins(), positions: None }
    }
}

/// Every default of a spec, in one place (the serde defaults, and those that depend
/// on the scene, which `scene` resolves).
pub mod defaults {
    use super::{RestitutionSpec, Until};

    /// `run.until`: t* = 150 for a sheared scene, 100 collisions per particle for a
    /// box (or a Lees–Edwards box at rest).
    pub fn until(sheared: bool) -> Until {
        if sheared {
            Until::TStar(150.0)
        } else {
            Until::CollisionsPerParticle(100.0)
        }
    }
    /// `observe.sample_every`: every 0.05 t*, or every half collision per particle
    /// (a cooling gas slows down: samples fixed in time would outnumber its
    /// collisions).
    pub fn sample_every(sheared: bool) -> Until {
        if sheared {
            Until::TStar(0.05)
        } else {
            Until::CollisionsPerParticle(0.5)
        }
    }
    /// the paper's cell holds 4296 spheres
    pub fn particles() -> u64 {
        4296
    }
    /// 4 mm, the paper's
    pub fn diameter() -> f64 {
        0.004
    }
    /// glass, kg/m³
    pub fn density() -> f64 {
        2500.0
    }
    /// the paper's cell: with its 4296 spheres, 41 mm gap and 20 × 20 hemispheres,
    /// Lx = 80.68 mm, the paper's interior fraction 0.568 and nominal 0.598
    /// (`scene::Derived`); its "0.568" over the whole gap would make Lx = 78.6 mm and
    /// plates whose hemispheres overlap
    pub fn solid_fraction() -> f64 {
        0.5395
    }
    /// the paper's 41 mm (about 10 σ)
    pub fn gap() -> f64 {
        0.041
    }
    /// a quarter of the lattice spacing
    pub fn wall_jitter() -> f64 {
        0.25
    }
    /// 4 /s
    pub fn shear_rate() -> f64 {
        4.0
    }
    /// a cold start, m²/s²
    pub fn temperature() -> f64 {
        1e-4
    }
    /// velocity-dependent with e0 = 0.84 (the paper's glass), V0 from the scene
    pub fn restitution() -> RestitutionSpec {
        RestitutionSpec::VelocityDependent { e0: 0.84, v0: None }
    }
    /// 1
    pub fn seed() -> u64 {
        1
    }
    /// The plate's updates: every 0.002 t*, or more often where the load would move
    /// the plate more than 10⁻³ σ in one interval, (W + Mg)/M Δt² ≤ 10⁻³ σ: within an
    /// interval the plate's velocity is held while the particles' impulses wait for
    /// its end, so a plate that falls further than the gaps between the particles in
    /// one interval crushes them (the paper's 400 N on 0.36 kg: Δt* = 1.2·10⁻⁴, where
    /// 0.002 failed in t* = 0.006 with `plate_out_of_range`).
    pub fn load_update_t_star(force: f64, mass: f64, gravity: f64, sigma: f64, shear_rate: f64) -> f64 {
        let push = force / mass + gravity;
        let interval = (1e-3 * sigma / push).sqrt();
        (0.5 * shear_rate * interval).min(0.002)
    }
    /// glass, 63 GPa
    pub fn youngs_modulus() -> f64 {
        63e9
    }
    /// glass, 0.23
    pub fn poisson_ratio() -> f64 {
        0.23
    }
    /// 10⁻⁶ σ
    pub fn overlap_tolerance() -> f64 {
        1e-6
    }
    /// 0.05 t*
    pub fn stress_bin_t_star() -> f64 {
        0.05
    }
    /// every unit of t*
    pub fn q6_every() -> f64 {
        1.0
    }
    /// the paper's slab 0.01 ≤ Z* ≤ 0.2
    pub fn q6_z_star() -> [f64; 2] {
        [0.01, 0.2]
    }
    /// bonds shorter than 1.2 σ
    pub fn q6_cutoff() -> f64 {
        1.2
    }
    /// 0.9: stricter than Auer and Frenkel's 0.7 for hard spheres, under which the
    /// sheared quasi-fluid of the Couette cell (hexagonal layers sliding over each
    /// other) is half solid-like; under 0.9 it is under a fifth and the shear-grown
    /// crystal above nine tenths (docs/paper), while fcc and hcp shaken by ±0.06 σ
    /// stay solid-like throughout (`observe::bond_order` tests)
    pub fn solid_dot() -> f64 {
        0.9
    }
    /// 7 of the 12 neighbours of a close packing (ten Wolde, Ruiz-Montero and Frenkel)
    pub fn solid_connections() -> u32 {
        7
    }
    /// every 5 t*
    pub fn profiles_every() -> f64 {
        5.0
    }
    /// 40 layers
    pub fn profiles_bins() -> u32 {
        40
    }
}
