//! What the engine reports to while a job runs, and the observables taken from it:
//! collision statistics, free times, the progress watch, stress bins, transducers,
//! time averages of the samples and the Q6 and profile snapshots.

use nalgebra::Matrix3;

use super::probes::Snapshots;
use crate::engine::boundary::{wrap_distance, Plate};
use crate::engine::walls::Couette;
use crate::engine::{Observer, WallRecord};
use crate::observe::free_times::FreeTimes;
use crate::observe::progress::ProgressWatch;
use crate::observe::wall_stress::WallStress;
use crate::observe::{CollisionStats, Sample};
use crate::physics::Vec3;

/// Time averages over the samples of the averaging window, each sample weighted by
/// the time since the one before it.
#[derive(Default)]
pub(super) struct SampleMeans {
    pub(super) count: usize,
    pub(super) weight: f64,
    pub(super) last_t: f64,
    pub(super) kinetic: Matrix3<f64>,
    pub(super) t_tr: f64,
    pub(super) t_rot: f64,
}

impl SampleMeans {
    pub(super) fn starting_at(t: f64) -> Self {
        SampleMeans { last_t: t, ..SampleMeans::default() }
    }
    pub(super) fn add(&mut self, s: &Sample) {
        let w = s.t - self.last_t;
        self.last_t = s.t;
        self.count += 1;
        self.weight += w;
        self.kinetic += w * s.kinetic_tensor;
        self.t_tr += w * s.t_translational;
        self.t_rot += w * s.t_rotational;
    }
    pub(super) fn mean<T: std::ops::Div<f64, Output = T>>(&self, x: T) -> T {
        x / self.weight
    }
}

/// What the engine reports to during a run: collision statistics and, with walls,
/// the momentum into each plate.
pub(super) struct Recorder {
    pub(super) stats: CollisionStats,
    pub(super) free: FreeTimes,
    pub(super) progress: ProgressWatch,
    pub(super) stress: Option<WallStress>,
    pub(super) transducer: Option<Transducer>,
}

/// A stress transducer at the centre of each plate, moving with it: the stress of
/// the hemispheres whose centres lie on it, over their share of the plate's area.
pub(super) struct Transducer {
    pub(super) covers: [Vec<bool>; 2],
    pub(super) stress: WallStress,
}

impl Transducer {
    pub(super) fn new(walls: &Couette, per_plate: usize, diameter: f64, bin: f64, lengths: [f64; 3]) -> Self {
        let centre = Vec3::new(0.5 * lengths[0], 0.5 * lengths[1], 0.0);
        let covers = [Plate::Bottom, Plate::Top].map(|plate| {
            (0..per_plate)
                .map(|k| {
                    // the plate frame is the lab frame at t = 0
                    let r = walls.sphere_position(plate, k, 0.0);
                    wrap_distance(r.x - centre.x, lengths[0]).hypot(wrap_distance(r.y - centre.y, lengths[1]))
                        <= 0.5 * diameter
                })
                .collect::<Vec<bool>>()
        });
        // each plate's transducer covers its own hemispheres (their jitter differs)
        let share = lengths[0] * lengths[1] / per_plate.max(1) as f64;
        let area = covers.clone().map(|c| c.iter().filter(|&&x| x).count().max(1) as f64 * share);
        Transducer { covers, stress: WallStress::with_areas(bin, area) }
    }

    pub(super) fn hemispheres(&self) -> [usize; 2] {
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

/// Which bound on a job's output (spec::MAX_*) its series have reached, if any.
pub(super) fn output_limit(recorder: &Recorder, snapshots: &Snapshots, samples: usize, t: f64) -> Option<String> {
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
