//! A tick thread's fixed-tick loop: take in the sessions the builder
//! built, sleep to the next deadline, tick every session that is due, then
//! deliver the round's outputs and let go of the sessions that ended.
//!
//! The loop holds the when ([`super::schedule`]); what a tick does is the
//! session's ([`super::session`]), and where its outputs go the outbox's
//! ([`super::outbox`]).

use std::sync::atomic::Ordering;
use std::sync::{mpsc as std_mpsc, TryLockError};
use std::time::Instant;

use super::outbox::{self, Link};
use super::schedule::{Beat, Schedule};
use super::session::{Handover, Output, Session, TickInput};
use super::{LiveConfig, LiveStats, NewSession};
use crate::storage::{SessionStatus, Writer};

/// What a tick thread is told.
pub(crate) enum Command {
    /// Run this session, built by the builder thread.
    Adopt(Box<Live>),
    /// End every session as `interrupted`, answer, and stop.
    Shutdown(std_mpsc::Sender<()>),
}

/// A running session: its state machine, its way out, and the outputs of
/// this round not yet delivered.
pub(crate) struct Live {
    session: Session,
    link: Link,
    /// Reused round after round: after the first few ticks a round
    /// allocates nothing for its outputs.
    outputs: Vec<Output>,
}

impl Live {
    /// A session built and announced (its `welcome` sent), ready to tick.
    pub(crate) fn new(session: Session, link: Link) -> Self {
        Self {
            session,
            link,
            outputs: Vec::new(),
        }
    }

    /// One tick: read the input slot, run the session, hand the controls
    /// after a restart to its successor.
    fn tick(&mut self) {
        // Never wait for the input slot: its other user is a low-priority
        // I/O thread that may be preempted while holding it. Held (rare,
        // for nanoseconds), this tick keeps the setpoints read last and the
        // quiet count where it is; controls wait a tick.
        let read = match self.link.new.input.try_lock() {
            Ok(mut input) => {
                let fresh = std::mem::take(&mut input.fresh).then_some(input.seq);
                Some((input.setpoints, fresh, std::mem::take(&mut input.controls)))
            }
            Err(TryLockError::WouldBlock) => None,
            Err(TryLockError::Poisoned(_)) => {
                self.session
                    .end(SessionStatus::Interrupted, &mut self.outputs);
                return;
            }
        };
        let input = match &read {
            Some((setpoints, fresh, controls)) => TickInput::Read {
                setpoints: *setpoints,
                fresh: *fresh,
                controls,
            },
            None => TickInput::Busy,
        };
        let handover = self.session.tick(input, &mut self.outputs);
        if let (Some(Handover(from)), Some((_, _, controls))) = (handover, &read) {
            let rest = controls.get(from..).unwrap_or_default();
            // The one wait on the input slot, and only when a restart
            // leaves controls behind: they go before anything queued since.
            if !rest.is_empty() {
                if let Ok(mut input) = self.link.new.input.lock() {
                    input.controls.splice(0..0, rest.iter().copied());
                }
            }
        }
    }

    /// Store and send this round's outputs; false when the client cannot
    /// keep up.
    fn deliver(&mut self, writer: &Writer, stats: &LiveStats) -> bool {
        outbox::deliver(
            self.session.id(),
            &mut self.outputs,
            &self.link,
            writer,
            stats,
        )
    }

    /// End the session now as `status` and deliver its end (a full queue
    /// loses only the summary: the session is stored whole).
    pub(crate) fn end_now(&mut self, status: SessionStatus, writer: &Writer, stats: &LiveStats) {
        self.session.end(status, &mut self.outputs);
        self.deliver(writer, stats);
    }
}

/// A session on this thread and its place in the schedule.
struct Running {
    beat: Beat,
    live: Live,
}

/// The loop of one tick thread, until [`Command::Shutdown`] (or the hub is
/// gone). Restarted sessions go back to the `builder` for their successor.
pub(crate) fn run(
    rx: &std_mpsc::Receiver<Command>,
    config: &LiveConfig,
    writer: &Writer,
    stats: &LiveStats,
    builder: &std_mpsc::Sender<NewSession>,
) {
    let schedule = Schedule::new(Schedule::period_of(config), Instant::now());
    let mut sessions: Vec<Running> = Vec::new();
    loop {
        loop {
            match rx.try_recv() {
                Ok(Command::Adopt(live)) => {
                    let beat = schedule.place(sessions.iter().map(|s| &s.beat), Instant::now());
                    sessions.push(Running { beat, live: *live });
                }
                Ok(Command::Shutdown(ack)) => {
                    for s in &mut sessions {
                        s.live.end_now(SessionStatus::Interrupted, writer, stats);
                    }
                    let _ = ack.send(());
                    return;
                }
                Err(std_mpsc::TryRecvError::Empty) => break,
                Err(std_mpsc::TryRecvError::Disconnected) => return,
            }
        }
        let now = Instant::now();
        let wake = schedule.wake_at(sessions.iter().map(|s| &s.beat), now);
        if wake > now {
            std::thread::sleep(wake - now);
        }
        for s in &mut sessions {
            if schedule.take_due(&mut s.beat, Instant::now(), stats) {
                s.live.tick();
            }
        }
        // The round's output, after the round.
        for s in &mut sessions {
            if !s.live.deliver(writer, stats) && s.live.session.is_live() {
                stats.overflowed.fetch_add(1, Ordering::Relaxed);
                s.live.end_now(SessionStatus::Interrupted, writer, stats);
            }
        }
        let mut k = 0;
        while k < sessions.len() {
            if sessions[k].live.session.is_live() {
                k += 1;
                continue;
            }
            let s = sessions.remove(k);
            if s.live.session.restarting() {
                // Rebuilt off this thread; a send fails only at shutdown.
                let _ = builder.send(s.live.link.new);
            }
        }
    }
}
