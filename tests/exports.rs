//! The exports read back by independent readers (tests/exports/read_back.py: pyarrow
//! for Parquet, pandas for CSV, ASE for the LAMMPS dump and extended XYZ) hold exactly
//! the values of the run. `.ci/run` installs the readers from PyPI and sets
//! GRANFLOW_E2E=1, which makes their absence a failure; elsewhere the test skips.

mod common;

use granflow::results;
use serde_json::{json, Value};

fn readers_ready() -> Result<(), String> {
    let probe = std::process::Command::new("python3").args(["-c", "import ase, pandas, pyarrow"]).output();
    match probe {
        Ok(out) if out.status.success() => Ok(()),
        Ok(out) => Err(String::from_utf8_lossy(&out.stderr).trim().to_owned()),
        Err(e) => Err(format!("no python3: {e}")),
    }
}

fn floats(v: &Value) -> Vec<f64> {
    v.as_array().unwrap().iter().map(|x| x.as_f64().unwrap()).collect()
}

#[test]
fn independent_readers_see_exactly_what_the_run_wrote() {
    if let Err(why) = readers_ready() {
        assert!(std::env::var("GRANFLOW_E2E").is_err(), "GRANFLOW_E2E is set but {why}");
        eprintln!("SKIPPED export read-back test: {why}");
        return;
    }
    // rough spheres, so the spins are not all zero
    let outcome = common::run(json!({
        "scene": {"kind": "couette", "particles": 300, "solid_fraction": 0.4, "gap": 0.024,
                  "wall_spheres_per_side": 8, "shear_rate": 10.0, "temperature": 1e-3},
        "material": {"friction": 0.3, "beta0": 0.2},
        "run": {"until": {"t_star": 4.0}}
    }));
    let dir = std::env::temp_dir().join(format!("granflow-exports-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    results::write(&dir, &outcome).unwrap();
    let script = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/exports/read_back.py");
    let out = std::process::Command::new("python3").arg(script).arg(&dir).output().unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let seen: Value = serde_json::from_slice(&out.stdout).unwrap();

    // Parquet and CSV: every stress sample, bit for bit
    let stress = &outcome.stress;
    assert_eq!(stress.len(), 80);
    for table in ["stress_parquet", "stress_csv"] {
        let t = &seen[table];
        assert_eq!(floats(&t["t_star"]), stress.iter().map(|r| r.t_star).collect::<Vec<_>>(), "{table}");
        assert_eq!(floats(&t["p_top"]), stress.iter().map(|r| r.p_top).collect::<Vec<_>>(), "{table}");
        assert_eq!(floats(&t["p_star_bottom"]), stress.iter().map(|r| r.p_star_bottom).collect::<Vec<_>>());
    }
    let energy = &seen["energy_parquet"];
    assert_eq!(floats(&energy["dissipated"]), outcome.series.iter().map(|r| r.dissipated).collect::<Vec<_>>());

    // snapshots: positions of grains then hemispheres, the cell, the periodic axes
    let state = &outcome.final_state;
    let expected: Vec<[f64; 3]> =
        state.positions.iter().chain(state.walls.iter().map(|(r, _)| r)).map(|r| [r.x, r.y, r.z]).collect();
    for format in ["dump", "xyz"] {
        let s = &seen[format];
        let positions: Vec<[f64; 3]> =
            s["positions"].as_array().unwrap().iter().map(|p| floats(p).try_into().unwrap()).collect();
        assert_eq!(positions, expected, "{format}");
        assert_eq!(floats(&s["cell"]), state.lengths, "{format}");
        assert_eq!(s["pbc"], json!([true, true, false]), "{format}");
    }
    let grains = state.positions.len();
    let types: Vec<u64> = seen["dump"]["types"].as_array().unwrap().iter().map(|t| t.as_u64().unwrap()).collect();
    assert!(types[..grains].iter().all(|&t| t == 1) && types[grains..].iter().all(|&t| t == 2));
    assert_eq!(seen["xyz"]["symbols"], json!(["W", "X"]));
    let omega: Vec<[f64; 3]> =
        seen["xyz"]["omega"].as_array().unwrap().iter().map(|w| floats(w).try_into().unwrap()).collect();
    let spins: Vec<[f64; 3]> = state.spins.iter().map(|w| [w.x, w.y, w.z]).collect();
    assert_eq!(&omega[..grains], &spins[..]);
    assert!(spins.iter().any(|w| w.iter().any(|x| *x != 0.0)), "rough spheres spin");
}

/// `summary.json` is typed both ways: a run's summary reads back as the `Summary` it
/// was written from, to the bit, and every summary committed under `docs/` (the
/// paper study's, the other studies') reads as one, so a renamed field fails here.
#[test]
fn summaries_read_back_typed() {
    let dir = std::env::temp_dir().join(format!("granflow-summary-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let spec = common::spec(serde_json::json!({
        "scene": {"kind": "couette", "particles": 300, "solid_fraction": 0.4, "gap": 0.024,
                  "wall_spheres_per_side": 8, "shear_rate": 10.0, "temperature": 1e-3},
        "material": {"friction": 0.2},
        "run": {"until": {"t_star": 1.0}}
    }));
    let mut outcome =
        granflow::job::run(&spec, granflow::spec::Capacity::default(), None, &mut |_| granflow::job::Control::Continue)
            .unwrap();
    granflow::results::write_run(&dir, &mut outcome).unwrap();
    let read = granflow::results::read_summary(&dir).unwrap();
    assert_eq!(serde_json::to_string(&read).unwrap(), serde_json::to_string(&outcome.summary).unwrap());
    assert_eq!(read.stress.as_ref().map(|s| s.top.mean), outcome.summary.stress.as_ref().map(|s| s.top.mean));
    let _ = std::fs::remove_dir_all(&dir);
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("docs");
    let mut read = 0;
    for runs in ["paper/runs", "studies/stability-runs", "studies/order-melt-runs"] {
        for entry in std::fs::read_dir(root.join(runs)).unwrap() {
            let run = entry.unwrap().path();
            if run.join("summary.json").exists() {
                granflow::results::read_summary(&run).unwrap_or_else(|e| panic!("{e}"));
                read += 1;
            }
        }
    }
    assert!(read >= 100, "{read} committed summaries");
}
