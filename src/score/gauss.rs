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
    /// Trace of the covariance.
    trace: f64,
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
        let trace = cov.trace();
        let chol = cov.cholesky()?;
        let logdet = 2.0 * chol.l().diagonal().iter().map(|d| d.ln()).sum::<f64>();
        Some(Self {
            mean: DVector::from_column_slice(&g.mean),
            inv: chol.inverse(),
            logdet,
            trace,
        })
    }

    /// The prior N(0, I) of `k` dimensions (the paper's code's reference).
    pub fn standard(k: usize) -> Self {
        Self {
            mean: DVector::zeros(k),
            inv: DMatrix::identity(k, k),
            logdet: 0.0,
            trace: k as f64,
        }
    }

    /// KL(p_E ‖ N(0, I)), nats: how far the expert reference lies from the
    /// prior. A latent that has collapsed to the prior reads ≈ 0 (every
    /// posterior, the experts' too, is N(0, I)); 0 exactly for
    /// [`Reference::standard`].
    pub fn divergence_from_prior(&self) -> f64 {
        let k = self.mean.len() as f64;
        0.5 * (self.trace + self.mean.norm_squared() - k - self.logdet)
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
    fn divergence_from_prior_is_the_kl_of_the_reference_to_n_0_i() {
        assert_eq!(Reference::standard(3).divergence_from_prior(), 0.0);
        // 1-d: KL(N(m, v) ‖ N(0, 1)) = 0.5 (v + m² − 1 − ln v); as a
        // posterior's KL to the prior, the same number.
        let g = Gaussian {
            mean: vec![1.5],
            cov: vec![vec![0.25]],
        };
        let r = Reference::new(&g).expect("SPD");
        let want = Reference::standard(1).kl(&[1.5], &[0.25f32.ln()]);
        assert!((r.divergence_from_prior() - want).abs() < 1e-6);
    }

    #[test]
    fn closed_form_kl_matches_a_monte_carlo_estimate() {
        use rand::{Rng, SeedableRng};
        // q = N(mu, diag var), p = N(m, S) with correlations.
        let g = Gaussian {
            mean: vec![0.3, -0.2, 0.1],
            cov: vec![
                vec![1.0, 0.3, 0.1],
                vec![0.3, 0.5, -0.05],
                vec![0.1, -0.05, 0.8],
            ],
        };
        let r = Reference::new(&g).expect("SPD");
        let mu = [0.8f32, -0.6, 0.4];
        let logvar = [(-0.5f32), 0.2, -1.0];
        let closed = r.kl(&mu, &logvar);
        // E_q[ln q(z) − ln p(z)] by sampling q.
        let k = 3;
        let cov = DMatrix::from_fn(k, k, |i, j| g.cov[i][j]);
        let inv = cov.clone().try_inverse().expect("invertible");
        let ln_det_p = cov.determinant().ln();
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(11);
        let n = 200_000;
        let mut sum = 0.0;
        for _ in 0..n {
            let mut z = DVector::zeros(k);
            let mut ln_q = 0.0;
            for i in 0..k {
                // Box–Muller.
                let (u1, u2): (f64, f64) = (rng.random::<f64>().max(1e-300), rng.random());
                let e = (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos();
                let sd = (0.5 * f64::from(logvar[i])).exp();
                z[i] = f64::from(mu[i]) + sd * e;
                ln_q += -0.5 * e * e - sd.ln();
            }
            let d = &z - DVector::from_column_slice(&g.mean);
            let ln_p = -0.5 * (d.transpose() * &inv * &d)[(0, 0)] - 0.5 * ln_det_p;
            sum += ln_q - ln_p;
        }
        let estimate = sum / n as f64;
        assert!(
            (closed - estimate).abs() < 0.01,
            "closed {closed} vs Monte Carlo {estimate}"
        );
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
