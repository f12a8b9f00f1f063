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
//!
//! The penalty may keep only the leading `dims` actions (the machine's
//! setpoints) and leave the rest to the reward: the guide's pace
//! (`--guide-pace`) is constant in the clone's demonstrations, so an anchor
//! on it would pin the pace the rewards differ on.

use nalgebra::{DMatrix, DVector};

use super::mlp::{Mlp, MlpGrad};

/// The mean KL from `reference` to `actor` over the columns of `x`
/// (normalised observations, obs × n), both with σ = exp(`log_std`), over
/// the first `dims` actions (all of them when `dims` is their number or
/// more), and its gradient with respect to `actor`'s parameters.
pub fn kl_and_grad(
    actor: &Mlp,
    reference: &Mlp,
    log_std: &DVector<f64>,
    x: &DMatrix<f64>,
    dims: usize,
) -> (f64, MlpGrad) {
    let (mu, trace) = actor.forward_traced(x);
    let mu_ref = reference.forward(x);
    let n = x.ncols().max(1) as f64;
    // An action left out weighs 0: no KL and no gradient from it.
    let inv_var: Vec<f64> = log_std
        .iter()
        .enumerate()
        .map(|(i, l)| if i < dims { (-2.0 * l).exp() } else { 0.0 })
        .collect();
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
        let (at_ref, g0) = kl_and_grad(&reference, &reference, &log_std, &x, 2);
        assert_eq!(at_ref, 0.0);
        assert!(g0.params().iter().all(|p| p.iter().all(|v| *v == 0.0)));
        let mut actor = reference.clone();
        for p in actor.params_mut() {
            for v in p.iter_mut() {
                *v += rng.random_range(-0.3..0.3);
            }
        }
        for dims in [1, 2] {
            let (kl, grad) = kl_and_grad(&actor, &reference, &log_std, &x, dims);
            assert!(kl > 0.0);
            crate::ppo::mlp::assert_parameter_gradient(
                &actor,
                &grad,
                |m| kl_and_grad(m, &reference, &log_std, &x, dims).0,
                1e-6,
            );
        }
    }

    #[test]
    fn an_anchor_on_the_leading_actions_ignores_the_others() {
        // The guide's pace (the last action) may move freely under an
        // anchor on the setpoints: moving only its output costs nothing.
        let mut rng = ChaCha8Rng::seed_from_u64(12);
        let reference = Mlp::new(&[3, 5, 2], 1.0, &mut rng);
        let log_std = DVector::from_vec(vec![-1.0, -1.0]);
        let x = DMatrix::from_fn(3, 6, |_, _| rng.random_range(-1.0..1.0));
        let mut actor = reference.clone();
        let last_bias = actor.params_mut().into_iter().last().expect("a bias");
        last_bias[1] += 0.7;
        let (kl_first, g) = kl_and_grad(&actor, &reference, &log_std, &x, 1);
        assert_eq!(kl_first, 0.0);
        assert!(g.params().iter().all(|p| p.iter().all(|v| *v == 0.0)));
        let (kl_all, _) = kl_and_grad(&actor, &reference, &log_std, &x, 2);
        let expected = 0.5 * 0.7 * 0.7 * (2.0f64).exp();
        assert!((kl_all - expected).abs() < 1e-12, "{kl_all} vs {expected}");
    }
}
