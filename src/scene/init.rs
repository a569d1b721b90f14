//! Initial states: non-overlapping random packings at any solid fraction up to 0.62,
//! and Maxwellian velocities with zero total momentum. Seeded and reproducible.
//!
//! Random sequential insertion jams near φ ≈ 0.38, so a packing is made by placing
//! centres uniformly and relaxing the overlaps of slightly inflated soft spheres with
//! FIRE (Bitzek et al., PRL 97, 170201 (2006)) until none is left; below random close
//! packing (0.64) the soft-sphere energy has zero-energy minima, so this converges.

use rand::Rng;
use rand_chacha::ChaCha8Rng;
use rand_distr::StandardNormal;

use crate::engine::boundary::{Boundary, Periodic, MAX_NEIGHBOUR_CELLS};
use crate::engine::cells::CellGrid;
use crate::engine::walls::Couette;
use crate::physics::Vec3;

/// Diameters are inflated by this factor during relaxation so that the final packing
/// keeps gaps of about this size at the true diameter.
const INFLATION: f64 = 1.0 + 2e-3;
const MAX_STEPS: usize = 200_000;
/// Steps between two questions to the caller whether to stop.
const STOP_CHECK_STEPS: usize = 16;

/// A relaxation whose largest overlap has not fallen by a tenth over this many steps is jammed.
const STAGNATION_STEPS: usize = 20_000;

#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum PackingError {
    #[error("relaxation to solid fraction {solid_fraction} left an overlap of {overlap:e} σ after {steps} steps")]
    NotRelaxed { solid_fraction: f64, overlap: f64, steps: usize },
    /// the caller asked it to stop (a cancel or a shutdown)
    #[error("stopped while packing")]
    Stopped,
}

/// Where a packing lives.
#[derive(Clone, Copy, Debug)]
pub enum Container<'a> {
    /// periodic in x, y and z
    Periodic([f64; 3]),
    /// periodic in x and y, between the planes z = 0 and z = Lz that centres keep σ/2
    /// away from, around fixed obstacle spheres (wall hemispheres, a crystal slab);
    /// spheres start with their centres in the z ranges `starts` (all of the gap
    /// when empty)
    Slab { lengths: [f64; 3], obstacles: &'a [Vec3], starts: &'a [(f64, f64)] },
}

/// `n` non-overlapping spheres of diameter `sigma` in `container`.
/// `stop` is asked now and then; when it answers true the packing ends as `Stopped`.
pub fn random_packing(
    n: usize,
    container: Container,
    sigma: f64,
    rng: &mut ChaCha8Rng,
    stop: &mut dyn FnMut() -> bool,
) -> Result<Vec<Vec3>, PackingError> {
    // work in units of the inflated diameter
    let d = sigma * INFLATION;
    match container {
        Container::Periodic(lengths) => {
            let l = lengths.map(|x| x / d);
            relax(n, &Periodic::new(l), &[], None, rng, stop).map(|x| scaled(x, d))
        }
        Container::Slab { lengths, obstacles, starts } => {
            let l = lengths.map(|x| x / d);
            let slab = Couette::new(l, 1.0, (0.0, Vec::new()), (0.0, Vec::new()));
            let fixed: Vec<Vec3> = obstacles.iter().map(|o| o / d).collect();
            let starts = starts.iter().map(|(a, b)| (a / d, b / d)).collect();
            relax(n, &slab, &fixed, Some(SlabLimits { height: l[2], starts }), rng, stop).map(|x| scaled(x, d))
        }
    }
    .map_err(|stopped| {
        let Some((overlap, steps)) = stopped else { return PackingError::Stopped };
        let volume: f64 = match container {
            Container::Periodic(l) | Container::Slab { lengths: l, .. } => l.iter().product(),
        };
        let solid_fraction = n as f64 * crate::physics::kinetic::sphere_volume(sigma) / volume;
        PackingError::NotRelaxed { solid_fraction, overlap, steps }
    })
}

fn scaled(x: Vec<Vec3>, d: f64) -> Vec<Vec3> {
    x.into_iter().map(|p| p * d).collect()
}

/// Planes bounding z, and the z ranges spheres start in (units of the diameter).
#[derive(Clone, Debug)]
struct SlabLimits {
    height: f64,
    starts: Vec<(f64, f64)>,
}

impl SlabLimits {
    /// A start height uniform over the ranges, each within [0.5, height − 0.5].
    fn start_height(&self, rng: &mut ChaCha8Rng) -> f64 {
        let (lo, hi) = (0.5, self.height - 0.5);
        let whole = [(lo, hi)];
        let ranges = if self.starts.is_empty() { &whole[..] } else { &self.starts[..] };
        let clamped = ranges.iter().map(|&(a, b)| (a.clamp(lo, hi), b.clamp(lo, hi)));
        let total: f64 = clamped.clone().map(|(a, b)| b - a).sum();
        let mut u = rng.gen::<f64>() * total;
        for (a, b) in clamped.clone() {
            if u < b - a {
                return a + u;
            }
            u -= b - a;
        }
        // only roundoff gets here: u was drawn below the total
        clamped.map(|(_, b)| b).next_back().unwrap_or(lo)
    }
}

/// FIRE relaxation of `n` unit spheres around `fixed` ones; in a `slab`, z is bounded
/// by planes at 0 and its height instead of periodic. Returns the largest overlap and
/// the step count on failure.
fn relax(
    n: usize,
    boundary: &impl Boundary,
    fixed: &[Vec3],
    slab: Option<SlabLimits>,
    rng: &mut ChaCha8Rng,
    stop: &mut dyn FnMut() -> bool,
) -> Result<Vec<Vec3>, Option<(f64, usize)>> {
    let l = boundary.lengths();
    let slab_height = slab.as_ref().map(|s| s.height);
    let mut x = random_starts(n, l, slab.as_ref(), rng);
    x.extend_from_slice(fixed);
    let total = x.len();
    let mut v = vec![Vec3::zeros(); n];
    let mut f = vec![Vec3::zeros(); total];
    let mut grid = CellGrid::new(l, 1.0, total);
    let mut cell_of = vec![0usize; total];
    let mut fire = Fire::new();
    let mut worst = f64::INFINITY;
    let overlaps = |x: &[Vec3], grid: &mut CellGrid, cell_of: &mut [usize], f: &mut [Vec3]| {
        forces(x, n, boundary, slab_height, grid, cell_of, f)
    };
    let mut checkpoint = f64::INFINITY;
    for step in 0..MAX_STEPS {
        worst = overlaps(&x, &mut grid, &mut cell_of, &mut f);
        if step % STOP_CHECK_STEPS == 0 && stop() {
            return Err(None);
        }
        if step % STAGNATION_STEPS == 0 {
            if step > 0 && worst > 0.9 * checkpoint {
                return Err(Some((worst, step)));
            }
            checkpoint = worst;
        }
        // done when every pair is farther apart than the true diameter, with margin
        let done = worst < 0.5 * (1.0 - 1.0 / INFLATION);
        if done || step % 64 == 0 {
            // number particles along a Morton curve of their cells, so that the cells a
            // particle scans lie close together in memory (here and in the engine)
            let mut order: Vec<usize> = (0..n).collect();
            order.sort_by_key(|&i| morton(grid.coords(cell_of[i])));
            if done {
                return Ok(order.into_iter().map(|i| x[i]).collect());
            }
            let mobile: Vec<Vec3> = order.iter().map(|&i| x[i]).collect();
            x[..n].copy_from_slice(&mobile);
            v = order.iter().map(|&i| v[i]).collect();
            worst = overlaps(&x, &mut grid, &mut cell_of, &mut f);
        }
        let dt = fire.mix(&mut v, &f[..n]);
        for ((x, v), f) in x.iter_mut().zip(v.iter_mut()).zip(&f) {
            *v += dt * f;
            *x += dt * *v;
            x[0] = x[0].rem_euclid(l[0]);
            x[1] = x[1].rem_euclid(l[1]);
            x[2] = if slab_height.is_some() { x[2].clamp(0.0, l[2]) } else { x[2].rem_euclid(l[2]) };
        }
    }
    Err(Some((worst, MAX_STEPS)))
}

/// `n` centres drawn uniformly in the box (heights in the slab's fluid, if given).
fn random_starts(n: usize, l: [f64; 3], slab: Option<&SlabLimits>, rng: &mut ChaCha8Rng) -> Vec<Vec3> {
    (0..n)
        .map(|_| {
            let (x, y) = (rng.gen::<f64>() * l[0], rng.gen::<f64>() * l[1]);
            let z = match slab {
                Some(s) => s.start_height(rng),
                None => rng.gen::<f64>() * l[2],
            };
            Vec3::new(x, y, z)
        })
        .collect()
}

/// FIRE's state (Bitzek et al. 2006): the time step and the mixing of the
/// velocities toward the forces.
struct Fire {
    dt: f64,
    alpha: f64,
    since_uphill: usize,
}

impl Fire {
    const DT_MAX: f64 = 0.2;
    const ALPHA_START: f64 = 0.1;

    fn new() -> Fire {
        Fire { dt: 0.05, alpha: Fire::ALPHA_START, since_uphill: 0 }
    }

    /// Mixes the velocities toward the forces while the power is positive, and
    /// stops them when it is not; the time step of the next move.
    fn mix(&mut self, v: &mut [Vec3], f: &[Vec3]) -> f64 {
        let power: f64 = f.iter().zip(v.iter()).map(|(f, v)| f.dot(v)).sum();
        let f_norm = f.iter().map(|f| f.norm_squared()).sum::<f64>().sqrt();
        let v_norm = v.iter().map(|v| v.norm_squared()).sum::<f64>().sqrt();
        if power > 0.0 {
            for (v, f) in v.iter_mut().zip(f) {
                *v = (1.0 - self.alpha) * *v + self.alpha * v_norm / f_norm.max(f64::MIN_POSITIVE) * f;
            }
            self.since_uphill += 1;
            if self.since_uphill > 5 {
                self.dt = (self.dt * 1.1).min(Fire::DT_MAX);
                self.alpha *= 0.99;
            }
        } else {
            self.since_uphill = 0;
            self.dt *= 0.5;
            self.alpha = Fire::ALPHA_START;
            v.iter_mut().for_each(|v| *v = Vec3::zeros());
        }
        self.dt
    }
}

/// Interleaves the bits of three cell coordinates (21 bits each).
fn morton(c: [usize; 3]) -> u64 {
    let spread = |x: usize| {
        let mut x = x as u64 & 0x1f_ffff;
        x = (x | x << 32) & 0x1f00000000ffff;
        x = (x | x << 16) & 0x1f0000ff0000ff;
        x = (x | x << 8) & 0x100f00f00f00f00f;
        x = (x | x << 4) & 0x10c30c30c30c30c3;
        (x | x << 2) & 0x1249249249249249
    };
    spread(c[0]) | spread(c[1]) << 1 | spread(c[2]) << 2
}

/// Harmonic overlap forces between unit spheres (the first `mobile` move) and with
/// the slab's planes; returns the largest overlap.
fn forces(
    x: &[Vec3],
    mobile: usize,
    boundary: &impl Boundary,
    slab_height: Option<f64>,
    grid: &mut CellGrid,
    cell_of: &mut [usize],
    f: &mut [Vec3],
) -> f64 {
    grid.clear();
    for (i, p) in x.iter().enumerate() {
        cell_of[i] = grid.cell_of(p);
        grid.insert(i, cell_of[i]);
    }
    f.iter_mut().for_each(|f| *f = Vec3::zeros());
    let mut worst: f64 = 0.0;
    let mut cells = [0u32; MAX_NEIGHBOUR_CELLS];
    for i in 0..x.len() {
        let count = boundary.neighbour_cells(grid, cell_of[i], 0, &mut cells);
        for &c in &cells[..count] {
            for ju in grid.members(c as usize).filter(|&j| j > i && i < mobile) {
                let mut dr = x[ju] - x[i];
                boundary.nearest_image(&mut dr, &mut Vec3::zeros(), 0.0);
                let r2 = dr.norm_squared();
                if r2 < 1.0 {
                    let r = r2.sqrt();
                    let overlap = 1.0 - r;
                    worst = worst.max(overlap);
                    let push = overlap / r.max(1e-12) * dr;
                    f[i] -= push;
                    f[ju] += push;
                }
            }
        }
    }
    if let Some(h) = slab_height {
        for (p, f) in x[..mobile].iter().zip(f.iter_mut()) {
            let (below, above) = (0.5 - p.z, p.z - (h - 0.5));
            if below > 0.0 {
                f.z += below;
                worst = worst.max(below);
            }
            if above > 0.0 {
                f.z -= above;
                worst = worst.max(above);
            }
        }
    }
    worst
}

/// Gaussian velocities with exactly zero mean and exactly the variance
/// `variance` per component (m²/s²).
pub fn maxwellian(n: usize, variance: f64, rng: &mut ChaCha8Rng) -> Vec<Vec3> {
    let mut v: Vec<Vec3> = (0..n)
        .map(|_| Vec3::new(rng.sample(StandardNormal), rng.sample(StandardNormal), rng.sample(StandardNormal)))
        .collect();
    if n < 2 {
        return vec![Vec3::zeros(); n];
    }
    let mean = v.iter().sum::<Vec3>() / n as f64;
    v.iter_mut().for_each(|x| *x -= mean);
    let current = v.iter().map(|x| x.norm_squared()).sum::<f64>() / (3 * n) as f64;
    let scale = (variance / current).sqrt();
    v.iter_mut().for_each(|x| *x *= scale);
    v
}
