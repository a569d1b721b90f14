//! The status of a job in a store.

use serde::Serialize;

/// Where a job is in its life: waiting for the job it starts from, queued,
/// running, or ended one of three ways.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum JobStatus {
    /// restarts from a job that has not succeeded yet: queued when it does
    Waiting,
    Queued,
    Running,
    Succeeded,
    Failed,
    Canceled,
}

impl JobStatus {
    pub const ALL: [JobStatus; 6] = [
        JobStatus::Waiting,
        JobStatus::Queued,
        JobStatus::Running,
        JobStatus::Succeeded,
        JobStatus::Failed,
        JobStatus::Canceled,
    ];

    pub fn as_str(self) -> &'static str {
        match self {
            JobStatus::Waiting => "waiting",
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
