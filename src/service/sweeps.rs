//! Sweeps in the service: every point validated before any is queued, one job per
//! point in the store, and the sweep's status and table read from its jobs.

use std::collections::BTreeMap;
use std::sync::Arc;

use serde::Serialize;

use super::{Service, ServiceError};
use crate::store::jobs::JobStatus;
use crate::sweep::{self, PointResult, SweepSpec, Table};

/// What `GET /v1/sweeps/{id}` shows.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct SweepRecord {
    pub id: String,
    pub points: usize,
    /// the points' jobs by status (every status, zeros too)
    pub status: BTreeMap<&'static str, usize>,
    /// of the whole sweep, 0 to 1: the mean of the points' fractions
    pub fraction: f64,
    /// every point's job has finished
    pub finished: bool,
    /// each axis's field and values
    pub axes: BTreeMap<String, Vec<serde_json::Value>>,
}

impl Service {
    /// Validates every point of a sweep given as JSON text and queues them all, or
    /// none: a refused sweep names every bad field of every point.
    pub fn submit_sweep(&self, body: &str) -> Result<SweepRecord, ServiceError> {
        let request: SweepSpec = serde_path_to_error::deserialize(&mut serde_json::Deserializer::from_str(body))
            .map_err(|e| crate::spec::ParseError { path: e.path().to_string(), message: e.inner().to_string() })?;
        let (axes, points) = request.points().map_err(ServiceError::Invalid)?;
        let mut specs = Vec::with_capacity(points.len());
        let mut failed = Vec::new();
        for point in points {
            match self.checked(&point.spec.to_string()) {
                Ok((spec, _)) => specs.push(serde_json::to_value(&spec).unwrap_or(serde_json::Value::Null)),
                Err(ServiceError::Invalid(errors)) => failed.push((point, errors)),
                Err(ServiceError::Malformed(e)) => {
                    let error = sweep::parse_error_at(&point, e);
                    failed.push((point, vec![error]))
                }
                Err(other) => return Err(other),
            }
        }
        if !failed.is_empty() {
            return Err(ServiceError::Invalid(sweep::point_errors(failed, &axes)));
        }
        let (counts, _) = self.store.counts()?;
        let waiting = counts.iter().find(|(s, _)| *s == JobStatus::Queued).map_or(0, |(_, n)| *n);
        if waiting >= self.queue_size as u64 {
            return Err(ServiceError::QueueFull(self.queue_size));
        }
        let stored = serde_json::to_value(&request).unwrap_or(serde_json::Value::Null);
        let (id, _) = self.store.insert_sweep(&stored, &specs)?;
        self.get_sweep(&id)
    }

    fn sweep_spec(&self, id: &str) -> Result<SweepSpec, ServiceError> {
        let stored = self.store.sweep(id)?.ok_or_else(|| ServiceError::NotFound(format!("sweep {id}")))?;
        serde_json::from_value(stored).map_err(|e| ServiceError::Internal(format!("sweep {id} as stored: {e}")))
    }

    /// A sweep's points by status, and how far it has come.
    pub fn get_sweep(&self, id: &str) -> Result<SweepRecord, ServiceError> {
        let spec = self.sweep_spec(id)?;
        let axes = spec.axes().map_err(ServiceError::Invalid)?;
        let jobs = self.store.sweep_jobs(id)?;
        let mut status: BTreeMap<&'static str, usize> = JobStatus::ALL.iter().map(|s| (s.as_str(), 0)).collect();
        let mut done = 0.0;
        for (_, job) in &jobs {
            *status.entry(job.status.as_str()).or_default() += 1;
            done += if job.status.finished() { 1.0 } else { job.progress.map_or(0.0, |p| p.fraction) };
        }
        Ok(SweepRecord {
            id: id.into(),
            points: jobs.len(),
            status,
            fraction: if jobs.is_empty() { 1.0 } else { done / jobs.len() as f64 },
            finished: jobs.iter().all(|(_, j)| j.status.finished()),
            axes: axes.into_iter().map(|a| (a.path, a.values)).collect(),
        })
    }

    /// The sweeps newest first, older than `after`, at most `limit`.
    pub fn list_sweeps(&self, limit: usize, after: Option<&str>) -> Result<Vec<SweepRecord>, ServiceError> {
        self.store.sweeps(limit, after)?.iter().map(|id| self.get_sweep(id)).collect()
    }

    /// One row per point: its axes' values and the summary fields asked for.
    pub fn sweep_table(&self, id: &str, columns: &[String]) -> Result<Table, ServiceError> {
        let spec = self.sweep_spec(id)?;
        let (axes, points) = spec.points().map_err(ServiceError::Invalid)?;
        let mut results = Vec::new();
        for (index, job) in self.store.sweep_jobs(id)? {
            let summary = if job.status.finished() {
                self.store.result(&job.id, "summary.json")?.and_then(|bytes| serde_json::from_slice(&bytes).ok())
            } else {
                None
            };
            results.push(PointResult { index, job: job.id, status: job.status.as_str().into(), summary });
        }
        Ok(Table::new(&axes, &points, &results, columns))
    }

    /// Cancels every point not yet finished (idempotent).
    pub fn cancel_sweep(&self, id: &str) -> Result<SweepRecord, ServiceError> {
        self.sweep_spec(id)?;
        for (_, job) in self.store.sweep_jobs(id)? {
            if !job.status.finished() {
                self.cancel(&job.id)?;
            }
        }
        self.get_sweep(id)
    }

    /// Removes a finished sweep, its jobs and their files.
    pub fn delete_sweep(&self, id: &str) -> Result<(), ServiceError> {
        let record = self.get_sweep(id)?;
        if !record.finished {
            return Err(ServiceError::Conflict(id.into(), "running", "cancel it first"));
        }
        Ok(self.store.delete_sweep(id)?)
    }
}

/// A sweep's status, as `Service::watch_sweep` delivers it.
pub type SweepStream = tokio_stream::wrappers::ReceiverStream<SweepRecord>;

impl Service {
    /// A sweep's status now, then each time it changes, until every point has
    /// finished (or the server stops). Woken by the store's appends; a point's
    /// progress counts once a second at most, as the jobs store it.
    pub async fn watch_sweep(self: &Arc<Self>, id: &str) -> Result<SweepStream, ServiceError> {
        let (s, id) = (self.clone(), id.to_owned());
        let first = {
            let (s, id) = (s.clone(), id.clone());
            super::blocking(move || s.get_sweep(&id)).await?
        };
        let (tx, rx) = tokio::sync::mpsc::channel(16);
        let mut appended = s.store.subscribe();
        tokio::spawn(async move {
            let mut last = first;
            if tx.send(last.clone()).await.is_err() {
                return;
            }
            while !last.finished && !s.shutdown.stopped() {
                let _ = tokio::time::timeout(super::IDLE, appended.changed()).await;
                appended.borrow_and_update();
                let (s2, id2) = (s.clone(), id.clone());
                let Ok(now) = super::blocking(move || s2.get_sweep(&id2)).await else { return };
                if now != last {
                    last = now;
                    if tx.send(last.clone()).await.is_err() {
                        return;
                    }
                } else if tx.is_closed() {
                    return;
                }
            }
        });
        Ok(tokio_stream::wrappers::ReceiverStream::new(rx))
    }
}
