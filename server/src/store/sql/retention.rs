//! Deleting missions, by request or by the retention policy, and giving the
//! space back (docs/limits.md, "Storage").
//!
//! A deleted mission keeps its row: its document (replays and exports of the
//! entries it promoted read it), its status and times; its result, its
//! compressed parts and its events are removed and `deleted_at` is set, so
//! `source_mission` of its bank entries still names it. Of its bank log, the
//! lines of the entries it promoted stay (`promoted`, and any line naming an
//! entry whose `source_mission` it is); the others — refusals, and
//! duplicates of entries other missions promoted, which those entries'
//! `times_seen` still count — go with its result.
//! Each batch of the sweep is one transaction: a crash in the middle of a
//! sweep loses nothing but the rows of the batches already committed, which
//! were deleted anyway.

use super::Backend;
use super::{dialect, Db};
use crate::store::error::Result;
use crate::store::upkeep::{Deletion, Retention, StorageStats};
use dialect::{AGO, NOW, NOW_MS, SKIP_LOCKED};
use sqlx::{QueryBuilder, Row};
use std::sync::atomic::Ordering;

/// Missions deleted by one transaction of the sweep.
const SWEEP_BATCH: i64 = 100;

/// Batches of one sweep at most (the next sweep goes on).
const SWEEP_BATCHES: usize = 100;

/// What a deletion sets: the row stays, its heavy parts go.
fn tombstone() -> String {
    format!("deleted_at = {NOW}, result = NULL, parts = NULL, idempotency_key = NULL")
}

/// Deletes what goes with the result of the missions `ids` (just marked
/// deleted in `tx`): their events stored before compact results, and the
/// bank log lines that are not of an entry they promoted (module docs).
async fn drop_heavy(tx: &mut sqlx::Transaction<'_, Db>, ids: &[i64]) -> Result<()> {
    for (table, tail) in [
        ("mission_events", ""),
        (
            "bank_log",
            " AND reason <> 'promoted' AND NOT EXISTS (SELECT 1 FROM bank_entries b \
             WHERE b.id = bank_log.entry_id AND b.source_mission = bank_log.mission_id)",
        ),
    ] {
        let mut q = QueryBuilder::<Db>::new(format!("DELETE FROM {table} WHERE mission_id IN ("));
        let mut list = q.separated(", ");
        for id in ids {
            list.push_bind(*id);
        }
        q.push(")").push(tail);
        q.build().execute(&mut **tx).await?;
    }
    Ok(())
}

/// The statuses of an ended mission, as SQL.
const ENDED: &str = "('succeeded', 'failed', 'cancelled')";

impl Backend {
    /// Deletes ended mission `id` (see the module docs); `NotFound` when there is none.
    pub async fn delete_mission(&self, id: i64) -> Result<Deletion> {
        let mut tx = self.writer.begin_with(dialect::BEGIN).await?;
        let done: Option<i64> = sqlx::query_scalar(&format!(
            "UPDATE missions SET {} WHERE id = $1 AND deleted_at IS NULL AND status IN {ENDED} \
             RETURNING id",
            tombstone()
        ))
        .bind(id)
        .fetch_optional(&mut *tx)
        .await?;
        if let Some(id) = done {
            drop_heavy(&mut tx, &[id]).await?;
            tx.commit().await?;
            self.deleted.store(true, Ordering::Relaxed);
            return Ok(Deletion::Deleted);
        }
        tx.rollback().await?;
        let row = sqlx::query("SELECT deleted_at IS NOT NULL FROM missions WHERE id = $1")
            .bind(id)
            .fetch_optional(&self.writer)
            .await?;
        match row {
            None => Err(crate::store::StoreError::NotFound("mission")),
            Some(r) if r.get::<bool, _>(0) => Ok(Deletion::Gone),
            Some(_) => Ok(Deletion::NotEnded),
        }
    }

    /// Takes the store lease `name` for `owner` for `lease_ms` (or renews
    /// it); `false` while another process holds it.
    pub async fn take_lease(&self, name: &str, owner: &str, lease_ms: i64) -> Result<bool> {
        let taken = sqlx::query(&format!(
            "UPDATE store_leases SET owner = $1, until_ms = {NOW_MS} + $2 \
             WHERE name = $3 AND (until_ms < {NOW_MS} OR owner = $4)"
        ))
        .bind(owner)
        .bind(lease_ms)
        .bind(name)
        .bind(owner)
        .execute(&self.writer)
        .await?;
        Ok(taken.rows_affected() == 1)
    }

    /// One sweep of the retention policy: deletes the ended missions it
    /// names, in batches of [`SWEEP_BATCH`] (each its own transaction, the
    /// rows taken `FOR UPDATE SKIP LOCKED` on PostgreSQL, so two replicas
    /// never delete the same row), at most [`SWEEP_BATCHES`] of them.
    /// Returns how many were deleted.
    pub async fn sweep(&self, policy: &Retention) -> Result<u64> {
        if !policy.is_active() {
            return Ok(0);
        }
        let cutoff: Option<String> = match policy.max_age_s {
            Some(s) => Some(
                sqlx::query_scalar(&format!("SELECT {AGO}"))
                    .bind(s)
                    .fetch_one(&self.writer)
                    .await?,
            ),
            None => None,
        };
        // The newest mission past the kept ones: it and older ones go.
        let last: Option<i64> = match policy.max_missions {
            Some(n) => sqlx::query_scalar(
                "SELECT id FROM missions WHERE deleted_at IS NULL ORDER BY id DESC LIMIT 1 OFFSET $1",
            )
            .bind(i64::try_from(n).unwrap_or(i64::MAX))
            .fetch_optional(&self.writer)
            .await?,
            None => None,
        };
        let mut total = 0;
        for _ in 0..SWEEP_BATCHES {
            let n = self
                .sweep_batch(cutoff.as_deref(), last.unwrap_or(0))
                .await?;
            total += n;
            if n < SWEEP_BATCH as u64 {
                break;
            }
        }
        Ok(total)
    }

    /// One transaction of [`Backend::sweep`]: ended missions that finished
    /// before `cutoff` or have an id up to `last`.
    async fn sweep_batch(&self, cutoff: Option<&str>, last: i64) -> Result<u64> {
        let mut tx = self.writer.begin_with(dialect::BEGIN).await?;
        let ids: Vec<i64> = sqlx::query_scalar(&format!(
            "UPDATE missions SET {} WHERE id IN (SELECT id FROM missions \
             WHERE deleted_at IS NULL AND status IN {ENDED} AND (finished_at < $1 OR id <= $2) \
             ORDER BY id LIMIT $3{SKIP_LOCKED}) AND deleted_at IS NULL RETURNING id",
            tombstone()
        ))
        .bind(cutoff)
        .bind(last)
        .bind(SWEEP_BATCH)
        .fetch_all(&mut *tx)
        .await?;
        if !ids.is_empty() {
            drop_heavy(&mut tx, &ids).await?;
        }
        tx.commit().await?;
        if !ids.is_empty() {
            self.deleted.store(true, Ordering::Relaxed);
        }
        Ok(ids.len() as u64)
    }

    /// Gives the pages of deleted rows back to the file system (SQLite's
    /// incremental vacuum; nothing to do on PostgreSQL), when missions were
    /// deleted since the last time; whether it ran.
    pub async fn vacuum(&self) -> Result<bool> {
        if !self.deleted.swap(false, Ordering::Relaxed) {
            return Ok(false);
        }
        for statement in dialect::VACUUM {
            if let Err(e) = sqlx::query(statement).execute(&self.writer).await {
                self.deleted.store(true, Ordering::Relaxed);
                return Err(e.into());
            }
        }
        Ok(true)
    }

    /// The size of the database and the missions it holds.
    pub async fn storage_stats(&self) -> Result<StorageStats> {
        let size = sqlx::query(dialect::SIZE).fetch_one(&self.reader).await?;
        let counts = sqlx::query(
            "SELECT COUNT(*), (SELECT COUNT(*) FROM missions WHERE deleted_at IS NULL) FROM missions",
        )
        .fetch_one(&self.reader)
        .await?;
        let (all, live): (i64, i64) = (counts.get(0), counts.get(1));
        Ok(StorageStats {
            database_bytes: size.get(0),
            free_bytes: size.get(1),
            missions: live,
            deleted: all - live,
        })
    }
}
