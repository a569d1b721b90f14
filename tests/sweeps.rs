//! Sweeps over HTTP against the real server on an ephemeral loopback port: a sweep
//! runs one job per point with its axes' values, its table and CSV hold every point;
//! a sweep with bad points queues nothing and names each; cancel and delete.

mod common;

use std::time::Duration;

use granflow::service::Config;
use serde_json::{json, Value};

async fn start(name: &str, workers: usize) -> String {
    let data = common::server::data_dir("sweeps", name);
    common::server::start(&data, Config { workers, ..Config::default() }, None).await.http
}

/// An elastic box of 300 spheres: a fraction of a second a run.
fn small_box(collisions_per_particle: f64) -> Value {
    json!({
        "scene": {"kind": "box", "particles": 300, "diameter": 1.0, "density": 1.909859317102744,
                  "solid_fraction": 0.3, "temperature": 1.0},
        "material": {"restitution": {"model": "constant", "e0": 1.0}},
        "run": {"until": {"collisions_per_particle": collisions_per_particle}, "seed": 11}
    })
}

async fn wait_finished(client: &reqwest::Client, url: &str) -> Value {
    for _ in 0..1200 {
        let sweep: Value = client.get(url).send().await.unwrap().json().await.unwrap();
        if sweep["finished"] == true {
            return sweep;
        }
        tokio::time::sleep(Duration::from_millis(50)).await;
    }
    panic!("sweep at {url} did not finish in 60 s");
}

/// What a request names is bounded: an axis path of 8000 segments (it overflowed
/// the stack and aborted the server), more axes than allowed and a table of 10,000
/// columns (a 100 MB body) are refused as 422 with the bound named, and the server
/// goes on answering.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_request_past_the_bounds_is_refused_and_the_server_lives() {
    let base = start("bounds", 1).await;
    let client = reqwest::Client::new();
    let deep = ["a"; 8000].join(".");
    let r = client
        .post(format!("{base}/v1/sweeps"))
        .json(&json!({"base": small_box(1.0), "axes": { deep: [1] }}))
        .send()
        .await
        .unwrap();
    assert_eq!(r.status(), 422);
    let body: Value = r.json().await.unwrap();
    assert!(body.to_string().contains("at most 128 bytes"), "{body}");
    let r = client
        .post(format!("{base}/v1/sweeps"))
        .json(&json!({"base": small_box(1.0), "axes": {"run.seed": {"count": 2}}}))
        .send()
        .await
        .unwrap();
    assert_eq!(r.status(), 202);
    let location = r.headers()["location"].to_str().unwrap().to_string();
    let wide = vec!["a"; 10_000].join(",");
    let r = client.get(format!("{base}{location}/table?columns={wide}")).send().await.unwrap();
    assert_eq!(r.status(), 422);
    assert!(r.text().await.unwrap().contains("at most 64 columns"));
    assert_eq!(client.get(format!("{base}{location}")).send().await.unwrap().status(), 200);
}

/// Each point runs with its own values: the table's summary column of the swept
/// field equals the point's axis value, and every seed of the count is there once.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_sweep_runs_every_point_and_tabulates_them() {
    let base = start("run", 2).await;
    let client = reqwest::Client::new();
    let body = json!({"base": small_box(5.0), "axes": {
        "scene.solid_fraction": {"range": [0.2, 0.3], "points": 2},
        "run.seed": {"count": 3}
    }});
    let r = client.post(format!("{base}/v1/sweeps")).json(&body).send().await.unwrap();
    assert_eq!(r.status(), 202);
    let location = r.headers()["location"].to_str().unwrap().to_string();
    let sweep: Value = r.json().await.unwrap();
    assert_eq!(sweep["points"], 6);
    assert_eq!(location, format!("/v1/sweeps/{}", sweep["id"].as_str().unwrap()));
    assert_eq!(sweep["axes"]["run.seed"], json!([11, 12, 13]));

    let done = wait_finished(&client, &format!("{base}{location}")).await;
    assert_eq!(done["status"]["succeeded"], 6, "{done}");
    assert_eq!(done["fraction"], 1.0);

    let url = format!("{base}{location}/table?columns=scene.solid_fraction,collisions,wall_seconds");
    let table: Value = client.get(&url).send().await.unwrap().json().await.unwrap();
    let columns: Vec<&str> = table["columns"].as_array().unwrap().iter().map(|c| c.as_str().unwrap()).collect();
    assert_eq!(
        columns,
        [
            "point",
            "job",
            "status",
            "run.seed",
            "scene.solid_fraction",
            "scene.solid_fraction",
            "collisions",
            "wall_seconds"
        ]
    );
    let rows = table["rows"].as_array().unwrap();
    assert_eq!(rows.len(), 6);
    let mut seeds = Vec::new();
    for (k, row) in rows.iter().enumerate() {
        assert_eq!(row[0], k);
        assert_eq!(row[2], "succeeded");
        // the summary's solid fraction is the point's axis value
        let (asked, ran) = (row[4].as_f64().unwrap(), row[5].as_f64().unwrap());
        assert!((asked - ran).abs() < 1e-12, "point {k}: asked {asked}, ran {ran}");
        assert!(row[6].as_u64().unwrap() >= 5 * 300 / 2, "point {k}: {row:?}");
        let job: Value = client
            .get(format!("{base}/v1/jobs/{}", row[1].as_str().unwrap()))
            .send()
            .await
            .unwrap()
            .json()
            .await
            .unwrap();
        assert_eq!(job["spec"]["run"]["seed"], row[3]);
        seeds.push((row[3].as_u64().unwrap(), row[4].as_f64().unwrap().to_bits()));
    }
    seeds.sort();
    seeds.dedup();
    assert_eq!(seeds.len(), 6, "every point is its own");

    let csv = client.get(format!("{url}&format=csv")).send().await.unwrap();
    assert_eq!(csv.headers()["content-type"], "text/csv");
    let text = csv.text().await.unwrap();
    assert_eq!(text.lines().count(), 7);
    assert!(text.starts_with("point,job,status,run.seed,scene.solid_fraction,"), "{text}");

    let r = client.get(format!("{url}&format=xml")).send().await.unwrap();
    assert_eq!(r.status(), 422);

    // its status stream says it has finished, and ends
    let events = client.get(format!("{base}{location}/events")).send().await.unwrap().text().await.unwrap();
    assert!(events.contains("event: sweep") && events.contains("\"finished\":true"), "{events}");

    let listed: Value = client.get(format!("{base}/v1/sweeps")).send().await.unwrap().json().await.unwrap();
    assert_eq!(listed["results"][0]["id"], sweep["id"], "{listed}");
    assert_eq!(listed["results"][0]["points"], 6);

    let r = client.delete(format!("{base}{location}")).send().await.unwrap();
    assert_eq!(r.status(), 204);
    assert_eq!(client.get(format!("{base}{location}")).send().await.unwrap().status(), 404);
    let jobs: Value = client.get(format!("{base}/v1/jobs")).send().await.unwrap().json().await.unwrap();
    assert_eq!(jobs["results"], json!([]), "the sweep's jobs went with it");
}

/// A sweep whose points are not all valid queues none, and names each bad field of
/// each bad point with where it lies; bad axes are named as axes.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn bad_points_are_each_named_and_nothing_is_queued() {
    let base = start("bad", 1).await;
    let client = reqwest::Client::new();
    let body = json!({"base": small_box(5.0), "axes": {
        "scene.solid_fraction": [0.3, 0.9],
        "material.friction": [0, -1]
    }});
    let r = client.post(format!("{base}/v1/sweeps")).json(&body).send().await.unwrap();
    assert_eq!(r.status(), 422);
    let error: Value = r.json().await.unwrap();
    let paths: Vec<&str> = error["errors"].as_array().unwrap().iter().map(|e| e["path"].as_str().unwrap()).collect();
    assert_eq!(
        paths,
        [
            "points[1].scene.solid_fraction",
            "points[2].material.friction",
            "points[3].scene.solid_fraction",
            "points[3].material.friction"
        ],
        "{error}"
    );
    // the points are the product in the axes' sorted order, the last fastest
    let allowed = error["errors"][0]["allowed"].as_str().unwrap();
    assert!(allowed.ends_with("(at material.friction = 0, scene.solid_fraction = 0.9)"), "{allowed}");
    assert_eq!(error["errors"][1]["allowed"], "[0, ∞), finite (at material.friction = -1, scene.solid_fraction = 0.3)");
    let jobs: Value = client.get(format!("{base}/v1/jobs")).send().await.unwrap().json().await.unwrap();
    assert_eq!(jobs["results"], json!([]));

    let bad_axis = json!({"base": small_box(5.0), "axes": {"scene.particles": {"log": [0, 10], "points": 2}}});
    let r = client.post(format!("{base}/v1/sweeps")).json(&bad_axis).send().await.unwrap();
    let error: Value = r.json().await.unwrap();
    assert_eq!(error["errors"][0]["path"], "axes.scene.particles", "{error}");
    let unknown = json!({"base": small_box(5.0), "axes": {"scene.no_such_field": [1]}});
    let r = client.post(format!("{base}/v1/sweeps")).json(&unknown).send().await.unwrap();
    assert_eq!(r.status(), 422);
    let error: Value = r.json().await.unwrap();
    assert!(error["errors"][0]["allowed"].as_str().unwrap().contains("no_such_field"), "{error}");
    let r = client.post(format!("{base}/v1/sweeps")).body("{\"base\": {}}").send().await.unwrap();
    assert_eq!(r.status(), 400);
    assert_eq!(client.get(format!("{base}/v1/sweeps/sweep-nope")).send().await.unwrap().status(), 404);
}

/// Cancel stops a sweep's running point and its queued ones; a sweep still running
/// cannot be deleted.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_sweep_is_canceled_whole() {
    let base = start("cancel", 1).await;
    let client = reqwest::Client::new();
    let body = json!({"base": small_box(1e6), "axes": {"run.seed": {"count": 4}}});
    let sweep: Value = client.post(format!("{base}/v1/sweeps")).json(&body).send().await.unwrap().json().await.unwrap();
    let url = format!("{base}/v1/sweeps/{}", sweep["id"].as_str().unwrap());
    assert_eq!(client.delete(&url).send().await.unwrap().status(), 409);
    let r = client.post(format!("{url}/cancel")).send().await.unwrap();
    assert_eq!(r.status(), 202);
    let done = wait_finished(&client, &url).await;
    assert_eq!(done["status"]["canceled"], 4, "{done}");
    assert_eq!(client.delete(&url).send().await.unwrap().status(), 204);
}

/// Replicas as a plain sweep of a chained spec: a sweep whose base restarts from a
/// job still running has every point `waiting`, then runs them all from that job's
/// final state once it has succeeded, each perturbed replica its own trajectory.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_sweep_of_replicas_waits_for_the_job_it_restarts_from() {
    let base = start("replicas", 2).await;
    let client = reqwest::Client::new();
    let start: Value =
        client.post(format!("{base}/v1/jobs")).json(&small_box(20_000.0)).send().await.unwrap().json().await.unwrap();
    let mut replica = small_box(20.0);
    replica["scene"]["initial"] = json!({"kind": "restart", "job": start["id"]});
    let body = json!({"base": replica, "axes": {"scene.initial.perturb": [1e-4, 2e-4], "run.seed": {"count": 2}}});
    let r = client.post(format!("{base}/v1/sweeps")).json(&body).send().await.unwrap();
    assert_eq!(r.status(), 202);
    let location = r.headers()["location"].to_str().unwrap().to_string();
    let sweep: Value = client.get(format!("{base}{location}")).send().await.unwrap().json().await.unwrap();
    assert_eq!(sweep["status"]["waiting"], 4, "{sweep}");
    let done = wait_finished(&client, &format!("{base}{location}")).await;
    assert_eq!(done["status"]["succeeded"], 4, "{done}");
    let url = format!("{base}{location}/table?columns=collisions,pressure_reduced");
    let table: Value = client.get(&url).send().await.unwrap().json().await.unwrap();
    let rows = table["rows"].as_array().unwrap();
    let at = |name: &str| table["columns"].as_array().unwrap().iter().position(|c| c == name).unwrap();
    assert!(rows.iter().all(|r| r[at("collisions")] == 300 * 20 / 2), "{table}");
    let mut pressures: Vec<f64> = rows.iter().map(|r| r[at("pressure_reduced")].as_f64().unwrap()).collect();
    pressures.sort_by(f64::total_cmp);
    pressures.dedup();
    assert_eq!(pressures.len(), 4, "four replicas, four trajectories: {table}");
}
