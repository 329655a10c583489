//! mdle-server: the MDLe engine, the store (SQLite or PostgreSQL) and the HTTP
//! service of the behavior bank.
//!
//! - [`engine`]: the crate `mdle-engine`, pure (no HTTP, SQL or async): the language, execution, bank rule;
//! - [`store`]: every SQL statement of the service;
//! - [`service`]: the JSON API: its use-cases, routes and mission workers;
//! - [`launch`](mod@launch): the router of the API and the pages, and [`launch()`](launch::launch);
//! - [`web`]: the HTML pages served next to the API.
//! - [`logging`]: the log formats of the binary.

pub mod launch;
pub mod logging;
pub mod service;
pub mod store;
pub mod web;

pub use launch::{launch, router, LaunchError};
pub use service::Config;

/// The pure engine (crate `mdle-engine`), re-exported under its old path.
pub use mdle_engine as engine;
