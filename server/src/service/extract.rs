//! Extractors whose rejections come back in our JSON error format: wrong content
//! type → 415, body over the limit → 413, malformed JSON → 400, a document of the
//! wrong shape (unknown field, wrong type, missing field) → 422 with the field path.

use super::error::ApiError;
use axum::body::Bytes;
use axum::extract::rejection::{PathRejection, QueryRejection};
use axum::extract::{FromRequest, FromRequestParts, Request};
use axum::http::request::Parts;
use axum::http::{header, HeaderMap, StatusCode};
use mdle_wire::api::ErrorCode;
use mdle_wire::api::FieldError;
use serde::de::DeserializeOwned;

/// A JSON body parsed with field paths in its errors.
#[derive(Debug)]
pub struct AppJson<T>(pub T);

impl<S: Send + Sync, T: DeserializeOwned> FromRequest<S> for AppJson<T> {
    type Rejection = ApiError;

    async fn from_request(req: Request, state: &S) -> Result<Self, Self::Rejection> {
        let headers = req.headers().clone();
        check_json_content_type(&headers)?;
        let bytes = read_body(req, state).await?;
        parse_json(&bytes).map(AppJson)
    }
}

/// [`AppJson`] that also gives the size of the body in bytes.
#[derive(Debug)]
pub struct SizedJson<T>(pub T, pub usize);

impl<S: Send + Sync, T: DeserializeOwned> FromRequest<S> for SizedJson<T> {
    type Rejection = ApiError;

    async fn from_request(req: Request, state: &S) -> Result<Self, Self::Rejection> {
        let headers = req.headers().clone();
        check_json_content_type(&headers)?;
        let bytes = read_body(req, state).await?;
        parse_json(&bytes).map(|v| SizedJson(v, bytes.len()))
    }
}

/// The raw body, with the limit's rejection in our format (for optional bodies).
#[derive(Debug)]
pub struct RawBody(pub HeaderMap, pub Bytes);

impl<S: Send + Sync> FromRequest<S> for RawBody {
    type Rejection = ApiError;

    async fn from_request(req: Request, state: &S) -> Result<Self, Self::Rejection> {
        let headers = req.headers().clone();
        let bytes = read_body(req, state).await?;
        Ok(RawBody(headers, bytes))
    }
}

impl RawBody {
    /// Parses the body as JSON, `None` when it is empty.
    pub fn json<T: DeserializeOwned>(&self) -> Result<Option<T>, ApiError> {
        if self.1.iter().all(u8::is_ascii_whitespace) {
            return Ok(None);
        }
        check_json_content_type(&self.0)?;
        parse_json(&self.1).map(Some)
    }
}

/// The request body limit in force (`--body-limit`), put in every request's
/// extensions by the router so that a 413 names the configured number.
#[derive(Clone, Copy, Debug)]
pub struct BodyLimit(pub usize);

/// Reads a request's body, with the limit's and the body timeout's
/// rejections in our format (every body extractor goes through here).
pub async fn read_body<S: Send + Sync>(req: Request, state: &S) -> Result<Bytes, ApiError> {
    let limit = req
        .extensions()
        .get::<BodyLimit>()
        .map_or(mdle_wire::limits::BODY_LIMIT, |l| l.0);
    Bytes::from_request(req, state).await.map_err(|r| {
        let text = r.body_text();
        if r.status() == StatusCode::PAYLOAD_TOO_LARGE {
            ApiError::PayloadTooLarge(limit)
        } else if text.contains("within the designated timeout") {
            // tower-http's request-body timeout (see `router`).
            ApiError::BodyTimeout
        } else {
            ApiError::bad_request(ErrorCode::BadBody, text)
        }
    })
}

/// `application/json` or any `application/*+json`, parameters allowed.
pub fn check_json_content_type(headers: &HeaderMap) -> Result<(), ApiError> {
    let ct = headers
        .get(header::CONTENT_TYPE)
        .and_then(|v| v.to_str().ok())
        .unwrap_or("");
    let essence = ct
        .split(';')
        .next()
        .unwrap_or("")
        .trim()
        .to_ascii_lowercase();
    if essence == "application/json"
        || (essence.starts_with("application/") && essence.ends_with("+json"))
    {
        Ok(())
    } else {
        Err(ApiError::UnsupportedMediaType)
    }
}

/// Parses JSON text: syntax errors are 400, shape errors 422 naming the field.
/// Every body of the API is an object: serde would read a struct from an
/// array too (`["m", ...]` by field order), so anything else is a 422 first.
pub fn parse_json<T: DeserializeOwned>(bytes: &[u8]) -> Result<T, ApiError> {
    let text = bytes.trim_ascii_start();
    if !text.is_empty()
        && !text.starts_with(b"{")
        && serde_json::from_slice::<serde::de::IgnoredAny>(bytes).is_ok()
    {
        return Err(ApiError::invalid("", "the body must be a JSON object"));
    }
    let mut de = serde_json::Deserializer::from_slice(bytes);
    let value = serde_path_to_error::deserialize(&mut de);
    if value.is_ok() {
        if let Err(e) = de.end() {
            return Err(ApiError::bad_request(
                ErrorCode::MalformedJson,
                format!("malformed JSON: {e}"),
            ));
        }
    }
    match value {
        Ok(v) => Ok(v),
        Err(e) => {
            let path = e.path().to_string();
            let inner = e.into_inner();
            match inner.classify() {
                serde_json::error::Category::Data => Err(field_error(&path, &inner.to_string())),
                _ => Err(ApiError::bad_request(
                    ErrorCode::MalformedJson,
                    format!("malformed JSON: {inner}"),
                )),
            }
        }
    }
}

/// Turns serde's message into a `{path, message}`, completing the path with what
/// the message names (a nested path written by a custom deserializer, or the
/// missing field).
fn field_error(path: &str, message: &str) -> ApiError {
    let mut path = if path == "." {
        String::new()
    } else {
        path.to_string()
    };
    let mut message = message.to_string();
    // Nested deserializers (BehaviorItem, PartialPlanItem) write "sub.path: message".
    while let Some((head, rest)) = message.split_once(": ") {
        let is_path = !head.is_empty()
            && head
                .chars()
                .all(|c| c.is_ascii_alphanumeric() || matches!(c, '_' | '.' | '[' | ']'))
            && head
                .chars()
                .next()
                .is_some_and(|c| c.is_ascii_alphabetic() || c == '[');
        if !is_path {
            break;
        }
        path = join_path(&path, head);
        message = rest.to_string();
    }
    if let Some(field) = message
        .strip_prefix("missing field `")
        .and_then(|r| r.split('`').next())
    {
        path = join_path(&path, field);
    } else if let Some(field) = message
        .strip_prefix("unknown field `")
        .and_then(|r| r.split('`').next())
    {
        if !(path == field || path.ends_with(&format!(".{field}"))) {
            path = join_path(&path, field);
        }
    }
    ApiError::Invalid {
        message: if path.is_empty() {
            message.clone()
        } else {
            format!("{path}: {message}")
        },
        details: vec![FieldError { path, message }],
    }
}

fn join_path(base: &str, tail: &str) -> String {
    if base.is_empty() {
        tail.to_string()
    } else if tail.starts_with('[') {
        format!("{base}{tail}")
    } else {
        format!("{base}.{tail}")
    }
}

/// A query string; a bad one is a 400.
#[derive(Debug)]
pub struct AppQuery<T>(pub T);

impl<S: Send + Sync, T: DeserializeOwned> FromRequestParts<S> for AppQuery<T> {
    type Rejection = ApiError;

    async fn from_request_parts(parts: &mut Parts, state: &S) -> Result<Self, Self::Rejection> {
        axum::extract::Query::<T>::from_request_parts(parts, state)
            .await
            .map(|q| AppQuery(q.0))
            .map_err(|e: QueryRejection| {
                ApiError::bad_request(ErrorCode::InvalidQuery, e.body_text())
            })
    }
}

/// A path parameter; a bad one (e.g. an id that is not an integer) is a 400.
#[derive(Debug)]
pub struct AppPath<T>(pub T);

impl<S: Send + Sync, T: DeserializeOwned + Send> FromRequestParts<S> for AppPath<T> {
    type Rejection = ApiError;

    async fn from_request_parts(parts: &mut Parts, state: &S) -> Result<Self, Self::Rejection> {
        axum::extract::Path::<T>::from_request_parts(parts, state)
            .await
            .map(|p| AppPath(p.0))
            .map_err(|e: PathRejection| {
                ApiError::bad_request(ErrorCode::InvalidPath, e.body_text())
            })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use mdle_wire::doc::MissionDoc;

    fn details(e: ApiError) -> (StatusCode, Vec<FieldError>) {
        let s = e.status();
        match e {
            ApiError::Invalid { details, .. } => (s, details),
            _ => (s, vec![]),
        }
    }

    #[test]
    fn syntax_errors_are_400() {
        let e = parse_json::<MissionDoc>(b"{\"name\": ").unwrap_err();
        assert_eq!(e.status(), StatusCode::BAD_REQUEST);
        let e = parse_json::<MissionDoc>(br#"{"name" "m"}"#).unwrap_err();
        assert_eq!(e.status(), StatusCode::BAD_REQUEST);
    }

    #[test]
    fn nested_unknown_field_names_the_full_path() {
        let doc = br#"{"name":"m","robot":{"model":"unicycle"},"start":[0,0,0],
            "plan":[{"name":"p","behaviors":[{"atom":"forward","alpah":[1,0]}]}]}"#;
        let (status, d) = details(parse_json::<MissionDoc>(doc).unwrap_err());
        assert_eq!(status, StatusCode::UNPROCESSABLE_ENTITY);
        assert_eq!(d[0].path, "plan[0].behaviors[0].alpah", "{d:?}");
    }

    #[test]
    fn missing_field_is_in_the_path() {
        let (status, d) =
            details(parse_json::<MissionDoc>(br#"{"name":"m","start":[0]}"#).unwrap_err());
        assert_eq!(status, StatusCode::UNPROCESSABLE_ENTITY);
        assert_eq!(d[0].path, "robot");
    }
}
