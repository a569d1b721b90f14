//! One job from spec to outcome: build the scene, drive the engine between sample
//! instants, average in the second half of the run, and report cost and error
//! beside the results. No I/O: the caller writes files and shows progress.

mod progress;
mod record;
mod report;
mod schedule;

pub use progress::{Control, Progress, Update, RECENT_SECONDS};
pub use report::*;

use std::time::Instant;

use crate::engine::boundary::{Boundary, LeesEdwards, Periodic};
use crate::engine::field::{Field, Gravity, NoGravity};
use crate::engine::{Engine, Rough, Smooth, Start, Stop, Surface};
use crate::observe::bond_order::{for_each_bond, BondOrder};
use crate::observe::free_times::{FreeTimes, Hertz};
use crate::observe::progress::ProgressWatch;
use crate::observe::wall_stress::{self, StressRow, WallStress};
use crate::observe::{profiles, sample, Body, CollisionStats, Sample};
use crate::physics::{Vec3, K_SOLID_SPHERE};
use crate::scene::{self, Geometry, Scene, SceneError, Snapshot};
use crate::spec::{Capacity, JobSpec, SceneKind};
use progress::RecentRate;
use record::{output_limit, window_mean, Recorder, SampleMeans, Snapshots, Transducer};
use schedule::{fraction_done, halfway, next_sample_stop};

/// Events between two progress reports (and cancellation checks): about 0.1 s.
const EVENTS_PER_CHUNK: u64 = 100_000;

/// Runs `spec` to its end, calling `on_progress` about every 0.1 s of work with the
/// progress and the stress bins and Q6 values completed since the last call;
/// `restart` is the snapshot a `restart` start continues from.
pub fn run(
    spec: &JobSpec,
    capacity: Capacity,
    restart: Option<&Snapshot>,
    on_progress: &mut dyn FnMut(&Update) -> Control,
) -> Result<Outcome, SceneError> {
    // setup (a packing) answers cancel and shutdown too
    let setup = Instant::now();
    let mut stop = || on_progress(&Update::setup(setup.elapsed().as_secs_f64())) == Control::Cancel;
    let scene = scene::build_stoppable(spec, capacity, restart, &mut stop)?;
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
