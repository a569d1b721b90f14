//! Bench command: collisions/s, events/s and memory of the elastic box from
//! N = 10³ to 10⁶ at φ = 0.5 (single thread). `cargo bench --bench scaling`;
//! GRANFLOW_BENCH_N=1000,50000 picks other sizes and GRANFLOW_BENCH_PHI=0.3 another
//! solid fraction. Prints a Markdown table.

use std::time::Instant;

use granflow::engine::Stop;
use granflow::store::results::peak_memory_bytes;

#[path = "engine.rs"]
#[allow(dead_code)]
mod engine_bench;

fn main() {
    let sizes: Vec<u64> = std::env::var("GRANFLOW_BENCH_N")
        .ok()
        .map(|s| s.split(',').filter_map(|x| x.trim().parse().ok()).collect())
        .unwrap_or_else(|| vec![1_000, 10_000, 100_000, 1_000_000]);
    let phi: f64 = std::env::var("GRANFLOW_BENCH_PHI").ok().and_then(|s| s.trim().parse().ok()).unwrap_or(0.5);
    println!("| N | φ | setup s | collisions/s | events/s | engine bytes/particle | peak RSS bytes/particle |");
    println!("|---|---|---|---|---|---|---|");
    for n in sizes {
        let setup = Instant::now();
        let mut engine = engine_bench::elastic_box(n, phi);
        let setup = setup.elapsed().as_secs_f64();
        let before = *engine.counters();
        // 10 collisions per particle, and at least 2 million
        let target = before.collisions + (10 * n / 2).max(2_000_000);
        let start = Instant::now();
        engine.advance(Stop { collisions: target, ..Stop::at_time(f64::INFINITY) }, &mut ()).expect("advance");
        let wall = start.elapsed().as_secs_f64();
        let c = engine.counters();
        let rss = peak_memory_bytes().map_or("?".into(), |b| format!("{:.0}", b as f64 / n as f64));
        println!(
            "| {n} | {phi} | {setup:.1} | {:.0} | {:.0} | {:.0} | {rss} |",
            (c.collisions - before.collisions) as f64 / wall,
            (c.events() - before.events()) as f64 / wall,
            engine.heap_bytes() as f64 / n as f64,
        );
    }
}
