//! `granflow sweep`: a sweep's points run as the cases of a study on this machine's
//! threads, and its table written beside them (the service drains the same points
//! through its store).

use std::path::{Path, PathBuf};

use crate::results;
use crate::scene;
use crate::spec::{Capacity, FieldError, JobSpec};
use crate::sweep::{self, Axis, Point, PointResult, SweepSpec, Table};

use super::{Case, StudyError};

/// Why a local sweep did not run, or did not finish writing.
#[derive(Debug, thiserror::Error)]
pub enum LocalSweepError {
    /// the sweep or one of its points is refused: nothing ran
    #[error("{} bad fields", .0.len())]
    Invalid(Vec<FieldError>),
    #[error(transparent)]
    Study(#[from] StudyError),
    #[error("cannot write the table in {}: {source}", .dir.display())]
    Table { dir: PathBuf, source: std::io::Error },
}

/// What a finished local sweep wrote.
#[derive(Debug)]
pub struct LocalSweep {
    pub points: usize,
    pub succeeded: usize,
    pub table: PathBuf,
}

/// A sweep's points, each with the case that runs it.
struct Checked {
    axes: Vec<Axis>,
    points: Vec<Point>,
    cases: Vec<Case>,
}

/// The spec of each point, checked as the service checks it (it parses, its
/// values are in range, its scene can be built), or every bad field of every point.
fn checked_points(request: &SweepSpec) -> Result<Checked, Vec<FieldError>> {
    let (axes, points) = request.points()?;
    let mut cases = Vec::with_capacity(points.len());
    let mut failed = Vec::new();
    for point in &points {
        let checked = JobSpec::from_json(&point.spec.to_string())
            .map_err(|e| vec![sweep::parse_error_at(point, e)])
            .and_then(|spec| scene::derive(&spec, Capacity::default()).map(|_| spec));
        match checked {
            Ok(spec) => cases.push(Case::new(point_name(point.index), spec)),
            Err(errors) => failed.push((point.clone(), errors)),
        }
    }
    if failed.is_empty() {
        Ok(Checked { axes, points, cases })
    } else {
        Err(sweep::point_errors(failed, &axes))
    }
}

fn point_name(index: usize) -> String {
    format!("point-{index:04}")
}

/// Runs every point of `request` on `jobs` threads into `out/runs`, then writes
/// `out/table.csv` and `out/table.json` with `columns` of each point's summary.
pub fn run(
    request: &SweepSpec,
    out: &Path,
    jobs: usize,
    columns: &[String],
    log: &(dyn Fn(&str) + Sync),
) -> Result<LocalSweep, LocalSweepError> {
    let Checked { axes, points, cases } = checked_points(request).map_err(LocalSweepError::Invalid)?;
    let runs = out.join("runs");
    log(&format!("{} points on {jobs} threads into {}", cases.len(), runs.display()));
    let ended = super::run(&cases, &runs, jobs, log)?;
    let results: Vec<PointResult> = points
        .iter()
        .zip(&ended)
        .map(|(point, ended)| {
            let name = point_name(point.index);
            // the table reads the fields it is asked for by their paths
            let summary = std::fs::read(runs.join(&name).join("summary.json"))
                .ok()
                .and_then(|bytes| serde_json::from_slice(&bytes).ok());
            let status = ended.as_ref().map_or("failed", |f| f.status.name());
            PointResult { index: point.index, job: name, status: status.to_string(), summary }
        })
        .collect();
    let table = Table::new(&axes, &points, &results, columns);
    let json = serde_json::to_vec_pretty(&table).unwrap_or_default();
    results::write_atomic(out, "table.csv", table.csv().as_bytes())
        .and_then(|_| results::write_atomic(out, "table.json", &json))
        .map_err(|source| LocalSweepError::Table { dir: out.to_path_buf(), source })?;
    let succeeded = results.iter().filter(|r| r.status == "succeeded").count();
    Ok(LocalSweep { points: results.len(), succeeded, table: out.join("table.csv") })
}
