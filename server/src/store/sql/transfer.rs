//! Export and import of the behavior bank (docs/bank.md, "Export and import"):
//! pages of entries with their source documents in id order for the export,
//! and the merge of imported entries by canonical key.

use super::Backend;
use super::{dialect, Db};
use crate::store::codec::{from_json, to_json};
use crate::store::error::{Result, StoreError};
use crate::store::rows::CACHE_MAX;
use crate::store::{push_error, ImportCache};
use dialect::NOW;
use mdle_wire::api::BankEntry;
use mdle_wire::doc::{AlphabetDoc, MissionDoc, WorldDoc};
use mdle_wire::transfer::{ExportEntry, ExportQuery, ImportError, ImportReport};
use sqlx::{Acquire, QueryBuilder, Row};

/// A connection of the database.
type Connection = <Db as sqlx::Database>::Connection;
use std::collections::HashMap;

/// What one imported line did.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Applied {
    Inserted,
    Merged,
    Unchanged,
}

impl Backend {
    /// This store's identity, the `origin` of its exports.
    pub async fn identity(&self) -> Result<String> {
        Ok(sqlx::query_scalar("SELECT id FROM store_identity LIMIT 1")
            .fetch_one(&self.reader)
            .await?)
    }

    /// Up to `limit` entries with id > `after` matching the filters, in id
    /// order, each with its source mission's document.
    pub async fn export_page(
        &self,
        q: &ExportQuery,
        after: i64,
        limit: u32,
    ) -> Result<Vec<(BankEntry, MissionDoc)>> {
        let mut b = QueryBuilder::<Db>::new(
            "SELECT e.id, m.document FROM bank_entries e JOIN missions m ON m.id = e.source_mission \
             WHERE e.id > ",
        );
        b.push_bind(after);
        if let Some(kind) = q.kind {
            b.push(" AND e.kind = ").push_bind(kind.as_str());
        }
        if let Some(model) = &q.model {
            b.push(" AND e.model = ").push_bind(model.clone());
        }
        if let Some(a) = q.alphabet_id {
            b.push(" AND e.alphabet_id = ").push_bind(a);
        }
        if let Some(w) = q.world_id {
            b.push(" AND e.world_id = ").push_bind(w);
        }
        b.push(" ORDER BY e.id LIMIT ").push_bind(i64::from(limit));
        let rows = b.build().fetch_all(&self.reader).await?;
        let mut sources = HashMap::with_capacity(rows.len());
        let mut ids = Vec::with_capacity(rows.len());
        for r in &rows {
            let id: i64 = r.get(0);
            ids.push(id);
            sources.insert(id, from_json::<MissionDoc>("mission document", r.get(1))?);
        }
        let entries = self.bank_entries_by_ids(&ids).await?;
        entries
            .into_iter()
            .map(|e| {
                let src = sources
                    .remove(&e.id)
                    .ok_or_else(|| StoreError::Corrupt(format!("bank entry {} vanished", e.id)))?;
                Ok((e, src))
            })
            .collect()
    }

    /// Applies validated import lines from `origin`, each in its own savepoint
    /// of one transaction: a line that fails changes nothing and is reported,
    /// the others are kept. Lines refused before (by validation) are reported
    /// as they are.
    pub async fn import_batch(
        &self,
        origin: &str,
        lines: Vec<(usize, std::result::Result<ExportEntry, ImportError>)>,
        cache: &mut ImportCache,
        report: &mut ImportReport,
    ) -> Result<()> {
        let own = self.identity().await?;
        let mut tx = self.writer.begin_with(dialect::BEGIN).await?;
        for (line, parsed) in lines {
            report.lines += 1;
            let e = match parsed {
                Ok(e) => e,
                Err(err) => {
                    push_error(report, err);
                    continue;
                }
            };
            if origin == own {
                // This store's own export: every entry is already here.
                report.unchanged += 1;
                continue;
            }
            let mut fresh = ImportCache::default();
            let mut sp = (&mut tx).begin().await?;
            match import_one(&mut sp, origin, &e, cache, &mut fresh).await {
                Ok(applied) => {
                    sp.commit().await?;
                    if cache.worlds.len() + cache.alphabets.len() > CACHE_MAX {
                        *cache = ImportCache::default();
                    }
                    cache.worlds.extend(fresh.worlds);
                    cache.alphabets.extend(fresh.alphabets);
                    match applied {
                        Applied::Inserted => report.inserted += 1,
                        Applied::Merged => report.merged += 1,
                        Applied::Unchanged => report.unchanged += 1,
                    }
                }
                Err(err) => {
                    sp.rollback().await?;
                    push_error(
                        report,
                        ImportError {
                            line,
                            path: None,
                            message: format!("not stored: {err}"),
                        },
                    );
                }
            }
        }
        tx.commit().await?;
        Ok(())
    }
}

/// The id of a stored document equal to `json` in `table`, stored if absent.
async fn by_content(
    conn: &mut Connection,
    table: &str,
    name: &str,
    json: String,
    known: &HashMap<String, i64>,
    fresh: &mut HashMap<String, i64>,
) -> Result<i64> {
    if let Some(id) = known.get(&json).or_else(|| fresh.get(&json)) {
        return Ok(*id);
    }
    let found: Option<i64> = sqlx::query_scalar(&format!(
        "SELECT id FROM {table} WHERE document = $1 ORDER BY id LIMIT 1"
    ))
    .bind(&json)
    .fetch_optional(&mut *conn)
    .await?;
    let id = match found {
        Some(id) => id,
        None => {
            sqlx::query_scalar(&format!(
                "INSERT INTO {table} (name, document) VALUES ($1, $2) RETURNING id"
            ))
            .bind(name)
            .bind(&json)
            .fetch_one(&mut *conn)
            .await?
        }
    };
    fresh.insert(json, id);
    Ok(id)
}

/// Stores the replay document as the entry's source mission (ended, nothing
/// to run), its stored world and alphabet matched by content.
async fn source_mission(
    conn: &mut Connection,
    e: &ExportEntry,
    cache: &ImportCache,
    fresh: &mut ImportCache,
) -> Result<(i64, Option<i64>, Option<i64>)> {
    let world_id = match (&e.world, e.replay.world_id) {
        (Some(w), Some(_)) => Some(world_id(conn, w, cache, fresh).await?),
        _ => None,
    };
    let alphabet_id = match &e.alphabet {
        Some(a) => Some(alphabet_id(conn, a, cache, fresh).await?),
        None => None,
    };
    let mut doc = e.replay.clone();
    doc.world_id = world_id;
    let id: i64 = sqlx::query_scalar(&format!(
        "INSERT INTO missions (name, document, status, outcome, message, world_id, alphabet_id, \
         started_at, finished_at) VALUES ($1, $2, 'succeeded', 'completed', $3, $4, NULL, \
         {NOW}, {NOW}) RETURNING id"
    ))
    .bind(&doc.name)
    .bind(to_json(&doc))
    .bind(format!(
        "imported with bank entry `{}` (not run here: its replay document)",
        e.name
    ))
    .bind(world_id)
    .fetch_one(&mut *conn)
    .await?;
    Ok((id, world_id, alphabet_id))
}

async fn world_id(
    conn: &mut Connection,
    w: &WorldDoc,
    cache: &ImportCache,
    fresh: &mut ImportCache,
) -> Result<i64> {
    by_content(
        conn,
        "worlds",
        &w.name,
        to_json(w),
        &cache.worlds,
        &mut fresh.worlds,
    )
    .await
}

async fn alphabet_id(
    conn: &mut Connection,
    a: &AlphabetDoc,
    cache: &ImportCache,
    fresh: &mut ImportCache,
) -> Result<i64> {
    by_content(
        conn,
        "alphabets",
        &a.name,
        to_json(a),
        &cache.alphabets,
        &mut fresh.alphabets,
    )
    .await
}

/// Merges one entry by canonical key: a new key is stored with the origin's
/// counts; a known key gains the origin's `times_seen` not counted yet and
/// takes the imported execution when its Θ is lower.
async fn import_one(
    conn: &mut Connection,
    origin: &str,
    e: &ExportEntry,
    cache: &ImportCache,
    fresh: &mut ImportCache,
) -> Result<Applied> {
    let counted: Option<i64> = sqlx::query_scalar(
        "SELECT times_seen FROM bank_imports WHERE origin = $1 AND origin_entry = $2",
    )
    .bind(origin)
    .bind(e.origin_id)
    .fetch_optional(&mut *conn)
    .await?;
    let existing = sqlx::query("SELECT id, theta FROM bank_entries WHERE key = $1")
        .bind(&e.core.key)
        .fetch_optional(&mut *conn)
        .await?;
    let seen = e.times_seen.max(1);
    let (entry_id, applied) = match existing {
        None => {
            let (mission, world_id, alphabet_id) = source_mission(conn, e, cache, fresh).await?;
            let id: i64 = sqlx::query_scalar(
                "INSERT INTO bank_entries (key, kind, name, model, alphabet_id, world_id, body, \
                 performance, theta, effect, interrupts, source_mission, start_state, start_time, \
                 end_state, times_seen, times_used) \
                 VALUES ($1, $2, $3, $4, $5, $6, $7, $8, $9, $10, $11, $12, $13, $14, $15, $16, $17) RETURNING id",
            )
            .bind(&e.core.key)
            .bind(e.kind.as_str())
            .bind(&e.name)
            .bind(&e.core.model)
            .bind(alphabet_id)
            .bind(world_id)
            .bind(to_json(&e.core.body))
            .bind(to_json(&e.core.performance))
            .bind(e.core.performance.theta)
            .bind(to_json(&e.core.effect))
            .bind(to_json(&e.core.interrupts))
            .bind(mission)
            .bind(to_json(&e.core.start_state))
            .bind(e.replay.start_time)
            .bind(to_json(&e.core.end_state))
            .bind(seen)
            .bind(e.times_used.max(0))
            .fetch_one(&mut *conn)
            .await?;
            (id, Applied::Inserted)
        }
        Some(row) => {
            let id: i64 = row.get(0);
            let theta: f64 = row.get(1);
            let delta = (seen - counted.unwrap_or(0)).max(0);
            let lower = e.core.performance.theta < theta;
            if delta > 0 {
                sqlx::query("UPDATE bank_entries SET times_seen = times_seen + $1 WHERE id = $2")
                    .bind(delta)
                    .bind(id)
                    .execute(&mut *conn)
                    .await?;
            }
            if lower {
                let (mission, _, _) = source_mission(conn, e, cache, fresh).await?;
                sqlx::query(
                    "UPDATE bank_entries SET body = $1, performance = $2, theta = $3, effect = $4, \
                     interrupts = $5, source_mission = $6, start_state = $7, start_time = $8, \
                     end_state = $9 WHERE id = $10",
                )
                .bind(to_json(&e.core.body))
                .bind(to_json(&e.core.performance))
                .bind(e.core.performance.theta)
                .bind(to_json(&e.core.effect))
                .bind(to_json(&e.core.interrupts))
                .bind(mission)
                .bind(to_json(&e.core.start_state))
                .bind(e.replay.start_time)
                .bind(to_json(&e.core.end_state))
                .bind(id)
                .execute(&mut *conn)
                .await?;
            }
            let applied = if delta > 0 || lower {
                Applied::Merged
            } else {
                Applied::Unchanged
            };
            (id, applied)
        }
    };
    sqlx::query(
        "INSERT INTO bank_imports (origin, origin_entry, entry_id, times_seen) VALUES ($1, $2, $3, $4) \
         ON CONFLICT (origin, origin_entry) DO UPDATE SET entry_id = excluded.entry_id, \
         times_seen = CASE WHEN bank_imports.times_seen > excluded.times_seen \
         THEN bank_imports.times_seen ELSE excluded.times_seen END",
    )
    .bind(origin)
    .bind(e.origin_id)
    .bind(entry_id)
    .bind(seen)
    .execute(&mut *conn)
    .await?;
    Ok(applied)
}
