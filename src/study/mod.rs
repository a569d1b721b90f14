//! Studies: many jobs run together on a pool of threads, each into a folder of result
//! files `<runs>/<case>/`, then read back and reported as one. A case that starts
//! from another case's final state runs after it; a case whose files are complete
//! for the same spec is kept, so a study stopped half way goes on where it stopped.

mod analysis;
pub(crate) mod document;
mod figures;
pub mod order_melt;
pub mod paper;
pub mod readback;
pub mod shared;
pub mod stability;
pub mod sweep;

use std::path::{Path, PathBuf};
use std::sync::{Condvar, Mutex};
use std::time::Instant;

use crate::job::{self, Control, Status};
use crate::results;
use crate::scene::Snapshot;
use crate::spec::{Capacity, InitialSpec, JobSpec};

/// One job of a study.
#[derive(Clone, Debug)]
pub struct Case {
    pub name: String,
    pub spec: JobSpec,
    /// a change of the spec that depends on the state it starts from, made once that
    /// state exists (the slab of the start's crystal, where Q6 is measured)
    pub adapt: Option<Adapt>,
}

/// Changes a spec to fit the final state it restarts from.
pub type Adapt = fn(&mut JobSpec, &Snapshot);

impl Case {
    pub fn new(name: impl Into<String>, spec: JobSpec) -> Self {
        Case { name: name.into(), spec, adapt: None }
    }

    /// The spec as it runs from `start`: adapted to it where the case asks.
    fn spec_from(&self, start: Option<&Snapshot>) -> JobSpec {
        let mut spec = self.spec.clone();
        if let (Some(adapt), Some(state)) = (self.adapt, start) {
            adapt(&mut spec, state);
        }
        spec
    }

    /// The case this one starts from: a restart path `…/runs/<case>/final_state.xyz`
    /// names a case of the same study, whatever folder the study runs in.
    pub fn starts_from(&self) -> Option<String> {
        let InitialSpec::Restart { path: Some(path), .. } = &self.spec.scene.initial else { return None };
        let path = Path::new(path);
        let case = path.parent()?;
        let named = path.file_name()? == "final_state.xyz" && case.parent()?.file_name()? == "runs";
        named.then(|| case.file_name()?.to_str().map(str::to_string)).flatten()
    }
}

#[derive(Debug, thiserror::Error)]
pub enum StudyError {
    #[error("{path}: {source}")]
    Io { path: PathBuf, source: std::io::Error },
    #[error("{path}: {message}")]
    Files { path: PathBuf, message: String },
    #[error("case {case}: {message}")]
    Case { case: String, message: String },
    #[error("the store: {0}")]
    Store(#[from] crate::store::jobs::StoreError),
    #[error("figure {figure}: {message}")]
    Figure { figure: String, message: String },
    #[error(
        "--report-only: {} of {cases} cases have a summary in {} but not their series (a clone keeps only the summaries), so the report would lose them; it is left as it is. Run them again here, or write the report where they ran: {}",
        .lost.len(), .runs.display(), .lost.join(", ")
    )]
    SeriesMissing { runs: PathBuf, cases: usize, lost: Vec<String> },
}

/// The same scene with `particles` spheres, for a study's `--quick` check of its
/// pipeline: as many hemispheres as fit on the smaller plates, and the same load
/// per area.
pub(super) fn smaller_cell(spec: &mut JobSpec, particles: u64) {
    let s = &mut spec.scene;
    let ratio = particles as f64 / s.particles as f64;
    s.particles = particles;
    s.wall_spheres_per_side = None;
    if let Some(load) = &mut s.load {
        load.force *= ratio;
    }
}

/// `patch` written over `base`, objects field by field (how a case is one base
/// spec changed in a few fields).
pub(super) fn merge(base: &mut serde_json::Value, patch: &serde_json::Value) {
    use serde_json::Value;
    match (base, patch) {
        (Value::Object(b), Value::Object(p)) => {
            for (k, v) in p {
                merge(b.entry(k.clone()).or_insert(Value::Null), v);
            }
        }
        (b, p) => *b = p.clone(),
    }
}

fn io(path: &Path) -> impl FnOnce(std::io::Error) -> StudyError + '_ {
    move |source| StudyError::Io { path: path.to_path_buf(), source }
}

/// How a case ended.
#[derive(Clone, Debug, PartialEq)]
pub struct Finished {
    pub name: String,
    pub status: Status,
    /// the error code of a failed run
    pub error: Option<String>,
    pub wall_seconds: f64,
    /// kept from an earlier run of the study
    pub kept: bool,
}

/// The series a report reads beside a run's summary. Each is also kept gzipped
/// (`NAME.gz`, a third of the size), which is what a clone of the repository has.
pub const SERIES: [&str; 6] =
    ["stress.csv", "stress_transducer.csv", "profiles.csv", "energy.csv", "free_times.csv", "final_state.xyz"];

/// A series file as text: `path`, or else its gzipped copy `path.gz`.
pub fn read_series(path: &Path) -> std::io::Result<String> {
    match std::fs::read_to_string(path) {
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => {
            let mut gz = path.as_os_str().to_owned();
            gz.push(".gz");
            read_gz(Path::new(&gz))
        }
        read => read,
    }
}

/// The columns of a stress series (`stress*.csv`) that its gzipped copy keeps: its
/// time and stresses in seconds and pascals follow from these and the run's units
/// (`readback`), and would double the committed size.
pub const PACKED_STRESS_COLUMNS: [&str; 3] = ["t_star", "p_star_top", "p_star_bottom"];

/// A series as its gzipped copy holds it: a stress series in its reduced columns.
fn packed_text(name: &str, text: &str) -> String {
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().unwrap_or_default().split(',').collect();
    let keep: Vec<usize> = PACKED_STRESS_COLUMNS.iter().filter_map(|c| header.iter().position(|h| h == c)).collect();
    if !name.starts_with("stress") || keep.len() != PACKED_STRESS_COLUMNS.len() {
        return text.to_string();
    }
    let mut out = String::with_capacity(text.len() / 2);
    for line in std::iter::once(header.join(",").as_str()).chain(lines) {
        let cells: Vec<&str> = line.split(',').collect();
        let row: Vec<&str> = keep.iter().map(|&k| cells.get(k).copied().unwrap_or_default()).collect();
        out.push_str(&row.join(","));
        out.push('\n');
    }
    out
}

fn read_gz(path: &Path) -> std::io::Result<String> {
    use std::io::Read;
    let mut text = String::new();
    flate2::read::GzDecoder::new(std::fs::File::open(path)?).read_to_string(&mut text)?;
    Ok(text)
}

/// Writes the gzipped copy of each series of the run in `dir` that has none, or one
/// in another form (an earlier version's stress series kept every column).
fn pack(dir: &Path) -> Result<(), StudyError> {
    use std::io::Write;
    for name in SERIES {
        let (path, packed) = (dir.join(name), dir.join(format!("{name}.gz")));
        let raw = match std::fs::read_to_string(&path) {
            Ok(text) => Some(text),
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => None,
            Err(e) => return Err(StudyError::Io { path, source: e }),
        };
        let held = if packed.exists() { Some(read_gz(&packed).map_err(io(&packed))?) } else { None };
        let Some(text) = raw.as_ref().or(held.as_ref()) else { continue };
        let want = packed_text(name, text);
        if held.as_ref() == Some(&want) {
            continue;
        }
        let mut gz = flate2::write::GzEncoder::new(Vec::new(), flate2::Compression::best());
        let bytes = gz.write_all(want.as_bytes()).and_then(|()| gz.finish()).map_err(io(&path))?;
        results::write_atomic(dir, &format!("{name}.gz"), &bytes).map_err(io(dir))?;
    }
    Ok(())
}

/// Whether a series is in `dir`, as itself or gzipped.
fn has_series(dir: &Path, name: &str) -> bool {
    dir.join(name).exists() || dir.join(format!("{name}.gz")).exists()
}

/// The cases' files are there, complete (the summary is written last) and for the
/// same spec: the case need not run again.
fn kept(case: &Case, spec: &JobSpec, dir: &Path) -> Option<Finished> {
    let stored = JobSpec::from_json(&std::fs::read_to_string(dir.join("spec.json")).ok()?).ok()?;
    let couette = case.spec.scene.kind == crate::spec::SceneKind::Couette;
    let series: &[&str] = if couette { &["stress.csv", "final_state.xyz"] } else { &["final_state.xyz"] };
    let complete = series.iter().all(|f| has_series(dir, f));
    if &stored != spec || !complete {
        return None;
    }
    let summary = results::read_summary(dir).ok()?;
    if summary.status == Status::Canceled {
        return None;
    }
    Some(Finished {
        name: case.name.clone(),
        status: summary.status,
        error: summary.error.map(|e| e.code),
        wall_seconds: summary.wall_seconds,
        kept: true,
    })
}

/// How each case ended in an earlier run of the study, without running any.
pub fn ended_before(cases: &[Case], runs: &Path) -> Ended {
    cases
        .iter()
        .map(|case| {
            let start = start_of(case, cases, runs).and_then(|path| read_state(&path).ok());
            let dir = runs.join(&case.name);
            let done = kept(case, &case.spec_from(start.as_ref()), &dir).ok_or_else(|| StudyError::Case {
                case: case.name.clone(),
                message: "has not run with this spec".into(),
            })?;
            pack(&dir)?;
            Ok(done)
        })
        .collect()
}

/// The cases that have a summary in `runs` but did not end there with this spec's
/// series: a clone keeps only the summaries (the series stay on the machine that ran
/// them), and a report written without them would lose those cases' rows.
pub fn without_series(cases: &[Case], runs: &Path, ended: &Ended) -> Vec<String> {
    cases
        .iter()
        .zip(ended)
        .filter(|(case, ended)| ended.is_err() && runs.join(&case.name).join("summary.json").exists())
        .map(|(case, _)| case.name.clone())
        .collect()
}

/// A state to restart from, from its file or the file's gzipped copy.
fn read_state(path: &Path) -> Result<crate::scene::Snapshot, String> {
    let text = read_series(path).map_err(|e| format!("cannot read {}: {e}", path.display()))?;
    results::read_extended_xyz(&text).map_err(|e| format!("{}: {e}", path.display()))
}

/// The final state a case starts from: another case's of this study, or a file
/// outside it (a restart path that names no case, read as given).
fn start_of(case: &Case, cases: &[Case], runs: &Path) -> Option<PathBuf> {
    let InitialSpec::Restart { path: Some(path), .. } = &case.spec.scene.initial else { return None };
    Some(match case.starts_from().filter(|from| cases.iter().any(|c| &c.name == from)) {
        Some(from) => runs.join(from).join("final_state.xyz"),
        None => PathBuf::from(path),
    })
}

/// Makes `dir` ready for a new run: no summary until the new run has written every
/// file, and no series (nor gzipped copy) of an earlier spec's run left for the
/// report to read.
fn clear_run(dir: &Path) -> Result<(), StudyError> {
    std::fs::create_dir_all(dir).map_err(io(dir))?;
    let summary = dir.join("summary.json");
    if summary.exists() {
        std::fs::remove_file(&summary).map_err(io(&summary))?;
    }
    for name in SERIES {
        for stale in [dir.join(name), dir.join(format!("{name}.gz"))] {
            if stale.exists() {
                std::fs::remove_file(&stale).map_err(io(&stale))?;
            }
        }
    }
    Ok(())
}

/// The case's spec as it runs, in `dir/spec.json` (how a later run knows it).
fn write_spec(case: &Case, spec: &JobSpec, dir: &Path) -> Result<(), StudyError> {
    let spec_json = serde_json::to_vec_pretty(spec)
        .map_err(|e| StudyError::Case { case: case.name.clone(), message: e.to_string() })?;
    results::write_atomic(dir, "spec.json", &spec_json).map_err(io(dir))
}

/// Runs one case into `runs/<name>/`, from the final state at `start` if given.
fn run_case(
    case: &Case,
    start: Option<PathBuf>,
    runs: &Path,
    log: &(dyn Fn(&str) + Sync),
) -> Result<Finished, StudyError> {
    let dir = runs.join(&case.name);
    let restart = match start {
        Some(path) => Some(read_state(&path).map_err(|message| StudyError::Files { path, message })?),
        None => None,
    };
    let spec = case.spec_from(restart.as_ref());
    if let Some(done) = kept(case, &spec, &dir) {
        pack(&dir)?;
        return Ok(done);
    }
    clear_run(&dir)?;
    write_spec(case, &spec, &dir)?;
    let mut last_report = Instant::now();
    let mut progress = |u: &job::Update| {
        if last_report.elapsed().as_secs() >= 60 {
            last_report = Instant::now();
            let p = &u.progress;
            let eta = p.eta_seconds.map_or("?".into(), |s| format!("{s:.0} s"));
            log(&format!("{}: {:.0} %, t* = {:.2}, ETA {eta}", case.name, 100.0 * p.fraction, p.t_star.unwrap_or(0.0)));
        }
        Control::Continue
    };
    let mut outcome = job::run(&spec, Capacity::default(), restart.as_ref(), &mut progress)
        .map_err(|e| StudyError::Case { case: case.name.clone(), message: e.to_string() })?;
    results::write_run(&dir, &mut outcome).map_err(io(&dir))?;
    pack(&dir)?;
    let s = &outcome.summary;
    Ok(Finished {
        name: case.name.clone(),
        status: s.status,
        error: s.error.as_ref().map(|e| e.code.clone()),
        wall_seconds: s.wall_seconds,
        kept: false,
    })
}

enum Slot {
    Waiting,
    Running,
    Done(Result<Finished, String>),
}

/// How each case of a study ended, in the order given.
pub type Ended = Vec<Result<Finished, StudyError>>;

/// What one study is made of: its cases, where its runs go, and its report.
pub struct Plan {
    /// the study's name (`paper`, `order-melt`, `stability`): its jobs' keys in a store
    pub name: &'static str,
    pub cases: Vec<Case>,
    pub runs: PathBuf,
    pub report: fn(&Path, &Path, &Ended, bool) -> Result<(), StudyError>,
    /// the report's file
    pub written: PathBuf,
}

/// How a study is conducted from the command line.
#[derive(Clone, Debug, Default)]
pub struct Conduct {
    pub quick: bool,
    /// run nothing: report the runs already made
    pub report_only: bool,
    /// run only the cases whose names start with this, and those they start from
    pub only: Option<String>,
}

/// Runs a study's cases with `execute` (on threads here, `run`, or as jobs of a
/// shared store, `shared::run`) as `how` says, or none with `report_only`, then
/// writes its report into `out`; how each case ended.
pub fn conduct(
    plan: &Plan,
    out: &Path,
    how: &Conduct,
    execute: &dyn Fn(&[Case]) -> Result<Ended, StudyError>,
) -> Result<Ended, StudyError> {
    let ended = if how.report_only {
        let ended = ended_before(&plan.cases, &plan.runs);
        let lost = without_series(&plan.cases, &plan.runs, &ended);
        if !lost.is_empty() {
            return Err(StudyError::SeriesMissing { runs: plan.runs.clone(), cases: plan.cases.len(), lost });
        }
        ended
    } else {
        run_only(&plan.cases, how.only.as_deref(), &plan.runs, execute)?
    };
    (plan.report)(&plan.runs, out, &ended, how.quick)?;
    Ok(ended)
}

/// `execute` of the cases whose names start with `only` and of those they start
/// from; the others end as they ended before (`ended_before`). All of them without
/// `only`.
pub fn run_only(
    cases: &[Case],
    only: Option<&str>,
    runs: &Path,
    execute: &dyn Fn(&[Case]) -> Result<Ended, StudyError>,
) -> Result<Ended, StudyError> {
    let Some(prefix) = only else { return execute(cases) };
    let mut chosen: Vec<bool> = cases.iter().map(|c| c.name.starts_with(prefix)).collect();
    // and what they start from, transitively
    loop {
        let before = chosen.clone();
        for (k, case) in cases.iter().enumerate() {
            if let (true, Some(from)) = (chosen[k], case.starts_from()) {
                if let Some(j) = cases.iter().position(|c| c.name == from) {
                    chosen[j] = true;
                }
            }
        }
        if chosen == before {
            break;
        }
    }
    let picked: Vec<Case> = cases.iter().zip(&chosen).filter(|(_, &c)| c).map(|(c, _)| c.clone()).collect();
    let mut ran = execute(&picked)?.into_iter();
    let before = ended_before(cases, runs);
    Ok(chosen.iter().zip(before).map(|(&c, earlier)| if c { ran.next().unwrap_or(earlier) } else { earlier }).collect())
}

/// For each case, the index of the case it starts from (None: from random, a file,
/// or nothing of this study); an error for a start that is no case and no file.
fn dependencies(cases: &[Case], runs: &Path) -> Result<Vec<Option<usize>>, StudyError> {
    let index = |name: &str| cases.iter().position(|c| c.name == name);
    let mut after = Vec::with_capacity(cases.len());
    for case in cases {
        let from = case.starts_from();
        match (from.as_deref().map(index), start_of(case, cases, runs)) {
            (Some(None), Some(path)) if !path.is_file() => {
                return Err(StudyError::Case {
                    case: case.name.clone(),
                    message: format!(
                        "starts from {}, which is no case of this study nor a file",
                        from.unwrap_or_default()
                    ),
                })
            }
            (Some(Some(k)), _) => after.push(Some(k)),
            _ => after.push(None),
        }
    }
    Ok(after)
}

/// Runs every case on `workers` threads, each after the case it starts from. A case
/// whose start failed fails too.
pub fn run(cases: &[Case], runs: &Path, workers: usize, log: &(dyn Fn(&str) + Sync)) -> Result<Ended, StudyError> {
    let after = dependencies(cases, runs)?;
    std::fs::create_dir_all(runs).map_err(io(runs))?;
    let slots = Mutex::new(cases.iter().map(|_| Slot::Waiting).collect::<Vec<_>>());
    let changed = Condvar::new();
    let worker = || loop {
        let mut guard = slots.lock().unwrap_or_else(|p| p.into_inner());
        let next = loop {
            let ready = (0..cases.len()).find_map(|k| {
                if !matches!(guard[k], Slot::Waiting) {
                    return None;
                }
                match after[k].map(|d| &guard[d]) {
                    None => Some((k, None)),
                    Some(Slot::Done(Ok(f))) if f.status == Status::Succeeded => Some((k, None)),
                    Some(Slot::Done(_)) => {
                        Some((k, Some(format!("its start, case {}, failed", cases[after[k]?].name))))
                    }
                    Some(_) => None,
                }
            });
            if let Some(found) = ready {
                break Some(found);
            }
            if !guard.iter().any(|s| matches!(s, Slot::Running)) {
                break None;
            }
            guard = changed.wait(guard).unwrap_or_else(|p| p.into_inner());
        };
        let Some((k, blocked)) = next else { return };
        if let Some(reason) = blocked {
            guard[k] = Slot::Done(Err(reason));
            changed.notify_all();
            continue;
        }
        guard[k] = Slot::Running;
        drop(guard);
        log(&format!("{}: running", cases[k].name));
        let start = start_of(&cases[k], cases, runs);
        let result = run_case(&cases[k], start, runs, log).map_err(|e| e.to_string());
        match &result {
            Ok(f) if f.kept => log(&format!("{}: kept from an earlier run", f.name)),
            Ok(f) => log(&format!("{}: {:?} in {:.0} s", f.name, f.status, f.wall_seconds)),
            Err(e) => log(&format!("{}: {e}", cases[k].name)),
        }
        let mut guard = slots.lock().unwrap_or_else(|p| p.into_inner());
        guard[k] = Slot::Done(result);
        changed.notify_all();
    };
    std::thread::scope(|scope| {
        for _ in 0..workers.max(1) {
            scope.spawn(worker);
        }
    });
    let slots = slots.into_inner().unwrap_or_else(|p| p.into_inner());
    Ok(cases
        .iter()
        .zip(slots)
        .map(|(case, slot)| match slot {
            Slot::Done(Ok(f)) => Ok(f),
            Slot::Done(Err(message)) => Err(StudyError::Case { case: case.name.clone(), message }),
            _ => Err(StudyError::Case { case: case.name.clone(), message: "never ran".into() }),
        })
        .collect())
}
