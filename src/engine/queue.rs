//! Indexed 4-ary min-heap: one entry per particle, keyed by the time of that
//! particle's next event. O(log N) update, O(1) peek. Four children per node halve
//! the depth of a binary heap, and the four children of a node share one 64-byte
//! cache line (the root sits in the last slot of the first line), so each level of a
//! sift in a large system costs one cache miss, and the next level's lines are
//! prefetched while this level's children are compared.

use super::{memory, prefetch};

const ABSENT: u32 = u32::MAX;
const ARITY: usize = 4;
/// Node k lives in slot k + OFFSET: the children 4k+1..4k+4 fill line k + 1.
const OFFSET: usize = ARITY - 1;

#[derive(Clone, Copy, Debug, PartialEq)]
struct Entry {
    t: f64,
    item: u32,
}

/// Slots past the heap's end hold this: never earlier than a real entry.
const VACANT: Entry = Entry { t: f64::INFINITY, item: ABSENT };

/// The children of one node.
#[derive(Clone, Copy, Debug)]
#[repr(align(64))]
struct Line([Entry; ARITY]);

#[derive(Clone, Debug)]
pub struct EventQueue {
    lines: Vec<Line>,
    len: usize,
    position: Vec<u32>,
}

impl EventQueue {
    pub fn with_capacity(n: usize) -> Self {
        // one line more than the slots need: line 1 (the root's children) always exists
        let lines = (n + OFFSET).div_ceil(ARITY) + 1;
        EventQueue { lines: memory::filled(lines, Line([VACANT; ARITY])), len: 0, position: memory::filled(n, ABSENT) }
    }

    pub fn len(&self) -> usize {
        self.len
    }

    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    /// Bytes held by the queue.
    pub fn heap_bytes(&self) -> usize {
        self.lines.capacity() * std::mem::size_of::<Line>() + self.position.capacity() * std::mem::size_of::<u32>()
    }

    #[inline(always)]
    fn entry(&self, node: usize) -> Entry {
        let slot = node + OFFSET;
        self.lines[slot / ARITY].0[slot % ARITY]
    }

    /// Writes `entry` at `node` and records where its item is.
    #[inline(always)]
    fn place(&mut self, node: usize, entry: Entry) {
        let slot = node + OFFSET;
        self.lines[slot / ARITY].0[slot % ARITY] = entry;
        self.position[entry.item as usize] = node as u32;
    }

    /// Earliest (time, particle), if any.
    #[inline]
    pub fn peek(&self) -> Option<(f64, usize)> {
        (self.len > 0).then(|| {
            let e = self.entry(0);
            (e.t, e.item as usize)
        })
    }

    /// The items of the root's children: the next few events after the earliest,
    /// whose data is worth fetching ahead.
    #[inline]
    pub fn upcoming(&self) -> impl Iterator<Item = usize> + '_ {
        self.lines[1].0.iter().filter(|e| e.item != ABSENT).map(|e| e.item as usize)
    }

    /// Sets the key of `item`, inserting it if absent.
    pub fn set(&mut self, item: usize, t: f64) {
        let entry = Entry { t, item: item as u32 };
        let at = self.position[item];
        if at == ABSENT {
            self.len += 1;
            self.sift_up(self.len - 1, entry);
            return;
        }
        let at = at as usize;
        if t < self.entry(at).t {
            self.sift_up(at, entry);
        } else {
            self.sift_down(at, entry);
        }
    }

    fn sift_up(&mut self, mut at: usize, entry: Entry) {
        while at > 0 {
            let parent = (at - 1) / ARITY;
            let above = self.entry(parent);
            if above.t <= entry.t {
                break;
            }
            self.place(at, above);
            at = parent;
        }
        self.place(at, entry);
    }

    fn sift_down(&mut self, mut at: usize, entry: Entry) {
        while ARITY * at + 1 < self.len {
            // the children of `at` are line at + 1; theirs are the four lines after 4 at + 1
            let grandchildren = ARITY * at + 2;
            for line in self.lines.get(grandchildren..(grandchildren + ARITY).min(self.lines.len())).unwrap_or(&[]) {
                prefetch(line);
            }
            let children = &self.lines[at + 1].0;
            let mut best = 0;
            for c in 1..ARITY {
                if children[c].t < children[best].t {
                    best = c;
                }
            }
            let child = children[best];
            if child.t >= entry.t {
                break;
            }
            let node = ARITY * at + 1 + best;
            self.place(at, child);
            at = node;
        }
        self.place(at, entry);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    #[test]
    fn pops_in_order_after_random_updates() {
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        let n = 500;
        let mut q = EventQueue::with_capacity(n);
        let mut keys = vec![0.0; n];
        for _ in 0..20_000 {
            let i = rng.gen_range(0..n);
            keys[i] = rng.gen_range(0.0..1.0);
            q.set(i, keys[i]);
            let (t, at) = q.peek().unwrap();
            let min = keys
                .iter()
                .enumerate()
                .filter(|(j, _)| q.position[*j] != ABSENT)
                .map(|(_, k)| *k)
                .fold(f64::INFINITY, f64::min);
            assert_eq!(t, min);
            assert_eq!(keys[at], t);
            // the second earliest is always a child of the root, so among the upcoming
            let mut queued: Vec<usize> = (0..n).filter(|&j| q.position[j] != ABSENT).collect();
            queued.sort_by(|&a, &b| keys[a].total_cmp(&keys[b]));
            if let Some(&second) = queued.get(1) {
                assert!(q.upcoming().any(|j| keys[j] == keys[second]));
            }
        }
        assert_eq!(q.len(), n);
    }
}
