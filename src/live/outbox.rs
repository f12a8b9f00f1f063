//! The one place a live session's [`Output`]s become protocol messages and
//! storage writes, and reach the client and the writer.
//!
//! Why here and not in the session or the tick loop: the session's rules
//! know no wire format and no database ([`super::session`]); the tick loop
//! only decides when ([`super::worker`]). Every output is stored before
//! its message goes out, so what a client sees is always in storage.

use std::sync::atomic::Ordering;
use std::sync::Arc;

use tokio::sync::mpsc::error::TrySendError;

use super::session::{Ending, Output, ScoreFrame, Session, StateFrame};
use super::{LiveStats, NewSession};
use crate::api::protocol::{
    EngineDial, ErrorCode, LearnedScore, LearnedSession, MachineDescription, RubricScore,
    ServerMsg, VERSION,
};
use crate::storage::{now_ms, StoredLearned, StoredSummary, WriteOp, Writer};

/// A session's way out: its client's channels, who it belongs to, and its
/// bearer token. A restart hands `new` to the builder for the successor.
pub(crate) struct Link {
    /// Trainee, seed, input slot and the client's channels.
    pub new: NewSession,
    /// The session token (bearer).
    pub token: String,
}

/// A session's first records and its `welcome`: what a freshly built
/// session (the builder's) produces before its first tick.
pub(crate) fn opened(session: &Session, link: &Link, writer: &Writer) {
    let new = &link.new;
    let _ = writer.send(WriteOp::Trainee {
        id: new.trainee_id.clone(),
        name: new.trainee_name.clone(),
        now_ms: now_ms(),
    });
    let _ = writer.send(WriteOp::SessionStarted {
        id: session.id().to_string(),
        trainee_id: new.trainee_id.clone(),
        exercise: "arc_swipe".into(),
        seed: new.seed,
        started_ms: now_ms(),
        source: "live".into(),
        token: Some(link.token.clone()),
        // A piloted session is the trainee's live session; where it came
        // from names the policy that drove it.
        origin: session
            .pilot_name()
            .map(|name| serde_json::json!({ "pilot": name }).to_string()),
    });
    let _ = new.reliable.try_send(welcome(session, link));
}

/// The `welcome` of `session`: its rates are the cadence's, in Hz.
fn welcome(session: &Session, link: &Link) -> ServerMsg {
    let dt = session.sim().config().dt;
    let cadence = session.cadence();
    ServerMsg::Welcome {
        v: VERSION,
        session_id: session.id().to_string(),
        session_token: link.token.clone(),
        seed: link.new.seed,
        dt,
        state_hz: 1.0 / (dt * cadence.state_every as f64),
        score_hz: 1.0 / (dt * cadence.score_every as f64),
        course: Box::new(session.sim().course().clone()),
        machine: MachineDescription::current(),
        engine_dial: EngineDial::of(&session.sim().config().engine),
        scorer: session.model_config(),
        pilot: session.pilot_name().map(str::to_string),
    }
}

/// Tell a client its session could not be built (the cause is logged by
/// the caller; the client learns only that it failed).
pub(crate) fn not_started(new: &NewSession) {
    let _ = new.reliable.try_send(ServerMsg::error(
        ErrorCode::Internal,
        "could not start the session",
    ));
}

/// Store and hand to the client every output in `outputs` (emptying it,
/// keeping its capacity): the latest `state` frame into the client's slot,
/// the rest, in order, onto its never-dropped queue. False when the client
/// cannot keep up (its queue is full): its messages from there on are
/// dropped, but everything is still stored.
///
/// Why per round and not per output: each send wakes the session's
/// WebSocket task, and a wake from outside the async runtime that finds
/// its workers parked is a syscall on this thread. Sent together at the
/// end of a round, a round's sessions share a few wakes instead of one
/// each.
pub(crate) fn deliver(
    id: &str,
    outputs: &mut Vec<Output>,
    link: &Link,
    writer: &Writer,
    stats: &LiveStats,
) -> bool {
    let mut ok = true;
    for output in outputs.drain(..) {
        store(id, &output, writer);
        if matches!(output, Output::Ended(_)) {
            stats.live_sessions.fetch_sub(1, Ordering::Relaxed);
        }
        let msg = message(id, output);
        if matches!(msg, ServerMsg::State { .. }) {
            link.new.state.send(Arc::new(msg));
            continue;
        }
        if !ok {
            continue;
        }
        match link.new.reliable.try_send(msg) {
            Ok(()) => {}
            // A gone client is not a slow one: its detach control ends the
            // session.
            Err(TrySendError::Closed(_)) => {}
            Err(TrySendError::Full(_)) => ok = false,
        }
    }
    ok
}

/// The protocol message of an output of session `id`. A `state` frame goes
/// to the latest-frame slot (and may be skipped), every other message onto
/// the never-dropped queue.
fn message(id: &str, output: Output) -> ServerMsg {
    match output {
        Output::State(frame) => frame.into(),
        Output::Score(frame) => frame.into(),
        Output::Event { step, time, event } => ServerMsg::Event {
            v: VERSION,
            step,
            time,
            event,
        },
        Output::Ended(e) => ServerMsg::Summary {
            v: VERSION,
            session_id: id.to_string(),
            status: e.status,
            steps: e.steps,
            score: e.score,
            expert: e.expert,
            learned: e.learned.as_ref().map(LearnedSession::from),
            metrics: e.metrics,
            restarting: e.restart,
        },
    }
}

impl From<StateFrame> for ServerMsg {
    fn from(f: StateFrame) -> Self {
        ServerMsg::State {
            v: VERSION,
            step: f.step,
            time: f.time,
            seq: f.seq,
            joints: f.joints,
            tip: f.tip,
            bodies: f.bodies,
        }
    }
}

impl From<ScoreFrame> for ServerMsg {
    fn from(f: ScoreFrame) -> Self {
        ServerMsg::Score {
            v: VERSION,
            step: f.step,
            time: f.time,
            rubric: RubricScore {
                total: f.rubric,
                delta: f.delta,
            },
            learned: f.learned.map(LearnedScore::from),
            metrics: f.metrics,
        }
    }
}

/// The storage writes of an output of session `id`.
fn store(id: &str, output: &Output, writer: &Writer) {
    match output {
        Output::State(_) => {}
        Output::Score(s) => {
            let _ = writer.send(WriteOp::Score {
                session_id: id.to_string(),
                step: s.step,
                time: s.time,
                rubric: s.rubric,
                delta: s.delta,
                dynamic: s.learned.as_ref().map(|l| l.dynamic),
                safety: s.learned.as_ref().map(|l| l.safety),
            });
            store_sample(id, s.step, s.time, &s.metrics, writer);
        }
        Output::Event { step, time, event } => {
            if let Ok(detail_json) = serde_json::to_string(event) {
                let _ = writer.send(WriteOp::Event {
                    session_id: id.to_string(),
                    step: *step,
                    time: *time,
                    kind: event.kind().into(),
                    detail_json,
                });
            }
        }
        Output::Ended(e) => {
            // A final sample so the stored series ends where the session ended.
            store_sample(id, e.steps, e.time, &e.metrics, writer);
            let _ = writer.send(WriteOp::SessionEnded {
                id: id.to_string(),
                ended_ms: now_ms(),
                summary: stored_summary(e),
            });
        }
    }
}

fn store_sample(id: &str, step: u64, time: f64, metrics: &crate::sim::Metrics, writer: &Writer) {
    if let Ok(metrics_json) = serde_json::to_string(metrics) {
        let _ = writer.send(WriteOp::Sample {
            session_id: id.to_string(),
            step,
            time,
            metrics_json,
        });
    }
}

/// The stored summary of a live session's ending.
fn stored_summary(e: &Ending) -> StoredSummary {
    StoredSummary {
        status: e.status,
        steps: e.steps,
        score: e.score,
        expert: e.expert,
        breakdown: e.breakdown.clone(),
        metrics: e.metrics.by_name(),
        learned: e.learned.as_ref().map(|l| StoredLearned {
            dynamic: l.dynamic,
            safety: l.safety,
            learned: l.learned,
            points: l.points,
        }),
        file_score: None,
        not_judged: Vec::new(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sim::{Metrics, SimEvent};
    use crate::storage::SessionStatus;

    fn ending(status: SessionStatus, restart: bool) -> Ending {
        Ending {
            status,
            restart,
            steps: 120,
            time: 2.0,
            score: -5.0,
            expert: false,
            breakdown: Vec::new(),
            metrics: Metrics::default(),
            learned: None,
        }
    }

    #[test]
    fn an_ending_becomes_a_summary_with_its_typed_status_and_restarting_flag() {
        for (status, restart) in [
            (SessionStatus::Ended, true),
            (SessionStatus::TimeUp, false),
            (SessionStatus::Interrupted, false),
        ] {
            let msg = message("s1", Output::Ended(ending(status, restart)));
            let v = serde_json::to_value(&msg).expect("json");
            assert_eq!(v["type"], "summary");
            assert_eq!(v["session_id"], "s1");
            assert_eq!(v["status"], status.as_str());
            assert_eq!(v["restarting"], restart);
            assert_eq!(v["steps"], 120);
        }
    }

    #[test]
    fn the_stored_summary_says_the_status_as_the_column_does() {
        let v = serde_json::to_value(stored_summary(&ending(SessionStatus::TimeUp, false)))
            .expect("json");
        assert_eq!(v["status"], "time_up");
        assert_eq!(v["steps"], 120);
        assert_eq!(v["score"], -5.0);
        assert_eq!(v["expert"], false);
        assert!(v["breakdown"].is_array() && v["metrics"].is_object());
        assert!(v["learned"].is_null(), "rubric-only");
    }

    /// A built session of `cadence` on a fresh link, the link's client
    /// queue holding `capacity` messages.
    fn built(
        cadence: super::super::session::Cadence,
        capacity: usize,
    ) -> (
        Session,
        Link,
        tokio::sync::mpsc::Receiver<ServerMsg>,
        super::super::StateReceiver,
    ) {
        let sim = crate::sim::Sim::new(crate::sim::SimConfig::default(), 4).expect("sim");
        let session = Session::new("s1".into(), sim, None, cadence);
        let (state, state_rx) = super::super::state_slot();
        let (reliable, reliable_rx) = tokio::sync::mpsc::channel(capacity);
        let new = NewSession {
            trainee_id: "ann".into(),
            trainee_name: "Ann".into(),
            seed: 4,
            input: Default::default(),
            state,
            reliable,
            pilot: None,
        };
        let link = Link {
            new,
            token: "tok".into(),
        };
        (session, link, reliable_rx, state_rx)
    }

    #[test]
    fn the_welcome_takes_its_rates_from_the_cadence_and_the_step() {
        let cadence = super::super::session::Cadence {
            state_every: 3,
            score_every: 10,
            quiet_steps: 30,
        };
        let (session, link, ..) = built(cadence, 4);
        let json = serde_json::to_value(welcome(&session, &link)).expect("json");
        assert!(
            json.get("pilot").is_none(),
            "a driven session's welcome names no pilot"
        );
        let ServerMsg::Welcome {
            session_id,
            session_token,
            seed,
            dt,
            state_hz,
            score_hz,
            ..
        } = welcome(&session, &link)
        else {
            panic!("a welcome")
        };
        assert_eq!(
            (session_id.as_str(), session_token.as_str(), seed),
            ("s1", "tok", 4)
        );
        assert_eq!(dt, session.sim().config().dt);
        assert_eq!(state_hz, 1.0 / (dt * 3.0));
        assert_eq!(score_hz, 1.0 / (dt * 10.0));
        assert!((state_hz - 20.0).abs() < 1e-9 && (score_hz - 6.0).abs() < 1e-9);
    }

    #[test]
    fn a_full_queue_loses_messages_never_storage() {
        let dir = tempfile::tempdir().expect("tmp");
        let storage = crate::storage::Storage::open(&dir.path().join("o.db")).expect("db");
        let writer = Writer::start(&storage).expect("writer");
        let stats = LiveStats::default();
        let cadence = super::super::session::Cadence::from(&super::super::LiveConfig::default());
        // Room for the welcome and one message more.
        let (mut session, link, mut rx, _state) = built(cadence, 2);
        opened(&session, &link, &writer);
        stats.live_sessions.fetch_add(1, Ordering::Relaxed);
        let event = |step| Output::Event {
            step,
            time: 0.0,
            event: SimEvent::Ended {
                reason: crate::sim::EndReason::TimeUp,
            },
        };
        let mut outputs = vec![event(1), event(2)];
        session.end(SessionStatus::Interrupted, &mut outputs);
        assert!(!deliver("s1", &mut outputs, &link, &writer, &stats));
        assert!(outputs.is_empty());
        assert!(matches!(rx.try_recv(), Ok(ServerMsg::Welcome { .. })));
        assert!(matches!(
            rx.try_recv(),
            Ok(ServerMsg::Event { step: 1, .. })
        ));
        assert!(rx.try_recv().is_err(), "the rest was dropped");
        assert_eq!(stats.live_sessions.load(Ordering::Relaxed), 0);
        writer.flush().expect("flush");
        assert_eq!(storage.events("s1").expect("events").len(), 2);
        let row = storage.session("s1").expect("query").expect("stored");
        assert_eq!(row.status, "interrupted");
        let summary = storage
            .session_summary("s1")
            .expect("query")
            .expect("a summary");
        assert_eq!(summary.status, SessionStatus::Interrupted);
    }

    #[test]
    fn frames_and_events_become_their_messages() {
        let state = message(
            "s1",
            Output::State(StateFrame {
                step: 4,
                time: 4.0 / 60.0,
                seq: 9,
                joints: Default::default(),
                tip: [1.0, 2.0, 3.0],
                bodies: Vec::new(),
            }),
        );
        assert!(matches!(
            state,
            ServerMsg::State {
                step: 4,
                seq: 9,
                ..
            }
        ));
        let event = SimEvent::Ended {
            reason: crate::sim::EndReason::TimeUp,
        };
        let msg = message(
            "s1",
            Output::Event {
                step: 7,
                time: 0.1,
                event,
            },
        );
        assert_eq!(
            msg,
            ServerMsg::Event {
                v: VERSION,
                step: 7,
                time: 0.1,
                event
            }
        );
    }
}
