//! The HTTP service (docs/http.md): configuration, the router with its tower layers,
//! and [`launch`], which serves on a given listener until a shutdown future
//! resolves (tests bind `127.0.0.1:0`).

pub mod error;
pub mod extract;
pub mod notation;
pub mod resolve;
pub(crate) mod routes;
pub mod routing;
pub mod runner;
mod transfer;

use crate::engine::ksm::Caps;
use crate::store::{Store, StoreError};
use axum::error_handling::HandleErrorLayer;
use axum::extract::{DefaultBodyLimit, MatchedPath, Request, State};
use axum::http::{header, Method, StatusCode};
use axum::middleware::{self, Next};
use axum::response::{IntoResponse, Response};
use axum::Router;
use error::ApiError;
use routing::Routes;
use runner::{Runner, RunnerConfig};
use std::future::Future;
use std::sync::Arc;
use std::time::Duration;
use tower::limit::GlobalConcurrencyLimitLayer;
use tower::{BoxError, ServiceBuilder};
use tower_http::catch_panic::CatchPanicLayer;
use tower_http::trace::TraceLayer;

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
            wait_timeout: Duration::from_secs(30),
            request_timeout: Duration::from_secs(60),
            max_in_flight: 512,
            caps: Caps::default(),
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
}

/// Every route of the service, recorded as it is built: [`router`] serves
/// these and only these, and `openapi.yaml` documents exactly the table of
/// `(method, path)` they record (checked by a test).
pub fn api() -> Routes<AppState> {
    Routes::new()
        .get("/healthz", routes::health)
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
    api()
        .into_router()
        .fallback(routes::no_route)
        .method_not_allowed_fallback(routes::method_not_allowed)
        .layer(middleware::from_fn_with_state(state.clone(), auth))
        .layer(DefaultBodyLimit::max(extract::BODY_LIMIT))
        // The web pages, outside the bearer-token layer: their forms carry the
        // token in a field and are checked by `crate::web`.
        .merge(crate::web::router())
        .with_state(state)
        .layer(
            ServiceBuilder::new()
                .layer(CatchPanicLayer::custom(panic_response))
                .layer(TraceLayer::new_for_http().make_span_with(request_span))
                .layer(HandleErrorLayer::new(overloaded))
                .load_shed()
                .layer(GlobalConcurrencyLimitLayer::new(config.max_in_flight))
                .timeout(config.request_timeout)
                .layer(middleware::map_response(json_errors)),
        )
}

fn request_span(req: &Request) -> tracing::Span {
    let path = req
        .extensions()
        .get::<MatchedPath>()
        .map(MatchedPath::as_str)
        .unwrap_or("(unrouted)");
    tracing::info_span!("request", method = %req.method(), path)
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
                .and_then(|v| v.strip_prefix("Bearer "));
            if !given.is_some_and(|g| constant_time_eq(g.as_bytes(), token.as_bytes())) {
                return ApiError::Unauthorized.into_response();
            }
        }
    }
    next.run(req).await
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
    let runner = Runner::new(RunnerConfig {
        workers: config.workers,
        queue_capacity: config.queue_capacity,
        deadline: config.mission_deadline,
        caps: config.caps.clone(),
    });
    let recovered = store.recover(runner::MAX_ATTEMPTS).await?;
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
    let state = AppState {
        store: store.clone(),
        runner: runner.clone(),
        config: Arc::new(config),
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
    let served = axum::serve(listener, app)
        .with_graceful_shutdown(shutdown)
        .await;
    runner.shutdown();
    for w in workers {
        let _ = tokio::time::timeout(Duration::from_secs(10), w).await;
    }
    store.close().await;
    served?;
    Ok(())
}
