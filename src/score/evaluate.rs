//! Validation of the learned scorer on operators it never saw: does the
//! learned session score separate experts from novices (AUROC), and does it
//! rank sessions like the rubric (Spearman ρ)? Every figure with a 95 %
//! bootstrap interval over operators.

use serde::Serialize;

use super::{ScoreError, Scorer};
use crate::sim::Metrics;
use crate::stats::{auroc, bootstrap_interval, percentiles, spearman};

/// Bootstrap draws behind every interval of an [`Evaluation`].
pub const BOOTSTRAP_DRAWS: usize = 2000;

/// Where a session's first minute ends, s: the session averages settle over
/// it, so a dynamic score whose deficit lies only there says little about
/// the rest (issue #14); [`EvaluatedSession::dynamic_after_first_minute`].
pub const FIRST_MINUTE: f64 = 60.0;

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
    /// Mean dynamic display score of the points after [`FIRST_MINUTE`]
    /// (`None` for a session that ends before).
    pub dynamic_after_first_minute: Option<f64>,
}

/// The figures. `*_ci`: 95 % percentile bootstrap interval over operators
/// ([`BOOTSTRAP_DRAWS`] draws from [`EvaluateConfig::seed`]), `None` where
/// undefined.
#[derive(Debug, Clone, Serialize)]
pub struct Evaluation {
    /// Sessions evaluated (the test split's, on the training population).
    pub n_sessions: usize,
    /// Of which expert sessions.
    pub n_experts: usize,
    /// Operators evaluated (the bootstrap's groups).
    pub n_operators: usize,
    /// Seed of the bootstrap intervals.
    pub bootstrap_seed: u64,
    /// Bootstrap draws.
    pub bootstrap_draws: usize,
    /// What limits the figures, when something does (fewer than 2 expert
    /// or 2 other sessions: AUROC says little or nothing).
    pub note: Option<String>,
    /// Sessions skipped because their operator is in the train or tune
    /// split.
    pub trained_on: usize,
    /// AUROC of the learned session score, expert vs novice.
    pub auroc: Option<f64>,
    /// Its interval.
    pub auroc_ci: Option<[f64; 2]>,
    /// AUROC of the dynamic score alone.
    pub auroc_dynamic: Option<f64>,
    /// Its interval.
    pub auroc_dynamic_ci: Option<[f64; 2]>,
    /// AUROC of the safety score alone.
    pub auroc_safety: Option<f64>,
    /// Its interval.
    pub auroc_safety_ci: Option<[f64; 2]>,
    /// Spearman ρ between the learned and the rubric score.
    pub spearman: Option<f64>,
    /// Its interval.
    pub spearman_ci: Option<[f64; 2]>,
    /// Spearman ρ of the dynamic score alone.
    pub spearman_dynamic: Option<f64>,
    /// Its interval.
    pub spearman_dynamic_ci: Option<[f64; 2]>,
    /// Spearman ρ of the safety score alone.
    pub spearman_safety: Option<f64>,
    /// Its interval.
    pub spearman_safety_ci: Option<[f64; 2]>,
    /// Mean session learned score of expert sessions.
    pub expert_mean_learned: Option<f64>,
    /// Its interval.
    pub expert_mean_learned_ci: Option<[f64; 2]>,
    /// Mean session learned score of the other sessions.
    pub novice_mean_learned: Option<f64>,
    /// Its interval.
    pub novice_mean_learned_ci: Option<[f64; 2]>,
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
    /// Spearman ρ of the dynamic score after the first minute
    /// ([`EvaluatedSession::dynamic_after_first_minute`]) vs the rubric,
    /// over the sessions that last longer.
    pub spearman_dynamic_after_first_minute: Option<f64>,
    /// Per-step KL of the dynamics posterior to the reference over every
    /// evaluated point, nats: 5th, 50th and 95th percentile (a collapsed
    /// latent reads ≈ 0 throughout).
    pub kl_dynamic_steps: [f64; 3],
    /// KL(p_E ‖ N(0, I)) of the dynamics reference, nats: ≈ 0 when the
    /// latent has collapsed to the prior (0 with the prior as reference).
    pub dynamic_reference_divergence: f64,
    /// The same for novices.
    pub novice_steps_safety: [f64; 5],
    /// Every session.
    pub per_session: Vec<EvaluatedSession>,
}

const Q: [f64; 5] = [0.1, 0.25, 0.5, 0.75, 0.9];

/// How to evaluate.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct EvaluateConfig {
    /// Seed of the bootstrap intervals.
    pub seed: u64,
    /// Bootstrap draws.
    pub draws: usize,
}

impl Default for EvaluateConfig {
    fn default() -> Self {
        Self {
            seed: 7,
            draws: BOOTSTRAP_DRAWS,
        }
    }
}

/// Evaluate `sessions` whose operator the models and their calibration
/// never saw (sessions of the manifest's train and tune splits are skipped
/// and counted in `trained_on`).
pub fn evaluate(
    scorer: &Scorer,
    sessions: &[LabelledSession],
    config: EvaluateConfig,
) -> Result<Evaluation, ScoreError> {
    let splits = &scorer.manifest().training.splits;
    let mut per_session = Vec::new();
    let (mut steps_e, mut steps_n) = ((Vec::new(), Vec::new()), (Vec::new(), Vec::new()));
    let mut kl_dynamic = Vec::new();
    let mut trained_on = 0;
    for s in sessions {
        if splits.seen(&s.operator) {
            trained_on += 1;
            continue;
        }
        let score = scorer.score_session(&s.samples)?;
        let expert = crate::Rubric::arc_swipe().is_expert_session(s.completed, s.rubric);
        let into = if expert { &mut steps_e } else { &mut steps_n };
        into.0.extend(score.steps.iter().map(|p| p.dynamic));
        into.1.extend(score.steps.iter().map(|p| p.safety));
        kl_dynamic.extend(score.steps.iter().map(|p| p.kl_dynamic));
        let later: Vec<f64> = score
            .steps
            .iter()
            .filter(|p| p.time >= FIRST_MINUTE)
            .map(|p| p.dynamic)
            .collect();
        per_session.push(EvaluatedSession {
            dynamic_after_first_minute: (!later.is_empty())
                .then(|| later.iter().sum::<f64>() / later.len() as f64),
            session: s.id.clone(),
            operator: s.operator.clone(),
            expert,
            rubric: s.rubric,
            dynamic: score.dynamic,
            safety: score.safety,
            learned: score.learned,
        });
    }
    let mut operators: Vec<&str> = per_session.iter().map(|s| s.operator.as_str()).collect();
    operators.sort_unstable();
    operators.dedup();
    let groups: Vec<Vec<usize>> = operators
        .iter()
        .map(|op| {
            (0..per_session.len())
                .filter(|&i| per_session[i].operator == *op)
                .collect()
        })
        .collect();
    let ci = |f: fn(&[EvaluatedSession], &[usize]) -> Option<f64>| {
        bootstrap_interval(&groups, config.draws, config.seed, |pick| {
            f(&per_session, pick)
        })
    };
    let all: Vec<usize> = (0..per_session.len()).collect();
    let point = |f: fn(&[EvaluatedSession], &[usize]) -> Option<f64>| f(&per_session, &all);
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
    let note = match (experts.len(), novices.len()) {
        (e, n) if e < 2 || n < 2 => Some(format!(
            "{e} expert and {n} other session(s): AUROC needs at least 2 of each to say much"
        )),
        _ => None,
    };
    Ok(Evaluation {
        n_sessions: per_session.len(),
        n_experts: experts.len(),
        n_operators: operators.len(),
        bootstrap_seed: config.seed,
        bootstrap_draws: config.draws,
        note,
        trained_on,
        auroc: point(figures::auroc_learned),
        auroc_ci: ci(figures::auroc_learned),
        auroc_dynamic: point(figures::auroc_dynamic),
        auroc_dynamic_ci: ci(figures::auroc_dynamic),
        auroc_safety: point(figures::auroc_safety),
        auroc_safety_ci: ci(figures::auroc_safety),
        spearman: point(figures::spearman_learned),
        spearman_ci: ci(figures::spearman_learned),
        spearman_dynamic: point(figures::spearman_dynamic),
        spearman_dynamic_ci: ci(figures::spearman_dynamic),
        spearman_safety: point(figures::spearman_safety),
        spearman_safety_ci: ci(figures::spearman_safety),
        expert_mean_learned: point(figures::expert_mean_learned),
        expert_mean_learned_ci: ci(figures::expert_mean_learned),
        novice_mean_learned: point(figures::novice_mean_learned),
        novice_mean_learned_ci: ci(figures::novice_mean_learned),
        expert_mean_dynamic: mean(experts.iter().map(|s| s.dynamic).collect()),
        expert_mean_safety: mean(experts.iter().map(|s| s.safety).collect()),
        novice_median_learned: percentiles(&novices, [0.5])[0],
        expert_steps_dynamic: percentiles(&steps_e.0, Q),
        novice_steps_dynamic: percentiles(&steps_n.0, Q),
        expert_steps_safety: percentiles(&steps_e.1, Q),
        novice_steps_safety: percentiles(&steps_n.1, Q),
        spearman_dynamic_after_first_minute: {
            let (d, r): (Vec<f64>, Vec<f64>) = per_session
                .iter()
                .filter_map(|s| s.dynamic_after_first_minute.map(|d| (d, s.rubric)))
                .unzip();
            spearman(&d, &r)
        },
        kl_dynamic_steps: percentiles(&kl_dynamic, [0.05, 0.5, 0.95]),
        dynamic_reference_divergence: scorer.dynamic_reference_divergence(),
        per_session,
    })
}

/// The bootstrapped figures of a selection `pick` (indices, repeats
/// allowed) of evaluated sessions `s`.
mod figures {
    use super::{auroc, spearman, EvaluatedSession};

    fn column(s: &[EvaluatedSession], pick: &[usize], f: fn(&EvaluatedSession) -> f64) -> Vec<f64> {
        pick.iter().map(|&i| f(&s[i])).collect()
    }
    fn labels(s: &[EvaluatedSession], pick: &[usize]) -> Vec<bool> {
        pick.iter().map(|&i| s[i].expert).collect()
    }
    pub fn auroc_learned(s: &[EvaluatedSession], pick: &[usize]) -> Option<f64> {
        auroc(&column(s, pick, |x| x.learned), &labels(s, pick))
    }
    pub fn auroc_dynamic(s: &[EvaluatedSession], pick: &[usize]) -> Option<f64> {
        auroc(&column(s, pick, |x| x.dynamic), &labels(s, pick))
    }
    pub fn auroc_safety(s: &[EvaluatedSession], pick: &[usize]) -> Option<f64> {
        auroc(&column(s, pick, |x| x.safety), &labels(s, pick))
    }
    fn spearman_of(
        s: &[EvaluatedSession],
        pick: &[usize],
        f: fn(&EvaluatedSession) -> f64,
    ) -> Option<f64> {
        spearman(&column(s, pick, f), &column(s, pick, |x| x.rubric))
    }
    pub fn spearman_learned(s: &[EvaluatedSession], pick: &[usize]) -> Option<f64> {
        spearman_of(s, pick, |x| x.learned)
    }
    pub fn spearman_dynamic(s: &[EvaluatedSession], pick: &[usize]) -> Option<f64> {
        spearman_of(s, pick, |x| x.dynamic)
    }
    pub fn spearman_safety(s: &[EvaluatedSession], pick: &[usize]) -> Option<f64> {
        spearman_of(s, pick, |x| x.safety)
    }
    fn mean_learned(s: &[EvaluatedSession], pick: &[usize], expert: bool) -> Option<f64> {
        let v: Vec<f64> = pick
            .iter()
            .map(|&i| &s[i])
            .filter(|x| x.expert == expert)
            .map(|x| x.learned)
            .collect();
        (!v.is_empty()).then(|| v.iter().sum::<f64>() / v.len() as f64)
    }
    pub fn expert_mean_learned(s: &[EvaluatedSession], pick: &[usize]) -> Option<f64> {
        mean_learned(s, pick, true)
    }
    pub fn novice_mean_learned(s: &[EvaluatedSession], pick: &[usize]) -> Option<f64> {
        mean_learned(s, pick, false)
    }
}

impl Evaluation {
    /// The report as Markdown.
    pub fn markdown(&self, title: &str) -> String {
        let f = |v: Option<f64>| v.map_or("—".to_string(), |v| format!("{v:.3}"));
        let fc = |v: Option<f64>, ci: Option<[f64; 2]>| match ci {
            Some([lo, hi]) => format!("{} ({lo:.3} … {hi:.3})", f(v)),
            None => f(v),
        };
        // Scores (0–100) to a tenth of a point.
        let fs = |v: Option<f64>, ci: Option<[f64; 2]>| {
            let one = |v: Option<f64>| v.map_or("—".to_string(), |v| format!("{v:.1}"));
            match ci {
                Some([lo, hi]) => format!("{} ({lo:.1} … {hi:.1})", one(v)),
                None => one(v),
            }
        };
        let q = |v: &[f64; 5]| {
            v.iter()
                .map(|x| format!("{x:.0}"))
                .collect::<Vec<_>>()
                .join(" / ")
        };
        let mut out = format!(
            "# {title}\n\nWritten by `excaval evaluate`. Operators the models and their \
             calibration never saw only (on the training population: the test split). \
             In brackets: 95 % bootstrap interval over operators ({} draws, seed {}).{}\n\n\
             | figure | value |\n|---|---|\n\
             | sessions (experts; operators) | {} ({}; {}) |\n| AUROC learned | {} |\n| AUROC dynamic | {} |\n\
             | AUROC safety | {} |\n| Spearman ρ learned vs rubric | {} |\n\
             | Spearman ρ dynamic / safety vs rubric | {} / {} |\n\
             | expert / other mean learned | {} / {} |\n\
             | expert mean dynamic / safety | {:.1} / {:.1} |\n| novice median learned | {:.1} |\n\n\
             Per-step display scores, 10th / 25th / 50th / 75th / 90th percentile:\n\n\
             | | dynamic | safety |\n|---|---|---|\n| experts | {} | {} |\n| novices | {} | {} |\n\n\
             Dynamic score after the first {:.0} s: Spearman ρ vs rubric {}, sessions spread {:.1} points. \
             Per-step KL of the dynamics posterior to its reference, 5th / 50th / 95th percentile: {:.2e} / {:.2e} / {:.2e} nats; \
             the reference p_E's own KL to N(0, I): {:.2e} nats (≈ 0: a latent collapsed to the prior).\n\n\
             | session | operator | expert | rubric | dynamic | dynamic after {:.0} s | safety | learned |\n|---|---|---|---|---|---|---|---|\n",
            self.bootstrap_draws, self.bootstrap_seed,
            self.note.as_ref().map_or(String::new(), |n| format!(" Note: {n}.")),
            self.n_sessions, self.n_experts, self.n_operators, fc(self.auroc, self.auroc_ci),
            fc(self.auroc_dynamic, self.auroc_dynamic_ci), fc(self.auroc_safety, self.auroc_safety_ci),
            fc(self.spearman, self.spearman_ci), fc(self.spearman_dynamic, self.spearman_dynamic_ci),
            fc(self.spearman_safety, self.spearman_safety_ci),
            fs(self.expert_mean_learned, self.expert_mean_learned_ci),
            fs(self.novice_mean_learned, self.novice_mean_learned_ci), self.expert_mean_dynamic, self.expert_mean_safety, self.novice_median_learned,
            q(&self.expert_steps_dynamic), q(&self.expert_steps_safety),
            q(&self.novice_steps_dynamic), q(&self.novice_steps_safety),
            FIRST_MINUTE, f(self.spearman_dynamic_after_first_minute), self.dynamic_after_first_minute_spread(),
            self.kl_dynamic_steps[0], self.kl_dynamic_steps[1], self.kl_dynamic_steps[2],
            self.dynamic_reference_divergence,
            FIRST_MINUTE,
        );
        let mut rows: Vec<&EvaluatedSession> = self.per_session.iter().collect();
        rows.sort_by(|a, b| b.learned.total_cmp(&a.learned));
        for s in rows {
            out.push_str(&format!(
                "| {} | {} | {} | {:.0} | {:.1} | {} | {:.1} | {:.1} |\n",
                s.session,
                s.operator,
                s.expert,
                s.rubric,
                s.dynamic,
                s.dynamic_after_first_minute
                    .map_or("—".to_string(), |d| format!("{d:.1}")),
                s.safety,
                s.learned
            ));
        }
        out
    }
}

/// Highest − lowest of `values`, 0 when there are none.
fn spread(values: impl Iterator<Item = f64>) -> f64 {
    let (lo, hi) = values.fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), v| {
        (lo.min(v), hi.max(v))
    });
    if hi >= lo {
        hi - lo
    } else {
        0.0
    }
}

impl Evaluation {
    /// The spread of the sessions' dynamic scores, points (highest −
    /// lowest): a dynamic score that does not spread does not rank.
    pub fn dynamic_spread(&self) -> f64 {
        spread(self.per_session.iter().map(|s| s.dynamic))
    }

    /// The same spread over the sessions' dynamic scores after the first
    /// minute ([`FIRST_MINUTE`]).
    pub fn dynamic_after_first_minute_spread(&self) -> f64 {
        spread(
            self.per_session
                .iter()
                .filter_map(|s| s.dynamic_after_first_minute),
        )
    }
}

/// Two evaluations of the same sessions side by side, as Markdown: ours
/// (the committed models) and the paper's configuration (`models/paper/`).
pub fn side_by_side(ours: &Evaluation, paper: &Evaluation) -> String {
    let f = |v: Option<f64>, ci: Option<[f64; 2]>| match (v, ci) {
        (Some(v), Some([lo, hi])) => format!("{v:.3} ({lo:.3} … {hi:.3})"),
        (Some(v), None) => format!("{v:.3}"),
        _ => "—".to_string(),
    };
    let s = |v: Option<f64>| v.map_or("—".to_string(), |v| format!("{v:.1}"));
    type Cell<'a> = (&'a str, Box<dyn Fn(&Evaluation) -> String + 'a>);
    let rows: [Cell; 10] = [
        ("AUROC learned", Box::new(|e| f(e.auroc, e.auroc_ci))),
        (
            "AUROC dynamic / safety",
            Box::new(|e| format!("{} / {}", f(e.auroc_dynamic, None), f(e.auroc_safety, None))),
        ),
        (
            "Spearman ρ learned vs rubric",
            Box::new(|e| f(e.spearman, e.spearman_ci)),
        ),
        (
            "Spearman ρ dynamic vs rubric",
            Box::new(|e| f(e.spearman_dynamic, e.spearman_dynamic_ci)),
        ),
        (
            "Spearman ρ safety vs rubric",
            Box::new(|e| f(e.spearman_safety, e.spearman_safety_ci)),
        ),
        (
            "mean learned, experts / the rest",
            Box::new(|e| {
                format!(
                    "{} / {}",
                    s(e.expert_mean_learned),
                    s(e.novice_mean_learned)
                )
            }),
        ),
        (
            "mean dynamic / safety, experts",
            Box::new(|e| format!("{:.1} / {:.1}", e.expert_mean_dynamic, e.expert_mean_safety)),
        ),
        (
            "dynamic session scores, spread (points)",
            Box::new(|e| format!("{:.1}", e.dynamic_spread())),
        ),
        (
            "dynamic after the first minute: ρ vs rubric, spread (points)",
            Box::new(|e| {
                format!(
                    "{}, {:.1}",
                    f(e.spearman_dynamic_after_first_minute, None),
                    e.dynamic_after_first_minute_spread()
                )
            }),
        ),
        (
            "sessions (experts)",
            Box::new(|e| format!("{} ({})", e.n_sessions, e.n_experts)),
        ),
    ];
    let mut out = String::from("| figure | ours | paper's configuration |\n|---|---|---|\n");
    for (name, cell) in rows {
        out.push_str(&format!("| {name} | {} | {} |\n", cell(ours), cell(paper)));
    }
    out
}
