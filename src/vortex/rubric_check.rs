//! `excaval rubric-check`: a file's recorded per-step score deltas against
//! the rubric replayed over the same rows ([`crate::Rubric::replay`]'s
//! stream, nothing else), step by step.
//!
//! A file may lack a metric a rule reads (the shared Vortex export has no
//! `Average score per path`): that rule cannot be judged, and a step where
//! the file deducts more than the judged rules is *unexplained*. It is
//! charged to the unjudged rule that explains it with the fewest
//! occurrences (so the rubric's state follows the file's, and the floor
//! falls where the file's does), and reported apart from the
//! *mismatches*, the disagreements no unjudged rule can explain.

use serde::Serialize;

use crate::rubric::{Deduction, Rubric};
use crate::vortex::VortexSession;

/// Two deltas are equal within this, points (they are sums of whole
/// points written as decimals).
const POINTS_EPS: f64 = 1e-6;

/// One step where the file's delta is not the rubric's.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct StepMismatch {
    /// Row, 0-based within the session.
    pub row: usize,
    /// Its time step, s.
    pub time: f64,
    /// The file's delta, points.
    pub file: f64,
    /// The rubric's delta from the rules it could judge, points.
    pub rubric: f64,
    /// The judged rules that fired in this step.
    pub fired: Vec<Deduction>,
    /// For an unexplained step: the unjudged rules (their metrics) that
    /// explain the difference with the fewest occurrences; several when
    /// that is ambiguous. Empty for a mismatch.
    pub rules: Vec<String>,
}

/// One session's comparison.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SessionCheck {
    /// Session id.
    pub session: String,
    /// Rows compared.
    pub steps: usize,
    /// Rows whose delta the rubric reproduces.
    pub agreeing: usize,
    /// The file's total, points.
    pub file_total: f64,
    /// The rubric's total from the rules it could judge alone, points.
    pub recomputed: f64,
    /// Metrics rules read that the session lacks: those rules are not judged.
    pub not_judged: Vec<String>,
    /// Steps explained only by rules the file cannot judge.
    pub unexplained: Vec<StepMismatch>,
    /// Steps nothing explains.
    pub mismatches: Vec<StepMismatch>,
}

impl SessionCheck {
    /// Points of the unexplained steps (≤ 0: what the file deducts beyond
    /// the judged rules).
    pub fn unexplained_points(&self) -> f64 {
        self.unexplained
            .iter()
            .map(|m| m.file - m.rubric)
            .sum::<f64>()
            + 0.0
    }
}

/// A rule as a candidate for an unexplained step.
struct Unjudged {
    metric: String,
    points: f64,
    /// Most points it can deduct in a session.
    capacity: f64,
    /// Points charged to it so far.
    charged: f64,
}

impl Unjudged {
    /// The occurrences (thresholds crossed) that would deduct `amount`
    /// (> 0) in one step, or `None` if it cannot; `floored`: the file's
    /// total is at the floor after the step, so the rule may have deducted
    /// more than `amount`.
    fn occurrences(&self, amount: f64, floored: bool) -> Option<f64> {
        if self.points <= 0.0 || self.charged + amount > self.capacity + POINTS_EPS {
            return None;
        }
        let n = amount / self.points;
        if floored {
            Some(n.ceil().max(1.0))
        } else if (n - n.round()).abs() < POINTS_EPS && n.round() >= 1.0 {
            Some(n.round())
        } else {
            None
        }
    }
}

/// The rules of `rubric` whose metric `s` lacks.
fn unjudged(rubric: &Rubric, s: &VortexSession) -> Vec<Unjudged> {
    let counters = rubric
        .counter
        .iter()
        .map(|c| (&c.metric, c.points, f64::from(c.max_occurrences)));
    let thresholds = rubric
        .below
        .iter()
        .chain(&rubric.above)
        .map(|t| (&t.metric, t.points, t.thresholds.len() as f64));
    let repeating = rubric
        .repeating
        .iter()
        .map(|p| (&p.metric, p.points, f64::from(p.max_occurrences)));
    counters
        .chain(thresholds)
        .chain(repeating)
        .filter(|(m, _, _)| s.column(m).is_none())
        .map(|(m, points, n)| Unjudged {
            metric: m.clone(),
            points,
            capacity: points * n,
            charged: 0.0,
        })
        .collect()
}

/// Compare one session, or `None` when it has no score column.
pub fn check_session(s: &VortexSession, rubric: &Rubric) -> Option<SessionCheck> {
    let file = s.file_deltas()?;
    let mut candidates = unjudged(rubric, s);
    let mut state = rubric.start();
    let mut check = SessionCheck {
        session: s.id.clone(),
        steps: file.len(),
        agreeing: 0,
        file_total: file.iter().sum(),
        recomputed: s.assess(rubric).total,
        not_judged: candidates.iter().map(|c| c.metric.clone()).collect(),
        unexplained: Vec::new(),
        mismatches: Vec::new(),
    };
    let mut file_total = 0.0;
    for (row, (t, want)) in s.times.iter().zip(&file).enumerate() {
        file_total += want;
        let mut got = state.step(rubric, *t, |name| s.value(row, name));
        if row + 1 == file.len() {
            got = got.merge(state.finish(rubric, *t));
        }
        if (got.delta - want).abs() < POINTS_EPS {
            check.agreeing += 1;
            continue;
        }
        let amount = got.delta - want;
        let floored = (file_total - rubric.floor).abs() < POINTS_EPS;
        let fits: Vec<(f64, usize)> = if amount > 0.0 {
            candidates
                .iter()
                .enumerate()
                .filter_map(|(k, c)| c.occurrences(amount, floored).map(|n| (n, k)))
                .collect()
        } else {
            Vec::new()
        };
        let fewest = fits.iter().map(|f| f.0).fold(f64::INFINITY, f64::min);
        let best: Vec<usize> = fits.iter().filter(|f| f.0 == fewest).map(|f| f.1).collect();
        let mut m = StepMismatch {
            row,
            time: *t,
            file: *want,
            rubric: got.delta,
            fired: got.fired,
            rules: best.iter().map(|&k| candidates[k].metric.clone()).collect(),
        };
        match best.first() {
            Some(&k) => {
                // Follow the file: charge the difference to the likeliest
                // unjudged rule, so the next steps start from the file's total.
                candidates[k].charged += amount;
                state.charge(rubric, &candidates[k].metric, -amount);
                check.unexplained.push(m);
            }
            None => {
                m.rules.clear();
                check.mismatches.push(m);
            }
        }
    }
    Some(check)
}

/// Compare every session of a file that has a score column.
pub fn check_sessions(sessions: &[VortexSession], rubric: &Rubric) -> Vec<SessionCheck> {
    sessions
        .iter()
        .filter_map(|s| check_session(s, rubric))
        .collect()
}
