//! Running one headless session to its end with a scripted operator, and
//! recording it at Vortex's rate (1 Hz), as real demonstrations are.

use serde::Serialize;

use crate::operators::{ScriptedOperator, SkillProfile, Style};
use crate::sim::{EndReason, Metrics, SimEvent};
use crate::sim::{Sim, SimConfig, SimError};

/// Simulated time between two recorded samples, s: 1 Hz, the rate of real
/// Vortex exports. Synthetic sessions last minutes, and 120 of them at the
/// live server's 10 Hz would be 0.4 million stored samples for the same
/// information the scorer reads at 1 Hz (it resamples every source to 1 Hz).
/// The last step is always recorded.
pub const SAMPLE_PERIOD: f64 = 1.0;

/// Result of a headless session: the `excaval simulate --json` object.
#[derive(Debug, Clone, Serialize)]
pub struct SessionSummary {
    /// Operator name (a style name, or a population operator's id).
    pub operator: String,
    /// Course seed.
    pub seed: u64,
    /// Physics steps taken.
    pub steps: u64,
    /// How it ended: `completed`, `time_up`, `failed` (the exercise's
    /// pole-touch limit) or `ended` (the operator gave up).
    pub status: String,
    /// Final value of every metric, by Vortex name.
    pub summary: Metrics,
    /// Final rubric total (0 best … −100).
    pub score: f64,
    /// Whether this is an expert session: the course completed and the
    /// rubric total above −25.
    pub expert: bool,
    /// Rubric deductions by rule.
    pub breakdown: Vec<crate::rubric::Deduction>,
}

impl SessionSummary {
    /// The rubric total as a rank: a failed exercise (`status` `failed`)
    /// below every session that did not fail, whatever its total, as
    /// Vortex's Fail stands below any Pass; otherwise the total. What a
    /// skill–rubric correlation ranks (`excaval simulate`, issue #13 §3).
    pub fn rubric_rank(&self) -> f64 {
        if self.status == "failed" {
            // Totals lie in [−100, 0]: every failed one lands below −1,000.
            self.score - 1000.0
        } else {
            self.score
        }
    }
}

/// One stored sample: every metric at one scoring step.
#[derive(Debug, Clone, PartialEq)]
pub struct RecordedSample {
    /// Physics step.
    pub step: u64,
    /// Simulated time, s.
    pub time: f64,
    /// The metrics.
    pub metrics: Metrics,
}

/// One stored event.
#[derive(Debug, Clone, PartialEq)]
pub struct RecordedEvent {
    /// Physics step.
    pub step: u64,
    /// Simulated time, s.
    pub time: f64,
    /// The event.
    pub event: SimEvent,
}

/// What a session leaves behind besides its summary: samples (with the
/// running rubric total) at the scoring rate and at the last step, and
/// every event.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Recording {
    /// Samples in time order.
    pub samples: Vec<RecordedSample>,
    /// Events in time order.
    pub events: Vec<RecordedEvent>,
}

/// Drive the default course from `seed` with the named `style` until the
/// session ends.
pub fn run(config: SimConfig, style: Style, seed: u64) -> Result<SessionSummary, SimError> {
    let sim = Sim::new(config, seed)?;
    let op = ScriptedOperator::new(style, sim.course());
    let (summary, _) = drive(sim, op, style.name(), None);
    Ok(summary)
}

/// Drive the course of `course_seed` with an operator of `profile` (its
/// noise and lapses seeded by `operator_seed`) until the session ends,
/// recording it.
pub fn run_profile(
    config: SimConfig,
    name: &str,
    profile: &SkillProfile,
    course_seed: u64,
    operator_seed: u64,
) -> Result<(SessionSummary, Recording), SimError> {
    run_sampled(
        config,
        name,
        profile,
        course_seed,
        operator_seed,
        SAMPLE_PERIOD,
    )
}

/// [`run_profile`], recorded every `period` s of simulated time instead of
/// at Vortex's 1 Hz (e.g. 0.1 s: the live rate of score frames).
pub fn run_sampled(
    config: SimConfig,
    name: &str,
    profile: &SkillProfile,
    course_seed: u64,
    operator_seed: u64,
    period: f64,
) -> Result<(SessionSummary, Recording), SimError> {
    profile
        .validate()
        .map_err(|why| SimError::Config(format!("skill profile: {why}")))?;
    let sim = Sim::new(config, course_seed)?;
    let op = ScriptedOperator::with_profile(profile.clone(), sim.course(), operator_seed);
    Ok(drive(sim, op, name, Some(period)))
}

fn drive(
    mut sim: Sim,
    mut op: ScriptedOperator,
    name: &str,
    record_every: Option<f64>,
) -> (SessionSummary, Recording) {
    let record = record_every.is_some();
    let mut rec = Recording::default();
    let mut reason = EndReason::Completed;
    let mut gave_up = false;
    let every = ((record_every.unwrap_or(SAMPLE_PERIOD) / sim.config().dt).round() as u64).max(1);
    loop {
        let sp = op.act_in(&sim);
        if op.gave_up() {
            gave_up = true;
            // The session ends where it stands: its last step is recorded.
            let out = sim.output();
            if record && rec.samples.last().is_none_or(|s| s.step != out.step) {
                rec.samples.push(RecordedSample {
                    step: out.step,
                    time: out.time,
                    metrics: out.metrics.clone(),
                });
            }
            break;
        }
        let out = sim.step(&sp);
        if record {
            for e in &out.events {
                rec.events.push(RecordedEvent {
                    step: out.step,
                    time: out.time,
                    event: *e,
                });
            }
            if out.step % every == 0 || out.done {
                rec.samples.push(RecordedSample {
                    step: out.step,
                    time: out.time,
                    metrics: out.metrics.clone(),
                });
            }
        }
        if let Some(r) = out.events.iter().find_map(|e| match e {
            SimEvent::Ended { reason } => Some(*reason),
            _ => None,
        }) {
            reason = r;
        }
        if out.done {
            break;
        }
    }
    let a = sim.assessment();
    let completed = !gave_up && reason == EndReason::Completed;
    let summary = SessionSummary {
        operator: name.to_string(),
        seed: sim.course().seed,
        steps: sim.output().step,
        status: if completed {
            "completed"
        } else if gave_up {
            "ended"
        } else if reason == EndReason::Failed {
            "failed"
        } else {
            "time_up"
        }
        .to_string(),
        summary: sim.output().metrics.clone(),
        score: a.total,
        // Expert: the course completed with a total above the threshold.
        expert: sim.rubric().is_expert_session(completed, a.total),
        breakdown: a.breakdown,
    };
    (summary, rec)
}
