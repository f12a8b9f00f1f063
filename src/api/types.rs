//! What the REST endpoints take and return, as types: the OpenAPI
//! document's schemas are derived from them. The names and shapes are
//! what `static/instructor.js` and the tests read; change them only with
//! those.

use std::collections::BTreeMap;

use serde::{Deserialize, Serialize};
use serde_json::Value;
use utoipa::ToSchema;

use crate::storage::{EventRow, ScoreRow, SessionRow, StoredSummary};

/// The body of `POST /api/trainees`.
#[derive(Debug, Clone, PartialEq, Deserialize, ToSchema)]
#[serde(deny_unknown_fields)]
pub struct EnrolRequest {
    /// Trainee id (the id rule of [`crate::identity::check_id`]).
    pub id: String,
    /// Display name, 1–128 printable characters.
    pub name: String,
}

/// `GET /api/sessions/{id}`: one session's report.
#[derive(Debug, Clone, PartialEq, Serialize, ToSchema)]
pub struct SessionReport {
    /// The session's header.
    pub session: SessionRow,
    /// The final summary stored at the end (`null` while live): `status`,
    /// `steps`, `score` (points), `expert`, `breakdown`, `metrics` (final
    /// values by Vortex name), `learned` (`null` when none), and for an
    /// imported session `file_score` (points) and `not_judged`.
    #[schema(value_type = Option<Object>)]
    pub summary: Option<StoredSummary>,
    /// The learned scores from the stored samples; `null` on a rubric-only
    /// server.
    pub learned: Option<LearnedReport>,
    /// The rubric's assessment of the last sample.
    pub rubric: RubricReport,
    /// An imported session's own score from its file, beside ours
    /// (`rubric.total`); `null` for every other session and for files
    /// without a score.
    pub file_score: Option<FileScoreReport>,
    /// Infraction and arc-restart counters at the last sample, by Vortex name.
    pub infractions: BTreeMap<String, f64>,
    /// Exercise time at the last sample, s.
    pub time: f64,
    /// Goals met at the last sample.
    pub goals: f64,
    /// The dynamic features against the expert ranges, by Vortex name.
    pub engine: BTreeMap<String, EngineVerdict>,
    /// Every sample, one column per metric.
    pub series: Series,
    /// Stored score frames, in order.
    pub scores: Vec<ScoreRow>,
    /// Stored events, in order.
    pub events: Vec<EventRow>,
}

/// One dynamic feature against the paper's expert range.
#[derive(Debug, Clone, PartialEq, Serialize, ToSchema)]
pub struct EngineVerdict {
    /// The value at the last sample, in `unit` (0 when missing): the
    /// metric's level, or a counter of progress as its rate per minute over
    /// the session.
    pub value: f64,
    /// The unit of `value` and the range: `%`, or `goals/min`.
    pub unit: String,
    /// The range, in `unit`.
    pub expert_range: [f64; 2],
    /// Where the value lies.
    pub verdict: Verdict,
    /// Where the range comes from: `training experts` (the scorer's
    /// manifest) or `paper`.
    pub source: String,
}

/// Where a value lies against a range.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, ToSchema)]
#[serde(rename_all = "lowercase")]
pub enum Verdict {
    /// Under the range.
    Below,
    /// In the range, ends included.
    Within,
    /// Over the range.
    Above,
}

impl Verdict {
    /// Where `value` lies against `range`.
    pub fn of(value: f64, range: [f64; 2]) -> Self {
        if value < range[0] {
            Self::Below
        } else if value > range[1] {
            Self::Above
        } else {
            Self::Within
        }
    }
}

/// The rubric's assessment in a report.
#[derive(Debug, Clone, PartialEq, Serialize, ToSchema)]
pub struct RubricReport {
    /// Floored total.
    pub total: f64,
    /// Deductions by rule (only those that cost points), in rule order.
    pub breakdown: Vec<RubricDeduction>,
    /// Expert as stored at the end: completed above the threshold (false
    /// while live).
    pub expert: bool,
}

/// An imported session's own score from its file against ours.
#[derive(Debug, Clone, PartialEq, Serialize, ToSchema)]
pub struct FileScoreReport {
    /// The file's final score, points (0 best … −100): the sum of its
    /// `Current trainee score at that time` deltas.
    pub score: f64,
    /// The file's score minus ours (`rubric.total`), points: 0 when they
    /// agree, negative when the file deducted more.
    pub difference: f64,
    /// The rubric's metrics the file does not record, by Vortex name: their
    /// rules could not be judged, one cause of a difference.
    pub not_judged: Vec<String>,
}

/// One rubric rule's deduction ([`crate::rubric::Deduction`]).
#[derive(Debug, Clone, PartialEq, Serialize, ToSchema)]
pub struct RubricDeduction {
    /// The rule's metric.
    pub metric: String,
    /// Points deducted (≤ 0).
    pub points: f64,
}

impl From<crate::rubric::Deduction> for RubricDeduction {
    fn from(d: crate::rubric::Deduction) -> Self {
        Self {
            metric: d.metric,
            points: d.points,
        }
    }
}

/// A session's samples as columns: `step`, `time` and one column per
/// metric (by Vortex name; `null` where a sample lacks it).
#[derive(Debug, Clone, PartialEq, Serialize, ToSchema)]
pub struct Series {
    /// Physics step of each sample.
    pub step: Vec<i64>,
    /// Simulated time of each sample, s.
    pub time: Vec<f64>,
    /// One column per metric, by Vortex name.
    #[serde(flatten)]
    #[schema(value_type = BTreeMap<String, Vec<Option<f64>>>)]
    pub metrics: BTreeMap<String, Vec<Value>>,
}

/// The learned scores of a stored session ([`crate::score::SessionScore`]
/// without its point count).
#[derive(Debug, Clone, PartialEq, Serialize, ToSchema)]
pub struct LearnedReport {
    /// Mean dynamic display score.
    pub dynamic: f64,
    /// Mean safety display score.
    pub safety: f64,
    /// The session's learned score: the mean of the two.
    pub learned: f64,
    /// 10th, 50th and 90th percentile of the per-point dynamic score.
    pub dynamic_percentiles: [f64; 3],
    /// 10th, 50th and 90th percentile of the per-point safety score.
    pub safety_percentiles: [f64; 3],
    /// Every model point.
    pub steps: Vec<LearnedStep>,
}

impl From<crate::score::SessionScore> for LearnedReport {
    fn from(s: crate::score::SessionScore) -> Self {
        Self {
            dynamic: s.dynamic,
            dynamic_percentiles: s.dynamic_percentiles,
            learned: s.learned,
            safety: s.safety,
            safety_percentiles: s.safety_percentiles,
            steps: s.steps.into_iter().map(LearnedStep::from).collect(),
        }
    }
}

/// The learned score of one model point ([`crate::score::StepScore`]).
#[derive(Debug, Clone, PartialEq, Serialize, ToSchema)]
pub struct LearnedStep {
    /// Time of the point, s.
    pub time: f64,
    /// KL of the dynamics posterior to the reference, nats.
    pub kl_dynamic: f64,
    /// KL of the safety posterior to the reference, nats.
    pub kl_safety: f64,
    /// The paper's dynamic reward, 1 − KL_D.
    pub r_dynamic: f64,
    /// The paper's safety reward, 1 − KL_S.
    pub r_safety: f64,
    /// Dynamic display score, 0–100.
    pub dynamic: f64,
    /// Safety display score, 0–100.
    pub safety: f64,
    /// What pulls the dynamic score down; `null` when nothing does.
    pub dynamic_advice: Option<String>,
    /// What cost the safety score; `null` when nothing did.
    pub safety_advice: Option<String>,
}

impl From<crate::score::StepScore> for LearnedStep {
    fn from(s: crate::score::StepScore) -> Self {
        Self {
            time: s.time,
            kl_dynamic: s.kl_dynamic,
            kl_safety: s.kl_safety,
            r_dynamic: s.r_dynamic,
            r_safety: s.r_safety,
            dynamic: s.dynamic,
            safety: s.safety,
            dynamic_advice: s.dynamic_advice,
            safety_advice: s.safety_advice,
        }
    }
}

/// `GET /api/trainees/{id}/progress`: a trainee's sessions, oldest first.
#[derive(Debug, Clone, PartialEq, Serialize, ToSchema)]
pub struct Progress {
    /// Trainee id.
    pub trainee: String,
    /// The sessions, oldest first.
    pub sessions: Vec<ProgressItem>,
}

/// One session in a trainee's progress; the metrics come from the stored
/// final summary (`null` while a session has none).
#[derive(Debug, Clone, PartialEq, Serialize, ToSchema)]
pub struct ProgressItem {
    /// Session id.
    pub session: String,
    /// Start, ms since epoch.
    pub started_ms: i64,
    /// Session status.
    pub status: String,
    /// Rubric total.
    pub score: Option<f64>,
    /// Expert session.
    pub expert: Option<bool>,
    /// Exercise time, s.
    pub time: Option<f64>,
    /// Goals met.
    pub goals: Option<f64>,
    /// The five infraction counters, summed (arc restarts left out).
    pub infractions: f64,
    /// The dynamic features of the expert ranges, by Vortex name.
    pub engine: BTreeMap<String, Option<f64>>,
}

/// One session of a file scored by `POST /api/score`
/// ([`crate::vortex::scoring::FileSessionScore`], as `excaval score --json` prints).
#[derive(Debug, Clone, PartialEq, Serialize, ToSchema)]
pub struct ScoredSession {
    /// Session id.
    pub session: String,
    /// Session dynamic display score, 0–100.
    pub dynamic: f64,
    /// Session safety display score, 0–100.
    pub safety: f64,
    /// Session learned score, the mean of the two.
    pub learned: f64,
    /// Rubric total: the file's own, else recomputed from its counters.
    pub rubric: f64,
    /// Model points scored.
    pub points: usize,
}

impl From<crate::vortex::scoring::FileSessionScore> for ScoredSession {
    fn from(s: crate::vortex::scoring::FileSessionScore) -> Self {
        Self {
            session: s.session,
            dynamic: s.dynamic,
            safety: s.safety,
            learned: s.learned,
            rubric: s.rubric,
            points: s.points,
        }
    }
}

/// `GET /api/policies`: the trained policies a session may be piloted by.
#[derive(Debug, Clone, PartialEq, Serialize, ToSchema)]
pub struct PolicyList {
    /// By name.
    pub policies: Vec<PolicyInfo>,
}

/// One policy on offer, as its file records it.
#[derive(Debug, Clone, PartialEq, Serialize, ToSchema)]
pub struct PolicyInfo {
    /// What `hello.pilot` names it by: its file's stem.
    pub name: String,
    /// The reward parts it learned from: `task`, `dynamic`, `safety` or
    /// `dynamic+safety`.
    pub reward: String,
    /// Its observation: `paper` (19 values) or `goal` (22).
    pub observation: String,
    /// Actions before its episode ends (10 per second).
    pub max_steps: usize,
    /// The engine-speed dial it drives at, rpm.
    pub engine_speed: f64,
    /// Environment steps it was trained for.
    pub global_step: u64,
}

impl From<&crate::live::policies::OfferedPolicy> for PolicyInfo {
    fn from(p: &crate::live::policies::OfferedPolicy) -> Self {
        Self {
            name: p.name.clone(),
            reward: p.config.reward.name().to_string(),
            observation: p.config.observation.name().to_string(),
            max_steps: p.config.max_steps,
            engine_speed: p.config.engine_speed,
            global_step: p.file.global_step,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_verdict_includes_the_ends_of_its_range_and_serialises_lowercase() {
        let r = [10.0, 20.0];
        let got: Vec<_> = [9.99, 10.0, 15.0, 20.0, 20.01]
            .into_iter()
            .map(|v| Verdict::of(v, r))
            .collect();
        use Verdict::{Above, Below, Within};
        assert_eq!(got, [Below, Within, Within, Within, Above]);
        assert_eq!(serde_json::json!(Within), "within");
    }
}
