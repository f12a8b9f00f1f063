//! What the scorer gives: a model point's scores ([`StepScore`]) and a
//! whole session's ([`SessionScore`], from [`summarise`]).

use serde::Serialize;

/// The learned score of one model point.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct StepScore {
    /// Time of the point, s.
    pub time: f64,
    /// KL of the dynamics posterior to the reference, nats; with a dynamics
    /// ensemble, the mean of its members' KLs (each to its own p_E).
    pub kl_dynamic: f64,
    /// Each ensemble member's KL to its own reference, nats, first member
    /// first (one value for a single model). Not sent: `kl_dynamic` and
    /// `dynamic` summarise it.
    #[serde(skip)]
    pub kl_dynamic_members: Vec<f64>,
    /// KL of the safety posterior to the reference, nats.
    pub kl_safety: f64,
    /// How far the dynamics window is from the expert model's prediction
    /// of it (mean squared difference, normalised units), when the models
    /// score by it (the manifest's `dynamics.score`); the dynamic display
    /// score is then calibrated on it instead of on `kl_dynamic`.
    pub error_dynamic: Option<f64>,
    /// The paper's dynamic reward, 1 − KL_D.
    pub r_dynamic: f64,
    /// The paper's safety reward, 1 − KL_S.
    pub r_safety: f64,
    /// Dynamic display score, 0–100; with a dynamics ensemble, the mean of
    /// its members' display scores, each of its own KL and calibration.
    pub dynamic: f64,
    /// Safety display score, 0–100.
    pub safety: f64,
    /// What pulls the dynamic score down, against the expert range; `None`
    /// when every feature is inside it.
    pub dynamic_advice: Option<String>,
    /// What cost the safety score; `None` when nothing did.
    pub safety_advice: Option<String>,
}

/// A whole session's learned scores.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SessionScore {
    /// Model points scored.
    pub points: usize,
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
    /// Every point.
    pub steps: Vec<StepScore>,
}

fn percentiles(v: Vec<f64>) -> [f64; 3] {
    crate::stats::percentiles(&v, [0.1, 0.5, 0.9])
}

/// Session figures from its step scores.
pub fn summarise(steps: Vec<StepScore>) -> SessionScore {
    let n = steps.len().max(1) as f64;
    let dynamic = steps.iter().map(|s| s.dynamic).sum::<f64>() / n;
    let safety = steps.iter().map(|s| s.safety).sum::<f64>() / n;
    SessionScore {
        points: steps.len(),
        dynamic,
        safety,
        learned: (dynamic + safety) / 2.0,
        dynamic_percentiles: percentiles(steps.iter().map(|s| s.dynamic).collect()),
        safety_percentiles: percentiles(steps.iter().map(|s| s.safety).collect()),
        steps,
    }
}
