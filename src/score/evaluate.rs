//! Validation of the learned scorer on held-out operators: does the learned
//! session score separate experts from novices (AUROC), and does it rank
//! sessions like the rubric (Spearman ρ)?

use serde::Serialize;

use super::{ScoreError, Scorer};
use crate::sim::Metrics;
use crate::stats::{auroc, percentiles, spearman};

/// A session to evaluate.
#[derive(Debug, Clone)]
pub struct LabelledSession {
    /// Session id.
    pub id: String,
    /// Operator (trainee) id.
    pub operator: String,
    /// Rubric total (0 best … −100).
    pub rubric: f64,
    /// Whether it completed the course (the expert rule needs it).
    pub completed: bool,
    /// Samples `(time s, metrics)` in time order.
    pub samples: Vec<(f64, Metrics)>,
}

/// One evaluated session.
#[derive(Debug, Clone, Serialize)]
pub struct EvaluatedSession {
    /// Session id.
    pub session: String,
    /// Operator id.
    pub operator: String,
    /// Expert: rubric total above −25.
    pub expert: bool,
    /// Rubric total.
    pub rubric: f64,
    /// Session dynamic display score.
    pub dynamic: f64,
    /// Session safety display score.
    pub safety: f64,
    /// Session learned score (mean of the two).
    pub learned: f64,
}

/// The figures.
#[derive(Debug, Clone, Serialize)]
pub struct Evaluation {
    /// Held-out sessions evaluated.
    pub sessions: usize,
    /// Of which expert sessions.
    pub experts: usize,
    /// Sessions skipped because their operator was trained on.
    pub trained_on: usize,
    /// AUROC of the learned session score, expert vs novice.
    pub auroc: Option<f64>,
    /// AUROC of the dynamic score alone.
    pub auroc_dynamic: Option<f64>,
    /// AUROC of the safety score alone.
    pub auroc_safety: Option<f64>,
    /// Spearman ρ between the learned and the rubric score.
    pub spearman: Option<f64>,
    /// Mean session dynamic score of expert sessions.
    pub expert_mean_dynamic: f64,
    /// Mean session safety score of expert sessions.
    pub expert_mean_safety: f64,
    /// Median session learned score of novice sessions.
    pub novice_median_learned: f64,
    /// Per-step dynamic score of experts: 10th, 25th, 50th, 75th, 90th
    /// percentile.
    pub expert_steps_dynamic: [f64; 5],
    /// The same for novices.
    pub novice_steps_dynamic: [f64; 5],
    /// Per-step safety score of experts, same percentiles.
    pub expert_steps_safety: [f64; 5],
    /// The same for novices.
    pub novice_steps_safety: [f64; 5],
    /// Every session.
    pub per_session: Vec<EvaluatedSession>,
}

const Q: [f64; 5] = [0.1, 0.25, 0.5, 0.75, 0.9];

/// Evaluate `sessions` whose operator the models were not trained on.
pub fn evaluate(scorer: &Scorer, sessions: &[LabelledSession]) -> Result<Evaluation, ScoreError> {
    let trained: &[String] = &scorer.manifest().training.train_operators;
    let mut per_session = Vec::new();
    let (mut steps_e, mut steps_n) = ((Vec::new(), Vec::new()), (Vec::new(), Vec::new()));
    let mut trained_on = 0;
    for s in sessions {
        if trained.contains(&s.operator) {
            trained_on += 1;
            continue;
        }
        let score = scorer.score_session(&s.samples)?;
        let expert = crate::Rubric::arc_swipe().is_expert_session(s.completed, s.rubric);
        let into = if expert { &mut steps_e } else { &mut steps_n };
        into.0.extend(score.steps.iter().map(|p| p.dynamic));
        into.1.extend(score.steps.iter().map(|p| p.safety));
        per_session.push(EvaluatedSession {
            session: s.id.clone(),
            operator: s.operator.clone(),
            expert,
            rubric: s.rubric,
            dynamic: score.dynamic,
            safety: score.safety,
            learned: score.learned,
        });
    }
    let labels: Vec<bool> = per_session.iter().map(|s| s.expert).collect();
    let col = |f: fn(&EvaluatedSession) -> f64| per_session.iter().map(f).collect::<Vec<f64>>();
    let mean = |v: Vec<f64>| {
        if v.is_empty() {
            0.0
        } else {
            v.iter().sum::<f64>() / v.len() as f64
        }
    };
    let experts: Vec<&EvaluatedSession> = per_session.iter().filter(|s| s.expert).collect();
    let novices: Vec<f64> = per_session
        .iter()
        .filter(|s| !s.expert)
        .map(|s| s.learned)
        .collect();
    Ok(Evaluation {
        sessions: per_session.len(),
        experts: experts.len(),
        trained_on,
        auroc: auroc(&col(|s| s.learned), &labels),
        auroc_dynamic: auroc(&col(|s| s.dynamic), &labels),
        auroc_safety: auroc(&col(|s| s.safety), &labels),
        spearman: spearman(&col(|s| s.learned), &col(|s| s.rubric)),
        expert_mean_dynamic: mean(experts.iter().map(|s| s.dynamic).collect()),
        expert_mean_safety: mean(experts.iter().map(|s| s.safety).collect()),
        novice_median_learned: percentiles(&novices, [0.5])[0],
        expert_steps_dynamic: percentiles(&steps_e.0, Q),
        novice_steps_dynamic: percentiles(&steps_n.0, Q),
        expert_steps_safety: percentiles(&steps_e.1, Q),
        novice_steps_safety: percentiles(&steps_n.1, Q),
        per_session,
    })
}

impl Evaluation {
    /// The report as Markdown.
    pub fn markdown(&self, title: &str) -> String {
        let f = |v: Option<f64>| v.map_or("—".to_string(), |v| format!("{v:.3}"));
        let q = |v: &[f64; 5]| {
            v.iter()
                .map(|x| format!("{x:.0}"))
                .collect::<Vec<_>>()
                .join(" / ")
        };
        let mut out = format!(
            "# {title}\n\nWritten by `excaval evaluate`. Held-out operators only.\n\n\
             | figure | value |\n|---|---|\n\
             | sessions (experts) | {} ({}) |\n| AUROC learned | {} |\n| AUROC dynamic | {} |\n\
             | AUROC safety | {} |\n| Spearman ρ learned vs rubric | {} |\n\
             | expert mean dynamic / safety | {:.1} / {:.1} |\n| novice median learned | {:.1} |\n\n\
             Per-step display scores, 10th / 25th / 50th / 75th / 90th percentile:\n\n\
             | | dynamic | safety |\n|---|---|---|\n| experts | {} | {} |\n| novices | {} | {} |\n\n\
             | session | operator | expert | rubric | dynamic | safety | learned |\n|---|---|---|---|---|---|---|\n",
            self.sessions, self.experts, f(self.auroc), f(self.auroc_dynamic), f(self.auroc_safety),
            f(self.spearman), self.expert_mean_dynamic, self.expert_mean_safety, self.novice_median_learned,
            q(&self.expert_steps_dynamic), q(&self.expert_steps_safety),
            q(&self.novice_steps_dynamic), q(&self.novice_steps_safety),
        );
        let mut rows: Vec<&EvaluatedSession> = self.per_session.iter().collect();
        rows.sort_by(|a, b| b.learned.total_cmp(&a.learned));
        for s in rows {
            out.push_str(&format!(
                "| {} | {} | {} | {:.0} | {:.1} | {:.1} | {:.1} |\n",
                s.session, s.operator, s.expert, s.rubric, s.dynamic, s.safety, s.learned
            ));
        }
        out
    }
}
