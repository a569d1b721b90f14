//! Job records, their event logs and result files behind one trait, `Store`, with
//! two implementations: the embedded SQLite store of one server (`sqlite`) and
//! PostgreSQL, shared by many servers and workers (`postgres`). Workers claim jobs
//! with a lease they renew; a job whose lease runs out is claimed again by another.

use std::path::PathBuf;
use std::sync::{Condvar, Mutex};
use std::time::Duration;

use serde::Serialize;

use super::events::JobEvent;
pub use super::status::JobStatus;
use crate::job::{ErrorReport, Progress};

#[derive(Debug, thiserror::Error)]
pub enum StoreError {
    #[error("store database: {0}")]
    Database(#[from] rusqlite::Error),
    #[error("store database: {0}")]
    Postgres(#[from] postgres::Error),
    #[error("store database pool: {0}")]
    Pool(#[from] r2d2::Error),
    #[error("store files: {0}")]
    Io(#[from] std::io::Error),
    /// a worker's write after its lease ran out and another may have claimed the job
    #[error("job {0}: this worker no longer holds its lease")]
    LeaseLost(String),
    #[error("store location {0:?}: a directory, or postgres://…")]
    Location(String),
    /// the first connection of a PostgreSQL store failed: where to, and why
    #[error("cannot connect to PostgreSQL database {database:?} at {host}: {cause}")]
    Connect { database: String, host: String, cause: String },
    /// the embedded store belongs to one process, and another holds it
    #[error("another process holds the store in {0}: the embedded store belongs to one server")]
    Busy(PathBuf),
}

/// What `GET /v1/jobs/{id}` shows.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct JobRecord {
    pub id: String,
    pub status: JobStatus,
    pub spec: serde_json::Value,
    pub progress: Option<Progress>,
    pub error: Option<ErrorReport>,
}

impl JobRecord {
    /// A record from its columns as both stores keep them (`RECORD`): status as
    /// text, the rest as JSON text; a value that no longer reads is left out.
    pub fn from_columns(
        id: String,
        status: &str,
        spec: &str,
        progress: Option<String>,
        error: Option<String>,
    ) -> JobRecord {
        fn json<T: serde::de::DeserializeOwned>(s: Option<String>) -> Option<T> {
            s.and_then(|s| serde_json::from_str(&s).ok())
        }
        JobRecord {
            id,
            status: JobStatus::parse(status).unwrap_or(JobStatus::Failed),
            spec: serde_json::from_str(spec).unwrap_or(serde_json::Value::Null),
            progress: json(progress),
            error: json(error),
        }
    }
}

/// The columns of a job's record, in the order of `JobRecord::from_columns`.
pub const RECORD: &str = "SELECT id, status, spec, progress, error FROM jobs";

/// One event of a job's stream: its number, kind (`progress`, `stress`, `q6`,
/// `status`, `done`) and JSON data.
#[derive(Clone, Debug, PartialEq)]
pub struct StoredEvent {
    pub seq: u64,
    pub kind: String,
    pub data: String,
}

impl StoredEvent {
    pub fn new(seq: u64, event: &JobEvent) -> Self {
        StoredEvent { seq, kind: event.kind().into(), data: event.data() }
    }
}

/// The job a spec restarts from (`scene.initial.job`), as the stores read it: a job
/// whose start has not succeeded yet waits for it.
pub fn start_job(spec: &serde_json::Value) -> Option<&str> {
    let initial = &spec["scene"]["initial"];
    (initial["kind"] == "restart").then(|| initial["job"].as_str()).flatten()
}

/// The status a new job starts in, from its start job's (none: no start job, or one
/// that does not exist): waiting while that may still succeed.
pub fn first_status(start: Option<JobStatus>) -> JobStatus {
    match start {
        Some(JobStatus::Waiting | JobStatus::Queued | JobStatus::Running) => JobStatus::Waiting,
        _ => JobStatus::Queued,
    }
}

/// Crashes (leases that ran out) a job may be running at before it is failed
/// instead of run again.
pub const MAX_CRASHES: u32 = 3;

/// What a running worker learns when it renews its lease.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Heartbeat {
    /// the lease is renewed; `cancel` when someone asked the job to stop
    Held { cancel: bool },
    /// the lease ran out (or the job was deleted): stop, and write nothing more
    Lost,
}

/// The job store. Calls block (a database round trip); the service makes them on
/// blocking threads. Writes of a running job's worker name it (`worker`) and fail
/// with `LeaseLost` once another may hold the job.
pub trait Store: Send + Sync {
    /// Adds a job and returns its record, and true; or, when a job already holds
    /// `idempotency_key`, returns that one, and false. A job that restarts from a job
    /// not yet succeeded (`start_job`) is `waiting` until that one ends; else queued.
    fn insert(&self, spec: &serde_json::Value, idempotency_key: Option<&str>) -> Result<(JobRecord, bool), StoreError>;
    fn get(&self, id: &str) -> Result<Option<JobRecord>, StoreError>;
    /// How many jobs each status has, and the events per second of the running ones.
    fn counts(&self) -> Result<(Vec<(JobStatus, u64)>, f64), StoreError>;
    /// Jobs newest first, older than `after` (the last id of the page before), with
    /// one of `statuses` (all if empty).
    fn list(&self, statuses: &[JobStatus], limit: usize, after: Option<&str>) -> Result<Vec<JobRecord>, StoreError>;
    /// Removes a job, its log and its result files (the files first: that frees
    /// space even where the database cannot record the delete).
    fn delete(&self, id: &str) -> Result<(), StoreError>;
    /// Adds a job that ran elsewhere, as succeeded with `files` as its results (the
    /// state a study starts from, read from a file here): never claimed, it is there
    /// to be restarted from. A job that already holds `idempotency_key` is returned
    /// instead, with false.
    fn import(
        &self,
        spec: &serde_json::Value,
        idempotency_key: &str,
        files: &[(&str, &[u8])],
    ) -> Result<(JobRecord, bool), StoreError>;
    /// The jobs whose idempotency key starts with `prefix`, oldest first, each with
    /// its key (how a study finds its cases' jobs).
    fn keyed(&self, prefix: &str) -> Result<Vec<(String, JobRecord)>, StoreError>;

    /// Adds a sweep and one job per point (queued, or waiting as `insert`'s), all or
    /// none; returns the sweep's id
    /// and its jobs' ids in the points' order.
    fn insert_sweep(
        &self,
        sweep: &serde_json::Value,
        points: &[serde_json::Value],
    ) -> Result<(String, Vec<String>), StoreError>;
    /// A sweep's spec as submitted.
    fn sweep(&self, id: &str) -> Result<Option<serde_json::Value>, StoreError>;
    /// Ids of the sweeps newest first, older than `after`, at most `limit`.
    fn sweeps(&self, limit: usize, after: Option<&str>) -> Result<Vec<String>, StoreError>;
    /// A sweep's jobs with their points' numbers, in the points' order.
    fn sweep_jobs(&self, id: &str) -> Result<Vec<(usize, JobRecord)>, StoreError>;
    /// Removes a sweep and its jobs.
    fn delete_sweep(&self, id: &str) -> Result<(), StoreError> {
        for (_, job) in self.sweep_jobs(id)? {
            self.delete(&job.id)?;
        }
        self.forget_sweep(id)
    }
    /// Removes a sweep's own record (its jobs are deleted first).
    fn forget_sweep(&self, id: &str) -> Result<(), StoreError>;

    /// Claims the oldest job that waits (queued, or running under a lease that ran
    /// out, which counts as a crash) for `worker`, for `lease`, and starts its
    /// attempt: the job becomes `running`, and its log starts again. The events of
    /// the attempts before are dropped but for their last, kept as a `status` marker,
    /// so sequence numbers go on and a replay sees one consistent attempt. A job at
    /// its `MAX_CRASHES`th crash is failed instead. None when nothing waits.
    fn claim(&self, worker: &str, lease: Duration) -> Result<Option<JobRecord>, StoreError>;
    /// Renews a running job's lease.
    fn heartbeat(&self, id: &str, worker: &str, lease: Duration) -> Result<Heartbeat, StoreError>;
    /// Asks a job to stop: a queued one is canceled at once (true), a running one is
    /// told at its worker's next heartbeat (false).
    fn cancel(&self, id: &str) -> Result<bool, StoreError>;
    /// A running job goes back to the queue (its worker is shutting down).
    fn requeue(&self, id: &str, worker: &str, reason: &str) -> Result<(), StoreError>;
    fn set_progress(&self, id: &str, worker: &str, progress: &Progress) -> Result<(), StoreError>;
    /// Appends stream events of a job, numbered on from its last one.
    fn append_events(&self, id: &str, worker: &str, events: &[JobEvent]) -> Result<(), StoreError>;
    /// Ends a job: its last events, then its final status (with the error of a
    /// failure) in the record and the log, and `done`, in one transaction.
    fn finish(
        &self,
        id: &str,
        worker: &str,
        status: JobStatus,
        error: Option<&ErrorReport>,
        last_events: &[JobEvent],
    ) -> Result<(), StoreError>;

    /// Whether a job's event log has ended (holds its `done`).
    fn has_ended(&self, id: &str) -> Result<bool, StoreError>;
    /// Stream events of a job after sequence number `after`, oldest first.
    fn events_after(&self, id: &str, after: u64, limit: usize) -> Result<Vec<StoredEvent>, StoreError>;
    /// A receiver that changes after every append here or, on a shared store, on any
    /// server (and at every `wake`).
    fn subscribe(&self) -> tokio::sync::watch::Receiver<u64>;
    /// Wakes every subscriber (an append does; so does a shutdown).
    fn wake(&self);
    /// Waits up to `timeout` for work to claim (a submit here or elsewhere, a job put back).
    fn wait_for_work(&self, timeout: Duration);
    /// Wakes every worker waiting for work (a shutdown does).
    fn ring(&self);

    /// Where a run of this job writes its result files.
    fn scratch(&self, id: &str) -> PathBuf;
    /// Keeps the files a run wrote in `scratch(id)` as the job's results.
    fn keep_results(&self, id: &str, worker: &str) -> Result<(), StoreError>;
    /// A result file of a job, if it has one by that name (a regular file, never a
    /// link placed among them).
    fn result(&self, id: &str, name: &str) -> Result<Option<Vec<u8>>, StoreError>;
    /// The names and sizes (bytes) of a job's kept result files, by name.
    fn result_files(&self, id: &str) -> Result<Vec<(String, u64)>, StoreError>;
}

/// A counter workers wait on for work, rung by submits, put-back jobs and shutdown.
#[derive(Default)]
pub struct Bell {
    rung: Mutex<u64>,
    changed: Condvar,
}

impl Bell {
    pub fn ring(&self) {
        *self.rung.lock().unwrap_or_else(|e| e.into_inner()) += 1;
        self.changed.notify_all();
    }

    pub fn wait(&self, timeout: Duration) {
        let guard = self.rung.lock().unwrap_or_else(|e| e.into_inner());
        let seen = *guard;
        let _ = self.changed.wait_timeout_while(guard, timeout, |n| *n == seen);
    }
}
