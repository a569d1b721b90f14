//! Cell list: a regular grid of cells no narrower than the interaction range, with
//! intrusive doubly linked member lists (O(1) insert and remove). Each reference to
//! a member (a cell's head or a member's link) carries a bit that says whether a
//! member follows it, so a walk never loads the link of a cell's last member: in a
//! large system that load is a cache miss, and at φ = 0.5 most occupied cells hold
//! a single sphere.

use super::memory;
use crate::physics::Vec3;

/// An empty cell's head and the last member's link.
pub const NONE: u32 = u32::MAX;
/// Set in a reference to a member that another member follows.
const MORE: u32 = 1 << 31;
/// Particles the references can name.
pub const MAX_PARTICLES: usize = MORE as usize - 1;

/// A reference to a cell member, as held by the cell's head or the link before it.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Member(u32);

impl Member {
    /// An empty cell's head.
    pub const EMPTY: Member = Member(NONE);

    /// False for an empty cell's head.
    #[inline]
    pub fn exists(self) -> bool {
        self.0 != NONE
    }

    #[inline]
    pub fn index(self) -> u32 {
        self.0 & !MORE
    }

    /// Whether another member follows this one.
    #[inline]
    pub fn has_next(self) -> bool {
        self.0 & MORE != 0
    }
}

#[derive(Clone, Debug)]
pub struct CellGrid {
    pub n: [usize; 3],
    pub width: [f64; 3],
    /// Reference to each cell's first member, or NONE.
    head: Vec<u32>,
    /// Reference to each member's successor, or NONE.
    next: Vec<u32>,
    /// Index of each member's predecessor, or NONE for the first.
    prev: Vec<u32>,
}

impl CellGrid {
    /// Cells per axis and their widths over a box of `lengths`, each at least
    /// `min_width` wide (or one cell, when the axis is narrower).
    pub fn shape(lengths: [f64; 3], min_width: f64) -> ([usize; 3], [f64; 3]) {
        let mut n = [1; 3];
        let mut width = [0.0; 3];
        for d in 0..3 {
            n[d] = ((lengths[d] / min_width).floor() as usize).max(1);
            width[d] = lengths[d] / n[d] as f64;
            // roundoff must never make a cell narrower than the range
            if width[d] < min_width && n[d] > 1 {
                n[d] -= 1;
                width[d] = lengths[d] / n[d] as f64;
            }
        }
        (n, width)
    }

    /// Grid over a box of `lengths` with cells at least `min_width` wide.
    pub fn new(lengths: [f64; 3], min_width: f64, particles: usize) -> Self {
        assert!(particles <= MAX_PARTICLES, "a cell grid names at most {MAX_PARTICLES} particles");
        let (n, width) = Self::shape(lengths, min_width);
        CellGrid {
            n,
            width,
            head: memory::filled(n[0] * n[1] * n[2], NONE),
            next: memory::filled(particles, NONE),
            prev: memory::filled(particles, NONE),
        }
    }

    #[inline]
    pub fn index(&self, c: [usize; 3]) -> usize {
        c[0] + self.n[0] * (c[1] + self.n[1] * c[2])
    }

    #[inline]
    pub fn coords(&self, index: usize) -> [usize; 3] {
        let x = index % self.n[0];
        let yz = index / self.n[0];
        [x, yz % self.n[1], yz / self.n[1]]
    }

    /// Coordinate of the cell holding `x` along `d`, clamped into the grid.
    #[inline]
    pub fn coord_of(&self, d: usize, x: f64) -> usize {
        let c = (x / self.width[d]).floor();
        if c <= 0.0 {
            0
        } else {
            (c as usize).min(self.n[d] - 1)
        }
    }

    pub fn cell_of(&self, r: &Vec3) -> usize {
        self.index([self.coord_of(0, r.x), self.coord_of(1, r.y), self.coord_of(2, r.z)])
    }

    /// First member of `cell`; then `next_member` while `has_next`.
    #[inline]
    pub fn first_member(&self, cell: usize) -> Member {
        Member(self.head[cell])
    }

    /// The member after `m`, which must have one.
    #[inline]
    pub fn next_member(&self, m: Member) -> Member {
        Member(self.next[m.index() as usize])
    }

    /// Every member of `cell`.
    pub fn members(&self, cell: usize) -> impl Iterator<Item = usize> + '_ {
        std::iter::successors(Some(self.first_member(cell)).filter(|m| m.exists()), |&m| {
            m.has_next().then(|| self.next_member(m))
        })
        .map(|m| m.index() as usize)
    }

    /// Empties every cell.
    pub fn clear(&mut self) {
        self.head.iter_mut().for_each(|h| *h = NONE);
    }

    /// A reference to `i` that says whether a member follows it.
    #[inline]
    fn reference(&self, i: usize) -> u32 {
        i as u32 | if self.next[i] == NONE { 0 } else { MORE }
    }

    pub fn insert(&mut self, i: usize, cell: usize) {
        let h = self.head[cell];
        self.next[i] = h;
        self.prev[i] = NONE;
        if h != NONE {
            self.prev[Member(h).index() as usize] = i as u32;
        }
        self.head[cell] = self.reference(i);
    }

    pub fn remove(&mut self, i: usize, cell: usize) {
        let (p, n) = (self.prev[i], self.next[i]);
        if n != NONE {
            self.prev[Member(n).index() as usize] = p;
        }
        if p == NONE {
            self.head[cell] = n;
            return;
        }
        self.next[p as usize] = n;
        if n == NONE {
            // p is now last: the reference to p loses its bit
            let before = self.prev[p as usize];
            let r = self.reference(p as usize);
            if before == NONE {
                self.head[cell] = r;
            } else {
                self.next[before as usize] = r;
            }
        }
    }

    /// Bytes held by the grid.
    pub fn heap_bytes(&self) -> usize {
        4 * (self.head.capacity() + self.next.capacity() + self.prev.capacity())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    /// Random moves, crowding a few cells, against a plain list per cell; every
    /// reference's bit must say whether a member follows.
    #[test]
    fn members_match_a_reference_after_random_moves() {
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let (n, cells) = (200, 27);
        let mut grid = CellGrid::new([3.0; 3], 1.0, n);
        let mut reference: Vec<Vec<usize>> = vec![Vec::new(); cells];
        let mut cell_of = vec![usize::MAX; n];
        for step in 0..20_000 {
            let i = rng.gen_range(0..n);
            if cell_of[i] != usize::MAX {
                grid.remove(i, cell_of[i]);
                reference[cell_of[i]].retain(|&j| j != i);
            }
            let c = if rng.gen_bool(0.5) { rng.gen_range(0..3) } else { rng.gen_range(0..cells) };
            grid.insert(i, c);
            reference[c].push(i);
            cell_of[i] = c;
            if step % 97 == 0 || step > 19_900 {
                for (c, expected) in reference.iter().enumerate() {
                    let mut members: Vec<usize> = grid.members(c).collect();
                    members.sort_unstable();
                    let mut expected = expected.clone();
                    expected.sort_unstable();
                    assert_eq!(members, expected, "cell {c} at step {step}");
                    let mut m = Some(grid.first_member(c)).filter(|m| m.exists());
                    while let Some(member) = m {
                        let last = grid.next[member.index() as usize] == NONE;
                        assert_eq!(member.has_next(), !last, "cell {c} at step {step}");
                        m = member.has_next().then(|| grid.next_member(member));
                    }
                }
            }
        }
        assert!(reference[..3].iter().all(|m| m.len() > 3), "the test never crowded a cell");
    }
}
