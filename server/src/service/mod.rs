//! The HTTP service (docs/http.md): configuration, the router with its tower layers,
//! and [`launch`], which serves on a given listener until a shutdown future
//! resolves (tests bind `127.0.0.1:0`).

pub mod error;
pub mod extract;
pub mod notation;
pub mod observe;
pub mod relay;
pub mod resolve;
pub(crate) mod routes;
pub mod routing;
pub mod runner;
pub mod serve;
mod transfer;

use crate::engine::ksm::Caps;
use crate::store::{Store, StoreError};
use axum::error_handling::HandleErrorLayer;
use axum::extract::{DefaultBodyLimit, Request, State};
use axum::http::{header, Method, StatusCode};
use axum::middleware::{self, Next};
use axum::response::{IntoResponse, Response};
use axum::Router;
use error::ApiError;
use mdle_wire::limits;
use routing::Routes;
use runner::{Runner, RunnerConfig};
use std::future::Future;
use std::sync::Arc;
use std::time::Duration;
use tower::limit::GlobalConcurrencyLimitLayer;
use tower::{BoxError, ServiceBuilder};
use tower_http::catch_panic::CatchPanicLayer;
use tower_http::compression::CompressionLayer;
use tower_http::cors::{AllowOrigin, CorsLayer};
use tower_http::timeout::RequestBodyTimeoutLayer;

/// Settings of the service.
#[derive(Clone, Debug)]
pub struct Config {
    /// `sqlite://mdle.db` (created if missing) or `sqlite::memory:`.
    pub database_url: String,
    /// When set, every write needs `Authorization: Bearer <token>`.
    pub token: Option<String>,
    /// Concurrent simulations (default: the number of cores).
    pub workers: usize,
    /// Missions that may wait for a worker before submissions get 503 (default 64).
    pub queue_capacity: usize,
    /// Wall-clock budget of one simulation (default 60 s).
    pub mission_deadline: Duration,
    /// Longest time `?wait=true` waits before answering 202 (default 30 s).
    pub wait_timeout: Duration,
    /// Time limit of a request until its response starts (default 60 s).
    pub request_timeout: Duration,
    /// Requests in flight before new ones are shed with 503 (default 512).
    pub max_in_flight: usize,
    /// Caps of the engine on one simulation (the contract's limits by default).
    pub caps: Caps,
    /// Largest request body, bytes (default 4 MiB).
    pub body_limit: usize,
    /// Time to receive a complete request body (default 30 s, then 408).
    pub body_timeout: Duration,
    /// Open connections, header and idle timeouts.
    pub connections: serve::ConnLimits,
    /// How long the end of a mission is retried when it cannot be stored (default 60 s).
    pub finish_retry: Duration,
    /// Origins allowed by CORS (none by default: no CORS headers).
    pub cors_origins: Vec<String>,
    /// A replica's lease on a running mission, with a shared database (default 10 s).
    pub lease: Duration,
}

impl Default for Config {
    fn default() -> Self {
        Config {
            database_url: "sqlite://mdle.db".into(),
            token: None,
            workers: std::thread::available_parallelism()
                .map(|n| n.get())
                .unwrap_or(2),
            queue_capacity: 64,
            mission_deadline: Duration::from_secs(mdle_wire::limits::DEFAULT_MISSION_DEADLINE_S),
            wait_timeout: Duration::from_secs(limits::DEFAULT_WAIT_TIMEOUT_S),
            request_timeout: Duration::from_secs(limits::DEFAULT_REQUEST_TIMEOUT_S),
            max_in_flight: limits::DEFAULT_MAX_IN_FLIGHT,
            caps: Caps::default(),
            body_limit: limits::BODY_LIMIT,
            body_timeout: Duration::from_secs(limits::DEFAULT_BODY_TIMEOUT_S),
            connections: serve::ConnLimits {
                max_connections: limits::DEFAULT_MAX_CONNECTIONS,
                header_timeout: Duration::from_secs(limits::DEFAULT_HEADER_TIMEOUT_S),
                idle_timeout: Duration::from_secs(limits::DEFAULT_IDLE_TIMEOUT_S),
            },
            finish_retry: Duration::from_secs(limits::DEFAULT_FINISH_RETRY_S),
            cors_origins: Vec::new(),
            lease: Duration::from_secs(limits::DEFAULT_LEASE_S),
        }
    }
}

/// Shared state of the handlers.
#[derive(Clone, Debug)]
pub struct AppState {
    /// The database.
    pub store: Store,
    /// The mission queue and workers.
    pub runner: Arc<Runner>,
    /// The settings.
    pub config: Arc<Config>,
    /// The counters of `/metrics`.
    pub metrics: Arc<observe::Metrics>,
}

/// Every route of the service, recorded as it is built: [`router`] serves
/// these and only these, and `openapi.yaml` documents exactly the table of
/// `(method, path)` they record (checked by a test).
pub fn api() -> Routes<AppState> {
    Routes::new()
        .get("/healthz", routes::health)
        .get("/readyz", routes::ready)
        .get("/metrics", observe::metrics)
        .get("/openapi.yaml", routes::openapi)
        .post("/v1/alphabets", routes::create_alphabet)
        .get("/v1/alphabets", routes::list_alphabets)
        .get("/v1/alphabets/{id}", routes::get_alphabet)
        .post("/v1/worlds", routes::create_world)
        .get("/v1/worlds", routes::list_worlds)
        .get("/v1/worlds/{id}", routes::get_world)
        .post("/v1/missions", routes::submit_mission)
        .get("/v1/missions", routes::list_missions)
        .get("/v1/missions/{id}", routes::get_mission)
        .get("/v1/missions/{id}/events", routes::mission_events)
        .get("/v1/missions/{id}/bank_log", routes::mission_bank_log)
        .post("/v1/missions/{id}/civ", routes::mission_civ)
        .post("/v1/missions/{id}/cancel", routes::cancel_mission)
        .get("/v1/missions/{id}/trajectory.svg", routes::mission_svg)
        .get("/v1/bank", routes::list_bank)
        .get("/v1/bank/export", transfer::export_bank)
        .post("/v1/bank/import", transfer::import_bank)
        .get("/v1/bank/{id}", routes::get_bank)
        .post("/v1/bank/{id}/replay", routes::replay_bank)
        .get("/v1/bank/{id}/trajectory.svg", routes::bank_svg)
}

/// The `(method, path)` of every route of [`router`] (see [`api`]).
pub fn route_table() -> Vec<(&'static str, &'static str)> {
    api().table().to_vec()
}

/// The OpenAPI document, served at `/openapi.yaml`.
pub const OPENAPI: &str = include_str!("../../../openapi.yaml");

/// The router with every route and layer.
pub fn router(state: AppState) -> Router {
    let config = state.config.clone();
    // Routes only through `api()`, so that its table stays the router's.
    let router = api()
        .into_router()
        .fallback(routes::no_route)
        .method_not_allowed_fallback(routes::method_not_allowed)
        .layer(middleware::from_fn_with_state(state.clone(), auth))
        .layer(DefaultBodyLimit::max(config.body_limit))
        .layer(axum::Extension(extract::BodyLimit(config.body_limit)))
        .layer(RequestBodyTimeoutLayer::new(config.body_timeout))
        // The web pages, outside the bearer-token layer: their forms carry the
        // token in a field and are checked by `crate::web`.
        .merge(crate::web::router())
        .layer(
            ServiceBuilder::new()
                .layer(CatchPanicLayer::custom(panic_response))
                .layer(HandleErrorLayer::new(overloaded))
                .load_shed()
                .layer(GlobalConcurrencyLimitLayer::new(config.max_in_flight))
                .timeout(config.request_timeout)
                .layer(middleware::map_response(json_errors)),
        )
        // Outermost of the route layers: sees every answer, the 503s of the
        // layers above included, and the matched route.
        .layer(middleware::from_fn_with_state(
            state.clone(),
            observe::request_context,
        ))
        .with_state(state)
        // gzip or br by `Accept-Encoding`; tower-http's default predicate
        // leaves out small bodies, images (SVG excepted) and event streams.
        .layer(CompressionLayer::new());
    match cors(&config.cors_origins) {
        Some(layer) => router.layer(layer),
        None => router,
    }
}

/// CORS for the configured origins (`*` allows any); `None` without origins.
fn cors(origins: &[String]) -> Option<CorsLayer> {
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
            .allow_methods([Method::GET, Method::POST, Method::OPTIONS])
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

async fn overloaded(err: BoxError) -> ApiError {
    if err.is::<tower::timeout::error::Elapsed>() {
        ApiError::Unavailable {
            code: "timeout",
            message: "the request took too long".into(),
            retry_after: 1,
        }
    } else if err.is::<tower::load_shed::error::Overloaded>() {
        ApiError::Unavailable {
            code: "overloaded",
            message: "too many requests in flight".into(),
            retry_after: 1,
        }
    } else {
        ApiError::Internal(err.to_string())
    }
}

fn panic_response(_: Box<dyn std::any::Any + Send + 'static>) -> Response {
    tracing::error!("a request handler panicked");
    ApiError::Internal("handler panicked".into()).into_response()
}

/// Gives any error response without a JSON body (e.g. from a layer) our error shape.
async fn json_errors(response: Response) -> Response {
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
        StatusCode::BAD_REQUEST => "bad_request",
        StatusCode::NOT_FOUND => "not_found",
        StatusCode::METHOD_NOT_ALLOWED => "method_not_allowed",
        StatusCode::PAYLOAD_TOO_LARGE => "payload_too_large",
        StatusCode::UNSUPPORTED_MEDIA_TYPE => "unsupported_media_type",
        StatusCode::REQUEST_TIMEOUT => "timeout",
        s if s.is_server_error() => "internal",
        _ => "error",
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

/// With a token configured, writes need `Authorization: Bearer <token>`; reads stay open.
async fn auth(State(state): State<AppState>, req: Request, next: Next) -> Response {
    if let Some(token) = &state.config.token {
        let read = matches!(*req.method(), Method::GET | Method::HEAD | Method::OPTIONS);
        if !read {
            let given = req
                .headers()
                .get(header::AUTHORIZATION)
                .and_then(|v| v.to_str().ok())
                .and_then(bearer);
            if !given.is_some_and(|g| constant_time_eq(g.as_bytes(), token.as_bytes())) {
                return ApiError::Unauthorized.into_response();
            }
        }
    }
    next.run(req).await
}

/// The token of an `Authorization: Bearer <token>` header; the scheme name is
/// case-insensitive (RFC 9110 §11.1), spaces around the token are ignored.
fn bearer(v: &str) -> Option<&str> {
    let (scheme, token) = v.trim_start().split_once(' ')?;
    scheme.eq_ignore_ascii_case("bearer").then(|| token.trim())
}

fn constant_time_eq(a: &[u8], b: &[u8]) -> bool {
    a.len() == b.len() && a.iter().zip(b).fold(0u8, |acc, (x, y)| acc | (x ^ y)) == 0
}

/// Why the service could not start or stopped with an error.
#[derive(Debug, thiserror::Error)]
pub enum LaunchError {
    /// Opening or migrating the database failed.
    #[error(transparent)]
    Store(#[from] StoreError),
    /// Serving failed.
    #[error("serving failed: {0}")]
    Io(#[from] std::io::Error),
}

/// Opens the store, recovers unfinished missions, starts the workers and serves
/// on `listener` until `shutdown` resolves; then stops taking missions, cancels
/// the running ones (they stay `running` in the store and are re-queued at the
/// next start) and closes the database.
pub async fn launch(
    config: Config,
    listener: tokio::net::TcpListener,
    shutdown: impl Future<Output = ()> + Send + 'static,
) -> Result<(), LaunchError> {
    let store = Store::connect(&config.database_url).await?;
    let metrics = Arc::new(observe::Metrics::default());
    let runner = Runner::new(
        RunnerConfig {
            workers: config.workers,
            queue_capacity: config.queue_capacity,
            deadline: config.mission_deadline,
            caps: config.caps.clone(),
            finish_retry: config.finish_retry,
            lease: config.lease,
        },
        metrics.clone(),
    );
    // With a shared database the others' running missions are theirs: what
    // a stopped replica ran is claimed again once its lease expires.
    let recovered = if store.is_shared() {
        Vec::new()
    } else {
        store.recover(runner::MAX_ATTEMPTS).await?
    };
    let workers = runner.start(store.clone());
    if !recovered.is_empty() {
        tracing::info!(count = recovered.len(), "re-queueing unfinished missions");
        let runner = runner.clone();
        tokio::spawn(async move {
            for id in recovered {
                if !runner.enqueue_waiting(id).await {
                    break;
                }
            }
        });
    }
    let limits = config.connections;
    let state = AppState {
        store: store.clone(),
        runner: runner.clone(),
        config: Arc::new(config),
        metrics: metrics.clone(),
    };
    let app = router(state);
    tracing::info!(addr = ?listener.local_addr().ok(), "serving");
    let stopping = runner.clone();
    let shutdown = async move {
        shutdown.await;
        tracing::info!("shutting down");
        // Ends the simulations and the event streams, so that draining finishes.
        stopping.shutdown();
    };
    let served = serve::serve(
        listener,
        app,
        limits,
        metrics,
        shutdown,
        Duration::from_secs(30),
    )
    .await;
    runner.shutdown();
    for w in workers {
        let _ = tokio::time::timeout(Duration::from_secs(10), w).await;
    }
    store.close().await;
    served?;
    Ok(())
}
