//! Bench command for #29's speed targets, all in one run:
//! `cargo bench --bench targets` prints three tables.
//!
//! 1. `granflow run` of the elastic box (N = 4000; φ = 0.30, 0.45, 0.50, 0.58) beside
//!    F. Smallenburg's EDMD Single on the same positions (a granflow box after 20
//!    collisions per particle; `bench.sh` of `../shared/peers/edmd/`, or the script
//!    GRANFLOW_PEER names), alternated, each whole process timed: its start, its
//!    files and EDMD's compilation aside (bench.sh times only the run).
//! 2. What a job adds to the bare engine: `job::run` (the observers, samples,
//!    snapshots, stall watch and progress of `granflow run`) against the engine alone
//!    from the same built scene with no observer, both to the spec's stop, alternated;
//!    the box at φ = 0.5 and the paper's cell from random.
//! 3. The paper's cell against the box at the cell's φ (0.5395, N = 4296): smooth
//!    spheres from random (the ordering run) and from the ordered start that
//!    docs/paper keeps (fig. 5's case), rough glass and steel beside them; each the
//!    job's own collisions per second.
//!
//! GRANFLOW_BENCH_TABLES picks tables (default "123"), GRANFLOW_BENCH_PAIRS sets the
//! alternations (default 3); GRANFLOW_BENCH_LARGE=1 adds
//! N = 10⁵ to table 1. Without the peer, table 1 prints granflow's rates alone.

use std::io::Read;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::Instant;

use granflow::engine::boundary::{Boundary, Periodic};
use granflow::engine::field::NoGravity;
use granflow::engine::lists::Search;
use granflow::engine::{Cells, Engine, Rough, Smooth, Start, Surface};
use granflow::job::{self, Control};
use granflow::scene::{self, Geometry, Scene, SearchChoice};
use granflow::spec::{Capacity, InitialSpec, JobSpec};
use serde_json::{json, Value};

/// The box in EDMD's units: σ = m = kT = 1 (density 6/π).
fn box_spec(particles: usize, phi: f64, until: Value) -> Value {
    json!({"scene": {"kind": "box", "particles": particles, "diameter": 1.0, "density": 6.0 / std::f64::consts::PI,
        "solid_fraction": phi, "temperature": 1.0},
      "material": {"restitution": {"model": "constant", "e0": 1.0}},
      "run": {"until": until, "seed": 1}})
}

fn main() {
    let pairs: usize = std::env::var("GRANFLOW_BENCH_PAIRS").ok().and_then(|p| p.parse().ok()).unwrap_or(3);
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let work = std::env::temp_dir().join(format!("granflow-targets-{}", std::process::id()));
    std::fs::create_dir_all(&work).expect("a work folder");
    let tables = std::env::var("GRANFLOW_BENCH_TABLES").unwrap_or_else(|_| "123".into());
    if tables.contains('1') {
        against_the_peer(root, &work, pairs);
    }
    if tables.contains('2') {
        job_against_engine(root, pairs);
    }
    if tables.contains('3') {
        cell_against_box(root, &work, pairs);
    }
    std::fs::remove_dir_all(&work).ok();
}

/// Table 1: `granflow run` beside EDMD Single on the same positions.
fn against_the_peer(root: &Path, work: &Path, pairs: usize) {
    let peer = std::env::var_os("GRANFLOW_PEER")
        .map(PathBuf::from)
        .unwrap_or_else(|| root.join("../shared/peers/edmd/bench.sh"));
    let peer = peer.exists().then_some(peer);
    println!("## 1. `granflow run` against EDMD Single, the same positions, t = 20, alternated\n");
    if peer.is_none() {
        println!("(no peer: set GRANFLOW_PEER to EDMD's bench.sh for the ratios)\n");
    }
    println!("granflow: the whole process (in brackets, its run alone: the summary's rate)\n");
    println!("| N | φ | pair | granflow collisions/s | EDMD Single collisions/s | ratio |");
    println!("|---|---|---|---|---|---|");
    let large = std::env::var("GRANFLOW_BENCH_LARGE").is_ok_and(|v| v == "1");
    let cases = [(4000, 0.30), (4000, 0.45), (4000, 0.50), (4000, 0.58)];
    for (n, phi) in cases.into_iter().chain(large.then_some((100_000, 0.50))) {
        let dir = work.join(format!("box-{n}-{phi}"));
        let start = dir.join("start");
        let _ = cli_run(&write(&dir, "start.json", &box_spec(n, phi, json!({"collisions_per_particle": 20}))), &start);
        let mut restart = box_spec(n, phi, json!({"t": 20.0}));
        restart["scene"]["initial"] = json!({"kind": "restart", "path": start.join("final_state.xyz")});
        let spec = write(&dir, "run.json", &restart);
        for pair in 1..=pairs {
            let (whole, run) = cli_run(&spec, &dir.join(format!("run-{pair}")));
            let theirs = peer.as_ref().map(|script| edmd_rate(script, &start.join("final_state.xyz")));
            let (rate, ratio) = theirs.map_or((String::new(), String::new()), |r| {
                (format!("{r:.0}"), format!("{:.2} ({:.2})", whole / r, run / r))
            });
            println!("| {n} | {phi} | {pair} | {whole:.0} ({run:.0}) | {rate} | {ratio} |");
        }
    }
    println!();
}

/// Table 2: the job against the bare engine on the same spec and seed.
fn job_against_engine(root: &Path, pairs: usize) {
    let mut cell = paper_spec(root, "order.json");
    cell["run"]["until"] = json!({"t_star": 5.0});
    let cases = [
        (
            "box N = 4000, φ = 0.5, 2000 collisions per particle",
            box_spec(4000, 0.5, json!({"collisions_per_particle": 2000})),
        ),
        ("the paper's cell from random, t* = 5", cell),
    ];
    println!("## 2. What a job adds: `job::run` against the engine alone, alternated\n");
    println!("| scene | pair | job collisions/s | engine collisions/s | job / engine |");
    println!("|---|---|---|---|---|");
    for (name, value) in cases {
        let spec = JobSpec::from_json(&value.to_string()).expect("bench spec");
        for pair in 1..=pairs {
            let job = job_rate(&spec);
            let bare = engine_rate(&spec);
            println!("| {name} | {pair} | {job:.0} | {bare:.0} | {:.3} |", job / bare);
        }
    }
    println!();
}

/// Table 3: the paper's cell against the box at the cell's solid fraction.
fn cell_against_box(root: &Path, work: &Path, pairs: usize) {
    let ordered = work.join("ordered.xyz");
    gunzip(&root.join("docs/paper/runs/order-r1/final_state.xyz.gz"), &ordered);
    let from_random = {
        let mut spec = paper_spec(root, "order.json");
        spec["run"]["until"] = json!({"t_star": 5.0});
        spec
    };
    let from_ordered = |material: Value| {
        let mut spec = paper_spec(root, "central.json");
        spec["scene"]["initial"]["path"] = json!(ordered);
        spec["run"]["until"] = json!({"t_star": 5.0});
        spec["material"] = material;
        spec
    };
    let velocity_dependent = |e0: f64| json!({"model": "velocity_dependent", "e0": e0});
    let cases = [
        ("smooth e0 0.93, from random (the ordering run)", from_random),
        (
            "smooth e0 0.93, from the ordered start (fig. 5)",
            from_ordered(json!({"restitution": velocity_dependent(0.93)})),
        ),
        (
            "steel (e0 0.93, μ 0.123), from the ordered start",
            from_ordered(json!({"restitution": velocity_dependent(0.93), "friction": 0.123})),
        ),
        (
            "glass (e0 0.84, μ 0.41), from the ordered start",
            from_ordered(json!({"restitution": velocity_dependent(0.84), "friction": 0.41})),
        ),
    ];
    let reference = JobSpec::from_json(&box_spec(4296, 0.5395, json!({"collisions_per_particle": 500})).to_string())
        .expect("the box at the cell's φ");
    println!("## 3. The paper's cell against the box at its φ (0.5395, N = 4296), t* = 5, alternated\n");
    println!("| case | pair | cell collisions/s | box collisions/s | cell / box |");
    println!("|---|---|---|---|---|");
    for (name, value) in cases {
        let spec = JobSpec::from_json(&value.to_string()).expect("bench spec");
        for pair in 1..=pairs {
            let cell = job_rate(&spec);
            let plain = job_rate(&reference);
            println!("| {name} | {pair} | {cell:.0} | {plain:.0} | {:.2} |", cell / plain);
        }
    }
}

/// One of examples/paper/'s specs, its restart path made absolute.
fn paper_spec(root: &Path, name: &str) -> Value {
    let dir = root.join("examples/paper");
    let text = std::fs::read_to_string(dir.join(name)).expect("a paper spec");
    let mut spec: Value = serde_json::from_str(&text).expect("a paper spec");
    if let Some(path) = spec["scene"]["initial"]["path"].as_str() {
        spec["scene"]["initial"]["path"] = json!(dir.join(path));
    }
    spec
}

fn write(dir: &Path, name: &str, spec: &Value) -> PathBuf {
    std::fs::create_dir_all(dir).expect("a case folder");
    let path = dir.join(name);
    std::fs::write(&path, spec.to_string()).expect("a spec file");
    path
}

fn gunzip(from: &Path, to: &Path) {
    let mut text = String::new();
    flate2::read::GzDecoder::new(std::fs::File::open(from).expect("the ordered start"))
        .read_to_string(&mut text)
        .expect("a gzipped state");
    std::fs::write(to, text).expect("the ordered start unpacked");
}

/// Collisions per second of a whole `granflow run` process, and in its run alone
/// (the summary's: the scene's build and the files written after it not counted).
fn cli_run(spec: &Path, out: &Path) -> (f64, f64) {
    let started = Instant::now();
    let status = Command::new(env!("CARGO_BIN_EXE_granflow"))
        .arg("run")
        .arg(spec)
        .arg("--out")
        .arg(out)
        .arg("--quiet")
        .stderr(std::process::Stdio::null())
        .status()
        .expect("granflow runs");
    let wall = started.elapsed().as_secs_f64();
    assert!(status.success(), "granflow run {} failed", spec.display());
    let summary = granflow::results::read_summary(out).expect("its summary");
    (summary.collisions as f64 / wall, summary.collisions_per_second)
}

/// EDMD Single's collisions per second, as its bench script prints them.
fn edmd_rate(script: &Path, state: &Path) -> f64 {
    let output = Command::new(script).arg(state).arg("20").arg("Single").output().expect("the peer runs");
    let text = String::from_utf8_lossy(&output.stdout);
    let rate = text.split_whitespace().skip_while(|&w| w != "collisions_per_s").nth(1);
    rate.and_then(|r| r.parse().ok()).unwrap_or_else(|| panic!("the peer printed no rate: {text}"))
}

/// Collisions per second of `granflow run`'s job (the scene's build not counted).
fn job_rate(spec: &JobSpec) -> f64 {
    let restart = match &spec.scene.initial {
        InitialSpec::Restart { path: Some(file), .. } => {
            Some(granflow::results::read_state(std::path::Path::new(file)).expect("the restart state"))
        }
        _ => None,
    };
    let outcome = job::run(spec, Capacity::default(), restart.as_ref(), &mut |_| Control::Continue).expect("job runs");
    outcome.summary.collisions_per_second
}

/// Collisions per second of the engine alone, from the same scene to the same stop.
fn engine_rate(spec: &JobSpec) -> f64 {
    let scene = scene::build(spec, Capacity::default(), None).expect("scene builds");
    match &scene.geometry {
        Geometry::Periodic { lengths } => with_search(&scene, Periodic::new(*lengths)),
        Geometry::Couette { walls, gravity } if *gravity == 0.0 => with_search(&scene, (**walls).clone()),
        _ => panic!("the bench's scenes are a box and the paper's cell without gravity"),
    }
}

fn with_search<B: Boundary>(scene: &Scene, boundary: B) -> f64 {
    match scene.search {
        SearchChoice::Lists(lists) => with_surface(scene, boundary, lists),
        SearchChoice::Cells => with_surface(scene, boundary, Cells),
    }
}

fn with_surface<B: Boundary, N: Search>(scene: &Scene, boundary: B, search: N) -> f64 {
    if scene.law.is_smooth() {
        advance::<B, Smooth, N>(scene, boundary, search)
    } else {
        advance::<B, Rough, N>(scene, boundary, search)
    }
}

fn advance<B: Boundary, S: Surface, N: Search>(scene: &Scene, boundary: B, search: N) -> f64 {
    let start = Start { positions: &scene.positions, velocities: &scene.velocities, spins: &scene.spins };
    let started = Instant::now();
    let mut engine: Engine<B, S, NoGravity, N> =
        Engine::new(start, boundary, NoGravity, scene.law, scene.spheres, scene.limits, search).expect("engine starts");
    engine.advance(scene.stop, &mut ()).expect("engine runs");
    engine.counters().collisions as f64 / started.elapsed().as_secs_f64()
}
