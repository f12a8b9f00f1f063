//! Adam as `torch.optim.Adam` computes it (no weight decay, no AMSGrad):
//! the same update in the same order, so a step here equals PyTorch's on
//! the same parameters and gradients (checked by the models venv's pytest).

use serde::{Deserialize, Serialize};

/// Adam's state for one list of parameter tensors.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Adam {
    /// Learning rate (annealed by the trainer).
    pub lr: f64,
    /// First-moment decay.
    pub beta1: f64,
    /// Second-moment decay.
    pub beta2: f64,
    /// Denominator floor (CleanRL's 1e-5, not PyTorch's default 1e-8).
    pub eps: f64,
    /// Steps taken.
    pub t: u64,
    m: Vec<Vec<f64>>,
    v: Vec<Vec<f64>>,
}

impl Adam {
    /// Fresh state for tensors of the given lengths.
    pub fn new(lr: f64, eps: f64, sizes: &[usize]) -> Self {
        Self {
            lr,
            beta1: 0.9,
            beta2: 0.999,
            eps,
            t: 0,
            m: sizes.iter().map(|&n| vec![0.0; n]).collect(),
            v: sizes.iter().map(|&n| vec![0.0; n]).collect(),
        }
    }

    /// One step: `params[i] -= lr · m̂ / (√v̂ + eps)` for every tensor.
    /// Tensors must come in the order and lengths given to [`Adam::new`].
    pub fn step(&mut self, params: &mut [&mut [f64]], grads: &[&[f64]]) {
        self.t += 1;
        let t = self.t as i32;
        let bias1 = 1.0 - self.beta1.powi(t);
        let bias2 = 1.0 - self.beta2.powi(t);
        let step_size = self.lr / bias1;
        let bias2_sqrt = bias2.sqrt();
        for (((p, g), m), v) in params
            .iter_mut()
            .zip(grads)
            .zip(&mut self.m)
            .zip(&mut self.v)
        {
            for (((p, &g), m), v) in p
                .iter_mut()
                .zip(g.iter())
                .zip(m.iter_mut())
                .zip(v.iter_mut())
            {
                // torch: m.lerp_(g, 1 − β1); v.mul_(β2).addcmul_(g, g, 1 − β2).
                *m += (g - *m) * (1.0 - self.beta1);
                *v = *v * self.beta2 + (1.0 - self.beta2) * g * g;
                let denom = v.sqrt() / bias2_sqrt + self.eps;
                *p -= step_size * (*m / denom);
            }
        }
    }
}

/// Scale every gradient so their joint L2 norm is at most `max_norm`, as
/// `torch.nn.utils.clip_grad_norm_`; returns the norm before clipping.
pub fn clip_grad_norm(grads: &mut [&mut [f64]], max_norm: f64) -> f64 {
    let total = grads
        .iter()
        .flat_map(|g| g.iter())
        .map(|g| g * g)
        .sum::<f64>()
        .sqrt();
    let coef = (max_norm / (total + 1e-6)).min(1.0);
    for g in grads.iter_mut() {
        for x in g.iter_mut() {
            *x *= coef;
        }
    }
    total
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn adam_minimises_a_quadratic() {
        let mut x = vec![3.0, -2.0];
        let mut adam = Adam::new(0.1, 1e-8, &[2]);
        for _ in 0..500 {
            let g: Vec<f64> = x.iter().map(|v| 2.0 * v).collect();
            adam.step(&mut [&mut x], &[&g]);
        }
        assert!(x.iter().all(|v| v.abs() < 1e-2), "{x:?}");
    }

    #[test]
    fn the_first_adam_step_moves_each_parameter_by_the_learning_rate() {
        // m̂ = g and v̂ = g² after one step: the step is lr · g/(|g| + eps).
        let mut x = vec![1.0, 1.0];
        let mut adam = Adam::new(0.01, 0.0, &[2]);
        adam.step(&mut [&mut x], &[&[5.0, -0.1]]);
        assert!(
            (x[0] - 0.99).abs() < 1e-12 && (x[1] - 1.01).abs() < 1e-12,
            "{x:?}"
        );
    }

    #[test]
    fn clipping_scales_to_the_max_norm_and_leaves_small_gradients() {
        let (mut a, mut b) = (vec![3.0], vec![4.0]);
        let n = clip_grad_norm(&mut [&mut a, &mut b], 1.0);
        assert_eq!(n, 5.0);
        assert!(((a[0] * a[0] + b[0] * b[0]).sqrt() - 1.0).abs() < 1e-6);
        let mut c = vec![0.1];
        clip_grad_norm(&mut [&mut c], 1.0);
        assert!((c[0] - 0.1).abs() < 1e-6);
    }
}
