//! The paper's notation over HTTP (docs/notation.md): documents submitted as
//! `Content-Type: text/x-mdle` and bank entries read with `Accept: text/x-mdle`.
//! A text document is parsed into the same wire types as JSON and then goes
//! through the same validation, so its errors name the same field paths.

use super::error::ApiError;
use super::extract::{check_json_content_type, parse_json};
use axum::extract::{FromRequest, Request};
use axum::http::{header, HeaderMap, HeaderValue};
use axum::response::{IntoResponse, Response};
use mdle_wire::api::ErrorCode;
use mdle_wire::doc::{AlphabetDoc, MissionDoc};
use mdle_wire::notation::{self, NotationError, MEDIA_TYPE};
use serde::de::DeserializeOwned;

/// A document type that has a text form.
pub trait FromNotation: Sized {
    /// Parses the notation.
    fn from_notation(text: &str) -> Result<Self, NotationError>;
}

impl FromNotation for MissionDoc {
    fn from_notation(text: &str) -> Result<Self, NotationError> {
        notation::parse_mission(text)
    }
}

impl FromNotation for AlphabetDoc {
    fn from_notation(text: &str) -> Result<Self, NotationError> {
        notation::parse_alphabet(text)
    }
}

fn essence(headers: &HeaderMap, name: header::HeaderName) -> Vec<String> {
    headers
        .get_all(name)
        .iter()
        .filter_map(|v| v.to_str().ok())
        .flat_map(|v| v.split(','))
        .map(|v| {
            v.split(';')
                .next()
                .unwrap_or("")
                .trim()
                .to_ascii_lowercase()
        })
        .collect()
}

/// Whether the body is in the notation (`Content-Type: text/x-mdle`).
fn is_notation(headers: &HeaderMap) -> bool {
    essence(headers, header::CONTENT_TYPE)
        .first()
        .is_some_and(|c| c == MEDIA_TYPE)
}

/// Whether the client asks for the notation (`Accept: text/x-mdle`).
pub fn wants_notation(headers: &HeaderMap) -> bool {
    essence(headers, header::ACCEPT)
        .iter()
        .any(|c| c == MEDIA_TYPE)
}

/// A syntax error of the notation: 400 with line, column and what was
/// expected; a missing required section: 422 naming the field, as for JSON.
pub fn notation_error(e: NotationError) -> ApiError {
    match &e.path {
        Some(path) => ApiError::invalid(path.clone(), format!("missing ({e})")),
        None => ApiError::bad_request(
            ErrorCode::MalformedMdle,
            format!("malformed MDLe text: {e}"),
        ),
    }
}

/// A document body in JSON or in the notation, with its size in bytes.
#[derive(Debug)]
pub struct SizedDoc<T>(pub T, pub usize);

impl<S: Send + Sync, T: DeserializeOwned + FromNotation> FromRequest<S> for SizedDoc<T> {
    type Rejection = ApiError;

    async fn from_request(req: Request, state: &S) -> Result<Self, Self::Rejection> {
        let headers = req.headers().clone();
        let text = is_notation(&headers);
        if !text {
            check_json_content_type(&headers)?;
        }
        let bytes = super::extract::read_body(req, state).await?;
        let size = bytes.len();
        if text {
            let s = std::str::from_utf8(&bytes).map_err(|e| {
                ApiError::bad_request(ErrorCode::MalformedMdle, format!("not UTF-8: {e}"))
            })?;
            T::from_notation(s)
                .map(|d| SizedDoc(d, size))
                .map_err(notation_error)
        } else {
            parse_json(&bytes).map(|d| SizedDoc(d, size))
        }
    }
}

/// A bank entry's program in the notation, headed by comments saying what it is.
pub fn bank_entry_text(entry: &mdle_wire::api::BankEntry) -> Response {
    let mut out = format!(
        "# bank entry {}: {} {}, model {}\n# T = {}, |π| = {}, τ = {}, Θ = {}; seen {} times\n",
        entry.id,
        entry.kind.as_str(),
        entry.name,
        entry.core.model,
        notation::number(entry.core.performance.duration),
        entry.core.performance.length,
        notation::number(entry.core.performance.tau),
        notation::number(entry.core.performance.theta),
        entry.times_seen
    );
    out.push_str(&notation::bank_body(&entry.core.body));
    let ct = HeaderValue::from_static("text/x-mdle; charset=utf-8");
    ([(header::CONTENT_TYPE, ct)], out).into_response()
}
