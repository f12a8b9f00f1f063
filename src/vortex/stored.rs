//! Vortex sessions into storage and back: imports (one transaction, the
//! rubric recomputed, the events the counters imply, the file's own score
//! kept beside ours) and the wide export of stored sessions. The adapter
//! lives here, with the file format; storage knows only its records.

use serde::Serialize;

use crate::storage::{
    now_ms, push_sample, Storage, StorageError, StoredSummary, TraineeAccess, WriteOp,
};
use crate::vortex::events::{derive_events, TooManyEvents};
use crate::vortex::{VortexSession, SCORE};

/// Why an import stored nothing.
#[derive(Debug, thiserror::Error)]
pub enum ImportError {
    /// The database refused (a session already stored, an id outside the
    /// id rule, SQLite).
    #[error(transparent)]
    Storage(#[from] StorageError),
    /// A session's counters imply implausibly many events.
    #[error("{file}: session {session}: {source}")]
    TooManyEvents {
        /// File.
        file: String,
        /// Session id.
        session: String,
        /// Where and what.
        #[source]
        source: TooManyEvents,
    },
}

/// What an import stored of one session, and how its rubric compares.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ImportedSession {
    /// Stored session id (the file's).
    pub id: String,
    /// Trainee id it was stored under.
    pub trainee: String,
    /// Whether that trainee was already stored: the session was added to
    /// them and their stored name kept (an import never renames anyone).
    pub existing_trainee: bool,
    /// Rows (samples) stored.
    pub rows: usize,
    /// Events stored: one per rise of a counter
    /// ([`crate::vortex::events::derive_events`]).
    pub events: usize,
    /// The file's own score, when it has one.
    pub file_score: Option<f64>,
    /// The rubric recomputed from the counters, time and path score.
    pub recomputed: f64,
    /// Rubric deductions by rule.
    pub breakdown: Vec<crate::rubric::Deduction>,
    /// Metrics the rubric reads that the file does not have: their rules
    /// could not be judged (a cause of disagreement).
    pub not_judged: Vec<String>,
}

impl ImportedSession {
    /// Whether the recomputed rubric disagrees with the file's score.
    pub fn disagrees(&self) -> bool {
        self.file_score.is_some_and(|f| f != self.recomputed)
    }
}

/// Store the sessions of one file (source `imported`) in one
/// transaction: all of them or none. Each session's trainee is the
/// file's `Trainee id` when it has one, else `vortex-<session id>`
/// (Vortex files do not name the operator); both must pass the id rule
/// ([`crate::identity::check_id`]). A trainee already stored keeps its
/// name (reported as `existing_trainee`). The expert flag follows the
/// file's score when present, else the recomputed rubric. The events the
/// counters imply are stored as live events are, at their rows' steps;
/// the summary keeps the file's own score and the rules the file cannot
/// judge, for reports to show beside ours.
pub fn store_imported(
    storage: &Storage,
    sessions: &[VortexSession],
    file: &str,
    rubric: &crate::Rubric,
) -> Result<Vec<ImportedSession>, ImportError> {
    let now = now_ms();
    let mut ops = Vec::new();
    let mut report = Vec::new();
    let completed = crate::vortex::completed(sessions);
    for (s, completed) in sessions.iter().zip(completed) {
        let a = s.assess(rubric);
        let trainee = s
            .trainee
            .clone()
            .unwrap_or_else(|| format!("vortex-{}", s.id));
        crate::identity::check_id("session id", &s.id).map_err(StorageError::from)?;
        crate::identity::check_id("trainee id", &trainee).map_err(StorageError::from)?;
        let events = derive_events(s).map_err(|source| ImportError::TooManyEvents {
            file: file.to_string(),
            session: s.id.clone(),
            source,
        })?;
        let not_judged: Vec<String> = rubric
            .metrics()
            .filter(|m| s.column(m).is_none())
            .map(str::to_string)
            .collect();
        let existing_trainee = !matches!(storage.trainee_access(&trainee)?, TraineeAccess::Unknown);
        let score = s.file_score.unwrap_or(a.total);
        let expert = rubric.is_expert_session(completed, score);
        ops.push(WriteOp::Trainee {
            id: trainee.clone(),
            name: trainee.clone(),
            now_ms: now,
        });
        let origin = serde_json::json!({
            "file": file,
            "header": s.header.iter().cloned().collect::<std::collections::BTreeMap<_, _>>(),
            "file_score": s.file_score,
            "recomputed": a.total,
        });
        ops.push(WriteOp::SessionStarted {
            id: s.id.clone(),
            trainee_id: trainee.clone(),
            exercise: "arc_swipe".into(),
            seed: 0,
            started_ms: now,
            source: "imported".into(),
            token: None,
            origin: Some(origin.to_string()),
        });
        let score_col = s.column(SCORE);
        let mut last = 0.0;
        for (i, (t, row)) in s.times.iter().zip(&s.rows).enumerate() {
            let metrics_json = serde_json::Value::Object(row_map(&s.columns, row)).to_string();
            let total = score_col.map(|j| row[j]);
            push_sample(
                &mut ops,
                &s.id,
                i as u64,
                *t,
                metrics_json,
                total,
                &mut last,
            );
        }
        for e in &events {
            ops.push(WriteOp::Event {
                session_id: s.id.clone(),
                step: e.row as u64,
                time: e.time,
                kind: e.event.kind().into(),
                detail_json: e.event.detail().to_string(),
            });
        }
        let metrics = s
            .rows
            .last()
            .map(|r| s.columns.iter().cloned().zip(r.iter().copied()).collect())
            .unwrap_or_default();
        ops.push(WriteOp::SessionEnded {
            id: s.id.clone(),
            ended_ms: now,
            summary: StoredSummary {
                status: crate::storage::SessionStatus::Ended,
                steps: s.rows.len() as u64,
                score,
                expert,
                breakdown: a.breakdown.clone(),
                metrics,
                learned: None,
                file_score: s.file_score,
                not_judged: not_judged.clone(),
            },
        });
        report.push(ImportedSession {
            id: s.id.clone(),
            trainee,
            existing_trainee,
            rows: s.rows.len(),
            events: events.len(),
            file_score: s.file_score,
            recomputed: a.total,
            breakdown: a.breakdown,
            not_judged,
        });
    }
    storage.write_all(&ops)?;
    Ok(report)
}

/// A stored session as a Vortex session table (for the wide export):
/// its samples' times and every metric they hold, and its trainee.
/// `None` when there is no such session.
pub fn export_session(storage: &Storage, id: &str) -> Result<Option<VortexSession>, StorageError> {
    let Some(row) = storage.session(id)? else {
        return Ok(None);
    };
    let samples = storage.samples(id)?;
    let mut columns: Vec<String> = Vec::new();
    for (_, _, m) in &samples {
        if let Some(obj) = m.as_object() {
            for k in obj.keys() {
                if !columns.contains(k) {
                    columns.push(k.clone());
                }
            }
        }
    }
    // excaval's metric order first, then the others by name.
    columns.sort_by_key(|c| {
        let at = crate::sim::Metrics::NAMES.iter().position(|n| n == c);
        (at.unwrap_or(usize::MAX), c.clone())
    });
    let mut times = Vec::with_capacity(samples.len());
    let mut rows = Vec::with_capacity(samples.len());
    for (step, t, m) in &samples {
        let values = columns
            .iter()
            .map(|c| {
                m.get(c)
                    .and_then(serde_json::Value::as_f64)
                    .ok_or_else(|| StorageError::Corrupt {
                        table: "samples",
                        why: format!("session {id} step {step} has no number for {c}"),
                    })
            })
            .collect::<Result<Vec<f64>, _>>()?;
        times.push(*t);
        rows.push(values);
    }
    Ok(Some(VortexSession {
        id: row.id,
        trainee: Some(row.trainee_id),
        header: Vec::new(),
        file_score: row.score,
        columns,
        times,
        rows,
    }))
}

/// A row as a JSON object of metric name → value.
fn row_map(columns: &[String], row: &[f64]) -> serde_json::Map<String, serde_json::Value> {
    columns
        .iter()
        .zip(row)
        .map(|(c, v)| (c.clone(), serde_json::Value::from(*v)))
        .collect()
}
