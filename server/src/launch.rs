//! The service as one program: the router that serves the JSON API
//! ([`crate::service`]) and the web pages ([`crate::web`]) behind the same
//! layers, and [`launch`], which serves it on a given listener until a
//! shutdown future resolves (tests bind `127.0.0.1:0`). The one module that
//! knows both the API and the pages: neither imports the other.

use crate::service::error::ApiError;
use crate::service::runner::{self, Runner, RunnerConfig};
use crate::service::{api, auth, extract, layers, observe, routes, serve, AppState, Config};
use crate::store::{Store, StoreError};
use crate::web;
use axum::error_handling::HandleErrorLayer;
use axum::extract::DefaultBodyLimit;
use axum::http::header;
use axum::middleware;
use axum::response::{IntoResponse, Response};
use axum::Router;
use std::future::Future;
use std::sync::Arc;
use std::time::Duration;
use tower::limit::GlobalConcurrencyLimitLayer;
use tower::ServiceBuilder;
use tower_http::catch_panic::CatchPanicLayer;
use tower_http::compression::CompressionLayer;
use tower_http::timeout::RequestBodyTimeoutLayer;

/// The router with every route and layer.
pub fn router(state: AppState) -> Router {
    let config = state.config.clone();
    // Routes only through `api()`, so that its table stays the router's.
    let router = api()
        .into_router()
        .fallback(no_route)
        .method_not_allowed_fallback(routes::method_not_allowed)
        .layer(middleware::from_fn_with_state(state.clone(), auth::auth))
        .layer(DefaultBodyLimit::max(config.body_limit))
        .layer(axum::Extension(extract::BodyLimit(config.body_limit)))
        .layer(RequestBodyTimeoutLayer::new(config.body_timeout))
        // The web pages, outside the bearer-token layer: their forms carry the
        // token in a field and are checked by `crate::web`.
        .merge(web::router().layer(middleware::from_fn_with_state(state.clone(), web::guard)))
        .layer(
            ServiceBuilder::new()
                .layer(CatchPanicLayer::custom(layers::panic_response))
                .layer(HandleErrorLayer::new(layers::overloaded))
                .load_shed()
                .layer(GlobalConcurrencyLimitLayer::new(config.max_in_flight))
                .timeout(config.request_timeout)
                .layer(middleware::map_response(layers::json_errors)),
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
    match layers::cors(&config.cors_origins) {
        Some(layer) => router.layer(layer),
        None => router,
    }
}

/// Fallback: no such route (a web page saying so when a browser asks outside `/v1`).
async fn no_route(req: axum::extract::Request) -> Response {
    let browser = req
        .headers()
        .get(header::ACCEPT)
        .and_then(|v| v.to_str().ok())
        .is_some_and(|v| v.contains("text/html"));
    let path = req.uri().path();
    if browser && !path.starts_with("/v1/") {
        return web::not_found_page(path);
    }
    ApiError::NoRoute(format!("no route for {} {}", req.method(), path)).into_response()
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
            skill_library: config.skill_library,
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
    let sweeper = tokio::spawn(crate::service::upkeep::sweeper(
        store.clone(),
        config.retention,
        runner.replica().to_string(),
        config.sweep_interval,
    ));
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
        keys: Arc::default(),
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
    // A sweep stopped here rolls its open batch back (each batch is one transaction).
    sweeper.abort();
    for w in workers {
        let _ = tokio::time::timeout(Duration::from_secs(10), w).await;
    }
    store.close().await;
    served?;
    Ok(())
}
