//! One live session as a pure state machine: what the client asked for
//! (setpoints, controls) goes in, [`Sim::step`] runs, and what the session
//! produced comes out as a list of [`Output`]s. A piloted session takes its
//! setpoints from its [`Autopilot`] instead (the client's controls still
//! apply) and ends as `ended` once the policy is done.
//!
//! Why pure: this is the world update of a game server. It knows no
//! channel, thread, clock or database, so every rule of a session (pause,
//! quiet, end, restart, the reporting cadence, how it ends) is tested here
//! without a tick thread, and the tick driver ([`super::worker`]) and the
//! delivery ([`super::outbox`]) stay free of session rules.

use super::autopilot::Autopilot;
use super::{Control, LiveConfig};
use crate::rubric::Deduction;
use crate::score::{ScoreStream, SessionScore, StepScore};
use crate::sim::{BodyPose, EndReason, JointState, Metrics, Setpoints, Sim, SimEvent};
use crate::storage::SessionStatus;

/// How often a session reports and when a silent client's setpoints fall
/// to zero, in physics steps (from [`LiveConfig`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) struct Cadence {
    /// A `state` frame every this many steps.
    pub state_every: u64,
    /// A `score` frame (and a stored sample) every this many steps.
    pub score_every: u64,
    /// Steps without fresh setpoints after which they fall to zero.
    pub quiet_steps: u64,
}

impl From<&LiveConfig> for Cadence {
    fn from(c: &LiveConfig) -> Self {
        Self {
            state_every: c.state_every,
            score_every: c.score_every,
            quiet_steps: c.quiet_steps,
        }
    }
}

/// What the tick driver found in the session's input slot this tick.
#[derive(Debug, Clone, Copy)]
pub(crate) enum TickInput<'a> {
    /// The slot was read.
    Read {
        /// The latest setpoints (fresh or not).
        setpoints: Setpoints,
        /// `Some(seq)` when the client sent setpoints since the last read.
        fresh: Option<u64>,
        /// Controls queued since the last read, in order.
        controls: &'a [Control],
    },
    /// The slot was busy (the driver never waits for it): the setpoints
    /// read last hold, the quiet count stays where it is, controls wait.
    Busy,
}

/// The controls of a tick that belong to the successor of a restarted
/// session: those of [`TickInput::Read`]'s `controls` from this index on.
#[must_use]
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) struct Handover(pub usize);

/// Something a session produced; [`super::outbox`] turns each into its
/// protocol message and storage writes.
#[derive(Debug)]
pub(crate) enum Output {
    /// A `state` frame (the latest wins on the way to the client).
    State(StateFrame),
    /// A `score` frame, stored with a sample of the metrics.
    Score(ScoreFrame),
    /// Something happened in the simulation.
    Event {
        /// Physics step.
        step: u64,
        /// Simulated time, s.
        time: f64,
        /// What.
        event: SimEvent,
    },
    /// The session ended; always the last output of a session.
    Ended(Ending),
}

/// The kinematic state after a step.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct StateFrame {
    /// Physics step.
    pub step: u64,
    /// Simulated time, s.
    pub time: f64,
    /// Latest setpoint sequence number applied.
    pub seq: u64,
    /// Swing, boom, stick, bucket.
    pub joints: [JointState; 4],
    /// Bucket teeth, world, m.
    pub tip: [f64; 3],
    /// Pose of every moving body.
    pub bodies: Vec<BodyPose>,
}

/// The scores after a step.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct ScoreFrame {
    /// Physics step.
    pub step: u64,
    /// Simulated time, s.
    pub time: f64,
    /// Rubric running total.
    pub rubric: f64,
    /// Change since the previous score frame.
    pub delta: f64,
    /// The latest learned score, if any.
    pub learned: Option<StepScore>,
    /// Every metric.
    pub metrics: Metrics,
}

/// How a session ended and what it comes to.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct Ending {
    /// Final status.
    pub status: SessionStatus,
    /// Ended by a `restart`: a successor follows on the same channels and
    /// seed.
    pub restart: bool,
    /// Physics steps.
    pub steps: u64,
    /// Simulated time, s.
    pub time: f64,
    /// Final rubric total.
    pub score: f64,
    /// Completed with a rubric total above the expert threshold.
    pub expert: bool,
    /// Rubric deductions by rule.
    pub breakdown: Vec<Deduction>,
    /// Final metrics.
    pub metrics: Metrics,
    /// The learned scores of the whole session (`None` rubric-only).
    pub learned: Option<SessionScore>,
}

/// One trainee's session: the simulator and everything that decides what
/// it is fed and what it reports.
pub(crate) struct Session {
    /// Session id (logs only: the state machine needs no identity).
    id: String,
    sim: Sim,
    cadence: Cadence,
    /// The learned scorer's stream of this session.
    scoring: Option<ScoreStream>,
    /// Every learned score so far (the latest is the one shown).
    learned_steps: Vec<StepScore>,
    paused: bool,
    /// Reads of the input slot since the client last sent setpoints.
    quiet: u64,
    /// Setpoints read from the input slot last.
    setpoints: Setpoints,
    seq: u64,
    /// Rubric total of the previous score frame.
    last_score: f64,
    status: SessionStatus,
    restart: bool,
    /// The policy driving it instead of the client's setpoints, if any.
    pilot: Option<Autopilot>,
}

impl Session {
    /// The learned scorer's model configuration, when there is a scorer.
    pub(crate) fn model_config(&self) -> Option<crate::score::ModelConfig> {
        self.scoring.as_ref().map(|s| s.scorer().config())
    }

    /// A live session on `sim`, scored by `scoring` when there is a scorer.
    pub(crate) fn new(
        id: String,
        sim: Sim,
        scoring: Option<ScoreStream>,
        cadence: Cadence,
    ) -> Self {
        Self {
            id,
            sim,
            cadence,
            scoring,
            learned_steps: Vec::new(),
            paused: false,
            quiet: 0,
            setpoints: Setpoints::default(),
            seq: 0,
            last_score: 0.0,
            status: SessionStatus::Live,
            restart: false,
            pilot: None,
        }
    }

    /// The session driven by `pilot`: the client's setpoints are ignored
    /// (its controls still apply), and it ends as `ended` once the pilot
    /// is done.
    pub(crate) fn with_pilot(self, pilot: Autopilot) -> Self {
        Self {
            pilot: Some(pilot),
            ..self
        }
    }

    /// The name of the policy driving it, if one does.
    pub(crate) fn pilot_name(&self) -> Option<&str> {
        self.pilot.as_ref().map(Autopilot::name)
    }

    /// Session id.
    pub(crate) fn id(&self) -> &str {
        &self.id
    }

    /// The simulator (read only).
    pub(crate) fn sim(&self) -> &Sim {
        &self.sim
    }

    /// The reporting cadence.
    pub(crate) fn cadence(&self) -> Cadence {
        self.cadence
    }

    /// [`SessionStatus::Live`] until it ends (the driver needs only
    /// [`Session::is_live`]; the ending carries the status out).
    #[cfg(test)]
    pub(crate) fn status(&self) -> SessionStatus {
        self.status
    }

    /// Whether it is still running.
    pub(crate) fn is_live(&self) -> bool {
        self.status == SessionStatus::Live
    }

    /// Whether it ended by a `restart` (a successor follows).
    pub(crate) fn restarting(&self) -> bool {
        self.restart
    }

    /// One tick: apply `input`, step unless paused, and push what came of
    /// it onto `out` (the caller's buffer, reused tick after tick, so a
    /// tick allocates nothing for its outputs). After the session has
    /// ended, a tick does nothing.
    pub(crate) fn tick(&mut self, input: TickInput<'_>, out: &mut Vec<Output>) -> Option<Handover> {
        if !self.is_live() {
            return None;
        }
        let controls = match input {
            TickInput::Read {
                setpoints,
                fresh,
                controls,
            } => {
                if let Some(seq) = fresh {
                    self.quiet = 0;
                    // A piloted session applies none of the client's.
                    if self.pilot.is_none() {
                        self.seq = seq;
                    }
                }
                self.setpoints = setpoints;
                Some(controls)
            }
            TickInput::Busy => None,
        };
        for (k, c) in controls.unwrap_or_default().iter().enumerate() {
            match c {
                Control::Pause => self.paused = true,
                Control::Resume => self.paused = false,
                Control::End => {
                    self.end(SessionStatus::Ended, out);
                    return None;
                }
                Control::Detach => {
                    self.end(SessionStatus::Interrupted, out);
                    return None;
                }
                Control::Restart => {
                    // Ends this attempt; its successor (same seed and
                    // channels) gets the controls after it, less the
                    // restarts right behind this one: a burst of restarts
                    // is one restart.
                    self.restart = true;
                    self.end(SessionStatus::Ended, out);
                    let rest = &controls.unwrap_or_default()[k + 1..];
                    let repeats = rest.iter().take_while(|c| **c == Control::Restart).count();
                    return Some(Handover(k + 1 + repeats));
                }
            }
        }
        if self.paused {
            return None;
        }
        // A busy slot is no evidence of a silent client.
        if controls.is_some() {
            self.quiet += 1;
        }
        let setpoints = if let Some(pilot) = self.pilot.as_mut() {
            pilot.setpoints(self.sim.output())
        } else if self.quiet > self.cadence.quiet_steps {
            Setpoints::default()
        } else {
            self.setpoints
        };
        self.sim.step(&setpoints);
        self.report(out);
        // A piloted session ends as an `end` would end it, once its policy
        // is done (unless the step just taken ended it already).
        if self.is_live()
            && self
                .pilot
                .as_ref()
                .is_some_and(|p| p.done(self.sim.output().time))
        {
            self.end(SessionStatus::Ended, out);
        }
        None
    }

    /// The outputs of the step just taken, and the end when it was the last.
    fn report(&mut self, out: &mut Vec<Output>) {
        let o = self.sim.output();
        let (step, time, done) = (o.step, o.time, o.done);
        out.extend(o.events.iter().map(|event| Output::Event {
            step,
            time,
            event: *event,
        }));
        if step % self.cadence.state_every == 0 {
            out.push(Output::State(StateFrame {
                step,
                time,
                seq: self.seq,
                joints: o.joints,
                tip: o.tip,
                bodies: o.bodies.clone(),
            }));
        }
        if step % self.cadence.score_every == 0 || done {
            self.learn();
            let learned = self.learned_steps.last().cloned();
            let metrics = self.sim.output().metrics.clone();
            let rubric = metrics.score;
            let delta = rubric - self.last_score;
            self.last_score = rubric;
            out.push(Output::Score(ScoreFrame {
                step,
                time,
                rubric,
                delta,
                learned,
                metrics,
            }));
        }
        if done {
            let reason = self.sim.output().events.iter().find_map(|e| match e {
                SimEvent::Ended { reason } => Some(*reason),
                _ => None,
            });
            let status = match reason {
                Some(EndReason::TimeUp) => SessionStatus::TimeUp,
                Some(EndReason::Failed) => SessionStatus::Failed,
                _ => SessionStatus::Completed,
            };
            self.end(status, out);
        }
    }

    /// Push the latest sample to the learned scorer.
    fn learn(&mut self) {
        let Some(stream) = self.scoring.as_mut() else {
            return;
        };
        let o = self.sim.output();
        match stream.push_all(o.time, &o.metrics) {
            Ok(scores) => self.learned_steps.extend(scores),
            Err(e) => {
                // A scorer failure costs the learned score, never the session.
                tracing::error!(error = %e, session = %self.id, "learned scorer");
                self.scoring = None;
            }
        }
    }

    /// End the session now as `status` (the driver's ends: the client
    /// could not keep up, the server stops, the input slot is poisoned);
    /// pushes [`Output::Ended`]. Ending an ended session does nothing.
    pub(crate) fn end(&mut self, status: SessionStatus, out: &mut Vec<Output>) {
        if !self.is_live() {
            return;
        }
        self.status = status;
        let o = self.sim.output();
        let a = self.sim.assessment();
        // An expert session is a completed one above the rubric's threshold:
        // a session ended after two seconds with no deduction is not expert.
        let expert = self
            .sim
            .rubric()
            .is_expert_session(status == SessionStatus::Completed, a.total);
        let learned = self
            .scoring
            .is_some()
            .then(|| crate::score::summarise(std::mem::take(&mut self.learned_steps)));
        out.push(Output::Ended(Ending {
            status,
            restart: self.restart,
            steps: o.step,
            time: o.time,
            score: a.total,
            expert,
            breakdown: a.breakdown,
            metrics: o.metrics.clone(),
            learned,
        }));
    }
}

#[cfg(test)]
#[path = "session_tests.rs"]
mod tests;
