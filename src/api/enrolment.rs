//! Instructor REST for enrolment: `POST /api/trainees` enrols a trainee and
//! returns their credential (shown once); `POST
//! /api/trainees/{id}/credential` issues a new one (the old one stops
//! working).

use axum::extract::{Path, State};
use axum::http::StatusCode;
use axum::Json;
use utoipa_axum::router::OpenApiRouter;
use utoipa_axum::routes;

use super::error::{ErrorBody, Refusals};
use super::types::EnrolRequest;
use super::{ApiError, AppState, Instructor};
use crate::storage::{now_ms, Enrolment, StorageError};

pub(super) fn routes() -> OpenApiRouter<AppState> {
    OpenApiRouter::new()
        .routes(routes!(enrol))
        .routes(routes!(reissue))
}

/// Enrol a trainee.
///
/// Their credential is in the answer, shown once; their `hello` must carry
/// it. The body is read as JSON whatever its content type says.
#[utoipa::path(post, path = "/api/trainees", tag = "trainees",
    security(("bearer" = [])),
    request_body = EnrolRequest,
    responses(
        (status = 201, description = "Enrolled", body = Enrolment),
        (status = 400, description = "The id breaks the id rule, the name is not 1–128 printable characters, or the body is not {id, name}", body = ErrorBody),
        (status = 409, description = "Already enrolled (issue a new credential instead)", body = ErrorBody),
        Refusals))]
async fn enrol(
    _: Instructor,
    State(st): State<AppState>,
    body: String,
) -> Result<(StatusCode, Json<Enrolment>), ApiError> {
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

/// A new credential for a trainee; the previous one stops working.
#[utoipa::path(post, path = "/api/trainees/{id}/credential", tag = "trainees",
    security(("bearer" = [])),
    params(("id" = String, Path, description = "Trainee id")),
    responses(
        (status = 200, description = "The new credential (shown once)", body = Enrolment),
        (status = 404, description = "No such trainee", body = ErrorBody),
        Refusals))]
async fn reissue(
    // The path is read before the token, as it always was.
    Path(id): Path<String>,
    _: Instructor,
    State(st): State<AppState>,
) -> Result<Json<Enrolment>, ApiError> {
    let storage = st.storage.clone();
    let done =
        tokio::task::spawn_blocking(move || storage.reissue_credential(&id, now_ms())).await??;
    done.map(Json).ok_or(ApiError::NotFound)
}
