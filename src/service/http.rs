//! HTTP API (axum): thin handlers over `Service`.

use std::sync::Arc;

use axum::body::Bytes;
use axum::extract::{DefaultBodyLimit, Path, Query, State};
use axum::http::{header, HeaderMap, HeaderValue, StatusCode};
use axum::response::sse::{Event, KeepAlive, Sse};
use axum::response::{IntoResponse, Response};
use axum::routing::{get, post};
use axum::{Json, Router};
use serde::Deserialize;
use serde_json::json;
use std::convert::Infallible;
use tokio_stream::StreamExt;

use super::{bearer_matches, blocking, content_type, ErrorCode, Service, ServiceError};
use crate::spec::FieldError;
use crate::store::jobs::JobStatus;

impl IntoResponse for ServiceError {
    fn into_response(self) -> Response {
        let code = self.code();
        tracing::info!(code = code.as_str(), status = code.http_status().as_u16(), message = %self, "refused");
        let mut body = json!({"error": code.as_str(), "message": self.to_string()});
        match self {
            ServiceError::Malformed(e) => body["path"] = json!(e.path),
            ServiceError::Invalid(errors) => body["errors"] = json!(errors),
            _ => {}
        }
        let mut r = (code.http_status(), Json(body)).into_response();
        if code == ErrorCode::QueueFull {
            r.headers_mut().insert(header::RETRY_AFTER, HeaderValue::from_static("5"));
        }
        r
    }
}

type Shared = State<Arc<Service>>;

/// The OpenAPI 3.1 document of these routes, served at `/v1/openapi.json`.
pub const OPENAPI: &str = include_str!("openapi.json");

/// Who may call the HTTP door.
#[derive(Clone, Debug, Default)]
pub struct Access {
    /// every route but `/healthz` and the dashboard page (which holds no data) wants
    /// `Authorization: Bearer <token>`
    pub token: Option<String>,
    /// the door listens on loopback: a `Host` that names another machine is a page
    /// that rebound its name to this one (DNS rebinding), refused on every route
    pub loopback: bool,
}

/// Refuses what a page of another origin could make a browser send: on a loopback
/// door a `Host` that is not a loopback name, and on any door a request that changes
/// something (not GET, HEAD or OPTIONS) whose `Origin` is not the door's own.
/// Browsers send `Origin` with every such request from another page, forms and
/// `no-cors` fetches too; curl, scripts and the gRPC door send none.
fn cross_origin(headers: &HeaderMap, method: &axum::http::Method, loopback: bool) -> Option<&'static str> {
    let host = headers.get(header::HOST).and_then(|v| v.to_str().ok()).unwrap_or("");
    if loopback && !host.is_empty() && !is_loopback_host(host) {
        return Some("this server listens on loopback: a Host that names another machine is refused (DNS rebinding)");
    }
    let changes = !matches!(*method, axum::http::Method::GET | axum::http::Method::HEAD | axum::http::Method::OPTIONS);
    let origin = headers.get(header::ORIGIN).map(|v| v.to_str().unwrap_or("null"));
    match origin {
        Some(origin) if changes => {
            let authority = origin.strip_prefix("http://").or_else(|| origin.strip_prefix("https://"));
            (authority != Some(host)).then_some("a request from a page of another origin is refused")
        }
        _ => None,
    }
}

/// `localhost`, `127.x.y.z` or `[::1]`, with or without a port.
fn is_loopback_host(host: &str) -> bool {
    let name = match host.strip_prefix('[') {
        Some(rest) => rest.split(']').next().unwrap_or(""),
        None => {
            host.rsplit_once(':').map_or(host, |(name, port)| if port.parse::<u16>().is_ok() { name } else { host })
        }
    };
    name.eq_ignore_ascii_case("localhost")
        || name.to_ascii_lowercase().ends_with(".localhost")
        || name.parse::<std::net::IpAddr>().is_ok_and(|ip| ip.is_loopback())
}

/// The routes of DESIGN.md section 7, guarded by `access`.
pub fn router(service: Arc<Service>, access: Access) -> Router {
    let Access { token, loopback } = access;
    let token: Arc<Option<String>> = Arc::new(token);
    let api = Router::new()
        .route("/metrics", get(metrics))
        .route("/v1/openapi.json", get(|| async { ([(header::CONTENT_TYPE, "application/json")], OPENAPI) }))
        .route("/v1/jobs", post(submit).get(list))
        .route("/v1/jobs:validate", post(validate))
        .route("/v1/jobs/{id}", get(status).delete(remove))
        .route("/v1/jobs/{id}/cancel", post(cancel))
        .route("/v1/jobs/{id}/events", get(events))
        .route("/v1/jobs/{id}/results", get(summary))
        .route("/v1/jobs/{id}/results/{file}", get(result_file))
        .route("/v1/jobs/{id}/files", get(result_files))
        .route("/v1/sweeps", post(submit_sweep).get(list_sweeps))
        .route("/v1/sweeps/{id}", get(sweep_status).delete(remove_sweep))
        .route("/v1/sweeps/{id}/cancel", post(cancel_sweep))
        .route("/v1/sweeps/{id}/table", get(sweep_table))
        .route("/v1/sweeps/{id}/events", get(sweep_events))
        .route("/v1/studies", get(list_studies))
        .route("/v1/studies/{name}", get(study_status))
        .layer(DefaultBodyLimit::max(crate::bounds::MAX_REQUEST_BYTES))
        .layer(axum::middleware::from_fn(move |request: axum::extract::Request, next: axum::middleware::Next| {
            let token = token.clone();
            async move {
                if let Some(expected) = token.as_deref() {
                    let given = request.headers().get(header::AUTHORIZATION).and_then(|v| v.to_str().ok());
                    if !bearer_matches(given, expected) {
                        let code = ErrorCode::Unauthorized;
                        let body = Json(json!({"error": code.as_str(), "message": "a bearer token is required"}));
                        let challenge = [(header::WWW_AUTHENTICATE, "Bearer realm=\"granflow\"")];
                        return (code.http_status(), challenge, body).into_response();
                    }
                }
                next.run(request).await
            }
        }))
        .with_state(service);
    Router::new()
        .route("/healthz", get(|| async { "ok" }))
        .merge(super::dashboard::router())
        .merge(api)
        .layer(axum::middleware::from_fn(json_errors))
        .layer(axum::middleware::from_fn(
            move |request: axum::extract::Request, next: axum::middleware::Next| async move {
                if let Some(reason) = cross_origin(request.headers(), request.method(), loopback) {
                    let code = ErrorCode::Forbidden;
                    tracing::info!(code = code.as_str(), reason, "refused");
                    return (code.http_status(), Json(json!({"error": code.as_str(), "message": reason})))
                        .into_response();
                }
                next.run(request).await
            },
        ))
}

/// The answers axum makes itself (a body over the limit, a query string that does
/// not parse, a path no route has) in the JSON of every other error.
async fn json_errors(request: axum::extract::Request, next: axum::middleware::Next) -> Response {
    let response = next.run(request).await;
    let status = response.status();
    let plain = response.headers().get(header::CONTENT_TYPE).map_or(true, |v| v.as_bytes().starts_with(b"text/plain"));
    let code = match status {
        StatusCode::PAYLOAD_TOO_LARGE => ErrorCode::TooLarge,
        StatusCode::BAD_REQUEST | StatusCode::UNPROCESSABLE_ENTITY => ErrorCode::Malformed,
        StatusCode::NOT_FOUND => ErrorCode::NotFound,
        _ => return response,
    };
    if !plain {
        return response;
    }
    let bytes = axum::body::to_bytes(response.into_body(), 64 << 10).await.unwrap_or_default();
    let said = String::from_utf8_lossy(&bytes).trim().to_string();
    let message = match code {
        ErrorCode::TooLarge => format!("the body is over {} bytes", crate::bounds::MAX_REQUEST_BYTES),
        ErrorCode::NotFound if said.is_empty() => "no such route".to_string(),
        _ => said.clone(),
    };
    let mut body = json!({"error": code.as_str(), "message": message});
    if code == ErrorCode::Malformed {
        body["path"] = json!(if said.contains("query string") { "query" } else { "request" });
    }
    (status, Json(body)).into_response()
}

/// A request body as text: UTF-8, as JSON must be (a byte that is not is refused,
/// never stored as U+FFFD).
fn text(body: &Bytes) -> Result<String, ServiceError> {
    String::from_utf8(body.to_vec()).map_err(|e| {
        let at = e.utf8_error().valid_up_to();
        ServiceError::Malformed(crate::spec::ParseError {
            path: "body".into(),
            message: format!("not UTF-8: the byte at offset {at} starts no character"),
        })
    })
}

async fn submit(State(s): Shared, headers: HeaderMap, body: Bytes) -> Result<Response, ServiceError> {
    let text = text(&body)?;
    let key = headers.get("idempotency-key").and_then(|v| v.to_str().ok()).map(str::to_owned);
    let record = blocking(move || s.submit(&text, key.as_deref())).await?;
    Ok(accepted(format!("/v1/jobs/{}", record.id), record))
}

/// 202 with the new resource and its `Location`.
fn accepted(location: String, body: impl serde::Serialize) -> Response {
    let mut r = (StatusCode::ACCEPTED, Json(body)).into_response();
    if let Ok(v) = HeaderValue::from_str(&location) {
        r.headers_mut().insert(header::LOCATION, v);
    }
    r
}

/// A page of a list, newest first: `{results, limit, next}`, `next` the `after` of
/// the page after (null on the last).
fn page<T: serde::Serialize>(results: Vec<T>, limit: usize, id: impl Fn(&T) -> &str) -> Response {
    let next = (results.len() == limit).then(|| results.last().map(|r| id(r).to_owned())).flatten();
    Json(json!({"results": results, "limit": limit, "next": next})).into_response()
}

async fn validate(State(s): Shared, body: Bytes) -> Result<Response, ServiceError> {
    let text = text(&body)?;
    Ok(Json(blocking(move || s.validate(&text)).await?).into_response())
}

/// A list's query; another parameter is refused with the allowed ones named (an old
/// client's `from`, say, would otherwise get the first page again and again).
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct ListQuery {
    status: Option<String>,
    limit: Option<usize>,
    /// the last id of the page before: the page holds older ones
    after: Option<String>,
}

async fn list(State(s): Shared, Query(q): Query<ListQuery>) -> Result<Response, ServiceError> {
    let names = q.status.as_deref().unwrap_or("").split(',').filter(|n| !n.is_empty());
    let statuses =
        names.map(|n| JobStatus::parse(n).ok_or(n)).collect::<Result<Vec<JobStatus>, &str>>().map_err(|n| {
            let allowed = "a comma-separated list of waiting, queued, running, succeeded, failed, canceled".into();
            ServiceError::Invalid(vec![FieldError { path: "status".into(), value: json!(n), allowed }])
        })?;
    let limit = q.limit.unwrap_or(50).clamp(1, 1000);
    let after = q.after.clone();
    let results = blocking(move || s.list(&statuses, limit, after.as_deref())).await?;
    Ok(page(results, limit, |r| &r.id))
}

async fn status(State(s): Shared, Path(id): Path<String>) -> Result<Response, ServiceError> {
    Ok(Json(blocking(move || s.get(&id)).await?).into_response())
}

async fn cancel(State(s): Shared, Path(id): Path<String>) -> Result<Response, ServiceError> {
    Ok((StatusCode::ACCEPTED, Json(blocking(move || s.cancel(&id)).await?)).into_response())
}

async fn remove(State(s): Shared, Path(id): Path<String>) -> Result<Response, ServiceError> {
    blocking(move || s.delete(&id)).await?;
    Ok(StatusCode::NO_CONTENT.into_response())
}

#[derive(Deserialize)]
struct EventsQuery {
    after: Option<u64>,
}

/// Server-sent events: everything after `Last-Event-ID` (or `?after=`) replayed from
/// the store, then new events as the job stores them, until `done`.
async fn events(
    State(s): Shared,
    Path(id): Path<String>,
    Query(q): Query<EventsQuery>,
    headers: HeaderMap,
) -> Result<Response, ServiceError> {
    let resume = headers.get("last-event-id").and_then(|v| v.to_str().ok()).and_then(|v| v.parse().ok());
    let stream = s.watch(&id, resume.or(q.after).unwrap_or(0)).await?;
    let events = stream.map(|e| Ok::<_, Infallible>(Event::default().id(e.seq.to_string()).event(e.kind).data(e.data)));
    Ok(Sse::new(events).keep_alive(KeepAlive::default()).into_response())
}

async fn metrics(State(s): Shared) -> Result<Response, ServiceError> {
    let text = blocking(move || s.metrics()).await?;
    Ok(([(header::CONTENT_TYPE, "text/plain; version=0.0.4")], text).into_response())
}

async fn summary(State(s): Shared, Path(id): Path<String>) -> Result<Response, ServiceError> {
    let bytes = blocking(move || s.result_file(&id, None)).await?;
    Ok(([(header::CONTENT_TYPE, "application/json")], bytes).into_response())
}

async fn result_file(State(s): Shared, Path((id, file)): Path<(String, String)>) -> Result<Response, ServiceError> {
    let kind = content_type(&file);
    let bytes = blocking(move || s.result_file(&id, Some(&file))).await?;
    let mut headers = HeaderMap::new();
    headers.insert(header::CONTENT_TYPE, HeaderValue::from_static(kind));
    Ok((headers, bytes).into_response())
}

/// The result files of a finished job, each with its size, kind and media type.
async fn result_files(State(s): Shared, Path(id): Path<String>) -> Result<Response, ServiceError> {
    let files = blocking(move || s.result_files(&id)).await?;
    Ok(Json(json!({"files": files})).into_response())
}

async fn submit_sweep(State(s): Shared, body: Bytes) -> Result<Response, ServiceError> {
    let text = text(&body)?;
    let record = blocking(move || s.submit_sweep(&text)).await?;
    Ok(accepted(format!("/v1/sweeps/{}", record.id), record))
}

/// A page of sweeps, as the jobs' list.
async fn list_sweeps(State(s): Shared, Query(q): Query<ListQuery>) -> Result<Response, ServiceError> {
    let limit = q.limit.unwrap_or(50).clamp(1, 1000);
    let after = q.after.clone();
    let results = blocking(move || s.list_sweeps(limit, after.as_deref())).await?;
    Ok(page(results, limit, |r| &r.id))
}

async fn sweep_status(State(s): Shared, Path(id): Path<String>) -> Result<Response, ServiceError> {
    Ok(Json(blocking(move || s.get_sweep(&id)).await?).into_response())
}

async fn cancel_sweep(State(s): Shared, Path(id): Path<String>) -> Result<Response, ServiceError> {
    Ok((StatusCode::ACCEPTED, Json(blocking(move || s.cancel_sweep(&id)).await?)).into_response())
}

async fn remove_sweep(State(s): Shared, Path(id): Path<String>) -> Result<Response, ServiceError> {
    blocking(move || s.delete_sweep(&id)).await?;
    Ok(StatusCode::NO_CONTENT.into_response())
}

/// Every study with a job here (a study submitted with `granflow study --store`).
async fn list_studies(State(s): Shared) -> Result<Response, ServiceError> {
    Ok(Json(json!({"results": blocking(move || s.list_studies()).await?})).into_response())
}

/// A study's cases by status, and each case's latest job.
async fn study_status(State(s): Shared, Path(name): Path<String>) -> Result<Response, ServiceError> {
    Ok(Json(blocking(move || s.get_study(&name)).await?).into_response())
}

#[derive(Deserialize)]
struct TableQuery {
    /// summary fields by path, comma-separated
    columns: Option<String>,
    /// `json` (default) or `csv`
    format: Option<String>,
}

/// One row per point; CSV with `?format=csv` or `Accept: text/csv`.
async fn sweep_table(
    State(s): Shared,
    Path(id): Path<String>,
    Query(q): Query<TableQuery>,
    headers: HeaderMap,
) -> Result<Response, ServiceError> {
    let accepts_csv = headers.get(header::ACCEPT).and_then(|v| v.to_str().ok()).is_some_and(|v| v.contains("text/csv"));
    let csv = match q.format.as_deref() {
        None => accepts_csv,
        Some("csv") => true,
        Some("json") => false,
        Some(other) => {
            let allowed = "json or csv".into();
            return Err(ServiceError::Invalid(vec![FieldError {
                path: "format".into(),
                value: json!(other),
                allowed,
            }]));
        }
    };
    let columns = crate::sweep::columns(q.columns.as_deref()).map_err(|e| ServiceError::Invalid(vec![e]))?;
    let table = blocking(move || s.sweep_table(&id, &columns)).await?;
    Ok(if csv {
        ([(header::CONTENT_TYPE, "text/csv")], table.csv()).into_response()
    } else {
        Json(table).into_response()
    })
}

/// Server-sent events: the sweep's status now and at each change, until it finishes.
async fn sweep_events(State(s): Shared, Path(id): Path<String>) -> Result<Response, ServiceError> {
    let stream = s.watch_sweep(&id).await?;
    let events = stream.map(|r| {
        let data = serde_json::to_string(&r).unwrap_or_default();
        Ok::<_, Infallible>(Event::default().event("sweep").data(data))
    });
    Ok(Sse::new(events).keep_alive(KeepAlive::default()).into_response())
}
