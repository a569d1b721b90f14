//! One job from spec to outcome: build the scene, drive the engine between sample
//! instants, average in the second half of the run, and report cost and error
//! beside the results. No I/O: the caller writes files and shows progress.

use std::time::Instant;

use nalgebra::Matrix3;
use serde::Serialize;

use crate::engine::boundary::{Boundary, LeesEdwards, Periodic};
use crate::engine::{Engine, Failure, Rough, Smooth, Stop, Surface};
use crate::observe::{sample, CollisionStats, Sample};
use crate::physics::{Vec3, K_SOLID_SPHERE};
use crate::scene::{self, Derived, Geometry, Sampling, Scene, SceneError};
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

#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct ErrorReport {
    pub code: String,
    pub message: String,
}

#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct EnergyReport {
    /// at the end, J
    pub translational: f64,
    pub rotational: f64,
    /// by collisions since the start, J
    pub dissipated: f64,
    /// done on the particles by plates or sliding boundaries, J
    pub plate_work: f64,
    /// at the start, J
    pub initial: f64,
    /// (E_end − E_initial − plate_work + dissipated) / E_initial: roundoff only
    pub residual: f64,
}

#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct OverlapReport {
    pub corrections: u64,
    pub max_relative: f64,
}

#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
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
    pub cell_crossings: u64,
    pub stale_predictions: u64,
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
    /// |ΔP| / (N m sqrt(⟨v²⟩/3)) of the conserved momentum components
    pub momentum_drift: f64,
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
}

/// One row of `energy.csv` and `temperature.csv`.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct SeriesRow {
    pub t: f64,
    /// pair collisions so far
    pub collisions: u64,
    pub translational: f64,
    pub rotational: f64,
    pub dissipated: f64,
    pub plate_work: f64,
    pub t_translational: f64,
    pub t_rotational: f64,
}

/// The final particle state.
#[derive(Clone, Debug, PartialEq, Default)]
pub struct FinalState {
    pub lengths: [f64; 3],
    pub positions: Vec<Vec3>,
    pub velocities: Vec<Vec3>,
    pub spins: Vec<Vec3>,
}

#[derive(Clone, Debug)]
pub struct Outcome {
    pub summary: Summary,
    pub series: Vec<SeriesRow>,
    pub final_state: FinalState,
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
}

impl Progress {
    /// Estimated wall seconds left.
    pub fn eta_seconds(&self) -> Option<f64> {
        (self.fraction > 0.0).then(|| self.wall_seconds * (1.0 - self.fraction) / self.fraction)
    }
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Control {
    Continue,
    Cancel,
}

/// Runs `spec` to its end, calling `on_progress` about every 0.1 s of work.
pub fn run(
    spec: &JobSpec,
    capacity: Capacity,
    on_progress: &mut dyn FnMut(&Progress) -> Control,
) -> Result<Outcome, SceneError> {
    let scene = scene::build(spec, capacity)?;
    let rough = scene.law.friction > 0.0;
    let outcome = match (scene.geometry, rough) {
        (Geometry::Periodic { lengths }, false) => {
            drive::<_, Smooth>(spec, &scene, Periodic::new(lengths), on_progress)
        }
        (Geometry::Periodic { lengths }, true) => drive::<_, Rough>(spec, &scene, Periodic::new(lengths), on_progress),
        (Geometry::LeesEdwards { lengths, shear_rate }, false) => {
            drive::<_, Smooth>(spec, &scene, LeesEdwards::new(lengths, shear_rate), on_progress)
        }
        (Geometry::LeesEdwards { lengths, shear_rate }, true) => {
            drive::<_, Rough>(spec, &scene, LeesEdwards::new(lengths, shear_rate), on_progress)
        }
    };
    Ok(outcome)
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

fn drive<B: Boundary, S: Surface>(
    spec: &JobSpec,
    scene: &Scene,
    boundary: B,
    on_progress: &mut dyn FnMut(&Progress) -> Control,
) -> Outcome {
    let started = Instant::now();
    let derived = &scene.derived;
    let mass = scene.spheres.mass;
    let inertia = K_SOLID_SPHERE * mass * scene.spheres.diameter.powi(2) / 4.0;
    let sheared = derived.shear_rate > 0.0;
    let mut stats = CollisionStats::default();
    let mut series = Vec::new();
    let mut means = SampleMeans::default();
    let mut status = Status::Succeeded;
    let mut error = None;

    let engine = Engine::<B, S>::new(
        &scene.positions,
        &scene.velocities,
        &scene.spins,
        boundary,
        scene.law,
        scene.spheres,
        scene.limits,
    );
    let mut engine = match engine {
        Ok(e) => e,
        Err(f) => return failed_before_start(spec, scene, f),
    };
    let take = |e: &Engine<B, S>| {
        sample(e.time(), e.particles(), e.spins(), mass, inertia, |z| e.boundary().streaming_velocity(z))
    };
    let first = take(&engine);
    let row = |s: &Sample, stats: &CollisionStats, e: &Engine<B, S>| SeriesRow {
        t: s.t,
        collisions: e.counters().collisions,
        translational: s.translational,
        rotational: s.rotational,
        dissipated: stats.dissipated_total,
        plate_work: e.counters().boundary_work,
        t_translational: s.t_translational,
        t_rotational: s.t_rotational,
    };
    series.push(row(&first, &stats, &engine));
    let half = halfway(scene.stop);
    let mut averaging = false;
    let mut next_sample = next_sample_stop(scene.sampling, 0.0, 0);
    loop {
        let counters = *engine.counters();
        let mut target = scene.stop.min(next_sample);
        target.events = target.events.min(counters.events() + EVENTS_PER_CHUNK);
        if !averaging {
            target = target.min(half);
        }
        if let Err(f) = engine.advance(target, &mut stats) {
            status = Status::Failed;
            error = Some(ErrorReport { code: f.code().into(), message: f.to_string() });
            break;
        }
        let t = engine.time();
        if !averaging && half.reached(t, engine.counters()) {
            averaging = true;
            stats.reset(t);
            means = SampleMeans::starting_at(t);
        }
        let done = scene.stop.reached(t, engine.counters());
        if next_sample.reached(t, engine.counters()) || done {
            engine.sync();
            let s = take(&engine);
            if averaging {
                means.add(&s);
            }
            series.push(row(&s, &stats, &engine));
            next_sample = next_sample_stop(scene.sampling, t, engine.counters().collisions);
        }
        if done {
            break;
        }
        let c = engine.counters();
        let wall = started.elapsed().as_secs_f64();
        let progress = Progress {
            t,
            t_star: sheared.then(|| derived.t_star(t)),
            events: c.events(),
            events_per_second: c.events() as f64 / wall.max(1e-9),
            fraction: fraction_done(&scene.stop, t, c.collisions, c.events()),
            wall_seconds: wall,
        };
        if on_progress(&progress) == Control::Cancel {
            status = Status::Canceled;
            break;
        }
    }
    engine.sync();
    let last = take(&engine);
    let wall_seconds = started.elapsed().as_secs_f64();
    let c = *engine.counters();
    let n = derived.particles as f64;
    let e0 = first.translational + first.rotational;
    let e_end = last.translational + last.rotational;
    let residual = (e_end - e0 - c.boundary_work + stats.dissipated_total) / e0.max(f64::MIN_POSITIVE);
    let mut dp = last.momentum - first.momentum;
    if sheared {
        dp.x = 0.0; // the sliding faces exchange x momentum
    }
    let thermal_momentum = n * mass * (first.t_translational / mass).sqrt();
    let t = engine.time();
    let window = t - stats.since;
    let volume = derived.lx * derived.ly * derived.lz;
    let t_mean = means.mean(means.t_tr);
    let has_window = window > 0.0 && means.weight > 0.0;
    let pressure_reduced = (has_window && derived.kind == SceneKind::Box)
        .then(|| 1.0 + stats.virial.trace() / (3.0 * n * t_mean * window));
    let stress_tensor = (has_window && derived.kind == SceneKind::LeesEdwards).then(|| {
        let p = (means.mean(means.kinetic) + stats.virial / window) / volume;
        [[p[(0, 0)], p[(0, 1)], p[(0, 2)]], [p[(1, 0)], p[(1, 1)], p[(1, 2)]], [p[(2, 0)], p[(2, 1)], p[(2, 2)]]]
    });
    let summary = Summary {
        name: spec.name.clone(),
        status,
        error,
        scene: derived.clone(),
        events: c.events(),
        collisions: c.collisions,
        cell_crossings: c.crossings,
        stale_predictions: c.stale,
        wall_seconds,
        events_per_second: c.events() as f64 / wall_seconds.max(1e-9),
        collisions_per_second: c.collisions as f64 / wall_seconds.max(1e-9),
        engine_bytes_per_particle: engine.heap_bytes() as f64 / n,
        peak_memory_bytes: None,
        t,
        t_star: sheared.then(|| derived.t_star(t)),
        energy: EnergyReport {
            translational: last.translational,
            rotational: last.rotational,
            dissipated: stats.dissipated_total,
            plate_work: c.boundary_work,
            initial: e0,
            residual,
        },
        momentum_drift: dp.norm() / thermal_momentum.max(f64::MIN_POSITIVE),
        overlap: OverlapReport { corrections: c.overlap_corrections, max_relative: c.max_overlap.max(0.0) },
        averaging: AveragingWindow { from_t: stats.since, to_t: t, samples: means.count, collisions: stats.collisions },
        pressure_reduced,
        mean_free_time: stats.mean_free_time(),
        stress_tensor,
        temperature: (has_window && derived.kind == SceneKind::LeesEdwards).then_some(t_mean),
        rotational_ratio: (S::ROUGH && has_window).then(|| means.t_rot / means.t_tr),
    };
    let p = engine.particles();
    let final_state = FinalState {
        lengths: [derived.lx, derived.ly, derived.lz],
        positions: p.iter().map(|p| p.r).collect(),
        velocities: p.iter().map(|p| p.v).collect(),
        spins: engine.spins().to_vec(),
    };
    Outcome { summary, series, final_state }
}

fn failed_before_start(spec: &JobSpec, scene: &Scene, f: Failure) -> Outcome {
    let zero_energy = EnergyReport {
        translational: 0.0,
        rotational: 0.0,
        dissipated: 0.0,
        plate_work: 0.0,
        initial: 0.0,
        residual: 0.0,
    };
    let summary = Summary {
        name: spec.name.clone(),
        status: Status::Failed,
        error: Some(ErrorReport { code: f.code().into(), message: f.to_string() }),
        scene: scene.derived.clone(),
        events: 0,
        collisions: 0,
        cell_crossings: 0,
        stale_predictions: 0,
        wall_seconds: 0.0,
        events_per_second: 0.0,
        collisions_per_second: 0.0,
        engine_bytes_per_particle: 0.0,
        peak_memory_bytes: None,
        t: 0.0,
        t_star: None,
        energy: zero_energy,
        momentum_drift: 0.0,
        overlap: OverlapReport { corrections: 0, max_relative: 0.0 },
        averaging: AveragingWindow { from_t: 0.0, to_t: 0.0, samples: 0, collisions: 0 },
        pressure_reduced: None,
        mean_free_time: None,
        stress_tensor: None,
        temperature: None,
        rotational_ratio: None,
    };
    Outcome { summary, series: Vec::new(), final_state: FinalState::default() }
}
