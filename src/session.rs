//! Running one headless session to its end with a scripted operator.

use serde::Serialize;

use crate::operators::{ScriptedOperator, Style};
use crate::sim::{Sim, SimConfig, SimError};

/// Result of a headless session: the `excaval simulate --json` object.
#[derive(Debug, Clone, Serialize)]
pub struct SessionSummary {
    /// Operator style name.
    pub operator: String,
    /// Course seed.
    pub seed: u64,
    /// Physics steps taken.
    pub steps: u64,
    /// Final value of every metric, by Vortex name.
    pub summary: crate::sim::Metrics,
    /// Final rubric total (0 best … −100).
    pub score: f64,
    /// Whether this is an expert session: the course completed and the
    /// rubric total above −25.
    pub expert: bool,
    /// Rubric deductions by rule.
    pub breakdown: Vec<crate::rubric::Deduction>,
}

/// Drive the default course from `seed` with `style` until the session ends.
pub fn run(config: SimConfig, style: Style, seed: u64) -> Result<SessionSummary, SimError> {
    let mut sim = Sim::new(config, seed)?;
    let mut op = ScriptedOperator::new(style, sim.course());
    loop {
        let sp = op.act_in(&sim);
        if sim.step(&sp).done {
            break;
        }
    }
    let a = sim.assessment();
    Ok(SessionSummary {
        operator: style.name().to_string(),
        seed,
        steps: sim.output().step,
        summary: sim.output().metrics.clone(),
        score: a.total,
        // Expert: the course completed with a total above the threshold.
        expert: sim.next_gate() >= sim.course().gates.len() && sim.rubric().is_expert(a.total),
        breakdown: a.breakdown,
    })
}
