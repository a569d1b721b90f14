//! Many processes on one PostgreSQL store (each test on a schema of its own, see
//! `pg`): worker processes
//! drain a sweep, each point run once; a worker killed with SIGKILL loses its job to
//! another, which finishes it; a stream on one server follows a job run by another
//! process. Where PostgreSQL is not reachable, each test says so and passes.

mod pg;

use std::io::BufRead;
use std::process::{Child, Command, Stdio};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use serde_json::{json, Value};

/// A process of ours, its stderr lines collected; killed when dropped.
struct Process {
    child: Child,
    lines: Arc<Mutex<Vec<String>>>,
}

impl Process {
    fn spawn(args: &[&str]) -> Process {
        let mut child = Command::new(env!("CARGO_BIN_EXE_granflow"))
            .args(args)
            .stdout(Stdio::null())
            .stderr(Stdio::piped())
            .spawn()
            .expect("granflow starts");
        let stderr = child.stderr.take().unwrap();
        let lines = Arc::new(Mutex::new(Vec::new()));
        let sink = lines.clone();
        std::thread::spawn(move || {
            for line in std::io::BufReader::new(stderr).lines().map_while(Result::ok) {
                sink.lock().unwrap().push(line);
            }
        });
        Process { child, lines }
    }

    fn lines(&self) -> Vec<String> {
        self.lines.lock().unwrap().clone()
    }

    /// The ids of the jobs this process started running.
    fn ran(&self) -> Vec<String> {
        let ran = self.lines().into_iter().filter(|l| l.contains(" running ") || l.ends_with(" running"));
        ran.filter_map(|l| l.split_whitespace().find_map(|w| w.strip_prefix("job=").map(str::to_string))).collect()
    }

    fn wait_exit(&mut self, within: Duration) -> std::process::ExitStatus {
        let start = Instant::now();
        loop {
            if let Some(status) = self.child.try_wait().unwrap() {
                return status;
            }
            assert!(start.elapsed() < within, "still running after {within:?}: {:?}", self.lines());
            std::thread::sleep(Duration::from_millis(50));
        }
    }
}

impl Drop for Process {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

/// A server with no workers on the store, and its HTTP base URL once it answers.
async fn server(client: &reqwest::Client, store: &str) -> (Process, String) {
    let server = Process::spawn(&[
        "serve",
        "--workers",
        "0",
        "--http",
        "127.0.0.1:0",
        "--grpc",
        "127.0.0.1:0",
        "--store",
        store,
    ]);
    let start = Instant::now();
    let base = loop {
        let found = server.lines().iter().find_map(|l| {
            l.contains("serving HTTP")
                .then(|| l.split_whitespace().find(|w| w.starts_with("http://")).map(str::to_string))
        });
        if let Some(Some(base)) = found {
            break base.trim_end_matches(',').to_string();
        }
        assert!(start.elapsed() < Duration::from_secs(20), "server did not start: {:?}", server.lines());
        tokio::time::sleep(Duration::from_millis(50)).await;
    };
    while client.get(format!("{base}/healthz")).send().await.is_err() {
        assert!(start.elapsed() < Duration::from_secs(20), "server did not answer");
        tokio::time::sleep(Duration::from_millis(50)).await;
    }
    (server, base)
}

fn worker(store: &str, more: &[&str]) -> Process {
    let mut args = vec!["worker", "--store", store, "--workers", "1", "--lease-seconds", "2"];
    args.extend_from_slice(more);
    Process::spawn(&args)
}

fn small_box(collisions_per_particle: f64) -> Value {
    json!({"scene": {"kind": "box", "particles": 500, "diameter": 1.0, "density": 1.909859317102744,
                     "solid_fraction": 0.3, "temperature": 1.0},
           "material": {"restitution": {"model": "constant", "e0": 1.0}},
           "run": {"until": {"collisions_per_particle": collisions_per_particle}}})
}

async fn get(client: &reqwest::Client, url: &str) -> Value {
    client.get(url).send().await.unwrap().json().await.unwrap()
}

/// The (kind, data) of every event of a job's whole stream, read to its end.
async fn stream(client: &reqwest::Client, url: &str) -> Vec<(u64, String, Value)> {
    let text = client.get(format!("{url}/events")).send().await.unwrap().text().await.unwrap();
    let mut events = Vec::new();
    for block in text.split("\n\n").filter(|b| !b.trim().is_empty()) {
        let field = |name: &str| block.lines().find_map(|l| l.strip_prefix(name)).unwrap_or("").trim().to_string();
        let data = serde_json::from_str(&field("data:")).unwrap_or(Value::Null);
        events.push((field("id:").parse().unwrap_or(0), field("event:"), data));
    }
    events
}

/// Three worker processes drain a sweep of 30 jobs submitted to a server with no
/// workers of its own: every point runs exactly once, the table is complete, and
/// the workers exit once the queue is empty.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn three_workers_drain_a_sweep_each_point_once() {
    let Some(schema) = pg::Schema::fresh("drain") else { return };
    let store = schema.url();
    let client = reqwest::Client::new();
    let (_server, base) = server(&client, &store).await;
    let body = json!({"base": small_box(20.0), "axes": {"run.seed": {"count": 30}}});
    let sweep: Value = client.post(format!("{base}/v1/sweeps")).json(&body).send().await.unwrap().json().await.unwrap();
    let url = format!("{base}/v1/sweeps/{}", sweep["id"].as_str().unwrap());
    let mut workers: Vec<Process> = (0..3).map(|_| worker(&store, &["--exit-when-empty"])).collect();
    for w in &mut workers {
        assert!(w.wait_exit(Duration::from_secs(120)).success(), "{:?}", w.lines());
    }
    let done = get(&client, &url).await;
    assert_eq!((done["finished"].clone(), done["status"]["succeeded"].clone()), (json!(true), json!(30)), "{done}");
    let table = get(&client, &format!("{url}/table?columns=collisions")).await;
    let rows = table["rows"].as_array().unwrap();
    assert_eq!(rows.len(), 30);
    assert!(rows.iter().all(|r| r[2] == "succeeded" && r[4].as_u64() == Some(5_000)), "{table}");
    let mut ran: Vec<String> = workers.iter().flat_map(Process::ran).collect();
    let per_worker: Vec<usize> = workers.iter().map(|w| w.ran().len()).collect();
    ran.sort();
    let mut jobs: Vec<String> = rows.iter().map(|r| r[1].as_str().unwrap().to_string()).collect();
    jobs.sort();
    assert_eq!(ran, jobs, "each point started exactly once (per worker: {per_worker:?})");
    eprintln!("points per worker: {per_worker:?}");
}

/// A worker killed (SIGKILL) while it holds a job's lease: once the lease runs out
/// another worker claims the job and finishes it, and the job's stream shows one
/// consistent attempt (a marker of the lost one, then the new one to `done`); a
/// stream that followed it live through the kill shows the same marker, and every
/// id it saw is the same event in the replay.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_killed_workers_job_is_reclaimed_and_succeeds() {
    let Some(schema) = pg::Schema::fresh("kill") else { return };
    let store = schema.url();
    let client = reqwest::Client::new();
    let (_server, base) = server(&client, &store).await;
    let job: Value =
        client.post(format!("{base}/v1/jobs")).json(&small_box(30000.0)).send().await.unwrap().json().await.unwrap();
    let url = format!("{base}/v1/jobs/{}", job["id"].as_str().unwrap());
    let mut first = worker(&store, &[]);
    let start = Instant::now();
    while get(&client, &url).await["progress"]["events"].as_u64().unwrap_or(0) == 0 {
        assert!(start.elapsed() < Duration::from_secs(30), "the first worker never ran it");
        tokio::time::sleep(Duration::from_millis(20)).await;
    }
    let before = get(&client, &url).await;
    assert_eq!(before["status"], "running", "the job must still run when its worker is killed: {before}");
    // a stream that follows the job live through the kill
    let live = tokio::spawn({
        let (client, url) = (client.clone(), url.clone());
        async move { stream(&client, &url).await }
    });
    tokio::time::sleep(Duration::from_millis(200)).await;
    first.child.kill().unwrap(); // SIGKILL: no chance to put it back
    first.wait_exit(Duration::from_secs(5));
    let killed_at = Instant::now();
    let second = worker(&store, &[]);
    loop {
        let status = get(&client, &url).await["status"].as_str().unwrap().to_string();
        if status == "succeeded" {
            break;
        }
        assert!(!matches!(status.as_str(), "failed" | "canceled"), "{status}");
        assert!(killed_at.elapsed() < Duration::from_secs(60), "not finished 60 s after the kill");
        tokio::time::sleep(Duration::from_millis(50)).await;
    }
    assert_eq!(second.ran(), [job["id"].as_str().unwrap()]);
    let events = stream(&client, &url).await;
    let kinds: Vec<&str> = events.iter().map(|(_, k, _)| k.as_str()).collect();
    assert_eq!(kinds.first(), Some(&"status"), "{kinds:?}");
    assert!(events[0].2["reason"].as_str().unwrap_or("").contains("crash"), "{:?}", events[0]);
    assert_eq!(events[1].2["status"], "running");
    let statuses: Vec<&Value> = events.iter().filter(|(_, k, _)| k == "status").map(|(_, _, d)| &d["status"]).collect();
    assert_eq!(statuses, [&json!("queued"), &json!("running"), &json!("succeeded")], "one attempt after the marker");
    assert_eq!(kinds.last(), Some(&"done"));
    assert!(events.windows(2).all(|w| w[1].0 == w[0].0 + 1), "sequence numbers go on without a gap");
    // live, the crash shows as the marker after the lost attempt's last event, and
    // one id is one event, live or replayed
    let live = live.await.unwrap();
    assert!(
        live.iter().any(|(_, k, d)| k == "status" && d["reason"].as_str().unwrap_or("").contains("crash")),
        "{live:?}"
    );
    for (seq, kind, data) in &live {
        if let Some(replayed) = events.iter().find(|e| e.0 == *seq) {
            assert_eq!((&replayed.1, &replayed.2), (kind, data), "event {seq} differs live and replayed");
        }
    }
    assert_eq!(live.last().map(|e| e.1.as_str()), Some("done"));
    let summary: granflow::job::Summary =
        client.get(format!("{url}/results")).send().await.unwrap().json().await.unwrap();
    assert_eq!(summary.collisions, 30000 * 250);
}

/// A subscriber on a server with no workers follows, live, a job that a worker
/// process runs: progress arrives while it runs, then its end; then both processes
/// stop on SIGTERM with exit code 0.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_stream_on_one_server_follows_a_job_run_by_another_process() {
    let Some(schema) = pg::Schema::fresh("live") else { return };
    let store = schema.url();
    let client = reqwest::Client::new();
    let (mut server, base) = server(&client, &store).await;
    let mut worker = worker(&store, &[]);
    // a few seconds long, so that a loaded machine's delay in delivering its first
    // progress does not outlast the run (at 4000 per particle it ran 0.8 s and once
    // ended before its first progress reached the subscriber)
    let job: Value =
        client.post(format!("{base}/v1/jobs")).json(&small_box(20000.0)).send().await.unwrap().json().await.unwrap();
    let url = format!("{base}/v1/jobs/{}", job["id"].as_str().unwrap());
    let mut response = client.get(format!("{url}/events")).send().await.unwrap();
    let (mut text, mut progress_while_running) = (String::new(), 0);
    while let Some(chunk) =
        tokio::time::timeout(Duration::from_secs(60), response.chunk()).await.expect("live").unwrap()
    {
        text.push_str(&String::from_utf8_lossy(&chunk));
        if text.contains("event: progress") && progress_while_running == 0 {
            // the job is still running on the worker when its progress reaches us here
            progress_while_running += usize::from(get(&client, &url).await["status"] == "running");
        }
    }
    assert!(progress_while_running > 0, "no progress arrived while the job ran: {text}");
    assert!(text.contains("\"status\":\"succeeded\"") && text.trim_end().ends_with("data: {}"), "{text}");
    // both stop cleanly on SIGTERM, closing their connections to the store
    for p in [&mut worker, &mut server] {
        let term = Command::new("kill").args(["-TERM", &p.child.id().to_string()]).status().unwrap();
        assert!(term.success());
        assert!(p.wait_exit(Duration::from_secs(20)).success(), "{:?}", p.lines());
    }
}

/// The summary's fields that time the run, at any depth (they differ from run to
/// run): the rest of it is the run's result.
const TIMINGS: [&str; 4] = ["wall_seconds", "events_per_second", "collisions_per_second", "peak_memory_bytes"];

fn untimed(value: &mut Value) {
    match value {
        Value::Object(fields) => {
            fields.retain(|k, _| !TIMINGS.contains(&k.as_str()));
            fields.values_mut().for_each(untimed);
        }
        Value::Array(items) => items.iter_mut().for_each(untimed),
        _ => {}
    }
}

/// Every file of a study's runs folder by case and name, the summaries without their
/// timings.
fn case_files(runs: &std::path::Path) -> std::collections::BTreeMap<(String, String), Vec<u8>> {
    let mut files = std::collections::BTreeMap::new();
    for case in std::fs::read_dir(runs).unwrap() {
        let case = case.unwrap();
        for file in std::fs::read_dir(case.path()).unwrap() {
            let file = file.unwrap();
            let name = file.file_name().to_string_lossy().into_owned();
            let mut bytes = std::fs::read(file.path()).unwrap();
            if name == "summary.json" {
                let mut summary: Value = serde_json::from_slice(&bytes).unwrap();
                untimed(&mut summary);
                bytes = serde_json::to_vec_pretty(&summary).unwrap();
            }
            files.insert((case.file_name().to_string_lossy().into_owned(), name), bytes);
        }
    }
    files
}

/// The quick paper study through the store: `granflow study paper --quick --store`
/// submits its cases with their dependencies, three worker processes run them, and
/// one of them is killed (SIGKILL) while it runs a case: the others finish the
/// study. Every case's files are the bytes of the same study run here on threads
/// (the summaries but for their timings), and so are the report's statements and
/// figures; a server on the store shows the study's cases by status; run again
/// into an empty folder, the submitter submits nothing and regenerates the same
/// report from the store.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn the_quick_paper_study_runs_on_three_workers_as_it_runs_here() {
    let Some(schema) = pg::Schema::fresh("study") else { return };
    let store = schema.url();
    let root = std::env::temp_dir().join(format!("granflow-cluster-study-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&root);
    let (here, there) = (root.join("here"), root.join("there"));
    let started = Instant::now();
    let local = Process::spawn(&["study", "paper", "--quick", "--jobs", "2", "--out", here.to_str().unwrap()]);
    let local_exit = { local }.wait_exit(Duration::from_secs(900));
    let local_seconds = started.elapsed().as_secs_f64();

    let client = reqwest::Client::new();
    let (_server, base) = server(&client, &store).await;
    let mut workers: Vec<Process> = (0..3).map(|_| worker(&store, &[])).collect();
    let started = Instant::now();
    let args = ["study", "paper", "--quick", "--out", there.to_str().unwrap(), "--store", &store];
    let mut submitter = Process::spawn(&args);
    let study = format!("{base}/v1/studies/paper-quick");
    // a worker dies while it runs a case, once a few cases have ended
    let killed = loop {
        assert!(started.elapsed() < Duration::from_secs(600), "no case to kill: {:?}", submitter.lines());
        tokio::time::sleep(Duration::from_millis(100)).await;
        let now = get(&client, &study).await;
        if now["status"]["succeeded"].as_u64().unwrap_or(0) < 3 {
            continue;
        }
        let mut running = None;
        for (k, w) in workers.iter().enumerate() {
            if let Some(job) = w.ran().last() {
                if get(&client, &format!("{base}/v1/jobs/{job}")).await["status"] == "running" {
                    running = Some((k, job.clone()));
                }
            }
        }
        if let Some(found) = running {
            break found;
        }
    };
    let mut dead = workers.remove(killed.0);
    dead.child.kill().unwrap();
    dead.wait_exit(Duration::from_secs(5));
    let exit = submitter.wait_exit(Duration::from_secs(900));
    let store_seconds = started.elapsed().as_secs_f64();
    assert_eq!(exit.code(), local_exit.code(), "{:?}", submitter.lines());
    eprintln!(
        "the quick paper study: {local_seconds:.0} s here on 2 threads, {store_seconds:.0} s on 3 workers (one killed)"
    );

    // the killed worker's case ran again on another, to the end
    let rerun: Value = get(&client, &format!("{base}/v1/jobs/{}", killed.1)).await;
    assert!(rerun["status"] == "succeeded" || rerun["status"] == "failed", "{rerun}");
    assert!(workers.iter().any(|w| w.ran().contains(&killed.1)), "job {} was not claimed again", killed.1);

    let (ours, theirs) = (case_files(&here.join("runs")), case_files(&there.join("runs")));
    assert_eq!(ours.keys().collect::<Vec<_>>(), theirs.keys().collect::<Vec<_>>(), "the same cases and files");
    for (file, bytes) in &ours {
        assert!(&theirs[file] == bytes, "{file:?} differs between the local and the store's run");
    }
    assert_eq!(
        std::fs::read(here.join("statements.json")).unwrap(),
        std::fs::read(there.join("statements.json")).unwrap()
    );
    for figure in std::fs::read_dir(here.join("figures")).unwrap() {
        let name = figure.unwrap().file_name();
        let (a, b) =
            (std::fs::read(here.join("figures").join(&name)), std::fs::read(there.join("figures").join(&name)));
        assert!(a.unwrap() == b.unwrap(), "figure {name:?} differs");
    }

    // the study as the service shows it: every case, each ended
    let cases = std::fs::read_dir(here.join("runs")).unwrap().count() as u64;
    let shown = get(&client, &study).await;
    let ended = shown["status"]["succeeded"].as_u64().unwrap() + shown["status"]["failed"].as_u64().unwrap();
    assert_eq!(
        (shown["cases"].as_u64(), ended, shown["finished"].clone()),
        (Some(cases), cases, json!(true)),
        "{shown}"
    );
    let listed = get(&client, &format!("{base}/v1/studies")).await;
    assert_eq!(listed["results"][0]["name"], "paper-quick", "{listed}");

    // run again into an empty folder: nothing is submitted, and the report
    // regenerates from the store, the same
    let jobs = get(&client, &format!("{base}/v1/jobs?limit=1000")).await["results"].as_array().unwrap().len();
    let regenerated = root.join("regenerated");
    let args = ["study", "paper", "--quick", "--out", regenerated.to_str().unwrap(), "--store", &store];
    let mut again = Process::spawn(&args);
    assert_eq!(again.wait_exit(Duration::from_secs(120)).code(), exit.code(), "{:?}", again.lines());
    assert_eq!(get(&client, &format!("{base}/v1/jobs?limit=1000")).await["results"].as_array().unwrap().len(), jobs);
    let ended_before = again.lines().iter().filter(|l| l.contains("(ended before)")).count() as u64;
    assert_eq!(ended_before, cases, "{:?}", again.lines());
    let statements = |out: &std::path::Path| std::fs::read(out.join("statements.json")).unwrap();
    assert_eq!(statements(&regenerated), statements(&there));
    assert!(case_files(&regenerated.join("runs")) == theirs, "the regenerated runs differ");
    let _ = std::fs::remove_dir_all(&root);
}

/// The quick order/melt map through the store: its start, the paper study's
/// committed crystal, is a file here that no worker can read, so the submitter
/// imports it as a job of its own (once: a second run imports nothing), and every
/// point restarts from that job on two worker processes; each point's files are the
/// bytes of the same map run locally.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn the_quick_order_melt_map_starts_from_its_imported_crystal() {
    let Some(schema) = pg::Schema::fresh("melt") else { return };
    let store = schema.url();
    let root = std::env::temp_dir().join(format!("granflow-cluster-melt-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&root);
    let (here, there) = (root.join("here"), root.join("there"));
    let study = |out: &std::path::Path, store: Option<&str>| {
        let mut args = vec!["study", "order-melt", "--quick", "--out", out.to_str().unwrap()];
        args.extend(store.map(|s| ["--store", s]).into_iter().flatten());
        let mut command = Command::new(env!("CARGO_BIN_EXE_granflow"));
        // the map's start is a path of the repository
        command.args(&args).current_dir(env!("CARGO_MANIFEST_DIR")).stdout(Stdio::null()).stderr(Stdio::piped());
        command.output().expect("granflow runs")
    };
    let local = study(&here, None);
    assert!(local.status.success(), "{}", String::from_utf8_lossy(&local.stderr));
    let _workers: Vec<Process> = (0..2).map(|_| worker(&store, &[])).collect();
    let shared = study(&there, Some(&store));
    let log = String::from_utf8_lossy(&shared.stderr).into_owned();
    assert!(shared.status.success(), "{log}");
    assert_eq!(log.matches("(imported)").count(), 1, "{log}");
    let (ours, theirs) = (case_files(&here.join("order-melt-runs")), case_files(&there.join("order-melt-runs")));
    assert_eq!(ours.len(), theirs.len());
    assert!(ours.len() > 4 * 10, "{} files", ours.len());
    for (file, bytes) in &ours {
        assert!(&theirs[file] == bytes, "{file:?} differs between the local and the store's run");
    }
    let again = study(&there, Some(&store));
    let log = String::from_utf8_lossy(&again.stderr).into_owned();
    assert!(again.status.success() && log.contains("(imported before)") && !log.contains("(imported)"), "{log}");
    let _ = std::fs::remove_dir_all(&root);
}
