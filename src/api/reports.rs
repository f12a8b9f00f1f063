//! Instructor REST: trainees, sessions, reports, CSV, progress, scoring.

use std::collections::BTreeMap;

use axum::extract::{Path, Query, State};
use axum::http::header;
use axum::response::IntoResponse;
use axum::Json;
use serde_json::Value;
use utoipa_axum::router::OpenApiRouter;
use utoipa_axum::routes;

use super::error::{ErrorBody, Refusals};
use super::types::{
    EngineVerdict, FileScoreReport, LearnedReport, Progress, ProgressItem, RubricReport,
    ScoredSession, Series, SessionReport, Verdict,
};
use super::{ApiError, AppState, Instructor, SessionAccess};
use crate::sim::Metrics;
use crate::storage::{EventRow, ScoreRow, SessionFilter, SessionRow, StoredSummary, TraineeRow};

use crate::sim::metrics::INFRACTION_COUNTERS as INFRACTIONS;

pub(super) fn routes() -> OpenApiRouter<AppState> {
    OpenApiRouter::new()
        .routes(routes!(trainees))
        .routes(routes!(progress))
        .routes(routes!(sessions))
        .routes(routes!(report))
        .routes(routes!(csv))
        .routes(routes!(score_file))
}

async fn blocking<T: Send + 'static>(
    f: impl FnOnce() -> Result<T, crate::storage::StorageError> + Send + 'static,
) -> Result<T, ApiError> {
    Ok(tokio::task::spawn_blocking(f).await??)
}

/// List trainees: id, name, sessions stored, enrolled.
#[utoipa::path(get, path = "/api/trainees", tag = "trainees",
    security(("bearer" = [])),
    responses((status = 200, description = "Every trainee, by id", body = Vec<TraineeRow>), Refusals))]
async fn trainees(
    _: Instructor,
    State(st): State<AppState>,
) -> Result<Json<Vec<TraineeRow>>, ApiError> {
    let s = st.storage.clone();
    Ok(Json(blocking(move || s.trainees()).await?))
}

/// List sessions, newest first.
#[utoipa::path(get, path = "/api/sessions", tag = "sessions",
    security(("bearer" = [])),
    params(SessionFilter),
    responses(
        (status = 200, description = "The sessions matching the filter, newest first", body = Vec<SessionRow>),
        (status = 400, description = "A query parameter does not parse", body = String, content_type = "text/plain"),
        Refusals))]
async fn sessions(
    // The query is read before the token, as it always was: a bad query is
    // 400 whoever asks.
    Query(filter): Query<SessionFilter>,
    _: Instructor,
    State(st): State<AppState>,
) -> Result<Json<Vec<SessionRow>>, ApiError> {
    let s = st.storage.clone();
    Ok(Json(blocking(move || s.sessions(&filter)).await?))
}

fn final_metrics(samples: &[(i64, f64, Value)]) -> Metrics {
    samples
        .last()
        .and_then(|(_, _, m)| serde_json::from_value(m.clone()).ok())
        .unwrap_or_default()
}

/// A stored session as read for its report.
struct Stored {
    row: SessionRow,
    summary: Option<StoredSummary>,
    samples: Vec<(i64, f64, Value)>,
    events: Vec<EventRow>,
    scores: Vec<ScoreRow>,
}

/// The report of `stored`, with its learned scores when there are any.
fn build_report(
    stored: Stored,
    learned: Option<LearnedReport>,
    ranges: &[crate::score::ranges::ExpertRange],
) -> SessionReport {
    let Stored {
        row,
        summary,
        samples,
        events,
        scores,
    } = stored;
    let m = final_metrics(&samples);
    // As stored at the end: completed above the threshold (false while live).
    let expert = row.expert.unwrap_or(false);
    // The rubric replayed over the stored samples, the stream the live
    // session scored (its time and path-score rules need the history).
    let rubric = crate::rubric::Rubric::arc_swipe()
        .replay_assessed(
            samples
                .iter()
                .map(|(_, t, v)| (*t, move |k: &str| v.get(k).and_then(Value::as_f64))),
        )
        .1;
    // The one set of expert ranges (the scorer's, else the paper's): what
    // the HUD's gauges and the advice use too; a per-minute one reads the
    // counter over the session, sample after sample (a held rate holds from
    // the course's last goal), so the last reading is the verdict's.
    let t0 = samples.first().map_or(0.0, |(_, t, _)| *t);
    let engine = ranges
        .iter()
        .map(|r| {
            let mut reader = r.reader();
            let value = samples.iter().fold(0.0, |_, (_, t, v)| {
                let metric = v.get(&r.metric).and_then(Value::as_f64).unwrap_or(0.0);
                reader.read(metric, t - t0)
            });
            let range = [r.low, r.high];
            let verdict = EngineVerdict {
                expert_range: range,
                value,
                unit: r.kind.unit().to_string(),
                verdict: Verdict::of(value, range),
                source: r.source.to_string(),
            };
            (r.metric.clone(), verdict)
        })
        .collect();
    let infractions = INFRACTIONS
        .iter()
        .map(|n| ((*n).to_string(), m.get(n).unwrap_or(0.0)))
        .collect();
    let metrics: BTreeMap<String, Vec<Value>> = Metrics::NAMES
        .iter()
        .map(|name| {
            let col = samples
                .iter()
                .map(|(_, _, m)| m.get(*name).cloned().unwrap_or(Value::Null))
                .collect();
            ((*name).to_string(), col)
        })
        .collect();
    let series = Series {
        metrics,
        step: samples.iter().map(|(s, _, _)| *s).collect(),
        time: samples.iter().map(|(_, t, _)| *t).collect(),
    };
    // An imported session's own score, beside the total shown as ours.
    let file_score = summary.as_ref().and_then(|s| {
        s.file_score.map(|score| FileScoreReport {
            score,
            difference: score - rubric.total,
            not_judged: s.not_judged.clone(),
        })
    });
    SessionReport {
        engine,
        events,
        file_score,
        goals: m.goals_met,
        infractions,
        learned,
        rubric: RubricReport {
            breakdown: rubric.breakdown.into_iter().map(Into::into).collect(),
            expert,
            total: rubric.total,
        },
        scores,
        series,
        session: row,
        summary,
        time: m.exercise_time,
    }
}

/// One session's report.
///
/// For the instructor, or the holder of that session's token.
#[utoipa::path(get, path = "/api/sessions/{id}", tag = "sessions",
    security(("bearer" = [])),
    params(("id" = String, Path, description = "Session id")),
    responses(
        (status = 200, description = "The report", body = SessionReport),
        (status = 404, description = "No such session", body = ErrorBody),
        Refusals))]
async fn report(
    access: SessionAccess,
    State(st): State<AppState>,
) -> Result<Json<SessionReport>, ApiError> {
    let s = st.storage.clone();
    let id = access.session_id;
    let stored = blocking(move || {
        let Some(row) = s.session(&id)? else {
            return Ok(None);
        };
        Ok(Some(Stored {
            row,
            summary: s.session_summary(&id)?,
            samples: s.samples(&id)?,
            events: s.events(&id)?,
            scores: s.scores(&id)?,
        }))
    })
    .await?
    .ok_or(ApiError::NotFound)?;
    // The learned scores per step and for the session, from the stored
    // samples (live, synthetic and imported sessions alike).
    let learned = match &st.scorer {
        None => None,
        Some(scorer) => {
            let scorer = scorer.clone();
            let timed: Vec<(f64, Metrics)> = stored
                .samples
                .iter()
                .map(|(_, t, m)| (*t, serde_json::from_value(m.clone()).unwrap_or_default()))
                .collect();
            let scored = blocking(move || Ok(scorer.score_session(&timed))).await??;
            Some(LearnedReport::from(scored))
        }
    };
    let ranges = crate::score::ranges::expert_ranges(st.scorer.as_ref());
    Ok(Json(build_report(stored, learned, &ranges)))
}

/// One session in the Vortex wide CSV layout.
///
/// For the instructor, or the holder of that session's token.
#[utoipa::path(get, path = "/api/sessions/{id}/csv", tag = "sessions",
    security(("bearer" = [])),
    params(("id" = String, Path, description = "Session id")),
    responses(
        (status = 200, description = "The session, one row per sample", body = String, content_type = "text/csv"),
        (status = 404, description = "No such session", body = ErrorBody),
        Refusals))]
async fn csv(
    access: SessionAccess,
    State(st): State<AppState>,
) -> Result<impl IntoResponse, ApiError> {
    let s = st.storage.clone();
    let id = access.session_id;
    let session = blocking(move || crate::vortex::export_session(&s, &id))
        .await?
        .ok_or(ApiError::NotFound)?;
    // The same writer as `excaval export`: one wide layout everywhere.
    Ok((
        [(header::CONTENT_TYPE, "text/csv; charset=utf-8")],
        crate::vortex::write_wide(std::slice::from_ref(&session)),
    ))
}

/// Score an uploaded file in the Vortex wide layout with the learned scorer.
///
/// One object per session, as `excaval score --json` prints.
#[utoipa::path(post, path = "/api/score", tag = "scoring",
    security(("bearer" = [])),
    request_body(content = String, content_type = "text/csv", description = "A file in the Vortex wide layout"),
    responses(
        (status = 200, description = "One object per session of the file", body = Vec<ScoredSession>),
        (status = 400, description = "The file cannot be read (the message names line and column)", body = ErrorBody),
        (status = 503, description = "The server runs rubric-only", body = ErrorBody),
        Refusals))]
async fn score_file(
    _: Instructor,
    State(st): State<AppState>,
    body: String,
) -> Result<Json<Vec<ScoredSession>>, ApiError> {
    let scorer = st.scorer.clone().ok_or(ApiError::NoScorer)?;
    let out = blocking(move || {
        let read = crate::vortex::read(&body, "upload", Some(crate::vortex::Layout::Wide))
            .map_err(|e| ApiError::BadRequest(e.to_string()));
        Ok(read.map(|r| crate::vortex::scoring::score_sessions(&scorer, &r.sessions)))
    })
    .await???;
    Ok(Json(out.into_iter().map(ScoredSession::from).collect()))
}

/// A trainee's progress across sessions, oldest first.
#[utoipa::path(get, path = "/api/trainees/{id}/progress", tag = "trainees",
    security(("bearer" = [])),
    params(("id" = String, Path, description = "Trainee id")),
    responses(
        (status = 200, description = "The trainee's sessions, oldest first", body = Progress),
        (status = 404, description = "No session of this trainee", body = ErrorBody),
        Refusals))]
async fn progress(
    // The path is read before the token, as it always was.
    Path(id): Path<String>,
    _: Instructor,
    State(st): State<AppState>,
) -> Result<Json<Progress>, ApiError> {
    let s = st.storage.clone();
    let key = id.clone();
    let rows = blocking(move || {
        let filter = SessionFilter {
            trainee: Some(key),
            limit: Some(1000),
            ..SessionFilter::default()
        };
        let mut out = Vec::new();
        for row in s.sessions(&filter)? {
            let summary = s.session_summary(&row.id)?;
            out.push((row, summary));
        }
        Ok(out)
    })
    .await?;
    if rows.is_empty() {
        return Err(ApiError::NotFound);
    }
    // Oldest first: progress reads left to right.
    let sessions = rows
        .into_iter()
        .rev()
        .map(|(row, summary)| progress_item(row, summary.as_ref()))
        .collect();
    Ok(Json(Progress {
        sessions,
        trainee: id,
    }))
}

/// One session's entry in a progress list, its metrics from `summary`.
fn progress_item(row: SessionRow, summary: Option<&StoredSummary>) -> ProgressItem {
    let metric = |n: &str| summary.and_then(|s| s.metric(n));
    ProgressItem {
        engine: crate::score::ranges::PAPER_EXPERT_RANGES
            .iter()
            .map(|(n, _)| ((*n).to_string(), metric(n)))
            .collect(),
        expert: row.expert,
        goals: metric("Exercise Number of goals met"),
        infractions: INFRACTIONS[..5].iter().filter_map(|n| metric(n)).sum(),
        score: row.score,
        session: row.id,
        started_ms: row.started_ms,
        status: row.status,
        time: metric("Exercise Time"),
    }
}
