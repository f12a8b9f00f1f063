//! Closed-form KL divergence from a diagonal Gaussian posterior to the
//! expert reference p_E (full covariance), in f64 with nalgebra.

use nalgebra::{DMatrix, DVector};

use super::manifest::Gaussian;

/// p_E prepared for KL: mean, inverse covariance, log-determinant.
#[derive(Debug, Clone)]
pub struct Reference {
    mean: DVector<f64>,
    inv: DMatrix<f64>,
    logdet: f64,
}

impl Reference {
    /// From the manifest's Gaussian; `None` when the covariance is not
    /// symmetric positive definite.
    pub fn new(g: &Gaussian) -> Option<Self> {
        let k = g.mean.len();
        let cov = DMatrix::from_fn(k, k, |i, j| g.cov[i][j]);
        if (&cov - cov.transpose()).abs().max() > 1e-9 * cov.abs().max().max(1.0) {
            return None;
        }
        let chol = cov.cholesky()?;
        let logdet = 2.0 * chol.l().diagonal().iter().map(|d| d.ln()).sum::<f64>();
        Some(Self {
            mean: DVector::from_column_slice(&g.mean),
            inv: chol.inverse(),
            logdet,
        })
    }

    /// The prior N(0, I) of `k` dimensions (the paper's code's reference).
    pub fn standard(k: usize) -> Self {
        Self {
            mean: DVector::zeros(k),
            inv: DMatrix::identity(k, k),
            logdet: 0.0,
        }
    }

    /// KL(N(μ, diag e^logvar) ‖ p_E), nats.
    pub fn kl(&self, mu: &[f32], logvar: &[f32]) -> f64 {
        let k = self.mean.len();
        let mut trace = 0.0;
        let mut sum_logvar = 0.0;
        for (i, lv) in logvar.iter().take(k).enumerate() {
            let lv = f64::from(*lv);
            trace += self.inv[(i, i)] * lv.exp();
            sum_logvar += lv;
        }
        let d = DVector::from_fn(k, |i, _| self.mean[i] - f64::from(mu[i]));
        let maha = (d.transpose() * &self.inv * &d)[(0, 0)];
        0.5 * (trace + maha - k as f64 + self.logdet - sum_logvar)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn kl_to_itself_is_zero_and_grows_with_distance() {
        let g = Gaussian {
            mean: vec![1.0, -1.0],
            cov: vec![vec![0.25, 0.0], vec![0.0, 4.0]],
        };
        let r = Reference::new(&g).expect("SPD");
        let lv = [0.25f32.ln(), 4.0f32.ln()];
        assert!(r.kl(&[1.0, -1.0], &lv).abs() < 1e-6);
        assert!(r.kl(&[2.0, -1.0], &lv) > r.kl(&[1.5, -1.0], &lv));
        // Against the standard prior: 0.5(μ² + σ² − 1 − ln σ²).
        let s = Reference::standard(1);
        let kl = s.kl(&[2.0], &[0.0]);
        assert!((kl - 2.0).abs() < 1e-12);
    }

    #[test]
    fn a_covariance_that_is_not_positive_definite_is_refused() {
        let g = Gaussian {
            mean: vec![0.0, 0.0],
            cov: vec![vec![1.0, 2.0], vec![2.0, 1.0]],
        };
        assert!(Reference::new(&g).is_none());
    }
}
