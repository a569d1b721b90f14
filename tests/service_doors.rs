//! Both doors against generated bad input: a valid spec with one field replaced by
//! a value of any kind (a wrong type, out of range, huge, negative, nested) goes to
//! HTTP `:validate`, HTTP `POST /v1/jobs` and gRPC `SubmitJob`. None answers with a
//! server error, all three agree on accepting or refusing it, and a refusal names
//! the same fields on both doors. What is accepted is canceled at once. Sweeps and
//! their tables the same way: long axis paths, many axes and columns, huge counts.

mod common;

use granflow::service::grpc::proto::{self, simulations_client::SimulationsClient};
use granflow::service::Config;
use proptest::prelude::*;
use proptest::test_runner::{Config as ProptestConfig, RngSeed, TestRunner};
use serde_json::{json, Value};
use tonic::Code;

/// The fields a mutation replaces.
const FIELDS: [&str; 16] = [
    "/scene/kind",
    "/scene/particles",
    "/scene/solid_fraction",
    "/scene/gap",
    "/scene/wall_spheres_per_side",
    "/scene/shear_rate",
    "/scene/initial",
    "/material/restitution",
    "/material/friction",
    "/material/tc",
    "/run/until",
    "/run/seed",
    "/observe/stress_bin_t_star",
    "/observe/q6",
    "/observe/profiles/bins",
    "/name",
];

/// A value of any JSON kind, the troublesome ones among them.
fn value() -> impl Strategy<Value = Value> {
    prop_oneof![
        Just(json!(null)),
        Just(json!(-1)),
        Just(json!(0)),
        Just(json!(1e308)),
        Just(json!(-1e-308)),
        Just(json!(u64::MAX)),
        Just(json!(4294967295u64)),
        Just(json!("")),
        Just(json!("couette")),
        Just(json!("../x")),
        Just(json!([])),
        Just(json!([1, 2, 3])),
        Just(json!({})),
        Just(json!({"t_star": -1})),
        Just(json!({"kind": "restart", "path": "/etc/passwd"})),
        Just(json!({"model": "constant", "e0": 2})),
        (-1e3..1e3f64).prop_map(|x| json!(x)),
        "[a-z_]{0,12}".prop_map(|s| json!(s)),
    ]
}

/// The base: a small Couette cell that validates.
fn base() -> Value {
    json!({"scene": {"kind": "couette", "particles": 300, "solid_fraction": 0.4, "gap": 0.024,
                     "wall_spheres_per_side": 8, "shear_rate": 10.0},
           "run": {"until": {"t_star": 1.0}}})
}

/// Sets the field at a JSON pointer, making the objects on the way.
fn set(spec: &mut Value, pointer: &str, value: Value) {
    let parts: Vec<&str> = pointer[1..].split('/').collect();
    let (last, path) = parts.split_last().unwrap();
    let mut at = spec;
    for part in path {
        if !at[*part].is_object() {
            at[*part] = json!({});
        }
        at = &mut at[*part];
    }
    at[*last] = value;
}

/// The error paths of an HTTP error body (`path` of a parse error, each `errors[].path`).
fn http_paths(body: &Value) -> Vec<String> {
    match body["errors"].as_array() {
        Some(errors) => errors.iter().filter_map(|e| e["path"].as_str().map(String::from)).collect(),
        None => body["path"].as_str().map(String::from).into_iter().collect(),
    }
}

#[test]
fn both_doors_agree_on_generated_bad_input() {
    let runtime = tokio::runtime::Builder::new_multi_thread().worker_threads(2).enable_all().build().unwrap();
    let data = common::server::data_dir("doors", "jobs");
    let server = runtime.block_on(common::server::start(&data, Config { workers: 1, ..Config::default() }, None));
    let (http_base, grpc_addr, service) = (server.http, server.grpc, server.service);
    let http = reqwest::Client::new();
    let grpc = runtime.block_on(SimulationsClient::connect(grpc_addr)).unwrap();
    let config = ProptestConfig {
        cases: 96,
        rng_seed: RngSeed::Fixed(17),
        failure_persistence: None,
        ..ProptestConfig::default()
    };
    let mut runner = TestRunner::new(config);
    let refused = std::cell::Cell::new(0);
    let result = runner.run(&(prop::sample::select(FIELDS.to_vec()), value()), |(field, value)| {
        let mut spec = base();
        set(&mut spec, field, value);
        let text = spec.to_string();
        runtime.block_on(async {
            let mut answers = Vec::new();
            for door in ["/v1/jobs:validate", "/v1/jobs"] {
                let r = http
                    .post(format!("{http_base}{door}"))
                    .header("content-type", "application/json")
                    .body(text.clone())
                    .send()
                    .await
                    .unwrap();
                let status = r.status().as_u16();
                prop_assert!(status < 500, "{door} answered {status} to {text}");
                let body: Value = r.json().await.unwrap_or(Value::Null);
                if let Some(id) = body["id"].as_str() {
                    service.cancel(id).unwrap();
                }
                answers.push((status < 300, http_paths(&body)));
            }
            let request = proto::SubmitJobRequest { spec_json: text.clone(), ..Default::default() };
            let grpc_answer = match grpc.clone().submit_job(request).await {
                Ok(job) => {
                    service.cancel(&job.into_inner().id).unwrap();
                    true
                }
                Err(e) => {
                    prop_assert_eq!(e.code(), Code::InvalidArgument, "gRPC: {:?} for {}", e, text);
                    let named = answers[1].1.iter().all(|path| e.message().contains(path.as_str()));
                    prop_assert!(named, "gRPC's {} names not all of {:?}", e.message(), answers[1].1);
                    false
                }
            };
            prop_assert_eq!(&answers[0], &answers[1], "validate and submit disagree on {}", text);
            prop_assert_eq!(answers[1].0, grpc_answer, "HTTP and gRPC disagree on {}", text);
            if !answers[1].0 {
                refused.set(refused.get() + 1);
            }
            Ok(())
        })
    });
    result.expect("property");
    // the generator makes mostly bad specs: the property was tested on refusals
    let refused = refused.get();
    eprintln!("{refused} of 96 generated specs refused, the rest accepted by all three");
    assert!(refused >= 48, "only {refused} of 96 generated specs were refused");
    runtime.block_on(async { drop(grpc) });
    let _ = std::fs::remove_dir_all(&data);
}

/// An axis's path: a field of the spec, a made-up one, or very long.
fn axis_path() -> impl Strategy<Value = String> {
    prop_oneof![
        prop::sample::select(vec!["run.seed", "scene.shear_rate", "material.friction", "scene.particles", "name"])
            .prop_map(str::to_string),
        "[a-z_.]{0,24}",
        (1usize..12_000).prop_map(|n| vec!["a"; n].join(".")),
        (1usize..40).prop_map(|n| format!("observe.{}", "x.".repeat(n))),
    ]
}

/// An axis's values: a list (long ones too), a range or a count of any size, or
/// another value.
fn axis_values() -> impl Strategy<Value = Value> {
    prop_oneof![
        prop::collection::vec(value(), 0..4).prop_map(Value::from),
        (1usize..5_000).prop_map(|n| json!((0..n).map(|k| k as f64).collect::<Vec<_>>())),
        (0u64..u64::MAX).prop_map(|n| json!({"count": n})),
        (value(), value(), 0u64..100_000).prop_map(|(a, b, n)| json!({"range": [a, b], "points": n})),
        (1u64..3).prop_map(|n| json!({"count": n})),
        value(),
    ]
}

/// Columns of a sweep's table: the usual, made-up, long, many.
fn table_columns() -> impl Strategy<Value = Vec<String>> {
    let column = prop_oneof![
        prop::sample::select(vec!["q6.final", "stress.top.mean", "wall_seconds", "spec.run.seed"])
            .prop_map(str::to_string),
        "[a-z_.]{0,24}",
        (1usize..3_000).prop_map(|n| vec!["a"; n].join(".")),
    ];
    prop_oneof![prop::collection::vec(column, 0..6), (1usize..5_000).prop_map(|n| vec!["q6.final".to_string(); n]),]
}

/// Sweeps and their tables through both doors: a sweep with generated axes goes to
/// HTTP `POST /v1/sweeps` and gRPC `SubmitSweep`, generated columns to the table of
/// a real sweep on both; no server error, the doors agree on accepting or refusing,
/// and a refusal names the same fields.
#[test]
fn both_doors_agree_on_generated_sweeps_and_tables() {
    let runtime = tokio::runtime::Builder::new_multi_thread().worker_threads(2).enable_all().build().unwrap();
    let data = common::server::data_dir("doors", "sweeps");
    // no workers: accepted sweeps wait, and are canceled
    let server = runtime.block_on(common::server::start(&data, Config { workers: 0, ..Config::default() }, None));
    let (http_base, grpc_addr, service) = (server.http, server.grpc, server.service);
    let table_of = service.submit_sweep(&json!({"base": base(), "axes": {"run.seed": [1, 2]}}).to_string()).unwrap().id;
    let http = reqwest::Client::new();
    let grpc = runtime.block_on(SimulationsClient::connect(grpc_addr)).unwrap();
    let config = ProptestConfig {
        cases: 64,
        rng_seed: RngSeed::Fixed(25),
        failure_persistence: None,
        ..ProptestConfig::default()
    };
    let axes = prop::collection::vec((axis_path(), axis_values()), 0..4);
    let (refused, tables_refused) = (std::cell::Cell::new(0), std::cell::Cell::new(0));
    let mut runner = TestRunner::new(config);
    let result = runner.run(&(axes, table_columns()), |(axes, columns)| {
        let axes: serde_json::Map<String, Value> = axes.into_iter().collect();
        let text = json!({"base": base(), "axes": axes}).to_string();
        runtime.block_on(async {
            let r = http.post(format!("{http_base}/v1/sweeps")).body(text.clone()).send().await.unwrap();
            let status = r.status().as_u16();
            prop_assert!(status < 500, "POST /v1/sweeps answered {status} to {:.300}", text);
            let body: Value = r.json().await.unwrap_or(Value::Null);
            let refused_paths = http_paths(&body);
            if let Some(id) = body["id"].as_str() {
                service.cancel_sweep(id).unwrap();
            }
            let request = proto::SubmitSweepRequest { sweep_json: text.clone() };
            match grpc.clone().submit_sweep(request).await {
                Ok(sweep) => {
                    service.cancel_sweep(&sweep.into_inner().id).unwrap();
                    prop_assert!(status < 300, "gRPC accepted what HTTP refused ({status}): {:.300}", text);
                }
                Err(e) => {
                    prop_assert!(status >= 400, "HTTP accepted what gRPC refused ({:?}): {:.300}", e, text);
                    prop_assert!(
                        matches!(e.code(), Code::InvalidArgument | Code::OutOfRange | Code::ResourceExhausted),
                        "gRPC: {:?} {:.300} (HTTP {status}) for {:.300}",
                        e.code(),
                        e.message(),
                        text
                    );
                    // every field, or as many as a status message holds
                    let shortened = e.message().contains("more (HTTP's answer lists every one)");
                    let named = refused_paths.iter().all(|path| e.message().contains(path.as_str())) || shortened;
                    prop_assert!(named, "gRPC's {:.300} names not all of {:?}", e.message(), refused_paths);
                    refused.set(refused.get() + 1);
                }
            }
            // the same columns through both doors' tables
            let query = [("columns", columns.join(","))];
            let r = http.get(format!("{http_base}/v1/sweeps/{table_of}/table")).query(&query).send().await.unwrap();
            let status = r.status().as_u16();
            prop_assert!(status < 500, "the table answered {status} to {} columns", columns.len());
            let body: Value = r.json().await.unwrap_or(Value::Null);
            let request = proto::GetSweepTableRequest { id: table_of.clone(), columns: columns.clone() };
            match grpc.clone().get_sweep_table(request).await {
                Ok(_) => prop_assert!(status < 300, "gRPC's table took what HTTP's refused ({status}): {:?}", body),
                Err(e) => {
                    prop_assert!(status >= 400, "HTTP's table took what gRPC's refused: {:?}", e);
                    prop_assert_eq!(e.code(), Code::InvalidArgument);
                    let named = http_paths(&body).iter().all(|path| e.message().contains(path.as_str()));
                    prop_assert!(named, "gRPC's {:.300} names not all of {:?}", e.message(), body);
                    tables_refused.set(tables_refused.get() + 1);
                }
            }
            Ok(())
        })
    });
    result.expect("property");
    let (refused, tables_refused) = (refused.get(), tables_refused.get());
    eprintln!("{refused} of 64 generated sweeps refused, {tables_refused} of 64 column lists");
    assert!((16..64).contains(&refused), "{refused} of 64 sweeps refused: the generator should reach both sides");
    assert!(tables_refused >= 8, "{tables_refused} of 64 column lists refused");
    runtime.block_on(async { drop(grpc) });
    let _ = std::fs::remove_dir_all(&data);
}
