//! The JSON API (docs/http.md): its settings, its shared state, the table of
//! its routes ([`api`]) and, by concern:
//!
//! - [`app`]: the use-cases, called by the routes and by the web pages;
//! - `routes`: the handlers, which parse, call [`app`] and answer;
//! - [`sse`]: the event stream of a mission, live or replayed;
//! - [`runner`]: the mission queue, the workers and the replicas;
//! - [`auth`], [`layers`], [`extract`], [`error`], [`notation`]: the edges.
//! - [`keys`]: API keys, scopes and each key's share of the queue (with [`auth`]);
//! - [`analyze`]: which alphabets can steer a model (§6.4), use-case and route;
//!
//! The router serving these routes with the web pages is built once, in
//! [`crate::launch`](mod@crate::launch).

pub mod analyze;
pub mod app;
pub mod auth;
pub mod error;
pub mod extract;
pub mod keys;
pub mod layers;
pub mod notation;
pub mod observe;
pub mod relay;
pub mod resolve;
pub(crate) mod routes;
pub mod routing;
pub mod runner;
pub mod serve;
pub mod skills;
pub mod sse;
mod transfer;
pub mod upkeep;

use crate::engine::ksm::Caps;
use crate::store::Store;
use mdle_wire::limits;
use routing::Routes;
use runner::Runner;
use std::sync::Arc;
use std::time::Duration;

/// The database of a service started without one (created if missing).
pub const DEFAULT_DATABASE_URL: &str = "sqlite://mdle.db";

/// Settings of the service.
#[derive(Clone, Debug)]
pub struct Config {
    /// `sqlite://mdle.db` (created if missing) or `sqlite::memory:`.
    pub database_url: String,
    /// When set, every write needs `Authorization: Bearer <token>`.
    pub token: Option<String>,
    /// Concurrent simulations (default: the number of cores).
    pub workers: usize,
    /// Missions that may wait for a worker before submissions get 503
    /// (`limits::DEFAULT_QUEUE_CAPACITY`).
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
    /// `--private`: every `/v1` read, stream, picture and page needs a `read` key.
    pub private: bool,
    /// The share of the mission queue one API key may hold, in (0, 1]
    /// (`keys::DEFAULT_KEY_QUEUE_SHARE`).
    pub key_queue_share: f64,
    /// Which ended missions the sweeper deletes (none by default).
    pub retention: crate::store::Retention,
    /// How often the sweeper runs (retention, then vacuum; default 60 s).
    pub sweep_interval: Duration,
    /// Most skills kept per model and sensor layout (`--skill-library`,
    /// `limits::DEFAULT_SKILL_LIBRARY`; a mission's bank option `library`
    /// overrides it): the rest are retired (docs/bank.md).
    pub skill_library: u32,
}

impl Default for Config {
    fn default() -> Self {
        Config {
            database_url: DEFAULT_DATABASE_URL.into(),
            token: None,
            workers: std::thread::available_parallelism()
                .map(|n| n.get())
                .unwrap_or(2),
            queue_capacity: limits::DEFAULT_QUEUE_CAPACITY,
            mission_deadline: Duration::from_secs(limits::DEFAULT_MISSION_DEADLINE_S),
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
            private: false,
            key_queue_share: keys::DEFAULT_KEY_QUEUE_SHARE,
            retention: crate::store::Retention::default(),
            sweep_interval: Duration::from_secs(upkeep::DEFAULT_SWEEP_INTERVAL_S),
            skill_library: limits::DEFAULT_SKILL_LIBRARY,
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
    /// What the API keys did here (counters, last use, submission order).
    pub keys: Arc<keys::KeyActivity>,
}

/// Every route of the API, recorded as it is built: [`crate::launch::router`]
/// serves these and only these, and `openapi.yaml` documents exactly the
/// table of `(method, path)` they record (checked by a test).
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
        .post("/v1/models/analyze", analyze::analyze_model)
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
        .get("/v1/bank/{id}/notation", routes::bank_notation)
        .post("/v1/bank/{id}/replay", routes::replay_bank)
        .get("/v1/bank/{id}/trajectory.svg", routes::bank_svg)
        // API keys (docs/http.md, "Keys and scopes").
        .post("/v1/keys", keys::create_key)
        .get("/v1/keys", keys::list_keys)
        .route(
            axum::http::Method::DELETE,
            "/v1/keys/{id}",
            keys::revoke_key,
        )
        .route(
            axum::http::Method::DELETE,
            "/v1/missions/{id}",
            upkeep::delete_mission,
        )
}

/// The `(method, path)` of every route of the API (see [`api`]).
pub fn route_table() -> Vec<(&'static str, &'static str)> {
    api().table().to_vec()
}

/// The OpenAPI document, served at `/openapi.yaml`.
pub const OPENAPI: &str = include_str!("../../../openapi.yaml");
