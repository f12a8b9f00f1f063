//! The PPO loop (CleanRL's `ppo_continuous_action`): rollouts from a
//! vector of environments, GAE, clipped-surrogate epochs over shuffled
//! minibatches, both learning rates annealed linearly to zero. A truncated
//! episode's last reward gets γ·V(its final observation) added, so a time
//! limit is not learned as a terminal state. No wall-clock time in here: the
//! caller measures speed, so a run's log is reproducible bit for bit.

use nalgebra::DMatrix;
use rand::seq::SliceRandom;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

pub use super::hyper::Hyper;

use super::adam::{clip_grad_norm, Adam};
use super::env::{Env, VecEnv};
use super::normalize::{ObsNorm, RewardScale};
use super::policy::{ActorCritic, LossCoefs, LossParts, Minibatch};
use super::rollout::Rollout;
use super::PpoError;

/// One update's log line.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct UpdateLog {
    /// Update number, from 1.
    pub update: usize,
    /// Environment steps so far (all environments).
    pub global_step: u64,
    /// Episodes that ended in this update's rollout.
    pub episodes: usize,
    /// Their mean return (unscaled reward), `None` when none ended.
    pub episodic_return: Option<f64>,
    /// Their mean length, steps.
    pub episodic_length: Option<f64>,
    /// Their mean sum of each reward part (the environment's part names).
    pub parts: Vec<Option<f64>>,
    /// The actor's learning rate this update.
    pub lr_actor: f64,
    /// Means over the update's minibatches.
    pub loss: LossParts,
    /// 1 − Var(returns − values)/Var(returns) over the rollout.
    pub explained_variance: f64,
}

/// The learner's whole state: what a checkpoint holds.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Learner {
    /// The networks.
    pub net: ActorCritic,
    /// Observation statistics.
    pub obs_norm: ObsNorm,
    /// Reward scaling statistics.
    pub reward_scale: RewardScale,
    /// Actor optimiser.
    pub adam_actor: Adam,
    /// Critic optimiser.
    pub adam_critic: Adam,
    /// Hyperparameters.
    pub hyper: Hyper,
    /// The run's seed.
    pub seed: u64,
    /// Updates done.
    pub updates_done: usize,
    /// Environment steps done.
    pub global_step: u64,
    /// The policy a KL penalty keeps this one near (`hyper.anchor_kl`; a
    /// warm start's source actor), absent otherwise.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub anchor: Option<super::mlp::Mlp>,
}

/// SplitMix64: independent seeds from one.
pub fn mix(seed: u64, a: u64, b: u64) -> u64 {
    let mut z =
        seed ^ a.wrapping_mul(0x9E37_79B9_7F4A_7C15) ^ b.wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// Which parameters a minibatch step moves.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Moving {
    /// The actor's weights and biases (and log σ when `log_std`).
    pub actor: bool,
    /// Log σ (only when `actor` too).
    pub log_std: bool,
}

impl Moving {
    /// Every parameter (CleanRL's).
    pub const ALL: Moving = Moving {
        actor: true,
        log_std: true,
    };
}

/// One minibatch's optimisation step: the loss and its gradient, the
/// gradient-norm clip over every parameter that `moving` moves, then Adam
/// on the actor's tensors (log σ included) and on the critic's, each with
/// its own optimiser (`adams`: actor, critic). A parameter kept still has
/// its gradient zeroed before the clip, so it neither moves nor shrinks the
/// others' steps; with the actor still its optimiser takes no step at all.
/// With `anchor` (a reference actor, β, the leading actions it keeps) the
/// loss gains β × the mean KL from it ([`super::anchor`]). Returns the loss figures.
pub fn minibatch_step(
    net: &mut ActorCritic,
    adams: [&mut Adam; 2],
    mb: &Minibatch,
    coefs: &LossCoefs,
    max_grad_norm: f64,
    moving: Moving,
    anchor: Option<(&super::mlp::Mlp, f64, usize)>,
) -> LossParts {
    let (mut parts, mut grad) = net.loss_and_grad(mb, coefs);
    if let (Some((reference, beta, dims)), true) = (anchor, moving.actor) {
        let (kl, g) =
            super::anchor::kl_and_grad(&net.actor, reference, &net.log_std, &mb.obs, dims);
        parts.loss += beta * kl;
        for (p, q) in grad.actor.params_mut().into_iter().zip(g.params()) {
            for (a, b) in p.iter_mut().zip(q) {
                *a += beta * b;
            }
        }
    }
    if !moving.actor {
        grad.actor = grad.actor.zeros_like();
    }
    if !moving.actor || !moving.log_std {
        grad.log_std.fill(0.0);
    }
    clip_grad_norm(&mut grad.params_mut(), max_grad_norm);
    let split = net.actor_tensors();
    let grads = grad.params();
    let (g_actor, g_critic) = grads.split_at(split);
    let mut params = net.params_mut();
    let (p_actor, p_critic) = params.split_at_mut(split);
    let [adam_actor, adam_critic] = adams;
    if !moving.actor {
        adam_critic.step(p_critic, g_critic);
        return parts;
    }
    // Two optimisers over disjoint tensors: side by side, as the
    // gradients' halves (the same bits on any number of threads). A log σ
    // kept still has zero gradients into moments that were always zero, so
    // Adam leaves it exactly where it is.
    rayon::join(
        || adam_actor.step(p_actor, g_actor),
        || adam_critic.step(p_critic, g_critic),
    );
    parts
}

impl Learner {
    /// A fresh learner for `obs` × `act`, seeded; log σ starts at
    /// ln `hyper.init_std` (check `hyper` first: [`Hyper::validate`]).
    pub fn new(obs: usize, act: usize, hyper: Hyper, seed: u64) -> Self {
        let mut rng = ChaCha8Rng::seed_from_u64(mix(seed, 0, 0));
        let mut net = ActorCritic::new(obs, act, &hyper.hidden, &mut rng);
        net.log_std.fill(hyper.init_std.ln());
        let sizes = |p: &[&[f64]]| p.iter().map(|t| t.len()).collect::<Vec<_>>();
        let params = net.params();
        let (actor, critic) = params.split_at(net.actor_tensors());
        Self {
            adam_actor: Adam::new(hyper.lr_actor, hyper.adam_eps, &sizes(actor)),
            adam_critic: Adam::new(hyper.lr_critic, hyper.adam_eps, &sizes(critic)),
            obs_norm: ObsNorm::new(obs),
            reward_scale: RewardScale::new(hyper.envs, hyper.gamma),
            net,
            hyper,
            seed,
            updates_done: 0,
            global_step: 0,
            anchor: None,
        }
    }

    /// Normalised observations as columns, updating the statistics first
    /// when `learn` (and the hyperparameters let them learn).
    pub(super) fn normalise(&mut self, raw: &[Vec<f64>], learn: bool) -> DMatrix<f64> {
        if learn && self.hyper.learn_obs_norm {
            self.obs_norm.rms.update(raw.iter().map(|o| o.as_slice()));
        }
        let n = self.net.obs_dim();
        let mut m = DMatrix::zeros(n, raw.len());
        for (j, o) in raw.iter().enumerate() {
            let mut x = o.clone();
            self.obs_norm.apply(&mut x);
            m.column_mut(j).copy_from_slice(&x);
        }
        m
    }

    /// Reset every environment for a run (or a resumed one): episode `k`
    /// of environment `i` is reset with seed `mix(seed, 1 + i, …)`, so a
    /// run is a function of its seed.
    pub fn start<E: Env>(&self, envs: &mut VecEnv<E>) -> Result<Rollout, PpoError> {
        let h = &self.hyper;
        if envs.len() != h.envs {
            return Err(PpoError::Config(format!(
                "{} environments given, the hyperparameters say {}",
                envs.len(),
                h.envs
            )));
        }
        let parts_n = envs.first().map_or(0, |e| e.reward_parts().len());
        let seeds: Vec<u64> = (0..h.envs)
            .map(|i| {
                mix(
                    self.seed,
                    1 + i as u64,
                    self.updates_done as u64 * 1_000_003,
                )
            })
            .collect();
        Ok(Rollout {
            raw_obs: envs.reset(&seeds)?,
            episodes: vec![0; h.envs],
            ep_return: vec![0.0; h.envs],
            ep_len: vec![0; h.envs],
            ep_parts: vec![vec![0.0; parts_n]; h.envs],
        })
    }

    /// Train for `updates` more updates (one rollout of `envs × rollout`
    /// steps each) of a run of `total_updates` (the learning-rate schedule);
    /// `on_update` sees each log line as it is made. Episodes go on across
    /// calls with the same `rollout`.
    pub fn train<E: Env>(
        &mut self,
        envs: &mut VecEnv<E>,
        state: &mut Rollout,
        updates: usize,
        total_updates: usize,
        mut on_update: impl FnMut(&UpdateLog),
    ) -> Result<Vec<UpdateLog>, PpoError> {
        let h = self.hyper.clone();
        if envs.len() != h.envs || state.raw_obs.len() != h.envs {
            return Err(PpoError::Config(
                "the environments are not the ones started".into(),
            ));
        }
        let mut logs = Vec::new();
        for _ in 0..updates {
            let update = self.updates_done + 1;
            let mut rng = ChaCha8Rng::seed_from_u64(mix(self.seed, 2, update as u64));
            let frac = if h.anneal_lr {
                1.0 - (update as f64 - 1.0) / total_updates.max(1) as f64
            } else {
                1.0
            };
            self.adam_actor.lr = frac * h.lr_actor;
            self.adam_critic.lr = frac * h.lr_critic;
            let moving = Moving {
                actor: update > h.critic_warmup,
                log_std: h.learn_std,
            };
            // The rollout on the environments' workers: this thread is one
            // of them while it acts, so a step's environments go to the
            // other by work stealing, not by waking a pool from outside.
            let b = envs.on_workers(|envs| self.collect(envs, state, update, &mut rng))?;
            let batch = b.samples.logp.len();
            let mb_size = (batch / h.minibatches.max(1)).max(1);
            let mut order: Vec<usize> = (0..batch).collect();
            // On the environments' threads: each minibatch's actor and
            // critic halves run side by side (ActorCritic::loss_and_grad).
            let anchor = self
                .anchor
                .as_ref()
                .filter(|_| h.anchor_kl > 0.0)
                .map(|a| (a, h.anchor_kl, h.anchor_actions.unwrap_or(usize::MAX)));
            let (sum, count) = envs.install(|| {
                let mut sum = LossParts::default();
                let mut count = 0.0;
                for _ in 0..h.epochs {
                    order.shuffle(&mut rng);
                    let mut last_kl = 0.0;
                    for idx in order.chunks(mb_size) {
                        let mb = b.samples.select(idx);
                        let parts = minibatch_step(
                            &mut self.net,
                            [&mut self.adam_actor, &mut self.adam_critic],
                            &mb,
                            &h.loss,
                            h.max_grad_norm,
                            moving,
                            anchor,
                        );
                        sum.loss += parts.loss;
                        sum.policy += parts.policy;
                        sum.value += parts.value;
                        sum.entropy += parts.entropy;
                        sum.approx_kl += parts.approx_kl;
                        sum.clip_frac += parts.clip_frac;
                        count += 1.0;
                        last_kl = parts.approx_kl;
                    }
                    if h.target_kl.is_some_and(|t| last_kl > t) {
                        break;
                    }
                }
                (sum, count)
            });
            let c = if count > 0.0 { count } else { 1.0 };
            let mean_loss = LossParts {
                loss: sum.loss / c,
                policy: sum.policy / c,
                value: sum.value / c,
                entropy: sum.entropy / c,
                approx_kl: sum.approx_kl / c,
                clip_frac: sum.clip_frac / c,
            };
            self.updates_done = update;
            let per = |x: f64| (b.episodes > 0).then(|| x / b.episodes as f64);
            let log = UpdateLog {
                update,
                global_step: self.global_step,
                episodes: b.episodes,
                episodic_return: per(b.return_sum),
                episodic_length: per(b.length_sum),
                parts: b.part_sums.iter().map(|&p| per(p)).collect(),
                lr_actor: self.adam_actor.lr,
                loss: mean_loss,
                explained_variance: explained_variance(&b.samples.values, &b.samples.returns),
            };
            on_update(&log);
            logs.push(log);
        }
        Ok(logs)
    }

    /// The policy as it stands (frozen statistics, the actor's mean).
    pub fn policy(&self) -> super::checkpoint::Policy {
        super::checkpoint::Policy::new(
            self.net.actor.clone(),
            self.obs_norm.clone(),
            self.net.log_std.iter().copied().collect(),
        )
    }
}

/// 1 − Var(y − ŷ)/Var(y) (NaN when Var(y) = 0, as CleanRL's).
pub fn explained_variance(pred: &[f64], y: &[f64]) -> f64 {
    let var = |v: &[f64]| {
        let n = v.len().max(1) as f64;
        let m = v.iter().sum::<f64>() / n;
        v.iter().map(|x| (x - m) * (x - m)).sum::<f64>() / n
    };
    let vy = var(y);
    if vy == 0.0 {
        return f64::NAN;
    }
    let diff: Vec<f64> = y.iter().zip(pred).map(|(a, b)| a - b).collect();
    1.0 - var(&diff) / vy
}

#[cfg(test)]
#[path = "train_tests.rs"]
mod tests;
