//! The simulation service: jobs queued in the store (a bounded number waiting), each
//! claimed and run by one of a pool of blocking worker threads under a lease;
//! sweeps in `sweeps`; HTTP in `http` (with the page of `dashboard`), gRPC in `grpc`,
//! both served together by `server`.

mod codec;
pub mod dashboard;
mod error_code;
pub mod grpc;
pub mod http;
pub mod server;
mod shutdown;
pub mod studies;
pub mod sweeps;
mod worker;

use shutdown::Shutdown;

use std::collections::HashMap;
use std::path::Path;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::{Arc, Mutex};
use std::time::Duration;

pub use error_code::ErrorCode;

use crate::results;
use crate::spec::{Capacity, FieldError, InitialSpec, JobSpec, ParseError};
use crate::store::events::{Done, JobEvent};
use crate::store::jobs::{JobRecord, JobStatus, Store, StoreError, StoredEvent};

/// Every way a request can fail; each has one code of `ErrorCode`'s table.
#[derive(Debug, thiserror::Error)]
pub enum ServiceError {
    #[error("malformed spec: {0}")]
    Malformed(#[from] ParseError),
    #[error("invalid request ({} error{})", .0.len(), if .0.len() == 1 { "" } else { "s" })]
    Invalid(Vec<FieldError>),
    /// what was not found: `job <id>` or `sweep <id>`
    #[error("no {0}")]
    NotFound(String),
    #[error("the queue is full ({0} jobs waiting)")]
    QueueFull(usize),
    #[error("job {0} is {1}: {2}")]
    Conflict(String, &'static str, &'static str),
    #[error(transparent)]
    Store(#[from] StoreError),
    /// a bug, not the request's fault (a worker task that panicked, say)
    #[error("internal error: {0}")]
    Internal(String),
}

impl ServiceError {
    /// Its row of the one table of codes (HTTP status, gRPC code).
    pub fn code(&self) -> ErrorCode {
        match self {
            ServiceError::Malformed(_) => ErrorCode::Malformed,
            ServiceError::Invalid(_) => ErrorCode::Invalid,
            ServiceError::NotFound(_) => ErrorCode::NotFound,
            ServiceError::QueueFull(_) => ErrorCode::QueueFull,
            ServiceError::Conflict(..) => ErrorCode::Conflict,
            ServiceError::Store(_) => ErrorCode::Store,
            ServiceError::Internal(_) => ErrorCode::Internal,
        }
    }
}

/// Sizes of the service.
#[derive(Clone, Copy, Debug)]
pub struct Config {
    /// worker threads running jobs (0: this server only accepts and serves them)
    pub workers: usize,
    pub queue: usize,
    pub capacity: Capacity,
    /// how long a claimed job stays this server's without a heartbeat; on a shared
    /// store, a job whose server died is claimed again this long after
    pub lease: Duration,
}

impl Default for Config {
    fn default() -> Self {
        let workers = std::thread::available_parallelism().map_or(1, |n| n.get());
        Config { workers, queue: 256, capacity: Capacity::default(), lease: Duration::from_secs(15) }
    }
}

pub struct Service {
    /// open event streams
    subscribers: AtomicUsize,
    store: Arc<dyn Store>,
    queue_size: usize,
    capacity: Capacity,
    /// the cancel flags of the jobs running here, by id
    cancels: Arc<Mutex<HashMap<String, Arc<AtomicBool>>>>,
    shutdown: Arc<Shutdown>,
}

/// Events a stream reads at once.
const BATCH: usize = 500;

/// How long an idle stream waits for an append before it checks that its reader is
/// still there.
const IDLE: Duration = Duration::from_secs(1);

impl Service {
    /// Opens the embedded store in `data` and starts the workers.
    pub fn start(data: &Path, config: Config) -> Result<Arc<Self>, StoreError> {
        Ok(Self::with_store(Arc::new(crate::store::sqlite::SqliteStore::open(data)?), config))
    }

    /// Starts the workers on `store`: each claims the oldest waiting job, runs it
    /// under a lease it renews, and claims the next.
    pub fn with_store(store: Arc<dyn Store>, config: Config) -> Arc<Self> {
        let service = Arc::new(Service {
            subscribers: 0.into(),
            store,
            queue_size: config.queue,
            capacity: config.capacity,
            cancels: Arc::default(),
            shutdown: Arc::default(),
        });
        // the workers' names in the store: this host and process, and the thread
        let host = std::fs::read_to_string("/etc/hostname").map_or_else(|_| "host".into(), |h| h.trim().to_string());
        let handles = (0..config.workers)
            .map(|k| {
                let pool = worker::Pool {
                    name: format!("{host}:{}:{k}", std::process::id()),
                    store: service.store.clone(),
                    cancels: service.cancels.clone(),
                    shutdown: service.shutdown.clone(),
                    capacity: config.capacity,
                    lease: config.lease,
                };
                std::thread::spawn(move || pool.work())
            })
            .collect();
        service.shutdown.hold(handles);
        service
    }

    /// Stops taking jobs, ends the event streams and stops the solvers; their jobs go
    /// back on the queue for the next start. Returns when every worker has stopped.
    pub fn shutdown(&self) {
        // streams wake at the end, send the re-queued jobs' last events and end
        self.shutdown.run(|| self.store.ring(), || self.store.wake());
    }

    /// Validates and queues a spec given as JSON text. With an idempotency key, the
    /// same key and spec give back the job already made; the same key with another
    /// spec is a conflict.
    pub fn submit(&self, body: &str, idempotency_key: Option<&str>) -> Result<JobRecord, ServiceError> {
        let (spec, _) = self.checked(body)?;
        let value = serde_json::to_value(&spec).unwrap_or(serde_json::Value::Null);
        // the queue's bound counts the jobs waiting, so a cancelled one frees its place
        // at once (concurrent submits may pass it by as many as they are)
        let (counts, _) = self.store.counts()?;
        let waiting = counts.iter().find(|(status, _)| *status == JobStatus::Queued).map_or(0, |(_, n)| *n);
        if waiting >= self.queue_size as u64 && idempotency_key.is_none() {
            return Err(ServiceError::QueueFull(self.queue_size));
        }
        let (record, new) = self.store.insert(&value, idempotency_key)?;
        if !new {
            if record.spec == value {
                return Ok(record);
            }
            return Err(ServiceError::Conflict(
                record.id,
                record.status.as_str(),
                "that Idempotency-Key came with another spec",
            ));
        }
        Ok(record)
    }

    /// A restart names a job of this store, never a file: one that succeeded, whose
    /// final state fits the spec's scene (its particles, its box, its plates), or
    /// one that may still succeed (waiting, queued, running), which the new job waits
    /// for; its state is checked when the new job runs.
    fn check_restart(&self, spec: &JobSpec, derived: &crate::scene::Derived) -> Result<(), ServiceError> {
        let InitialSpec::Restart { job, path, .. } = &spec.scene.initial else { return Ok(()) };
        let invalid = |value: serde_json::Value, allowed: &str| {
            ServiceError::Invalid(vec![FieldError { path: "scene.initial".into(), value, allowed: allowed.into() }])
        };
        if path.is_some() {
            return Err(invalid(serde_json::json!(path), "a job id (\"job\"): the service reads no file paths"));
        }
        let id = job.as_deref().unwrap_or("");
        let allowed = "the id of a job of this server that has succeeded, or that is waiting, queued or running";
        let status = self.store.get(id)?.map(|r| r.status);
        if id.contains('/')
            || id.starts_with('.')
            || !status.is_some_and(|s| !s.finished() || s == JobStatus::Succeeded)
        {
            return Err(invalid(serde_json::json!(id), allowed));
        }
        if status != Some(JobStatus::Succeeded) {
            // the job waits for its start, whose state is checked when it runs
            return Ok(());
        }
        if self.store.result(id, "final_state.xyz")?.is_none() {
            return Err(invalid(serde_json::json!(id), allowed));
        }
        let bytes = self.store.result(id, "final_state.xyz")?.unwrap_or_default();
        let state = results::read_extended_xyz(&String::from_utf8_lossy(&bytes))
            .map_err(|e| invalid(serde_json::json!(id), &format!("a job whose final state reads ({e})")))?;
        match crate::scene::check_restart(Some(&state), derived, spec.scene.load.is_some()) {
            Err(crate::scene::SceneError::Invalid(errors)) => Err(ServiceError::Invalid(errors)),
            _ => Ok(()),
        }
    }

    /// The derived scene of a spec, or every error.
    pub fn validate(&self, body: &str) -> Result<crate::scene::Derived, ServiceError> {
        Ok(self.checked(body)?.1)
    }

    /// The one check of a spec for every door (submit and validate, HTTP and gRPC):
    /// it parses, every value is in range, the scene can be built from it, and a
    /// restart names a job of this server that has succeeded or may still.
    fn checked(&self, body: &str) -> Result<(JobSpec, crate::scene::Derived), ServiceError> {
        let mut spec = JobSpec::from_json(body)?;
        let derived = crate::scene::derive(&spec, self.capacity).map_err(ServiceError::Invalid)?;
        self.check_restart(&spec, &derived)?;
        // a job that names no wall-time limit runs under the server's
        if spec.run.max_wall_seconds.is_none() {
            spec.run.max_wall_seconds = self.capacity.max_job_seconds;
        }
        Ok((spec, derived))
    }

    pub fn get(&self, id: &str) -> Result<JobRecord, ServiceError> {
        self.store.get(id)?.ok_or_else(|| ServiceError::NotFound(format!("job {id}")))
    }

    /// Jobs newest first, older than `after`.
    pub fn list(
        &self,
        statuses: &[JobStatus],
        limit: usize,
        after: Option<&str>,
    ) -> Result<Vec<JobRecord>, ServiceError> {
        Ok(self.store.list(statuses, limit, after)?)
    }

    /// Asks a job to stop (idempotent); a queued job is canceled at once.
    pub fn cancel(&self, id: &str) -> Result<JobRecord, ServiceError> {
        self.get(id)?;
        // a job running here stops at once; one running elsewhere at its next heartbeat
        if let Some(flag) = self.cancels.lock().unwrap_or_else(|e| e.into_inner()).get(id) {
            flag.store(true, Ordering::Relaxed);
        }
        self.store.cancel(id)?;
        self.get(id)
    }

    /// Removes a finished job and its files.
    pub fn delete(&self, id: &str) -> Result<(), ServiceError> {
        let record = self.get(id)?;
        if !record.status.finished() {
            return Err(ServiceError::Conflict(id.into(), record.status.as_str(), "cancel it first"));
        }
        Ok(self.store.delete(id)?)
    }

    /// A result file of a finished job (`summary.json` when `name` is None).
    pub fn result_file(&self, id: &str, name: Option<&str>) -> Result<Vec<u8>, ServiceError> {
        let record = self.get(id)?;
        let name = name.unwrap_or("summary.json");
        let known = name.chars().all(|c| c.is_ascii_alphanumeric() || c == '_' || c == '.') && !name.starts_with('.');
        // files of a run cut short by a crash are never served: only a finished job's
        let file = if record.status.finished() && known { self.store.result(id, name)? } else { None };
        match file {
            Some(bytes) => Ok(bytes),
            None if record.status.finished() => Err(ServiceError::NotFound(format!("result file {name} of job {id}"))),
            None => Err(ServiceError::Conflict(id.into(), record.status.as_str(), "results come when it finishes")),
        }
    }

    /// The result files of a finished job: name, size, kind and media type.
    pub fn result_files(&self, id: &str) -> Result<Vec<ResultFile>, ServiceError> {
        let record = self.get(id)?;
        if !record.status.finished() {
            return Err(ServiceError::Conflict(id.into(), record.status.as_str(), "results come when it finishes"));
        }
        let files = self.store.result_files(id)?;
        Ok(files
            .into_iter()
            .map(|(name, bytes)| ResultFile { kind: file_kind(&name), media_type: content_type(&name), name, bytes })
            .collect())
    }

    /// The events of a job after `after`: those stored, then new ones as the job stores
    /// them, until `done` or shutdown. Each subscriber reads the store on its own task
    /// at its own pace: a slow or stalled one slows neither the solver nor the others,
    /// and one that falls behind simply reads older rows.
    pub async fn watch(self: &Arc<Self>, id: &str, after: u64) -> Result<WatchStream, ServiceError> {
        // sequence numbers are SQLite integers: a larger `after` is past them all
        let mut after = after.min(i64::MAX as u64);
        let (s, id) = (self.clone(), id.to_owned());
        {
            let (s, id) = (s.clone(), id.clone());
            blocking(move || s.get(&id)).await?;
        }
        let (tx, rx) = tokio::sync::mpsc::channel(64);
        let open = Subscriber::new(s.clone());
        // subscribed before the first read, so no append between a read and the
        // wait is missed
        let mut appended = s.store.subscribe();
        tokio::spawn(async move {
            let _open = open;
            loop {
                // read before the batch, so that the batch holds what a stopped
                // server stored last (the `queued` of its interrupted jobs)
                let stopped = s.shutdown.stopped();
                appended.borrow_and_update();
                let (s2, id2) = (s.clone(), id.clone());
                let Ok(batch) = blocking(move || Ok(s2.store.events_after(&id2, after, BATCH)?)).await else { return };
                let full = batch.len() == BATCH;
                if batch.is_empty() {
                    // past the end of a log that has ended: nothing more will come
                    let (s2, id2) = (s.clone(), id.clone());
                    let ended = blocking(move || Ok(s2.store.has_ended(&id2)?)).await;
                    if ended.unwrap_or(true) {
                        let _ = tx.send(StoredEvent::new(after, &JobEvent::Done(Done {}))).await;
                        return;
                    }
                }
                if batch.is_empty() && !stopped {
                    // a reader that left while nothing happened ends its stream here
                    if tx.is_closed() {
                        return;
                    }
                    // woken by the next append; the timeout notices a reader gone
                    let _ = tokio::time::timeout(IDLE, appended.changed()).await;
                }
                for event in batch {
                    after = event.seq;
                    let done = event.kind == "done";
                    if tx.send(event).await.is_err() || done {
                        return;
                    }
                }
                if stopped && !full {
                    return;
                }
            }
        });
        Ok(tokio_stream::wrappers::ReceiverStream::new(rx))
    }

    /// Prometheus text: jobs by status, events/s of the running jobs, open streams.
    pub fn metrics(&self) -> Result<String, ServiceError> {
        use std::fmt::Write;
        let (counts, rate) = self.store.counts()?;
        let count = |status: JobStatus| counts.iter().find(|(s, _)| *s == status).map_or(0, |(_, n)| *n);
        let mut out = String::from("# HELP granflow_jobs Jobs by status.\n# TYPE granflow_jobs gauge\n");
        for status in JobStatus::ALL {
            let _ = writeln!(out, "granflow_jobs{{status=\"{}\"}} {}", status.as_str(), count(status));
        }
        let _ = writeln!(out, "# HELP granflow_events_per_second Events per second of the running jobs.\n# TYPE granflow_events_per_second gauge\ngranflow_events_per_second {rate}");
        let queued = count(JobStatus::Queued);
        let _ = writeln!(out, "# HELP granflow_queue_length Jobs waiting for a worker.\n# TYPE granflow_queue_length gauge\ngranflow_queue_length {queued}");
        let subscribers = self.subscribers();
        let _ = writeln!(out, "# HELP granflow_stream_subscribers Open event streams.\n# TYPE granflow_stream_subscribers gauge\ngranflow_stream_subscribers {subscribers}");
        Ok(out)
    }

    /// No job of the store is queued or running, and none runs here: a batch worker
    /// may exit.
    pub fn drained(&self) -> Result<bool, ServiceError> {
        let (counts, _) = self.store.counts()?;
        let busy = counts.iter().any(|(s, n)| matches!(s, JobStatus::Queued | JobStatus::Running) && *n > 0);
        Ok(!busy && self.cancels.lock().unwrap_or_else(|e| e.into_inner()).is_empty())
    }

    /// Open event streams.
    pub fn subscribers(&self) -> usize {
        self.subscribers.load(Ordering::Relaxed)
    }
}

/// A job's events, as `Service::watch` delivers them.
pub type WatchStream = tokio_stream::wrappers::ReceiverStream<StoredEvent>;

/// Counts an open stream for as long as it lives, however it ends.
struct Subscriber(Arc<Service>);

impl Subscriber {
    fn new(service: Arc<Service>) -> Self {
        service.subscribers.fetch_add(1, Ordering::Relaxed);
        Subscriber(service)
    }
}

impl Drop for Subscriber {
    fn drop(&mut self) {
        self.0.subscribers.fetch_sub(1, Ordering::Relaxed);
    }
}

/// Whether an `Authorization` value is `Bearer <expected>`, compared in a time that
/// does not depend on where the two first differ.
pub(crate) fn bearer_matches(authorization: Option<&str>, expected: &str) -> bool {
    let given = authorization.and_then(|v| v.strip_prefix("Bearer ")).unwrap_or("").as_bytes();
    given.len() == expected.len() && given.iter().zip(expected.as_bytes()).fold(0u8, |acc, (x, y)| acc | (x ^ y)) == 0
}

/// One result file of a job, as the listing shows it.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct ResultFile {
    pub name: String,
    pub bytes: u64,
    /// `summary`, `series` (CSV or Parquet tables), `state` (the final state and
    /// its exports) or `figure`
    pub kind: &'static str,
    pub media_type: &'static str,
}

/// What a result file holds, by its name.
fn file_kind(name: &str) -> &'static str {
    match name.rsplit('.').next() {
        _ if name == "summary.json" => "summary",
        _ if name.starts_with("final_state") => "state",
        Some("png") => "figure",
        _ => "series",
    }
}

/// The media type of a result file, by its extension.
pub(crate) fn content_type(file: &str) -> &'static str {
    match file.rsplit('.').next() {
        Some("json") => "application/json",
        Some("csv") => "text/csv",
        Some("png") => "image/png",
        Some("parquet") => "application/vnd.apache.parquet",
        _ => "text/plain",
    }
}

/// Blocking store calls leave the async runtime's threads free.
pub(crate) async fn blocking<T: Send + 'static>(
    f: impl FnOnce() -> Result<T, ServiceError> + Send + 'static,
) -> Result<T, ServiceError> {
    tokio::task::spawn_blocking(f).await.unwrap_or_else(|e| Err(ServiceError::Internal(e.to_string())))
}
