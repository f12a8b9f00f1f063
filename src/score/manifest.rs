//! The model manifest (`models/manifest.json`, written by the training
//! pipeline): features, normalisation, window, sample rate, latent sizes,
//! the expert reference p_E, the display calibration, and the training
//! record. Checked at load.

use serde::{Deserialize, Serialize};

use super::ScoreError;
use crate::sim::Metrics;

/// The manifest format of a single dynamics model; this build reads it
/// and [`ENSEMBLE_FORMAT`].
pub const FORMAT: u32 = 1;

/// The manifest format of a dynamics ensemble (`dynamics.ensemble`): builds
/// before it would score with the first member alone, so they refuse it.
pub const ENSEMBLE_FORMAT: u32 = 2;

/// A Gaussian over a latent space.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Gaussian {
    /// Mean.
    pub mean: Vec<f64>,
    /// Covariance, row-major rows.
    pub cov: Vec<Vec<f64>>,
}

/// How a KL maps to the 0–100 display score: 100 at or below `kl_full`, 0
/// at or above `kl_zero`, linear between.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Calibration {
    /// KL (nats) at or below which the display is 100.
    pub kl_full: f64,
    /// KL (nats) at or above which the display is 0.
    pub kl_zero: f64,
}

impl Calibration {
    /// The display score of a KL.
    pub fn display(&self, kl: f64) -> f64 {
        100.0 * ((self.kl_zero - kl) / (self.kl_zero - self.kl_full)).clamp(0.0, 1.0)
    }
}

/// How a dynamics feature is read from its metric.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum FeatureKind {
    /// The metric's value.
    Level,
    /// A counter's rate since the session began, per minute:
    /// 60 · value / max(elapsed s, [`PER_MINUTE_FLOOR_S`]).
    PerMinute,
    /// The same rate, held from the point the counter first reaches the
    /// course's goal count (the manifest's `dynamics.course_goals`) to the
    /// session's end: a completed course's final path to the finish meets
    /// no goal, so a running rate would fall there in every session.
    PerMinuteHeld,
}

impl FeatureKind {
    /// The unit of the feature's reading: `%` for a level (the engine
    /// averages), `goals/min` for a rate.
    pub fn unit(self) -> &'static str {
        match self {
            FeatureKind::Level => "%",
            FeatureKind::PerMinute | FeatureKind::PerMinuteHeld => "goals/min",
        }
    }
}

/// The dynamics feature a pace cap scales with: the session's average
/// engine speed, % of the rated speed.
pub const DIAL_FEATURE: &str = "Engine RPM Average";

/// The least elapsed time a per-minute rate is taken over, s: the first
/// goals of a session do not read as a sprint.
pub const PER_MINUTE_FLOOR_S: f64 = 60.0;

/// Reads one dynamics feature over a session, point after point: a held
/// rate remembers when its counter reached the course's goals.
#[derive(Debug, Clone, PartialEq)]
pub struct FeatureReader {
    kind: FeatureKind,
    /// The course's goal count (a held rate's; `None` for the others).
    course_goals: Option<f64>,
    /// Elapsed time, s, at which the counter first reached `course_goals`.
    reached_at: Option<f64>,
}

impl FeatureReader {
    /// A reader of a feature of `kind`; `course_goals` is the manifest's.
    pub fn new(kind: FeatureKind, course_goals: Option<f64>) -> Self {
        Self {
            kind,
            course_goals,
            reached_at: None,
        }
    }

    /// The feature from its metric's `value` after `elapsed` s of session
    /// (call in time order): the value for a level, 60 · value / max(t,
    /// [`PER_MINUTE_FLOOR_S`]) for a rate, with t the elapsed time or, for
    /// a held rate, the elapsed time at which the counter first reached the
    /// course's goals, whichever is earlier.
    pub fn read(&mut self, value: f64, elapsed: f64) -> f64 {
        let over = match self.kind {
            FeatureKind::Level => return value,
            FeatureKind::PerMinute => elapsed,
            FeatureKind::PerMinuteHeld => {
                if self.reached_at.is_none() && self.course_goals.is_some_and(|g| value >= g) {
                    self.reached_at = Some(elapsed);
                }
                self.reached_at.map_or(elapsed, |r| r.min(elapsed))
            }
        };
        60.0 * value / over.max(PER_MINUTE_FLOOR_S)
    }
}

/// What the dynamic score measures.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum DynamicScore {
    /// How far each window is from the expert model's prediction of it,
    /// made one window earlier (mean squared difference, normalised
    /// units); the decoder is fed zeros as its first-point input.
    PredictionError,
    /// KL of the posterior to the reference, nats (the paper's).
    Kl,
}

/// The dynamics model's part of the manifest.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct DynamicsSpec {
    /// Input features, by Vortex name, in input order.
    pub features: Vec<String>,
    /// How each is read from its metric.
    pub kinds: Vec<FeatureKind>,
    /// The goals of a completed course, from which a held rate holds
    /// (needed by a [`FeatureKind::PerMinuteHeld`] feature, absent for the
    /// others): the most goals any training session met.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub course_goals: Option<f64>,
    /// A cap on the pace by the dial, goals/min per % of
    /// [`DIAL_FEATURE`]: at every point the per-minute feature is at most
    /// this times the dial feature (the training experts' 95th percentile
    /// of that ratio; absent: no cap). The functions' speed follows the
    /// engine speed, so above what the fastest experts reach at a setting
    /// a pace reads as that.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub pace_cap: Option<f64>,
    /// What the dynamic score measures; the calibration is in its unit.
    pub score: DynamicScore,
    /// Normalisation, per feature, in the feature's unit: the value that
    /// maps to 0 (x' = (x − min) / (max − min)). With the pipeline's
    /// `standard` scaling (ours since session 17) the training experts'
    /// mean; with `minmax` (the paper's configuration) their minimum.
    pub min: Vec<f64>,
    /// The value that maps to 1: the training experts' mean + one standard
    /// deviation (`standard`) or their maximum (`minmax`).
    pub max: Vec<f64>,
    /// Latent size.
    pub latent: usize,
    /// LSTM hidden size.
    pub hidden: usize,
    /// Encoder file, relative to the manifest.
    pub encoder: String,
    /// Decoder file, relative to the manifest.
    pub decoder: String,
    /// p_E of the dynamics latent.
    pub expert: Gaussian,
    /// Display calibration.
    pub calibration: Calibration,
    /// Expert range per feature (5th–95th percentile of the training
    /// experts, %), for explanations.
    pub expert_range: Vec<[f64; 2]>,
    /// The further members of the dynamics ensemble, in order (empty for a
    /// single model): the same features, normalisation, window and
    /// architecture, each trained from its own initialisation. The
    /// encoder, p_E and calibration above are its first member's; the
    /// dynamic display score is the members' mean (`models/README.md`,
    /// "Session 28").
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub ensemble: Vec<DynamicsMember>,
}

/// A further member of the dynamics ensemble: its encoder, p_E and display
/// calibration (the features, normalisation and decoder are the first
/// member's; an ensemble scores by KL, so a member needs no decoder).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct DynamicsMember {
    /// Seed of its PyTorch streams (initial weights, batch order, noise).
    pub seed: u64,
    /// Encoder file, relative to the manifest.
    pub encoder: String,
    /// p_E of its latent.
    pub expert: Gaussian,
    /// Its display calibration, of its own KL.
    pub calibration: Calibration,
    /// How its training went, as the pipeline recorded it.
    #[serde(default)]
    pub training: serde_json::Value,
}

/// What the safety input counts, per infraction counter.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum SafetyCounts {
    /// Infractions since the session began: the counter as Vortex records
    /// it (the paper's input, and what the rubric deducts for).
    Session,
    /// Infractions within the last window: the counter's rise over it.
    Window,
}

/// The safety model's part of the manifest.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SafetySpec {
    /// Input features (cumulative counters), by Vortex name.
    pub features: Vec<String>,
    /// What the input counts: since the session began, or within the window.
    pub counts: SafetyCounts,
    /// Latent size.
    pub latent: usize,
    /// Encoder file, relative to the manifest.
    pub encoder: String,
    /// p_E of the safety latent.
    pub expert: Gaussian,
    /// Display calibration.
    pub calibration: Calibration,
}

/// The pipeline's seeded operator (trainee id) splits: no operator is in
/// two. Evaluation on the training population reports the test split only.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Splits {
    /// Seed of the split.
    pub seed: u64,
    /// Fitted on (their expert sessions), p_E and the normalisation.
    pub train: Vec<String>,
    /// Early stopping and the display calibration.
    pub tune: Vec<String>,
    /// Every reported figure.
    pub test: Vec<String>,
}

impl Splits {
    /// Whether the models or their calibration saw this operator's
    /// sessions (train or tune split).
    pub fn seen(&self, operator: &str) -> bool {
        self.train.iter().chain(&self.tune).any(|o| o == operator)
    }
}

/// What the models were trained on.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Training {
    /// Data file name.
    pub data: String,
    /// SHA-256 of the data file.
    pub fingerprint: String,
    /// Sessions in it.
    pub sessions: usize,
    /// The three disjoint operator splits.
    pub splits: Splits,
    /// Settings used, as the pipeline recorded them.
    pub settings: serde_json::Value,
    /// Anything else the pipeline recorded.
    #[serde(flatten)]
    pub record: serde_json::Map<String, serde_json::Value>,
}

/// The whole manifest.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Manifest {
    /// Format version.
    pub format: u32,
    /// Model sample rate, Hz.
    pub sample_rate_hz: f64,
    /// Window length, samples.
    pub window: usize,
    /// The expert rule the training data was labelled with; it must be the
    /// rubric's ([`crate::Rubric::is_expert_session`]), or the models learned
    /// another notion of expert than the one reports show. Manifests of
    /// earlier pipelines lack it.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub expert_rule: Option<crate::rubric::ExpertRule>,
    /// What the KLs are taken against: p_E (`expert`), or N(0, I)
    /// (`prior`, the paper's), in which case both models' `expert`
    /// Gaussians are N(0, I).
    pub reference: super::ReferenceKind,
    /// The dynamics model.
    pub dynamics: DynamicsSpec,
    /// The safety model.
    pub safety: SafetySpec,
    /// The training record.
    pub training: Training,
    /// Library versions.
    pub versions: serde_json::Value,
    /// The pipeline's validation figures.
    pub validation: serde_json::Value,
}

impl Manifest {
    /// Parse and check `text` (the contents of `file`).
    pub fn parse(text: &str, file: &str) -> Result<Self, ScoreError> {
        let m: Manifest = serde_json::from_str(text).map_err(|e| ScoreError::Manifest {
            file: file.into(),
            why: e.to_string(),
        })?;
        m.check().map_err(|why| ScoreError::Manifest {
            file: file.into(),
            why,
        })?;
        Ok(m)
    }

    fn check(&self) -> Result<(), String> {
        let ensemble = !self.dynamics.ensemble.is_empty();
        match (self.format, ensemble) {
            (FORMAT, false) | (ENSEMBLE_FORMAT, true) => {}
            (FORMAT, true) => {
                return Err(format!(
                    "format {FORMAT} has no dynamics.ensemble (an ensemble is format {ENSEMBLE_FORMAT})"
                ))
            }
            (ENSEMBLE_FORMAT, false) => {
                return Err(format!(
                    "format {ENSEMBLE_FORMAT} needs a dynamics.ensemble"
                ))
            }
            (other, _) => {
                return Err(format!(
                    "format {other} (this build reads {FORMAT} and {ENSEMBLE_FORMAT})"
                ))
            }
        }
        if ensemble && self.dynamics.score != DynamicScore::Kl {
            return Err("a dynamics ensemble scores by KL (dynamics.score \"kl\")".into());
        }
        if !(self.sample_rate_hz.is_finite() && self.sample_rate_hz > 0.0) {
            return Err(format!(
                "sample_rate_hz {} is not positive",
                self.sample_rate_hz
            ));
        }
        let rule = crate::Rubric::arc_swipe().expert_rule();
        if let Some(trained) = self.expert_rule.filter(|r| *r != rule) {
            return Err(format!(
                "expert_rule {trained:?} is not the rubric's {rule:?}: retrain with `make models`"
            ));
        }
        if self.window == 0 || self.window > 4096 {
            return Err(format!("window {} is not in 1..=4096", self.window));
        }
        let d = &self.dynamics;
        let n = d.features.len();
        for (what, len) in [
            ("dynamics.min", d.min.len()),
            ("dynamics.max", d.max.len()),
            ("dynamics.expert_range", d.expert_range.len()),
            ("dynamics.kinds", d.kinds.len()),
        ] {
            if len != n {
                return Err(format!("{what} has {len} values for {n} features"));
            }
        }
        if d.kinds.contains(&FeatureKind::PerMinuteHeld)
            && !d.course_goals.is_some_and(|g| g.is_finite() && g >= 1.0)
        {
            return Err(format!(
                "a per_minute_held feature needs dynamics.course_goals of at least 1 (got {:?})",
                d.course_goals
            ));
        }
        if let Some(cap) = d.pace_cap {
            let rates = d.kinds.iter().filter(|k| **k != FeatureKind::Level).count();
            if !(cap.is_finite() && cap > 0.0)
                || rates != 1
                || !d.features.iter().any(|f| f == DIAL_FEATURE)
            {
                return Err(format!(
                    "dynamics.pace_cap {cap} needs to be positive, with one per-minute feature and \"{DIAL_FEATURE}\""
                ));
            }
        }
        if d.min.iter().chain(&d.max).any(|v| !v.is_finite()) {
            return Err("dynamics normalisation is not finite".into());
        }
        for f in d.features.iter().chain(&self.safety.features) {
            if !Metrics::NAMES.contains(&f.as_str()) {
                return Err(format!("feature \"{f}\" is not a metric excaval knows"));
            }
        }
        check_gaussian("dynamics.expert", &d.expert, d.latent)?;
        check_gaussian("safety.expert", &self.safety.expert, self.safety.latent)?;
        let mut calibrations = vec![
            ("dynamics".to_string(), d.calibration),
            ("safety".to_string(), self.safety.calibration),
        ];
        for (k, member) in d.ensemble.iter().enumerate() {
            let what = format!("dynamics.ensemble[{k}]");
            check_gaussian(&format!("{what}.expert"), &member.expert, d.latent)?;
            calibrations.push((what, member.calibration));
        }
        for (what, c) in calibrations {
            if !(c.kl_full.is_finite() && c.kl_zero.is_finite() && c.kl_zero > c.kl_full) {
                return Err(format!(
                    "{what}.calibration needs finite kl_full < kl_zero (got {} and {})",
                    c.kl_full, c.kl_zero
                ));
            }
        }
        Ok(())
    }
}

fn check_gaussian(what: &str, g: &Gaussian, latent: usize) -> Result<(), String> {
    if latent == 0 || g.mean.len() != latent {
        return Err(format!(
            "{what}.mean has {} values for a latent of {latent}",
            g.mean.len()
        ));
    }
    if g.cov.len() != latent || g.cov.iter().any(|r| r.len() != latent) {
        return Err(format!("{what}.cov is not {latent}×{latent}"));
    }
    if g.mean
        .iter()
        .chain(g.cov.iter().flatten())
        .any(|v| !v.is_finite())
    {
        return Err(format!("{what} is not finite"));
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The pipeline's `test_a_held_pace_keeps_its_rate_from_the_course_goals_to_the_end`,
    /// point for point: goals at 0, 1, 2, 3 and 4 minutes, a course of 2.
    #[test]
    fn a_held_rate_reads_as_the_pipeline_derives_it() {
        let goals = [0.0, 1.0, 2.0, 2.0, 2.0];
        let read = |kind, course_goals| {
            let mut r = FeatureReader::new(kind, course_goals);
            goals
                .iter()
                .enumerate()
                .map(|(k, g)| r.read(*g, 60.0 * k as f64))
                .collect::<Vec<_>>()
        };
        let running = read(FeatureKind::PerMinute, None);
        assert_eq!(
            read(FeatureKind::PerMinuteHeld, Some(2.0)),
            [0.0, 1.0, 1.0, 1.0, 1.0]
        );
        assert_eq!(running, [0.0, 1.0, 1.0, 2.0 / 3.0, 0.5]);
        assert_eq!(read(FeatureKind::PerMinuteHeld, Some(3.0)), running);
        assert_eq!(read(FeatureKind::Level, None), goals);
    }
}
