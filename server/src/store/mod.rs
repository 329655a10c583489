//! The SQLite store: alphabets, worlds, missions and their events, the behavior
//! bank, the bank log and what planners learned per world. All SQL of the
//! service lives here; callers get wire types and a [`StoreError`], never
//! `sqlx::Error`.
//!
//! # Connections and durability
//! - One **writer** connection (a pool of size 1): every write, and every
//!   read-then-write transaction, goes through it, so in-process writers queue
//!   instead of failing with "database is locked".
//! - New missions without an idempotency key are stored by an **insert
//!   batcher** on that writer: what waits is stored by one multi-row INSERT
//!   (group commit), each submission answered after its commit.
//! - A small **read pool** of read-only connections; in WAL mode readers never
//!   block the writer nor each other.
//! - `journal_mode=WAL`, `synchronous=NORMAL`: a committed transaction survives a
//!   crash of the process; a power loss or OS crash may lose the last
//!   transactions committed before it, but never corrupts the database. This is
//!   the usual choice for WAL and costs no fsync per commit. Set `synchronous`
//!   to FULL in [`Store::connect`] if every acknowledged mission must survive a
//!   power cut.
//! - No ping before each acquire (`test_before_acquire(false)`): with sqlx's
//!   SQLite driver every statement is a round trip to the connection's own
//!   thread, and a ping doubles it for one-statement requests; a broken
//!   connection shows up as an error of the statement instead. Readers stay
//!   open (no idle timeout) so that their prepared-statement caches stay warm.
//! - `busy_timeout` of 5 s for another process holding the lock; foreign keys on.
//! - `sqlite::memory:` (tests) uses one connection with no idle timeout and no
//!   lifetime, for both roles, since an in-memory database lives as long as its
//!   connection.

mod bank;
mod codec;
mod decisions;
mod error;
mod missions;
mod ops;
mod resources;
mod transfer;

pub use decisions::AppliedDecision;
pub use error::{Result, StoreError};
pub use missions::{Finish, MissionRow};
pub use ops::Stats;
pub use transfer::{push_error, ImportCache};

use sqlx::sqlite::{SqliteConnectOptions, SqliteJournalMode, SqlitePoolOptions, SqliteSynchronous};
use sqlx::SqlitePool;
use std::str::FromStr;
use std::time::Duration;

/// The migrations of `migrations/`, embedded at build time.
pub static MIGRATOR: sqlx::migrate::Migrator = sqlx::migrate!("../migrations");

/// Handle on the database; cheap to clone.
#[derive(Clone, Debug)]
pub struct Store {
    writer: SqlitePool,
    reader: SqlitePool,
    /// The insert batcher of new missions (see [`Store::insert_mission`]).
    inserts: tokio::sync::mpsc::Sender<missions::NewMission>,
    /// Mission results assembled at once (`CONCURRENT_RESULT_READS`).
    reads: std::sync::Arc<tokio::sync::Semaphore>,
}

/// Submissions that may wait for the insert batcher.
const INSERT_QUEUE: usize = 1024;

/// Number of read-only connections for a file database.
const READERS: u32 = 4;

impl Store {
    /// Opens (creating if missing) the database at `url` and applies the migrations.
    pub async fn connect(url: &str) -> Result<Store> {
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
            decisions::backfill_structures(&pool).await?;
            return Ok(Store::new(pool.clone(), pool));
        }
        let writer = SqlitePoolOptions::new()
            .test_before_acquire(false)
            .max_connections(1)
            .idle_timeout(None)
            .max_lifetime(None)
            .connect_with(options.clone())
            .await?;
        MIGRATOR.run(&writer).await?;
        decisions::backfill_structures(&writer).await?;
        let reader = SqlitePoolOptions::new()
            .test_before_acquire(false)
            .min_connections(READERS)
            .max_connections(READERS)
            .idle_timeout(None)
            .connect_with(options.read_only(true))
            .await?;
        Ok(Store::new(writer, reader))
    }

    fn new(writer: SqlitePool, reader: SqlitePool) -> Store {
        let (inserts, rx) = tokio::sync::mpsc::channel(INSERT_QUEUE);
        tokio::spawn(missions::insert_batcher(writer.clone(), rx));
        Store {
            writer,
            reader,
            inserts,
            reads: std::sync::Arc::new(tokio::sync::Semaphore::new(
                mdle_wire::limits::CONCURRENT_RESULT_READS,
            )),
        }
    }

    /// Closes every connection (after checkpointing what the writer can).
    pub async fn close(&self) {
        self.reader.close().await;
        self.writer.close().await;
    }

    /// Checks that the database answers.
    pub async fn ping(&self) -> Result<()> {
        sqlx::query("SELECT 1").execute(&self.reader).await?;
        Ok(())
    }
}
