//! Vortex session files: the wide layout (one row per time step, one column
//! per metric) and the long layout (one row per metric change), as
//! `docs/DEMONSTRATIONS.md` (Vortex files) describes them; reading both, writing the wide one.
//!
//! A [`VortexSession`] holds a session's metrics as a table: `times[i]`
//! (s) and `rows[i][j]`, the value of `columns[j]` then. Inside excaval,
//! `Current trainee score at that time` is the running rubric total; the
//! wide files carry it as a per-row delta (first row 0), so the readers sum
//! it and the writer takes differences.

pub mod bearing;
pub mod events;
mod long;
mod names;
pub mod rubric_check;
pub mod scoring;
mod stored;
mod wide;

pub use long::read_long;
pub use names::{human_name, VORTEX_METRICS};
pub use stored::{export_session, store_imported, ImportError, ImportedSession};
pub use wide::{read_wide, write_wide};

use crate::sim::metrics::INFRACTION_COUNTERS;
use crate::sim::Metrics;

/// The wide layout's session id column.
pub const SESSION_ID: &str = "Session id";
/// The wide layout's time column, s.
pub const TIME_STEP: &str = "Time Step";
/// excaval's extension of the wide layout: the trainee (operator) of each
/// row's session, written last by [`write_wide`]; optional on reading.
pub const TRAINEE_ID: &str = "Trainee id";
/// An engine counts as running above this speed, rpm (`Engine RPM (%)`).
/// Why 100: real files hold 0 (or rounding noise) before the engine
/// starts, and every running sample is above 1,000 rpm.
pub const RUNNING_RPM: f64 = 100.0;
/// The running score metric (a per-row delta in wide files).
pub const SCORE: &str = "Current trainee score at that time";

/// Metrics a wide file must have besides the infraction and restart
/// counters ([`INFRACTION_COUNTERS`]): what the rubric and the learned
/// scorer read.
const REQUIRED_BESIDES_COUNTERS: [&str; 5] = [
    "Exercise Number of goals met",
    "Exercise Time",
    "Engine Average Power",
    "Engine Torque Average",
    "Fuel Consumption Rate Average",
];

/// Every metric a wide file must have, in the order missing ones are named.
pub fn required_metrics() -> impl Iterator<Item = &'static str> {
    INFRACTION_COUNTERS
        .iter()
        .chain(REQUIRED_BESIDES_COUNTERS.iter())
        .copied()
}

/// Whether a wide file must have the metric `name`.
pub fn is_required(name: &str) -> bool {
    required_metrics().any(|m| m == name)
}

/// One session read from (or to be written to) a Vortex file.
#[derive(Debug, Clone, PartialEq)]
pub struct VortexSession {
    /// Session id as in the file.
    pub id: String,
    /// Trainee id, when the file names one (excaval's wide extension).
    pub trainee: Option<String>,
    /// Per-session header fields of the long layout (start time,
    /// equipment, exercise, pass/fail), when present.
    pub header: Vec<(String, String)>,
    /// The file's own final score, when it has one: the sum of the wide
    /// score deltas, or the long layout's `Score`.
    pub file_score: Option<f64>,
    /// Metric names, in column order.
    pub columns: Vec<String>,
    /// Sample times, s, strictly increasing.
    pub times: Vec<f64>,
    /// `rows[i][j]`: value of `columns[j]` at `times[i]`.
    pub rows: Vec<Vec<f64>>,
}

/// Metric of the goals reached.
pub const GOALS: &str = "Exercise Number of goals met";

/// Which sessions of one file completed their course. A Vortex file has no
/// status column; its sessions are of one exercise, so the course's goal
/// count is the most goals any session of the file reached, and a session
/// completed when it reached that many (at least one). Feeds the one
/// expert rule ([`crate::Rubric::is_expert_session`]).
pub fn completed(sessions: &[VortexSession]) -> Vec<bool> {
    let goals: Vec<f64> = sessions
        .iter()
        .map(|s| s.last(GOALS).unwrap_or(0.0))
        .collect();
    let course = goals.iter().copied().fold(0.0, f64::max);
    goals
        .iter()
        .map(|g| course >= 1.0 && *g >= course)
        .collect()
}

impl VortexSession {
    /// Index of the metric called `name`.
    pub fn column(&self, name: &str) -> Option<usize> {
        self.columns.iter().position(|c| c == name)
    }

    /// Final value of the metric called `name`.
    pub fn last(&self, name: &str) -> Option<f64> {
        let j = self.column(name)?;
        self.rows.last().map(|r| r[j])
    }

    /// The rubric recomputed by replaying every row ([`Self::replay`]).
    pub fn assess(&self, rubric: &crate::Rubric) -> crate::rubric::Assessment {
        rubric.replay_assessed(self.rows_for_rubric()).1
    }

    /// Every row through the rubric, at its time step: each row's delta
    /// and the rules that fired (the last row's includes the session's
    /// end). Metrics the session lacks are not judged.
    pub fn replay(&self, rubric: &crate::Rubric) -> Vec<crate::rubric::StepDelta> {
        rubric.replay(self.rows_for_rubric())
    }

    /// The rows as the rubric's samples: `(time step, lookup)`.
    fn rows_for_rubric(&self) -> impl Iterator<Item = (f64, impl Fn(&str) -> Option<f64> + '_)> {
        self.times
            .iter()
            .enumerate()
            .map(move |(i, t)| (*t, move |name: &str| self.value(i, name)))
    }

    /// The value of the metric `name` in row `i`, if the session has both.
    pub fn value(&self, i: usize, name: &str) -> Option<f64> {
        let j = self.column(name)?;
        self.rows.get(i).and_then(|r| r.get(j)).copied()
    }

    /// The file's own per-row score deltas (the first row's is its total),
    /// when the session has a score column.
    pub fn file_deltas(&self) -> Option<Vec<f64>> {
        let j = self.column(SCORE)?;
        let mut prev = 0.0;
        Some(
            self.rows
                .iter()
                .map(|r| {
                    let total = r.get(j).copied().unwrap_or(prev);
                    let d = total - prev;
                    prev = total;
                    d
                })
                .collect(),
        )
    }

    /// Every row as `(time, metrics)`, what the scorer reads.
    pub fn samples(&self) -> Vec<(f64, Metrics)> {
        (0..self.rows.len())
            .map(|i| (self.times[i], self.metrics(i)))
            .collect()
    }

    /// Row `i` as excaval [`Metrics`] (metrics it does not model are left
    /// out, missing ones are 0).
    pub fn metrics(&self, i: usize) -> Metrics {
        let mut m = Metrics::default();
        if let Some(row) = self.rows.get(i) {
            for (name, v) in self.columns.iter().zip(row) {
                m.set(name, *v);
            }
        }
        m
    }
}

/// Whether `name` is a metric excaval or Vortex knows.
pub fn is_known_metric(name: &str) -> bool {
    Metrics::NAMES.contains(&name) || VORTEX_METRICS.iter().any(|(_, n)| *n == name)
}

/// A file that cannot be read. Positions are 1-based; `line` counts the
/// header as line 1.
#[derive(Debug, thiserror::Error)]
pub enum VortexError {
    /// The file could not be opened or read.
    #[error("{file}: {source}")]
    Io {
        /// File.
        file: String,
        /// The error.
        #[source]
        source: std::io::Error,
    },
    /// A required column is missing.
    #[error("{file}:1: missing required column \"{column}\"")]
    MissingColumn {
        /// File.
        file: String,
        /// The column.
        column: String,
    },
    /// A cell is wrong.
    #[error("{file}:{line}:{col}: column \"{column}\": {why}")]
    Cell {
        /// File.
        file: String,
        /// Line.
        line: u64,
        /// Column number.
        col: usize,
        /// Column name.
        column: String,
        /// What is wrong.
        why: String,
    },
    /// A row is wrong as a whole (CSV syntax, field count, order).
    #[error("{file}:{line}: {why}")]
    Row {
        /// File.
        file: String,
        /// Line.
        line: u64,
        /// What is wrong.
        why: String,
    },
    /// The file holds no session, or a session no row excaval can use:
    /// `line` is where the first row (of the session) is, `col` the column
    /// that decides it.
    #[error("{file}:{line}:{col}: {why}")]
    Empty {
        /// File.
        file: String,
        /// Line.
        line: u64,
        /// Column number.
        col: usize,
        /// What is empty.
        why: String,
    },
}

/// Which layout a file has.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Layout {
    /// One row per time step, one column per metric.
    Wide,
    /// One row per metric change.
    Long,
}

crate::choices::named_choices!(Layout { Wide => "wide", Long => "long" });

/// A file read: its sessions and the warnings (unknown columns or
/// metrics, ignored).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct ReadFile {
    /// Sessions in the order they first appear.
    pub sessions: Vec<VortexSession>,
    /// Warnings, one per kind.
    pub warnings: Vec<String>,
}

/// Tell the layout from the header line: a `Metric Name` column is long.
pub fn detect_layout(text: &str) -> Layout {
    let header = text.lines().next().unwrap_or("");
    if header
        .split(',')
        .any(|h| h.trim().trim_matches('"') == "Metric Name")
    {
        Layout::Long
    } else {
        Layout::Wide
    }
}

/// Read `text` (the contents of `file`) in `layout`, or the detected one.
pub fn read(text: &str, file: &str, layout: Option<Layout>) -> Result<ReadFile, VortexError> {
    match layout.unwrap_or_else(|| detect_layout(text)) {
        Layout::Wide => read_wide(text, file),
        Layout::Long => read_long(text, file),
    }
}

/// Parse a numeric cell: finite numbers only.
fn number(cell: &str) -> Result<f64, String> {
    let t = cell.trim();
    if t.is_empty() {
        return Err("empty cell".into());
    }
    match t.parse::<f64>() {
        Ok(v) if v.is_finite() => Ok(v),
        Ok(v) => Err(format!("{v} is not a finite number")),
        Err(_) => Err(format!("\"{}\" is not a number", truncate(t))),
    }
}

/// At most 40 characters of a cell, for messages.
fn truncate(s: &str) -> String {
    if s.chars().count() > 40 {
        format!("{}…", s.chars().take(40).collect::<String>())
    } else {
        s.to_string()
    }
}

/// A CSV reader over `text` with the layout's conventions.
fn csv_reader(text: &str) -> csv::Reader<&[u8]> {
    csv::ReaderBuilder::new()
        .has_headers(true)
        .flexible(false)
        .from_reader(text.as_bytes())
}

/// The error of cell `j` (0-based) of `line`, whose header is `names`.
fn cell_error(file: &str, line: u64, names: &[String], j: usize, why: String) -> VortexError {
    VortexError::Cell {
        file: file.into(),
        line,
        col: j + 1,
        column: names.get(j).cloned().unwrap_or_default(),
        why,
    }
}

/// The one warning for the `kind`s (columns, metrics) a reader ignores.
fn ignoring<S: AsRef<str>>(file: &str, kind: &str, items: &[S]) -> Option<String> {
    (!items.is_empty()).then(|| {
        let names: Vec<&str> = items.iter().map(AsRef::as_ref).collect();
        format!(
            "{file}: ignoring {} unknown {kind}(s): {}",
            names.len(),
            names.join(", ")
        )
    })
}

/// The error of a file with a header and no rows; `id_col` (0-based) is
/// its session id column.
fn no_sessions(file: &str, id_col: usize) -> VortexError {
    VortexError::Empty {
        file: file.into(),
        line: 2,
        col: id_col + 1,
        why: "no sessions (a header and no rows)".into(),
    }
}

/// A CSV error as a row error.
fn csv_error(file: &str, e: &csv::Error) -> VortexError {
    let line = e.position().map_or(0, |p| p.line());
    let why = match e.kind() {
        csv::ErrorKind::UnequalLengths {
            expected_len, len, ..
        } => {
            format!("{len} fields where the header has {expected_len}")
        }
        csv::ErrorKind::Utf8 { .. } => "not valid UTF-8".to_string(),
        _ => e.to_string(),
    };
    VortexError::Row {
        file: file.to_string(),
        line,
        why,
    }
}
