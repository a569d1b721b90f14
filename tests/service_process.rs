//! The `granflow serve` binary stopped mid-run, by SIGKILL or SIGTERM, and started
//! again on the same data directory: finished results are intact, the interrupted job
//! runs again.

use std::process::{Child, Command};
use std::time::{Duration, Instant};

use serde_json::{json, Value};

mod common;

/// The server on ports the system picks, over `data`, once it answers; with its base
/// URL, read from the address it prints (no port is guessed, so none is raced for).
async fn serve_up(client: &reqwest::Client, data: &std::path::Path) -> (Child, String) {
    // `localhost`, as the README's curls have it
    let served = common::process::serve("localhost", |c| {
        c.args(["--workers", "1", "--data"]).arg(data);
    });
    // and whether it wants a token
    assert!(served.first_line.contains("no token: loopback only"), "{}", served.first_line);
    let start = Instant::now();
    while client.get(format!("{}/healthz", served.http)).send().await.is_err() {
        assert!(start.elapsed() < Duration::from_secs(20), "server did not come up");
        tokio::time::sleep(Duration::from_millis(50)).await;
    }
    (served.child, served.http)
}

fn fresh_data(name: &str) -> std::path::PathBuf {
    let data = std::env::temp_dir().join(format!("granflow-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&data);
    data
}

/// Submits a spec; returns the job's URL.
async fn submit(client: &reqwest::Client, base: &str, spec: &Value) -> String {
    let job: Value = client.post(format!("{base}/v1/jobs")).json(spec).send().await.unwrap().json().await.unwrap();
    format!("{base}/v1/jobs/{}", job["id"].as_str().unwrap())
}

async fn status(client: &reqwest::Client, url: &str) -> String {
    let job: Value = client.get(url).send().await.unwrap().json().await.unwrap();
    job["status"].as_str().unwrap().to_string()
}

async fn wait_status(client: &reqwest::Client, url: &str, want: &[&str]) -> String {
    let start = Instant::now();
    loop {
        let s = status(client, url).await;
        if want.contains(&s.as_str()) {
            return s;
        }
        assert!(start.elapsed() < Duration::from_secs(60), "{url} stuck at {s}");
        tokio::time::sleep(Duration::from_millis(50)).await;
    }
}

fn box_spec(cpp: f64) -> Value {
    json!({"scene": {"kind": "box", "particles": 500, "diameter": 1.0, "density": 1.909859317102744,
                     "solid_fraction": 0.3, "temperature": 1.0},
           "material": {"restitution": {"model": "constant", "e0": 1.0}},
           "run": {"until": {"collisions_per_particle": cpp}}})
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn sigkill_mid_run_loses_nothing() {
    let data = fresh_data("kill");
    let client = reqwest::Client::new();
    let (mut server, base) = serve_up(&client, &data).await;
    // the container health check
    let health = |base: &str| {
        let addr = base.trim_start_matches("http://").to_owned();
        Command::new(env!("CARGO_BIN_EXE_granflow")).args(["health", "--http", &addr]).status().unwrap().success()
    };
    assert!(health(&base));
    let short_url = submit(&client, &base, &box_spec(10.0)).await;
    assert_eq!(wait_status(&client, &short_url, &["succeeded", "failed"]).await, "succeeded");
    let summary_before = client.get(format!("{short_url}/results")).send().await.unwrap().bytes().await.unwrap();
    let long_url = submit(&client, &base, &box_spec(1e6)).await;
    let queued_url = submit(&client, &base, &box_spec(5.0)).await;
    wait_status(&client, &long_url, &["running"]).await;
    server.kill().unwrap(); // SIGKILL
    server.wait().unwrap();
    // as if the kill came while the long job wrote its results
    let long_dir = data.join("jobs").join(long_url.rsplit('/').next().unwrap());
    std::fs::create_dir_all(&long_dir).unwrap();
    std::fs::write(long_dir.join("stress.csv"), "t_star,p_star_top,p_star_bottom\n0.05,1").unwrap();

    assert!(!health(&base), "nobody answers after the kill");
    let (mut server, base2) = serve_up(&client, &data).await;
    let moved = |url: &str| url.replacen(&base, &base2, 1);
    // finished results are intact, byte for byte
    assert_eq!(status(&client, &moved(&short_url)).await, "succeeded");
    let summary_after =
        client.get(format!("{}/results", moved(&short_url))).send().await.unwrap().bytes().await.unwrap();
    assert_eq!(summary_before, summary_after);
    // the interrupted job runs again; the queued one still runs after it
    let s = wait_status(&client, &moved(&long_url), &["queued", "running"]).await;
    assert!(s == "queued" || s == "running");
    // nothing of the interrupted attempt is served
    let partial = client.get(format!("{}/results/stress.csv", moved(&long_url))).send().await.unwrap();
    assert_eq!(partial.status(), 409);
    client.post(format!("{}/cancel", moved(&long_url))).send().await.unwrap();
    assert_eq!(wait_status(&client, &moved(&queued_url), &["succeeded", "failed"]).await, "succeeded");
    server.kill().unwrap();
    server.wait().unwrap();
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn sigterm_ends_streams_and_requeues_the_running_job() {
    let data = fresh_data("term");
    let client = reqwest::Client::new();
    let (mut server, base) = serve_up(&client, &data).await;
    let long_url = submit(&client, &base, &box_spec(1e6)).await;
    wait_status(&client, &long_url, &["running"]).await;
    let mut stream = client.get(format!("{long_url}/events")).send().await.unwrap();
    assert!(stream.chunk().await.unwrap().is_some(), "the stream is open");

    let stopped_at = Instant::now();
    let killed = Command::new("kill").args(["-TERM", &server.id().to_string()]).status().unwrap();
    assert!(killed.success());
    // the open stream tells why it stops, then ends, and the server exits cleanly
    let mut live = String::new();
    while let Some(chunk) = tokio::time::timeout(Duration::from_secs(10), stream.chunk())
        .await
        .expect("the stream ends on shutdown")
        .unwrap_or(None)
    {
        live.push_str(&String::from_utf8_lossy(&chunk));
    }
    assert!(live.contains("server stopped"), "the live stream ended without the re-queue: {live}");
    let exit = loop {
        if let Some(status) = server.try_wait().unwrap() {
            break status;
        }
        assert!(stopped_at.elapsed() < Duration::from_secs(10), "server still running after SIGTERM");
        tokio::time::sleep(Duration::from_millis(20)).await;
    };
    assert!(exit.success(), "{exit:?}");

    let (mut server, base2) = serve_up(&client, &data).await;
    let url = long_url.replacen(&base, &base2, 1);
    // its stream tells why it stopped
    let mut replay = client.get(format!("{url}/events")).send().await.unwrap();
    let mut text = String::new();
    while !text.contains("server stopped") {
        let chunk = tokio::time::timeout(Duration::from_secs(10), replay.chunk()).await.expect("replay stalled");
        text.push_str(&String::from_utf8_lossy(&chunk.unwrap().expect("stream open")));
    }
    let s = wait_status(&client, &url, &["queued", "running"]).await;
    assert!(s == "queued" || s == "running", "the interrupted job is queued again, not {s}");
    client.post(format!("{url}/cancel")).send().await.unwrap();
    assert_eq!(wait_status(&client, &url, &["canceled"]).await, "canceled");
    server.kill().unwrap();
    server.wait().unwrap();
}
