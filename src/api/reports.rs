//! Instructor REST: trainees, sessions, reports, CSV, progress.

use axum::extract::{Path, Query, State};
use axum::http::{header, HeaderMap};
use axum::response::IntoResponse;
use axum::routing::get;
use axum::{Json, Router};
use serde_json::{json, Value};

use super::{ApiError, AppState};
use crate::sim::Metrics;
use crate::storage::SessionFilter;

use crate::sim::metrics::INFRACTION_COUNTERS as INFRACTIONS;

pub(super) fn routes() -> Router<AppState> {
    Router::new()
        .route("/api/trainees", get(trainees))
        .route("/api/trainees/{id}/progress", get(progress))
        .route("/api/sessions", get(sessions))
        .route("/api/sessions/{id}", get(report))
        .route("/api/sessions/{id}/csv", get(csv))
        .route("/api/score", axum::routing::post(score_file))
}

async fn blocking<T: Send + 'static>(
    f: impl FnOnce() -> Result<T, crate::storage::StorageError> + Send + 'static,
) -> Result<T, ApiError> {
    Ok(tokio::task::spawn_blocking(f).await??)
}

async fn trainees(
    State(st): State<AppState>,
    headers: HeaderMap,
) -> Result<impl IntoResponse, ApiError> {
    st.instructor(&headers)?;
    let s = st.storage.clone();
    Ok(Json(blocking(move || s.trainees()).await?))
}

async fn sessions(
    State(st): State<AppState>,
    headers: HeaderMap,
    Query(filter): Query<SessionFilter>,
) -> Result<impl IntoResponse, ApiError> {
    st.instructor(&headers)?;
    let s = st.storage.clone();
    Ok(Json(blocking(move || s.sessions(&filter)).await?))
}

fn final_metrics(samples: &[(i64, f64, Value)]) -> Metrics {
    samples
        .last()
        .and_then(|(_, _, m)| serde_json::from_value(m.clone()).ok())
        .unwrap_or_default()
}

async fn report(
    State(st): State<AppState>,
    headers: HeaderMap,
    Path(id): Path<String>,
) -> Result<impl IntoResponse, ApiError> {
    st.instructor_or_session(&headers, &id).await?;
    let s = st.storage.clone();
    let (row, summary, samples, events, scores) = blocking(move || {
        let Some(row) = s.session(&id)? else {
            return Ok(None);
        };
        Ok(Some((
            row,
            s.session_summary(&id)?,
            s.samples(&id)?,
            s.events(&id)?,
            s.scores(&id)?,
        )))
    })
    .await?
    .ok_or(ApiError::NotFound)?;
    let m = final_metrics(&samples);
    // As stored at the end: completed above the threshold (false while live).
    let expert = row.expert.unwrap_or(false);
    let rubric = crate::rubric::Rubric::arc_swipe().assess(|k| m.get(k));
    // The one set of expert ranges (the scorer's, else the paper's): what
    // the HUD's gauges and the advice use too.
    let engine: Value = crate::score::ranges::expert_ranges(st.scorer.as_ref())
        .into_iter()
        .map(|r| {
            let v = m.get(&r.metric).unwrap_or(0.0);
            (
                r.metric.clone(),
                json!({ "value": v, "expert_range": [r.low, r.high], "verdict": r.verdict(v), "source": r.source }),
            )
        })
        .collect::<serde_json::Map<_, _>>()
        .into();
    let infractions: serde_json::Map<String, Value> = INFRACTIONS
        .iter()
        .map(|n| ((*n).to_string(), json!(m.get(n).unwrap_or(0.0))))
        .collect();
    let mut series = serde_json::Map::new();
    series.insert(
        "step".into(),
        samples.iter().map(|(s, _, _)| json!(s)).collect(),
    );
    series.insert(
        "time".into(),
        samples.iter().map(|(_, t, _)| json!(t)).collect(),
    );
    for name in Metrics::NAMES {
        let col: Vec<Value> = samples
            .iter()
            .map(|(_, _, m)| m.get(*name).cloned().unwrap_or(Value::Null))
            .collect();
        series.insert((*name).to_string(), col.into());
    }
    // The learned scores per step and for the session, from the stored
    // samples (live, synthetic and imported sessions alike).
    let learned = match &st.scorer {
        None => Value::Null,
        Some(scorer) => {
            let scorer = scorer.clone();
            let timed: Vec<(f64, Metrics)> = samples
                .iter()
                .map(|(_, t, m)| (*t, serde_json::from_value(m.clone()).unwrap_or_default()))
                .collect();
            let scored = blocking(move || Ok(scorer.score_session(&timed))).await??;
            json!({
                "dynamic": scored.dynamic,
                "safety": scored.safety,
                "learned": scored.learned,
                "dynamic_percentiles": scored.dynamic_percentiles,
                "safety_percentiles": scored.safety_percentiles,
                "steps": scored.steps,
            })
        }
    };
    Ok(Json(json!({
        "session": row,
        "summary": summary,
        "learned": learned,
        "rubric": { "total": rubric.total, "breakdown": rubric.breakdown, "expert": expert },
        "infractions": infractions,
        "time": m.exercise_time,
        "goals": m.goals_met,
        "engine": engine,
        "series": series,
        "scores": scores,
        "events": events,
    })))
}

async fn csv(
    State(st): State<AppState>,
    headers: HeaderMap,
    Path(id): Path<String>,
) -> Result<impl IntoResponse, ApiError> {
    st.instructor_or_session(&headers, &id).await?;
    let s = st.storage.clone();
    let session = blocking(move || crate::vortex::export_session(&s, &id))
        .await?
        .ok_or(ApiError::NotFound)?;
    // The same writer as `excaval export`: one wide layout everywhere.
    Ok((
        [(header::CONTENT_TYPE, "text/csv; charset=utf-8")],
        crate::vortex::write_wide(std::slice::from_ref(&session)),
    ))
}

/// Score an uploaded file in the Vortex wide layout (the request body):
/// one object per session, as `excaval score --json` prints.
async fn score_file(
    State(st): State<AppState>,
    headers: HeaderMap,
    body: String,
) -> Result<impl IntoResponse, ApiError> {
    st.instructor(&headers)?;
    let scorer = st.scorer.clone().ok_or(ApiError::NoScorer)?;
    let out = blocking(move || {
        let read = crate::vortex::read(&body, "upload", Some(crate::vortex::Layout::Wide))
            .map_err(|e| ApiError::BadRequest(e.to_string()));
        Ok(read.map(|r| crate::vortex::scoring::score_sessions(&scorer, &r.sessions)))
    })
    .await???;
    Ok(Json(out))
}

async fn progress(
    State(st): State<AppState>,
    headers: HeaderMap,
    Path(id): Path<String>,
) -> Result<impl IntoResponse, ApiError> {
    st.instructor(&headers)?;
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
    let items: Vec<Value> = rows
        .into_iter()
        .rev()
        .map(|(row, summary)| {
            let metric = |n: &str| summary.as_ref().and_then(|s| s["metrics"][n].as_f64());
            let infractions: f64 = INFRACTIONS[..5].iter().filter_map(|n| metric(n)).sum();
            json!({
                "session": row.id,
                "started_ms": row.started_ms,
                "status": row.status,
                "score": row.score,
                "expert": row.expert,
                "time": metric("Exercise Time"),
                "goals": metric("Exercise Number of goals met"),
                "infractions": infractions,
                "engine": crate::score::ranges::PAPER_EXPERT_RANGES.iter().map(|(n, _)| ((*n).to_string(), json!(metric(n)))).collect::<serde_json::Map<_, _>>(),
            })
        })
        .collect();
    Ok(Json(json!({ "trainee": id, "sessions": items })))
}
