//! The HTTP API against the real server on an ephemeral loopback port: submit →
//! poll to the end → results; invalid specs; unknown ids; cancel; restart of the
//! store with queued work.

use std::time::Duration;

use granflow::job::{Status, Summary};
use granflow::service::Config;
use serde_json::{json, Value};
use tokio::io::{AsyncReadExt, AsyncWriteExt};

mod common;

use common::server::TestServer as Server;

async fn start(data: &std::path::Path, workers: usize) -> Server {
    start_with(data, workers, None).await
}

async fn start_with(data: &std::path::Path, workers: usize, token: Option<&str>) -> Server {
    start_config(data, Config { workers, ..Config::default() }, token).await
}

async fn start_config(data: &std::path::Path, config: Config, token: Option<&str>) -> Server {
    common::server::start(data, config, token).await
}

fn data_dir(name: &str) -> std::path::PathBuf {
    common::server::data_dir("http", name)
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

/// 300 smooth spheres between rough walls: fractions of a second per unit t*.
fn small_couette(t_star: f64, observe: Value) -> Value {
    json!({
        "scene": {"kind": "couette", "particles": 300, "solid_fraction": 0.4, "gap": 0.024,
                  "wall_spheres_per_side": 8, "shear_rate": 10.0, "temperature": 1e-3},
        "run": {"until": {"t_star": t_star}},
        "observe": observe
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
    assert_eq!(client.get(format!("{}/healthz", server.http)).send().await.unwrap().status(), 200);

    let r = client.post(format!("{}/v1/jobs", server.http)).json(&small_box(20.0)).send().await.unwrap();
    assert_eq!(r.status(), 202);
    let location = r.headers()["location"].to_str().unwrap().to_string();
    let job: Value = r.json().await.unwrap();
    assert_eq!(job["status"], "queued");
    assert_eq!(location, format!("/v1/jobs/{}", job["id"].as_str().unwrap()));

    let url = format!("{}{location}", server.http);
    let job = wait_for(&client, &url, |s| s == "succeeded" || s == "failed").await;
    assert_eq!(job["status"], "succeeded", "{job}");
    let summary: Summary = client.get(format!("{url}/results")).send().await.unwrap().json().await.unwrap();
    assert_eq!(summary.status, Status::Succeeded);
    assert!(summary.pressure_reduced.unwrap() > 1.0, "{:?}", summary.pressure_reduced);
    let csv = client.get(format!("{url}/results/energy.csv")).send().await.unwrap();
    assert_eq!(csv.headers()["content-type"], "text/csv");
    assert!(csv.text().await.unwrap().starts_with("t,translational"));
    assert_eq!(client.get(format!("{url}/results/../secret")).send().await.unwrap().status(), 404);
    // a file a finished job does not have is not found (it answered 409)
    let missing = client.get(format!("{url}/results/nothing.csv")).send().await.unwrap();
    assert_eq!(missing.status(), 404);
    assert_eq!(missing.json::<Value>().await.unwrap()["error"], "not_found");
    // the listing: every file with its size, kind and media type; the sizes are the
    // files' own
    let files: Value = client.get(format!("{url}/files")).send().await.unwrap().json().await.unwrap();
    let files = files["files"].as_array().unwrap();
    let find = |name: &str| files.iter().find(|f| f["name"] == name).unwrap_or_else(|| panic!("no {name}: {files:?}"));
    assert_eq!(
        (find("summary.json")["kind"].as_str(), find("summary.json")["media_type"].as_str()),
        (Some("summary"), Some("application/json"))
    );
    assert_eq!(find("energy.parquet")["kind"], "series");
    assert_eq!(find("final_state.xyz")["kind"], "state");
    let energy = client.get(format!("{url}/results/energy.csv")).send().await.unwrap().bytes().await.unwrap();
    assert_eq!(find("energy.csv")["bytes"], energy.len());
    assert!(files.windows(2).all(|w| w[0]["name"].as_str() < w[1]["name"].as_str()), "by name");

    let list: Value = client
        .get(format!("{}/v1/jobs?status=succeeded&limit=10", server.http))
        .send()
        .await
        .unwrap()
        .json()
        .await
        .unwrap();
    assert_eq!(list["results"].as_array().unwrap().len(), 1);
    let metrics = client.get(format!("{}/metrics", server.http)).send().await.unwrap().text().await.unwrap();
    assert!(metrics.contains("granflow_jobs{status=\"succeeded\"} 1"), "{metrics}");
    assert!(metrics.contains("granflow_queue_length 0") && metrics.contains("granflow_stream_subscribers 0"));
    assert_eq!(client.delete(&url).send().await.unwrap().status(), 204);
    assert_eq!(client.get(&url).send().await.unwrap().status(), 404);
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn bad_input_is_named_and_never_queued() {
    let server = start(&data_dir("bad"), 1).await;
    let client = reqwest::Client::new();
    let jobs = format!("{}/v1/jobs", server.http);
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
    // the position of a parse error is said once
    let r = client.post(&jobs).body("{not json").send().await.unwrap();
    let message = r.json::<Value>().await.unwrap()["message"].as_str().unwrap().to_string();
    assert_eq!(message.matches("line 1 column").count(), 1, "{message}");
    // a name with a byte that is not UTF-8 is refused, not stored as U+FFFD
    let mut latin = br#"{"name": "caf"#.to_vec();
    latin.extend([0xe9]);
    latin.extend(br#"", "scene": {"kind": "box"}}"#);
    let r = client.post(&jobs).body(latin).send().await.unwrap();
    assert_eq!(r.status(), 400);
    assert_eq!(r.json::<Value>().await.unwrap()["path"], "body");
    // over 1 MiB, a query string that does not parse, a route that is not there:
    // the JSON error too
    let big = format!(r#"{{"name": "{}", "scene": {{"kind": "box"}}}}"#, "x".repeat(1 << 21));
    // (its own connection: the server answers before reading the body, then closes it)
    let r = reqwest::Client::new().post(&jobs).body(big).send().await.unwrap();
    assert_eq!(r.status(), 413);
    assert_eq!(r.json::<Value>().await.unwrap()["error"], "too_large");
    let r = client.get(format!("{jobs}?limit=many")).send().await.unwrap();
    assert_eq!(r.status(), 400);
    let body: Value = r.json().await.unwrap();
    assert_eq!((body["error"].as_str(), body["path"].as_str()), (Some("malformed"), Some("query")), "{body}");
    // an old client's `from` (now `after`) is refused with the parameters named, not
    // answered with the first page again
    let r = client.get(format!("{jobs}?from=job-00000001")).send().await.unwrap();
    assert_eq!(r.status(), 400);
    let body: Value = r.json().await.unwrap();
    assert!(body["message"].as_str().is_some_and(|m| m.contains("from") && m.contains("after")), "{body}");
    let r = client.get(format!("{}/v1/nothing", server.http)).send().await.unwrap();
    assert_eq!(r.status(), 404);
    assert_eq!(r.json::<Value>().await.unwrap()["error"], "not_found");
    // unknown ids
    assert_eq!(client.get(format!("{jobs}/job-99999999")).send().await.unwrap().status(), 404);
    assert_eq!(client.post(format!("{jobs}/job-99999999/cancel")).send().await.unwrap().status(), 404);
    // validate without queueing
    let r = client.post(format!("{}/v1/jobs:validate", server.http)).json(&small_box(1.0)).send().await.unwrap();
    assert_eq!(r.status(), 200);
    assert!(r.json::<Value>().await.unwrap()["lx"].as_f64().unwrap() > 0.0);
    let list: Value = client.get(&jobs).send().await.unwrap().json().await.unwrap();
    assert!(list["results"].as_array().unwrap().is_empty(), "nothing was queued");
    // an idempotency key: the same spec gives the same job, another spec a conflict
    let post = |spec: Value| client.post(&jobs).header("Idempotency-Key", "k-1").json(&spec).send();
    let first: Value = post(small_box(1.0)).await.unwrap().json().await.unwrap();
    let again = post(small_box(1.0)).await.unwrap();
    assert_eq!(again.status(), 202);
    assert_eq!(again.json::<Value>().await.unwrap()["id"], first["id"]);
    assert_eq!(post(small_box(2.0)).await.unwrap().status(), 409);
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn cancel_reaches_a_running_solver_and_a_second_server_is_refused() {
    let data = data_dir("cancel");
    let client = reqwest::Client::new();
    {
        let server = start(&data, 1).await;
        let jobs = format!("{}/v1/jobs", server.http);
        let long: Value = client.post(&jobs).json(&small_box(1e6)).send().await.unwrap().json().await.unwrap();
        let url = format!("{jobs}/{}", long["id"].as_str().unwrap());
        wait_for(&client, &url, |s| s == "running").await;
        // past its setup (a cancel while it packs ends it with no run to keep)
        for _ in 0..600 {
            let job: Value = client.get(&url).send().await.unwrap().json().await.unwrap();
            if job["progress"]["events"].as_u64().unwrap_or(0) > 0 {
                break;
            }
            tokio::time::sleep(Duration::from_millis(20)).await;
        }
        let started = std::time::Instant::now();
        assert_eq!(client.post(format!("{url}/cancel")).send().await.unwrap().status(), 202);
        let job = wait_for(&client, &url, |s| s == "canceled").await;
        assert!(started.elapsed() < Duration::from_secs(2), "cancel took {:?}", started.elapsed());
        assert_eq!(job["status"], "canceled");
        // what ran is kept: the summary says canceled, with the work done
        let summary: Summary = client.get(format!("{url}/results")).send().await.unwrap().json().await.unwrap();
        assert_eq!(summary.status, Status::Canceled);
        assert!(summary.events > 0);
        // deleting is refused while a job runs: submit one and try at once
        let next: Value = client.post(&jobs).json(&small_box(1e6)).send().await.unwrap().json().await.unwrap();
        let next_url = format!("{jobs}/{}", next["id"].as_str().unwrap());
        wait_for(&client, &next_url, |s| s == "running").await;
        assert_eq!(client.delete(&next_url).send().await.unwrap().status(), 409);
    }
    // the store belongs to this server: a second one on it is refused (the restart
    // of a killed server, which runs its interrupted job again, is in service_process.rs)
    let second = granflow::store::sqlite::SqliteStore::open(&data);
    assert!(matches!(second, Err(granflow::store::jobs::StoreError::Busy(_))), "a second server on one store");
}

/// One server-sent event.
#[derive(Debug, Clone, PartialEq)]
struct Sse {
    id: u64,
    event: String,
    data: Value,
}

/// Reads a whole SSE response (until the server ends it, after `done`).
async fn read_events(client: &reqwest::Client, url: &str, last_event_id: Option<u64>) -> Vec<Sse> {
    let mut request = client.get(url);
    if let Some(id) = last_event_id {
        request = request.header("Last-Event-ID", id.to_string());
    }
    parse_events(&read_body(request.send().await.unwrap()).await)
}

async fn read_body(mut response: reqwest::Response) -> String {
    assert_eq!(response.headers()["content-type"], "text/event-stream");
    let mut text = String::new();
    while let Some(chunk) =
        tokio::time::timeout(Duration::from_secs(60), response.chunk()).await.expect("stream stalled").unwrap()
    {
        text.push_str(&String::from_utf8_lossy(&chunk));
    }
    text
}

fn parse_events(text: &str) -> Vec<Sse> {
    text.split("\n\n")
        .filter_map(|block| {
            let (mut id, mut event, mut data) = (None, String::new(), String::new());
            for line in block.lines() {
                if let Some(v) = line.strip_prefix("id:") {
                    id = v.trim().parse().ok();
                } else if let Some(v) = line.strip_prefix("event:") {
                    event = v.trim().to_string();
                } else if let Some(v) = line.strip_prefix("data:") {
                    data.push_str(v.trim_start());
                }
            }
            Some(Sse { id: id?, event, data: serde_json::from_str(&data).ok()? })
        })
        .collect()
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn event_stream_replays_and_resumes_without_gaps() {
    let server = start(&data_dir("sse"), 1).await;
    let client = reqwest::Client::new();
    // long enough for several progress events (one each quarter second of wall time)
    // on an idle machine: t* = 4 ran in 0.17 s and sent only its last
    let spec = small_couette(20.0, json!({"q6": {"every_t_star": 0.5}}));
    let job: Value =
        client.post(format!("{}/v1/jobs", server.http)).json(&spec).send().await.unwrap().json().await.unwrap();
    let events_url = format!("{}/v1/jobs/{}/events", server.http, job["id"].as_str().unwrap());
    // live, from the start
    let live = read_events(&client, &events_url, None).await;
    let ids: Vec<u64> = live.iter().map(|e| e.id).collect();
    assert!(ids.windows(2).all(|w| w[1] == w[0] + 1), "ids not consecutive: {ids:?}");
    assert_eq!(live.last().unwrap().event, "done");
    let stress_rows: usize =
        live.iter().filter(|e| e.event == "stress").map(|e| e.data["rows"].as_array().unwrap().len()).sum();
    // t* = 20 in bins of 0.05
    assert_eq!(stress_rows, 400, "every stress bin streamed once");
    assert!(live.iter().filter(|e| e.event == "q6").count() >= 40);
    assert!(live.iter().any(|e| e.event == "status" && e.data["status"] == "succeeded"));
    // the job's clock never goes back (it did after the packing), and a sheared job
    // has a t* from its first progress on
    let progress: Vec<&Value> = live.iter().filter(|e| e.event == "progress").map(|e| &e.data).collect();
    assert!(progress.len() >= 2, "{progress:?}");
    let walls: Vec<f64> = progress.iter().map(|p| p["wall_seconds"].as_f64().unwrap()).collect();
    assert!(walls.windows(2).all(|w| w[1] >= w[0]), "wall seconds went back: {walls:?}");
    assert!(progress.iter().all(|p| p["t_star"].is_number()), "{progress:?}");
    // a client that reconnects after event k gets exactly the rest, replayed
    let k = live[live.len() / 2].id;
    let resumed = read_events(&client, &events_url, Some(k)).await;
    assert_eq!(resumed, live.iter().filter(|e| e.id > k).cloned().collect::<Vec<_>>());
    let by_query = read_events(&client, &format!("{events_url}?after={k}"), None).await;
    assert_eq!(by_query, resumed);

    // a restart names the finished job; a file path is refused
    let mut restart = spec.clone();
    restart["scene"]["initial"] = json!({"kind": "restart", "job": job["id"]});
    restart["run"]["until"] = json!({"t_star": 1.0});
    let r = client.post(format!("{}/v1/jobs", server.http)).json(&restart).send().await.unwrap();
    assert_eq!(r.status(), 202);
    let next: Value = r.json().await.unwrap();
    let url = format!("{}/v1/jobs/{}", server.http, next["id"].as_str().unwrap());
    let done = wait_for(&client, &url, |s| s == "succeeded" || s == "failed").await;
    assert_eq!(done["status"], "succeeded", "{done}");
    restart["scene"]["initial"] = json!({"kind": "restart", "path": "/etc/passwd"});
    assert_eq!(client.post(format!("{}/v1/jobs", server.http)).json(&restart).send().await.unwrap().status(), 422);
    restart["scene"]["initial"] = json!({"kind": "restart", "job": "job-99999999"});
    assert_eq!(client.post(format!("{}/v1/jobs", server.http)).json(&restart).send().await.unwrap().status(), 422);
    // a finished job whose state does not fit the spec is refused at submit and at
    // validation, the reason named (it was accepted, then failed with `scene`)
    let mut other = restart.clone();
    other["scene"]["initial"] = json!({"kind": "restart", "job": job["id"]});
    other["scene"]["particles"] = json!(400);
    for route in ["/v1/jobs", "/v1/jobs:validate"] {
        let r = client.post(format!("{}{route}", server.http)).json(&other).send().await.unwrap();
        assert_eq!(r.status(), 422, "{route}");
        let body: Value = r.json().await.unwrap();
        assert_eq!(body["errors"][0]["path"], "scene.initial", "{body}");
        assert!(body["errors"][0]["allowed"].as_str().unwrap().contains("300 particles"), "{body}");
    }
}

/// A job that restarts from one not yet finished is accepted as `waiting`, runs
/// once that one has succeeded (a chain of three on one worker, each from the
/// state its start left), and fails with `dependency_failed` when its start is
/// canceled; a restart from a failed or canceled job is refused.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_job_waits_for_the_job_it_restarts_from() {
    let server = start(&data_dir("chain"), 1).await;
    let client = reqwest::Client::new();
    let jobs = format!("{}/v1/jobs", server.http);
    let submit = |spec: Value| {
        let (client, jobs) = (client.clone(), jobs.clone());
        async move {
            let r = client.post(&jobs).json(&spec).send().await.unwrap();
            assert_eq!(r.status(), 202);
            r.json::<Value>().await.unwrap()
        }
    };
    let after = |id: &Value, t_star: f64| {
        let mut spec = small_couette(t_star, json!({}));
        spec["scene"]["initial"] = json!({"kind": "restart", "job": id});
        spec
    };
    let first = submit(small_couette(20.0, json!({}))).await;
    let second = submit(after(&first["id"], 2.0)).await;
    let third = submit(after(&second["id"], 2.0)).await;
    assert_eq!((second["status"].as_str(), third["status"].as_str()), (Some("waiting"), Some("waiting")));
    let url = |job: &Value| format!("{jobs}/{}", job["id"].as_str().unwrap());
    let done = wait_for(&client, &url(&third), |s| s == "succeeded" || s == "failed").await;
    assert_eq!(done["status"], "succeeded", "{done}");
    let summary = |job: &Value| {
        let (client, u) = (client.clone(), url(job));
        async move { client.get(format!("{u}/results")).send().await.unwrap().json::<Value>().await.unwrap() }
    };
    for job in [&second, &third] {
        let s = summary(job).await;
        assert_eq!((s["status"].as_str(), s["t_star"].as_f64()), (Some("succeeded"), Some(2.0)), "{s}");
    }
    // the second's log says when and why it was queued
    let log = client.get(format!("{}/events", url(&second))).send().await.unwrap().text().await.unwrap();
    let reason = format!("job {}, its start, succeeded", first["id"].as_str().unwrap());
    assert!(log.contains(&reason), "{log}");

    // a start that is canceled fails the job waiting for it
    let long = submit(small_couette(5000.0, json!({}))).await;
    let waiting = submit(after(&long["id"], 1.0)).await;
    assert_eq!(waiting["status"], "waiting");
    client.post(format!("{}/cancel", url(&long))).send().await.unwrap();
    let failed = wait_for(&client, &url(&waiting), |s| s == "failed").await;
    assert_eq!(failed["error"]["code"], "dependency_failed", "{failed}");
    let refused = client.post(&jobs).json(&after(&long["id"], 1.0)).send().await.unwrap();
    assert_eq!(refused.status(), 422, "a canceled job is no start");
}

/// What a browser would send for a page of another origin is refused as 403
/// `forbidden`, and nothing is queued: a POST whose `Origin` is another site's (a
/// text/plain body, as a `no-cors` fetch sends it), a cancel by form, and on this
/// loopback server any request whose `Host` names another machine (a page that
/// rebound its name to 127.0.0.1). The server's own origin and curl (no `Origin`)
/// are served.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn requests_from_another_origin_are_refused() {
    let server = start(&data_dir("origin"), 0).await;
    let client = reqwest::Client::new();
    let jobs = format!("{}/v1/jobs", server.http);
    let spec = small_box(1.0).to_string();
    let evil = client
        .post(&jobs)
        .header("origin", "http://evil.example")
        .header("content-type", "text/plain")
        .body(spec.clone())
        .send()
        .await
        .unwrap();
    assert_eq!(evil.status(), 403);
    assert_eq!(evil.json::<Value>().await.unwrap()["error"], "forbidden");
    let form = client
        .post(format!("{jobs}/job-00000001/cancel"))
        .header("origin", "http://evil.example")
        .header("content-type", "application/x-www-form-urlencoded")
        .body("x=1")
        .send()
        .await
        .unwrap();
    assert_eq!(form.status(), 403);
    let null = client.post(&jobs).header("origin", "null").body(spec.clone()).send().await.unwrap();
    assert_eq!(null.status(), 403);
    let port = server.http.rsplit(':').next().unwrap();
    let rebound = client.get(&jobs).header("host", format!("evil.example:{port}")).send().await.unwrap();
    assert_eq!(rebound.status(), 403);
    let listed: Value = client.get(&jobs).send().await.unwrap().json().await.unwrap();
    assert_eq!(listed["results"], json!([]), "nothing was queued");
    let own = client.post(&jobs).header("origin", &server.http).body(spec.clone()).send().await.unwrap();
    assert_eq!(own.status(), 202);
    let local = client.get(&jobs).header("host", format!("localhost:{port}")).send().await.unwrap();
    assert_eq!(local.status(), 200);
    assert_eq!(client.post(&jobs).body(spec).send().await.unwrap().status(), 202);
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_stalled_subscriber_slows_neither_the_solver_nor_other_subscribers() {
    let server = start(&data_dir("stall"), 1).await;
    let client = reqwest::Client::new();
    // 300 000 stress rows, 8.7 MB of events: more than the socket buffers of a
    // reader that does not read hold, so a server that pushed events to subscribers
    // from the solver would stop here
    let spec = small_couette(150.0, json!({"stress_bin_t_star": 0.0005}));
    let job: Value =
        client.post(format!("{}/v1/jobs", server.http)).json(&spec).send().await.unwrap().json().await.unwrap();
    let url = format!("{}/v1/jobs/{}", server.http, job["id"].as_str().unwrap());
    // a raw connection with a small receive buffer (no autotuning), so what it does
    // not read stays on the server
    let socket = tokio::net::TcpSocket::new_v4().unwrap();
    socket.set_recv_buffer_size(4096).unwrap();
    let mut stalled = socket.connect(server.http.trim_start_matches("http://").parse().unwrap()).await.unwrap();
    let path = url.trim_start_matches(&server.http);
    let request = format!("GET {path}/events HTTP/1.1\r\nHost: localhost\r\nConnection: close\r\n\r\n");
    stalled.write_all(request.as_bytes()).await.unwrap();

    let live = read_events(&client, &format!("{url}/events"), None).await;
    let rows = |events: &[Sse]| -> usize {
        events.iter().filter(|e| e.event == "stress").map(|e| e.data["rows"].as_array().unwrap().len()).sum()
    };
    assert_eq!(rows(&live), 300_000);
    let done = wait_for(&client, &url, |s| s != "queued" && s != "running").await;
    assert_eq!(done["status"], "succeeded", "the job finished while one subscriber read nothing");
    // and that subscriber's stream is really held back (not all in socket buffers):
    // it is still open, waiting for its reader
    tokio::time::sleep(Duration::from_millis(300)).await;
    let metrics = client.get(format!("{}/metrics", server.http)).send().await.unwrap().text().await.unwrap();
    assert!(metrics.contains("granflow_stream_subscribers 1"), "{metrics}");

    // the stalled one, read at last, catches up from the store: the same events
    let mut raw = Vec::new();
    tokio::time::timeout(Duration::from_secs(60), stalled.read_to_end(&mut raw)).await.unwrap().unwrap();
    let text = dechunk(&raw);
    assert!(text.len() > 6 << 20, "the stream was {} bytes", text.len());
    assert_eq!(parse_events(&text), live);
}

/// The body of a raw HTTP/1.1 response in chunked transfer encoding.
fn dechunk(raw: &[u8]) -> String {
    let text = String::from_utf8_lossy(raw);
    let (head, mut rest) = text.split_once("\r\n\r\n").expect("a response");
    assert!(head.starts_with("HTTP/1.1 200") && head.to_ascii_lowercase().contains("transfer-encoding: chunked"));
    let mut body = String::new();
    while let Some((size, after)) = rest.split_once("\r\n") {
        let size = usize::from_str_radix(size.trim(), 16).expect("chunk size");
        body.push_str(&after[..size]);
        rest = &after[size + 2..];
        if size == 0 {
            break;
        }
    }
    body
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_hundred_concurrent_submissions() {
    let server = start(&data_dir("many"), 2).await;
    let client = reqwest::Client::new();
    let jobs = format!("{}/v1/jobs", server.http);
    let posts = (0..100).map(|_| {
        let (client, jobs) = (client.clone(), jobs.clone());
        tokio::spawn(async move {
            let r = client.post(&jobs).json(&small_box(2.0)).send().await.unwrap();
            assert_eq!(r.status(), 202);
            r.json::<Value>().await.unwrap()["id"].as_str().unwrap().to_string()
        })
    });
    let mut ids = Vec::new();
    for p in posts {
        ids.push(p.await.unwrap());
    }
    ids.sort();
    ids.dedup();
    assert_eq!(ids.len(), 100, "every submission got its own job");
    for id in &ids {
        let done = wait_for(&client, &format!("{jobs}/{id}"), |s| s == "succeeded" || s == "failed").await;
        assert_eq!(done["status"], "succeeded");
    }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_token_guards_everything_but_health() {
    let server = start_with(&data_dir("auth"), 1, Some("s3cret")).await;
    let client = reqwest::Client::new();
    assert_eq!(client.get(format!("{}/healthz", server.http)).send().await.unwrap().status(), 200);
    let jobs = format!("{}/v1/jobs", server.http);
    let refused = client.get(&jobs).send().await.unwrap();
    assert_eq!(refused.status(), 401);
    // the answer says what it wants (RFC 6750)
    assert_eq!(refused.headers()["www-authenticate"], "Bearer realm=\"granflow\"");
    assert_eq!(client.get(&jobs).bearer_auth("wrong").send().await.unwrap().status(), 401);
    assert_eq!(client.get(&jobs).bearer_auth("s3cret").send().await.unwrap().status(), 200);
    assert_eq!(client.post(&jobs).json(&small_box(1.0)).send().await.unwrap().status(), 401);
}

/// Submit and validate are one check: a spec that validation refuses is refused at
/// submit with the same errors (the geometric checks of the scene included), a
/// restart that names a file or a foreign id is refused by both, trailing text
/// after the spec is malformed, and a parse error names a field or a position,
/// never `.` or `?`.
#[tokio::test]
async fn both_doors_refuse_the_same_specs_with_the_same_errors() {
    let server = start(&data_dir("doors"), 1).await;
    let client = reqwest::Client::new();
    let (jobs, validate) = (format!("{}/v1/jobs", server.http), format!("{}/v1/jobs:validate", server.http));
    let couette = |extra: Value| {
        let mut spec = json!({"scene": {"kind": "couette", "particles": 300, "solid_fraction": 0.4, "gap": 0.024,
                                        "wall_spheres_per_side": 8, "shear_rate": 10.0},
                              "run": {"until": {"t_star": 1.0}}});
        for (k, v) in extra.as_object().unwrap() {
            for (field, value) in v.as_object().unwrap() {
                spec[k][field] = value.clone();
            }
        }
        spec
    };
    for (spec, path) in [
        // checks that need the scene's geometry
        (couette(json!({"scene": {"gap": 0.008}})), "scene.gap"),
        (couette(json!({"scene": {"drive": "top", "load": {"force": 1e9}}})), "scene.load.force"),
        // a restart names a finished job of this server, never a file
        (couette(json!({"scene": {"initial": {"kind": "restart", "path": "/etc/passwd"}}})), "scene.initial"),
        (couette(json!({"scene": {"initial": {"kind": "restart", "job": "../x"}}})), "scene.initial"),
    ] {
        let mut answers = Vec::new();
        for door in [&jobs, &validate] {
            let r = client.post(door).json(&spec).send().await.unwrap();
            assert_eq!(r.status(), 422, "{door}: {spec}");
            let body: Value = r.json().await.unwrap();
            assert_eq!(body["errors"][0]["path"], path, "{door}: {body}");
            answers.push(body["errors"].clone());
        }
        assert_eq!(answers[0], answers[1], "the doors disagree on {spec}");
    }
    let valid = couette(json!({}));
    for text in [format!("{valid} }}garbage"), format!("{valid}{valid}")] {
        for door in [&jobs, &validate] {
            let r =
                client.post(door).header("content-type", "application/json").body(text.clone()).send().await.unwrap();
            assert_eq!(r.status(), 400, "{door}: {text}");
        }
    }
    for text in [r#"{"scene": {"kind": "box",}}"#, r#"{"scene": {"kind": "box"},}"#, "[]", "{"] {
        let r = client.post(&jobs).header("content-type", "application/json").body(text).send().await.unwrap();
        assert_eq!(r.status(), 400, "{text}");
        let path = r.json::<Value>().await.unwrap()["path"].as_str().unwrap().to_string();
        assert!(!path.is_empty() && path != "." && !path.contains('?'), "{text}: path {path:?}");
    }
    let list: Value = client.get(&jobs).send().await.unwrap().json().await.unwrap();
    assert!(list["results"].as_array().unwrap().is_empty(), "nothing was queued");
}

/// Operator limits (`serve --max-particles`, `--max-job-seconds`): a spec over them
/// is refused at submit with the limit named; one that names no wall-time limit
/// runs under the server's.
#[tokio::test]
async fn operator_limits_are_named_at_submit_and_applied() {
    let capacity = granflow::spec::Capacity { max_particles: 1000, max_job_seconds: Some(5.0) };
    let server = start_config(&data_dir("limits"), Config { workers: 1, capacity, ..Config::default() }, None).await;
    let client = reqwest::Client::new();
    let jobs = format!("{}/v1/jobs", server.http);
    let mut big = small_box(1.0);
    big["scene"]["particles"] = json!(2000);
    big["run"]["max_wall_seconds"] = json!(60.0);
    let r = client.post(&jobs).json(&big).send().await.unwrap();
    assert_eq!(r.status(), 422);
    let errors = r.json::<Value>().await.unwrap()["errors"].clone();
    let named = |path: &str, limit: &str| {
        errors.as_array().unwrap().iter().any(|e| e["path"] == path && e["allowed"].as_str().unwrap().contains(limit))
    };
    assert!(named("scene.particles", "1000"), "{errors}");
    assert!(named("run.max_wall_seconds", "--max-job-seconds"), "{errors}");
    let job: Value = client.post(&jobs).json(&small_box(1.0)).send().await.unwrap().json().await.unwrap();
    assert_eq!(job["spec"]["run"]["max_wall_seconds"], 5.0, "{job}");
}

/// Only regular files a job wrote are served: a link placed among its results is
/// not followed.
#[tokio::test]
async fn a_link_among_the_results_is_not_served() {
    let data = data_dir("links");
    let server = start(&data, 1).await;
    let client = reqwest::Client::new();
    let job: Value = client
        .post(format!("{}/v1/jobs", server.http))
        .json(&small_box(1.0))
        .send()
        .await
        .unwrap()
        .json()
        .await
        .unwrap();
    let id = job["id"].as_str().unwrap();
    let url = format!("{}/v1/jobs/{id}", server.http);
    wait_for(&client, &url, |s| s == "succeeded").await;
    let dir = data.join("jobs").join(id);
    std::os::unix::fs::symlink(dir.join("energy.csv"), dir.join("link.csv")).unwrap();
    assert_eq!(client.get(format!("{url}/results/energy.csv")).send().await.unwrap().status(), 200);
    assert_eq!(client.get(format!("{url}/results/link.csv")).send().await.unwrap().status(), 404);
    let files: Value = client.get(format!("{url}/files")).send().await.unwrap().json().await.unwrap();
    assert!(files["files"].as_array().unwrap().iter().all(|f| f["name"] != "link.csv"), "the link is not listed");
}

/// The queue's bound counts the jobs waiting: cancelling queued jobs frees their
/// places at once (submits got 429 until a worker had drained them).
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn cancelled_jobs_free_their_places_in_the_queue() {
    let config = Config { workers: 1, queue: 2, ..Config::default() };
    let server = start_config(&data_dir("queue"), config, None).await;
    let client = reqwest::Client::new();
    let jobs = format!("{}/v1/jobs", server.http);
    let submit = || client.post(&jobs).json(&small_box(1e6)).send();
    let running: Value = submit().await.unwrap().json().await.unwrap();
    wait_for(&client, &format!("{jobs}/{}", running["id"].as_str().unwrap()), |s| s == "running").await;
    let mut waiting = Vec::new();
    for _ in 0..2 {
        let r = submit().await.unwrap();
        assert_eq!(r.status(), 202);
        waiting.push(r.json::<Value>().await.unwrap()["id"].as_str().unwrap().to_string());
    }
    assert_eq!(submit().await.unwrap().status(), 429);
    for id in &waiting {
        assert_eq!(client.post(format!("{jobs}/{id}/cancel")).send().await.unwrap().status(), 202);
    }
    assert_eq!(submit().await.unwrap().status(), 202, "the cancelled jobs' places are free");
    client.post(format!("{jobs}/{}/cancel", running["id"].as_str().unwrap())).send().await.unwrap();
}

/// A result folder that cannot be written (here a file where it should be; a full
/// disk takes the same path) fails that job with `store` and the path, its stream
/// ends, and the server goes on with the next job.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_result_write_that_fails_fails_its_job_and_the_server_goes_on() {
    let data = data_dir("unwritable");
    let server = start(&data, 1).await;
    let client = reqwest::Client::new();
    let jobs = format!("{}/v1/jobs", server.http);
    let submit = |spec: Value| {
        let request = client.post(&jobs).json(&spec);
        async move { request.send().await.unwrap().json::<Value>().await.unwrap()["id"].as_str().unwrap().to_string() }
    };
    // the one worker is busy while the second job's folder is blocked
    let long = submit(small_box(1e6)).await;
    wait_for(&client, &format!("{jobs}/{long}"), |s| s == "running").await;
    let blocked = submit(small_box(1.0)).await;
    std::fs::create_dir_all(data.join("jobs")).unwrap();
    std::fs::write(data.join("jobs").join(&blocked), b"not a folder").unwrap();
    client.post(format!("{jobs}/{long}/cancel")).send().await.unwrap();
    let job = wait_for(&client, &format!("{jobs}/{blocked}"), |s| s == "failed" || s == "succeeded").await;
    assert_eq!(job["status"], "failed", "{job}");
    assert_eq!(job["error"]["code"], "store", "{job}");
    assert!(job["error"]["message"].as_str().unwrap().contains(&blocked), "{job}");
    let events = client.get(format!("{jobs}/{blocked}/events")).send().await.unwrap().text().await.unwrap();
    assert!(events.contains("event: done"), "{events}");
    let next = submit(small_box(1.0)).await;
    let job = wait_for(&client, &format!("{jobs}/{next}"), |s| s == "failed" || s == "succeeded").await;
    assert_eq!(job["status"], "succeeded", "{job}");
}

/// `/v1/openapi.json` documents every route of `service/http.rs` with its methods,
/// and every documented operation reaches a handler (an answer of ours, never the
/// router's bare 404 or 405).
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn the_openapi_document_covers_every_route() {
    let server = start(&data_dir("openapi"), 1).await;
    let client = reqwest::Client::new();
    let r = client.get(format!("{}/v1/openapi.json", server.http)).send().await.unwrap();
    assert_eq!(r.status(), 200);
    let doc: Value = r.json().await.unwrap();
    assert_eq!(doc["openapi"], "3.1.0");
    let paths = doc["paths"].as_object().unwrap();
    let source = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/src/service/http.rs")).unwrap();
    let mut routes = 0;
    for line in source.lines().filter(|l| l.contains(".route(\"")) {
        let path = line.split('"').nth(1).unwrap();
        let documented = paths.get(path).unwrap_or_else(|| panic!("{path} is not in openapi.json"));
        for method in ["get", "post", "delete"] {
            if line.contains(&format!("{method}(")) {
                assert!(documented.get(method).is_some(), "{method} {path} is not in openapi.json");
                routes += 1;
            }
        }
    }
    assert!(routes >= 11, "{routes} routes read from http.rs");
    for (path, operations) in paths {
        let url = format!("{}{}", server.http, path.replace("{id}", "job-nope").replace("{file}", "x.csv"));
        for (method, _) in operations.as_object().unwrap() {
            let request = match method.as_str() {
                "get" => client.get(&url),
                "post" => client.post(&url).header("content-type", "application/json").body("{}"),
                "delete" => client.delete(&url),
                other => panic!("{other} {path}"),
            };
            let r = request.send().await.unwrap();
            let status = r.status().as_u16();
            assert_ne!(status, 405, "{method} {path}");
            if status == 404 {
                let body: Value = r.json().await.unwrap_or(Value::Null);
                assert_eq!(body["error"], "not_found", "{method} {path} did not reach a handler");
            }
        }
    }
    // the list's status filter names a status it does not know
    let r = client.get(format!("{}/v1/jobs?status=running,bogus", server.http)).send().await.unwrap();
    assert_eq!(r.status(), 422);
    let body: Value = r.json().await.unwrap();
    assert_eq!(
        (body["errors"][0]["path"].as_str(), body["errors"][0]["value"].as_str()),
        (Some("status"), Some("bogus"))
    );
}
