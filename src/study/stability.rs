//! The stability study, `granflow study stability`: a matrix of stiff and extreme
//! cases, each changed in one thing from a small Couette cell, a box or the paper's
//! ordered start, and a report of how each ended (finished, or its
//! typed failure) and at what cost (`docs/studies/stability.md`): t* per wall second, events per particle per unit
//! t*, the largest overlap, the energy residual, hop kicks and the free times inside
//! a contact. Specs that cannot be built are listed with the errors validation gives.

use std::fmt::Write as _;
use std::path::Path;

use serde_json::{json, Value};

use super::document::table;
use super::{merge, Case, Ended, Plan, StudyError};
use crate::job::{Status, Summary};
use crate::results::{self, write_atomic};
use crate::spec::{Capacity, InitialSpec, JobSpec, SceneKind, Until};

/// The paper's ordered state, made by `granflow study paper` and committed.
const ORDERED_START: &str = "docs/paper/runs/order-r1/final_state.xyz";

/// Wall-time limit of each case: a case that cannot finish in it is `stalled`
/// early or ends at the limit, typed either way.
const CASE_SECONDS: f64 = 90.0;

/// The small Couette cell every Couette row changes one thing of.
fn couette() -> Value {
    json!({
        "scene": {"kind": "couette", "particles": 1000, "solid_fraction": 0.5, "gap": 0.03,
                  "shear_rate": 10.0, "temperature": 1e-3},
        "material": {"restitution": {"model": "velocity_dependent", "e0": 0.84}},
        "run": {"until": {"t_star": 10.0}, "seed": 1, "max_wall_seconds": CASE_SECONDS},
        "observe": {"q6": {"every_t_star": 0.5}, "profiles": {"every_t_star": 1.0}}
    })
}

/// The paper's cell from its ordered state (φ = 0.568, 4296 spheres).
fn ordered() -> Value {
    json!({
        "scene": {"kind": "couette", "particles": 4296, "diameter": 0.004, "density": 2500.0,
                  "solid_fraction": 0.5395, "gap": 0.041, "wall_spheres_per_side": 20, "wall_jitter": 0.25,
                  "shear_rate": 4.0, "initial": {"kind": "restart", "path": ORDERED_START}},
        "material": {"restitution": {"model": "velocity_dependent", "e0": 0.93}},
        "run": {"until": {"t_star": 3.0}, "seed": 1, "max_wall_seconds": CASE_SECONDS},
        "observe": {"q6": {"every_t_star": 0.5}, "profiles": {"every_t_star": 1.0}}
    })
}

/// A periodic box of elastic spheres at φ = 0.45.
fn periodic_box() -> Value {
    json!({
        "scene": {"kind": "box", "particles": 4000, "diameter": 1.0, "density": 1.909859317102744,
                  "solid_fraction": 0.45, "temperature": 1.0},
        "material": {"restitution": {"model": "constant", "e0": 1.0}},
        "run": {"until": {"collisions_per_particle": 50}, "seed": 1, "max_wall_seconds": CASE_SECONDS}
    })
}

/// The axis whose rows also get a table of their observables.
const TC_SWEEP: &str = "TC model: t_c against its error (the Couette cell at e = 0.4, constant)";

/// (axis, case name, base, patch) of every row, in the report's order.
fn matrix() -> Vec<(&'static str, String, Value, Value)> {
    let mut rows = Vec::new();
    let mut add = |axis: &'static str, name: String, base: Value, patch: Value| rows.push((axis, name, base, patch));
    for phi in [0.3, 0.45, 0.55] {
        add("φ, random start", format!("phi{phi}"), couette(), json!({"scene": {"solid_fraction": phi}}));
    }
    for phi in [0.6, 0.62] {
        add("φ, random start", format!("box-phi{phi}"), periodic_box(), json!({"scene": {"solid_fraction": phi}}));
    }
    add("φ, the paper's ordered start", "ordered".into(), ordered(), json!({}));
    add("φ, the paper's ordered start", "ordered-gamma13".into(), ordered(), json!({"scene": {"shear_rate": 13.0}}));
    for e0 in [1.0, 0.7, 0.4, 0.1] {
        add(
            "e0, constant",
            format!("e{e0}-constant"),
            couette(),
            json!({"material": {"restitution": {"model": "constant", "e0": e0}}}),
        );
    }
    for e0 in [0.93, 0.5, 0.1] {
        add(
            "e0, velocity-dependent",
            format!("e{e0}-velocity"),
            couette(),
            json!({"material": {"restitution": {"e0": e0}}}),
        );
    }
    for mu in [0.1, 0.5, 1.0] {
        add("μ (β0 = 0)", format!("mu{mu}"), couette(), json!({"material": {"friction": mu}}));
    }
    for beta0 in [-1.0, 0.5] {
        add("β0 (μ = 0.5)", format!("beta{beta0}"), couette(), json!({"material": {"friction": 0.5, "beta0": beta0}}));
    }
    for gamma in [0.25, 1.0, 100.0] {
        add("γ (s⁻¹)", format!("gamma{gamma}"), couette(), json!({"scene": {"shear_rate": gamma}}));
    }
    let bed = |tc: Value| {
        json!({"scene": {"shear_rate": 0.5, "drive": "top", "gravity": 9.81, "solid_fraction": 0.3},
               "material": {"tc": tc}, "run": {"until": {"t_star": 0.5}}})
    };
    add("gravity, a resting bed", "bed-no-tc".into(), couette(), bed(Value::Null));
    add("gravity, a resting bed", "bed-tc20us".into(), couette(), bed(json!(20e-6)));
    add("gravity, a resting bed", "bed-tc2us".into(), couette(), bed(json!(2e-6)));
    for force in [0.01, 0.1, 1.0, 10.0] {
        add(
            "load control (N, top plate)",
            format!("load{force}N"),
            couette(),
            json!({"scene": {"drive": "top", "load": {"force": force}}, "run": {"until": {"t_star": 3.0}}}),
        );
    }
    for n in [100u64, 1_000, 10_000, 100_000, 1_000_000] {
        let per_particle = if n >= 100_000 { 5 } else { 50 };
        add(
            "N, elastic box",
            format!("box-n{n}"),
            periodic_box(),
            json!({"scene": {"particles": n}, "run": {"until": {"collisions_per_particle": per_particle}}}),
        );
    }
    // as many hemispheres as fit on each plate (the field's default)
    for n in [200u64, 4000] {
        add("N, Couette cell", format!("couette-n{n}"), couette(), json!({"scene": {"particles": n}}));
    }
    let cooling = |tc: Value| {
        json!({"material": {"restitution": {"model": "constant", "e0": 0.3}, "tc": tc},
               "run": {"until": {"collisions_per_particle": 200}}, "scene": {"particles": 2000}})
    };
    add("TC model, a cooling box (e = 0.3)", "cooling-no-tc".into(), periodic_box(), cooling(Value::Null));
    add("TC model, a cooling box (e = 0.3)", "cooling-tc".into(), periodic_box(), cooling(json!(1e-3)));
    // the Couette cell at e = 0.4 collapses without TC: t_c from below the Hertz
    // contact duration (≈ 20 µs) to about a mean free time
    for tc in [2e-7, 2e-6, 2e-5, 2e-4, 2e-3] {
        add(
            TC_SWEEP,
            format!("tc{tc}"),
            couette(),
            json!({"material": {"restitution": {"model": "constant", "e0": 0.4}, "tc": tc}}),
        );
    }
    rows
}

/// Specs no run can be made of: the report lists the errors validation gives.
fn refused() -> Vec<(&'static str, Value)> {
    let mut dense = couette();
    merge(&mut dense, &json!({"scene": {"solid_fraction": 0.6}}));
    let mut densest = periodic_box();
    merge(&mut densest, &json!({"scene": {"solid_fraction": 0.64}}));
    let mut heavy = couette();
    merge(&mut heavy, &json!({"scene": {"drive": "top", "load": {"force": 1e7}}}));
    vec![
        ("φ = 0.6 from random, Couette cell", dense),
        ("φ = 0.64 from random, box", densest),
        ("a load of 10⁷ N", heavy),
    ]
}

/// The stability matrix with its report in `out`: its runs go to `out/stability-runs`, its report to
/// `out/stability.md`.
pub fn plan(out: &Path, quick: bool) -> Result<Plan, StudyError> {
    Ok(Plan {
        name: "stability",
        cases: cases(quick)?,
        runs: out.join("stability-runs"),
        report,
        written: out.join("stability.md"),
    })
}

/// The matrix's cases; `quick` shrinks each to a second or so (the pipeline, not
/// the physics).
pub fn cases(quick: bool) -> Result<Vec<Case>, StudyError> {
    matrix()
        .into_iter()
        .map(|(_, name, mut spec, patch)| {
            merge(&mut spec, &patch);
            let mut spec = JobSpec::from_json(&spec.to_string())
                .map_err(|e| StudyError::Case { case: name.clone(), message: e.to_string() })?;
            if quick {
                shrink(&mut spec);
            }
            Ok(Case::new(name, spec))
        })
        .collect()
}

fn shrink(spec: &mut JobSpec) {
    let restart = matches!(spec.scene.initial, InitialSpec::Restart { .. });
    if !restart && spec.scene.particles > 500 {
        super::smaller_cell(spec, 500);
    }
    spec.run.until = Some(match spec.scene.kind {
        SceneKind::Box => Until::CollisionsPerParticle(2.0),
        _ if restart => Until::TStar(0.05),
        _ => Until::TStar(0.5),
    });
    spec.run.max_wall_seconds = Some(10.0);
}

fn sci(x: Option<f64>) -> String {
    x.map_or("–".into(), |x| format!("{x:.2e}"))
}

/// One row of the table from a case's summary.
fn row(name: &str, summary: &Summary) -> Vec<String> {
    let n = summary.scene.particles.max(1) as f64;
    let wall = summary.wall_seconds.max(1e-9);
    let t_star = summary.t_star;
    let events = summary.events as f64;
    let outcome = match summary.status {
        Status::Succeeded => "finished".to_string(),
        status => format!("{}: `{}`", status.name(), summary.error.as_ref().map_or("?", |e| e.code.as_str())),
    };
    let reached = match t_star {
        Some(x) => format!("t* {x:.3}"),
        None => format!("{:.1} coll./particle", summary.collisions as f64 * 2.0 / n),
    };
    vec![
        name.to_string(),
        outcome,
        reached,
        format!("{wall:.1}"),
        t_star.map_or("–".into(), |x| format!("{:.3}", x / wall)),
        t_star.filter(|&x| x > 0.0).map_or("–".into(), |x| format!("{:.0}", events / n / x)),
        sci(Some(summary.overlap.max_relative)),
        sci(Some(summary.energy.residual.abs())),
        format!("{:.0}", summary.overlap.hop_kicks),
        summary.free_times.as_ref().map_or("–".into(), |f| format!("{:.1} %", 100.0 * f.shorter_than_contact)),
        summary.progress.cluster.as_ref().map_or("–".into(), |c| format!("{:.1} %", 100.0 * c.fraction_of_particles)),
    ]
}

/// The row of a case whose summary does not read.
fn unreadable(name: &str, e: &StudyError) -> Vec<String> {
    let mut cells = vec![name.to_string(), format!("summary unreadable: {e}")];
    cells.resize(HEADER.len(), "–".into());
    cells
}

/// The summary of the case `name`.
fn read_summary(runs: &Path, name: &str) -> Result<Summary, StudyError> {
    let dir = runs.join(name);
    results::read_summary(&dir).map_err(|message| StudyError::Files { path: dir.join("summary.json"), message })
}

const HEADER: [&str; 11] = [
    "case",
    "outcome",
    "reached",
    "wall s",
    "t* per wall s",
    "events per particle per t*",
    "largest overlap (σ)",
    "energy residual (abs.)",
    "hop kicks",
    "free times < t_contact",
    "half the collisions on",
];

/// Writes `out/stability.md` from the runs in `runs/` (and `out/stability-findings.md`,
/// written by hand, after the tables).
pub fn report(runs: &Path, out: &Path, ended: &Ended, quick: bool) -> Result<(), StudyError> {
    let mut md = String::new();
    let _ = writeln!(md, "# Stability: stiff and extreme cases\n");
    intro(&mut md, out, quick);
    let cases = matrix();
    let mut first = 0;
    while first < cases.len().min(ended.len()) {
        let axis = cases[first].0;
        let end = first + cases[first..].iter().take_while(|c| c.0 == axis).count();
        let _ = writeln!(md, "\n## {axis}\n");
        let rows = (first..end.min(ended.len())).map(|k| case_row(runs, &cases[k].1, &ended[k]));
        table(&mut md, &HEADER, rows);
        first = end;
    }
    tc_table(&mut md, runs, ended);
    let _ = writeln!(md, "\n## Refused at submission\n");
    table(
        &mut md,
        &["spec", "errors"],
        refused().into_iter().map(|(what, spec)| vec![what.to_string(), refusal(&spec)]),
    );
    let findings = out.join("stability-findings.md");
    if let Ok(text) = std::fs::read_to_string(&findings) {
        let _ = writeln!(md, "\n{text}");
    }
    std::fs::create_dir_all(out).map_err(super::io(out))?;
    write_atomic(out, "stability.md", md.as_bytes()).map_err(super::io(out))
}

/// What the matrix varies and what its columns say.
fn intro(md: &mut String, out: &Path, quick: bool) {
    let _ = writeln!(
        md,
        "Made by `granflow study stability --out {}`{}. Each case changes one thing of a small \
         Couette cell (1000 smooth spheres, φ = 0.5, e0 = 0.84 velocity-dependent, γ = 10 s⁻¹, \
         t* = 10), of the paper's cell from its ordered state (`{ORDERED_START}`, t* = 3) or of \
         an elastic box (4000 spheres, φ = 0.45), each with a wall-time limit of {CASE_SECONDS} s. \
         Columns: how it ended (finished, or the typed failure of docs/service.md's error codes); \
         what it reached; the events per particle per unit t*; the largest overlap at a \
         collision; the energy residual (energy in − out − stored, over the initial energy); \
         hop kicks (resting particles lifted off a floor); the free times shorter than the \
         Hertz contact duration of the impact that ends them (where this is not small the \
         hard-sphere model does not apply; paper fig. 1: under 3 %); and the share of \
         particles that took half of the last window's collisions.\n",
        out.display(),
        if quick { " --quick (a reduced matrix: it checks the pipeline, not the physics)" } else { "" }
    );
}

/// A case's row of the matrix, or why it could not run.
fn case_row(runs: &Path, name: &str, result: &Result<super::Finished, StudyError>) -> Vec<String> {
    match result {
        // a summary that no longer reads (a field of an older version, or a number
        // written as null) is one row's problem, not the report's
        Ok(_) => match read_summary(runs, name) {
            Ok(summary) => row(name, &summary),
            Err(e) => unreadable(name, &e),
        },
        Err(e) => {
            let why = match e {
                StudyError::Case { message, .. } => message.clone(),
                e => e.to_string(),
            };
            let mut cells = vec![name.to_string(), format!("could not run: {why}")];
            cells.resize(HEADER.len(), "–".into());
            cells
        }
    }
}

/// The observables of the t_c sweep against t_c.
fn tc_table(md: &mut String, runs: &Path, ended: &Ended) {
    let _ = writeln!(md, "\n### The observables against t_c\n");
    let _ = writeln!(
        md,
        "The TC model makes a collision elastic when it comes within t_c of a particle's \
         previous one; t_c changes the physics, so its cost is read against what it \
         changes. Means over the second half of each run.\n"
    );
    let header = [
        "t_c (s)",
        "outcome",
        "t* per wall s",
        "P* top",
        "P* bottom",
        "Q6 final",
        "PDF best fit",
        "free times < t_contact",
    ];
    let mut rows = Vec::new();
    for ((axis, name, _, patch), result) in matrix().iter().zip(ended) {
        if *axis != TC_SWEEP || result.is_err() {
            continue;
        }
        let Ok(summary) = read_summary(runs, name) else { continue };
        let cells = row(name, &summary);
        let fixed = |x: Option<f64>| x.map_or("–".into(), |x| format!("{x:.4}"));
        rows.push(vec![
            format!("{:.0e}", patch["material"]["tc"].as_f64().unwrap_or(0.0)),
            cells[1].clone(),
            cells[4].clone(),
            sci(summary.stress.as_ref().map(|s| s.top.mean)),
            sci(summary.stress.as_ref().map(|s| s.bottom.mean)),
            fixed(summary.q6.and_then(|q| q.last)),
            summary.stress.as_ref().and_then(|s| s.top.best_fit).map_or("–", |f| f.name()).to_string(),
            cells[9].clone(),
        ]);
    }
    table(md, &header, rows);
}

/// Every error a spec that must be refused gets, as one cell.
fn refusal(spec: &Value) -> String {
    let errors = match JobSpec::from_json(&spec.to_string()) {
        Ok(s) => match crate::scene::derive(&s, Capacity::default()) {
            Ok(_) => "accepted (the report expects a refusal)".to_string(),
            Err(errors) => errors
                .iter()
                .map(|e| format!("`{}` = {}: {}", e.path, e.value, e.allowed))
                .collect::<Vec<_>>()
                .join("; "),
        },
        Err(e) => e.to_string(),
    };
    errors.replace('|', "\\|")
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A case whose summary does not read (a number written as null: serde's NaN)
    /// is one row that says so, and the report goes on.
    #[test]
    fn an_unreadable_summary_is_one_row() {
        let runs = std::env::temp_dir().join(format!("granflow-stability-row-{}", std::process::id()));
        std::fs::create_dir_all(runs.join("bad")).unwrap();
        std::fs::write(runs.join("bad/summary.json"), r#"{"status": "succeeded", "wall_seconds": null}"#).unwrap();
        let finished = super::super::Finished {
            name: "bad".into(),
            status: Status::Succeeded,
            error: None,
            wall_seconds: 1.0,
            kept: false,
        };
        let cells = case_row(&runs, "bad", &Ok(finished));
        assert_eq!(cells.len(), HEADER.len());
        assert!(cells[1].starts_with("summary unreadable"), "{cells:?}");
        let _ = std::fs::remove_dir_all(&runs);
    }
}
