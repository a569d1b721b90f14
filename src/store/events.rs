//! The events of a job's stream, typed: what the worker appends, the store keeps
//! as (kind, JSON data) rows, SSE sends as they are and gRPC turns into messages.

use serde::{Deserialize, Serialize};

use super::status::JobStatus;
use crate::job::{ErrorReport, PositionsRow, ProfileRow, Progress, Q6Row};
use crate::observe::wall_stress::StressRow;

/// One event of a job's stream. Its kind is the SSE event name, its content the
/// data; both are stored.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", content = "data", rename_all = "snake_case")]
pub enum JobEvent {
    Progress(Progress),
    Stress(StressBatch),
    Q6(Q6Row),
    Profile(ProfileBatch),
    Positions(PositionsRow),
    Status(StatusChange),
    /// the last event of a finished job
    Done(Done),
}

/// Wall stress bins completed since the last batch: rows of [t*, P* top, P* bottom].
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct StressBatch {
    pub columns: Vec<String>,
    pub rows: Vec<[f64; 3]>,
}

impl StressBatch {
    pub fn new(rows: &[StressRow]) -> Self {
        StressBatch {
            columns: ["t_star", "p_star_top", "p_star_bottom"].map(String::from).to_vec(),
            rows: rows.iter().map(|r| [r.t_star, r.p_star_top, r.p_star_bottom]).collect(),
        }
    }
}

/// The layers of one profile time: rows of profiles.csv's columns after its `t_star`
/// (null where a layer has no value), from the bottom plate up.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ProfileBatch {
    pub t_star: f64,
    pub columns: Vec<String>,
    pub rows: Vec<Vec<Option<f64>>>,
}

impl ProfileBatch {
    /// One batch per profile time of `rows` (a run's layers, time after time).
    pub fn per_time(rows: &[ProfileRow]) -> Vec<ProfileBatch> {
        let columns: Vec<String> = crate::results::profile_columns()[1..].iter().map(|c| c.to_string()).collect();
        rows.chunk_by(|a, b| a.t_star == b.t_star)
            .map(|layers| ProfileBatch {
                t_star: layers[0].t_star,
                columns: columns.clone(),
                rows: layers.iter().map(|l| crate::results::profile_values(l)[1..].to_vec()).collect(),
            })
            .collect()
    }
}

/// A job's new status, with the error of a failed one or why a job went back to
/// the queue.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct StatusChange {
    pub status: JobStatus,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub error: Option<ErrorReport>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub reason: Option<String>,
}

impl StatusChange {
    pub fn to(status: JobStatus) -> JobEvent {
        JobEvent::Status(StatusChange { status, error: None, reason: None })
    }

    pub fn queued_because(reason: &str) -> JobEvent {
        JobEvent::Status(StatusChange { status: JobStatus::Queued, error: None, reason: Some(reason.into()) })
    }
}

#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Done {}

impl JobEvent {
    /// The SSE event name and the stored kind.
    pub fn kind(&self) -> &'static str {
        match self {
            JobEvent::Progress(_) => "progress",
            JobEvent::Stress(_) => "stress",
            JobEvent::Q6(_) => "q6",
            JobEvent::Profile(_) => "profile",
            JobEvent::Positions(_) => "positions",
            JobEvent::Status(_) => "status",
            JobEvent::Done(_) => "done",
        }
    }

    /// The stored data: the JSON of the content.
    pub fn data(&self) -> String {
        let data = match self {
            JobEvent::Progress(p) => serde_json::to_string(p),
            JobEvent::Stress(s) => serde_json::to_string(s),
            JobEvent::Q6(q) => serde_json::to_string(q),
            JobEvent::Profile(p) => serde_json::to_string(p),
            JobEvent::Positions(p) => serde_json::to_string(p),
            JobEvent::Status(s) => serde_json::to_string(s),
            JobEvent::Done(d) => serde_json::to_string(d),
        };
        // plain data of finite numbers, strings and options: it always serialises
        data.unwrap_or_else(|_| "{}".into())
    }

    /// An event from its stored kind and data; None for a kind or data this
    /// version does not know.
    pub fn decode(kind: &str, data: &str) -> Option<Self> {
        // straight from the stored text to the typed event
        match kind {
            "progress" => serde_json::from_str(data).ok().map(JobEvent::Progress),
            "stress" => serde_json::from_str(data).ok().map(JobEvent::Stress),
            "q6" => serde_json::from_str(data).ok().map(JobEvent::Q6),
            "profile" => serde_json::from_str(data).ok().map(JobEvent::Profile),
            "positions" => serde_json::from_str(data).ok().map(JobEvent::Positions),
            "status" => serde_json::from_str(data).ok().map(JobEvent::Status),
            "done" => serde_json::from_str(data).ok().map(JobEvent::Done),
            _ => None,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Every kind goes through the store's (kind, data) form and comes back equal.
    #[test]
    fn events_round_trip_through_their_stored_form() {
        let progress = Progress {
            t: 1.5,
            t_star: Some(3.0),
            events: 10,
            events_per_second: 2e5,
            fraction: 0.25,
            wall_seconds: 0.5,
            eta_seconds: None,
        };
        let row = StressRow { t: 1.0, t_star: 2.0, p_top: 5.0, p_bottom: 6.0, p_star_top: 3.0, p_star_bottom: 4.0 };
        let failed = StatusChange {
            status: JobStatus::Failed,
            error: Some(ErrorReport { code: "stalled".into(), message: "m".into() }),
            reason: None,
        };
        let events = [
            JobEvent::Progress(progress),
            JobEvent::Stress(StressBatch::new(&[row])),
            JobEvent::Q6(Q6Row {
                t_star: 1.0,
                q6: None,
                bonds: 0,
                random_reference: Some(0.1),
                solid_like: Some(0.25),
            }),
            JobEvent::Profile(ProfileBatch {
                t_star: 2.0,
                columns: vec!["z_star".into(), "vx_star".into()],
                rows: vec![vec![Some(-0.25), None], vec![Some(0.0), Some(0.5)]],
            }),
            JobEvent::Positions(PositionsRow {
                t_star: 2.0,
                every: 3,
                y_star: vec![0.1],
                z_star: vec![-0.2],
                vx_star: vec![0.75],
                solid_like: vec![true],
            }),
            JobEvent::Status(failed),
            StatusChange::queued_because("server stopped"),
            JobEvent::Done(Done {}),
        ];
        for e in events {
            assert_eq!(JobEvent::decode(e.kind(), &e.data()), Some(e.clone()), "{}", e.data());
        }
        assert_eq!(StatusChange::to(JobStatus::Running).data(), r#"{"status":"running"}"#);
        assert_eq!(JobEvent::decode("sparkle", "{}"), None);
    }

    /// A run's layers, time after time, make one batch per time with profiles.csv's
    /// columns after t_star, each row the CSV's values.
    #[test]
    fn profile_batches_split_by_time_with_the_csvs_columns() {
        let layer = |t_star: f64, z_star: f64, vx_star: Option<f64>| ProfileRow {
            t_star,
            z_star,
            solid_fraction: 0.5,
            vx_star,
            temperature_star: None,
            q6: Some(0.4),
            solid_like: Some(0.25),
            centres: 3.0,
        };
        let rows = [layer(0.0, -0.1, None), layer(0.0, 0.1, Some(0.5)), layer(5.0, -0.1, Some(-0.5))];
        let batches = ProfileBatch::per_time(&rows);
        assert_eq!(batches.len(), 2);
        assert_eq!((batches[0].t_star, batches[0].rows.len(), batches[1].rows.len()), (0.0, 2, 1));
        assert_eq!(batches[0].columns, crate::results::profile_columns()[1..]);
        let vx = batches[0].columns.iter().position(|c| c == "vx_star").unwrap();
        assert_eq!((batches[0].rows[0][vx], batches[0].rows[1][vx]), (None, Some(0.5)));
        assert_eq!(batches[1].rows[0], [Some(-0.1), Some(0.5), Some(-0.5), Some(0.4), None, Some(0.25), Some(3.0)]);
        assert!(ProfileBatch::per_time(&[]).is_empty());
    }
}
