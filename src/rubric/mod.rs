//! The rubric: hand-written Vortex scoring rules, loaded from a data file
//! (`src/rubric/arc_swipe.toml` is the embedded default). Pure code.
//!
//! The score starts at 0; each rule deducts points; the total is floored at
//! `floor` (−100). Rules read metrics by their Vortex names, so the same
//! rubric scores simulator sessions and imported Vortex sessions.
//!
//! Scoring is a stream: [`RubricState::step`] takes one sample (its time
//! and metrics) and returns that step's delta and the rules that fired
//! ([`StepDelta`]). The simulator steps it every physics step, the
//! importer and `excaval rubric-check` replay a file's rows through it
//! ([`Rubric::replay`]); there is no other scoring path. `docs/RUBRIC.md`
//! has the rules and the evidence for their reading.

mod state;

pub use state::{RubricState, StepDelta};

use serde::{Deserialize, Serialize};

/// Errors loading a rubric.
#[derive(Debug, thiserror::Error)]
pub enum RubricError {
    /// The file is not valid TOML for a rubric.
    #[error("rubric {source_name}: {message}")]
    Parse {
        /// File name or `embedded`.
        source_name: String,
        /// The parser's message.
        message: String,
    },
    /// A rule is meaningless (negative points, a period of 0, …).
    #[error("rubric {source_name}: rule for `{metric}`: {why}")]
    Invalid {
        /// File name or `embedded`.
        source_name: String,
        /// The rule's metric.
        metric: String,
        /// What is wrong.
        why: String,
    },
}

/// Each occurrence of a counter costs `points`, up to `max_occurrences`;
/// judged in the step the count rises.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CounterRule {
    /// Vortex metric name.
    pub metric: String,
    /// Vortex internal key.
    pub key: String,
    /// Points per occurrence.
    pub points: f64,
    /// Occurrences that count.
    pub max_occurrences: u32,
}

/// When a threshold rule is judged.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum Judged {
    /// Every step.
    #[default]
    Always,
    /// Only while the metric is positive (for averages that are 0 until their
    /// first sample).
    WhenPositive,
}

/// Each threshold the metric crosses costs `points`, once: a deduction is
/// never refunded when the metric comes back (the real sessions have no
/// positive score delta).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ThresholdRule {
    /// Vortex metric name.
    pub metric: String,
    /// Vortex internal key.
    pub key: String,
    /// Thresholds, in the metric's unit.
    pub thresholds: Vec<f64>,
    /// Points per threshold crossed.
    pub points: f64,
    /// When it is judged.
    #[serde(default)]
    pub judged: Judged,
    /// The rule judges the value the metric had this long before the step,
    /// s (0: the step's own value). See `docs/RUBRIC.md`.
    #[serde(default)]
    pub lag: f64,
}

/// A deduction that repeats: `points` once the metric is past `start`, and
/// again each time it passes another `every`, at most `max_occurrences`
/// times (occurrence k, from 0, is due when the metric exceeds
/// `start + k · every`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RepeatingRule {
    /// Vortex metric name.
    pub metric: String,
    /// Vortex internal key.
    pub key: String,
    /// Value past which the first occurrence is due, in the metric's unit.
    pub start: f64,
    /// Distance between occurrences, in the metric's unit (> 0).
    pub every: f64,
    /// Occurrences that count (≥ 1).
    pub max_occurrences: u32,
    /// Points per occurrence.
    pub points: f64,
    /// As [`ThresholdRule::lag`], s.
    #[serde(default)]
    pub lag: f64,
}

/// A whole rubric.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Rubric {
    /// Exercise name.
    pub name: String,
    /// Lowest possible total, points (≤ 0).
    pub floor: f64,
    /// Totals above this are expert sessions, points.
    pub expert_above: f64,
    /// Counter rules.
    #[serde(default)]
    pub counter: Vec<CounterRule>,
    /// Rules that deduct when a metric falls below thresholds.
    #[serde(default)]
    pub below: Vec<ThresholdRule>,
    /// Rules that deduct when a metric rises above thresholds.
    #[serde(default)]
    pub above: Vec<ThresholdRule>,
    /// Rules that deduct repeatedly as a metric grows (the time rule).
    #[serde(default)]
    pub repeating: Vec<RepeatingRule>,
}

/// One rule's deduction.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Deduction {
    /// The rule's metric.
    pub metric: String,
    /// Points deducted (≤ 0).
    pub points: f64,
}

/// A scored session (or snapshot): its total and what each rule cost.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Assessment {
    /// Floored total, `floor` … 0.
    pub total: f64,
    /// Deductions by rule (only those that cost points), in rule order,
    /// before the floor.
    pub breakdown: Vec<Deduction>,
}

impl Rubric {
    /// The embedded Arc Swipe rubric, parsed once and shared (every
    /// simulator, report and import holds the same one).
    pub fn arc_swipe() -> std::sync::Arc<Self> {
        static SHARED: std::sync::OnceLock<std::sync::Arc<Rubric>> = std::sync::OnceLock::new();
        SHARED
            .get_or_init(|| {
                // The embedded file is part of the build and checked by a unit test.
                std::sync::Arc::new(
                    Self::from_toml(include_str!("arc_swipe.toml"), "embedded")
                        .expect("embedded rubric is valid"),
                )
            })
            .clone()
    }

    /// Parse and validate a rubric.
    pub fn from_toml(text: &str, source_name: &str) -> Result<Self, RubricError> {
        let r: Rubric = toml::from_str(text).map_err(|e| RubricError::Parse {
            source_name: source_name.to_string(),
            message: e.to_string(),
        })?;
        let invalid = |metric: &str, why: &str| RubricError::Invalid {
            source_name: source_name.to_string(),
            metric: metric.to_string(),
            why: why.to_string(),
        };
        let points_ok = |p: f64| p.is_finite() && p >= 0.0;
        let lag_ok = |l: f64| l.is_finite() && l >= 0.0;
        for c in &r.counter {
            if !points_ok(c.points) {
                return Err(invalid(&c.metric, "points must be finite and ≥ 0"));
            }
        }
        for t in r.below.iter().chain(&r.above) {
            if !points_ok(t.points) || t.thresholds.iter().any(|x| !x.is_finite()) {
                return Err(invalid(
                    &t.metric,
                    "points and thresholds must be finite, points ≥ 0",
                ));
            }
            if !lag_ok(t.lag) {
                return Err(invalid(&t.metric, "lag must be finite and ≥ 0 s"));
            }
        }
        for p in &r.repeating {
            if !points_ok(p.points) || !p.start.is_finite() {
                return Err(invalid(
                    &p.metric,
                    "points and start must be finite, points ≥ 0",
                ));
            }
            if !(p.every.is_finite() && p.every > 0.0) {
                return Err(invalid(&p.metric, "every must be finite and > 0"));
            }
            if p.max_occurrences == 0 {
                return Err(invalid(&p.metric, "max_occurrences must be ≥ 1"));
            }
            if !lag_ok(p.lag) {
                return Err(invalid(&p.metric, "lag must be finite and ≥ 0 s"));
            }
        }
        if !(r.floor.is_finite() && r.floor <= 0.0) {
            return Err(invalid("floor", "must be finite and ≤ 0"));
        }
        Ok(r)
    }

    /// A fresh scoring stream (total 0, nothing charged).
    pub fn start(&self) -> RubricState {
        RubricState::new(self)
    }

    /// Score a whole session of samples `(time s, lookup)` through one
    /// [`RubricState`]: each sample's delta and the rules that fired; the
    /// last sample's includes the session's end ([`RubricState::finish`]).
    pub fn replay<L>(&self, samples: impl IntoIterator<Item = (f64, L)>) -> Vec<StepDelta>
    where
        L: Fn(&str) -> Option<f64>,
    {
        self.replay_assessed(samples).0
    }

    /// As [`Rubric::replay`], with the session's assessment.
    pub fn replay_assessed<L>(
        &self,
        samples: impl IntoIterator<Item = (f64, L)>,
    ) -> (Vec<StepDelta>, Assessment)
    where
        L: Fn(&str) -> Option<f64>,
    {
        let mut state = self.start();
        let mut steps: Vec<StepDelta> = samples
            .into_iter()
            .map(|(time, lookup)| state.step(self, time, lookup))
            .collect();
        if let Some(last) = steps.pop() {
            let end = state.finish(self, last.time);
            steps.push(last.merge(end));
        }
        (steps, state.assessment(self))
    }

    /// Score one snapshot of metrics given by `lookup(name)` as a session
    /// of one sample (so the lagged rules judge it at its end). `None` (or
    /// a non-finite value) means the metric is not recorded and its rules
    /// are skipped. A whole session is scored by replaying it
    /// ([`Rubric::replay`]), which also sees a threshold crossed and
    /// recovered.
    pub fn assess(&self, lookup: impl Fn(&str) -> Option<f64>) -> Assessment {
        self.replay_assessed(std::iter::once((0.0, lookup))).1
    }

    /// Every metric a rule reads, in rule order (one entry per rule).
    pub fn metrics(&self) -> impl Iterator<Item = &str> {
        self.counter
            .iter()
            .map(|c| c.metric.as_str())
            .chain(self.below.iter().map(|t| t.metric.as_str()))
            .chain(self.above.iter().map(|t| t.metric.as_str()))
            .chain(self.repeating.iter().map(|p| p.metric.as_str()))
    }

    /// The expert rule, the one definition every part of excaval uses
    /// (live sessions, populations, imports, evaluation, reports, the
    /// pipeline through the manifest, the HUD through `/api/config`): an
    /// expert session is a **completed** course with a rubric total above
    /// `expert_above`. A session ended after one goal with no deduction is
    /// not an expert one.
    pub fn is_expert_session(&self, completed: bool, total: f64) -> bool {
        completed && total > self.expert_above
    }

    /// The expert rule as data.
    pub fn expert_rule(&self) -> ExpertRule {
        ExpertRule {
            requires_completion: true,
            expert_above: self.expert_above,
        }
    }
}

/// The expert rule as data ([`Rubric::is_expert_session`]): what the
/// manifest records and `/api/config` serves.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ExpertRule {
    /// Only completed courses can be expert sessions.
    pub requires_completion: bool,
    /// Rubric totals above this (0 best … −100).
    pub expert_above: f64,
}

impl ExpertRule {
    /// Whether a session is an expert one under this rule.
    pub fn holds(&self, completed: bool, total: f64) -> bool {
        (completed || !self.requires_completion) && total > self.expert_above
    }
}

#[cfg(test)]
mod tests;
