//! Session storage in SQLite (WAL mode), behind one module so another
//! backend can follow. Writes go through a batching writer thread
//! ([`Writer`]); reads open their own connection (WAL lets readers run
//! beside the writer).

mod bulk;
mod read;
mod status;
mod summary;
mod trainees;
mod writer;

use std::path::{Path, PathBuf};

use rusqlite::Connection;

pub use bulk::push_sample;
pub use read::{EventRow, ScoreRow, SessionFilter, SessionRow, TraineeRow};
pub use status::{SessionStatus, UnknownStatus};
pub use summary::{StoredLearned, StoredSummary};
pub use trainees::{Enrolment, TraineeAccess};
pub use writer::{WriteOp, Writer};

/// Migrations in order; `schema_version` records how many ran.
const MIGRATIONS: &[&str] = &[
    include_str!("migrations/0001_init.sql"),
    include_str!("migrations/0002_origin.sql"),
    include_str!("migrations/0003_enrolment.sql"),
];

/// Storage errors.
#[derive(Debug, thiserror::Error)]
pub enum StorageError {
    /// SQLite reported an error.
    #[error("database {path}: {source}")]
    Sqlite {
        /// Database file.
        path: String,
        /// The error.
        #[source]
        source: rusqlite::Error,
    },
    /// The file system refused (creating the data folder).
    #[error("database folder {path}: {source}")]
    Io {
        /// The folder.
        path: String,
        /// The error.
        #[source]
        source: std::io::Error,
    },
    /// A stored row could not be decoded.
    #[error("corrupt row in {table}: {why}")]
    Corrupt {
        /// Table.
        table: &'static str,
        /// What is wrong.
        why: String,
    },
    /// A session with this id is already stored.
    #[error("session {id} is already stored")]
    Duplicate {
        /// Session id.
        id: String,
    },
    /// The trainee already holds a credential (issue a new one instead).
    #[error("trainee {id} is already enrolled")]
    AlreadyEnrolled {
        /// Trainee id.
        id: String,
    },
    /// An id breaks the id rule ([`crate::identity::check_id`]).
    #[error(transparent)]
    Id(#[from] crate::identity::IdError),
    /// The writer thread is gone.
    #[error("the database writer has stopped")]
    WriterGone,
}

/// A handle on the database file.
#[derive(Debug, Clone)]
pub struct Storage {
    path: PathBuf,
}

impl Storage {
    /// Open (creating and migrating when needed) the database at `path`.
    pub fn open(path: &Path) -> Result<Self, StorageError> {
        if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
            std::fs::create_dir_all(dir).map_err(|source| StorageError::Io {
                path: dir.display().to_string(),
                source,
            })?;
        }
        let s = Self {
            path: path.to_path_buf(),
        };
        let mut conn = s.connect()?;
        s.migrate(&mut conn)?;
        Ok(s)
    }

    /// The database file.
    pub fn path(&self) -> &Path {
        &self.path
    }

    fn err(&self, source: rusqlite::Error) -> StorageError {
        StorageError::Sqlite {
            path: self.path.display().to_string(),
            source,
        }
    }

    /// A new connection with WAL, foreign keys and a busy timeout.
    pub fn connect(&self) -> Result<Connection, StorageError> {
        let conn = Connection::open(&self.path).map_err(|e| self.err(e))?;
        conn.execute_batch(
            "PRAGMA journal_mode=WAL; PRAGMA foreign_keys=ON; PRAGMA synchronous=NORMAL;",
        )
        .map_err(|e| self.err(e))?;
        conn.busy_timeout(std::time::Duration::from_secs(5))
            .map_err(|e| self.err(e))?;
        Ok(conn)
    }

    fn migrate(&self, conn: &mut Connection) -> Result<(), StorageError> {
        let tx = conn.transaction().map_err(|e| self.err(e))?;
        tx.execute_batch("CREATE TABLE IF NOT EXISTS schema_version (version INTEGER NOT NULL)")
            .map_err(|e| self.err(e))?;
        let done: i64 = tx
            .query_row(
                "SELECT COALESCE(MAX(version), 0) FROM schema_version",
                [],
                |r| r.get(0),
            )
            .map_err(|e| self.err(e))?;
        for (i, sql) in MIGRATIONS.iter().enumerate().skip(done.max(0) as usize) {
            tx.execute_batch(sql).map_err(|e| self.err(e))?;
            tx.execute(
                "INSERT INTO schema_version (version) VALUES (?1)",
                [i as i64 + 1],
            )
            .map_err(|e| self.err(e))?;
        }
        tx.commit().map_err(|e| self.err(e))
    }

    /// Mark every session still `live` as `interrupted` (at start-up after a
    /// crash, and at shutdown), completing its record from what was stored
    /// before the end: `ended_ms` is the start plus its last stored sample's
    /// simulated time (`now_ms` when it has none), `steps` that sample's
    /// step, `score` its last rubric total, `expert` false (an interrupted
    /// session is not a completed one), and a summary with the last
    /// metrics. Returns how many.
    ///
    /// Why JSON built in SQL here and not a [`StoredSummary`]: the whole
    /// recovery is one statement over every stale session. It writes the
    /// summary's required fields in their stored shape (this module's
    /// test reads it back typed).
    pub fn interrupt_live(&self, now_ms: i64) -> Result<usize, StorageError> {
        let conn = self.connect()?;
        conn.execute(
            "WITH last AS (
                SELECT s.id AS id,
                    (SELECT MAX(step) FROM samples WHERE session_id = s.id) AS step,
                    (SELECT MAX(time) FROM samples WHERE session_id = s.id) AS time,
                    (SELECT rubric FROM scores WHERE session_id = s.id ORDER BY step DESC LIMIT 1) AS score,
                    (SELECT metrics FROM samples WHERE session_id = s.id ORDER BY step DESC LIMIT 1) AS metrics
                FROM sessions s WHERE s.status = 'live')
             UPDATE sessions SET
                status = 'interrupted',
                ended_ms = COALESCE(started_ms + CAST(ROUND(1000.0 * last.time) AS INTEGER), ?1),
                steps = COALESCE(last.step, 0),
                score = COALESCE(last.score, 0),
                expert = 0,
                summary = COALESCE(summary, json_object(
                    'status', 'interrupted',
                    'steps', COALESCE(last.step, 0),
                    'score', COALESCE(last.score, 0),
                    'expert', json('false'),
                    'breakdown', json('[]'),
                    'metrics', json(COALESCE(last.metrics, '{}'))))
             FROM last WHERE sessions.id = last.id",
            [now_ms],
        )
        .map_err(|e| self.err(e))
    }
}

/// Milliseconds since the Unix epoch, now.
pub fn now_ms() -> i64 {
    std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map(|d| d.as_millis() as i64)
        .unwrap_or(0)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Guards the one summary written by hand (in SQL): a session a crash
    /// left live reads back as a typed summary with its last metrics.
    #[test]
    fn a_crashed_sessions_recovered_summary_reads_typed() {
        let dir = tempfile::tempdir().expect("tmp");
        let storage = Storage::open(&dir.path().join("c.db")).expect("db");
        let mut ops = vec![
            WriteOp::Trainee {
                id: "ann".into(),
                name: "Ann".into(),
                now_ms: 1,
            },
            WriteOp::SessionStarted {
                id: "s1".into(),
                trainee_id: "ann".into(),
                exercise: "arc_swipe".into(),
                seed: 1,
                started_ms: 1_000,
                source: "live".into(),
                token: None,
                origin: None,
            },
        ];
        let mut last = 0.0;
        let metrics = r#"{"Exercise Time":2.5,"Number of poles touched":1.0}"#;
        push_sample(
            &mut ops,
            "s1",
            150,
            2.5,
            metrics.into(),
            Some(-5.0),
            &mut last,
        );
        storage.write_all(&ops).expect("stored");
        assert_eq!(storage.interrupt_live(9_000).expect("recovered"), 1);
        let summary = storage
            .session_summary("s1")
            .expect("reads")
            .expect("a summary");
        assert_eq!(summary.status, SessionStatus::Interrupted);
        assert_eq!(
            (summary.steps, summary.score, summary.expert),
            (150, -5.0, false)
        );
        assert_eq!(summary.metric("Number of poles touched"), Some(1.0));
        assert!(summary.breakdown.is_empty() && summary.learned.is_none());
    }
}
