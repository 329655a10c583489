//! The store's SQL, written once for both databases. This module is compiled
//! once per database, as `store::sqlite::sql` and `store::postgres::sql`,
//! each with its own `Db` (the sqlx driver) and `dialect` (the few fragments
//! where SQLite and PostgreSQL differ): every statement is then typed by its
//! own driver, with no generic bounds to carry around.

mod bank;
mod decisions;
mod keys;
mod missions;
mod ops;
mod resources;
mod retention;
mod skill_index;
mod skills;
mod transfer;

#[cfg(test)]
#[allow(unused_imports)] // read by the SQLite instance's tests only
pub(in crate::store) use bank::near_box_sql;
pub(in crate::store) use decisions::backfill_structures;

use super::{dialect, Db};
use crate::store::error::Result;
use crate::store::rows::NewMission;

/// Submissions that may wait for the insert batcher.
const INSERT_QUEUE: usize = 1024;

/// The connections of one database and what the store runs on them.
#[derive(Clone, Debug)]
pub(in crate::store) struct Backend {
    /// Every write (for SQLite a pool of one connection).
    pub(in crate::store) writer: sqlx::Pool<Db>,
    /// Reads (for PostgreSQL the same pool as the writer).
    pub(in crate::store) reader: sqlx::Pool<Db>,
    /// The insert batcher of new missions (see `insert_mission`).
    inserts: tokio::sync::mpsc::Sender<NewMission>,
    /// Mission results assembled at once (`CONCURRENT_RESULT_READS`).
    reads: std::sync::Arc<tokio::sync::Semaphore>,
    /// Whether missions were deleted since the last vacuum (`retention.rs`).
    deleted: std::sync::Arc<std::sync::atomic::AtomicBool>,
    /// The retrievable skills' situations in memory (`skill_index.rs`).
    situations: std::sync::Arc<tokio::sync::Mutex<crate::store::situations::SituationIndex>>,
}

impl Backend {
    /// A backend on open, migrated pools; spawns the insert batcher.
    pub(in crate::store) fn new(writer: sqlx::Pool<Db>, reader: sqlx::Pool<Db>) -> Backend {
        let (inserts, rx) = tokio::sync::mpsc::channel(INSERT_QUEUE);
        tokio::spawn(missions::insert_batcher(writer.clone(), rx));
        Backend {
            writer,
            reader,
            inserts,
            reads: std::sync::Arc::new(tokio::sync::Semaphore::new(
                mdle_wire::limits::CONCURRENT_RESULT_READS,
            )),
            deleted: Default::default(),
            situations: Default::default(),
        }
    }

    /// Closes every connection.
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
