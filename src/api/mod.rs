//! The HTTP server: `app(state) -> Router` with the WebSocket endpoint, the
//! instructor REST API, health and metrics, and the HUD's static files.
//!
//! Every REST handler starts with an extractor that is its access check
//! ([`Instructor`], [`SessionAccess`]) and answers a type of [`types`];
//! the OpenAPI document ([`openapi()`]) is derived from both.

pub mod admission;
mod auth;
pub mod connections;
mod enrolment;
mod error;
mod openapi;
pub mod pages;
pub mod protocol;
mod reports;
pub mod settings;
pub mod types;
pub mod ws;

use std::sync::Arc;
use std::time::Duration;

use axum::extract::{State, WebSocketUpgrade};
use axum::http::{header, HeaderMap, StatusCode};
use axum::response::{IntoResponse, Response};
use axum::routing::get;
use axum::Router;
use tower::limit::ConcurrencyLimitLayer;
use tower_http::limit::RequestBodyLimitLayer;
use tower_http::services::ServeDir;
use tower_http::timeout::TimeoutLayer;
use tower_http::trace::TraceLayer;
use utoipa::OpenApi;
use utoipa_axum::router::OpenApiRouter;
use utoipa_axum::routes;

pub use auth::{Caller, Instructor, SessionAccess};
pub use error::{ApiError, ErrorBody, ErrorCode};

use crate::live::{Hub, LATENESS_BOUNDS_MS};
use crate::storage::{Storage, Writer};

/// Shared state of every handler.
#[derive(Clone)]
pub struct AppState {
    /// Stored sessions.
    pub storage: Storage,
    /// The batching writer.
    pub writer: Writer,
    /// Live sessions.
    pub hub: Hub,
    /// Bearer token of instructors.
    pub instructor_token: Arc<String>,
    /// Folder of the HUD's static files.
    pub static_dir: std::path::PathBuf,
    /// Folder of the HUD's npm libraries, served at `/vendor/`.
    pub vendor_dir: std::path::PathBuf,
    /// The learned scorer (`None`: rubric-only).
    pub scorer: Option<crate::score::Scorer>,
    /// Who may open a session.
    pub admission: admission::Admission,
    /// Origins besides the server's own whose pages may open a WebSocket
    /// (`*`: any). Requests without an `Origin` (not from a browser) pass.
    pub allowed_origins: Arc<Vec<String>>,
    /// Open connections and their cap, for `/metrics`.
    pub connections: Arc<connections::ConnectionStats>,
}

/// Whether a WebSocket request from `origin` (its `Origin` header) may
/// open: no header (not a browser), the server's own origin (same host as
/// the `Host` header), or one of `allowed` (`*` allows any).
pub fn origin_allowed(origin: Option<&str>, host: Option<&str>, allowed: &[String]) -> bool {
    let Some(origin) = origin else { return true };
    if allowed
        .iter()
        .any(|a| a == "*" || a.eq_ignore_ascii_case(origin))
    {
        return true;
    }
    let own = origin
        .strip_prefix("http://")
        .or_else(|| origin.strip_prefix("https://"));
    matches!((own, host), (Some(o), Some(h)) if o.eq_ignore_ascii_case(h))
}

/// Liveness.
#[utoipa::path(get, path = "/healthz", tag = "service",
    responses((status = 200, description = "`ok`", body = String, content_type = "text/plain")))]
async fn healthz() -> &'static str {
    "ok"
}

/// Prometheus metrics.
#[utoipa::path(get, path = "/metrics", tag = "service",
    responses((status = 200, description = "The text exposition format", body = String, content_type = "text/plain; version=0.0.4")))]
async fn metrics(State(state): State<AppState>) -> impl IntoResponse {
    use std::fmt::{Display, Write};
    use std::sync::atomic::Ordering::Relaxed;
    use Kind::{Counter, Gauge};
    let s = &state.hub.stats;
    let w = &state.writer.stats;
    let c = &state.connections;
    let mut out = String::new();
    // One line per metric: the table reads better than rustfmt's five.
    #[rustfmt::skip]
    let plain: [(Kind, &str, &str, &dyn Display); 16] = [
        (Gauge, "excaval_live_sessions", "Sessions running now.", &s.live_sessions.load(Relaxed)),
        (Counter, "excaval_ticks_total", "Session ticks (one session, one step).", &s.ticks.load(Relaxed)),
        (Counter, "excaval_late_ticks_total", "Session ticks whose step started over 5 ms after its deadline.", &s.late_ticks.load(Relaxed)),
        (Counter, "excaval_overflowed_sessions_total", "Sessions ended because the client fell behind.", &s.overflowed.load(Relaxed)),
        (Gauge, "excaval_open_sessions", "Sessions held by connections now (what --max-sessions bounds).", &s.open_sessions.load(Relaxed)),
        (Gauge, "excaval_session_capacity", "Most sessions open at once (--max-sessions).", &state.hub.config().max_sessions),
        (Gauge, "excaval_open_connections", "HTTP and WebSocket connections open now.", &c.open.load(Relaxed)),
        (Gauge, "excaval_connection_capacity", "Most connections open at once (fitted under the open-file limit).", &c.max.load(Relaxed)),
        (Counter, "excaval_refused_sessions_total", "Hellos refused for capacity.", &s.refused_capacity.load(Relaxed)),
        (Counter, "excaval_evicted_connections_total", "Idle connections closed to make room at the cap.", &c.evicted.load(Relaxed)),
        (Counter, "excaval_idle_closed_connections_total", "Connections closed by the idle timeout.", &c.idle_closed.load(Relaxed)),
        (Counter, "excaval_refused_connections_total", "Connections refused at the cap with none idle.", &c.refused.load(Relaxed)),
        (Counter, "excaval_db_commits_total", "Database transactions.", &w.commits.load(Relaxed)),
        (Counter, "excaval_db_commit_seconds_total", "Summed commit latency.", &(w.commit_micros.load(Relaxed) as f64 / 1e6)),
        (Gauge, "excaval_db_pending_writes", "Writes queued, not yet committed.", &state.writer.pending()),
        (Counter, "excaval_db_failed_writes_total", "Writes that failed.", &w.failures.load(Relaxed)),
    ];
    for (kind, name, help, value) in plain {
        let kind = match kind {
            Gauge => "gauge",
            Counter => "counter",
        };
        let _ = writeln!(
            out,
            "# HELP {name} {help}\n# TYPE {name} {kind}\n{name} {value}"
        );
    }
    // The histogram's buckets are cumulative, one line each.
    let _ = writeln!(out, "# HELP excaval_tick_lateness_ms Lateness of each session tick's step start.\n# TYPE excaval_tick_lateness_ms histogram");
    let mut cumulative = 0;
    for (i, b) in s.lateness_buckets.iter().enumerate() {
        cumulative += b.load(Relaxed);
        let le = LATENESS_BOUNDS_MS
            .get(i)
            .map_or("+Inf".to_string(), |v| v.to_string());
        let _ = writeln!(
            out,
            "excaval_tick_lateness_ms_bucket{{le=\"{le}\"}} {cumulative}"
        );
    }
    let _ = writeln!(out, "excaval_tick_lateness_ms_count {cumulative}");
    ([(header::CONTENT_TYPE, "text/plain; version=0.0.4")], out)
}

/// A Prometheus metric type.
#[derive(Clone, Copy)]
enum Kind {
    /// Goes up and down.
    Gauge,
    /// Only goes up.
    Counter,
}

/// The live session WebSocket (docs/protocol.md).
#[utoipa::path(get, path = "/ws", tag = "service",
    responses(
        (status = 101, description = "Switching protocols"),
        (status = 403, description = "A browser page of a foreign origin", body = String, content_type = "text/plain")))]
async fn websocket(
    State(state): State<AppState>,
    headers: HeaderMap,
    connection: Option<axum::Extension<connections::ConnectionGuard>>,
    upgrade: WebSocketUpgrade,
) -> Response {
    let text = |h: header::HeaderName| headers.get(h).and_then(|v| v.to_str().ok());
    if !origin_allowed(
        text(header::ORIGIN),
        text(header::HOST),
        &state.allowed_origins,
    ) {
        tracing::warn!(origin = ?text(header::ORIGIN), "WebSocket from a foreign origin refused");
        return (StatusCode::FORBIDDEN, "origin not allowed").into_response();
    }
    // Frames over the protocol limit are refused by the codec a little above
    // it (closing with 1009); the handler answers those between with an
    // `error`.
    let connection = connection.map(|axum::Extension(g)| g);
    upgrade
        .max_message_size(crate::api::protocol::MAX_FRAME_BYTES * 4)
        .read_buffer_size(crate::api::protocol::READ_BUFFER_BYTES)
        .on_upgrade(move |socket| async move {
            use futures_util::StreamExt;
            // The socket keeps its connection's place, busy, till it ends.
            let _busy = connection.as_ref().map(connections::ConnectionGuard::busy);
            let (tx, rx) = socket.split();
            let session = ws::serve(tx, rx, state.hub.clone(), state.admission.clone());
            match &connection {
                Some(c) => {
                    tokio::select! {
                        () = session => {}
                        () = c.killed() => {}
                    }
                }
                None => session.await,
            }
        })
}

/// Most REST requests served at once: each may hold a database
/// connection (three descriptors), counted in
/// [`connections::FD_RESERVE`].
pub const MAX_CONCURRENT_REQUESTS: usize = 64;

/// Every documented route, each registered with its operation (so the
/// document cannot miss one): the REST API under its limits, then health,
/// metrics and the WebSocket.
fn routes() -> OpenApiRouter<AppState> {
    let api = OpenApiRouter::new()
        .merge(reports::routes())
        .merge(enrolment::routes())
        .routes(routes!(openapi::document))
        .layer(TimeoutLayer::with_status_code(
            StatusCode::REQUEST_TIMEOUT,
            Duration::from_secs(30),
        ))
        .layer(RequestBodyLimitLayer::new(8 * 1024 * 1024))
        .layer(ConcurrencyLimitLayer::new(MAX_CONCURRENT_REQUESTS));
    OpenApiRouter::with_openapi(openapi::ApiDoc::openapi())
        .routes(routes!(websocket))
        .routes(routes!(healthz))
        .routes(routes!(settings::config))
        .routes(routes!(settings::policies))
        .routes(routes!(metrics))
        .merge(api)
}

/// The OpenAPI document of every route [`app`] serves but the HUD's files
/// (`/vendor/`, the static folder), as `GET /api/openapi.json` serves it.
pub fn openapi() -> utoipa::openapi::OpenApi {
    routes().into_openapi()
}

/// The whole application.
pub fn app(state: AppState) -> Router {
    let (documented, _) = routes().split_for_parts();
    let hud = ServeDir::new(&state.static_dir);
    Router::new()
        .route("/vendor/{*path}", get(pages::vendor))
        .merge(documented)
        .fallback_service(hud)
        .layer(axum::middleware::from_fn(pages::security_headers))
        .layer(TraceLayer::new_for_http())
        .with_state(state)
}
