//! From a spec to an initial state: box sizes, particle constants, contact law,
//! limits and stop, positions, velocities and spins.

pub mod init;

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use serde::Serialize;

use crate::engine::boundary::{Boundary, LeesEdwards, Periodic};
use crate::engine::walls::{Couette, LoadedPlate};
use crate::engine::{Limits, Spheres, Stop};
use crate::physics::restitution::{ContactLaw, Restitution};
use crate::physics::{Vec3, K_SOLID_SPHERE};
use crate::spec::{
    Capacity, Drive, FieldError, InitialSpec, JobSpec, SceneKind, Until, MAX_RANDOM_SOLID_FRACTION_WITH_WALLS,
};
use init::PackingError;

/// Boundary conditions of a scene.
#[derive(Clone, Debug)]
pub enum Geometry {
    Periodic {
        lengths: [f64; 3],
    },
    LeesEdwards {
        lengths: [f64; 3],
        shear_rate: f64,
    },
    /// box coordinates z ∈ [0, Lz]; gravity in m/s² along −z
    Couette {
        walls: Box<Couette>,
        gravity: f64,
    },
}

/// What `granflow validate` prints and `summary.json` keeps under `scene`.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Derived {
    pub kind: SceneKind,
    pub particles: u64,
    /// m
    pub lx: f64,
    pub ly: f64,
    pub lz: f64,
    /// m/s: the speed of the image box above (Lees–Edwards), 0 for a box
    pub plate_speed: f64,
    /// m
    pub diameter: f64,
    /// kg
    pub particle_mass: f64,
    pub solid_fraction: f64,
    /// 1/m³
    pub number_density: f64,
    /// initial T_tr = m × velocity variance, J
    pub temperature: f64,
    /// Enskog collision rate per particle at the initial temperature, 1/s
    pub enskog_collision_rate: f64,
    /// V0 of the velocity-dependent restitution after defaults, m/s
    pub restitution_v0: Option<f64>,
    /// shear rate used for t* = tγ/2, 1/s (0 for a box)
    pub shear_rate: f64,
    /// couette: hemispheres per plate and the closest pair of them, m
    pub wall_spheres: Option<usize>,
    /// couette: interior particles and hemispheres over the gap volume
    pub nominal_solid_fraction: Option<f64>,
    pub wall_min_distance: Option<f64>,
}

impl Derived {
    /// t* = tγ/2 of a simulated time.
    pub fn t_star(&self, t: f64) -> f64 {
        0.5 * t * self.shear_rate
    }
}

#[derive(Debug, thiserror::Error)]
pub enum SceneError {
    #[error("invalid spec: {}", .0.iter().map(|e| e.to_string()).collect::<Vec<_>>().join("; "))]
    Invalid(Vec<FieldError>),
    #[error(transparent)]
    Packing(#[from] PackingError),
}

/// A particle state as stored in `final_state.xyz`, and what a restart starts from.
#[derive(Clone, Debug, PartialEq, Default)]
pub struct Snapshot {
    pub lengths: [f64; 3],
    /// couette: z from mid-gap (the paper's axis)
    pub positions: Vec<Vec3>,
    pub velocities: Vec<Vec3>,
    pub spins: Vec<Vec3>,
    /// couette: each wall hemisphere's centre and velocity
    pub walls: Vec<(Vec3, Vec3)>,
}

/// Everything the engine starts from.
#[derive(Clone, Debug)]
pub struct Scene {
    pub derived: Derived,
    pub geometry: Geometry,
    pub positions: Vec<Vec3>,
    pub velocities: Vec<Vec3>,
    pub spins: Vec<Vec3>,
    pub law: ContactLaw,
    pub spheres: Spheres,
    pub limits: Limits,
    pub stop: Stop,
    /// when the energy and temperature series are sampled
    pub sampling: Sampling,
}

/// Sampling in simulated time, or in collisions (a cooling gas slows down: samples
/// fixed in time would outnumber its collisions).
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Sampling {
    /// every this many seconds
    Time(f64),
    /// every this many pair collisions
    Collisions(u64),
}

/// Largest load a Couette run takes, as P* = (W/A)/(ρ σ² γ²): far beyond it the plate
/// drives the particles so fast that contact times lose their precision and the
/// run ends in overlaps (measured at P* = 7e15 and 4e17).
pub const MAX_LOAD_P_STAR: f64 = 1e7;

/// Carnahan–Starling contact value g(σ) = (1 − φ/2)/(1 − φ)³.
pub fn contact_value(phi: f64) -> f64 {
    (1.0 - 0.5 * phi) / (1.0 - phi).powi(3)
}

/// Enskog collision rate per particle ω_E = 4 n σ² g sqrt(πT/m).
pub fn enskog_rate(number_density: f64, sigma: f64, phi: f64, temperature: f64, mass: f64) -> f64 {
    4.0 * number_density * sigma * sigma * contact_value(phi) * (std::f64::consts::PI * temperature / mass).sqrt()
}

/// Sizes and constants of the scene, without building it.
pub fn derive(spec: &JobSpec, capacity: Capacity) -> Result<Derived, Vec<FieldError>> {
    spec.validate(capacity)?;
    let s = &spec.scene;
    let n = s.particles as f64;
    let sigma = s.diameter;
    let couette = s.kind == SceneKind::Couette;
    let particle_volume = std::f64::consts::PI * sigma.powi(3) / 6.0;
    let volume = n * particle_volume / s.solid_fraction;
    // couette: Lx = Ly from the interior volume over the gap; else a cube
    let (l, lz) = if couette { ((volume / s.gap).sqrt(), s.gap) } else { (volume.cbrt(), volume.cbrt()) };
    // the cell lists' least cells per axis (with 1 % to spare for the packing's
    // inflated spheres): a smaller box could miss collisions
    let cells = match s.kind {
        SceneKind::Box => Periodic::MIN_CELLS,
        SceneKind::LeesEdwards => LeesEdwards::MIN_CELLS,
        SceneKind::Couette => Couette::MIN_CELLS,
    };
    let least = |cells: usize| 1.01 * cells as f64 * sigma;
    if couette && lz < least(cells[2]) {
        return Err(vec![FieldError {
            path: "scene.gap".into(),
            value: s.gap.into(),
            allowed: format!("at least {} ({} diameters)", least(cells[2]), cells[2]),
        }]);
    }
    let lateral = least(cells[0].max(cells[1]).max(if couette { 0 } else { cells[2] }));
    if l < lateral {
        let box_volume = if couette { lateral * lateral * s.gap } else { lateral.powi(3) };
        let needed = (box_volume * s.solid_fraction / particle_volume).ceil() as u64;
        let across = lateral / sigma;
        return Err(vec![FieldError {
            path: "scene.particles".into(),
            value: s.particles.into(),
            allowed: format!(
                "at least {needed} at solid fraction {} (the box must be {across:.2} diameters wide)",
                s.solid_fraction
            ),
        }]);
    }
    if let (true, Some(load)) = (couette, &s.load) {
        let p_star_force = l * l * s.density * sigma * sigma * s.shear_rate.powi(2);
        if load.force > MAX_LOAD_P_STAR * p_star_force {
            return Err(vec![FieldError {
                path: "scene.load.force".into(),
                value: load.force.into(),
                allowed: format!(
                    "(0, {:.4e}] N for this cell: W/A at most P* = {MAX_LOAD_P_STAR:e} ρσ²γ² (fig. 12's 400 N is \
                     P* ≈ 1e5, where the bed is already pressed into contact)",
                    MAX_LOAD_P_STAR * p_star_force
                ),
            }]);
        }
    }
    if let InitialSpec::Layered { solid_z_star } = &s.initial {
        let z = solid_z_star.map(|zs| zs * l + 0.5 * lz);
        let (lo, hi) = (1.01 * sigma, lz - 1.01 * sigma);
        let slab = fcc_slab(l, sigma, z[0], z[1]);
        let sites = slab.sites.len();
        let allowed = |what: &str| FieldError {
            path: "scene.initial.solid_z_star".into(),
            value: serde_json::json!(solid_z_star),
            allowed: what.to_string(),
        };
        if z[0] < lo || z[1] > hi {
            return Err(vec![allowed(&format!(
                "a range within [{:.4}, {:.4}] (a diameter clear of the plates)",
                (lo - 0.5 * lz) / l,
                (hi - 0.5 * lz) / l
            ))]);
        }
        if sites as u64 > s.particles {
            return Err(vec![allowed(&format!(
                "a thinner slab: it holds {sites} sites, more than the {} particles",
                s.particles
            ))]);
        }
        // the fluid and the hemispheres beside it (half of each in the gap) must fit
        // at random in the regions beside the crystal that can hold a sphere
        let sphere = std::f64::consts::PI * sigma.powi(3) / 6.0;
        let regions = slab.fluid_regions(lz, sigma);
        let hemispheres = regions.len() as f64 * 0.5 * (s.wall_spheres_per_side as f64).powi(2) * sphere;
        let room = l * l * regions.iter().map(|r| r.height).sum::<f64>();
        let fluid = ((s.particles - sites as u64) as f64 * sphere + hemispheres) / room;
        if fluid > MAX_RANDOM_SOLID_FRACTION_WITH_WALLS {
            let heights: Vec<String> = regions.iter().map(|r| format!("{:.1} mm", 1e3 * r.height)).collect();
            return Err(vec![FieldError {
                path: "scene.solid_fraction".into(),
                value: s.solid_fraction.into(),
                allowed: format!(
                    "less: beside the crystal ({sites} sites, {:.1} mm of the gap) the {} other spheres and the hemispheres would fill {fluid:.3} of the {} of gap that can hold them (a random fluid fills at most {MAX_RANDOM_SOLID_FRACTION_WITH_WALLS})",
                    1e3 * (slab.top() - slab.bottom() + slab.spacing),
                    s.particles - sites as u64,
                    if heights.is_empty() { "none".to_string() } else { heights.join(" + ") }
                ),
            }]);
        }
    }
    let mass = s.density * std::f64::consts::PI * sigma.powi(3) / 6.0;
    let shear_rate = if s.kind == SceneKind::Box { 0.0 } else { s.shear_rate };
    // couette: γ = 2U/Lz (both plates at ±U) or U/Lz (top only)
    let plate_speed = match (s.kind, s.drive) {
        (SceneKind::Couette, Drive::Both) => 0.5 * shear_rate * lz,
        (SceneKind::Couette, Drive::Top) => shear_rate * lz,
        _ => shear_rate * l,
    };
    let temperature = mass * s.temperature;
    let number_density = n / volume;
    let restitution_v0 = match spec.material.restitution {
        Restitution::VelocityDependent { v0, .. } => {
            let scale = if couette { 2.0 * plate_speed } else { plate_speed };
            Some(v0.unwrap_or(default_v0(scale, s.temperature)))
        }
        Restitution::Constant { .. } => None,
    };
    Ok(Derived {
        kind: s.kind,
        particles: s.particles,
        lx: l,
        ly: l,
        lz,
        plate_speed,
        diameter: sigma,
        particle_mass: mass,
        solid_fraction: s.solid_fraction,
        number_density,
        temperature,
        enskog_collision_rate: enskog_rate(number_density, sigma, s.solid_fraction, temperature, mass),
        restitution_v0,
        shear_rate,
        wall_spheres: couette.then(|| (s.wall_spheres_per_side as usize).pow(2)),
        nominal_solid_fraction: couette
            .then(|| s.solid_fraction * (1.0 + (s.wall_spheres_per_side as f64).powi(2) / s.particles as f64)),
        wall_min_distance: None,
    })
}

/// A square array of `per_side`² hemisphere centres over an `l` × `l` plate, each
/// moved by up to ±jitter/2 of the spacing in x and y, keeping every pair at least
/// min(σ, spacing) apart (a perturbation that would not is drawn again, 100 times at
/// most, then the sphere stays on its lattice site).
fn wall_lattice(per_side: usize, l: f64, sigma: f64, jitter: f64, rng: &mut ChaCha8Rng) -> Vec<[f64; 2]> {
    use rand::Rng;
    let spacing = l / per_side as f64;
    let closest = sigma.min(spacing) * (1.0 - 1e-9);
    let wrap = |d: f64| d - l * (d / l).round();
    let mut placed: Vec<[f64; 2]> = Vec::with_capacity(per_side * per_side);
    for i in 0..per_side {
        for j in 0..per_side {
            let site = [(i as f64 + 0.5) * spacing, (j as f64 + 0.5) * spacing];
            let far_enough = |p: &[f64; 2], placed: &[[f64; 2]]| {
                placed.iter().all(|q| wrap(p[0] - q[0]).hypot(wrap(p[1] - q[1])) >= closest)
            };
            let mut chosen = site;
            for _ in 0..100 {
                let p = [
                    site[0] + jitter * spacing * (rng.gen::<f64>() - 0.5),
                    site[1] + jitter * spacing * (rng.gen::<f64>() - 0.5),
                ];
                if far_enough(&p, &placed) {
                    chosen = p;
                    break;
                }
            }
            placed.push([chosen[0].rem_euclid(l), chosen[1].rem_euclid(l)]);
        }
    }
    placed
}

/// An fcc crystal filling the plate area between two heights.
#[derive(Clone, Debug)]
pub struct FccSlab {
    pub sites: Vec<Vec3>,
    /// distance between its close-packed layers
    pub spacing: f64,
}

impl FccSlab {
    /// The height of its last layer.
    pub fn top(&self) -> f64 {
        self.sites.iter().map(|s| s.z).fold(f64::NEG_INFINITY, f64::max)
    }

    pub fn bottom(&self) -> f64 {
        self.sites.iter().map(|s| s.z).fold(f64::INFINITY, f64::min)
    }

    /// Where fluid can start beside the crystal in a gap `lz` high: below it and
    /// above it, each a range of centre heights a layer spacing clear of the crystal
    /// (where a sphere sits in its hollows) and clear of the plate (σ/2 from the
    /// plane below, σ under the hemispheres above), with the gap height the range's
    /// fluid and hemispheres share (the crystal's share ends half a spacing out).
    pub fn fluid_regions(&self, lz: f64, sigma: f64) -> Vec<FluidRegion> {
        let h = self.spacing;
        [
            FluidRegion { centres: (0.5 * sigma, self.bottom() - h), height: self.bottom() - 0.5 * h },
            FluidRegion { centres: (self.top() + h, lz - sigma), height: lz - self.top() - 0.5 * h },
        ]
        .into_iter()
        .filter(|r| r.centres.1 > r.centres.0)
        .collect()
    }
}

/// A part of the gap beside a crystal slab that fluid can fill.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FluidRegion {
    /// lowest and highest centre, box coordinates
    pub centres: (f64, f64),
    pub height: f64,
}

/// The sites of an fcc crystal filling the plate area l × l between the heights z0
/// and z1 (box coordinates): close-packed (111) layers parallel to the plates,
/// stacked ABC. The in-plane spacing d ≥ σ is stretched to fit whole rows into the
/// periodic plate (by a few per cent) and the layers are spaced so that neighbours in
/// adjacent layers are d apart too: an undistorted crystal, no pair closer than σ.
pub fn fcc_slab(l: f64, sigma: f64, z0: f64, z1: f64) -> FccSlab {
    let spaced = sigma * (1.0 + 1e-3);
    let per_row = ((l / spaced).floor() as usize).max(1);
    let d = l / per_row as f64;
    // the even number of rows (periodic alternating offsets) nearest the ideal
    // spacing √3 d/2, as long as neighbours in adjacent rows stay at least σ apart
    let ideal = l / (0.75f64.sqrt() * d);
    let mut rows = (((0.5 * ideal).round() as usize) * 2).max(2);
    while rows > 2 && 0.25 * d * d + (l / rows as f64).powi(2) < spaced * spaced {
        rows -= 2;
    }
    let row = l / rows as f64;
    // in-plane distance from a site to the nearest hollow of the layer below
    let hollow = (0.25 * d * d + row * row / 9.0).sqrt().min(2.0 * row / 3.0);
    let h = (d * d - hollow * hollow).max(0.0).sqrt().max(0.5 * sigma);
    let layers = ((z1 - z0) / h).floor() as usize + 1;
    let mut sites = Vec::with_capacity(per_row * rows * layers);
    for m in 0..layers {
        let (ox, oy) = [(0.0, 0.0), (0.5 * d, row / 3.0), (0.0, 2.0 * row / 3.0)][m % 3];
        for k in 0..rows {
            let shift = if k % 2 == 1 { 0.5 * d } else { 0.0 };
            for i in 0..per_row {
                let x = (i as f64 * d + shift + ox).rem_euclid(l);
                let y = (k as f64 * row + oy).rem_euclid(l);
                sites.push(Vec3::new(x, y, z0 + m as f64 * h));
            }
        }
    }
    FccSlab { sites, spacing: h }
}

fn closest_pair(points: &[[f64; 2]], l: f64) -> f64 {
    let wrap = |d: f64| d - l * (d / l).round();
    let mut best = f64::INFINITY;
    for (i, p) in points.iter().enumerate() {
        for q in &points[i + 1..] {
            best = best.min(wrap(p[0] - q[0]).hypot(wrap(p[1] - q[1])));
        }
    }
    best
}

/// V0 of eq. 2 when the spec leaves it out: half the sliding speed of a sheared
/// scene (the analogue of the couette wall speed U), else the thermal speed.
fn default_v0(plate_speed: f64, variance: f64) -> f64 {
    if plate_speed > 0.0 {
        0.5 * plate_speed
    } else {
        variance.sqrt()
    }
}

/// Maxwellian velocities on top of the streaming profile of the boundaries (a
/// crystal slab as one block), and spins for rough spheres.
fn initial_motion(
    spec: &JobSpec,
    derived: &Derived,
    geometry: &Geometry,
    positions: &[Vec3],
    rng: &mut ChaCha8Rng,
) -> (Vec<Vec3>, Vec<Vec3>) {
    let s = &spec.scene;
    let n = positions.len();
    let mut velocities = init::maxwellian(n, s.temperature, rng);
    let streaming = |z: f64| match geometry {
        Geometry::Periodic { .. } => Vec3::zeros(),
        Geometry::LeesEdwards { lengths, shear_rate } => LeesEdwards::new(*lengths, *shear_rate).streaming_velocity(z),
        Geometry::Couette { walls, .. } => walls.streaming_velocity(z),
    };
    for (v, r) in velocities.iter_mut().zip(positions) {
        *v += streaming(r.z);
    }
    // a crystal slab starts as one block at the streaming velocity of its middle
    if let (InitialSpec::Layered { solid_z_star }, Geometry::Couette { .. }) = (&s.initial, geometry) {
        let z = solid_z_star.map(|zs| zs * derived.lx + 0.5 * derived.lz);
        let sites = fcc_slab(derived.lx, s.diameter, z[0], z[1]).sites.len();
        let block = streaming(0.5 * (z[0] + z[1]));
        for (v, r) in velocities.iter_mut().zip(positions).take(sites) {
            *v += block - streaming(r.z);
        }
    }
    // spins start in equipartition with the translations: I⟨ω²⟩/3 = m × variance
    let spins = if spec.material.friction > 0.0 {
        let inertia_ratio = K_SOLID_SPHERE * s.diameter * s.diameter / 4.0; // I/m
        init::maxwellian(n, s.temperature / inertia_ratio, rng)
    } else {
        Vec::new()
    };
    (velocities, spins)
}

/// Checks that a restart snapshot fits the scene of the spec.
fn check_restart(snapshot: Option<&Snapshot>, derived: &Derived, loaded: bool) -> Result<(), SceneError> {
    let fail = |allowed: String| {
        SceneError::Invalid(vec![FieldError { path: "scene.initial".into(), value: "restart".into(), allowed }])
    };
    let Some(snap) = snapshot else { return Err(fail("a restart state to start from (none was given)".into())) };
    if snap.positions.len() as u64 != derived.particles {
        return Err(fail(format!("a spec with {} particles, as the restart state has", snap.positions.len())));
    }
    let own = [derived.lx, derived.ly, derived.lz];
    if snap.lengths.iter().zip(&own).any(|(a, b)| (a - b).abs() > 1e-9 * b) {
        return Err(fail(format!("the box of the restart state, {:?} m (this spec gives {own:?})", snap.lengths)));
    }
    if derived.kind == SceneKind::Couette && snap.walls.len() != 2 * derived.wall_spheres.unwrap_or(0) {
        return Err(fail(format!("the {} wall spheres of the restart state", snap.walls.len())));
    }
    // a plate that a load moved can only go on under a load
    let gap = top_plate_height(snap) + 0.5 * derived.lz;
    if derived.kind == SceneKind::Couette && !loaded && (gap - derived.lz).abs() > 1e-9 * derived.lz {
        return Err(fail(format!(
            "the restart state's top plate at a gap of {gap:e} m: restart it with scene.gap = {gap:e} or under a load"
        )));
    }
    Ok(())
}

/// Height of the top plate's hemispheres from mid-gap in a snapshot (0 without walls).
fn top_plate_height(snap: &Snapshot) -> f64 {
    snap.walls.iter().map(|(r, _)| r.z).fold(0.0, f64::max)
}

/// Builds the initial state of a valid spec; `restart` is the state a `restart`
/// start continues from.
pub fn build(spec: &JobSpec, capacity: Capacity, restart: Option<&Snapshot>) -> Result<Scene, SceneError> {
    build_stoppable(spec, capacity, restart, &mut || false)
}

/// `build`, asking `stop` now and then while it packs (a large packing takes
/// minutes): when it answers true the build ends as `PackingError::Stopped`.
pub fn build_stoppable(
    spec: &JobSpec,
    capacity: Capacity,
    restart: Option<&Snapshot>,
    stop: &mut dyn FnMut() -> bool,
) -> Result<Scene, SceneError> {
    let mut derived = derive(spec, capacity).map_err(SceneError::Invalid)?;
    let s = &spec.scene;
    let n = s.particles as usize;
    let lengths = [derived.lx, derived.ly, derived.lz];
    let mut rng = ChaCha8Rng::seed_from_u64(spec.run.seed);
    let restart = match s.initial {
        InitialSpec::Restart { .. } => {
            check_restart(restart, &derived, s.load.is_some())?;
            restart
        }
        _ => None,
    };
    // a restart keeps positions (z from mid-gap in the file), velocities and spins
    let mid_gap = Vec3::new(0.0, 0.0, if s.kind == SceneKind::Couette { 0.5 * derived.lz } else { 0.0 });
    let (positions, geometry) = match s.kind {
        SceneKind::Couette => {
            let per_side = s.wall_spheres_per_side as usize;
            let (bottom, top) = match restart {
                // the hemispheres where the plates left them
                Some(snap) => {
                    let plate = |top: bool| {
                        snap.walls
                            .iter()
                            .filter(|(r, _)| (r.z > 0.0) == top)
                            .map(|(r, _)| [r.x, r.y])
                            .collect::<Vec<_>>()
                    };
                    (plate(false), plate(true))
                }
                None => (
                    wall_lattice(per_side, derived.lx, s.diameter, s.wall_jitter, &mut rng),
                    wall_lattice(per_side, derived.lx, s.diameter, s.wall_jitter, &mut rng),
                ),
            };
            derived.wall_min_distance = Some(closest_pair(&bottom, derived.lx).min(closest_pair(&top, derived.lx)));
            let mut obstacles: Vec<Vec3> = bottom
                .iter()
                .map(|p| Vec3::new(p[0], p[1], 0.0))
                .chain(top.iter().map(|p| Vec3::new(p[0], p[1], derived.lz)))
                .collect();
            let (crystal, starts) = match &s.initial {
                InitialSpec::Layered { solid_z_star } => {
                    let z = solid_z_star.map(|zs| zs * derived.lx + 0.5 * derived.lz);
                    // the crystal spans the plate: a sphere started inside it or in
                    // too thin a gap beside it would be trapped
                    let slab = fcc_slab(derived.lx, s.diameter, z[0], z[1]);
                    let starts = slab.fluid_regions(derived.lz, s.diameter).iter().map(|r| r.centres).collect();
                    (slab.sites, starts)
                }
                _ => (Vec::new(), Vec::new()),
            };
            obstacles.extend_from_slice(&crystal);
            let container = init::Container::Slab { lengths, obstacles: &obstacles, starts: &starts };
            // the crystal first, then the fluid around it
            let positions = match restart {
                Some(snap) => snap.positions.iter().map(|r| r + mid_gap).collect(),
                None => {
                    let mut positions = crystal;
                    positions.extend(init::random_packing(n - positions.len(), container, s.diameter, &mut rng, stop)?);
                    positions
                }
            };
            let u = derived.plate_speed;
            let (u_bottom, u_top) = match s.drive {
                Drive::Both => (-u, u),
                Drive::Top => (0.0, u),
            };
            let walls = match &s.load {
                None => Couette::new(lengths, s.diameter, (u_bottom, bottom), (u_top, top)),
                Some(load) => {
                    // the grid reaches half a gap above the plate, room for it to rise
                    let room = [lengths[0], lengths[1], 1.5 * lengths[2]];
                    let mass = load.plate_mass.unwrap_or(n as f64 * derived.particle_mass);
                    let spring = load.spring.unwrap_or(mass * (std::f64::consts::PI * derived.shear_rate).powi(2));
                    let interval = 2.0 * load.update_t_star / derived.shear_rate;
                    // a restart goes on with the plate where the load left it
                    let z = restart.map_or(lengths[2], |snap| top_plate_height(snap) + mid_gap.z);
                    let plate = LoadedPlate::new(load.force, mass, spring, u_top, s.gravity, interval, z);
                    Couette::new(room, s.diameter, (u_bottom, bottom), (u_top, top)).with_load(plate)
                }
            };
            (positions, Geometry::Couette { walls: Box::new(walls), gravity: s.gravity })
        }
        SceneKind::LeesEdwards | SceneKind::Box => {
            let positions = match restart {
                Some(snap) => snap.positions.clone(),
                None => init::random_packing(n, init::Container::Periodic(lengths), s.diameter, &mut rng, stop)?,
            };
            let geometry = if s.kind == SceneKind::Box {
                Geometry::Periodic { lengths }
            } else {
                Geometry::LeesEdwards { lengths, shear_rate: derived.shear_rate }
            };
            (positions, geometry)
        }
    };
    let rough = spec.material.friction > 0.0;
    let (velocities, spins) = match restart {
        Some(snap) => (snap.velocities.clone(), if rough { snap.spins.clone() } else { Vec::new() }),
        None => initial_motion(spec, &derived, &geometry, &positions, &mut rng),
    };
    let restitution = match spec.material.restitution {
        Restitution::VelocityDependent { e0, .. } => Restitution::VelocityDependent { e0, v0: derived.restitution_v0 },
        r => r,
    };
    let law =
        ContactLaw { restitution, friction: spec.material.friction, beta0: spec.material.beta0, k: K_SOLID_SPHERE };
    let spheres = Spheres { diameter: s.diameter, mass: derived.particle_mass, tc: spec.material.tc };
    let limits = Limits {
        max_events: spec.run.max_events,
        max_wall_seconds: spec.run.max_wall_seconds,
        overlap_tolerance: spec.run.overlap_tolerance,
        ..Limits::default()
    };
    let stop = resolve_stop(spec, &derived);
    let per_collisions = |c: f64| Sampling::Collisions(((0.5 * c * n as f64).round() as u64).max(1));
    let sampling = match spec.observe.sample_every {
        Some(Until::T(t)) => Sampling::Time(t),
        Some(Until::TStar(x)) => Sampling::Time(2.0 * x / derived.shear_rate),
        Some(Until::CollisionsPerParticle(c)) => per_collisions(c),
        Some(Until::Events(_)) | None if derived.shear_rate > 0.0 => Sampling::Time(2.0 * 0.05 / derived.shear_rate),
        Some(Until::Events(_)) | None => per_collisions(0.5),
    };
    Ok(Scene { derived, geometry, positions, velocities, spins, law, spheres, limits, stop, sampling })
}

fn resolve_stop(spec: &JobSpec, derived: &Derived) -> Stop {
    let until = spec.run.until.unwrap_or(if derived.shear_rate > 0.0 {
        Until::TStar(150.0)
    } else {
        Until::CollisionsPerParticle(100.0)
    });
    let never = Stop::at_time(f64::INFINITY);
    match until {
        Until::T(t) => Stop::at_time(t),
        Until::TStar(x) => Stop::at_time(2.0 * x / derived.shear_rate),
        Until::Events(n) => Stop { events: n, ..never },
        Until::CollisionsPerParticle(c) => {
            Stop { collisions: (0.5 * c * derived.particles as f64).ceil() as u64, ..never }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::engine::walls::Couette;
    use crate::observe::bond_order::{for_each_bond, BondOrder};

    /// The slab is an fcc crystal: Q6 of its bonds near the perfect 0.5745, no pair
    /// closer than σ, 12 neighbours inside the slab.
    #[test]
    fn fcc_slab_is_a_dense_fcc_crystal() {
        let (l, sigma) = (0.0786, 0.004);
        let sites = fcc_slab(l, sigma, 0.01, 0.03).sites;
        let slab = Couette::new([l, l, 0.04], sigma, (0.0, Vec::new()), (0.0, Vec::new()));
        let mut q = BondOrder::new(6);
        let mut closest = f64::INFINITY;
        let mut inner_bonds = 0;
        for_each_bond(&sites, &slab, 1.2 * sigma, |b, mid| {
            closest = closest.min(b.norm());
            if mid.z > 0.015 && mid.z < 0.025 {
                q.add(b);
                inner_bonds += 1;
            }
        });
        assert!(closest >= sigma, "{closest}");
        let q6 = q.value().unwrap();
        assert!((q6 - 0.5745).abs() < 0.01, "Q6 = {q6}");
        // each layer owns a slice of the layer spacing h
        let mut heights: Vec<f64> = sites.iter().map(|s| s.z).collect();
        heights.dedup_by(|a, b| (*a - *b).abs() < 1e-12);
        let h = heights[1] - heights[0];
        let phi = sites.len() as f64 * std::f64::consts::PI * sigma.powi(3) / 6.0 / (l * l * h * heights.len() as f64);
        // a perfect fcc is 0.7405; stretched by d/σ = 19.66/19 in every direction, 0.669
        assert!((phi - 0.669).abs() < 0.01, "crystal solid fraction {phi}");
        assert!(inner_bonds > 0);
    }

    /// The paper's cell with an fcc slab in 0.01 ≤ Z* ≤ 0.2: nothing fits between the
    /// crystal and the top hemispheres, so all fluid must go below it, where at the
    /// paper's φ = 0.568 it would be denser than a random packing (0.666 of the room
    /// by volume); at φ = 0.54 it fits.
    #[test]
    fn a_layered_start_is_refused_where_its_fluid_cannot_be_random() {
        let spec = |phi: f64| {
            JobSpec::from_json(&format!(
                r#"{{"scene": {{"kind": "couette", "solid_fraction": {phi},
                    "initial": {{"kind": "layered", "solid_z_star": [0.01, 0.2]}}}}}}"#
            ))
            .unwrap()
        };
        let errors = derive(&spec(0.568), Capacity::default()).unwrap_err();
        assert_eq!(errors.len(), 1);
        assert_eq!(errors[0].path, "scene.solid_fraction");
        assert!(errors[0].allowed.contains("fill 0.666 of the 19.6 mm"), "{}", errors[0].allowed);
        let d = derive(&spec(0.54), Capacity::default()).unwrap();
        let z = [0.01, 0.2].map(|zs| zs * d.lx + 0.5 * d.lz);
        let slab = fcc_slab(d.lx, d.diameter, z[0], z[1]);
        let regions = slab.fluid_regions(d.lz, d.diameter);
        assert_eq!(regions.len(), 1, "{regions:?}");
        assert!(regions[0].centres.1 < slab.bottom());
    }
}
