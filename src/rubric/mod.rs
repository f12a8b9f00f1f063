//! The rubric: hand-written Vortex scoring rules, loaded from a data file
//! (`src/rubric/arc_swipe.toml` is the embedded default). Pure code.
//!
//! The score starts at 0; each rule deducts points; the total is floored at
//! `floor` (−100). Rules read metrics by their Vortex names, so the same
//! rubric scores simulator sessions and imported Vortex sessions.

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
    /// A rule is meaningless (negative points, unsorted thresholds, …).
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

/// Each occurrence of a counter costs `points`, up to `max_occurrences`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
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

/// Each threshold crossed costs `points`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ThresholdRule {
    /// Vortex metric name.
    pub metric: String,
    /// Vortex internal key.
    pub key: String,
    /// Thresholds.
    pub thresholds: Vec<f64>,
    /// Points per threshold crossed.
    pub points: f64,
    /// When it is judged.
    #[serde(default)]
    pub judged: Judged,
}

/// A whole rubric.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Rubric {
    /// Exercise name.
    pub name: String,
    /// Lowest possible total.
    pub floor: f64,
    /// Totals above this are expert sessions.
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
}

/// One rule's deduction.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Deduction {
    /// The rule's metric.
    pub metric: String,
    /// Points deducted (≤ 0).
    pub points: f64,
}

/// A scored set of metrics.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Assessment {
    /// Floored total, `floor` … 0.
    pub total: f64,
    /// Deductions by rule (only those that cost points), in rule order.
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
        for c in &r.counter {
            if !(c.points.is_finite() && c.points >= 0.0) {
                return Err(invalid(&c.metric, "points must be finite and ≥ 0"));
            }
        }
        for t in r.below.iter().chain(&r.above) {
            if !(t.points.is_finite() && t.points >= 0.0)
                || t.thresholds.iter().any(|x| !x.is_finite())
            {
                return Err(invalid(
                    &t.metric,
                    "points and thresholds must be finite, points ≥ 0",
                ));
            }
        }
        if !(r.floor.is_finite() && r.floor <= 0.0) {
            return Err(invalid("floor", "must be finite and ≤ 0"));
        }
        Ok(r)
    }

    /// Score metrics given by `lookup(name)`; `None` (or a non-finite value)
    /// means the metric is not recorded and its rules are skipped.
    pub fn assess(&self, lookup: impl Fn(&str) -> Option<f64>) -> Assessment {
        let mut breakdown = Vec::new();
        let mut push = |metric: &str, points: f64| {
            if points > 0.0 {
                breakdown.push(Deduction {
                    metric: metric.to_string(),
                    points: -points,
                });
            }
        };
        for c in &self.counter {
            if let Some(v) = lookup(&c.metric).filter(|v| v.is_finite()) {
                let n = v.max(0.0).floor().min(f64::from(c.max_occurrences));
                push(&c.metric, n * c.points);
            }
        }
        for t in &self.below {
            if let Some(v) = lookup(&t.metric).filter(|v| v.is_finite()) {
                let judged = match t.judged {
                    Judged::Always => true,
                    Judged::WhenPositive => v > 0.0,
                };
                if judged {
                    let n = t.thresholds.iter().filter(|th| v < **th).count() as f64;
                    push(&t.metric, n * t.points);
                }
            }
        }
        for t in &self.above {
            if let Some(v) = lookup(&t.metric).filter(|v| v.is_finite()) {
                let n = t.thresholds.iter().filter(|th| v > **th).count() as f64;
                push(&t.metric, n * t.points);
            }
        }
        let raw: f64 = breakdown.iter().map(|d| d.points).sum();
        // `+ 0.0` turns a negative zero into 0.
        Assessment {
            total: raw.max(self.floor) + 0.0,
            breakdown,
        }
    }

    /// Every metric a rule reads, in rule order.
    pub fn metrics(&self) -> impl Iterator<Item = &str> {
        self.counter
            .iter()
            .map(|c| c.metric.as_str())
            .chain(self.below.iter().map(|t| t.metric.as_str()))
            .chain(self.above.iter().map(|t| t.metric.as_str()))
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
mod tests {
    use super::*;
    use std::collections::HashMap;

    fn score(pairs: &[(&str, f64)]) -> Assessment {
        let m: HashMap<&str, f64> = pairs.iter().copied().collect();
        Rubric::arc_swipe().assess(|k| m.get(k).copied())
    }

    #[test]
    fn embedded_rubric_loads() {
        let r = Rubric::arc_swipe();
        assert_eq!(r.floor, -100.0);
        assert_eq!(r.counter.len(), 12);
    }

    #[test]
    fn clean_session_scores_zero() {
        let a = score(&[
            ("Number of poles touched", 0.0),
            ("Average score per path", 95.0),
            ("Exercise Time", 200.0),
        ]);
        assert_eq!(a.total, 0.0);
        assert!(a.breakdown.is_empty());
    }

    #[test]
    fn counters_cap_at_four_occurrences() {
        let a = score(&[("Number of poles touched", 3.0)]);
        assert_eq!(a.total, -6.0);
        let a = score(&[("Number of poles touched", 9.0)]);
        assert_eq!(a.total, -8.0);
        let a = score(&[
            ("Number of poles that fell over", 2.0),
            ("Collisions with environment", 1.0),
        ]);
        assert_eq!(a.total, -15.0);
    }

    #[test]
    fn path_score_thresholds_and_the_time_rules() {
        let a = score(&[("Average score per path", 75.0)]);
        assert_eq!(a.total, -20.0);
        // Not judged before any path is complete (average 0), as in Vortex.
        let a = score(&[("Average score per path", 0.0)]);
        assert_eq!(a.total, 0.0);
        let a = score(&[("Average score per path", 45.0)]);
        assert_eq!(a.total, -50.0);
        assert_eq!(score(&[("Exercise Time", 300.0)]).total, 0.0);
        assert_eq!(score(&[("Exercise Time", 301.0)]).total, -10.0);
        assert_eq!(score(&[("Exercise Time", 331.0)]).total, -20.0);
    }

    #[test]
    fn total_is_floored_at_minus_100() {
        let a = score(&[
            ("Safety violation human contact", 1.0),
            ("Number of poles that fell over", 4.0),
        ]);
        assert_eq!(a.total, -100.0);
        assert_eq!(a.breakdown.len(), 2);
    }

    #[test]
    fn missing_and_nan_metrics_are_skipped() {
        let a = score(&[("Number of poles touched", f64::NAN)]);
        assert_eq!(a.total, 0.0);
    }

    #[test]
    fn bad_rubric_files_are_errors() {
        assert!(Rubric::from_toml("name = 1", "t").is_err());
        let bad = "name='x'\nfloor=-100.0\nexpert_above=-25.0\n[[counter]]\nmetric='m'\nkey='k'\npoints=-1.0\nmax_occurrences=1\n";
        assert!(matches!(
            Rubric::from_toml(bad, "t"),
            Err(RubricError::Invalid { .. })
        ));
    }
}
