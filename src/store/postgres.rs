//! The shared store: jobs, event logs and result files in PostgreSQL, so that any
//! server or worker on it can accept a job, run it, stream it and serve its results.
//! Claims take the oldest waiting job with `FOR UPDATE SKIP LOCKED` under a lease the
//! worker renews; every write of a running job checks, under the job's row lock,
//! that its worker still holds it. Appends and new work are announced with
//! `NOTIFY`, which a listener thread turns into the same wake-ups as the embedded
//! store's, so a stream on one server follows a job running on another.

use std::path::PathBuf;
use std::sync::{Arc, Weak};
use std::time::Duration;

use postgres::fallible_iterator::FallibleIterator;
use postgres::{GenericClient, NoTls, Row, Transaction};
use r2d2_postgres::PostgresConnectionManager;

use super::events::JobEvent;
use super::jobs::{
    first_status, start_job, Bell, Heartbeat, JobRecord, JobStatus, Store, StoreError, StoredEvent, RECORD,
};
use super::lifecycle::{self, JobTx};
use crate::job::{ErrorReport, Progress};

/// The schema, one step per version, applied in order under an advisory lock so
/// that servers starting together apply each once.
const MIGRATIONS: &[&str] = &[
    // 1: jobs with leases, their event logs, result files, sweeps
    "CREATE TABLE jobs (
        seq BIGSERIAL PRIMARY KEY,
        id TEXT UNIQUE NOT NULL,
        status TEXT NOT NULL,
        spec TEXT NOT NULL,
        progress TEXT,
        error TEXT,
        idempotency_key TEXT UNIQUE,
        crashes INTEGER NOT NULL DEFAULT 0,
        sweep TEXT,
        point INTEGER,
        owner TEXT,
        lease_until TIMESTAMPTZ,
        cancel_requested BOOLEAN NOT NULL DEFAULT FALSE
    );
    CREATE INDEX jobs_waiting ON jobs (status, seq);
    CREATE INDEX jobs_by_sweep ON jobs (sweep, point);
    CREATE TABLE events (
        job TEXT NOT NULL,
        seq BIGINT NOT NULL,
        kind TEXT NOT NULL,
        data TEXT NOT NULL,
        PRIMARY KEY (job, seq)
    );
    CREATE TABLE files (
        job TEXT NOT NULL,
        name TEXT NOT NULL,
        data BYTEA NOT NULL,
        PRIMARY KEY (job, name)
    );
    CREATE TABLE sweeps (
        seq BIGSERIAL PRIMARY KEY,
        id TEXT UNIQUE NOT NULL,
        spec TEXT NOT NULL
    );",
    // 2: the job a job restarts from, which it waits for
    "ALTER TABLE jobs ADD COLUMN parent TEXT;
    CREATE INDEX jobs_by_parent ON jobs (parent) WHERE parent IS NOT NULL;",
];

/// Channels of NOTIFY: events appended (streams wake), work to claim (workers wake).
const EVENTS: &str = "granflow_events";
const WORK: &str = "granflow_work";

type Pool = r2d2::Pool<PostgresConnectionManager<NoTls>>;

/// What the listener thread wakes; it stops once the store is gone.
struct Wakers {
    appended: tokio::sync::watch::Sender<u64>,
    work: Bell,
}

pub struct PostgresStore {
    /// taken only by `drop`
    pool: Option<Pool>,
    wakers: Arc<Wakers>,
    /// where runs write their files before they are kept in the database
    scratch: PathBuf,
}

impl PostgresStore {
    /// Connects (a pool of up to 16 connections), brings the schema up to date, and
    /// starts listening for other servers' appends and work. Blocks: call it off the
    /// async runtime's threads.
    pub fn open(dsn: &str) -> Result<Self, StoreError> {
        let config: postgres::Config = dsn.parse()?;
        // one connection first, for the server's own reason when it refuses (the
        // pool would only say it timed out, after 10 s)
        if let Err(e) = config.connect(NoTls) {
            let host = config
                .get_hosts()
                .iter()
                .map(|h| match h {
                    postgres::config::Host::Tcp(name) => name.clone(),
                    postgres::config::Host::Unix(path) => path.display().to_string(),
                })
                .collect::<Vec<_>>()
                .join(", ");
            let cause = std::error::Error::source(&e).map_or_else(|| e.to_string(), |s| s.to_string());
            let database = config.get_dbname().unwrap_or("(the user's)").to_string();
            return Err(StoreError::Connect { database, host, cause });
        }
        let manager = PostgresConnectionManager::new(config.clone(), NoTls);
        let pool = r2d2::Pool::builder().max_size(16).connection_timeout(Duration::from_secs(10)).build(manager)?;
        migrate(&mut *pool.get()?)?;
        let wakers = Arc::new(Wakers { appended: tokio::sync::watch::Sender::new(0), work: Bell::default() });
        listen(config, Arc::downgrade(&wakers));
        // one folder per store: two stores of one process (tests, on two schemas) may
        // hold jobs of the same id
        static OPENED: std::sync::atomic::AtomicUsize = std::sync::atomic::AtomicUsize::new(0);
        let n = OPENED.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
        let scratch = std::env::temp_dir().join(format!("granflow-scratch-{}-{n}", std::process::id()));
        Ok(PostgresStore { pool: Some(pool), wakers, scratch })
    }

    fn client(&self) -> Result<r2d2::PooledConnection<PostgresConnectionManager<NoTls>>, StoreError> {
        let pool = self.pool.as_ref().ok_or_else(|| StoreError::Location("a store being dropped".into()))?;
        Ok(pool.get()?)
    }

    /// Runs `write` in a transaction if `worker` holds the running job `id` (its row
    /// locked until the end, so no claim or other write comes between).
    fn as_owner<T>(
        &self,
        id: &str,
        worker: &str,
        write: impl FnOnce(&mut Transaction) -> Result<T, StoreError>,
    ) -> Result<T, StoreError> {
        let mut client = self.client()?;
        let mut tx = client.transaction()?;
        let owner = tx.query_opt("SELECT owner FROM jobs WHERE id = $1 AND status = 'running' FOR UPDATE", &[&id])?;
        if owner.and_then(|r| r.get::<_, Option<String>>(0)).as_deref() != Some(worker) {
            return Err(StoreError::LeaseLost(id.into()));
        }
        let out = write(&mut tx)?;
        tx.commit()?;
        Ok(out)
    }
}

impl Drop for PostgresStore {
    /// The synchronous client closes its connections by blocking, which it may not
    /// do on an async runtime's thread (where the last owner may drop the store):
    /// the pool goes on a thread of its own.
    fn drop(&mut self) {
        if let Some(pool) = self.pool.take() {
            let _ = std::thread::spawn(move || drop(pool)).join();
        }
    }
}

fn migrate(client: &mut postgres::Client) -> Result<(), postgres::Error> {
    let mut tx = client.transaction()?;
    // one server at a time: the lock's key is this schema's name
    tx.execute("SELECT pg_advisory_xact_lock(hashtext('granflow:' || current_schema()))", &[])?;
    tx.batch_execute("CREATE TABLE IF NOT EXISTS granflow_migrations (version INTEGER PRIMARY KEY, applied_at TIMESTAMPTZ NOT NULL DEFAULT now())")?;
    let applied: i32 = tx.query_one("SELECT COALESCE(MAX(version), 0) FROM granflow_migrations", &[])?.get(0);
    for (k, sql) in MIGRATIONS.iter().enumerate().skip(applied as usize) {
        tx.batch_execute(sql)?;
        tx.execute("INSERT INTO granflow_migrations (version) VALUES ($1)", &[&(k as i32 + 1)])?;
    }
    tx.commit()
}

/// A thread on its own connection that LISTENs and wakes the store's streams and
/// workers; it reconnects after an error, and ends when the store is dropped.
fn listen(config: postgres::Config, wakers: Weak<Wakers>) {
    std::thread::spawn(move || {
        while wakers.strong_count() > 0 {
            let Ok(mut client) = config.connect(NoTls) else {
                std::thread::sleep(Duration::from_secs(1));
                continue;
            };
            if client.batch_execute(&format!("LISTEN {EVENTS}; LISTEN {WORK};")).is_err() {
                std::thread::sleep(Duration::from_secs(1));
                continue;
            }
            // what happened while nobody listened is read by the polls this wakes
            let mut heard = [true, true];
            loop {
                if let Some(w) = wakers.upgrade() {
                    if heard[0] {
                        w.appended.send_modify(|n| *n = n.wrapping_add(1));
                    }
                    if heard[1] {
                        w.work.ring();
                    }
                } else {
                    return;
                }
                heard = [false, false];
                let mut notifications = client.notifications();
                let mut arriving = notifications.timeout_iter(Duration::from_millis(500));
                // a burst is heard at its first arrivals; the polls it wakes read the rest
                let mut failed = false;
                for _ in 0..64 {
                    match arriving.next() {
                        Ok(Some(n)) => heard[usize::from(n.channel() == WORK)] = true,
                        Ok(None) => break,
                        Err(_) => failed = true,
                    }
                    if failed || heard == [true, true] {
                        break;
                    }
                }
                drop(arriving);
                drop(notifications);
                if failed || client.is_closed() {
                    break;
                }
            }
        }
    });
}

fn notify(client: &mut impl GenericClient, channel: &str) -> Result<(), postgres::Error> {
    client.execute("SELECT pg_notify($1, '')", &[&channel]).map(|_| ())
}

fn record(r: &Row) -> JobRecord {
    JobRecord::from_columns(r.get(0), r.get(1), r.get(2), r.get(3), r.get(4))
}

/// Adds a job, queued or waiting for its start job (whose row is locked, so its end
/// and this insert come one after the other), and returns its id and status; none
/// when a job already holds the idempotency key.
fn insert_job(
    tx: &mut Transaction,
    spec: &serde_json::Value,
    idempotency_key: Option<&str>,
    point: Option<(&str, usize)>,
) -> Result<Option<(String, JobStatus)>, postgres::Error> {
    let parent = start_job(spec);
    let start = match parent {
        Some(p) => tx.query_opt("SELECT status FROM jobs WHERE id = $1 FOR SHARE", &[&p])?,
        None => None,
    };
    let status = first_status(start.and_then(|r| JobStatus::parse(r.get(0))));
    let seq: i64 = tx.query_one("SELECT nextval(pg_get_serial_sequence('jobs', 'seq'))", &[])?.get(0);
    let id = format!("job-{seq:08}");
    let (sweep, point) = (point.map(|p| p.0), point.map(|p| p.1 as i32));
    let inserted = tx.execute(
        "INSERT INTO jobs (seq, id, status, spec, idempotency_key, sweep, point, parent)
         VALUES ($1, $2, $3, $4, $5, $6, $7, $8)
         ON CONFLICT (idempotency_key) DO NOTHING",
        &[&seq, &id, &status.as_str(), &spec.to_string(), &idempotency_key, &sweep, &point, &parent],
    )?;
    Ok((inserted == 1).then_some((id, status)))
}

/// PostgreSQL's statements of a job's lifecycle: rows locked as they are read, so
/// that servers and workers on one database never claim or end a job twice.
impl JobTx for Transaction<'_> {
    fn next_claimable(&mut self) -> Result<Option<(String, JobStatus, u32)>, StoreError> {
        let next = self.query_opt(
            "SELECT id, status, crashes FROM jobs
             WHERE status = 'queued' OR (status = 'running' AND lease_until < now())
             ORDER BY seq LIMIT 1 FOR UPDATE SKIP LOCKED",
            &[],
        )?;
        Ok(next.map(|row| {
            let (id, status, crashes): (String, String, i32) = (row.get(0), row.get(1), row.get(2));
            (id, JobStatus::parse(&status).unwrap_or(JobStatus::Failed), crashes.max(0) as u32)
        }))
    }

    fn count_crash(&mut self, id: &str) -> Result<(), StoreError> {
        self.execute("UPDATE jobs SET crashes = crashes + 1 WHERE id = $1", &[&id])?;
        Ok(())
    }

    fn set_running(&mut self, id: &str, worker: &str, lease: Duration) -> Result<(), StoreError> {
        self.execute(
            "UPDATE jobs SET status = 'running', error = NULL, owner = $2,
             lease_until = now() + make_interval(secs => $3), cancel_requested = FALSE WHERE id = $1",
            &[&id, &worker, &seconds(lease)],
        )?;
        Ok(())
    }

    fn set_queued(&mut self, id: &str) -> Result<(), StoreError> {
        self.execute("UPDATE jobs SET status = 'queued', owner = NULL, lease_until = NULL WHERE id = $1", &[&id])?;
        notify(self, WORK)?;
        Ok(())
    }

    fn set_ended(&mut self, id: &str, status: JobStatus, error: Option<&str>) -> Result<(), StoreError> {
        self.execute(
            "UPDATE jobs SET status = $2, error = $3, owner = NULL, lease_until = NULL WHERE id = $1",
            &[&id, &status.as_str(), &error],
        )?;
        Ok(())
    }

    fn status(&mut self, id: &str) -> Result<Option<JobStatus>, StoreError> {
        let row = self.query_opt("SELECT status FROM jobs WHERE id = $1 FOR UPDATE", &[&id])?;
        Ok(row.and_then(|r| JobStatus::parse(r.get(0))))
    }

    fn dependents(&mut self, id: &str) -> Result<Vec<String>, StoreError> {
        let rows =
            self.query("SELECT id FROM jobs WHERE parent = $1 AND status = 'waiting' ORDER BY seq FOR UPDATE", &[&id])?;
        Ok(rows.iter().map(|r| r.get(0)).collect())
    }

    fn request_cancel(&mut self, id: &str) -> Result<(), StoreError> {
        self.execute("UPDATE jobs SET cancel_requested = TRUE WHERE id = $1", &[&id])?;
        Ok(())
    }

    fn record(&mut self, id: &str) -> Result<JobRecord, StoreError> {
        Ok(record(&self.query_one(&format!("{RECORD} WHERE id = $1"), &[&id])?))
    }

    fn last_event(&mut self, id: &str) -> Result<Option<(i64, String, String)>, StoreError> {
        let row =
            self.query_opt("SELECT seq, kind, data FROM events WHERE job = $1 ORDER BY seq DESC LIMIT 1", &[&id])?;
        Ok(row.map(|r| (r.get(0), r.get(1), r.get(2))))
    }

    fn insert_event(&mut self, id: &str, seq: i64, event: &JobEvent) -> Result<(), StoreError> {
        self.execute(
            "INSERT INTO events (job, seq, kind, data) VALUES ($1, $2, $3, $4)",
            &[&id, &seq, &event.kind(), &event.data()],
        )?;
        Ok(())
    }

    fn delete_events(&mut self, id: &str, seq: i64, inclusive: bool) -> Result<(), StoreError> {
        let sql = if inclusive {
            "DELETE FROM events WHERE job = $1 AND seq <= $2"
        } else {
            "DELETE FROM events WHERE job = $1 AND seq < $2"
        };
        self.execute(sql, &[&id, &seq])?;
        Ok(())
    }

    fn announce_events(&mut self) -> Result<(), StoreError> {
        Ok(notify(self, EVENTS)?)
    }
}

fn seconds(d: Duration) -> f64 {
    d.as_secs_f64()
}

impl Store for PostgresStore {
    fn insert(&self, spec: &serde_json::Value, idempotency_key: Option<&str>) -> Result<(JobRecord, bool), StoreError> {
        let mut client = self.client()?;
        let mut tx = client.transaction()?;
        let Some((id, status)) = insert_job(&mut tx, spec, idempotency_key, None)? else {
            drop(tx);
            let row = client.query_one(&format!("{RECORD} WHERE idempotency_key = $1"), &[&idempotency_key])?;
            return Ok((record(&row), false));
        };
        notify(&mut tx, WORK)?;
        tx.commit()?;
        Ok((JobRecord { id, status, spec: spec.clone(), progress: None, error: None }, true))
    }

    fn get(&self, id: &str) -> Result<Option<JobRecord>, StoreError> {
        Ok(self.client()?.query_opt(&format!("{RECORD} WHERE id = $1"), &[&id])?.as_ref().map(record))
    }

    fn counts(&self) -> Result<(Vec<(JobStatus, u64)>, f64), StoreError> {
        let mut client = self.client()?;
        let rows = client.query("SELECT status, COUNT(*) FROM jobs GROUP BY status", &[])?;
        let counts =
            rows.iter().filter_map(|r| Some((JobStatus::parse(r.get(0))?, r.get::<_, i64>(1) as u64))).collect();
        let rate: Option<f64> = client
            .query_one(
                "SELECT SUM((progress::json ->> 'events_per_second')::float8) FROM jobs WHERE status = 'running'",
                &[],
            )?
            .get(0);
        Ok((counts, rate.unwrap_or(0.0)))
    }

    fn list(&self, statuses: &[JobStatus], limit: usize, after: Option<&str>) -> Result<Vec<JobRecord>, StoreError> {
        let names: Vec<&str> = statuses.iter().map(|s| s.as_str()).collect();
        let rows = self.client()?.query(
            &format!(
                "{RECORD} WHERE ($1 = '' OR id < $1) AND (cardinality($2::text[]) = 0 OR status = ANY($2))
                 ORDER BY id DESC LIMIT $3"
            ),
            &[&after.unwrap_or(""), &names, &(limit as i64)],
        )?;
        Ok(rows.iter().map(record).collect())
    }

    fn import(
        &self,
        spec: &serde_json::Value,
        idempotency_key: &str,
        files: &[(&str, &[u8])],
    ) -> Result<(JobRecord, bool), StoreError> {
        let mut client = self.client()?;
        let mut tx = client.transaction()?;
        let Some((id, _)) = insert_job(&mut tx, spec, Some(idempotency_key), None)? else {
            drop(tx);
            let row = client.query_one(&format!("{RECORD} WHERE idempotency_key = $1"), &[&idempotency_key])?;
            return Ok((record(&row), false));
        };
        for (name, data) in files {
            tx.execute("INSERT INTO files (job, name, data) VALUES ($1, $2, $3)", &[&id, name, data])?;
        }
        lifecycle::finish(&mut tx, &id, JobStatus::Succeeded, None, &[])?;
        tx.commit()?;
        Ok((record(&client.query_one(&format!("{RECORD} WHERE id = $1"), &[&id])?), true))
    }

    fn keyed(&self, prefix: &str) -> Result<Vec<(String, JobRecord)>, StoreError> {
        let rows = self.client()?.query(
            "SELECT id, status, spec, progress, error, idempotency_key FROM jobs
             WHERE left(idempotency_key, length($1)) = $1 ORDER BY seq",
            &[&prefix],
        )?;
        Ok(rows.iter().map(|r| (r.get(5), record(r))).collect())
    }

    fn delete(&self, id: &str) -> Result<(), StoreError> {
        let mut client = self.client()?;
        let mut tx = client.transaction()?;
        tx.execute("DELETE FROM files WHERE job = $1", &[&id])?;
        tx.execute("DELETE FROM events WHERE job = $1", &[&id])?;
        tx.execute("DELETE FROM jobs WHERE id = $1", &[&id])?;
        tx.commit()?;
        Ok(())
    }

    fn insert_sweep(
        &self,
        sweep: &serde_json::Value,
        points: &[serde_json::Value],
    ) -> Result<(String, Vec<String>), StoreError> {
        let mut client = self.client()?;
        let mut tx = client.transaction()?;
        let seq: i64 = tx.query_one("SELECT nextval(pg_get_serial_sequence('sweeps', 'seq'))", &[])?.get(0);
        let id = format!("sweep-{seq:08}");
        tx.execute("INSERT INTO sweeps (seq, id, spec) VALUES ($1, $2, $3)", &[&seq, &id, &sweep.to_string()])?;
        let mut jobs = Vec::with_capacity(points.len());
        for (k, spec) in points.iter().enumerate() {
            jobs.extend(insert_job(&mut tx, spec, None, Some((&id, k)))?.map(|(job, _)| job));
        }
        notify(&mut tx, WORK)?;
        tx.commit()?;
        Ok((id, jobs))
    }

    fn sweep(&self, id: &str) -> Result<Option<serde_json::Value>, StoreError> {
        let row = self.client()?.query_opt("SELECT spec FROM sweeps WHERE id = $1", &[&id])?;
        Ok(row.and_then(|r| serde_json::from_str(r.get(0)).ok()))
    }

    fn sweeps(&self, limit: usize, after: Option<&str>) -> Result<Vec<String>, StoreError> {
        let rows = self.client()?.query(
            "SELECT id FROM sweeps WHERE $1 = '' OR id < $1 ORDER BY id DESC LIMIT $2",
            &[&after.unwrap_or(""), &(limit as i64)],
        )?;
        Ok(rows.iter().map(|r| r.get(0)).collect())
    }

    fn sweep_jobs(&self, id: &str) -> Result<Vec<(usize, JobRecord)>, StoreError> {
        let rows = self.client()?.query(
            "SELECT id, status, spec, progress, error, point FROM jobs WHERE sweep = $1 ORDER BY point",
            &[&id],
        )?;
        Ok(rows.iter().map(|r| (r.get::<_, i32>(5) as usize, record(r))).collect())
    }

    fn forget_sweep(&self, id: &str) -> Result<(), StoreError> {
        self.client()?.execute("DELETE FROM sweeps WHERE id = $1", &[&id])?;
        Ok(())
    }

    fn claim(&self, worker: &str, lease: Duration) -> Result<Option<JobRecord>, StoreError> {
        let mut client = self.client()?;
        let mut tx = client.transaction()?;
        let claimed = lifecycle::claim(&mut tx, worker, lease)?;
        tx.commit()?;
        Ok(claimed)
    }

    fn heartbeat(&self, id: &str, worker: &str, lease: Duration) -> Result<Heartbeat, StoreError> {
        let row = self.client()?.query_opt(
            "UPDATE jobs SET lease_until = now() + make_interval(secs => $3)
             WHERE id = $1 AND owner = $2 AND status = 'running' RETURNING cancel_requested",
            &[&id, &worker, &seconds(lease)],
        )?;
        Ok(row.map_or(Heartbeat::Lost, |r| Heartbeat::Held { cancel: r.get(0) }))
    }

    fn cancel(&self, id: &str) -> Result<bool, StoreError> {
        let mut client = self.client()?;
        let mut tx = client.transaction()?;
        let canceled = lifecycle::cancel(&mut tx, id)?;
        tx.commit()?;
        Ok(canceled)
    }

    fn requeue(&self, id: &str, worker: &str, reason: &str) -> Result<(), StoreError> {
        self.as_owner(id, worker, |tx| lifecycle::requeue(tx, id, reason))
    }

    fn set_progress(&self, id: &str, worker: &str, progress: &Progress) -> Result<(), StoreError> {
        let progress = serde_json::to_string(progress).unwrap_or_default();
        self.as_owner(id, worker, |tx| {
            tx.execute("UPDATE jobs SET progress = $2 WHERE id = $1", &[&id, &progress])?;
            Ok(())
        })
    }

    fn append_events(&self, id: &str, worker: &str, events: &[JobEvent]) -> Result<(), StoreError> {
        if events.is_empty() {
            return Ok(());
        }
        self.as_owner(id, worker, |tx| lifecycle::append(tx, id, events))
    }

    fn finish(
        &self,
        id: &str,
        worker: &str,
        status: JobStatus,
        error: Option<&ErrorReport>,
        last_events: &[JobEvent],
    ) -> Result<(), StoreError> {
        self.as_owner(id, worker, |tx| lifecycle::finish(tx, id, status, error, last_events))
    }

    fn has_ended(&self, id: &str) -> Result<bool, StoreError> {
        let sql = "SELECT EXISTS (SELECT 1 FROM events WHERE job = $1 AND kind = 'done')";
        Ok(self.client()?.query_one(sql, &[&id])?.get(0))
    }

    fn events_after(&self, id: &str, after: u64, limit: usize) -> Result<Vec<StoredEvent>, StoreError> {
        let after = after.min(i64::MAX as u64) as i64;
        let rows = self.client()?.query(
            "SELECT seq, kind, data FROM events WHERE job = $1 AND seq > $2 ORDER BY seq LIMIT $3",
            &[&id, &after, &(limit as i64)],
        )?;
        Ok(rows
            .iter()
            .map(|r| StoredEvent { seq: r.get::<_, i64>(0) as u64, kind: r.get(1), data: r.get(2) })
            .collect())
    }

    fn subscribe(&self) -> tokio::sync::watch::Receiver<u64> {
        self.wakers.appended.subscribe()
    }

    fn wake(&self) {
        self.wakers.appended.send_modify(|n| *n = n.wrapping_add(1));
    }

    fn wait_for_work(&self, timeout: Duration) {
        self.wakers.work.wait(timeout);
    }

    fn ring(&self) {
        self.wakers.work.ring();
    }

    fn scratch(&self, id: &str) -> PathBuf {
        self.scratch.join(id)
    }

    /// Every regular file of the run's folder, in one transaction, then the folder
    /// is removed.
    fn keep_results(&self, id: &str, worker: &str) -> Result<(), StoreError> {
        let dir = self.scratch(id);
        let mut files = Vec::new();
        for entry in std::fs::read_dir(&dir)? {
            let entry = entry?;
            if entry.file_type()?.is_file() {
                files.push((entry.file_name().to_string_lossy().into_owned(), std::fs::read(entry.path())?));
            }
        }
        self.as_owner(id, worker, |tx| {
            tx.execute("DELETE FROM files WHERE job = $1", &[&id])?;
            for (name, data) in &files {
                tx.execute("INSERT INTO files (job, name, data) VALUES ($1, $2, $3)", &[&id, name, data])?;
            }
            Ok(())
        })?;
        std::fs::remove_dir_all(dir)?;
        Ok(())
    }

    fn result(&self, id: &str, name: &str) -> Result<Option<Vec<u8>>, StoreError> {
        let row = self.client()?.query_opt("SELECT data FROM files WHERE job = $1 AND name = $2", &[&id, &name])?;
        Ok(row.map(|r| r.get(0)))
    }

    fn result_files(&self, id: &str) -> Result<Vec<(String, u64)>, StoreError> {
        let rows = self
            .client()?
            .query("SELECT name, octet_length(data)::BIGINT FROM files WHERE job = $1 ORDER BY name", &[&id])?;
        Ok(rows.iter().map(|r| (r.get::<_, String>(0), r.get::<_, i64>(1) as u64)).collect())
    }
}
