//! From a spec to an initial state: box sizes, particle constants, contact law,
//! limits and stop, positions, velocities and spins.

mod derive;
pub mod init;
mod lattice;
mod units;

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use crate::engine::boundary::Periodic;
use crate::engine::boundary::{Boundary, LeesEdwards};
use crate::engine::lists::Centre;
use crate::engine::walls::{Couette, LoadedPlate};
use crate::engine::{cells_fit, Limits, Lists, Spheres, Stop};
use crate::physics::restitution::{ContactLaw, ContactLaws};
use crate::physics::{Vec3, K_SOLID_SPHERE};
use crate::spec::{defaults, Capacity, Drive, FieldError, InitialSpec, JobSpec, SceneKind, SearchSpec, Until};
use derive::list_shell;
pub use derive::{derive, Derived, MAX_LOAD_P_STAR};
use init::PackingError;
use lattice::{closest_pair, wall_lattice};
pub use lattice::{fcc_slab, FccSlab, FluidRegion};
pub use units::Units;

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

/// How the engine finds a particle's next partners.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum SearchChoice {
    Cells,
    Lists(Lists),
}

/// Everything the engine starts from, resolved from the spec: what runs downstream
/// reads this, not the spec's scene and material.
#[derive(Clone, Debug)]
pub struct Scene {
    pub derived: Derived,
    pub units: Units,
    pub search: SearchChoice,
    pub geometry: Geometry,
    pub positions: Vec<Vec3>,
    pub velocities: Vec<Vec3>,
    pub spins: Vec<Vec3>,
    pub law: ContactLaws,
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

/// Maxwellian velocities on top of the streaming profile of the boundaries (a
/// crystal slab as one block), and spins for rough spheres.
fn initial_motion(
    spec: &JobSpec,
    derived: &Derived,
    geometry: &Geometry,
    positions: &[Vec3],
    rough: bool,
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
    let spins = if rough {
        let inertia_ratio = K_SOLID_SPHERE * s.diameter * s.diameter / 4.0; // I/m
        init::maxwellian(n, s.temperature / inertia_ratio, rng)
    } else {
        Vec::new()
    };
    (velocities, spins)
}

/// Checks that a restart snapshot fits the scene of the spec (the service checks
/// it at submit, a build again).
pub fn check_restart(snapshot: Option<&Snapshot>, derived: &Derived, loaded: bool) -> Result<(), SceneError> {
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
    // a restart keeps positions (couette: z from mid-gap in the file), velocities and spins
    let (positions, geometry) = match s.kind {
        SceneKind::Couette => couette_start(spec, &mut derived, restart, &mut rng, stop)?,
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
    let law = contact_laws(spec, &derived);
    let (velocities, spins) = match restart {
        Some(snap) => {
            let (mut velocities, mut spins) =
                (snap.velocities.clone(), if law.is_smooth() { Vec::new() } else { snap.spins.clone() });
            if let InitialSpec::Restart { perturb: Some(size), .. } = s.initial {
                // its own stream, so that the perturbation does not depend on what
                // the start drew before
                let mut draw = ChaCha8Rng::seed_from_u64(spec.run.seed ^ 0x0070_6572_7475_7262);
                for v in velocities.iter_mut().chain(spins.iter_mut()) {
                    for c in v.iter_mut() {
                        *c *= 1.0 + size * draw.gen_range(-1.0..=1.0);
                    }
                }
            }
            (velocities, spins)
        }
        None => initial_motion(spec, &derived, &geometry, &positions, !law.is_smooth(), &mut rng),
    };
    let spheres = Spheres { diameter: s.diameter, mass: derived.particle_mass, tc: spec.material.tc };
    let limits = Limits {
        max_events: spec.run.max_events,
        max_wall_seconds: spec.run.max_wall_seconds,
        overlap_tolerance: spec.run.overlap_tolerance,
        ..Limits::default()
    };
    let units = Units::of(&derived, s.density);
    let stop = resolve_stop(spec, &derived, &units);
    let sampling = sampling(spec, &derived, &units);
    let search = search(spec, &derived, &geometry);
    Ok(Scene { derived, units, search, geometry, positions, velocities, spins, law, spheres, limits, stop, sampling })
}

/// The contact laws of sphere pairs and of a sphere with a plate, from the
/// material: the plates differ only in their friction, where the spec gives theirs.
fn contact_laws(spec: &JobSpec, derived: &Derived) -> ContactLaws {
    let m = &spec.material;
    let restitution = derived.restitution(m.restitution.e0());
    let spheres = ContactLaw { restitution, friction: m.friction, beta0: m.beta0, k: K_SOLID_SPHERE };
    ContactLaws { spheres, walls: ContactLaw { friction: m.wall_friction.unwrap_or(m.friction), ..spheres } }
}

/// The search the spec asks for; with `auto`, neighbour lists where they were
/// measured faster and the box holds their wider cells, the cells otherwise.
/// Lees–Edwards images move, which lists cannot follow: always cells.
fn search(spec: &JobSpec, derived: &Derived, geometry: &Geometry) -> SearchChoice {
    let lists = Lists { shell: list_shell(spec) };
    let (range, radius) = ((1.0 + lists.shell) * derived.diameter, 0.5 * lists.shell * derived.diameter);
    let fits = match geometry {
        Geometry::LeesEdwards { .. } => return SearchChoice::Cells,
        Geometry::Periodic { lengths } => cells_fit::<Periodic>(*lengths, range) && Centre::holds(*lengths, radius),
        Geometry::Couette { walls, .. } => {
            let lengths = walls.lengths();
            cells_fit::<Couette>(lengths, range) && Centre::holds(lengths, radius)
        }
    };
    let use_lists = match spec.run.search {
        SearchSpec::Cells => false,
        SearchSpec::Lists => true,
        SearchSpec::Auto => derived.solid_fraction >= Lists::PAYS_FROM && fits,
    };
    if use_lists {
        SearchChoice::Lists(lists)
    } else {
        SearchChoice::Cells
    }
}

/// The Couette cell's start: its plates' hemispheres (where a restart's plates left
/// them), the crystal of a layered start and the fluid packed around it, and the
/// walls, with the loaded plate where a restart's load left it.
fn couette_start(
    spec: &JobSpec,
    derived: &mut Derived,
    restart: Option<&Snapshot>,
    rng: &mut ChaCha8Rng,
    stop: &mut dyn FnMut() -> bool,
) -> Result<(Vec<Vec3>, Geometry), SceneError> {
    let s = &spec.scene;
    let n = s.particles as usize;
    let lengths = [derived.lx, derived.ly, derived.lz];
    let mid_gap = Vec3::new(0.0, 0.0, 0.5 * derived.lz);
    let per_side = s.wall_spheres_per_side() as usize;
    let (bottom, top) = match restart {
        // the hemispheres where the plates left them
        Some(snap) => {
            let plate = |top: bool| {
                snap.walls.iter().filter(|(r, _)| (r.z > 0.0) == top).map(|(r, _)| [r.x, r.y]).collect::<Vec<_>>()
            };
            (plate(false), plate(true))
        }
        None => (
            wall_lattice(per_side, derived.lx, s.diameter, s.wall_jitter, rng),
            wall_lattice(per_side, derived.lx, s.diameter, s.wall_jitter, rng),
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
            positions.extend(init::random_packing(n - positions.len(), container, s.diameter, rng, stop)?);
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
            let update = load.update_t_star.unwrap_or_else(|| {
                defaults::load_update_t_star(load.force, mass, s.gravity, s.diameter, derived.shear_rate)
            });
            let interval = Units::of(derived, s.density).time(update);
            // a restart goes on with the plate where the load left it
            let z = restart.map_or(lengths[2], |snap| top_plate_height(snap) + mid_gap.z);
            let plate = LoadedPlate::new(load.force, mass, spring, u_top, s.gravity, interval, z);
            Couette::new(room, s.diameter, (u_bottom, bottom), (u_top, top)).with_load(plate)
        }
    };
    Ok((positions, Geometry::Couette { walls: Box::new(walls), gravity: s.gravity }))
}

fn resolve_stop(spec: &JobSpec, derived: &Derived, units: &Units) -> Stop {
    let never = Stop::at_time(f64::INFINITY);
    match spec.run.until.unwrap_or(defaults::until(spec.scene.sheared())) {
        Until::T(t) => Stop::at_time(t),
        Until::TStar(x) => Stop::at_time(units.time(x)),
        Until::Events(n) => Stop { events: n, ..never },
        Until::CollisionsPerParticle(c) => {
            Stop { collisions: (0.5 * c * derived.particles as f64).ceil() as u64, ..never }
        }
    }
}

/// When the energy and temperature series are sampled.
fn sampling(spec: &JobSpec, derived: &Derived, units: &Units) -> Sampling {
    let every = spec.observe.sample_every.unwrap_or(defaults::sample_every(spec.scene.sheared()));
    let per_collisions = |c: f64| Sampling::Collisions(((0.5 * c * derived.particles as f64).round() as u64).max(1));
    match every {
        Until::T(t) => Sampling::Time(t),
        Until::TStar(x) => Sampling::Time(units.time(x)),
        Until::CollisionsPerParticle(c) => per_collisions(c),
        // a count of events is no interval (validation refuses it): every event
        Until::Events(_) => Sampling::Collisions(1),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn spec(initial: serde_json::Value, seed: u64) -> JobSpec {
        let json = serde_json::json!({
            "scene": {"kind": "box", "particles": 200, "diameter": 1.0, "density": 1.909859317102744,
                      "solid_fraction": 0.3, "temperature": 1.0, "initial": initial},
            "material": {"restitution": {"model": "constant", "e0": 1.0}},
            "run": {"seed": seed}
        });
        JobSpec::from_json(&json.to_string()).unwrap()
    }

    /// A restart is the stored state exactly; with `perturb`, every velocity
    /// component moves by at most that share, the same for one seed and otherwise
    /// for another, and the positions stay.
    #[test]
    fn a_perturbed_restart_parts_by_seed_and_by_no_more_than_asked() {
        let start = build(&spec(serde_json::json!({"kind": "random"}), 7), Capacity::default(), None).unwrap();
        let snap = Snapshot {
            lengths: [start.derived.lx, start.derived.ly, start.derived.lz],
            positions: start.positions.clone(),
            velocities: start.velocities.clone(),
            ..Snapshot::default()
        };
        let restart = |perturb: Option<f64>, seed| {
            let mut initial = serde_json::json!({"kind": "restart", "path": "x.xyz"});
            if let Some(p) = perturb {
                initial["perturb"] = p.into();
            }
            build(&spec(initial, seed), Capacity::default(), Some(&snap)).unwrap()
        };
        assert_eq!(restart(None, 3).velocities, snap.velocities, "exact without perturb, whatever the seed");
        let (a, b, c) = (restart(Some(1e-6), 1), restart(Some(1e-6), 1), restart(Some(1e-6), 2));
        assert_eq!(a.velocities, b.velocities);
        assert_ne!(a.velocities, c.velocities);
        assert_eq!(a.positions, snap.positions);
        let mut largest: f64 = 0.0;
        for (v, w) in a.velocities.iter().zip(&snap.velocities) {
            for k in 0..3 {
                largest = largest.max(((v[k] - w[k]) / w[k]).abs());
            }
        }
        assert!(largest <= 1e-6 * (1.0 + 1e-12) && largest > 5e-7, "{largest}");
        let refused = spec(serde_json::json!({"kind": "restart", "path": "x.xyz", "perturb": 0.1}), 1);
        let errors = derive(&refused, Capacity::default()).unwrap_err();
        assert_eq!(errors[0].path, "scene.initial.perturb");
    }
}
