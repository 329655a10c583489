//! The embedded SQLite database (the default): its driver, its dialect, its
//! migrations and how its connections are opened (see the module docs of
//! [`crate::store`]).

#[path = "sql/mod.rs"]
pub(super) mod sql;

use super::error::Result;
use sqlx::sqlite::{SqliteConnectOptions, SqliteJournalMode, SqlitePoolOptions, SqliteSynchronous};
use std::str::FromStr;
use std::time::Duration;

/// The driver `sql` is compiled for.
type Db = sqlx::Sqlite;

/// Where SQLite's SQL differs from PostgreSQL's.
mod dialect {
    /// Now, as stored: RFC 3339 UTC text with milliseconds.
    pub const NOW: &str = "strftime('%Y-%m-%dT%H:%M:%fZ', 'now')";
    /// Now in milliseconds since the epoch (lease deadlines).
    pub const NOW_MS: &str = "CAST((julianday('now') - 2440587.5) * 86400000.0 AS INTEGER)";
    /// A join that keeps the written order: the R*Tree's box first, then each
    /// entry by its id (SQLite's planner otherwise walks a model index).
    pub const ORDERED_JOIN: &str = "CROSS JOIN";
    /// Whether one prepared statement may hold several statements.
    pub const MULTI_STATEMENT: bool = true;
    /// Row locking of a claim (SQLite's single writer needs none).
    pub const SKIP_LOCKED: &str = "";
    /// Whether other processes share the database (leases, advisory locks).
    pub const SHARED: bool = false;
}

/// The migrations of `migrations/sqlite`, embedded at build time.
static MIGRATOR: sqlx::migrate::Migrator = sqlx::migrate!("../migrations/sqlite");

/// Number of read-only connections for a file database.
const READERS: u32 = 4;

/// Opens (creating if missing) the SQLite database at `url` and migrates it.
pub(super) async fn connect(url: &str) -> Result<sql::Backend> {
    let memory = url.contains(":memory:") || url.contains("mode=memory");
    let options = SqliteConnectOptions::from_str(url)?
        .create_if_missing(true)
        .journal_mode(if memory {
            SqliteJournalMode::Memory
        } else {
            SqliteJournalMode::Wal
        })
        .synchronous(SqliteSynchronous::Normal)
        .busy_timeout(Duration::from_secs(5))
        .foreign_keys(true);
    if memory {
        let pool = SqlitePoolOptions::new()
            .test_before_acquire(false)
            .min_connections(1)
            .max_connections(1)
            .idle_timeout(None)
            .max_lifetime(None)
            .connect_with(options)
            .await?;
        MIGRATOR.run(&pool).await?;
        sql::backfill_structures(&pool).await?;
        return Ok(sql::Backend::new(pool.clone(), pool));
    }
    let writer = SqlitePoolOptions::new()
        .test_before_acquire(false)
        .max_connections(1)
        .idle_timeout(None)
        .max_lifetime(None)
        .connect_with(options.clone())
        .await?;
    MIGRATOR.run(&writer).await?;
    sql::backfill_structures(&writer).await?;
    let reader = SqlitePoolOptions::new()
        .test_before_acquire(false)
        .min_connections(READERS)
        .max_connections(READERS)
        .idle_timeout(None)
        .connect_with(options.read_only(true))
        .await?;
    Ok(sql::Backend::new(writer, reader))
}
