//! Instructor REST for enrolment: `POST /api/trainees` enrols a trainee and
//! returns their credential (shown once); `POST
//! /api/trainees/{id}/credential` issues a new one (the old one stops
//! working).

use axum::extract::{Path, State};
use axum::http::{HeaderMap, StatusCode};
use axum::response::IntoResponse;
use axum::routing::post;
use axum::{Json, Router};
use serde::Deserialize;

use super::{ApiError, AppState};
use crate::storage::{now_ms, StorageError};

pub(super) fn routes() -> Router<AppState> {
    Router::new()
        .route("/api/trainees", post(enrol))
        .route("/api/trainees/{id}/credential", post(reissue))
}

/// The body of `POST /api/trainees`.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct EnrolRequest {
    /// Trainee id (the id rule of [`crate::identity::check_id`]).
    id: String,
    /// Display name, 1–128 characters.
    name: String,
}

async fn enrol(
    State(st): State<AppState>,
    headers: HeaderMap,
    body: String,
) -> Result<impl IntoResponse, ApiError> {
    st.instructor(&headers)?;
    // JSON whatever the content type says (curl users forget it).
    let req: EnrolRequest = serde_json::from_str(&body)
        .map_err(|e| ApiError::BadRequest(format!("expected {{\"id\", \"name\"}}: {e}")))?;
    crate::identity::check_id("trainee id", &req.id)
        .map_err(|e| ApiError::BadRequest(e.to_string()))?;
    let name = req.name.trim().to_string();
    if name.is_empty() || name.chars().count() > 128 || name.chars().any(char::is_control) {
        return Err(ApiError::BadRequest(
            "name must be 1–128 printable characters".into(),
        ));
    }
    let storage = st.storage.clone();
    let done = tokio::task::spawn_blocking(move || storage.enrol(&req.id, &name, now_ms())).await?;
    match done {
        Ok(e) => Ok((StatusCode::CREATED, Json(e))),
        Err(StorageError::AlreadyEnrolled { id }) => Err(ApiError::Conflict(format!(
            "trainee {id} is already enrolled; issue a new credential instead"
        ))),
        Err(e) => Err(e.into()),
    }
}

async fn reissue(
    State(st): State<AppState>,
    headers: HeaderMap,
    Path(id): Path<String>,
) -> Result<impl IntoResponse, ApiError> {
    st.instructor(&headers)?;
    let storage = st.storage.clone();
    let done =
        tokio::task::spawn_blocking(move || storage.reissue_credential(&id, now_ms())).await??;
    done.map(Json).ok_or(ApiError::NotFound)
}
