//! What a training run writes: the learner's whole state (to resume) and
//! the policy file — a stable, documented JSON (docs/PPO.md) that `ppo
//! eval`, `drive --policy` and the ONNX exporter read.

use std::path::Path;

use nalgebra::{DMatrix, DVector};
use serde::{Deserialize, Serialize};

use super::mlp::{Dense, Mlp};
use super::normalize::{ObsNorm, CLIP};
use super::train::Learner;
use super::PpoError;

/// The policy file's `format`.
pub const POLICY_FORMAT: u32 = 1;

/// One dense layer as PyTorch's `nn.Linear` holds it: `w[out][in]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct LayerFile {
    /// Weights, one row per output.
    pub w: Vec<Vec<f64>>,
    /// Biases, one per output.
    pub b: Vec<f64>,
}

/// Where a warm-started run's policy came from (`--warm-start`): recorded
/// in the run's checkpoint and policy file, so a policy says what it was
/// fine-tuned from, and so on back to a run begun from scratch.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct BegunFrom {
    /// The source run's folder, as it was given.
    pub dir: String,
    /// SHA-256 (hex) of the source's `checkpoint.json` as read.
    pub checkpoint_sha256: String,
    /// The source's reward mode (`task`, `dynamic`, `safety`,
    /// `dynamic+safety`).
    pub reward: String,
    /// The source run's seed.
    pub seed: u64,
    /// Environment steps the source had trained.
    pub global_step: u64,
    /// SHA-256 of the scorer manifest the source trained with, if any.
    pub scorer_fingerprint: Option<String>,
    /// What the source itself was begun from (none: from scratch).
    pub begun_from: Option<Box<BegunFrom>>,
}

/// A trained policy: normalisation, actor and critic, and what it was
/// trained on. `action = clip(actor((clip((obs − mean)/√(var + eps), ±obs_clip))), ±1)`;
/// every hidden layer is followed by ELU (α = 1), the last by nothing.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PolicyFile {
    /// [`POLICY_FORMAT`].
    pub format: u32,
    /// Observation width.
    pub obs_dim: usize,
    /// Action width (swing, boom, stick, bucket for the excavator).
    pub act_dim: usize,
    /// Hidden activation, `"elu"`.
    pub activation: String,
    /// Observation means.
    pub obs_mean: Vec<f64>,
    /// Observation variances.
    pub obs_var: Vec<f64>,
    /// Variance floor.
    pub obs_eps: f64,
    /// Normalised observation clip.
    pub obs_clip: f64,
    /// Actor layers, input first.
    pub actor: Vec<LayerFile>,
    /// log σ of each action component.
    pub log_std: Vec<f64>,
    /// Critic layers, input first.
    pub critic: Vec<LayerFile>,
    /// The environment it was trained in (the excavator's settings), as
    /// the trainer recorded it.
    pub env: serde_json::Value,
    /// The run's seed.
    pub seed: u64,
    /// Environment steps it was trained for (since its warm start, if it
    /// had one).
    pub global_step: u64,
    /// The run its training began from (`--warm-start`); absent for a run
    /// from scratch.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub begun_from: Option<BegunFrom>,
    /// SHA-256 (hex) of the scorer manifest (`models/manifest.json`) the
    /// run trained with: its learned rewards came from it, or, for a
    /// `task` run, its logged R_D and R_S. Absent where no scorer was
    /// loaded, and in files written before it was recorded.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub scorer_fingerprint: Option<String>,
}

fn layers_out(m: &Mlp) -> Vec<LayerFile> {
    m.layers
        .iter()
        .map(|l| LayerFile {
            w: l.w
                .row_iter()
                .map(|r| r.iter().copied().collect())
                .collect(),
            b: l.b.iter().copied().collect(),
        })
        .collect()
}

fn layers_in(layers: &[LayerFile], what: &str) -> Result<Mlp, PpoError> {
    let mut out = Vec::with_capacity(layers.len());
    let mut width: Option<usize> = None;
    for (i, l) in layers.iter().enumerate() {
        let rows = l.w.len();
        let cols = l.w.first().map_or(0, Vec::len);
        if rows == 0 || cols == 0 || l.w.iter().any(|r| r.len() != cols) || l.b.len() != rows {
            return Err(PpoError::Config(format!(
                "{what} layer {i}: ragged or empty weights"
            )));
        }
        if width.is_some_and(|w| w != cols) {
            return Err(PpoError::Config(format!(
                "{what} layer {i}: {cols} inputs after {width:?} outputs"
            )));
        }
        if l.w.iter().flatten().chain(&l.b).any(|v| !v.is_finite()) {
            return Err(PpoError::Config(format!(
                "{what} layer {i}: a weight is not finite"
            )));
        }
        width = Some(rows);
        out.push(Dense {
            w: DMatrix::from_fn(rows, cols, |r, c| l.w[r][c]),
            b: DVector::from_vec(l.b.clone()),
        });
    }
    Ok(Mlp { layers: out })
}

impl PolicyFile {
    /// The policy of a learner, with the environment settings it ran.
    pub fn from_learner(l: &Learner, env: serde_json::Value) -> Self {
        Self {
            format: POLICY_FORMAT,
            obs_dim: l.net.obs_dim(),
            act_dim: l.net.act_dim(),
            activation: "elu".into(),
            obs_mean: l.obs_norm.rms.mean.clone(),
            obs_var: l.obs_norm.rms.var.clone(),
            obs_eps: 1e-8,
            obs_clip: CLIP,
            actor: layers_out(&l.net.actor),
            log_std: l.net.log_std.iter().copied().collect(),
            critic: layers_out(&l.net.critic),
            env,
            seed: l.seed,
            global_step: l.global_step,
            begun_from: None,
            scorer_fingerprint: None,
        }
    }

    /// Read and check a policy file.
    pub fn load(path: &Path) -> Result<Self, PpoError> {
        let text = std::fs::read_to_string(path)
            .map_err(|e| PpoError::Config(format!("reading {}: {e}", path.display())))?;
        let f: Self = serde_json::from_str(&text)
            .map_err(|e| PpoError::Config(format!("{}: {e}", path.display())))?;
        f.policy()
            .map_err(|e| PpoError::Config(format!("{}: {e}", path.display())))?;
        Ok(f)
    }

    /// Write it (pretty JSON).
    pub fn save(&self, path: &Path) -> Result<(), PpoError> {
        let text = serde_json::to_string_pretty(self)
            .map_err(|e| PpoError::Config(format!("serialising the policy: {e}")))?;
        std::fs::write(path, text)
            .map_err(|e| PpoError::Config(format!("writing {}: {e}", path.display())))
    }

    /// The environment settings it was trained in, parsed and validated.
    pub fn env_config(&self) -> Result<super::excavator::ExcavatorConfig, PpoError> {
        let config: super::excavator::ExcavatorConfig = serde_json::from_value(self.env.clone())
            .map_err(|e| PpoError::Config(format!("the policy's environment settings: {e}")))?;
        config.validate()?;
        Ok(config)
    }

    /// The runnable policy, after checking every shape.
    pub fn policy(&self) -> Result<Policy, PpoError> {
        if self.format != POLICY_FORMAT {
            return Err(PpoError::Config(format!(
                "policy format {} (this build reads {POLICY_FORMAT})",
                self.format
            )));
        }
        if self.activation != "elu" {
            return Err(PpoError::Config(format!(
                "activation {:?}: only \"elu\"",
                self.activation
            )));
        }
        // The Rust forward pass normalises with these two constants; a file
        // that says otherwise would act differently here and in its ONNX.
        if self.obs_eps != 1e-8 || self.obs_clip != CLIP {
            return Err(PpoError::Config(format!(
                "obs_eps {} and obs_clip {}: this build reads 1e-8 and {CLIP}",
                self.obs_eps, self.obs_clip
            )));
        }
        let actor = layers_in(&self.actor, "actor")?;
        let critic = layers_in(&self.critic, "critic")?;
        let shapes_ok = actor.inputs() == self.obs_dim
            && critic.inputs() == self.obs_dim
            && actor.outputs() == self.act_dim
            && critic.outputs() == 1
            && self.log_std.len() == self.act_dim
            && self.obs_mean.len() == self.obs_dim
            && self.obs_var.len() == self.obs_dim;
        if !shapes_ok {
            return Err(PpoError::Config(format!(
                "shapes disagree with obs_dim {} and act_dim {}",
                self.obs_dim, self.act_dim
            )));
        }
        if self.obs_var.iter().any(|v| !(v.is_finite() && *v >= 0.0))
            || self.obs_mean.iter().any(|v| !v.is_finite())
        {
            return Err(PpoError::Config(
                "observation statistics are not finite".into(),
            ));
        }
        let mut norm = ObsNorm::new(self.obs_dim);
        norm.rms.mean = self.obs_mean.clone();
        norm.rms.var = self.obs_var.clone();
        Ok(Policy {
            actor,
            norm,
            log_std: self.log_std.clone(),
        })
    }
}

/// A policy ready to act: frozen normalisation and the actor's mean.
#[derive(Debug, Clone)]
pub struct Policy {
    actor: Mlp,
    norm: ObsNorm,
    log_std: Vec<f64>,
}

impl Policy {
    /// From an actor and the observation statistics it was trained with.
    pub fn new(actor: Mlp, norm: ObsNorm, log_std: Vec<f64>) -> Self {
        Self {
            actor,
            norm,
            log_std,
        }
    }

    /// Observation width.
    pub fn obs_dim(&self) -> usize {
        self.actor.inputs()
    }

    /// The actor's mean for one raw observation, unclipped.
    fn mean(&self, raw: &[f64]) -> Vec<f64> {
        let mut x = raw.to_vec();
        self.norm.apply(&mut x);
        let obs = DMatrix::from_column_slice(x.len(), 1, &x);
        self.actor.forward(&obs).iter().copied().collect()
    }

    /// The deterministic action for one raw observation, each component
    /// clipped to [−1, 1].
    pub fn act(&self, raw: &[f64]) -> Vec<f64> {
        self.mean(raw).iter().map(|a| a.clamp(-1.0, 1.0)).collect()
    }

    /// An action sampled from the policy's Gaussian, clipped to [−1, 1]
    /// (as in training).
    pub fn sample(&self, raw: &[f64], rng: &mut impl rand::Rng) -> Vec<f64> {
        use super::mlp::rand_distr_standard_normal::StandardNormal;
        self.mean(raw)
            .iter()
            .zip(&self.log_std)
            .map(|(m, l)| (m + l.exp() * rng.sample::<f64, _>(StandardNormal)).clamp(-1.0, 1.0))
            .collect()
    }
}
