//! Errors of the REST API: [`ApiError`], its status, and the body every one
//! of them carries ([`ErrorBody`]).

use std::collections::BTreeMap;

use axum::extract::rejection::PathRejection;
use axum::http::{header, StatusCode};
use axum::response::{IntoResponse, Response};
use axum::Json;
use serde::{Deserialize, Serialize};
use utoipa::openapi::{ContentBuilder, Ref, RefOr, ResponseBuilder};
use utoipa::ToSchema;

use crate::storage::StorageError;

/// Errors of the REST API, each with its status; no internal detail leaks.
#[derive(Debug, thiserror::Error)]
pub enum ApiError {
    /// No or malformed bearer token.
    #[error("missing or invalid bearer token")]
    Unauthorized,
    /// A valid token that does not grant this.
    #[error("this token does not grant access to this resource")]
    Forbidden,
    /// No such thing.
    #[error("not found")]
    NotFound,
    /// The request is wrong.
    #[error("bad request: {0}")]
    BadRequest(String),
    /// The request conflicts with what is stored.
    #[error("conflict: {0}")]
    Conflict(String),
    /// The server runs without the learned scorer.
    #[error("the learned scorer is not loaded (the server runs rubric-only)")]
    NoScorer,
    /// The path did not decode (axum's own answer, as a plain `Path`
    /// extractor gives it).
    #[error(transparent)]
    Path(#[from] PathRejection),
    /// The learned scorer failed; logged, not shown.
    #[error("internal error")]
    Score(#[from] crate::score::ScoreError),
    /// Storage failed; logged, not shown.
    #[error("internal error")]
    Storage(#[from] StorageError),
    /// A blocking task failed; logged, not shown.
    #[error("internal error")]
    Join(#[from] tokio::task::JoinError),
}

/// The kind of an error: the `error` field of [`ErrorBody`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, ToSchema)]
#[serde(rename_all = "snake_case")]
pub enum ErrorCode {
    /// 401: no or a malformed bearer token.
    Unauthorized,
    /// 403: a token that does not grant this.
    Forbidden,
    /// 404: no such thing.
    NotFound,
    /// 400: the request is wrong.
    BadRequest,
    /// 409: the request conflicts with what is stored.
    Conflict,
    /// 503: the server runs rubric-only.
    NoScorer,
    /// 500: something failed inside (logged, not shown).
    Internal,
}

/// The body of every error the REST API answers itself.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, ToSchema)]
pub struct ErrorBody {
    /// What kind of error.
    pub error: ErrorCode,
    /// What went wrong, for people.
    pub message: String,
}

impl ApiError {
    /// The status and code of this error; logs the internal ones.
    fn status(&self) -> (StatusCode, ErrorCode) {
        match self {
            ApiError::Unauthorized => (StatusCode::UNAUTHORIZED, ErrorCode::Unauthorized),
            ApiError::Forbidden => (StatusCode::FORBIDDEN, ErrorCode::Forbidden),
            ApiError::NotFound => (StatusCode::NOT_FOUND, ErrorCode::NotFound),
            ApiError::BadRequest(_) => (StatusCode::BAD_REQUEST, ErrorCode::BadRequest),
            ApiError::Conflict(_) => (StatusCode::CONFLICT, ErrorCode::Conflict),
            ApiError::NoScorer => (StatusCode::SERVICE_UNAVAILABLE, ErrorCode::NoScorer),
            // Answered by the rejection itself (see `into_response`).
            ApiError::Path(r) => (r.status(), ErrorCode::BadRequest),
            ApiError::Score(e) => {
                tracing::error!(error = %e, "scorer error");
                (StatusCode::INTERNAL_SERVER_ERROR, ErrorCode::Internal)
            }
            ApiError::Storage(e) => {
                tracing::error!(error = %e, "storage error");
                (StatusCode::INTERNAL_SERVER_ERROR, ErrorCode::Internal)
            }
            ApiError::Join(e) => {
                tracing::error!(error = %e, "task error");
                (StatusCode::INTERNAL_SERVER_ERROR, ErrorCode::Internal)
            }
        }
    }
}

impl IntoResponse for ApiError {
    fn into_response(self) -> Response {
        if let ApiError::Path(rejection) = self {
            return rejection.into_response();
        }
        let (status, error) = self.status();
        let body = ErrorBody {
            error,
            message: self.to_string(),
        };
        let mut resp = (status, Json(body)).into_response();
        if status == StatusCode::UNAUTHORIZED {
            resp.headers_mut().insert(
                header::WWW_AUTHENTICATE,
                header::HeaderValue::from_static("Bearer"),
            );
        }
        resp
    }
}

/// A documented error response: `description`, an [`ErrorBody`].
pub(crate) fn error_response(description: &str) -> RefOr<utoipa::openapi::Response> {
    ResponseBuilder::new()
        .description(description)
        .content(
            "application/json",
            ContentBuilder::new()
                .schema(Some(Ref::from_schema_name("ErrorBody")))
                .build(),
        )
        .into()
}

/// The refusals of every endpoint behind a bearer token, for the OpenAPI
/// document: 401 and 403.
pub(crate) struct Refusals;

impl utoipa::IntoResponses for Refusals {
    fn responses() -> BTreeMap<String, RefOr<utoipa::openapi::Response>> {
        BTreeMap::from([
            (
                "401".to_string(),
                error_response("Missing or invalid bearer token"),
            ),
            (
                "403".to_string(),
                error_response("The token does not grant this"),
            ),
        ])
    }
}
