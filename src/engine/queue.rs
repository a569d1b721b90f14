//! Indexed 4-ary min-heap: one entry per particle, keyed by the time of that
//! particle's next event. O(log N) update, O(1) peek. Four children per node halve
//! the depth of a binary heap, and so the cache misses of a sift in a large system.

const ABSENT: u32 = u32::MAX;
const ARITY: usize = 4;

#[derive(Clone, Debug, Default)]
pub struct EventQueue {
    heap: Vec<(f64, u32)>,
    position: Vec<u32>,
}

impl EventQueue {
    pub fn with_capacity(n: usize) -> Self {
        EventQueue { heap: Vec::with_capacity(n), position: vec![ABSENT; n] }
    }

    pub fn len(&self) -> usize {
        self.heap.len()
    }

    pub fn is_empty(&self) -> bool {
        self.heap.is_empty()
    }

    /// Earliest (time, particle), if any.
    #[inline]
    pub fn peek(&self) -> Option<(f64, usize)> {
        self.heap.first().map(|&(t, i)| (t, i as usize))
    }

    /// Sets the key of `item`, inserting it if absent.
    pub fn set(&mut self, item: usize, t: f64) {
        let at = self.position[item];
        if at == ABSENT {
            self.heap.push((t, item as u32));
            let last = self.heap.len() - 1;
            self.position[item] = last as u32;
            self.sift_up(last);
            return;
        }
        let at = at as usize;
        let old = self.heap[at].0;
        self.heap[at].0 = t;
        if t < old {
            self.sift_up(at);
        } else {
            self.sift_down(at);
        }
    }

    fn sift_up(&mut self, mut at: usize) {
        let entry = self.heap[at];
        while at > 0 {
            let parent = (at - 1) / ARITY;
            if self.heap[parent].0 <= entry.0 {
                break;
            }
            self.heap[at] = self.heap[parent];
            self.position[self.heap[at].1 as usize] = at as u32;
            at = parent;
        }
        self.heap[at] = entry;
        self.position[entry.1 as usize] = at as u32;
    }

    fn sift_down(&mut self, mut at: usize) {
        let entry = self.heap[at];
        let n = self.heap.len();
        loop {
            let first = ARITY * at + 1;
            if first >= n {
                break;
            }
            let mut child = first;
            for c in first + 1..(first + ARITY).min(n) {
                if self.heap[c].0 < self.heap[child].0 {
                    child = c;
                }
            }
            if self.heap[child].0 >= entry.0 {
                break;
            }
            self.heap[at] = self.heap[child];
            self.position[self.heap[at].1 as usize] = at as u32;
            at = child;
        }
        self.heap[at] = entry;
        self.position[entry.1 as usize] = at as u32;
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
        }
        assert_eq!(q.len(), n);
    }
}
