//! One behavioural suite of the job store, run against both implementations: the
//! embedded SQLite store and PostgreSQL (each test on a schema of its own, see
//! `pg`). Where PostgreSQL is not reachable, its half says so and passes.

mod pg;

use std::sync::Arc;
use std::time::Duration;

use granflow::job::Progress;
use granflow::store::events::{JobEvent, StatusChange};
use granflow::store::jobs::{Heartbeat, JobStatus, Store, StoreError};
use serde_json::json;

const LONG: Duration = Duration::from_secs(60);

fn progress(events_per_second: f64) -> Progress {
    Progress { t: 0.0, t_star: None, events: 0, events_per_second, fraction: 0.5, wall_seconds: 1.0, eta_seconds: None }
}

/// Ids count up and are never given again, also after the newest is deleted.
fn ids_are_never_reused(store: &dyn Store) {
    let a = store.insert(&json!({}), None).unwrap().0.id;
    store.delete(&a).unwrap();
    let b = store.insert(&json!({}), None).unwrap().0.id;
    assert!(b > a, "{a} then {b}");
    assert!(store.get(&a).unwrap().is_none());
    assert_eq!(store.get(&b).unwrap().unwrap().status, JobStatus::Queued);
}

/// Concurrent inserts with one idempotency key make one job.
fn one_idempotency_key_makes_one_job(store: Arc<dyn Store>) {
    let threads: Vec<_> = (0..16)
        .map(|_| {
            let store = store.clone();
            std::thread::spawn(move || store.insert(&json!({"a": 1}), Some("k")).unwrap())
        })
        .collect();
    let results: Vec<_> = threads.into_iter().map(|t| t.join().unwrap()).collect();
    assert_eq!(results.iter().filter(|(_, new)| *new).count(), 1);
    assert!(results.iter().all(|(r, _)| r.id == results[0].0.id));
    assert_eq!(store.list(&[], 100, None).unwrap().len(), 1);
}

/// Jobs are found by the start of their keys, oldest first, each with its key; a
/// key that only contains the prefix, or a job with no key, is not among them.
fn jobs_are_found_by_their_keys_prefix(store: &dyn Store) {
    let (a, _) = store.insert(&json!({"a": 1}), Some("study/s/a/1")).unwrap();
    store.insert(&json!({"x": 1}), Some("other/study/s/b/1")).unwrap();
    store.insert(&json!({"y": 1}), None).unwrap();
    let (b, _) = store.insert(&json!({"b": 1}), Some("study/s/b/1")).unwrap();
    store.insert(&json!({"t": 1}), Some("study/t/a/1")).unwrap();
    let found = store.keyed("study/s/").unwrap();
    let keys: Vec<(&str, &str)> = found.iter().map(|(k, r)| (k.as_str(), r.id.as_str())).collect();
    assert_eq!(keys, [("study/s/a/1", a.id.as_str()), ("study/s/b/1", b.id.as_str())]);
    assert_eq!(store.keyed("study/").unwrap().len(), 3);
    assert!(store.keyed("study/u/").unwrap().is_empty());
}

/// The database counts jobs by status and sums the running jobs' rates; lists filter
/// by status and page by id.
fn counts_and_lists(store: &dyn Store) {
    let ids: Vec<String> = (0..4).map(|_| store.insert(&json!({}), None).unwrap().0.id).collect();
    for (k, rate) in [1.5e5, 2.5e5, 7.0e5].into_iter().enumerate() {
        let job = store.claim(&format!("w{k}"), LONG).unwrap().unwrap();
        assert_eq!(job.id, ids[k], "oldest first");
        store.set_progress(&job.id, &format!("w{k}"), &progress(rate)).unwrap();
    }
    store.finish(&ids[2], "w2", JobStatus::Succeeded, None, &[]).unwrap();
    let (counts, rate) = store.counts().unwrap();
    let count = |status| counts.iter().find(|(s, _)| *s == status).map_or(0, |(_, n)| *n);
    assert_eq!([count(JobStatus::Queued), count(JobStatus::Running), count(JobStatus::Succeeded)], [1, 2, 1]);
    assert_eq!(rate, 4.0e5);
    // newest first, a page older than its `after`
    let running = store.list(&[JobStatus::Running], 10, None).unwrap();
    assert_eq!(running.iter().map(|r| r.id.as_str()).collect::<Vec<_>>(), [&ids[1], &ids[0]]);
    let page: Vec<String> = store.list(&[], 2, Some(&ids[2])).unwrap().into_iter().map(|r| r.id).collect();
    assert_eq!(page, [ids[1].clone(), ids[0].clone()]);
    assert_eq!(store.list(&[], 1, None).unwrap()[0].id, ids[3]);
    let queued = store.list(&[JobStatus::Queued], 10, None).unwrap();
    assert_eq!(queued.iter().map(|r| r.id.as_str()).collect::<Vec<_>>(), [&ids[3]]);
    assert_eq!(running[1].progress.unwrap().events_per_second, 1.5e5);
}

/// A claim starts an attempt; a cancel stops a queued job at once and reaches a
/// running one at its heartbeat; nothing waits once all is claimed.
fn claims_heartbeats_and_cancels(store: &dyn Store) {
    let a = store.insert(&json!({"n": 1}), None).unwrap().0.id;
    let b = store.insert(&json!({"n": 2}), None).unwrap().0.id;
    let job = store.claim("w", LONG).unwrap().unwrap();
    assert_eq!((job.id.as_str(), job.status, job.spec.clone()), (a.as_str(), JobStatus::Running, json!({"n": 1})));
    assert_eq!(store.heartbeat(&a, "w", LONG).unwrap(), Heartbeat::Held { cancel: false });
    assert_eq!(store.heartbeat(&a, "other", LONG).unwrap(), Heartbeat::Lost);
    assert!(!store.cancel(&a).unwrap(), "a running job is told, not ended");
    assert_eq!(store.heartbeat(&a, "w", LONG).unwrap(), Heartbeat::Held { cancel: true });
    assert!(store.cancel(&b).unwrap(), "a queued job is canceled at once");
    assert_eq!(store.get(&b).unwrap().unwrap().status, JobStatus::Canceled);
    assert!(store.has_ended(&b).unwrap());
    assert!(store.claim("w2", LONG).unwrap().is_none(), "nothing waits");
    store.finish(&a, "w", JobStatus::Canceled, None, &[]).unwrap();
    let kinds: Vec<String> = store.events_after(&a, 0, 10).unwrap().into_iter().map(|e| e.kind).collect();
    assert_eq!(kinds, ["status", "status", "done"]);
    assert_eq!(store.heartbeat(&a, "w", LONG).unwrap(), Heartbeat::Lost, "a finished job has no lease");
}

/// A lease that runs out lets another worker claim the job (a crash counted); the
/// first worker's writes are refused from then on, and the log shows one
/// consistent attempt: a crash marker after the last event of the one before, then
/// the new. One id is one event: nothing read before the crash reads otherwise
/// after it (the last event of the crashed attempt was rewritten as the marker,
/// so a live stream, which had read it, never saw the crash and ran on into the
/// next attempt).
fn a_lost_lease_is_reclaimed_and_fences_the_old_worker(store: &dyn Store) {
    let id = store.insert(&json!({}), None).unwrap().0.id;
    store.claim("first", Duration::from_millis(200)).unwrap().unwrap();
    let stress = JobEvent::Stress(granflow::store::events::StressBatch::new(&[]));
    store.append_events(&id, "first", &[stress.clone(), stress.clone()]).unwrap();
    let before = store.events_after(&id, 0, 10).unwrap();
    assert!(store.claim("second", LONG).unwrap().is_none(), "the lease still holds");
    std::thread::sleep(Duration::from_millis(400));
    let again = store.claim("second", LONG).unwrap().expect("the lapsed lease is claimed again");
    assert_eq!(again.id, id);
    assert!(matches!(store.append_events(&id, "first", std::slice::from_ref(&stress)), Err(StoreError::LeaseLost(_))));
    assert!(matches!(store.finish(&id, "first", JobStatus::Succeeded, None, &[]), Err(StoreError::LeaseLost(_))));
    assert_eq!(store.heartbeat(&id, "first", LONG).unwrap(), Heartbeat::Lost);
    let log = store.events_after(&id, 0, 10).unwrap();
    assert_eq!(log.iter().map(|e| (e.seq, e.kind.as_str())).collect::<Vec<_>>(), [(4, "status"), (5, "status")]);
    assert!(log[0].data.contains("crash"), "{}", log[0].data);
    for old in &before {
        assert!(log.iter().all(|e| e.seq != old.seq || e == old), "event {} changed: {old:?}", old.seq);
    }
    // a live reader past the crashed attempt's last event reads the marker next
    let live = store.events_after(&id, before.last().unwrap().seq, 10).unwrap();
    assert!(live[0].data.contains("crash"), "{live:?}");
    assert_eq!(JobEvent::decode(&log[1].kind, &log[1].data), Some(StatusChange::to(JobStatus::Running)));
    store.finish(&id, "second", JobStatus::Succeeded, None, &[]).unwrap();
    assert_eq!(store.get(&id).unwrap().unwrap().status, JobStatus::Succeeded);
}

/// A job whose lease ran out at each of MAX_CRASHES attempts fails as `internal`;
/// each new attempt's log starts from a crash marker, also where the one before
/// died before writing anything but its start.
fn a_job_whose_workers_keep_dying_fails(store: &dyn Store) {
    let id = store.insert(&json!({}), None).unwrap().0.id;
    for attempt in 0..granflow::store::jobs::MAX_CRASHES {
        assert!(store.claim(&format!("w{attempt}"), Duration::from_millis(50)).unwrap().is_some(), "attempt {attempt}");
        if attempt > 0 {
            // the attempt before died right after its start: its `running` became the marker
            let log = store.events_after(&id, 0, 10).unwrap();
            let marker = JobEvent::decode(&log[0].kind, &log[0].data);
            assert!(matches!(&marker, Some(JobEvent::Status(c)) if c.status == JobStatus::Queued), "{log:?}");
            assert!(log[0].data.contains("crash") && log.len() == 2, "{log:?}");
        }
        std::thread::sleep(Duration::from_millis(120));
    }
    assert!(store.claim("last", LONG).unwrap().is_none());
    let record = store.get(&id).unwrap().unwrap();
    assert_eq!((record.status, record.error.unwrap().code.as_str()), (JobStatus::Failed, "internal"));
    assert!(store.has_ended(&id).unwrap());
}

/// A job put back by its worker (a shutdown) is claimed again, its log going on
/// from the `queued` marker.
fn a_requeued_job_runs_again_with_a_consistent_log(store: &dyn Store) {
    let id = store.insert(&json!({}), None).unwrap().0.id;
    store.claim("w", LONG).unwrap().unwrap();
    store.requeue(&id, "w", "server stopped").unwrap();
    assert_eq!(store.get(&id).unwrap().unwrap().status, JobStatus::Queued);
    store.claim("v", LONG).unwrap().unwrap();
    let log = store.events_after(&id, 0, 10).unwrap();
    assert_eq!(log.iter().map(|e| e.seq).collect::<Vec<_>>(), [2, 3]);
    assert_eq!(JobEvent::decode(&log[0].kind, &log[0].data), Some(StatusChange::queued_because("server stopped")));
}

/// Result files written to a job's scratch folder are kept and served by name;
/// others are not; a delete takes them.
fn results_are_kept_and_served(store: &dyn Store) {
    let id = store.insert(&json!({}), None).unwrap().0.id;
    store.claim("w", LONG).unwrap().unwrap();
    let dir = store.scratch(&id);
    std::fs::create_dir_all(&dir).unwrap();
    let big: Vec<u8> = (0..3_000_000u32).map(|k| (k % 251) as u8).collect();
    std::fs::write(dir.join("summary.json"), b"{\"ok\": true}").unwrap();
    std::fs::write(dir.join("big.bin"), &big).unwrap();
    store.keep_results(&id, "w").unwrap();
    store.finish(&id, "w", JobStatus::Succeeded, None, &[]).unwrap();
    assert_eq!(store.result(&id, "summary.json").unwrap().unwrap(), b"{\"ok\": true}");
    assert_eq!(store.result(&id, "big.bin").unwrap().unwrap(), big);
    assert!(store.result(&id, "missing.csv").unwrap().is_none());
    store.delete(&id).unwrap();
    assert!(store.result(&id, "summary.json").unwrap().is_none());
}

/// An imported job is succeeded with its files at once, never claimed, its log
/// ended; a job restarting from it is queued at once; the same key gives it back.
fn an_imported_job_is_a_start_that_succeeded(store: &dyn Store) {
    let state: &[u8] = b"2\nstate\n";
    let (job, new) =
        store.import(&json!({"name": "a start"}), "study/s/start-a/1", &[("final_state.xyz", state)]).unwrap();
    assert!(new);
    assert_eq!((job.status, status_of(store, &job.id)), (JobStatus::Succeeded, JobStatus::Succeeded));
    assert_eq!(store.result(&job.id, "final_state.xyz").unwrap().as_deref(), Some(state));
    assert_eq!(store.events_after(&job.id, 0, 10).unwrap().last().map(|e| e.kind.as_str()), Some("done"));
    assert!(store.claim("w", LONG).unwrap().is_none(), "an imported job is never claimed");
    let (again, new) = store.import(&json!({"name": "other"}), "study/s/start-a/1", &[]).unwrap();
    assert_eq!((again.id.as_str(), new), (job.id.as_str(), false));
    let (dependent, _) = store.insert(&restart_of(&job.id), None).unwrap();
    assert_eq!(dependent.status, JobStatus::Queued);
    assert_eq!(store.keyed("study/s/").unwrap().len(), 1);
}

/// A sweep's jobs are made together, listed in the points' order, and deleted with it.
fn sweeps_are_stored_whole(store: &dyn Store) {
    let points: Vec<_> = (0..5).map(|k| json!({"k": k})).collect();
    let (id, jobs) = store.insert_sweep(&json!({"axes": {}}), &points).unwrap();
    assert_eq!(jobs.len(), 5);
    assert_eq!(store.sweep(&id).unwrap(), Some(json!({"axes": {}})));
    let listed = store.sweep_jobs(&id).unwrap();
    assert_eq!(listed.iter().map(|(k, _)| *k).collect::<Vec<_>>(), [0, 1, 2, 3, 4]);
    assert_eq!(listed[3].1.spec, json!({"k": 3}));
    assert_eq!(listed.iter().map(|(_, j)| j.id.clone()).collect::<Vec<_>>(), jobs);
    let (other, _) = store.insert_sweep(&json!({}), &points[..1]).unwrap();
    assert!(other > id);
    // newest first
    assert_eq!(store.sweeps(10, None).unwrap(), vec![other.clone(), id.clone()]);
    assert_eq!(store.sweeps(10, Some(&other)).unwrap(), vec![id.clone()]);
    assert_eq!(store.sweeps(1, None).unwrap(), vec![other.clone()]);
    store.delete_sweep(&id).unwrap();
    assert!(store.sweep(&id).unwrap().is_none());
    assert!(store.get(&jobs[0]).unwrap().is_none());
    assert_eq!(store.sweep_jobs(&other).unwrap().len(), 1);
}

/// Workers racing to claim (eight threads, 200 jobs): every job is claimed exactly
/// once, and every claim is a job.
fn racing_claims_never_take_a_job_twice(store: Arc<dyn Store>) {
    let ids: Vec<String> = (0..200).map(|_| store.insert(&json!({}), None).unwrap().0.id).collect();
    let threads: Vec<_> = (0..8)
        .map(|k| {
            let store = store.clone();
            std::thread::spawn(move || {
                let mut mine = Vec::new();
                while let Some(job) = store.claim(&format!("racer{k}"), LONG).unwrap() {
                    mine.push(job.id);
                }
                mine
            })
        })
        .collect();
    let mut claimed: Vec<String> = threads.into_iter().flat_map(|t| t.join().unwrap()).collect();
    claimed.sort();
    assert_eq!(claimed, ids);
}

/// Two servers (two stores, each with its own pool of connections) racing to claim
/// 300 jobs on four threads each: every job is claimed exactly once.
#[test]
fn two_servers_racing_never_claim_a_job_twice() {
    let Some((first, schema)) = postgres("two_servers_racing") else { return };
    let second: Arc<dyn Store> = Arc::new(granflow::store::postgres::PostgresStore::open(&schema.url()).unwrap());
    let ids: Vec<String> = (0..300).map(|_| first.insert(&json!({}), None).unwrap().0.id).collect();
    let threads: Vec<_> = (0..8)
        .map(|k| {
            let store = if k % 2 == 0 { first.clone() } else { second.clone() };
            std::thread::spawn(move || {
                let mut mine = Vec::new();
                while let Some(job) = store.claim(&format!("server{}:{k}", k % 2), LONG).unwrap() {
                    mine.push(job.id);
                }
                mine
            })
        })
        .collect();
    let per_thread: Vec<Vec<String>> = threads.into_iter().map(|t| t.join().unwrap()).collect();
    let by_server = [0, 1].map(|s| per_thread.iter().skip(s).step_by(2).map(Vec::len).sum::<usize>());
    let mut claimed: Vec<String> = per_thread.into_iter().flatten().collect();
    claimed.sort();
    assert_eq!(claimed, ids, "claims per server: {by_server:?}");
    assert!(by_server.iter().all(|n| *n > 0), "both servers claimed: {by_server:?}");
}

/// An append wakes a subscriber.
fn an_append_wakes_subscribers(store: &dyn Store) {
    let id = store.insert(&json!({}), None).unwrap().0.id;
    store.claim("w", LONG).unwrap().unwrap();
    let mut woken = store.subscribe();
    woken.borrow_and_update();
    store.append_events(&id, "w", &[StatusChange::queued_because("x")]).unwrap();
    let deadline = std::time::Instant::now() + Duration::from_secs(5);
    while !woken.has_changed().unwrap() {
        assert!(std::time::Instant::now() < deadline, "no wake in 5 s");
        std::thread::sleep(Duration::from_millis(5));
    }
}

/// A spec that restarts from job `id`.
fn restart_of(id: &str) -> serde_json::Value {
    json!({"scene": {"initial": {"kind": "restart", "job": id}}})
}

fn status_of(store: &dyn Store, id: &str) -> JobStatus {
    store.get(id).unwrap().unwrap().status
}

/// The last status event of a job's log.
fn last_change(store: &dyn Store, id: &str) -> StatusChange {
    let log = store.events_after(id, 0, 100).unwrap();
    log.iter()
        .rev()
        .find_map(|e| match JobEvent::decode(&e.kind, &e.data) {
            Some(JobEvent::Status(change)) => Some(change),
            _ => None,
        })
        .expect("a status event")
}

/// A chain of three: each job waits until the one it restarts from succeeds, then
/// is queued (its log says why); a claim never hands out a waiting job; a job that
/// restarts from one that has succeeded is queued at once.
fn a_chain_runs_in_order(store: &dyn Store) {
    let a = store.insert(&json!({}), None).unwrap().0;
    let b = store.insert(&restart_of(&a.id), None).unwrap().0;
    let c = store.insert(&restart_of(&b.id), None).unwrap().0;
    assert_eq!((a.status, b.status, c.status), (JobStatus::Queued, JobStatus::Waiting, JobStatus::Waiting));
    assert_eq!(store.claim("w", LONG).unwrap().unwrap().id, a.id);
    assert!(store.claim("w", LONG).unwrap().is_none(), "only waiting jobs are left");
    store.finish(&a.id, "w", JobStatus::Succeeded, None, &[]).unwrap();
    assert_eq!((status_of(store, &b.id), status_of(store, &c.id)), (JobStatus::Queued, JobStatus::Waiting));
    assert!(last_change(store, &b.id).reason.unwrap().contains(&a.id));
    assert_eq!(store.claim("w", LONG).unwrap().unwrap().id, b.id);
    store.finish(&b.id, "w", JobStatus::Succeeded, None, &[]).unwrap();
    assert_eq!(store.claim("w", LONG).unwrap().unwrap().id, c.id);
    store.finish(&c.id, "w", JobStatus::Succeeded, None, &[]).unwrap();
    let d = store.insert(&restart_of(&c.id), None).unwrap().0;
    assert_eq!(d.status, JobStatus::Queued);
    let (counts, _) = store.counts().unwrap();
    assert_eq!(counts.iter().find(|(s, _)| *s == JobStatus::Waiting).map_or(0, |(_, n)| *n), 0);
}

/// A start job that fails fails the jobs waiting for it with `dependency_failed`
/// naming it, and theirs naming them; each of their logs ends.
fn a_failed_start_fails_its_dependents(store: &dyn Store) {
    let a = store.insert(&json!({}), None).unwrap().0.id;
    let b = store.insert(&restart_of(&a), None).unwrap().0.id;
    let c = store.insert(&restart_of(&b), None).unwrap().0.id;
    let sweep = store.insert_sweep(&json!({}), &[restart_of(&a), json!({})]).unwrap().1;
    assert_eq!((status_of(store, &sweep[0]), status_of(store, &sweep[1])), (JobStatus::Waiting, JobStatus::Queued));
    store.claim("w", LONG).unwrap().unwrap();
    let error = granflow::job::ErrorReport { code: "stalled".into(), message: "m".into() };
    store.finish(&a, "w", JobStatus::Failed, Some(&error), &[]).unwrap();
    for (job, start) in [(&b, &a), (&c, &b), (&sweep[0], &a)] {
        let record = store.get(job).unwrap().unwrap();
        let e = record.error.unwrap();
        assert_eq!((record.status, e.code.as_str()), (JobStatus::Failed, "dependency_failed"), "{job}");
        assert!(e.message.contains(start.as_str()) && e.message.contains("failed"), "{}", e.message);
        assert!(store.has_ended(job).unwrap());
    }
    assert_eq!(status_of(store, &sweep[1]), JobStatus::Queued, "a point that restarts from nothing runs");
}

/// Canceling the middle of a chain cancels it at once and fails the job after it;
/// the first runs on.
fn canceling_the_middle_of_a_chain(store: &dyn Store) {
    let a = store.insert(&json!({}), None).unwrap().0.id;
    let b = store.insert(&restart_of(&a), None).unwrap().0.id;
    let c = store.insert(&restart_of(&b), None).unwrap().0.id;
    assert!(store.cancel(&b).unwrap(), "a waiting job is canceled at once");
    assert_eq!(status_of(store, &b), JobStatus::Canceled);
    let e = store.get(&c).unwrap().unwrap().error.unwrap();
    assert!(e.code == "dependency_failed" && e.message.contains(&b) && e.message.contains("canceled"), "{e:?}");
    assert_eq!(store.claim("w", LONG).unwrap().unwrap().id, a);
    store.finish(&a, "w", JobStatus::Succeeded, None, &[]).unwrap();
    assert!(store.claim("w", LONG).unwrap().is_none());
}

/// The start job's worker dies: it is claimed again once its lease runs out, and
/// the job after it waits through the rerun, queued when it succeeds.
fn a_crashed_start_keeps_its_dependents_waiting(store: &dyn Store) {
    let a = store.insert(&json!({}), None).unwrap().0.id;
    let b = store.insert(&restart_of(&a), None).unwrap().0.id;
    store.claim("dies", Duration::from_millis(100)).unwrap().unwrap();
    std::thread::sleep(Duration::from_millis(250));
    assert_eq!(store.claim("second", LONG).unwrap().unwrap().id, a, "the crashed start runs again");
    assert_eq!(status_of(store, &b), JobStatus::Waiting);
    store.finish(&a, "second", JobStatus::Succeeded, None, &[]).unwrap();
    assert_eq!(store.claim("third", LONG).unwrap().unwrap().id, b);
}

fn sqlite(name: &str) -> Arc<dyn Store> {
    let dir = std::env::temp_dir().join(format!("granflow-store-suite-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    Arc::new(granflow::store::sqlite::SqliteStore::open(&dir).unwrap())
}

/// A store on a fresh schema of the test database, or None when PostgreSQL is not
/// reachable.
fn postgres(name: &str) -> Option<(Arc<dyn Store>, pg::Schema)> {
    let schema = pg::Schema::fresh(name)?;
    let store = Arc::new(granflow::store::postgres::PostgresStore::open(&schema.url()).unwrap());
    Some((store, schema))
}

macro_rules! on_both {
    ($($name:ident: $arg:ident),* $(,)?) => {
        mod on_sqlite {
            $(#[test] fn $name() { super::$name(on_both!(@$arg super::sqlite(stringify!($name)))) })*
        }
        mod on_postgres {
            $(#[test] fn $name() {
                if let Some((store, _schema)) = super::postgres(stringify!($name)) {
                    super::$name(on_both!(@$arg store))
                }
            })*
        }
    };
    (@shared $store:expr) => { $store };
    (@plain $store:expr) => { &*$store };
}

on_both! {
    a_chain_runs_in_order: plain,
    a_failed_start_fails_its_dependents: plain,
    canceling_the_middle_of_a_chain: plain,
    a_crashed_start_keeps_its_dependents_waiting: plain,
    ids_are_never_reused: plain,
    jobs_are_found_by_their_keys_prefix: plain,
    an_imported_job_is_a_start_that_succeeded: plain,
    one_idempotency_key_makes_one_job: shared,
    counts_and_lists: plain,
    claims_heartbeats_and_cancels: plain,
    a_lost_lease_is_reclaimed_and_fences_the_old_worker: plain,
    a_job_whose_workers_keep_dying_fails: plain,
    a_requeued_job_runs_again_with_a_consistent_log: plain,
    results_are_kept_and_served: plain,
    sweeps_are_stored_whole: plain,
    racing_claims_never_take_a_job_twice: shared,
    an_append_wakes_subscribers: plain,
}
