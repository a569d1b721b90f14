//! Bench command: how long an event one server stores takes to reach a subscriber
//! on another server of the same PostgreSQL store (LISTEN/NOTIFY), beside the same
//! server's. A queued job is watched on server A and cancelled, at a random moment,
//! through server B (or A); the time from the cancel call to the subscriber's
//! `status` event is the latency (it includes the cancel's own transaction).
//! Needs PostgreSQL (GRANFLOW_BENCH_POSTGRES, default 127.0.0.1:5432, database
//! `test`). `cargo bench --bench cross_server`.

use std::sync::Arc;
use std::time::{Duration, Instant};

use granflow::service::{Config, Service};
use granflow::store::postgres::PostgresStore;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use tokio_stream::StreamExt;

const ROUNDS: usize = 60;

const QUICK: &str = r#"{"scene": {"kind": "box", "particles": 500, "diameter": 1.0, "density": 1.909859317102744,
    "solid_fraction": 0.3, "temperature": 1.0}, "run": {"until": {"collisions_per_particle": 1}}}"#;

async fn blocking<T: Send + 'static>(f: impl FnOnce() -> T + Send + 'static) -> T {
    tokio::task::spawn_blocking(f).await.expect("the blocking call ends")
}

/// Latencies in ms of `ROUNDS` cancels through `by`, seen by a subscriber on `on`.
async fn latencies(on: &Arc<Service>, by: &Arc<Service>, rng: &mut ChaCha8Rng) -> Vec<f64> {
    let mut out = Vec::with_capacity(ROUNDS);
    for _ in 0..ROUNDS {
        let a = on.clone();
        let job = blocking(move || a.submit(QUICK, None).expect("submits")).await;
        let mut stream = on.watch(&job.id, 0).await.expect("watches");
        // a moment unrelated to any polling period
        tokio::time::sleep(Duration::from_micros(rng.gen_range(0..50_000))).await;
        let (b, id) = (by.clone(), job.id.clone());
        let start = Instant::now();
        blocking(move || b.cancel(&id).expect("cancels")).await;
        loop {
            let event = tokio::time::timeout(Duration::from_secs(10), stream.next()).await.expect("an event comes");
            if event.expect("the stream is open").kind == "status" {
                break;
            }
        }
        out.push(start.elapsed().as_secs_f64() * 1e3);
    }
    out.sort_by(f64::total_cmp);
    out
}

#[tokio::main]
async fn main() {
    let base = std::env::var("GRANFLOW_BENCH_POSTGRES")
        .unwrap_or_else(|_| "host=127.0.0.1 port=5432 user=postgres dbname=test connect_timeout=3".into());
    let schema = format!("granflow_bench_{}", std::process::id());
    let admin = base.clone();
    let made = blocking({
        let schema = schema.clone();
        move || {
            let mut c = postgres::Client::connect(&admin, postgres::NoTls)?;
            c.batch_execute(&format!("CREATE SCHEMA {schema}"))
        }
    })
    .await;
    if let Err(e) = made {
        eprintln!("PostgreSQL not reachable ({base}): {e}");
        return;
    }
    let dsn = format!("{base} options='-c search_path={schema}'");
    let open = |dsn: String| blocking(move || Arc::new(PostgresStore::open(&dsn).expect("store opens")));
    let config = Config { workers: 0, ..Config::default() };
    let a = Service::with_store(open(dsn.clone()).await, config);
    let b = Service::with_store(open(dsn).await, config);
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    println!("| subscriber on A, cancel through | rounds | median ms | p90 ms | max ms |");
    println!("|---|---|---|---|---|");
    for (name, by) in [("A (the same server)", &a), ("B (another server: NOTIFY)", &b)] {
        let l = latencies(&a, by, &mut rng).await;
        let at = |q: f64| l[((l.len() - 1) as f64 * q).round() as usize];
        println!("| {name} | {ROUNDS} | {:.2} | {:.2} | {:.2} |", at(0.5), at(0.9), at(1.0));
    }
    blocking(move || {
        if let Ok(mut c) = postgres::Client::connect(&base, postgres::NoTls) {
            let _ = c.batch_execute(&format!("DROP SCHEMA {schema} CASCADE"));
        }
    })
    .await;
}
