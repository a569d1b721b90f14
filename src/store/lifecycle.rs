//! A job's life in a store, written once for both databases: claimed (or failed
//! after too many crashes), started as a new attempt of its event log, its events
//! appended, put back on the queue, canceled, finished. Each store supplies the
//! few SQL statements of its dialect (`JobTx`) and runs these steps in its
//! transactions, under its own locks.

use super::events::{Done, JobEvent, StatusChange};
use super::jobs::{JobRecord, JobStatus, StoreError, MAX_CRASHES};
use crate::job::ErrorReport;

/// The statements of one open transaction that a job's lifecycle is made of.
pub(super) trait JobTx {
    /// The oldest job to claim: queued, or running with its lease run out; its id,
    /// status and crashes so far. Locked against other claims where the database can.
    fn next_claimable(&mut self) -> Result<Option<(String, JobStatus, u32)>, StoreError>;
    fn count_crash(&mut self, id: &str) -> Result<(), StoreError>;
    /// running, owned by `worker` for the lease, its error and cancel request cleared
    fn set_running(&mut self, id: &str, worker: &str, lease: std::time::Duration) -> Result<(), StoreError>;
    /// queued again, owned by nobody
    fn set_queued(&mut self, id: &str) -> Result<(), StoreError>;
    /// ended with `status` and the error's JSON, owned by nobody
    fn set_ended(&mut self, id: &str, status: JobStatus, error: Option<&str>) -> Result<(), StoreError>;
    /// the job's status, locked until the transaction ends where the database can
    fn status(&mut self, id: &str) -> Result<Option<JobStatus>, StoreError>;
    /// the waiting jobs that restart from `id`, oldest first
    fn dependents(&mut self, id: &str) -> Result<Vec<String>, StoreError>;
    fn request_cancel(&mut self, id: &str) -> Result<(), StoreError>;
    fn record(&mut self, id: &str) -> Result<JobRecord, StoreError>;
    /// the job's last event: its seq, kind and data
    fn last_event(&mut self, id: &str) -> Result<Option<(i64, String, String)>, StoreError>;
    fn insert_event(&mut self, id: &str, seq: i64, event: &JobEvent) -> Result<(), StoreError>;
    /// drops the job's events before `seq`, and `seq` too if `inclusive`
    fn delete_events(&mut self, id: &str, seq: i64, inclusive: bool) -> Result<(), StoreError>;
    /// tells every reader that events were appended (PostgreSQL's NOTIFY; the
    /// embedded store wakes its readers after the commit)
    fn announce_events(&mut self) -> Result<(), StoreError>;
}

/// The reason of the marker of a crashed attempt.
const CRASHED_ATTEMPT: &str = "an earlier attempt was interrupted by a crash";

/// Whether the last event of an attempt says the job was put back on the queue (a
/// shutdown's `queued`), which a new attempt keeps as it is; any other last event
/// (a batch, a progress, or the `running` of an attempt that died at once) ended in
/// a crash, and a `queued` marker that says so follows it.
fn put_back(kind: &str, data: &str) -> bool {
    matches!(JobEvent::decode(kind, data), Some(JobEvent::Status(change)) if change.status == JobStatus::Queued)
}

/// The error of a job failed for the attempts it lost to crashes.
pub(super) fn crashed() -> ErrorReport {
    ErrorReport {
        code: "internal".into(),
        message: format!(
            "the job's attempt was cut off {MAX_CRASHES} times (its server or worker crashed or lost it): it is not run again"
        ),
    }
}

/// Appends events to a job's log after its last.
pub(super) fn append(tx: &mut impl JobTx, id: &str, events: &[JobEvent]) -> Result<(), StoreError> {
    let mut seq = tx.last_event(id)?.map_or(0, |(seq, _, _)| seq);
    for event in events {
        seq += 1;
        tx.insert_event(id, seq, event)?;
    }
    tx.announce_events()
}

/// Starts a job's log again: the events of the attempts before are dropped but for
/// a `status` marker (the `queued` of a job put back, as it was; after a crash, a
/// `queued` that says so, after the crashed attempt's last event), then `running`.
/// An event is never rewritten: a live stream has seen it under its id.
fn start_attempt(tx: &mut impl JobTx, id: &str) -> Result<(), StoreError> {
    if let Some((seq, kind, data)) = tx.last_event(id)? {
        if put_back(&kind, &data) {
            tx.delete_events(id, seq, false)?;
        } else {
            append(tx, id, &[StatusChange::queued_because(CRASHED_ATTEMPT)])?;
            tx.delete_events(id, seq, true)?;
        }
    }
    append(tx, id, &[StatusChange::to(JobStatus::Running)])
}

/// Ends a job: its status and error, then the last events, the status change and
/// `done`. The jobs waiting for it are queued if it succeeded, and fail otherwise
/// (and theirs with them).
pub(super) fn finish(
    tx: &mut impl JobTx,
    id: &str,
    status: JobStatus,
    error: Option<&ErrorReport>,
    last_events: &[JobEvent],
) -> Result<(), StoreError> {
    tx.set_ended(id, status, error.and_then(|e| serde_json::to_string(e).ok()).as_deref())?;
    let change = JobEvent::Status(StatusChange { status, error: error.cloned(), reason: None });
    let events: Vec<JobEvent> = last_events.iter().cloned().chain([change, JobEvent::Done(Done {})]).collect();
    append(tx, id, &events)?;
    for dependent in tx.dependents(id)? {
        if status == JobStatus::Succeeded {
            tx.set_queued(&dependent)?;
            append(tx, &dependent, &[StatusChange::queued_because(&format!("job {id}, its start, succeeded"))])?;
        } else {
            finish(tx, &dependent, JobStatus::Failed, Some(&start_failed(id, status)), &[])?;
        }
    }
    Ok(())
}

/// The error of a job whose start job ended without succeeding.
pub(super) fn start_failed(start: &str, status: JobStatus) -> ErrorReport {
    ErrorReport {
        code: "dependency_failed".into(),
        message: format!("job {start}, the job it restarts from, {}: it has no state to start from", status.as_str()),
    }
}

/// Fails a job that was running at its `MAX_CRASHES`th crash (it may be their
/// cause); whether it did.
pub(super) fn fail_if_crashed_too_often(tx: &mut impl JobTx, id: &str, crashes: u32) -> Result<bool, StoreError> {
    let failed = crashes >= MAX_CRASHES;
    if failed {
        finish(tx, id, JobStatus::Failed, Some(&crashed()), &[])?;
    }
    Ok(failed)
}

/// Hands the oldest claimable job to `worker` under a lease, as a new attempt; a
/// running job whose lease ran out counts a crash, and fails at its last.
pub(super) fn claim(
    tx: &mut impl JobTx,
    worker: &str,
    lease: std::time::Duration,
) -> Result<Option<JobRecord>, StoreError> {
    while let Some((id, status, crashes)) = tx.next_claimable()? {
        if status == JobStatus::Running {
            tx.count_crash(&id)?;
            if fail_if_crashed_too_often(tx, &id, crashes + 1)? {
                continue;
            }
        }
        start_attempt(tx, &id)?;
        tx.set_running(&id, worker, lease)?;
        return tx.record(&id).map(Some);
    }
    Ok(None)
}

/// Cancels a waiting or queued job at once (true); a running one is asked to stop
/// at its next heartbeat (false), an ended one is left as it is.
pub(super) fn cancel(tx: &mut impl JobTx, id: &str) -> Result<bool, StoreError> {
    match tx.status(id)? {
        Some(JobStatus::Waiting | JobStatus::Queued) => {
            finish(tx, id, JobStatus::Canceled, None, &[])?;
            Ok(true)
        }
        Some(JobStatus::Running) => {
            tx.request_cancel(id)?;
            Ok(false)
        }
        _ => Ok(false),
    }
}

/// Puts a running job back on the queue, saying why.
pub(super) fn requeue(tx: &mut impl JobTx, id: &str, reason: &str) -> Result<(), StoreError> {
    tx.set_queued(id)?;
    append(tx, id, &[StatusChange::queued_because(reason)])
}
