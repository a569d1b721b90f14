//! Event-driven core: particles move freely between events; the queue holds one
//! entry per particle, the earliest of its predicted collision and its cell
//! crossing (or, with neighbour lists, its shell exit). Predictions are lazy: a
//! particle is brought to the current time only when it takes part in an event, and
//! a prediction that names a partner is checked against the partner's collision
//! counter when it comes due.

pub mod boundary;
pub mod cells;
pub mod field;
pub mod lists;
pub mod memory;
pub mod queue;
pub mod walls;

use std::marker::PhantomData;
use std::time::Instant;

use boundary::{Boundary, WallQuery, MAX_NEIGHBOUR_CELLS};
use boundary::{Plate, WallHit};
use cells::{CellGrid, Member};
use field::{Field, NoGravity};
use lists::{shell_exit, Centre, NeighbourLists, Search};
pub use lists::{Cells, Lists};
use queue::EventQueue;

use crate::physics::collision::{contact_velocity, Partner};
use crate::physics::contact::{earliest_contact, PairBatch, LANES};
use crate::physics::restitution::ContactLaws;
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

/// Neighbours gathered (and prefetched) before their states are read: a whole
/// number of vectors.
const GATHER: usize = 8 * LANES;
/// Neighbourhoods of at least this many candidates have their contact times computed
/// in vectors (`PairBatch`): +20 % at φ = 0.5 (about 27 cell candidates), while one by
/// one is faster for the few of a dilute gas. From 8 rather than 16: +38 % with
/// neighbour lists (N = 4000, φ = 0.5, s = 0.55), equal with the cells.
const BATCH_FROM: usize = LANES;

/// Asks the cache for the line holding `p` without waiting for it.
#[inline(always)]
fn prefetch<T>(p: &T) {
    #[cfg(target_arch = "x86_64")]
    // SAFETY: a prefetch is only a hint; it never faults and reads nothing into the program.
    unsafe {
        std::arch::x86_64::_mm_prefetch::<{ std::arch::x86_64::_MM_HINT_T0 }>((p as *const T).cast());
    }
    #[cfg(not(target_arch = "x86_64"))]
    let _ = p;
}

#[derive(Clone, Copy, Debug, PartialEq)]
enum Next {
    Collision {
        partner: u32,
        partner_collisions: u32,
    },
    Crossing {
        dim: u8,
        up: bool,
    },
    /// leaves its neighbour-list shell
    Exit,
    Wall(WallHit),
    Idle,
}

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

pub struct Engine<B: Boundary, S: Surface, F: Field = NoGravity, N: Search = Cells> {
    particles: Vec<Particle>,
    spins: Vec<Vec3>,
    last_collision: Vec<f64>,
    next: Vec<Next>,
    queue: EventQueue,
    grid: CellGrid,
    /// shells' centres and neighbours (empty with `Cells`)
    centres: Vec<Centre>,
    lists: NeighbourLists,
    search: N,
    /// the shell's radius ρ and the squared range of a list, (σ + 2ρ)² with a margin
    /// for roundoff in the positions
    shell_radius: f64,
    list_range2: f64,
    /// the neighbourhood's relative motions, kept between predictions (filling them
    /// anew for each would cost more than the computing)
    pairs: Box<PairBatch<GATHER>>,
    boundary: B,
    field: F,
    law: ContactLaws,
    spheres: Spheres,
    sigma2: f64,
    limits: Limits,
    t: f64,
    epoch: u64,
    epoch_duration: f64,
    counters: Counters,
    window: CollapseWindow,
    started: Instant,
    _surface: PhantomData<S>,
}

#[derive(Clone, Copy, Debug)]
struct CollapseWindow {
    length: u64,
    start_events: u64,
    start_t: f64,
    longest: f64,
}

/// Whether a box of `lengths` holds as many cells of width `range` as the boundary
/// needs along each axis.
pub fn cells_fit<B: Boundary>(lengths: [f64; 3], range: f64) -> bool {
    CellGrid::shape(lengths, range).0.iter().zip(B::MIN_CELLS).all(|(&n, least)| n >= least)
}

/// The particles other than `i` (whose shell's centre is in `cell`) with shells'
/// centres less than `range2`'s root from its own; the cells hold the centres.
fn within_range<'a, B: Boundary>(
    grid: &'a CellGrid,
    boundary: &'a B,
    centres: &'a [Centre],
    i: usize,
    cell: usize,
    epoch: u64,
    range2: f64,
) -> impl Iterator<Item = usize> + 'a {
    let mut cells = [0u32; MAX_NEIGHBOUR_CELLS];
    let count = boundary.neighbour_cells(grid, cell, epoch, &mut cells);
    let centre = centres[i].get();
    cells.into_iter().take(count).flat_map(move |c| grid.members(c as usize)).filter(move |&j| {
        // images keep their places (no Lees–Edwards): the time is not needed
        let mut d = centres[j].get() - centre;
        boundary.nearest_image(&mut d, &mut Vec3::zeros(), 0.0);
        j != i && d.norm_squared() < range2
    })
}

/// The initial state of a run.
#[derive(Clone, Copy, Debug)]
pub struct Start<'a> {
    pub positions: &'a [Vec3],
    pub velocities: &'a [Vec3],
    /// ignored for smooth spheres
    pub spins: &'a [Vec3],
}

impl<B: Boundary, S: Surface, F: Field, N: Search> Engine<B, S, F, N> {
    /// Starts at t = 0 from positions inside the box, velocities and (rough) spins.
    pub fn new(
        start: Start,
        boundary: B,
        field: F,
        law: ContactLaws,
        spheres: Spheres,
        limits: Limits,
        search: N,
    ) -> Result<Self, Failure> {
        const {
            assert!(!(N::LISTS && B::MOVING_IMAGES), "neighbour lists need images that keep their places");
        }
        let Start { positions, velocities, spins } = start;
        let n = positions.len();
        let mut boundary = boundary;
        let lengths = boundary.lengths();
        let shell_radius = 0.5 * search.shell() * spheres.diameter;
        let range = spheres.diameter + 2.0 * shell_radius;
        if !cells_fit::<B>(lengths, range) {
            return Err(Failure::BoxTooSmall { lengths, sigma: range, cells: B::MIN_CELLS });
        }
        if N::LISTS && !Centre::holds(lengths, shell_radius) {
            return Err(Failure::ShellTooThin { shell: search.shell(), lengths });
        }
        let grid = CellGrid::new(lengths, range, n);
        boundary.bind_cells(&grid);
        let particles = memory::collected(positions.iter().zip(velocities).map(|(r, v)| Particle {
            r: *r,
            v: *v,
            t: 0.0,
            collisions: 0,
            cell: grid.cell_of(r) as u32,
        }));
        let epoch_duration = boundary.epoch_duration(&grid);
        let mut engine = Engine {
            particles,
            spins: if S::ROUGH { memory::collected(spins.iter().copied()) } else { Vec::new() },
            last_collision: memory::filled(n, f64::NEG_INFINITY),
            next: memory::filled(n, Next::Idle),
            queue: EventQueue::new(n),
            grid,
            centres: if N::LISTS { memory::collected(positions.iter().map(Centre::new)) } else { Vec::new() },
            lists: NeighbourLists::default(),
            search,
            shell_radius,
            list_range2: range * range * (1.0 + 1e-9),
            pairs: Box::default(),
            boundary,
            field,
            law,
            sigma2: spheres.diameter * spheres.diameter,
            spheres,
            limits,
            t: 0.0,
            epoch: 0,
            epoch_duration,
            counters: Counters::default(),
            window: CollapseWindow { length: (16 * n as u64).max(4096), start_events: 0, start_t: 0.0, longest: 0.0 },
            started: Instant::now(),
            _surface: PhantomData,
        };
        for i in 0..n {
            if N::LISTS {
                // the cells hold the centres as stored
                engine.particles[i].cell = engine.grid.cell_of(&engine.centres[i].get()) as u32;
            }
            let cell = engine.particles[i].cell as usize;
            engine.grid.insert(i, cell);
        }
        if N::LISTS {
            let longest = (0..n).map(|i| engine.shell_neighbours(i).count()).max().unwrap_or(0);
            engine.lists = NeighbourLists::new(n, longest);
            for i in 0..n {
                engine.link_neighbours(i, |j| j < i);
            }
        }
        for i in 0..n {
            engine.predict(i);
        }
        Ok(engine)
    }

    /// The search's shell width s, in σ (zero for the cells).
    pub fn shell(&self) -> f64 {
        self.search.shell()
    }

    pub fn time(&self) -> f64 {
        self.t
    }

    pub fn counters(&self) -> &Counters {
        &self.counters
    }

    pub fn boundary(&self) -> &B {
        &self.boundary
    }

    /// Brings every particle to the current time (its stored state changes, not its
    /// motion), inside the box.
    pub fn sync(&mut self) {
        for i in 0..self.particles.len() {
            self.move_to_now(i);
            if N::LISTS {
                self.bring_into_box(i);
            }
        }
    }

    /// Particles, each at its own time (call `sync` first for a snapshot).
    pub fn particles(&self) -> &[Particle] {
        &self.particles
    }

    /// Spins (empty for smooth spheres).
    pub fn spins(&self) -> &[Vec3] {
        &self.spins
    }

    /// Heap bytes held by the engine's own arrays.
    pub fn heap_bytes(&self) -> usize {
        use std::mem::size_of;
        self.particles.capacity() * size_of::<Particle>()
            + self.spins.capacity() * size_of::<Vec3>()
            + self.last_collision.capacity() * size_of::<f64>()
            + self.next.capacity() * size_of::<Next>()
            + self.queue.heap_bytes()
            + self.grid.heap_bytes()
            + self.centres.capacity() * size_of::<Centre>()
            + self.lists.heap_bytes()
            + size_of::<PairBatch<GATHER>>()
    }

    /// Executes events in time order until `stop`; leaves the clock at the stop time
    /// (or at the event that reached the collision count).
    pub fn advance<O: Observer>(&mut self, stop: Stop, observer: &mut O) -> Result<(), Failure> {
        loop {
            if self.counters.collisions >= stop.collisions || self.counters.events() >= stop.events {
                return Ok(());
            }
            let (t_event, i) = self.queue.peek().unwrap_or((f64::INFINITY, 0));
            let t_rescan = (self.epoch + 1) as f64 * self.epoch_duration;
            let t_next = t_event.min(t_rescan);
            if t_next > stop.t {
                self.t = stop.t.max(self.t);
                return Ok(());
            }
            self.t = t_next;
            // the next events' particles are needed soon: in a large system each is a
            // cache miss, which this lets overlap with the present event
            for k in self.queue.upcoming() {
                prefetch(&self.particles[k]);
                prefetch(&self.next[k]);
                prefetch(&self.last_collision[k]);
                self.queue.prefetch(k);
                if N::LISTS {
                    prefetch(self.lists.head(k));
                    prefetch(&self.centres[k]);
                }
            }
            if t_rescan < t_event {
                self.rescan_sliding_faces()?;
                continue;
            }
            match self.next[i] {
                Next::Collision { partner, partner_collisions } => {
                    let j = partner as usize;
                    prefetch(&self.last_collision[j]);
                    if self.particles[j].collisions == partner_collisions {
                        self.collide(i, j, observer)?;
                    } else {
                        self.counters.stale += 1;
                        self.predict(i);
                    }
                }
                Next::Crossing { dim, up } => self.cross(i, dim as usize, up),
                Next::Exit => self.rebuild(i),
                Next::Wall(hit) => self.collide_with_wall(i, hit, observer)?,
                Next::Idle => {
                    self.queue.set(i, f64::INFINITY);
                }
            }
            if self.counters.events() & 0xfff == 0 {
                self.check_limits()?;
            }
        }
    }

    fn check_limits(&mut self) -> Result<(), Failure> {
        let events = self.counters.events();
        if let Some(limit) = self.limits.max_events {
            if events >= limit {
                return Err(Failure::MaxEvents { limit });
            }
        }
        if let Some(limit) = self.limits.max_wall_seconds {
            if self.started.elapsed().as_secs_f64() >= limit {
                return Err(Failure::MaxWallSeconds { limit });
            }
        }
        let w = &mut self.window;
        if events - w.start_events >= w.length {
            let dt = self.t - w.start_t;
            if dt <= self.limits.collapse_ratio * w.longest || (dt == 0.0 && w.longest == 0.0) {
                return Err(Failure::InelasticCollapse { events: events - w.start_events, dt, dt_before: w.longest });
            }
            w.longest = w.longest.max(dt);
            w.start_events = events;
            w.start_t = self.t;
        }
        Ok(())
    }

    #[inline]
    fn move_to_now(&mut self, i: usize) {
        let p = &mut self.particles[i];
        (p.r, p.v) = self.field.fly(&p.r, &p.v, self.t - p.t);
        p.t = self.t;
    }

    /// Finds the next event of `i` from the current time and queues it.
    fn predict(&mut self, i: usize) {
        self.move_to_now(i);
        let p = self.particles[i];
        let (mut horizon, mut next) = if N::LISTS { self.shell_exit(i, &p) } else { self.crossing(&p) };
        if N::LISTS {
            self.scan_list(i, &p, &mut horizon, &mut next);
        } else {
            self.scan_cells(&p, &mut horizon, &mut next);
        }
        if B::WALLS {
            let (lo, hi) = if N::LISTS {
                let centre = self.centres[i].get();
                (centre.add_scalar(-self.shell_radius), centre.add_scalar(self.shell_radius))
            } else {
                let c = self.grid.coords(p.cell as usize);
                let corner = |k: usize| Vec3::from(std::array::from_fn(|d| (c[d] + k) as f64 * self.grid.width[d]));
                (corner(0), corner(1))
            };
            let query = WallQuery { r: p.r, v: p.v, lo, hi, t: self.t, epoch: self.epoch, g: self.field.g(), horizon };
            if let Some((dt, hit)) = self.boundary.predict_wall(&query) {
                horizon = dt;
                next = Next::Wall(hit);
            }
        }
        self.next[i] = next;
        self.queue.set(i, self.t + horizon);
    }

    /// Earliest contact of `p` with the particles of the cells around its own.
    #[inline]
    fn scan_cells(&mut self, p: &Particle, horizon: &mut f64, next: &mut Next) {
        // Gather the neighbours and prefetch their states before reading any: in a
        // large system each is a cache miss, and this lets the misses overlap. The
        // cells' heads are read first, all together (none waits on another), and
        // only then is each cell's list walked.
        let mut cells = [0u32; MAX_NEIGHBOUR_CELLS];
        let count = self.boundary.neighbour_cells(&self.grid, p.cell as usize, self.epoch, &mut cells);
        let mut firsts = [Member::EMPTY; MAX_NEIGHBOUR_CELLS];
        let mut occupied = 0;
        for &cell in &cells[..count] {
            let first = self.grid.first_member(cell as usize);
            firsts[occupied] = first;
            occupied += usize::from(first.exists());
        }
        let mut neighbours = [0u32; GATHER];
        let mut found = 0;
        for &first in &firsts[..occupied] {
            let mut m = first;
            loop {
                if found == GATHER {
                    self.scan(p, &neighbours, horizon, next);
                    found = 0;
                }
                let j = m.index();
                prefetch(&self.particles[j as usize]);
                neighbours[found] = j;
                found += 1;
                if !m.has_next() {
                    break;
                }
                m = self.grid.next_member(m);
            }
        }
        self.scan(p, &neighbours[..found], horizon, next);
    }

    /// Earliest contact of `p` (particle `i`) with its neighbour list.
    #[inline]
    fn scan_list(&mut self, i: usize, p: &Particle, horizon: &mut f64, next: &mut Next) {
        let count = self.lists.of(i).len();
        let mut neighbours = [0u32; GATHER];
        for first in (0..count).step_by(GATHER) {
            let chunk = &self.lists.of(i)[first..count.min(first + GATHER)];
            for (slot, &j) in neighbours.iter_mut().zip(chunk) {
                prefetch(&self.particles[j as usize]);
                *slot = j;
            }
            let found = chunk.len();
            self.scan(p, &neighbours[..found], horizon, next);
        }
    }

    /// Time until `p` (particle `i`) leaves its shell.
    #[inline]
    fn shell_exit(&self, i: usize, p: &Particle) -> (f64, Next) {
        let mut d = p.r - self.centres[i].get();
        self.boundary.nearest_image(&mut d, &mut Vec3::zeros(), self.t);
        (shell_exit(&d, &p.v, self.field.g(), self.shell_radius), Next::Exit)
    }

    /// `i` has left its shell: a new one where it is now, and its list found anew.
    fn rebuild(&mut self, i: usize) {
        self.move_to_now(i);
        self.counters.rebuilds += 1;
        self.bring_into_box(i);
        self.centres[i] = Centre::new(&self.particles[i].r);
        let (old, new) = (self.particles[i].cell as usize, self.grid.cell_of(&self.centres[i].get()));
        if new != old {
            self.grid.remove(i, old);
            self.grid.insert(i, new);
            self.particles[i].cell = new as u32;
        }
        self.lists.unlink_all(i);
        self.link_neighbours(i, |_| true);
        self.predict(i);
    }

    /// The particles whose shells' centres are within a list's range of `i`'s.
    fn shell_neighbours(&self, i: usize) -> impl Iterator<Item = usize> + '_ {
        let cell = self.particles[i].cell as usize;
        within_range(&self.grid, &self.boundary, &self.centres, i, cell, self.epoch, self.list_range2)
    }

    /// Links `i` with each of its shell neighbours that `admit` takes.
    fn link_neighbours(&mut self, i: usize, admit: impl Fn(usize) -> bool) {
        let Engine { grid, boundary, centres, lists, particles, epoch, list_range2, .. } = self;
        let cell = particles[i].cell as usize;
        for j in within_range(grid, boundary, centres, i, cell, *epoch, *list_range2).filter(|&j| admit(j)) {
            lists.link(i, j);
        }
    }

    /// Brings `i` back through the faces it has drifted past: with neighbour lists a
    /// particle crosses no cell faces, so it may be up to ρ outside the box.
    fn bring_into_box(&mut self, i: usize) {
        let lengths = self.boundary.lengths();
        let p = &mut self.particles[i];
        for (d, &l) in lengths.iter().enumerate() {
            let up = p.r[d] >= l;
            if !up && p.r[d] >= 0.0 {
                continue;
            }
            if B::WALLS && d == 2 {
                self.counters.wall_escapes += 1;
            }
            let v_before = p.v;
            self.boundary.reenter(d, up, &mut p.r, &mut p.v, self.t);
            if p.v != v_before {
                self.counters.boundary_work += 0.5 * self.spheres.mass * (p.v.norm_squared() - v_before.norm_squared());
            }
        }
    }

    /// Earliest contact of `p` with `candidates` before `horizon`. The particle itself
    /// is among them: at zero separation and zero relative velocity it never meets.
    #[inline]
    fn scan(&mut self, p: &Particle, candidates: &[u32], horizon: &mut f64, next: &mut Next) {
        let relative = |q: &Particle| {
            // equal accelerations cancel: relative motion is a straight line
            let (r_j, v_j) = self.field.fly(&q.r, &q.v, self.t - q.t);
            let mut dr = r_j - p.r;
            let mut dv = v_j - p.v;
            self.boundary.nearest_image(&mut dr, &mut dv, self.t);
            (dr, dv)
        };
        let earliest = if candidates.len() < BATCH_FROM {
            earliest_contact(candidates.iter().map(|&j| relative(&self.particles[j as usize])), self.sigma2, *horizon)
        } else {
            let pairs = &mut *self.pairs;
            for (k, &j) in candidates.iter().enumerate() {
                let (dr, dv) = relative(&self.particles[j as usize]);
                pairs.set(k, &dr, &dv);
            }
            pairs.earliest(candidates.len(), self.sigma2, *horizon)
        };
        if let Some((k, t)) = earliest {
            let j = candidates[k];
            *horizon = t;
            *next = Next::Collision { partner: j, partner_collisions: self.particles[j as usize].collisions };
        }
    }

    /// Time until `p` leaves its cell, and through which face.
    #[inline]
    fn crossing(&self, p: &Particle) -> (f64, Next) {
        let c = self.grid.coords(p.cell as usize);
        let mut best = (f64::INFINITY, Next::Idle);
        for (d, (&cell, &w)) in c.iter().zip(&self.grid.width).enumerate() {
            let v = p.v[d];
            if F::PRESENT && d == 2 {
                // parabolic in z: the upper face if reached, else the lower one
                let (lo, hi) = (cell as f64 * w, (cell + 1) as f64 * w);
                let up_t = self.field.time_to_level(p.r.z, v, hi, true);
                let (dt, up) = if up_t.is_finite() {
                    (up_t, true)
                } else {
                    (self.field.time_to_level(p.r.z, v, lo, false), false)
                };
                if dt < best.0 {
                    best = (dt, Next::Crossing { dim: 2, up });
                }
                continue;
            }
            let (face, up) = if v > 0.0 {
                ((cell + 1) as f64 * w, true)
            } else if v < 0.0 {
                (cell as f64 * w, false)
            } else {
                continue;
            };
            let dt = ((face - p.r[d]) / v).max(0.0);
            if dt < best.0 {
                best = (dt, Next::Crossing { dim: d as u8, up });
            }
        }
        best
    }

    fn cross(&mut self, i: usize, dim: usize, up: bool) {
        self.move_to_now(i);
        self.counters.crossings += 1;
        let old = self.particles[i].cell as usize;
        let mut c = self.grid.coords(old);
        let n = self.grid.n[dim];
        let p = &mut self.particles[i];
        // pin the crossed coordinate to the face: roundoff must not leave it behind
        let w = self.grid.width[dim];
        let leaves_box = if up { c[dim] + 1 == n } else { c[dim] == 0 };
        if leaves_box {
            if B::WALLS && dim == 2 {
                self.counters.wall_escapes += 1;
            }
            let v_before = p.v;
            let moved = self.boundary.reenter(dim, up, &mut p.r, &mut p.v, self.t);
            if p.v != v_before {
                self.counters.boundary_work += 0.5 * self.spheres.mass * (p.v.norm_squared() - v_before.norm_squared());
            }
            c[dim] = if up { 0 } else { n - 1 };
            p.r[dim] = if up { p.r[dim].max(0.0) } else { p.r[dim].min(n as f64 * w) };
            if moved {
                for (d, cell) in c.iter_mut().enumerate().filter(|&(d, _)| d != dim) {
                    *cell = self.grid.coord_of(d, p.r[d]);
                }
            }
        } else {
            c[dim] = if up { c[dim] + 1 } else { c[dim] - 1 };
            // exactly on the face crossed: roundoff must not leave it on the old side
            p.r[dim] = if up { c[dim] as f64 * w } else { (c[dim] + 1) as f64 * w };
        }
        let new = self.grid.index(c);
        p.cell = new as u32;
        self.grid.remove(i, old);
        self.grid.insert(i, new);
        self.predict(i);
    }

    /// The sliding faces moved by one cell: particles next to them see new cells.
    fn rescan_sliding_faces(&mut self) -> Result<(), Failure> {
        self.epoch += 1;
        self.counters.rescans += 1;
        if !self.boundary.start_epoch(self.t) {
            return Err(Failure::PlateOutOfRange { t: self.t });
        }
        let [nx, ny, nz] = self.grid.n;
        let mut members = Vec::new();
        let top = self.boundary.lowest_top_layer(&self.grid, self.shell_radius).max(1);
        for z in std::iter::once(0).chain(top..nz) {
            for y in 0..ny {
                for x in 0..nx {
                    members.extend(self.grid.members(self.grid.index([x, y, z])));
                }
            }
        }
        for i in members {
            self.predict(i);
        }
        Ok(())
    }

    fn collide_with_wall<O: Observer>(&mut self, i: usize, hit: WallHit, observer: &mut O) -> Result<(), Failure> {
        self.move_to_now(i);
        let p = self.particles[i];
        let Some((k, wall_velocity)) = self.boundary.wall_contact(hit, &p.r, self.t) else {
            self.predict(i);
            return Ok(());
        };
        let sigma = self.spheres.diameter;
        let g = p.v - wall_velocity;
        let v_contact = if S::ROUGH { contact_velocity(&k, &g, &self.spins[i], sigma) } else { g };
        let elastic = self.spheres.tc.is_some_and(|tc| self.t - self.last_collision[i] < tc);
        let kick = self.law.walls.kick(&k, &v_contact, sigma, Partner::Fixed, elastic);
        let m = self.spheres.mass;
        self.particles[i].v += kick.dv_i;
        if F::PRESENT {
            // gravity presses the particle onto the wall with g_n; it must leave at
            // least fast enough to rise HOP σ, or the next contact would come at once
            let g_n = -self.field.g() * k.z;
            let leaving = -k.dot(&(self.particles[i].v - wall_velocity));
            let least = (2.0 * g_n * HOP * sigma).max(0.0).sqrt();
            if g_n > 0.0 && leaving < least {
                let before = self.particles[i].v.norm_squared();
                self.particles[i].v -= (least - leaving) * k;
                self.counters.hop_kicks += 1;
                self.counters.hop_energy += 0.5 * m * (self.particles[i].v.norm_squared() - before);
            }
        }
        if S::ROUGH {
            self.spins[i] += kick.dw;
        }
        if !self.particles[i].v.iter().all(|x| x.is_finite()) {
            return Err(Failure::NonFinite { i, t: self.t });
        }
        // in the lab frame the plate does work U·Δp on the particle
        self.counters.boundary_work += m * wall_velocity.dot(&kick.dv_i);
        self.boundary.absorb(hit, -m * kick.dv_i, self.t);
        self.counters.wall_collisions += 1;
        self.particles[i].collisions += 1;
        let last = self.last_collision[i];
        self.last_collision[i] = self.t;
        observer.wall(&WallRecord {
            t: self.t,
            i,
            plate: hit.plate,
            sphere: hit.sphere,
            dp_plate: -m * kick.dv_i,
            energy_loss: m * kick.loss_per_mass,
            free_time: (last > f64::NEG_INFINITY).then_some(self.t - last),
            normal_speed: kick.vn,
        });
        self.predict(i);
        Ok(())
    }

    fn collide<O: Observer>(&mut self, i: usize, j: usize, observer: &mut O) -> Result<(), Failure> {
        // j's queue key is set last, after both predictions
        self.queue.prefetch(j);
        if N::LISTS {
            prefetch(self.lists.head(j));
            prefetch(&self.centres[j]);
        }
        self.move_to_now(i);
        self.move_to_now(j);
        let (pi, pj) = (self.particles[i], self.particles[j]);
        let mut dr = pj.r - pi.r;
        let stored_dv = pj.v - pi.v;
        let mut dv = stored_dv;
        self.boundary.nearest_image(&mut dr, &mut dv, self.t);
        // velocity of j's image relative to j: a collision across a sliding face
        // exchanges energy with the boundary
        let image_velocity = dv - stored_dv;
        let distance = dr.norm();
        let sigma = self.spheres.diameter;
        let overlap = 1.0 - distance / sigma;
        if overlap > 1e-10 {
            self.counters.overlap_corrections += 1;
            if overlap > self.limits.overlap_tolerance {
                return Err(Failure::Overlap { i, j, relative: overlap, tolerance: self.limits.overlap_tolerance });
            }
        }
        self.counters.max_overlap = self.counters.max_overlap.max(overlap);
        let k = dr / distance;
        let g = -dv;
        let v_contact = if S::ROUGH { contact_velocity(&k, &g, &(self.spins[i] + self.spins[j]), sigma) } else { g };
        let elastic = self
            .spheres
            .tc
            .is_some_and(|tc| self.t - self.last_collision[i] < tc || self.t - self.last_collision[j] < tc);
        let kick = self.law.spheres.kick(&k, &v_contact, sigma, Partner::Sphere, elastic);
        self.particles[i].v += kick.dv_i;
        self.particles[j].v -= kick.dv_i;
        if S::ROUGH {
            self.spins[i] += kick.dw;
            self.spins[j] += kick.dw;
        }
        if !(self.particles[i].v.iter().all(|x| x.is_finite()) && self.particles[j].v.iter().all(|x| x.is_finite())) {
            return Err(Failure::NonFinite { i, t: self.t });
        }
        if image_velocity != Vec3::zeros() {
            self.counters.boundary_work += self.spheres.mass * image_velocity.dot(&kick.dv_i);
        }
        self.particles[i].collisions += 1;
        self.particles[j].collisions += 1;
        self.counters.collisions += 1;
        let free = |last: f64| (last > f64::NEG_INFINITY).then_some(self.t - last);
        let record = CollisionRecord {
            t: self.t,
            i,
            j,
            r_ij: -dr,
            dp_i: self.spheres.mass * kick.dv_i,
            energy_loss: self.spheres.mass * kick.loss_per_mass,
            free_time_i: free(self.last_collision[i]),
            free_time_j: free(self.last_collision[j]),
            normal_speed: kick.vn,
            sticks: S::ROUGH && kick.beta == self.law.spheres.beta0,
        };
        self.last_collision[i] = self.t;
        self.last_collision[j] = self.t;
        observer.collision(&record);
        self.predict(i);
        self.predict(j);
        Ok(())
    }
}
