//! Studies in the service: the jobs a `granflow study --store` submitted, found by
//! their idempotency keys (`study/<study>/<case>/<spec hash>[/<attempt>]`), shown
//! case by case with their statuses. The cases themselves are the submitter's: this
//! shows what it has submitted so far.

use std::collections::BTreeMap;

use serde::Serialize;

use super::{Service, ServiceError};
use crate::store::jobs::{JobRecord, JobStatus};

/// The idempotency key of a case's job: its study, its name, the hash of the spec
/// it was submitted with, and the attempt (the first has none; a later one follows
/// an attempt that ended without results, since such a case runs again).
pub fn case_key(study: &str, case: &str, spec: &str, attempt: u32) -> String {
    let hash = fnv1a(spec.as_bytes());
    match attempt {
        1 => format!("{STUDY_KEYS}{study}/{case}/{hash:016x}"),
        n => format!("{STUDY_KEYS}{study}/{case}/{hash:016x}/{n}"),
    }
}

/// The idempotency key of a state a study starts from, imported from a file: its
/// hash; apart from the cases' keys, so that it is not counted as one.
pub fn start_key(study: &str, state: &str) -> String {
    format!("study-start/{study}/{:016x}", fnv1a(state.as_bytes()))
}

/// The start of every case's key.
const STUDY_KEYS: &str = "study/";

/// The study and case a key names.
fn parse_key(key: &str) -> Option<(&str, &str)> {
    let mut parts = key.strip_prefix(STUDY_KEYS)?.split('/');
    Some((parts.next()?, parts.next()?))
}

/// FNV-1a, 64 bits: a hash that every version and machine computes alike (the
/// standard library's may change between releases), for keys that outlive a build.
fn fnv1a(bytes: &[u8]) -> u64 {
    bytes.iter().fold(0xcbf2_9ce4_8422_2325, |h, &b| (h ^ u64::from(b)).wrapping_mul(0x0000_0100_0000_01b3))
}

/// What `GET /v1/studies/{name}` shows.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct StudyRecord {
    pub name: String,
    /// the cases submitted so far
    pub cases: usize,
    /// their latest jobs by status (every status, zeros too)
    pub status: BTreeMap<&'static str, usize>,
    /// every case submitted so far has finished (the submitter may have more to
    /// submit: a case that needs its start's final state is submitted after it)
    pub finished: bool,
    /// each case's latest job, in the order they were submitted
    pub jobs: Vec<StudyCase>,
}

#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct StudyCase {
    pub case: String,
    pub job: String,
    pub status: JobStatus,
    /// 0 to 1
    pub fraction: f64,
    /// the error code of a failed job
    #[serde(skip_serializing_if = "Option::is_none")]
    pub error: Option<String>,
}

impl Service {
    /// A study's cases and their latest jobs.
    pub fn get_study(&self, name: &str) -> Result<StudyRecord, ServiceError> {
        let keyed = self.store.keyed(&format!("{STUDY_KEYS}{name}/"))?;
        let record = studies(keyed).pop();
        record.ok_or_else(|| ServiceError::NotFound(format!("study {name}")))
    }

    /// Every study with a job in the store, by name.
    pub fn list_studies(&self) -> Result<Vec<StudyRecord>, ServiceError> {
        Ok(studies(self.store.keyed(STUDY_KEYS)?))
    }
}

/// The studies that jobs with case keys (oldest first) make, by name.
fn studies(keyed: Vec<(String, JobRecord)>) -> Vec<StudyRecord> {
    let mut by_name: BTreeMap<String, Vec<StudyCase>> = BTreeMap::new();
    for (key, record) in keyed {
        let Some((study, case)) = parse_key(&key) else { continue };
        let fraction = if record.status.finished() { 1.0 } else { record.progress.map_or(0.0, |p| p.fraction) };
        let latest = StudyCase {
            case: case.into(),
            job: record.id,
            status: record.status,
            fraction,
            error: record.error.map(|e| e.code),
        };
        let jobs = by_name.entry(study.to_string()).or_default();
        // oldest first: a later attempt of a case replaces the one before
        match jobs.iter_mut().find(|c| c.case == case) {
            Some(earlier) => *earlier = latest,
            None => jobs.push(latest),
        }
    }
    by_name
        .into_iter()
        .map(|(name, jobs)| {
            let mut status: BTreeMap<&'static str, usize> = JobStatus::ALL.iter().map(|s| (s.as_str(), 0)).collect();
            for job in &jobs {
                *status.entry(job.status.as_str()).or_default() += 1;
            }
            let finished = jobs.iter().all(|j| j.status.finished());
            StudyRecord { name, cases: jobs.len(), status, finished, jobs }
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_key_names_its_study_and_case_and_changes_with_the_spec() {
        let key = case_key("paper-quick", "order-r1", "{\"a\":1}", 1);
        assert_eq!(parse_key(&key), Some(("paper-quick", "order-r1")));
        assert_ne!(key, case_key("paper-quick", "order-r1", "{\"a\":2}", 1));
        assert_eq!(case_key("s", "c", "x", 2), format!("{key_of_x}/2", key_of_x = case_key("s", "c", "x", 1)));
        // FNV-1a's published test vector
        assert_eq!(fnv1a(b"a"), 0xaf63_dc4c_8601_ec8c);
    }
}
