//! The stored summary of a session (`sessions.summary`): the one type the
//! live path, synthetic populations and imports write, and that reports
//! read back.
//!
//! Why its own type: the JSON was built by hand in three writers and read
//! by indexing, so a renamed field would have gone unnoticed until a
//! report showed nothing. The field names and shapes are those of the
//! rows already stored; a field added later is `#[serde(default)]` so
//! older rows still read.

use std::collections::BTreeMap;

use serde::{Deserialize, Deserializer, Serialize};

use super::SessionStatus;
use crate::rubric::Deduction;

/// A session's final summary as stored. Not to be confused with
/// `operators::headless::SessionSummary`, the outcome of one headless run,
/// which its storage adapter turns into this.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct StoredSummary {
    /// How the session ended (what the `sessions.status` column holds).
    pub status: SessionStatus,
    /// Physics steps taken; an imported session's rows.
    pub steps: u64,
    /// Final score, points (0 best … −100): the rubric total, or an
    /// imported session's own score from its file when it has one.
    pub score: f64,
    /// Expert session (the one expert rule, `Rubric::is_expert_session`).
    pub expert: bool,
    /// Rubric deductions by rule, points ≤ 0 (empty when a crash ended the
    /// session before it was scored).
    #[serde(default)]
    pub breakdown: Vec<Deduction>,
    /// Final value of every metric, by Vortex name, in the metric's own
    /// unit (an imported session's are its file's columns).
    #[serde(default, deserialize_with = "numbers_only")]
    pub metrics: BTreeMap<String, f64>,
    /// The session's learned scores (`null`: rubric-only, synthetic or
    /// imported).
    #[serde(default)]
    pub learned: Option<StoredLearned>,
    /// An imported session's own final score from its file, points: the
    /// sum of its `Current trainee score at that time` deltas. Absent for
    /// every other session and for files without that column.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub file_score: Option<f64>,
    /// An imported session's rubric metrics that its file does not record,
    /// by Vortex name: the rules excaval could not judge, one cause of a
    /// disagreement with [`Self::file_score`]. Empty otherwise.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub not_judged: Vec<String>,
}

/// A session's learned scores as stored with its summary.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct StoredLearned {
    /// Mean dynamic display score, 0–100.
    pub dynamic: f64,
    /// Mean safety display score, 0–100.
    pub safety: f64,
    /// The session's learned score, the mean of the two, 0–100.
    pub learned: f64,
    /// Model points scored.
    pub points: usize,
}

impl StoredSummary {
    /// The final value of the metric called `name`, in its unit.
    pub fn metric(&self, name: &str) -> Option<f64> {
        self.metrics.get(name).copied()
    }
}

/// The metrics object, keeping its numbers. A non-finite value was
/// written as `null` by serde_json; it reads as a missing metric, as the
/// untyped reader treated it, rather than making the whole row unreadable.
fn numbers_only<'de, D: Deserializer<'de>>(d: D) -> Result<BTreeMap<String, f64>, D::Error> {
    let raw = BTreeMap::<String, Option<f64>>::deserialize(d)?;
    Ok(raw.into_iter().filter_map(|(k, v)| Some((k, v?))).collect())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Regression: summaries stored before the typed summary existed must
    /// still read, in each writer's JSON shape of that time.
    #[test]
    fn summaries_in_every_older_stored_shape_still_read() {
        // The live path's (with its learned scores, or `null` rubric-only).
        let live = r#"{"status":"time_up","steps":120,"score":-5.0,"expert":false,
            "breakdown":[{"metric":"Number of poles touched","points":-5.0}],
            "metrics":{"Exercise Time":2.0,"Number of poles touched":1.0},
            "learned":{"dynamic":81.5,"safety":90.0,"learned":85.75,"points":3}}"#;
        let s: StoredSummary = serde_json::from_str(live).expect("live");
        assert_eq!(s.status, SessionStatus::TimeUp);
        assert_eq!((s.steps, s.score, s.expert), (120, -5.0, false));
        assert_eq!(s.breakdown[0].points, -5.0);
        assert_eq!(s.metric("Exercise Time"), Some(2.0));
        assert_eq!(s.learned.map(|l| l.points), Some(3));
        assert_eq!((s.file_score, s.not_judged.len()), (None, 0));
        // A synthetic population's and an import's: no `learned` key.
        let synthetic = r#"{"status":"completed","steps":600,"score":-2,"expert":true,
            "breakdown":[],"metrics":{"Exercise Number of goals met":8.0}}"#;
        let s: StoredSummary = serde_json::from_str(synthetic).expect("synthetic");
        assert_eq!(
            (s.status, s.score, s.learned),
            (SessionStatus::Completed, -2.0, None)
        );
        // What `interrupt_live` writes after a crash: integers, a null
        // metric (a NaN serde_json wrote as null), no learned scores.
        let crashed = r#"{"status":"interrupted","steps":0,"score":0,"expert":false,
            "breakdown":[],"metrics":{"Engine Average Power":null,"Exercise Time":3}}"#;
        let s: StoredSummary = serde_json::from_str(crashed).expect("crashed");
        assert_eq!(s.status, SessionStatus::Interrupted);
        assert_eq!(s.metric("Engine Average Power"), None);
        assert_eq!(s.metric("Exercise Time"), Some(3.0));
    }

    #[test]
    fn a_summary_writes_the_stored_field_names_and_only_imports_carry_a_file_score() {
        let mut s = StoredSummary {
            status: SessionStatus::Ended,
            steps: 3,
            score: -10.0,
            expert: false,
            breakdown: Vec::new(),
            metrics: BTreeMap::from([("Exercise Time".to_string(), 2.0)]),
            learned: None,
            file_score: None,
            not_judged: Vec::new(),
        };
        let v = serde_json::to_value(&s).expect("json");
        let keys: Vec<&str> = v
            .as_object()
            .expect("object")
            .keys()
            .map(String::as_str)
            .collect();
        assert_eq!(
            keys,
            [
                "breakdown",
                "expert",
                "learned",
                "metrics",
                "score",
                "status",
                "steps"
            ]
        );
        assert_eq!(v["status"], "ended");
        s.file_score = Some(-10.0);
        s.not_judged = vec!["Average path score".into()];
        let text = serde_json::to_string(&s).expect("json");
        let back: StoredSummary = serde_json::from_str(&text).expect("reads back");
        assert_eq!(back, s);
    }
}
