//! The `granflow` binary: exit codes, error messages and result files.

use std::path::PathBuf;
use std::process::Command;

use granflow::job::Status;
use granflow::results::read_summary;

fn granflow() -> Command {
    Command::new(env!("CARGO_BIN_EXE_granflow"))
}

fn temp_dir(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("granflow-cli-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

#[test]
fn validate_prints_the_derived_scene_or_every_error() {
    let dir = temp_dir("validate");
    let good = dir.join("good.json");
    std::fs::write(&good, r#"{"scene": {"kind": "box", "particles": 1000, "solid_fraction": 0.3}}"#).unwrap();
    let out = granflow().arg("validate").arg(&good).output().unwrap();
    assert!(out.status.success());
    let derived: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert!(derived["lx"].as_f64().unwrap() > 0.0);
    assert!(
        (derived["particle_mass"].as_f64().unwrap() - 2500.0 * std::f64::consts::PI * 0.004f64.powi(3) / 6.0).abs()
            < 1e-15
    );

    let bad = dir.join("bad.json");
    std::fs::write(
        &bad,
        r#"{"scene": {"kind": "box", "solid_fraction": 0.7, "diameter": -1},
        "material": {"restitution": {"model": "constant", "e0": 2}}}"#,
    )
    .unwrap();
    let out = granflow().arg("validate").arg(&bad).output().unwrap();
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    for p in ["scene.solid_fraction = 0.7", "scene.diameter = -1", "material.restitution.e0 = 2"] {
        assert!(err.contains(p), "{p} missing from: {err}");
    }

    let malformed = dir.join("malformed.json");
    std::fs::write(&malformed, r#"{"scene": {"kind": "box", "particles": "many"}}"#).unwrap();
    let out = granflow().arg("validate").arg(&malformed).output().unwrap();
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("scene.particles: invalid type"));
}

#[test]
fn run_writes_the_result_files() {
    let dir = temp_dir("run");
    let spec = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("examples/box-elastic.json");
    let out_dir = dir.join("out");
    let out = granflow().args(["run", "--quiet"]).arg(&spec).arg("--out").arg(&out_dir).output().unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let summary = read_summary(&out_dir).unwrap();
    assert_eq!(summary.status, Status::Succeeded);
    let positive = [
        ("events", summary.events as f64),
        ("collisions", summary.collisions as f64),
        ("wall_seconds", summary.wall_seconds),
        ("events_per_second", summary.events_per_second),
        ("peak_memory_bytes", summary.peak_memory_bytes.map_or(0.0, |b| b as f64)),
        ("pressure_reduced", summary.pressure_reduced.unwrap_or(0.0)),
        ("mean_free_time", summary.mean_free_time.unwrap_or(0.0)),
    ];
    for (field, x) in positive {
        assert!(x > 0.0, "{field}: {x}");
    }
    assert!(summary.energy.residual.abs() < 1e-10);
    let energy = std::fs::read_to_string(out_dir.join("energy.csv")).unwrap();
    assert!(energy.starts_with("t,translational,rotational,dissipated,plate_work"));
    let temperature = std::fs::read_to_string(out_dir.join("temperature.csv")).unwrap();
    assert!(temperature.starts_with("t,t_translational,t_rotational"));
    assert!(temperature.lines().count() > 100);
    let xyz = std::fs::read_to_string(out_dir.join("final_state.xyz")).unwrap();
    assert_eq!(xyz.lines().next().unwrap(), "4000");
    assert_eq!(xyz.lines().count(), 4002);
}

#[test]
fn a_failed_run_exits_1_and_keeps_its_files() {
    let dir = temp_dir("fail");
    let spec = dir.join("collapse.json");
    std::fs::write(
        &spec,
        r#"{"scene": {"kind": "box", "particles": 1000, "diameter": 1.0, "solid_fraction": 0.3, "temperature": 1.0},
        "material": {"restitution": {"model": "constant", "e0": 0.1}},
        "run": {"until": {"collisions_per_particle": 2000}, "max_wall_seconds": 60}}"#,
    )
    .unwrap();
    let out_dir = dir.join("out");
    let out = granflow().args(["run", "--quiet"]).arg(&spec).arg("--out").arg(&out_dir).output().unwrap();
    assert_eq!(out.status.code(), Some(1));
    let summary = read_summary(&out_dir).unwrap();
    assert_eq!(summary.status, Status::Failed);
    assert_eq!(summary.error.unwrap().code, "inelastic_collapse");
    assert!(out_dir.join("energy.csv").exists());
}

#[test]
fn version_and_help() {
    let out = granflow().arg("--version").output().unwrap();
    assert!(String::from_utf8_lossy(&out.stdout).starts_with("granflow "));
    let out = granflow().args(["run", "--help"]).output().unwrap();
    let help = String::from_utf8_lossy(&out.stdout);
    assert!(help.contains("--out") && help.contains("--quiet"));
}

/// A run restarted from another's `final_state.xyz` starts exactly where it ended
/// (positions, velocities, spins and the plates' hemispheres).
#[test]
fn restart_continues_from_the_final_state() {
    let dir = temp_dir("restart");
    let scene = r#""kind": "couette", "particles": 300, "solid_fraction": 0.4, "gap": 0.024,
        "wall_spheres_per_side": 8, "shear_rate": 10.0, "temperature": 1e-3"#;
    let first = dir.join("first.json");
    std::fs::write(
        &first,
        format!(r#"{{"scene": {{{scene}}}, "material": {{"friction": 0.3}}, "run": {{"until": {{"t_star": 2.0}}}}}}"#),
    )
    .unwrap();
    let out1 = dir.join("out1");
    let status = granflow().args(["run", "--quiet"]).arg(&first).arg("--out").arg(&out1).status().unwrap();
    assert!(status.success());
    let second = dir.join("second.json");
    std::fs::write(
        &second,
        format!(
            r#"{{"scene": {{{scene}, "initial": {{"kind": "restart", "path": "out1/final_state.xyz"}}}},
                "material": {{"friction": 0.3}}, "run": {{"until": {{"t_star": 1.0}}}}}}"#
        ),
    )
    .unwrap();
    let out2 = dir.join("out2");
    let out = granflow().args(["run", "--quiet"]).arg(&second).arg("--out").arg(&out2).output().unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let energy = |d: &std::path::Path, last: bool| -> Vec<f64> {
        let text = std::fs::read_to_string(d.join("energy.csv")).unwrap();
        let line = if last { text.lines().last().unwrap() } else { text.lines().nth(1).unwrap() };
        line.split(',').map(|x| x.parse().unwrap()).collect()
    };
    let (end, start) = (energy(&out1, true), energy(&out2, false));
    // translational and rotational kinetic energy carry over bit for bit
    assert_eq!(end[1], start[1]);
    assert_eq!(end[2], start[2]);
    assert_eq!(read_summary(&out2).unwrap().overlap.corrections, 0);

    // a restart that does not fit the spec is refused with the reason
    let bad = dir.join("bad.json");
    std::fs::write(
        &bad,
        r#"{"scene": {"kind": "couette", "particles": 301, "solid_fraction": 0.4, "gap": 0.024,
            "wall_spheres_per_side": 8, "initial": {"kind": "restart", "path": "out1/final_state.xyz"}}}"#,
    )
    .unwrap();
    let out = granflow().args(["run", "--quiet"]).arg(&bad).arg("--out").arg(dir.join("out3")).output().unwrap();
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("300 particles"));
}

#[test]
fn version_and_help_document_every_flag() {
    let out = granflow().arg("--version").output().unwrap();
    assert_eq!(String::from_utf8_lossy(&out.stdout).trim(), format!("granflow {}", env!("CARGO_PKG_VERSION")));
    for (command, flags) in [
        ("run", &["--out", "--quiet"][..]),
        ("validate", &[][..]),
        ("sweep", &["--out", "--jobs", "--columns"][..]),
        (
            "serve",
            &[
                "--http",
                "--grpc",
                "--token-file",
                "--data",
                "--store",
                "--lease-seconds",
                "--workers",
                "--max-particles",
                "--max-job-seconds",
            ][..],
        ),
        ("worker", &["--store", "--lease-seconds", "--workers", "--exit-when-empty", "--max-particles"][..]),
    ] {
        let out = granflow().args([command, "--help"]).output().unwrap();
        assert!(out.status.success());
        let help = String::from_utf8_lossy(&out.stdout);
        for flag in flags {
            // each flag with a sentence of its own, beside it or (when clap wraps) below
            let lines: Vec<&str> = help.lines().collect();
            let at = lines.iter().position(|l| l.trim_start().starts_with(flag)).unwrap_or_else(|| panic!("{help}"));
            let words = |k: usize| lines.get(k).map_or(0, |l| l.split_whitespace().count());
            let below = lines.get(at + 1).is_some_and(|l| !l.trim_start().starts_with('-'));
            assert!(words(at) > 3 || (below && words(at + 1) > 3), "{command} {flag} undocumented: {}", lines[at]);
        }
    }
}

/// SIGTERM (or SIGINT) stops a run as `canceled`: the process exits with 1 and
/// writes every result file up to the moment it stopped.
#[test]
fn a_signal_cancels_a_run_and_keeps_its_files() {
    let dir = temp_dir("signal");
    let spec = dir.join("long.json");
    std::fs::write(
        &spec,
        r#"{"scene": {"kind": "box", "particles": 2000, "solid_fraction": 0.3},
            "material": {"restitution": {"model": "constant", "e0": 1.0}},
            "run": {"until": {"collisions_per_particle": 1e7}}}"#,
    )
    .unwrap();
    let out_dir = dir.join("out");
    let mut child = granflow()
        .args(["run", "--quiet"])
        .arg(&spec)
        .arg("--out")
        .arg(&out_dir)
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    // well into the run (the box packs in milliseconds), then the signal
    std::thread::sleep(std::time::Duration::from_millis(1500));
    let killed = Command::new("kill").args(["-TERM", &child.id().to_string()]).status().unwrap();
    assert!(killed.success());
    // a run that ignored the signal would go on for hours: wait a minute at most
    let status = (0..600)
        .find_map(|_| {
            std::thread::sleep(std::time::Duration::from_millis(100));
            child.try_wait().unwrap()
        })
        .unwrap_or_else(|| {
            let _ = child.kill();
            panic!("the run did not stop within a minute of SIGTERM")
        });
    assert_eq!(status.code(), Some(1));
    let summary = read_summary(&out_dir).unwrap();
    assert_eq!(summary.status, Status::Canceled);
    assert!(summary.collisions > 0);
    assert!(summary.energy.residual.abs() < 1e-9);
    for file in ["energy.csv", "temperature.csv", "final_state.xyz"] {
        assert!(out_dir.join(file).exists(), "{file} missing");
    }
    let mut err = String::new();
    std::io::Read::read_to_string(&mut child.stderr.take().unwrap(), &mut err).unwrap();
    assert!(err.contains("canceled by a signal"), "{err}");
}

/// A token given but blank is refused (it would have turned authentication off
/// without a word).
#[test]
fn a_blank_token_is_refused() {
    let out = granflow()
        .args(["serve", "--http", "127.0.0.1:0", "--grpc", "127.0.0.1:0", "--data"])
        .arg(std::env::temp_dir().join(format!("granflow-blank-token-{}", std::process::id())))
        .env("GRANFLOW_TOKEN", "   ")
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("blank"), "{}", String::from_utf8_lossy(&out.stderr));
}

/// `granflow sweep` runs each point into its folder and tabulates them; run again, it
/// keeps every point (same spec) and writes the same table; a bad point exits 2 and
/// names its field and place before anything runs.
#[test]
fn sweep_runs_every_point_and_writes_the_table() {
    let dir = temp_dir("sweep");
    let spec = dir.join("base.json");
    std::fs::write(
        &spec,
        r#"{"scene": {"kind": "box", "particles": 300, "diameter": 1.0, "density": 1.909859317102744,
            "solid_fraction": 0.3, "temperature": 1.0},
            "material": {"restitution": {"model": "constant", "e0": 1.0}},
            "run": {"until": {"collisions_per_particle": 5}}}"#,
    )
    .unwrap();
    let axes = dir.join("axes.json");
    std::fs::write(&axes, r#"{"scene.solid_fraction": [0.2, 0.3], "run.seed": {"count": 2}}"#).unwrap();
    let out_dir = dir.join("out");
    let sweep = || {
        granflow().arg("sweep").arg(&spec).arg(&axes).arg("--out").arg(&out_dir).args(["--jobs", "2"]).output().unwrap()
    };
    let out = sweep();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let table = std::fs::read_to_string(out_dir.join("table.csv")).unwrap();
    let lines: Vec<&str> = table.lines().collect();
    assert_eq!(lines.len(), 5, "{table}");
    assert!(lines[0].starts_with("point,job,status,run.seed,scene.solid_fraction,wall_seconds,collisions"), "{table}");
    // the axes in sorted order, the last fastest
    assert!(lines[3].starts_with("2,point-0002,succeeded,2,0.2,"), "{table}");
    assert_eq!(read_summary(&out_dir.join("runs/point-0003")).unwrap().scene.solid_fraction, 0.3);

    let again = sweep();
    assert!(again.status.success());
    assert_eq!(String::from_utf8_lossy(&again.stderr).matches("kept from an earlier run").count(), 4);
    let json: serde_json::Value = serde_json::from_slice(&std::fs::read(out_dir.join("table.json")).unwrap()).unwrap();
    assert_eq!(json["rows"].as_array().unwrap().len(), 4);

    std::fs::write(&axes, r#"{"scene.solid_fraction": [0.3, 0.8]}"#).unwrap();
    let bad = sweep();
    assert_eq!(bad.status.code(), Some(2));
    let err = String::from_utf8_lossy(&bad.stderr);
    assert!(
        err.contains("points[1].scene.solid_fraction = 0.8") && err.contains("(at scene.solid_fraction = 0.8)"),
        "{err}"
    );
}

/// A worker refuses the embedded store (it belongs to one server) and any store it
/// cannot open, with exit code 2 and the reason.
#[test]
fn a_worker_needs_a_shared_store() {
    let dir = temp_dir("worker");
    let out = granflow().args(["worker", "--store"]).arg(&dir).output().unwrap();
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("a worker needs a shared store"));
    let out = granflow().args(["worker"]).env_remove("GRANFLOW_STORE").output().unwrap();
    assert_eq!(out.status.code(), Some(2));
    let out = granflow()
        .args(["worker", "--store", "postgres://x@127.0.0.1:5432/x", "--lease-seconds", "0"])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("--lease-seconds 0"));
}

/// What an operator gets wrong is named at once, with the limit or the cause: a
/// thousand times too many workers (it panicked "failed to spawn thread"), a
/// PostgreSQL database that does not exist (it said "timed out waiting for
/// connection" after 10 s), a diameter whose volume underflows (it blamed
/// `scene.particles`).
#[test]
fn operator_mistakes_are_named_with_their_cause() {
    let out = granflow()
        .args(["serve", "--workers", "100000", "--http", "localhost:0", "--grpc", "localhost:0", "--data"])
        .arg(temp_dir("workers"))
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("at most 1024"), "{}", String::from_utf8_lossy(&out.stderr));
    let start = std::time::Instant::now();
    let out = granflow()
        .args(["worker", "--store", "postgres://root@127.0.0.1:5432/granflow_no_such_database"])
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{err}");
    assert!(err.contains("granflow_no_such_database"), "{err}");
    assert!(start.elapsed() < std::time::Duration::from_secs(8), "it waited out the pool: {err}");
    let dir = temp_dir("diameter");
    let tiny = dir.join("tiny.json");
    std::fs::write(&tiny, r#"{"scene": {"kind": "box", "particles": 1000, "diameter": 1e-200}}"#).unwrap();
    let out = granflow().arg("validate").arg(&tiny).output().unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2));
    assert!(err.contains("scene.diameter") && !err.contains("scene.particles"), "{err}");
}
