//! [`RubricState`]: the rubric as a stream, one sample at a time — the one
//! scoring path of the simulator, the importer and `excaval rubric-check`.

use std::collections::VecDeque;

use serde::{Deserialize, Serialize};

use super::{Assessment, Deduction, Judged, Rubric};

/// Slack when a lagged value is looked up, s: the simulator's times are
/// `step · dt` in floating point and may land a hair off a whole `lag`.
const TIME_EPS: f64 = 1e-9;

/// One scored step.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct StepDelta {
    /// The step's time, s.
    pub time: f64,
    /// Change of the floored total in this step, points (≤ 0).
    pub delta: f64,
    /// Floored running total after this step, points (`floor` … 0).
    pub total: f64,
    /// The rules that deducted in this step and how much, before the floor
    /// (at the floor they still fire, the delta is 0).
    pub fired: Vec<Deduction>,
}

impl StepDelta {
    /// This step followed by `later` at the same sample (a step and the
    /// session's [`RubricState::finish`]): deltas add, the total is the
    /// later one's, the fired rules are both's.
    pub fn merge(mut self, later: StepDelta) -> StepDelta {
        self.delta = self.delta + later.delta + 0.0;
        self.total = later.total;
        self.fired.extend(later.fired);
        self
    }
}

/// A metric as a lagged rule sees it: the value it had `lag` s ago.
#[derive(Debug, Clone, Default, PartialEq)]
struct Delayed {
    /// Values not yet `lag` old, `(time s, value)`, oldest first; only
    /// changes are kept, so a constant metric costs nothing.
    pending: VecDeque<(f64, f64)>,
    /// The latest value at least `lag` old.
    seen: Option<f64>,
}

impl Delayed {
    /// Record `value` at `time` (if recorded) and return the value the rule
    /// judges at `drain_time` (`time`, or +∞ once the session ended).
    fn observe(&mut self, time: f64, drain_time: f64, value: Option<f64>, lag: f64) -> Option<f64> {
        if let Some(v) = value {
            let last = self.pending.back().map(|p| p.1).or(self.seen);
            if last != Some(v) {
                self.pending.push_back((time, v));
            }
        }
        while let Some(&(t, v)) = self.pending.front() {
            if t > drain_time - lag + TIME_EPS {
                break;
            }
            self.seen = Some(v);
            self.pending.pop_front();
        }
        self.seen
    }
}

/// A lagged rule's state: what it sees and how many deductions it made.
#[derive(Debug, Clone, Default, PartialEq)]
struct Lagged {
    delayed: Delayed,
    /// Thresholds crossed / occurrences charged so far.
    charged: u32,
}

/// A session being scored: what each rule has charged so far. Create it
/// with [`Rubric::start`] and feed it the samples in time order with the
/// same rubric.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct RubricState {
    /// Occurrences charged, per counter rule.
    counted: Vec<u32>,
    below: Vec<Lagged>,
    above: Vec<Lagged>,
    repeating: Vec<Lagged>,
    /// Points charged per rule, in [`Rubric::metrics`] order (≥ 0).
    charged: Vec<f64>,
    /// Sum of `charged`, before the floor (≥ 0).
    raw: f64,
    /// Floored total (≤ 0).
    total: f64,
}

impl RubricState {
    /// A fresh state for `rubric`.
    pub fn new(rubric: &Rubric) -> Self {
        let mut s = Self::default();
        s.fit(rubric);
        s
    }

    /// Size the per-rule state to `rubric`, so a state stepped with
    /// another rubric than its own cannot index out of bounds.
    fn fit(&mut self, rubric: &Rubric) {
        self.counted.resize(rubric.counter.len(), 0);
        self.below.resize_with(rubric.below.len(), Lagged::default);
        self.above.resize_with(rubric.above.len(), Lagged::default);
        self.repeating
            .resize_with(rubric.repeating.len(), Lagged::default);
        self.charged.resize(rubric.metrics().count(), 0.0);
    }

    /// The floored running total, points.
    pub fn total(&self) -> f64 {
        self.total
    }

    /// Score one sample at `time` (s) whose metrics `lookup(name)` gives;
    /// `None` or a non-finite value means the metric is not recorded and
    /// its rule is not judged in this step.
    pub fn step(
        &mut self,
        rubric: &Rubric,
        time: f64,
        lookup: impl Fn(&str) -> Option<f64>,
    ) -> StepDelta {
        self.judge(rubric, time, time, lookup)
    }

    /// The session ended at `time` (s): the lagged rules judge the last
    /// values they were given now, as they would have `lag` s later had the
    /// session run on (a Vortex session runs on after its last goal; the
    /// simulator's ends on it, and its last path must still count). Feeds
    /// no new value; a second call changes nothing.
    pub fn finish(&mut self, rubric: &Rubric, time: f64) -> StepDelta {
        self.judge(rubric, time, f64::INFINITY, |_| None)
    }

    /// One step at `time`; lagged values are those at least `lag` before
    /// `drain_time` (`time`, or +∞ at the end).
    fn judge(
        &mut self,
        rubric: &Rubric,
        time: f64,
        drain_time: f64,
        lookup: impl Fn(&str) -> Option<f64>,
    ) -> StepDelta {
        self.fit(rubric);
        let value = |metric: &str| lookup(metric).filter(|v| v.is_finite());
        let mut fired = Vec::new();
        let mut rule = 0;
        for (c, counted) in rubric.counter.iter().zip(&mut self.counted) {
            if let Some(v) = value(&c.metric) {
                // A count that falls back (bad input) refunds nothing.
                let n = v.max(0.0).floor().min(f64::from(c.max_occurrences)) as u32;
                if n > *counted {
                    let points = f64::from(n - *counted) * c.points;
                    *counted = n;
                    fired.push((rule, points));
                }
            }
            rule += 1;
        }
        for (below, rules) in [(true, &rubric.below), (false, &rubric.above)] {
            let states = if below {
                &mut self.below
            } else {
                &mut self.above
            };
            for (t, st) in rules.iter().zip(states.iter_mut()) {
                let seen = st
                    .delayed
                    .observe(time, drain_time, value(&t.metric), t.lag);
                let judged = |v: &f64| match t.judged {
                    Judged::Always => true,
                    Judged::WhenPositive => *v > 0.0,
                };
                if let Some(v) = seen.filter(judged) {
                    let crossed = t
                        .thresholds
                        .iter()
                        .filter(|th| if below { v < **th } else { v > **th })
                        .count() as u32;
                    if crossed > st.charged {
                        fired.push((rule, f64::from(crossed - st.charged) * t.points));
                        st.charged = crossed;
                    }
                }
                rule += 1;
            }
        }
        for (p, st) in rubric.repeating.iter().zip(&mut self.repeating) {
            if let Some(v) = st
                .delayed
                .observe(time, drain_time, value(&p.metric), p.lag)
            {
                // Occurrence k is due when v > start + k·every: the number
                // due is ⌈(v − start) / every⌉ for v past start.
                let due = if v > p.start {
                    ((v - p.start) / p.every)
                        .ceil()
                        .min(f64::from(p.max_occurrences)) as u32
                } else {
                    0
                };
                if due > st.charged {
                    fired.push((rule, f64::from(due - st.charged) * p.points));
                    st.charged = due;
                }
            }
            rule += 1;
        }
        let metrics: Vec<&str> = if fired.is_empty() {
            Vec::new()
        } else {
            rubric.metrics().collect()
        };
        let fired = fired
            .into_iter()
            .filter(|(_, points)| *points > 0.0)
            .map(|(rule, points)| {
                self.add(rule, points);
                Deduction {
                    metric: metrics.get(rule).copied().unwrap_or_default().to_string(),
                    points: -points,
                }
            })
            .collect();
        let delta = self.refloor(rubric);
        StepDelta {
            time,
            delta,
            total: self.total,
            fired,
        }
    }

    /// Charge `points` (a deduction, ≤ 0) to the rule that reads `metric`
    /// from outside the stream: what a file's own score says a rule
    /// deducted where the file lacks the metric to judge it. Returns the
    /// change of the floored total, or `None` when no rule reads `metric`
    /// or `points` is not a finite deduction.
    pub fn charge(&mut self, rubric: &Rubric, metric: &str, points: f64) -> Option<f64> {
        self.fit(rubric);
        if !(points.is_finite() && points <= 0.0) {
            return None;
        }
        let rule = rubric.metrics().position(|m| m == metric)?;
        self.add(rule, -points);
        Some(self.refloor(rubric))
    }

    fn add(&mut self, rule: usize, points: f64) {
        if let Some(c) = self.charged.get_mut(rule) {
            *c += points;
        }
        self.raw += points;
    }

    /// Apply the floor to the raw total; returns the change of the total.
    fn refloor(&mut self, rubric: &Rubric) -> f64 {
        // `+ 0.0` turns a negative zero into 0.
        let total = (-self.raw).max(rubric.floor) + 0.0;
        let delta = total - self.total + 0.0;
        self.total = total;
        delta
    }

    /// The session so far: the floored total and what each rule cost.
    pub fn assessment(&self, rubric: &Rubric) -> Assessment {
        let breakdown = rubric
            .metrics()
            .zip(&self.charged)
            .filter(|(_, c)| **c > 0.0)
            .map(|(metric, c)| Deduction {
                metric: metric.to_string(),
                points: -c,
            })
            .collect();
        Assessment {
            total: self.total,
            breakdown,
        }
    }
}
