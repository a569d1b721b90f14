//! The worker threads of a service: each claims a job from the store, runs it to
//! its end while it renews the job's lease, and writes that end, waiting for room on
//! a full disk rather than losing the run.

use std::collections::HashMap;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use super::error_code::ErrorCode;
use super::shutdown::Shutdown;
use crate::job::{self, Control, ErrorReport, Progress};
use crate::results;
use crate::scene::init::PackingError;
use crate::scene::{SceneError, Snapshot};
use crate::spec::{Capacity, InitialSpec, JobSpec};
use crate::store::events::{JobEvent, ProfileBatch, StressBatch};
use crate::store::jobs::{Heartbeat, JobRecord, JobStatus, Store, StoreError};

/// The longest a worker waits for work before it looks again (submits here ring it
/// at once, and on a shared store so do other servers' NOTIFYs).
const POLL: Duration = Duration::from_secs(1);

/// The pause before a job whose start the store could not record is tried again.
const RETRY_START: Duration = Duration::from_secs(1);

/// The longest pause between two tries to write a finished run's results or end
/// (a full disk, a lost database): the run is not lost while they fail.
const RETRY_MAX: Duration = Duration::from_secs(30);

/// The longest a retry's pause sleeps before it looks whether to stop trying.
const SLICE: Duration = Duration::from_millis(100);

/// Whether an I/O error is a full disk or quota (ENOSPC, EDQUOT), which room made
/// later cures; the writers' errors keep the OS's text when they wrap it.
fn out_of_room(e: &std::io::Error) -> bool {
    matches!(e.raw_os_error(), Some(28 | 122))
        || ["os error 28)", "os error 122)"].iter().any(|t| e.to_string().contains(t))
}

/// What every worker thread shares, and its own name in the store.
pub(super) struct Pool {
    pub(super) name: String,
    pub(super) store: Arc<dyn Store>,
    pub(super) cancels: Arc<Mutex<HashMap<String, Arc<AtomicBool>>>>,
    pub(super) shutdown: Arc<Shutdown>,
    pub(super) capacity: Capacity,
    pub(super) lease: Duration,
}

impl Pool {
    /// Claims jobs from the store and runs them to the end, until shutdown.
    pub(super) fn work(&self) {
        while !self.shutdown.stopping() {
            let record = match self.store.claim(&self.name, self.lease) {
                Ok(Some(record)) => record,
                Ok(None) => {
                    self.store.wait_for_work(POLL);
                    continue;
                }
                // a claim the store cannot record (a full disk, a lost database)
                // leaves the job waiting; try again a little later
                Err(e) => {
                    tracing::warn!(worker = %self.name, error = %e, "cannot claim a job");
                    std::thread::sleep(RETRY_START);
                    continue;
                }
            };
            let id = record.id.clone();
            let flag = self.cancels.lock().unwrap_or_else(|e| e.into_inner()).entry(id.clone()).or_default().clone();
            let lost = AtomicBool::new(false);
            let (ended, ending) = std::sync::mpsc::channel::<()>();
            std::thread::scope(|scope| {
                scope.spawn(|| self.keep_lease(&id, &flag, &lost, ending));
                // whatever an interrupted earlier attempt wrote here goes first
                let _ = std::fs::remove_dir_all(self.store.scratch(&id));
                let job = Job {
                    store: self.store.as_ref(),
                    worker: &self.name,
                    record: &record,
                    shutdown: &self.shutdown,
                    cancel: &flag,
                    lost: &lost,
                };
                let run = || job.run(self.capacity);
                if let Err(panic) = std::panic::catch_unwind(std::panic::AssertUnwindSafe(run)) {
                    job.fail_panicked(panic.as_ref());
                }
                drop(ended);
            });
            // a finished job needs no cancel flag: keep the map to the live jobs
            self.cancels.lock().unwrap_or_else(|e| e.into_inner()).remove(&id);
        }
    }

    /// Renews the job's lease until the run ends (`ending` disconnects); a cancel
    /// asked on any server, or a lease lost, stops the run.
    fn keep_lease(&self, id: &str, cancel: &AtomicBool, lost: &AtomicBool, ending: std::sync::mpsc::Receiver<()>) {
        let every = (self.lease / 5).min(Duration::from_secs(1));
        while let Err(std::sync::mpsc::RecvTimeoutError::Timeout) = ending.recv_timeout(every) {
            match self.store.heartbeat(id, &self.name, self.lease) {
                Ok(Heartbeat::Held { cancel: true }) => cancel.store(true, Ordering::Relaxed),
                Ok(Heartbeat::Held { cancel: false }) => {}
                Ok(Heartbeat::Lost) => {
                    tracing::warn!(job = id, worker = %self.name, "lease lost: the run stops and writes nothing");
                    lost.store(true, Ordering::Relaxed);
                    cancel.store(true, Ordering::Relaxed);
                    return;
                }
                Err(e) => tracing::warn!(job = id, error = %e, "cannot renew the lease"),
            }
        }
    }
}

/// One claimed job and who holds it: every store write of its run names the worker.
struct Job<'a> {
    store: &'a dyn Store,
    worker: &'a str,
    record: &'a JobRecord,
    /// when the server is stopping, a write that keeps failing is left to the next start
    shutdown: &'a Shutdown,
    /// its owner canceled it (here or on another server)
    cancel: &'a AtomicBool,
    /// its lease ran out and another worker may hold it: this one writes nothing more
    lost: &'a AtomicBool,
}

/// A store write while a job runs has no request to fail (it is long answered):
/// its error is logged.
fn logged<T>(id: &str, what: &str, result: Result<T, StoreError>) {
    if let Err(e) = result {
        tracing::warn!(job = id, what, error = %e, "store write failed");
    }
}

impl Job<'_> {
    /// A job whose run panicked (a bug) fails with `internal` and the panic's
    /// message; its worker goes on with the next.
    fn fail_panicked(&self, panic: &(dyn std::any::Any + Send)) {
        let what: String = panic
            .downcast_ref::<&str>()
            .map(|s| s.to_string())
            .or_else(|| panic.downcast_ref::<String>().cloned())
            .unwrap_or_else(|| "a panic without a message".into());
        tracing::error!(job = %self.record.id, panic = %what, "the run panicked");
        let message = format!("the run panicked: {what}");
        self.fail(ErrorCode::Internal.as_str(), message);
    }

    fn fail(&self, code: &str, message: String) {
        let error = ErrorReport { code: code.into(), message };
        self.finish(JobStatus::Failed, Some(&error), &[]);
    }

    /// Writes the run's end until the store takes it, so that a full disk or a lost
    /// database does not leave a finished job `running` and then run it again as
    /// crashed: its stream ends once the end is written.
    fn finish(&self, status: JobStatus, error: Option<&ErrorReport>, last_events: &[JobEvent]) {
        let id = &self.record.id;
        let retry = |e: &StoreError| !matches!(e, StoreError::LeaseLost(_));
        let _ = self.until_written("finish", retry, || self.store.finish(id, self.worker, status, error, last_events));
    }

    /// Whether a retried write should stop trying: the server is stopping (the job
    /// runs again at the next start) or the lease is lost (it is another's now).
    fn interrupted(&self) -> bool {
        self.shutdown.stopping() || self.lost.load(Ordering::Relaxed)
    }

    /// Tries `write` with growing pauses while its error is one to `retry` and
    /// nothing `interrupted` it; each failure is logged. The pauses are slept in
    /// slices, so that a shutdown is not held up by them.
    fn until_written<E: std::fmt::Display>(
        &self,
        what: &str,
        retry: impl Fn(&E) -> bool,
        mut write: impl FnMut() -> Result<(), E>,
    ) -> Result<(), E> {
        let mut pause = RETRY_START;
        loop {
            let Err(e) = write() else { return Ok(()) };
            let again = retry(&e) && !self.interrupted();
            tracing::warn!(job = %self.record.id, what, error = %e, again, "store write failed");
            if !again {
                return Err(e);
            }
            let until = Instant::now() + pause;
            while Instant::now() < until && !self.interrupted() {
                std::thread::sleep(SLICE.min(until.saturating_duration_since(Instant::now())));
            }
            pause = (pause * 2).min(RETRY_MAX);
        }
    }

    fn run(&self, capacity: Capacity) {
        let id = &self.record.id;
        let spec: JobSpec = match serde_json::from_value(self.record.spec.clone()) {
            Ok(s) => s,
            Err(e) => return self.fail("invalid_spec", e.to_string()),
        };
        tracing::info!(job = %id, worker = self.worker, "running");
        let restart = match self.restart_state(&spec) {
            Ok(r) => r,
            Err(message) => return self.fail("restart", message),
        };
        let mut streaming = Streaming { last: Instant::now(), fraction: 0.0 };
        let outcome = job::run(&spec, capacity, restart.as_ref(), &mut |u| streaming.update(self, u));
        // another worker holds the job now: this run's end is not its to write
        if self.lost.load(Ordering::Relaxed) {
            return;
        }
        let mut outcome = match outcome {
            Ok(o) => o,
            // stopped while it packed: no run to write
            Err(SceneError::Packing(PackingError::Stopped)) if self.shut_down() => return self.requeue(),
            Err(SceneError::Packing(PackingError::Stopped)) => return self.finish(JobStatus::Canceled, None, &[]),
            Err(e) => return self.fail("scene", e.to_string()),
        };
        if self.shut_down() && outcome.summary.status == job::Status::Canceled {
            return self.requeue();
        }
        match self.keep(&mut outcome) {
            Kept::Yes => self.report_end(&outcome, &streaming),
            Kept::Requeue => self.requeue(),
            Kept::Lost => {}
            Kept::Failed(message) => self.fail("store", message),
        }
    }

    /// Interrupted by shutdown and not also canceled by its owner.
    fn shut_down(&self) -> bool {
        self.shutdown.stopping() && !self.cancel.load(Ordering::Relaxed)
    }

    /// Interrupted by shutdown, not by its owner: it runs again at the next start.
    fn requeue(&self) {
        let id = &self.record.id;
        logged(id, "requeue", self.store.requeue(id, self.worker, "server stopped"));
    }

    /// The state a restart continues from: another job's final state.
    fn restart_state(&self, spec: &JobSpec) -> Result<Option<Snapshot>, String> {
        let InitialSpec::Restart { job: Some(from), .. } = &spec.scene.initial else { return Ok(None) };
        let text = match self.store.result(from, "final_state.xyz") {
            Ok(Some(bytes)) => String::from_utf8_lossy(&bytes).into_owned(),
            Ok(None) => return Err(format!("job {from} has no final_state.xyz")),
            Err(e) => return Err(format!("job {from}: {e}")),
        };
        results::read_extended_xyz(&text).map(Some).map_err(|e| format!("job {from}: final_state.xyz: {e}"))
    }

    /// Writes the run's files and has the store keep them. A full disk: the run
    /// waits in memory for room; a half-written try leaves nothing.
    fn keep(&self, outcome: &mut job::Outcome) -> Kept {
        let (store, id) = (self.store, &self.record.id);
        let dir = store.scratch(id);
        let write = || {
            results::write_run(&dir, outcome).inspect_err(|_| {
                let _ = std::fs::remove_dir_all(&dir);
            })
        };
        let written = self.until_written("results", out_of_room, write);
        // given up by shutdown or a lost lease: the run is the next start's, or another's
        let ended = |message: String| {
            if self.lost.load(Ordering::Relaxed) {
                Kept::Lost
            } else if self.shut_down() {
                Kept::Requeue
            } else {
                Kept::Failed(message)
            }
        };
        if self.lost.load(Ordering::Relaxed) {
            return Kept::Lost;
        }
        if let Err(e) = written {
            return ended(format!("cannot write the results to {}: {e}", dir.display()));
        }
        let not_lost = |e: &StoreError| !matches!(e, StoreError::LeaseLost(_));
        match self.until_written("keep_results", not_lost, || store.keep_results(id, self.worker)) {
            Ok(()) => Kept::Yes,
            Err(e) => ended(format!("cannot keep the results of {id}: {e}")),
        }
    }

    /// The run's last word: its progress, the stress, Q6 and profile rows not yet
    /// streamed, its end.
    fn report_end(&self, outcome: &job::Outcome, streaming: &Streaming) {
        let id = &self.record.id;
        let status = JobStatus::from(outcome.summary.status);
        let error = outcome.summary.error.as_ref();
        // the last word on progress is the run's own
        let progress = Progress::finished(&outcome.summary, streaming.fraction);
        logged(id, "set_progress", self.store.set_progress(id, self.worker, &progress));
        let code = error.map_or("", |e| e.code.as_str());
        tracing::info!(job = %id, status = status.as_str(), code, wall_seconds = progress.wall_seconds, "finished");
        let sent = outcome.streamed;
        let rest = &outcome.stress[sent.stress.min(outcome.stress.len())..];
        let mut last_events = Vec::new();
        if !rest.is_empty() {
            last_events.push(JobEvent::Stress(StressBatch::new(rest)));
        }
        last_events.extend(outcome.q6.iter().skip(sent.q6).map(|q| JobEvent::Q6(*q)));
        let profiles = &outcome.profiles[sent.profiles.min(outcome.profiles.len())..];
        last_events.extend(ProfileBatch::per_time(profiles).into_iter().map(JobEvent::Profile));
        // the snapshot of the last profile time, if the run ended as it was taken
        let unsent = outcome.positions.as_ref().filter(|_| outcome.profiles.len() > sent.profiles);
        last_events.extend(unsent.map(|p| JobEvent::Positions(p.clone())));
        last_events.push(JobEvent::Progress(progress));
        self.finish(status, error, &last_events);
    }
}

/// Whether a run's files are kept.
enum Kept {
    Yes,
    /// shut down before they were: the job runs again at the next start
    Requeue,
    /// another worker holds the job now
    Lost,
    Failed(String),
}

/// What a running job has streamed so far.
struct Streaming {
    /// when progress was last written
    last: Instant,
    /// the fraction reached, for the last word of a run that did not finish
    fraction: f64,
}

impl Streaming {
    /// Appends an update's stress rows, Q6 values and (every 0.25 s) progress to
    /// the job's log; whether the run should go on.
    fn update(&mut self, job: &Job, u: &job::Update) -> Control {
        let (store, worker, id) = (job.store, job.worker, &job.record.id);
        let p = &u.progress;
        self.fraction = p.fraction;
        let mut events = Vec::new();
        if !u.stress.is_empty() {
            events.push(JobEvent::Stress(StressBatch::new(u.stress)));
        }
        events.extend(u.q6.iter().map(|q| JobEvent::Q6(*q)));
        events.extend(ProfileBatch::per_time(u.profiles).into_iter().map(JobEvent::Profile));
        events.extend(u.positions.map(|p| JobEvent::Positions(p.clone())));
        if self.last.elapsed().as_secs_f64() >= 0.25 {
            self.last = Instant::now();
            logged(id, "set_progress", store.set_progress(id, worker, p));
            events.push(JobEvent::Progress(*p));
        }
        logged(id, "append_events", store.append_events(id, worker, &events));
        if job.cancel.load(Ordering::Relaxed) || job.shutdown.stopping() {
            Control::Cancel
        } else {
            Control::Continue
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A panicking run fails its job with `internal` and the panic's message, and its
    /// stream ends.
    #[test]
    fn a_panicked_run_fails_its_job_as_internal() {
        let dir = std::env::temp_dir().join(format!("granflow-panic-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        let store = crate::store::sqlite::SqliteStore::open(&dir).unwrap();
        store.insert(&serde_json::json!({}), None).unwrap();
        let record = store.claim("w", Duration::from_secs(10)).unwrap().unwrap();
        let id = record.id.clone();
        let panic = std::panic::catch_unwind(|| panic!("bins of {} s", 0.0)).unwrap_err();
        let (shutdown, cancel, lost) = (Shutdown::default(), AtomicBool::new(false), AtomicBool::new(false));
        Job { store: &store, worker: "w", record: &record, shutdown: &shutdown, cancel: &cancel, lost: &lost }
            .fail_panicked(panic.as_ref());
        let record = store.get(&id).unwrap().unwrap();
        assert_eq!(record.status, JobStatus::Failed);
        let error = record.error.unwrap();
        assert_eq!((error.code.as_str(), error.message.as_str()), ("internal", "the run panicked: bins of 0 s"));
        let events = store.events_after(&id, 0, 10).unwrap();
        assert_eq!(events.last().map(|e| e.kind.as_str()), Some("done"));
        let _ = std::fs::remove_dir_all(&dir);
    }
}
