//! What a job reports (DESIGN.md section 8): the summary with its error report
//! beside the results, and the series and snapshots of the outcome.

use serde::Serialize;

use crate::observe::progress::{Cluster, Window};
use crate::observe::wall_stress::{PlateStress, StressAnalysis, StressRow};
use crate::scene::{Derived, Snapshot};
use crate::spec::JobSpec;

/// How a run ended.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Status {
    Succeeded,
    Failed,
    Canceled,
}

impl Status {
    /// Its name as results write it.
    pub fn name(self) -> &'static str {
        match self {
            Status::Succeeded => "succeeded",
            Status::Failed => "failed",
            Status::Canceled => "canceled",
        }
    }
}

/// Why a job failed: a stable code (the error codes of docs/service.md) and a message.
#[derive(Clone, Debug, PartialEq, Serialize, serde::Deserialize)]
pub struct ErrorReport {
    pub code: String,
    pub message: String,
}

#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, serde::Deserialize)]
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

#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, serde::Deserialize)]
pub struct OverlapReport {
    pub corrections: u64,
    pub max_relative: f64,
    /// particles caught past a plate (0 unless the wall events failed)
    pub wall_escapes: u64,
    /// least hops off a wall under gravity (see `hop_energy`)
    pub hop_kicks: u64,
}

#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, serde::Deserialize)]
pub struct AveragingWindow {
    pub from_t: f64,
    pub to_t: f64,
    pub samples: usize,
    pub collisions: u64,
}

/// `summary.json` (DESIGN.md section 8).
#[derive(Clone, Debug, PartialEq, Serialize, serde::Deserialize)]
pub struct Summary {
    pub name: Option<String>,
    pub status: Status,
    pub error: Option<ErrorReport>,
    pub scene: Derived,
    pub events: u64,
    pub collisions: u64,
    pub wall_collisions: u64,
    pub cell_crossings: u64,
    /// shell exits, each a rebuild of a neighbour list (0 in summaries written
    /// before the lists were)
    #[serde(default)]
    pub list_rebuilds: u64,
    /// the neighbour lists' shell width s in σ (none: the cells were searched)
    #[serde(default)]
    pub neighbour_shell: Option<f64>,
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

#[derive(Clone, Debug, Default, PartialEq, Serialize, serde::Deserialize)]
pub struct ProgressReport {
    pub windows: Vec<Window>,
    pub cluster: Option<Cluster>,
}

#[derive(Clone, Debug, PartialEq, Serialize, serde::Deserialize)]
pub struct TransducerSummary {
    /// m
    pub diameter: f64,
    /// hemispheres on the transducer of the bottom and the top plate
    pub hemispheres: [usize; 2],
    pub top: PlateStress,
    pub bottom: PlateStress,
}

#[derive(Clone, Copy, Debug, PartialEq, Serialize, serde::Deserialize)]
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

#[derive(Clone, Copy, Debug, PartialEq, Serialize, serde::Deserialize)]
pub struct FreeTimeSummary {
    /// s
    pub mean: f64,
    /// of free times shorter than the Hertz duration of the impact ending them
    pub shorter_than_contact: f64,
}

#[derive(Clone, Debug, PartialEq, Serialize, serde::Deserialize)]
pub struct StressSummary {
    pub top: PlateStress,
    pub bottom: PlateStress,
    /// P*_bottom − P*_top expected from the weight of the particles (0 without gravity)
    pub weight_star: f64,
}

#[derive(Clone, Copy, Debug, PartialEq, Serialize, serde::Deserialize)]
pub struct Q6Summary {
    pub initial: Option<f64>,
    #[serde(rename = "final")]
    pub last: Option<f64>,
    pub bonds_final: u64,
    pub random_reference: Option<f64>,
}

impl Summary {
    /// A summary with nothing run yet.
    pub(super) fn empty(spec: &JobSpec, scene: &Derived) -> Self {
        Summary {
            name: spec.name.clone(),
            status: Status::Succeeded,
            error: None,
            scene: scene.clone(),
            events: 0,
            collisions: 0,
            wall_collisions: 0,
            cell_crossings: 0,
            list_rebuilds: 0,
            neighbour_shell: None,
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
#[derive(Clone, Copy, Debug, PartialEq, Serialize, serde::Deserialize)]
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
#[derive(Clone, Copy, Debug, PartialEq, Serialize, serde::Deserialize)]
pub struct Q6Row {
    pub t_star: f64,
    pub q6: Option<f64>,
    pub bonds: u64,
    pub random_reference: Option<f64>,
    /// the share of the particles whose centres lie in the slab that are solid-like
    /// (`observe.q6.solid_*`; none for an empty slab, and in events stored before it)
    #[serde(default)]
    pub solid_like: Option<f64>,
}

/// One row of `profiles.csv`.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, serde::Deserialize)]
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
    /// the share of the layer's centres that are solid-like
    pub solid_like: Option<f64>,
    /// the centres in the layer (a mean over snapshots: their mean count), the
    /// weight that joins thin layers into thicker ones exactly
    pub centres: f64,
}

/// How much of a run's stress bins, Q6 rows, profile layers and snapshots its
/// updates have handed on.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Streamed {
    pub stress: usize,
    pub q6: usize,
    pub profiles: usize,
    pub positions: usize,
}

/// A decimated snapshot of the sphere centres at a profile time, for a live Y–Z
/// projection: every `every`-th sphere, in the profiles' axes (Y* = y/Lx, Z* from
/// mid-gap over Lx), with V*x and whether it is solid-like (single precision: a
/// picture, not a result).
#[derive(Clone, Debug, Default, PartialEq, Serialize, serde::Deserialize)]
pub struct PositionsRow {
    pub t_star: f64,
    pub every: u32,
    pub y_star: Vec<f32>,
    pub z_star: Vec<f32>,
    pub vx_star: Vec<f32>,
    pub solid_like: Vec<bool>,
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
    /// the latest decimated snapshot (`observe.profiles.positions`)
    pub positions: Option<PositionsRow>,
    /// the profiles averaged over the snapshots of the window (t_star: its middle)
    pub profile_mean: Vec<ProfileRow>,
    /// (τ/τm, density) over the window
    pub free_times: Vec<(f64, f64)>,
    pub final_state: Snapshot,
    /// what `on_progress` was handed of the stress bins, Q6 rows, profile layers
    /// and snapshots: a stream has not seen the rest
    pub streamed: Streamed,
}

impl Outcome {
    /// The outcome of a run that never started: its summary alone.
    pub(super) fn empty(summary: Summary) -> Self {
        Outcome {
            summary,
            series: Vec::new(),
            stress: Vec::new(),
            transducer: Vec::new(),
            stress_analysis: None,
            q6: Vec::new(),
            profiles: Vec::new(),
            positions: None,
            profile_mean: Vec::new(),
            free_times: Vec::new(),
            final_state: Snapshot::default(),
            streamed: Streamed::default(),
        }
    }
}

/// The mean over the snapshots from `from_t_star` on of profiles of `bins` layers;
/// a layer's velocity, Q6 and solid-like share over the snapshots that have them.
pub fn mean_profile(profiles: &[ProfileRow], from_t_star: f64, bins: usize) -> Vec<ProfileRow> {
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
            solid_like: mean_of(snapshots.iter().filter_map(|s| s[k].solid_like).collect()),
            centres: snapshots.iter().map(|s| s[k].centres).sum::<f64>() / n,
        })
        .collect()
}
