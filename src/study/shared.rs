//! A study through a store that many workers share (`granflow study … --store`):
//! each case is a job, submitted with the job it restarts from (it waits in the
//! store until that one succeeds), and followed to its end; its result files are
//! then copied into `<runs>/<case>/` beside the spec the local runner writes there,
//! so that the report reads them as it reads a local run's. A case whose job is in
//! the store for the same spec is not submitted again (its idempotency key names the
//! study, the case and the spec), so a study stopped half way goes on where it
//! stopped, and a second submitter follows the same jobs.

use std::path::Path;
use std::sync::Arc;
use std::time::{Duration, Instant};

use super::{Case, Ended, Finished, StudyError};
use crate::job::Status;
use crate::results;
use crate::service::{self, studies, Service, ServiceError};
use crate::spec::{InitialSpec, JobSpec};
use crate::store::jobs::{JobRecord, JobStatus, Store, StoreError};

/// How often the jobs are looked at.
const POLL: Duration = Duration::from_millis(300);

/// How often the study's counts are logged.
const REPORT_EVERY: Duration = Duration::from_secs(30);

/// The key prefix of a study in a store: its name, `-quick` for the small cells.
pub fn study_name(name: &str, quick: bool) -> String {
    if quick {
        format!("{name}-quick")
    } else {
        name.to_string()
    }
}

enum Slot {
    /// waits for its start's final state (or for its start to be submitted)
    Unsubmitted,
    /// `spec` is the case's spec as the local runner writes it (a restart from the
    /// start case's file, not from its job)
    Submitted {
        job: String,
        spec: Box<JobSpec>,
        ended_before: bool,
    },
    Done {
        job: Option<String>,
        result: Result<Finished, String>,
    },
}

/// When a case can be submitted.
enum Start {
    /// now, restarting from this job (or from nothing of this study)
    Now(Option<String>),
    Later,
    Failed(String),
}

/// Runs every case as a job of `store`, each after the case it starts from, and
/// copies each one's results into `runs/<case>/`. A case whose start failed fails
/// too, as in the local runner.
pub fn run(
    cases: &[Case],
    runs: &Path,
    study: &str,
    store: Arc<dyn Store>,
    log: &(dyn Fn(&str) + Sync),
) -> Result<Ended, StudyError> {
    let after = super::dependencies(cases, runs)?;
    // a start that is a file here, not a case, goes into the store as a job of its own
    let mut imported: Vec<Option<String>> = Vec::with_capacity(cases.len());
    let mut jobs_of_files: std::collections::HashMap<&str, String> = Default::default();
    for (case, from) in cases.iter().zip(&after) {
        let InitialSpec::Restart { path: Some(path), .. } = &case.spec.scene.initial else {
            imported.push(None);
            continue;
        };
        if from.is_some() {
            imported.push(None);
        } else if let Some(job) = jobs_of_files.get(path.as_str()) {
            imported.push(Some(job.clone()));
        } else {
            let job = import(store.as_ref(), study, path, log)?;
            jobs_of_files.insert(path, job.clone());
            imported.push(Some(job));
        }
    }
    std::fs::create_dir_all(runs).map_err(super::io(runs))?;
    // a door to the store with the service's checks, running nothing itself
    let service = Service::with_store(store.clone(), service::Config { workers: 0, ..Default::default() });
    let mut slots: Vec<Slot> = cases.iter().map(|_| Slot::Unsubmitted).collect();
    let mut reported = Instant::now();
    loop {
        let mut changed = false;
        for k in 0..cases.len() {
            let next = match &slots[k] {
                Slot::Unsubmitted => match start(&cases[k], after[k], &imported[k], &slots, cases) {
                    Start::Later => continue,
                    Start::Failed(reason) => Slot::Done { job: None, result: Err(reason) },
                    Start::Now(from) => match submit(&service, store.as_ref(), study, &cases[k], from.as_deref()) {
                        Ok((record, spec)) => {
                            let ended_before = record.status.finished();
                            let how = if ended_before { "ended before" } else { record.status.as_str() };
                            log(&format!("{}: job {} ({how})", cases[k].name, record.id));
                            Slot::Submitted { job: record.id, spec: Box::new(spec), ended_before }
                        }
                        Err(Refused::Store(e)) => {
                            log(&format!("{}: cannot submit yet ({e})", cases[k].name));
                            changed = true; // tried again at the next look
                            continue;
                        }
                        Err(Refused::Case(message)) => Slot::Done { job: None, result: Err(message) },
                    },
                },
                Slot::Submitted { job, spec, ended_before } => match store.get(job) {
                    Ok(Some(record)) if record.status.finished() => {
                        let mut result = collect(store.as_ref(), &cases[k], &record, spec, runs, *ended_before);
                        // the store failed it for its start: say so as the local runner does
                        if let (Err(message), Some(from)) = (&mut result, after[k]) {
                            if record.error.as_ref().is_some_and(|e| e.code == "dependency_failed") {
                                *message = format!("its start, case {}, failed", cases[from].name);
                            }
                        }
                        match &result {
                            Ok(f) => log(&format!("{}: {:?} in {:.0} s (job {job})", f.name, f.status, f.wall_seconds)),
                            Err(e) => log(&format!("{}: {e}", cases[k].name)),
                        }
                        Slot::Done { job: Some(job.clone()), result }
                    }
                    Ok(Some(_)) => continue,
                    Ok(None) => Slot::Done { job: None, result: Err(format!("job {job} was deleted from the store")) },
                    Err(e) => {
                        log(&format!("{}: cannot read job {job} ({e})", cases[k].name));
                        continue;
                    }
                },
                Slot::Done { .. } => continue,
            };
            slots[k] = next;
            changed = true;
        }
        if slots.iter().all(|s| matches!(s, Slot::Done { .. })) {
            break;
        }
        // nothing in the store and nothing to submit: the rest start from cases
        // that never will (as the local runner, they never run)
        if !changed && !slots.iter().any(|s| matches!(s, Slot::Submitted { .. })) {
            break;
        }
        if reported.elapsed() >= REPORT_EVERY {
            reported = Instant::now();
            log(&counts(&slots, store.as_ref()));
        }
        std::thread::sleep(POLL);
    }
    Ok(cases
        .iter()
        .zip(slots)
        .map(|(case, slot)| match slot {
            Slot::Done { result: Ok(f), .. } => Ok(f),
            Slot::Done { result: Err(message), .. } => Err(StudyError::Case { case: case.name.clone(), message }),
            _ => Err(StudyError::Case { case: case.name.clone(), message: "never ran".into() }),
        })
        .collect())
}

/// Whether a case can be submitted: at once (from the job of the file it starts
/// from, if `imported`), unless it starts from a case of the study that has not
/// been submitted, or whose final state its spec needs.
fn start(case: &Case, after: Option<usize>, imported: &Option<String>, slots: &[Slot], cases: &[Case]) -> Start {
    let Some(from) = after else { return Start::Now(imported.clone()) };
    match &slots[from] {
        Slot::Done { job: Some(job), result: Ok(f) } if f.status == Status::Succeeded => Start::Now(Some(job.clone())),
        Slot::Done { .. } => Start::Failed(format!("its start, case {}, failed", cases[from].name)),
        // the store holds it waiting for its start (one that has ended is read
        // first: its dependents follow how it ended)
        Slot::Submitted { job, ended_before: false, .. } if case.adapt.is_none() => Start::Now(Some(job.clone())),
        _ => Start::Later,
    }
}

enum Refused {
    /// the store could not take it now: tried again
    Store(StoreError),
    /// the case cannot run (its spec refused, its start's state unreadable)
    Case(String),
}

/// Submits a case (restarting from the job `from`), or finds its job submitted
/// before; its record, and its spec as the local runner writes it.
fn submit(
    service: &Service,
    store: &dyn Store,
    study: &str,
    case: &Case,
    from: Option<&str>,
) -> Result<(JobRecord, JobSpec), Refused> {
    let state = match (case.adapt, from) {
        (Some(_), Some(job)) => Some(final_state(store, job)?),
        _ => None,
    };
    let local = case.spec_from(state.as_ref());
    let mut spec = local.clone();
    if let (InitialSpec::Restart { job, path, .. }, Some(from)) = (&mut spec.scene.initial, from) {
        *job = Some(from.to_string());
        *path = None;
    }
    let body = serde_json::to_string(&spec).map_err(|e| Refused::Case(e.to_string()))?;
    // an attempt canceled, or ended without its results (its workers crashed on
    // it, say), runs again under the next key, as such a local run does
    let mut attempt = 1;
    loop {
        let key = studies::case_key(study, &case.name, &body, attempt);
        match service.submit(&body, Some(&key)) {
            Ok(record) if ended_without_results(store, &record).map_err(Refused::Store)? => attempt += 1,
            Ok(record) => return Ok((record, local)),
            Err(ServiceError::Store(e)) => return Err(Refused::Store(e)),
            Err(ServiceError::Invalid(errors)) => {
                let fields: Vec<String> = errors.iter().map(ToString::to_string).collect();
                return Err(Refused::Case(format!("its spec is refused: {}", fields.join("; "))));
            }
            Err(e) => return Err(Refused::Case(format!("its spec is refused: {e}"))),
        }
    }
}

/// A job that ended canceled, or failed without a summary.
fn ended_without_results(store: &dyn Store, record: &JobRecord) -> Result<bool, StoreError> {
    Ok(match record.status {
        JobStatus::Canceled => true,
        JobStatus::Failed => store.result(&record.id, "summary.json")?.is_none(),
        _ => false,
    })
}

/// The job of the state at `path` (a file here, or its gzipped copy), imported into
/// the store once: its key holds the state's hash, so the same state is the same
/// job for every case and every run of the study. Its spec is the one beside it
/// (`spec.json` of the run that made it), where there is one.
fn import(store: &dyn Store, study: &str, path: &str, log: &(dyn Fn(&str) + Sync)) -> Result<String, StudyError> {
    let file = Path::new(path);
    let files = |message: String| StudyError::Files { path: file.to_path_buf(), message };
    let state = super::read_series(file).map_err(|e| files(e.to_string()))?;
    results::read_extended_xyz(&state).map_err(|e| files(format!("not a state to start from: {e}")))?;
    let beside = file.with_file_name("spec.json");
    let spec = std::fs::read_to_string(beside).ok().and_then(|text| serde_json::from_str(&text).ok());
    let mut spec = spec.filter(serde_json::Value::is_object).unwrap_or_else(|| serde_json::json!({}));
    spec["name"] = serde_json::json!(format!("a start of study {study}, imported from {path}"));
    let key = studies::start_key(study, &state);
    let (record, new) = store.import(&spec, &key, &[("final_state.xyz", state.as_bytes())])?;
    log(&format!("start {path}: job {} ({})", record.id, if new { "imported" } else { "imported before" }));
    Ok(record.id)
}

/// The final state of a job of the store.
fn final_state(store: &dyn Store, job: &str) -> Result<crate::scene::Snapshot, Refused> {
    let bytes = store.result(job, "final_state.xyz").map_err(Refused::Store)?;
    let bytes = bytes.ok_or_else(|| Refused::Case(format!("its start, job {job}, has no final_state.xyz")))?;
    results::read_extended_xyz(&String::from_utf8_lossy(&bytes))
        .map_err(|e| Refused::Case(format!("its start, job {job}: final_state.xyz: {e}")))
}

/// Copies an ended job's result files into `runs/<case>/` with the case's spec
/// (the summary last, as a local run writes it), unless that folder already holds
/// this spec's complete run; how the case ended.
fn collect(
    store: &dyn Store,
    case: &Case,
    record: &JobRecord,
    spec: &JobSpec,
    runs: &Path,
    ended_before: bool,
) -> Result<Finished, String> {
    let id = &record.id;
    let files = store.result_files(id).map_err(|e| format!("job {id}: {e}"))?;
    if !files.iter().any(|(name, _)| name == "summary.json") {
        let why = record.error.as_ref().map_or(String::new(), |e| format!(": {}: {}", e.code, e.message));
        return Err(format!("job {id} {}{why}", record.status.as_str()));
    }
    let dir = runs.join(&case.name);
    let summary = store.result(id, "summary.json").map_err(|e| format!("job {id}: {e}"))?;
    let same_run = super::kept(case, spec, &dir).is_some() && std::fs::read(dir.join("summary.json")).ok() == summary;
    if !same_run {
        super::clear_run(&dir).map_err(|e| e.to_string())?;
        let names = files.iter().map(|(name, _)| name.as_str());
        for name in names.filter(|&n| n != "summary.json").chain(["summary.json"]) {
            // a file's own name, never a path out of the case's folder
            if Path::new(name).file_name().and_then(|n| n.to_str()) != Some(name) || name.starts_with('.') {
                return Err(format!("job {id} has a result file named {name:?}, which is no file name"));
            }
            let bytes = store.result(id, name).map_err(|e| format!("job {id}: {e}"))?;
            let bytes = bytes.ok_or_else(|| format!("job {id}: {name} is gone"))?;
            if name == "summary.json" {
                super::write_spec(case, spec, &dir).map_err(|e| e.to_string())?;
            }
            results::write_atomic(&dir, name, &bytes).map_err(|e| format!("{}: {e}", dir.display()))?;
        }
    }
    super::pack(&dir).map_err(|e| e.to_string())?;
    let summary = results::read_summary(&dir)?;
    Ok(Finished {
        name: case.name.clone(),
        status: summary.status,
        error: summary.error.map(|e| e.code),
        wall_seconds: summary.wall_seconds,
        kept: ended_before,
    })
}

/// The study's cases by status: ended, and in the store as waiting, queued or
/// running, or not yet submitted.
fn counts(slots: &[Slot], store: &dyn Store) -> String {
    let mut by: std::collections::BTreeMap<&str, usize> = Default::default();
    for slot in slots {
        let status = match slot {
            Slot::Unsubmitted => "unsubmitted",
            Slot::Done { result: Ok(f), .. } if f.status == Status::Succeeded => "succeeded",
            Slot::Done { .. } => "failed",
            Slot::Submitted { job, .. } => store.get(job).ok().flatten().map_or("submitted", |r| r.status.as_str()),
        };
        *by.entry(status).or_default() += 1;
    }
    let parts: Vec<String> = by.iter().map(|(status, n)| format!("{n} {status}")).collect();
    format!("study: {} of {} cases", parts.join(", "), slots.len())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Cases that start from each other can never be submitted: they end as "never
    /// ran" (the local runner's word) instead of the submitter waiting for ever.
    #[test]
    fn cases_that_start_from_each_other_never_run_and_the_study_ends() {
        let dir = std::env::temp_dir().join(format!("granflow-shared-cycle-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        let store: Arc<dyn Store> = Arc::new(crate::store::sqlite::SqliteStore::open(&dir.join("store")).unwrap());
        let case = |name: &str, from: &str| {
            let spec = format!(
                r#"{{"scene": {{"kind": "couette", "initial": {{"kind": "restart", "path": "out/runs/{from}/final_state.xyz"}}}}}}"#
            );
            Case::new(name, JobSpec::from_json(&spec).unwrap())
        };
        let cases = [case("a", "b"), case("b", "a")];
        let ended = run(&cases, &dir.join("runs"), "cycle", store.clone(), &|_| {}).unwrap();
        for end in &ended {
            assert!(matches!(end, Err(StudyError::Case { message, .. }) if message == "never ran"), "{end:?}");
        }
        assert!(store.keyed("study/").unwrap().is_empty(), "nothing was submitted");
        let _ = std::fs::remove_dir_all(&dir);
    }

    /// A start that fails (here: out of wall time, with its files) fails the case
    /// that waits for it in the store, in the local runner's words; run again, the
    /// start's job is the one that ended before, and its dependent fails the same
    /// way without being submitted again.
    #[test]
    fn a_failed_start_fails_its_dependent_now_and_when_run_again() {
        let dir = std::env::temp_dir().join(format!("granflow-shared-failed-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        let store: Arc<dyn Store> = Arc::new(crate::store::sqlite::SqliteStore::open(&dir.join("store")).unwrap());
        let workers = Service::with_store(store.clone(), service::Config { workers: 1, ..Default::default() });
        let slow = r#"{"scene": {"kind": "box", "particles": 2000, "solid_fraction": 0.3, "diameter": 1.0},
                       "run": {"until": {"collisions_per_particle": 1000000}, "max_wall_seconds": 0.2}}"#;
        let after = r#"{"scene": {"kind": "box", "particles": 2000, "solid_fraction": 0.3, "diameter": 1.0,
                                  "initial": {"kind": "restart", "path": "out/runs/start/final_state.xyz"}}}"#;
        let cases = [
            Case::new("start", JobSpec::from_json(slow).unwrap()),
            Case::new("next", JobSpec::from_json(after).unwrap()),
        ];
        for round in 0..2 {
            let ended = run(&cases, &dir.join("runs"), "failing", store.clone(), &|_| {}).unwrap();
            let start = ended[0].as_ref().unwrap();
            assert_eq!((start.status, start.kept), (Status::Failed, round == 1), "{start:?}");
            let message = match &ended[1] {
                Err(StudyError::Case { message, .. }) => message.clone(),
                other => panic!("{other:?}"),
            };
            assert_eq!(message, "its start, case start, failed");
        }
        // the dependent waited in the store the first time, and was not submitted again
        assert_eq!(store.keyed("study/failing/").unwrap().len(), 2);
        workers.shutdown();
        let _ = std::fs::remove_dir_all(&dir);
    }
}
