//! The error type of every handler, answered as `{"error": {"code", "message", "details"}}`.
//!
//! Each variant documents its status code. Details of 5xx errors are logged and
//! never sent.

use crate::engine::document::ValidationErrors;
use crate::store::StoreError;
use axum::http::{header, HeaderValue, StatusCode};
use axum::response::{IntoResponse, Response};
use axum::Json;
use mdle_wire::api::{ErrorBody, ErrorCode, ErrorDetail, FieldError};

/// What a handler can answer instead of a success.
#[derive(Debug, thiserror::Error)]
pub enum ApiError {
    /// 400: malformed JSON, a bad query string, path or header.
    #[error("{message}")]
    BadRequest {
        /// Machine-readable code.
        code: ErrorCode,
        /// For a human.
        message: String,
    },
    /// 401: a write without the right bearer token.
    #[error("missing or wrong bearer token")]
    Unauthorized,
    /// 404: no such resource.
    #[error("{0}")]
    NotFound(String),
    /// 404: no such route.
    #[error("{0}")]
    NoRoute(String),
    /// 405: the route exists, not with this method.
    #[error("method not allowed")]
    MethodNotAllowed,
    /// 409: the resource is not in a state that allows the request.
    #[error("{message}")]
    Conflict {
        /// Machine-readable code.
        code: ErrorCode,
        /// For a human.
        message: String,
    },
    /// 410: the resource was deleted.
    #[error("{0}")]
    Gone(String),
    /// 413: the request body is larger than the limit.
    #[error("request body larger than {0} bytes")]
    PayloadTooLarge(usize),
    /// 415: the body is not `application/json`.
    #[error("expected a body with content type application/json")]
    UnsupportedMediaType,
    /// 422: a document that parses but is invalid; `details` lists `{path, message}`.
    #[error("{message}")]
    Invalid {
        /// Summary.
        message: String,
        /// Every problem, with the field path.
        details: Vec<FieldError>,
    },
    /// 503 with `Retry-After`: the mission queue is full, the server is overloaded
    /// or shutting down, or the request took too long.
    #[error("{message}")]
    Unavailable {
        /// Machine-readable code (`queue_full`, `overloaded`, `timeout`, `shutting_down`).
        code: ErrorCode,
        /// For a human.
        message: String,
        /// Seconds to wait before retrying.
        retry_after: u32,
    },
    /// 408: the request body did not arrive within the body timeout.
    #[error("the request body did not arrive within the body timeout")]
    BodyTimeout,
    /// 507 with `Retry-After`: the disk holding the database is full; nothing
    /// was stored. Reads keep working.
    #[error("the database's disk is full; nothing was stored, retry later")]
    StorageFull,
    /// 500: a bug or a failing database; logged, never detailed to the client.
    #[error("internal error: {0}")]
    Internal(String),
    /// 401: a bearer that is missing, malformed, unknown or revoked (the
    /// message says which, never the secret).
    #[error("{0}")]
    Unauthenticated(String),
    /// 403: a valid key without the scope the request needs, or another key's mission.
    #[error("{0}")]
    Forbidden(String),
    /// 429 with `Retry-After`: the key already holds its share of the mission queue.
    #[error("{message}")]
    KeyQueueFull {
        /// For a human.
        message: String,
        /// Seconds to wait before retrying.
        retry_after: u32,
    },
}

impl ApiError {
    /// A 422 about one field.
    pub fn invalid(path: impl Into<String>, message: impl Into<String>) -> ApiError {
        let path = path.into();
        let message = message.into();
        ApiError::Invalid {
            message: if path.is_empty() {
                message.clone()
            } else {
                format!("{path}: {message}")
            },
            details: vec![FieldError { path, message }],
        }
    }

    /// A 422 listing several problems.
    pub fn invalid_all(details: Vec<FieldError>) -> ApiError {
        let message = details
            .iter()
            .map(|d| {
                if d.path.is_empty() {
                    d.message.clone()
                } else {
                    format!("{}: {}", d.path, d.message)
                }
            })
            .collect::<Vec<_>>()
            .join("; ");
        ApiError::Invalid { message, details }
    }

    /// A 400.
    pub fn bad_request(code: ErrorCode, message: impl Into<String>) -> ApiError {
        ApiError::BadRequest {
            code,
            message: message.into(),
        }
    }

    /// The status code of the variant.
    pub fn status(&self) -> StatusCode {
        match self {
            ApiError::BadRequest { .. } => StatusCode::BAD_REQUEST,
            ApiError::Unauthorized => StatusCode::UNAUTHORIZED,
            ApiError::NotFound(_) | ApiError::NoRoute(_) => StatusCode::NOT_FOUND,
            ApiError::MethodNotAllowed => StatusCode::METHOD_NOT_ALLOWED,
            ApiError::Conflict { .. } => StatusCode::CONFLICT,
            ApiError::Gone(_) => StatusCode::GONE,
            ApiError::PayloadTooLarge(_) => StatusCode::PAYLOAD_TOO_LARGE,
            ApiError::UnsupportedMediaType => StatusCode::UNSUPPORTED_MEDIA_TYPE,
            ApiError::Invalid { .. } => StatusCode::UNPROCESSABLE_ENTITY,
            ApiError::Unavailable { .. } => StatusCode::SERVICE_UNAVAILABLE,
            ApiError::BodyTimeout => StatusCode::REQUEST_TIMEOUT,
            ApiError::StorageFull => StatusCode::INSUFFICIENT_STORAGE,
            ApiError::Internal(_) => StatusCode::INTERNAL_SERVER_ERROR,
            ApiError::Unauthenticated(_) => StatusCode::UNAUTHORIZED,
            ApiError::Forbidden(_) => StatusCode::FORBIDDEN,
            ApiError::KeyQueueFull { .. } => StatusCode::TOO_MANY_REQUESTS,
        }
    }

    /// The `code` the variant answers.
    pub fn code(&self) -> ErrorCode {
        match self {
            ApiError::BadRequest { code, .. }
            | ApiError::Conflict { code, .. }
            | ApiError::Unavailable { code, .. } => *code,
            ApiError::Unauthorized => ErrorCode::Unauthorized,
            ApiError::NotFound(_) => ErrorCode::NotFound,
            ApiError::NoRoute(_) => ErrorCode::NoRoute,
            ApiError::MethodNotAllowed => ErrorCode::MethodNotAllowed,
            ApiError::Gone(_) => ErrorCode::Gone,
            ApiError::PayloadTooLarge(_) => ErrorCode::PayloadTooLarge,
            ApiError::UnsupportedMediaType => ErrorCode::UnsupportedMediaType,
            ApiError::Invalid { .. } => ErrorCode::InvalidDocument,
            ApiError::BodyTimeout => ErrorCode::BodyTimeout,
            ApiError::StorageFull => ErrorCode::StorageFull,
            ApiError::Internal(_) => ErrorCode::Internal,
            ApiError::Unauthenticated(_) => ErrorCode::Unauthorized,
            ApiError::Forbidden(_) => ErrorCode::Forbidden,
            ApiError::KeyQueueFull { .. } => ErrorCode::KeyQueueFull,
        }
    }
}

impl From<StoreError> for ApiError {
    fn from(e: StoreError) -> Self {
        match e {
            StoreError::NotFound(what) => ApiError::NotFound(format!("{what} not found")),
            StoreError::Conflict(m) => ApiError::Conflict {
                code: ErrorCode::Conflict,
                message: m,
            },
            StoreError::Gone(what) => ApiError::Gone(format!(
                "{what} deleted: its result is gone (the bank entries it promoted stay)"
            )),
            StoreError::Full => ApiError::StorageFull,
            StoreError::Unavailable(e) => ApiError::Unavailable {
                code: ErrorCode::DatabaseUnavailable,
                message: format!("the database does not answer: {e}"),
                retry_after: 1,
            },
            StoreError::InvalidCursor => ApiError::bad_request(
                ErrorCode::InvalidCursor,
                "cursor is not one this server handed out",
            ),
            other => ApiError::Internal(other.to_string()),
        }
    }
}

impl From<ValidationErrors> for ApiError {
    fn from(e: ValidationErrors) -> Self {
        ApiError::invalid_all(
            e.0.into_iter()
                .map(|v| FieldError {
                    path: v.path,
                    message: v.message,
                })
                .collect(),
        )
    }
}

/// Builds the JSON error response.
pub fn error_response(
    status: StatusCode,
    code: ErrorCode,
    message: String,
    details: serde_json::Value,
) -> Response {
    let body = ErrorBody {
        error: ErrorDetail {
            code: code.as_str().to_string(),
            message,
            details,
        },
    };
    (status, Json(body)).into_response()
}

impl IntoResponse for ApiError {
    fn into_response(self) -> Response {
        let status = self.status();
        let code = self.code();
        let (message, details) = match &self {
            ApiError::Internal(m) => {
                tracing::error!(error = %m, "internal error");
                ("internal server error".to_string(), serde_json::Value::Null)
            }
            ApiError::Invalid { message, details } => (
                message.clone(),
                serde_json::to_value(details).unwrap_or_default(),
            ),
            other => (other.to_string(), serde_json::Value::Null),
        };
        let mut response = error_response(status, code, message, details);
        match &self {
            ApiError::Unavailable { retry_after, .. } => {
                response
                    .headers_mut()
                    .insert(header::RETRY_AFTER, HeaderValue::from(*retry_after));
            }
            ApiError::StorageFull => {
                tracing::warn!("a write failed: the database's disk is full");
                response
                    .headers_mut()
                    .insert(header::RETRY_AFTER, HeaderValue::from(30u32));
            }
            ApiError::KeyQueueFull { retry_after, .. } => {
                response
                    .headers_mut()
                    .insert(header::RETRY_AFTER, HeaderValue::from(*retry_after));
            }
            ApiError::Unauthorized | ApiError::Unauthenticated(_) => {
                response
                    .headers_mut()
                    .insert(header::WWW_AUTHENTICATE, HeaderValue::from_static("Bearer"));
            }
            _ => {}
        }
        response
    }
}
