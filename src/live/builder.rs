//! The builder: constructs each new (or restarted) session off the tick
//! threads and hands it to them in turn.
//!
//! Why a thread of its own: a simulator takes about 2 ms to build, which
//! on a tick thread would make every session of that thread late. The
//! builder runs at the I/O niceness, below the tick threads'.

use std::sync::atomic::Ordering;
use std::sync::mpsc as std_mpsc;

use super::outbox::{self, Link};
use super::session::{Cadence, Session};
use super::worker::{Command, Live};
use super::{LiveConfig, LiveStats, NewSession};
use crate::identity::random_id;
use crate::sim::Sim;
use crate::storage::{SessionStatus, Writer};

/// Build every session that arrives on `rx` and give it to the next of
/// `workers`, until the hub is gone.
pub(crate) fn run(
    rx: &std_mpsc::Receiver<NewSession>,
    config: &LiveConfig,
    writer: &Writer,
    workers: &[std_mpsc::Sender<Command>],
    stats: &LiveStats,
) {
    let mut next = 0usize;
    while let Ok(new) = rx.recv() {
        let Some(mut live) = build(new, config, writer) else {
            continue;
        };
        stats.live_sessions.fetch_add(1, Ordering::Relaxed);
        let Some(worker) = workers.get(next % workers.len().max(1)) else {
            live.end_now(SessionStatus::Interrupted, writer, stats);
            continue;
        };
        next = next.wrapping_add(1);
        // The workers have shut down: end the session as interrupted.
        if let Err(std_mpsc::SendError(Command::Adopt(mut live))) =
            worker.send(Command::Adopt(Box::new(live)))
        {
            live.end_now(SessionStatus::Interrupted, writer, stats);
        }
    }
}

/// A session for `new`: its simulator, scorer stream, pilot (when
/// piloted), records and `welcome`. `None` (the client told) when the
/// simulator or the pilot cannot be built.
fn build(new: NewSession, config: &LiveConfig, writer: &Writer) -> Option<Live> {
    let sim = match Sim::new(config.sim.clone(), new.seed) {
        Ok(sim) => sim,
        Err(e) => {
            // The cause goes to the log; the client learns only that it failed.
            tracing::error!(error = %e, trainee = %new.trainee_id, "could not start the simulator");
            outbox::not_started(&new);
            return None;
        }
    };
    let pilot = match &new.pilot {
        Some(policy) => {
            match super::autopilot::Autopilot::new(policy, sim.course().clone(), sim.config().dt) {
                Ok(p) => Some(p),
                Err(e) => {
                    // Checked when the server loaded it: not the client's fault.
                    tracing::error!(error = %e, policy = %policy.name, "could not start the pilot");
                    outbox::not_started(&new);
                    return None;
                }
            }
        }
        None => None,
    };
    let mut session = Session::new(random_id(), sim, new_stream(config), Cadence::from(config));
    if let Some(p) = pilot {
        session = session.with_pilot(p);
    }
    let link = Link {
        new,
        token: random_id(),
    };
    outbox::opened(&session, &link, writer);
    Some(Live::new(session, link))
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
