//! Cell list: a regular grid of cells no narrower than the interaction range, with
//! intrusive doubly linked member lists (O(1) insert and remove).

use super::memory;
use crate::physics::Vec3;

pub const NONE: u32 = u32::MAX;

#[derive(Clone, Debug)]
pub struct CellGrid {
    pub n: [usize; 3],
    pub width: [f64; 3],
    head: Vec<u32>,
    next: Vec<u32>,
    prev: Vec<u32>,
}

impl CellGrid {
    /// Grid over a box of `lengths` with cells at least `min_width` wide.
    pub fn new(lengths: [f64; 3], min_width: f64, particles: usize) -> Self {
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

    /// First member of `cell`, then follow `next_member`.
    #[inline]
    pub fn first_member(&self, cell: usize) -> u32 {
        self.head[cell]
    }

    #[inline]
    pub fn next_member(&self, i: u32) -> u32 {
        self.next[i as usize]
    }

    /// Empties every cell.
    pub fn clear(&mut self) {
        self.head.iter_mut().for_each(|h| *h = NONE);
    }

    pub fn insert(&mut self, i: usize, cell: usize) {
        let h = self.head[cell];
        self.next[i] = h;
        self.prev[i] = NONE;
        if h != NONE {
            self.prev[h as usize] = i as u32;
        }
        self.head[cell] = i as u32;
    }

    pub fn remove(&mut self, i: usize, cell: usize) {
        let (p, n) = (self.prev[i], self.next[i]);
        if p == NONE {
            self.head[cell] = n;
        } else {
            self.next[p as usize] = n;
        }
        if n != NONE {
            self.prev[n as usize] = p;
        }
    }

    /// Bytes held by the grid.
    pub fn heap_bytes(&self) -> usize {
        4 * (self.head.capacity() + self.next.capacity() + self.prev.capacity())
    }
}
