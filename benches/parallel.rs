//! Bench command: two jobs at once, one on each core, against one job alone (the
//! worker pool runs one job per thread). Each job is its own elastic box at φ = 0.5
//! with neighbour lists of the tuned shell; a second job slows the first only
//! through what the cores share (the last-level cache, memory bandwidth).
//! `cargo bench --bench parallel`; GRANFLOW_BENCH_N=4000,100000 picks the sizes.
//! Prints a Markdown table.

use std::sync::{Arc, Barrier};
use std::time::Instant;

use granflow::engine::{Lists, Stop};

#[path = "engine.rs"]
#[allow(dead_code)]
mod engine_bench;

fn main() {
    let sizes: Vec<u64> = std::env::var("GRANFLOW_BENCH_N")
        .ok()
        .map(|s| s.split(',').filter_map(|x| x.trim().parse().ok()).collect())
        .unwrap_or_else(|| vec![4_000, 100_000]);
    println!("| N | one job, collisions/s | two jobs, collisions/s in all | ratio |");
    println!("|---|---|---|---|");
    for n in sizes {
        let one = throughput(n, 1);
        let two = throughput(n, 2);
        println!("| {n} | {one:.0} | {two:.0} | {:.2} |", two / one);
    }
}

/// Collisions per second of `jobs` boxes of `n` advanced at once, each on its own
/// thread from a common start, over the time the slowest took.
fn throughput(n: u64, jobs: usize) -> f64 {
    let start = Arc::new(Barrier::new(jobs));
    let collisions = (10 * n / 2).max(4_000_000);
    // built one after the other: the first build of a size writes the packing's cache
    let engines: Vec<_> = (0..jobs).map(|_| engine_bench::elastic_box(n, 0.5, Lists::tuned(0.5))).collect();
    let threads: Vec<_> = engines
        .into_iter()
        .map(|mut engine| {
            let start = Arc::clone(&start);
            std::thread::spawn(move || {
                let target = engine.counters().collisions + collisions;
                start.wait();
                let began = Instant::now();
                engine.advance(Stop { collisions: target, ..Stop::at_time(f64::INFINITY) }, &mut ()).expect("advance");
                began.elapsed().as_secs_f64()
            })
        })
        .collect();
    let slowest = threads.into_iter().map(|t| t.join().expect("job thread")).fold(0.0, f64::max);
    (jobs as u64 * collisions) as f64 / slowest
}
