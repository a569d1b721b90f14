//! The embedded store of one server: job records in an SQLite database (WAL) in the
//! data directory, result files under `jobs/<id>/`. It belongs to one process: a job
//! that was running when that process stopped is queued again when the store opens
//! (failed at its `MAX_CRASHES`th crash), so it does not wait out its lease.

use std::path::{Path, PathBuf};
use std::sync::Mutex;
use std::time::Duration;

use rusqlite::{params, Connection, OptionalExtension, Transaction};

use super::events::JobEvent;
use super::jobs::{Bell, Heartbeat, JobRecord, JobStatus, Store, StoreError, StoredEvent, RECORD};
use super::lifecycle;
use crate::job::{ErrorReport, Progress};

mod statements;
use statements::{insert_job, now, record};

pub struct SqliteStore {
    conn: Mutex<Connection>,
    /// held open, and locked, for as long as the store is: one process per store
    _owner: std::fs::File,
    dir: PathBuf,
    /// bumped after every append: streams wait on it instead of polling
    appended: tokio::sync::watch::Sender<u64>,
    work: Bell,
}

impl SqliteStore {
    /// Opens (or creates) the store in `dir`; running jobs go back to the queue (or
    /// fail, at their `MAX_CRASHES`th crash).
    pub fn open(dir: &Path) -> Result<Self, StoreError> {
        std::fs::create_dir_all(dir.join("jobs"))?;
        let owner = lock_owner(dir)?;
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
            (
                "owner",
                "ALTER TABLE jobs ADD COLUMN owner TEXT; ALTER TABLE jobs ADD COLUMN lease_until REAL;
                 ALTER TABLE jobs ADD COLUMN cancel_requested INTEGER NOT NULL DEFAULT 0;",
            ),
            ("parent", "ALTER TABLE jobs ADD COLUMN parent TEXT;"),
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
        let mut tx = conn.unchecked_transaction()?;
        tx.execute("UPDATE jobs SET crashes = crashes + 1 WHERE status = 'running'", [])?;
        let running: Vec<(String, u32)> = {
            let mut stmt = tx.prepare("SELECT id, crashes FROM jobs WHERE status = 'running'")?;
            let rows = stmt.query_map([], |r| Ok((r.get(0)?, r.get(1)?)))?;
            rows.collect::<Result<_, _>>()?
        };
        for (id, crashes) in &running {
            lifecycle::fail_if_crashed_too_often(&mut tx, id, *crashes)?;
        }
        tx.execute(
            "UPDATE jobs SET status = 'queued', progress = NULL, owner = NULL, lease_until = NULL WHERE status = 'running'",
            [],
        )?;
        tx.commit()?;
        Ok(SqliteStore {
            conn: Mutex::new(conn),
            _owner: owner,
            dir: dir.to_path_buf(),
            appended: tokio::sync::watch::Sender::new(0),
            work: Bell::default(),
        })
    }

    fn conn(&self) -> std::sync::MutexGuard<'_, Connection> {
        self.conn.lock().unwrap_or_else(|e| e.into_inner())
    }

    /// Runs `write` in a transaction if `worker` holds the running job `id`.
    fn as_owner<T>(
        &self,
        id: &str,
        worker: &str,
        write: impl FnOnce(&mut Transaction) -> Result<T, StoreError>,
    ) -> Result<T, StoreError> {
        let conn = self.conn();
        let mut tx = conn.unchecked_transaction()?;
        let owner: Option<Option<String>> = tx
            .query_row("SELECT owner FROM jobs WHERE id = ?1 AND status = 'running'", [id], |r| r.get(0))
            .optional()?;
        if owner.flatten().as_deref() != Some(worker) {
            return Err(StoreError::LeaseLost(id.into()));
        }
        let out = write(&mut tx)?;
        tx.commit()?;
        Ok(out)
    }

    #[cfg(test)]
    pub(crate) fn read_only(&self, on: bool) {
        let _ = self.conn().execute_batch(if on { "PRAGMA query_only = 1;" } else { "PRAGMA query_only = 0;" });
    }
}

/// Takes the store's lock file: a second process on the same store would queue
/// again, at its open, the jobs the first is running, and run them twice. The lock
/// goes with the process, however it ends.
fn lock_owner(dir: &Path) -> Result<std::fs::File, StoreError> {
    let file = std::fs::OpenOptions::new().create(true).truncate(false).write(true).open(dir.join("granflow.lock"))?;
    #[cfg(target_os = "linux")]
    {
        use std::os::fd::AsRawFd;
        // SAFETY: flock on a descriptor this function owns; no memory is shared
        if unsafe { libc::flock(file.as_raw_fd(), libc::LOCK_EX | libc::LOCK_NB) } != 0 {
            return Err(StoreError::Busy(dir.to_path_buf()));
        }
    }
    Ok(file)
}

impl Store for SqliteStore {
    /// One step under the connection's lock, so concurrent submits with one key make
    /// one job. Ids count up from the highest ever given (SQLite's AUTOINCREMENT
    /// sequence), so a deleted job's id is never given again.
    fn insert(&self, spec: &serde_json::Value, idempotency_key: Option<&str>) -> Result<(JobRecord, bool), StoreError> {
        let conn = self.conn();
        if let Some(key) = idempotency_key {
            let sql = format!("{RECORD} WHERE idempotency_key = ?1");
            if let Some(existing) = conn.query_row(&sql, [key], record).optional()? {
                return Ok((existing, false));
            }
        }
        let tx = conn.unchecked_transaction()?;
        let (id, status) = insert_job(&tx, spec, idempotency_key, None)?;
        tx.commit()?;
        drop(conn);
        self.work.ring();
        Ok((JobRecord { id, status, spec: spec.clone(), progress: None, error: None }, true))
    }

    fn get(&self, id: &str) -> Result<Option<JobRecord>, StoreError> {
        Ok(self.conn().query_row(&format!("{RECORD} WHERE id = ?1"), [id], record).optional()?)
    }

    /// Counted by the database, no job read.
    fn counts(&self) -> Result<(Vec<(JobStatus, u64)>, f64), StoreError> {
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

    fn list(&self, statuses: &[JobStatus], limit: usize, after: Option<&str>) -> Result<Vec<JobRecord>, StoreError> {
        let conn = self.conn();
        let mut stmt = conn.prepare(&format!("{RECORD} WHERE ?1 = '' OR id < ?1 ORDER BY id DESC"))?;
        let rows = stmt.query_map([after.unwrap_or("")], record)?;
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

    fn import(
        &self,
        spec: &serde_json::Value,
        idempotency_key: &str,
        files: &[(&str, &[u8])],
    ) -> Result<(JobRecord, bool), StoreError> {
        let conn = self.conn();
        let sql = format!("{RECORD} WHERE idempotency_key = ?1");
        if let Some(existing) = conn.query_row(&sql, [idempotency_key], record).optional()? {
            return Ok((existing, false));
        }
        let mut tx = conn.unchecked_transaction()?;
        let (id, _) = insert_job(&tx, spec, Some(idempotency_key), None)?;
        let dir = self.scratch(&id);
        let written = (|| {
            std::fs::create_dir_all(&dir)?;
            for (name, bytes) in files {
                crate::results::write_atomic(&dir, name, bytes)?;
            }
            lifecycle::finish(&mut tx, &id, JobStatus::Succeeded, None, &[])?;
            Ok::<_, StoreError>(tx.commit()?)
        })();
        // an id not recorded is given again: it must find no files of this one
        if let Err(e) = written {
            let _ = std::fs::remove_dir_all(&dir);
            return Err(e);
        }
        let imported = conn.query_row(&format!("{RECORD} WHERE id = ?1"), [&id], record)?;
        Ok((imported, true))
    }

    fn keyed(&self, prefix: &str) -> Result<Vec<(String, JobRecord)>, StoreError> {
        let conn = self.conn();
        let mut stmt = conn.prepare(
            "SELECT id, status, spec, progress, error, idempotency_key FROM jobs
             WHERE substr(idempotency_key, 1, length(?1)) = ?1 ORDER BY seq",
        )?;
        let rows = stmt.query_map([prefix], |r| Ok((r.get::<_, String>(5)?, record(r)?)))?;
        Ok(rows.collect::<Result<Vec<_>, _>>()?)
    }

    fn delete(&self, id: &str) -> Result<(), StoreError> {
        let dir = self.scratch(id);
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

    fn insert_sweep(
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
            .map(|(k, spec)| insert_job(&tx, spec, None, Some((&id, k))).map(|(job, _)| job))
            .collect::<rusqlite::Result<Vec<_>>>()?;
        tx.commit()?;
        drop(conn);
        self.work.ring();
        Ok((id, jobs))
    }

    fn sweep(&self, id: &str) -> Result<Option<serde_json::Value>, StoreError> {
        let spec: Option<String> =
            self.conn().query_row("SELECT spec FROM sweeps WHERE id = ?1", [id], |r| r.get(0)).optional()?;
        Ok(spec.and_then(|s| serde_json::from_str(&s).ok()))
    }

    fn sweeps(&self, limit: usize, after: Option<&str>) -> Result<Vec<String>, StoreError> {
        let conn = self.conn();
        let mut stmt = conn.prepare("SELECT id FROM sweeps WHERE ?1 = '' OR id < ?1 ORDER BY id DESC LIMIT ?2")?;
        let ids = stmt.query_map(params![after.unwrap_or(""), limit as i64], |r| r.get(0))?;
        Ok(ids.collect::<Result<Vec<String>, _>>()?)
    }

    fn sweep_jobs(&self, id: &str) -> Result<Vec<(usize, JobRecord)>, StoreError> {
        let conn = self.conn();
        let mut stmt =
            conn.prepare("SELECT id, status, spec, progress, error, point FROM jobs WHERE sweep = ?1 ORDER BY point")?;
        let rows = stmt.query_map([id], |r| Ok((r.get::<_, i64>(5)? as usize, record(r)?)))?;
        Ok(rows.collect::<Result<Vec<_>, _>>()?)
    }

    fn forget_sweep(&self, id: &str) -> Result<(), StoreError> {
        self.conn().execute("DELETE FROM sweeps WHERE id = ?1", [id])?;
        Ok(())
    }

    fn claim(&self, worker: &str, lease: Duration) -> Result<Option<JobRecord>, StoreError> {
        let conn = self.conn();
        let mut tx = conn.unchecked_transaction()?;
        let claimed = lifecycle::claim(&mut tx, worker, lease)?;
        tx.commit()?;
        drop(conn);
        if claimed.is_some() {
            self.wake();
        }
        Ok(claimed)
    }

    fn heartbeat(&self, id: &str, worker: &str, lease: Duration) -> Result<Heartbeat, StoreError> {
        let cancel: Option<bool> = self
            .conn()
            .query_row(
                "UPDATE jobs SET lease_until = ?3 WHERE id = ?1 AND owner = ?2 AND status = 'running'
                 RETURNING cancel_requested",
                params![id, worker, now() + lease.as_secs_f64()],
                |r| r.get(0),
            )
            .optional()?;
        Ok(cancel.map_or(Heartbeat::Lost, |cancel| Heartbeat::Held { cancel }))
    }

    fn cancel(&self, id: &str) -> Result<bool, StoreError> {
        let conn = self.conn();
        let mut tx = conn.unchecked_transaction()?;
        let canceled = lifecycle::cancel(&mut tx, id)?;
        tx.commit()?;
        drop(conn);
        self.wake();
        Ok(canceled)
    }

    fn requeue(&self, id: &str, worker: &str, reason: &str) -> Result<(), StoreError> {
        self.as_owner(id, worker, |tx| lifecycle::requeue(tx, id, reason))?;
        self.wake();
        self.work.ring();
        Ok(())
    }

    fn set_progress(&self, id: &str, worker: &str, progress: &Progress) -> Result<(), StoreError> {
        let progress = serde_json::to_string(progress).unwrap_or_default();
        self.as_owner(id, worker, |tx| {
            Ok(tx.execute("UPDATE jobs SET progress = ?2 WHERE id = ?1", params![id, progress])?)
        })?;
        Ok(())
    }

    fn append_events(&self, id: &str, worker: &str, events: &[JobEvent]) -> Result<(), StoreError> {
        if events.is_empty() {
            return Ok(());
        }
        self.as_owner(id, worker, |tx| lifecycle::append(tx, id, events))?;
        self.wake();
        Ok(())
    }

    fn finish(
        &self,
        id: &str,
        worker: &str,
        status: JobStatus,
        error: Option<&ErrorReport>,
        last_events: &[JobEvent],
    ) -> Result<(), StoreError> {
        self.as_owner(id, worker, |tx| lifecycle::finish(tx, id, status, error, last_events))?;
        self.wake();
        Ok(())
    }

    fn has_ended(&self, id: &str) -> Result<bool, StoreError> {
        let sql = "SELECT EXISTS (SELECT 1 FROM events WHERE job = ?1 AND kind = 'done')";
        Ok(self.conn().query_row(sql, [id], |r| r.get(0))?)
    }

    fn events_after(&self, id: &str, after: u64, limit: usize) -> Result<Vec<StoredEvent>, StoreError> {
        let conn = self.conn();
        let mut stmt =
            conn.prepare("SELECT seq, kind, data FROM events WHERE job = ?1 AND seq > ?2 ORDER BY seq LIMIT ?3")?;
        let after = after.min(i64::MAX as u64) as i64;
        let rows = stmt.query_map(params![id, after, limit as i64], |r| {
            Ok(StoredEvent { seq: r.get::<_, i64>(0)? as u64, kind: r.get(1)?, data: r.get(2)? })
        })?;
        Ok(rows.collect::<Result<Vec<_>, _>>()?)
    }

    fn subscribe(&self) -> tokio::sync::watch::Receiver<u64> {
        self.appended.subscribe()
    }

    fn wake(&self) {
        self.appended.send_modify(|n| *n = n.wrapping_add(1));
    }

    fn wait_for_work(&self, timeout: Duration) {
        self.work.wait(timeout);
    }

    fn ring(&self) {
        self.work.ring();
    }

    fn scratch(&self, id: &str) -> PathBuf {
        self.dir.join("jobs").join(id)
    }

    /// The files stay where the run wrote them.
    fn keep_results(&self, _id: &str, _worker: &str) -> Result<(), StoreError> {
        Ok(())
    }

    fn result(&self, id: &str, name: &str) -> Result<Option<Vec<u8>>, StoreError> {
        let path = self.scratch(id).join(name);
        let regular = std::fs::symlink_metadata(&path).is_ok_and(|m| m.file_type().is_file());
        if !regular {
            return Ok(None);
        }
        Ok(Some(std::fs::read(path)?))
    }

    fn result_files(&self, id: &str) -> Result<Vec<(String, u64)>, StoreError> {
        let mut files = Vec::new();
        let entries = match std::fs::read_dir(self.scratch(id)) {
            Ok(entries) => entries,
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(files),
            Err(e) => return Err(e.into()),
        };
        for entry in entries {
            let entry = entry?;
            // regular files only (no links), and none half-written; a file a delete
            // removed meanwhile is not listed
            let meta = match std::fs::symlink_metadata(entry.path()) {
                Ok(meta) => meta,
                Err(e) if e.kind() == std::io::ErrorKind::NotFound => continue,
                Err(e) => return Err(e.into()),
            };
            let name = entry.file_name().to_string_lossy().into_owned();
            if meta.file_type().is_file() && !name.starts_with('.') && !name.ends_with(".tmp") {
                files.push((name, meta.len()));
            }
        }
        files.sort();
        Ok(files)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::store::jobs::MAX_CRASHES;

    fn fresh(name: &str) -> PathBuf {
        let dir = std::env::temp_dir().join(format!("granflow-sqlite-{}-{name}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        dir
    }

    const LEASE: Duration = Duration::from_secs(60);

    /// The embedded store belongs to one process: a job running when it stopped is
    /// queued again at the next open, without waiting out its lease.
    #[test]
    fn running_jobs_are_queued_again_on_reopen() {
        let dir = fresh("reopen");
        let store = SqliteStore::open(&dir).unwrap();
        let a = store.insert(&serde_json::json!({"scene": {"kind": "box"}}), None).unwrap().0;
        let b = store.insert(&serde_json::json!({"scene": {"kind": "box"}}), None).unwrap().0;
        assert_eq!(store.claim("w", LEASE).unwrap().unwrap().id, a.id);
        assert_eq!(store.claim("w2", LEASE).unwrap().unwrap().id, b.id);
        store.finish(&b.id, "w2", JobStatus::Succeeded, None, &[]).unwrap();
        drop(store);
        let store = SqliteStore::open(&dir).unwrap();
        assert_eq!(store.get(&a.id).unwrap().unwrap().status, JobStatus::Queued);
        assert_eq!(store.get(&b.id).unwrap().unwrap().status, JobStatus::Succeeded);
        assert_eq!(store.list(&[JobStatus::Queued], 10, None).unwrap(), vec![store.get(&a.id).unwrap().unwrap()]);
        // the old worker's writes are refused: it no longer holds the job
        assert!(matches!(store.set_progress(&a.id, "w", &progress()), Err(StoreError::LeaseLost(_))));
        let _ = std::fs::remove_dir_all(&dir);
    }

    /// A second open of a store held by another owner is refused, naming it; once
    /// the first is gone, the store opens.
    #[test]
    fn one_process_holds_the_store() {
        let dir = fresh("busy");
        let first = SqliteStore::open(&dir).unwrap();
        let second = SqliteStore::open(&dir);
        assert!(matches!(&second, Err(StoreError::Busy(d)) if d == &dir), "{:?}", second.err());
        drop(first);
        SqliteStore::open(&dir).unwrap();
        let _ = std::fs::remove_dir_all(&dir);
    }

    fn progress() -> Progress {
        Progress {
            t: 0.0,
            t_star: None,
            events: 0,
            events_per_second: 0.0,
            fraction: 0.0,
            wall_seconds: 1.0,
            eta_seconds: None,
        }
    }

    /// A job running at each of MAX_CRASHES crashes fails with `internal` and its
    /// stream ends, instead of running again at every start.
    #[test]
    fn a_job_running_at_every_crash_is_failed_not_rerun() {
        let dir = fresh("crash");
        let id = SqliteStore::open(&dir).unwrap().insert(&serde_json::json!({}), None).unwrap().0.id;
        for crash in 1..=MAX_CRASHES {
            let store = SqliteStore::open(&dir).unwrap();
            let status = store.get(&id).unwrap().unwrap().status;
            assert_eq!(status, JobStatus::Queued, "before crash {crash}");
            store.claim("w", LEASE).unwrap().unwrap();
        }
        let store = SqliteStore::open(&dir).unwrap();
        let record = store.get(&id).unwrap().unwrap();
        assert_eq!(record.status, JobStatus::Failed);
        assert_eq!(record.error.unwrap().code, "internal");
        assert_eq!(store.events_after(&id, 0, 10).unwrap().last().unwrap().kind, "done");
        assert!(store.list(&[JobStatus::Queued], 10, None).unwrap().is_empty());
        let _ = std::fs::remove_dir_all(&dir);
    }

    /// When the database takes no writes (a full disk; here SQLite's query_only): a
    /// claim is not recorded in part, the job stays queued with its log as it was,
    /// and a delete still frees the job's files.
    #[test]
    fn a_store_that_takes_no_writes_claims_nothing_in_part_and_a_delete_frees_files() {
        let dir = fresh("full");
        let store = SqliteStore::open(&dir).unwrap();
        let id = store.insert(&serde_json::json!({}), None).unwrap().0.id;
        let files = store.scratch(&id);
        std::fs::create_dir_all(&files).unwrap();
        std::fs::write(files.join("big.csv"), vec![b'x'; 1 << 16]).unwrap();
        store.read_only(true);
        assert!(matches!(store.claim("w", LEASE), Err(StoreError::Database(_))));
        assert_eq!(store.get(&id).unwrap().unwrap().status, JobStatus::Queued);
        assert!(store.events_after(&id, 0, 10).unwrap().is_empty());
        assert!(store.insert(&serde_json::json!({"a": 1}), None).is_err());
        assert!(store.delete(&id).is_err());
        assert!(!files.exists(), "the files are freed first");
        store.read_only(false);
        store.delete(&id).unwrap();
        assert!(store.get(&id).unwrap().is_none());
        let _ = std::fs::remove_dir_all(&dir);
    }
}
