//! The browser-facing side of the app: security headers on every response
//! and the few library files the pages load.
//!
//! The Content-Security-Policy allows scripts from this origin only, plus
//! the one inline script the HUD has (its import map, allowed by hash):
//! even if server data reached a page as markup, it could not run.

use axum::extract::{Path, Request, State};
use axum::http::{header, HeaderValue, StatusCode};
use axum::middleware::Next;
use axum::response::{IntoResponse, Response};
use tower::ServiceExt;
use tower_http::services::ServeFile;

use super::AppState;

/// SHA-256 (base64) of the import map inline in `static/index.html`; a
/// test recomputes it from the file, so an edit there cannot silently
/// break the page.
pub const IMPORT_MAP_SHA256: &str = "LISC2v1R94i6G5TO2ZfX7kL9O6LzktVbLzzZapzId28=";

/// The Content-Security-Policy of every response.
pub fn content_security_policy() -> String {
    format!(
        "default-src 'self'; script-src 'self' 'sha256-{IMPORT_MAP_SHA256}'; \
         style-src 'self'; img-src 'self' data: blob:; connect-src 'self'; \
         object-src 'none'; base-uri 'none'; form-action 'self'; frame-ancestors 'none'"
    )
}

/// The files of `node_modules/` the pages import, and nothing else of it
/// (the folder also holds the browser test's driver).
pub const VENDOR_FILES: [&str; 3] = [
    "three/build/three.module.js",
    "three/build/three.core.js",
    "three/examples/jsm/controls/OrbitControls.js",
];

/// `GET /vendor/{*path}`: one of [`VENDOR_FILES`], else 404.
pub(super) async fn vendor(
    State(state): State<AppState>,
    Path(path): Path<String>,
    request: Request,
) -> Response {
    if !VENDOR_FILES.contains(&path.as_str()) {
        return StatusCode::NOT_FOUND.into_response();
    }
    match ServeFile::new(state.vendor_dir.join(&path))
        .oneshot(request)
        .await
    {
        Ok(r) => r.into_response(),
        Err(never) => match never {},
    }
}

/// Middleware: the security headers on every response.
pub(super) async fn security_headers(request: Request, next: Next) -> Response {
    let mut response = next.run(request).await;
    let h = response.headers_mut();
    if let Ok(csp) = HeaderValue::from_str(&content_security_policy()) {
        h.insert(header::CONTENT_SECURITY_POLICY, csp);
    }
    h.insert(
        header::X_CONTENT_TYPE_OPTIONS,
        HeaderValue::from_static("nosniff"),
    );
    h.insert(header::X_FRAME_OPTIONS, HeaderValue::from_static("DENY"));
    h.insert(
        header::REFERRER_POLICY,
        HeaderValue::from_static("no-referrer"),
    );
    response
}

#[cfg(test)]
mod tests {
    use super::*;
    use sha2::{Digest, Sha256};

    fn base64(bytes: &[u8]) -> String {
        const A: &[u8; 64] = b"ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
        let mut out = String::new();
        for chunk in bytes.chunks(3) {
            let b = [
                chunk[0],
                *chunk.get(1).unwrap_or(&0),
                *chunk.get(2).unwrap_or(&0),
            ];
            let n = (u32::from(b[0]) << 16) | (u32::from(b[1]) << 8) | u32::from(b[2]);
            for k in 0..4 {
                if k <= chunk.len() {
                    out.push(char::from(A[((n >> (18 - 6 * k)) & 63) as usize]));
                } else {
                    out.push('=');
                }
            }
        }
        out
    }

    #[test]
    fn the_csp_hash_is_the_hud_import_map() {
        let html = include_str!("../../static/index.html");
        let open = "<script type=\"importmap\">";
        let start = html.find(open).expect("an import map") + open.len();
        let len = html[start..].find("</script>").expect("closed");
        let digest = Sha256::digest(&html.as_bytes()[start..start + len]);
        assert_eq!(base64(&digest), IMPORT_MAP_SHA256);
        // No other inline script in either page.
        for page in [html, include_str!("../../static/instructor.html")] {
            let scripts = page.matches("<script").count();
            let external = page.matches("<script type=\"module\" src=").count();
            let maps = page.matches(open).count();
            assert_eq!(
                scripts,
                external + maps,
                "only external scripts and the map"
            );
        }
    }

    #[test]
    fn the_import_map_names_only_vendor_files() {
        let html = include_str!("../../static/index.html");
        assert!(html.contains("\"three\": \"/vendor/three/build/three.module.js\""));
        assert!(VENDOR_FILES.contains(&"three/build/three.module.js"));
    }
}
