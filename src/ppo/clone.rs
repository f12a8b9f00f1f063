//! Behaviour cloning: a policy whose actor's mean is fitted to a scripted
//! operator's actions in the excavator environment, written as a run folder
//! (`checkpoint.json`, `policy.json`, `policy.onnx`, `clone.csv`) that
//! `ppo train --warm-start` reads.
//!
//! Why: the committed reward pays the scripted expert's drive more than any
//! PPO policy's (docs/PPO.md, "Towards §5, session 30"), but PPO from random
//! weights or from a `task` policy never reaches it; a clone starts there.
//! The demonstrations are DART-style: the first episode as the operator
//! drives it, later ones with Gaussian noise added to the executed action
//! while the label stays the operator's own, so the clone also sees how the
//! operator recovers from states slightly off its path.

use std::path::PathBuf;

use nalgebra::DMatrix;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use super::adam::Adam;
use super::env::Env;
use super::excavator::{ExcavatorConfig, ExcavatorEnv, ObsKind, RewardMode};
use super::mlp::rand_distr_standard_normal::StandardNormal;
use super::mlp::{Mlp, MlpGrad};
use super::run::{write_policy_folder, Checkpoint, TrainConfig};
use super::train::{Hyper, Learner};
use super::PpoError;
use crate::operators::{Observation, Style};

/// How a clone is fitted: its demonstrations and the fit.
#[derive(Debug, Clone, PartialEq)]
pub struct CloneSettings {
    /// Demonstration episodes (≥ 1): the first as driven, the rest with
    /// action noise.
    pub episodes: usize,
    /// σ of the N(0, σ²) noise added to each executed action component
    /// after the first episode (action units; actions span [−1, 1]).
    pub action_noise: f64,
    /// Passes over the demonstrations.
    pub epochs: usize,
    /// Pairs per Adam step.
    pub minibatch: usize,
    /// Adam's learning rate.
    pub lr: f64,
    /// The clone's σ (action units), the exploration a warm start begins
    /// with.
    pub std: f64,
    /// The σ of the guide's pace action instead (`guide_pace` only): the
    /// clone learns the expert's pace (0), and a warm start from it must
    /// try other paces to find which its reward pays (`None`: `std`).
    pub pace_std: Option<f64>,
}

impl Default for CloneSettings {
    /// `excaval ppo clone`'s defaults: five demonstrations with σ 0.2 on
    /// the executed actions after the first, 300 epochs of 256-pair
    /// minibatches at 1e-3, the clone's σ 0.1.
    fn default() -> Self {
        Self {
            episodes: 5,
            action_noise: 0.2,
            epochs: 300,
            minibatch: 256,
            lr: 1e-3,
            std: 0.1,
            pace_std: None,
        }
    }
}

/// A clone's settings.
#[derive(Debug, Clone)]
pub struct CloneConfig {
    /// The environment the operator drives and the clone will act in (its
    /// reward is recorded for a later warm start, not used here).
    pub env: ExcavatorConfig,
    /// The scripted operator cloned.
    pub operator: Style,
    /// The demonstrations and the fit.
    pub fit: CloneSettings,
    /// The networks' shape and the hyperparameters a warm start checks.
    pub hyper: Hyper,
    /// Seed of the networks, the noise and the minibatch order.
    pub seed: u64,
    /// The run folder written.
    pub out: PathBuf,
}

/// What the operator did: the environment's observation before each action
/// and the action it chose, clipped to [−1, 1].
#[derive(Debug, Clone, Default)]
pub struct Demonstrations {
    /// Observations, one per action.
    pub obs: Vec<Vec<f64>>,
    /// The operator's actions (swing, boom, stick, bucket).
    pub actions: Vec<Vec<f64>>,
}

/// Drive `c.fit.episodes` episodes with the scripted operator. The pairs before
/// its first move (its start hesitation, which the observation cannot show)
/// are left out: a clone would learn to stand still from them.
pub fn demonstrations(c: &CloneConfig) -> Result<Demonstrations, PpoError> {
    let env_config = ExcavatorConfig {
        reward: RewardMode::Task,
        ..c.env.clone()
    };
    if env_config.observation == ObsKind::Ghost && c.operator != Style::Smooth {
        return Err(PpoError::Config(format!(
            "the `ghost` observation shows the expert's (`smooth`'s) carrot; a clone of `{}` would learn labels the guide does not show",
            c.operator.name()
        )));
    }
    let mut env = ExcavatorEnv::new(env_config, None)?;
    let period = env.action_period();
    let mut rng = ChaCha8Rng::seed_from_u64(c.seed ^ 0x00c1_0e00);
    let mut out = Demonstrations::default();
    for episode in 0..c.fit.episodes.max(1) {
        let mut obs = env.reset(episode as u64)?;
        let mut operator = env.scripted_operator(c.operator);
        let mut moved = false;
        loop {
            // With the pacing guide in the observation the guide's own
            // operator is the one cloned: its labels and the carrot the
            // observation shows are one operator's, also from a start
            // along the course (where a fresh operator would plan the
            // course from its first arc).
            let action: Vec<f64> = match env.ghost_label() {
                Some(a) => a,
                None => {
                    let sp = operator.act(&Observation::of(env.sim()), period);
                    sp.as_array().map(|v| v.clamp(-1.0, 1.0)).to_vec()
                }
            };
            moved |= action.iter().any(|v| *v != 0.0);
            let executed: Vec<f64> = if episode == 0 {
                action.clone()
            } else {
                action
                    .iter()
                    .map(|v| {
                        (v + c.fit.action_noise * rng.sample::<f64, _>(StandardNormal))
                            .clamp(-1.0, 1.0)
                    })
                    .collect()
            };
            if moved {
                out.obs.push(obs);
                out.actions.push(action);
            }
            let t = env.step(&executed)?;
            obs = t.obs;
            if t.terminated || t.truncated {
                break;
            }
        }
    }
    if out.obs.is_empty() {
        return Err(PpoError::Config(format!(
            "the {:?} operator never moved: nothing to clone",
            c.operator
        )));
    }
    Ok(out)
}

/// The cloning loss, mean over the batch of the squared error summed over
/// action components, `L = (1/N) Σₙ ‖actor(xₙ) − aₙ‖²`, and its gradient
/// with respect to the actor's parameters. `x`: normalised observations as
/// columns; `a`: actions as columns.
pub fn loss_and_grad(actor: &Mlp, x: &DMatrix<f64>, a: &DMatrix<f64>) -> (f64, MlpGrad) {
    let (y, trace) = actor.forward_traced(x);
    let diff = y - a;
    let n = x.ncols().max(1) as f64;
    let loss = diff.iter().map(|d| d * d).sum::<f64>() / n;
    let mut grad = actor.zeros_like();
    actor.backward_params(&trace, diff * (2.0 / n), &mut grad);
    (loss, grad)
}

/// The fitted clone and its loss per epoch.
#[derive(Debug, Clone)]
pub struct CloneOutcome {
    /// The learner whose actor, σ and observation statistics a warm start
    /// takes (its critic is untrained).
    pub learner: Learner,
    /// Mean loss over each epoch's minibatches.
    pub losses: Vec<f64>,
    /// Demonstration pairs fitted.
    pub pairs: usize,
}

/// Collect the demonstrations, fit the clone and write its run folder.
pub fn clone_operator(c: &CloneConfig) -> Result<CloneOutcome, PpoError> {
    let positive = |s: f64| s > 0.0 && s.is_finite();
    if !positive(c.fit.std)
        || !c.fit.pace_std.is_none_or(positive)
        || c.fit.minibatch == 0
        || c.fit.lr <= 0.0
    {
        return Err(PpoError::Config(
            "clone: σ and the learning rate must be positive, the minibatch at least 1".into(),
        ));
    }
    if c.fit.pace_std.is_some() && !c.env.guide_pace {
        return Err(PpoError::Config(
            "clone: a pace σ needs the guide's pace action (guide_pace)".into(),
        ));
    }
    c.hyper.validate()?;
    let demos = demonstrations(c)?;
    let obs_dim = demos.obs[0].len();
    let act_dim = demos.actions[0].len();
    let mut learner = Learner::new(obs_dim, act_dim, c.hyper.clone(), c.seed);
    learner
        .obs_norm
        .rms
        .update(demos.obs.iter().map(|o| o.as_slice()));
    learner.net.log_std.fill(c.fit.std.ln());
    if let Some(pace_std) = c.fit.pace_std {
        // The pace is the fifth action (`ExcavatorEnv::act_dim`).
        learner.net.log_std[4] = pace_std.ln();
    }
    let normalised: Vec<Vec<f64>> = demos
        .obs
        .iter()
        .map(|o| {
            let mut x = o.clone();
            learner.obs_norm.apply(&mut x);
            x
        })
        .collect();
    let sizes: Vec<usize> = learner.net.actor.params().iter().map(|p| p.len()).collect();
    let mut adam = Adam::new(c.fit.lr, c.hyper.adam_eps, &sizes);
    let mut rng = ChaCha8Rng::seed_from_u64(c.seed);
    let mut order: Vec<usize> = (0..normalised.len()).collect();
    let mut losses = Vec::with_capacity(c.fit.epochs);
    for _ in 0..c.fit.epochs {
        for i in (1..order.len()).rev() {
            order.swap(i, rng.random_range(0..=i));
        }
        let mut total = 0.0;
        let mut batches = 0;
        for chunk in order.chunks(c.fit.minibatch) {
            let x = DMatrix::from_fn(obs_dim, chunk.len(), |r, k| normalised[chunk[k]][r]);
            let a = DMatrix::from_fn(act_dim, chunk.len(), |r, k| demos.actions[chunk[k]][r]);
            let (loss, grad) = loss_and_grad(&learner.net.actor, &x, &a);
            adam.step(&mut learner.net.actor.params_mut(), &grad.params());
            total += loss;
            batches += 1;
        }
        losses.push(total / batches.max(1) as f64);
    }
    let config = TrainConfig {
        env: c.env.clone(),
        hyper: c.hyper.clone(),
        seed: c.seed,
        total_steps: 0,
        threads: 1,
        out: c.out.clone(),
        checkpoint_every: 10,
        scorer_fingerprint: None,
    };
    let checkpoint = Checkpoint {
        config,
        learner: learner.clone(),
        begun_from: None,
    };
    write_policy_folder(&checkpoint)?;
    let mut log = String::from("epoch,loss\n");
    for (k, l) in losses.iter().enumerate() {
        log.push_str(&format!("{k},{l}\n"));
    }
    let path = c.out.join("clone.csv");
    std::fs::write(&path, log).map_err(|e| PpoError::Config(format!("{}: {e}", path.display())))?;
    Ok(CloneOutcome {
        learner,
        losses,
        pairs: demos.obs.len(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The hand-derived gradient of the cloning loss against central
    /// finite differences on every parameter of a small actor.
    #[test]
    fn the_cloning_gradient_matches_finite_differences() {
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let actor = Mlp::new(&[3, 5, 2], 1.0, &mut rng);
        let x = DMatrix::from_fn(3, 4, |_, _| rng.random_range(-1.0..1.0));
        let a = DMatrix::from_fn(2, 4, |_, _| rng.random_range(-1.0..1.0));
        let (_, grad) = loss_and_grad(&actor, &x, &a);
        crate::ppo::mlp::assert_parameter_gradient(
            &actor,
            &grad,
            |m| loss_and_grad(m, &x, &a).0,
            1e-7,
        );
    }
}
