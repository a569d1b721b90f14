//! The embedded store on a full disk (a small tmpfs, mounted where the test may):
//! a run that ends while there is no room waits, in memory, and is written once
//! there is room again: it is not shown as finished before it is written, not left
//! `running` after, not run again as crashed, and leaves no half-written file.

use std::process::Command;
use std::sync::Arc;
use std::time::{Duration, Instant};

use granflow::service::{Config, Service};
use granflow::store::jobs::{JobStatus, Store};
use granflow::store::sqlite::SqliteStore;

/// A tmpfs of `mebibytes` at `dir`, unmounted when dropped.
struct Tmpfs(std::path::PathBuf);

impl Tmpfs {
    fn mount(dir: &std::path::Path, mebibytes: u32) -> Option<Tmpfs> {
        std::fs::create_dir_all(dir).ok()?;
        let size = format!("size={mebibytes}m");
        let mounted = Command::new("mount").args(["-t", "tmpfs", "-o", &size, "tmpfs"]).arg(dir).status();
        mounted.ok()?.success().then(|| Tmpfs(dir.to_path_buf()))
    }
}

impl Drop for Tmpfs {
    fn drop(&mut self) {
        let _ = Command::new("umount").arg(&self.0).status();
        let _ = std::fs::remove_dir_all(&self.0);
    }
}

/// Fills the file system of `file` until a write fails.
fn fill(file: &std::path::Path) {
    use std::io::Write;
    let mut f = std::fs::File::create(file).unwrap();
    let block = vec![0u8; 64 << 10];
    while f.write_all(&block).is_ok() {}
    let _ = f.sync_all();
}

fn wait_for(service: &Service, id: &str, want: JobStatus, within: Duration) {
    let start = Instant::now();
    loop {
        let status = service.get(id).unwrap().status;
        if status == want {
            return;
        }
        assert!(start.elapsed() < within, "{id} is {status:?}, not {want:?}, after {within:?}");
        std::thread::sleep(Duration::from_millis(50));
    }
}

/// A box run of about a second.
const SPEC: &str = r#"{"scene": {"kind": "box", "particles": 2000, "solid_fraction": 0.3},
  "material": {"restitution": {"model": "constant", "e0": 1.0}},
  "run": {"until": {"collisions_per_particle": 400}}}"#;

#[test]
fn a_run_that_ends_on_a_full_disk_is_written_once_there_is_room() {
    let root = std::env::temp_dir().join(format!("granflow-full-disk-{}", std::process::id()));
    let Some(_tmpfs) = Tmpfs::mount(&root, 16) else {
        eprintln!("SKIPPED: cannot mount a tmpfs here (not root, or no CAP_SYS_ADMIN)");
        return;
    };
    let data = root.join("data");
    let store = Arc::new(SqliteStore::open(&data).unwrap());
    let service = Service::with_store(store.clone(), Config { workers: 1, ..Config::default() });
    let first = service.submit(SPEC, None).unwrap().id;
    wait_for(&service, &first, JobStatus::Running, Duration::from_secs(30));
    let filler = root.join("filler");
    fill(&filler);
    // the run ends meanwhile (about a second), but its end has no room to be written
    std::thread::sleep(Duration::from_secs(8));
    assert_eq!(service.get(&first).unwrap().status, JobStatus::Running, "an end that was not written");
    std::fs::remove_file(&filler).unwrap();
    wait_for(&service, &first, JobStatus::Succeeded, Duration::from_secs(60));
    // its files whole, none half-written, and one attempt: no crash in its stream
    let dir = data.join("jobs").join(&first);
    let names: Vec<String> =
        std::fs::read_dir(&dir).unwrap().map(|e| e.unwrap().file_name().to_string_lossy().into_owned()).collect();
    assert!(names.iter().all(|n| !n.ends_with(".tmp")), "{names:?}");
    assert!(names.iter().any(|n| n == "summary.json"), "{names:?}");
    let summary: granflow::job::Summary = serde_json::from_slice(&service.result_file(&first, None).unwrap()).unwrap();
    assert_eq!(summary.status, granflow::job::Status::Succeeded);
    let events = store.events_after(&first, 0, 100_000).unwrap();
    assert_eq!(events.last().map(|e| e.kind.as_str()), Some("done"));
    assert!(events.iter().all(|e| !e.data.contains("crash")), "a crash marker in its stream");
    // and the next job runs as usual
    let second = service.submit(SPEC, None).unwrap().id;
    wait_for(&service, &second, JobStatus::Succeeded, Duration::from_secs(60));
    // a shutdown while a run waits for room is not held up by the retries' pauses,
    // and the run is not failed: it runs again at the next start
    let third = service.submit(SPEC, None).unwrap().id;
    wait_for(&service, &third, JobStatus::Running, Duration::from_secs(30));
    fill(&filler);
    std::thread::sleep(Duration::from_secs(8));
    let stopping = Instant::now();
    service.shutdown();
    assert!(stopping.elapsed() < Duration::from_secs(3), "shutdown took {:?}", stopping.elapsed());
    std::fs::remove_file(&filler).unwrap();
    drop(service);
    drop(store);
    let again = Service::start(&data, Config { workers: 1, ..Config::default() }).unwrap();
    wait_for(&again, &third, JobStatus::Succeeded, Duration::from_secs(60));
    again.shutdown();
}
