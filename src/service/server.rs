//! Both doors of one service on listeners the caller bound (port 0 included), until
//! a shutdown future completes: then the service stops its solvers and streams
//! (interrupted jobs go back on the queue) and both servers finish their requests.
//! The binary only parses arguments, binds and waits for a signal.

use std::future::Future;
use std::sync::Arc;
use std::time::Duration;

use hyper_util::rt::{TokioExecutor, TokioIo, TokioTimer};
use hyper_util::server::conn::auto::Builder;
use hyper_util::server::graceful::GracefulShutdown;
use hyper_util::service::TowerToHyperService;
use tokio::net::TcpListener;
use tokio::sync::Semaphore;

use super::{grpc, http, Service, ServiceError};

/// What clients may hold of each door (HTTP and gRPC alike).
#[derive(Clone, Copy, Debug)]
pub struct ConnectionLimits {
    /// open connections at most, per door; one over it is closed at once
    pub max_connections: usize,
    /// time a connection has to send its first request's headers (HTTP/1) or the
    /// HTTP/2 preface (gRPC)
    pub header_timeout: Duration,
    /// places beyond `max_connections`, so that a health check or a client still
    /// gets in when idle peers hold every place: a connection in the reserve has
    /// `reserve_timeout` to show its protocol and to finish, and HTTP/1 serves it
    /// one request
    pub reserve: usize,
    pub reserve_timeout: Duration,
}

impl Default for ConnectionLimits {
    fn default() -> Self {
        ConnectionLimits {
            max_connections: 512,
            header_timeout: Duration::from_secs(10),
            reserve: 32,
            reserve_timeout: Duration::from_secs(2),
        }
    }
}

/// Where the HTTP and the gRPC server listen, and the connections' limits.
pub struct Listeners {
    pub http: TcpListener,
    pub grpc: TcpListener,
    pub limits: ConnectionLimits,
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

/// Why the server may not start with the token it was given.
#[derive(Debug, thiserror::Error)]
pub enum TokenError {
    #[error("--token-file {}: {source}", .file.display())]
    Unreadable { file: std::path::PathBuf, source: std::io::Error },
    /// a blank token would silently turn authentication off
    #[error("the token (GRANFLOW_TOKEN or --token-file) is blank: give one, or none for loopback without auth")]
    Blank,
    #[error("{0}: a non-loopback address needs a token (GRANFLOW_TOKEN or --token-file)")]
    Open(std::net::SocketAddr),
}

/// The bearer token of a server listening on `addrs`: the file's, else
/// `from_env`'s (GRANFLOW_TOKEN), trimmed. None only when every address is loopback.
pub fn token(
    file: Option<&std::path::Path>,
    from_env: Option<String>,
    addrs: &[std::net::SocketAddr],
) -> Result<Option<String>, TokenError> {
    let token = match file {
        Some(f) => Some(
            std::fs::read_to_string(f).map_err(|source| TokenError::Unreadable { file: f.to_path_buf(), source })?,
        ),
        None => from_env,
    };
    let token = token.map(|t| t.trim().to_string());
    if token.as_deref() == Some("") {
        return Err(TokenError::Blank);
    }
    match addrs.iter().find(|a| !a.ip().is_loopback()) {
        Some(addr) if token.is_none() => Err(TokenError::Open(*addr)),
        _ => Ok(token),
    }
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
    let loopback = listeners.http.local_addr().is_ok_and(|a| a.ip().is_loopback());
    let router = http::router(service.clone(), http::Access { token, loopback });
    let http_server = serve_router(listeners.http, router, listeners.limits, until_stopped(stopped.clone()));
    let grpc_server = serve_router(listeners.grpc, routes.into_axum_router(), listeners.limits, until_stopped(stopped));
    let on_shutdown = async move {
        shutdown.await;
        // the solvers stop first, so that the streams end with the jobs re-queued
        let _ = tokio::task::spawn_blocking(move || service.shutdown()).await;
        let _ = stop.send(true);
    };
    tokio::join!(http_server, grpc_server, on_shutdown);
    Ok(())
}

/// One door's server: each connection must send its headers (HTTP/1) or its
/// preface (HTTP/2) within the timeout, and connections over the limit are closed as
/// they come; an HTTP/2 peer that stops answering pings is closed too. At `stopped`
/// it takes no more and waits for the open ones to finish (the streams end on
/// shutdown).
pub async fn serve_router(
    listener: TcpListener,
    router: axum::Router,
    limits: ConnectionLimits,
    stopped: impl Future<Output = ()>,
) {
    let open = Arc::new(Semaphore::new(limits.max_connections));
    let reserve = Arc::new(Semaphore::new(limits.reserve));
    let graceful = GracefulShutdown::new();
    let builder = |header_timeout: Duration, keep_alive: bool| {
        let mut builder = Builder::new(TokioExecutor::new());
        builder.http1().timer(TokioTimer::new()).header_read_timeout(header_timeout).keep_alive(keep_alive);
        builder
            .http2()
            .timer(TokioTimer::new())
            .keep_alive_interval(Some(Duration::from_secs(20)))
            .keep_alive_timeout(header_timeout);
        builder
    };
    let (pooled, reserved) = (builder(limits.header_timeout, true), builder(limits.reserve_timeout, false));
    tokio::pin!(stopped);
    loop {
        let stream = tokio::select! {
            accepted = listener.accept() => match accepted {
                Ok((stream, _)) => stream,
                // out of descriptors, say: let connections close before the next
                Err(_) => {
                    tokio::time::sleep(Duration::from_millis(10)).await;
                    continue;
                }
            },
            () = &mut stopped => break,
        };
        // a place in the pool, else in the reserve, else the connection is closed
        let (permit, builder, lifetime) = match open.clone().try_acquire_owned() {
            Ok(permit) => (permit, pooled.clone(), None),
            Err(_) => match reserve.clone().try_acquire_owned() {
                Ok(permit) => (permit, reserved.clone(), Some(limits.reserve_timeout)),
                Err(_) => continue,
            },
        };
        let (router, watcher) = (router.clone(), graceful.watcher());
        let shown_within = lifetime.unwrap_or(limits.header_timeout);
        tokio::spawn(async move {
            if !protocol_shown(&stream, shown_within).await {
                return;
            }
            let connection =
                builder.serve_connection_with_upgrades(TokioIo::new(stream), TowerToHyperService::new(router));
            let served = watcher.watch(connection.into_owned());
            match lifetime {
                Some(lifetime) => {
                    let _ = tokio::time::timeout(lifetime, served).await;
                }
                None => {
                    let _ = served.await;
                }
            }
            drop(permit);
        });
    }
    graceful.shutdown().await;
}

/// The HTTP/2 connection preface.
const PREFACE: &[u8] = b"PRI * HTTP/2.0\r\n\r\nSM\r\n\r\n";

/// Whether a new connection shows its protocol within `limit`: the whole HTTP/2
/// preface, or a first byte that cannot begin it (HTTP/1, whose headers then have
/// their own timeout). A peer that sends nothing, or a preface in pieces too slowly,
/// is dropped here instead of holding a place.
async fn protocol_shown(stream: &tokio::net::TcpStream, limit: Duration) -> bool {
    let shown = async {
        let mut buf = [0u8; PREFACE.len()];
        loop {
            let n = stream.peek(&mut buf).await.unwrap_or(0);
            if n == 0 {
                return false;
            }
            if n == PREFACE.len() || !PREFACE.starts_with(&buf[..n]) {
                return true;
            }
            // a part of the preface: peek returns at once while it is there
            tokio::time::sleep(Duration::from_millis(5)).await;
        }
    };
    tokio::time::timeout(limit, shown).await.unwrap_or(false)
}
