//! The paper study, `granflow study paper`: Jalali et al. (2002) run the paper's own
//! way in the paper's cell (independent ordering runs from random, then every
//! figure's case restarted from a replica's crystal; the base specs are
//! `examples/paper/*.json`), and a report, `README.md` with its figures and
//! `statements.json`, that sets each statement of the paper beside ours with an
//! error bar and a computed verdict (`claims`).
//!
//! Error bars: over the replicas where there are several (standard error of their
//! mean), else the standard error of five block means over the second half.

use std::collections::BTreeMap;
use std::path::Path;

mod cases;
mod central;
mod claims;
mod figures_rest;
mod panels;
mod probes;
mod report;
mod start;
mod statements;

use super::readback::read_run;
use super::{Ended, Plan, StudyError};
use crate::results::write_atomic;
use report::{markdown, Report};

pub use cases::cases;

/// The paper study with its report in `out`: its runs go to `out/runs`, its report to
/// `out/README.md`.
pub fn plan(out: &Path, quick: bool) -> Result<Plan, StudyError> {
    Ok(Plan { name: "paper", cases: cases(quick)?, runs: out.join("runs"), report, written: out.join("README.md") })
}

/// Writes the report of the runs in `runs` into `out`: `README.md`, `figures/` and
/// `statements.json` (the table of the paper's statements beside ours, as data).
pub fn report(runs_dir: &Path, out: &Path, ended: &Ended, quick: bool) -> Result<(), StudyError> {
    // only the runs of this study's specs: a folder left by an earlier spec is stale
    let mut runs = BTreeMap::new();
    for (case, ended) in cases(quick)?.into_iter().zip(ended) {
        if let (Ok(_), Ok(run)) = (ended, read_run(&runs_dir.join(&case.name))) {
            runs.insert(case.name, run);
        }
    }
    let mut r = Report::new(&runs);
    start::cell(&mut r)?;
    start::start(&mut r)?;
    central::section(&mut r)?;
    figures_rest::shear_rates(&mut r)?;
    figures_rest::periodicity(&mut r)?;
    figures_rest::gravity(&mut r)?;
    figures_rest::load(&mut r)?;
    figures_rest::free_times(&mut r)?;
    probes::all(&mut r);
    let figures = out.join("figures");
    std::fs::create_dir_all(&figures).map_err(super::io(&figures))?;
    for (file, _, png) in &r.figures {
        write_atomic(&figures, file, png).map_err(super::io(&figures))?;
    }
    let statements = serde_json::to_vec_pretty(&r.claims)
        .map_err(|e| StudyError::Figure { figure: "statements.json".into(), message: e.to_string() })?;
    write_atomic(out, "statements.json", &statements).map_err(super::io(out))?;
    let text = markdown(&r, ended, quick, out);
    write_atomic(out, "README.md", text.as_bytes()).map_err(super::io(out))
}

#[cfg(test)]
mod tests {
    use super::cases::{CENTRAL_REPLICAS, MATERIALS};
    use super::panels::scalogram;
    use super::*;
    use crate::observe::wavelet;

    /// Every case parses; the starts start from random, the others from a replica's
    /// final state (or, the constructed start, from its own crystal).
    #[test]
    fn every_case_parses_and_starts_where_it_should() {
        for quick in [false, true] {
            let cases = cases(quick).unwrap();
            let names: Vec<&str> = cases.iter().map(|c| c.name.as_str()).collect();
            let mut unique = names.clone();
            unique.sort_unstable();
            unique.dedup();
            assert_eq!(unique.len(), names.len(), "a name twice");
            for case in &cases {
                let from = case.starts_from();
                if case.name.starts_with("order") || case.name == "layered" {
                    assert_eq!(from, None, "{}", case.name);
                } else {
                    assert!(from.as_deref().is_some_and(|f| f.starts_with("order-r")), "{}: {from:?}", case.name);
                }
            }
            let central = cases.iter().filter(|c| c.name.starts_with("central-")).count();
            assert_eq!(central as u64, MATERIALS.len() as u64 * CENTRAL_REPLICAS);
        }
    }

    #[test]
    fn the_sawtooth_steps_its_period() {
        let (t, x, dt) = figures_rest::sawtooth();
        let (_, ridge) = scalogram(&t, &x, dt, "");
        let early = ridge[200..800].iter().sum::<f64>() / 600.0;
        let late = ridge[1200..1800].iter().sum::<f64>() / 600.0;
        // the ridge scale follows the period: a ∝ 1/f
        assert!((early - wavelet::ridge_scale(1.0 / 0.4)).abs() / early < 0.1, "{early}");
        assert!((late / early - 1.4).abs() < 0.1, "{late} / {early}");
    }
}
