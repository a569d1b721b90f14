//! The Couette cell's boundary: periodic in x and y, bounded in z by two plates,
//! each a square array of hemispheres (diameter σ, centres on the plate plane) in
//! front of the plate plane itself. Box coordinates run z ∈ [0, Lz], the plate planes
//! at z = 0 and z = Lz; a sphere centre never comes closer to a plane than σ/2.
//!
//! Wall spheres move with their plate (at `velocity` along x) and are looked up in
//! the plate's frame on the same x–y cells as the particles. As the plate slides by
//! one cell, the neighbourhoods of the particles next to it change: the engine
//! rescans them every `epoch_duration` (the same mechanism as Lees–Edwards).

use super::boundary::{
    column_neighbourhood, wrap_distance, wrap_index, Boundary, LoadReport, Plate, WallHit, WallQuery,
    MAX_NEIGHBOUR_CELLS, PLANE,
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
    /// spheres of x–y cell c are `members[start[c]..start[c + 1]]`
    start: Vec<u32>,
    members: Vec<u32>,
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
    /// x–y cell grid shared with the particles' grid
    nx: usize,
    ny: usize,
}

impl Couette {
    /// `bottom` and `top`: (plate velocity, hemisphere centres in the plate frame).
    pub fn new(lengths: [f64; 3], sigma: f64, bottom: (f64, Vec<[f64; 2]>), top: (f64, Vec<[f64; 2]>)) -> Self {
        let plate = |(velocity, spheres): (f64, Vec<[f64; 2]>)| PlateSpheres {
            velocity,
            spheres,
            start: Vec::new(),
            members: Vec::new(),
        };
        let mut walls =
            Couette { l: Vec3::from(lengths), sigma, plates: [plate(bottom), plate(top)], load: None, nx: 0, ny: 0 };
        walls.bind_cells(&CellGrid::new(lengths, sigma, 0));
        walls
    }

    /// Sorts each plate's hemispheres by the x–y cells of `grid`.
    fn bin(&mut self, grid: &CellGrid) {
        let [nx, ny, _] = grid.n;
        let (lx, ly) = (self.l.x, self.l.y);
        let index = |p: &[f64; 2]| {
            let cx = ((p[0].rem_euclid(lx) / grid.width[0]) as usize).min(nx - 1);
            let cy = ((p[1].rem_euclid(ly) / grid.width[1]) as usize).min(ny - 1);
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
            plate.start = start;
        }
        (self.nx, self.ny) = (nx, ny);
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

    /// Plate-frame x cells a particle in x cell `cx` (or `slack` outside it) must scan
    /// during `epoch`.
    fn plate_x_cells(&self, plate: Plate, cx: usize, slack: f64, epoch: u64) -> (isize, usize) {
        let u = self.plates[plate as usize].velocity;
        let nx = self.nx as isize;
        if let (Plate::Top, Some(load)) = (plate, &self.load) {
            // the shift spans [lo, hi] over this interval: plate-frame x within σ
            let w = self.l.x / self.nx as f64;
            let (a, b) = (load.x, load.x + load.u * load.interval);
            let (lo, hi) = (a.min(b), a.max(b));
            let reach = self.sigma + slack;
            let first = ((cx as f64 * w - hi - reach) / w).floor() as isize;
            let last = (((cx + 1) as f64 * w - lo + reach) / w).floor() as isize;
            let count = ((last - first + 1) as usize).min(self.nx);
            return (first.rem_euclid(nx), count);
        }
        if u == 0.0 {
            return (cx as isize - 1, 3);
        }
        if self.nx <= 4 {
            return (0, self.nx);
        }
        // the plate's shift is in [k w, (k + 1) w) (u > 0) or (−(k + 1) w, −k w] (u < 0);
        // a cell is at least σ + slack wide, so a hemisphere within reach lies in
        // one of 4 plate-frame cells
        let k = (epoch % self.nx as u64) as isize;
        let first = if u > 0.0 { cx as isize - k - 2 } else { cx as isize + k - 1 };
        (first.rem_euclid(nx), 4)
    }
}

impl Boundary for Couette {
    fn wall_spheres(&self, t: f64) -> Vec<(Vec3, Vec3)> {
        self.hemispheres(t)
    }

    /// z is bounded by the plates: 3 cells hold a particle and its neighbours.
    const MIN_CELLS: [usize; 3] = [4, 4, 3];

    const WALLS: bool = true;

    fn bind_cells(&mut self, grid: &CellGrid) {
        self.bin(grid);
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
        let WallQuery { r, v, cell, slack, n_z, cell_height, t, epoch, g, horizon } = *q;
        let near_top = match &self.load {
            // any layer the plate can come within σ of during this interval
            Some(load) => {
                let lowest = load.z.min(load.z + load.w * load.interval);
                (cell[2] + 1) as f64 * cell_height + slack >= lowest - self.sigma
            }
            None => cell[2] + 1 == n_z,
        };
        let plate = if cell[2] == 0 {
            Plate::Bottom
        } else if near_top {
            Plate::Top
        } else {
            return None;
        };
        let half = 0.5 * self.sigma;
        let mut best: Option<(f64, WallHit)> = None;
        let mut horizon = horizon;
        // the plane: the centre stops σ/2 from it
        let (level, up) = match plate {
            Plate::Bottom => (half, false),
            Plate::Top => (self.plate_z(Plate::Top, t) - half, true),
        };
        let (r, v) = (&r, &v);
        let plate_velocity = self.plate_velocity(plate);
        let gap = if up { level - r.z } else { r.z - level };
        let toward = if up { v.z - plate_velocity.z } else { -v.z };
        let t_plane = if gap <= 0.0 {
            // at or beyond the plane by roundoff: only an approach collides
            if toward > 0.0 || (toward == 0.0 && !up && g > 0.0) {
                0.0
            } else {
                f64::INFINITY
            }
        } else {
            // the height relative to the plate, which moves at a constant velocity
            let vz = if up { v.z - plate_velocity.z } else { v.z };
            level_time(r.z, vz, g, level, up)
        };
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
        let (x_first, x_count) = self.plate_x_cells(plate, cell[0], slack, epoch);
        for dy in 0..3 {
            let cy = wrap_index(cell[1] as isize - 1, dy, self.ny);
            for dx in 0..x_count {
                let cx = wrap_index(x_first, dx, self.nx);
                let c = cx + self.nx * cy;
                for &k in &p.members[p.start[c] as usize..p.start[c + 1] as usize] {
                    let [x, y] = p.spheres[k as usize];
                    let mut dr = Vec3::new(x + shift, y, plate_z) - r;
                    dr.x = wrap_distance(dr.x, self.l.x);
                    dr.y = wrap_distance(dr.y, self.l.y);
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

    const SIGMA: f64 = 1.0;
    const L: [f64; 3] = [4.0, 4.0, 6.0];

    /// A cell of plates `bottom` and `top` (hemisphere centres), the bottom moving at `u`.
    fn cell(bottom: Vec<[f64; 2]>, top: Vec<[f64; 2]>, u: f64) -> Couette {
        Couette::new(L, SIGMA, (u, bottom), (0.0, top))
    }

    fn query(walls: &Couette, r: Vec3, v: Vec3, g: f64) -> Option<(f64, WallHit)> {
        let grid = CellGrid::new(L, SIGMA, 0);
        let cell = grid.coords(grid.cell_of(&r));
        let q = WallQuery {
            r,
            v,
            cell,
            slack: 0.0,
            n_z: grid.n[2],
            cell_height: grid.width[2],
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
}
