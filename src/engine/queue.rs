//! Event queue: one key per particle (the time of its next event), grouped eight
//! to a cache line, and an indexed 4-ary min-heap over the groups' earliest keys.
//! Particles with neighbouring numbers are neighbours in space (Morton order), so
//! the two partners of a collision often share a group, and the heap holds an
//! eighth of the entries: in a large system its lines stay in the cache, where a
//! heap over every particle would miss it at each of its lower levels. The four
//! children of a heap node share one 64-byte line (the root sits in the last slot
//! of the first line), and the next level's lines are prefetched while this
//! level's children are compared. O(log N) update, O(1) peek.

use super::memory::{self, prefetch};

/// Keys in one group: one cache line of f64.
const GROUP: usize = 8;
const ARITY: usize = 4;
/// Node k lives in slot k + OFFSET: the children 4k+1..4k+4 fill line k + 1.
const OFFSET: usize = ARITY - 1;

/// A group's earliest key and whose it is. `group` is `item / GROUP`, kept in the
/// entry's padding: deriving it in each sift step measured 3 % slower at N = 10³.
#[derive(Clone, Copy, Debug, PartialEq)]
struct Entry {
    t: f64,
    group: u32,
    item: u32,
}

/// Slots past the heap's end hold this: never earlier than a real entry.
const VACANT: Entry = Entry { t: f64::INFINITY, group: u32::MAX, item: u32::MAX };

/// The children of one node.
#[derive(Clone, Copy, Debug)]
#[repr(align(64))]
struct Line([Entry; ARITY]);

#[derive(Clone, Copy, Debug)]
#[repr(align(64))]
struct Keys([f64; GROUP]);

#[derive(Clone, Debug)]
pub struct EventQueue {
    keys: Vec<Keys>,
    items: usize,
    lines: Vec<Line>,
    /// heap node of each group
    position: Vec<u32>,
}

impl EventQueue {
    /// A queue of `n` items, each keyed at t = ∞ until it is set.
    pub fn new(n: usize) -> Self {
        let groups = n.div_ceil(GROUP);
        // one line more than the slots need: line 1 (the root's children) always exists
        let mut lines = memory::filled((groups + OFFSET).div_ceil(ARITY) + 1, Line([VACANT; ARITY]));
        for g in 0..groups {
            // every key is ∞, so any order is a heap
            let slot = g + OFFSET;
            lines[slot / ARITY].0[slot % ARITY] = Entry { t: f64::INFINITY, group: g as u32, item: (g * GROUP) as u32 };
        }
        EventQueue {
            keys: memory::filled(groups, Keys([f64::INFINITY; GROUP])),
            items: n,
            lines,
            position: memory::collected(0..groups as u32),
        }
    }

    /// Bytes held by the queue.
    pub fn heap_bytes(&self) -> usize {
        use std::mem::size_of;
        self.keys.capacity() * size_of::<Keys>()
            + self.lines.capacity() * size_of::<Line>()
            + self.position.capacity() * size_of::<u32>()
    }

    #[inline(always)]
    fn entry(&self, node: usize) -> Entry {
        let slot = node + OFFSET;
        self.lines[slot / ARITY].0[slot % ARITY]
    }

    /// Writes `entry` at `node` and records where its group is.
    #[inline(always)]
    fn place(&mut self, node: usize, entry: Entry) {
        let slot = node + OFFSET;
        self.lines[slot / ARITY].0[slot % ARITY] = entry;
        self.position[entry.group as usize] = node as u32;
    }

    /// Earliest (time, item), if there are any items.
    #[inline]
    pub fn peek(&self) -> Option<(f64, usize)> {
        (self.items > 0).then(|| {
            let e = self.entry(0);
            (e.t, e.item as usize)
        })
    }

    /// The earliest items of the root's children: the next few events after the
    /// earliest (but for its own group), whose data is worth fetching ahead.
    #[inline]
    pub fn upcoming(&self) -> impl Iterator<Item = usize> + '_ {
        self.lines[1].0.iter().filter(|e| e.group != u32::MAX).map(|e| e.item as usize)
    }

    /// Asks the cache for the line that `set(item, _)` will write first.
    #[inline]
    pub fn prefetch(&self, item: usize) {
        prefetch(&self.keys[item / GROUP]);
    }

    /// Sets the key of `item`.
    pub fn set(&mut self, item: usize, t: f64) {
        let g = item / GROUP;
        self.keys[g].0[item % GROUP] = t;
        let at = self.position[g] as usize;
        let earliest = self.entry(at);
        if t < earliest.t {
            self.sift_up(at, Entry { t, group: g as u32, item: item as u32 });
        } else if earliest.item == item as u32 {
            // the group's earliest key moved later: another may now lead
            let keys = &self.keys[g].0;
            let mut lead = 0;
            for k in 1..GROUP {
                if keys[k] < keys[lead] {
                    lead = k;
                }
            }
            self.sift_down(at, Entry { t: keys[lead], group: g as u32, item: (g * GROUP + lead) as u32 });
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
        let len = self.position.len();
        while ARITY * at + 1 < len {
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
    fn peeks_the_earliest_after_random_updates() {
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        // not a multiple of the group size: the last group is partly filled
        let n = 501;
        let mut q = EventQueue::new(n);
        let mut keys = vec![f64::INFINITY; n];
        for step in 0..40_000 {
            // mostly the earliest item moves later, as in a run; sometimes any item,
            // sometimes to a time already held (ties)
            let i = if step % 3 == 0 { rng.gen_range(0..n) } else { q.peek().unwrap().1 };
            keys[i] = if rng.gen_bool(0.1) { keys[rng.gen_range(0..n)] } else { rng.gen_range(0.0..1.0) };
            q.set(i, keys[i]);
            let (t, at) = q.peek().unwrap();
            assert_eq!(t, keys.iter().copied().fold(f64::INFINITY, f64::min));
            assert_eq!(keys[at], t);
            // the second earliest is in the root's group or among the upcoming
            let mut order: Vec<usize> = (0..n).collect();
            order.sort_by(|&a, &b| keys[a].total_cmp(&keys[b]));
            let second = keys[order[1]];
            let in_root_group = (0..n).any(|j| j / GROUP == at / GROUP && j != at && keys[j] == second);
            assert!(in_root_group || q.upcoming().any(|j| keys[j] == second), "step {step}");
        }
    }
}
