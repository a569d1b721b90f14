//! Job records in an embedded SQLite database (WAL) in the data directory; result
//! files under `jobs/<id>/`. A job that was running when the server stopped is
//! queued again when the store opens.

use std::path::{Path, PathBuf};
use std::sync::Mutex;

use rusqlite::{params, Connection, OptionalExtension};
use serde::Serialize;

use super::events::{Done, JobEvent, StatusChange};
use crate::job::{ErrorReport, Progress};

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
    pub const ALL: [JobStatus; 5] =
        [JobStatus::Queued, JobStatus::Running, JobStatus::Succeeded, JobStatus::Failed, JobStatus::Canceled];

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
        JobStatus::ALL.into_iter().find(|x| x.as_str() == s)
    }

    pub fn finished(self) -> bool {
        matches!(self, JobStatus::Succeeded | JobStatus::Failed | JobStatus::Canceled)
    }
}

impl From<crate::job::Status> for JobStatus {
    fn from(status: crate::job::Status) -> Self {
        match status {
            crate::job::Status::Succeeded => JobStatus::Succeeded,
            crate::job::Status::Failed => JobStatus::Failed,
            crate::job::Status::Canceled => JobStatus::Canceled,
        }
    }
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

pub struct JobStore {
    conn: Mutex<Connection>,
    dir: PathBuf,
    /// bumped after every append: streams wait on it instead of polling
    appended: tokio::sync::watch::Sender<u64>,
}

/// Crashes of the server a job may be running at before it is failed instead of
/// run again.
pub const MAX_CRASHES: u32 = 3;

impl JobStore {
    /// Opens (or creates) the store in `dir`; running jobs go back to the queue (or
    /// fail, at their `MAX_CRASHES`th crash).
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
            );",
        )?;
        // columns that came after the first stores: added where they are missing
        for (column, added) in [
            ("crashes", "ALTER TABLE jobs ADD COLUMN crashes INTEGER NOT NULL DEFAULT 0;"),
            ("sweep", "ALTER TABLE jobs ADD COLUMN sweep TEXT; ALTER TABLE jobs ADD COLUMN point INTEGER;"),
        ] {
            if conn.prepare(&format!("SELECT {column} FROM jobs LIMIT 0")).is_err() {
                conn.execute_batch(added)?;
            }
        }
        conn.execute_batch(
            "CREATE TABLE IF NOT EXISTS sweeps (
                seq INTEGER PRIMARY KEY AUTOINCREMENT,
                id TEXT UNIQUE NOT NULL,
                spec TEXT NOT NULL
            );
            CREATE INDEX IF NOT EXISTS jobs_by_sweep ON jobs (sweep, point);",
        )?;
        // a job running now was interrupted by a crash: it runs again, unless it was
        // running at each of the last MAX_CRASHES crashes (it may be their cause)
        let error = ErrorReport {
            code: "internal".into(),
            message: format!("the job was running at {MAX_CRASHES} crashes of the server: it is not run again"),
        };
        let tx = conn.unchecked_transaction()?;
        tx.execute("UPDATE jobs SET crashes = crashes + 1 WHERE status = 'running'", [])?;
        let failed: Vec<String> = {
            let mut stmt = tx.prepare("SELECT id FROM jobs WHERE status = 'running' AND crashes >= ?1")?;
            let rows = stmt.query_map([MAX_CRASHES], |r| r.get(0))?;
            rows.collect::<Result<_, _>>()?
        };
        for id in &failed {
            finish_in(&tx, id, JobStatus::Failed, Some(&error), &[])?;
        }
        tx.execute("UPDATE jobs SET status = 'queued', progress = NULL WHERE status = 'running'", [])?;
        tx.commit()?;
        Ok(JobStore { conn: Mutex::new(conn), dir: dir.to_path_buf(), appended: tokio::sync::watch::Sender::new(0) })
    }

    fn conn(&self) -> std::sync::MutexGuard<'_, Connection> {
        self.conn.lock().unwrap_or_else(|e| e.into_inner())
    }

    /// Adds a queued job and returns its record, and true; or, when a job already
    /// holds `idempotency_key`, returns that one, and false. One step under the
    /// connection's lock, so concurrent submits with one key make one job. Ids
    /// count up from the highest ever given (SQLite's AUTOINCREMENT sequence), so a
    /// deleted job's id is never given again.
    pub fn insert(
        &self,
        spec: &serde_json::Value,
        idempotency_key: Option<&str>,
    ) -> Result<(JobRecord, bool), StoreError> {
        let conn = self.conn();
        if let Some(key) = idempotency_key {
            let sql = "SELECT id, status, spec, progress, error FROM jobs WHERE idempotency_key = ?1";
            if let Some(existing) = conn.query_row(sql, [key], record).optional()? {
                return Ok((existing, false));
            }
        }
        let tx = conn.unchecked_transaction()?;
        let id = insert_job(&tx, spec, idempotency_key, None)?;
        tx.commit()?;
        Ok((JobRecord { id, status: JobStatus::Queued, spec: spec.clone(), progress: None, error: None }, true))
    }

    /// Adds a sweep and one queued job per point, in one transaction: all or none.
    /// Returns the sweep's id and its jobs' ids in the points' order.
    pub fn insert_sweep(
        &self,
        sweep: &serde_json::Value,
        points: &[serde_json::Value],
    ) -> Result<(String, Vec<String>), StoreError> {
        let conn = self.conn();
        let tx = conn.unchecked_transaction()?;
        let next: i64 = tx.query_row(
            "SELECT MAX(COALESCE((SELECT seq FROM sqlite_sequence WHERE name = 'sweeps'), 0), COALESCE(MAX(seq), 0)) + 1 FROM sweeps",
            [],
            |r| r.get(0),
        )?;
        let id = format!("sweep-{next:08}");
        tx.execute("INSERT INTO sweeps (seq, id, spec) VALUES (?1, ?2, ?3)", params![next, id, sweep.to_string()])?;
        let jobs = points
            .iter()
            .enumerate()
            .map(|(k, spec)| insert_job(&tx, spec, None, Some((&id, k))))
            .collect::<rusqlite::Result<Vec<_>>>()?;
        tx.commit()?;
        Ok((id, jobs))
    }

    /// A sweep's spec as submitted.
    pub fn sweep(&self, id: &str) -> Result<Option<serde_json::Value>, StoreError> {
        let spec: Option<String> =
            self.conn().query_row("SELECT spec FROM sweeps WHERE id = ?1", [id], |r| r.get(0)).optional()?;
        Ok(spec.and_then(|s| serde_json::from_str(&s).ok()))
    }

    /// A sweep's jobs with their points' numbers, in the points' order.
    pub fn sweep_jobs(&self, id: &str) -> Result<Vec<(usize, JobRecord)>, StoreError> {
        let conn = self.conn();
        let mut stmt =
            conn.prepare("SELECT id, status, spec, progress, error, point FROM jobs WHERE sweep = ?1 ORDER BY point")?;
        let rows = stmt.query_map([id], |r| Ok((r.get::<_, i64>(5)? as usize, record(r)?)))?;
        Ok(rows.collect::<Result<Vec<_>, _>>()?)
    }

    /// Removes a sweep and its jobs with their files.
    pub fn delete_sweep(&self, id: &str) -> Result<(), StoreError> {
        for (_, job) in self.sweep_jobs(id)? {
            self.delete(&job.id)?;
        }
        self.conn().execute("DELETE FROM sweeps WHERE id = ?1", [id])?;
        Ok(())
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

    pub fn set_progress(&self, id: &str, progress: &Progress) -> Result<(), StoreError> {
        let progress = serde_json::to_string(progress).unwrap_or_default();
        self.conn().execute("UPDATE jobs SET progress = ?2 WHERE id = ?1", params![id, progress])?;
        Ok(())
    }

    /// Appends stream events of a job, numbered on from its last one.
    pub fn append_events(&self, id: &str, events: &[JobEvent]) -> Result<(), StoreError> {
        if events.is_empty() {
            return Ok(());
        }
        let conn = self.conn();
        let tx = conn.unchecked_transaction()?;
        insert_events(&tx, id, events)?;
        tx.commit()?;
        drop(conn);
        self.wake();
        Ok(())
    }

    /// Ends a job: its last events, then its final status (with the error of a
    /// failure) in the record and the log, and `done`, in one transaction.
    pub fn finish(
        &self,
        id: &str,
        status: JobStatus,
        error: Option<&ErrorReport>,
        last_events: &[JobEvent],
    ) -> Result<(), StoreError> {
        let conn = self.conn();
        let tx = conn.unchecked_transaction()?;
        finish_in(&tx, id, status, error, last_events)?;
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

    /// Starts a job's attempt in one transaction, or not at all (a full disk): the
    /// job becomes `running`, and its log starts again. The events of the attempts
    /// before are dropped but for their last, which stays as a `status` marker (the
    /// `queued` of a shutdown as it was; after a crash, a `queued` that says so), so
    /// sequence numbers go on and a replay sees one consistent attempt.
    pub fn start_attempt(&self, id: &str) -> Result<(), StoreError> {
        let conn = self.conn();
        let tx = conn.unchecked_transaction()?;
        let last: Option<(i64, String)> = tx
            .query_row("SELECT seq, kind FROM events WHERE job = ?1 ORDER BY seq DESC LIMIT 1", [id], |r| {
                Ok((r.get(0)?, r.get(1)?))
            })
            .optional()?;
        if let Some((seq, kind)) = last {
            tx.execute("DELETE FROM events WHERE job = ?1 AND seq < ?2", params![id, seq])?;
            if kind != "status" {
                let marker = StatusChange::queued_because("an earlier attempt was interrupted by a crash").data();
                tx.execute(
                    "UPDATE events SET kind = 'status', data = ?3 WHERE job = ?1 AND seq = ?2",
                    params![id, seq, marker],
                )?;
            }
        }
        tx.execute("UPDATE jobs SET status = 'running', error = NULL WHERE id = ?1", [id])?;
        insert_events(&tx, id, &[StatusChange::to(JobStatus::Running)])?;
        tx.commit()?;
        drop(conn);
        self.wake();
        Ok(())
    }

    /// Whether a job's event log has ended (holds its `done`).
    pub fn has_ended(&self, id: &str) -> Result<bool, StoreError> {
        let sql = "SELECT EXISTS (SELECT 1 FROM events WHERE job = ?1 AND kind = 'done')";
        Ok(self.conn().query_row(sql, [id], |r| r.get(0))?)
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

    /// Removes a job: its files first, so that a delete frees space even on a disk
    /// too full for the database to record it (the record then stays, without its
    /// files, until a delete succeeds).
    pub fn delete(&self, id: &str) -> Result<(), StoreError> {
        let dir = self.results_dir(id);
        if dir.exists() {
            std::fs::remove_dir_all(dir)?;
        }
        let conn = self.conn();
        let tx = conn.unchecked_transaction()?;
        tx.execute("DELETE FROM events WHERE job = ?1", [id])?;
        tx.execute("DELETE FROM jobs WHERE id = ?1", [id])?;
        tx.commit()?;
        Ok(())
    }

    /// Where the result files of a job live.
    pub fn results_dir(&self, id: &str) -> PathBuf {
        self.dir.join("jobs").join(id)
    }
}

/// Adds a queued job (of a sweep's point, if given) and returns its id. Ids count up
/// from the highest ever given (SQLite's AUTOINCREMENT sequence).
fn insert_job(
    tx: &rusqlite::Transaction,
    spec: &serde_json::Value,
    idempotency_key: Option<&str>,
    point: Option<(&str, usize)>,
) -> rusqlite::Result<String> {
    let next: i64 = tx.query_row(
        "SELECT MAX(COALESCE((SELECT seq FROM sqlite_sequence WHERE name = 'jobs'), 0), COALESCE(MAX(seq), 0)) + 1 FROM jobs",
        [],
        |r| r.get(0),
    )?;
    let id = format!("job-{next:08}");
    tx.execute(
        "INSERT INTO jobs (seq, id, status, spec, idempotency_key, sweep, point) VALUES (?1, ?2, 'queued', ?3, ?4, ?5, ?6)",
        params![next, id, spec.to_string(), idempotency_key, point.map(|p| p.0), point.map(|p| p.1 as i64)],
    )?;
    Ok(id)
}

/// Appends events to a job's log after its last.
fn insert_events(tx: &rusqlite::Transaction, id: &str, events: &[JobEvent]) -> rusqlite::Result<()> {
    let mut seq: i64 = tx.query_row("SELECT COALESCE(MAX(seq), 0) FROM events WHERE job = ?1", [id], |r| r.get(0))?;
    for event in events {
        seq += 1;
        tx.execute(
            "INSERT INTO events (job, seq, kind, data) VALUES (?1, ?2, ?3, ?4)",
            params![id, seq, event.kind(), event.data()],
        )?;
    }
    Ok(())
}

fn finish_in(
    tx: &rusqlite::Transaction,
    id: &str,
    status: JobStatus,
    error: Option<&ErrorReport>,
    last_events: &[JobEvent],
) -> rusqlite::Result<()> {
    tx.execute(
        "UPDATE jobs SET status = ?2, error = ?3 WHERE id = ?1",
        params![id, status.as_str(), error.and_then(|e| serde_json::to_string(e).ok())],
    )?;
    let change = JobEvent::Status(StatusChange { status, error: error.cloned(), reason: None });
    let events: Vec<JobEvent> = last_events.iter().cloned().chain([change, JobEvent::Done(Done {})]).collect();
    insert_events(tx, id, &events)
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
        let a = store.insert(&serde_json::json!({"scene": {"kind": "box"}}), None).unwrap().0;
        let b = store.insert(&serde_json::json!({"scene": {"kind": "box"}}), None).unwrap().0;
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
        let ids: Vec<String> = (0..4).map(|_| store.insert(&spec, None).unwrap().0.id).collect();
        for (id, rate) in ids.iter().zip([1.5e5, 2.5e5, 7.0e5]) {
            store.set_status(id, JobStatus::Running, None).unwrap();
            let progress = Progress {
                t: 0.0,
                t_star: None,
                events: 0,
                events_per_second: rate,
                fraction: 0.0,
                wall_seconds: 1.0,
                eta_seconds: None,
            };
            store.set_progress(id, &progress).unwrap();
        }
        store.set_status(&ids[2], JobStatus::Succeeded, None).unwrap();
        let (counts, rate) = store.counts().unwrap();
        let count = |status| counts.iter().find(|(s, _)| *s == status).map_or(0, |(_, n)| *n);
        assert_eq!([count(JobStatus::Queued), count(JobStatus::Running), count(JobStatus::Succeeded)], [1, 2, 1]);
        assert_eq!(rate, 4.0e5);
        let _ = std::fs::remove_dir_all(&dir);
    }

    /// Ids count up from the highest ever given: a deleted newest job's id is not
    /// given again.
    #[test]
    fn ids_are_never_reused() {
        let dir = std::env::temp_dir().join(format!("granflow-store-ids-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        let store = JobStore::open(&dir).unwrap();
        let spec = serde_json::json!({});
        let a = store.insert(&spec, None).unwrap().0.id;
        store.delete(&a).unwrap();
        let b = store.insert(&spec, None).unwrap().0.id;
        assert!(b > a, "{a} then {b}");
        drop(store);
        let store = JobStore::open(&dir).unwrap();
        store.delete(&b).unwrap();
        assert!(store.insert(&spec, None).unwrap().0.id > b);
        let _ = std::fs::remove_dir_all(&dir);
    }

    /// Concurrent inserts with one idempotency key make one job.
    #[test]
    fn one_idempotency_key_makes_one_job() {
        let dir = std::env::temp_dir().join(format!("granflow-store-key-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        let store = std::sync::Arc::new(JobStore::open(&dir).unwrap());
        let threads: Vec<_> = (0..16)
            .map(|_| {
                let store = store.clone();
                std::thread::spawn(move || store.insert(&serde_json::json!({"a": 1}), Some("k")).unwrap())
            })
            .collect();
        let results: Vec<(JobRecord, bool)> = threads.into_iter().map(|t| t.join().unwrap()).collect();
        assert_eq!(results.iter().filter(|(_, new)| *new).count(), 1);
        assert!(results.iter().all(|(r, _)| r.id == results[0].0.id));
        let _ = std::fs::remove_dir_all(&dir);
    }

    /// A job running at each of MAX_CRASHES crashes fails with `internal` and its
    /// stream ends, instead of running again at every start.
    #[test]
    fn a_job_running_at_every_crash_is_failed_not_rerun() {
        let dir = std::env::temp_dir().join(format!("granflow-store-crash-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        let id = JobStore::open(&dir).unwrap().insert(&serde_json::json!({}), None).unwrap().0.id;
        for crash in 1..=MAX_CRASHES {
            let store = JobStore::open(&dir).unwrap();
            let status = store.get(&id).unwrap().unwrap().status;
            assert_eq!(status, JobStatus::Queued, "before crash {crash}");
            store.set_status(&id, JobStatus::Running, None).unwrap();
        }
        let store = JobStore::open(&dir).unwrap();
        let record = store.get(&id).unwrap().unwrap();
        assert_eq!(record.status, JobStatus::Failed);
        assert_eq!(record.error.unwrap().code, "internal");
        assert_eq!(store.events_after(&id, 0, 10).unwrap().last().unwrap().kind, "done");
        assert!(store.queued().unwrap().is_empty());
        let _ = std::fs::remove_dir_all(&dir);
    }

    /// A new attempt drops the events of the ones before but for a marker, and the
    /// sequence numbers go on.
    #[test]
    fn a_new_attempt_starts_a_consistent_log() {
        let dir = std::env::temp_dir().join(format!("granflow-store-attempts-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        let store = JobStore::open(&dir).unwrap();
        let id = store.insert(&serde_json::json!({}), None).unwrap().0.id;
        let stopped = StatusChange::queued_because("server stopped");
        let running = StatusChange::to(JobStatus::Running);
        let stress = JobEvent::Stress(crate::store::events::StressBatch::new(&[]));
        store.append_events(&id, &[running.clone(), stress.clone()]).unwrap();
        store.append_events(&id, std::slice::from_ref(&stopped)).unwrap();
        store.start_attempt(&id).unwrap();
        let kept = store.events_after(&id, 0, 10).unwrap();
        assert_eq!(kept.len(), 2);
        assert_eq!((kept[0].seq, kept[0].kind.as_str()), (3, "status"));
        assert_eq!(JobEvent::decode(&kept[0].kind, &kept[0].data), Some(stopped));
        assert_eq!(JobEvent::decode(&kept[1].kind, &kept[1].data), Some(running.clone()));
        assert_eq!(store.get(&id).unwrap().unwrap().status, JobStatus::Running);
        // after a crash the last event is a stress batch: it becomes the marker
        store.append_events(&id, &[stress]).unwrap();
        store.start_attempt(&id).unwrap();
        let kept = store.events_after(&id, 0, 10).unwrap();
        assert_eq!((kept.len(), kept[0].seq, kept[0].kind.as_str()), (2, 5, "status"));
        assert!(kept[0].data.contains("crash"));
        assert_eq!(kept[1].seq, 6);
        let _ = std::fs::remove_dir_all(&dir);
    }

    /// When the database takes no writes (a full disk; here SQLite's query_only): a
    /// job's start is not recorded in part, it stays queued with its log as it was,
    /// and a delete still frees the job's files.
    #[test]
    fn a_store_that_takes_no_writes_starts_nothing_in_part_and_a_delete_frees_files() {
        let dir = std::env::temp_dir().join(format!("granflow-store-full-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        let store = JobStore::open(&dir).unwrap();
        let id = store.insert(&serde_json::json!({}), None).unwrap().0.id;
        store.append_events(&id, &[StatusChange::queued_because("server stopped")]).unwrap();
        let files = store.results_dir(&id);
        std::fs::create_dir_all(&files).unwrap();
        std::fs::write(files.join("big.csv"), vec![b'x'; 1 << 16]).unwrap();
        store.conn().execute_batch("PRAGMA query_only = 1;").unwrap();
        assert!(matches!(store.start_attempt(&id), Err(StoreError::Database(_))));
        assert_eq!(store.get(&id).unwrap().unwrap().status, JobStatus::Queued);
        assert_eq!(store.events_after(&id, 0, 10).unwrap().len(), 1);
        assert!(store.insert(&serde_json::json!({"a": 1}), None).is_err());
        assert!(store.delete(&id).is_err());
        assert!(!files.exists(), "the files are freed first");
        store.conn().execute_batch("PRAGMA query_only = 0;").unwrap();
        store.delete(&id).unwrap();
        assert!(store.get(&id).unwrap().is_none());
        let _ = std::fs::remove_dir_all(&dir);
    }
}
