//! The observables of a Couette run taken from snapshots of its state, on their own
//! schedule: Q6 in a slab of the gap and the layer profiles.

use super::report::{PositionsRow, ProfileRow, Q6Row};
use crate::engine::boundary::Boundary;
use crate::engine::field::Field;
use crate::engine::lists::Search;
use crate::engine::{Engine, Particle, Surface};
use crate::observe::bond_order::{slab_bond_order, solid_like, SolidRule};
use crate::observe::profiles;
use crate::physics::Vec3;
use crate::scene::{Derived, Units};
use crate::spec::JobSpec;

/// Q6 rows and profile snapshots, and when the next of each is due.
pub(super) struct Snapshots {
    geometry: SnapshotGeometry,
    q6_every: f64,
    pub(super) next_q6: f64,
    pub(super) q6: Vec<Q6Row>,
    pub(super) last_bonds: u64,
    profiles_every: f64,
    pub(super) next_profile: f64,
    pub(super) profiles: Vec<ProfileRow>,
    /// the latest decimated snapshot (`observe.profiles.positions`), and how many
    /// were taken: only the latest is kept
    pub(super) positions: Option<PositionsRow>,
    pub(super) positions_taken: usize,
}

/// What a snapshot needs of the scene and the spec.
struct SnapshotGeometry {
    derived: Derived,
    units: Units,
    area: f64,
    /// bond cutoff, m
    cutoff: f64,
    q6_z_star: [f64; 2],
    solid: SolidRule,
    bins: usize,
    /// the most centres a streamed snapshot holds (none: no snapshots)
    positions: Option<usize>,
}

impl Snapshots {
    /// The schedule of a run; only a Couette run takes snapshots.
    pub(super) fn new(spec: &JobSpec, derived: &Derived, units: Units) -> Self {
        let o = &spec.observe;
        Snapshots {
            geometry: SnapshotGeometry {
                derived: derived.clone(),
                units,
                area: derived.lx * derived.ly,
                cutoff: o.q6.cutoff * derived.diameter,
                q6_z_star: o.q6.z_star,
                solid: SolidRule { dot: o.q6.solid_dot, connections: o.q6.solid_connections },
                bins: o.profiles.bins as usize,
                positions: o.profiles.positions.map(|p| p as usize),
            },
            q6_every: units.time(o.q6.every_t_star),
            next_q6: f64::INFINITY,
            q6: Vec::new(),
            last_bonds: 0,
            profiles_every: units.time(o.profiles.every_t_star),
            next_profile: f64::INFINITY,
            profiles: Vec::new(),
            positions: None,
            positions_taken: 0,
        }
    }

    /// The first snapshot, at the start, which sets the schedule going.
    pub(super) fn start(&mut self, t: f64, particles: &[Particle], boundary: &impl Boundary) {
        let state = State::of(particles, boundary, &self.geometry);
        self.take_q6(t, &state, boundary);
        self.take_profile(t, particles, &state, boundary);
        self.next_q6 = self.q6_every;
        self.next_profile = self.profiles_every;
    }

    /// The earliest time a snapshot is due.
    pub(super) fn next(&self) -> f64 {
        self.next_q6.min(self.next_profile)
    }

    /// Takes the snapshots due at the engine's time, bringing its particles there
    /// first if one is.
    pub(super) fn take_due<B: Boundary, S: Surface, F: Field, N: Search>(&mut self, engine: &mut Engine<B, S, F, N>) {
        let t = engine.time();
        let q6_due = t >= self.next_q6;
        let profile_due = t >= self.next_profile;
        if !(q6_due || profile_due) {
            return;
        }
        engine.sync();
        let (particles, boundary) = (engine.particles(), engine.boundary());
        let state = State::of(particles, boundary, &self.geometry);
        if q6_due {
            self.take_q6(t, &state, boundary);
            self.next_q6 += self.q6_every;
        }
        if profile_due {
            self.take_profile(t, particles, &state, boundary);
            self.next_profile += self.profiles_every;
        }
    }

    fn take_q6(&mut self, t: f64, state: &State, boundary: &impl Boundary) {
        let g = &self.geometry;
        let in_slab = |z: f64| {
            let zs = g.z_star(z);
            zs >= g.q6_z_star[0] && zs <= g.q6_z_star[1]
        };
        let q = slab_bond_order(&state.positions, boundary, g.cutoff, in_slab);
        let (mut centres, mut solid) = (0usize, 0usize);
        for (r, &s) in state.positions.iter().zip(&state.solid) {
            if in_slab(r.z) {
                centres += 1;
                solid += s as usize;
            }
        }
        self.last_bonds = q.bonds();
        self.q6.push(Q6Row {
            t_star: g.units.t_star(t),
            q6: q.value(),
            bonds: q.bonds(),
            random_reference: q.random_reference(),
            solid_like: (centres > 0).then(|| solid as f64 / centres as f64),
        });
    }

    fn take_profile(&mut self, t: f64, particles: &[Particle], state: &State, boundary: &impl Boundary) {
        let g = &self.geometry;
        let d = &g.derived;
        let velocities: Vec<Vec3> = particles.iter().map(|p| p.v).collect();
        let layers = profiles::Layers { lz: d.lz, bins: g.bins };
        let rows = profiles::profile(
            &state.positions,
            &velocities,
            &state.solid,
            d.diameter,
            g.area,
            layers,
            boundary,
            g.cutoff,
        );
        if let Some(most) = g.positions {
            self.positions = Some(g.positions_row(t, most, particles, state));
            self.positions_taken += 1;
        }
        let g = &self.geometry;
        let d = &g.derived;
        self.profiles.extend(rows.into_iter().map(|layer| ProfileRow {
            t_star: g.units.t_star(t),
            z_star: g.z_star(layer.z),
            solid_fraction: layer.solid_fraction,
            vx_star: layer.vx.map(|vx| vx / d.plate_speed),
            temperature_star: layer.temperature.map(|t| t / d.plate_speed.powi(2)),
            q6: layer.q6,
            solid_like: layer.solid_like,
            centres: layer.centres as f64,
        }));
    }
}

/// The positions of a snapshot, and which particles are solid-like there (found
/// once for the Q6 row and the profile taken at the same time).
struct State {
    positions: Vec<Vec3>,
    solid: Vec<bool>,
}

impl State {
    fn of(particles: &[Particle], boundary: &impl Boundary, g: &SnapshotGeometry) -> Self {
        let positions: Vec<Vec3> = particles.iter().map(|p| p.r).collect();
        let solid = solid_like(&positions, boundary, g.cutoff, g.solid);
        State { positions, solid }
    }
}

impl SnapshotGeometry {
    /// Z* = z/Lx from mid-gap (the paper's axis) of a box height.
    fn z_star(&self, z: f64) -> f64 {
        (z - 0.5 * self.derived.lz) / self.derived.lx
    }

    /// Every k-th sphere of a snapshot, k the least that keeps at most `most`.
    fn positions_row(&self, t: f64, most: usize, particles: &[Particle], state: &State) -> PositionsRow {
        let every = particles.len().div_ceil(most).max(1);
        let (lx, u) = (self.derived.lx, self.derived.plate_speed);
        let taken = || (0..particles.len()).step_by(every);
        PositionsRow {
            t_star: self.units.t_star(t),
            every: every as u32,
            y_star: taken().map(|i| (state.positions[i].y / lx) as f32).collect(),
            z_star: taken().map(|i| self.z_star(state.positions[i].z) as f32).collect(),
            vx_star: taken().map(|i| (particles[i].v.x / u) as f32).collect(),
            solid_like: taken().map(|i| state.solid[i]).collect(),
        }
    }
}
