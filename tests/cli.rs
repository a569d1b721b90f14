//! The `granflow` binary: exit codes, error messages and result files.

use std::path::PathBuf;
use std::process::Command;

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
    let summary: serde_json::Value =
        serde_json::from_slice(&std::fs::read(out_dir.join("summary.json")).unwrap()).unwrap();
    assert_eq!(summary["status"], "succeeded");
    for key in [
        "events",
        "collisions",
        "wall_seconds",
        "events_per_second",
        "peak_memory_bytes",
        "pressure_reduced",
        "mean_free_time",
    ] {
        assert!(summary[key].as_f64().is_some_and(|x| x > 0.0), "{key}: {}", summary[key]);
    }
    assert!(summary["energy"]["residual"].as_f64().unwrap().abs() < 1e-10);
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
    let summary: serde_json::Value =
        serde_json::from_slice(&std::fs::read(out_dir.join("summary.json")).unwrap()).unwrap();
    assert_eq!(summary["status"], "failed");
    assert_eq!(summary["error"]["code"], "inelastic_collapse");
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
