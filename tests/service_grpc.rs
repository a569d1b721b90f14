//! The gRPC API against the real server on an ephemeral loopback port, through the
//! generated tonic client: submit → watch to `done` → results; resume with no gap and
//! no duplicate; cancel; bad input; a full queue; auth; health and reflection.

use std::sync::Arc;
use std::time::Duration;

use granflow::service::grpc::proto::{self, job_event::Payload, simulations_client::SimulationsClient};
use granflow::service::server::ConnectionLimits;
use granflow::service::{Config, Service};
use serde_json::{json, Value};
use tokio_stream::StreamExt;
use tonic::transport::Channel;
use tonic::Code;

mod common;

/// Starts the real server on a fresh store; returns its gRPC address and the service.
async fn start(name: &str, config: Config, token: Option<&str>) -> (String, Arc<Service>) {
    let server = common::server::start(&common::server::data_dir("grpc", name), config, token).await;
    (server.grpc, server.service)
}

async fn client(addr: &str) -> SimulationsClient<Channel> {
    SimulationsClient::connect(addr.to_owned()).await.expect("connects")
}

fn one_worker() -> Config {
    Config { workers: 1, ..Config::default() }
}

fn couette(t_star: f64) -> Value {
    json!({
        "scene": {"kind": "couette", "particles": 300, "solid_fraction": 0.4, "gap": 0.024,
                  "wall_spheres_per_side": 8, "shear_rate": 10.0, "temperature": 1e-3},
        "run": {"until": {"t_star": t_star}},
        "observe": {"q6": {"every_t_star": 0.5}}
    })
}

fn long_box() -> Value {
    json!({"scene": {"kind": "box", "particles": 500, "diameter": 1.0, "density": 1.909859317102744,
                     "solid_fraction": 0.3, "temperature": 1.0},
           "run": {"until": {"collisions_per_particle": 1e7}}})
}

fn submit_request(spec: &Value) -> proto::SubmitJobRequest {
    proto::SubmitJobRequest { spec_json: spec.to_string(), idempotency_key: String::new() }
}

/// Every event of a job after `after_seq`, up to `done` (or only the first `take`).
async fn watch(c: &mut SimulationsClient<Channel>, id: &str, after_seq: u64, take: usize) -> Vec<proto::JobEvent> {
    let request = proto::WatchJobRequest { id: id.to_owned(), after_seq };
    let mut stream = c.watch_job(request).await.expect("watch starts").into_inner();
    let mut events = Vec::new();
    while events.len() < take {
        match tokio::time::timeout(Duration::from_secs(60), stream.next()).await.expect("stream stalled") {
            Some(event) => events.push(event.expect("event")),
            None => break,
        }
    }
    events
}

async fn wait_status(c: &mut SimulationsClient<Channel>, id: &str, want: &[proto::JobStatus]) -> proto::Job {
    for _ in 0..600 {
        let job = c.get_job(proto::GetJobRequest { id: id.to_owned() }).await.unwrap().into_inner();
        if want.contains(&job.status()) {
            return job;
        }
        tokio::time::sleep(Duration::from_millis(50)).await;
    }
    panic!("job {id} never reached {want:?}");
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn submit_watch_resume_and_fetch_results() {
    let (addr, _) = start("watch", one_worker(), None).await;
    let mut c = client(&addr).await;
    let job = c.submit_job(submit_request(&couette(4.0))).await.unwrap().into_inner();
    assert_eq!(job.status(), proto::JobStatus::Queued);
    let spec: Value = serde_json::from_str(&job.spec_json).unwrap();
    assert_eq!(spec["scene"]["particles"], 300, "the stored spec comes back with its defaults");

    let live = watch(&mut c, &job.id, 0, usize::MAX).await;
    let seqs: Vec<u64> = live.iter().map(|e| e.seq).collect();
    assert!(seqs.windows(2).all(|w| w[1] == w[0] + 1) && seqs[0] == 1, "seqs not 1, 2, ...: {seqs:?}");
    assert!(matches!(live.last().unwrap().payload, Some(Payload::Done(_))));
    let mut t_star: Vec<f64> = Vec::new();
    for e in &live {
        if let Some(Payload::Stress(batch)) = &e.payload {
            assert_eq!(batch.t_star.len(), batch.p_star_top.len());
            assert_eq!(batch.t_star.len(), batch.p_star_bottom.len());
            assert!(batch.p_star_top.iter().chain(&batch.p_star_bottom).all(|p| p.is_finite() && *p >= 0.0));
            t_star.extend(&batch.t_star);
        }
    }
    // t* = 4 in bins of 0.05, each streamed once and in order
    assert_eq!(t_star.len(), 80);
    assert!(t_star.windows(2).all(|w| w[1] > w[0]));
    let q6: Vec<&proto::Q6Sample> =
        live.iter().filter_map(|e| if let Some(Payload::Q6(q)) = &e.payload { Some(q) } else { None }).collect();
    assert!(q6.len() >= 8 && q6.iter().all(|q| q.q6.is_some_and(|v| (0.0..=1.0).contains(&v))));
    let finished = live.iter().find_map(|e| match &e.payload {
        Some(Payload::Status(s)) if s.status() != proto::JobStatus::Running => Some(s.status()),
        _ => None,
    });
    assert_eq!(finished, Some(proto::JobStatus::Succeeded));
    let record = c.get_job(proto::GetJobRequest { id: job.id.clone() }).await.unwrap().into_inner();
    let progress = record.progress.expect("final progress");
    assert_eq!((progress.fraction, progress.eta_seconds), (1.0, Some(0.0)));
    assert!(progress.t_star.is_some_and(|t| t >= 4.0) && progress.events > 0);

    // a watcher that drops after a few events and resumes from the last seq it saw
    // gets exactly the rest
    let first = watch(&mut c, &job.id, 0, 5).await;
    let rest = watch(&mut c, &job.id, first.last().unwrap().seq, usize::MAX).await;
    // (compared as their bytes: a profile's empty layers are NaN, which equals nothing)
    let bytes = |events: &[proto::JobEvent]| events.iter().map(prost::Message::encode_to_vec).collect::<Vec<_>>();
    let joined: Vec<_> = first.into_iter().chain(rest).collect();
    assert_eq!(bytes(&joined), bytes(&live));
    let profiles = live.iter().filter(|e| matches!(e.payload, Some(Payload::Profile(_)))).count();
    assert_eq!(profiles, 1, "the default profiles every t* = 5: the start's only");

    // results: the summary, and a CSV file in several chunks' worth of order
    let chunks: Vec<proto::ResultChunk> = c
        .get_result(proto::GetResultRequest { id: job.id.clone(), file: String::new() })
        .await
        .unwrap()
        .into_inner()
        .collect::<Result<_, _>>()
        .await
        .unwrap();
    assert_eq!(chunks[0].content_type, "application/json");
    let bytes: Vec<u8> = chunks.iter().flat_map(|c| c.data.clone()).collect();
    assert_eq!(bytes.len() as u64, chunks[0].total_size);
    let summary: granflow::job::Summary = serde_json::from_slice(&bytes).unwrap();
    assert_eq!(summary.status, granflow::job::Status::Succeeded);
    let listed = c.list_result_files(proto::GetJobRequest { id: job.id.clone() }).await.unwrap().into_inner();
    let summary_file = listed.files.iter().find(|f| f.name == "summary.json").expect("summary.json listed");
    assert_eq!((summary_file.kind.as_str(), summary_file.media_type.as_str()), ("summary", "application/json"));
    let stress = c.get_result(proto::GetResultRequest { id: job.id.clone(), file: "stress.csv".into() }).await;
    let first_chunk = stress.unwrap().into_inner().next().await.unwrap().unwrap();
    assert_eq!(first_chunk.content_type, "text/csv");
    assert_eq!(String::from_utf8_lossy(&first_chunk.data).lines().count(), 81, "header and 80 rows");

    let page = c
        .list_jobs(proto::ListJobsRequest {
            statuses: vec![proto::JobStatus::Succeeded.into()],
            limit: 10,
            after: "".into(),
        })
        .await
        .unwrap()
        .into_inner();
    assert_eq!(page.jobs.iter().map(|j| j.id.as_str()).collect::<Vec<_>>(), [job.id.as_str()]);
    assert!(page.next.is_empty());
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn bad_requests_get_their_codes() {
    let (addr, service) = start("bad", Config { workers: 1, queue: 1, ..Config::default() }, None).await;
    let mut c = client(&addr).await;
    let code = |r: Result<tonic::Response<proto::Job>, tonic::Status>| r.unwrap_err();

    let e = code(c.submit_job(proto::SubmitJobRequest { spec_json: "{".into(), ..Default::default() }).await);
    assert_eq!(e.code(), Code::InvalidArgument);
    let mut bad = couette(1.0);
    bad["scene"]["solid_fraction"] = json!(0.9);
    bad["scene"]["shear_rate"] = json!(-1.0);
    let e = code(c.submit_job(submit_request(&bad)).await);
    assert_eq!(e.code(), Code::InvalidArgument);
    assert!(e.message().contains("scene.solid_fraction") && e.message().contains("scene.shear_rate"), "{e:?}");
    let e = code(c.get_job(proto::GetJobRequest { id: "job-nope".into() }).await);
    assert_eq!(e.code(), Code::NotFound);
    let e = c.watch_job(proto::WatchJobRequest { id: "job-nope".into(), after_seq: 0 }).await.unwrap_err();
    assert_eq!(e.code(), Code::NotFound);

    // one job running, one waiting in a queue of one: the next is turned away
    let running = c.submit_job(submit_request(&long_box())).await.unwrap().into_inner();
    let mut progress = None;
    // past its setup: progress with events (a cancel while it packs ends it with no run)
    while progress.as_ref().is_none_or(|p: &proto::Progress| p.events == 0) {
        progress = wait_status(&mut c, &running.id, &[proto::JobStatus::Running]).await.progress;
    }
    let waiting = c.submit_job(submit_request(&long_box())).await.unwrap().into_inner();
    let e = code(c.submit_job(submit_request(&long_box())).await);
    assert_eq!(e.code(), Code::ResourceExhausted);
    let e = c.get_result(proto::GetResultRequest { id: running.id.clone(), file: String::new() }).await.unwrap_err();
    assert_eq!(e.code(), Code::FailedPrecondition, "results come when it finishes");

    // a watcher of the waiting job (no events yet) that leaves is let go
    let watcher = c.watch_job(proto::WatchJobRequest { id: waiting.id.clone(), after_seq: 0 }).await.unwrap();
    assert_eq!(service.subscribers(), 1);
    drop(watcher);
    let left = std::time::Instant::now();
    while service.subscribers() > 0 {
        assert!(left.elapsed() < Duration::from_secs(2), "the stream of a gone watcher stays open");
        tokio::time::sleep(Duration::from_millis(20)).await;
    }

    // a waiting job is canceled at once (and twice is fine); cancel reaches the
    // running solver within a fraction of a second
    for _ in 0..2 {
        let job = c.cancel_job(proto::CancelJobRequest { id: waiting.id.clone() }).await.unwrap().into_inner();
        assert_eq!(job.status(), proto::JobStatus::Canceled);
    }
    let started = std::time::Instant::now();
    c.cancel_job(proto::CancelJobRequest { id: running.id.clone() }).await.unwrap();
    let done = wait_status(&mut c, &running.id, &[proto::JobStatus::Canceled]).await;
    assert!(started.elapsed() < Duration::from_secs(1), "cancel took {:?}", started.elapsed());
    assert!(done.progress.is_some_and(|p| p.events > 0 && p.fraction < 1.0));
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_token_guards_simulations_and_reflection_but_not_health() {
    let (addr, _) = start("auth", one_worker(), Some("s3cret")).await;
    let channel = Channel::from_shared(addr).unwrap().connect().await.unwrap();

    let mut anonymous = SimulationsClient::new(channel.clone());
    let e = anonymous.list_jobs(proto::ListJobsRequest::default()).await.unwrap_err();
    assert_eq!(e.code(), Code::Unauthenticated);
    let with = |token: &'static str| {
        move |mut request: tonic::Request<()>| {
            request.metadata_mut().insert("authorization", format!("Bearer {token}").parse().unwrap());
            Ok(request)
        }
    };
    let mut wrong = SimulationsClient::with_interceptor(channel.clone(), with("wrong"));
    assert_eq!(wrong.list_jobs(proto::ListJobsRequest::default()).await.unwrap_err().code(), Code::Unauthenticated);
    let mut right = SimulationsClient::with_interceptor(channel.clone(), with("s3cret"));
    assert!(right.list_jobs(proto::ListJobsRequest::default()).await.unwrap().into_inner().jobs.is_empty());

    use tonic_health::pb::{health_check_response::ServingStatus, health_client::HealthClient, HealthCheckRequest};
    let mut health = HealthClient::new(channel.clone());
    for service in ["", "granflow.v1.Simulations"] {
        let r = health.check(HealthCheckRequest { service: service.into() }).await.unwrap().into_inner();
        assert_eq!(r.status(), ServingStatus::Serving, "{service:?}");
    }

    use tonic_reflection::pb::v1::{
        server_reflection_client::ServerReflectionClient, server_reflection_request::MessageRequest,
        server_reflection_response::MessageResponse, ServerReflectionRequest,
    };
    let request = || ServerReflectionRequest {
        host: String::new(),
        message_request: Some(MessageRequest::ListServices(String::new())),
    };
    // reflection lists the services: only with the token
    let mut anonymous = ServerReflectionClient::new(channel.clone());
    let refused = anonymous.server_reflection_info(tokio_stream::iter([request()])).await.unwrap_err();
    assert_eq!(refused.code(), Code::Unauthenticated);
    let mut reflection = ServerReflectionClient::with_interceptor(channel.clone(), with("s3cret"));
    let mut responses = reflection.server_reflection_info(tokio_stream::iter([request()])).await.unwrap().into_inner();
    let Some(MessageResponse::ListServicesResponse(list)) = responses.next().await.unwrap().unwrap().message_response
    else {
        panic!("no service list")
    };
    let names: Vec<String> = list.service.into_iter().map(|s| s.name).collect();
    assert!(
        names.contains(&"granflow.v1.Simulations".to_string()) && names.contains(&"grpc.health.v1.Health".to_string()),
        "{names:?}"
    );
    // and v1alpha, which older clients (grpcurl builds among them) ask for
    use tonic_reflection::pb::v1alpha as alpha;
    let request = alpha::ServerReflectionRequest {
        host: String::new(),
        message_request: Some(alpha::server_reflection_request::MessageRequest::ListServices(String::new())),
    };
    let mut old = alpha::server_reflection_client::ServerReflectionClient::with_interceptor(channel, with("s3cret"));
    let mut responses = old.server_reflection_info(tokio_stream::iter([request])).await.unwrap().into_inner();
    let answer = responses.next().await.unwrap().unwrap().message_response;
    let Some(alpha::server_reflection_response::MessageResponse::ListServicesResponse(list)) = answer else {
        panic!("no service list over v1alpha")
    };
    assert!(list.service.iter().any(|s| s.name == "granflow.v1.Simulations"));
}

/// The server as a library (`service::server::serve`): both doors on ports the
/// system picks answer, and completing the shutdown future ends it cleanly.
#[tokio::test]
async fn the_library_server_serves_both_doors_and_stops_on_shutdown() {
    use granflow::service::server::{serve, Listeners};
    use tonic_health::pb::{health_check_response::ServingStatus, health_client::HealthClient, HealthCheckRequest};
    let data = std::env::temp_dir().join(format!("granflow-grpc-{}-library", std::process::id()));
    let _ = std::fs::remove_dir_all(&data);
    let service = Service::start(&data, one_worker()).expect("store opens");
    let http = tokio::net::TcpListener::bind("127.0.0.1:0").await.unwrap();
    let grpc = tokio::net::TcpListener::bind("127.0.0.1:0").await.unwrap();
    let (http_addr, grpc_addr) = (http.local_addr().unwrap(), grpc.local_addr().unwrap());
    let (stop, stopped) = tokio::sync::oneshot::channel::<()>();
    let server = tokio::spawn(serve(Listeners { http, grpc, limits: Default::default() }, service, None, async {
        let _ = stopped.await;
    }));
    let health = reqwest::get(format!("http://{http_addr}/healthz")).await.unwrap();
    assert_eq!(health.status(), 200);
    let channel = Channel::from_shared(format!("http://{grpc_addr}")).unwrap().connect().await.unwrap();
    let status = HealthClient::new(channel.clone())
        .check(HealthCheckRequest { service: String::new() })
        .await
        .unwrap()
        .into_inner()
        .status();
    assert_eq!(status, ServingStatus::Serving);
    let mut simulations = SimulationsClient::new(channel);
    assert!(simulations.list_jobs(proto::ListJobsRequest::default()).await.unwrap().into_inner().jobs.is_empty());
    stop.send(()).unwrap();
    let ended = tokio::time::timeout(Duration::from_secs(20), server).await.expect("the server stops");
    ended.expect("the server task ends").expect("the server ends without error");
    let _ = std::fs::remove_dir_all(&data);
}

/// A watch from past the end of a finished job's events ends at once with `Done`
/// (it hung before), a sequence number beyond SQLite's integers replays nothing
/// (it replayed every event), and a status filter that names no status is refused
/// (it was ignored).
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn watching_past_the_end_ends_and_bad_filters_are_refused() {
    let (addr, _service) = start("past-end", one_worker(), None).await;
    let mut c = client(&addr).await;
    let id = c.submit_job(submit_request(&couette(0.5))).await.unwrap().into_inner().id;
    wait_status(&mut c, &id, &[proto::JobStatus::Succeeded]).await;
    let all = watch(&mut c, &id, 0, usize::MAX).await;
    let last = all.last().unwrap().seq;
    for after in [last, last + 10, 1 << 63, u64::MAX] {
        let events = tokio::time::timeout(Duration::from_secs(10), watch(&mut c, &id, after, usize::MAX))
            .await
            .unwrap_or_else(|_| panic!("a watch after {after} hangs"));
        assert_eq!(events.len(), 1, "after {after}: {events:?}");
        assert!(matches!(events[0].payload, Some(Payload::Done(_))), "after {after}: {events:?}");
    }
    let bad = proto::ListJobsRequest { statuses: vec![99], ..Default::default() };
    assert_eq!(c.list_jobs(bad).await.unwrap_err().code(), Code::InvalidArgument);
    // HTTP's 1 MiB body limit holds for gRPC requests too
    let name = "x".repeat(3 << 20);
    let big = proto::SubmitJobRequest { spec_json: format!(r#"{{"name": "{name}"}}"#), idempotency_key: String::new() };
    let code = c.submit_job(big).await.unwrap_err().code();
    assert!(matches!(code, Code::ResourceExhausted | Code::OutOfRange), "{code:?}");
}

/// Slow and half-open clients (slow-loris): a connection that does not finish its
/// headers within the timeout is closed, one over the connection limit is closed at
/// once, and the server answers again as soon as they are gone.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn half_open_connections_are_closed_and_the_server_stays_healthy() {
    use tokio::io::AsyncWriteExt;
    let data = common::server::data_dir("grpc", "loris");
    let limits = ConnectionLimits {
        max_connections: 64,
        header_timeout: Duration::from_millis(500),
        ..ConnectionLimits::default()
    };
    let (addr, grpc_addr) = addresses(&common::server::start_limited(&data, one_worker(), None, limits).await);
    let mut loris = Vec::new();
    for _ in 0..100 {
        let mut c = tokio::net::TcpStream::connect(addr).await.unwrap();
        c.write_all(b"GET /healthz HTTP/1.1\r\nHost: x\r\n").await.unwrap();
        loris.push(c);
    }
    // every one is closed by the server: over the limit at once, the rest at the timeout
    for c in loris.iter_mut() {
        assert!(closed_within(c, Duration::from_secs(10)).await, "a half-open connection stayed open");
    }
    let health = reqwest::get(format!("http://{addr}/healthz")).await.unwrap();
    assert_eq!(health.status(), 200);
    // the gRPC door: silent connections and a preface sent in part are closed the
    // same way, and a client is served after them
    let mut silent = Vec::new();
    for k in 0..100 {
        let mut c = tokio::net::TcpStream::connect(grpc_addr).await.unwrap();
        if k % 2 == 0 {
            c.write_all(b"PRI * HTTP/2.0\r\n").await.unwrap();
        }
        silent.push(c);
    }
    for c in silent.iter_mut() {
        assert!(closed_within(c, Duration::from_secs(10)).await, "a half-open gRPC connection stayed open");
    }
    use tonic_health::pb::{health_check_response::ServingStatus, health_client::HealthClient, HealthCheckRequest};
    let channel = Channel::from_shared(format!("http://{grpc_addr}")).unwrap().connect().await.unwrap();
    let answer = HealthClient::new(channel).check(HealthCheckRequest { service: String::new() }).await.unwrap();
    assert_eq!(answer.into_inner().status(), ServingStatus::Serving);
    let _ = std::fs::remove_dir_all(&data);
}

/// Idle peers holding every place of both doors do not shut out a health check: a
/// connection beyond the limit gets a place in the reserve, for one short exchange,
/// and one that idles there is closed at the reserve's timeout.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_reserve_lets_health_checks_in_past_idle_connections() {
    let data = common::server::data_dir("grpc", "reserve");
    let limits = ConnectionLimits {
        max_connections: 16,
        header_timeout: Duration::from_secs(30),
        reserve: 4,
        reserve_timeout: Duration::from_millis(300),
    };
    let (addr, grpc_addr) = addresses(&common::server::start_limited(&data, one_worker(), None, limits).await);
    // idle peers take the 16 places and the 4 of the reserve on both doors
    let mut idle = Vec::new();
    for door in [addr, grpc_addr] {
        for _ in 0..20 {
            idle.push(tokio::net::TcpStream::connect(door).await.unwrap());
        }
    }
    // the reserve's idlers are closed at its timeout, the pool's are not
    let closed = closed_count(&mut idle, Duration::from_secs(2)).await;
    assert_eq!(closed, 8, "{closed} of 40 idle connections closed within 2 s");
    let started = std::time::Instant::now();
    let health = reqwest::get(format!("http://{addr}/healthz")).await.unwrap();
    assert_eq!(health.status(), 200);
    // a reserve place serves one request
    assert_eq!(health.headers().get("connection").map(|v| v.to_str().unwrap()), Some("close"));
    use tonic_health::pb::{health_check_response::ServingStatus, health_client::HealthClient, HealthCheckRequest};
    let channel = Channel::from_shared(format!("http://{grpc_addr}")).unwrap().connect().await.unwrap();
    let answer = HealthClient::new(channel).check(HealthCheckRequest { service: String::new() }).await.unwrap();
    assert_eq!(answer.into_inner().status(), ServingStatus::Serving);
    assert!(started.elapsed() < Duration::from_secs(2), "health took {:?}", started.elapsed());
    drop(idle);
    let _ = std::fs::remove_dir_all(&data);
}

/// How many of `cs` the server closes within `limit`.
async fn closed_count(cs: &mut [tokio::net::TcpStream], limit: Duration) -> usize {
    let mut closed = 0;
    let deadline = tokio::time::Instant::now() + limit;
    for c in cs.iter_mut() {
        let left = deadline.saturating_duration_since(tokio::time::Instant::now());
        if closed_within(c, left.max(Duration::from_millis(1))).await {
            closed += 1;
        }
    }
    closed
}

/// The socket addresses of both doors, for raw TCP connections.
fn addresses(server: &common::server::TestServer) -> (std::net::SocketAddr, std::net::SocketAddr) {
    let addr = |url: &str| url.trim_start_matches("http://").parse().unwrap();
    (addr(&server.http), addr(&server.grpc))
}

/// Whether the server closes `c` within `limit` (reading what it sends until then).
async fn closed_within(c: &mut tokio::net::TcpStream, limit: Duration) -> bool {
    use tokio::io::AsyncReadExt;
    let mut buf = [0u8; 512];
    let read_to_end = async {
        loop {
            match c.read(&mut buf).await {
                Ok(0) | Err(_) => break,
                Ok(_) => continue,
            }
        }
    };
    tokio::time::timeout(limit, read_to_end).await.is_ok()
}

/// A ListJobs page stays under a default client's 4 MiB: with specs near the 1 MiB
/// request limit it ends early with `next`, and following `next` lists every job once.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn list_pages_stay_under_four_mebibytes() {
    let (addr, _service) = start("pages", one_worker(), None).await;
    let mut c = client(&addr).await;
    let mut spec = long_box();
    spec["name"] = json!("n".repeat(900_000));
    let mut ids = Vec::new();
    for _ in 0..6 {
        ids.push(c.submit_job(submit_request(&spec)).await.unwrap().into_inner().id);
    }
    let (mut listed, mut after, mut pages) = (Vec::new(), String::new(), 0);
    loop {
        let page = c.list_jobs(proto::ListJobsRequest { after: after.clone(), ..Default::default() }).await.unwrap();
        let page = page.into_inner();
        pages += 1;
        assert!(prost::Message::encoded_len(&page) < 4 << 20);
        listed.extend(page.jobs.iter().map(|j| j.id.clone()));
        if page.next.is_empty() {
            break;
        }
        after = page.next;
    }
    // newest first
    ids.reverse();
    assert_eq!(listed, ids);
    assert!(pages >= 2, "{pages} page");
    for id in ids {
        c.cancel_job(proto::CancelJobRequest { id }).await.unwrap();
    }
}

/// A message whose field 1 is a number where `SubmitJobRequest` has a string.
#[derive(Clone, PartialEq, prost::Message)]
struct NotASubmitRequest {
    #[prost(uint64, tag = "1")]
    spec_json: u64,
}

/// A request that does not decode as its message is the client's error:
/// INVALID_ARGUMENT naming the decode error, not INTERNAL.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_request_that_does_not_decode_is_an_invalid_argument() {
    let (addr, _service) = start("garbage", one_worker(), None).await;
    let channel = Channel::from_shared(addr).unwrap().connect().await.unwrap();
    let mut grpc = tonic::client::Grpc::new(channel);
    grpc.ready().await.unwrap();
    let path = tonic::codegen::http::uri::PathAndQuery::from_static("/granflow.v1.Simulations/SubmitJob");
    let codec = tonic_prost::ProstCodec::<NotASubmitRequest, proto::Job>::default();
    let request = tonic::Request::new(NotASubmitRequest { spec_json: 7 });
    let e = grpc.unary(request, path, codec).await.unwrap_err();
    assert_eq!(e.code(), Code::InvalidArgument, "{e:?}");
    assert!(e.message().contains("does not decode"), "{e:?}");
}

/// A sweep over gRPC: submitted, watched to its end (the fraction never goes back,
/// the last message is finished with every point succeeded), tabulated with the
/// point's values; a sweep with a bad point is refused whole, the point named.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_sweep_is_submitted_watched_and_tabulated() {
    let (addr, _service) = start("sweep", Config { workers: 2, ..Config::default() }, None).await;
    let mut c = client(&addr).await;
    let body = json!({"base": couette(1.0), "axes": {"scene.shear_rate": [5.0, 10.0], "run.seed": {"count": 2}}});
    let sweep = c.submit_sweep(proto::SubmitSweepRequest { sweep_json: body.to_string() }).await.unwrap().into_inner();
    assert_eq!((sweep.points, sweep.queued + sweep.running), (4, 4));
    let axes: Value = serde_json::from_str(&sweep.axes_json).unwrap();
    assert_eq!(axes["scene.shear_rate"], json!([5.0, 10.0]));

    let mut stream = c.watch_sweep(proto::GetSweepRequest { id: sweep.id.clone() }).await.unwrap().into_inner();
    let mut seen = Vec::new();
    while let Some(message) = tokio::time::timeout(Duration::from_secs(60), stream.next()).await.expect("in 60 s") {
        seen.push(message.unwrap());
    }
    assert!(seen.windows(2).all(|w| w[1].fraction >= w[0].fraction - 1e-12), "fractions went back");
    let last = seen.last().unwrap();
    assert!(last.finished && last.succeeded == 4 && last.fraction == 1.0, "{last:?}");

    let request = proto::GetSweepTableRequest { id: sweep.id.clone(), columns: vec!["scene.shear_rate".into()] };
    let table = c.get_sweep_table(request).await.unwrap().into_inner();
    assert_eq!(table.columns, ["point", "job", "status", "run.seed", "scene.shear_rate", "scene.shear_rate"]);
    assert_eq!(table.rows_json.len(), 4);
    for row in &table.rows_json {
        let row: Value = serde_json::from_str(row).unwrap();
        assert_eq!(row[4], row[5], "the point ran at its own shear rate: {row}");
    }
    assert_eq!(table.csv.lines().count(), 5);

    let bad = json!({"base": couette(1.0), "axes": {"scene.solid_fraction": [0.4, 0.95]}});
    let refused = c.submit_sweep(proto::SubmitSweepRequest { sweep_json: bad.to_string() }).await.unwrap_err();
    assert_eq!(refused.code(), Code::InvalidArgument);
    assert!(refused.message().contains("points[1].scene.solid_fraction"), "{}", refused.message());
    let missing = c.get_sweep(proto::GetSweepRequest { id: "sweep-nope".into() }).await.unwrap_err();
    assert_eq!(missing.code(), Code::NotFound);

    // what a request names is bounded: a path of 8000 segments overflowed the stack
    // and aborted the server; 300,000 columns aborted it on allocation
    let deep = ["a"; 8000].join(".");
    let body = json!({"base": couette(1.0), "axes": { deep: [1] }});
    let refused = c.submit_sweep(proto::SubmitSweepRequest { sweep_json: body.to_string() }).await.unwrap_err();
    assert_eq!(refused.code(), Code::InvalidArgument);
    assert!(refused.message().contains("at most 128 bytes"), "{}", refused.message());
    let wide = proto::GetSweepTableRequest { id: sweep.id.clone(), columns: vec!["a".into(); 300_000] };
    let refused = c.get_sweep_table(wide).await.unwrap_err();
    assert_eq!(refused.code(), Code::InvalidArgument);
    assert!(refused.message().contains("at most 64 columns"), "{}", refused.message());
    // and the server is still there
    c.get_sweep(proto::GetSweepRequest { id: sweep.id.clone() }).await.unwrap();
}
