//! The situation index kept in step with the database (docs/bank.md,
//! "Retrieval by situation"). Every write that makes a skill retrievable or
//! retires one logs the entry's id under a new version of
//! `skill_index_changes` (migrations `0012_skill_index` / `0007_skill_index`);
//! a query reads the version with the entries it found and, when it moved,
//! re-reads the logged entries as they now are and searches again, so
//! another replica's skills are retrievable at once and a retired skill
//! never is.
//!
//! Versions are taken by `UPDATE skill_index_version SET version = version + 1`
//! inside the writing transaction: the row stays locked until that
//! transaction ends (PostgreSQL; SQLite has one writer anyway), so version v
//! is handed out only after version v − 1 committed or rolled back, and a
//! reader that sees version v sees every change up to it.

use super::bank::{EntryRow, ENTRY_COLUMNS};
use super::{Backend, Db};
use crate::store::error::Result;
use crate::store::situations::{Filter, SituationIndex, Skill};
use mdle_wire::api::BankQuery;
use mdle_wire::skill::Situation;
use sqlx::{FromRow, QueryBuilder, Row, Transaction};
use std::collections::HashMap;

/// Logs that the entries `ids` changed as skills (promoted with a situation,
/// or retired), under a new version, in the writing transaction.
pub(super) async fn log_changes(tx: &mut Transaction<'_, Db>, ids: &[i64]) -> Result<()> {
    if ids.is_empty() {
        return Ok(());
    }
    let version: i64 = sqlx::query_scalar(
        "UPDATE skill_index_version SET version = version + 1 WHERE id = 1 RETURNING version",
    )
    .fetch_one(&mut **tx)
    .await?;
    // Bounded: one mission's skills and retirements (MAX_RETIRE and a few).
    for chunk in ids.chunks(500) {
        let mut q = QueryBuilder::<Db>::new("INSERT INTO skill_index_changes (version, entry_id) ");
        q.push_values(chunk, |mut b, id| {
            b.push_bind(version).push_bind(*id);
        });
        q.push(" ON CONFLICT DO NOTHING");
        q.build().execute(&mut **tx).await?;
    }
    Ok(())
}

/// A skill as the index holds it, from a row of
/// `(id, situation, model, kind, alphabet_id, world_id, retired)`; `None`
/// when the entry is retired or has no (readable) situation.
fn skill_of(row: &<Db as sqlx::Database>::Row) -> Result<(i64, Option<(String, Skill)>)> {
    let id: i64 = row.try_get(0)?;
    let text: Option<String> = row.try_get(1)?;
    let retired: Option<i64> = row.try_get(6)?;
    let situation = text.and_then(|t| serde_json::from_str::<Situation>(&t).ok());
    let (Some(s), Some(0)) = (situation, retired) else {
        return Ok((id, None));
    };
    let skill = Skill {
        id,
        readings: s.readings.into(),
        goal_bearing: s.goal_bearing,
        goal_distance: s.goal_distance,
        model: row.try_get::<Option<String>, _>(2)?.unwrap_or_default(),
        kind: row.try_get::<Option<String>, _>(3)?.unwrap_or_default(),
        alphabet_id: row.try_get(4)?,
        world_id: row.try_get(5)?,
    };
    Ok((id, Some((s.layout, skill))))
}

impl Backend {
    /// Brings the situation index up to the database's version: a full load
    /// the first time, then the entries logged since.
    async fn refresh_situations(&self, index: &mut SituationIndex) -> Result<()> {
        let now: i64 = sqlx::query_scalar("SELECT version FROM skill_index_version WHERE id = 1")
            .fetch_one(&self.reader)
            .await?;
        let rows = match index.version {
            Some(v) if v == now => return Ok(()),
            Some(v) => {
                sqlx::query(
                    "SELECT c.entry_id, b.situation, b.model, b.kind, b.alphabet_id, b.world_id, \
                     b.retired FROM skill_index_changes c LEFT JOIN bank_entries b ON b.id = c.entry_id \
                     WHERE c.version > $1 AND c.version <= $2",
                )
                .bind(v)
                .bind(now)
                .fetch_all(&self.reader)
                .await?
            }
            None => {
                // Read after the version: what committed in between is
                // read again with its version's changes, which is harmless
                // (applying is idempotent).
                index.clear();
                sqlx::query(
                    "SELECT id, situation, model, kind, alphabet_id, world_id, retired \
                     FROM bank_entries WHERE situation IS NOT NULL AND retired = 0",
                )
                .fetch_all(&self.reader)
                .await?
            }
        };
        let changes = rows.iter().map(skill_of).collect::<Result<Vec<_>>>()?;
        index.apply(changes);
        index.version = Some(now);
        Ok(())
    }

    /// The entries of the retrievable skills passing `query`'s filters
    /// nearest `s`, nearest first (ties by id), at most `limit`, with a
    /// `tolerance` only those within it. The index is searched first and
    /// the entries found are read with the index's version in the same
    /// statement (one round trip): when that version is the index's, the
    /// answer is the database's; when it moved, the index is refreshed and
    /// searched again, which the database's version then vouches for.
    pub(super) async fn situation_entries(
        &self,
        query: &BankQuery,
        s: &Situation,
        tolerance: Option<f64>,
        limit: usize,
    ) -> Result<Vec<EntryRow>> {
        let mut index = self.situations.lock().await;
        let mut fresh = false;
        if index.version.is_none() {
            self.refresh_situations(&mut index).await?;
            fresh = true;
        }
        let filter = Filter {
            model: query.model.as_deref(),
            kind: query.kind.map(|k| k.as_str()),
            alphabet_id: query.alphabet_id,
            world_id: query.world_id,
        };
        // Bounded: the second pass follows a refresh and is always taken.
        for _ in 0..2 {
            let found = index.nearest(s, &filter, limit, tolerance);
            if found.is_empty() && fresh {
                return Ok(Vec::new());
            }
            if !found.is_empty() {
                let (mut rows, version) = self.entries_with_version(&found).await?;
                if fresh || version == index.version {
                    let rank: HashMap<i64, usize> =
                        found.iter().enumerate().map(|(i, f)| (f.1, i)).collect();
                    rows.sort_by_key(|r| rank.get(&r.id).copied().unwrap_or(usize::MAX));
                    return Ok(rows);
                }
            }
            self.refresh_situations(&mut index).await?;
            fresh = true;
        }
        Ok(Vec::new())
    }

    /// The entries `found` (not retired), with the index version of the
    /// same snapshot (`None` when no row came back).
    async fn entries_with_version(
        &self,
        found: &[(f64, i64)],
    ) -> Result<(Vec<EntryRow>, Option<i64>)> {
        let mut q = QueryBuilder::<Db>::new(format!(
            "SELECT {ENTRY_COLUMNS}, (SELECT version FROM skill_index_version WHERE id = 1) \
             AS index_version FROM bank_entries WHERE retired = 0 AND id IN ("
        ));
        let mut sep = q.separated(", ");
        for f in found {
            sep.push_bind(f.1);
        }
        q.push(")");
        let mut version = None;
        let mut rows = Vec::new();
        for r in q.build().fetch_all(&self.reader).await? {
            version = Some(r.try_get::<i64, _>("index_version")?);
            rows.push(EntryRow::from_row(&r)?);
        }
        Ok((rows, version))
    }
}
