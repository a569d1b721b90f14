//! No request kills the server: thousands of generated requests, of every shape, on
//! every operation of the OpenAPI document and on every gRPC method, against the real
//! `granflow serve` process. None is answered with a server error, the process is
//! alive after each batch, and its resident memory stays bounded.

use std::process::Child;
use std::time::{Duration, Instant};

mod common;

use granflow::service::grpc::proto::{self, simulations_client::SimulationsClient};
use proptest::prelude::*;
use proptest::strategy::ValueTree;
use proptest::test_runner::{Config, RngSeed, TestRunner};
use serde_json::{json, Value};
use tonic::Code;

/// Requests between two checks of the process.
const BATCH: usize = 250;
/// HTTP requests in all, and gRPC calls.
const HTTP_REQUESTS: usize = 6000;
const GRPC_CALLS: usize = 2000;
/// The resident memory the server may reach (it starts near 20 MB; a request that
/// could make it hold a large answer, as 10,000 table columns once did, goes far over).
const RSS_BOUND_BYTES: u64 = 128 << 20;

struct Server {
    child: Child,
    http: String,
    grpc: String,
    /// the largest resident memory seen, KiB
    peak_rss_kib: u64,
}

impl Drop for Server {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

impl Server {
    fn start(data: &std::path::Path) -> Server {
        let served = common::process::serve("127.0.0.1", |c| {
            c.args(["--workers", "1", "--data"]).arg(data).env_remove("GRANFLOW_TOKEN");
        });
        Server { http: served.http, grpc: served.grpc, child: served.child, peak_rss_kib: 0 }
    }

    /// Alive, answering /healthz, and under the memory bound.
    async fn check(&mut self, client: &reqwest::Client, after: usize) {
        assert!(self.child.try_wait().unwrap().is_none(), "the server died within {after} requests");
        let health = client.get(format!("{}/healthz", self.http)).send().await.expect("healthz");
        assert_eq!(health.status().as_u16(), 200, "after {after} requests");
        let status = std::fs::read_to_string(format!("/proc/{}/status", self.child.id())).unwrap_or_default();
        let rss_kib: u64 = status
            .lines()
            .find_map(|l| l.strip_prefix("VmRSS:"))
            .and_then(|v| v.split_whitespace().next()?.parse().ok())
            .unwrap_or(0);
        assert!(rss_kib > 0, "no VmRSS in /proc/{}/status", self.child.id());
        assert!(rss_kib * 1024 < RSS_BOUND_BYTES, "resident memory {} MiB after {after} requests", rss_kib / 1024);
        self.peak_rss_kib = self.peak_rss_kib.max(rss_kib);
    }
}

/// A job spec small enough to finish in a moment.
fn small_job() -> Value {
    json!({"scene": {"kind": "box", "particles": 200, "solid_fraction": 0.2},
           "run": {"until": {"collisions_per_particle": 2}}})
}

/// A dotted path of `n` segments.
fn dotted(n: usize) -> String {
    vec!["a"; n].join(".")
}

/// Names and strings that have hurt servers: empty, traversal, encodings, huge.
fn word(ids: &'static [&'static str]) -> impl Strategy<Value = String> {
    prop_oneof![
        prop::sample::select(ids).prop_map(str::to_string),
        prop::sample::select(vec![
            "",
            "job-99999999",
            "sweep-99999999",
            "..",
            "../../etc/passwd",
            "%2e%2e%2f",
            "%00",
            "%ff%fe",
            "💥",
            "summary.json",
            "spec.json",
            "stress.csv",
            ".tmp",
            "a/b",
            " ",
            "null",
            "-1",
        ])
        .prop_map(str::to_string),
        "[a-z0-9._%-]{0,40}",
        (1usize..16_000).prop_map(|n| "x".repeat(n)),
    ]
}

/// Query values: numbers out of every range, words, and long column lists.
fn query_value() -> impl Strategy<Value = String> {
    prop_oneof![
        prop::sample::select(vec![
            "0",
            "-1",
            "1",
            "50",
            "1000",
            "4294967296",
            "18446744073709551616",
            "1e999",
            "NaN",
            "csv",
            "json",
            "xml",
            "queued,running",
            "succeeded",
            "bogus",
            "q6.final,stress.top.mean",
            "",
        ])
        .prop_map(str::to_string),
        (1usize..12_000).prop_map(|n| vec!["a"; n].join(",")),
        (1usize..5_000).prop_map(|n| format!("{}.final", dotted(n))),
        "[ -~]{0,60}",
    ]
}

/// A JSON value of any shape, nested a few levels.
fn any_json() -> impl Strategy<Value = Value> {
    let leaf = prop_oneof![
        Just(Value::Null),
        any::<bool>().prop_map(Value::from),
        any::<i64>().prop_map(Value::from),
        any::<f64>().prop_filter("JSON numbers are finite", |x| x.is_finite()).prop_map(Value::from),
        "[ -~]{0,20}".prop_map(Value::from),
    ];
    leaf.prop_recursive(4, 64, 8, |inner| {
        prop_oneof![
            prop::collection::vec(inner.clone(), 0..8).prop_map(Value::from),
            prop::collection::btree_map("[a-z_.]{0,12}", inner, 0..8)
                .prop_map(|m| Value::Object(m.into_iter().collect())),
        ]
    })
}

/// Axes of a sweep: long paths, many axes, huge counts.
fn axes() -> impl Strategy<Value = Value> {
    let axis = prop_oneof![
        prop::collection::vec(any_json(), 0..6).prop_map(Value::from),
        (any::<u64>(), any::<f64>(), any::<f64>()).prop_map(|(n, a, b)| json!({"range": [a, b], "points": n})),
        any::<u64>().prop_map(|n| json!({"count": n})),
        (1usize..50_000).prop_map(|n| json!(vec![1; n])),
        any_json(),
    ];
    let path = prop_oneof![
        prop::sample::select(vec!["run.seed", "scene.solid_fraction", "scene.particles", "material.friction"])
            .prop_map(str::to_string),
        (1usize..12_000).prop_map(dotted),
        "[a-z_.]{0,30}",
    ];
    prop::collection::btree_map(path, axis, 0..6).prop_map(|m| Value::Object(m.into_iter().collect()))
}

/// A request body: a job spec with one part replaced, a sweep, any JSON, or bytes.
fn body() -> impl Strategy<Value = Vec<u8>> {
    prop_oneof![
        (prop::sample::select(vec!["scene", "material", "run", "observe", "name"]), any_json()).prop_map(|(k, v)| {
            let mut spec = small_job();
            spec[k] = v;
            spec.to_string().into_bytes()
        }),
        (any_json(), axes()).prop_map(|(base, axes)| {
            let base = if base.is_object() { base } else { small_job() };
            json!({"base": base, "axes": axes}).to_string().into_bytes()
        }),
        any_json().prop_map(|v| v.to_string().into_bytes()),
        prop::collection::vec(any::<u8>(), 0..200),
        (1usize..100_000).prop_map(|n| format!("{}{}", "[".repeat(n), "]".repeat(n)).into_bytes()),
        (1usize..3_000_000).prop_map(|n| vec![b' '; n]),
    ]
}

/// One operation of the OpenAPI document: its method, its path template, and the
/// names of its query and header parameters.
struct Operation {
    method: reqwest::Method,
    path: String,
    query: Vec<String>,
    headers: Vec<String>,
}

fn operations() -> Vec<Operation> {
    let doc: Value = serde_json::from_str(include_str!("../src/service/openapi.json")).unwrap();
    let mut ops = Vec::new();
    for (path, item) in doc["paths"].as_object().unwrap() {
        for (method, op) in item.as_object().unwrap() {
            let params = op["parameters"].as_array().cloned().unwrap_or_default();
            let named = |place: &str| -> Vec<String> {
                params
                    .iter()
                    .filter(|p| p["in"] == place)
                    .filter_map(|p| p["name"].as_str().map(str::to_string))
                    .collect()
            };
            ops.push(Operation {
                method: method.to_uppercase().parse().unwrap(),
                path: path.clone(),
                query: named("query"),
                headers: named("header"),
            });
        }
    }
    ops
}

/// `value` drawn from `strategy` with the runner's seeded generator.
fn draw<S: Strategy>(runner: &mut TestRunner, strategy: &S) -> S::Value {
    strategy.new_tree(runner).expect("a value").current()
}

#[test]
fn no_request_kills_the_server_or_answers_a_server_error() {
    let runtime = tokio::runtime::Builder::new_multi_thread().worker_threads(2).enable_all().build().unwrap();
    let data = std::env::temp_dir().join(format!("granflow-property-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&data);
    let mut server = Server::start(&data);
    // a fresh connection for each request: a server that closes a connection after
    // refusing a body must not fail the next request that a pool would send on it
    let client = reqwest::Client::builder().timeout(Duration::from_secs(20)).pool_max_idle_per_host(0).build().unwrap();
    runtime.block_on(async {
        // a finished job and a sweep, so that real ids reach the routes that need them
        let start = Instant::now();
        while client.get(format!("{}/healthz", server.http)).send().await.is_err() {
            assert!(start.elapsed() < Duration::from_secs(20), "server did not come up");
            tokio::time::sleep(Duration::from_millis(50)).await;
        }
        let job: Value = client
            .post(format!("{}/v1/jobs", server.http))
            .json(&small_job())
            .send()
            .await
            .unwrap()
            .json()
            .await
            .unwrap();
        assert_eq!(job["id"], "job-00000001", "{job}");
        let sweep = json!({"base": small_job(), "axes": {"run.seed": [1, 2]}});
        let sweep: Value =
            client.post(format!("{}/v1/sweeps", server.http)).json(&sweep).send().await.unwrap().json().await.unwrap();
        assert_eq!(sweep["id"], "sweep-00000001", "{sweep}");
        while client
            .get(format!("{}/v1/sweeps/sweep-00000001", server.http))
            .send()
            .await
            .unwrap()
            .json::<Value>()
            .await
            .unwrap()["finished"]
            != true
        {
            assert!(start.elapsed() < Duration::from_secs(60), "the first jobs did not finish");
            tokio::time::sleep(Duration::from_millis(100)).await;
        }
    });
    const IDS: &[&str] = &["job-00000001", "job-00000002", "sweep-00000001", "summary.json", "final_state.xyz"];
    let config = Config { rng_seed: RngSeed::Fixed(25), failure_persistence: None, ..Config::default() };
    let mut runner = TestRunner::new(config);
    let ops = operations();
    assert!(ops.len() >= 20, "{} operations in the OpenAPI document", ops.len());
    let (words, queries, bodies) = (word(IDS), query_value(), body());
    let mut answered = std::collections::BTreeMap::<u16, usize>::new();
    runtime.block_on(async {
        for n in 0..HTTP_REQUESTS {
            if n > 0 && n % BATCH == 0 {
                server.check(&client, n).await;
            }
            let op = &ops[n % ops.len()];
            let mut path = op.path.clone();
            for param in ["{id}", "{file}"] {
                if path.contains(param) {
                    let w = draw(&mut runner, &words);
                    path = path.replace(param, &w);
                }
            }
            let mut url = reqwest::Url::parse(&format!("{}{}", server.http, path))
                .unwrap_or_else(|_| reqwest::Url::parse(&format!("{}/v1/jobs", server.http)).unwrap());
            for name in &op.query {
                if draw(&mut runner, &any::<bool>()) {
                    let v = draw(&mut runner, &queries);
                    url.query_pairs_mut().append_pair(name, &v);
                }
            }
            // the client refuses a URI over 64 KiB: such a query is left off
            if url.as_str().len() > 60_000 {
                url.set_query(None);
            }
            let shown: String = url.as_str().chars().take(300).collect();
            let mut request = client.request(op.method.clone(), url.clone());
            for name in &op.headers {
                let v = draw(&mut runner, &words);
                if let Ok(v) = reqwest::header::HeaderValue::from_str(&v) {
                    request = request.header(name.as_str(), v);
                }
            }
            let mut body_bytes = 0;
            if op.method == reqwest::Method::POST {
                let content_type = draw(&mut runner, &prop::sample::select(vec!["application/json", "text/plain", ""]));
                let body = draw(&mut runner, &bodies);
                body_bytes = body.len();
                request = request.header("content-type", content_type).body(body);
            }
            let answer = match request.send().await {
                Ok(answer) => answer,
                // a body the route does not read (over the 1 MiB limit, or sent to a
                // route that takes none) may be answered before it is all sent, and
                // the connection closed under the sender: the server must still be
                // up and healthy, and it may not happen to a request without a body
                Err(_) if body_bytes > 0 => {
                    server.check(&client, n).await;
                    *answered.entry(0).or_default() += 1;
                    continue;
                }
                Err(e) => panic!("{} {shown}: {e:?}", op.method),
            };
            let status = answer.status().as_u16();
            assert!(status < 500, "{} {shown} answered {status}: {:?}", op.method, answer.text().await);
            *answered.entry(status).or_default() += 1;
            // an accepted job or sweep is canceled, so that the one worker stays free
            if status == 202 && op.method == reqwest::Method::POST && !path.contains("cancel") {
                if let Some(location) = answer.headers().get("location").and_then(|l| l.to_str().ok()) {
                    let _ = client.post(format!("{}{location}/cancel", server.http)).send().await;
                }
            }
        }
        server.check(&client, HTTP_REQUESTS).await;
    });
    eprintln!("HTTP answers by status (0: closed under the sender): {answered:?}");
    let closed = answered.get(&0).copied().unwrap_or(0);
    assert!(closed * 10 <= HTTP_REQUESTS, "{closed} of {HTTP_REQUESTS} connections closed under the sender");
    // the generator reaches both sides: refusals of several kinds, and successes
    assert!(answered.keys().filter(|s| (400..500).contains(*s)).count() >= 4, "{answered:?}");
    assert!(answered.keys().any(|s| *s < 300), "{answered:?}");

    let grpc_words = word(IDS);
    let mut codes = std::collections::BTreeMap::<String, usize>::new();
    runtime.block_on(async {
        let mut grpc = SimulationsClient::connect(server.grpc.clone()).await.unwrap();
        for n in 0..GRPC_CALLS {
            let id = draw(&mut runner, &grpc_words);
            let text = String::from_utf8_lossy(&draw(&mut runner, &bodies)).into_owned();
            let timeout = Duration::from_secs(20);
            let code = match n % 9 {
                0 => {
                    grpc.submit_job(proto::SubmitJobRequest { spec_json: text, idempotency_key: id }).await.map(|_| ())
                }
                1 => grpc.submit_sweep(proto::SubmitSweepRequest { sweep_json: text }).await.map(|_| ()),
                2 => {
                    let columns = draw(&mut runner, &queries).split(',').map(str::to_string).collect();
                    grpc.get_sweep_table(proto::GetSweepTableRequest { id, columns }).await.map(|_| ())
                }
                3 => grpc.get_job(proto::GetJobRequest { id }).await.map(|_| ()),
                4 => {
                    let limit = draw(&mut runner, &any::<u32>());
                    grpc.list_jobs(proto::ListJobsRequest { statuses: vec![], limit, after: id }).await.map(|_| ())
                }
                5 => grpc.cancel_job(proto::CancelJobRequest { id }).await.map(|_| ()),
                6 => grpc.get_result(proto::GetResultRequest { id: "job-00000001".into(), file: id }).await.map(|_| ()),
                7 => grpc.list_result_files(proto::GetJobRequest { id }).await.map(|_| ()),
                _ => match tokio::time::timeout(timeout, grpc.watch_job(proto::WatchJobRequest { id, after_seq: 0 }))
                    .await
                {
                    Ok(r) => r.map(|_| ()),
                    Err(_) => Ok(()),
                },
            };
            let code = code.err().map_or(Code::Ok, |s| s.code());
            assert!(
                !matches!(code, Code::Internal | Code::Unknown | Code::Unavailable | Code::DataLoss),
                "call {n} ({}) answered {code:?}",
                n % 9
            );
            // accepted work is canceled at once
            if n % 9 < 2 && code == Code::Ok {
                let active = proto::ListJobsRequest { statuses: vec![], limit: 50, after: String::new() };
                for job in grpc.list_jobs(active).await.map(|r| r.into_inner().jobs).unwrap_or_default() {
                    let _ = grpc.cancel_job(proto::CancelJobRequest { id: job.id }).await;
                }
            }
            *codes.entry(format!("{code:?}")).or_default() += 1;
            if (n + 1) % BATCH == 0 {
                server.check(&client, HTTP_REQUESTS + n + 1).await;
            }
        }
    });
    eprintln!("gRPC answers by code: {codes:?}; the server's peak resident memory {} MiB", server.peak_rss_kib / 1024);
    assert!(codes.len() >= 3, "{codes:?}");
    drop(server);
    let _ = std::fs::remove_dir_all(&data);
}
