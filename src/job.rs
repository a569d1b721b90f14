//! One job from spec to outcome: build the scene, drive the engine between sample
//! instants, average in the second half of the run, and report cost and error
//! beside the results. No I/O: the caller writes files and shows progress.

use std::time::Instant;

use nalgebra::Matrix3;
use serde::Serialize;

use crate::engine::boundary::Plate;
use crate::engine::boundary::{Boundary, LeesEdwards, Periodic};
use crate::engine::field::{Field, Gravity, NoGravity};
use crate::engine::walls::Couette;
use crate::engine::{Engine, Observer, Rough, Smooth, Start, Stop, Surface, WallRecord};
use crate::observe::bond_order::{for_each_bond, BondOrder};
use crate::observe::free_times::{FreeTimes, Hertz};
use crate::observe::progress::{Cluster, ProgressWatch, Window};
use crate::observe::wall_stress::{self, PlateStress, StressAnalysis, StressRow, WallStress};
use crate::observe::{profiles, sample, Body, CollisionStats, Sample};
use crate::physics::{Vec3, K_SOLID_SPHERE};
use crate::scene::{self, Derived, Geometry, Sampling, Scene, SceneError, Snapshot};
use crate::spec::{Capacity, JobSpec, SceneKind};

/// Events between two progress reports (and cancellation checks): about 0.1 s.
const EVENTS_PER_CHUNK: u64 = 100_000;

#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Status {
    Succeeded,
    Failed,
    Canceled,
}

/// Why a job failed: a stable code (README's error codes) and a message.
#[derive(Clone, Debug, PartialEq, Serialize, serde::Deserialize)]
pub struct ErrorReport {
    pub code: String,
    pub message: String,
}

#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize)]
pub struct EnergyReport {
    /// at the end, J
    pub translational: f64,
    pub rotational: f64,
    /// m g Σ z at the end (couette with gravity), J
    pub potential: f64,
    /// by collisions since the start, J
    pub dissipated: f64,
    /// done on the particles by plates or sliding boundaries, J
    pub plate_work: f64,
    /// added by the least hops off a wall under gravity, J
    pub hop_energy: f64,
    /// at the start, J
    pub initial: f64,
    /// (E_end − E_initial − plate_work − hop_energy + dissipated) / E_initial with E
    /// kinetic plus potential: roundoff only
    pub residual: f64,
}

#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize)]
pub struct OverlapReport {
    pub corrections: u64,
    pub max_relative: f64,
    /// particles caught past a plate (0 unless the wall events failed)
    pub wall_escapes: u64,
    /// least hops off a wall under gravity (see `hop_energy`)
    pub hop_kicks: u64,
}

#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize)]
pub struct AveragingWindow {
    pub from_t: f64,
    pub to_t: f64,
    pub samples: usize,
    pub collisions: u64,
}

/// `summary.json` (DESIGN.md section 8).
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Summary {
    pub name: Option<String>,
    pub status: Status,
    pub error: Option<ErrorReport>,
    pub scene: Derived,
    pub events: u64,
    pub collisions: u64,
    pub wall_collisions: u64,
    pub cell_crossings: u64,
    pub stale_predictions: u64,
    /// rescans of the particles beside sliding faces or moving plates
    pub rescans: u64,
    pub wall_seconds: f64,
    pub events_per_second: f64,
    pub collisions_per_second: f64,
    /// heap bytes of the engine per particle
    pub engine_bytes_per_particle: f64,
    /// high-water mark of the process's resident memory, filled in by the caller
    pub peak_memory_bytes: Option<u64>,
    pub t: f64,
    pub t_star: Option<f64>,
    pub energy: EnergyReport,
    /// |ΔP| / (N m sqrt(⟨v²⟩/3)) of the conserved momentum components (none with walls)
    pub momentum_drift: Option<f64>,
    pub overlap: OverlapReport,
    pub averaging: AveragingWindow,
    /// box: P/(n T) from the collision virial, averaged over the window
    pub pressure_reduced: Option<f64>,
    /// mean time between a particle's collisions over the window, s
    pub mean_free_time: Option<f64>,
    /// lees_edwards: pressure tensor P_ab (kinetic + collisional, positive in
    /// compression; P_xz < 0 under positive shear), Pa, averaged over the window
    pub stress_tensor: Option<[[f64; 3]; 3]>,
    /// lees_edwards: ⟨T_tr⟩ over the window, J
    pub temperature: Option<f64>,
    /// ⟨T_rot⟩/⟨T_tr⟩ over the window (rough spheres)
    pub rotational_ratio: Option<f64>,
    /// rough spheres: of the pair collisions over the window, those that roll
    /// without slipping (β = β0, paper eq. 6) rather than slide
    pub sticking_fraction: Option<f64>,
    /// couette: P* of each plate over the window
    pub stress: Option<StressSummary>,
    /// couette: Q6 in the slab of `observe.q6`
    pub q6: Option<Q6Summary>,
    /// free times over the window against the Hertz contact duration
    pub free_times: Option<FreeTimeSummary>,
    /// couette with load control: the plate's motion and the cost of its updates
    pub load: Option<LoadSummary>,
    /// couette with `observe.transducer_diameter`: P* on each plate's transducer
    pub transducer: Option<TransducerSummary>,
    /// the time each of the last windows of 16 N collisions advanced, and where the
    /// collisions of the last one gathered: the evidence of a `stalled` run
    pub progress: ProgressReport,
}

#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct ProgressReport {
    pub windows: Vec<Window>,
    pub cluster: Option<Cluster>,
}

#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct TransducerSummary {
    /// m
    pub diameter: f64,
    /// hemispheres on the transducer of the bottom and the top plate
    pub hemispheres: [usize; 2],
    pub top: PlateStress,
    pub bottom: PlateStress,
}

#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct LoadSummary {
    /// W/A, the stress the load imposes, Pa; and in P*
    pub imposed_stress: f64,
    pub imposed_p_star: f64,
    /// time-averaged plate-to-plate distance, m, and its range
    pub mean_gap: f64,
    pub gap_min: f64,
    pub gap_max: f64,
    pub updates: u64,
    /// spring impulse missed by holding the force over each update interval,
    /// relative to the spring impulse
    pub spring_impulse_error: f64,
    /// displacement the delayed particle impulses would have made, summed, in σ
    pub delayed_displacement: f64,
}

#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct FreeTimeSummary {
    /// s
    pub mean: f64,
    /// of free times shorter than the Hertz duration of the impact ending them
    pub shorter_than_contact: f64,
}

#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct StressSummary {
    pub top: PlateStress,
    pub bottom: PlateStress,
    /// P*_bottom − P*_top expected from the weight of the particles (0 without gravity)
    pub weight_star: f64,
}

#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Q6Summary {
    pub initial: Option<f64>,
    #[serde(rename = "final")]
    pub last: Option<f64>,
    pub bonds_final: u64,
    pub random_reference: Option<f64>,
}

impl Summary {
    /// A summary with nothing run yet.
    fn empty(spec: &JobSpec, scene: &Derived) -> Self {
        Summary {
            name: spec.name.clone(),
            status: Status::Succeeded,
            error: None,
            scene: scene.clone(),
            events: 0,
            collisions: 0,
            wall_collisions: 0,
            cell_crossings: 0,
            stale_predictions: 0,
            rescans: 0,
            wall_seconds: 0.0,
            events_per_second: 0.0,
            collisions_per_second: 0.0,
            engine_bytes_per_particle: 0.0,
            peak_memory_bytes: None,
            t: 0.0,
            t_star: None,
            energy: EnergyReport::default(),
            momentum_drift: None,
            overlap: OverlapReport::default(),
            averaging: AveragingWindow::default(),
            pressure_reduced: None,
            mean_free_time: None,
            stress_tensor: None,
            temperature: None,
            rotational_ratio: None,
            sticking_fraction: None,
            stress: None,
            q6: None,
            free_times: None,
            load: None,
            transducer: None,
            progress: ProgressReport::default(),
        }
    }
}

/// One row of `energy.csv` and `temperature.csv`.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct SeriesRow {
    pub t: f64,
    /// pair collisions so far
    pub collisions: u64,
    pub translational: f64,
    pub rotational: f64,
    pub potential: f64,
    pub dissipated: f64,
    pub plate_work: f64,
    pub t_translational: f64,
    pub t_rotational: f64,
}

/// One row of `q6.csv`.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Q6Row {
    pub t_star: f64,
    pub q6: Option<f64>,
    pub bonds: u64,
    pub random_reference: Option<f64>,
}

/// One row of `profiles.csv`.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct ProfileRow {
    pub t_star: f64,
    pub z_star: f64,
    pub solid_fraction: f64,
    /// none for a layer that holds no particle centre
    pub vx_star: Option<f64>,
    /// velocity variance per component about the layer's mean over U² (none with
    /// fewer than two centres)
    pub temperature_star: Option<f64>,
    /// Q6 of the neighbour shells (bonds shorter than `observe.q6.cutoff` σ) of the
    /// layer's centres
    pub q6: Option<f64>,
}

#[derive(Clone, Debug)]
pub struct Outcome {
    pub summary: Summary,
    pub series: Vec<SeriesRow>,
    pub stress: Vec<StressRow>,
    /// P* on the transducers (`observe.transducer_diameter`), else empty
    pub transducer: Vec<StressRow>,
    pub stress_analysis: Option<StressAnalysis>,
    pub q6: Vec<Q6Row>,
    pub profiles: Vec<ProfileRow>,
    /// the profiles averaged over the snapshots of the window (t_star: its middle)
    pub profile_mean: Vec<ProfileRow>,
    /// (τ/τm, density) over the window
    pub free_times: Vec<(f64, f64)>,
    pub final_state: Snapshot,
}

/// Where a running job is.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Progress {
    pub t: f64,
    pub t_star: Option<f64>,
    pub events: u64,
    pub events_per_second: f64,
    /// of the run, 0 to 1
    pub fraction: f64,
    pub wall_seconds: f64,
    /// of the run per wall second over the last `RECENT_SECONDS` (none before the
    /// run has lasted that long)
    pub recent_rate: Option<f64>,
}

impl Progress {
    /// Estimated wall seconds left: at the recent rate where there is one (a dense
    /// start is slow and then speeds up, so the average since the start overstates
    /// what is left), else at the average.
    pub fn eta_seconds(&self) -> Option<f64> {
        let left = 1.0 - self.fraction;
        match self.recent_rate.filter(|r| *r > 0.0) {
            Some(rate) => Some(left / rate),
            None => (self.fraction > 0.0).then(|| self.wall_seconds * left / self.fraction),
        }
    }
}

/// The window of wall time the recent rate of progress is measured over.
pub const RECENT_SECONDS: f64 = 30.0;

/// (wall seconds, fraction) of the updates of the last `RECENT_SECONDS`.
#[derive(Clone, Debug, Default)]
struct RecentRate {
    samples: std::collections::VecDeque<(f64, f64)>,
}

impl RecentRate {
    /// Records an update; the fraction per wall second since the oldest one kept.
    fn push(&mut self, wall: f64, fraction: f64) -> Option<f64> {
        self.samples.push_back((wall, fraction));
        // keep one sample at least RECENT_SECONDS old, so the rate spans the window
        while self.samples.len() > 2 && self.samples[1].0 <= wall - RECENT_SECONDS {
            self.samples.pop_front();
        }
        let (w0, f0) = self.samples[0];
        (wall - w0 >= RECENT_SECONDS).then(|| (fraction - f0) / (wall - w0))
    }
}

/// What a running job reports: where it is, and the observables completed since
/// the last update (for live streams).
#[derive(Clone, Copy, Debug)]
pub struct Update<'a> {
    pub progress: Progress,
    pub stress: &'a [StressRow],
    pub q6: &'a [Q6Row],
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Control {
    Continue,
    Cancel,
}

/// Runs `spec` to its end, calling `on_progress` about every 0.1 s of work with the
/// progress and the stress bins and Q6 values completed since the last call;
/// `restart` is the snapshot a `restart` start continues from.
pub fn run(
    spec: &JobSpec,
    capacity: Capacity,
    restart: Option<&Snapshot>,
    on_progress: &mut dyn FnMut(&Update) -> Control,
) -> Result<Outcome, SceneError> {
    let scene = scene::build(spec, capacity, restart)?;
    let outcome = match &scene.geometry {
        Geometry::Periodic { lengths } => with_surface(spec, &scene, Periodic::new(*lengths), NoGravity, on_progress),
        Geometry::LeesEdwards { lengths, shear_rate } => {
            with_surface(spec, &scene, LeesEdwards::new(*lengths, *shear_rate), NoGravity, on_progress)
        }
        Geometry::Couette { walls, gravity } if *gravity > 0.0 => {
            with_surface(spec, &scene, (**walls).clone(), Gravity(*gravity), on_progress)
        }
        Geometry::Couette { walls, .. } => with_surface(spec, &scene, (**walls).clone(), NoGravity, on_progress),
    };
    Ok(outcome)
}

/// Rough spheres only when there is friction: smooth ones never touch spins.
fn with_surface<B: Boundary, F: Field>(
    spec: &JobSpec,
    scene: &Scene,
    boundary: B,
    field: F,
    on_progress: &mut dyn FnMut(&Update) -> Control,
) -> Outcome {
    if scene.law.friction > 0.0 {
        drive::<B, Rough, F>(spec, scene, boundary, field, on_progress)
    } else {
        drive::<B, Smooth, F>(spec, scene, boundary, field, on_progress)
    }
}

/// The stop halfway to `stop`, in whatever unit `stop` counts.
fn halfway(stop: Stop) -> Stop {
    let half = |x: u64| if x == u64::MAX { x } else { x / 2 };
    Stop { t: 0.5 * stop.t, collisions: half(stop.collisions), events: half(stop.events) }
}

fn fraction_done(stop: &Stop, t: f64, collisions: u64, events: u64) -> f64 {
    let mut f: f64 = 0.0;
    if stop.t.is_finite() {
        f = f.max(t / stop.t);
    }
    if stop.collisions != u64::MAX {
        f = f.max(collisions as f64 / stop.collisions as f64);
    }
    if stop.events != u64::MAX {
        f = f.max(events as f64 / stop.events as f64);
    }
    f.clamp(0.0, 1.0)
}

/// Time averages over the samples of the averaging window, each sample weighted by
/// the time since the one before it.
#[derive(Default)]
struct SampleMeans {
    count: usize,
    weight: f64,
    last_t: f64,
    kinetic: Matrix3<f64>,
    t_tr: f64,
    t_rot: f64,
}

impl SampleMeans {
    fn starting_at(t: f64) -> Self {
        SampleMeans { last_t: t, ..SampleMeans::default() }
    }
    fn add(&mut self, s: &Sample) {
        let w = s.t - self.last_t;
        self.last_t = s.t;
        self.count += 1;
        self.weight += w;
        self.kinetic += w * s.kinetic_tensor;
        self.t_tr += w * s.t_translational;
        self.t_rot += w * s.t_rotational;
    }
    fn mean<T: std::ops::Div<f64, Output = T>>(&self, x: T) -> T {
        x / self.weight
    }
}

/// The next instant to sample at, after `now`.
fn next_sample_stop(sampling: Sampling, t: f64, collisions: u64) -> Stop {
    match sampling {
        Sampling::Time(dt) => {
            let next = ((t / dt).floor() + 1.0) * dt;
            Stop::at_time(if next > t { next } else { next + dt })
        }
        Sampling::Collisions(every) => {
            Stop { collisions: (collisions / every + 1) * every, ..Stop::at_time(f64::INFINITY) }
        }
    }
}

/// What the engine reports to during a run: collision statistics and, with walls,
/// the momentum into each plate.
struct Recorder {
    stats: CollisionStats,
    free: FreeTimes,
    progress: ProgressWatch,
    stress: Option<WallStress>,
    transducer: Option<Transducer>,
}

/// A stress transducer at the centre of each plate, moving with it: the stress of
/// the hemispheres whose centres lie on it, over their share of the plate's area.
struct Transducer {
    covers: [Vec<bool>; 2],
    stress: WallStress,
}

impl Transducer {
    fn new(walls: &Couette, per_plate: usize, diameter: f64, bin: f64, lengths: [f64; 3]) -> Self {
        let centre = Vec3::new(0.5 * lengths[0], 0.5 * lengths[1], 0.0);
        let wrap = |d: f64, l: f64| d - l * (d / l).round();
        let covers = [Plate::Bottom, Plate::Top].map(|plate| {
            (0..per_plate)
                .map(|k| {
                    // the plate frame is the lab frame at t = 0
                    let r = walls.sphere_position(plate, k, 0.0);
                    wrap(r.x - centre.x, lengths[0]).hypot(wrap(r.y - centre.y, lengths[1])) <= 0.5 * diameter
                })
                .collect::<Vec<bool>>()
        });
        // each plate's transducer covers its own hemispheres (their jitter differs)
        let share = lengths[0] * lengths[1] / per_plate.max(1) as f64;
        let area = covers.clone().map(|c| c.iter().filter(|&&x| x).count().max(1) as f64 * share);
        Transducer { covers, stress: WallStress::with_areas(bin, area) }
    }

    fn hemispheres(&self) -> [usize; 2] {
        self.covers.clone().map(|c| c.iter().filter(|&&x| x).count())
    }
}

impl Observer for Recorder {
    #[inline]
    fn collision(&mut self, record: &crate::engine::CollisionRecord) {
        self.stats.collision(record);
        let (mut free, mut short) = (0, 0);
        for tau in [record.free_time_i, record.free_time_j].into_iter().flatten() {
            free += 1;
            short += u64::from(self.free.add(tau, record.normal_speed, false));
        }
        self.progress.collision(record.t, record.i, Some(record.j), free, short);
    }

    #[inline]
    fn wall(&mut self, record: &WallRecord) {
        self.stats.wall(record);
        let short = record.free_time.map(|tau| self.free.add(tau, record.normal_speed, true));
        self.progress.collision(record.t, record.i, None, u64::from(short.is_some()), u64::from(short == Some(true)));
        if let Some(s) = &mut self.stress {
            s.add(record.t, record.plate, record.dp_plate.z);
        }
        if let Some(t) = &mut self.transducer {
            if t.covers[record.plate as usize].get(record.sphere as usize) == Some(&true) {
                t.stress.add(record.t, record.plate, record.dp_plate.z);
            }
        }
    }
}

/// The mean over the snapshots from `from_t_star` on of profiles of `bins` layers;
/// a layer's velocity and Q6 over the snapshots that have them.
fn window_mean(profiles: &[ProfileRow], from_t_star: f64, bins: usize) -> Vec<ProfileRow> {
    let snapshots: Vec<&[ProfileRow]> =
        profiles.chunks(bins.max(1)).filter(|s| s.first().is_some_and(|r| r.t_star >= from_t_star)).collect();
    let Some(first) = snapshots.first() else { return Vec::new() };
    let n = snapshots.len() as f64;
    let mid = 0.5 * (first[0].t_star + snapshots[snapshots.len() - 1][0].t_star);
    let mean_of = |values: Vec<f64>| (!values.is_empty()).then(|| values.iter().sum::<f64>() / values.len() as f64);
    (0..first.len())
        .map(|k| ProfileRow {
            t_star: mid,
            z_star: first[k].z_star,
            solid_fraction: snapshots.iter().map(|s| s[k].solid_fraction).sum::<f64>() / n,
            vx_star: mean_of(snapshots.iter().filter_map(|s| s[k].vx_star).collect()),
            temperature_star: mean_of(snapshots.iter().filter_map(|s| s[k].temperature_star).collect()),
            q6: mean_of(snapshots.iter().filter_map(|s| s[k].q6).collect()),
        })
        .collect()
}

/// Which bound on a job's output (spec::MAX_*) its series have reached, if any.
fn output_limit(recorder: &Recorder, snapshots: &Snapshots, samples: usize, t: f64) -> Option<String> {
    use crate::spec::{MAX_PROFILE_ROWS, MAX_SAMPLES, MAX_SNAPSHOTS, MAX_STRESS_BINS};
    let stress_full = recorder.stress.as_ref().is_some_and(|s| s.is_full(t))
        || recorder.transducer.as_ref().is_some_and(|x| x.stress.is_full(t));
    if stress_full {
        return Some(format!("more than {MAX_STRESS_BINS:e} stress bins: use wider observe.stress_bin_t_star"));
    }
    if snapshots.q6.len() as f64 > MAX_SNAPSHOTS {
        return Some(format!("more than {MAX_SNAPSHOTS:e} Q6 rows: use a longer observe.q6.every_t_star"));
    }
    if snapshots.profiles.len() as f64 > MAX_PROFILE_ROWS {
        return Some(format!("more than {MAX_PROFILE_ROWS:e} profile rows: use fewer bins or a longer every_t_star"));
    }
    if samples as f64 > MAX_SAMPLES {
        return Some(format!("more than {MAX_SAMPLES:e} samples: use a longer observe.sample_every"));
    }
    None
}

/// Couette observables taken from snapshots: Q6 in a slab and profiles.
struct Snapshots {
    q6_every: f64,
    next_q6: f64,
    q6: Vec<Q6Row>,
    last_bonds: u64,
    profiles_every: f64,
    next_profile: f64,
    profiles: Vec<ProfileRow>,
}

fn drive<B: Boundary, S: Surface, F: Field>(
    spec: &JobSpec,
    scene: &Scene,
    boundary: B,
    field: F,
    on_progress: &mut dyn FnMut(&Update) -> Control,
) -> Outcome {
    let started = Instant::now();
    let derived = &scene.derived;
    let couette = derived.kind == SceneKind::Couette;
    let sigma = scene.spheres.diameter;
    let body = Body {
        mass: scene.spheres.mass,
        inertia: K_SOLID_SPHERE * scene.spheres.mass * sigma.powi(2) / 4.0,
        gravity: field.g(),
    };
    let sheared = derived.shear_rate > 0.0;
    let t_star_scale = 0.5 * derived.shear_rate;
    let area = derived.lx * derived.ly;
    let p_star_scale = 1.0 / (spec.scene.density * sigma * sigma * derived.shear_rate.powi(2));
    let stress_bin = spec.observe.stress_bin_t_star / t_star_scale;
    let m = &spec.material;
    let hertz = Hertz::new(scene.spheres.mass, sigma, m.youngs_modulus, m.poisson_ratio);
    let mut recorder = Recorder {
        stats: CollisionStats::default(),
        free: FreeTimes::new(hertz),
        progress: ProgressWatch::new(scene.positions.len()),
        stress: couette.then(|| WallStress::new(stress_bin, area)),
        transducer: match (&scene.geometry, spec.observe.transducer_diameter) {
            (Geometry::Couette { walls, .. }, Some(d)) => {
                let per_plate = derived.wall_spheres.unwrap_or(0);
                Some(Transducer::new(walls, per_plate, d, stress_bin, [derived.lx, derived.ly, derived.lz]))
            }
            _ => None,
        },
    };
    let mut series = Vec::new();
    let mut means = SampleMeans::default();
    let mut summary = Summary::empty(spec, derived);

    let start = Start { positions: &scene.positions, velocities: &scene.velocities, spins: &scene.spins };
    let mut engine = match Engine::<B, S, F>::new(start, boundary, field, scene.law, scene.spheres, scene.limits) {
        Ok(e) => e,
        Err(f) => {
            summary.status = Status::Failed;
            summary.error = Some(ErrorReport { code: f.code().into(), message: f.to_string() });
            return Outcome {
                summary,
                series,
                stress: Vec::new(),
                transducer: Vec::new(),
                stress_analysis: None,
                q6: Vec::new(),
                profiles: Vec::new(),
                profile_mean: Vec::new(),
                free_times: Vec::new(),
                final_state: Snapshot::default(),
            };
        }
    };
    let take =
        |e: &Engine<B, S, F>| sample(e.time(), e.particles(), e.spins(), body, |z| e.boundary().streaming_velocity(z));
    let row = |s: &Sample, stats: &CollisionStats, e: &Engine<B, S, F>| SeriesRow {
        t: s.t,
        collisions: e.counters().collisions,
        translational: s.translational,
        rotational: s.rotational,
        potential: s.potential,
        dissipated: stats.dissipated_total,
        plate_work: e.counters().boundary_work,
        t_translational: s.t_translational,
        t_rotational: s.t_rotational,
    };
    let q6_spec = &spec.observe.q6;
    let z_star = |z: f64| (z - 0.5 * derived.lz) / derived.lx;
    let q6_now = |e: &Engine<B, S, F>| {
        let mut q = BondOrder::new(6);
        let positions: Vec<Vec3> = e.particles().iter().map(|p| p.r).collect();
        for_each_bond(&positions, e.boundary(), q6_spec.cutoff * sigma, |bond, mid| {
            let zs = z_star(mid.z);
            if zs >= q6_spec.z_star[0] && zs <= q6_spec.z_star[1] {
                q.add(bond);
            }
        });
        Q6Row {
            t_star: derived.t_star(e.time()),
            q6: q.value(),
            bonds: q.bonds(),
            random_reference: q.random_reference(),
        }
    };
    let profile_now = |e: &Engine<B, S, F>| {
        let positions: Vec<Vec3> = e.particles().iter().map(|p| p.r).collect();
        let velocities: Vec<Vec3> = e.particles().iter().map(|p| p.v).collect();
        let layers = profiles::Layers { lz: derived.lz, bins: spec.observe.profiles.bins as usize };
        profiles::profile(&positions, &velocities, sigma, area, layers, e.boundary(), q6_spec.cutoff * sigma)
            .into_iter()
            .map(|layer| ProfileRow {
                t_star: derived.t_star(e.time()),
                z_star: z_star(layer.z),
                solid_fraction: layer.solid_fraction,
                vx_star: layer.vx.map(|vx| vx / derived.plate_speed),
                temperature_star: layer.temperature.map(|t| t / derived.plate_speed.powi(2)),
                q6: layer.q6,
            })
            .collect::<Vec<_>>()
    };
    let mut snapshots = Snapshots {
        q6_every: spec.observe.q6.every_t_star / t_star_scale,
        next_q6: f64::INFINITY,
        q6: Vec::new(),
        last_bonds: 0,
        profiles_every: spec.observe.profiles.every_t_star / t_star_scale,
        next_profile: f64::INFINITY,
        profiles: Vec::new(),
    };
    if couette {
        let q = q6_now(&engine);
        snapshots.last_bonds = q.bonds;
        snapshots.q6.push(q);
        snapshots.profiles.extend(profile_now(&engine));
        snapshots.next_q6 = snapshots.q6_every;
        snapshots.next_profile = snapshots.profiles_every;
    }
    let first = take(&engine);
    series.push(row(&first, &recorder.stats, &engine));
    let half = halfway(scene.stop);
    let mut averaging = false;
    // stress bins and Q6 rows already handed to `on_progress`
    let mut streamed = (0usize, 0usize);
    let mut next_sample = next_sample_stop(scene.sampling, 0.0, 0);
    let mut recent = RecentRate::default();
    loop {
        let counters = *engine.counters();
        let mut target = scene.stop.min(next_sample).min(Stop::at_time(snapshots.next_q6.min(snapshots.next_profile)));
        target.events = target.events.min(counters.events() + EVENTS_PER_CHUNK);
        if !averaging {
            target = target.min(half);
        }
        if let Err(f) = engine.advance(target, &mut recorder) {
            summary.status = Status::Failed;
            summary.error = Some(ErrorReport { code: f.code().into(), message: f.to_string() });
            break;
        }
        // a run whose length validation could not know (events, collisions) stops
        // when its series reach their bounds
        if let Some(message) = output_limit(&recorder, &snapshots, series.len(), engine.time()) {
            summary.status = Status::Failed;
            summary.error = Some(ErrorReport { code: "output_limit".into(), message });
            break;
        }
        let remaining = scene.stop.t.is_finite().then(|| scene.stop.t - engine.time());
        let wall = scene.limits.max_wall_seconds.map(|limit| (started.elapsed().as_secs_f64(), limit));
        if let Some(message) = recorder.progress.stalled(remaining, wall) {
            summary.status = Status::Failed;
            summary.error = Some(ErrorReport { code: "stalled".into(), message });
            break;
        }
        let t = engine.time();
        if !averaging && half.reached(t, engine.counters()) {
            averaging = true;
            recorder.stats.reset(t);
            recorder.free.reset();
            means = SampleMeans::starting_at(t);
        }
        let done = scene.stop.reached(t, engine.counters());
        if next_sample.reached(t, engine.counters()) || done {
            engine.sync();
            let s = take(&engine);
            if averaging {
                means.add(&s);
            }
            series.push(row(&s, &recorder.stats, &engine));
            next_sample = next_sample_stop(scene.sampling, t, engine.counters().collisions);
        }
        if t >= snapshots.next_q6 {
            engine.sync();
            let q = q6_now(&engine);
            snapshots.last_bonds = q.bonds;
            snapshots.q6.push(q);
            snapshots.next_q6 += snapshots.q6_every;
        }
        if t >= snapshots.next_profile {
            engine.sync();
            snapshots.profiles.extend(profile_now(&engine));
            snapshots.next_profile += snapshots.profiles_every;
        }
        if done {
            break;
        }
        let c = engine.counters();
        let wall = started.elapsed().as_secs_f64();
        let fraction = fraction_done(&scene.stop, t, c.collisions, c.events());
        let progress = Progress {
            t,
            t_star: sheared.then(|| derived.t_star(t)),
            events: c.events(),
            events_per_second: c.events() as f64 / wall.max(1e-9),
            fraction,
            wall_seconds: wall,
            recent_rate: recent.push(wall, fraction),
        };
        let stress_now = recorder
            .stress
            .as_ref()
            .map(|s| s.rows_from(streamed.0, t, p_star_scale, t_star_scale))
            .unwrap_or_default();
        let update = Update { progress, stress: &stress_now, q6: &snapshots.q6[streamed.1..] };
        streamed = (streamed.0 + stress_now.len(), snapshots.q6.len());
        if on_progress(&update) == Control::Cancel {
            summary.status = Status::Canceled;
            break;
        }
    }
    engine.sync();
    let last = take(&engine);
    let stats = &recorder.stats;
    let wall_seconds = started.elapsed().as_secs_f64();
    let c = *engine.counters();
    let n = derived.particles as f64;
    let mass = body.mass;
    let e0 = first.translational + first.rotational + first.potential;
    let e_end = last.translational + last.rotational + last.potential;
    let residual = (e_end - e0 - c.boundary_work - c.hop_energy + stats.dissipated_total) / e0.max(f64::MIN_POSITIVE);
    let mut dp = last.momentum - first.momentum;
    if sheared {
        dp.x = 0.0; // the sliding faces or plates exchange x momentum
    }
    let thermal_momentum = n * mass * (first.t_translational / mass).sqrt();
    let t = engine.time();
    let window = t - stats.since;
    let volume = derived.lx * derived.ly * derived.lz;
    let t_mean = means.mean(means.t_tr);
    let has_window = window > 0.0 && means.weight > 0.0;
    let stress_rows = recorder.stress.as_ref().map(|s| s.rows(t, p_star_scale, t_star_scale)).unwrap_or_default();
    let window_rows: Vec<StressRow> = stress_rows.iter().filter(|r| r.t >= stats.since).copied().collect();
    let stress_analysis =
        (couette && window_rows.len() >= 2).then(|| wall_stress::analyse(&window_rows, spec.observe.stress_bin_t_star));
    let transducer_rows =
        recorder.transducer.as_ref().map(|x| x.stress.rows(t, p_star_scale, t_star_scale)).unwrap_or_default();
    let transducer = recorder.transducer.as_ref().zip(spec.observe.transducer_diameter).map(|(x, diameter)| {
        let window: Vec<&StressRow> = transducer_rows.iter().filter(|r| r.t >= stats.since).collect();
        let plate =
            |f: fn(&StressRow) -> f64| wall_stress::plate_stress(&window.iter().map(|r| f(r)).collect::<Vec<_>>());
        TransducerSummary {
            diameter,
            hemispheres: x.hemispheres(),
            top: plate(|r| r.p_star_top),
            bottom: plate(|r| r.p_star_bottom),
        }
    });
    summary = Summary {
        events: c.events(),
        collisions: c.collisions,
        wall_collisions: c.wall_collisions,
        cell_crossings: c.crossings,
        stale_predictions: c.stale,
        rescans: c.rescans,
        wall_seconds,
        events_per_second: c.events() as f64 / wall_seconds.max(1e-9),
        collisions_per_second: c.collisions as f64 / wall_seconds.max(1e-9),
        engine_bytes_per_particle: engine.heap_bytes() as f64 / n,
        t,
        t_star: sheared.then(|| derived.t_star(t)),
        energy: EnergyReport {
            translational: last.translational,
            rotational: last.rotational,
            potential: last.potential,
            dissipated: stats.dissipated_total,
            plate_work: c.boundary_work,
            hop_energy: c.hop_energy,
            initial: e0,
            residual,
        },
        momentum_drift: (!couette).then(|| dp.norm() / thermal_momentum.max(f64::MIN_POSITIVE)),
        overlap: OverlapReport {
            corrections: c.overlap_corrections,
            max_relative: c.max_overlap.max(0.0),
            wall_escapes: c.wall_escapes,
            hop_kicks: c.hop_kicks,
        },
        averaging: AveragingWindow { from_t: stats.since, to_t: t, samples: means.count, collisions: stats.collisions },
        pressure_reduced: (has_window && derived.kind == SceneKind::Box)
            .then(|| 1.0 + stats.virial.trace() / (3.0 * n * t_mean * window)),
        mean_free_time: recorder.free.mean(),
        stress_tensor: (has_window && derived.kind == SceneKind::LeesEdwards).then(|| {
            let p = (means.mean(means.kinetic) + stats.virial / window) / volume;
            [[p[(0, 0)], p[(0, 1)], p[(0, 2)]], [p[(1, 0)], p[(1, 1)], p[(1, 2)]], [p[(2, 0)], p[(2, 1)], p[(2, 2)]]]
        }),
        temperature: (has_window && derived.kind == SceneKind::LeesEdwards).then_some(t_mean),
        rotational_ratio: (S::ROUGH && has_window).then(|| means.t_rot / means.t_tr),
        sticking_fraction: (S::ROUGH && stats.collisions > 0).then(|| stats.sticking as f64 / stats.collisions as f64),
        stress: stress_analysis.as_ref().map(|a| StressSummary {
            top: a.top.clone(),
            bottom: a.bottom.clone(),
            weight_star: n * mass * body.gravity / area * p_star_scale,
        }),
        q6: couette.then(|| Q6Summary {
            initial: snapshots.q6.first().and_then(|q| q.q6),
            last: snapshots.q6.last().and_then(|q| q.q6),
            bonds_final: snapshots.last_bonds,
            random_reference: snapshots.q6.last().and_then(|q| q.random_reference),
        }),
        load: engine.boundary().load_report().zip(spec.scene.load.as_ref()).map(|(r, spec_load)| LoadSummary {
            imposed_stress: spec_load.force / area,
            imposed_p_star: spec_load.force / area * p_star_scale,
            mean_gap: r.gap_time / r.time.max(f64::MIN_POSITIVE),
            gap_min: r.z_min,
            gap_max: r.z_max,
            updates: r.updates,
            spring_impulse_error: r.spring_impulse_error / r.spring_impulse.max(f64::MIN_POSITIVE),
            delayed_displacement: r.delayed_displacement / sigma,
        }),
        free_times: recorder
            .free
            .mean()
            .zip(recorder.free.fraction_shorter_than_contact())
            .map(|(mean, shorter_than_contact)| FreeTimeSummary { mean, shorter_than_contact }),
        transducer,
        progress: ProgressReport {
            windows: recorder.progress.windows(),
            cluster: recorder.progress.cluster(&engine.particles().iter().map(|p| p.r).collect::<Vec<_>>()),
        },
        ..summary
    };
    let p = engine.particles();
    let mid_gap = Vec3::new(0.0, 0.0, if couette { 0.5 * derived.lz } else { 0.0 });
    let final_state = Snapshot {
        lengths: [derived.lx, derived.ly, derived.lz],
        positions: p.iter().map(|p| p.r - mid_gap).collect(),
        velocities: p.iter().map(|p| p.v).collect(),
        spins: engine.spins().to_vec(),
        // from the engine's boundary, which ran (a load moves the top plate)
        walls: engine.boundary().wall_spheres(t).into_iter().map(|(r, v)| (r - mid_gap, v)).collect(),
    };
    Outcome {
        summary,
        series,
        stress: stress_rows,
        transducer: transducer_rows,
        stress_analysis,
        q6: snapshots.q6,
        profile_mean: window_mean(
            &snapshots.profiles,
            derived.t_star(stats.since),
            spec.observe.profiles.bins as usize,
        ),
        profiles: snapshots.profiles,
        free_times: recorder.free.density(),
        final_state,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A run slow for its first minute (1 % per 10 s) and then ten times faster: the
    /// estimate follows the recent rate, the average since the start would not.
    #[test]
    fn the_eta_follows_the_recent_rate() {
        let mut recent = RecentRate::default();
        let (mut fraction, mut last) = (0.0, None);
        for k in 1..=90 {
            fraction += if k <= 60 { 0.001 } else { 0.01 };
            last = Some(Progress {
                t: 0.0,
                t_star: None,
                events: 0,
                events_per_second: 0.0,
                fraction,
                wall_seconds: k as f64,
                recent_rate: recent.push(k as f64, fraction),
            });
            if k < 30 {
                assert_eq!(last.unwrap().recent_rate, None);
            }
        }
        let p = last.unwrap();
        // 0.64 of the run left at 0.01 per second
        assert!((p.recent_rate.unwrap() - 0.01).abs() < 1e-12, "{:?}", p.recent_rate);
        assert!((p.eta_seconds().unwrap() - 64.0).abs() < 1e-9, "{:?}", p.eta_seconds());
        let average = Progress { recent_rate: None, ..p };
        assert!(average.eta_seconds().unwrap() > 100.0);
    }
}
