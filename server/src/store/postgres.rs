//! PostgreSQL, for several replicas on one database: its driver, its
//! dialect, its migrations and its pool (see the module docs of
//! [`crate::store`]).

// The same SQL compiled for this database (see the module docs of `store`):
// loading `sql/` once per database is the point.
#[allow(clippy::duplicate_mod)]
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
    /// Row locking of a claim: replicas skip the rows others are claiming.
    pub const SKIP_LOCKED: &str = " FOR UPDATE SKIP LOCKED";
    /// How a write transaction begins.
    pub const BEGIN: &str = "BEGIN";
    /// The text time `$1` seconds ago, as [`NOW`] writes it.
    pub const AGO: &str =
        "to_char((clock_timestamp() - $1 * interval '1 second') AT TIME ZONE 'UTC', \
        'YYYY-MM-DD\"T\"HH24:MI:SS.MS\"Z\"')";
    /// Nothing: PostgreSQL's autovacuum makes deleted rows' space reusable.
    pub const VACUUM: &[&str] = &[];
    /// The size of the database, bytes (free space inside it is not known: NULL).
    pub const SIZE: &str = "SELECT pg_database_size(current_database()), CAST(NULL AS BIGINT)";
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
    let open = || {
        PgPoolOptions::new()
            .max_connections(CONNECTIONS)
            .acquire_timeout(Duration::from_secs(10))
            .connect_with(options.clone())
    };
    let pool = match open().await {
        Err(e) if is_missing_database(&e) => {
            create_database(&options).await?;
            open().await?
        }
        other => other?,
    };
    MIGRATOR.run(&pool).await?;
    sql::backfill_structures(&pool).await?;
    Ok(sql::Backend::new(pool.clone(), pool))
}

/// Whether connecting failed because the database does not exist (3D000).
fn is_missing_database(e: &sqlx::Error) -> bool {
    matches!(e, sqlx::Error::Database(d) if d.code().as_deref() == Some("3D000"))
}

/// Creates the database `options` names, connected to the server's
/// `postgres` database: like the SQLite file, a new database is made on
/// first use. Replicas starting together may race: losing it is success.
async fn create_database(options: &PgConnectOptions) -> Result<()> {
    use sqlx::Connection;
    let name = options.get_database().unwrap_or("mdle").to_string();
    let mut conn = sqlx::PgConnection::connect_with(&options.clone().database("postgres")).await?;
    let quoted = format!("\"{}\"", name.replace('"', "\"\""));
    let created = sqlx::query(&format!("CREATE DATABASE {quoted}"))
        .execute(&mut conn)
        .await;
    let _ = conn.close().await;
    match created {
        // Made meanwhile by another replica: "already exists", or the
        // catalog's unique index when both inserted at once.
        Err(sqlx::Error::Database(d)) if matches!(d.code().as_deref(), Some("42P04" | "23505")) => {
            Ok(())
        }
        Err(e) => Err(e.into()),
        Ok(_) => {
            tracing::info!(database = %name, "created the PostgreSQL database");
            Ok(())
        }
    }
}
