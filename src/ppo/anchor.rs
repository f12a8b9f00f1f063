//! A KL penalty that keeps a fine-tuned policy near the one it began from
//! (as RLHF keeps a tuned language model near its supervised start): the
//! learner's loss gains `β · KL(π(·|s) ‖ π_ref(·|s))` averaged over the
//! minibatch's states, π_ref the warm start's source actor. Both Gaussians
//! have the learner's σ, so the KL is its mean part,
//! `Σᵢ (μᵢ − μ_refᵢ)² / (2σᵢ²)`: the penalty moves the actor, never log σ.
//!
//! Why: fine-tuned from a clone of the scripted expert, PPO's updates on a
//! reward whose differences show over minutes drift off the clone's drive
//! (docs/PPO.md, "Towards §5, session 31"); the penalty makes that drift
//! cost what the reward must pay back.

use nalgebra::{DMatrix, DVector};

use super::mlp::{Mlp, MlpGrad};

/// The mean KL from `reference` to `actor` over the columns of `x`
/// (normalised observations, obs × n), both with σ = exp(`log_std`), and
/// its gradient with respect to `actor`'s parameters.
pub fn kl_and_grad(
    actor: &Mlp,
    reference: &Mlp,
    log_std: &DVector<f64>,
    x: &DMatrix<f64>,
) -> (f64, MlpGrad) {
    let (mu, trace) = actor.forward_traced(x);
    let mu_ref = reference.forward(x);
    let n = x.ncols().max(1) as f64;
    let inv_var: Vec<f64> = log_std.iter().map(|l| (-2.0 * l).exp()).collect();
    let mut d = mu - mu_ref;
    let mut kl = 0.0;
    for mut col in d.column_iter_mut() {
        for (i, v) in col.iter_mut().enumerate() {
            kl += 0.5 * *v * *v * inv_var[i];
            *v *= inv_var[i] / n;
        }
    }
    let mut grad = actor.zeros_like();
    actor.backward_params(&trace, d, &mut grad);
    (kl / n, grad)
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    #[test]
    fn the_anchor_kl_is_zero_at_the_reference_and_its_gradient_matches_finite_differences() {
        let mut rng = ChaCha8Rng::seed_from_u64(11);
        let reference = Mlp::new(&[3, 5, 2], 1.0, &mut rng);
        let log_std = DVector::from_vec(vec![-1.2, -0.4]);
        let x = DMatrix::from_fn(3, 4, |_, _| rng.random_range(-1.0..1.0));
        let (at_ref, g0) = kl_and_grad(&reference, &reference, &log_std, &x);
        assert_eq!(at_ref, 0.0);
        assert!(g0.params().iter().all(|p| p.iter().all(|v| *v == 0.0)));
        let mut actor = reference.clone();
        for p in actor.params_mut() {
            for v in p.iter_mut() {
                *v += rng.random_range(-0.3..0.3);
            }
        }
        let (kl, grad) = kl_and_grad(&actor, &reference, &log_std, &x);
        assert!(kl > 0.0);
        crate::ppo::mlp::assert_parameter_gradient(
            &actor,
            &grad,
            |m| kl_and_grad(m, &reference, &log_std, &x).0,
            1e-6,
        );
    }
}
