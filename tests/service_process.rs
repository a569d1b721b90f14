//! The `granflow serve` binary killed with SIGKILL mid-run and started again on the
//! same data directory: finished results are intact, the interrupted job runs again.

use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use serde_json::{json, Value};

fn free_port() -> u16 {
    std::net::TcpListener::bind("127.0.0.1:0").unwrap().local_addr().unwrap().port()
}

fn serve(data: &std::path::Path, port: u16) -> Child {
    Command::new(env!("CARGO_BIN_EXE_granflow"))
        .args(["serve", "--workers", "1", "--http", &format!("127.0.0.1:{port}"), "--data"])
        .arg(data)
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .expect("server starts")
}

async fn wait_up(client: &reqwest::Client, base: &str) {
    let start = Instant::now();
    while client.get(format!("{base}/healthz")).send().await.is_err() {
        assert!(start.elapsed() < Duration::from_secs(20), "server did not come up");
        tokio::time::sleep(Duration::from_millis(50)).await;
    }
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
    let data = std::env::temp_dir().join(format!("granflow-kill-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&data);
    let client = reqwest::Client::new();
    let port = free_port();
    let base = format!("http://127.0.0.1:{port}");
    let mut server = serve(&data, port);
    wait_up(&client, &base).await;
    let short: Value =
        client.post(format!("{base}/v1/jobs")).json(&box_spec(10.0)).send().await.unwrap().json().await.unwrap();
    let short_url = format!("{base}/v1/jobs/{}", short["id"].as_str().unwrap());
    assert_eq!(wait_status(&client, &short_url, &["succeeded", "failed"]).await, "succeeded");
    let summary_before = client.get(format!("{short_url}/results")).send().await.unwrap().bytes().await.unwrap();
    let long: Value =
        client.post(format!("{base}/v1/jobs")).json(&box_spec(1e6)).send().await.unwrap().json().await.unwrap();
    let long_url = format!("{base}/v1/jobs/{}", long["id"].as_str().unwrap());
    let queued: Value =
        client.post(format!("{base}/v1/jobs")).json(&box_spec(5.0)).send().await.unwrap().json().await.unwrap();
    let queued_url = format!("{base}/v1/jobs/{}", queued["id"].as_str().unwrap());
    wait_status(&client, &long_url, &["running"]).await;
    server.kill().unwrap(); // SIGKILL
    server.wait().unwrap();

    let port = free_port();
    let base2 = format!("http://127.0.0.1:{port}");
    let mut server = serve(&data, port);
    wait_up(&client, &base2).await;
    let moved = |url: &str| url.replacen(&base, &base2, 1);
    // finished results are intact, byte for byte
    assert_eq!(status(&client, &moved(&short_url)).await, "succeeded");
    let summary_after =
        client.get(format!("{}/results", moved(&short_url))).send().await.unwrap().bytes().await.unwrap();
    assert_eq!(summary_before, summary_after);
    // the interrupted job runs again; the queued one still runs after it
    let s = wait_status(&client, &moved(&long_url), &["queued", "running"]).await;
    assert!(s == "queued" || s == "running");
    client.post(format!("{}/cancel", moved(&long_url))).send().await.unwrap();
    assert_eq!(wait_status(&client, &moved(&queued_url), &["succeeded", "failed"]).await, "succeeded");
    server.kill().unwrap();
    server.wait().unwrap();
}
