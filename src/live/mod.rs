//! Live sessions: the tick driver that runs one authoritative [`Sim`](crate::Sim) per
//! trainee at a fixed rate, off the async runtime.
//!
//! Sessions are spread over a few worker threads; each worker wakes every
//! tick deadline (1/60 s), steps all of its sessions and goes back to sleep.
//! Input is latest-setpoint-wins (a mutex-guarded slot the WebSocket task
//! overwrites; no lock is ever held across an `.await`); a session whose
//! client sends nothing for [`LiveConfig::quiet_steps`] steps gets zero
//! setpoints. Output goes two ways: `state` frames through a latest-frame
//! slot (the latest replaces the previous, so a slow client drops stale
//! frames),
//! and `score`, `event` and `summary` through a bounded queue that is never
//! dropped from: when a client falls so far behind that it fills, the session
//! ends as `interrupted` and its connection is closed (everything is stored).
//!
//! Split the way a game server is: `session` is the world update, a pure
//! state machine (input and controls in, [`Sim::step`](crate::Sim::step),
//! outputs out) that knows no channel, thread, clock or database;
//! `schedule` says when each session steps (phase slots, lateness, stall
//! recovery); `worker` is a tick thread's fixed-tick loop; `outbox` is the
//! one place outputs become protocol messages and storage writes; `builder`
//! builds sessions off the tick threads; `threads` starts them all.
//!
//! A session may be piloted: a trained policy of [`policies`] drives it on
//! the tick thread (`autopilot`) instead of the client's setpoints, so a
//! trainee can watch one.

mod autopilot;
mod builder;
mod outbox;
pub mod policies;
pub mod priority;
mod schedule;
mod session;
mod threads;
mod worker;

use std::sync::atomic::{AtomicU64, AtomicUsize, Ordering};
use std::sync::{mpsc as std_mpsc, Arc, Mutex};

use rand::Rng;
use tokio::sync::mpsc;

use crate::api::protocol::ServerMsg;
use crate::sim::{Setpoints, SimConfig};
use crate::storage::Writer;

/// Tick driver settings.
#[derive(Debug, Clone)]
pub struct LiveConfig {
    /// The simulator configuration of every session.
    pub sim: SimConfig,
    /// A `state` frame every this many steps (2 → 30 Hz at 60 Hz).
    pub state_every: u64,
    /// A `score` frame and a stored sample every this many steps (6 → 10 Hz).
    pub score_every: u64,
    /// Steps without input after which setpoints fall to zero (30 → 0.5 s).
    pub quiet_steps: u64,
    /// Worker threads.
    pub workers: usize,
    /// Most sessions open at once (connections past their `hello`); a
    /// `hello` beyond it gets a `capacity` error.
    pub max_sessions: usize,
    /// Capacity of a session's never-dropped queue, messages.
    pub reliable_capacity: usize,
    /// Simulated seconds per wall second (1 = real time, the only rate a
    /// trainee should get; tests and demos may run faster).
    pub speedup: f64,
    /// The learned scorer (`None`: rubric scores only).
    pub scorer: Option<crate::score::Scorer>,
    /// The trained policies a session may be piloted by (`hello.pilot`);
    /// the server fills it from `ServeConfig::policies`.
    pub policies: policies::Policies,
    /// Niceness of the tick threads and of the I/O-side threads (the session
    /// builder; the server also applies it to its database writer); see
    /// [`crate::live::priority`]. 0 leaves a thread at its spawner's niceness.
    pub priorities: crate::live::priority::Priorities,
}

impl Default for LiveConfig {
    fn default() -> Self {
        Self {
            sim: SimConfig::default(),
            state_every: crate::sim::STATE_EVERY,
            score_every: crate::sim::RECORD_EVERY,
            quiet_steps: 30,
            workers: std::thread::available_parallelism().map_or(2, |n| n.get()),
            max_sessions: 500,
            reliable_capacity: 4096,
            speedup: 1.0,
            scorer: None,
            policies: policies::Policies::default(),
            priorities: crate::live::priority::Priorities::NORMAL,
        }
    }
}

/// What a trainee's client asks of its session besides setpoints.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Control {
    /// Freeze.
    Pause,
    /// Continue.
    Resume,
    /// Start over with the same seed as a new session.
    Restart,
    /// End now (`ended`).
    End,
    /// The client went away (`interrupted`).
    Detach,
}

/// The input slot a client writes and the worker reads.
#[derive(Debug, Default)]
pub(crate) struct Input {
    pub setpoints: Setpoints,
    pub seq: u64,
    pub fresh: bool,
    pub controls: Vec<Control>,
}

/// The tick thread's end of a session's latest-`state` slot. Why not a
/// `tokio::sync::watch`: its sender takes a lock the client's task also
/// takes, and a preempted low-priority I/O thread holding it would stall a
/// tick thread (priority inversion). Here the frame is swapped in without a
/// lock and the client is rung through a one-place queue (`try_send`, never
/// blocks; a pending ring already covers the newer frame).
#[derive(Debug)]
pub(crate) struct StateSender {
    slot: Arc<arc_swap::ArcSwapOption<ServerMsg>>,
    bell: mpsc::Sender<()>,
}

impl StateSender {
    /// Replace the latest frame and ring.
    pub(crate) fn send(&self, frame: Arc<ServerMsg>) {
        self.slot.store(Some(frame));
        let _ = self.bell.try_send(());
    }
}

/// The client's end of a session's latest-`state` slot: frames in between
/// two reads are skipped, the newest always arrives.
#[derive(Debug)]
pub struct StateReceiver {
    slot: Arc<arc_swap::ArcSwapOption<ServerMsg>>,
    bell: mpsc::Receiver<()>,
}

impl StateReceiver {
    /// Wait for a newer frame; `None` once the session's tick side is gone
    /// and every frame has been taken.
    pub async fn next(&mut self) -> Option<Arc<ServerMsg>> {
        loop {
            if let Some(frame) = self.slot.swap(None) {
                return Some(frame);
            }
            self.bell.recv().await?;
        }
    }
}

fn state_slot() -> (StateSender, StateReceiver) {
    let slot = Arc::new(arc_swap::ArcSwapOption::empty());
    let (tx, rx) = mpsc::channel(1);
    (
        StateSender {
            slot: slot.clone(),
            bell: tx,
        },
        StateReceiver { slot, bell: rx },
    )
}

/// One place under [`LiveConfig::max_sessions`], given back on drop.
#[derive(Debug)]
struct SessionPermit(Arc<LiveStats>);

impl Drop for SessionPermit {
    fn drop(&mut self) {
        self.0.open_sessions.fetch_sub(1, Ordering::Relaxed);
    }
}

/// A client's handle on its live session.
#[derive(Debug)]
pub struct SessionHandle {
    _permit: SessionPermit,
    input: Arc<Mutex<Input>>,
    /// Latest `state` frame (may skip frames).
    pub state: StateReceiver,
    /// `welcome`, `score`, `event`, `summary`, in order, never dropped.
    pub reliable: mpsc::Receiver<ServerMsg>,
}

impl SessionHandle {
    /// Latest setpoints win.
    pub fn set(&self, setpoints: Setpoints, seq: u64) {
        if let Ok(mut i) = self.input.lock() {
            i.setpoints = setpoints.superseding(&i.setpoints);
            i.seq = seq;
            i.fresh = true;
        }
    }

    /// Queue a control.
    pub fn control(&self, c: Control) {
        if let Ok(mut i) = self.input.lock() {
            i.controls.push(c);
        }
    }
}

impl Drop for SessionHandle {
    fn drop(&mut self) {
        self.control(Control::Detach);
    }
}

/// Counters for `/metrics`.
#[derive(Debug, Default)]
pub struct LiveStats {
    /// Sessions running now.
    pub live_sessions: AtomicUsize,
    /// Sessions held by connections now (a restart keeps its place);
    /// what [`LiveConfig::max_sessions`] bounds.
    pub open_sessions: AtomicUsize,
    /// `hello`s refused for capacity.
    pub refused_capacity: AtomicU64,
    /// Session ticks (one session, one step) so far.
    pub ticks: AtomicU64,
    /// Session ticks whose step started more than 5 ms after its deadline.
    pub late_ticks: AtomicU64,
    /// Lateness histogram: session ticks late by < 1, 2, 5, 10, 20, ∞ ms.
    pub lateness_buckets: [AtomicU64; 6],
    /// Sessions ended because their client could not keep up.
    pub overflowed: AtomicU64,
}

/// Upper bounds of [`LiveStats::lateness_buckets`], ms.
pub const LATENESS_BOUNDS_MS: [f64; 5] = [1.0, 2.0, 5.0, 10.0, 20.0];

/// Everything a worker needs to start a session.
pub(crate) struct NewSession {
    pub trainee_id: String,
    pub trainee_name: String,
    pub seed: u64,
    pub input: Arc<Mutex<Input>>,
    pub state: StateSender,
    pub reliable: mpsc::Sender<ServerMsg>,
    /// The policy driving it, if any (each attempt gets its own pilot).
    pub pilot: Option<Arc<policies::OfferedPolicy>>,
}

/// The tick driver: a builder thread that constructs sessions (a
/// simulator takes about 2 ms to build, which would stall every session of
/// a tick thread) and the tick threads that run them.
#[derive(Clone)]
pub struct Hub {
    builder: std_mpsc::Sender<NewSession>,
    /// Counters.
    pub stats: Arc<LiveStats>,
    config: Arc<LiveConfig>,
    workers: Arc<Vec<std_mpsc::Sender<worker::Command>>>,
}

/// Errors opening a session.
#[derive(Debug, thiserror::Error)]
pub enum LiveError {
    /// The simulator refused the configuration.
    #[error(transparent)]
    Sim(#[from] crate::sim::SimError),
    /// The tick driver is shutting down.
    #[error("the server is shutting down")]
    ShuttingDown,
    /// `hello.pilot` names no policy of [`LiveConfig::policies`].
    #[error("no policy named `{0}` on this server (GET /api/policies lists them)")]
    UnknownPilot(String),
    /// As many sessions are open as the server may run.
    #[error("the server runs its maximum of {max} sessions; try again later")]
    Capacity {
        /// [`LiveConfig::max_sessions`].
        max: usize,
    },
}

impl Hub {
    /// Start the worker threads; sessions store through `writer`.
    pub fn start(config: LiveConfig, writer: Writer) -> Self {
        let stats = Arc::new(LiveStats::default());
        let config = Arc::new(config);
        let (builder, built) = std_mpsc::channel();
        let workers: Arc<Vec<_>> = Arc::new(
            (0..config.workers.max(1))
                .map(|k| {
                    let (config, writer, stats, builder) = (
                        config.clone(),
                        writer.clone(),
                        stats.clone(),
                        builder.clone(),
                    );
                    threads::spawn_tick(k, config, writer, stats, builder)
                })
                .collect(),
        );
        threads::spawn_builder(
            built,
            config.clone(),
            writer,
            workers.clone(),
            stats.clone(),
        );
        Self {
            builder,
            stats,
            config,
            workers,
        }
    }

    /// The configuration.
    pub fn config(&self) -> &LiveConfig {
        &self.config
    }

    /// Open a session for `trainee_id` on the course from `seed` (when
    /// `None`: the pilot's training course, else random), driven by the
    /// policy named `pilot` when given (its setpoints are then ignored).
    /// The `welcome` is the first message on `reliable`.
    pub fn open(
        &self,
        trainee_id: &str,
        trainee_name: &str,
        seed: Option<u64>,
        pilot: Option<&str>,
    ) -> Result<SessionHandle, LiveError> {
        let pilot = match pilot {
            Some(name) => Some(
                self.config
                    .policies
                    .get(name)
                    .ok_or_else(|| LiveError::UnknownPilot(name.to_string()))?,
            ),
            None => None,
        };
        let max = self.config.max_sessions;
        let held = self.stats.open_sessions.fetch_add(1, Ordering::Relaxed);
        let permit = SessionPermit(self.stats.clone());
        if held >= max {
            self.stats.refused_capacity.fetch_add(1, Ordering::Relaxed);
            return Err(LiveError::Capacity { max });
        }
        // A policy is trained on one course (its `course_seed`, the paper's
        // fixed goal): a piloted session without a seed runs on that one.
        let seed = seed
            .or(pilot.as_ref().map(|p| p.config.course_seed))
            .unwrap_or_else(|| rand::rng().random_range(0..1u64 << 53));
        let input = Arc::new(Mutex::new(Input::default()));
        let (state_tx, state_rx) = state_slot();
        let (rel_tx, rel_rx) = mpsc::channel(self.config.reliable_capacity);
        let new = NewSession {
            trainee_id: trainee_id.to_string(),
            trainee_name: trainee_name.to_string(),
            seed,
            input: input.clone(),
            state: state_tx,
            reliable: rel_tx,
            pilot,
        };
        self.builder
            .send(new)
            .map_err(|_| LiveError::ShuttingDown)?;
        Ok(SessionHandle {
            _permit: permit,
            input,
            state: state_rx,
            reliable: rel_rx,
        })
    }

    /// End every session as `interrupted` and stop the workers; returns when
    /// each worker has queued its sessions' final writes.
    pub fn shutdown(&self) {
        let mut acks = Vec::new();
        for w in self.workers.iter() {
            let (tx, rx) = std_mpsc::channel();
            if w.send(worker::Command::Shutdown(tx)).is_ok() {
                acks.push(rx);
            }
        }
        for rx in acks {
            let _ = rx.recv_timeout(std::time::Duration::from_secs(5));
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn frame(n: u64) -> Arc<ServerMsg> {
        Arc::new(ServerMsg::error(
            crate::api::protocol::ErrorCode::Internal,
            n.to_string(),
        ))
    }

    fn text(m: &ServerMsg) -> String {
        match m {
            ServerMsg::Error { message, .. } => message.clone(),
            other => format!("{other:?}"),
        }
    }

    #[tokio::test]
    async fn the_state_slot_skips_to_the_newest_frame_and_ends_after_its_sender() {
        let (tx, mut rx) = state_slot();
        tx.send(frame(1));
        tx.send(frame(2));
        tx.send(frame(3));
        let got = rx.next().await.expect("a frame");
        assert_eq!(text(&got), "3", "frames in between are skipped");
        tx.send(frame(4));
        drop(tx);
        // The last frame still arrives after the sender is gone, then the end.
        assert_eq!(text(&rx.next().await.expect("the last frame")), "4");
        assert!(rx.next().await.is_none());
    }

    #[tokio::test]
    async fn the_state_slot_wakes_a_waiting_reader() {
        let (tx, mut rx) = state_slot();
        let reader = tokio::spawn(async move { rx.next().await.map(|m| text(&m)) });
        tokio::task::yield_now().await;
        std::thread::spawn(move || tx.send(frame(7)))
            .join()
            .expect("sender thread");
        assert_eq!(reader.await.expect("reader"), Some("7".into()));
    }
}
