//! PPO's hyperparameters: what a run is trained with, saved in its
//! checkpoint (a resume must match them) and validated before a run starts.

use serde::{Deserialize, Serialize};

use super::policy::LossCoefs;
use super::PpoError;

/// PPO's hyperparameters (defaults: CleanRL's, with the paper's learning
/// rates and ELU 2 × 64 networks).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Hyper {
    /// Environments stepped together.
    pub envs: usize,
    /// Steps per environment per rollout.
    pub rollout: usize,
    /// Minibatches per epoch.
    pub minibatches: usize,
    /// Epochs per update.
    pub epochs: usize,
    /// Actor learning rate (log σ included).
    pub lr_actor: f64,
    /// Critic learning rate.
    pub lr_critic: f64,
    /// Anneal both learning rates linearly to 0 over the run.
    pub anneal_lr: bool,
    /// Discount.
    pub gamma: f64,
    /// GAE λ.
    pub gae_lambda: f64,
    /// Gradient-norm clip over every parameter.
    pub max_grad_norm: f64,
    /// Adam's ε.
    pub adam_eps: f64,
    /// Hidden layer widths.
    pub hidden: Vec<usize>,
    /// The policy's σ at the start, in action units (actions span [−1, 1]):
    /// 1 (log σ = 0) is CleanRL's; the paper's code explores with a fixed
    /// σ of 0.5. Learnt from there (log σ is a parameter).
    pub init_std: f64,
    /// Learn log σ (CleanRL's); `false` keeps σ where the run starts it
    /// (`init_std`, or a warm start's source), as the paper's code's
    /// fixed σ: a fine-tuned clone then explores no wider than it was
    /// cloned to (docs/PPO.md, session 31).
    #[serde(skip_serializing_if = "is_true")]
    pub learn_std: bool,
    /// Updates at the start of the run (numbers 1 ..= this) that fit only
    /// the critic: the actor and log σ keep still, so a warm start's fresh
    /// critic learns the source policy's values before the policy moves on
    /// its advantages. 0: none (CleanRL's).
    #[serde(skip_serializing_if = "is_zero")]
    pub critic_warmup: usize,
    /// Update the observation statistics from each rollout (CleanRL's);
    /// `false` keeps them where the run starts them. They are part of the
    /// policy: a warm start from a clone whose statistics came from its
    /// demonstrations drives differently once rollouts move them (measured:
    /// docs/PPO.md, session 31), with the actor unchanged.
    #[serde(skip_serializing_if = "is_true")]
    pub learn_obs_norm: bool,
    /// CleanRL's `target_kl`: an update stops its epochs after the first
    /// whose last minibatch's approximate KL exceeds this (`None`: every
    /// epoch, CleanRL's default) — a trust region for fine-tuning.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub target_kl: Option<f64>,
    /// β of the KL penalty to the warm start's source policy
    /// ([`super::anchor`]; 0: none). Needs a warm start.
    #[serde(skip_serializing_if = "is_zero_f64")]
    pub anchor_kl: f64,
    /// The number of leading actions the anchor keeps near (`None`: every
    /// action). 4 keeps the machine's setpoints near the clone's and leaves
    /// `--guide-pace`'s fifth action, the guide's pace, to the reward: the
    /// clone never varied it, so anchoring it would pin the pace to the
    /// expert's (docs/PPO.md, "The pacing guide").
    #[serde(skip_serializing_if = "Option::is_none")]
    pub anchor_actions: Option<usize>,
    /// The loss coefficients.
    pub loss: LossCoefs,
}

// Fields at their defaults are left out of a checkpoint, so checkpoints
// of runs that do not use them keep the bytes (and SHA-256s) they had.
fn is_true(b: &bool) -> bool {
    *b
}
fn is_zero(n: &usize) -> bool {
    *n == 0
}
fn is_zero_f64(x: &f64) -> bool {
    *x == 0.0
}

impl Hyper {
    /// Check what a run cannot start with.
    pub fn validate(&self) -> Result<(), PpoError> {
        if self.envs == 0 || self.rollout == 0 || self.minibatches == 0 {
            return Err(PpoError::Config(
                "envs, rollout and minibatches must be at least 1".into(),
            ));
        }
        if self.target_kl.is_some_and(|t| !(t.is_finite() && t > 0.0)) {
            return Err(PpoError::Config(
                "the target KL must be a positive number".into(),
            ));
        }
        if !(self.anchor_kl.is_finite() && self.anchor_kl >= 0.0) {
            return Err(PpoError::Config(
                "the anchor's KL coefficient must be a number ≥ 0".into(),
            ));
        }
        if self.anchor_actions == Some(0) {
            return Err(PpoError::Config(
                "the anchor must keep at least one action".into(),
            ));
        }
        if !(self.gamma > 0.0 && self.gamma <= 1.0) {
            return Err(PpoError::Config(format!(
                "the discount γ must be in (0, 1], got {}",
                self.gamma
            )));
        }
        if !(self.init_std.is_finite() && self.init_std > 0.0) {
            return Err(PpoError::Config(format!(
                "the initial σ must be a positive number, got {}",
                self.init_std
            )));
        }
        Ok(())
    }
}

impl Default for Hyper {
    fn default() -> Self {
        Self {
            envs: 8,
            rollout: 256,
            minibatches: 32,
            epochs: 10,
            lr_actor: 3e-4,
            lr_critic: 1e-3,
            anneal_lr: true,
            gamma: 0.99,
            gae_lambda: 0.95,
            max_grad_norm: 0.5,
            adam_eps: 1e-5,
            hidden: vec![64, 64],
            init_std: 1.0,
            learn_std: true,
            critic_warmup: 0,
            learn_obs_norm: true,
            target_kl: None,
            anchor_kl: 0.0,
            anchor_actions: None,
            loss: LossCoefs {
                clip: 0.2,
                clip_value: true,
                ent_coef: 0.0,
                vf_coef: 0.5,
                norm_adv: true,
            },
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn hyperparameters_at_their_defaults_serialise_as_before_the_options_existed() {
        // Checkpoints of runs that use neither option keep their bytes (the
        // committed policy's provenance records a checkpoint's SHA-256).
        let json = serde_json::to_string(&Hyper::default()).expect("json");
        for field in [
            "learn_std",
            "critic_warmup",
            "learn_obs_norm",
            "target_kl",
            "anchor_kl",
            "anchor_actions",
        ] {
            assert!(!json.contains(field), "{json}");
        }
        let set = Hyper {
            learn_std: false,
            critic_warmup: 7,
            learn_obs_norm: false,
            target_kl: Some(0.01),
            anchor_kl: 0.5,
            anchor_actions: Some(4),
            ..Hyper::default()
        };
        let back: Hyper =
            serde_json::from_str(&serde_json::to_string(&set).expect("json")).expect("parse");
        assert_eq!(back, set);
        let old: Hyper = serde_json::from_str(&json).expect("parse");
        assert_eq!(old, Hyper::default());
    }
}
