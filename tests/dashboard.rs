//! The dashboard in a real headless browser (Chromium driven by playwright-core, see
//! tests/e2e): the page loads from the binary's embedded assets, shows the server's
//! validation error next to its field, plots a job's live stream to the end, and
//! runs a sweep into its table and heat map.
//! `.ci/run` installs Chromium and playwright-core and sets GRANFLOW_E2E=1, which
//! makes a missing browser a failure; elsewhere the test says it skipped.

mod common;

use std::path::{Path, PathBuf};
use std::sync::Arc;

use granflow::service::{Config, Service};
use serde_json::Value;

fn browser_ready(e2e: &Path) -> Result<(), String> {
    let chromium = std::env::var("CHROMIUM").unwrap_or_else(|_| "/usr/bin/chromium".into());
    if !Path::new(&chromium).is_file() {
        return Err(format!("no Chromium at {chromium}"));
    }
    if !e2e.join("node_modules/playwright-core").is_dir() {
        return Err(format!("no playwright-core: run `npm ci` in {}", e2e.display()));
    }
    Ok(())
}

/// Runs a browser script of tests/e2e on the page at `url` and returns what it saw
/// (its JSON), after checking it neither failed nor met a page error; its
/// screenshot stays out of git, under target/.
async fn browse(e2e: &Path, script: &str, url: &str, screenshot: &str) -> Value {
    let shot = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join(screenshot);
    let output = tokio::process::Command::new("node")
        .arg(e2e.join(script))
        .arg(url)
        .arg(&shot)
        .output()
        .await
        .expect("node runs");
    let stdout = String::from_utf8_lossy(&output.stdout);
    let seen: Value = serde_json::from_str(stdout.trim()).unwrap_or_else(|_| {
        panic!("browser script: {stdout}\n{}", String::from_utf8_lossy(&output.stderr));
    });
    eprintln!("browser saw: {seen}\nscreenshot: {}", shot.display());
    assert!(seen.get("failure").is_none(), "{seen}");
    assert_eq!(seen["page_errors"], serde_json::json!([]), "the page logged errors");
    seen
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn dashboard_submits_a_job_and_plots_its_stream() {
    let e2e = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/e2e");
    if let Err(why) = browser_ready(&e2e) {
        assert!(std::env::var("GRANFLOW_E2E").is_err(), "GRANFLOW_E2E is set but {why}");
        eprintln!("SKIPPED dashboard end-to-end test: {why}");
        return;
    }
    let data = common::server::data_dir("e2e", "stream");
    let server = common::server::start(&data, Config { workers: 1, ..Config::default() }, None).await;
    let url = format!("{}/", server.http);

    let seen = browse(&e2e, "dashboard.mjs", &url, "dashboard.png").await;
    let field_error = seen["field_error"].as_str().unwrap();
    assert!(field_error.contains("0.9") && field_error.contains("allowed"), "{field_error}");
    assert_eq!(seen["status"], "succeeded");
    // t* = 50 in bins of 5e-4: every sample of the stream reached the plot, in order
    assert_eq!(seen["stress_points"], 100_000);
    assert_eq!(seen["shown_count"], 100_000);
    assert_eq!(seen["stress_finite"], true);
    assert_eq!(seen["stress_t_increasing"], true);
    // Q6 every 0.5 from t* = 0 to 50
    assert!(seen["q6_points"].as_u64().unwrap() >= 100, "{seen}");
    // the running PDF is a density: it integrates to one
    assert_eq!(seen["pdf_bins"], 60);
    assert!((seen["pdf_integral"].as_f64().unwrap() - 1.0).abs() < 1e-9, "{seen}");
    assert!(seen["profile_points"].as_u64().unwrap() > 0 && seen["scalogram_width"].as_u64().unwrap() > 0);
    assert_eq!(seen["jobs_listed"], 1, "the invalid spec was never queued");
    // the sweep: its bad point named, then a 2 x 2 heat map of Q6 over friction and
    // shear rate, every cell a mean of one finished point
    let sweep_error = seen["sweep_error"].as_str().unwrap();
    assert!(sweep_error.contains("points[1].scene.solid_fraction"), "{sweep_error}");
    assert_eq!(seen["heatmap"]["xs"], serde_json::json!(["0", "0.5"]), "{seen}");
    assert_eq!(seen["heatmap"]["ys"], serde_json::json!(["5", "10"]), "{seen}");
    assert_eq!((seen["heatmap"]["cells"].as_u64(), seen["heatmap"]["finite"].as_bool()), (Some(4), Some(true)));
    assert_eq!(seen["heatmap"]["value"], "q6.final");
    assert_eq!(seen["sweep_rows"], 4);
}

/// The structure view: a Couette job with a crystal slab streams its layer profiles
/// and snapshots; while it runs the profile panel moves from one t* to a later one
/// with the crystal's Q6 in it, and the Y–Z projection draws at most the streamed
/// centres; when it has finished, its figures and a link per file show.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn dashboard_shows_the_structure_as_it_runs() {
    let e2e = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/e2e");
    if let Err(why) = browser_ready(&e2e) {
        assert!(std::env::var("GRANFLOW_E2E").is_err(), "GRANFLOW_E2E is set but {why}");
        eprintln!("SKIPPED dashboard structure test: {why}");
        return;
    }
    let data = common::server::data_dir("e2e", "structure");
    let server = common::server::start(&data, Config { workers: 1, ..Config::default() }, None).await;
    let seen = browse(&e2e, "structure.mjs", &format!("{}/", server.http), "dashboard-structure.png").await;
    let (first, second) = (&seen["first"], &seen["second"]);
    assert_eq!((first["status"].as_str(), second["status"].as_str()), (Some("running"), Some("running")), "{seen}");
    // profiles every t* = 1 of 100 layers: the panel moved on while the job ran
    assert!(second["t_star"].as_f64() > first["t_star"].as_f64(), "{seen}");
    assert_ne!(first["label"], second["label"]);
    assert_eq!((first["layers"].as_u64(), second["layers"].as_u64()), (Some(100), Some(100)));
    // the fcc slab's layers: Q6 near the crystal's 0.57, φ above the fluid's
    assert!(second["q6_max"].as_f64().unwrap() > 0.45, "{seen}");
    let projection = &second["projection"];
    assert_eq!(projection["drawn"], 1432, "4296 centres, 1 in 3: at most the preset's 2000");
    let solid = projection["solid_like"].as_f64().unwrap();
    assert!(solid > 0.2 && solid < 0.9, "the slab is solid-like, the fluid around it not: {solid}");
    let files: Vec<&str> = seen["files"].as_array().unwrap().iter().filter_map(|f| f.as_str()).collect();
    assert!(files.contains(&"summary.json") && files.contains(&"profiles.csv"), "{files:?}");
    let figures = seen["figures"].as_array().unwrap();
    assert!(figures.len() >= 3 && figures.iter().all(|f| f[1].as_u64() > Some(0)), "{figures:?}");
}

/// A page of another local origin cannot submit or cancel jobs on a server without a
/// token: in Chromium its `no-cors` fetch of a text/plain spec and its form POST to
/// a job's cancel are answered 403, and the server holds no job afterwards.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_page_of_another_origin_cannot_submit_or_cancel() {
    let e2e = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/e2e");
    if let Err(why) = browser_ready(&e2e) {
        assert!(std::env::var("GRANFLOW_E2E").is_err(), "GRANFLOW_E2E is set but {why}");
        eprintln!("SKIPPED cross-origin browser test: {why}");
        return;
    }
    let data = common::server::data_dir("e2e", "origin");
    let server = common::server::start(&data, Config { workers: 0, ..Config::default() }, None).await;
    let url = format!("{}/", server.http);
    let output = tokio::process::Command::new("node")
        .arg(e2e.join("cross_origin.mjs"))
        .arg(&url)
        .output()
        .await
        .expect("node runs");
    let stdout = String::from_utf8_lossy(&output.stdout);
    let seen: Value = serde_json::from_str(stdout.trim()).unwrap_or_else(|_| {
        panic!("browser script: {stdout}\n{}", String::from_utf8_lossy(&output.stderr));
    });
    eprintln!("browser saw: {seen}");
    assert!(seen.get("failure").is_none(), "{seen}");
    assert_eq!(seen["sent"]["fetch"], "sent", "{seen}");
    assert_eq!(seen["jobs_listed"], 0, "a page of another origin queued a job: {seen}");
    assert_eq!(seen["answers"], serde_json::json!([403, 403]), "{seen}");
}

/// The job list of a server with many jobs: queued and running jobs come first
/// (they were never shown once 50 older jobs filled the list), then the newest
/// finished 50, and "older" pages back to the rest; a page without the token a
/// server wants is pointed at the token box. The studies table shows a study's
/// cases by status, and opens them.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn the_job_list_shows_the_active_jobs_first_and_pages_back() {
    let e2e = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/e2e");
    if let Err(why) = browser_ready(&e2e) {
        assert!(std::env::var("GRANFLOW_E2E").is_err(), "GRANFLOW_E2E is set but {why}");
        eprintln!("SKIPPED job list browser test: {why}");
        return;
    }
    let data = common::server::data_dir("e2e", "list");
    let service: Arc<Service> = Service::start(&data, Config { workers: 1, ..Config::default() }).unwrap();
    let tiny = r#"{"scene": {"kind": "box", "particles": 100, "solid_fraction": 0.2, "diameter": 1.0},
                   "run": {"until": {"collisions_per_particle": 1}}}"#;
    // two cases of a study, as `granflow study --store` keys them
    for case in ["order", "central"] {
        service.submit(tiny, Some(&granflow::service::studies::case_key("demo", case, tiny, 1))).unwrap();
    }
    let mut last = String::new();
    for _ in 0..53 {
        last = service.submit(tiny, None).unwrap().id;
    }
    while !service.get(&last).unwrap().status.finished() {
        tokio::time::sleep(std::time::Duration::from_millis(50)).await;
    }
    // one that runs for a while, and two behind it
    let long = r#"{"scene": {"kind": "box", "particles": 2000, "solid_fraction": 0.3, "diameter": 1.0},
                   "run": {"until": {"collisions_per_particle": 100000}}}"#;
    let running = service.submit(long, None).unwrap().id;
    service.submit(tiny, None).unwrap();
    service.submit(tiny, None).unwrap();
    let url = format!("{}/", common::server::serve_service(service.clone(), None).await.http);
    let guarded_url = format!("{}/", common::server::serve_service(service.clone(), Some("s3cret")).await.http);
    let output = tokio::process::Command::new("node")
        .arg(e2e.join("job_list.mjs"))
        .arg(&url)
        .arg(&guarded_url)
        .output()
        .await
        .expect("node runs");
    service.cancel(&running).unwrap();
    let stdout = String::from_utf8_lossy(&output.stdout);
    let seen: Value = serde_json::from_str(stdout.trim()).unwrap_or_else(|_| {
        panic!("browser script: {stdout}\n{}", String::from_utf8_lossy(&output.stderr));
    });
    eprintln!("browser saw: {seen}");
    assert!(seen.get("failure").is_none(), "{seen}");
    assert_eq!(seen["page_errors"], serde_json::json!([]));
    let first: Vec<&str> = seen["first_page"].as_array().unwrap().iter().map(|s| s.as_str().unwrap()).collect();
    assert_eq!(first.len(), 53, "{first:?}");
    assert!(first[..3].iter().all(|s| *s == "queued" || *s == "running"), "{first:?}");
    assert!(first[3..].iter().all(|s| *s == "succeeded"), "{first:?}");
    assert_eq!(seen["older_enabled"], true);
    let second: Vec<&str> = seen["second_page"].as_array().unwrap().iter().map(|s| s.as_str().unwrap()).collect();
    assert_eq!(second.len(), 3 + 5, "{second:?}");
    assert_eq!(seen["newer_enabled"], true);
    assert!(seen["token_note"].as_str().unwrap().contains("token box"), "{seen}");
    assert_eq!(seen["studies"], serde_json::json!([["demo", "2", "2 succeeded", "finished"]]), "{seen}");
    let cases: Vec<&str> = seen["study_cases"].as_array().unwrap().iter().map(|r| r[0].as_str().unwrap()).collect();
    assert_eq!(cases, ["order", "central"], "{seen}");
}
