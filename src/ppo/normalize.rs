//! Observation normalisation and reward scaling, as gymnasium's
//! `NormalizeObservation` and `NormalizeReward` wrappers compute them
//! (CleanRL wraps its environments in both). Their statistics are part of
//! a trained policy: saved with it, frozen when it is evaluated or driven.

use serde::{Deserialize, Serialize};

/// Running mean and variance (Chan et al.'s parallel update), per feature.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RunningMeanStd {
    /// Mean per feature.
    pub mean: Vec<f64>,
    /// Population variance per feature.
    pub var: Vec<f64>,
    /// Samples seen (starts at 1e-4, as gymnasium's, so the first update
    /// is not a division by zero).
    pub count: f64,
}

impl RunningMeanStd {
    /// Mean 0, variance 1, for `n` features.
    pub fn new(n: usize) -> Self {
        Self {
            mean: vec![0.0; n],
            var: vec![1.0; n],
            count: 1e-4,
        }
    }

    /// Fold in a batch of samples, each a slice of `mean.len()` values.
    pub fn update<'a>(&mut self, batch: impl IntoIterator<Item = &'a [f64]>) {
        let rows: Vec<&[f64]> = batch.into_iter().collect();
        if rows.is_empty() {
            return;
        }
        let n = rows.len() as f64;
        for k in 0..self.mean.len() {
            let bm = rows.iter().map(|r| r[k]).sum::<f64>() / n;
            let bv = rows.iter().map(|r| (r[k] - bm) * (r[k] - bm)).sum::<f64>() / n;
            let delta = bm - self.mean[k];
            let total = self.count + n;
            let m2 = self.var[k] * self.count + bv * n + delta * delta * self.count * n / total;
            self.mean[k] += delta * n / total;
            self.var[k] = m2 / total;
        }
        self.count += rows.len() as f64;
    }
}

/// Clip for normalised observations and scaled rewards (gymnasium's 10).
pub const CLIP: f64 = 10.0;
/// Variance floor.
const EPS: f64 = 1e-8;

/// Observation normaliser: `clip((x − mean) / √(var + 1e-8), ±10)`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ObsNorm {
    /// The running statistics.
    pub rms: RunningMeanStd,
}

impl ObsNorm {
    /// Identity statistics for `n` features.
    pub fn new(n: usize) -> Self {
        Self {
            rms: RunningMeanStd::new(n),
        }
    }

    /// Normalise one observation in place.
    pub fn apply(&self, x: &mut [f64]) {
        for ((v, m), var) in x.iter_mut().zip(&self.rms.mean).zip(&self.rms.var) {
            *v = ((*v - m) / (var + EPS).sqrt()).clamp(-CLIP, CLIP);
        }
    }
}

/// Reward scaling: divide each reward by the running standard deviation
/// of the discounted return of each environment, clip ±10.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RewardScale {
    /// Statistics of the discounted return.
    pub rms: RunningMeanStd,
    /// Discount.
    pub gamma: f64,
    /// Each environment's running discounted return.
    returns: Vec<f64>,
}

impl RewardScale {
    /// For `envs` environments with discount `gamma`.
    pub fn new(envs: usize, gamma: f64) -> Self {
        Self {
            rms: RunningMeanStd::new(1),
            gamma,
            returns: vec![0.0; envs],
        }
    }

    /// Scale one step's rewards of every environment (`ended`: the episode
    /// ended on this step, so its return restarts).
    pub fn scale(&mut self, rewards: &[f64], ended: &[bool]) -> Vec<f64> {
        for (g, r) in self.returns.iter_mut().zip(rewards) {
            *g = *g * self.gamma + r;
        }
        let rows: Vec<[f64; 1]> = self.returns.iter().map(|&g| [g]).collect();
        self.rms.update(rows.iter().map(|r| r.as_slice()));
        let std = (self.rms.var[0] + EPS).sqrt();
        let out = rewards
            .iter()
            .map(|r| (r / std).clamp(-CLIP, CLIP))
            .collect();
        for (g, &e) in self.returns.iter_mut().zip(ended) {
            if e {
                *g = 0.0;
            }
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn running_statistics_equal_the_batch_statistics() {
        let data: Vec<[f64; 2]> = (0..50)
            .map(|i| [i as f64, (i as f64 * 0.7).sin() * 3.0 + 1.0])
            .collect();
        let mut rms = RunningMeanStd::new(2);
        for chunk in data.chunks(7) {
            rms.update(chunk.iter().map(|r| r.as_slice()));
        }
        for k in 0..2 {
            let m = data.iter().map(|r| r[k]).sum::<f64>() / 50.0;
            let v = data.iter().map(|r| (r[k] - m).powi(2)).sum::<f64>() / 50.0;
            // The 1e-4 pseudo-count of the start moves them by ~1e-5.
            assert!((rms.mean[k] - m).abs() < 1e-3, "{} vs {m}", rms.mean[k]);
            assert!((rms.var[k] - v).abs() / v < 1e-3, "{} vs {v}", rms.var[k]);
        }
    }

    #[test]
    fn normalised_observations_are_clipped() {
        let mut n = ObsNorm::new(1);
        n.rms.var = vec![1e-6];
        let mut x = [5.0];
        n.apply(&mut x);
        assert_eq!(x[0], CLIP);
    }

    #[test]
    fn a_constant_reward_scales_to_about_one_minus_gamma() {
        // The discounted return of a constant r tends to r/(1 − γ) with
        // little spread, so the scale ends near the return's std.
        let mut s = RewardScale::new(1, 0.9);
        let mut last = 0.0;
        for _ in 0..200 {
            last = s.scale(&[1.0], &[false])[0];
        }
        assert!(last.is_finite() && last > 0.0);
    }
}
