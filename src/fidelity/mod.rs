//! The fidelity report (issue #13 §4): how far a synthetic population is
//! from real Vortex sessions, feature by feature and relation by relation.
//!
//! Both sides go through the one feature function ([`features::features`]).
//! For each feature the report gives the real values, the synthetic 5th and
//! 95th percentiles, the fraction of real sessions inside them and the
//! two-sample Kolmogorov–Smirnov statistic; for each relation (a straight
//! line fitted by least squares over sessions) the real and the synthetic
//! slope, whether their signs agree and their relative difference. The
//! Markdown report with its SVG plots is in [`report`].

pub mod bearings;
pub mod features;
pub mod null;
pub mod report;
mod table;

use serde::Serialize;

use crate::operators::population::SyntheticSession;
use crate::stats::{ks_statistic, line_fit, percentiles};
use crate::vortex::VortexSession;

pub use features::{diagnostics, features, Feature, SessionFeatures, DIAGNOSTICS, FEATURES};
pub use table::fmt_num;

/// The goal of issue #13 §4: each real session inside the synthetic
/// 5–95 % range on at least this fraction of the features.
pub const GOAL_INSIDE: f64 = 0.9;
/// The goal of issue #13 §4: each relation's synthetic coefficient within
/// this relative difference of the real one (and of the same sign).
pub const GOAL_RELATIVE_DIFFERENCE: f64 = 0.25;

/// Why a comparison cannot be made.
#[derive(Debug, thiserror::Error)]
pub enum FidelityError {
    /// A session without samples.
    #[error("a session has no samples")]
    NoSamples,
    /// A session's samples cannot be brought to 1 Hz.
    #[error("resampling to 1 Hz: {0}")]
    Resample(#[from] crate::score::resample::ResampleError),
    /// A real session lacks a metric the features need.
    #[error("{file}: session {session} has no column \"{column}\", which the fidelity features need (every one of: {})", features::ENGINE_COLUMNS.join(", "))]
    MissingColumn {
        /// File.
        file: String,
        /// Session id.
        session: String,
        /// The metric.
        column: String,
    },
    /// The faithful-population reference has no operators left over for
    /// its synthetic side.
    #[error("the faithful-population reference holds out one synthetic operator per real session ({real}) and needs more operators than that (have {operators}, counted from the population's sessions): draw more operators or pass --null-draws 0")]
    TooFewOperators {
        /// Distinct synthetic operators.
        operators: usize,
        /// Real sessions.
        real: usize,
    },
    /// The faithful-population reference was asked for no draws.
    #[error("the faithful-population reference needs at least one draw")]
    NoDraws,
    /// One side has no sessions.
    #[error("no {0} sessions to compare")]
    Empty(&'static str),
    /// A session's features could not be computed.
    #[error("session {session}: {source}")]
    Session {
        /// Session id.
        session: String,
        /// Why.
        #[source]
        source: Box<FidelityError>,
    },
}

/// One session's id and features.
#[derive(Debug, Clone, PartialEq)]
pub struct Measured {
    /// Session id.
    pub id: String,
    /// Its features, in the order of [`FEATURES`].
    pub features: SessionFeatures,
    /// Its diagnostics, in the order of [`DIAGNOSTICS`].
    pub diagnostics: SessionFeatures,
}

/// The column [`diagnostics`] reads the bucket from, which a Vortex file
/// need not have.
const HEIGHT_COLUMN: &str = "Bucket Height";

fn measured(
    id: String,
    samples: &[(f64, crate::sim::Metrics)],
    has_height: bool,
) -> Result<Measured, FidelityError> {
    match features::measure(samples, has_height) {
        Ok((features, diagnostics)) => Ok(Measured {
            id,
            features,
            diagnostics,
        }),
        Err(e) => Err(FidelityError::Session {
            session: id,
            source: Box::new(e),
        }),
    }
}

/// The features of every session of a Vortex file (`file` names it in
/// errors). A session without one of [`features::ENGINE_COLUMNS`] is an
/// error: its engine features would read as zeros, not as missing.
pub fn real_sessions(
    sessions: &[VortexSession],
    file: &str,
) -> Result<Vec<Measured>, FidelityError> {
    sessions
        .iter()
        .map(|s| {
            if let Some(c) = features::ENGINE_COLUMNS
                .iter()
                .find(|c| s.column(c).is_none())
            {
                return Err(FidelityError::MissingColumn {
                    file: file.into(),
                    session: s.id.clone(),
                    column: (*c).into(),
                });
            }
            measured(
                s.id.clone(),
                &s.samples(),
                s.column(HEIGHT_COLUMN).is_some(),
            )
        })
        .collect()
}

/// The features of every session of a synthetic population of
/// `population_seed`, under the ids it is stored with.
pub fn synthetic_sessions(
    sessions: &[SyntheticSession],
    population_seed: u64,
) -> Result<Vec<Measured>, FidelityError> {
    sessions
        .iter()
        .map(|s| {
            let samples: Vec<(f64, crate::sim::Metrics)> = s
                .recording
                .samples
                .iter()
                .map(|x| (x.time, x.metrics.clone()))
                .collect();
            measured(s.session_id(population_seed), &samples, true)
        })
        .collect()
}

/// One feature compared.
#[derive(Debug, Clone, Serialize)]
pub struct FeatureComparison {
    /// Feature name ([`FEATURES`] or [`DIAGNOSTICS`]).
    pub name: &'static str,
    /// Its unit.
    pub unit: &'static str,
    /// The real sessions' values, in file order (`null`: undefined).
    pub real: Vec<Option<f64>>,
    /// The synthetic sessions' values (for the plots; not in `--json`).
    #[serde(skip)]
    pub synthetic: Vec<f64>,
    /// 5th percentile of the synthetic values (nearest rank).
    pub synthetic_p5: f64,
    /// Median of the synthetic values.
    pub synthetic_median: f64,
    /// 95th percentile of the synthetic values (nearest rank).
    pub synthetic_p95: f64,
    /// Fraction of real sessions whose value lies in
    /// [`synthetic_p5`, `synthetic_p95`] (an undefined value is outside).
    pub real_inside: f64,
    /// Two-sample Kolmogorov–Smirnov statistic, real vs synthetic, 0–1.
    pub ks: Option<f64>,
}

impl FeatureComparison {
    /// Whether `v` lies inside the synthetic 5–95 % range.
    pub fn contains(&self, v: Option<f64>) -> bool {
        v.is_some_and(|v| v >= self.synthetic_p5 && v <= self.synthetic_p95)
    }
}

/// A relation: `y` against `x`, both features.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Relation {
    /// Name, `snake_case`.
    pub name: &'static str,
    /// The feature on the x axis.
    pub x: &'static str,
    /// The feature on the y axis.
    pub y: &'static str,
}

/// The relations issue #13 names: torque average rises with pace, power and
/// fuel follow the engine-speed setting, final fuel lies on a line in
/// final power.
pub const RELATIONS: [Relation; 4] = [
    Relation {
        name: "torque_avg_vs_pace",
        x: "goals_per_min",
        y: "torque_avg_final",
    },
    Relation {
        name: "power_avg_vs_engine_speed",
        x: "engine_speed",
        y: "power_avg_final",
    },
    Relation {
        name: "fuel_avg_vs_engine_speed",
        x: "engine_speed",
        y: "fuel_avg_final",
    },
    Relation {
        name: "fuel_avg_vs_power_avg",
        x: "power_avg_final",
        y: "fuel_avg_final",
    },
];

/// One relation compared: the slopes (and intercepts) of the lines fitted
/// to the real and to the synthetic sessions.
#[derive(Debug, Clone, Serialize)]
pub struct RelationComparison {
    /// Relation name ([`RELATIONS`]).
    pub name: &'static str,
    /// Feature on the x axis.
    pub x: &'static str,
    /// Feature on the y axis.
    pub y: &'static str,
    /// Real slope, y units per x unit (`null`: x constant or < 2 sessions).
    pub real: Option<f64>,
    /// Synthetic slope, y units per x unit.
    pub synthetic: Option<f64>,
    /// Real intercept, y units.
    pub real_intercept: Option<f64>,
    /// Synthetic intercept, y units.
    pub synthetic_intercept: Option<f64>,
    /// Whether the slopes have the same sign (`null`: either undefined).
    pub sign_agrees: Option<bool>,
    /// |synthetic − real| ÷ |real| of the slopes.
    pub relative_difference: Option<f64>,
    /// The real points (x, y) (for the plots; not in `--json`).
    #[serde(skip)]
    pub real_points: Vec<(f64, f64)>,
    /// The synthetic points (x, y) (for the plots; not in `--json`).
    #[serde(skip)]
    pub synthetic_points: Vec<(f64, f64)>,
}

impl RelationComparison {
    /// Whether it meets the goal: same sign, within
    /// [`GOAL_RELATIVE_DIFFERENCE`].
    pub fn meets_goal(&self) -> bool {
        self.sign_agrees == Some(true)
            && self
                .relative_difference
                .is_some_and(|d| d <= GOAL_RELATIVE_DIFFERENCE)
    }
}

/// One real session's share of features inside the synthetic range.
#[derive(Debug, Clone, Serialize)]
pub struct SessionInside {
    /// Session id.
    pub id: String,
    /// Fraction of the features inside, 0–1.
    pub inside: f64,
    /// The features outside the synthetic range (or undefined), in the
    /// order of [`FEATURES`]: what the population does not yet make for
    /// this session.
    pub outside: Vec<&'static str>,
}

/// The whole comparison (`excaval fidelity --json`).
#[derive(Debug, Clone, Serialize)]
pub struct Comparison {
    /// Real sessions compared.
    pub real_sessions: usize,
    /// Synthetic sessions compared.
    pub synthetic_sessions: usize,
    /// Every feature, in the order of [`FEATURES`].
    pub features: Vec<FeatureComparison>,
    /// Every diagnostic, in the order of [`DIAGNOSTICS`]: compared as the
    /// features are, not counted in `inside` or the goal.
    pub diagnostics: Vec<FeatureComparison>,
    /// Every relation, in the order of [`RELATIONS`].
    pub relations: Vec<RelationComparison>,
    /// Per real session, the fraction of its features inside.
    pub sessions: Vec<SessionInside>,
    /// Fraction of (feature, real session) pairs inside, 0–1.
    pub inside: f64,
    /// Real sessions inside on at least [`GOAL_INSIDE`] of the features.
    pub sessions_meeting_goal: usize,
    /// Relations meeting their goal ([`RelationComparison::meets_goal`]).
    pub relations_meeting_goal: usize,
    /// What a faithful population would score on the same figures
    /// ([`null::null_reference`]; absent when not asked for).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub null: Option<null::NullReference>,
}

/// Which of a session's lists a comparison reads.
type List = fn(&Measured) -> &SessionFeatures;

/// The values of entry `k` of `list` of `sessions` that are defined.
fn column(sessions: &[Measured], list: List, k: usize) -> Vec<f64> {
    sessions
        .iter()
        .filter_map(|s| list(s).get(k).copied().flatten())
        .filter(|v| v.is_finite())
        .collect()
}

/// Compare every entry of `names` (the features or the diagnostics, read
/// from each session by `list`).
fn compare_list(
    names: &[Feature],
    list: List,
    real: &[Measured],
    synthetic: &[Measured],
) -> Vec<FeatureComparison> {
    names
        .iter()
        .enumerate()
        .map(|(k, f)| {
            let syn = column(synthetic, list, k);
            let [p5, median, p95] = if syn.is_empty() {
                [f64::NAN; 3]
            } else {
                percentiles(&syn, [0.05, 0.5, 0.95])
            };
            let real_values: Vec<Option<f64>> = real
                .iter()
                .map(|s| list(s).get(k).copied().flatten())
                .collect();
            let mut c = FeatureComparison {
                name: f.name,
                unit: f.unit,
                ks: ks_statistic(&column(real, list, k), &syn),
                real: real_values,
                synthetic: syn,
                synthetic_p5: p5,
                synthetic_median: median,
                synthetic_p95: p95,
                real_inside: 0.0,
            };
            let inside = c.real.iter().filter(|v| c.contains(**v)).count();
            c.real_inside = inside as f64 / real.len() as f64;
            c
        })
        .collect()
}

/// The (x, y) points of a relation where both features are defined.
fn points(sessions: &[Measured], x: usize, y: usize) -> Vec<(f64, f64)> {
    sessions
        .iter()
        .filter_map(|s| {
            let a = s.features.get(x).copied().flatten()?;
            let b = s.features.get(y).copied().flatten()?;
            (a.is_finite() && b.is_finite()).then_some((a, b))
        })
        .collect()
}

fn fit(p: &[(f64, f64)]) -> Option<crate::stats::LineFit> {
    let (x, y): (Vec<f64>, Vec<f64>) = p.iter().copied().unzip();
    line_fit(&x, &y)
}

/// Compare `real` sessions with `synthetic` ones. Errors when either side
/// is empty.
pub fn compare(real: &[Measured], synthetic: &[Measured]) -> Result<Comparison, FidelityError> {
    if real.is_empty() {
        return Err(FidelityError::Empty("real"));
    }
    if synthetic.is_empty() {
        return Err(FidelityError::Empty("synthetic"));
    }
    let features = compare_list(&FEATURES, |m| &m.features, real, synthetic);
    let diagnostics = compare_list(&DIAGNOSTICS, |m| &m.diagnostics, real, synthetic);
    let relations = RELATIONS
        .iter()
        .map(|r| {
            let (x, y) = (
                features::index(r.x).unwrap_or(0),
                features::index(r.y).unwrap_or(0),
            );
            let (rp, sp) = (points(real, x, y), points(synthetic, x, y));
            let (rf, sf) = (fit(&rp), fit(&sp));
            let (rs, ss) = (rf.map(|f| f.slope), sf.map(|f| f.slope));
            RelationComparison {
                name: r.name,
                x: r.x,
                y: r.y,
                real: rs,
                synthetic: ss,
                real_intercept: rf.map(|f| f.intercept),
                synthetic_intercept: sf.map(|f| f.intercept),
                sign_agrees: rs.zip(ss).map(|(a, b)| a.signum() == b.signum()),
                relative_difference: rs
                    .zip(ss)
                    .and_then(|(a, b)| (a != 0.0).then(|| (b - a).abs() / a.abs())),
                real_points: rp,
                synthetic_points: sp,
            }
        })
        .collect::<Vec<_>>();
    let sessions: Vec<SessionInside> = real
        .iter()
        .enumerate()
        .map(|(i, s)| {
            let outside: Vec<&'static str> = features
                .iter()
                .filter(|f| !f.contains(f.real[i]))
                .map(|f| f.name)
                .collect();
            SessionInside {
                id: s.id.clone(),
                inside: (features.len() - outside.len()) as f64 / features.len() as f64,
                outside,
            }
        })
        .collect();
    let inside = sessions.iter().map(|s| s.inside).sum::<f64>() / sessions.len() as f64;
    Ok(Comparison {
        real_sessions: real.len(),
        synthetic_sessions: synthetic.len(),
        sessions_meeting_goal: sessions.iter().filter(|s| s.inside >= GOAL_INSIDE).count(),
        relations_meeting_goal: relations.iter().filter(|r| r.meets_goal()).count(),
        features,
        diagnostics,
        relations,
        sessions,
        inside,
        null: None,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn m(id: &str, v: f64) -> Measured {
        Measured {
            id: id.into(),
            features: (0..FEATURES.len()).map(|k| Some(v + k as f64)).collect(),
            diagnostics: (0..DIAGNOSTICS.len()).map(|k| Some(v + k as f64)).collect(),
        }
    }

    #[test]
    fn identical_sides_are_fully_inside_with_zero_ks() {
        let real = vec![m("a", 1.0), m("b", 2.0), m("c", 3.0)];
        let c = compare(&real, &real).expect("compares");
        assert_eq!(c.inside, 1.0);
        assert!(c.features.iter().all(|f| f.ks == Some(0.0)));
        // Every feature rises with v: every relation has slope 1 on both.
        assert!(c.relations.iter().all(|r| r.meets_goal()), "{c:?}");
    }

    #[test]
    fn a_real_session_off_the_range_counts_outside() {
        let syn: Vec<Measured> = (0..20).map(|k| m("s", f64::from(k))).collect();
        let real = vec![m("in", 10.0), m("out", 100.0)];
        let c = compare(&real, &syn).expect("compares");
        assert_eq!(c.inside, 0.5);
        assert_eq!(c.sessions[0].inside, 1.0);
        assert!(c.sessions[0].outside.is_empty());
        // Every feature of the far session is above the range, named in
        // the order of the features, and the table says which.
        let names: Vec<&str> = FEATURES.iter().map(|f| f.name).collect();
        assert_eq!(c.sessions[1].outside, names);
        let table = c.table();
        assert!(
            table
                .lines()
                .any(|l| l.starts_with("out ") && l.ends_with(&names.join(", "))),
            "{table}"
        );
        assert_eq!(c.sessions_meeting_goal, 1);
        assert!(matches!(compare(&[], &syn), Err(FidelityError::Empty(_))));
    }

    #[test]
    fn diagnostics_are_compared_but_not_counted_in_the_goal() {
        let syn: Vec<Measured> = (0..20).map(|k| m("s", f64::from(k))).collect();
        let mut far = m("far", 10.0);
        far.diagnostics = vec![Some(1e6); DIAGNOSTICS.len()];
        let c = compare(&[far], &syn).expect("compares");
        assert_eq!(c.diagnostics.len(), DIAGNOSTICS.len());
        assert!(c.diagnostics.iter().all(|d| d.real_inside == 0.0), "{c:?}");
        assert_eq!((c.inside, c.sessions_meeting_goal), (1.0, 1));
        assert!(c.sessions[0].outside.is_empty());
        assert!(c.table().contains("diagnostics (not counted in the goal)"));
    }

    #[test]
    fn numbers_keep_four_significant_digits() {
        assert_eq!(fmt_num(Some(1800.04)), "1800");
        assert_eq!(fmt_num(Some(0.57812)), "0.5781");
        assert_eq!(fmt_num(Some(29.3449)), "29.34");
        assert_eq!(fmt_num(Some(11.0)), "11");
        assert_eq!(fmt_num(None), "—");
    }
}
