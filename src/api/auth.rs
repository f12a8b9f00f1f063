//! Who a request is. Every REST handler starts with one of two extractors:
//! [`Instructor`] (the instructor token) or [`SessionAccess`] (the
//! instructor, or the holder of the token of the session in the path).
//! Tokens are compared in constant time ([`crate::identity::same_secret`]).

use axum::extract::{FromRequestParts, Path};
use axum::http::request::Parts;
use axum::http::{header, HeaderMap};

use super::{ApiError, AppState};
use crate::identity::same_secret as same;

/// The token of an `Authorization: Bearer <token>` header; the scheme is
/// case-insensitive (RFC 7235 §2.1).
fn bearer(headers: &HeaderMap) -> Result<&str, ApiError> {
    let value = headers
        .get(header::AUTHORIZATION)
        .ok_or(ApiError::Unauthorized)?;
    let text = value.to_str().map_err(|_| ApiError::Unauthorized)?;
    let (scheme, token) = text
        .trim_start()
        .split_once(' ')
        .ok_or(ApiError::Unauthorized)?;
    if !scheme.eq_ignore_ascii_case("bearer") {
        return Err(ApiError::Unauthorized);
    }
    let token = token.trim();
    if token.is_empty() {
        return Err(ApiError::Unauthorized);
    }
    Ok(token)
}

/// The request carries the instructor token. Extracting it is the check:
/// no bearer token is 401, another token 403.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Instructor;

impl FromRequestParts<AppState> for Instructor {
    type Rejection = ApiError;

    async fn from_request_parts(parts: &mut Parts, state: &AppState) -> Result<Self, ApiError> {
        let token = bearer(&parts.headers)?;
        if same(token, &state.instructor_token) {
            Ok(Self)
        } else {
            Err(ApiError::Forbidden)
        }
    }
}

/// Who may read a session.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Caller {
    /// An instructor: every session.
    Instructor,
    /// A trainee's HUD holding this session's token.
    SessionHolder,
}

/// Read access to the session whose id is the path's one parameter: the
/// instructor, or the holder of that session's token. The path is decoded
/// first (axum's answer if it does not), then the token checked: none is
/// 401, another (or the token of another session) 403.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct SessionAccess {
    /// The session, from the path.
    pub session_id: String,
    /// Who asks.
    pub caller: Caller,
}

impl FromRequestParts<AppState> for SessionAccess {
    type Rejection = ApiError;

    async fn from_request_parts(parts: &mut Parts, state: &AppState) -> Result<Self, ApiError> {
        let Path(session_id) = Path::<String>::from_request_parts(parts, state).await?;
        let token = bearer(&parts.headers)?.to_string();
        if same(&token, &state.instructor_token) {
            return Ok(Self {
                session_id,
                caller: Caller::Instructor,
            });
        }
        let storage = state.storage.clone();
        let id = session_id.clone();
        let stored = tokio::task::spawn_blocking(move || storage.session_token(&id)).await??;
        match stored {
            Some(t) if same(&t, &token) => Ok(Self {
                session_id,
                caller: Caller::SessionHolder,
            }),
            _ => Err(ApiError::Forbidden),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn with(value: &[u8]) -> HeaderMap {
        let mut h = HeaderMap::new();
        let v = header::HeaderValue::from_bytes(value).expect("a header value");
        h.insert(header::AUTHORIZATION, v);
        h
    }

    #[test]
    fn the_bearer_token_is_read_in_any_case_of_the_scheme_and_nothing_else_passes() {
        for (value, token) in [
            (&b"Bearer abc"[..], "abc"),
            (b"bEaReR abc", "abc"),
            (b"  Bearer   abc  ", "abc"),
        ] {
            assert_eq!(bearer(&with(value)).ok(), Some(token));
        }
        for bad in [
            &b"Basic abc"[..],
            b"Bearerabc",
            b"Bearer ",
            b"Bearer    ",
            b"abc",
            b"Bearer \xff",
        ] {
            assert!(
                matches!(bearer(&with(bad)), Err(ApiError::Unauthorized)),
                "{bad:?}"
            );
        }
        assert!(matches!(
            bearer(&HeaderMap::new()),
            Err(ApiError::Unauthorized)
        ));
    }
}
