//! Storing whole sessions at once (synthetic populations, imports): every
//! session of a call in one transaction, so a call stores all or nothing.

use rusqlite::OptionalExtension;

use super::writer::{apply, WriteOp};
use super::{now_ms, SessionStatus, Storage, StorageError, UnknownStatus};
use crate::operators::population::SyntheticSession;

impl Storage {
    /// Apply `ops` in one transaction: all of them or, on the first error,
    /// none. A session id that is already stored is an error
    /// ([`StorageError::Duplicate`]) before anything is written.
    pub fn write_all(&self, ops: &[WriteOp]) -> Result<(), StorageError> {
        let mut conn = self.connect()?;
        let tx = conn.transaction().map_err(|e| self.err(e))?;
        for op in ops {
            if let WriteOp::SessionStarted { id, .. } = op {
                let exists = tx
                    .query_row("SELECT 1 FROM sessions WHERE id = ?1", [id], |_| Ok(()))
                    .optional()
                    .map_err(|e| self.err(e))?;
                if exists.is_some() {
                    return Err(StorageError::Duplicate { id: id.clone() });
                }
            }
            apply(&tx, op).map_err(|e| self.err(e))?;
        }
        tx.commit().map_err(|e| self.err(e))
    }

    /// Store a synthetic population (source `synthetic`, the skill profile
    /// in `origin`) like live sessions: trainee, session, samples, scores,
    /// events and the final summary. Returns how many sessions.
    pub fn store_synthetic(
        &self,
        sessions: &[SyntheticSession],
        population_seed: u64,
    ) -> Result<usize, StorageError> {
        let now = now_ms();
        let mut ops = Vec::new();
        for s in sessions {
            let trainee_id = s.trainee_id(population_seed);
            let id = s.session_id(population_seed);
            crate::identity::check_id("trainee id", &trainee_id)?;
            crate::identity::check_id("session id", &id)?;
            let origin = serde_json::json!({
                "population_seed": population_seed,
                "operator": s.operator,
                "skill": s.skill,
                "operator_seed": s.operator_seed,
                "profile": s.profile,
            });
            ops.push(WriteOp::Trainee {
                id: trainee_id.clone(),
                name: format!("Synthetic {} (population {population_seed})", s.operator),
                now_ms: now,
            });
            ops.push(WriteOp::SessionStarted {
                id: id.clone(),
                trainee_id,
                exercise: "arc_swipe".into(),
                seed: s.summary.seed,
                started_ms: now,
                source: "synthetic".into(),
                token: None,
                origin: Some(origin.to_string()),
            });
            let mut last = 0.0;
            for sample in &s.recording.samples {
                let metrics_json = json(&sample.metrics)?;
                let total = Some(sample.metrics.score);
                push_sample(
                    &mut ops,
                    &id,
                    sample.step,
                    sample.time,
                    metrics_json,
                    total,
                    &mut last,
                );
            }
            for e in &s.recording.events {
                ops.push(WriteOp::Event {
                    session_id: id.clone(),
                    step: e.step,
                    time: e.time,
                    kind: e.event.kind().into(),
                    detail_json: json(&e.event)?,
                });
            }
            let sum = &s.summary;
            let summary_json = serde_json::json!({
                "status": sum.status,
                "steps": sum.steps,
                "score": sum.score,
                "expert": sum.expert,
                "breakdown": sum.breakdown,
                "metrics": sum.summary,
            });
            ops.push(WriteOp::SessionEnded {
                id,
                status: status(&sum.status)?,
                ended_ms: now + (sum.summary.exercise_time * 1000.0) as i64,
                score: sum.score,
                expert: sum.expert,
                steps: sum.steps,
                summary_json: summary_json.to_string(),
            });
        }
        self.write_all(&ops)?;
        Ok(sessions.len())
    }
}

/// A stored sample and, when the session has a running rubric total, its
/// score row (the change since `last`, which it updates).
pub(super) fn push_sample(
    ops: &mut Vec<WriteOp>,
    session_id: &str,
    step: u64,
    time: f64,
    metrics_json: String,
    rubric_total: Option<f64>,
    last: &mut f64,
) {
    ops.push(WriteOp::Sample {
        session_id: session_id.to_string(),
        step,
        time,
        metrics_json,
    });
    if let Some(total) = rubric_total {
        ops.push(WriteOp::Score {
            session_id: session_id.to_string(),
            step,
            time,
            rubric: total,
            delta: total - *last,
            dynamic: None,
            safety: None,
        });
        *last = total;
    }
}

/// A headless run's status (`completed` or `time_up`) as storage knows
/// it; a name it does not know is refused rather than stored as another.
fn status(name: &str) -> Result<SessionStatus, StorageError> {
    name.parse()
        .map_err(|e: UnknownStatus| StorageError::Corrupt {
            table: "sessions",
            why: e.to_string(),
        })
}

fn json<T: serde::Serialize>(v: &T) -> Result<String, StorageError> {
    serde_json::to_string(v).map_err(|e| StorageError::Corrupt {
        table: "samples",
        why: e.to_string(),
    })
}
