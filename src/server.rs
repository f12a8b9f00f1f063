//! Starting and stopping the live server: storage, writer, tick driver, the
//! HTTP app, the instructor token, graceful shutdown.

use std::net::SocketAddr;
use std::path::{Path, PathBuf};
use std::sync::Arc;

use tokio::net::TcpListener;
use tokio::sync::oneshot;
use tokio::task::JoinHandle;

use crate::api::admission::Admission;
use crate::api::connections::{self, ConnectionLimits, ConnectionStats};
use crate::api::{app, AppState};
use crate::identity::random_id;
use crate::live::policies::Policies;
use crate::live::{Hub, LiveConfig};
use crate::storage::{now_ms, Storage, StorageError, Writer};

/// How long open connections may take to close after the sessions ended.
pub const SHUTDOWN_GRACE: std::time::Duration = std::time::Duration::from_secs(5);

/// Server configuration.
#[derive(Debug, Clone)]
pub struct ServeConfig {
    /// Listen address.
    pub addr: SocketAddr,
    /// SQLite database file.
    pub db: PathBuf,
    /// Folder of the HUD's static files.
    pub static_dir: PathBuf,
    /// Folder of the HUD's npm libraries (three.js), served at `/vendor/`.
    pub vendor_dir: PathBuf,
    /// Instructor bearer token; generated and stored beside the database when `None`.
    pub instructor_token: Option<String>,
    /// Tick driver settings (its `priorities.io` also applies to the
    /// database writer).
    pub live: LiveConfig,
    /// Admit trainees who are not enrolled (demos): see
    /// [`crate::api::admission`]. Enrolled trainees still need their
    /// credential.
    pub open_enrolment: bool,
    /// Origins besides the server's own allowed to open WebSockets (`*`: any).
    pub allowed_origins: Vec<String>,
    /// Connection limits (the cap is fitted under the open-file limit).
    pub limits: ConnectionLimits,
    /// Folder of the trained policies that may pilot sessions (`*.json`
    /// policy files, by file stem), loaded at start into
    /// [`LiveConfig::policies`]: a file that does not load is left out with
    /// a warning, and a missing folder means none.
    pub policies: PathBuf,
}

/// Errors starting the server.
#[derive(Debug, thiserror::Error)]
pub enum ServeError {
    /// The database could not be opened or migrated.
    #[error(transparent)]
    Storage(#[from] StorageError),
    /// Binding, serving, or the token file.
    #[error("{what}: {source}")]
    Io {
        /// What was being done.
        what: String,
        /// The error.
        #[source]
        source: std::io::Error,
    },
}

fn io(what: impl Into<String>) -> impl FnOnce(std::io::Error) -> ServeError {
    let what = what.into();
    move |source| ServeError::Io { what, source }
}

/// The instructor token: the configured one, or the one stored in
/// `instructor_token` beside the database (created with mode 0600 on first
/// start). Returns the token and the file it came from, if any.
pub fn instructor_token(
    configured: Option<String>,
    db: &Path,
) -> Result<(String, Option<PathBuf>), ServeError> {
    if let Some(t) = configured.filter(|t| !t.trim().is_empty()) {
        return Ok((t.trim().to_string(), None));
    }
    let dir = db
        .parent()
        .filter(|d| !d.as_os_str().is_empty())
        .unwrap_or(Path::new("."));
    let path = dir.join("instructor_token");
    if let Ok(t) = std::fs::read_to_string(&path) {
        if !t.trim().is_empty() {
            return Ok((t.trim().to_string(), Some(path)));
        }
    }
    std::fs::create_dir_all(dir).map_err(io(format!("creating {}", dir.display())))?;
    let token = random_id();
    write_private(&path, &token).map_err(io(format!("writing {}", path.display())))?;
    Ok((token, Some(path)))
}

#[cfg(unix)]
fn write_private(path: &Path, text: &str) -> std::io::Result<()> {
    use std::io::Write;
    use std::os::unix::fs::OpenOptionsExt;
    let mut f = std::fs::OpenOptions::new()
        .write(true)
        .create(true)
        .truncate(true)
        .mode(0o600)
        .open(path)?;
    f.write_all(text.as_bytes())
}

#[cfg(not(unix))]
fn write_private(path: &Path, text: &str) -> std::io::Result<()> {
    std::fs::write(path, text)
}

/// A running server.
pub struct Server {
    /// The bound address (port 0 resolved).
    pub addr: SocketAddr,
    /// The instructor token in force.
    pub instructor_token: String,
    writer: Writer,
    stop: Option<oneshot::Sender<()>>,
    task: JoinHandle<Result<(), ServeError>>,
}

impl Server {
    /// Open storage, start the writer and the tick driver, bind and serve.
    pub async fn start(config: ServeConfig) -> Result<Self, ServeError> {
        let storage = Storage::open(&config.db)?;
        let stale = storage.interrupt_live(now_ms())?;
        if stale > 0 {
            tracing::warn!(
                sessions = stale,
                "marked sessions left live by a previous run as interrupted"
            );
        }
        let (token, token_file) = instructor_token(config.instructor_token.clone(), &config.db)?;
        if let Some(p) = &token_file {
            tracing::info!(file = %p.display(), "instructor token (bearer) is in this file");
        }
        let mut limits = config.limits.clone();
        limits.max_connections = connections::fit_to_fd_limit(limits.max_connections);
        let io_nice = config.live.priorities.io;
        let writer = Writer::start_with(&storage, move || {
            if io_nice != 0 {
                crate::live::priority::apply(io_nice, "database writer");
            }
        })?;
        let live = LiveConfig {
            policies: Policies::load(&config.policies),
            ..config.live.clone()
        };
        let hub = Hub::start(live, writer.clone());
        let state = AppState {
            storage: storage.clone(),
            writer: writer.clone(),
            hub: hub.clone(),
            instructor_token: Arc::new(token.clone()),
            static_dir: config.static_dir.clone(),
            vendor_dir: config.vendor_dir.clone(),
            scorer: config.live.scorer.clone(),
            admission: Admission::new(storage.clone(), config.open_enrolment),
            allowed_origins: Arc::new(config.allowed_origins.clone()),
            connections: Arc::new(ConnectionStats::default()),
        };
        let connection_stats = state.connections.clone();
        let flusher = writer.clone();
        let listener = TcpListener::bind(config.addr)
            .await
            .map_err(io(format!("binding {}", config.addr)))?;
        let addr = listener
            .local_addr()
            .map_err(io("reading the bound address"))?;
        tracing::info!(
            %addr,
            db = %config.db.display(),
            max_connections = limits.max_connections,
            max_sessions = config.live.max_sessions,
            open_enrolment = config.open_enrolment,
            "excaval serving"
        );
        let (stop_tx, stop_rx) = oneshot::channel::<()>();
        let task = tokio::spawn(async move {
            let shutdown_hub = hub.clone();
            let (ended_tx, ended_rx) = oneshot::channel::<()>();
            let shutdown = async move {
                let _ = stop_rx.await;
                tracing::info!("shutting down: ending live sessions");
                // End sessions first so their sockets send a summary and close.
                let _ = tokio::task::spawn_blocking(move || shutdown_hub.shutdown()).await;
                let _ = ended_tx.send(());
            };
            // Connections get a grace period after the sessions ended (a
            // client that stopped reading would hold shutdown forever).
            let ended = async {
                let _ = ended_rx.await;
            };
            connections::serve(
                listener,
                app(state),
                limits,
                connection_stats,
                shutdown,
                ended,
                SHUTDOWN_GRACE,
            )
            .await;
            let w = writer.clone();
            let _ = tokio::task::spawn_blocking(move || w.flush()).await;
            storage.interrupt_live(now_ms())?;
            tracing::info!("stopped; everything flushed");
            Ok(())
        });
        Ok(Self {
            addr,
            instructor_token: token,
            writer: flusher,
            stop: Some(stop_tx),
            task,
        })
    }

    /// Stop accepting, end live sessions as `interrupted`, flush, return.
    pub async fn stop(mut self) -> Result<(), ServeError> {
        if let Some(s) = self.stop.take() {
            let _ = s.send(());
        }
        self.wait().await
    }

    /// Wait for the server to end (after [`Server::stop`] or a signal).
    pub async fn wait(self) -> Result<(), ServeError> {
        match self.task.await {
            Ok(r) => r,
            Err(e) => Err(ServeError::Io {
                what: "server task".into(),
                source: std::io::Error::other(e.to_string()),
            }),
        }
    }

    /// Wait until everything queued for the database so far is committed
    /// (a session's writes are queued before its client hears of them).
    pub async fn flush(&self) -> Result<(), ServeError> {
        let writer = self.writer.clone();
        match tokio::task::spawn_blocking(move || writer.flush()).await {
            Ok(done) => Ok(done?),
            Err(e) => Err(ServeError::Io {
                what: "flushing the database writer".into(),
                source: std::io::Error::other(e.to_string()),
            }),
        }
    }

    /// A handle that stops the server when sent to (for signal handlers).
    pub fn stopper(&mut self) -> Option<oneshot::Sender<()>> {
        self.stop.take()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_generated_instructor_token_is_stored_private_and_reused() {
        let dir = tempfile::tempdir().expect("tmp");
        let db = dir.path().join("sub").join("x.db");
        let (t1, file) = instructor_token(None, &db).expect("token");
        let file = file.expect("stored in a file");
        assert_eq!(t1.len(), 32);
        #[cfg(unix)]
        {
            use std::os::unix::fs::PermissionsExt;
            let mode = std::fs::metadata(&file).expect("file").permissions().mode() & 0o777;
            assert_eq!(mode, 0o600);
        }
        let (t2, _) = instructor_token(None, &db).expect("token");
        assert_eq!(t1, t2, "the same token on the next start");
        let (t3, f3) = instructor_token(Some(" given ".into()), &db).expect("token");
        assert_eq!((t3.as_str(), f3), ("given", None));
    }
}
