//! A small multilayer perceptron with hand-derived gradients: ELU between
//! layers, a linear output. Samples are the columns of a matrix
//! (features × batch), so a batch is one matrix product per layer — the
//! networks here are 2 × 64 and a general tensor library would spend more
//! per call than the arithmetic costs (docs/PPO.md).

use nalgebra::{DMatrix, DVector};

use super::elu::{elu, elu_slope};
use super::matmul::{product, Operand};
use rand::Rng;
use serde::{Deserialize, Serialize};

/// One dense layer, `y = W x + b`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Dense {
    /// Weights, outputs × inputs.
    pub w: DMatrix<f64>,
    /// Biases, one per output.
    pub b: DVector<f64>,
}

/// A multilayer perceptron: dense layers with ELU after every one but the
/// last.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Mlp {
    /// Layers, input first.
    pub layers: Vec<Dense>,
}

/// What a forward pass keeps for the backward pass.
#[derive(Debug, Clone)]
pub struct Trace {
    /// Input of each layer (the network input first), features × batch.
    inputs: Vec<DMatrix<f64>>,
    /// Pre-activation of each hidden layer.
    pre: Vec<DMatrix<f64>>,
}

/// Gradients of a loss with respect to every parameter of an [`Mlp`], in
/// the same shapes.
pub type MlpGrad = Mlp;

/// An orthogonal matrix (rows × cols) times `gain`, as
/// `torch.nn.init.orthogonal_`: QR of a standard Gaussian matrix with the
/// signs of R's diagonal folded into Q.
pub fn orthogonal(rows: usize, cols: usize, gain: f64, rng: &mut impl Rng) -> DMatrix<f64> {
    let (n, m) = (rows.max(cols), rows.min(cols));
    let g = DMatrix::from_fn(n, m, |_, _| {
        rng.sample::<f64, _>(rand_distr_standard_normal::StandardNormal)
    });
    let qr = g.qr();
    let (mut q, r) = (qr.q(), qr.r());
    for j in 0..m {
        if r[(j, j)] < 0.0 {
            q.column_mut(j).neg_mut();
        }
    }
    let q = if rows >= cols { q } else { q.transpose() };
    q * gain
}

/// A standard normal sampler without another dependency (Box–Muller on
/// two uniforms; `rand` 0.9 ships no Gaussian).
pub(crate) mod rand_distr_standard_normal {
    use rand::distr::Distribution;
    use rand::Rng;

    /// N(0, 1).
    pub struct StandardNormal;

    impl Distribution<f64> for StandardNormal {
        fn sample<R: Rng + ?Sized>(&self, rng: &mut R) -> f64 {
            // 1 − u lies in (0, 1]: the logarithm is finite.
            let u1: f64 = 1.0 - rng.random::<f64>();
            let u2: f64 = rng.random::<f64>();
            (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
        }
    }
}

impl Mlp {
    /// Layer sizes `sizes[0] → … → sizes[n]`; orthogonal weights with gain
    /// √2 on hidden layers and `out_gain` on the last, zero biases (the
    /// CleanRL initialisation).
    pub fn new(sizes: &[usize], out_gain: f64, rng: &mut impl Rng) -> Self {
        let n = sizes.len().saturating_sub(1);
        let layers = (0..n)
            .map(|i| {
                let gain = if i + 1 == n {
                    out_gain
                } else {
                    std::f64::consts::SQRT_2
                };
                Dense {
                    w: orthogonal(sizes[i + 1], sizes[i], gain, rng),
                    b: DVector::zeros(sizes[i + 1]),
                }
            })
            .collect();
        Self { layers }
    }

    /// Input width.
    pub fn inputs(&self) -> usize {
        self.layers.first().map_or(0, |l| l.w.ncols())
    }

    /// Output width.
    pub fn outputs(&self) -> usize {
        self.layers.last().map_or(0, |l| l.w.nrows())
    }

    /// The same shapes, all zeros (a gradient accumulator).
    pub fn zeros_like(&self) -> Self {
        Self {
            layers: self
                .layers
                .iter()
                .map(|l| Dense {
                    w: DMatrix::zeros(l.w.nrows(), l.w.ncols()),
                    b: DVector::zeros(l.b.len()),
                })
                .collect(),
        }
    }

    /// Forward pass without a trace.
    pub fn forward(&self, x: &DMatrix<f64>) -> DMatrix<f64> {
        self.forward_traced(x).0
    }

    /// Forward pass keeping what [`Mlp::backward`] needs.
    pub fn forward_traced(&self, x: &DMatrix<f64>) -> (DMatrix<f64>, Trace) {
        let mut trace = Trace {
            inputs: Vec::with_capacity(self.layers.len()),
            pre: Vec::with_capacity(self.layers.len()),
        };
        let mut h = x.clone();
        for (i, l) in self.layers.iter().enumerate() {
            let mut z = product(Operand::Plain(&l.w), Operand::Plain(&h));
            for mut col in z.column_iter_mut() {
                col += &l.b;
            }
            trace.inputs.push(h);
            if i + 1 < self.layers.len() {
                h = z.map(elu);
                trace.pre.push(z);
            } else {
                h = z;
            }
        }
        (h, trace)
    }

    /// Backward pass: `dy` is dLoss/dOutput (outputs × batch); adds each
    /// parameter's gradient into `grad` and returns dLoss/dInput.
    pub fn backward(&self, trace: &Trace, dy: DMatrix<f64>, grad: &mut MlpGrad) -> DMatrix<f64> {
        self.backward_with(trace, dy, grad, true)
    }

    /// [`Mlp::backward`] for the parameters alone: the gradient with
    /// respect to the network's input, which training never uses, is not
    /// computed (the first layer's `Wᵀ · d`, a tenth of the backward pass).
    pub fn backward_params(&self, trace: &Trace, dy: DMatrix<f64>, grad: &mut MlpGrad) {
        self.backward_with(trace, dy, grad, false);
    }

    /// The backward pass; returns dLoss/dInput when `input_grad`, an empty
    /// matrix otherwise.
    fn backward_with(
        &self,
        trace: &Trace,
        dy: DMatrix<f64>,
        grad: &mut MlpGrad,
        input_grad: bool,
    ) -> DMatrix<f64> {
        let mut d = dy;
        for i in (0..self.layers.len()).rev() {
            if i + 1 < self.layers.len() {
                // d is dLoss/d(ELU output) of layer i: through the slope.
                d.zip_zip_apply(&trace.pre[i], &trace.inputs[i + 1], |di, z, y| {
                    *di *= elu_slope(z, y)
                });
            }
            let g = &mut grad.layers[i];
            g.w += product(Operand::Plain(&d), Operand::Transposed(&trace.inputs[i]));
            for col in d.column_iter() {
                g.b += col;
            }
            if i == 0 && !input_grad {
                return DMatrix::zeros(0, 0);
            }
            d = product(Operand::Transposed(&self.layers[i].w), Operand::Plain(&d));
        }
        d
    }

    /// Every parameter as one flat list of slices (weights then bias, layer
    /// by layer; nalgebra's column-major order).
    pub fn params(&self) -> Vec<&[f64]> {
        self.layers
            .iter()
            .flat_map(|l| [l.w.as_slice(), l.b.as_slice()])
            .collect()
    }

    /// [`Mlp::params`], mutable.
    pub fn params_mut(&mut self) -> Vec<&mut [f64]> {
        self.layers
            .iter_mut()
            .flat_map(|l| [l.w.as_mut_slice(), l.b.as_mut_slice()])
            .collect()
    }
}

/// Test helper: `analytic` (a gradient of `loss` at `net`) against central
/// finite differences on every parameter, each within `tol` × (1 + |value|).
#[cfg(test)]
pub(crate) fn assert_parameter_gradient(
    net: &Mlp,
    analytic: &MlpGrad,
    loss: impl Fn(&Mlp) -> f64,
    tol: f64,
) {
    let analytic: Vec<f64> = analytic.params().iter().flat_map(|p| p.to_vec()).collect();
    let h = 1e-6;
    let mut k = 0;
    for t in 0..net.params().len() {
        for i in 0..net.params()[t].len() {
            let shifted = |delta: f64| {
                let mut m = net.clone();
                m.params_mut()[t][i] += delta;
                loss(&m)
            };
            let numeric = (shifted(h) - shifted(-h)) / (2.0 * h);
            assert!(
                (numeric - analytic[k]).abs() < tol * (1.0 + numeric.abs()),
                "parameter {k}: {numeric} vs {}",
                analytic[k]
            );
            k += 1;
        }
    }
    assert_eq!(k, analytic.len());
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    fn rng() -> rand_chacha::ChaCha8Rng {
        rand_chacha::ChaCha8Rng::seed_from_u64(3)
    }

    #[test]
    fn orthogonal_rows_or_columns_are_orthonormal_times_the_gain() {
        let mut r = rng();
        for (rows, cols) in [(64, 19), (4, 64), (64, 64)] {
            let w = orthogonal(rows, cols, 2.0, &mut r);
            let gram = if rows >= cols {
                w.transpose() * &w
            } else {
                &w * w.transpose()
            };
            let k = rows.min(cols);
            let err = (gram - DMatrix::identity(k, k) * 4.0).abs().max();
            assert!(err < 1e-9, "{rows}x{cols}: {err}");
        }
    }

    #[test]
    fn backward_params_gives_backwards_parameter_gradients_bit_for_bit() {
        let mut r = rng();
        let net = Mlp::new(&[7, 9, 6, 4], 1.0, &mut r);
        let x = DMatrix::from_fn(7, 10, |i, j| ((i * 5 + j * 3) % 9) as f64 / 4.0 - 1.0);
        let (y, trace) = net.forward_traced(&x);
        let (mut full, mut params_only) = (net.zeros_like(), net.zeros_like());
        let dx = net.backward(&trace, y.clone(), &mut full);
        net.backward_params(&trace, y, &mut params_only);
        assert_eq!(
            dx.shape(),
            (7, 10),
            "backward still gives the input gradient"
        );
        for (a, b) in full.params().iter().zip(params_only.params()) {
            assert!(a.iter().zip(b).all(|(p, q)| p.to_bits() == q.to_bits()));
        }
    }

    #[test]
    fn backward_matches_finite_differences() {
        let mut r = rng();
        let mut net = Mlp::new(&[3, 5, 4, 2], 1.0, &mut r);
        // Biases away from zero so every path through ELU is exercised.
        for l in &mut net.layers {
            l.b = DVector::from_fn(l.b.len(), |i, _| 0.3 * (i as f64) - 0.5);
        }
        let x = DMatrix::from_fn(3, 6, |i, j| ((i * 7 + j * 3) % 11) as f64 / 5.0 - 1.0);
        let target = DMatrix::from_fn(2, 6, |i, j| (i + j) as f64 / 4.0);
        // Loss: half the sum of squared differences to `target`.
        let loss = |n: &Mlp| 0.5 * (n.forward(&x) - &target).norm_squared();
        let (y, trace) = net.forward_traced(&x);
        let mut grad = net.zeros_like();
        let dx = net.backward(&trace, y - &target, &mut grad);
        let h = 1e-6;
        for (li, layer) in net.layers.iter().enumerate() {
            for k in 0..layer.w.len() + layer.b.len() {
                let mut p = net.clone();
                let mut m = net.clone();
                let (pp, mm) = if k < layer.w.len() {
                    (
                        &mut p.layers[li].w.as_mut_slice()[k],
                        &mut m.layers[li].w.as_mut_slice()[k],
                    )
                } else {
                    let k = k - layer.w.len();
                    (
                        &mut p.layers[li].b.as_mut_slice()[k],
                        &mut m.layers[li].b.as_mut_slice()[k],
                    )
                };
                *pp += h;
                *mm -= h;
                let numeric = (loss(&p) - loss(&m)) / (2.0 * h);
                let analytic = if k < layer.w.len() {
                    grad.layers[li].w.as_slice()[k]
                } else {
                    grad.layers[li].b.as_slice()[k - layer.w.len()]
                };
                assert!(
                    (numeric - analytic).abs() < 1e-6,
                    "layer {li} param {k}: {numeric} vs {analytic}"
                );
            }
        }
        // And the input gradient.
        for k in 0..x.len() {
            let (mut xp, mut xm) = (x.clone(), x.clone());
            xp.as_mut_slice()[k] += h;
            xm.as_mut_slice()[k] -= h;
            let numeric = (0.5 * (net.forward(&xp) - &target).norm_squared()
                - 0.5 * (net.forward(&xm) - &target).norm_squared())
                / (2.0 * h);
            assert!((numeric - dx.as_slice()[k]).abs() < 1e-6);
        }
    }
}
