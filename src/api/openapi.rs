//! The OpenAPI document of the instructor API, served at `/api/openapi.json`.

use axum::Json;
use serde_json::{json, Value};

fn bearer_get(summary: &str, params: Value, content: &str) -> Value {
    json!({
        "get": {
            "summary": summary,
            "security": [{ "bearer": [] }],
            "parameters": params,
            "responses": {
                "200": { "description": "OK", "content": { content: {} } },
                "401": { "description": "Missing or invalid bearer token" },
                "403": { "description": "The token does not grant this" },
                "404": { "description": "Not found" }
            }
        }
    })
}

fn path_id(name: &str) -> Value {
    json!([{ "name": name, "in": "path", "required": true, "schema": { "type": "string" } }])
}

/// The document.
pub(super) async fn document() -> Json<Value> {
    let query = |name: &str, ty: &str| json!({ "name": name, "in": "query", "required": false, "schema": { "type": ty } });
    Json(json!({
        "openapi": "3.0.3",
        "info": { "title": "excaval instructor API", "version": env!("CARGO_PKG_VERSION") },
        "components": { "securitySchemes": { "bearer": { "type": "http", "scheme": "bearer" } } },
        "paths": {
            "/api/trainees": {
                "get": bearer_get("List trainees (id, name, sessions, enrolled)", json!([]), "application/json")["get"],
                "post": {
                    "summary": "Enrol a trainee: {\"id\", \"name\"} → {\"id\", \"name\", \"credential\"} (the credential is shown once; their hello must carry it)",
                    "security": [{ "bearer": [] }],
                    "requestBody": { "required": true, "content": { "application/json": {} } },
                    "responses": {
                        "201": { "description": "Enrolled", "content": { "application/json": {} } },
                        "400": { "description": "The id breaks the id rule, or the body is not {id, name}" },
                        "401": { "description": "Missing or invalid bearer token" },
                        "403": { "description": "The token does not grant this" },
                        "409": { "description": "Already enrolled (issue a new credential instead)" }
                    }
                }
            },
            "/api/trainees/{id}/credential": { "post": {
                "summary": "A new credential for a trainee; the previous one stops working",
                "security": [{ "bearer": [] }],
                "parameters": path_id("id"),
                "responses": {
                    "200": { "description": "OK", "content": { "application/json": {} } },
                    "401": { "description": "Missing or invalid bearer token" },
                    "403": { "description": "The token does not grant this" },
                    "404": { "description": "No such trainee" }
                }
            } },
            "/api/trainees/{id}/progress": bearer_get("A trainee's progress across sessions, oldest first", path_id("id"), "application/json"),
            "/api/sessions": bearer_get("List sessions, newest first", json!([
                query("trainee", "string"), query("status", "string"), query("expert", "boolean"),
                query("from_ms", "integer"), query("to_ms", "integer"), query("limit", "integer")
            ]), "application/json"),
            "/api/sessions/{id}": bearer_get("One session's report (instructor or that session's token)", path_id("id"), "application/json"),
            "/api/sessions/{id}/csv": bearer_get("One session in the Vortex wide CSV layout (instructor or that session's token)", path_id("id"), "text/csv"),
            "/api/score": { "post": {
                "summary": "Score an uploaded file in the Vortex wide layout with the learned scorer: one object per session (session, dynamic, safety, learned, rubric, points)",
                "security": [{ "bearer": [] }],
                "requestBody": { "required": true, "content": { "text/csv": {} } },
                "responses": {
                    "200": { "description": "OK", "content": { "application/json": {} } },
                    "400": { "description": "The file cannot be read (the message names line and column)" },
                    "401": { "description": "Missing or invalid bearer token" },
                    "403": { "description": "The token does not grant this" },
                    "503": { "description": "The server runs rubric-only" }
                }
            } },
            "/healthz": { "get": { "summary": "Liveness", "responses": { "200": { "description": "ok" } } } },
            "/metrics": { "get": { "summary": "Prometheus metrics", "responses": { "200": { "description": "text exposition format" } } } },
            "/ws": { "get": { "summary": "Live session WebSocket (docs/protocol.md)", "responses": { "101": { "description": "Switching protocols" } } } }
        }
    }))
}
