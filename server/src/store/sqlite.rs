//! The embedded SQLite database (the default): its driver, its dialect, its
//! migrations and how its connections are opened (see the module docs of
//! [`crate::store`]).

// The same SQL compiled for this database (see the module docs of `store`):
// loading `sql/` once per database is the point.
#[allow(clippy::duplicate_mod)]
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
    /// Row locking of a claim (SQLite's single writer needs none).
    pub const SKIP_LOCKED: &str = "";
    /// How a write transaction begins: taking the write lock at once, so
    /// that another process's writer makes it wait (`busy_timeout`) instead
    /// of failing when a read inside it would upgrade to a write.
    pub const BEGIN: &str = "BEGIN IMMEDIATE";
    /// The text time `$1` seconds ago, as [`NOW`] writes it.
    pub const AGO: &str =
        "strftime('%Y-%m-%dT%H:%M:%fZ', 'now', '-' || CAST($1 AS TEXT) || ' seconds')";
    /// What gives deleted rows' pages back to the file system: SQLite's
    /// incremental vacuum (the file is `auto_vacuum=INCREMENTAL`, see
    /// `connect`), then a checkpoint that truncates the WAL.
    pub const VACUUM: &[&str] = &[
        "PRAGMA incremental_vacuum",
        "PRAGMA wal_checkpoint(TRUNCATE)",
    ];
    /// The size of the database and its free space, bytes.
    pub const SIZE: &str = "SELECT p.page_count * s.page_size, f.freelist_count * s.page_size \
        FROM pragma_page_count() p, pragma_page_size() s, pragma_freelist_count() f";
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
    incremental_vacuum_on(&writer).await?;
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

/// Makes the file `auto_vacuum=INCREMENTAL`, so that the pages of deleted
/// missions can be given back (`Backend::vacuum`). SQLite takes the mode
/// only before the first table or by a `VACUUM`: a file made before is
/// vacuumed once (logged; it rewrites the file, which needs as much free
/// disk again for the time it takes).
async fn incremental_vacuum_on(writer: &sqlx::SqlitePool) -> Result<()> {
    /// `PRAGMA auto_vacuum`'s value for INCREMENTAL.
    const INCREMENTAL: i64 = 2;
    let mode: i64 = sqlx::query_scalar("PRAGMA auto_vacuum")
        .fetch_one(writer)
        .await?;
    if mode == INCREMENTAL {
        return Ok(());
    }
    let pages: i64 = sqlx::query_scalar("PRAGMA page_count")
        .fetch_one(writer)
        .await?;
    sqlx::query("PRAGMA auto_vacuum = INCREMENTAL")
        .execute(writer)
        .await?;
    if pages > 0 {
        tracing::info!(
            pages,
            "switching the database file to incremental vacuum (a one-time VACUUM)"
        );
        sqlx::query("VACUUM").execute(writer).await?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::sql::near_box_sql;
    use crate::store::rows::heading_intervals;
    use crate::store::Store;

    /// The SQLite backend of a store opened on a SQLite URL.
    fn sqlite(store: &Store) -> &super::sql::Backend {
        store.sqlite().expect("a SQLite store")
    }

    /// The heading intervals cover exactly the headings within `half` of the
    /// centre, across ±π and for a centre given unwrapped.
    #[test]
    fn heading_intervals_wrap() {
        use std::f64::consts::PI;
        let covered = |ivs: &[(f64, f64)], h: f64| ivs.iter().any(|(a, b)| *a <= h && h <= *b);
        for centre in [0.3, 3.1, -3.1, 3.1 + 2.0 * PI, -10.0, PI] {
            let ivs = heading_intervals(centre, 0.2);
            assert!(ivs.len() <= 2, "{centre}: {ivs:?}");
            for k in 0..=720 {
                let h = -PI + k as f64 * PI / 360.0;
                let d = mdle_wire::api::effect_distance([0.0, 0.0, h], [0.0, 0.0, centre]);
                if d <= 0.2 - 1e-9 {
                    assert!(covered(&ivs, h), "{centre}: {h} not in {ivs:?}");
                }
                if d > 0.2 + 1e-9 {
                    assert!(!covered(&ivs, h), "{centre}: {h} in {ivs:?}");
                }
            }
        }
        assert_eq!(heading_intervals(1.0, 4.0).len(), 1);
    }

    /// The box query is served by the R*Tree, the entries looked up by id,
    /// whatever the filters (a model filter once made SQLite walk the model's
    /// index instead).
    #[tokio::test]
    async fn the_near_box_reads_the_rtree_first() {
        let store = Store::connect("sqlite::memory:").await.unwrap();
        let sql = format!(
            "EXPLAIN QUERY PLAN {} 1 AND e.dx1 >= 0 AND e.dy0 <= 1 AND e.dy1 >= 0 \
             AND e.dth0 <= 1 AND e.dth1 >= 0 AND b.model = 'unicycle' AND b.kind = 'behavior'",
            near_box_sql()
        );
        let rows: Vec<(i64, i64, i64, String)> = sqlx::query_as(&sql)
            .fetch_all(&sqlite(&store).reader)
            .await
            .unwrap();
        let plan: Vec<&str> = rows.iter().map(|r| r.3.as_str()).collect();
        assert_eq!(plan.len(), 2, "{plan:?}");
        assert!(plan[0].contains("VIRTUAL TABLE"), "{plan:?}");
        assert!(plan[1].contains("INTEGER PRIMARY KEY"), "{plan:?}");
    }
}
