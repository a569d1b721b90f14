//! Job specs (DESIGN.md section 8): serde types with documented defaults, and
//! validation that names every bad field with its path, value and allowed range.

#![warn(missing_docs)]

use serde::{Deserialize, Serialize};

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
}

impl Default for ProfilesSpec {
    fn default() -> Self {
        ProfilesSpec { every_t_star: defaults::profiles_every(), bins: defaults::profiles_bins() }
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

/// Bounds on what one job writes, so that no spec can fill the memory or the disk:
/// stress bins, Q6 rows and profile snapshots of a sheared run, the rows of all its
/// profiles, and the samples of the energy series.
pub const MAX_STRESS_BINS: f64 = 5e5;
/// Q6 rows, and profile snapshots
pub const MAX_SNAPSHOTS: f64 = 1e5;
/// rows of all the profile snapshots together
pub const MAX_PROFILE_ROWS: f64 = 5e6;
/// layers of one profile
pub const MAX_PROFILE_BINS: u32 = 10_000;
/// samples of the energy and temperature series
pub const MAX_SAMPLES: f64 = 1e6;

/// One bad field: where, what it was, what it may be.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct FieldError {
    /// the field, e.g. `scene.solid_fraction`
    pub path: String,
    /// the value it had
    pub value: serde_json::Value,
    /// the range or kind of value it may have
    pub allowed: String,
}

impl std::fmt::Display for FieldError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{} = {}: allowed {}", self.path, self.value, self.allowed)
    }
}

/// A spec that is not well-formed JSON of the spec's shape.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
#[error("{path}: {message}")]
pub struct ParseError {
    /// the nearest field to where parsing stopped, or its line and column
    pub path: String,
    /// serde's message
    pub message: String,
}

impl JobSpec {
    /// Parses JSON text, naming the field path of the first problem.
    pub fn from_json(text: &str) -> Result<JobSpec, ParseError> {
        let de = &mut serde_json::Deserializer::from_str(text);
        let spec =
            serde_path_to_error::deserialize(&mut *de).map_err(|e| parse_error(&e.path().to_string(), e.inner()))?;
        // nothing may follow the spec
        de.end().map_err(|e| parse_error("", &e))?;
        Ok(spec)
    }
}

/// A parse error at the nearest field the parser had reached, or, where it had
/// reached none (the top level, or between fields), at its line and column.
fn parse_error(path: &str, inner: &serde_json::Error) -> ParseError {
    let known: Vec<&str> = path.split('.').take_while(|s| !s.is_empty() && *s != "?").collect();
    if !known.is_empty() {
        return ParseError { path: known.join("."), message: inner.to_string() };
    }
    // the position is the path: serde's message need not say it again
    let at = format!("line {} column {}", inner.line(), inner.column());
    let message = inner.to_string();
    let message = message.strip_suffix(&format!(" at {at}")).unwrap_or(&message).to_string();
    ParseError { path: at, message }
}

/// Limits of the installation, not of the physics (`serve --max-particles`,
/// `--max-job-seconds`).
#[derive(Clone, Copy, Debug)]
pub struct Capacity {
    /// the most particles a job may have
    pub max_particles: u64,
    /// the longest wall time a job may take: a spec may ask less, and one that names
    /// none gets this (none: no limit)
    pub max_job_seconds: Option<f64>,
}

impl Default for Capacity {
    fn default() -> Self {
        Capacity { max_particles: 2_000_000, max_job_seconds: None }
    }
}

/// The largest solid fraction a random start reaches (random close packing is 0.64).
pub const MAX_RANDOM_SOLID_FRACTION: f64 = 0.62;
/// The same for the couette gap, counting the hemispheres' volume in it (the
/// paper's cell: 0.5395 × (1 + 400/4296) = 0.589).
pub const MAX_RANDOM_SOLID_FRACTION_WITH_WALLS: f64 = 0.63;

struct Checker {
    errors: Vec<FieldError>,
}

/// `path` = `every` taken over a run of `length` must not make more than `most`
/// rows: the least `every` that it may be.
fn at_most(c: &mut Checker, path: &str, every: f64, length: Option<f64>, most: f64, what: &str) {
    if let Some(length) = length.filter(|l| l.is_finite() && every > 0.0 && l / every > most) {
        c.fail(
            path,
            every,
            format!("at least {:.3e}: a run of {length} would make more than {most:e} {what}", length / most),
        );
    }
}

impl Checker {
    fn fail(&mut self, path: &str, value: impl Serialize, allowed: impl Into<String>) {
        let value = serde_json::to_value(value).unwrap_or(serde_json::Value::Null);
        self.errors.push(FieldError { path: path.into(), value, allowed: allowed.into() });
    }

    /// lo < x ≤ hi (open at lo when `open_lo`), finite.
    fn range(&mut self, path: &str, x: f64, lo: f64, hi: f64, open_lo: bool) {
        let ok = x.is_finite() && if open_lo { x > lo } else { x >= lo } && x <= hi;
        if !ok {
            let bracket = if open_lo { "(" } else { "[" };
            // no upper bound but finiteness: say so, not 1.8e308 in full
            let allowed =
                if hi == f64::MAX { format!("{bracket}{lo}, ∞), finite") } else { format!("{bracket}{lo}, {hi}]") };
            self.fail(path, x, allowed);
        }
    }
}

impl JobSpec {
    /// The run's length in t*, where the spec fixes it.
    fn length_t_star(&self) -> Option<f64> {
        let gamma = self.scene.shear_rate;
        match self.run.until.unwrap_or(defaults::until(self.scene.sheared())) {
            Until::TStar(x) => Some(x),
            Until::T(t) if self.scene.kind != SceneKind::Box => Some(0.5 * t * gamma),
            _ => None,
        }
    }

    /// The observe fields: each in its range, and none that would make more rows than
    /// the bounds above over the run's length.
    fn check_observe(&self, c: &mut Checker) {
        let (s, o) = (&self.scene, &self.observe);
        let sheared = s.kind != SceneKind::Box;
        let t_star = self.length_t_star();
        c.range("observe.stress_bin_t_star", o.stress_bin_t_star, 0.0, 1e9, true);
        at_most(c, "observe.stress_bin_t_star", o.stress_bin_t_star, t_star, MAX_STRESS_BINS, "stress bins");
        c.range("observe.q6.every_t_star", o.q6.every_t_star, 0.0, 1e9, true);
        at_most(c, "observe.q6.every_t_star", o.q6.every_t_star, t_star, MAX_SNAPSHOTS, "Q6 rows");
        if o.q6.z_star.iter().any(|z| !z.is_finite()) || o.q6.z_star[0] >= o.q6.z_star[1] {
            c.fail("observe.q6.z_star", o.q6.z_star, "[low, high] with low < high");
        }
        // bonds are found through cells of the cutoff's size, three or more a side
        c.range("observe.q6.cutoff", o.q6.cutoff, 0.0, 2.0, true);
        c.range("observe.q6.solid_dot", o.q6.solid_dot, -1.0, 1.0, false);
        if o.q6.solid_connections == 0 || o.q6.solid_connections > 24 {
            c.fail("observe.q6.solid_connections", o.q6.solid_connections, "1 to 24");
        }
        c.range("observe.profiles.every_t_star", o.profiles.every_t_star, 0.0, 1e9, true);
        at_most(c, "observe.profiles.every_t_star", o.profiles.every_t_star, t_star, MAX_SNAPSHOTS, "profiles");
        if o.profiles.bins == 0 || o.profiles.bins > MAX_PROFILE_BINS {
            c.fail("observe.profiles.bins", o.profiles.bins, format!("1 to {MAX_PROFILE_BINS}"));
        } else {
            let every = o.profiles.every_t_star / o.profiles.bins as f64;
            let most = MAX_PROFILE_ROWS;
            if t_star.is_some_and(|t| o.profiles.every_t_star > 0.0 && t / every > most) {
                c.fail(
                    "observe.profiles.bins",
                    o.profiles.bins,
                    format!("fewer, or a longer every_t_star: the run would write more than {most:e} profile rows"),
                );
            }
        }
        if let Some(d) = o.transducer_diameter {
            if s.kind == SceneKind::Couette {
                c.range("observe.transducer_diameter", d, 0.0, 100.0, true);
            } else {
                c.fail("observe.transducer_diameter", d, "null (a transducer needs the plates of kind \"couette\")");
            }
        }
        if let Some(every) = o.snapshot_every_t_star {
            c.fail("observe.snapshot_every_t_star", every, "null: the field was removed (it never had an effect)");
        }
        let gamma = s.shear_rate;
        match o.sample_every {
            Some(Until::T(t)) => {
                c.range("observe.sample_every.t", t, 0.0, 1e12, true);
                let length = t_star.filter(|_| gamma > 0.0).map(|x| 2.0 * x / gamma).or(match self.run.until {
                    Some(Until::T(total)) => Some(total),
                    _ => None,
                });
                at_most(c, "observe.sample_every.t", t, length, MAX_SAMPLES, "samples");
            }
            Some(Until::TStar(t)) => {
                c.range("observe.sample_every.t_star", t, 0.0, 1e12, true);
                if !sheared || s.shear_rate == 0.0 {
                    c.fail("observe.sample_every.t_star", t, "only with a shear rate above 0");
                }
                at_most(c, "observe.sample_every.t_star", t, t_star, MAX_SAMPLES, "samples");
            }
            Some(Until::CollisionsPerParticle(x)) => {
                c.range("observe.sample_every.collisions_per_particle", x, 0.0, 1e9, true);
                let length = match self.run.until.unwrap_or(defaults::until(s.sheared())) {
                    Until::CollisionsPerParticle(total) => Some(total),
                    _ => None,
                };
                at_most(c, "observe.sample_every.collisions_per_particle", x, length, MAX_SAMPLES, "samples");
            }
            Some(Until::Events(n)) => c.fail("observe.sample_every.events", n, "t, t_star or collisions_per_particle"),
            None => {}
        }
    }

    /// Every problem of the spec at once (empty when it can run).
    pub fn validate(&self, capacity: Capacity) -> Result<(), Vec<FieldError>> {
        let mut c = Checker { errors: Vec::new() };
        let s = &self.scene;
        let sheared = s.kind != SceneKind::Box;
        if s.particles == 0 || s.particles > capacity.max_particles {
            c.fail("scene.particles", s.particles, format!("1 to {}", capacity.max_particles));
        }
        // from a nanometre: far below it a sphere's volume σ³ loses its digits (at
        // 1e-200 it is 0, and the box's size with it)
        c.range("scene.diameter", s.diameter, 1e-9, 10.0, false);
        c.range("scene.density", s.density, 0.0, 1e5, true);
        c.range("scene.temperature", s.temperature, 0.0, 1e6, true);
        match s.initial {
            InitialSpec::Random if s.kind == SceneKind::Couette => {
                let filled = s.gap_fill_fraction();
                if s.solid_fraction.is_nan() || s.solid_fraction <= 0.0 || filled > MAX_RANDOM_SOLID_FRACTION_WITH_WALLS
                {
                    c.fail(
                        "scene.solid_fraction",
                        s.solid_fraction,
                        format!(
                            "(0, {:.4}]: with the hemispheres the gap would be {filled:.3} full (at most {MAX_RANDOM_SOLID_FRACTION_WITH_WALLS} for a random start)",
                            MAX_RANDOM_SOLID_FRACTION_WITH_WALLS * s.solid_fraction / filled
                        ),
                    );
                }
            }
            InitialSpec::Random => {
                c.range("scene.solid_fraction", s.solid_fraction, 0.0, MAX_RANDOM_SOLID_FRACTION, true)
            }
            _ => c.range("scene.solid_fraction", s.solid_fraction, 0.0, 0.74, true),
        }
        if sheared {
            let lo_open = s.kind == SceneKind::Couette;
            c.range("scene.shear_rate", s.shear_rate, 0.0, 1e4, lo_open);
        }
        if s.kind != SceneKind::Couette {
            if s.gravity != 0.0 {
                c.fail("scene.gravity", s.gravity, "0 (gravity needs walls: use kind \"couette\")");
            }
            if s.load.is_some() {
                c.fail("scene.load", &s.load, "null (load control needs kind \"couette\")");
            }
        } else {
            c.range("scene.gap", s.gap, 0.0, 100.0, true);
            c.range("scene.gravity", s.gravity, 0.0, 1e3, false);
            c.range("scene.wall_jitter", s.wall_jitter, 0.0, 1.0, false);
            if let Some(n) = s.wall_spheres_per_side.filter(|n| *n == 0 || *n > 1000) {
                c.fail("scene.wall_spheres_per_side", n, "1 to 1000");
            }
            if let Some(load) = &s.load {
                c.range("scene.load.force", load.force, 0.0, 1e9, true);
                if let Some(m) = load.plate_mass {
                    c.range("scene.load.plate_mass", m, 0.0, 1e9, true);
                }
                if let Some(k) = load.spring {
                    c.range("scene.load.spring", k, 0.0, 1e15, false);
                }
                if let Some(update) = load.update_t_star {
                    c.range("scene.load.update_t_star", update, 0.0, 1.0, true);
                }
                if s.drive != Drive::Top {
                    c.fail("scene.drive", "both", "\"top\" with load control (the loaded top plate is the driven one)");
                }
            }
        }
        match &s.initial {
            InitialSpec::Random => {}
            InitialSpec::Layered { solid_z_star } => {
                if s.kind != SceneKind::Couette {
                    c.fail("scene.initial.kind", "layered", "\"random\" for box and lees_edwards");
                } else if solid_z_star.iter().any(|z| !z.is_finite()) || solid_z_star[0] >= solid_z_star[1] {
                    c.fail("scene.initial.solid_z_star", solid_z_star, "[low, high] with low < high");
                }
            }
            InitialSpec::Restart { job, path, perturb } => {
                if job.is_some() == path.is_some() {
                    c.fail("scene.initial", &s.initial, "a restart names exactly one of job (service) or path (CLI)");
                }
                if let Some(perturb) = *perturb {
                    c.range("scene.initial.perturb", perturb, 0.0, 1e-3, true);
                }
            }
        }
        let m = &self.material;
        c.range("material.restitution.e0", m.restitution.e0(), 0.0, 1.0, false);
        if let RestitutionSpec::VelocityDependent { v0: Some(v0), .. } = m.restitution {
            c.range("material.restitution.v0", v0, 0.0, 1e6, true);
        }
        c.range("material.friction", m.friction, 0.0, f64::MAX, false);
        c.range("material.beta0", m.beta0, -1.0, 1.0, false);
        if let Some(mu) = m.wall_friction {
            if s.kind == SceneKind::Couette {
                c.range("material.wall_friction", mu, 0.0, f64::MAX, false);
            } else {
                c.fail("material.wall_friction", mu, "null (only the plates of kind \"couette\" have walls)");
            }
        }
        c.range("material.youngs_modulus", m.youngs_modulus, 0.0, 1e13, true);
        c.range("material.poisson_ratio", m.poisson_ratio, -1.0, 0.5, false);
        if let Some(tc) = m.tc {
            c.range("material.tc", tc, 0.0, 1e6, false);
        }
        let r = &self.run;
        match r.until {
            Some(Until::T(t)) => c.range("run.until.t", t, 0.0, 1e12, true),
            Some(Until::TStar(t)) => {
                c.range("run.until.t_star", t, 0.0, 1e12, true);
                if !sheared || s.shear_rate == 0.0 {
                    c.fail("run.until.t_star", t, "only with a shear rate above 0 (use t or collisions_per_particle)");
                }
            }
            Some(Until::Events(n)) => {
                if n == 0 {
                    c.fail("run.until.events", n, "at least 1");
                }
            }
            Some(Until::CollisionsPerParticle(x)) => c.range("run.until.collisions_per_particle", x, 0.0, 1e9, true),
            None => {
                if s.kind == SceneKind::LeesEdwards && s.shear_rate == 0.0 {
                    c.fail(
                        "run.until",
                        serde_json::Value::Null,
                        "a value: the default t_star needs a shear rate above 0",
                    );
                }
            }
        }
        if r.max_events == Some(0) {
            c.fail("run.max_events", 0, "at least 1");
        }
        if let Some(w) = r.max_wall_seconds {
            c.range("run.max_wall_seconds", w, 0.0, 1e9, true);
            if let Some(limit) = capacity.max_job_seconds.filter(|&limit| w > limit) {
                c.fail("run.max_wall_seconds", w, format!("at most {limit} s: this server's --max-job-seconds"));
            }
        }
        c.range("run.overlap_tolerance", r.overlap_tolerance, 0.0, 0.5, true);
        if r.search == SearchSpec::Lists && s.kind == SceneKind::LeesEdwards {
            c.fail(
                "run.search",
                r.search,
                "auto or cells for lees_edwards: its images move, which lists cannot follow",
            );
        }
        if let Some(shell) = r.shell {
            if r.search == SearchSpec::Cells {
                c.fail("run.shell", shell, "null with search cells (a shell is the lists')");
            } else {
                c.range("run.shell", shell, 0.01, 2.0, false);
            }
        }
        self.check_observe(&mut c);
        if c.errors.is_empty() {
            Ok(())
        } else {
            Err(c.errors)
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn errors(observe: &str) -> Vec<FieldError> {
        let spec = JobSpec::from_json(&format!(r#"{{"scene": {{"kind": "couette"}}, "observe": {observe}}}"#)).unwrap();
        spec.validate(Capacity::default()).err().unwrap_or_default()
    }

    /// Observe fields that once took a worker down (a panic, a 34 GB allocation, a
    /// flood of rows) are refused with their path, each alone; the defaults pass.
    #[test]
    fn observe_fields_are_bounded() {
        assert!(errors("{}").is_empty());
        for (observe, path) in [
            (r#"{"profiles": {"bins": 0}}"#, "observe.profiles.bins"),
            (r#"{"profiles": {"bins": 4294967295}}"#, "observe.profiles.bins"),
            (r#"{"profiles": {"bins": 10000, "every_t_star": 0.1}}"#, "observe.profiles.bins"),
            (r#"{"profiles": {"every_t_star": 0}}"#, "observe.profiles.every_t_star"),
            (r#"{"stress_bin_t_star": 1e-300}"#, "observe.stress_bin_t_star"),
            (r#"{"stress_bin_t_star": 1e-7}"#, "observe.stress_bin_t_star"),
            (r#"{"q6": {"every_t_star": 0}}"#, "observe.q6.every_t_star"),
            (r#"{"q6": {"every_t_star": -1}}"#, "observe.q6.every_t_star"),
            (r#"{"q6": {"cutoff": 50}}"#, "observe.q6.cutoff"),
            (r#"{"q6": {"z_star": [0.2, 0.1]}}"#, "observe.q6.z_star"),
            (r#"{"sample_every": {"t": 1e-300}}"#, "observe.sample_every.t"),
            (r#"{"sample_every": {"t_star": 1e-9}}"#, "observe.sample_every.t_star"),
        ] {
            let e = errors(observe);
            assert_eq!(e.len(), 1, "{observe}: {e:?}");
            assert_eq!(e[0].path, path, "{observe}");
        }
        // the bound follows the run's length: fine bins over a short run are fine
        let short = JobSpec::from_json(
            r#"{"scene": {"kind": "couette"}, "run": {"until": {"t_star": 1}}, "observe": {"stress_bin_t_star": 1e-5}}"#,
        )
        .unwrap();
        assert!(short.validate(Capacity::default()).is_ok());
    }

    /// The load's default update interval keeps the plate's fall per interval at
    /// 10⁻³ σ: (W/M) Δt² = 10⁻³ σ for the paper's 400 N on its 0.36 kg of
    /// particles (Δt* = 1.2·10⁻⁴ at γ = 4 s⁻¹), and 0.002 for a light load.
    #[test]
    fn the_load_update_follows_from_the_load_over_the_plate_mass() {
        let mass = 4296.0 * 2500.0 * std::f64::consts::PI / 6.0 * 0.004f64.powi(3);
        let update = defaults::load_update_t_star(400.0, mass, 0.0, 0.004, 4.0);
        let dt = 2.0 * update / 4.0;
        assert!((400.0 / mass * dt * dt / 4e-6 - 1.0).abs() < 1e-12);
        assert!((update - 1.2e-4).abs() < 0.05e-4, "{update}");
        assert_eq!(defaults::load_update_t_star(0.1, mass, 0.0, 0.004, 4.0), 0.002);
        // the plate's weight counts: 0.1 N under gravity, (W/M + g) Δt² = 10⁻³ σ
        let heavy = defaults::load_update_t_star(0.1, mass, 9.81, 0.004, 4.0);
        let dt = 2.0 * heavy / 4.0;
        assert!(((0.1 / mass + 9.81) * dt * dt / 4e-6 - 1.0).abs() < 1e-12, "{heavy}");
    }

    /// A spec stored by an earlier version, with the removed field as null, still
    /// reads as the same spec; a value in it is refused by name.
    #[test]
    fn the_removed_snapshot_field_is_taken_only_as_null() {
        let old = JobSpec::from_json(r#"{"scene": {"kind": "box"}, "observe": {"snapshot_every_t_star": null}}"#);
        assert_eq!(old.unwrap(), JobSpec::from_json(r#"{"scene": {"kind": "box"}}"#).unwrap());
        let set = JobSpec::from_json(r#"{"scene": {"kind": "box"}, "observe": {"snapshot_every_t_star": 1}}"#).unwrap();
        let errors = set.validate(Capacity::default()).unwrap_err();
        assert_eq!(errors[0].path, "observe.snapshot_every_t_star");
        assert!(!serde_json::to_string(&set).unwrap().contains("snapshot"));
    }

    /// The search: lists only where images keep their places, a shell only for lists,
    /// and within its range; a stored spec without the fields reads as `auto`.
    #[test]
    fn the_search_and_its_shell_are_checked() {
        let paths = |scene: &str, run: &str| -> Vec<String> {
            let spec = JobSpec::from_json(&format!(r#"{{"scene": {{"kind": "{scene}"}}, "run": {run}}}"#)).unwrap();
            spec.validate(Capacity::default()).err().unwrap_or_default().into_iter().map(|e| e.path).collect()
        };
        assert!(paths("couette", r#"{"search": "lists", "shell": 0.4}"#).is_empty());
        assert!(paths("box", r#"{"search": "auto", "shell": 0.01}"#).is_empty());
        assert_eq!(paths("lees_edwards", r#"{"search": "lists", "until": {"t": 1}}"#), ["run.search"]);
        assert_eq!(paths("box", r#"{"search": "cells", "shell": 0.4}"#), ["run.shell"]);
        assert_eq!(paths("box", r#"{"shell": 0}"#), ["run.shell"]);
        assert_eq!(paths("box", r#"{"shell": 2.5}"#), ["run.shell"]);
        let old = JobSpec::from_json(r#"{"scene": {"kind": "box"}}"#).unwrap();
        assert_eq!((old.run.search, old.run.shell), (SearchSpec::Auto, None));
    }

    /// The plates' own μ: only where there are plates, μ ≥ 0 and finite (an
    /// infinite one is refused as it is read, by its path); a spec
    /// without it is written as before (no null field).
    #[test]
    fn the_wall_friction_is_checked() {
        let paths = |scene: &str, mu: &str| -> Vec<String> {
            let json = format!(r#"{{"scene": {{"kind": "{scene}"}}, "material": {{"wall_friction": {mu}}}}}"#);
            let spec = JobSpec::from_json(&json).unwrap();
            spec.validate(Capacity::default()).err().unwrap_or_default().into_iter().map(|e| e.path).collect()
        };
        assert!(paths("couette", "0.41").is_empty());
        assert!(paths("couette", "0").is_empty());
        assert_eq!(paths("couette", "-0.1"), ["material.wall_friction"]);
        let huge = r#"{"scene": {"kind": "couette"}, "material": {"wall_friction": 1e400}}"#;
        assert!(matches!(JobSpec::from_json(huge), Err(e) if e.to_string().contains("material.wall_friction")));
        assert_eq!(paths("box", "0.41"), ["material.wall_friction"]);
        let plain = JobSpec::from_json(r#"{"scene": {"kind": "couette"}}"#).unwrap();
        assert!(!serde_json::to_string(&plain).unwrap().contains("wall_friction"));
    }
}
