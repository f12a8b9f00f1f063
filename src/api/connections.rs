//! Accepting HTTP connections within limits, so no client can exhaust the
//! server: a header-read timeout, an idle timeout, a cap on open
//! connections below the open-file limit, and eviction of the oldest idle
//! connection when the cap is reached (a connection that sent nothing, or
//! half a request, gives way to one that may be `/healthz`).
//!
//! HTTP/1.1 only (hyper's `http1` with upgrades for the WebSocket): the HUD
//! speaks it, and HTTP/2 without TLS is not something browsers use.

use std::collections::BTreeMap;
use std::net::SocketAddr;
use std::sync::atomic::{AtomicU64, AtomicUsize, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use axum::body::Body;
use axum::extract::Request;
use axum::Router;
use hyper::body::Incoming;
use hyper_util::rt::{TokioIo, TokioTimer};
use hyper_util::service::TowerToHyperService;
use tokio::net::TcpListener;
use tokio::sync::{watch, Notify};
use tower::ServiceExt;

/// Connection limits.
#[derive(Debug, Clone, PartialEq)]
pub struct ConnectionLimits {
    /// Most open connections (HTTP and WebSocket); lowered at start to fit
    /// the open-file limit ([`fit_to_fd_limit`]).
    pub max_connections: usize,
    /// Longest time a client may take to send a request's headers.
    pub header_timeout: Duration,
    /// Longest time a connection may stay open with no request in flight
    /// (a WebSocket is always in flight).
    pub idle_timeout: Duration,
}

impl Default for ConnectionLimits {
    fn default() -> Self {
        Self {
            max_connections: 4096,
            header_timeout: Duration::from_secs(10),
            idle_timeout: Duration::from_secs(60),
        }
    }
}

/// File descriptors kept free of connections: the database's (a writer
/// and up to [`super::MAX_CONCURRENT_REQUESTS`] readers of three files
/// each), the log, the models.
pub const FD_RESERVE: u64 = 256;

/// Raise the soft open-file limit to the hard limit and return the
/// connection cap that fits under it: `wanted`, or less so that
/// [`FD_RESERVE`] descriptors stay free (never below 16).
pub fn fit_to_fd_limit(wanted: usize) -> usize {
    let soft = raise_fd_limit();
    let Some(soft) = soft else { return wanted };
    let room = if soft > 2 * FD_RESERVE {
        soft - FD_RESERVE
    } else {
        soft / 2
    };
    wanted
        .min(usize::try_from(room).unwrap_or(usize::MAX))
        .max(16)
}

/// Raise the soft open-file limit to the hard one; the soft limit now in
/// force (`None`: unlimited or unknown).
#[cfg(target_os = "linux")]
pub fn raise_fd_limit() -> Option<u64> {
    use rustix::process::{getrlimit, setrlimit, Resource, Rlimit};
    let now = getrlimit(Resource::Nofile);
    if now.current != now.maximum {
        let raised = Rlimit {
            current: now.maximum,
            maximum: now.maximum,
        };
        match setrlimit(Resource::Nofile, raised) {
            Ok(()) => {
                tracing::info!(from = ?now.current, to = ?now.maximum, "raised the open-file limit");
                return now.maximum;
            }
            Err(e) => tracing::warn!(error = %e, "could not raise the open-file limit"),
        }
    }
    now.current
}

/// Raise the soft open-file limit (not on this platform).
#[cfg(not(target_os = "linux"))]
pub fn raise_fd_limit() -> Option<u64> {
    None
}

/// Counters for `/metrics`.
#[derive(Debug, Default)]
pub struct ConnectionStats {
    /// Connections open now (WebSockets included).
    pub open: AtomicUsize,
    /// The cap in force.
    pub max: AtomicUsize,
    /// Connections accepted in all.
    pub accepted: AtomicU64,
    /// Idle connections closed to make room for a new one.
    pub evicted: AtomicU64,
    /// Connections closed by the idle timeout.
    pub idle_closed: AtomicU64,
    /// Connections refused: the cap was reached and none was idle.
    pub refused: AtomicU64,
}

/// What the registry knows of one connection.
#[derive(Debug)]
struct Entry {
    busy: Arc<AtomicUsize>,
    kill: Arc<Notify>,
}

#[derive(Debug, Default)]
struct Registry {
    next: u64,
    /// By id, so the first idle entry is the oldest.
    open: BTreeMap<u64, Entry>,
}

#[derive(Debug)]
struct Shared {
    registry: Mutex<Registry>,
    stats: Arc<ConnectionStats>,
    /// Rung when a connection's socket is gone.
    freed: Notify,
}

/// One open connection's place, held by its HTTP task and, after an
/// upgrade, by its WebSocket; removed from the registry when the last
/// holder lets go. Reaches handlers as a request extension.
#[derive(Debug, Clone)]
pub struct ConnectionGuard(Arc<GuardInner>);

#[derive(Debug)]
struct GuardInner {
    id: u64,
    busy: Arc<AtomicUsize>,
    kill: Arc<Notify>,
    shared: Arc<Shared>,
}

impl Drop for GuardInner {
    fn drop(&mut self) {
        if let Ok(mut r) = self.shared.registry.lock() {
            r.open.remove(&self.id);
        }
        self.shared.stats.open.fetch_sub(1, Ordering::Relaxed);
        self.shared.freed.notify_one();
    }
}

/// Marks a connection busy while held: not idle, never evicted.
#[derive(Debug)]
pub struct Busy(Arc<AtomicUsize>);

impl Drop for Busy {
    fn drop(&mut self) {
        self.0.fetch_sub(1, Ordering::Relaxed);
    }
}

impl ConnectionGuard {
    /// Busy until the returned token drops (a request, a WebSocket).
    pub fn busy(&self) -> Busy {
        self.0.busy.fetch_add(1, Ordering::Relaxed);
        Busy(self.0.busy.clone())
    }

    /// Resolves when the server wants this connection closed (evicted, or
    /// the shutdown grace period is over).
    pub async fn killed(&self) {
        self.0.kill.notified().await;
    }
}

impl Shared {
    /// A place for a new connection: evicts the oldest idle one at the
    /// cap; `None` when every open connection is busy.
    fn admit(self: &Arc<Self>, max: usize) -> Option<ConnectionGuard> {
        let mut r = self.registry.lock().ok()?;
        if r.open.len() >= max {
            let idle = r
                .open
                .iter()
                .find(|(_, e)| e.busy.load(Ordering::Relaxed) == 0)
                .map(|(id, e)| (*id, e.kill.clone()));
            let (id, kill) = idle?;
            // Gone from the count now; its task ends at the notification.
            r.open.remove(&id);
            kill.notify_one();
            self.stats.evicted.fetch_add(1, Ordering::Relaxed);
        }
        let id = r.next;
        r.next += 1;
        let busy = Arc::new(AtomicUsize::new(0));
        let kill = Arc::new(Notify::new());
        r.open.insert(
            id,
            Entry {
                busy: busy.clone(),
                kill: kill.clone(),
            },
        );
        self.stats.open.fetch_add(1, Ordering::Relaxed);
        Some(ConnectionGuard(Arc::new(GuardInner {
            id,
            busy,
            kill,
            shared: self.clone(),
        })))
    }

    fn kill_all(&self) {
        if let Ok(r) = self.registry.lock() {
            for e in r.open.values() {
                e.kill.notify_one();
            }
        }
    }

    fn is_empty(&self) -> bool {
        self.registry.lock().map_or(true, |r| r.open.is_empty())
    }
}

/// Serve `app` on `listener` within `limits` until `shutdown` resolves;
/// then stop accepting, let open requests finish, and after `after_stop`
/// resolves wait up to `grace` for connections to close before closing
/// the rest.
pub async fn serve(
    listener: TcpListener,
    app: Router,
    limits: ConnectionLimits,
    stats: Arc<ConnectionStats>,
    shutdown: impl std::future::Future<Output = ()>,
    after_stop: impl std::future::Future<Output = ()>,
    grace: Duration,
) {
    stats.max.store(limits.max_connections, Ordering::Relaxed);
    let shared = Arc::new(Shared {
        registry: Mutex::new(Registry::default()),
        stats,
        freed: Notify::new(),
    });
    let (stop_tx, stop_rx) = watch::channel(false);
    let mut last_accept_error: Option<Instant> = None;
    tokio::pin!(shutdown);
    loop {
        let accepted = tokio::select! {
            () = &mut shutdown => break,
            a = listener.accept() => a,
        };
        let (stream, peer) = match accepted {
            Ok(a) => a,
            Err(e) => {
                // Out of descriptors (or similar): say so once a second,
                // back off briefly instead of spinning.
                if last_accept_error.is_none_or(|t| t.elapsed() > Duration::from_secs(1)) {
                    tracing::warn!(error = %e, "accept failed");
                    last_accept_error = Some(Instant::now());
                }
                tokio::time::sleep(Duration::from_millis(50)).await;
                continue;
            }
        };
        shared.stats.accepted.fetch_add(1, Ordering::Relaxed);
        let Some(guard) = shared.admit(limits.max_connections) else {
            shared.stats.refused.fetch_add(1, Ordering::Relaxed);
            drop(stream);
            continue;
        };
        // An evicted connection holds its descriptor until its task has
        // run: accept nothing more until the count is back under the cap,
        // so a burst of connections cannot run the process out of them.
        while shared.stats.open.load(Ordering::Relaxed) > limits.max_connections {
            let _ = tokio::time::timeout(Duration::from_millis(20), shared.freed.notified()).await;
        }
        let _ = stream.set_nodelay(true);
        tokio::spawn(connection(
            stream,
            peer,
            app.clone(),
            guard,
            limits.clone(),
            stop_rx.clone(),
        ));
    }
    drop(listener);
    let _ = stop_tx.send(true);
    after_stop.await;
    let deadline = tokio::time::Instant::now() + grace;
    while !shared.is_empty() && tokio::time::Instant::now() < deadline {
        tokio::time::sleep(Duration::from_millis(20)).await;
    }
    if !shared.is_empty() {
        tracing::warn!("connections still open after the grace period: closing them");
        shared.kill_all();
    }
}

/// One connection: HTTP/1.1 with upgrades, closed when idle too long,
/// when evicted, or gracefully at shutdown.
async fn connection(
    stream: tokio::net::TcpStream,
    peer: SocketAddr,
    app: Router,
    guard: ConnectionGuard,
    limits: ConnectionLimits,
    mut stop: watch::Receiver<bool>,
) {
    // Each request carries the connection's guard (a WebSocket keeps it)
    // and holds the connection busy until its response is ready.
    let for_requests = guard.clone();
    let service = tower::service_fn(move |req: Request<Incoming>| {
        let mut req = req.map(Body::new);
        req.extensions_mut().insert(for_requests.clone());
        let token = for_requests.busy();
        let app = app.clone();
        async move {
            let response = app.oneshot(req).await;
            drop(token);
            response
        }
    });
    let mut builder = hyper::server::conn::http1::Builder::new();
    builder
        .timer(TokioTimer::new())
        .header_read_timeout(limits.header_timeout);
    let conn = builder
        .serve_connection(TokioIo::new(stream), TowerToHyperService::new(service))
        .with_upgrades();
    tokio::pin!(conn);
    let check = (limits.idle_timeout / 4).clamp(Duration::from_millis(20), Duration::from_secs(1));
    let mut idle_since = Instant::now();
    let mut stopping = false;
    loop {
        tokio::select! {
            result = conn.as_mut() => {
                if let Err(e) = result {
                    tracing::trace!(%peer, error = %e, "connection ended");
                }
                return;
            }
            () = guard.killed() => return,
            changed = stop.changed(), if !stopping => {
                stopping = true;
                if changed.is_ok() {
                    conn.as_mut().graceful_shutdown();
                }
            }
            () = tokio::time::sleep(check) => {
                if guard.0.busy.load(Ordering::Relaxed) > 0 {
                    idle_since = Instant::now();
                } else if idle_since.elapsed() >= limits.idle_timeout {
                    guard.0.shared.stats.idle_closed.fetch_add(1, Ordering::Relaxed);
                    return;
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn shared() -> Arc<Shared> {
        Arc::new(Shared {
            registry: Mutex::new(Registry::default()),
            stats: Arc::new(ConnectionStats::default()),
            freed: Notify::new(),
        })
    }

    #[test]
    fn at_the_cap_the_oldest_idle_connection_gives_way() {
        let s = shared();
        let a = s.admit(2).expect("a");
        let b = s.admit(2).expect("b");
        let _busy_a = a.busy();
        // a is busy, b idle: b is evicted for c.
        let c = s.admit(2).expect("c evicts b");
        assert_eq!(s.stats.evicted.load(Ordering::Relaxed), 1);
        let _busy_c = c.busy();
        assert!(s.admit(2).is_none(), "every connection busy: refused");
        drop(b);
        assert_eq!(s.stats.open.load(Ordering::Relaxed), 2);
        drop((a, c));
        assert!(s.is_empty());
        assert_eq!(s.stats.open.load(Ordering::Relaxed), 0);
    }

    #[test]
    fn a_guard_held_by_a_websocket_keeps_its_place() {
        let s = shared();
        let g = s.admit(4).expect("g");
        let socket = g.clone();
        drop(g);
        assert!(!s.is_empty(), "the clone holds the place");
        drop(socket);
        assert!(s.is_empty());
    }

    #[test]
    fn the_cap_fits_under_the_fd_limit() {
        let cap = fit_to_fd_limit(usize::MAX);
        assert!(cap >= 16);
        assert_eq!(fit_to_fd_limit(20), 20.min(cap));
    }
}
