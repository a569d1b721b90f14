//! Bench command: how long a stored event takes to reach a subscriber. A queued job
//! is watched, then cancelled at a random moment; the time from the cancel call to
//! the subscriber receiving its `status` event is the latency (it includes the
//! cancel's own write). `cargo bench --bench stream`.

use std::time::{Duration, Instant};

use granflow::service::{Config, Service};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use tokio_stream::StreamExt;

const ROUNDS: usize = 60;

#[tokio::main]
async fn main() {
    let data = std::env::temp_dir().join(format!("granflow-stream-bench-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&data);
    let service = Service::start(&data, Config { workers: 1, ..Config::default() }).expect("store opens");
    // one long job holds the only worker, so the measured jobs stay queued
    let long = r#"{"scene": {"kind": "box", "particles": 500, "diameter": 1.0, "density": 1.909859317102744,
                   "solid_fraction": 0.3, "temperature": 1.0}, "run": {"until": {"collisions_per_particle": 1e7}}}"#;
    let busy = service.submit(long, None).expect("submits");
    let quick = r#"{"scene": {"kind": "box", "particles": 500, "diameter": 1.0, "density": 1.909859317102744,
                    "solid_fraction": 0.3, "temperature": 1.0}, "run": {"until": {"collisions_per_particle": 1}}}"#;
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    let mut latencies = Vec::with_capacity(ROUNDS);
    for _ in 0..ROUNDS {
        let job = service.submit(quick, None).expect("submits");
        let mut stream = service.watch(&job.id, 0).await.expect("watches");
        // a moment unrelated to any polling period
        tokio::time::sleep(Duration::from_micros(rng.gen_range(0..50_000))).await;
        let start = Instant::now();
        service.cancel(&job.id).expect("cancels");
        loop {
            let event = tokio::time::timeout(Duration::from_secs(10), stream.next()).await.expect("an event comes");
            if event.expect("the stream is open").kind == "status" {
                break;
            }
        }
        latencies.push(start.elapsed().as_secs_f64() * 1e3);
    }
    service.cancel(&busy.id).expect("cancels");
    tokio::task::spawn_blocking(move || service.shutdown()).await.expect("shuts down");
    let _ = std::fs::remove_dir_all(&data);
    latencies.sort_by(f64::total_cmp);
    let at = |q: f64| latencies[((latencies.len() - 1) as f64 * q).round() as usize];
    println!("| rounds | median ms | p90 ms | max ms |");
    println!("|---|---|---|---|");
    println!("| {ROUNDS} | {:.2} | {:.2} | {:.2} |", at(0.5), at(0.9), at(1.0));
}
