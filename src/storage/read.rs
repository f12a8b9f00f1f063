//! Read queries for reports.

use rusqlite::{params, Connection, OptionalExtension, Row};
use serde::Serialize;

use super::{Storage, StorageError, StoredSummary};

/// A trainee.
#[derive(Debug, Clone, PartialEq, Serialize, utoipa::ToSchema)]
pub struct TraineeRow {
    /// Trainee id.
    pub id: String,
    /// Display name.
    pub name: String,
    /// Sessions stored.
    pub sessions: i64,
    /// Whether the trainee holds a credential (enrolled by an instructor).
    pub enrolled: bool,
}

/// A session's header.
#[derive(Debug, Clone, PartialEq, Serialize, utoipa::ToSchema)]
pub struct SessionRow {
    /// Session id.
    pub id: String,
    /// Trainee id.
    pub trainee_id: String,
    /// Exercise.
    pub exercise: String,
    /// Course seed.
    pub seed: u64,
    /// Start, ms since epoch.
    pub started_ms: i64,
    /// End, ms since epoch.
    pub ended_ms: Option<i64>,
    /// `live`, `completed`, `time_up`, `failed`, `ended` or `interrupted`.
    pub status: String,
    /// Final rubric total (latest while live).
    pub score: Option<f64>,
    /// Expert session.
    pub expert: Option<bool>,
    /// `live`, `synthetic` or `imported`.
    pub source: String,
    /// Physics steps.
    pub steps: Option<i64>,
}

/// One stored event.
#[derive(Debug, Clone, PartialEq, Serialize, utoipa::ToSchema)]
pub struct EventRow {
    /// Physics step.
    pub step: i64,
    /// Simulated time, s.
    pub time: f64,
    /// Event kind.
    pub kind: String,
    /// The event.
    #[schema(value_type = Object)]
    pub detail: serde_json::Value,
}

/// One stored score frame.
#[derive(Debug, Clone, PartialEq, Serialize, utoipa::ToSchema)]
pub struct ScoreRow {
    /// Physics step.
    pub step: i64,
    /// Simulated time, s.
    pub time: f64,
    /// Rubric total.
    pub rubric: f64,
    /// Change since the previous frame.
    pub delta: f64,
    /// Learned dynamic display score.
    pub dynamic: Option<f64>,
    /// Learned safety display score.
    pub safety: Option<f64>,
}

/// Filters for listing sessions (the query of `GET /api/sessions`).
#[derive(Debug, Clone, Default, serde::Deserialize, utoipa::IntoParams)]
#[into_params(parameter_in = Query)]
pub struct SessionFilter {
    /// Only this trainee.
    pub trainee: Option<String>,
    /// Only this status.
    pub status: Option<String>,
    /// Only expert (true) or non-expert (false) sessions.
    pub expert: Option<bool>,
    /// Started at or after, ms since epoch.
    pub from_ms: Option<i64>,
    /// Started before, ms since epoch.
    pub to_ms: Option<i64>,
    /// At most this many (default 100, at most 1000).
    pub limit: Option<u32>,
}

const SESSION_COLUMNS: &str = "s.id, s.trainee_id, s.exercise, s.seed, s.started_ms, s.ended_ms, s.status,
    COALESCE(s.score, (SELECT rubric FROM scores WHERE session_id = s.id ORDER BY step DESC LIMIT 1)),
    s.expert, s.source, s.steps";

fn session_row(r: &Row<'_>) -> rusqlite::Result<SessionRow> {
    Ok(SessionRow {
        id: r.get(0)?,
        trainee_id: r.get(1)?,
        exercise: r.get(2)?,
        seed: r.get::<_, i64>(3)? as u64,
        started_ms: r.get(4)?,
        ended_ms: r.get(5)?,
        status: r.get(6)?,
        score: r.get(7)?,
        expert: r.get::<_, Option<i64>>(8)?.map(|x| x != 0),
        source: r.get(9)?,
        steps: r.get(10)?,
    })
}

fn json(table: &'static str, text: &str) -> Result<serde_json::Value, StorageError> {
    serde_json::from_str(text).map_err(|e| StorageError::Corrupt {
        table,
        why: e.to_string(),
    })
}

impl Storage {
    fn q<T>(&self, f: impl FnOnce(&Connection) -> rusqlite::Result<T>) -> Result<T, StorageError> {
        let conn = self.connect()?;
        f(&conn).map_err(|e| self.err(e))
    }

    /// Every trainee with their session count.
    pub fn trainees(&self) -> Result<Vec<TraineeRow>, StorageError> {
        self.q(|c| {
            let mut st = c.prepare(
                "SELECT t.id, t.name, (SELECT COUNT(*) FROM sessions WHERE trainee_id = t.id), t.credential_hash IS NOT NULL
                 FROM trainees t ORDER BY t.id",
            )?;
            let rows = st.query_map([], |r| {
                Ok(TraineeRow { id: r.get(0)?, name: r.get(1)?, sessions: r.get(2)?, enrolled: r.get(3)? })
            })?;
            rows.collect()
        })
    }

    /// Sessions matching `f`, newest first.
    pub fn sessions(&self, f: &SessionFilter) -> Result<Vec<SessionRow>, StorageError> {
        let limit = i64::from(f.limit.unwrap_or(100).min(1000));
        self.q(|c| {
            let sql = format!(
                "SELECT {SESSION_COLUMNS} FROM sessions s
                 WHERE (?1 IS NULL OR s.trainee_id = ?1) AND (?2 IS NULL OR s.status = ?2)
                   AND (?3 IS NULL OR s.expert = ?3) AND (?4 IS NULL OR s.started_ms >= ?4)
                   AND (?5 IS NULL OR s.started_ms < ?5)
                 ORDER BY s.started_ms DESC, s.id LIMIT ?6"
            );
            let mut st = c.prepare(&sql)?;
            let rows = st.query_map(
                params![
                    f.trainee,
                    f.status,
                    f.expert.map(i64::from),
                    f.from_ms,
                    f.to_ms,
                    limit
                ],
                session_row,
            )?;
            rows.collect()
        })
    }

    /// One session's header.
    pub fn session(&self, id: &str) -> Result<Option<SessionRow>, StorageError> {
        self.q(|c| {
            c.query_row(
                &format!("SELECT {SESSION_COLUMNS} FROM sessions s WHERE s.id = ?1"),
                [id],
                session_row,
            )
            .optional()
        })
    }

    /// A session's per-session token.
    pub fn session_token(&self, id: &str) -> Result<Option<String>, StorageError> {
        self.q(|c| {
            c.query_row("SELECT token FROM sessions WHERE id = ?1", [id], |r| {
                r.get(0)
            })
            .optional()
        })
        .map(Option::flatten)
    }

    /// A session's stored final summary, if it has ended.
    pub fn session_summary(&self, id: &str) -> Result<Option<StoredSummary>, StorageError> {
        let text: Option<String> = self
            .q(|c| {
                c.query_row("SELECT summary FROM sessions WHERE id = ?1", [id], |r| {
                    r.get(0)
                })
                .optional()
            })?
            .flatten();
        text.map(|t| {
            serde_json::from_str(&t).map_err(|e| StorageError::Corrupt {
                table: "sessions",
                why: format!("summary of {id}: {e}"),
            })
        })
        .transpose()
    }

    /// A session's samples: `(step, time, metrics object)` in step order.
    pub fn samples(&self, id: &str) -> Result<Vec<(i64, f64, serde_json::Value)>, StorageError> {
        let rows: Vec<(i64, f64, String)> = self.q(|c| {
            let mut st = c.prepare(
                "SELECT step, time, metrics FROM samples WHERE session_id = ?1 ORDER BY step",
            )?;
            let rows = st.query_map([id], |r| Ok((r.get(0)?, r.get(1)?, r.get(2)?)))?;
            rows.collect()
        })?;
        rows.into_iter()
            .map(|(s, t, m)| Ok((s, t, json("samples", &m)?)))
            .collect()
    }

    /// A session's events in order.
    pub fn events(&self, id: &str) -> Result<Vec<EventRow>, StorageError> {
        let rows: Vec<(i64, f64, String, String)> = self.q(|c| {
            let mut st = c.prepare("SELECT step, time, kind, detail FROM events WHERE session_id = ?1 ORDER BY step, rowid")?;
            let rows = st.query_map([id], |r| Ok((r.get(0)?, r.get(1)?, r.get(2)?, r.get(3)?)))?;
            rows.collect()
        })?;
        rows.into_iter()
            .map(|(step, time, kind, d)| {
                Ok(EventRow {
                    step,
                    time,
                    kind,
                    detail: json("events", &d)?,
                })
            })
            .collect()
    }

    /// A session's score frames in order.
    pub fn scores(&self, id: &str) -> Result<Vec<ScoreRow>, StorageError> {
        self.q(|c| {
            let mut st = c.prepare(
                "SELECT step, time, rubric, delta, dynamic, safety FROM scores WHERE session_id = ?1 ORDER BY step",
            )?;
            let rows = st.query_map([id], |r| {
                Ok(ScoreRow {
                    step: r.get(0)?,
                    time: r.get(1)?,
                    rubric: r.get(2)?,
                    delta: r.get(3)?,
                    dynamic: r.get(4)?,
                    safety: r.get(5)?,
                })
            })?;
            rows.collect()
        })
    }
}
