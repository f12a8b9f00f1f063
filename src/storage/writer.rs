//! The batching writer: one thread owns the write connection and commits
//! what it has received every [`BATCH_WINDOW`] (or every [`BATCH_MAX`]
//! operations), so a crash loses at most the last window of a session.

use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::mpsc::{self, Receiver, Sender, TryRecvError};
use std::sync::Arc;
use std::time::{Duration, Instant};

use rusqlite::{params, Connection};

use super::{Storage, StorageError};

/// Longest time an operation waits before it is committed.
pub const BATCH_WINDOW: Duration = Duration::from_millis(200);
/// Most operations in one transaction.
pub const BATCH_MAX: usize = 2_000;

/// One write.
#[derive(Debug, Clone)]
pub enum WriteOp {
    /// Insert a trainee unless one with this id exists (never renames: a
    /// `hello` or an import cannot change who a stored trainee is).
    Trainee {
        /// Trainee id.
        id: String,
        /// Display name.
        name: String,
        /// Creation time, ms since epoch.
        now_ms: i64,
    },
    /// A new session.
    SessionStarted {
        /// Session id.
        id: String,
        /// Trainee id.
        trainee_id: String,
        /// Exercise.
        exercise: String,
        /// Course seed.
        seed: u64,
        /// Start, ms since epoch.
        started_ms: i64,
        /// `live`, `synthetic` or `imported`.
        source: String,
        /// Per-session token.
        token: Option<String>,
        /// Where the session came from, as JSON (a synthetic operator's
        /// profile, an imported file): `None` for live sessions.
        origin: Option<String>,
    },
    /// One metrics sample.
    Sample {
        /// Session id.
        session_id: String,
        /// Physics step.
        step: u64,
        /// Simulated time, s.
        time: f64,
        /// Metrics as a JSON object.
        metrics_json: String,
    },
    /// One event.
    Event {
        /// Session id.
        session_id: String,
        /// Physics step.
        step: u64,
        /// Simulated time, s.
        time: f64,
        /// Event kind.
        kind: String,
        /// The event as JSON.
        detail_json: String,
    },
    /// One score frame.
    Score {
        /// Session id.
        session_id: String,
        /// Physics step.
        step: u64,
        /// Simulated time, s.
        time: f64,
        /// Rubric total.
        rubric: f64,
        /// Change since the previous frame.
        delta: f64,
        /// Learned dynamic display score, when there is one.
        dynamic: Option<f64>,
        /// Learned safety display score, when there is one.
        safety: Option<f64>,
    },
    /// A session ended: its status, score, expert flag and steps columns
    /// are its summary's.
    SessionEnded {
        /// Session id.
        id: String,
        /// End, ms since epoch.
        ended_ms: i64,
        /// The final summary (`sessions.summary`).
        summary: super::StoredSummary,
    },
    /// Commit everything before this and answer.
    Flush(Sender<()>),
}

/// Handle to the writer thread; cloneable, cheap.
#[derive(Debug, Clone)]
pub struct Writer {
    tx: Sender<WriteOp>,
    pending: Arc<AtomicU64>,
    /// Summed commit time, µs, and commits (for `/metrics`).
    pub stats: Arc<WriterStats>,
}

/// Writer statistics.
#[derive(Debug, Default)]
pub struct WriterStats {
    /// Transactions committed.
    pub commits: AtomicU64,
    /// Summed commit latency, µs.
    pub commit_micros: AtomicU64,
    /// Operations that failed to apply (logged).
    pub failures: AtomicU64,
}

impl Writer {
    /// Start the writer thread on `storage`.
    pub fn start(storage: &Storage) -> Result<Self, StorageError> {
        Self::start_with(storage, || {})
    }

    /// Start the writer thread on `storage`: `on_start` runs first on the writer thread (the server sets
    /// its niceness there; storage knows no scheduling).
    pub fn start_with(
        storage: &Storage,
        on_start: impl FnOnce() + Send + 'static,
    ) -> Result<Self, StorageError> {
        let conn = storage.connect()?;
        let (tx, rx) = mpsc::channel();
        let pending = Arc::new(AtomicU64::new(0));
        let stats = Arc::new(WriterStats::default());
        let (p, s) = (pending.clone(), stats.clone());
        std::thread::Builder::new()
            .name("excaval-db-writer".into())
            .spawn(move || {
                on_start();
                run(conn, rx, p, s)
            })
            .map_err(|source| StorageError::Io {
                path: storage.path.display().to_string(),
                source,
            })?;
        Ok(Self { tx, pending, stats })
    }

    /// Queue a write.
    pub fn send(&self, op: WriteOp) -> Result<(), StorageError> {
        self.pending.fetch_add(1, Ordering::Relaxed);
        self.tx.send(op).map_err(|_| StorageError::WriterGone)
    }

    /// Operations queued and not yet committed.
    pub fn pending(&self) -> u64 {
        self.pending.load(Ordering::Relaxed)
    }

    /// Block until everything queued so far is committed.
    pub fn flush(&self) -> Result<(), StorageError> {
        let (tx, rx) = mpsc::channel();
        self.tx
            .send(WriteOp::Flush(tx))
            .map_err(|_| StorageError::WriterGone)?;
        rx.recv().map_err(|_| StorageError::WriterGone)
    }
}

pub(super) fn apply(conn: &Connection, op: &WriteOp) -> rusqlite::Result<()> {
    match op {
        WriteOp::Trainee { id, name, now_ms } => conn
            .execute(
                "INSERT INTO trainees (id, name, created_ms) VALUES (?1, ?2, ?3)
                 ON CONFLICT(id) DO NOTHING",
                params![id, name, now_ms],
            )
            .map(|_| ()),
        WriteOp::SessionStarted { id, trainee_id, exercise, seed, started_ms, source, token, origin } => conn
            .execute(
                "INSERT INTO sessions (id, trainee_id, exercise, seed, started_ms, status, source, token, origin)
                 VALUES (?1, ?2, ?3, ?4, ?5, 'live', ?6, ?7, ?8)",
                params![id, trainee_id, exercise, *seed as i64, started_ms, source, token, origin],
            )
            .map(|_| ()),
        WriteOp::Sample { session_id, step, time, metrics_json } => conn
            .execute(
                "INSERT OR REPLACE INTO samples (session_id, step, time, metrics) VALUES (?1, ?2, ?3, ?4)",
                params![session_id, *step as i64, time, metrics_json],
            )
            .map(|_| ()),
        WriteOp::Event { session_id, step, time, kind, detail_json } => conn
            .execute(
                "INSERT INTO events (session_id, step, time, kind, detail) VALUES (?1, ?2, ?3, ?4, ?5)",
                params![session_id, *step as i64, time, kind, detail_json],
            )
            .map(|_| ()),
        WriteOp::Score { session_id, step, time, rubric, delta, dynamic, safety } => conn
            .execute(
                "INSERT OR REPLACE INTO scores (session_id, step, time, rubric, delta, dynamic, safety)
                 VALUES (?1, ?2, ?3, ?4, ?5, ?6, ?7)",
                params![session_id, *step as i64, time, rubric, delta, dynamic, safety],
            )
            .map(|_| ()),
        WriteOp::SessionEnded { id, ended_ms, summary } => {
            let summary_json = serde_json::to_string(summary)
                .map_err(|e| rusqlite::Error::ToSqlConversionFailure(Box::new(e)))?;
            conn.execute(
                "UPDATE sessions SET status = ?2, ended_ms = ?3, score = ?4, expert = ?5, steps = ?6, summary = ?7
                 WHERE id = ?1",
                params![
                    id,
                    summary.status.as_str(),
                    ended_ms,
                    summary.score,
                    summary.expert as i64,
                    summary.steps as i64,
                    summary_json
                ],
            )
            .map(|_| ())
        }
        WriteOp::Flush(_) => Ok(()),
    }
}

fn commit(
    conn: &mut Connection,
    batch: &mut Vec<WriteOp>,
    pending: &AtomicU64,
    stats: &WriterStats,
) {
    if batch.is_empty() {
        return;
    }
    let start = Instant::now();
    let result = conn.transaction().and_then(|tx| {
        for op in batch.iter() {
            // One bad row must not lose the batch: log it and go on.
            if let Err(e) = apply(&tx, op) {
                stats.failures.fetch_add(1, Ordering::Relaxed);
                tracing::error!(error = %e, "database write failed");
            }
        }
        tx.commit()
    });
    if let Err(e) = result {
        stats
            .failures
            .fetch_add(batch.len() as u64, Ordering::Relaxed);
        tracing::error!(error = %e, ops = batch.len(), "database commit failed");
    }
    stats.commits.fetch_add(1, Ordering::Relaxed);
    stats
        .commit_micros
        .fetch_add(start.elapsed().as_micros() as u64, Ordering::Relaxed);
    let writes = batch
        .iter()
        .filter(|op| !matches!(op, WriteOp::Flush(_)))
        .count();
    pending.fetch_sub(writes as u64, Ordering::Relaxed);
    for op in batch.drain(..) {
        if let WriteOp::Flush(reply) = op {
            let _ = reply.send(());
        }
    }
}

/// How often the writer drains its queue within a batch window. Why not
/// block on every operation: each send to a blocked receiver is a futex
/// wake and a context switch (thousands a second under load, on the tick
/// threads' cores); draining on a beat costs a wake per period instead.
/// It also bounds how long a [`WriteOp::Flush`] waits.
const DRAIN_PERIOD: Duration = Duration::from_millis(20);

fn run(
    mut conn: Connection,
    rx: Receiver<WriteOp>,
    pending: Arc<AtomicU64>,
    stats: Arc<WriterStats>,
) {
    let mut batch: Vec<WriteOp> = Vec::new();
    loop {
        // Idle: block until the first operation of the next batch.
        match rx.recv() {
            Ok(op) => batch.push(op),
            Err(_) => return,
        }
        let window_start = Instant::now();
        let mut gone = false;
        'window: loop {
            if matches!(batch.last(), Some(WriteOp::Flush(_))) || batch.len() >= BATCH_MAX {
                break;
            }
            loop {
                match rx.try_recv() {
                    Ok(op) => {
                        let flush = matches!(op, WriteOp::Flush(_));
                        batch.push(op);
                        if flush || batch.len() >= BATCH_MAX {
                            break 'window;
                        }
                    }
                    Err(TryRecvError::Empty) => break,
                    Err(TryRecvError::Disconnected) => {
                        gone = true;
                        break 'window;
                    }
                }
            }
            let left = BATCH_WINDOW.saturating_sub(window_start.elapsed());
            if left.is_zero() {
                break;
            }
            std::thread::sleep(left.min(DRAIN_PERIOD));
        }
        commit(&mut conn, &mut batch, &pending, &stats);
        if gone {
            return;
        }
    }
}
