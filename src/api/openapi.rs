//! The OpenAPI document, derived from the handlers' `#[utoipa::path]`
//! attributes and the types of [`super::types`]: `api::routes`
//! registers every documented route and its operation together, so the
//! document cannot miss one. Served at `/api/openapi.json`.

use std::sync::OnceLock;

use axum::Json;
use utoipa::openapi::security::{HttpAuthScheme, HttpBuilder, SecurityScheme};
use utoipa::{Modify, OpenApi};

use super::error::{ErrorBody, ErrorCode};

/// The document's frame: title, the `bearer` scheme, tags, and the error
/// schemas the shared refusals refer to.
#[derive(OpenApi)]
#[openapi(
    info(
        title = "excaval instructor API",
        description = "Reports, enrolment and scoring for instructors (bearer token); \
                       a session's token reads that session's report and CSV."
    ),
    modifiers(&BearerScheme),
    components(schemas(ErrorBody, ErrorCode)),
    tags(
        (name = "trainees", description = "Enrolment, credentials, progress"),
        (name = "sessions", description = "Stored sessions and their reports"),
        (name = "scoring", description = "The learned scorer on uploaded files"),
        (name = "service", description = "Health, metrics, the live WebSocket, this document")
    )
)]
pub(super) struct ApiDoc;

/// Adds the `bearer` security scheme (HTTP, scheme `bearer`).
struct BearerScheme;

impl Modify for BearerScheme {
    fn modify(&self, openapi: &mut utoipa::openapi::OpenApi) {
        openapi
            .components
            .get_or_insert_with(Default::default)
            .add_security_scheme(
                "bearer",
                SecurityScheme::Http(HttpBuilder::new().scheme(HttpAuthScheme::Bearer).build()),
            );
    }
}

/// This document.
#[utoipa::path(get, path = "/api/openapi.json", tag = "service",
    responses((status = 200, description = "The OpenAPI document", content_type = "application/json")))]
pub(super) async fn document() -> Json<&'static utoipa::openapi::OpenApi> {
    static DOC: OnceLock<utoipa::openapi::OpenApi> = OnceLock::new();
    Json(DOC.get_or_init(super::openapi))
}
