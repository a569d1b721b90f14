//! The Couette cell's boundary: periodic in x and y, bounded in z by two plates,
//! each a square array of hemispheres (diameter σ, centres on the plate plane) in
//! front of the plate plane itself. Box coordinates run z ∈ [0, Lz], the plate planes
//! at z = 0 and z = Lz; a sphere centre never comes closer to a plane than σ/2.
//!
//! Wall spheres move with their plate (at `velocity` along x) and are looked up in
//! the plate's frame on fine x–y cells of their own (about σ/2): a query scans the
//! cells within σ of the region the centre stays in until its next event, widened
//! by the plate's slide until the engine's next rescan. The engine rescans the
//! particles next to a plate every `epoch_duration` (the time the plate takes to
//! slide by one of the engine's cells; the same mechanism as Lees–Edwards).

use super::boundary::{
    column_neighbourhood, wrap_index, Boundary, LoadReport, Plate, WallHit, WallQuery, MAX_NEIGHBOUR_CELLS, PLANE,
};
use super::cells::CellGrid;
use super::field::level_time;
use crate::physics::contact::{quadratic_contact, quartic_contact};
use crate::physics::Vec3;

/// One plate: its speed along x and its hemispheres in the plate frame.
#[derive(Clone, Debug)]
pub struct PlateSpheres {
    pub velocity: f64,
    /// (x, y) of each hemisphere centre at t = 0
    pub spheres: Vec<[f64; 2]>,
    /// spheres of x–y cell c are `members[start[c]..start[c + 1]]`, at `sorted`
    /// positions (wrapped into the box) in the same order, so that a row of cells is
    /// one run of both
    start: Vec<u32>,
    members: Vec<u32>,
    sorted: Vec<[f64; 2]>,
}

/// A top plate under a constant normal load (paper fig. 12): it moves in z under the
/// load, its weight and the impulses of the particles, and in x on a Hookean spring
/// pulled by a motor at constant speed. Its velocity is held over each update
/// interval (symplectic Euler): the impulses of an interval and the spring force at
/// its start act at its end. What that costs is measured: the spring impulse missed
/// by holding the force, and the plate displacement the delayed impulses would have
/// made.
#[derive(Clone, Debug)]
pub struct LoadedPlate {
    /// N, pushing the plate toward the particles
    pub force: f64,
    pub mass: f64,
    /// N/m
    pub spring: f64,
    pub motor_speed: f64,
    /// acceleration of gravity on the plate, along −z
    pub gravity: f64,
    /// s between updates
    pub interval: f64,
    /// the plate at `t_ref`: plane height, x shift, velocities
    t_ref: f64,
    z: f64,
    x: f64,
    w: f64,
    u: f64,
    impulse: Vec3,
    pub report: LoadReport,
}

impl LoadedPlate {
    pub fn new(force: f64, mass: f64, spring: f64, motor_speed: f64, gravity: f64, interval: f64, z: f64) -> Self {
        LoadedPlate {
            force,
            mass,
            spring,
            motor_speed,
            gravity,
            interval,
            t_ref: 0.0,
            z,
            x: 0.0,
            w: 0.0,
            u: motor_speed,
            impulse: Vec3::zeros(),
            report: LoadReport { z_min: z, z_max: z, ..LoadReport::default() },
        }
    }

    fn z_at(&self, t: f64) -> f64 {
        self.z + self.w * (t - self.t_ref)
    }

    fn x_at(&self, t: f64) -> f64 {
        self.x + self.u * (t - self.t_ref)
    }

    /// Ends the interval at `t`: moves the plate there and sets its velocity for the
    /// next one.
    fn update(&mut self, t: f64) {
        let dt = t - self.t_ref;
        let z = self.z_at(t);
        let x = self.x_at(t);
        let r = &mut self.report;
        r.updates += 1;
        r.time += dt;
        r.gap_time += 0.5 * (self.z + z) * dt;
        // the spring force k(U t − x) grows by k(U − u) dt over an interval held at
        // its start value: the missed impulse is k (U − u) dt²/2
        let held = self.spring * (self.motor_speed * self.t_ref - self.x);
        r.spring_impulse += (held * dt).abs();
        r.spring_impulse_error += (0.5 * self.spring * (self.motor_speed - self.u) * dt * dt).abs();
        r.z_min = r.z_min.min(z);
        r.z_max = r.z_max.max(z);
        let force_next =
            Vec3::new(self.spring * (self.motor_speed * t - x), 0.0, -self.force - self.mass * self.gravity);
        let dv = (self.impulse + force_next * self.interval) / self.mass;
        self.u += dv.x;
        self.w += dv.z;
        self.impulse = Vec3::zeros();
        self.t_ref = t;
        self.z = z;
        self.x = x;
    }
}

#[derive(Clone, Debug)]
pub struct Couette {
    /// the grid's box: with a loaded plate, taller than the gap to let it rise
    l: Vec3,
    sigma: f64,
    plates: [PlateSpheres; 2],
    load: Option<LoadedPlate>,
    /// the fine x–y cells the hemispheres are sorted on, in the plate frame: about
    /// σ/2 wide, so that a query scans little beyond the reach of a contact
    nx: usize,
    ny: usize,
    cell: [f64; 2],
    /// the engine's rescan interval: how long a wall prediction must hold
    epoch_length: f64,
}

impl Couette {
    /// `bottom` and `top`: (plate velocity, hemisphere centres in the plate frame).
    pub fn new(lengths: [f64; 3], sigma: f64, bottom: (f64, Vec<[f64; 2]>), top: (f64, Vec<[f64; 2]>)) -> Self {
        let plate = |(velocity, spheres): (f64, Vec<[f64; 2]>)| PlateSpheres {
            velocity,
            spheres,
            start: Vec::new(),
            members: Vec::new(),
            sorted: Vec::new(),
        };
        let mut walls = Couette {
            l: Vec3::from(lengths),
            sigma,
            plates: [plate(bottom), plate(top)],
            load: None,
            nx: 0,
            ny: 0,
            cell: [0.0; 2],
            epoch_length: 0.0,
        };
        walls.bin();
        walls.bind_cells(&CellGrid::new(lengths, sigma, 0));
        walls
    }

    /// Sorts each plate's hemispheres on fine x–y cells: σ/2 wide, or half the
    /// hemispheres' spacing where that is wider (a sparse plate needs no finer).
    fn bin(&mut self) {
        let count = self.plates.iter().map(|p| p.spheres.len()).max().unwrap_or(0).max(1);
        let (lx, ly) = (self.l.x, self.l.y);
        let width = (0.5 * self.sigma).max(0.5 * (lx * ly / count as f64).sqrt());
        let (n, cell) = CellGrid::shape([lx, ly, 1.0], width);
        let (nx, ny) = (n[0], n[1]);
        let index = |p: &[f64; 2]| {
            let cx = ((p[0].rem_euclid(lx) / cell[0]) as usize).min(nx - 1);
            let cy = ((p[1].rem_euclid(ly) / cell[1]) as usize).min(ny - 1);
            cx + nx * cy
        };
        for plate in &mut self.plates {
            let mut start = vec![0u32; nx * ny + 1];
            for s in &plate.spheres {
                start[index(s) + 1] += 1;
            }
            for c in 1..start.len() {
                start[c] += start[c - 1];
            }
            let mut fill = start.clone();
            plate.members = vec![0u32; plate.spheres.len()];
            for (k, s) in plate.spheres.iter().enumerate() {
                let c = index(s);
                plate.members[fill[c] as usize] = k as u32;
                fill[c] += 1;
            }
            plate.sorted = plate
                .members
                .iter()
                .map(|&k| plate.spheres[k as usize])
                .map(|[x, y]| [x.rem_euclid(lx), y.rem_euclid(ly)])
                .collect();
            plate.start = start;
        }
        (self.nx, self.ny, self.cell) = (nx, ny, [cell[0], cell[1]]);
    }

    /// The top plate under load control instead of at constant speed.
    pub fn with_load(mut self, load: LoadedPlate) -> Self {
        self.load = Some(load);
        self
    }

    fn plate_z(&self, plate: Plate, t: f64) -> f64 {
        match (plate, &self.load) {
            (Plate::Bottom, _) => 0.0,
            (Plate::Top, Some(load)) => load.z_at(t),
            (Plate::Top, None) => self.l.z,
        }
    }

    fn plate_shift(&self, plate: Plate, t: f64) -> f64 {
        match (plate, &self.load) {
            (Plate::Top, Some(load)) => load.x_at(t),
            _ => self.plates[plate as usize].velocity * t,
        }
    }

    fn plate_velocity(&self, plate: Plate) -> Vec3 {
        match (plate, &self.load) {
            (Plate::Top, Some(load)) => Vec3::new(load.u, 0.0, load.w),
            _ => Vec3::new(self.plates[plate as usize].velocity, 0.0, 0.0),
        }
    }

    /// When a centre at `r` moving at `v` (under gravity `g`) meets `plate`'s plane,
    /// where it stops σ/2 from it; at or beyond it by roundoff, only an approach
    /// collides (now).
    #[inline]
    fn plane_time(&self, plate: Plate, r: &Vec3, v: &Vec3, g: f64, t: f64) -> f64 {
        let half = 0.5 * self.sigma;
        let (level, up) = match plate {
            Plate::Bottom => (half, false),
            Plate::Top => (self.plate_z(Plate::Top, t) - half, true),
        };
        let plate_velocity = self.plate_velocity(plate);
        let gap = if up { level - r.z } else { r.z - level };
        let toward = if up { v.z - plate_velocity.z } else { -v.z };
        if gap <= 0.0 {
            if toward > 0.0 || (toward == 0.0 && !up && g > 0.0) {
                0.0
            } else {
                f64::INFINITY
            }
        } else {
            // the height relative to the plate, which moves at a constant velocity
            let vz = if up { v.z - plate_velocity.z } else { v.z };
            level_time(r.z, vz, g, level, up)
        }
    }

    /// Lab position of wall sphere `k` of `plate` at time `t`.
    pub fn sphere_position(&self, plate: Plate, k: usize, t: f64) -> Vec3 {
        let [x, y] = self.plates[plate as usize].spheres[k];
        Vec3::new((x + self.plate_shift(plate, t)).rem_euclid(self.l.x), y, self.plate_z(plate, t))
    }

    /// Every hemisphere's lab position and velocity at time `t`.
    pub fn hemispheres(&self, t: f64) -> Vec<(Vec3, Vec3)> {
        [Plate::Bottom, Plate::Top]
            .into_iter()
            .flat_map(|plate| {
                let u = self.plate_velocity(plate);
                (0..self.plates[plate as usize].spheres.len()).map(move |k| (self.sphere_position(plate, k, t), u))
            })
            .collect()
    }

    /// The plate's shift along x from `t` to the end of the present epoch (when the
    /// engine predicts again), lower first.
    fn shift_range(&self, plate: Plate, t: f64, epoch: u64) -> (f64, f64) {
        let end = match (plate, &self.load) {
            (Plate::Top, Some(load)) => load.t_ref + load.interval,
            _ if self.plates[plate as usize].velocity == 0.0 => t,
            _ => (epoch + 1) as f64 * self.epoch_length,
        };
        let (a, b) = (self.plate_shift(plate, t), self.plate_shift(plate, end.max(t)));
        (a.min(b), a.max(b))
    }
}

/// `d` brought to within half a box `l` of zero, for |d| < 2.5 l.
#[inline]
fn nearest(d: f64, l: f64) -> f64 {
    let mut d = d;
    if d > 0.5 * l {
        d -= l;
        if d > 0.5 * l {
            d -= l;
        }
    } else if d < -0.5 * l {
        d += l;
        if d < -0.5 * l {
            d += l;
        }
    }
    d
}

/// The fine cells along an axis of `n` cells `width` wide that cover [a, b]:
/// the first (wrapped into the axis) and how many, at most the whole axis.
#[inline]
fn cover(a: f64, b: f64, width: f64, n: usize) -> (isize, usize) {
    let first = (a / width).floor();
    let count = (((b / width).floor() - first) as usize + 1).min(n);
    ((first as i64).rem_euclid(n as i64) as isize, count)
}

impl Boundary for Couette {
    fn wall_spheres(&self, t: f64) -> Vec<(Vec3, Vec3)> {
        self.hemispheres(t)
    }

    /// z is bounded by the plates: 3 cells hold a particle and its neighbours.
    const MIN_CELLS: [usize; 3] = [4, 4, 3];

    const WALLS: bool = true;

    fn bind_cells(&mut self, grid: &CellGrid) {
        self.epoch_length = self.epoch_duration(grid);
    }

    fn lengths(&self) -> [f64; 3] {
        self.l.into()
    }

    #[inline]
    fn nearest_image(&self, dr: &mut Vec3, _dv: &mut Vec3, _t: f64) {
        for d in 0..2 {
            if dr[d] > 0.5 * self.l[d] {
                dr[d] -= self.l[d];
            } else if dr[d] < -0.5 * self.l[d] {
                dr[d] += self.l[d];
            }
        }
    }

    fn reenter(&self, dim: usize, up: bool, r: &mut Vec3, v: &mut Vec3, _t: f64) -> bool {
        if dim == 2 {
            // unreachable while the plate planes stop every centre σ/2 short of them;
            // kept inside as a last resort
            r.z = r.z.clamp(0.5 * self.sigma, self.l.z - 0.5 * self.sigma);
            v.z = -v.z;
            return false;
        }
        r[dim] += if up { -self.l[dim] } else { self.l[dim] };
        false
    }

    fn neighbour_cells(
        &self,
        grid: &CellGrid,
        cell: usize,
        _epoch: u64,
        out: &mut [u32; MAX_NEIGHBOUR_CELLS],
    ) -> usize {
        // the plates bound z: no wrapping
        let cz = grid.coords(cell)[2];
        column_neighbourhood(grid, cell, cz.saturating_sub(1)..=(cz + 1).min(grid.n[2] - 1), out)
    }

    fn epoch_duration(&self, grid: &CellGrid) -> f64 {
        if let Some(load) = &self.load {
            return load.interval;
        }
        let fastest = self.plates.iter().map(|p| p.velocity.abs()).fold(0.0, f64::max);
        grid.width[0] / fastest
    }

    fn start_epoch(&mut self, t: f64) -> bool {
        let (sigma, top) = (self.sigma, self.l.z);
        match &mut self.load {
            Some(load) => {
                load.update(t);
                // the plate must stay inside the grid and above a layer of spheres
                load.z > sigma && load.z + load.w.max(0.0) * load.interval < top
            }
            None => true,
        }
    }

    fn absorb(&mut self, hit: WallHit, dp: Vec3, t: f64) {
        if let (Plate::Top, Some(load)) = (hit.plate, &mut self.load) {
            load.impulse += dp;
            load.report.delayed_displacement += dp.norm() / load.mass * (load.t_ref + load.interval - t);
        }
    }

    fn load_report(&self) -> Option<LoadReport> {
        self.load.as_ref().map(|l| l.report)
    }

    fn lowest_top_layer(&self, grid: &CellGrid, slack: f64) -> usize {
        match &self.load {
            Some(load) => {
                let lowest = load.z.min(load.z + load.w * load.interval) - self.sigma - slack;
                ((lowest / grid.width[2]).floor().max(0.0) as usize).min(grid.n[2] - 1)
            }
            None => grid.n[2] - 1,
        }
    }

    fn streaming_velocity(&self, z: f64) -> Vec3 {
        let (lo, hi) = (self.plates[0].velocity, self.plates[1].velocity);
        let gap = self.load.as_ref().map_or(self.l.z, |load| load.z);
        Vec3::new(lo + (hi - lo) * z / gap, 0.0, 0.0)
    }

    fn predict_wall(&self, q: &WallQuery) -> Option<(f64, WallHit)> {
        let WallQuery { r, v, lo, hi, t, epoch, g, horizon } = *q;
        // the lowest the top plate's plane comes during this interval
        let lowest = match &self.load {
            Some(load) => load.z.min(load.z + load.w * load.interval),
            None => self.l.z,
        };
        // a centre touches a hemisphere only within σ of its plate's plane
        let near_top = hi.z >= lowest - self.sigma;
        let plate = if lo.z <= self.sigma {
            Plate::Bottom
        } else if near_top {
            Plate::Top
        } else {
            return None;
        };
        let mut best: Option<(f64, WallHit)> = None;
        let mut horizon = horizon;
        let (r, v) = (&r, &v);
        let plate_velocity = self.plate_velocity(plate);
        let t_plane = self.plane_time(plate, r, v, g, t);
        if t_plane < horizon {
            horizon = t_plane;
            best = Some((t_plane, WallHit { plate, sphere: PLANE }));
        }
        // the hemispheres of this plate, in its frame
        let p = &self.plates[plate as usize];
        let sigma2 = self.sigma * self.sigma;
        let shift = self.plate_shift(plate, t);
        let plate_z = self.plate_z(plate, t);
        let dv = plate_velocity - v;
        let accel = Vec3::new(0.0, 0.0, g);
        // the plate-frame cells of every hemisphere within σ of the region the centre
        // stays in, wherever the plate slides before the next rescan
        let (low_shift, high_shift) = self.shift_range(plate, t, epoch);
        let x_cells = cover(lo.x - self.sigma - high_shift, hi.x + self.sigma - low_shift, self.cell[0], self.nx);
        let y_cells = cover(lo.y - self.sigma, hi.y + self.sigma, self.cell[1], self.ny);
        // with the shift taken into the box, a sorted position is at most two boxes
        // from the centre: two comparisons bring it to the nearest image
        let shift = shift.rem_euclid(self.l.x);
        let (lx, ly) = (self.l.x, self.l.y);
        let mut scan = |cells: std::ops::Range<usize>| {
            let (first, last) = (p.start[cells.start] as usize, p.start[cells.end] as usize);
            for (&[x, y], &k) in p.sorted[first..last].iter().zip(&p.members[first..last]) {
                let dr = Vec3::new(nearest(x + shift - r.x, lx), nearest(y - r.y, ly), plate_z - r.z);
                let hit = if g == 0.0 {
                    quadratic_contact(&dr, &dv, sigma2, horizon)
                } else {
                    quartic_contact(&dr, &dv, &accel, sigma2, horizon)
                };
                if let Some(dt) = hit {
                    if dt < horizon {
                        horizon = dt;
                        best = Some((dt, WallHit { plate, sphere: k }));
                    }
                }
            }
        };
        for dy in 0..y_cells.1 {
            // a row's cells are one run, or two where it wraps around x
            let row = self.nx * wrap_index(y_cells.0, dy, self.ny);
            let (first, count) = (x_cells.0 as usize, x_cells.1);
            let end = first + count;
            scan(row + first..row + end.min(self.nx));
            if end > self.nx {
                scan(row..row + end - self.nx);
            }
        }
        best
    }

    fn wall_contact(&self, hit: WallHit, r: &Vec3, t: f64) -> Option<(Vec3, Vec3)> {
        let u = self.plate_velocity(hit.plate);
        let k = if hit.sphere == PLANE {
            match hit.plate {
                Plate::Bottom => -Vec3::z(),
                Plate::Top => Vec3::z(),
            }
        } else {
            let mut d = self.sphere_position(hit.plate, hit.sphere as usize, t) - r;
            self.nearest_image(&mut d, &mut Vec3::zeros(), t);
            d.normalize()
        };
        Some((k, u))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::engine::boundary::wrap_distance;

    const SIGMA: f64 = 1.0;
    const L: [f64; 3] = [4.0, 4.0, 6.0];

    /// A cell of plates `bottom` and `top` (hemisphere centres), the bottom moving at `u`.
    fn cell(bottom: Vec<[f64; 2]>, top: Vec<[f64; 2]>, u: f64) -> Couette {
        Couette::new(L, SIGMA, (u, bottom), (0.0, top))
    }

    fn query(walls: &Couette, r: Vec3, v: Vec3, g: f64) -> Option<(f64, WallHit)> {
        let grid = CellGrid::new(L, SIGMA, 0);
        let c = grid.coords(grid.cell_of(&r));
        let q = WallQuery {
            r,
            v,
            lo: Vec3::from(std::array::from_fn(|d| c[d] as f64 * grid.width[d])),
            hi: Vec3::from(std::array::from_fn(|d| (c[d] + 1) as f64 * grid.width[d])),
            t: 0.0,
            epoch: 0,
            g,
            horizon: f64::INFINITY,
        };
        walls.predict_wall(&q)
    }

    /// The plane of each plate stops a centre σ/2 from it: falling at 1 m/s from
    /// z = 0.9 reaches the bottom's at 0.4 s; rising to the top's the same way; from
    /// rest under gravity at sqrt(2 h/g).
    #[test]
    fn a_centre_meets_each_plate_plane_half_a_diameter_away() {
        let walls = cell(Vec::new(), Vec::new(), 0.0);
        let (t, hit) = query(&walls, Vec3::new(1.3, 1.7, 0.9), Vec3::new(0.2, 0.0, -1.0), 0.0).unwrap();
        assert_eq!(hit, WallHit { plate: Plate::Bottom, sphere: PLANE });
        assert!((t - 0.4).abs() < 1e-12, "{t}");
        let (t, hit) = query(&walls, Vec3::new(1.3, 1.7, 5.1), Vec3::new(0.0, 0.0, 0.5), 0.0).unwrap();
        assert_eq!(hit, WallHit { plate: Plate::Top, sphere: PLANE });
        assert!((t - 0.8).abs() < 1e-12, "{t}");
        let (t, _) = query(&walls, Vec3::new(1.3, 1.7, 0.9), Vec3::zeros(), 9.81).unwrap();
        assert!((t - (2.0 * 0.4 / 9.81f64).sqrt()).abs() < 1e-12, "{t}");
        // moving away from both, in the middle layers: nothing to meet
        assert!(query(&walls, Vec3::new(1.3, 1.7, 0.9), Vec3::new(0.0, 0.0, 1.0), 0.0).is_none());
        assert!(query(&walls, Vec3::new(1.3, 1.7, 3.0), Vec3::new(0.0, 0.0, -1.0), 0.0).is_none());
    }

    /// A hemisphere beside a falling centre (0.6σ off its axis) is met when they are
    /// σ apart, 0.8σ above its plate, before the plane; on the top plate the same
    /// from below, with the normal from the centre to the hemisphere.
    #[test]
    fn a_hemisphere_is_met_at_one_diameter() {
        let walls = cell(vec![[1.5, 1.5]], vec![[2.5, 2.5]], 0.0);
        let (t, hit) = query(&walls, Vec3::new(2.1, 1.5, 0.95), Vec3::new(0.0, 0.0, -2.0), 0.0).unwrap();
        assert_eq!(hit, WallHit { plate: Plate::Bottom, sphere: 0 });
        assert!((t - 0.075).abs() < 1e-12, "{t}");
        let (t, hit) = query(&walls, Vec3::new(3.1, 2.5, 5.05), Vec3::new(0.0, 0.0, 1.0), 0.0).unwrap();
        assert_eq!(hit, WallHit { plate: Plate::Top, sphere: 0 });
        assert!((t - 0.15).abs() < 1e-12, "{t}");
        let (k, u) = walls.wall_contact(hit, &Vec3::new(3.1, 2.5, 5.2), t).unwrap();
        assert!((k - Vec3::new(-0.6, 0.0, 0.8)).norm() < 1e-12, "{k:?}");
        assert_eq!(u, Vec3::zeros());
    }

    /// A plate sliding at u brings its hemisphere to a resting centre 0.8σ above the
    /// plane: they touch when the horizontal distance is 0.6σ, after (1.8 − 0.6)σ/u;
    /// across the periodic x boundary too; the hemisphere's position moves with it.
    #[test]
    fn a_sliding_plate_brings_its_hemispheres_along() {
        let u = 0.5;
        let walls = cell(vec![[0.5, 1.5]], Vec::new(), u);
        let (t, hit) = query(&walls, Vec3::new(2.3, 1.5, 0.8), Vec3::zeros(), 0.0).unwrap();
        assert_eq!(hit, WallHit { plate: Plate::Bottom, sphere: 0 });
        assert!((t - 1.2 / u).abs() < 1e-12, "{t}");
        // the same meeting through the boundary: the centre at x = 0.3, behind by 0.2 + 4 − 2.3
        let walls = cell(vec![[2.5, 1.5]], Vec::new(), u);
        let (t, _) = query(&walls, Vec3::new(0.3, 1.5, 0.8), Vec3::zeros(), 0.0).unwrap();
        assert!((t - 1.2 / u).abs() < 1e-12, "{t}");
        assert!((walls.sphere_position(Plate::Bottom, 0, 4.0) - Vec3::new(0.5, 1.5, 0.0)).norm() < 1e-12);
        assert_eq!(walls.hemispheres(0.0), vec![(Vec3::new(2.5, 1.5, 0.0), Vec3::new(u, 0.0, 0.0))]);
    }

    /// The fine-cell lookup finds every hemisphere contact that happens while the
    /// centre stays in its region and before the epoch ends: random queries on a
    /// jittered 12 × 12 plate of a wider box (its cells hold several hemispheres),
    /// sliding at ±u, against a scan of all of them; what the lookup reports is a
    /// real contact and no later than the guaranteed one.
    #[test]
    fn the_fine_cells_hold_every_reachable_hemisphere() {
        use rand::{Rng, SeedableRng};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(8);
        let l = [9.0, 7.5, 6.0];
        let spheres: Vec<[f64; 2]> = (0..144)
            .map(|k| {
                [(k % 12) as f64 * 0.75 + rng.gen_range(-0.2..0.2), (k / 12) as f64 * 0.625 + rng.gen_range(-0.2..0.2)]
            })
            .collect();
        let mut found = 0;
        for (case, u) in [0.7, -0.7, 0.0].into_iter().cycle().take(3000).enumerate() {
            let mut walls = Couette::new(l, SIGMA, (u, spheres.clone()), (0.0, Vec::new()));
            let grid = CellGrid::new(l, 1.4 * SIGMA, 0);
            walls.bind_cells(&grid);
            let epoch = case as u64 % 50;
            let t = (epoch as f64 + rng.gen_range(0.0..1.0)) * walls.epoch_length.min(10.0);
            let slack = 0.2 * rng.gen_range(0.0..1.0);
            let centre = Vec3::new(rng.gen_range(0.0..l[0]), rng.gen_range(0.0..l[1]), rng.gen_range(0.5..1.3));
            let r = centre + Vec3::new(rng.gen_range(-1.0..1.0), rng.gen_range(-1.0..1.0), 0.0) * slack * 0.5;
            let v = Vec3::new(rng.gen_range(-1.0..1.0), rng.gen_range(-1.0..1.0), rng.gen_range(-1.0..1.0));
            let (lo, hi) = (centre.add_scalar(-slack), centre.add_scalar(slack));
            let q = WallQuery { r, v, lo, hi, t, epoch, g: 0.0, horizon: f64::INFINITY };
            let lookup = walls.predict_wall(&q).filter(|(_, hit)| hit.sphere != PLANE).map(|(dt, _)| dt);
            // every hemisphere: contacts inside the region before the epoch's end
            let end = if u == 0.0 { f64::INFINITY } else { (epoch + 1) as f64 * walls.epoch_length - t };
            let mut guaranteed = f64::INFINITY;
            let mut earliest = f64::INFINITY;
            for k in 0..spheres.len() {
                let mut dr = walls.sphere_position(Plate::Bottom, k, t) - r;
                dr.x = wrap_distance(dr.x, l[0]);
                dr.y = wrap_distance(dr.y, l[1]);
                let dv = Vec3::new(u, 0.0, 0.0) - v;
                if let Some(dt) = quadratic_contact(&dr, &dv, SIGMA * SIGMA, f64::INFINITY) {
                    earliest = earliest.min(dt);
                    let at = r + v * dt;
                    let inside = (0..3).all(|d| at[d] >= lo[d] && at[d] <= hi[d]);
                    if inside && dt <= end {
                        guaranteed = guaranteed.min(dt);
                    }
                }
            }
            let plane = walls.predict_wall(&q).filter(|(_, hit)| hit.sphere == PLANE).map(|(dt, _)| dt);
            if guaranteed < plane.unwrap_or(f64::INFINITY) {
                found += 1;
                let dt = lookup.unwrap_or_else(|| panic!("case {case}: missed a contact at {guaranteed}"));
                // the two place the hemisphere by different roundings
                let ulps = 1e-12 * guaranteed;
                assert!(
                    dt <= guaranteed + ulps && dt >= earliest - ulps,
                    "case {case}: {dt} against {guaranteed} (earliest {earliest})"
                );
            }
        }
        assert!(found > 200, "only {found} cases had a reachable hemisphere");
    }
}
