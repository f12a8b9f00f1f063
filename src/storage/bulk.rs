//! Storing whole sessions at once (synthetic populations, imports, through
//! their adapters in `operators` and `vortex`): every session of a call in
//! one transaction, so a call stores all or nothing.

use rusqlite::OptionalExtension;

use super::writer::{apply, WriteOp};
use super::{Storage, StorageError};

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
}

/// A stored sample and, when the session has a running rubric total, its
/// score row (the change since `last`, which it updates).
pub fn push_sample(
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

impl Storage {
    /// Every stored session id, oldest first.
    pub fn session_ids(&self) -> Result<Vec<String>, StorageError> {
        let conn = self.connect()?;
        let mut st = conn
            .prepare("SELECT id FROM sessions ORDER BY started_ms, id")
            .map_err(|e| self.err(e))?;
        let rows = st.query_map([], |r| r.get(0)).map_err(|e| self.err(e))?;
        rows.collect::<Result<_, _>>().map_err(|e| self.err(e))
    }
}
