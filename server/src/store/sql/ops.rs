//! What operations need of the store: counts for `/metrics`, the bank log of a
//! mission by pages, and the repair of missions left `running` without a
//! worker (docs/limits.md, "Faults").

use super::dialect::NOW;
use super::Backend;
use super::Db;
use crate::store::codec::{from_json, from_name, id_cursor, parse_id_cursor};
use crate::store::error::Result;
use crate::store::Stats;
use mdle_wire::api::{BankLogRow, Page};
use mdle_wire::doc::{DecisionReason, EntryKind};
use sqlx::Row;
use std::collections::BTreeMap;

impl Backend {
    /// Missions by status and outcome, bank entries by kind, decisions by reason.
    pub async fn stats(&self) -> Result<Stats> {
        let missions = sqlx::query(
            "SELECT status, outcome, COUNT(*) FROM missions GROUP BY status, outcome \
             ORDER BY status, outcome",
        )
        .fetch_all(&self.reader)
        .await?
        .iter()
        .map(|r| (r.get(0), r.get(1), r.get(2)))
        .collect();
        let bank =
            sqlx::query("SELECT kind, COUNT(*) FROM bank_entries GROUP BY kind ORDER BY kind")
                .fetch_all(&self.reader)
                .await?
                .iter()
                .map(|r| (r.get(0), r.get(1)))
                .collect();
        let decisions =
            sqlx::query("SELECT reason, COUNT(*) FROM bank_log GROUP BY reason ORDER BY reason")
                .fetch_all(&self.reader)
                .await?
                .iter()
                .map(|r| (r.get(0), r.get(1)))
                .collect();
        Ok(Stats {
            missions,
            bank,
            decisions,
        })
    }

    /// One page of the bank log of a mission, in decision order.
    pub async fn bank_log_page(
        &self,
        mission_id: i64,
        limit: u32,
        cursor: Option<&str>,
    ) -> Result<Page<BankLogRow>> {
        let after = cursor.map(parse_id_cursor).transpose()?.unwrap_or(0);
        let rows = sqlx::query(&format!(
            "SELECT {LOG_COLUMNS} FROM bank_log WHERE mission_id = $1 AND id > $2 ORDER BY id LIMIT $3"
        ))
        .bind(mission_id)
        .bind(after)
        .bind(i64::from(limit) + 1)
        .fetch_all(&self.reader)
        .await?;
        let mut items = rows.iter().map(log_row).collect::<Result<Vec<_>>>()?;
        let next = if items.len() > limit as usize {
            items.truncate(limit as usize);
            items.last().map(|r| id_cursor(r.id))
        } else {
            None
        };
        Ok(Page { items, next })
    }

    /// How many decisions of each reason the bank rule took on a mission.
    pub async fn bank_log_summary(&self, mission_id: i64) -> Result<BTreeMap<String, i64>> {
        Ok(sqlx::query(
            "SELECT reason, COUNT(*) FROM bank_log WHERE mission_id = $1 GROUP BY reason",
        )
        .bind(mission_id)
        .fetch_all(&self.reader)
        .await?
        .iter()
        .map(|r| (r.get(0), r.get(1)))
        .collect())
    }

    /// Ids of the missions stored as `running` under `owner`'s lease.
    pub async fn running_missions(&self, owner: &str) -> Result<Vec<i64>> {
        Ok(sqlx::query_scalar(
            "SELECT id FROM missions WHERE status = 'running' AND lease_owner = $1 ORDER BY id",
        )
        .bind(owner)
        .fetch_all(&self.writer)
        .await?)
    }

    /// Ends a mission still `running` that no worker runs any more: `failed`
    /// with `message`, or `cancelled` when `cancelled` is given or a cancel
    /// is recorded for it (`cancel_requested`). `false` if it was not running.
    pub async fn end_orphan(&self, id: i64, cancelled: bool, message: &str) -> Result<bool> {
        let (status, outcome) = if cancelled {
            ("cancelled", "cancelled")
        } else {
            ("failed", "error")
        };
        let r = sqlx::query(&format!(
            "UPDATE missions SET \
             status = CASE WHEN cancel_requested = 1 THEN 'cancelled' ELSE $1 END, \
             outcome = CASE WHEN cancel_requested = 1 THEN 'cancelled' ELSE $2 END, \
             message = CASE WHEN cancel_requested = 1 AND $1 <> 'cancelled' \
             THEN 'cancelled; no worker was running it' ELSE $3 END, \
             finished_at = {NOW}, lease_owner = NULL \
             WHERE id = $4 AND status = 'running'"
        ))
        .bind(status)
        .bind(outcome)
        .bind(message)
        .bind(id)
        .execute(&self.writer)
        .await?;
        Ok(r.rows_affected() == 1)
    }
}

/// The columns of a bank log row, in the order [`log_row`] reads them.
pub(super) const LOG_COLUMNS: &str =
    "id, mission_id, kind, name, path, reason, message, entry_id, created_at";

/// A bank log row selected with [`LOG_COLUMNS`].
pub(super) fn log_row(r: &<Db as sqlx::Database>::Row) -> Result<BankLogRow> {
    Ok(BankLogRow {
        id: r.get(0),
        mission_id: r.get(1),
        kind: from_name("entry kind", r.get(2), EntryKind::parse)?,
        name: r.get(3),
        path: from_json("bank log path", r.get::<&str, _>(4))?,
        reason: from_name("bank log reason", r.get(5), DecisionReason::parse)?,
        message: r.get(6),
        entry_id: r.get(7),
        created_at: r.get(8),
    })
}
