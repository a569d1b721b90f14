//! Boundary conditions: how a relative vector is brought to its nearest image, what
//! happens when a particle leaves the box, and which cells neighbour a cell.

use super::cells::CellGrid;
use crate::physics::Vec3;

/// The largest neighbourhood any boundary visits (3×3 cells in two layers plus 4×3
/// shifted cells across a sliding-brick face).
pub const MAX_NEIGHBOUR_CELLS: usize = 36;

/// A particle asking for its next wall event.
#[derive(Clone, Copy, Debug)]
pub struct WallQuery {
    pub r: Vec3,
    pub v: Vec3,
    /// the box the centre stays in until its next event (its cell; with neighbour
    /// lists the cube around its shell)
    pub lo: Vec3,
    pub hi: Vec3,
    pub t: f64,
    pub epoch: u64,
    /// acceleration along −z
    pub g: f64,
    /// only events within this time matter
    pub horizon: f64,
}

// What a wall contact names and a loaded plate reports: the types of the trait's
// walled implementors, kept beside the trait so that it names none of them.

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

/// What a load-controlled run measured about its plate.
#[derive(Clone, Copy, Debug, Default, PartialEq, serde::Serialize)]
pub struct LoadReport {
    pub updates: u64,
    /// time integrals of the gap and of the spring force, for their means
    pub gap_time: f64,
    pub time: f64,
    /// Σ |∫ (F_spring(t) − F_held) dt| over intervals and Σ |∫ F_spring dt|, N s
    pub spring_impulse_error: f64,
    pub spring_impulse: f64,
    /// Σ |J|/M × (delay until applied), m
    pub delayed_displacement: f64,
    /// lowest and highest plate plane heights (box coordinates), m
    pub z_min: f64,
    pub z_max: f64,
}

pub trait Boundary {
    /// True when the box has walls: only then are `predict_wall` and `wall_contact` called.
    const WALLS: bool = false;

    fn lengths(&self) -> [f64; 3];

    /// Fewest cells per axis for which the nearest image is the one a contact can
    /// happen through: a pair in neighbouring cells is less than 2 cells apart
    /// along a periodic axis, which is nearest only with 4 cells or more (with 3,
    /// a pair can meet through the image that was the farther when predicted).
    const MIN_CELLS: [usize; 3] = [4, 4, 4];

    /// True when images move relative to the box (Lees–Edwards): a pair's nearest
    /// image then changes with time alone, which neighbour lists cannot follow.
    const MOVING_IMAGES: bool = false;

    /// The engine's cells, which set its rescan interval: a wall prediction must hold
    /// until the next rescan.
    fn bind_cells(&mut self, _grid: &CellGrid) {}

    /// Turns `dr = r_j − r_i` and `dv = v_j − v_i` into those of the image of j nearest
    /// to i at time `t`.
    fn nearest_image(&self, dr: &mut Vec3, dv: &mut Vec3, t: f64);

    /// A particle leaves the box through face `dim` (`up`: the high face) at time `t`:
    /// bring it back into the box. Returns true if the move changed its other
    /// coordinates (so its cell must be found anew).
    fn reenter(&self, dim: usize, up: bool, r: &mut Vec3, v: &mut Vec3, t: f64) -> bool;

    /// Cells neighbouring `cell` (itself included) during rescan epoch `epoch`; returns
    /// how many were written to `out`.
    fn neighbour_cells(&self, grid: &CellGrid, cell: usize, epoch: u64, out: &mut [u32; MAX_NEIGHBOUR_CELLS]) -> usize;

    /// Time between the instants at which neighbourhoods change without any particle
    /// moving (the sliding faces of Lees–Edwards); infinite when they never do.
    fn epoch_duration(&self, grid: &CellGrid) -> f64;

    /// The streaming velocity at height z (zero without shear).
    fn streaming_velocity(&self, z: f64) -> Vec3;

    /// Time from now and obstacle of the particle's next wall contact within the horizon.
    fn predict_wall(&self, _query: &WallQuery) -> Option<(f64, WallHit)> {
        None
    }

    /// A new epoch begins at `t` (moving plates update); false when the boundary can
    /// no longer hold the particles.
    fn start_epoch(&mut self, _t: f64) -> bool {
        true
    }

    /// Momentum `dp` given to a wall at time `t`.
    fn absorb(&mut self, _hit: WallHit, _dp: Vec3, _t: f64) {}

    /// Every wall sphere's lab position and velocity at time `t` (none without walls).
    fn wall_spheres(&self, _t: f64) -> Vec<(Vec3, Vec3)> {
        Vec::new()
    }

    /// What a load-controlled plate measured (none without one).
    fn load_report(&self) -> Option<LoadReport> {
        None
    }

    /// The lowest cell layer whose particles (at most `slack` outside their cells)
    /// the top wall can reach this epoch.
    fn lowest_top_layer(&self, grid: &CellGrid, _slack: f64) -> usize {
        grid.n[2] - 1
    }

    /// For a wall contact of a particle at `r` at time `t`: the unit normal from the
    /// centre toward the contact, and the wall's velocity.
    fn wall_contact(&self, _hit: WallHit, _r: &Vec3, _t: f64) -> Option<(Vec3, Vec3)> {
        None
    }
}

/// Periodic in x, y and z.
#[derive(Clone, Debug)]
pub struct Periodic {
    l: Vec3,
}

impl Periodic {
    pub fn new(lengths: [f64; 3]) -> Self {
        Periodic { l: Vec3::from(lengths) }
    }
}

#[inline]
fn wrap_component(x: &mut f64, l: f64) {
    if *x > 0.5 * l {
        *x -= l;
    } else if *x < -0.5 * l {
        *x += l;
    }
}

/// The nearest periodic image of a distance `d` along an axis of length `l`, for
/// any `d` (a Lees–Edwards offset or a plate's shift can be several boxes long).
#[inline]
pub fn wrap_distance(d: f64, l: f64) -> f64 {
    d - l * (d / l).round()
}

/// `first + k` wrapped into [0, n), for 0 ≤ k < n and −n ≤ first < 2n, without division.
#[inline]
pub(crate) fn wrap_index(first: isize, k: usize, n: usize) -> usize {
    let x = first + k as isize;
    let n = n as isize;
    (if x < 0 {
        x + n
    } else if x >= n {
        x - n
    } else {
        x
    }) as usize
}

/// Writes the cells of layer `z` at y offsets −1..=1 around `c` and at the x cells
/// `x_cells` (first, count), all wrapped.
#[inline]
fn layer_cells(
    grid: &CellGrid,
    c: [usize; 3],
    z: usize,
    x_cells: (isize, usize),
    out: &mut [u32; MAX_NEIGHBOUR_CELLS],
    n: &mut usize,
) {
    let (x_first, x_count) = x_cells;
    let [nx, ny, _] = grid.n;
    let plane = grid.index([0, 0, z]);
    for dy in 0..3 {
        let row = plane + nx * wrap_index(c[1] as isize - 1, dy, ny);
        for dx in 0..x_count {
            out[*n] = (row + wrap_index(x_first, dx, nx)) as u32;
            *n += 1;
        }
    }
}

/// The 3×3 x–y cells around `cell` in each of the layers `z_layers`; returns how
/// many were written.
#[inline]
pub(crate) fn column_neighbourhood(
    grid: &CellGrid,
    cell: usize,
    z_layers: impl IntoIterator<Item = usize>,
    out: &mut [u32; MAX_NEIGHBOUR_CELLS],
) -> usize {
    let c = grid.coords(cell);
    let mut n = 0;
    for z in z_layers {
        layer_cells(grid, c, z, local_x_cells(c[0]), out, &mut n);
    }
    n
}

/// The 3 x cells around `cx`.
#[inline]
fn local_x_cells(cx: usize) -> (isize, usize) {
    (cx as isize - 1, 3)
}

/// The z layers at offsets −1..=1 of `cz`: (layer, offset).
#[inline]
fn layers(nz: usize, cz: usize) -> impl Iterator<Item = (usize, isize)> {
    (-1..=1).map(move |dz| (wrap_index(cz as isize + dz, 0, nz), dz))
}

impl Boundary for Periodic {
    fn lengths(&self) -> [f64; 3] {
        self.l.into()
    }

    #[inline]
    fn nearest_image(&self, dr: &mut Vec3, _dv: &mut Vec3, _t: f64) {
        wrap_component(&mut dr.x, self.l.x);
        wrap_component(&mut dr.y, self.l.y);
        wrap_component(&mut dr.z, self.l.z);
    }

    fn reenter(&self, dim: usize, up: bool, r: &mut Vec3, _v: &mut Vec3, _t: f64) -> bool {
        r[dim] += if up { -self.l[dim] } else { self.l[dim] };
        false
    }

    #[inline]
    fn neighbour_cells(
        &self,
        grid: &CellGrid,
        cell: usize,
        _epoch: u64,
        out: &mut [u32; MAX_NEIGHBOUR_CELLS],
    ) -> usize {
        let cz = grid.coords(cell)[2];
        column_neighbourhood(grid, cell, layers(grid.n[2], cz).map(|(z, _)| z), out)
    }

    fn epoch_duration(&self, _grid: &CellGrid) -> f64 {
        f64::INFINITY
    }

    fn streaming_velocity(&self, _z: f64) -> Vec3 {
        Vec3::zeros()
    }
}

/// Lees–Edwards sliding-brick boundaries: periodic in x and y; the image of the box
/// above (z + Lz) is shifted by Δ(t) = s t mod Lx in x and moves at +s, with
/// s = γ Lz, so the streaming velocity is u_x = γ (z − Lz/2).
#[derive(Clone, Debug)]
pub struct LeesEdwards {
    l: Vec3,
    shear_rate: f64,
}

impl LeesEdwards {
    pub fn new(lengths: [f64; 3], shear_rate: f64) -> Self {
        LeesEdwards { l: Vec3::from(lengths), shear_rate }
    }

    /// Velocity of the image above relative to the box.
    fn sliding_speed(&self) -> f64 {
        self.shear_rate * self.l.z
    }

    fn offset(&self, t: f64) -> f64 {
        (self.sliding_speed() * t).rem_euclid(self.l.x)
    }
}

impl Boundary for LeesEdwards {
    /// Across the sliding face a pair's x distance also moves by up to a cell with
    /// the image during an epoch, and each partner by up to a cell in its own: it is
    /// under 4 cells at prediction, nearest only with 8 cells along x.
    const MIN_CELLS: [usize; 3] = [8, 4, 4];

    const MOVING_IMAGES: bool = true;

    fn lengths(&self) -> [f64; 3] {
        self.l.into()
    }

    #[inline]
    fn nearest_image(&self, dr: &mut Vec3, dv: &mut Vec3, t: f64) {
        if dr.z > 0.5 * self.l.z {
            dr.z -= self.l.z;
            dr.x -= self.offset(t);
            dv.x -= self.sliding_speed();
        } else if dr.z < -0.5 * self.l.z {
            dr.z += self.l.z;
            dr.x += self.offset(t);
            dv.x += self.sliding_speed();
        }
        dr.x = wrap_distance(dr.x, self.l.x);
        wrap_component(&mut dr.y, self.l.y);
    }

    fn reenter(&self, dim: usize, up: bool, r: &mut Vec3, v: &mut Vec3, t: f64) -> bool {
        if dim != 2 {
            r[dim] += if up { -self.l[dim] } else { self.l[dim] };
            return false;
        }
        let sign = if up { -1.0 } else { 1.0 };
        r.z += sign * self.l.z;
        r.x = (r.x + sign * self.offset(t)).rem_euclid(self.l.x);
        v.x += sign * self.sliding_speed();
        true
    }

    fn neighbour_cells(&self, grid: &CellGrid, cell: usize, epoch: u64, out: &mut [u32; MAX_NEIGHBOUR_CELLS]) -> usize {
        let c = grid.coords(cell);
        let (nx, nz) = (grid.n[0], grid.n[2]);
        // the image offset is in [k w, (k + 1) w) during the epoch
        let k = (epoch % nx as u64) as isize;
        let cx = c[0] as isize;
        let mut n = 0;
        for (z, dz) in layers(nz, c[2]) {
            let crosses_top = c[2] as isize + dz >= nz as isize;
            let crosses_bottom = (c[2] as isize + dz) < 0;
            let x_cells = if nx <= 4 && (crosses_top || crosses_bottom) {
                (0, nx)
            } else if crosses_top {
                ((cx - k - 2).rem_euclid(nx as isize), 4)
            } else if crosses_bottom {
                ((cx + k - 1).rem_euclid(nx as isize), 4)
            } else {
                local_x_cells(c[0])
            };
            layer_cells(grid, c, z, x_cells, out, &mut n);
        }
        n
    }

    fn epoch_duration(&self, grid: &CellGrid) -> f64 {
        grid.width[0] / self.sliding_speed().abs()
    }

    fn streaming_velocity(&self, z: f64) -> Vec3 {
        Vec3::new(self.shear_rate * (z - 0.5 * self.l.z), 0.0, 0.0)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    /// Every pair closer than one cell width at any time of an epoch (nearest image by
    /// brute force) lies in the neighbourhood the boundary gives for that epoch.
    fn neighbourhoods_cover_all_close_pairs(boundary: &impl Boundary, lengths: [f64; 3], sigma: f64) {
        let grid = CellGrid::new(lengths, sigma, 0);
        let epoch_duration = boundary.epoch_duration(&grid);
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        let mut close_pairs = 0;
        for round in 0..200 {
            let epoch = round as u64 * 7;
            let t = if epoch_duration.is_finite() {
                (epoch as f64 + [0.0, 0.5, 0.999_999][round % 3]) * epoch_duration
            } else {
                0.0
            };
            let pts: Vec<Vec3> = (0..300)
                .map(|_| {
                    Vec3::new(
                        rng.gen::<f64>() * lengths[0],
                        rng.gen::<f64>() * lengths[1],
                        rng.gen::<f64>() * lengths[2],
                    )
                })
                .collect();
            for (i, a) in pts.iter().enumerate() {
                let mut cells = [0u32; MAX_NEIGHBOUR_CELLS];
                let count = boundary.neighbour_cells(&grid, grid.cell_of(a), epoch, &mut cells);
                for (j, b) in pts.iter().enumerate() {
                    if i == j {
                        continue;
                    }
                    let mut dr = b - a;
                    boundary.nearest_image(&mut dr, &mut Vec3::zeros(), t);
                    if dr.norm() < sigma {
                        close_pairs += 1;
                        let cell = grid.cell_of(b) as u32;
                        assert!(
                            cells[..count].contains(&cell),
                            "pair at {} in epoch {epoch} (t = {t}) not covered",
                            dr.norm()
                        );
                    }
                }
            }
        }
        assert!(close_pairs > 1000);
    }

    /// The nearest image lies within half a box, for distances of many boxes
    /// either way.
    #[test]
    fn wrap_distance_is_the_nearest_image() {
        use rand::{Rng, SeedableRng};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
        let l = 0.0317;
        for _ in 0..100_000 {
            let d: f64 = rng.gen_range(-50.0..50.0) * l;
            let w = wrap_distance(d, l);
            assert!(((d - w) / l - ((d - w) / l).round()).abs() < 1e-9, "{d}: not a whole number of boxes");
            assert!(w.abs() <= 0.5 * l * (1.0 + 1e-12), "{d} -> {w}");
        }
        assert_eq!(wrap_distance(0.0, l), 0.0);
        assert_eq!(wrap_distance(-0.75 * l, l), -0.75 * l + l);
    }

    #[test]
    fn periodic_neighbourhoods_are_complete() {
        neighbourhoods_cover_all_close_pairs(&Periodic::new([5.0, 6.0, 7.0]), [5.0, 6.0, 7.0], 1.0);
    }

    #[test]
    fn sliding_brick_neighbourhoods_are_complete_over_each_epoch() {
        let l = [7.0, 5.0, 6.0];
        neighbourhoods_cover_all_close_pairs(&LeesEdwards::new(l, 0.37), l, 1.0);
        let l = [4.0, 3.0, 3.0];
        neighbourhoods_cover_all_close_pairs(&LeesEdwards::new(l, 2.0), l, 1.0);
    }

    #[test]
    fn reentry_through_a_sliding_face_shifts_and_boosts() {
        let le = LeesEdwards::new([4.0, 4.0, 5.0], 2.0);
        let mut r = Vec3::new(1.0, 2.0, 5.0);
        let mut v = Vec3::new(0.1, 0.0, 1.0);
        let t = 0.3; // offset s t = 10 × 0.3 = 3
        assert!(le.reenter(2, true, &mut r, &mut v, t));
        assert!((r - Vec3::new(2.0, 2.0, 0.0)).norm() < 1e-12, "{r}");
        assert!((v.x - (0.1 - 10.0)).abs() < 1e-12);
    }
}
