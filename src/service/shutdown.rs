//! The service's shutdown, in its two steps, and the worker threads it waits for.

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Mutex;
use std::thread::JoinHandle;

/// First the workers stop (their jobs go back on the queue), then the streams end
/// with what was stored up to then: a stream never ends before the last event of
/// a job that was running.
#[derive(Default)]
pub(super) struct Shutdown {
    stopping: AtomicBool,
    stopped: AtomicBool,
    workers: Mutex<Vec<JoinHandle<()>>>,
}

impl Shutdown {
    /// The worker threads to wait for.
    pub(super) fn hold(&self, workers: Vec<JoinHandle<()>>) {
        self.workers.lock().unwrap_or_else(|e| e.into_inner()).extend(workers);
    }

    /// Whether the workers should put their jobs back and take no more.
    pub(super) fn stopping(&self) -> bool {
        self.stopping.load(Ordering::Relaxed)
    }

    /// Whether every worker has stopped, so that streams can end.
    pub(super) fn stopped(&self) -> bool {
        self.stopped.load(Ordering::SeqCst)
    }

    /// Stops the workers (`wake_workers` wakes those waiting for work) and waits for
    /// them, then marks the service stopped and wakes the streams (`wake_streams`).
    pub(super) fn run(&self, wake_workers: impl Fn(), wake_streams: impl Fn()) {
        self.stopping.store(true, Ordering::Relaxed);
        wake_workers();
        let workers = std::mem::take(&mut *self.workers.lock().unwrap_or_else(|e| e.into_inner()));
        for worker in workers {
            let _ = worker.join();
        }
        self.stopped.store(true, Ordering::SeqCst);
        wake_streams();
    }
}
