//! The Couette cell's boundary: periodic in x and y, bounded in z by two plates,
//! each a square array of hemispheres (diameter σ, centres on the plate plane) in
//! front of the plate plane itself. Box coordinates run z ∈ [0, Lz], the plate planes
//! at z = 0 and z = Lz; a sphere centre never comes closer to a plane than σ/2.
//!
//! Wall spheres move with their plate (at `velocity` along x) and are looked up in
//! the plate's frame on the same x–y cells as the particles. As the plate slides by
//! one cell, the neighbourhoods of the particles next to it change: the engine
//! rescans them every `epoch_duration` (the same mechanism as Lees–Edwards).

use super::boundary::{layer_cells, local_x_cells, wrap_index, Boundary, WallQuery, MAX_NEIGHBOUR_CELLS};
use super::cells::CellGrid;
use crate::physics::contact::{quadratic_contact, quartic_contact};
use crate::physics::Vec3;

/// Which obstacle of which plate a particle meets.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct WallHit {
    pub plate: Plate,
    /// index of the wall sphere, or `PLANE`
    pub sphere: u32,
}

pub const PLANE: u32 = u32::MAX;

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Plate {
    Bottom = 0,
    Top = 1,
}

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

#[derive(Clone, Debug)]
pub struct Couette {
    l: Vec3,
    sigma: f64,
    plates: [PlateSpheres; 2],
    /// x–y cell grid shared with the particles' grid
    nx: usize,
    ny: usize,
}

impl Couette {
    /// `bottom` and `top`: (plate velocity, hemisphere centres in the plate frame).
    pub fn new(lengths: [f64; 3], sigma: f64, bottom: (f64, Vec<[f64; 2]>), top: (f64, Vec<[f64; 2]>)) -> Self {
        let grid = CellGrid::new(lengths, sigma, 0);
        let (nx, ny) = (grid.n[0], grid.n[1]);
        let width = grid.width;
        let index = |p: &[f64; 2]| {
            let cx = ((p[0].rem_euclid(lengths[0]) / width[0]) as usize).min(nx - 1);
            let cy = ((p[1].rem_euclid(lengths[1]) / width[1]) as usize).min(ny - 1);
            cx + nx * cy
        };
        let build = |(velocity, spheres): (f64, Vec<[f64; 2]>)| {
            let mut counts = vec![0u32; nx * ny + 1];
            for s in &spheres {
                counts[index(s) + 1] += 1;
            }
            for c in 1..counts.len() {
                counts[c] += counts[c - 1];
            }
            let mut fill = counts.clone();
            let mut members = vec![0u32; spheres.len()];
            for (k, s) in spheres.iter().enumerate() {
                let c = index(s);
                members[fill[c] as usize] = k as u32;
                fill[c] += 1;
            }
            PlateSpheres { velocity, spheres, start: counts, members }
        };
        Couette { l: Vec3::from(lengths), sigma, plates: [build(bottom), build(top)], nx, ny }
    }

    fn plate_z(&self, plate: Plate) -> f64 {
        match plate {
            Plate::Bottom => 0.0,
            Plate::Top => self.l.z,
        }
    }

    /// Lab position of wall sphere `k` of `plate` at time `t`.
    pub fn sphere_position(&self, plate: Plate, k: usize, t: f64) -> Vec3 {
        let p = &self.plates[plate as usize];
        let [x, y] = p.spheres[k];
        Vec3::new((x + p.velocity * t).rem_euclid(self.l.x), y, self.plate_z(plate))
    }

    /// Every hemisphere's lab position and velocity at time `t`.
    pub fn wall_spheres(&self, t: f64) -> Vec<(Vec3, Vec3)> {
        [Plate::Bottom, Plate::Top]
            .into_iter()
            .flat_map(|plate| {
                let u = Vec3::new(self.plates[plate as usize].velocity, 0.0, 0.0);
                (0..self.plates[plate as usize].spheres.len()).map(move |k| (self.sphere_position(plate, k, t), u))
            })
            .collect()
    }

    /// Plate-frame x cells a particle in x cell `cx` must scan during `epoch`.
    fn plate_x_cells(&self, plate: Plate, cx: usize, epoch: u64) -> (isize, usize) {
        let u = self.plates[plate as usize].velocity;
        let nx = self.nx as isize;
        if u == 0.0 {
            return (cx as isize - 1, 3);
        }
        if self.nx <= 4 {
            return (0, self.nx);
        }
        // the plate's shift is in [k w, (k + 1) w) (u > 0) or (−(k + 1) w, −k w] (u < 0)
        let k = (epoch % self.nx as u64) as isize;
        let first = if u > 0.0 { cx as isize - k - 2 } else { cx as isize + k - 1 };
        (first.rem_euclid(nx), 4)
    }
}

impl Boundary for Couette {
    const WALLS: bool = true;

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
        let c = grid.coords(cell);
        let mut n = 0;
        for z in c[2].saturating_sub(1)..=(c[2] + 1).min(grid.n[2] - 1) {
            layer_cells(grid, c, z, local_x_cells(c[0]), out, &mut n);
        }
        n
    }

    fn epoch_duration(&self, grid: &CellGrid) -> f64 {
        let fastest = self.plates.iter().map(|p| p.velocity.abs()).fold(0.0, f64::max);
        grid.width[0] / fastest
    }

    fn streaming_velocity(&self, z: f64) -> Vec3 {
        let (lo, hi) = (self.plates[0].velocity, self.plates[1].velocity);
        Vec3::new(lo + (hi - lo) * z / self.l.z, 0.0, 0.0)
    }

    fn predict_wall(&self, q: &WallQuery) -> Option<(f64, WallHit)> {
        let WallQuery { r, v, cell, n_z, t, epoch, g, horizon } = *q;
        let plate = if cell[2] == 0 {
            Plate::Bottom
        } else if cell[2] + 1 == n_z {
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
            Plate::Top => (self.l.z - half, true),
        };
        let (r, v) = (&r, &v);
        let gap = if up { level - r.z } else { r.z - level };
        let toward = if up { v.z } else { -v.z };
        let t_plane = if gap <= 0.0 {
            // at or beyond the plane by roundoff: only an approach collides
            if toward > 0.0 || (toward == 0.0 && !up && g > 0.0) {
                0.0
            } else {
                f64::INFINITY
            }
        } else if g == 0.0 {
            if toward > 0.0 {
                gap / toward
            } else {
                f64::INFINITY
            }
        } else {
            // z(t) = z + vz t − g t²/2 reaches the level: toward the plane along the
            // field (bottom) or against it (top)
            let a = if up { -0.5 * g } else { 0.5 * g };
            // a t² + toward t − gap = 0 written as gap − toward t − a t² = 0
            let disc = toward * toward + 4.0 * a * gap;
            if disc < 0.0 {
                f64::INFINITY
            } else if toward > 0.0 {
                2.0 * gap / (toward + disc.sqrt())
            } else if a > 0.0 {
                (disc.sqrt() - toward) / (2.0 * a)
            } else {
                f64::INFINITY
            }
        };
        if t_plane < horizon {
            horizon = t_plane;
            best = Some((t_plane, WallHit { plate, sphere: PLANE }));
        }
        // the hemispheres of this plate, in its frame
        let p = &self.plates[plate as usize];
        let sigma2 = self.sigma * self.sigma;
        let shift = p.velocity * t;
        let dv = Vec3::new(p.velocity, 0.0, 0.0) - v;
        let accel = Vec3::new(0.0, 0.0, g);
        let (x_first, x_count) = self.plate_x_cells(plate, cell[0], epoch);
        for dy in 0..3 {
            let cy = wrap_index(cell[1] as isize - 1, dy, self.ny);
            for dx in 0..x_count {
                let cx = wrap_index(x_first, dx, self.nx);
                let c = cx + self.nx * cy;
                for &k in &p.members[p.start[c] as usize..p.start[c + 1] as usize] {
                    let [x, y] = p.spheres[k as usize];
                    let mut dr = Vec3::new(x + shift, y, self.plate_z(plate)) - r;
                    dr.x -= self.l.x * (dr.x / self.l.x).round();
                    dr.y -= self.l.y * (dr.y / self.l.y).round();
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
        let u = Vec3::new(self.plates[hit.plate as usize].velocity, 0.0, 0.0);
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
