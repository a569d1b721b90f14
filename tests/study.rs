//! The paper study's pipeline on its reduced cell (`--quick`): every case runs after
//! the one it starts from, the report names every statement and draws every figure,
//! and a second run keeps the finished cases instead of running them again. This
//! checks the pipeline, not the physics (the full study's numbers are in
//! docs/paper/README.md).

mod common;

use granflow::job::Status;
use granflow::results::read_summary;
use granflow::study::{self, paper};

#[test]
fn quick_paper_study_runs_reports_and_resumes() {
    let out = std::env::temp_dir().join(format!("granflow-study-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&out);
    let runs = out.join("runs");
    let cases = paper::cases(true).unwrap();
    let ended = study::run(&cases, &runs, 2, &|_| {}).unwrap();
    assert_eq!(ended.len(), cases.len());
    for (case, result) in cases.iter().zip(&ended) {
        let finished = result.as_ref().unwrap_or_else(|e| panic!("{}: {e}", case.name));
        assert!(!finished.kept, "{}", case.name);
        // the quick load case may crush its small cell: a typed failure is a result
        if finished.status != Status::Succeeded {
            assert!(finished.error.is_some(), "{}: {:?} without an error code", case.name, finished.status);
        }
    }
    paper::report(&runs, &out, &ended, true).unwrap();
    let readme = std::fs::read_to_string(out.join("README.md")).unwrap();
    for figure in ["fig1", "fig2", "fig3", "fig4", "fig6", "fig8", "fig9", "fig10", "fig11", "fig12"] {
        assert!(readme.contains(&format!("(figures/{figure}.png)")), "{figure} missing from the report");
        let png = std::fs::read(out.join("figures").join(format!("{figure}.png"))).unwrap();
        let info = png::Decoder::new(std::io::Cursor::new(png)).read_info().unwrap().info().clone();
        assert!(info.width >= 600 && info.height >= 400, "{figure}: {}×{}", info.width, info.height);
    }
    // the table as data: every statement with a verdict of the three
    let statements: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("statements.json")).unwrap()).unwrap();
    let rows = statements.as_array().unwrap();
    for figure in [
        "sec. 3.1",
        "fig. 4a",
        "fig. 5a–b",
        "fig. 6",
        "fig. 7",
        "figs. 8a, 9b",
        "fig. 10",
        "fig. 11",
        "fig. 12",
        "fig. 1",
    ] {
        assert!(rows.iter().any(|r| r["figure"] == figure), "no statement of {figure}");
        assert!(readme.contains(&format!("| {figure} |")), "no row for {figure}");
    }
    for row in rows {
        assert!(["agrees", "differs", "no_result"].contains(&row["verdict"].as_str().unwrap()), "{row}");
    }
    for case in &cases {
        assert!(readme.contains(&format!("| {} |", case.name)), "{} missing from the runs table", case.name);
    }
    // a second run finds every case complete for the same spec
    let again = study::run(&cases, &runs, 2, &|_| {}).unwrap();
    assert!(again.iter().all(|r| r.as_ref().is_ok_and(|f| f.kept)));
    // as in a clone: only the files .gitignore lets in are left, and the report made
    // from them is the report made from every file
    let kept = committed_patterns();
    for case in &cases {
        for entry in std::fs::read_dir(runs.join(&case.name)).unwrap() {
            let name = entry.unwrap().file_name().to_string_lossy().into_owned();
            if !kept.iter().any(|(c, f)| wildcard(c, &case.name) && wildcard(f, &name)) {
                std::fs::remove_file(runs.join(&case.name).join(&name)).unwrap();
            }
        }
    }
    let ended = study::ended_before(&cases, &runs);
    assert!(study::without_series(&cases, &runs, &ended).is_empty());
    // the packed stress series hold only the reduced columns (half the size)
    let packed = std::fs::File::open(runs.join(&cases[0].name).join("stress.csv.gz")).unwrap();
    let header = std::io::BufRead::lines(std::io::BufReader::new(flate2::read::GzDecoder::new(packed))).next();
    assert_eq!(header.unwrap().unwrap(), study::PACKED_STRESS_COLUMNS.join(","));
    let clone = out.join("clone");
    paper::report(&runs, &clone, &ended, true).unwrap();
    assert_eq!(std::fs::read_to_string(clone.join("README.md")).unwrap().replace("/clone", ""), readme);
    assert_eq!(
        std::fs::read(clone.join("statements.json")).unwrap(),
        std::fs::read(out.join("statements.json")).unwrap()
    );
    // a run with its summary but not its series would drop from the report
    let leaf = cases.iter().rev().find(|c| !cases.iter().any(|d| d.starts_from().as_deref() == Some(&c.name))).unwrap();
    std::fs::remove_file(runs.join(&leaf.name).join("final_state.xyz.gz")).unwrap();
    let ended = study::ended_before(&cases, &runs);
    assert_eq!(study::without_series(&cases, &runs, &ended), std::slice::from_ref(&leaf.name));
    let _ = std::fs::remove_dir_all(&out);
}

/// The stability matrix, shrunk (`--quick`): every case ends finished or with a typed
/// failure and finite numbers, the report has a row for each, and every spec the
/// report lists as refused is refused.
#[test]
fn quick_stability_study_ends_every_case_typed_and_finite() {
    use granflow::study::stability;
    let out = std::env::temp_dir().join(format!("granflow-stability-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&out);
    let runs = out.join("stability-runs");
    let cases = stability::cases(true).unwrap();
    let ended = study::run(&cases, &runs, 2, &|_| {}).unwrap();
    for (case, result) in cases.iter().zip(&ended) {
        let finished = result.as_ref().unwrap_or_else(|e| panic!("{}: {e}", case.name));
        let summary = read_summary(&runs.join(&case.name)).unwrap();
        match finished.status {
            Status::Succeeded => assert!(summary.error.is_none(), "{}", case.name),
            _ => assert!(finished.error.is_some(), "{}: {:?} without a code", case.name, finished.status),
        }
        let values = [
            ("t", summary.t),
            ("wall_seconds", summary.wall_seconds),
            ("energy.residual", summary.energy.residual),
            ("overlap.max_relative", summary.overlap.max_relative),
        ];
        for (field, x) in values {
            assert!(x.is_finite(), "{}: {field} = {x}", case.name);
        }
        assert!(summary.energy.residual.abs() < 1e-9, "{}", case.name);
    }
    stability::report(&runs, &out, &ended, true).unwrap();
    let report = std::fs::read_to_string(out.join("stability.md")).unwrap();
    for case in &cases {
        assert!(report.contains(&format!("| {} |", case.name)), "{} missing from the report", case.name);
    }
    assert!(!report.contains("accepted (the report expects a refusal)"));
    assert!(!report.contains("could not run"));
    let _ = std::fs::remove_dir_all(&out);
}

/// The order/melt rule calls a melt melted: an fcc slab in a small cell at φ = 0.45
/// (smooth e0 0.93, γ = 10 s⁻¹), whose solid-like share falls from 0.99 to 0 within
/// t* = 1 (1.8 s when written), is `Melted`; its first samples alone, before it
/// melts, are `Ordered`.
#[test]
fn the_order_melt_rule_calls_a_melting_crystal_melted() {
    use granflow::study::order_melt::{classify, Phase};
    let out = common::run(serde_json::json!({
        "scene": {"kind": "couette", "particles": 1000, "solid_fraction": 0.45, "gap": 0.03,
                  "wall_spheres_per_side": 11, "shear_rate": 10.0, "temperature": 1e-3,
                  "initial": {"kind": "layered", "solid_z_star": [-0.1, 0.1]}},
        "material": {"restitution": {"model": "velocity_dependent", "e0": 0.93}},
        "run": {"until": {"t_star": 6.0}, "seed": 1},
        "observe": {"q6": {"every_t_star": 0.1, "z_star": [-0.1, 0.1]}}
    }));
    assert_eq!(out.summary.status, Status::Succeeded, "{:?}", out.summary.error);
    let solid: Vec<(f64, f64)> = out.q6.iter().filter_map(|r| Some((r.t_star, r.solid_like?))).collect();
    assert!(solid[0].1 > 0.95, "the slab starts solid-like: {:?}", solid[0]);
    assert_eq!(classify(&solid).map(|c| c.1), Some(Phase::Melted), "{solid:?}");
    assert_eq!(classify(&solid[..2]).map(|c| c.1), Some(Phase::Ordered), "{:?}", &solid[..2]);
}

/// The (case, file) patterns of the paper study's runs that .gitignore lets in.
fn committed_patterns() -> Vec<(String, String)> {
    let gitignore = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/.gitignore")).unwrap();
    let patterns: Vec<(String, String)> = gitignore
        .lines()
        .filter_map(|l| l.strip_prefix("!/docs/paper/runs/"))
        .filter_map(|p| p.split_once('/'))
        .map(|(c, f)| (c.to_string(), f.to_string()))
        .collect();
    assert!(patterns.len() >= 5, "{patterns:?}");
    patterns
}

/// Whether `name` matches `pattern`, whose `*`s stand for any run of characters.
fn wildcard(pattern: &str, name: &str) -> bool {
    match pattern.split_once('*') {
        None => pattern == name,
        Some((head, tail)) => {
            name.starts_with(head)
                && (0..=name.len() - head.len())
                    .any(|k| name.is_char_boundary(head.len() + k) && wildcard(tail, &name[head.len() + k..]))
        }
    }
}
