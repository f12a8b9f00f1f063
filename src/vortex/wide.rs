//! The wide layout: `Session id`, `Time Step`, then one column per metric
//! named by its human-readable name; the score column holds per-row deltas.

use std::collections::HashMap;
use std::fmt::Write as _;

use super::{
    cell_error, csv_error, csv_reader, ignoring, is_known_metric, no_sessions, number, ReadFile,
    VortexError, VortexSession, SCORE, SESSION_ID, TIME_STEP, TRAINEE_ID,
};

/// Read a wide file. Every required column must be there; unknown columns
/// are ignored with one warning; every metric cell must be a finite number,
/// except that a session may leave a whole optional column empty (not
/// recorded); time steps must increase within each session.
pub fn read_wide(text: &str, file: &str) -> Result<ReadFile, VortexError> {
    let mut rdr = csv_reader(text);
    let headers = rdr.headers().map_err(|e| csv_error(file, &e))?.clone();
    let names: Vec<String> = headers.iter().map(|h| h.trim().to_string()).collect();
    let mut seen: HashMap<&str, usize> = HashMap::new();
    for (j, n) in names.iter().enumerate() {
        if let Some(first) = seen.insert(n.as_str(), j) {
            return Err(VortexError::Cell {
                file: file.into(),
                line: 1,
                col: j + 1,
                column: n.clone(),
                why: format!("duplicate of column {}", first + 1),
            });
        }
    }
    let find = |name: &str| names.iter().position(|n| n == name);
    let missing = |column: &str| VortexError::MissingColumn {
        file: file.into(),
        column: column.into(),
    };
    let id_col = find(SESSION_ID).ok_or_else(|| missing(SESSION_ID))?;
    let time_col = find(TIME_STEP).ok_or_else(|| missing(TIME_STEP))?;
    if let Some(m) = super::required_metrics().find(|m| find(m).is_none()) {
        return Err(missing(m));
    }
    let trainee_col = find(TRAINEE_ID);
    let metric_cols: Vec<usize> = (0..names.len())
        .filter(|&j| j != id_col && j != time_col && Some(j) != trainee_col)
        .filter(|&j| is_known_metric(&names[j]))
        .collect();
    let unknown: Vec<&str> = (0..names.len())
        .filter(|&j| j != id_col && j != time_col && Some(j) != trainee_col)
        .filter(|&j| !is_known_metric(&names[j]))
        .map(|j| names[j].as_str())
        .collect();
    let mut out = ReadFile::default();
    out.warnings.extend(ignoring(file, "column", &unknown));
    let columns: Vec<String> = metric_cols.iter().map(|&j| names[j].clone()).collect();
    let score_at = columns.iter().position(|c| c == SCORE);
    // Per session: its index in `out.sessions`, and which columns are
    // recorded (decided by its first row).
    let mut index: HashMap<String, (usize, Vec<bool>)> = HashMap::new();
    for record in rdr.records() {
        let record = record.map_err(|e| csv_error(file, &e))?;
        let line = record.position().map_or(0, |p| p.line());
        let cell_err = |j: usize, why: String| cell_error(file, line, &names, j, why);
        let id = record.get(id_col).unwrap_or("").trim();
        if id.is_empty() {
            return Err(cell_err(id_col, "empty session id".into()));
        }
        crate::identity::check_id("session id", id).map_err(|e| cell_err(id_col, e.to_string()))?;
        if let Some(j) = trainee_col {
            let trainee = record.get(j).unwrap_or("").trim();
            if !trainee.is_empty() {
                crate::identity::check_id("trainee id", trainee)
                    .map_err(|e| cell_err(j, e.to_string()))?;
            }
        }
        let time =
            number(record.get(time_col).unwrap_or("")).map_err(|why| cell_err(time_col, why))?;
        let mut row = Vec::with_capacity(metric_cols.len());
        let mut present = Vec::with_capacity(metric_cols.len());
        for &j in &metric_cols {
            let cell = record.get(j).unwrap_or("");
            if cell.trim().is_empty() && !super::is_required(&names[j]) {
                present.push(false);
                row.push(0.0);
            } else {
                present.push(true);
                row.push(number(cell).map_err(|why| cell_err(j, why))?);
            }
        }
        let (k, recorded) = match index.get(id) {
            Some(entry) => entry.clone(),
            None => {
                out.sessions.push(VortexSession {
                    id: id.to_string(),
                    trainee: trainee_col
                        .and_then(|j| record.get(j))
                        .map(str::trim)
                        .filter(|t| !t.is_empty())
                        .map(str::to_string),
                    header: Vec::new(),
                    file_score: score_at.map(|_| 0.0),
                    columns: columns.clone(),
                    times: Vec::new(),
                    rows: Vec::new(),
                });
                let entry = (out.sessions.len() - 1, present.clone());
                index.insert(id.to_string(), entry.clone());
                entry
            }
        };
        if let Some(j) = (0..present.len()).find(|&j| present[j] != recorded[j]) {
            let why = if recorded[j] {
                "empty cell in a column this session records".to_string()
            } else {
                "a value in a column this session left empty".to_string()
            };
            return Err(cell_err(metric_cols[j], why));
        }
        let s = &mut out.sessions[k];
        if let Some(&prev) = s.times.last() {
            if time <= prev {
                let what = if time == prev {
                    "repeats"
                } else {
                    "goes back from"
                };
                return Err(cell_err(
                    time_col,
                    format!("time step {time} {what} {prev} in session {id}"),
                ));
            }
        }
        if let Some(c) = score_at {
            // The file's score column is a per-row delta: keep the running
            // total, and the file's own total beside it.
            let delta = row[c];
            let total = s.rows.last().map_or(0.0, |r| r[c]) + delta;
            row[c] = total;
            s.file_score = Some(total);
        }
        s.times.push(time);
        s.rows.push(row);
    }
    // Columns a session left empty are not its metrics.
    for s in &mut out.sessions {
        if let Some((_, recorded)) = index.get(&s.id) {
            if recorded.iter().any(|r| !r) {
                let keep: Vec<usize> = (0..recorded.len()).filter(|&j| recorded[j]).collect();
                s.columns = keep.iter().map(|&j| s.columns[j].clone()).collect();
                for r in &mut s.rows {
                    *r = keep.iter().map(|&j| r[j]).collect();
                }
                if s.column(SCORE).is_none() {
                    s.file_score = None;
                }
            }
        }
    }
    if out.sessions.is_empty() {
        return Err(no_sessions(file, id_col));
    }
    Ok(out)
}

/// Write `sessions` in the wide layout: `Session id`, `Time Step`, the
/// union of their metrics (excaval's names in their order, then the others
/// sorted), and `Trainee id` last when any session has one. A session's
/// cells of a metric it does not record are empty; the score column is
/// written as per-row deltas. Numbers are written in the shortest form that
/// reads back to the same bits.
pub fn write_wide(sessions: &[VortexSession]) -> String {
    let mut columns: Vec<&str> = crate::sim::Metrics::NAMES
        .iter()
        .copied()
        .filter(|n| sessions.iter().any(|s| s.column(n).is_some()))
        .collect();
    let mut others: Vec<&str> = sessions
        .iter()
        .flat_map(|s| s.columns.iter().map(String::as_str))
        .filter(|n| !crate::sim::Metrics::NAMES.contains(n))
        .collect();
    others.sort_unstable();
    others.dedup();
    columns.extend(others);
    let with_trainee = sessions.iter().any(|s| s.trainee.is_some());
    let mut out = String::new();
    let mut header: Vec<&str> = vec![SESSION_ID, TIME_STEP];
    header.extend(&columns);
    if with_trainee {
        header.push(TRAINEE_ID);
    }
    push_row(&mut out, header.iter().map(|h| h.to_string()));
    for s in sessions {
        let at: Vec<Option<usize>> = columns.iter().map(|c| s.column(c)).collect();
        for (i, (t, row)) in s.times.iter().zip(&s.rows).enumerate() {
            let mut cells = vec![s.id.clone(), format!("{t}")];
            for (c, j) in columns.iter().zip(&at) {
                cells.push(match j {
                    None => String::new(),
                    Some(j) if *c == SCORE => {
                        let prev = if i == 0 { 0.0 } else { s.rows[i - 1][*j] };
                        format!("{}", row[*j] - prev)
                    }
                    Some(j) => format!("{}", row[*j]),
                });
            }
            if with_trainee {
                cells.push(s.trainee.clone().unwrap_or_default());
            }
            push_row(&mut out, cells.into_iter());
        }
    }
    out
}

/// One CSV line, quoting cells that need it.
fn push_row(out: &mut String, cells: impl Iterator<Item = String>) {
    for (k, c) in cells.enumerate() {
        if k > 0 {
            out.push(',');
        }
        if c.contains([',', '"', '\n', '\r']) {
            let _ = write!(out, "\"{}\"", c.replace('"', "\"\""));
        } else {
            out.push_str(&c);
        }
    }
    out.push('\n');
}
