//! Bringing a session of any sample rate (Vortex ≈ 1 Hz, excaval 10 Hz) to
//! a requested rate.
//!
//! The rule is sample-and-hold: the resampled series has a point every
//! `1/rate` s from the first sample's time up to the last sample's, and
//! each point takes the latest sample at or before it. Why not
//! interpolate: the cumulative counters must stay whole and monotone, the
//! running averages are step functions of the samples anyway, and a held
//! value needs no future sample, so the streaming form ([`Resampler`]) and
//! the batch form ([`resample`]) give the same points bit for bit.

/// Streaming resampler: push samples in time order, get the grid points
/// they complete.
#[derive(Debug, Clone)]
pub struct Resampler {
    period: f64,
    start: Option<f64>,
    next: u64,
    last: Option<(f64, Vec<f64>)>,
}

/// Errors of a resampler.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ResampleError {
    /// The rate is not a positive finite number.
    #[error("sample rate {0} Hz is not a positive finite number")]
    Rate(f64),
    /// A sample's time is not after the previous one's.
    #[error("sample at {time} s is not after the previous one at {previous} s")]
    Order {
        /// This sample's time, s.
        time: f64,
        /// The previous sample's time, s.
        previous: f64,
    },
    /// A time is not finite.
    #[error("sample time {0} is not finite")]
    Time(f64),
}

impl Resampler {
    /// A resampler to `rate_hz`.
    pub fn new(rate_hz: f64) -> Result<Self, ResampleError> {
        if !(rate_hz.is_finite() && rate_hz > 0.0) {
            return Err(ResampleError::Rate(rate_hz));
        }
        Ok(Self {
            period: 1.0 / rate_hz,
            start: None,
            next: 0,
            last: None,
        })
    }

    /// Time of grid point `k`, s (computed from `k`, not accumulated).
    fn grid(&self, start: f64, k: u64) -> f64 {
        start + k as f64 * self.period
    }

    /// Push the sample `values` taken at `time` (s); `emit(t, values)` is
    /// called for every grid point up to and including `time`.
    pub fn push(
        &mut self,
        time: f64,
        values: &[f64],
        mut emit: impl FnMut(f64, &[f64]),
    ) -> Result<(), ResampleError> {
        if !time.is_finite() {
            return Err(ResampleError::Time(time));
        }
        if let Some((previous, _)) = &self.last {
            if time <= *previous {
                return Err(ResampleError::Order {
                    time,
                    previous: *previous,
                });
            }
        }
        let start = *self.start.get_or_insert(time);
        loop {
            let g = self.grid(start, self.next);
            if g > time {
                break;
            }
            // Before this sample the previous one holds; at its time, it.
            let held = match &self.last {
                Some((_, prev)) if g < time => prev.as_slice(),
                _ => values,
            };
            emit(g, held);
            self.next += 1;
        }
        self.last = Some((time, values.to_vec()));
        Ok(())
    }
}

/// Resample a whole series (`times[i]`, `rows[i]`) to `rate_hz`; see the
/// module documentation for the rule.
pub fn resample(
    times: &[f64],
    rows: &[Vec<f64>],
    rate_hz: f64,
) -> Result<(Vec<f64>, Vec<Vec<f64>>), ResampleError> {
    let mut r = Resampler::new(rate_hz)?;
    let (mut t_out, mut rows_out) = (Vec::new(), Vec::new());
    for (t, row) in times.iter().zip(rows) {
        r.push(*t, row, |g, v| {
            t_out.push(g);
            rows_out.push(v.to_vec());
        })?;
    }
    Ok((t_out, rows_out))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn one_hertz_to_ten_hertz_holds_each_sample() {
        let (t, r) =
            resample(&[0.0, 1.0, 2.0], &[vec![1.0], vec![2.0], vec![3.0]], 10.0).expect("valid");
        assert_eq!(t.len(), 21);
        assert_eq!(r[0], vec![1.0]);
        assert_eq!(r[9], vec![1.0]);
        assert_eq!(r[10], vec![2.0]);
        assert_eq!(r[20], vec![3.0]);
        assert!((t[13] - 1.3).abs() < 1e-12);
    }

    #[test]
    fn ten_hertz_to_one_hertz_takes_the_latest_sample() {
        let times: Vec<f64> = (0..=30).map(|k| k as f64 * 0.1).collect();
        let rows: Vec<Vec<f64>> = (0..=30).map(|k| vec![k as f64]).collect();
        let (t, r) = resample(&times, &rows, 1.0).expect("valid");
        assert_eq!(t, vec![0.0, 1.0, 2.0, 3.0]);
        // 0.1·10 is not exactly 1.0 in floating point: the grid point at
        // 1.0 s holds the sample at 0.9 s or 1.0 s, never a later one.
        for (k, row) in r.iter().enumerate() {
            assert!((row[0] - 10.0 * k as f64).abs() <= 1.0, "{row:?}");
        }
    }

    #[test]
    fn bad_rate_and_order_are_errors() {
        assert!(Resampler::new(0.0).is_err());
        assert!(Resampler::new(f64::NAN).is_err());
        let e = resample(&[1.0, 1.0], &[vec![0.0], vec![0.0]], 1.0);
        assert!(matches!(e, Err(ResampleError::Order { .. })));
    }
}
