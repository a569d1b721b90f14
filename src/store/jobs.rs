//! Job records in an embedded SQLite database (WAL) in the data directory; result
//! files under `jobs/<id>/`. A job that was running when the server stopped is
//! queued again when the store opens.

use std::path::{Path, PathBuf};
use std::sync::Mutex;

use rusqlite::{params, Connection, OptionalExtension};
use serde::Serialize;

use crate::job::ErrorReport;

#[derive(Debug, thiserror::Error)]
pub enum StoreError {
    #[error("store database: {0}")]
    Database(#[from] rusqlite::Error),
    #[error("store files: {0}")]
    Io(#[from] std::io::Error),
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum JobStatus {
    Queued,
    Running,
    Succeeded,
    Failed,
    Canceled,
}

impl JobStatus {
    pub fn as_str(self) -> &'static str {
        match self {
            JobStatus::Queued => "queued",
            JobStatus::Running => "running",
            JobStatus::Succeeded => "succeeded",
            JobStatus::Failed => "failed",
            JobStatus::Canceled => "canceled",
        }
    }

    pub fn parse(s: &str) -> Option<Self> {
        [JobStatus::Queued, JobStatus::Running, JobStatus::Succeeded, JobStatus::Failed, JobStatus::Canceled]
            .into_iter()
            .find(|x| x.as_str() == s)
    }

    pub fn finished(self) -> bool {
        matches!(self, JobStatus::Succeeded | JobStatus::Failed | JobStatus::Canceled)
    }
}

/// What `GET /v1/jobs/{id}` shows.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct JobRecord {
    pub id: String,
    pub status: JobStatus,
    pub spec: serde_json::Value,
    pub progress: Option<serde_json::Value>,
    pub error: Option<ErrorReport>,
}

/// One event of a job's stream: its number, kind (`progress`, `stress`, `q6`,
/// `status`, `done`) and JSON data.
#[derive(Clone, Debug, PartialEq)]
pub struct StoredEvent {
    pub seq: u64,
    pub kind: String,
    pub data: String,
}

pub struct JobStore {
    conn: Mutex<Connection>,
    dir: PathBuf,
    /// bumped after every append: streams wait on it instead of polling
    appended: tokio::sync::watch::Sender<u64>,
}

impl JobStore {
    /// Opens (or creates) the store in `dir`; running jobs go back to the queue.
    pub fn open(dir: &Path) -> Result<Self, StoreError> {
        std::fs::create_dir_all(dir.join("jobs"))?;
        let conn = Connection::open(dir.join("granflow.sqlite"))?;
        conn.pragma_update(None, "journal_mode", "WAL")?;
        conn.pragma_update(None, "synchronous", "FULL")?;
        conn.execute_batch(
            "CREATE TABLE IF NOT EXISTS jobs (
                seq INTEGER PRIMARY KEY AUTOINCREMENT,
                id TEXT UNIQUE NOT NULL,
                status TEXT NOT NULL,
                spec TEXT NOT NULL,
                progress TEXT,
                error TEXT,
                idempotency_key TEXT UNIQUE
            );
            CREATE TABLE IF NOT EXISTS events (
                job TEXT NOT NULL,
                seq INTEGER NOT NULL,
                kind TEXT NOT NULL,
                data TEXT NOT NULL,
                PRIMARY KEY (job, seq)
            );
            UPDATE jobs SET status = 'queued', progress = NULL WHERE status = 'running';",
        )?;
        Ok(JobStore { conn: Mutex::new(conn), dir: dir.to_path_buf(), appended: tokio::sync::watch::Sender::new(0) })
    }

    fn conn(&self) -> std::sync::MutexGuard<'_, Connection> {
        self.conn.lock().unwrap_or_else(|e| e.into_inner())
    }

    /// Adds a queued job and returns its record.
    pub fn insert(&self, spec: &serde_json::Value, idempotency_key: Option<&str>) -> Result<JobRecord, StoreError> {
        let conn = self.conn();
        let tx = conn.unchecked_transaction()?;
        let next: i64 = tx.query_row("SELECT COALESCE(MAX(seq), 0) + 1 FROM jobs", [], |r| r.get(0))?;
        let id = format!("job-{next:08}");
        tx.execute(
            "INSERT INTO jobs (id, status, spec, idempotency_key) VALUES (?1, 'queued', ?2, ?3)",
            params![id, spec.to_string(), idempotency_key],
        )?;
        tx.commit()?;
        Ok(JobRecord { id, status: JobStatus::Queued, spec: spec.clone(), progress: None, error: None })
    }

    /// The job submitted with an idempotency key, if any.
    pub fn by_idempotency_key(&self, key: &str) -> Result<Option<JobRecord>, StoreError> {
        let conn = self.conn();
        let row = conn
            .query_row("SELECT id, status, spec, progress, error FROM jobs WHERE idempotency_key = ?1", [key], record)
            .optional()?;
        Ok(row)
    }

    pub fn get(&self, id: &str) -> Result<Option<JobRecord>, StoreError> {
        let conn = self.conn();
        let row = conn
            .query_row("SELECT id, status, spec, progress, error FROM jobs WHERE id = ?1", [id], record)
            .optional()?;
        Ok(row)
    }

    /// Jobs in id order after `from` (exclusive), with one of `statuses` (all if empty).
    /// How many jobs each status has, and the events per second of the running
    /// ones together: counted by the database, no job read.
    pub fn counts(&self) -> Result<(Vec<(JobStatus, u64)>, f64), StoreError> {
        let conn = self.conn();
        let mut stmt = conn.prepare("SELECT status, COUNT(*) FROM jobs GROUP BY status")?;
        let rows = stmt.query_map([], |r| Ok((r.get::<_, String>(0)?, r.get::<_, u64>(1)?)))?;
        let mut counts = Vec::new();
        for row in rows {
            let (status, n) = row?;
            if let Some(status) = JobStatus::parse(&status) {
                counts.push((status, n));
            }
        }
        let rate: Option<f64> = conn.query_row(
            "SELECT SUM(json_extract(progress, '$.events_per_second')) FROM jobs WHERE status = 'running'",
            [],
            |r| r.get(0),
        )?;
        Ok((counts, rate.unwrap_or(0.0)))
    }

    pub fn list(&self, statuses: &[JobStatus], limit: usize, from: Option<&str>) -> Result<Vec<JobRecord>, StoreError> {
        let conn = self.conn();
        let mut stmt = conn.prepare("SELECT id, status, spec, progress, error FROM jobs WHERE id > ?1 ORDER BY id")?;
        let rows = stmt.query_map([from.unwrap_or("")], record)?;
        let mut out = Vec::new();
        for r in rows {
            let r = r?;
            if statuses.is_empty() || statuses.contains(&r.status) {
                out.push(r);
                if out.len() == limit {
                    break;
                }
            }
        }
        Ok(out)
    }

    /// Ids of the queued jobs, oldest first.
    pub fn queued(&self) -> Result<Vec<String>, StoreError> {
        let conn = self.conn();
        let mut stmt = conn.prepare("SELECT id FROM jobs WHERE status = 'queued' ORDER BY seq")?;
        let ids = stmt.query_map([], |r| r.get(0))?.collect::<Result<Vec<String>, _>>()?;
        Ok(ids)
    }

    pub fn set_status(&self, id: &str, status: JobStatus, error: Option<&ErrorReport>) -> Result<(), StoreError> {
        self.conn().execute(
            "UPDATE jobs SET status = ?2, error = ?3 WHERE id = ?1",
            params![id, status.as_str(), error.and_then(|e| serde_json::to_string(e).ok())],
        )?;
        Ok(())
    }

    pub fn set_progress(&self, id: &str, progress: &serde_json::Value) -> Result<(), StoreError> {
        self.conn().execute("UPDATE jobs SET progress = ?2 WHERE id = ?1", params![id, progress.to_string()])?;
        Ok(())
    }

    /// Appends stream events of a job, numbered on from its last one.
    pub fn append_events(&self, id: &str, events: &[(&str, serde_json::Value)]) -> Result<(), StoreError> {
        if events.is_empty() {
            return Ok(());
        }
        let conn = self.conn();
        let tx = conn.unchecked_transaction()?;
        let mut seq: i64 =
            tx.query_row("SELECT COALESCE(MAX(seq), 0) FROM events WHERE job = ?1", [id], |r| r.get(0))?;
        for (kind, data) in events {
            seq += 1;
            tx.execute(
                "INSERT INTO events (job, seq, kind, data) VALUES (?1, ?2, ?3, ?4)",
                params![id, seq, kind, data.to_string()],
            )?;
        }
        tx.commit()?;
        drop(conn);
        self.wake();
        Ok(())
    }

    /// A receiver that changes after every append (and every `wake`).
    pub fn subscribe(&self) -> tokio::sync::watch::Receiver<u64> {
        self.appended.subscribe()
    }

    /// Wakes every subscriber (an append does; so does a shutdown).
    pub fn wake(&self) {
        self.appended.send_modify(|n| *n = n.wrapping_add(1));
    }

    /// Stream events of a job after sequence number `after`, oldest first.
    pub fn events_after(&self, id: &str, after: u64, limit: usize) -> Result<Vec<StoredEvent>, StoreError> {
        let conn = self.conn();
        let mut stmt =
            conn.prepare("SELECT seq, kind, data FROM events WHERE job = ?1 AND seq > ?2 ORDER BY seq LIMIT ?3")?;
        let rows = stmt.query_map(params![id, after as i64, limit as i64], |r| {
            Ok(StoredEvent { seq: r.get::<_, i64>(0)? as u64, kind: r.get(1)?, data: r.get(2)? })
        })?;
        Ok(rows.collect::<Result<Vec<_>, _>>()?)
    }

    pub fn delete(&self, id: &str) -> Result<(), StoreError> {
        self.conn().execute("DELETE FROM events WHERE job = ?1", [id])?;
        self.conn().execute("DELETE FROM jobs WHERE id = ?1", [id])?;
        let dir = self.results_dir(id);
        if dir.exists() {
            std::fs::remove_dir_all(dir)?;
        }
        Ok(())
    }

    /// Where the result files of a job live.
    pub fn results_dir(&self, id: &str) -> PathBuf {
        self.dir.join("jobs").join(id)
    }
}

fn record(r: &rusqlite::Row) -> rusqlite::Result<JobRecord> {
    fn json<T: serde::de::DeserializeOwned>(s: Option<String>) -> Option<T> {
        s.and_then(|s| serde_json::from_str(&s).ok())
    }
    let status: String = r.get(1)?;
    Ok(JobRecord {
        id: r.get(0)?,
        status: JobStatus::parse(&status).unwrap_or(JobStatus::Failed),
        spec: json(Some(r.get(2)?)).unwrap_or(serde_json::Value::Null),
        progress: json(r.get(3)?),
        error: json(r.get(4)?),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn running_jobs_are_queued_again_on_reopen() {
        let dir = std::env::temp_dir().join(format!("granflow-store-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        let store = JobStore::open(&dir).unwrap();
        let a = store.insert(&serde_json::json!({"scene": {"kind": "box"}}), None).unwrap();
        let b = store.insert(&serde_json::json!({"scene": {"kind": "box"}}), None).unwrap();
        assert!(b.id > a.id);
        store.set_status(&a.id, JobStatus::Running, None).unwrap();
        store.set_status(&b.id, JobStatus::Succeeded, None).unwrap();
        drop(store);
        let store = JobStore::open(&dir).unwrap();
        assert_eq!(store.get(&a.id).unwrap().unwrap().status, JobStatus::Queued);
        assert_eq!(store.get(&b.id).unwrap().unwrap().status, JobStatus::Succeeded);
        assert_eq!(store.queued().unwrap(), vec![a.id.clone()]);
        assert_eq!(store.list(&[JobStatus::Succeeded], 10, None).unwrap().len(), 1);
        assert!(store.get("job-missing").unwrap().is_none());
    }

    /// The database counts jobs by status and sums the running jobs' rates; a
    /// finished job's last rate does not count.
    #[test]
    fn counts_come_from_the_database() {
        let dir = std::env::temp_dir().join(format!("granflow-store-counts-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        let store = JobStore::open(&dir).unwrap();
        let spec = serde_json::json!({"scene": {"kind": "box"}});
        let ids: Vec<String> = (0..4).map(|_| store.insert(&spec, None).unwrap().id).collect();
        for (id, rate) in ids.iter().zip([1.5e5, 2.5e5, 7.0e5]) {
            store.set_status(id, JobStatus::Running, None).unwrap();
            store.set_progress(id, &serde_json::json!({"events_per_second": rate})).unwrap();
        }
        store.set_status(&ids[2], JobStatus::Succeeded, None).unwrap();
        let (counts, rate) = store.counts().unwrap();
        let count = |status| counts.iter().find(|(s, _)| *s == status).map_or(0, |(_, n)| *n);
        assert_eq!([count(JobStatus::Queued), count(JobStatus::Running), count(JobStatus::Succeeded)], [1, 2, 1]);
        assert_eq!(rate, 4.0e5);
        let _ = std::fs::remove_dir_all(&dir);
    }
}
