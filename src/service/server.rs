//! Both doors of one service on listeners the caller bound (port 0 included), until
//! a shutdown future completes: then the service stops its solvers and streams
//! (interrupted jobs go back on the queue) and both servers finish their requests.
//! The binary only parses arguments, binds and waits for a signal.

use std::future::{Future, IntoFuture};
use std::sync::Arc;

use tokio::net::TcpListener;

use super::{grpc, http, Service, ServiceError};

/// Where the HTTP and the gRPC server listen.
pub struct Listeners {
    pub http: TcpListener,
    pub grpc: TcpListener,
}

#[derive(Debug, thiserror::Error)]
pub enum ServeError {
    #[error("cannot build the gRPC services: {0}")]
    Routes(#[from] ServiceError),
    #[error("HTTP server: {0}")]
    Http(#[from] std::io::Error),
    #[error("gRPC server: {0}")]
    Grpc(#[from] tonic::transport::Error),
}

/// Serves `service` over HTTP and gRPC until `shutdown` completes; `token` guards
/// every route but health.
pub async fn serve(
    listeners: Listeners,
    service: Arc<Service>,
    token: Option<String>,
    shutdown: impl Future<Output = ()> + Send,
) -> Result<(), ServeError> {
    let routes = grpc::routes(service.clone(), token.clone()).await?;
    let (stop, stopped) = tokio::sync::watch::channel(false);
    let until_stopped = |mut rx: tokio::sync::watch::Receiver<bool>| async move {
        let _ = rx.wait_for(|s| *s).await;
    };
    let http_server = axum::serve(listeners.http, http::router(service.clone(), token))
        .with_graceful_shutdown(until_stopped(stopped.clone()));
    let grpc_server = grpc::serve(routes, listeners.grpc, until_stopped(stopped));
    let on_shutdown = async move {
        shutdown.await;
        // the solvers stop first, so that the streams end with the jobs re-queued
        let _ = tokio::task::spawn_blocking(move || service.shutdown()).await;
        let _ = stop.send(true);
    };
    let (http_result, grpc_result, ()) = tokio::join!(http_server.into_future(), grpc_server, on_shutdown);
    http_result?;
    grpc_result?;
    Ok(())
}
