//! Neighbour lists for event-driven dynamics (Donev, Torquato & Stillinger, J. Comput.
//! Phys. 202 (2005) 737, for spheres). Each particle owns a shell: a ball of radius
//! ρ = sσ/2 around its centre at its last rebuild. Two particles can touch only if
//! their shells' centres are less than σ + 2ρ apart, so while both stay inside their
//! shells a prediction need only scan that list, the ~5–8 nearest, where the cells
//! hold ~26. Leaving the shell is an event of its own: the particle's list is rebuilt
//! from the cells (which hold shell centres) and it is entered in its new neighbours'
//! lists, so every list stays symmetric.

use crate::physics::Vec3;

/// How a prediction finds its candidates: a type parameter of the engine, so that
/// either engine compiles without the other's terms.
pub trait Search: Copy {
    const LISTS: bool;
    /// The shell's width s, in σ (zero for the cells).
    fn shell(&self) -> f64;
}

/// Candidates from the 27 cells around the particle's own; a particle's event list
/// holds its cell crossings.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Cells;

/// Candidates from the particle's neighbour list; its event list holds its shell exits.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Lists {
    /// The shell's width s, in σ: a list holds the particles within (1 + s)σ.
    pub shell: f64,
}

impl Search for Cells {
    const LISTS: bool = false;
    fn shell(&self) -> f64 {
        0.0
    }
}

impl Search for Lists {
    const LISTS: bool = true;
    fn shell(&self) -> f64 {
        self.shell
    }
}

impl Lists {
    /// Below this solid fraction the cells are faster (elastic box, N = 4000, the
    /// docs/performance.md's table): a particle leaves a shell thin enough to pay
    /// more often than its list saves.
    pub const PAYS_FROM: f64 = 0.43;

    /// The fastest shell measured at solid fraction `phi` (elastic box, N = 4000):
    /// denser, it narrows as the free paths shorten.
    pub fn tuned(phi: f64) -> Self {
        // (φ, the fastest s) as measured; linear between, held beyond
        const MEASURED: [(f64, f64); 3] = [(0.45, 0.6), (0.5, 0.55), (0.58, 0.4)];
        let (first, last) = (MEASURED[0], MEASURED[MEASURED.len() - 1]);
        let shell = if phi <= first.0 {
            first.1
        } else {
            MEASURED.windows(2).find(|w| phi < w[1].0).map_or(last.1, |w| {
                let ((a, s_a), (b, s_b)) = (w[0], w[1]);
                s_a + (s_b - s_a) * (phi - a) / (b - a)
            })
        };
        Lists { shell }
    }
}

/// A shell's centre, in single precision (12 bytes per particle fewer than double).
/// A centre is only where a shell is, and every use reads it as stored, so the
/// rounding (at most 2⁻²⁴ of the box) costs nothing while it is small beside the
/// shell: `holds` asks it to be under 1 % of the radius.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Centre([f32; 3]);

impl Centre {
    #[inline]
    pub fn new(r: &Vec3) -> Self {
        Centre([r.x as f32, r.y as f32, r.z as f32])
    }

    #[inline]
    pub fn get(&self) -> Vec3 {
        Vec3::new(self.0[0] as f64, self.0[1] as f64, self.0[2] as f64)
    }

    /// Whether centres in a box of `lengths` (and up to a shell beyond) round by
    /// less than 1 % of a shell of `radius`.
    pub fn holds(lengths: [f64; 3], radius: f64) -> bool {
        let largest = lengths.iter().fold(0.0f64, |a, &l| a.max(l)) + radius;
        largest * f32::EPSILON as f64 <= 0.01 * radius
    }
}

/// Entries in one 64-byte line: a list's count and the first 15 neighbours.
const LINE: usize = 16;
/// Room left in each row beyond the longest first list: lists lengthen as a random
/// start settles, and each widening copies every row.
const HEADROOM: usize = 4;

/// Every particle's shell centre and neighbours. Particle i's list is the row
/// `rows[offset + i·stride ..][..stride]`: its count, then its neighbours. Rows are
/// whole 64-byte lines, sized for the longest first list with room to spare; a row
/// that would overflow widens every row by a line (which copies them all, rarely).
#[derive(Clone, Debug, Default)]
pub struct NeighbourLists {
    particles: usize,
    rows: Vec<u32>,
    stride: usize,
    /// puts the rows on 64-byte lines whatever the allocation's alignment
    offset: usize,
}

impl NeighbourLists {
    /// Empty lists of `particles` with room for `longest` neighbours and a few more.
    pub fn new(particles: usize, longest: usize) -> Self {
        let mut lists = NeighbourLists { particles, ..Self::default() };
        lists.lay_out((longest + 1 + HEADROOM).next_multiple_of(LINE));
        lists
    }

    /// Allocates empty rows `stride` wide.
    fn lay_out(&mut self, stride: usize) {
        let n = self.particles;
        self.rows = super::memory::filled(n * stride + LINE, 0);
        let misalignment = self.rows.as_ptr() as usize % 64;
        self.offset = if misalignment == 0 { 0 } else { (64 - misalignment) / 4 };
        self.stride = stride;
    }

    #[inline]
    fn row(&self, i: usize) -> usize {
        self.offset + i * self.stride
    }

    /// The neighbours of `i`.
    #[inline]
    pub fn of(&self, i: usize) -> &[u32] {
        let row = self.row(i);
        &self.rows[row + 1..row + 1 + self.rows[row] as usize]
    }

    /// The neighbour list row of `i`, for a prefetch before it is read.
    #[inline]
    pub fn head(&self, i: usize) -> &u32 {
        &self.rows[self.row(i)]
    }

    /// Enters `i` and `j` in each other's lists.
    pub fn link(&mut self, i: usize, j: usize) {
        self.push(i, j as u32);
        self.push(j, i as u32);
    }

    fn push(&mut self, i: usize, j: u32) {
        if self.rows[self.row(i)] as usize + 1 == self.stride {
            self.widen();
        }
        let row = self.row(i);
        let count = self.rows[row] as usize;
        self.rows[row + 1 + count] = j;
        self.rows[row] += 1;
    }

    /// Doubles every row's width, keeping the lists.
    fn widen(&mut self) {
        let (old, old_offset, old_stride) = (std::mem::take(&mut self.rows), self.offset, self.stride);
        self.lay_out(old_stride + LINE);
        for i in 0..self.particles {
            let (from, to) = (old_offset + i * old_stride, self.row(i));
            let len = 1 + old[from] as usize;
            self.rows[to..to + len].copy_from_slice(&old[from..from + len]);
        }
    }

    /// Takes `i` out of its neighbours' lists and empties its own.
    pub fn unlink_all(&mut self, i: usize) {
        let row = self.row(i);
        for k in 0..self.rows[row] as usize {
            let j = self.rows[row + 1 + k] as usize;
            let other = self.row(j);
            let count = self.rows[other] as usize;
            let entries = &mut self.rows[other + 1..other + 1 + count];
            if let Some(at) = entries.iter().position(|&m| m as usize == i) {
                entries[at] = entries[count - 1];
                self.rows[other] -= 1;
            }
        }
        self.rows[row] = 0;
    }

    /// Bytes held by the lists.
    pub fn heap_bytes(&self) -> usize {
        self.rows.capacity() * 4
    }
}

/// Time until a centre at offset `d` from its shell's centre, moving at `v` (and
/// falling at `g` along −z), is `radius` from it: exact without gravity, and under
/// gravity the root of |d| + |v| t + g t²/2 = radius, which comes no later (the
/// rebuild then finds the centre inside its shell, as the lists require).
#[inline]
pub fn shell_exit(d: &Vec3, v: &Vec3, g: f64, radius: f64) -> f64 {
    if g == 0.0 {
        let c = d.norm_squared() - radius * radius;
        let a = v.norm_squared();
        if c >= 0.0 {
            return 0.0;
        }
        if a == 0.0 {
            return f64::INFINITY;
        }
        // the positive root of a t² + 2 b t + c = 0 (c < 0), free of cancellation
        let b = d.dot(v);
        let s = (b * b - a * c).sqrt();
        return if b > 0.0 { -c / (b + s) } else { (s - b) / a };
    }
    let gap = radius - d.norm();
    if gap <= 0.0 {
        return 0.0;
    }
    let speed = v.norm();
    2.0 * gap / (speed + (speed * speed + 2.0 * g * gap).sqrt())
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    /// Random links and unlinks against a plain set per particle: lists stay
    /// symmetric, hold what was linked, and survive the widening of every row.
    #[test]
    fn lists_match_a_reference_through_widening() {
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        let n = 40;
        let mut lists = NeighbourLists::new(n, 3);
        let mut reference = vec![std::collections::BTreeSet::new(); n];
        for _ in 0..5000 {
            let i = rng.gen_range(0..n);
            if rng.gen_bool(0.1) {
                for &j in &reference[i].clone() {
                    reference[j as usize].remove(&(i as u32));
                }
                reference[i].clear();
                lists.unlink_all(i);
            } else {
                let j = rng.gen_range(0..n);
                if j != i && !reference[i].contains(&(j as u32)) {
                    reference[i].insert(j as u32);
                    reference[j].insert(i as u32);
                    lists.link(i, j);
                }
            }
        }
        assert!(lists.stride > LINE, "the test never widened a row");
        for (i, expected) in reference.iter().enumerate() {
            let mut got = lists.of(i).to_vec();
            got.sort_unstable();
            assert_eq!(got, expected.iter().copied().collect::<Vec<_>>(), "list of {i}");
        }
        assert_eq!(lists.head(0) as *const u32 as usize % 64, 0, "rows start on a line");
    }

    /// Without gravity the exit is where |d + v t| = ρ; under gravity the bound comes
    /// first, and is exact for a fall from rest.
    #[test]
    fn shell_exits() {
        let d = Vec3::new(0.03, -0.02, 0.01);
        let v = Vec3::new(-0.4, 1.1, 0.7);
        let t = shell_exit(&d, &v, 0.0, 0.1);
        assert!(((d + v * t).norm() - 0.1).abs() < 1e-15, "{t}");
        let back = shell_exit(&d, &(-v), 0.0, 0.1);
        assert!(((d - v * back).norm() - 0.1).abs() < 1e-15);
        assert_eq!(shell_exit(&Vec3::new(0.2, 0.0, 0.0), &v, 0.0, 0.1), 0.0);
        assert_eq!(shell_exit(&d, &Vec3::zeros(), 0.0, 0.1), f64::INFINITY);
        let g = 9.81;
        let falling = shell_exit(&d, &v, g, 0.1);
        let at = |t: f64| (d + v * t - Vec3::new(0.0, 0.0, 0.5 * g * t * t)).norm();
        assert!(falling > 0.0 && at(falling) <= 0.1 + 1e-15, "{falling}");
        let rest = shell_exit(&Vec3::zeros(), &Vec3::zeros(), g, 0.1);
        assert!((rest - (0.2f64 / g).sqrt()).abs() < 1e-15);
    }
}
