//! The learned scorer: the two VAE encoders (ONNX, run with `ort`), the
//! expert reference p_E, and the display calibration, from `models/`.
//!
//! - [`Scorer::load`] reads `manifest.json` and the ONNX files it names and
//!   checks them (names, shapes, normalisation, window, p_E): a missing or
//!   mismatched file is an error naming it.
//! - [`ScoreStream::push`] scores a session as it runs (the live server,
//!   the PPO reward): samples in, a [`StepScore`] at every model point.
//! - [`Scorer::score_session`] scores a whole session in one batched run
//!   per model; it agrees exactly with streaming.
//!
//! Per point: KL_D = KL(q_D(z|window) ‖ p_E,D), KL_S likewise, the paper's
//! rewards R = 1 − KL, and 0–100 display scores from the calibration — of
//! KL_D, or, for models that score by it (the manifest's
//! `dynamics.score`), of the dynamics window's prediction error: how far
//! it is from what the expert model predicted one window earlier.

mod advice;
mod config;
pub mod evaluate;
mod features;
mod gauss;
pub mod manifest;
mod model;
mod prediction;
pub mod ranges;
pub mod resample;
pub mod runtime;
mod scores;

use std::path::{Path, PathBuf};
use std::sync::Arc;

use serde::{Deserialize, Serialize};

use advice::{dynamic_advice, safety_advice};
pub use config::ModelConfig;
pub use features::{FeatureStream, Point};
pub use gauss::Reference;
pub use manifest::Manifest;
use model::OnnxModel;
use prediction::Predictions;
pub use scores::{summarise, SessionScore, StepScore};

use crate::sim::Metrics;

/// The manifest's file name inside the models folder.
pub const MANIFEST: &str = "manifest.json";

/// Errors loading or running the scorer.
#[derive(Debug, thiserror::Error)]
pub enum ScoreError {
    /// A file could not be read.
    #[error("{file}: {why}")]
    Io {
        /// File.
        file: String,
        /// What went wrong.
        why: String,
    },
    /// The manifest is malformed or inconsistent.
    #[error("{file}: {why}")]
    Manifest {
        /// File.
        file: String,
        /// What is wrong.
        why: String,
    },
    /// A model file is missing or does not match the manifest.
    #[error("{file}: {why}")]
    Model {
        /// File.
        file: String,
        /// What is wrong.
        why: String,
    },
    /// Running a model failed.
    #[error("running {file}: {why}")]
    Run {
        /// File.
        file: String,
        /// What went wrong.
        why: String,
    },
    /// Samples out of order or not finite.
    #[error(transparent)]
    Samples(#[from] crate::score::resample::ResampleError),
}

/// Which reference the KL is taken against.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ReferenceKind {
    /// p_E, moment-matched to the training experts' posteriors.
    #[default]
    Expert,
    /// The prior N(0, I), as the paper's published code has it.
    Prior,
}

crate::choices::named_choices!(ReferenceKind { Expert => "expert", Prior => "prior" });

/// One member of the dynamics ensemble, loaded: its encoder, the
/// reference its KL is taken against, and its display calibration.
struct DynamicsModel {
    encoder: OnnxModel,
    reference: Reference,
    calibration: manifest::Calibration,
}

struct Inner {
    manifest: Manifest,
    reference: ReferenceKind,
    folder: PathBuf,
    /// The dynamics ensemble, its first member first (one for a single
    /// model).
    dynamics: Vec<DynamicsModel>,
    safety: OnnxModel,
    decoder: OnnxModel,
    ref_safety: Reference,
}

/// The loaded scorer; cheap to clone, shared by every session.
#[derive(Clone)]
pub struct Scorer(Arc<Inner>);

impl std::fmt::Debug for Scorer {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Scorer")
            .field("folder", &self.0.folder)
            .finish_non_exhaustive()
    }
}

impl Scorer {
    /// Load the models of `folder` (its `manifest.json` and the files it
    /// names) against the expert reference.
    pub fn load(folder: &Path) -> Result<Self, ScoreError> {
        Self::load_with(folder, ReferenceKind::Expert)
    }

    /// Load with the KL taken against `reference`.
    pub fn load_with(folder: &Path, reference: ReferenceKind) -> Result<Self, ScoreError> {
        let mpath = folder.join(MANIFEST);
        let file = mpath.display().to_string();
        let text = std::fs::read_to_string(&mpath).map_err(|e| ScoreError::Io {
            file: file.clone(),
            why: e.to_string(),
        })?;
        let manifest = Manifest::parse(&text, &file)?;
        let w = manifest.window as i64;
        let (d, s) = (&manifest.dynamics, &manifest.safety);
        let (kd, ks) = (d.features.len() as i64, s.features.len() as i64);
        let (ld, ls) = (d.latent as i64, s.latent as i64);
        let dynamics_encoder = |file: &str| {
            OnnxModel::load(
                &folder.join(file),
                &[("window", vec![None, Some(w), Some(kd)])],
                &[
                    ("mu", vec![None, Some(ld)]),
                    ("logvar", vec![None, Some(ld)]),
                ],
            )
        };
        // The first member's encoder first: a window or feature count the
        // models were not exported for is reported against it.
        let first_encoder = dynamics_encoder(&d.encoder)?;
        let safety = OnnxModel::load(
            &folder.join(&s.encoder),
            &[("counts", vec![None, Some(ks)])],
            &[
                ("mu", vec![None, Some(ls)]),
                ("logvar", vec![None, Some(ls)]),
            ],
        )?;
        let decoder = OnnxModel::load(
            &folder.join(&d.decoder),
            &[("z", vec![None, Some(ld)]), ("first", vec![None, Some(kd)])],
            &[("prediction", vec![None, Some(w), Some(kd)])],
        )?;
        let reference_of = |g: &manifest::Gaussian, what: &str| match reference {
            ReferenceKind::Prior => Ok(Reference::standard(g.mean.len())),
            ReferenceKind::Expert => Reference::new(g).ok_or_else(|| ScoreError::Manifest {
                file: file.clone(),
                why: format!("{what}.expert.cov is not symmetric positive definite"),
            }),
        };
        // A manifest fitted against the prior stores N(0, I) as its
        // reference; say so whatever was asked.
        let reference = match manifest.reference {
            ReferenceKind::Prior => ReferenceKind::Prior,
            ReferenceKind::Expert => reference,
        };
        let mut dynamics = vec![DynamicsModel {
            encoder: first_encoder,
            reference: reference_of(&d.expert, "dynamics")?,
            calibration: d.calibration,
        }];
        for (k, member) in d.ensemble.iter().enumerate() {
            dynamics.push(DynamicsModel {
                encoder: dynamics_encoder(&member.encoder)?,
                reference: reference_of(&member.expert, &format!("dynamics.ensemble[{k}]"))?,
                calibration: member.calibration,
            });
        }
        let ref_safety = reference_of(&s.expert, "safety")?;
        Ok(Self(Arc::new(Inner {
            manifest,
            reference,
            folder: folder.to_path_buf(),
            dynamics,
            safety,
            decoder,
            ref_safety,
        })))
    }

    /// The manifest.
    pub fn manifest(&self) -> &Manifest {
        &self.0.manifest
    }

    /// The model configuration in use.
    pub fn config(&self) -> ModelConfig {
        let m = &self.0.manifest;
        ModelConfig {
            configuration: m.training.settings["features"]
                .as_str()
                .unwrap_or("paper")
                .to_string(),
            dynamic_features: m.dynamics.features.clone(),
            safety_features: m.safety.features.clone(),
            safety_counts: m.safety.counts,
            dynamic_score: m.dynamics.score,
            dynamic_members: self.0.dynamics.len(),
            window: m.window,
            sample_rate_hz: m.sample_rate_hz,
            reference: self.0.reference,
            trained_on: m.training.fingerprint.clone(),
        }
    }

    /// Whether `other` is this scorer (the same loaded models, shared), not
    /// only one loaded from equal files.
    pub fn same(&self, other: &Scorer) -> bool {
        Arc::ptr_eq(&self.0, &other.0)
    }

    /// A new stream for one session.
    pub fn stream(&self) -> Result<ScoreStream, ScoreError> {
        Ok(ScoreStream {
            scorer: self.clone(),
            features: FeatureStream::new(&self.0.manifest)?,
            predictions: Predictions::default(),
        })
    }

    /// Run both encoders (and, scoring by prediction error, the decoder) on
    /// `points`, the next points of one session, one batch each: the step
    /// scores. `predictions` carries the session's earlier predictions.
    fn score_points(
        &self,
        points: &[Point],
        predictions: &mut Predictions,
    ) -> Result<Vec<StepScore>, ScoreError> {
        if points.is_empty() {
            return Ok(Vec::new());
        }
        let m = &self.0.manifest;
        let (w, kd, ks) = (m.window, m.dynamics.features.len(), m.safety.features.len());
        let (ld, ls) = (m.dynamics.latent, m.safety.latent);
        let b = points.len();
        let windows: Vec<f32> = points
            .iter()
            .flat_map(|p| p.window.iter().copied())
            .collect();
        let counts: Vec<f32> = points
            .iter()
            .flat_map(|p| p.counts.iter().copied())
            .collect();
        // Each member of the dynamics ensemble: `(mu, logvar)` of every point.
        // Every member but the last runs on a copy of the windows, the last
        // on the windows themselves: a single model copies nothing.
        let members = &self.0.dynamics;
        let mut dyn_out = Vec::with_capacity(members.len());
        if let Some((last, others)) = members.split_last() {
            for member in others {
                dyn_out.push(
                    member
                        .encoder
                        .run(vec![(windows.clone(), vec![b, w, kd])])?,
                );
            }
            dyn_out.push(last.encoder.run(vec![(windows, vec![b, w, kd])])?);
        }
        let safe_out = self.0.safety.run(vec![(counts, vec![b, ks])])?;
        let errors = match m.dynamics.score {
            manifest::DynamicScore::Kl => None,
            // A single model (the manifest's check): the first member's.
            manifest::DynamicScore::PredictionError => Some(
                points
                    .iter()
                    .enumerate()
                    .map(|(i, p)| {
                        self.prediction_error(predictions, p, &dyn_out[0][0][i * ld..(i + 1) * ld])
                    })
                    .collect::<Result<Vec<f64>, ScoreError>>()?,
            ),
        };
        Ok(points
            .iter()
            .enumerate()
            .map(|(i, p)| {
                let kl_members = self
                    .0
                    .dynamics
                    .iter()
                    .zip(&dyn_out)
                    .map(|(member, out)| {
                        member
                            .reference
                            .kl(&out[0][i * ld..(i + 1) * ld], &out[1][i * ld..(i + 1) * ld])
                    })
                    .collect();
                let kl_s = self.0.ref_safety.kl(
                    &safe_out[0][i * ls..(i + 1) * ls],
                    &safe_out[1][i * ls..(i + 1) * ls],
                );
                self.step_score(p, kl_members, kl_s, errors.as_ref().map(|e| e[i]))
            })
            .collect())
    }

    fn step_score(
        &self,
        p: &Point,
        kl_dynamic_members: Vec<f64>,
        kl_safety: f64,
        error_dynamic: Option<f64>,
    ) -> StepScore {
        let m = &self.0.manifest;
        let members = &self.0.dynamics;
        let n = kl_dynamic_members.len().max(1) as f64;
        // Summed in member order and divided once, as the pipeline's mean:
        // a single model's score is its own, bit for bit.
        let kl_dynamic = kl_dynamic_members.iter().sum::<f64>() / n;
        let dynamic = match error_dynamic {
            Some(error) => members[0].calibration.display(error),
            None => {
                members
                    .iter()
                    .zip(&kl_dynamic_members)
                    .map(|(member, kl)| member.calibration.display(*kl))
                    .sum::<f64>()
                    / n
            }
        };
        let safety = m.safety.calibration.display(kl_safety);
        StepScore {
            time: p.time,
            kl_dynamic,
            kl_dynamic_members,
            kl_safety,
            error_dynamic,
            r_dynamic: 1.0 - kl_dynamic,
            r_safety: 1.0 - kl_safety,
            dynamic,
            safety,
            dynamic_advice: (dynamic < 100.0)
                .then(|| dynamic_advice(m, &p.latest))
                .flatten(),
            safety_advice: (safety < 100.0)
                .then(|| safety_advice(m, &p.counts, 100.0 - safety))
                .flatten(),
        }
    }

    /// Score a whole session (samples `(time s, metrics)` in time order):
    /// every model point in one batched run per model.
    pub fn score_session(&self, samples: &[(f64, Metrics)]) -> Result<SessionScore, ScoreError> {
        let mut features = FeatureStream::new(&self.0.manifest)?;
        let mut points = Vec::new();
        for (t, m) in samples {
            points.extend(features.push(*t, m)?);
        }
        Ok(summarise(
            self.score_points(&points, &mut Predictions::default())?,
        ))
    }

    /// The dynamics decoder's free-running prediction of the next window
    /// from latent `z` and the last sample `first` (normalised), for the
    /// predicted-versus-actual display: `window × features`, normalised.
    pub fn predict(&self, z: &[f32], first: &[f32]) -> Result<Vec<f32>, ScoreError> {
        let m = &self.0.manifest;
        let out = self.0.decoder.run(vec![
            (z.to_vec(), vec![1, m.dynamics.latent]),
            (first.to_vec(), vec![1, m.dynamics.features.len()]),
        ])?;
        Ok(out.into_iter().next().unwrap_or_default())
    }

    /// Members of the dynamics ensemble (1 for a single model).
    pub fn dynamic_members(&self) -> usize {
        self.0.dynamics.len()
    }

    /// Each dynamics ensemble member's display calibration, first member
    /// first.
    pub fn dynamic_calibrations(
        &self,
    ) -> impl ExactSizeIterator<Item = manifest::Calibration> + '_ {
        self.0.dynamics.iter().map(|m| m.calibration)
    }

    fn member(&self, member: usize) -> Result<&DynamicsModel, ScoreError> {
        self.0
            .dynamics
            .get(member)
            .ok_or_else(|| ScoreError::Manifest {
                file: self.0.folder.join(MANIFEST).display().to_string(),
                why: format!(
                    "no dynamics member {member} (the ensemble has {})",
                    self.0.dynamics.len()
                ),
            })
    }

    /// Encoder outputs `(mu, logvar)` of dynamics ensemble member `member`
    /// (0 first) for `windows` (`batch × window × features`, row-major):
    /// for the parity test.
    pub fn encode_dynamics(
        &self,
        member: usize,
        windows: &[f32],
        batch: usize,
    ) -> Result<Vec<Vec<f32>>, ScoreError> {
        let m = &self.0.manifest;
        self.member(member)?.encoder.run(vec![(
            windows.to_vec(),
            vec![batch, m.window, m.dynamics.features.len()],
        )])
    }

    /// Encoder outputs `(mu, logvar)` of the safety model for `counts`
    /// (`batch × features`): for the parity test.
    pub fn encode_safety(&self, counts: &[f32], batch: usize) -> Result<Vec<Vec<f32>>, ScoreError> {
        let m = &self.0.manifest;
        self.0.safety.run(vec![(
            counts.to_vec(),
            vec![batch, m.safety.features.len()],
        )])
    }

    /// KL(p_E ‖ N(0, I)) of the dynamics reference, nats (≈ 0: the latent
    /// has collapsed to the prior; 0 with the prior as the reference); of
    /// an ensemble, its members' mean.
    pub fn dynamic_reference_divergence(&self) -> f64 {
        let d = &self.0.dynamics;
        d.iter()
            .map(|m| m.reference.divergence_from_prior())
            .sum::<f64>()
            / d.len().max(1) as f64
    }

    /// KL of given encoder outputs to dynamics member `member`'s reference.
    pub fn kl_dynamic(&self, member: usize, mu: &[f32], logvar: &[f32]) -> Result<f64, ScoreError> {
        Ok(self.member(member)?.reference.kl(mu, logvar))
    }

    /// KL of given encoder outputs to the safety reference.
    pub fn kl_safety(&self, mu: &[f32], logvar: &[f32]) -> f64 {
        self.0.ref_safety.kl(mu, logvar)
    }
}

/// The streaming scorer of one session.
#[derive(Debug, Clone)]
pub struct ScoreStream {
    scorer: Scorer,
    features: FeatureStream,
    predictions: Predictions,
}

impl ScoreStream {
    /// The scorer it streams from.
    pub fn scorer(&self) -> &Scorer {
        &self.scorer
    }

    /// Push one sample; the score of the last model point it completes,
    /// if any (a sample can complete several when samples are sparser than
    /// the model rate: [`ScoreStream::push_all`] returns them all).
    pub fn push(&mut self, time: f64, metrics: &Metrics) -> Result<Option<StepScore>, ScoreError> {
        Ok(self.push_all(time, metrics)?.pop())
    }

    /// Every score of the points one sample completes, each scored in its
    /// own run, as a live session scores them.
    pub fn push_all(&mut self, time: f64, metrics: &Metrics) -> Result<Vec<StepScore>, ScoreError> {
        let points = self.features.push(time, metrics)?;
        let mut out = Vec::with_capacity(points.len());
        for p in points {
            out.extend(
                self.scorer
                    .score_points(std::slice::from_ref(&p), &mut self.predictions)?,
            );
        }
        Ok(out)
    }
}
