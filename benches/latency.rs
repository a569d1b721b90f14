//! Bench command: the time of one load that waits on the one before (a pointer chase
//! through a random cycle of cache lines) in arrays from 1 MB to 116 MB, the size of
//! the engine at N = 10⁶. It is the floor under the scaling bench: an event's
//! prediction is a chain of such loads. `cargo bench --bench latency`.

use std::hint::black_box;
use std::time::Instant;

use granflow::engine::memory;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// Words per 64-byte line: each line holds the index of the next line's first word.
const LINE: usize = 8;
const LOADS: usize = 20_000_000;

fn main() {
    println!("| array MB | ns per dependent load |");
    println!("|---|---|");
    for mb in [1usize, 4, 12, 35, 116] {
        let lines = mb << 20 >> 6;
        let mut chase = memory::filled(lines * LINE, 0usize);
        // Sattolo's shuffle: one cycle through every line
        let mut order: Vec<usize> = (0..lines).collect();
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        for i in (1..lines).rev() {
            order.swap(i, rng.gen_range(0..i));
        }
        for (k, &line) in order.iter().enumerate() {
            chase[line * LINE] = order[(k + 1) % lines] * LINE;
        }
        let mut at = 0;
        let start = Instant::now();
        for _ in 0..LOADS {
            at = chase[at];
        }
        let ns = start.elapsed().as_secs_f64() * 1e9 / LOADS as f64;
        black_box(at);
        println!("| {mb} | {ns:.1} |");
    }
}
