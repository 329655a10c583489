//! Reading the behavior bank (docs/bank.md): its entries, deduplicated by canonical
//! key, and the bank log of every decision of the emergent-behavior rule (both
//! written by [`super::decisions`]).

use super::ops::{log_row, LOG_COLUMNS};
use super::Backend;
use super::{dialect, Db};
use crate::engine::document::PoolEntry;
use crate::store::codec::{
    from_json, from_name, id_cursor, parse_id_cursor, parse_theta_cursor, theta_cursor,
};
use crate::store::error::{Result, StoreError};
use crate::store::rows::heading_intervals;
use mdle_wire::api::{effect_distance, BankEntry, BankLogRow, BankQuery, BankSort, Page};
use mdle_wire::doc::{Effect, EntryCore, EntryKind};
use serde::Serialize;
use serde_json::value::RawValue;
use sqlx::{QueryBuilder, Row};

/// The box query of `near=` (its bounds and filters follow). For SQLite
/// `CROSS JOIN` (`dialect::ORDERED_JOIN`) fixes the join order: the R*Tree's box first, then each entry by its
/// id. With a plain join and a `model` filter SQLite walks the model's index
/// (every entry of the model) and probes the tree once per row, seconds at
/// 100 000 entries.
pub(in crate::store) fn near_box_sql() -> String {
    format!(
        "SELECT b.id, b.effect FROM bank_effects e {} bank_entries b ON b.id = e.id WHERE e.dx0 <= ",
        dialect::ORDERED_JOIN
    )
}

/// Half-width of the first box `near=` reads without a tolerance.
pub const NEAR_START: f64 = 0.25;
/// A box of this half-width holds every effect (displacements are bounded by
/// twice the largest coordinate, 2e7, and headings by π).
const NEAR_ALL: f64 = 1e8;
/// Doublings from [`NEAR_START`] to [`NEAR_ALL`], and one more.
const NEAR_PASSES: usize = 30;

#[derive(sqlx::FromRow)]
pub(super) struct EntryRow {
    pub(super) id: i64,
    kind: String,
    name: String,
    key: String,
    model: String,
    alphabet_id: Option<i64>,
    world_id: Option<i64>,
    body: String,
    performance: String,
    effect: String,
    interrupts: String,
    source_mission: i64,
    start_state: String,
    start_time: f64,
    end_state: String,
    times_seen: i64,
    times_used: i64,
    created_at: String,
    theta: f64,
    situation: Option<String>,
    gain_sum: f64,
    gain_uses: i64,
    retired: i64,
}

pub(super) const ENTRY_COLUMNS: &str = "id, kind, name, key, model, alphabet_id, world_id, body, performance, \
     effect, interrupts, source_mission, start_state, start_time, end_state, times_seen, times_used, \
     created_at, theta, situation, gain_sum, gain_uses, retired";

impl EntryRow {
    /// The mean measured gain, if the skill was used.
    fn gain(&self) -> Option<f64> {
        (self.gain_uses > 0).then(|| self.gain_sum / self.gain_uses as f64)
    }
}

impl EntryRow {
    pub(super) fn entry(self) -> Result<BankEntry> {
        let gain = self.gain();
        Ok(BankEntry {
            id: self.id,
            kind: from_name("entry kind", &self.kind, EntryKind::parse)?,
            name: self.name,
            alphabet_id: self.alphabet_id,
            world_id: self.world_id,
            source_mission: self.source_mission,
            times_seen: self.times_seen,
            times_used: self.times_used,
            gain,
            retired: self.retired != 0,
            situation: match &self.situation {
                Some(t) => Some(from_json("bank situation", t)?),
                None => None,
            },
            created_at: self.created_at,
            core: EntryCore {
                key: self.key,
                model: self.model,
                body: from_json("bank body", &self.body)?,
                performance: from_json("bank performance", &self.performance)?,
                effect: from_json("bank effect", &self.effect)?,
                interrupts: from_json("bank interrupts", &self.interrupts)?,
                start_state: from_json("bank start state", &self.start_state)?,
                start_time: self.start_time,
                end_state: from_json("bank end state", &self.end_state)?,
            },
        })
    }
}

/// A bank entry as served: the stored JSON columns are copied, not decoded and
/// encoded again. Same fields, same order as [`BankEntry`], hence the same JSON
/// (the columns hold what `serde_json` wrote of those types).
#[derive(Serialize)]
struct RawEntry<'a> {
    id: i64,
    kind: &'a str,
    name: &'a str,
    key: &'a str,
    model: &'a str,
    alphabet_id: Option<i64>,
    world_id: Option<i64>,
    body: &'a RawValue,
    performance: &'a RawValue,
    effect: &'a RawValue,
    interrupts: &'a RawValue,
    source_mission: i64,
    start_state: &'a RawValue,
    start_time: f64,
    end_state: &'a RawValue,
    times_seen: i64,
    times_used: i64,
    created_at: &'a str,
    situation: Option<&'a RawValue>,
    gain: Option<f64>,
    retired: bool,
}

/// Checks that a stored column is one JSON value (a scan, no decoding into types).
fn raw<'a>(what: &str, text: &'a str) -> Result<&'a RawValue> {
    serde_json::from_str(text).map_err(|e| StoreError::Corrupt(format!("{what}: {e}")))
}

impl EntryRow {
    /// Appends the entry's JSON to `out`.
    fn write_json(&self, out: &mut Vec<u8>) -> Result<()> {
        if EntryKind::parse(&self.kind).is_none() {
            return Err(StoreError::Corrupt(format!("entry kind {}", self.kind)));
        }
        let e = RawEntry {
            id: self.id,
            kind: &self.kind,
            name: &self.name,
            key: &self.key,
            model: &self.model,
            alphabet_id: self.alphabet_id,
            world_id: self.world_id,
            body: raw("bank body", &self.body)?,
            performance: raw("bank performance", &self.performance)?,
            effect: raw("bank effect", &self.effect)?,
            interrupts: raw("bank interrupts", &self.interrupts)?,
            source_mission: self.source_mission,
            start_state: raw("bank start state", &self.start_state)?,
            start_time: self.start_time,
            end_state: raw("bank end state", &self.end_state)?,
            times_seen: self.times_seen,
            times_used: self.times_used,
            created_at: &self.created_at,
            situation: match &self.situation {
                Some(t) => Some(raw("bank situation", t)?),
                None => None,
            },
            gain: self.gain(),
            retired: self.retired != 0,
        };
        serde_json::to_writer(out, &e).map_err(|e| StoreError::Corrupt(format!("bank entry: {e}")))
    }
}

/// A page of typed entries from its rows (what [`page_json`] serves as text).
pub(super) fn entries_page(rows: Vec<EntryRow>, next: Option<String>) -> Result<Page<BankEntry>> {
    Ok(Page {
        items: rows
            .into_iter()
            .map(EntryRow::entry)
            .collect::<Result<_>>()?,
        next,
    })
}

/// A page of entries as JSON text (`{"items": [...], "next": ...}`), each
/// entry written from its stored JSON columns without decoding them.
pub(super) fn page_json(rows: &[EntryRow], next: Option<&str>) -> Result<Vec<u8>> {
    let mut out = Vec::with_capacity(256 + 1024 * rows.len());
    out.extend_from_slice(b"{\"items\":[");
    for (i, r) in rows.iter().enumerate() {
        if i > 0 {
            out.push(b',');
        }
        r.write_json(&mut out)?;
    }
    out.extend_from_slice(b"],\"next\":");
    serde_json::to_writer(&mut out, &next)
        .map_err(|e| StoreError::Corrupt(format!("cursor: {e}")))?;
    out.push(b'}');
    Ok(out)
}

impl Backend {
    /// One bank entry.
    pub async fn bank_entry(&self, id: i64) -> Result<BankEntry> {
        let sql = format!("SELECT {ENTRY_COLUMNS} FROM bank_entries WHERE id = $1");
        let row: Option<EntryRow> = sqlx::query_as(&sql)
            .bind(id)
            .fetch_optional(&self.reader)
            .await?;
        row.ok_or(StoreError::NotFound("bank entry"))?.entry()
    }

    /// One bank entry as JSON text, ready to serve (same document as
    /// [`Store::bank_entry`], without decoding the stored JSON).
    pub async fn bank_entry_json(&self, id: i64) -> Result<Vec<u8>> {
        let sql = format!("SELECT {ENTRY_COLUMNS} FROM bank_entries WHERE id = $1");
        let row: Option<EntryRow> = sqlx::query_as(&sql)
            .bind(id)
            .fetch_optional(&self.reader)
            .await?;
        let mut out = Vec::with_capacity(1024);
        row.ok_or(StoreError::NotFound("bank entry"))?
            .write_json(&mut out)?;
        Ok(out)
    }

    /// Bank entries by id, in id order (unknown ids are left out).
    pub async fn bank_entries_by_ids(&self, ids: &[i64]) -> Result<Vec<BankEntry>> {
        if ids.is_empty() {
            return Ok(Vec::new());
        }
        let mut q = QueryBuilder::<Db>::new(format!(
            "SELECT {ENTRY_COLUMNS} FROM bank_entries WHERE id IN ("
        ));
        let mut sep = q.separated(", ");
        for id in ids {
            sep.push_bind(*id);
        }
        q.push(") ORDER BY id");
        let rows: Vec<EntryRow> = q.build_query_as().fetch_all(&self.reader).await?;
        rows.into_iter().map(EntryRow::entry).collect()
    }

    /// Browses the bank with filters, a sort and a cursor.
    pub async fn bank(&self, query: &BankQuery, limit: u32) -> Result<Page<BankEntry>> {
        let (rows, next) = self.bank_rows(query, limit).await?;
        entries_page(rows, next)
    }

    /// [`Store::bank`] as JSON text of the page, ready to serve.
    pub async fn bank_json(&self, query: &BankQuery, limit: u32) -> Result<Vec<u8>> {
        let (rows, next) = self.bank_rows(query, limit).await?;
        page_json(&rows, next.as_deref())
    }

    /// The rows of one page and the cursor of the next.
    async fn bank_rows(
        &self,
        query: &BankQuery,
        limit: u32,
    ) -> Result<(Vec<EntryRow>, Option<String>)> {
        let sort = query.sort.unwrap_or_default();
        let mut q = QueryBuilder::<Db>::new(format!(
            "SELECT {ENTRY_COLUMNS} FROM bank_entries WHERE 1 = 1"
        ));
        if let Some(kind) = query.kind {
            q.push(" AND kind = ").push_bind(kind.as_str());
        }
        if let Some(model) = &query.model {
            q.push(" AND model = ").push_bind(model.clone());
        }
        if let Some(a) = query.alphabet_id {
            q.push(" AND alphabet_id = ").push_bind(a);
        }
        if let Some(w) = query.world_id {
            q.push(" AND world_id = ").push_bind(w);
        }
        match (sort, query.cursor.as_deref()) {
            (BankSort::CreatedAt, Some(c)) => {
                q.push(" AND id < ").push_bind(parse_id_cursor(c)?);
            }
            (BankSort::Theta, Some(c)) => {
                let (theta, id) = parse_theta_cursor(c)?;
                // A row value, which SQLite turns into a seek on the (…, theta, id)
                // index; the equivalent `theta > ? OR (theta = ? AND id > ?)` is
                // planned as a walk of the index from its start.
                q.push(" AND (theta, id) > (")
                    .push_bind(theta)
                    .push(", ")
                    .push_bind(id)
                    .push(")");
            }
            (_, None) => {}
        }
        q.push(match sort {
            BankSort::CreatedAt => " ORDER BY id DESC",
            BankSort::Theta => " ORDER BY theta, id",
        });
        q.push(" LIMIT ").push_bind(i64::from(limit) + 1);
        let mut rows: Vec<EntryRow> = q.build_query_as().fetch_all(&self.reader).await?;
        let next = if rows.len() > limit as usize {
            rows.truncate(limit as usize);
            rows.last().map(|r| match sort {
                BankSort::CreatedAt => id_cursor(r.id),
                BankSort::Theta => theta_cursor(r.theta, r.id),
            })
        } else {
            None
        };
        Ok((rows, next))
    }

    /// `GET /v1/bank?near=`: the entries passing the query's filters whose
    /// effect is nearest `near` ([`effect_distance`]), nearest first (ties by
    /// id), at most `limit`, and with a `tolerance` only those within it;
    /// one page (`next` is null). Served from the R*Tree of effects: a box of
    /// half-width r around `near` is read, r doubling from [`NEAR_START`]
    /// until it holds `limit` entries within r or covers every effect.
    pub async fn bank_near_json(
        &self,
        query: &BankQuery,
        near: [f64; 3],
        tolerance: Option<f64>,
        limit: u32,
    ) -> Result<Vec<u8>> {
        let rows = self.bank_near_rows(query, near, tolerance, limit).await?;
        page_json(&rows, None)
    }

    /// [`Store::bank_near_json`] as typed entries (for the pages).
    pub async fn bank_near(
        &self,
        query: &BankQuery,
        near: [f64; 3],
        tolerance: Option<f64>,
        limit: u32,
    ) -> Result<Page<BankEntry>> {
        let rows = self.bank_near_rows(query, near, tolerance, limit).await?;
        entries_page(rows, None)
    }

    /// The rows of [`Store::bank_near_json`], nearest first.
    async fn bank_near_rows(
        &self,
        query: &BankQuery,
        near: [f64; 3],
        tolerance: Option<f64>,
        limit: u32,
    ) -> Result<Vec<EntryRow>> {
        let limit = limit as usize;
        let mut r = tolerance.unwrap_or(NEAR_START);
        let mut found: Vec<(f64, i64)> = Vec::new();
        // Bounded: r doubles from NEAR_START up to NEAR_ALL at most.
        for _ in 0..NEAR_PASSES {
            found = self.near_box(query, near, r).await?;
            let enough = found.len() >= limit;
            if tolerance.is_some() || enough || r >= NEAR_ALL {
                break;
            }
            r *= 2.0;
        }
        found.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
        found.truncate(limit);
        let ids: Vec<i64> = found.iter().map(|f| f.1).collect();
        let mut rows: Vec<EntryRow> = Vec::new();
        if !ids.is_empty() {
            let mut q = QueryBuilder::<Db>::new(format!(
                "SELECT {ENTRY_COLUMNS} FROM bank_entries WHERE id IN ("
            ));
            let mut sep = q.separated(", ");
            for id in &ids {
                sep.push_bind(*id);
            }
            q.push(")");
            rows = q.build_query_as().fetch_all(&self.reader).await?;
            let rank: std::collections::HashMap<i64, usize> =
                ids.iter().enumerate().map(|(i, id)| (*id, i)).collect();
            rows.sort_by_key(|r| rank.get(&r.id).copied().unwrap_or(usize::MAX));
        }
        Ok(rows)
    }

    /// `(distance, id)` of the entries passing the filters whose effect lies
    /// within distance `r` of `near` (read from the box of half-width r).
    async fn near_box(&self, query: &BankQuery, near: [f64; 3], r: f64) -> Result<Vec<(f64, i64)>> {
        let mut out: Vec<(f64, i64)> = Vec::new();
        for (t0, t1) in heading_intervals(near[2], r) {
            let mut q = QueryBuilder::<Db>::new(near_box_sql());
            q.push_bind(near[0] + r)
                .push(" AND e.dx1 >= ")
                .push_bind(near[0] - r)
                .push(" AND e.dy0 <= ")
                .push_bind(near[1] + r)
                .push(" AND e.dy1 >= ")
                .push_bind(near[1] - r)
                .push(" AND e.dth0 <= ")
                .push_bind(t1)
                .push(" AND e.dth1 >= ")
                .push_bind(t0);
            if let Some(kind) = query.kind {
                q.push(" AND b.kind = ").push_bind(kind.as_str());
            }
            if let Some(model) = &query.model {
                q.push(" AND b.model = ").push_bind(model.clone());
            }
            if let Some(a) = query.alphabet_id {
                q.push(" AND b.alphabet_id = ").push_bind(a);
            }
            if let Some(w) = query.world_id {
                q.push(" AND b.world_id = ").push_bind(w);
            }
            let rows = q.build().fetch_all(&self.reader).await?;
            for row in rows {
                let id: i64 = row.get(0);
                let e: Effect = serde_json::from_str(row.get::<&str, _>(1)).map_err(|err| {
                    StoreError::Corrupt(format!("bank effect of entry {id}: {err}"))
                })?;
                let d = effect_distance([e.dx, e.dy, e.dtheta], near);
                // Two heading intervals never overlap: no entry is read twice.
                if d <= r {
                    out.push((d, id));
                }
            }
        }
        Ok(out)
    }

    /// Up to `limit` entries of a model, lowest Θ first, for a planner.
    pub async fn bank_pool(&self, model: &str, limit: u32) -> Result<Vec<PoolEntry>> {
        let sql = format!(
            "SELECT {ENTRY_COLUMNS} FROM bank_entries WHERE model = $1 AND situation IS NULL AND retired = 0 \
             ORDER BY theta, id LIMIT $2"
        );
        let rows: Vec<EntryRow> = sqlx::query_as(&sql)
            .bind(model)
            .bind(i64::from(limit))
            .fetch_all(&self.reader)
            .await?;
        rows.into_iter()
            .map(|r| {
                let e = r.entry()?;
                Ok(PoolEntry {
                    id: e.id,
                    kind: e.kind,
                    body: e.core.body,
                    effect: e.core.effect,
                    performance: e.core.performance,
                })
            })
            .collect()
    }

    /// The bank log of a mission, in order.
    pub async fn bank_log(&self, mission_id: i64) -> Result<Vec<BankLogRow>> {
        let rows = sqlx::query(&format!(
            "SELECT {LOG_COLUMNS} FROM bank_log WHERE mission_id = $1 ORDER BY id"
        ))
        .bind(mission_id)
        .fetch_all(&self.reader)
        .await?;
        rows.iter().map(log_row).collect()
    }

    /// Number of bank entries.
    pub async fn count_bank(&self) -> Result<i64> {
        Ok(sqlx::query_scalar("SELECT COUNT(*) FROM bank_entries")
            .fetch_one(&self.reader)
            .await?)
    }
}
