//! The scorer's features, shared by streaming, batch scoring and the PPO
//! reward (and mirrored by `models/pipeline/excaval_pipeline/data.py`):
//!
//! - samples are resampled to the model rate by sample-and-hold
//!   ([`crate::score::resample::Resampler`]);
//! - each dynamics feature is its metric's value or, for a counter of
//!   progress (`per_minute`), its rate since the session began, 60 ·
//!   value / max(k / rate, 60 s) at the k-th point, or (`per_minute_held`)
//!   that rate held from the point the counter reaches the course's goals
//!   ([`crate::score::manifest::FeatureReader`]), capped at the manifest's
//!   `pace_cap` times the dial where it has one;
//! - the dynamics input at a point is the last `window` points of the
//!   dynamics features (the first point repeated in front while the
//!   session is shorter than a window), each scaled as (x − min) / (max −
//!   min) with the manifest's training statistics (the experts' mean and
//!   mean + one standard deviation for our models, their minimum and
//!   maximum for the paper's configuration);
//! - the safety input is, per infraction counter, either its value — the
//!   infractions since the session began, as Vortex records them (the
//!   manifest's `safety.counts: session`, the default: an infraction is
//!   never forgiven, however long the session, as the rubric deducts for
//!   it) — or how much it rose over the window (`window`; counters are 0
//!   before the session starts), so that a long session's sparse
//!   infractions leave most windows clean.

use std::collections::VecDeque;

use crate::score::resample::{ResampleError, Resampler};
use crate::sim::Metrics;

use super::manifest::{FeatureKind, FeatureReader, Manifest, SafetyCounts, DIAL_FEATURE};

/// The features of one model point.
#[derive(Debug, Clone, PartialEq)]
pub struct Point {
    /// Time of the point, s (on the model's grid).
    pub time: f64,
    /// The point's index in its session (0 first).
    pub index: u64,
    /// Dynamics window, `window × features`, row-major, normalised.
    pub window: Vec<f32>,
    /// Infractions of each safety feature: since the session began or
    /// within the window (the manifest's `safety.counts`).
    pub counts: Vec<f32>,
    /// The dynamics features at this point, raw (the metrics' units; a
    /// per-minute feature per minute).
    pub latest: Vec<f64>,
}

/// Turns a stream of samples into model points.
#[derive(Debug, Clone)]
pub struct FeatureStream {
    resampler: Resampler,
    window: usize,
    dyn_names: Vec<String>,
    /// One reader per dynamics feature, by its kind.
    readers: Vec<FeatureReader>,
    /// The pace cap: (the per-minute feature's column, the dial's, goals/min
    /// per % of dial), from the manifest's `dynamics.pace_cap`.
    pace_cap: Option<(usize, usize, f64)>,
    rate_hz: f64,
    safety_names: Vec<String>,
    safety_counts: SafetyCounts,
    min: Vec<f64>,
    max: Vec<f64>,
    /// Raw dynamics values of the last `window` points, oldest first.
    history: VecDeque<Vec<f64>>,
    /// The first point's dynamics values (front padding).
    first: Option<Vec<f64>>,
    /// Safety counters of the last `window + 1` points, oldest first.
    counters: VecDeque<Vec<f64>>,
    points: u64,
}

impl FeatureStream {
    /// A stream for the models of `manifest`.
    pub fn new(manifest: &Manifest) -> Result<Self, ResampleError> {
        Ok(Self {
            resampler: Resampler::new(manifest.sample_rate_hz)?,
            window: manifest.window,
            dyn_names: manifest.dynamics.features.clone(),
            readers: manifest
                .dynamics
                .kinds
                .iter()
                .map(|k| FeatureReader::new(*k, manifest.dynamics.course_goals))
                .collect(),
            pace_cap: manifest.dynamics.pace_cap.and_then(|cap| {
                let d = &manifest.dynamics;
                let pace = d.kinds.iter().position(|k| *k != FeatureKind::Level)?;
                let dial = d.features.iter().position(|f| f == DIAL_FEATURE)?;
                Some((pace, dial, cap))
            }),
            rate_hz: manifest.sample_rate_hz,
            safety_names: manifest.safety.features.clone(),
            safety_counts: manifest.safety.counts,
            min: manifest.dynamics.min.clone(),
            max: manifest.dynamics.max.clone(),
            history: VecDeque::with_capacity(manifest.window),
            first: None,
            counters: VecDeque::with_capacity(manifest.window + 1),
            points: 0,
        })
    }

    /// Points emitted so far.
    pub fn points(&self) -> u64 {
        self.points
    }

    /// Push the sample `metrics` taken at `time` (s); the points it
    /// completes, in order.
    pub fn push(&mut self, time: f64, metrics: &Metrics) -> Result<Vec<Point>, ResampleError> {
        let mut values: Vec<f64> =
            Vec::with_capacity(self.dyn_names.len() + self.safety_names.len());
        for n in self.dyn_names.iter().chain(&self.safety_names) {
            values.push(metrics.get(n).unwrap_or(0.0));
        }
        let mut grid = Vec::new();
        self.resampler
            .push(time, &values, |t, v| grid.push((t, v.to_vec())))?;
        let k = self.dyn_names.len();
        Ok(grid
            .into_iter()
            .map(|(t, v)| self.point(t, v[..k].to_vec(), v[k..].to_vec()))
            .collect())
    }

    fn point(&mut self, time: f64, mut dynamic: Vec<f64>, counters: Vec<f64>) -> Point {
        let index = self.points;
        self.points += 1;
        // Elapsed time k / rate, as the pipeline computes it.
        let elapsed = index as f64 / self.rate_hz;
        for (v, reader) in dynamic.iter_mut().zip(&mut self.readers) {
            *v = reader.read(*v, elapsed);
        }
        if let Some((pace, dial, cap)) = self.pace_cap {
            dynamic[pace] = dynamic[pace].min(cap * dynamic[dial]);
        }
        if self.first.is_none() {
            self.first = Some(dynamic.clone());
        }
        if self.history.len() == self.window {
            self.history.pop_front();
        }
        self.history.push_back(dynamic.clone());
        if self.counters.len() == self.window + 1 {
            self.counters.pop_front();
        }
        self.counters.push_back(counters.clone());
        let k = self.dyn_names.len();
        let mut window = Vec::with_capacity(self.window * k);
        let pad = self.window - self.history.len();
        let first = self.first.clone().unwrap_or_default();
        for row in std::iter::repeat_n(&first, pad).chain(self.history.iter()) {
            for (j, v) in row.iter().enumerate() {
                let span = if self.max[j] > self.min[j] {
                    self.max[j] - self.min[j]
                } else {
                    1.0
                };
                window.push(((v - self.min[j]) / span) as f32);
            }
        }
        // Counters before the window: `window` points back, or 0 before
        // the session (always 0 when counting since the session began).
        let before = match self.safety_counts {
            SafetyCounts::Window if self.counters.len() == self.window + 1 => {
                self.counters.front().cloned()
            }
            _ => None,
        };
        let counts = counters
            .iter()
            .enumerate()
            .map(|(j, c)| (c - before.as_ref().map_or(0.0, |b| b[j])) as f32)
            .collect();
        Point {
            time,
            index,
            window,
            counts,
            latest: dynamic,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The committed manifest with `edit` applied.
    fn manifest(edit: impl FnOnce(&mut serde_json::Value)) -> Manifest {
        let mut v: serde_json::Value =
            serde_json::from_str(include_str!("../../models/manifest.json")).expect("json");
        edit(&mut v);
        Manifest::parse(&v.to_string(), "manifest.json").expect("a valid manifest")
    }

    /// The pace (goals/min) of each point of a session that meets the
    /// course's 11 goals at 220 s and drives a minute more at `dial` %.
    fn paces(m: &Manifest, dial: f64) -> Vec<f64> {
        let mut stream = FeatureStream::new(m).expect("stream");
        let pace = m
            .dynamics
            .kinds
            .iter()
            .position(|k| *k != FeatureKind::Level);
        let mut out = Vec::new();
        for t in 0..=280 {
            let metrics = Metrics {
                goals_met: (f64::from(t) / 20.0).floor().min(11.0),
                engine_rpm_average: dial,
                ..Metrics::default()
            };
            for p in stream.push(f64::from(t), &metrics).expect("in order") {
                out.push(p.latest[pace.expect("a pace feature")]);
            }
        }
        out
    }

    #[test]
    fn a_held_pace_holds_through_the_final_path_and_a_cap_bounds_it_by_the_dial() {
        let running = manifest(|_| {});
        let held = manifest(|v| {
            v["dynamics"]["kinds"][1] = "per_minute_held".into();
            v["dynamics"]["course_goals"] = 11.0.into();
        });
        let (r, h) = (paces(&running, 90.0), paces(&held, 90.0));
        assert_eq!(
            r[..=220],
            h[..=220],
            "the same until the course's last goal"
        );
        assert_eq!(h[220], 3.0);
        assert!(h[221..].iter().all(|p| *p == 3.0), "held: {:?}", &h[221..]);
        assert_eq!(r[280], 60.0 * 11.0 / 280.0);
        // A cap of 0.02 goals/min per % of dial: 1.8 at 90 %, 1.12 at 56 %.
        let capped = manifest(|v| v["dynamics"]["pace_cap"] = 0.02.into());
        let (top, low) = (paces(&capped, 90.0), paces(&capped, 56.0));
        assert!(top.iter().zip(&r).all(|(c, p)| *c == p.min(1.8)));
        assert!(low.iter().zip(&r).all(|(c, p)| *c == p.min(0.02 * 56.0)));
    }
}
