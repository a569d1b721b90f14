//! Bench command: the time of one load that waits on the one before (a pointer chase
//! through a random cycle of cache lines) in arrays from 1 MB to 116 MB, the size of
//! the engine at N = 10⁶, alone and with 4, 16, 32 or 64 such chases interleaved, which
//! measures how many misses the core keeps in flight. It is the floor under the
//! scaling bench: an event's prediction is a chain of such loads, and a collision
//! reads some tens of lines. `cargo bench --bench latency`.

use std::hint::black_box;
use std::time::Instant;

use granflow::engine::memory;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// Words per 64-byte line: each line holds the index of the next line's first word.
const LINE: usize = 8;
const LOADS: usize = 20_000_000;

fn main() {
    const CHASES: [usize; 5] = [1, 4, 16, 32, 64];
    println!("| array MB | ns per load, 1 chase | 4 chases | 16 chases | 32 chases | 64 chases |");
    println!("|---|---|---|---|---|---|");
    for mb in [1usize, 4, 12, 35, 64, 116] {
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
        let mut row = format!("| {mb} |");
        for chases in CHASES {
            let mut at: Vec<usize> = (0..chases).map(|c| order[c * lines / chases] * LINE).collect();
            let start = Instant::now();
            for _ in 0..LOADS / chases {
                for a in at.iter_mut() {
                    *a = chase[*a];
                }
            }
            let ns = start.elapsed().as_secs_f64() * 1e9 / (LOADS / chases * chases) as f64;
            black_box(&at);
            row += &format!(" {ns:.1} |");
        }
        println!("{row}");
    }
}
