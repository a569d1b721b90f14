//! gRPC API (tonic): `granflow.v1.Simulations` over `Service`, beside the standard
//! health and reflection services. Handlers only translate between messages and the
//! service's plain types.

use crate::bounds::{MAX_PAGE_BYTES, MAX_REQUEST_BYTES};
use std::pin::Pin;
use std::sync::Arc;

use tokio_stream::{Stream, StreamExt};
use tonic::service::interceptor::InterceptedService;
use tonic::{Request, Response, Status};

use super::{blocking, ErrorCode, Service, ServiceError};
use crate::job::{ErrorReport, Progress};
use crate::store::events::JobEvent;
use crate::store::jobs::{JobRecord, JobStatus, StoredEvent};

/// The generated messages, client and server.
pub mod proto {
    #![allow(clippy::all, clippy::pedantic)]
    tonic::include_proto!("granflow.v1");
    pub const FILE_DESCRIPTOR_SET: &[u8] = tonic::include_file_descriptor_set!("granflow_descriptor");
}

use proto::simulations_server::{Simulations, SimulationsServer};

/// Largest piece of a result file in one message (clients accept 4 MiB by default).
const CHUNK: usize = 1 << 20;

impl From<ServiceError> for Status {
    fn from(e: ServiceError) -> Self {
        let mut message = match &e {
            ServiceError::Malformed(p) => format!("{e} (at {})", p.path),
            ServiceError::Invalid(errors) => {
                let mut message = format!("{e}:");
                for (k, error) in errors.iter().enumerate() {
                    let each = error.to_string();
                    if message.len() + each.len() > crate::bounds::MAX_STATUS_MESSAGE {
                        message += &format!(" … and {} more (HTTP's answer lists every one)", errors.len() - k);
                        break;
                    }
                    message += if k == 0 { " " } else { "; " };
                    message += &each;
                }
                message
            }
            _ => e.to_string(),
        };
        // the message travels in a header, whose size the client bounds (16 KiB in h2)
        if message.len() > crate::bounds::MAX_STATUS_MESSAGE + 100 {
            let mut end = crate::bounds::MAX_STATUS_MESSAGE;
            while !message.is_char_boundary(end) {
                end -= 1;
            }
            message.truncate(end);
            message += " …";
        }
        tracing::info!(code = e.code().as_str(), grpc = ?e.code().grpc_code(), %message, "refused");
        Status::new(e.code().grpc_code(), message)
    }
}

/// The health, reflection and simulation services; with a `token`, `Simulations`
/// and reflection want `authorization: Bearer <token>` (health stays open, as
/// `/healthz` does). Requests are read up to `MAX_REQUEST_BYTES`.
pub async fn routes(service: Arc<Service>, token: Option<String>) -> Result<tonic::service::Routes, ServiceError> {
    let (reporter, health) = tonic_health::server::health_reporter();
    reporter.set_service_status("granflow.v1.Simulations", tonic_health::ServingStatus::Serving).await;
    let reflection = || {
        tonic_reflection::server::Builder::configure()
            .register_encoded_file_descriptor_set(proto::FILE_DESCRIPTOR_SET)
            .register_encoded_file_descriptor_set(tonic_health::pb::FILE_DESCRIPTOR_SET)
    };
    let failed = |e: tonic_reflection::server::Error| ServiceError::Internal(format!("reflection: {e}"));
    // v1, and v1alpha for the older clients (grpcurl builds among them) that ask only it
    let reflection_v1 = reflection().build_v1().map_err(failed)?;
    let reflection_v1alpha = reflection().build_v1alpha().map_err(failed)?;
    // health stays open, as /healthz does; reflection lists the services, so it
    // needs the token as the simulations do
    let guard = move |request: Request<()>| {
        let Some(expected) = token.as_deref() else { return Ok(request) };
        let given = request.metadata().get("authorization").and_then(|v| v.to_str().ok());
        if super::bearer_matches(given, expected) {
            Ok(request)
        } else {
            Err(Status::new(ErrorCode::Unauthorized.grpc_code(), "a bearer token is required"))
        }
    };
    // the same body limit as HTTP's
    let simulations = SimulationsServer::new(Grpc(service)).max_decoding_message_size(MAX_REQUEST_BYTES);
    let simulations = InterceptedService::new(simulations, guard.clone());
    let reflection_v1 = InterceptedService::new(reflection_v1, guard.clone());
    let reflection_v1alpha = InterceptedService::new(reflection_v1alpha, guard);
    let mut routes = tonic::service::RoutesBuilder::default();
    routes.add_service(health).add_service(reflection_v1).add_service(reflection_v1alpha).add_service(simulations);
    Ok(routes.routes())
}

struct Grpc(Arc<Service>);

type Streamed<T> = Pin<Box<dyn Stream<Item = Result<T, Status>> + Send>>;

#[tonic::async_trait]
impl Simulations for Grpc {
    async fn submit_job(&self, request: Request<proto::SubmitJobRequest>) -> Result<Response<proto::Job>, Status> {
        let proto::SubmitJobRequest { spec_json, idempotency_key } = request.into_inner();
        let s = self.0.clone();
        let key = (!idempotency_key.is_empty()).then_some(idempotency_key);
        let record = blocking(move || s.submit(&spec_json, key.as_deref())).await?;
        Ok(Response::new(job(&record)))
    }

    async fn get_job(&self, request: Request<proto::GetJobRequest>) -> Result<Response<proto::Job>, Status> {
        let (s, id) = (self.0.clone(), request.into_inner().id);
        Ok(Response::new(job(&blocking(move || s.get(&id)).await?)))
    }

    async fn list_jobs(
        &self,
        request: Request<proto::ListJobsRequest>,
    ) -> Result<Response<proto::ListJobsResponse>, Status> {
        let request = request.into_inner();
        let mut statuses = Vec::with_capacity(request.statuses.len());
        for &raw in &request.statuses {
            match proto::JobStatus::try_from(raw).ok().and_then(from_proto_status) {
                Some(status) => statuses.push(status),
                None => return Err(Status::invalid_argument(format!("statuses: {raw} is no job status (1 to 5)"))),
            }
        }
        let limit = if request.limit == 0 { 50 } else { request.limit.clamp(1, 1000) as usize };
        let after = (!request.after.is_empty()).then_some(request.after);
        let s = self.0.clone();
        let records = blocking(move || s.list(&statuses, limit, after.as_deref())).await?;
        // a page stays under a default client's 4 MiB: it ends early, with `next`
        let (mut jobs, mut bytes) = (Vec::new(), 0);
        for record in &records {
            let message = job(record);
            bytes += prost::Message::encoded_len(&message);
            if bytes > MAX_PAGE_BYTES && !jobs.is_empty() {
                break;
            }
            jobs.push(message);
        }
        let more = jobs.len() < records.len() || records.len() == limit;
        let next = if more { jobs.last().map(|j| j.id.clone()) } else { None };
        Ok(Response::new(proto::ListJobsResponse { jobs, next: next.unwrap_or_default() }))
    }

    async fn cancel_job(&self, request: Request<proto::CancelJobRequest>) -> Result<Response<proto::Job>, Status> {
        let (s, id) = (self.0.clone(), request.into_inner().id);
        Ok(Response::new(job(&blocking(move || s.cancel(&id)).await?)))
    }

    type WatchJobStream = Streamed<proto::JobEvent>;

    async fn watch_job(
        &self,
        request: Request<proto::WatchJobRequest>,
    ) -> Result<Response<Self::WatchJobStream>, Status> {
        let request = request.into_inner();
        let events = self.0.watch(&request.id, request.after_seq).await?;
        Ok(Response::new(Box::pin(events.filter_map(|e| event(&e).map(Ok)))))
    }

    async fn list_result_files(
        &self,
        request: Request<proto::GetJobRequest>,
    ) -> Result<Response<proto::ResultFiles>, Status> {
        let id = request.into_inner().id;
        let s = self.0.clone();
        let files = blocking(move || s.result_files(&id)).await?;
        Ok(Response::new(proto::ResultFiles {
            files: files
                .into_iter()
                .map(|f| proto::ResultFile {
                    name: f.name,
                    bytes: f.bytes,
                    kind: f.kind.into(),
                    media_type: f.media_type.into(),
                })
                .collect(),
        }))
    }

    type GetResultStream = Streamed<proto::ResultChunk>;

    async fn get_result(
        &self,
        request: Request<proto::GetResultRequest>,
    ) -> Result<Response<Self::GetResultStream>, Status> {
        let proto::GetResultRequest { id, file } = request.into_inner();
        let name = if file.is_empty() { "summary.json".to_owned() } else { file };
        let content_type = super::content_type(&name).to_owned();
        let s = self.0.clone();
        let bytes = blocking(move || s.result_file(&id, Some(&name))).await?;
        let total_size = bytes.len() as u64;
        // an empty file is still one (empty) chunk, so the reader learns its type
        let chunks: Vec<proto::ResultChunk> = (0..bytes.len().div_ceil(CHUNK).max(1))
            .map(|i| {
                let range = i * CHUNK..((i + 1) * CHUNK).min(bytes.len());
                proto::ResultChunk {
                    data: bytes[range.clone()].to_vec(),
                    offset: range.start as u64,
                    total_size,
                    content_type: content_type.clone(),
                }
            })
            .collect();
        Ok(Response::new(Box::pin(tokio_stream::iter(chunks.into_iter().map(Ok)))))
    }

    async fn submit_sweep(
        &self,
        request: Request<proto::SubmitSweepRequest>,
    ) -> Result<Response<proto::Sweep>, Status> {
        let (s, body) = (self.0.clone(), request.into_inner().sweep_json);
        Ok(Response::new(sweep(&blocking(move || s.submit_sweep(&body)).await?)))
    }

    async fn get_sweep(&self, request: Request<proto::GetSweepRequest>) -> Result<Response<proto::Sweep>, Status> {
        let (s, id) = (self.0.clone(), request.into_inner().id);
        Ok(Response::new(sweep(&blocking(move || s.get_sweep(&id)).await?)))
    }

    async fn cancel_sweep(&self, request: Request<proto::GetSweepRequest>) -> Result<Response<proto::Sweep>, Status> {
        let (s, id) = (self.0.clone(), request.into_inner().id);
        Ok(Response::new(sweep(&blocking(move || s.cancel_sweep(&id)).await?)))
    }

    type WatchSweepStream = Streamed<proto::Sweep>;

    async fn watch_sweep(
        &self,
        request: Request<proto::GetSweepRequest>,
    ) -> Result<Response<Self::WatchSweepStream>, Status> {
        let records = self.0.watch_sweep(&request.into_inner().id).await?;
        Ok(Response::new(Box::pin(records.map(|r| Ok(sweep(&r))))))
    }

    async fn get_sweep_table(
        &self,
        request: Request<proto::GetSweepTableRequest>,
    ) -> Result<Response<proto::SweepTable>, Status> {
        let proto::GetSweepTableRequest { id, columns } = request.into_inner();
        let columns = crate::sweep::checked_columns(columns).map_err(|e| ServiceError::Invalid(vec![e]))?;
        let s = self.0.clone();
        let table = blocking(move || s.sweep_table(&id, &columns)).await?;
        Ok(Response::new(proto::SweepTable {
            csv: table.csv(),
            rows_json: table.rows.iter().map(|r| serde_json::Value::from(r.clone()).to_string()).collect(),
            columns: table.columns,
        }))
    }
}

fn sweep(record: &super::sweeps::SweepRecord) -> proto::Sweep {
    let count = |status: JobStatus| record.status.get(status.as_str()).copied().unwrap_or(0) as u32;
    proto::Sweep {
        id: record.id.clone(),
        points: record.points as u32,
        queued: count(JobStatus::Queued),
        running: count(JobStatus::Running),
        succeeded: count(JobStatus::Succeeded),
        failed: count(JobStatus::Failed),
        canceled: count(JobStatus::Canceled),
        fraction: record.fraction,
        finished: record.finished,
        axes_json: serde_json::to_string(&record.axes).unwrap_or_default(),
    }
}

fn to_proto_status(status: JobStatus) -> proto::JobStatus {
    match status {
        JobStatus::Waiting => proto::JobStatus::Waiting,
        JobStatus::Queued => proto::JobStatus::Queued,
        JobStatus::Running => proto::JobStatus::Running,
        JobStatus::Succeeded => proto::JobStatus::Succeeded,
        JobStatus::Failed => proto::JobStatus::Failed,
        JobStatus::Canceled => proto::JobStatus::Canceled,
    }
}

fn from_proto_status(status: proto::JobStatus) -> Option<JobStatus> {
    match status {
        proto::JobStatus::Unspecified => None,
        proto::JobStatus::Waiting => Some(JobStatus::Waiting),
        proto::JobStatus::Queued => Some(JobStatus::Queued),
        proto::JobStatus::Running => Some(JobStatus::Running),
        proto::JobStatus::Succeeded => Some(JobStatus::Succeeded),
        proto::JobStatus::Failed => Some(JobStatus::Failed),
        proto::JobStatus::Canceled => Some(JobStatus::Canceled),
    }
}

fn job(record: &JobRecord) -> proto::Job {
    proto::Job {
        id: record.id.clone(),
        status: to_proto_status(record.status).into(),
        spec_json: record.spec.to_string(),
        progress: record.progress.as_ref().map(progress),
        error: record.error.as_ref().map(error),
    }
}

fn progress(p: &Progress) -> proto::Progress {
    proto::Progress {
        t: p.t,
        t_star: p.t_star,
        events: p.events,
        events_per_second: p.events_per_second,
        fraction: p.fraction,
        wall_seconds: p.wall_seconds,
        eta_seconds: p.eta_seconds,
    }
}

fn error(e: &ErrorReport) -> proto::JobError {
    proto::JobError { code: e.code.clone(), message: e.message.clone() }
}

/// A stored event as a message; None for a kind this protocol does not know.
fn event(stored: &StoredEvent) -> Option<proto::JobEvent> {
    use proto::job_event::Payload;
    let payload = match JobEvent::decode(&stored.kind, &stored.data)? {
        JobEvent::Progress(p) => Payload::Progress(progress(&p)),
        JobEvent::Stress(batch) => {
            let column = |i: usize| batch.rows.iter().map(|r| r[i]).collect();
            Payload::Stress(proto::StressBatch { t_star: column(0), p_star_top: column(1), p_star_bottom: column(2) })
        }
        JobEvent::Q6(q) => Payload::Q6(proto::Q6Sample {
            t_star: q.t_star,
            q6: q.q6,
            bonds: q.bonds,
            random_reference: q.random_reference,
            solid_like: q.solid_like,
        }),
        JobEvent::Profile(batch) => {
            let column = |name: &str| {
                let k = batch.columns.iter().position(|c| c == name);
                batch.rows.iter().map(|r| k.and_then(|k| r[k]).unwrap_or(f64::NAN)).collect()
            };
            Payload::Profile(proto::ProfileSample {
                t_star: batch.t_star,
                z_star: column("z_star"),
                solid_fraction: column("solid_fraction"),
                vx_star: column("vx_star"),
                q6: column("q6"),
                temperature_star: column("temperature_star"),
                solid_like: column("solid_like"),
                centres: column("centres"),
            })
        }
        JobEvent::Positions(p) => Payload::Positions(proto::PositionsSample {
            t_star: p.t_star,
            every: p.every,
            y_star: p.y_star,
            z_star: p.z_star,
            vx_star: p.vx_star,
            solid_like: p.solid_like,
        }),
        JobEvent::Status(change) => Payload::Status(proto::StatusChange {
            status: to_proto_status(change.status).into(),
            error: change.error.as_ref().map(error),
            reason: change.reason,
        }),
        JobEvent::Done(_) => Payload::Done(proto::Done {}),
    };
    Some(proto::JobEvent { seq: stored.seq, payload: Some(payload) })
}
