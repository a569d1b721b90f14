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

mod events;
mod records;

pub use records::{
    CollisionRecord, Counters, Failure, Limits, Observer, Particle, Rough, Smooth, Spheres, Start, Stop, Surface,
    WallRecord, HOP,
};

use std::marker::PhantomData;
use std::time::Instant;

use boundary::WallHit;
use boundary::{Boundary, WallQuery, MAX_NEIGHBOUR_CELLS};
use cells::{CellGrid, Member};
use field::{Field, NoGravity};
use lists::{shell_exit, Centre, NeighbourLists, Search};
pub use lists::{Cells, Lists};
use memory::prefetch;
use queue::EventQueue;

use crate::physics::contact::{earliest_contact, PairBatch, LANES};
use crate::physics::restitution::ContactLaws;
use crate::physics::Vec3;

/// Neighbours gathered (and prefetched) before their states are read: a whole
/// number of vectors.
const GATHER: usize = 8 * LANES;
/// Neighbourhoods of at least this many candidates have their contact times computed
/// in vectors (`PairBatch`): +20 % at φ = 0.5 (about 27 cell candidates), while one by
/// one is faster for the few of a dilute gas. From 8 rather than 16: +38 % with
/// neighbour lists (N = 4000, φ = 0.5, s = 0.55), equal with the cells.
const BATCH_FROM: usize = LANES;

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
}
