//! The expert ranges of the engine averages: one set, served by the API to
//! the HUD and used by reports and the advice, so a trainee's gauge, the
//! advice and the instructor's verdict agree on every session.
//!
//! With the learned scorer loaded they are the manifest's (5th–95th
//! percentile of the training experts — the experts the score measures
//! against); a rubric-only server falls back to the paper's ranges.

use serde::Serialize;

use super::manifest::{FeatureKind, PER_MINUTE_FLOOR_S};
use super::Scorer;

/// The paper's expert ranges (Agarwal et al. 2022, Table 5), %.
pub const PAPER_EXPERT_RANGES: [(&str, [f64; 2]); 3] = [
    ("Engine Torque Average", [24.0, 34.0]),
    ("Engine Average Power", [10.0, 20.0]),
    ("Fuel Consumption Rate Average", [3.0, 5.0]),
];

/// One metric's expert range.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ExpertRange {
    /// Vortex metric name.
    pub metric: String,
    /// Lower end, % (the metric's unit).
    pub low: f64,
    /// Upper end, %.
    pub high: f64,
    /// Where the range comes from: `training experts` or `paper`.
    pub source: &'static str,
    /// How the value is read from the metric: its level, or (a counter
    /// of progress) its rate per minute since the session began.
    pub kind: FeatureKind,
}

impl ExpertRange {
    /// The value to hold against the range: the metric's `value` after
    /// `elapsed` s of session, read by the range's kind.
    pub fn reading(&self, value: f64, elapsed: f64) -> f64 {
        match self.kind {
            FeatureKind::Level => value,
            FeatureKind::PerMinute => 60.0 * value / elapsed.max(PER_MINUTE_FLOOR_S),
        }
    }

    /// `below`, `within` or `above` the range.
    pub fn verdict(&self, value: f64) -> &'static str {
        if value < self.low {
            "below"
        } else if value > self.high {
            "above"
        } else {
            "within"
        }
    }
}

/// The expert ranges in force: the scorer's manifest's, else the paper's.
pub fn expert_ranges(scorer: Option<&Scorer>) -> Vec<ExpertRange> {
    match scorer {
        Some(s) => {
            let d = &s.manifest().dynamics;
            d.features
                .iter()
                .zip(&d.expert_range)
                .zip(&d.kinds)
                .map(|((metric, [low, high]), kind)| ExpertRange {
                    metric: metric.clone(),
                    low: *low,
                    high: *high,
                    source: "training experts",
                    kind: *kind,
                })
                .collect()
        }
        None => PAPER_EXPERT_RANGES
            .iter()
            .map(|(metric, [low, high])| ExpertRange {
                metric: (*metric).to_string(),
                low: *low,
                high: *high,
                source: "paper",
                kind: FeatureKind::Level,
            })
            .collect(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn without_a_scorer_the_paper_ranges_hold() {
        let r = expert_ranges(None);
        assert_eq!(r.len(), 3);
        assert!(r.iter().all(|x| x.source == "paper" && x.low < x.high));
        assert_eq!(r[0].verdict(20.0), "below");
        assert_eq!(r[0].verdict(30.0), "within");
        assert_eq!(r[0].verdict(40.0), "above");
    }

    #[test]
    fn a_per_minute_range_reads_the_counter_as_a_rate_floored_at_a_minute() {
        let pace = ExpertRange {
            metric: "Exercise Number of goals met".into(),
            low: 2.0,
            high: 3.5,
            source: "training experts",
            kind: FeatureKind::PerMinute,
        };
        assert_eq!(pace.reading(11.0, 220.0), 3.0);
        assert_eq!(pace.reading(1.0, 20.0), 1.0);
        assert_eq!(pace.verdict(pace.reading(11.0, 900.0)), "below");
    }
}
