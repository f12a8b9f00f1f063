//! The actor-critic: a Gaussian policy with a state-independent log σ and a
//! value function, each a 2 × 64 ELU perceptron (the paper's §4), and the
//! PPO loss with its gradient derived by hand (checked against finite
//! differences here and against PyTorch autograd by the models venv).

use nalgebra::{DMatrix, DVector};
use rand::Rng;
use serde::{Deserialize, Serialize};

use super::mlp::{rand_distr_standard_normal::StandardNormal, Mlp};

/// ½ log 2π.
const HALF_LOG_TAU: f64 = 0.918_938_533_204_672_8;

/// Actor (mean of the action distribution) and critic (state value).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ActorCritic {
    /// Observation → action mean.
    pub actor: Mlp,
    /// log σ of each action dimension, independent of the state.
    pub log_std: DVector<f64>,
    /// Observation → value.
    pub critic: Mlp,
}

/// The coefficients of the PPO loss.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct LossCoefs {
    /// Surrogate clip ε (also the value clip when `clip_value`).
    pub clip: f64,
    /// Clip the value update around the old values, as CleanRL.
    pub clip_value: bool,
    /// Entropy bonus weight.
    pub ent_coef: f64,
    /// Value loss weight.
    pub vf_coef: f64,
    /// Normalise advantages within the minibatch.
    pub norm_adv: bool,
}

/// One minibatch, samples as columns.
#[derive(Debug, Clone)]
pub struct Minibatch {
    /// Normalised observations, obs × n.
    pub obs: DMatrix<f64>,
    /// Actions taken (unclipped samples), act × n.
    pub actions: DMatrix<f64>,
    /// Log-probabilities of the actions when taken.
    pub logp: Vec<f64>,
    /// Advantages.
    pub adv: Vec<f64>,
    /// Returns (value targets).
    pub returns: Vec<f64>,
    /// Values when taken.
    pub values: Vec<f64>,
}

impl Minibatch {
    /// The samples at `idx` (column indices), in that order.
    pub fn select(&self, idx: &[usize]) -> Self {
        let pick = |v: &[f64]| idx.iter().map(|&k| v[k]).collect();
        Self {
            obs: self.obs.select_columns(idx),
            actions: self.actions.select_columns(idx),
            logp: pick(&self.logp),
            adv: pick(&self.adv),
            returns: pick(&self.returns),
            values: pick(&self.values),
        }
    }
}

/// The loss's parts and diagnostics of one minibatch.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize)]
pub struct LossParts {
    /// The total loss, pg − ent_coef·entropy + vf_coef·v.
    pub loss: f64,
    /// Clipped surrogate loss.
    pub policy: f64,
    /// Value loss (½ mean squared error, clipped when asked).
    pub value: f64,
    /// Mean entropy of the policy, nats.
    pub entropy: f64,
    /// The "k3" estimate of KL(old ‖ new), mean((r − 1) − log r).
    pub approx_kl: f64,
    /// Share of samples whose ratio left [1 − ε, 1 + ε].
    pub clip_frac: f64,
}

/// Gradients of the loss in the shapes of an [`ActorCritic`].
pub type Grad = ActorCritic;

impl ActorCritic {
    /// A fresh network: hidden layers of `hidden` units, actor output gain
    /// 0.01 and critic 1 (CleanRL), log σ = 0.
    pub fn new(obs: usize, act: usize, hidden: &[usize], rng: &mut impl Rng) -> Self {
        let sizes = |out: usize| {
            let mut s = vec![obs];
            s.extend_from_slice(hidden);
            s.push(out);
            s
        };
        let actor = Mlp::new(&sizes(act), 0.01, rng);
        let critic = Mlp::new(&sizes(1), 1.0, rng);
        Self {
            actor,
            log_std: DVector::zeros(act),
            critic,
        }
    }

    /// Observation width.
    pub fn obs_dim(&self) -> usize {
        self.actor.inputs()
    }

    /// Action width.
    pub fn act_dim(&self) -> usize {
        self.actor.outputs()
    }

    /// Zeros in every parameter's shape.
    pub fn zeros_like(&self) -> Grad {
        Self {
            actor: self.actor.zeros_like(),
            log_std: DVector::zeros(self.log_std.len()),
            critic: self.critic.zeros_like(),
        }
    }

    /// Sample actions for a batch of observations (obs × n): the actions,
    /// their log-probabilities and the values.
    pub fn act(
        &self,
        obs: &DMatrix<f64>,
        rng: &mut impl Rng,
    ) -> (DMatrix<f64>, Vec<f64>, Vec<f64>) {
        let mean = self.actor.forward(obs);
        let std = self.log_std.map(f64::exp);
        let mut actions = mean.clone();
        for mut col in actions.column_iter_mut() {
            for (i, a) in col.iter_mut().enumerate() {
                *a += std[i] * rng.sample::<f64, _>(StandardNormal);
            }
        }
        let logp = self.log_prob(&mean, &actions);
        let values = self.critic.forward(obs).row(0).iter().copied().collect();
        (actions, logp, values)
    }

    /// The deterministic action (the mean), act × n.
    pub fn mean_action(&self, obs: &DMatrix<f64>) -> DMatrix<f64> {
        self.actor.forward(obs)
    }

    /// Values of a batch of observations.
    pub fn value(&self, obs: &DMatrix<f64>) -> Vec<f64> {
        self.critic.forward(obs).row(0).iter().copied().collect()
    }

    fn log_prob(&self, mean: &DMatrix<f64>, actions: &DMatrix<f64>) -> Vec<f64> {
        let inv_var = self.log_std.map(|l| (-2.0 * l).exp());
        let norm: f64 = self.log_std.iter().map(|l| l + HALF_LOG_TAU).sum();
        (0..mean.ncols())
            .map(|j| {
                let quad: f64 = (0..mean.nrows())
                    .map(|i| {
                        let d = actions[(i, j)] - mean[(i, j)];
                        d * d * inv_var[i]
                    })
                    .sum();
                -0.5 * quad - norm
            })
            .collect()
    }

    /// The entropy of the policy (the same for every state), nats.
    pub fn entropy(&self) -> f64 {
        self.log_std.iter().map(|l| 0.5 + HALF_LOG_TAU + l).sum()
    }

    /// The PPO loss of a minibatch and its gradient with respect to every
    /// parameter (CleanRL's `ppo_continuous_action` loss). The actor's part
    /// (surrogate, log σ) and the critic's (value loss) share no
    /// intermediate, so they run side by side (`rayon::join`, on the pool
    /// the call is made from — one thread if that pool has one); each sums
    /// in its own fixed order, so the result is the same bit for bit on
    /// any number of threads.
    pub fn loss_and_grad(&self, mb: &Minibatch, c: &LossCoefs) -> (LossParts, Grad) {
        let ((mut parts, actor, log_std), (value, critic)) = rayon::join(
            || self.actor_loss_and_grad(mb, c),
            || self.critic_loss_and_grad(mb, c),
        );
        parts.value = value;
        parts.entropy = self.entropy();
        parts.loss = parts.policy - c.ent_coef * parts.entropy + c.vf_coef * parts.value;
        (
            parts,
            Grad {
                actor,
                log_std,
                critic,
            },
        )
    }

    /// The clipped surrogate's part: its loss figures (policy, approx KL,
    /// clip fraction) and the gradients of the actor and log σ.
    fn actor_loss_and_grad(&self, mb: &Minibatch, c: &LossCoefs) -> (LossParts, Mlp, DVector<f64>) {
        let n = mb.obs.ncols();
        let nf = n as f64;
        let (mean, actor_trace) = self.actor.forward_traced(&mb.obs);
        let logp = self.log_prob(&mean, &mb.actions);
        let adv = if c.norm_adv {
            normalise(&mb.adv)
        } else {
            mb.adv.clone()
        };
        let mut parts = LossParts::default();
        // dLoss/dlogp per sample.
        let mut dlogp = vec![0.0; n];
        for j in 0..n {
            let log_ratio = logp[j] - mb.logp[j];
            let ratio = log_ratio.exp();
            parts.approx_kl += ((ratio - 1.0) - log_ratio) / nf;
            if (ratio - 1.0).abs() > c.clip {
                parts.clip_frac += 1.0 / nf;
            }
            let unclipped = -adv[j] * ratio;
            let clipped = -adv[j] * ratio.clamp(1.0 - c.clip, 1.0 + c.clip);
            parts.policy += unclipped.max(clipped) / nf;
            // The max takes the unclipped branch, or the clipped one where
            // the clamp is flat: only the first has a gradient.
            if unclipped >= clipped {
                dlogp[j] = -adv[j] * ratio / nf;
            }
        }
        let mut grad_actor = self.actor.zeros_like();
        let mut grad_log_std = DVector::zeros(self.log_std.len());
        // logp = −½ Σ (a − μ)² / σ² − Σ (log σ + ½ log 2π).
        let inv_var = self.log_std.map(|l| (-2.0 * l).exp());
        let mut dmean = DMatrix::zeros(mean.nrows(), n);
        for j in 0..n {
            for i in 0..mean.nrows() {
                let d = mb.actions[(i, j)] - mean[(i, j)];
                dmean[(i, j)] = dlogp[j] * d * inv_var[i];
                grad_log_std[i] += dlogp[j] * (d * d * inv_var[i] - 1.0);
            }
        }
        // The entropy term: d(−ent_coef · Σ log σ)/d log σ.
        for g in grad_log_std.iter_mut() {
            *g -= c.ent_coef;
        }
        self.actor
            .backward_params(&actor_trace, dmean, &mut grad_actor);
        (parts, grad_actor, grad_log_std)
    }

    /// The value loss (½ squared error, clipped around the old values when
    /// asked) and the critic's gradient.
    fn critic_loss_and_grad(&self, mb: &Minibatch, c: &LossCoefs) -> (f64, Mlp) {
        let n = mb.obs.ncols();
        let nf = n as f64;
        let (value, critic_trace) = self.critic.forward_traced(&mb.obs);
        let mut loss = 0.0;
        let mut dvalue = DMatrix::zeros(1, n);
        for j in 0..n {
            let v = value[(0, j)];
            let err = v - mb.returns[j];
            if c.clip_value {
                let vc = mb.values[j] + (v - mb.values[j]).clamp(-c.clip, c.clip);
                let err_c = vc - mb.returns[j];
                if err * err >= err_c * err_c {
                    loss += 0.5 * err * err / nf;
                    dvalue[(0, j)] = c.vf_coef * err / nf;
                } else {
                    loss += 0.5 * err_c * err_c / nf;
                    // The clipped branch: its clamp is flat outside
                    // [−ε, ε] (no gradient) but passes it inside, bounds
                    // included as torch's, where v_old + (v − v_old) can
                    // round away from v and win the max.
                    if (v - mb.values[j]).abs() <= c.clip {
                        dvalue[(0, j)] = c.vf_coef * err_c / nf;
                    }
                }
            } else {
                loss += 0.5 * err * err / nf;
                dvalue[(0, j)] = c.vf_coef * err / nf;
            }
        }
        let mut grad_critic = self.critic.zeros_like();
        self.critic
            .backward_params(&critic_trace, dvalue, &mut grad_critic);
        (loss, grad_critic)
    }

    /// Every parameter: the actor's tensors, log σ, then the critic's.
    pub fn params(&self) -> Vec<&[f64]> {
        let mut p = self.actor.params();
        p.push(self.log_std.as_slice());
        p.extend(self.critic.params());
        p
    }

    /// [`ActorCritic::params`], mutable.
    pub fn params_mut(&mut self) -> Vec<&mut [f64]> {
        let mut p = self.actor.params_mut();
        p.push(self.log_std.as_mut_slice());
        p.extend(self.critic.params_mut());
        p
    }

    /// How many of [`ActorCritic::params`]' tensors belong to the actor
    /// (log σ included); the rest are the critic's.
    pub fn actor_tensors(&self) -> usize {
        2 * self.actor.layers.len() + 1
    }
}

/// (x − mean) / (std + 1e-8), with PyTorch's unbiased std.
pub fn normalise(x: &[f64]) -> Vec<f64> {
    let n = x.len() as f64;
    let mean = x.iter().sum::<f64>() / n;
    let var = x.iter().map(|v| (v - mean) * (v - mean)).sum::<f64>() / (n - 1.0).max(1.0);
    let std = var.sqrt();
    x.iter().map(|v| (v - mean) / (std + 1e-8)).collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    /// A minibatch where some ratios leave the clip range and some value
    /// updates hit the value clip.
    pub(crate) fn fixture() -> (ActorCritic, Minibatch) {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(11);
        let mut net = ActorCritic::new(5, 3, &[8, 8], &mut rng);
        // Move the actor off its near-zero initial output.
        for l in &mut net.actor.layers {
            l.w *= 5.0;
        }
        net.log_std = DVector::from_vec(vec![-0.3, 0.1, 0.4]);
        let n = 12;
        let obs = DMatrix::from_fn(5, n, |i, j| ((i * 5 + j * 7) % 13) as f64 / 6.0 - 1.0);
        let actions = DMatrix::from_fn(3, n, |i, j| ((i * 3 + j * 5) % 7) as f64 / 3.0 - 1.0);
        let mean = net.actor.forward(&obs);
        let cur = net.log_prob(&mean, &actions);
        // Old log-probabilities spread around the current ones.
        let logp = cur
            .iter()
            .enumerate()
            .map(|(j, l)| l + 0.4 * ((j % 5) as f64 - 2.0))
            .collect();
        let values: Vec<f64> = net
            .value(&obs)
            .iter()
            .enumerate()
            .map(|(j, v)| v + 0.3 * ((j % 3) as f64 - 1.0))
            .collect();
        let adv = (0..n).map(|j| ((j * 7) % 5) as f64 - 2.0).collect();
        let returns = (0..n).map(|j| ((j * 3) % 4) as f64 - 1.5).collect();
        (
            net,
            Minibatch {
                obs,
                actions,
                logp,
                adv,
                returns,
                values,
            },
        )
    }

    #[test]
    fn the_ppo_gradient_matches_finite_differences() {
        let (net, mb) = fixture();
        let c = LossCoefs {
            clip: 0.2,
            clip_value: true,
            ent_coef: 0.01,
            vf_coef: 0.5,
            norm_adv: true,
        };
        let (parts, grad) = net.loss_and_grad(&mb, &c);
        assert!(parts.clip_frac > 0.0 && parts.clip_frac < 1.0, "{parts:?}");
        let h = 1e-6;
        let analytic: Vec<f64> = grad.params().concat();
        let mut k = 0;
        let tensors = net.params().len();
        for t in 0..tensors {
            let len = net.params()[t].len();
            for i in 0..len {
                let mut p = net.clone();
                p.params_mut()[t][i] += h;
                let mut m = net.clone();
                m.params_mut()[t][i] -= h;
                let numeric =
                    (p.loss_and_grad(&mb, &c).0.loss - m.loss_and_grad(&mb, &c).0.loss) / (2.0 * h);
                assert!(
                    (numeric - analytic[k]).abs() < 1e-6 * (1.0 + numeric.abs()),
                    "tensor {t} element {i}: numeric {numeric} analytic {}",
                    analytic[k]
                );
                k += 1;
            }
        }
    }

    #[test]
    fn log_prob_is_the_gaussian_density() {
        let (net, mb) = fixture();
        let mean = net.actor.forward(&mb.obs);
        let lp = net.log_prob(&mean, &mb.actions);
        let j = 3;
        let mut expect = 0.0;
        for i in 0..3 {
            let s = net.log_std[i].exp();
            let d = mb.actions[(i, j)] - mean[(i, j)];
            expect += -(d * d) / (2.0 * s * s) - (s * (2.0 * std::f64::consts::PI).sqrt()).ln();
        }
        assert!((lp[j] - expect).abs() < 1e-10, "{} vs {expect}", lp[j]);
    }
}
