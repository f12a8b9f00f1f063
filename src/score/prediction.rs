//! The dynamic score by prediction error: the decoder's predictions of a
//! session, batched, and each point's error against the one made a window
//! earlier (mirrored by the pipeline's `scoring.prediction_errors`).

use super::features::Point;
use super::{ScoreError, Scorer};

/// The dynamics decoder's predictions of one session, for the prediction
/// error: the prediction made at point p covers points p + 1 … p + W.
/// Point t is compared with the prediction made at max(t − W, 0), so a
/// prediction is needed a window after its point: the encoder means wait
/// in `pending` and are decoded in one batch when the oldest is needed —
/// one decoder run per W + 1 points instead of one per point (a run costs
/// about what a batch of 33 does), the same batches streaming or not.
#[derive(Debug, Clone, Default)]
pub(super) struct Predictions {
    /// Encoder means (latent each) of the points not yet decoded.
    pending: Vec<f32>,
    /// Decoded predictions (`window × features` each), oldest first.
    decoded: std::collections::VecDeque<Vec<f32>>,
    /// Index of the point of `decoded`'s front.
    decoded_from: u64,
}

impl Scorer {
    /// Point `p`'s prediction error, `mu` its dynamics encoder mean: the
    /// mean squared difference between p's window and the prediction made
    /// at max(t − W, 0), over the n = min(t, W) points both cover (0 at
    /// the first point). As the pipeline's `scoring.prediction_errors`.
    pub(super) fn prediction_error(
        &self,
        predictions: &mut Predictions,
        p: &Point,
        mu: &[f32],
    ) -> Result<f64, ScoreError> {
        let m = &self.0.manifest;
        let (w, k, latent) = (m.window, m.dynamics.features.len(), m.dynamics.latent);
        predictions.pending.extend_from_slice(mu);
        let t = p.index;
        if t == 0 {
            return Ok(0.0);
        }
        let q = t.saturating_sub(w as u64);
        let decoded_to = predictions.decoded_from + predictions.decoded.len() as u64;
        if q >= decoded_to {
            // Decode every pending mean, points decoded_to … t, in one run;
            // fed zeros as the first-point input, as trained.
            let b = predictions.pending.len() / latent;
            let out = self.0.decoder.run(vec![
                (std::mem::take(&mut predictions.pending), vec![b, latent]),
                (vec![0.0; b * k], vec![b, k]),
            ])?;
            let pred = out.into_iter().next().unwrap_or_default();
            if pred.len() != b * w * k {
                return Err(ScoreError::Run {
                    file: m.dynamics.decoder.clone(),
                    why: format!("prediction has {} values for {b} points", pred.len()),
                });
            }
            predictions
                .decoded
                .extend(pred.chunks_exact(w * k).map(<[f32]>::to_vec));
        }
        while predictions.decoded_from < q {
            predictions.decoded.pop_front();
            predictions.decoded_from += 1;
        }
        let earlier = predictions.decoded.front().ok_or_else(|| ScoreError::Run {
            file: m.dynamics.decoder.clone(),
            why: format!("no prediction for point {q}"),
        })?;
        let n = (t as usize).min(w);
        let actual = &p.window[(w - n) * k..w * k];
        let sum: f64 = actual
            .iter()
            .zip(&earlier[..n * k])
            .map(|(a, b)| (f64::from(*a) - f64::from(*b)).powi(2))
            .sum();
        Ok(sum / (n * k) as f64)
    }
}
