//! The tower layers around the routes: CORS, load shedding and timeouts
//! answered in our error format, panics caught, and a JSON body given to
//! every error a layer answers.

use super::error::{self, ApiError};
use super::observe;
use axum::http::{header, Method, StatusCode};
use axum::response::{IntoResponse, Response};
use mdle_wire::api::ErrorCode;
use std::time::Duration;
use tower::BoxError;
use tower_http::cors::{AllowOrigin, CorsLayer};

/// CORS for the configured origins (`*` allows any); `None` without origins.
pub(crate) fn cors(origins: &[String]) -> Option<CorsLayer> {
    if origins.is_empty() {
        return None;
    }
    let allow = if origins.iter().any(|o| o == "*") {
        AllowOrigin::any()
    } else {
        AllowOrigin::list(
            origins
                .iter()
                .filter_map(|o| axum::http::HeaderValue::from_str(o).ok()),
        )
    };
    Some(
        CorsLayer::new()
            .allow_origin(allow)
            .allow_methods([Method::GET, Method::POST, Method::DELETE, Method::OPTIONS])
            .allow_headers([
                header::CONTENT_TYPE,
                header::AUTHORIZATION,
                header::IF_NONE_MATCH,
                axum::http::HeaderName::from_static("idempotency-key"),
                axum::http::HeaderName::from_static(observe::REQUEST_ID),
                axum::http::HeaderName::from_static("last-event-id"),
            ])
            .expose_headers([
                header::LOCATION,
                header::ETAG,
                header::RETRY_AFTER,
                axum::http::HeaderName::from_static(observe::REQUEST_ID),
                axum::http::HeaderName::from_static("idempotent-replayed"),
            ])
            .max_age(Duration::from_secs(600)),
    )
}

pub(crate) async fn overloaded(err: BoxError) -> ApiError {
    if err.is::<tower::timeout::error::Elapsed>() {
        ApiError::Unavailable {
            code: ErrorCode::Timeout,
            message: "the request took too long".into(),
            retry_after: 1,
        }
    } else if err.is::<tower::load_shed::error::Overloaded>() {
        ApiError::Unavailable {
            code: ErrorCode::Overloaded,
            message: "too many requests in flight".into(),
            retry_after: 1,
        }
    } else {
        ApiError::Internal(err.to_string())
    }
}

pub(crate) fn panic_response(_: Box<dyn std::any::Any + Send + 'static>) -> Response {
    tracing::error!("a request handler panicked");
    ApiError::Internal("handler panicked".into()).into_response()
}

/// Gives any error response without a JSON body (e.g. from a layer) our error shape.
pub(crate) async fn json_errors(response: Response) -> Response {
    let status = response.status();
    let is_json = response
        .headers()
        .get(header::CONTENT_TYPE)
        .and_then(|v| v.to_str().ok())
        .is_some_and(|v| v.starts_with("application/json") || v.starts_with("text/html"));
    if status.as_u16() < 400 || is_json {
        return response;
    }
    let code = match status {
        StatusCode::BAD_REQUEST => ErrorCode::BadRequest,
        StatusCode::NOT_FOUND => ErrorCode::NotFound,
        StatusCode::METHOD_NOT_ALLOWED => ErrorCode::MethodNotAllowed,
        StatusCode::PAYLOAD_TOO_LARGE => ErrorCode::PayloadTooLarge,
        StatusCode::UNSUPPORTED_MEDIA_TYPE => ErrorCode::UnsupportedMediaType,
        StatusCode::REQUEST_TIMEOUT => ErrorCode::Timeout,
        s if s.is_server_error() => ErrorCode::Internal,
        _ => ErrorCode::Error,
    };
    let mut out = error::error_response(
        status,
        code,
        status.canonical_reason().unwrap_or("error").to_string(),
        serde_json::Value::Null,
    );
    for h in [header::RETRY_AFTER, header::ALLOW, header::WWW_AUTHENTICATE] {
        if let Some(v) = response.headers().get(&h) {
            out.headers_mut().insert(h, v.clone());
        }
    }
    out
}
