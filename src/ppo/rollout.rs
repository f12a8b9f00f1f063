//! One update's rollout: every environment stepped `rollout` times with
//! the policy as it stands, the rewards scaled, truncated episodes
//! bootstrapped, and GAE's advantages and returns computed, flattened into
//! the batch the update's epochs draw minibatches from.

use nalgebra::DMatrix;
use rand_chacha::ChaCha8Rng;

use super::env::{Env, VecEnv};
use super::policy::Minibatch;
use super::train::{mix, Learner};
use super::PpoError;

/// Where each environment's episode stands between updates.
#[derive(Debug, Clone)]
pub struct Rollout {
    /// Each environment's current observation, unnormalised.
    pub(super) raw_obs: Vec<Vec<f64>>,
    /// Episodes each environment has ended so far (its reset seeds).
    pub(super) episodes: Vec<u64>,
    /// Each environment's return so far in its episode (unscaled).
    pub(super) ep_return: Vec<f64>,
    /// Each environment's steps so far in its episode.
    pub(super) ep_len: Vec<usize>,
    /// Each environment's sum of each reward part so far in its episode.
    pub(super) ep_parts: Vec<Vec<f64>>,
}

/// A rollout flattened for the update, with what its ended episodes
/// scored.
#[derive(Debug, Clone)]
pub(super) struct Batch {
    /// Every step's sample: sample `t · envs + i` is step `t` of
    /// environment `i` (observations as the policy saw them, normalised;
    /// GAE's advantages; returns = advantage + value, the critic's
    /// targets).
    pub samples: Minibatch,
    /// Episodes that ended in the rollout.
    pub episodes: usize,
    /// Sum of their returns (unscaled).
    pub return_sum: f64,
    /// Sum of their lengths, steps.
    pub length_sum: f64,
    /// Sum over them of each reward part.
    pub part_sums: Vec<f64>,
}

impl Learner {
    /// Step every environment `hyper.rollout` times for update `update`
    /// (sampling from `rng`), updating the observation and reward
    /// statistics as it goes; ended episodes are reset with seeds
    /// [`Learner::start`] describes.
    pub(super) fn collect<E: Env>(
        &mut self,
        envs: &mut VecEnv<E>,
        state: &mut Rollout,
        update: usize,
        rng: &mut ChaCha8Rng,
    ) -> Result<Batch, PpoError> {
        let h = self.hyper.clone();
        let parts_n = state.ep_parts.first().map_or(0, Vec::len);
        let Rollout {
            raw_obs,
            episodes: episode_counter,
            ep_return,
            ep_len,
            ep_parts,
        } = state;
        let (n_env, t_max) = (h.envs, h.rollout);
        let mut obs_buf: Vec<DMatrix<f64>> = Vec::with_capacity(t_max);
        let mut act_buf: Vec<DMatrix<f64>> = Vec::with_capacity(t_max);
        let mut logp_buf = Vec::with_capacity(t_max);
        let mut val_buf = Vec::with_capacity(t_max);
        let mut rew_buf = Vec::with_capacity(t_max);
        let mut done_buf = Vec::with_capacity(t_max);
        let (mut finished, mut fin_return, mut fin_len) = (0usize, 0.0, 0.0);
        let mut fin_parts = vec![0.0; parts_n];
        for _ in 0..t_max {
            let obs = self.normalise(raw_obs, true);
            let (actions, logp, values) = self.net.act(&obs, rng);
            let action_rows: Vec<Vec<f64>> = actions
                .column_iter()
                .map(|c| c.iter().copied().collect())
                .collect();
            let steps = envs.step(&action_rows)?;
            let rewards: Vec<f64> = steps.iter().map(|s| s.reward).collect();
            let ended: Vec<bool> = steps.iter().map(|s| s.terminated || s.truncated).collect();
            let mut scaled = self.reward_scale.scale(&rewards, &ended);
            // Bootstrap truncated episodes from their final observation.
            let truncated: Vec<usize> = (0..n_env)
                .filter(|&i| steps[i].truncated && !steps[i].terminated)
                .collect();
            if !truncated.is_empty() {
                let finals: Vec<Vec<f64>> =
                    truncated.iter().map(|&i| steps[i].obs.clone()).collect();
                let finals = self.normalise(&finals, false);
                let v = self.net.value(&finals);
                for (k, &i) in truncated.iter().enumerate() {
                    scaled[i] += h.gamma * v[k];
                }
            }
            let mut reset_ids = Vec::new();
            for (i, s) in steps.iter().enumerate() {
                ep_return[i] += s.reward;
                ep_len[i] += 1;
                for (acc, p) in ep_parts[i].iter_mut().zip(&s.parts) {
                    *acc += p;
                }
                raw_obs[i] = s.obs.clone();
                if ended[i] {
                    finished += 1;
                    fin_return += ep_return[i];
                    fin_len += ep_len[i] as f64;
                    for (f, p) in fin_parts.iter_mut().zip(&ep_parts[i]) {
                        *f += p;
                    }
                    ep_return[i] = 0.0;
                    ep_len[i] = 0;
                    ep_parts[i].iter_mut().for_each(|p| *p = 0.0);
                    reset_ids.push(i);
                }
            }
            for i in reset_ids {
                episode_counter[i] += 1;
                let k = update as u64 * 1_000_003 + episode_counter[i];
                let seed = mix(self.seed, 1 + i as u64, k);
                raw_obs[i] = envs.reset_one(i, seed)?;
            }
            obs_buf.push(obs);
            act_buf.push(actions);
            logp_buf.push(logp);
            val_buf.push(values);
            rew_buf.push(scaled);
            done_buf.push(ended);
        }
        self.global_step += (n_env * t_max) as u64;
        // GAE over the rollout.
        let last_obs = self.normalise(raw_obs, false);
        let next_value = self.net.value(&last_obs);
        let mut adv = vec![vec![0.0; n_env]; t_max];
        let mut last = vec![0.0; n_env];
        for t in (0..t_max).rev() {
            for i in 0..n_env {
                let not_done = if done_buf[t][i] { 0.0 } else { 1.0 };
                let next_v = if t + 1 == t_max {
                    next_value[i]
                } else {
                    val_buf[t + 1][i]
                };
                let delta = rew_buf[t][i] + h.gamma * next_v * not_done - val_buf[t][i];
                last[i] = delta + h.gamma * h.gae_lambda * not_done * last[i];
                adv[t][i] = last[i];
            }
        }
        // Flatten (t, i) → t·n_env + i.
        let batch = n_env * t_max;
        let obs_dim = self.net.obs_dim();
        let act_dim = self.net.act_dim();
        let mut obs = DMatrix::zeros(obs_dim, batch);
        let mut actions = DMatrix::zeros(act_dim, batch);
        let (mut logp, mut advantages, mut returns, mut values) = (
            Vec::with_capacity(batch),
            Vec::with_capacity(batch),
            Vec::with_capacity(batch),
            Vec::with_capacity(batch),
        );
        for t in 0..t_max {
            for i in 0..n_env {
                let k = t * n_env + i;
                obs.column_mut(k).copy_from(&obs_buf[t].column(i));
                actions.column_mut(k).copy_from(&act_buf[t].column(i));
                logp.push(logp_buf[t][i]);
                advantages.push(adv[t][i]);
                returns.push(adv[t][i] + val_buf[t][i]);
                values.push(val_buf[t][i]);
            }
        }
        Ok(Batch {
            samples: Minibatch {
                obs,
                actions,
                logp,
                adv: advantages,
                returns,
                values,
            },
            episodes: finished,
            return_sum: fin_return,
            length_sum: fin_len,
            part_sums: fin_parts,
        })
    }
}
