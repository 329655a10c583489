//! PostgreSQL, for several replicas on one database: its driver, its
//! dialect, its migrations and its pool (see the module docs of
//! [`crate::store`]).

#[path = "sql/mod.rs"]
pub(super) mod sql;

use super::error::Result;
use sqlx::postgres::{PgConnectOptions, PgPoolOptions};
use std::str::FromStr;
use std::time::Duration;

/// The driver `sql` is compiled for.
type Db = sqlx::Postgres;

/// Where PostgreSQL's SQL differs from SQLite's.
mod dialect {
    /// Now, as stored: RFC 3339 UTC text with milliseconds (the database's
    /// clock, the same for every replica).
    pub const NOW: &str =
        "to_char(clock_timestamp() AT TIME ZONE 'UTC', 'YYYY-MM-DD\"T\"HH24:MI:SS.MS\"Z\"')";
    /// Now in milliseconds since the epoch (lease deadlines).
    pub const NOW_MS: &str = "CAST(extract(epoch FROM clock_timestamp()) * 1000 AS BIGINT)";
    /// A join (PostgreSQL plans the box query well by itself).
    pub const ORDERED_JOIN: &str = "JOIN";
    /// Whether one prepared statement may hold several statements.
    pub const MULTI_STATEMENT: bool = false;
    /// Row locking of a claim: replicas skip the rows others are claiming.
    pub const SKIP_LOCKED: &str = " FOR UPDATE SKIP LOCKED";
    /// Whether other processes share the database (leases, advisory locks).
    pub const SHARED: bool = true;
}

/// The migrations of `migrations/postgres`, embedded at build time.
static MIGRATOR: sqlx::migrate::Migrator = sqlx::migrate!("../migrations/postgres");

/// Connections per replica: the workers' ends, the readers and the listener.
const CONNECTIONS: u32 = 10;

/// Opens the PostgreSQL database at `url` and migrates it (the migrator
/// takes an advisory lock, so replicas starting together migrate once).
pub(super) async fn connect(url: &str) -> Result<sql::Backend> {
    let options = PgConnectOptions::from_str(url)?;
    let pool = PgPoolOptions::new()
        .max_connections(CONNECTIONS)
        .acquire_timeout(Duration::from_secs(10))
        .connect_with(options)
        .await?;
    MIGRATOR.run(&pool).await?;
    sql::backfill_structures(&pool).await?;
    Ok(sql::Backend::new(pool.clone(), pool))
}
