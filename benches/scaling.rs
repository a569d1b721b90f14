//! Bench command: collisions/s, events/s and memory of the elastic box from
//! N = 10³ to 10⁶ at φ = 0.5 (single thread). `cargo bench --bench scaling`;
//! GRANFLOW_BENCH_N=1000,50000 picks other sizes and GRANFLOW_BENCH_PHI=0.3 another
//! solid fraction; each size runs with the cells (GRANFLOW_BENCH_CELLS=0 skips them)
//! and with neighbour lists of the tuned shell, or of each of GRANFLOW_BENCH_SHELL=
//! 0.1,0.2; GRANFLOW_BENCH_START=fcc starts from an fcc crystal of the nearest 4k³
//! spheres instead of a random packing. Prints a Markdown table. Peak RSS is the process's, so it grows over rows.

use std::time::Instant;

use granflow::engine::lists::Search;
use granflow::engine::{Cells, Lists, Stop};
use granflow::results::peak_memory_bytes;

#[path = "engine.rs"]
#[allow(dead_code)]
mod engine_bench;

fn main() {
    let list = |name: &str| -> Option<Vec<f64>> {
        let text = std::env::var(name).ok()?;
        Some(text.split(',').filter_map(|x| x.trim().parse().ok()).collect())
    };
    let sizes: Vec<u64> = list("GRANFLOW_BENCH_N")
        .map_or_else(|| vec![1_000, 10_000, 100_000, 1_000_000], |n| n.iter().map(|&x| x as u64).collect());
    let phi: f64 = list("GRANFLOW_BENCH_PHI").and_then(|p| p.first().copied()).unwrap_or(0.5);
    let shells = list("GRANFLOW_BENCH_SHELL").unwrap_or_else(|| vec![Lists::tuned(phi).shell]);
    let cells = std::env::var("GRANFLOW_BENCH_CELLS").map_or(true, |v| v != "0");
    println!("| N | φ | search | setup s | collisions/s | events/s | events/collision | engine bytes/particle | peak RSS bytes/particle |");
    println!("|---|---|---|---|---|---|---|---|---|");
    for n in sizes {
        if cells {
            run(n, phi, "cells", Cells);
        }
        for &shell in &shells {
            run(n, phi, &format!("lists s = {shell}"), Lists { shell });
        }
    }
}

fn run<N: Search>(n: u64, phi: f64, name: &str, search: N) {
    let setup = Instant::now();
    let mut engine = if std::env::var("GRANFLOW_BENCH_START").is_ok_and(|s| s == "fcc") {
        engine_bench::fcc_box(((n / 4) as f64).cbrt().round() as usize, phi, search)
    } else {
        engine_bench::elastic_box(n, phi, search)
    };
    let setup = setup.elapsed().as_secs_f64();
    let before = *engine.counters();
    // 10 collisions per particle, and at least 2 million
    let target = before.collisions + (10 * n / 2).max(2_000_000);
    let start = Instant::now();
    engine.advance(Stop { collisions: target, ..Stop::at_time(f64::INFINITY) }, &mut ()).expect("advance");
    let wall = start.elapsed().as_secs_f64();
    let c = engine.counters();
    let rss = peak_memory_bytes().map_or("?".into(), |b| format!("{:.0}", b as f64 / n as f64));
    let (collisions, events) = (c.collisions - before.collisions, c.events() - before.events());
    println!(
        "| {n} | {phi} | {name} | {setup:.1} | {:.0} | {:.0} | {:.3} | {:.0} | {rss} |",
        collisions as f64 / wall,
        events as f64 / wall,
        events as f64 / collisions as f64,
        engine.heap_bytes() as f64 / n as f64,
    );
}
