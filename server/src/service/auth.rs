//! The bearer token, checked in one place: by the `/v1` layer on every write
//! and by the web pages on their forms (`crate::web`), which may carry it in
//! a field instead of the header.

use super::error::ApiError;
use super::AppState;
use axum::extract::{Request, State};
use axum::http::{header, HeaderMap, Method};
use axum::middleware::Next;
use axum::response::{IntoResponse, Response};

/// With a token configured, writes need `Authorization: Bearer <token>`; reads stay open.
pub(crate) async fn auth(State(state): State<AppState>, req: Request, next: Next) -> Response {
    if let Some(token) = &state.config.token {
        let read = matches!(*req.method(), Method::GET | Method::HEAD | Method::OPTIONS);
        if !read && !accepts(token, bearer_of(req.headers())) {
            return ApiError::Unauthorized.into_response();
        }
    }
    next.run(req).await
}

/// The token of a request's `Authorization: Bearer <token>` header.
pub fn bearer_of(headers: &HeaderMap) -> Option<&str> {
    headers
        .get(header::AUTHORIZATION)
        .and_then(|v| v.to_str().ok())
        .and_then(bearer)
}

/// The token of an `Authorization: Bearer <token>` header value; the scheme
/// name is case-insensitive (RFC 9110 §11.1), spaces around the token are ignored.
pub fn bearer(v: &str) -> Option<&str> {
    let (scheme, token) = v.trim_start().split_once(' ')?;
    scheme.eq_ignore_ascii_case("bearer").then(|| token.trim())
}

/// Whether `given` is the `expected` token (compared in constant time).
pub fn accepts(expected: &str, given: Option<&str>) -> bool {
    given.is_some_and(|g| constant_time_eq(g.as_bytes(), expected.as_bytes()))
}

fn constant_time_eq(a: &[u8], b: &[u8]) -> bool {
    a.len() == b.len() && a.iter().zip(b).fold(0u8, |acc, (x, y)| acc | (x ^ y)) == 0
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_scheme_is_case_insensitive_and_the_token_trimmed() {
        assert_eq!(bearer("Bearer abc"), Some("abc"));
        assert_eq!(bearer("bearer abc"), Some("abc"));
        assert_eq!(bearer("BEARER  abc "), Some("abc"));
        assert_eq!(bearer("Basic abc"), None);
        assert_eq!(bearer("Bearer"), None);
        assert!(accepts("abc", Some("abc")));
        assert!(!accepts("abc", Some("abd")));
        assert!(!accepts("abc", Some("ab")));
        assert!(!accepts("abc", None));
    }
}
