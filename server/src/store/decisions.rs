//! Writing the behavior bank: the decisions of the emergent-behavior rule
//! applied inside a transaction (a promoted candidate is stored, deduplicated
//! by canonical key, or joins the near-duplicate group of an entry of its
//! structure) and logged, for [`Store::apply_decisions`] and for the end of a
//! mission ([`Store::finish_mission`]).

use super::codec::to_json;
use super::error::{Result, StoreError};
use super::Store;
use crate::engine::bank::{structure_of, Candidate, Decision};
use mdle_wire::api::effect_distance;
use mdle_wire::doc::{DecisionReason, Effect};
use sqlx::{Row, Sqlite, SqlitePool, Transaction};

/// The heading intervals, within [-π, π] widened by rounding, that hold every
/// `dtheta` within `half` of `centre` (wrapped): one, or two across ±π.
pub(super) fn heading_intervals(centre: f64, half: f64) -> Vec<(f64, f64)> {
    use std::f64::consts::PI;
    // Effects are wrapped to (-π, π]; the tree's rounding is outward.
    let (lo_all, hi_all) = (-PI - 1e-6, PI + 1e-6);
    if half >= PI {
        return vec![(lo_all, hi_all)];
    }
    // A centre given unwrapped (a `near=` of 10 rad) is the same heading wrapped.
    let centre = PI - (PI - centre).rem_euclid(2.0 * PI);
    let (lo, hi) = (centre - half, centre + half);
    let mut out = vec![(lo.max(lo_all), hi.min(hi_all))];
    if hi > PI {
        out.push((lo_all, hi - 2.0 * PI));
    }
    if lo < -PI {
        out.push((lo + 2.0 * PI, hi_all));
    }
    out
}

/// The entry of the candidate's structure and kind whose effect is nearest
/// the candidate's, among those within its group tolerances: `(id, Θ,
/// distance)`. Read from the R*Tree's box first (`CROSS JOIN` fixes the
/// order: a structure may hold thousands of entries).
async fn group_of(
    tx: &mut Transaction<'_, Sqlite>,
    c: &Candidate,
) -> Result<Option<(i64, f64, f64)>> {
    let [tol_d, tol_t] = c.group;
    if tol_d <= 0.0 && tol_t <= 0.0 {
        return Ok(None);
    }
    let e = &c.effect;
    let me = [e.dx, e.dy, e.dtheta];
    let mut best: Option<(i64, f64, f64)> = None;
    for (t0, t1) in heading_intervals(e.dtheta, tol_t) {
        let rows = sqlx::query(
            "SELECT b.id, b.theta, b.effect FROM bank_effects r CROSS JOIN bank_entries b ON b.id = r.id \
             WHERE r.dx0 <= ? AND r.dx1 >= ? AND r.dy0 <= ? AND r.dy1 >= ? \
             AND r.dth0 <= ? AND r.dth1 >= ? AND b.structure = ?",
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
            let id: i64 = row.get(0);
            let theta: f64 = row.get(1);
            let other: Effect = serde_json::from_str(row.get::<&str, _>(2))
                .map_err(|err| StoreError::Corrupt(format!("bank effect of entry {id}: {err}")))?;
            let o = [other.dx, other.dy, other.dtheta];
            let planar = (o[0] - me[0]).hypot(o[1] - me[1]);
            let turn = effect_distance([0.0, 0.0, o[2]], [0.0, 0.0, me[2]]);
            if planar > tol_d || turn > tol_t {
                continue;
            }
            let d = effect_distance(o, me);
            if best.is_none_or(|(bid, _, bd)| (d, id) < (bd, bid)) {
                best = Some((id, theta, d));
            }
        }
    }
    Ok(best)
}

/// Replaces the body, measures, effect, source and key of entry `id` by the
/// candidate's (a lower Θ now represents it).
async fn replace_body(
    tx: &mut Transaction<'_, Sqlite>,
    id: i64,
    mission_id: i64,
    c: &Candidate,
) -> Result<()> {
    sqlx::query(
        "UPDATE bank_entries SET key = ?, body = ?, performance = ?, theta = ?, effect = ?, \
         interrupts = ?, source_mission = ?, start_state = ?, start_time = ?, \
         end_state = ? WHERE id = ?",
    )
    .bind(&c.key)
    .bind(to_json(&c.body))
    .bind(to_json(&c.performance))
    .bind(c.performance.theta)
    .bind(to_json(&c.effect))
    .bind(to_json(&c.interrupts))
    .bind(mission_id)
    .bind(to_json(&c.start_state))
    .bind(c.start_time)
    .bind(to_json(&c.end_state))
    .bind(id)
    .execute(&mut **tx)
    .await?;
    Ok(())
}

/// Gives every entry stored before near-duplicate groups existed its
/// structure (from its canonical key), in bounded batches.
pub(super) async fn backfill_structures(pool: &SqlitePool) -> Result<()> {
    const BATCH: i64 = 1000;
    // Each pass fills at least one row or ends: at most rows / BATCH + 1 passes.
    loop {
        let rows = sqlx::query("SELECT id, key FROM bank_entries WHERE structure IS NULL LIMIT ?")
            .bind(BATCH)
            .fetch_all(pool)
            .await?;
        if rows.is_empty() {
            return Ok(());
        }
        let mut tx = pool.begin().await?;
        for row in &rows {
            let id: i64 = row.get(0);
            let key: &str = row.get(1);
            sqlx::query("UPDATE bank_entries SET structure = ? WHERE id = ?")
                .bind(structure_of(key))
                .bind(id)
                .execute(&mut *tx)
                .await?;
        }
        tx.commit().await?;
    }
}

/// What became of one decision once applied.
#[derive(Clone, Debug, PartialEq)]
pub struct AppliedDecision {
    /// The decision's reason after deduplication (`promoted` may become `duplicate`).
    pub reason: DecisionReason,
    /// The entry stored or updated.
    pub entry_id: Option<i64>,
}

/// Applies decisions of the bank rule inside `tx`: a `promoted` candidate whose
/// key exists becomes `duplicate` (`times_seen + 1`, the lower Θ kept); one
/// whose structure and effect (within its mission's group tolerances) match an
/// entry becomes `near_duplicate` of the nearest such entry (`times_seen + 1`,
/// the lower Θ represents the group); else it is inserted. Every decision is
/// logged.
pub(super) async fn apply_decisions_tx(
    tx: &mut Transaction<'_, Sqlite>,
    mission_id: i64,
    alphabet_id: Option<i64>,
    world_id: Option<i64>,
    decisions: &[Decision],
) -> Result<Vec<AppliedDecision>> {
    let mut applied = Vec::with_capacity(decisions.len());
    for d in decisions {
        let mut reason = d.reason;
        let mut entry_id = None;
        let mut message = d.message.clone();
        if let (DecisionReason::Promoted, Some(c)) = (d.reason, &d.candidate) {
            let existing = sqlx::query("SELECT id, theta FROM bank_entries WHERE key = ?")
                .bind(&c.key)
                .fetch_optional(&mut **tx)
                .await?;
            let group = match existing {
                Some(_) => None,
                None => group_of(tx, c).await?,
            };
            match (existing, group) {
                (Some(row), _) => {
                    let id: i64 = row.get(0);
                    let theta: f64 = row.get(1);
                    reason = DecisionReason::Duplicate;
                    entry_id = Some(id);
                    let lower = c.performance.theta < theta;
                    message = format!(
                        "same canonical key as bank entry {id}; {}",
                        if lower {
                            "this execution has a lower Θ and replaces its body"
                        } else {
                            "the stored entry keeps its lower or equal Θ"
                        }
                    );
                    sqlx::query("UPDATE bank_entries SET times_seen = times_seen + 1 WHERE id = ?")
                        .bind(id)
                        .execute(&mut **tx)
                        .await?;
                    if lower {
                        replace_body(tx, id, mission_id, c).await?;
                    }
                }
                (None, Some((id, theta, dist))) => {
                    reason = DecisionReason::NearDuplicate;
                    entry_id = Some(id);
                    let lower = c.performance.theta < theta;
                    message = format!(
                        "same structure as bank entry {id}, effect {dist:.3e} from it (within {} and {} rad); {}",
                        c.group[0],
                        c.group[1],
                        if lower {
                            "this execution has a lower Θ and now represents the group"
                        } else {
                            "the representative keeps its lower or equal Θ"
                        }
                    );
                    sqlx::query("UPDATE bank_entries SET times_seen = times_seen + 1 WHERE id = ?")
                        .bind(id)
                        .execute(&mut **tx)
                        .await?;
                    if lower {
                        replace_body(tx, id, mission_id, c).await?;
                    }
                }
                (None, None) => {
                    let id: i64 = sqlx::query_scalar(
                        "INSERT INTO bank_entries (key, kind, name, model, alphabet_id, world_id, body, \
                         performance, theta, effect, interrupts, source_mission, start_state, start_time, \
                         end_state, structure) VALUES (?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?) \
                         RETURNING id",
                    )
                    .bind(&c.key)
                    .bind(d.kind.as_str())
                    .bind(&d.name)
                    .bind(&c.model)
                    .bind(alphabet_id)
                    .bind(world_id)
                    .bind(to_json(&c.body))
                    .bind(to_json(&c.performance))
                    .bind(c.performance.theta)
                    .bind(to_json(&c.effect))
                    .bind(to_json(&c.interrupts))
                    .bind(mission_id)
                    .bind(to_json(&c.start_state))
                    .bind(c.start_time)
                    .bind(to_json(&c.end_state))
                    .bind(&c.structure)
                    .fetch_one(&mut **tx)
                    .await?;
                    entry_id = Some(id);
                }
            }
        }
        sqlx::query(
            "INSERT INTO bank_log (mission_id, kind, name, path, reason, message, entry_id) \
             VALUES (?, ?, ?, ?, ?, ?, ?)",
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

impl Store {
    /// Applies decisions of the bank rule for a stored mission in their own
    /// transaction (the service does it inside [`Store::finish_mission`]).
    pub async fn apply_decisions(
        &self,
        mission_id: i64,
        decisions: &[Decision],
    ) -> Result<Vec<AppliedDecision>> {
        let mut tx = self.writer.begin().await?;
        let row = sqlx::query("SELECT world_id, alphabet_id FROM missions WHERE id = ?")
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
