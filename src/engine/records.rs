//! The engine's plain data: particles, what observers see of an event, the run's
//! limits and stop, its counters and its failures.

use super::boundary::Plate;
use crate::physics::Vec3;

/// Position and velocity at the particle's own time `t`; one cache line each.
#[derive(Clone, Copy, Debug, PartialEq)]
#[repr(align(64))]
pub struct Particle {
    pub r: Vec3,
    pub v: Vec3,
    pub t: f64,
    /// Collisions so far: a prediction naming this particle is valid while unchanged.
    pub collisions: u32,
    /// the cell holding the particle (with neighbour lists: holding its shell's centre)
    pub cell: u32,
}

/// Whether the spheres are rough: with `Smooth`, spins are never read or written.
pub trait Surface {
    const ROUGH: bool;
}
pub struct Smooth;
pub struct Rough;
impl Surface for Smooth {
    const ROUGH: bool = false;
}
impl Surface for Rough {
    const ROUGH: bool = true;
}

/// Height in σ of the least hop off a wall under gravity (see `Counters::hop_kicks`).
pub const HOP: f64 = 1e-6;
/// One executed collision, as observers see it.
#[derive(Clone, Copy, Debug)]
pub struct CollisionRecord {
    pub t: f64,
    pub i: usize,
    pub j: usize,
    /// r_i − r_j at contact (nearest image).
    pub r_ij: Vec3,
    /// Momentum given to i (j receives −dp_i).
    pub dp_i: Vec3,
    /// Kinetic energy lost.
    pub energy_loss: f64,
    /// Time since the previous collision of i and of j (None for a first collision).
    pub free_time_i: Option<f64>,
    pub free_time_j: Option<f64>,
    /// normal impact speed, m/s
    pub normal_speed: f64,
    /// rough spheres rolling without slipping at impact: β = β0 (paper eq. 6)
    pub sticks: bool,
}

/// One executed collision with a wall sphere or a plate plane.
#[derive(Clone, Copy, Debug)]
pub struct WallRecord {
    pub t: f64,
    pub i: usize,
    pub plate: Plate,
    /// the hemisphere hit, or `boundary::PLANE` for the plate plane
    pub sphere: u32,
    /// momentum given to the plate (the particle receives the opposite)
    pub dp_plate: Vec3,
    pub energy_loss: f64,
    pub free_time: Option<f64>,
    /// normal impact speed, m/s
    pub normal_speed: f64,
}

/// Receives every collision as it happens.
pub trait Observer {
    fn collision(&mut self, record: &CollisionRecord);
    fn wall(&mut self, _record: &WallRecord) {}
}

impl Observer for () {
    #[inline]
    fn collision(&mut self, _: &CollisionRecord) {}
}

/// Why a run cannot go on: every variant has a stable code for reports.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum Failure {
    #[error(
        "inelastic collapse: {events} events advanced time by only {dt:e} s (the window before took {dt_before:e} s)"
    )]
    InelasticCollapse { events: u64, dt: f64, dt_before: f64 },
    #[error("overlap of {relative:e} σ between particles {i} and {j} exceeds the tolerance {tolerance:e}")]
    Overlap { i: usize, j: usize, relative: f64, tolerance: f64 },
    #[error("event limit of {limit} reached")]
    MaxEvents { limit: u64 },
    #[error("wall-time limit of {limit} s reached")]
    MaxWallSeconds { limit: f64 },
    #[error("non-finite state of particle {i} at t = {t}")]
    NonFinite { i: usize, t: f64 },
    #[error("box of {lengths:?} m holds fewer cells of {sigma} m than {cells:?} along an axis")]
    BoxTooSmall { lengths: [f64; 3], sigma: f64, cells: [usize; 3] },
    #[error("a shell of {shell} σ is too thin for a box of {lengths:?} m: its centre's rounding would fill it")]
    ShellTooThin { shell: f64, lengths: [f64; 3] },
    #[error(
        "the load-controlled plate left its range at t = {t} s (crushed onto the particles or lifted off the grid)"
    )]
    PlateOutOfRange { t: f64 },
}

impl Failure {
    pub fn code(&self) -> &'static str {
        match self {
            Failure::InelasticCollapse { .. } => "inelastic_collapse",
            Failure::Overlap { .. } => "overlap",
            Failure::MaxEvents { .. } => "max_events",
            Failure::MaxWallSeconds { .. } => "max_wall_seconds",
            Failure::NonFinite { .. } => "non_finite",
            Failure::BoxTooSmall { .. } => "box_too_small",
            Failure::ShellTooThin { .. } => "shell_too_thin",
            Failure::PlateOutOfRange { .. } => "plate_out_of_range",
        }
    }
}

/// Safety valves of a run.
#[derive(Clone, Copy, Debug)]
pub struct Limits {
    pub max_events: Option<u64>,
    pub max_wall_seconds: Option<f64>,
    /// Largest tolerated overlap at a collision, relative to σ.
    pub overlap_tolerance: f64,
    /// A window of events that advances time by less than this fraction of the
    /// longest window seen so far is an inelastic collapse.
    pub collapse_ratio: f64,
}

impl Default for Limits {
    fn default() -> Self {
        Limits { max_events: None, max_wall_seconds: None, overlap_tolerance: 1e-6, collapse_ratio: 1e-10 }
    }
}

/// Where `advance` stops (whichever comes first).
#[derive(Clone, Copy, Debug)]
pub struct Stop {
    pub t: f64,
    pub collisions: u64,
    pub events: u64,
}

impl Stop {
    pub fn at_time(t: f64) -> Self {
        Stop { t, collisions: u64::MAX, events: u64::MAX }
    }

    /// The earlier of two stops.
    pub fn min(self, other: Stop) -> Stop {
        Stop {
            t: self.t.min(other.t),
            collisions: self.collisions.min(other.collisions),
            events: self.events.min(other.events),
        }
    }

    /// True once the counters or the clock have reached this stop.
    pub fn reached(&self, t: f64, counters: &Counters) -> bool {
        t >= self.t || counters.collisions >= self.collisions || counters.events() >= self.events
    }
}

/// Counts that make up the cost and error report.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Counters {
    /// pair collisions
    pub collisions: u64,
    /// collisions with wall spheres and plate planes
    pub wall_collisions: u64,
    pub crossings: u64,
    /// Neighbour lists rebuilt because their particle left its shell.
    pub rebuilds: u64,
    /// Predictions found stale when due (not counted as events).
    pub stale: u64,
    pub rescans: u64,
    /// Collisions executed with the pair overlapping by more than 1e-10 σ.
    pub overlap_corrections: u64,
    /// Largest overlap at a collision, relative to σ.
    pub max_overlap: f64,
    /// Particles found past a wall (kept inside by the boundary's last resort): a
    /// leak that the wall events should have prevented.
    pub wall_escapes: u64,
    /// Wall contacts under gravity that left too slowly to get off the wall, given
    /// the least speed that lifts the centre by `HOP` σ (a resting contact has no
    /// hard-sphere solution: without this, time would stop).
    pub hop_kicks: u64,
    /// Kinetic energy those kicks added, J (part of the energy budget).
    pub hop_energy: f64,
    /// Kinetic energy given to the stored particle velocities by the boundary: by the
    /// moving plates, at re-entry through a sliding face and in collisions with
    /// images that move relative to the box (Lees–Edwards), J.
    pub boundary_work: f64,
}

impl Counters {
    /// Events executed: collisions (pair and wall), cell crossings and shell exits.
    pub fn events(&self) -> u64 {
        self.collisions + self.wall_collisions + self.crossings + self.rebuilds
    }
}

/// Physical constants of the particles.
#[derive(Clone, Copy, Debug)]
pub struct Spheres {
    pub diameter: f64,
    pub mass: f64,
    /// Collisions within this time of a particle's previous one are elastic (TC model).
    pub tc: Option<f64>,
}

/// The initial state of a run.
#[derive(Clone, Copy, Debug)]
pub struct Start<'a> {
    pub positions: &'a [Vec3],
    pub velocities: &'a [Vec3],
    /// ignored for smooth spheres
    pub spins: &'a [Vec3],
}
