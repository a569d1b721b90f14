//! The embedded store's SQL: a job's insert (queued, or waiting for its start job)
//! and the statements of its lifecycle (`JobTx`), over one open transaction.

use std::time::{Duration, SystemTime};

use rusqlite::{params, OptionalExtension, Transaction};

use crate::store::events::JobEvent;
use crate::store::jobs::{first_status, start_job, JobRecord, JobStatus, StoreError, RECORD};
use crate::store::lifecycle::JobTx;

/// Seconds since 1970: one process holds the leases, so its clock is the only one.
pub(super) fn now() -> f64 {
    SystemTime::now().duration_since(SystemTime::UNIX_EPOCH).map_or(0.0, |d| d.as_secs_f64())
}

/// Adds a job (of a sweep's point, if given), queued or waiting for its start job,
/// and returns its id and status. Ids count up from the highest ever given
/// (SQLite's AUTOINCREMENT sequence).
pub(super) fn insert_job(
    tx: &Transaction,
    spec: &serde_json::Value,
    idempotency_key: Option<&str>,
    point: Option<(&str, usize)>,
) -> rusqlite::Result<(String, JobStatus)> {
    let parent = start_job(spec);
    let start: Option<String> = match parent {
        Some(p) => tx.query_row("SELECT status FROM jobs WHERE id = ?1", [p], |r| r.get(0)).optional()?,
        None => None,
    };
    let status = first_status(start.as_deref().and_then(JobStatus::parse));
    let next: i64 = tx.query_row(
        "SELECT MAX(COALESCE((SELECT seq FROM sqlite_sequence WHERE name = 'jobs'), 0), COALESCE(MAX(seq), 0)) + 1 FROM jobs",
        [],
        |r| r.get(0),
    )?;
    let id = format!("job-{next:08}");
    tx.execute(
        "INSERT INTO jobs (seq, id, status, spec, idempotency_key, sweep, point, parent)
         VALUES (?1, ?2, ?3, ?4, ?5, ?6, ?7, ?8)",
        params![
            next,
            id,
            status.as_str(),
            spec.to_string(),
            idempotency_key,
            point.map(|p| p.0),
            point.map(|p| p.1 as i64),
            parent
        ],
    )?;
    Ok((id, status))
}

/// The embedded store's statements of a job's lifecycle. Its one connection is
/// behind a lock, so no row lock is needed.
impl JobTx for Transaction<'_> {
    fn next_claimable(&mut self) -> Result<Option<(String, JobStatus, u32)>, StoreError> {
        let next: Option<(String, String, u32)> = self
            .query_row(
                "SELECT id, status, crashes FROM jobs
                 WHERE status = 'queued' OR (status = 'running' AND lease_until < ?1) ORDER BY seq LIMIT 1",
                [now()],
                |r| Ok((r.get(0)?, r.get(1)?, r.get(2)?)),
            )
            .optional()?;
        Ok(next.map(|(id, status, crashes)| (id, JobStatus::parse(&status).unwrap_or(JobStatus::Failed), crashes)))
    }

    fn count_crash(&mut self, id: &str) -> Result<(), StoreError> {
        self.execute("UPDATE jobs SET crashes = crashes + 1 WHERE id = ?1", [id])?;
        Ok(())
    }

    fn set_running(&mut self, id: &str, worker: &str, lease: Duration) -> Result<(), StoreError> {
        self.execute(
            "UPDATE jobs SET status = 'running', error = NULL, owner = ?2, lease_until = ?3, cancel_requested = 0
             WHERE id = ?1",
            params![id, worker, now() + lease.as_secs_f64()],
        )?;
        Ok(())
    }

    fn set_queued(&mut self, id: &str) -> Result<(), StoreError> {
        self.execute("UPDATE jobs SET status = 'queued', owner = NULL, lease_until = NULL WHERE id = ?1", [id])?;
        Ok(())
    }

    fn set_ended(&mut self, id: &str, status: JobStatus, error: Option<&str>) -> Result<(), StoreError> {
        self.execute(
            "UPDATE jobs SET status = ?2, error = ?3, owner = NULL, lease_until = NULL WHERE id = ?1",
            params![id, status.as_str(), error],
        )?;
        Ok(())
    }

    fn status(&mut self, id: &str) -> Result<Option<JobStatus>, StoreError> {
        let status: Option<String> =
            self.query_row("SELECT status FROM jobs WHERE id = ?1", [id], |r| r.get(0)).optional()?;
        Ok(status.and_then(|s| JobStatus::parse(&s)))
    }

    fn dependents(&mut self, id: &str) -> Result<Vec<String>, StoreError> {
        let mut stmt = self.prepare("SELECT id FROM jobs WHERE parent = ?1 AND status = 'waiting' ORDER BY seq")?;
        let ids = stmt.query_map([id], |r| r.get(0))?.collect::<Result<_, _>>()?;
        Ok(ids)
    }

    fn request_cancel(&mut self, id: &str) -> Result<(), StoreError> {
        self.execute("UPDATE jobs SET cancel_requested = 1 WHERE id = ?1", [id])?;
        Ok(())
    }

    fn record(&mut self, id: &str) -> Result<JobRecord, StoreError> {
        Ok(self.query_row(&format!("{RECORD} WHERE id = ?1"), [id], record)?)
    }

    fn last_event(&mut self, id: &str) -> Result<Option<(i64, String, String)>, StoreError> {
        let sql = "SELECT seq, kind, data FROM events WHERE job = ?1 ORDER BY seq DESC LIMIT 1";
        Ok(self.query_row(sql, [id], |r| Ok((r.get(0)?, r.get(1)?, r.get(2)?))).optional()?)
    }

    fn insert_event(&mut self, id: &str, seq: i64, event: &JobEvent) -> Result<(), StoreError> {
        self.execute(
            "INSERT INTO events (job, seq, kind, data) VALUES (?1, ?2, ?3, ?4)",
            params![id, seq, event.kind(), event.data()],
        )?;
        Ok(())
    }

    fn delete_events(&mut self, id: &str, seq: i64, inclusive: bool) -> Result<(), StoreError> {
        let sql = if inclusive {
            "DELETE FROM events WHERE job = ?1 AND seq <= ?2"
        } else {
            "DELETE FROM events WHERE job = ?1 AND seq < ?2"
        };
        self.execute(sql, params![id, seq])?;
        Ok(())
    }

    fn announce_events(&mut self) -> Result<(), StoreError> {
        Ok(())
    }
}

pub(super) fn record(r: &rusqlite::Row) -> rusqlite::Result<JobRecord> {
    let status: String = r.get(1)?;
    let spec: String = r.get(2)?;
    Ok(JobRecord::from_columns(r.get(0)?, &status, &spec, r.get(3)?, r.get(4)?))
}
