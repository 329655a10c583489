//! mdle-server: the MDLe engine, the SQLite store and the HTTP service of the
//! behavior bank.
//!
//! - [`engine`]: the crate `mdle-engine`, pure (no HTTP, SQL or async): the language, execution, bank rule;
//! - [`store`]: every SQL statement of the service;
//! - [`service`]: the axum router, the mission workers and [`launch`];
//! - [`web`]: the HTML pages served next to the API.
//! - [`logging`]: the log formats of the binary.

pub mod logging;
pub mod service;
pub mod store;
pub mod web;

pub use service::{launch, Config};

/// The pure engine (crate `mdle-engine`), re-exported under its old path.
pub use mdle_engine as engine;
