//! The long ("raw") layout: one row per metric change, `Session id, Start
//! Time, Equipment Name, Exercise Name, Pass/Fail, Score, Metric Name,
//! Time Step, Value, Unit`, with Vortex's internal metric keys.
//!
//! Pivoting: a session's time steps are the distinct `Time Step`s of its
//! rows; each metric holds its value until its next row (forward fill) and
//! is 0 before its first row (Vortex counters and running averages start
//! at 0; a per-session value is recorded at the first step and so holds
//! for the whole session). A metric with no row in a session is not one of
//! its metrics.

use std::collections::{BTreeMap, HashMap};

use super::{
    cell_error, csv_error, csv_reader, human_name, ignoring, no_sessions, number, ReadFile,
    VortexError, VortexSession, SCORE, SESSION_ID, TIME_STEP,
};

const METRIC_NAME: &str = "Metric Name";
const VALUE: &str = "Value";
const SCORE_COLUMN: &str = "Score";
/// Per-session header columns kept with the session.
const HEADER_COLUMNS: [&str; 4] = ["Start Time", "Equipment Name", "Exercise Name", "Pass/Fail"];
const OTHER_COLUMNS: [&str; 1] = ["Unit"];

/// Changes of one session: metric → time → value, and the header.
#[derive(Default)]
struct Changes {
    header: Vec<(String, String)>,
    score: Option<(f64, u64)>,
    metrics: BTreeMap<String, Vec<(f64, f64)>>,
    /// Last time step seen, for the order check.
    last_time: Option<f64>,
    /// Line of the session's first row.
    first_line: u64,
}

/// Read a long file. Required columns: `Session id`, `Metric Name`,
/// `Time Step`, `Value`; unknown columns and metrics are ignored with one
/// warning each; values must be finite numbers; within a session time
/// steps never go back, and a metric has at most one row per time step.
pub fn read_long(text: &str, file: &str) -> Result<ReadFile, VortexError> {
    let mut rdr = csv_reader(text);
    let headers = rdr.headers().map_err(|e| csv_error(file, &e))?.clone();
    let names: Vec<String> = headers.iter().map(|h| h.trim().to_string()).collect();
    let find = |name: &str| names.iter().position(|n| n == name);
    let require = |name: &str| {
        find(name).ok_or_else(|| VortexError::MissingColumn {
            file: file.into(),
            column: name.into(),
        })
    };
    let (id_col, metric_col, time_col, value_col) = (
        require(SESSION_ID)?,
        require(METRIC_NAME)?,
        require(TIME_STEP)?,
        require(VALUE)?,
    );
    let score_col = find(SCORE_COLUMN);
    let header_cols: Vec<(usize, &str)> = HEADER_COLUMNS
        .iter()
        .filter_map(|h| find(h).map(|j| (j, *h)))
        .collect();
    let known = |n: &str| {
        [SESSION_ID, METRIC_NAME, TIME_STEP, VALUE, SCORE_COLUMN].contains(&n)
            || HEADER_COLUMNS.contains(&n)
            || OTHER_COLUMNS.contains(&n)
    };
    let mut out = ReadFile::default();
    let unknown: Vec<&str> = names
        .iter()
        .map(String::as_str)
        .filter(|n| !known(n))
        .collect();
    out.warnings.extend(ignoring(file, "column", &unknown));
    let mut order: Vec<String> = Vec::new();
    let mut sessions: HashMap<String, Changes> = HashMap::new();
    let mut unknown_metrics: Vec<String> = Vec::new();
    for record in rdr.records() {
        let record = record.map_err(|e| csv_error(file, &e))?;
        let line = record.position().map_or(0, |p| p.line());
        let cell_err = |j: usize, why: String| cell_error(file, line, &names, j, why);
        let cell = |j: usize| record.get(j).unwrap_or("").trim();
        let id = cell(id_col);
        if id.is_empty() {
            return Err(cell_err(id_col, "empty session id".into()));
        }
        crate::identity::check_id("session id", id).map_err(|e| cell_err(id_col, e.to_string()))?;
        let time = number(cell(time_col)).map_err(|why| cell_err(time_col, why))?;
        let value = number(cell(value_col)).map_err(|why| cell_err(value_col, why))?;
        if !sessions.contains_key(id) {
            order.push(id.to_string());
        }
        let changes = sessions.entry(id.to_string()).or_default();
        if changes.first_line == 0 {
            changes.first_line = line;
        }
        if changes.header.is_empty() {
            changes.header = header_cols
                .iter()
                .map(|(j, h)| (h.to_string(), cell(*j).to_string()))
                .collect();
        }
        if let Some(j) = score_col.filter(|&j| !cell(j).is_empty()) {
            let score = number(cell(j)).map_err(|why| cell_err(j, why))?;
            match changes.score {
                Some((s, first)) if s != score => {
                    return Err(cell_err(
                        j,
                        format!("session {id} has score {score} here and {s} on line {first}"),
                    ))
                }
                Some(_) => {}
                None => changes.score = Some((score, line)),
            }
        }
        if let Some(prev) = changes.last_time.filter(|&p| time < p) {
            return Err(cell_err(
                time_col,
                format!("time step {time} goes back from {prev} in session {id}"),
            ));
        }
        changes.last_time = Some(time);
        let raw = cell(metric_col);
        let Some(name) = human_name(raw).map(str::to_string).or_else(|| {
            crate::sim::Metrics::NAMES
                .contains(&raw)
                .then(|| raw.to_string())
        }) else {
            if !unknown_metrics.iter().any(|m| m == raw) {
                unknown_metrics.push(raw.to_string());
            }
            continue;
        };
        let series = changes.metrics.entry(name.clone()).or_default();
        // Time steps never go back, so a repeat is the series' last entry.
        if series.last().is_some_and(|(t, _)| *t == time) {
            return Err(cell_err(
                metric_col,
                format!("{name} has two rows at time step {time} in session {id}"),
            ));
        }
        series.push((time, value));
    }
    out.warnings
        .extend(ignoring(file, "metric", &unknown_metrics));
    for id in order {
        let Some(c) = sessions.remove(&id) else {
            continue;
        };
        out.sessions.push(pivot(id, c, file, metric_col + 1)?);
    }
    if out.sessions.is_empty() {
        return Err(no_sessions(file, id_col));
    }
    Ok(out)
}

fn pivot(
    id: String,
    c: Changes,
    file: &str,
    metric_col: usize,
) -> Result<VortexSession, VortexError> {
    let mut times: Vec<f64> = c
        .metrics
        .values()
        .flat_map(|s| s.iter().map(|(t, _)| *t))
        .collect();
    times.sort_by(f64::total_cmp);
    times.dedup();
    if times.is_empty() {
        return Err(VortexError::Empty {
            file: file.into(),
            line: c.first_line,
            col: metric_col,
            why: format!("session {id} (first row here) has no rows of a known metric"),
        });
    }
    let columns: Vec<String> = c.metrics.keys().cloned().collect();
    let mut rows = vec![vec![0.0; columns.len()]; times.len()];
    for (j, series) in c.metrics.values().enumerate() {
        let mut changes = series.iter().peekable();
        let mut value = 0.0;
        for (i, t) in times.iter().enumerate() {
            while let Some((_, v)) = changes.next_if(|(ct, _)| ct <= t) {
                value = *v;
            }
            rows[i][j] = value;
        }
    }
    let file_score = c.score.map(|(s, _)| s).or_else(|| {
        let j = columns.iter().position(|n| n == SCORE)?;
        rows.last().map(|r| r[j])
    });
    Ok(VortexSession {
        id,
        trainee: None,
        header: c.header,
        file_score,
        columns,
        times,
        rows,
    })
}
