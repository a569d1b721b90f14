//! The real server for the integration tests: `service::server::serve` with both
//! doors, its connection limits and its shutdown, on ports the system picks, over a
//! fresh data directory.

use std::path::{Path, PathBuf};
use std::sync::Arc;

use granflow::service::server::{serve, ConnectionLimits, Listeners};
use granflow::service::{Config, Service};

pub struct TestServer {
    /// `http://127.0.0.1:<port>`
    pub http: String,
    /// `http://127.0.0.1:<port>`, for a tonic client
    pub grpc: String,
    pub service: Arc<Service>,
}

/// A data directory of this test process, emptied: `granflow-<suite>-<pid>-<name>`.
pub fn data_dir(suite: &str, name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("granflow-{suite}-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    dir
}

/// Serves a service over `data` (its store opened, or reopened) on loopback.
pub async fn start(data: &Path, config: Config, token: Option<&str>) -> TestServer {
    start_limited(data, config, token, ConnectionLimits::default()).await
}

/// `start` with connection limits of the test's own.
pub async fn start_limited(data: &Path, config: Config, token: Option<&str>, limits: ConnectionLimits) -> TestServer {
    let service: Arc<Service> = Service::start(data, config).expect("store opens");
    serve_limited(service, token, limits).await
}

/// Serves a service already started (one service may be served twice, e.g. with
/// and without a token).
pub async fn serve_service(service: Arc<Service>, token: Option<&str>) -> TestServer {
    serve_limited(service, token, ConnectionLimits::default()).await
}

async fn serve_limited(service: Arc<Service>, token: Option<&str>, limits: ConnectionLimits) -> TestServer {
    let http = tokio::net::TcpListener::bind("127.0.0.1:0").await.unwrap();
    let grpc = tokio::net::TcpListener::bind("127.0.0.1:0").await.unwrap();
    let (http_addr, grpc_addr) = (http.local_addr().unwrap(), grpc.local_addr().unwrap());
    let listeners = Listeners { http, grpc, limits };
    tokio::spawn(serve(listeners, service.clone(), token.map(str::to_owned), std::future::pending()));
    TestServer { http: format!("http://{http_addr}"), grpc: format!("http://{grpc_addr}"), service }
}
