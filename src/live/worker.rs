//! A tick worker thread and the per-session step logic.

use std::sync::atomic::Ordering;
use std::sync::{mpsc as std_mpsc, Arc};
use std::time::{Duration, Instant};

use tokio::sync::mpsc::error::TrySendError;

use super::{Control, LiveConfig, LiveStats, NewSession, LATENESS_BOUNDS_MS};
use crate::api::protocol::{
    ErrorCode, LearnedScore, LearnedSession, MachineDescription, RubricScore, ServerMsg, VERSION,
};
use crate::identity::random_id;
use crate::sim::{EndReason, Setpoints, Sim, SimEvent};
use crate::storage::{now_ms, WriteOp, Writer};

pub(crate) enum Command {
    /// Run this session, built by the builder thread.
    Adopt(Box<Live>),
    Shutdown(std_mpsc::Sender<()>),
}

pub(crate) struct Live {
    id: String,
    token: String,
    new: NewSession,
    sim: Sim,
    paused: bool,
    quiet: u64,
    /// Setpoints read from the input slot last.
    setpoints: Setpoints,
    seq: u64,
    last_score: f64,
    finished: bool,
    /// Phase slot within the tick period.
    slot: u32,
    /// When the next step is due.
    deadline: Instant,
    /// The learned scorer's stream of this session.
    scoring: Option<crate::score::ScoreStream>,
    /// Every learned score so far (the latest is the one shown).
    learned_steps: Vec<crate::score::StepScore>,
    /// Ended by a `restart`: the builder opens a fresh session on the same
    /// channels and seed.
    restart: bool,
    /// Messages of this round for the never-dropped queue, in order.
    outbox: Vec<ServerMsg>,
    /// This round's `state` frame.
    state_out: Option<Arc<ServerMsg>>,
}

pub(crate) fn spawn(
    k: usize,
    config: Arc<LiveConfig>,
    writer: Writer,
    stats: Arc<LiveStats>,
    builder: std_mpsc::Sender<NewSession>,
) -> std_mpsc::Sender<Command> {
    let (tx, rx) = std_mpsc::channel();
    let spawned = std::thread::Builder::new()
        .name(format!("excaval-tick-{k}"))
        .spawn(move || {
            if config.priorities.tick != 0 {
                crate::live::priority::apply(config.priorities.tick, "tick worker");
            }
            if config.priorities.pin_ticks {
                pin(k, config.workers.max(1));
            }
            run(&rx, &config, &writer, &stats, &builder)
        });
    if let Err(e) = spawned {
        tracing::error!(error = %e, "could not start a tick worker");
    }
    tx
}

/// Pin tick thread `k` of `threads` to a CPU of its own, if there are
/// enough; otherwise (or refused) it floats, with a warning.
fn pin(k: usize, threads: usize) {
    let allowed = crate::live::priority::allowed_cpus();
    let Some(cpu) = crate::live::priority::tick_cpu(k, threads, &allowed) else {
        tracing::warn!(
            threads,
            cpus = allowed.len(),
            "more tick threads than CPUs: not pinned"
        );
        return;
    };
    if let Err(e) = crate::live::priority::pin_current_thread(cpu) {
        tracing::warn!(error = %e, "tick thread not pinned");
    }
}

/// The builder thread: constructs each new (or restarted) session's
/// simulator, scorer stream and records, then hands it to the tick workers
/// in turn. It runs at the I/O niceness, below the tick threads'.
pub(crate) fn spawn_builder(
    rx: std_mpsc::Receiver<NewSession>,
    config: Arc<LiveConfig>,
    writer: Writer,
    workers: Arc<Vec<std_mpsc::Sender<Command>>>,
    stats: Arc<LiveStats>,
) {
    let spawned = std::thread::Builder::new()
        .name("excaval-builder".into())
        .spawn(move || {
            if config.priorities.io != 0 {
                crate::live::priority::apply(config.priorities.io, "session builder");
            }
            let mut next = 0usize;
            while let Ok(new) = rx.recv() {
                let Some(live) = open(new, &config, &writer) else {
                    continue;
                };
                stats.live_sessions.fetch_add(1, Ordering::Relaxed);
                let worker = &workers[next % workers.len()];
                next = next.wrapping_add(1);
                // The workers have shut down: end the session as interrupted.
                if let Err(std_mpsc::SendError(Command::Adopt(mut live))) =
                    worker.send(Command::Adopt(Box::new(live)))
                {
                    finish(&mut live, "interrupted", &writer, &stats);
                }
            }
        });
    if let Err(e) = spawned {
        tracing::error!(error = %e, "could not start the session builder");
    }
}

/// Phase slots per tick period: each session keeps its own 60 Hz beat, and
/// new sessions take the least-loaded slot, so a worker's work is spread over
/// the period instead of all falling due at once.
const SLOTS: u32 = 8;

fn record_lateness(stats: &LiveStats, deadline: Instant, now: Instant) {
    let late_ms = now.saturating_duration_since(deadline).as_secs_f64() * 1e3;
    let bucket = LATENESS_BOUNDS_MS
        .iter()
        .position(|b| late_ms < *b)
        .unwrap_or(LATENESS_BOUNDS_MS.len());
    stats.lateness_buckets[bucket].fetch_add(1, Ordering::Relaxed);
    stats.ticks.fetch_add(1, Ordering::Relaxed);
    if late_ms > 5.0 {
        stats.late_ticks.fetch_add(1, Ordering::Relaxed);
    }
}

fn run(
    rx: &std_mpsc::Receiver<Command>,
    config: &LiveConfig,
    writer: &Writer,
    stats: &LiveStats,
    builder: &std_mpsc::Sender<NewSession>,
) {
    let period = Duration::from_secs_f64(config.sim.dt / config.speedup.clamp(0.01, 100.0));
    let slot_len = period / SLOTS;
    let epoch = Instant::now();
    let mut sessions: Vec<Live> = Vec::new();
    loop {
        loop {
            match rx.try_recv() {
                Ok(Command::Adopt(mut live)) => {
                    // The least-loaded phase slot, from the next period on.
                    let mut load = [0u32; SLOTS as usize];
                    for s in &sessions {
                        load[s.slot as usize] += 1;
                    }
                    let slot = (0..SLOTS).min_by_key(|k| load[*k as usize]).unwrap_or(0);
                    let periods =
                        (Instant::now() - epoch).as_nanos() / period.as_nanos().max(1) + 1;
                    live.slot = slot;
                    live.deadline = epoch + period * periods as u32 + slot_len * slot;
                    sessions.push(*live);
                }
                Ok(Command::Shutdown(ack)) => {
                    for s in &mut sessions {
                        finish(s, "interrupted", writer, stats);
                    }
                    let _ = ack.send(());
                    return;
                }
                Err(std_mpsc::TryRecvError::Empty) => break,
                Err(std_mpsc::TryRecvError::Disconnected) => return,
            }
        }
        // Sleep until the earliest deadline (or a slot, to look for new sessions).
        let now = Instant::now();
        let next = sessions
            .iter()
            .map(|s| s.deadline)
            .min()
            .unwrap_or(now + slot_len)
            .min(now + slot_len);
        if next > now {
            std::thread::sleep(next - now);
        }
        for s in &mut sessions {
            let now = Instant::now();
            if s.deadline > now {
                continue;
            }
            record_lateness(stats, s.deadline, now);
            tick(s, config, writer, stats);
            s.deadline += period;
            // After a stall, do not burst to catch up: resume on the beat.
            if s.deadline + period * 5 < now {
                s.deadline = now + period;
            }
        }
        for s in &mut sessions {
            if !s.finished && !deliver(s) {
                overflowed(s, writer, stats);
            }
        }
        let mut k = 0;
        while k < sessions.len() {
            if !sessions[k].finished {
                k += 1;
                continue;
            }
            let s = sessions.remove(k);
            if s.restart {
                // Rebuilt off this thread; a send fails only at shutdown.
                let _ = builder.send(s.new);
            }
        }
    }
}

fn welcome(s: &Live) -> ServerMsg {
    ServerMsg::Welcome {
        v: VERSION,
        session_id: s.id.clone(),
        session_token: s.token.clone(),
        seed: s.new.seed,
        dt: s.sim.config().dt,
        state_hz: 1.0 / (s.sim.config().dt * 2.0),
        score_hz: 1.0 / (s.sim.config().dt * 6.0),
        course: s.sim.course().clone(),
        machine: MachineDescription::current(),
    }
}

fn start_record(s: &Live, writer: &Writer) {
    let _ = writer.send(WriteOp::Trainee {
        id: s.new.trainee_id.clone(),
        name: s.new.trainee_name.clone(),
        now_ms: now_ms(),
    });
    let _ = writer.send(WriteOp::SessionStarted {
        id: s.id.clone(),
        trainee_id: s.new.trainee_id.clone(),
        exercise: "arc_swipe".into(),
        seed: s.new.seed,
        started_ms: now_ms(),
        source: "live".into(),
        token: Some(s.token.clone()),
        origin: None,
    });
}

fn open(new: NewSession, config: &LiveConfig, writer: &Writer) -> Option<Live> {
    let sim = match Sim::new(config.sim.clone(), new.seed) {
        Ok(sim) => sim,
        Err(e) => {
            // The cause goes to the log; the client learns only that it failed.
            tracing::error!(error = %e, trainee = %new.trainee_id, "could not start the simulator");
            let _ = new.reliable.try_send(ServerMsg::error(
                ErrorCode::Internal,
                "could not start the session",
            ));
            return None;
        }
    };
    let live = Live {
        id: random_id(),
        token: random_id(),
        new,
        sim,
        paused: false,
        quiet: 0,
        setpoints: Setpoints::default(),
        seq: 0,
        last_score: 0.0,
        finished: false,
        slot: 0,
        deadline: Instant::now(),
        scoring: None,
        learned_steps: Vec::new(),
        restart: false,
        outbox: Vec::new(),
        state_out: None,
    };
    let mut live = live;
    live.scoring = new_stream(config);
    start_record(&live, writer);
    let _ = live.new.reliable.try_send(welcome(&live));
    Some(live)
}

/// A fresh learned-score stream, when the server has a scorer.
fn new_stream(config: &LiveConfig) -> Option<crate::score::ScoreStream> {
    let scorer = config.scorer.as_ref()?;
    match scorer.stream() {
        Ok(s) => Some(s),
        Err(e) => {
            tracing::error!(error = %e, "learned scorer stream");
            None
        }
    }
}

/// Push the latest sample to the learned scorer.
fn learn(s: &mut Live) {
    let Some(stream) = s.scoring.as_mut() else {
        return;
    };
    let out = s.sim.output();
    match stream.push_all(out.time, &out.metrics) {
        Ok(scores) => s.learned_steps.extend(scores),
        Err(e) => {
            // A scorer failure costs the learned score, never the session.
            tracing::error!(error = %e, session = %s.id, "learned scorer");
            s.scoring = None;
        }
    }
}

/// Hand a session's output of this round to its client: the latest `state`
/// frame and, in order, the never-dropped messages. False when the client
/// cannot keep up (its queue is full).
///
/// Why per round and not per message: each send wakes the session's
/// WebSocket task, and a wake from outside the async runtime that finds its
/// workers parked is a syscall on this thread. Sent together at the end of
/// a round, a round's sessions share a few wakes instead of one each.
fn deliver(s: &mut Live) -> bool {
    if let Some(state) = s.state_out.take() {
        s.new.state.send(state);
    }
    let mut ok = true;
    for msg in s.outbox.drain(..) {
        match s.new.reliable.try_send(msg) {
            Ok(()) => {}
            // A gone client is not a slow one: the detach control ends the session.
            Err(TrySendError::Closed(_)) => {}
            Err(TrySendError::Full(_)) => {
                ok = false;
                break;
            }
        }
    }
    ok
}

/// End a session whose client could not keep up.
fn overflowed(s: &mut Live, writer: &Writer, stats: &LiveStats) {
    stats.overflowed.fetch_add(1, Ordering::Relaxed);
    finish(s, "interrupted", writer, stats);
}

fn finish(s: &mut Live, status: &str, writer: &Writer, stats: &LiveStats) {
    if s.finished {
        return;
    }
    s.finished = true;
    stats.live_sessions.fetch_sub(1, Ordering::Relaxed);
    let out = s.sim.output();
    let a = s.sim.assessment();
    // An expert session is a completed one above the rubric's threshold: a
    // session ended after two seconds with no deduction is not expert.
    let expert = s
        .sim
        .rubric()
        .is_expert_session(status == "completed", a.total);
    let learned = s.scoring.is_some().then(|| {
        LearnedSession::from(&crate::score::summarise(std::mem::take(
            &mut s.learned_steps,
        )))
    });
    let summary = ServerMsg::Summary {
        v: VERSION,
        session_id: s.id.clone(),
        status: status.to_string(),
        steps: out.step,
        score: a.total,
        expert,
        metrics: out.metrics.clone(),
        learned: learned.clone(),
        restarting: s.restart,
    };
    let summary_json = serde_json::json!({
        "status": status,
        "steps": out.step,
        "score": a.total,
        "expert": expert,
        "breakdown": a.breakdown,
        "metrics": out.metrics,
        "learned": learned,
    });
    // A final sample so the stored series ends where the session ended.
    store_sample(s, writer);
    let _ = writer.send(WriteOp::SessionEnded {
        id: s.id.clone(),
        status: status.to_string(),
        ended_ms: now_ms(),
        score: a.total,
        expert,
        steps: out.step,
        summary_json: summary_json.to_string(),
    });
    // After everything queued before it; a full queue loses only the summary
    // (the session is stored whole).
    s.outbox.push(summary);
    deliver(s);
}

fn store_sample(s: &Live, writer: &Writer) {
    let out = s.sim.output();
    if let Ok(metrics_json) = serde_json::to_string(&out.metrics) {
        let _ = writer.send(WriteOp::Sample {
            session_id: s.id.clone(),
            step: out.step,
            time: out.time,
            metrics_json,
        });
    }
}

fn tick(s: &mut Live, config: &LiveConfig, writer: &Writer, stats: &LiveStats) {
    // Never wait for the input slot: its other user is a low-priority I/O
    // thread that may be preempted while holding it. Held (rare, for
    // nanoseconds), this tick keeps the setpoints read last and the quiet
    // count where it is; controls wait a tick.
    let read = match s.new.input.try_lock() {
        Ok(mut input) => {
            if input.fresh {
                input.fresh = false;
                s.quiet = 0;
                s.seq = input.seq;
            }
            s.setpoints = input.setpoints;
            Ok(Some(std::mem::take(&mut input.controls)))
        }
        Err(std::sync::TryLockError::WouldBlock) => Ok(None),
        Err(std::sync::TryLockError::Poisoned(_)) => Err(()),
    };
    let Ok(read) = read else {
        return finish(s, "interrupted", writer, stats);
    };
    let controls = read.as_deref().unwrap_or_default();
    for (k, c) in controls.iter().enumerate() {
        match c {
            Control::Pause => s.paused = true,
            Control::Resume => s.paused = false,
            Control::End => return finish(s, "ended", writer, stats),
            Control::Detach => return finish(s, "interrupted", writer, stats),
            Control::Restart => {
                // Ends this session; the builder opens its successor (same
                // seed and channels, new id and token) with a `welcome`;
                // the summary says a successor follows.
                s.restart = true;
                finish(s, "ended", writer, stats);
                // Controls after the restart are the successor's; restarts
                // right behind this one are this one again (idempotent).
                let rest = &controls[k + 1..];
                let repeats = rest.iter().take_while(|c| **c == Control::Restart).count();
                if let Ok(mut input) = s.new.input.lock() {
                    input.controls.splice(0..0, rest[repeats..].iter().copied());
                }
                return;
            }
        }
    }
    if s.paused {
        return;
    }
    if read.is_some() {
        s.quiet += 1;
    }
    let sp = if s.quiet > config.quiet_steps {
        Setpoints::default()
    } else {
        s.setpoints
    };
    s.sim.step(&sp);
    let out = s.sim.output();
    let (step, time, done) = (out.step, out.time, out.done);
    for e in &out.events {
        let kind = e.kind();
        if let Ok(detail_json) = serde_json::to_string(e) {
            let _ = writer.send(WriteOp::Event {
                session_id: s.id.clone(),
                step,
                time,
                kind: kind.into(),
                detail_json,
            });
        }
        s.outbox.push(ServerMsg::Event {
            v: VERSION,
            step,
            time,
            event: *e,
        });
    }
    if step % config.state_every == 0 {
        let state = ServerMsg::State {
            v: VERSION,
            step,
            time,
            seq: s.seq,
            joints: out.joints,
            tip: out.tip,
            bodies: out.bodies.clone(),
        };
        s.state_out = Some(Arc::new(state));
    }
    if step % config.score_every == 0 || done {
        learn(s);
        let learned = s.learned_steps.last().map(LearnedScore::from);
        let out = s.sim.output();
        let total = out.metrics.score;
        let rubric = RubricScore {
            total,
            delta: total - s.last_score,
        };
        s.last_score = total;
        let _ = writer.send(WriteOp::Score {
            session_id: s.id.clone(),
            step,
            time,
            rubric: total,
            delta: rubric.delta,
            dynamic: learned.as_ref().map(|l| l.dynamic),
            safety: learned.as_ref().map(|l| l.safety),
        });
        let metrics = out.metrics.clone();
        store_sample(s, writer);
        s.outbox.push(ServerMsg::Score {
            v: VERSION,
            step,
            time,
            rubric,
            learned,
            metrics,
        });
    }
    if done {
        let reason = s.sim.output().events.iter().find_map(|e| match e {
            SimEvent::Ended { reason } => Some(*reason),
            _ => None,
        });
        let status = match reason {
            Some(EndReason::TimeUp) => "time_up",
            _ => "completed",
        };
        finish(s, status, writer, stats);
    }
}
