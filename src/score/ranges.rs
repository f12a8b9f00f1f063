//! The expert ranges of the engine averages: one set, served by the API to
//! the HUD and used by reports and the advice, so a trainee's gauge, the
//! advice and the instructor's verdict agree on every session.
//!
//! With the learned scorer loaded they are the manifest's (5th–95th
//! percentile of the training experts — the experts the score measures
//! against); a rubric-only server falls back to the paper's ranges.

use serde::Serialize;

use super::manifest::{FeatureKind, FeatureReader};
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
    /// of progress) its rate per minute since the session began, running
    /// or held from the course's last goal.
    pub kind: FeatureKind,
    /// The course's goal count a held rate holds from (the manifest's).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub course_goals: Option<f64>,
}

impl ExpertRange {
    /// A reader of the range's metric over one session, point after point
    /// ([`FeatureReader::read`]: the metric's value and the elapsed s).
    pub fn reader(&self) -> FeatureReader {
        FeatureReader::new(self.kind, self.course_goals)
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
                    course_goals: d.course_goals,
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
                course_goals: None,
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

    fn pace(kind: FeatureKind) -> ExpertRange {
        ExpertRange {
            metric: "Exercise Number of goals met".into(),
            low: 2.0,
            high: 3.5,
            source: "training experts",
            kind,
            course_goals: Some(11.0),
        }
    }

    #[test]
    fn a_per_minute_range_reads_the_counter_as_a_rate_floored_at_a_minute() {
        let pace = pace(FeatureKind::PerMinute);
        assert_eq!(pace.reader().read(11.0, 220.0), 3.0);
        assert_eq!(pace.reader().read(1.0, 20.0), 1.0);
        assert_eq!(pace.verdict(pace.reader().read(11.0, 900.0)), "below");
    }

    #[test]
    fn a_held_pace_keeps_its_rate_at_the_last_goal_through_the_final_path() {
        let (held, running) = (
            pace(FeatureKind::PerMinuteHeld),
            pace(FeatureKind::PerMinute),
        );
        let (mut h, mut r) = (held.reader(), running.reader());
        // Ten goals by 200 s: both read the running rate.
        assert_eq!(h.read(10.0, 200.0), 3.0);
        assert_eq!(r.read(10.0, 200.0), 3.0);
        // The eleventh at 220 s, then a minute to the finish.
        assert_eq!(h.read(11.0, 220.0), 3.0);
        assert_eq!(h.read(11.0, 280.0), 3.0);
        assert_eq!(r.read(11.0, 280.0), 60.0 * 11.0 / 280.0);
        // Short of the course's goals a held rate runs as the other does.
        assert_eq!(held.reader().read(10.0, 400.0), 1.5);
    }
}
