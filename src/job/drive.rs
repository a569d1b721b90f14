//! The loop of one run: the engine advanced chunk by chunk to the next sample,
//! snapshot or stop, its observers fed, the limits checked and progress reported;
//! then the outcome, averaged over the second half of the run.

use std::time::Instant;

use super::probes::Snapshots;
use super::progress::{eta_seconds, Control, Progress, RecentRate, Update};
use super::record::{output_limit, Recorder, SampleMeans, Transducer};
use super::report::*;
use super::schedule::{fraction_done, halfway, next_sample_stop};
use crate::engine::boundary::Boundary;
use crate::engine::field::Field;
use crate::engine::lists::Search;
use crate::engine::{Engine, Failure, Start, Stop, Surface};
use crate::observe::free_times::{FreeTimes, Hertz};
use crate::observe::progress::ProgressWatch;
use crate::observe::wall_stress::{self, StressAnalysis, StressRow, WallStress};
use crate::observe::{sample, Body, CollisionStats, Sample};
use crate::physics::{Vec3, K_SOLID_SPHERE};
use crate::scene::{Geometry, Scene, Snapshot};
use crate::spec::{JobSpec, SceneKind};

/// Events between two progress reports (and cancellation checks): about 0.1 s.
const EVENTS_PER_CHUNK: u64 = 100_000;

/// Runs a built scene to its end (or its failure, or a cancel) and reports it.
pub(super) fn drive<B: Boundary, S: Surface, F: Field, N: Search>(
    spec: &JobSpec,
    scene: &Scene,
    boundary: B,
    field: F,
    search: N,
    on_progress: &mut dyn FnMut(&Update) -> Control,
) -> Outcome {
    match Run::<B, S, F, N>::start(spec, scene, boundary, field, search) {
        Ok(mut run) => {
            let ending = run.advance(on_progress);
            run.finish(ending)
        }
        Err(f) => {
            let mut summary = Summary::empty(spec, &scene.derived);
            summary.status = Status::Failed;
            summary.error = Some(failure_report(&f));
            Outcome::empty(summary)
        }
    }
}

/// How the loop ended.
enum Ending {
    Done,
    Canceled,
    Failed(ErrorReport),
}

fn failure_report(f: &Failure) -> ErrorReport {
    ErrorReport { code: f.code().into(), message: f.to_string() }
}

/// A run in progress: the engine, what it reports to, and the series so far.
struct Run<'a, B: Boundary, S: Surface, F: Field, N: Search> {
    spec: &'a JobSpec,
    scene: &'a Scene,
    engine: Engine<B, S, F, N>,
    recorder: Recorder,
    snapshots: Snapshots,
    series: Vec<SeriesRow>,
    /// time averages over the second half
    means: SampleMeans,
    first: Sample,
    body: Body,
    /// P* per pascal, 1/ρσ²γ²
    p_star_scale: f64,
    /// what was already handed to `on_progress`
    streamed: Streamed,
    started: Instant,
}

impl<'a, B: Boundary, S: Surface, F: Field, N: Search> Run<'a, B, S, F, N> {
    fn start(spec: &'a JobSpec, scene: &'a Scene, boundary: B, field: F, search: N) -> Result<Self, Failure> {
        let started = Instant::now();
        let derived = &scene.derived;
        let sigma = scene.spheres.diameter;
        let body = Body {
            mass: scene.spheres.mass,
            inertia: K_SOLID_SPHERE * scene.spheres.mass * sigma.powi(2) / 4.0,
            gravity: field.g(),
        };
        let units = scene.units;
        let p_star_scale = 1.0 / units.stress;
        let start = Start { positions: &scene.positions, velocities: &scene.velocities, spins: &scene.spins };
        let engine = Engine::new(start, boundary, field, scene.law, scene.spheres, scene.limits, search)?;
        let mut snapshots = Snapshots::new(spec, derived, units);
        if derived.kind == SceneKind::Couette {
            snapshots.start(engine.time(), engine.particles(), engine.boundary());
        }
        let mut run = Run {
            spec,
            scene,
            recorder: recorder(spec, scene, units.time(spec.observe.stress_bin_t_star)),
            first: sample(engine.time(), engine.particles(), engine.spins(), body, |z| {
                engine.boundary().streaming_velocity(z)
            }),
            engine,
            snapshots,
            series: Vec::new(),
            means: SampleMeans::default(),
            body,
            p_star_scale,
            streamed: Streamed::default(),
            started,
        };
        run.series.push(run.series_row(&run.first));
        Ok(run)
    }

    /// The state now; the particles must have been brought to the engine's time.
    fn sample(&self) -> Sample {
        let e = &self.engine;
        sample(e.time(), e.particles(), e.spins(), self.body, |z| e.boundary().streaming_velocity(z))
    }

    fn series_row(&self, s: &Sample) -> SeriesRow {
        let c = self.engine.counters();
        SeriesRow {
            t: s.t,
            collisions: c.collisions,
            translational: s.translational,
            rotational: s.rotational,
            potential: s.potential,
            dissipated: self.recorder.stats.dissipated_total,
            plate_work: c.boundary_work,
            t_translational: s.t_translational,
            t_rotational: s.t_rotational,
        }
    }

    /// Advances to the stop in chunks; statistics restart halfway, where the
    /// averaging window begins.
    fn advance(&mut self, on_progress: &mut dyn FnMut(&Update) -> Control) -> Ending {
        let scene = self.scene;
        let half = halfway(scene.stop);
        let mut averaging = false;
        let mut next_sample = next_sample_stop(scene.sampling, 0.0, 0);
        let mut recent = RecentRate::default();
        loop {
            let mut target = scene.stop.min(next_sample).min(Stop::at_time(self.snapshots.next()));
            target.events = target.events.min(self.engine.counters().events() + EVENTS_PER_CHUNK);
            if !averaging {
                target = target.min(half);
            }
            if let Err(f) = self.engine.advance(target, &mut self.recorder) {
                return Ending::Failed(failure_report(&f));
            }
            if let Some(report) = self.limit_reached() {
                return Ending::Failed(report);
            }
            let t = self.engine.time();
            if !averaging && half.reached(t, self.engine.counters()) {
                averaging = true;
                self.recorder.stats.reset(t);
                self.recorder.free.reset();
                self.means = SampleMeans::starting_at(t);
            }
            let done = scene.stop.reached(t, self.engine.counters());
            if next_sample.reached(t, self.engine.counters()) || done {
                self.engine.sync();
                let s = self.sample();
                if averaging {
                    self.means.add(&s);
                }
                self.series.push(self.series_row(&s));
                next_sample = next_sample_stop(scene.sampling, t, self.engine.counters().collisions);
            }
            self.snapshots.take_due(&mut self.engine);
            if done {
                return Ending::Done;
            }
            let progress = self.progress(&mut recent);
            let stress = self.recorder.stress.as_ref();
            let stress_now = stress
                .map(|s| s.rows_from(self.streamed.stress, t, self.p_star_scale, self.scene.units.t_star_rate))
                .unwrap_or_default();
            let snapshots = &self.snapshots;
            let new_positions = snapshots.positions_taken > self.streamed.positions;
            let update = Update {
                progress,
                stress: &stress_now,
                q6: &snapshots.q6[self.streamed.q6..],
                profiles: &snapshots.profiles[self.streamed.profiles..],
                positions: snapshots.positions.as_ref().filter(|_| new_positions),
            };
            self.streamed = Streamed {
                stress: self.streamed.stress + stress_now.len(),
                q6: snapshots.q6.len(),
                profiles: snapshots.profiles.len(),
                positions: snapshots.positions_taken,
            };
            if on_progress(&update) == Control::Cancel {
                return Ending::Canceled;
            }
        }
    }

    /// A bound the run has reached: its output's size (a run whose length
    /// validation could not know), or a stall.
    fn limit_reached(&self) -> Option<ErrorReport> {
        let t = self.engine.time();
        if let Some(message) = output_limit(&self.recorder, &self.snapshots, self.series.len(), t) {
            return Some(ErrorReport { code: "output_limit".into(), message });
        }
        let stop = self.scene.stop;
        let remaining = stop.t.is_finite().then_some(stop.t - t);
        let wall = self.scene.limits.max_wall_seconds.map(|limit| (self.started.elapsed().as_secs_f64(), limit));
        let message = self.recorder.progress.stalled(remaining, wall)?;
        Some(ErrorReport { code: "stalled".into(), message })
    }

    fn progress(&self, recent: &mut RecentRate) -> Progress {
        let (t, c) = (self.engine.time(), self.engine.counters());
        let wall = self.started.elapsed().as_secs_f64();
        let fraction = fraction_done(&self.scene.stop, t, c.collisions, c.events());
        Progress {
            t,
            t_star: self.scene.units.t_star_if_sheared(t),
            events: c.events(),
            events_per_second: c.events() as f64 / wall.max(1e-9),
            fraction,
            wall_seconds: wall,
            eta_seconds: eta_seconds(fraction, wall, recent.push(wall, fraction)),
        }
    }

    /// The outcome: the series, the summary over the averaging window and the
    /// final state.
    fn finish(mut self, ending: Ending) -> Outcome {
        self.engine.sync();
        let last = self.sample();
        let wall_seconds = self.started.elapsed().as_secs_f64();
        let t = self.engine.time();
        let since = self.recorder.stats.since;
        let (p_scale, t_scale) = (self.p_star_scale, self.scene.units.t_star_rate);
        let stress = self.recorder.stress.as_ref().map(|s| s.rows(t, p_scale, t_scale)).unwrap_or_default();
        let window: Vec<StressRow> = stress.iter().filter(|r| r.t >= since).copied().collect();
        let stress_analysis = (self.scene.derived.kind == SceneKind::Couette && window.len() >= 2)
            .then(|| wall_stress::analyse(&window, self.spec.observe.stress_bin_t_star));
        let transducer =
            self.recorder.transducer.as_ref().map(|x| x.stress.rows(t, p_scale, t_scale)).unwrap_or_default();
        let mut summary = self.summary(&last, wall_seconds, stress_analysis.as_ref(), &transducer);
        match ending {
            Ending::Done => {}
            Ending::Canceled => summary.status = Status::Canceled,
            Ending::Failed(report) => {
                summary.status = Status::Failed;
                summary.error = Some(report);
            }
        }
        let bins = self.spec.observe.profiles.bins as usize;
        let final_state = self.final_state();
        Outcome {
            summary,
            series: self.series,
            stress,
            transducer,
            stress_analysis,
            profile_mean: super::report::mean_profile(&self.snapshots.profiles, self.scene.units.t_star(since), bins),
            q6: self.snapshots.q6,
            profiles: self.snapshots.profiles,
            positions: self.snapshots.positions,
            free_times: self.recorder.free.density(),
            final_state,
            streamed: self.streamed,
        }
    }

    /// What `final_state.xyz` keeps (z from mid-gap in a Couette cell), the walls
    /// from the engine's boundary, which ran (a load moves the top plate).
    fn final_state(&self) -> Snapshot {
        let d = &self.scene.derived;
        let p = self.engine.particles();
        let mid_gap = Vec3::new(0.0, 0.0, if d.kind == SceneKind::Couette { 0.5 * d.lz } else { 0.0 });
        let walls = self.engine.boundary().wall_spheres(self.engine.time());
        Snapshot {
            lengths: [d.lx, d.ly, d.lz],
            positions: p.iter().map(|p| p.r - mid_gap).collect(),
            velocities: p.iter().map(|p| p.v).collect(),
            spins: self.engine.spins().to_vec(),
            walls: walls.into_iter().map(|(r, v)| (r - mid_gap, v)).collect(),
        }
    }

    fn summary(
        &self,
        last: &Sample,
        wall_seconds: f64,
        stress: Option<&StressAnalysis>,
        transducer_rows: &[StressRow],
    ) -> Summary {
        let (d, c) = (&self.scene.derived, *self.engine.counters());
        let t = self.engine.time();
        let n = d.particles as f64;
        let couette = d.kind == SceneKind::Couette;
        let area = d.lx * d.ly;
        let stats = &self.recorder.stats;
        let per_second = |count: u64| count as f64 / wall_seconds.max(1e-9);
        Summary {
            events: c.events(),
            collisions: c.collisions,
            wall_collisions: c.wall_collisions,
            cell_crossings: c.crossings,
            list_rebuilds: c.rebuilds,
            neighbour_shell: (N::LISTS).then(|| self.engine.shell()),
            stale_predictions: c.stale,
            rescans: c.rescans,
            wall_seconds,
            events_per_second: per_second(c.events()),
            collisions_per_second: per_second(c.collisions),
            engine_bytes_per_particle: self.engine.heap_bytes() as f64 / n,
            t,
            t_star: self.scene.units.t_star_if_sheared(t),
            energy: self.energy(last),
            momentum_drift: (!couette).then(|| self.momentum_drift(last)),
            overlap: OverlapReport {
                corrections: c.overlap_corrections,
                max_relative: c.max_overlap.max(0.0),
                wall_escapes: c.wall_escapes,
                hop_kicks: c.hop_kicks,
            },
            averaging: AveragingWindow {
                from_t: stats.since,
                to_t: t,
                samples: self.means.count,
                collisions: stats.collisions,
            },
            mean_free_time: self.recorder.free.mean(),
            sticking_fraction: (S::ROUGH && stats.collisions > 0)
                .then(|| stats.sticking as f64 / stats.collisions as f64),
            stress: stress.map(|a| StressSummary {
                top: a.top.clone(),
                bottom: a.bottom.clone(),
                weight_star: n * self.body.mass * self.body.gravity / area * self.p_star_scale,
            }),
            q6: couette.then(|| Q6Summary {
                initial: self.snapshots.q6.first().and_then(|q| q.q6),
                last: self.snapshots.q6.last().and_then(|q| q.q6),
                bonds_final: self.snapshots.last_bonds,
                random_reference: self.snapshots.q6.last().and_then(|q| q.random_reference),
            }),
            load: self.load(),
            free_times: self
                .recorder
                .free
                .mean()
                .zip(self.recorder.free.fraction_shorter_than_contact())
                .map(|(mean, shorter_than_contact)| FreeTimeSummary { mean, shorter_than_contact }),
            transducer: self.transducer(transducer_rows),
            progress: ProgressReport {
                windows: self.recorder.progress.windows(),
                cluster: self
                    .recorder
                    .progress
                    .cluster(&self.engine.particles().iter().map(|p| p.r).collect::<Vec<_>>()),
            },
            ..self.window_averages(Summary::empty(self.spec, d))
        }
    }

    /// The energy balance since the start: the residual of E − E0 − W_plates −
    /// E_hops + E_dissipated, relative to E0.
    fn energy(&self, last: &Sample) -> EnergyReport {
        let c = self.engine.counters();
        let first = &self.first;
        let dissipated = self.recorder.stats.dissipated_total;
        let e0 = first.translational + first.rotational + first.potential;
        let e_end = last.translational + last.rotational + last.potential;
        EnergyReport {
            translational: last.translational,
            rotational: last.rotational,
            potential: last.potential,
            dissipated,
            plate_work: c.boundary_work,
            hop_energy: c.hop_energy,
            initial: e0,
            residual: (e_end - e0 - c.boundary_work - c.hop_energy + dissipated) / e0.max(f64::MIN_POSITIVE),
        }
    }

    /// The change of the total momentum relative to N m times the thermal speed
    /// (x momentum goes to the sliding faces of a sheared box).
    fn momentum_drift(&self, last: &Sample) -> f64 {
        let mut dp = last.momentum - self.first.momentum;
        if self.scene.derived.shear_rate > 0.0 {
            dp.x = 0.0;
        }
        let (n, mass) = (self.scene.derived.particles as f64, self.body.mass);
        let thermal_momentum = n * mass * (self.first.t_translational / mass).sqrt();
        dp.norm() / thermal_momentum.max(f64::MIN_POSITIVE)
    }

    /// The averages of the window that a box (pressure) and a Lees–Edwards box
    /// (stress tensor, temperature) report, and the spin ratio of rough spheres.
    fn window_averages(&self, summary: Summary) -> Summary {
        let d = &self.scene.derived;
        let (stats, means) = (&self.recorder.stats, &self.means);
        let window = self.engine.time() - stats.since;
        if window <= 0.0 || means.weight <= 0.0 {
            return summary;
        }
        let n = d.particles as f64;
        let t_mean = means.mean(means.t_tr);
        let sheared_box = d.kind == SceneKind::LeesEdwards;
        Summary {
            pressure_reduced: (d.kind == SceneKind::Box)
                .then(|| 1.0 + stats.virial.trace() / (3.0 * n * t_mean * window)),
            stress_tensor: sheared_box.then(|| {
                let p = (means.mean(means.kinetic) + stats.virial / window) / (d.lx * d.ly * d.lz);
                [0, 1, 2].map(|i| [p[(i, 0)], p[(i, 1)], p[(i, 2)]])
            }),
            temperature: sheared_box.then_some(t_mean),
            rotational_ratio: S::ROUGH.then(|| means.t_rot / means.t_tr),
            ..summary
        }
    }

    fn load(&self) -> Option<LoadSummary> {
        let (r, spec_load) = self.engine.boundary().load_report().zip(self.spec.scene.load.as_ref())?;
        let area = self.scene.derived.lx * self.scene.derived.ly;
        Some(LoadSummary {
            imposed_stress: spec_load.force / area,
            imposed_p_star: spec_load.force / area * self.p_star_scale,
            mean_gap: r.gap_time / r.time.max(f64::MIN_POSITIVE),
            gap_min: r.z_min,
            gap_max: r.z_max,
            updates: r.updates,
            spring_impulse_error: r.spring_impulse_error / r.spring_impulse.max(f64::MIN_POSITIVE),
            delayed_displacement: r.delayed_displacement / self.scene.spheres.diameter,
        })
    }

    fn transducer(&self, rows: &[StressRow]) -> Option<TransducerSummary> {
        let x = self.recorder.transducer.as_ref()?;
        let diameter = self.spec.observe.transducer_diameter?;
        let window: Vec<&StressRow> = rows.iter().filter(|r| r.t >= self.recorder.stats.since).collect();
        let plate =
            |f: fn(&StressRow) -> f64| wall_stress::plate_stress(&window.iter().map(|r| f(r)).collect::<Vec<_>>());
        Some(TransducerSummary {
            diameter,
            hemispheres: x.hemispheres(),
            top: plate(|r| r.p_star_top),
            bottom: plate(|r| r.p_star_bottom),
        })
    }
}

/// What the engine reports to: collision statistics, free times and the stall
/// watch always; the plates' stress bins and transducers in a Couette cell.
fn recorder(spec: &JobSpec, scene: &Scene, stress_bin: f64) -> Recorder {
    let d = &scene.derived;
    let m = &spec.material;
    let area = d.lx * d.ly;
    let hertz = Hertz::new(scene.spheres.mass, scene.spheres.diameter, m.youngs_modulus, m.poisson_ratio);
    Recorder {
        stats: CollisionStats::default(),
        free: FreeTimes::new(hertz),
        progress: ProgressWatch::new(scene.positions.len()),
        stress: (d.kind == SceneKind::Couette).then(|| WallStress::new(stress_bin, area)),
        transducer: match (&scene.geometry, spec.observe.transducer_diameter) {
            (Geometry::Couette { walls, .. }, Some(diameter)) => {
                let per_plate = d.wall_spheres.unwrap_or(0);
                Some(Transducer::new(walls, per_plate, diameter, stress_bin, [d.lx, d.ly, d.lz]))
            }
            _ => None,
        },
    }
}
