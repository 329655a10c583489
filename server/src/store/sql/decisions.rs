//! Writing the behavior bank: the decisions of the emergent-behavior rule
//! applied inside a transaction (the store finds the entry of a promoted
//! candidate's key and the entries of its structure near its effect; the
//! engine's [`bank::place`] decides whether it is a duplicate, a
//! near-duplicate or new) and logged, for [`Store::apply_decisions`] and for the end of a
//! mission ([`Store::finish_mission`]).

use super::Backend;
use super::{dialect, Db};
use crate::engine::bank::{self, structure_of, Candidate, Decision, Found, Placement};
use crate::store::codec::to_json;
use crate::store::error::{Result, StoreError};
use crate::store::rows::heading_intervals;
use crate::store::AppliedDecision;
use dialect::ORDERED_JOIN;
use mdle_wire::doc::{DecisionReason, Effect};
use sqlx::{Row, Transaction};

/// The entry with the candidate's canonical key, if any.
async fn exact_of(tx: &mut Transaction<'_, Db>, c: &Candidate) -> Result<Option<Found>> {
    let row: Option<FoundRow> =
        sqlx::query_as("SELECT id, theta, effect FROM bank_entries WHERE key = $1")
            .bind(&c.core.key)
            .fetch_optional(&mut **tx)
            .await?;
    row.map(FoundRow::found).transpose()
}

/// The entries of the candidate's structure whose effect lies in the box of
/// its group tolerances around its own (for [`bank::place`] to choose from;
/// none when its mission gathers no near-duplicates). Read from the R*Tree's
/// box first (`CROSS JOIN` fixes the order: a structure may hold thousands of
/// entries).
async fn nearby_of(tx: &mut Transaction<'_, Db>, c: &Candidate) -> Result<Vec<Found>> {
    if !c.groups() {
        return Ok(Vec::new());
    }
    let [tol_d, tol_t] = c.group;
    let e = &c.core.effect;
    let mut out = Vec::new();
    for (t0, t1) in heading_intervals(e.dtheta, tol_t) {
        let rows: Vec<FoundRow> = sqlx::query_as(
            &format!("SELECT b.id, b.theta, b.effect FROM bank_effects r {ORDERED_JOIN} bank_entries b ON b.id = r.id \
             WHERE r.dx0 <= $1 AND r.dx1 >= $2 AND r.dy0 <= $3 AND r.dy1 >= $4 \
             AND r.dth0 <= $5 AND r.dth1 >= $6 AND b.structure = $7"),
        )
        .bind(e.dx + tol_d)
        .bind(e.dx - tol_d)
        .bind(e.dy + tol_d)
        .bind(e.dy - tol_d)
        .bind(t1)
        .bind(t0)
        .bind(&c.structure)
        .fetch_all(&mut **tx)
        .await?;
        for row in rows {
            out.push(row.found()?);
        }
    }
    Ok(out)
}

/// With a database shared by replicas, takes (in sorted order, so that two
/// transactions never wait on each other in a cycle) a transaction-scoped
/// advisory lock on the structure of every promoted candidate: the exact
/// dedupe and the near-duplicate search of one structure are then serialized
/// across replicas until the commit. (A key's structure is a function of the
/// key, so two promotions of one program take the same lock; the insert's
/// `ON CONFLICT (key)` is the backstop.) SQLite's single writer serializes
/// them already.
async fn lock_structures(tx: &mut Transaction<'_, Db>, decisions: &[Decision]) -> Result<()> {
    if !dialect::SHARED {
        return Ok(());
    }
    let mut locks: Vec<i64> = decisions
        .iter()
        .filter(|d| d.reason == DecisionReason::Promoted)
        .filter_map(|d| d.candidate.as_ref())
        .map(|c| structure_lock(&c.structure))
        .collect();
    locks.sort_unstable();
    locks.dedup();
    for key in locks {
        sqlx::query("SELECT pg_advisory_xact_lock($1)")
            .bind(key)
            .execute(&mut **tx)
            .await?;
    }
    Ok(())
}

/// The advisory lock of a structure: 64 bits of FNV-1a of its text (a
/// collision only serializes two structures that need not be).
fn structure_lock(structure: &str) -> i64 {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for b in structure.bytes() {
        h ^= u64::from(b);
        h = h.wrapping_mul(0x0100_0000_01b3);
    }
    h as i64
}

/// Counts candidate `c` into entry `id` (one more `times_seen`), and with
/// `replaces` puts `c`'s execution in its place. Shared by exact duplicates
/// and near-duplicates.
async fn join_entry(
    tx: &mut Transaction<'_, Db>,
    id: i64,
    replaces: bool,
    mission_id: i64,
    c: &Candidate,
) -> Result<()> {
    sqlx::query("UPDATE bank_entries SET times_seen = times_seen + 1 WHERE id = $1")
        .bind(id)
        .execute(&mut **tx)
        .await?;
    if replaces {
        replace_body(tx, id, mission_id, c).await?;
    }
    Ok(())
}

/// Replaces the body, measures, effect, source and key of entry `id` by the
/// candidate's (a lower Θ now represents it).
async fn replace_body(
    tx: &mut Transaction<'_, Db>,
    id: i64,
    mission_id: i64,
    c: &Candidate,
) -> Result<()> {
    sqlx::query(
        "UPDATE bank_entries SET key = $1, body = $2, performance = $3, theta = $4, effect = $5, \
         interrupts = $6, source_mission = $7, start_state = $8, start_time = $9, \
         end_state = $10 WHERE id = $11",
    )
    .bind(&c.core.key)
    .bind(to_json(&c.core.body))
    .bind(to_json(&c.core.performance))
    .bind(c.core.performance.theta)
    .bind(to_json(&c.core.effect))
    .bind(to_json(&c.core.interrupts))
    .bind(mission_id)
    .bind(to_json(&c.core.start_state))
    .bind(c.core.start_time)
    .bind(to_json(&c.core.end_state))
    .bind(id)
    .execute(&mut **tx)
    .await?;
    Ok(())
}

/// Stores candidate `c` of decision `d` as a new entry (or counts it into
/// the entry another writer stored with its key meanwhile): its id and
/// `times_seen`.
async fn insert_entry(
    tx: &mut Transaction<'_, Db>,
    d: &Decision,
    c: &Candidate,
    mission_id: i64,
    alphabet_id: Option<i64>,
    world_id: Option<i64>,
) -> Result<(i64, i64)> {
    Ok(sqlx::query_as(
        "INSERT INTO bank_entries (key, kind, name, model, alphabet_id, world_id, body, \
         performance, theta, effect, interrupts, source_mission, start_state, start_time, \
         end_state, structure) VALUES ($1, $2, $3, $4, $5, $6, $7, $8, $9, $10, $11, $12, $13, $14, $15, $16) \
         ON CONFLICT (key) DO UPDATE SET times_seen = bank_entries.times_seen + 1 \
         RETURNING id, times_seen",
    )
    .bind(&c.core.key)
    .bind(d.kind.as_str())
    .bind(&d.name)
    .bind(&c.core.model)
    .bind(alphabet_id)
    .bind(world_id)
    .bind(to_json(&c.core.body))
    .bind(to_json(&c.core.performance))
    .bind(c.core.performance.theta)
    .bind(to_json(&c.core.effect))
    .bind(to_json(&c.core.interrupts))
    .bind(mission_id)
    .bind(to_json(&c.core.start_state))
    .bind(c.core.start_time)
    .bind(to_json(&c.core.end_state))
    .bind(&c.structure)
    .fetch_one(&mut **tx)
    .await?)
}

/// An entry found for a candidate, as read.
#[derive(sqlx::FromRow)]
struct FoundRow {
    id: i64,
    theta: f64,
    effect: String,
}

impl FoundRow {
    fn found(self) -> Result<Found> {
        let effect: Effect = serde_json::from_str(&self.effect).map_err(|err| {
            StoreError::Corrupt(format!("bank effect of entry {}: {err}", self.id))
        })?;
        Ok(Found {
            id: self.id,
            theta: self.theta,
            effect,
        })
    }
}

/// Gives every entry without a structure (stored before near-duplicate
/// groups existed, or cleared by a migration that changed its definition)
/// its structure from its canonical key, in bounded batches.
pub(in crate::store) async fn backfill_structures(pool: &sqlx::Pool<Db>) -> Result<()> {
    const BATCH: i64 = 1000;
    // Each pass fills at least one row or ends: at most rows / BATCH + 1 passes.
    loop {
        let rows = sqlx::query("SELECT id, key FROM bank_entries WHERE structure IS NULL LIMIT $1")
            .bind(BATCH)
            .fetch_all(pool)
            .await?;
        if rows.is_empty() {
            return Ok(());
        }
        let mut tx = pool.begin_with(dialect::BEGIN).await?;
        for row in &rows {
            let id: i64 = row.get(0);
            let key: &str = row.get(1);
            sqlx::query("UPDATE bank_entries SET structure = $1 WHERE id = $2")
                .bind(structure_of(key))
                .bind(id)
                .execute(&mut *tx)
                .await?;
        }
        tx.commit().await?;
    }
}

/// Applies decisions of the bank rule inside `tx`: for a `promoted`
/// candidate the store finds the entry of its key and the entries of its
/// structure near its effect, [`bank::place`] decides (`duplicate`,
/// `near_duplicate` of the nearest, or new) and the store writes it. Every
/// decision is logged.
pub(super) async fn apply_decisions_tx(
    tx: &mut Transaction<'_, Db>,
    mission_id: i64,
    alphabet_id: Option<i64>,
    world_id: Option<i64>,
    decisions: &[Decision],
) -> Result<Vec<AppliedDecision>> {
    lock_structures(tx, decisions).await?;
    let mut applied = Vec::with_capacity(decisions.len());
    for d in decisions {
        let mut reason = d.reason;
        let mut entry_id = None;
        let mut message = d.message.clone();
        if let (DecisionReason::Promoted, Some(c)) = (d.reason, &d.candidate) {
            let exact = exact_of(tx, c).await?;
            let nearby = match exact {
                Some(_) => Vec::new(),
                None => nearby_of(tx, c).await?,
            };
            match bank::place(c, exact.as_ref(), &nearby) {
                Placement::Join {
                    id,
                    reason: r,
                    replaces,
                    message: m,
                } => {
                    join_entry(tx, id, replaces, mission_id, c).await?;
                    (reason, message, entry_id) = (r, m, Some(id));
                }
                Placement::New => {
                    let (id, seen) =
                        insert_entry(tx, d, c, mission_id, alphabet_id, world_id).await?;
                    if seen > 1 {
                        // Another writer stored the key first (the backstop of the lock).
                        (reason, message) = bank::stored_meanwhile(id);
                    }
                    entry_id = Some(id);
                }
            }
        }
        sqlx::query(
            "INSERT INTO bank_log (mission_id, kind, name, path, reason, message, entry_id) \
             VALUES ($1, $2, $3, $4, $5, $6, $7)",
        )
        .bind(mission_id)
        .bind(d.kind.as_str())
        .bind(&d.name)
        .bind(to_json(&d.path))
        .bind(reason.as_str())
        .bind(&message)
        .bind(entry_id)
        .execute(&mut **tx)
        .await?;
        applied.push(AppliedDecision { reason, entry_id });
    }
    Ok(applied)
}

impl Backend {
    /// Applies decisions of the bank rule for a stored mission in their own
    /// transaction (the service does it inside [`Store::finish_mission`]).
    pub async fn apply_decisions(
        &self,
        mission_id: i64,
        decisions: &[Decision],
    ) -> Result<Vec<AppliedDecision>> {
        let mut tx = self.writer.begin_with(dialect::BEGIN).await?;
        let row = sqlx::query("SELECT world_id, alphabet_id FROM missions WHERE id = $1")
            .bind(mission_id)
            .fetch_optional(&mut *tx)
            .await?
            .ok_or(StoreError::NotFound("mission"))?;
        let applied =
            apply_decisions_tx(&mut tx, mission_id, row.get(1), row.get(0), decisions).await?;
        tx.commit().await?;
        Ok(applied)
    }
}
