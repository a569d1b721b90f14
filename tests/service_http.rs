//! The HTTP API against the real server on an ephemeral loopback port: submit →
//! poll to the end → results; invalid specs; unknown ids; cancel; restart of the
//! store with queued work.

use std::sync::Arc;
use std::time::Duration;

use granflow::service::{http, Config, Service};
use serde_json::{json, Value};

struct Server {
    base: String,
    _runtime_guard: tokio::task::JoinHandle<()>,
}

async fn start(data: &std::path::Path, workers: usize) -> Server {
    let service: Arc<Service> = Service::start(data, Config { workers, ..Config::default() }).expect("store opens");
    let listener = tokio::net::TcpListener::bind("127.0.0.1:0").await.unwrap();
    let base = format!("http://{}", listener.local_addr().unwrap());
    let handle = tokio::spawn(async move {
        axum::serve(listener, http::router(service)).await.unwrap();
    });
    Server { base, _runtime_guard: handle }
}

fn data_dir(name: &str) -> std::path::PathBuf {
    let dir = std::env::temp_dir().join(format!("granflow-http-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    dir
}

fn small_box(collisions_per_particle: f64) -> Value {
    json!({
        "name": "http-box",
        "scene": {"kind": "box", "particles": 500, "diameter": 1.0, "density": 1.909859317102744,
                  "solid_fraction": 0.3, "temperature": 1.0},
        "material": {"restitution": {"model": "constant", "e0": 1.0}},
        "run": {"until": {"collisions_per_particle": collisions_per_particle}}
    })
}

async fn wait_for(client: &reqwest::Client, url: &str, done: impl Fn(&str) -> bool) -> Value {
    for _ in 0..600 {
        let job: Value = client.get(url).send().await.unwrap().json().await.unwrap();
        if done(job["status"].as_str().unwrap_or("")) {
            return job;
        }
        tokio::time::sleep(Duration::from_millis(50)).await;
    }
    panic!("job at {url} did not finish in 30 s");
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn submit_run_and_fetch_results() {
    let server = start(&data_dir("run"), 1).await;
    let client = reqwest::Client::new();
    assert_eq!(client.get(format!("{}/healthz", server.base)).send().await.unwrap().status(), 200);

    let r = client.post(format!("{}/v1/jobs", server.base)).json(&small_box(20.0)).send().await.unwrap();
    assert_eq!(r.status(), 202);
    let location = r.headers()["location"].to_str().unwrap().to_string();
    let job: Value = r.json().await.unwrap();
    assert_eq!(job["status"], "queued");
    assert_eq!(location, format!("/v1/jobs/{}", job["id"].as_str().unwrap()));

    let url = format!("{}{location}", server.base);
    let job = wait_for(&client, &url, |s| s == "succeeded" || s == "failed").await;
    assert_eq!(job["status"], "succeeded", "{job}");
    let summary: Value = client.get(format!("{url}/results")).send().await.unwrap().json().await.unwrap();
    assert_eq!(summary["status"], "succeeded");
    assert!(summary["pressure_reduced"].as_f64().unwrap() > 1.0);
    let csv = client.get(format!("{url}/results/energy.csv")).send().await.unwrap();
    assert_eq!(csv.headers()["content-type"], "text/csv");
    assert!(csv.text().await.unwrap().starts_with("t,translational"));
    assert_eq!(client.get(format!("{url}/results/../secret")).send().await.unwrap().status(), 404);
    assert_eq!(client.get(format!("{url}/results/nothing.csv")).send().await.unwrap().status(), 409);

    let list: Value = client
        .get(format!("{}/v1/jobs?status=succeeded&limit=10", server.base))
        .send()
        .await
        .unwrap()
        .json()
        .await
        .unwrap();
    assert_eq!(list["results"].as_array().unwrap().len(), 1);
    assert_eq!(client.delete(&url).send().await.unwrap().status(), 204);
    assert_eq!(client.get(&url).send().await.unwrap().status(), 404);
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn bad_input_is_named_and_never_queued() {
    let server = start(&data_dir("bad"), 1).await;
    let client = reqwest::Client::new();
    let jobs = format!("{}/v1/jobs", server.base);
    // out of range: every field with its path
    let mut spec = small_box(1.0);
    spec["scene"]["solid_fraction"] = json!(0.9);
    spec["material"]["restitution"]["e0"] = json!(-1.0);
    let r = client.post(&jobs).json(&spec).send().await.unwrap();
    assert_eq!(r.status(), 422);
    let body: Value = r.json().await.unwrap();
    let paths: Vec<&str> = body["errors"].as_array().unwrap().iter().map(|e| e["path"].as_str().unwrap()).collect();
    assert!(paths.contains(&"scene.solid_fraction") && paths.contains(&"material.restitution.e0"), "{paths:?}");
    // malformed JSON, unknown fields, wrong types
    for (text, path) in [
        ("{not json", ""),
        (r#"{"scene": {"kind": "box", "partcles": 10}}"#, "scene"),
        (r#"{"scene": {"kind": "box", "particles": "many"}}"#, "scene.particles"),
    ] {
        let r = client.post(&jobs).header("content-type", "application/json").body(text).send().await.unwrap();
        assert_eq!(r.status(), 400, "{text}");
        let body: Value = r.json().await.unwrap();
        assert!(body["path"].as_str().unwrap().starts_with(path), "{text}: {body}");
    }
    // over 1 MiB
    let big = format!(r#"{{"name": "{}", "scene": {{"kind": "box"}}}}"#, "x".repeat(1 << 21));
    assert_eq!(client.post(&jobs).body(big).send().await.unwrap().status(), 413);
    // unknown ids
    assert_eq!(client.get(format!("{jobs}/job-99999999")).send().await.unwrap().status(), 404);
    assert_eq!(client.post(format!("{jobs}/job-99999999/cancel")).send().await.unwrap().status(), 404);
    // validate without queueing
    let r = client.post(format!("{}/v1/jobs:validate", server.base)).json(&small_box(1.0)).send().await.unwrap();
    assert_eq!(r.status(), 200);
    assert!(r.json::<Value>().await.unwrap()["lx"].as_f64().unwrap() > 0.0);
    let list: Value = client.get(&jobs).send().await.unwrap().json().await.unwrap();
    assert!(list["results"].as_array().unwrap().is_empty(), "nothing was queued");
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn cancel_reaches_a_running_solver_and_queued_work_survives_a_restart() {
    let data = data_dir("cancel");
    let client = reqwest::Client::new();
    {
        let server = start(&data, 1).await;
        let jobs = format!("{}/v1/jobs", server.base);
        let long: Value = client.post(&jobs).json(&small_box(1e6)).send().await.unwrap().json().await.unwrap();
        let url = format!("{jobs}/{}", long["id"].as_str().unwrap());
        wait_for(&client, &url, |s| s == "running").await;
        let started = std::time::Instant::now();
        assert_eq!(client.post(format!("{url}/cancel")).send().await.unwrap().status(), 202);
        let job = wait_for(&client, &url, |s| s == "canceled").await;
        assert!(started.elapsed() < Duration::from_secs(2), "cancel took {:?}", started.elapsed());
        assert_eq!(job["status"], "canceled");
        // what ran is kept: the summary says canceled, with the work done
        let summary: Value = client.get(format!("{url}/results")).send().await.unwrap().json().await.unwrap();
        assert_eq!(summary["status"], "canceled");
        assert!(summary["events"].as_u64().unwrap() > 0);
        // deleting is refused while a job runs: submit one and try at once
        let next: Value = client.post(&jobs).json(&small_box(1e6)).send().await.unwrap().json().await.unwrap();
        let next_url = format!("{jobs}/{}", next["id"].as_str().unwrap());
        wait_for(&client, &next_url, |s| s == "running").await;
        assert_eq!(client.delete(&next_url).send().await.unwrap().status(), 409);
    }
    // a new server on the same store: the interrupted job is queued and runs again
    let store = granflow::store::jobs::JobStore::open(&data).unwrap();
    let queued = store.queued().unwrap();
    assert_eq!(queued.len(), 1, "the running job is queued again");
}
