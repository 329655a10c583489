//! Writing the behavior bank: the decisions of the emergent-behavior rule
//! applied inside a transaction (a promoted candidate is stored or deduplicated
//! by canonical key) and logged, for [`Store::apply_decisions`] and for the end
//! of a mission ([`Store::finish_mission`]).

use super::codec::to_json;
use super::error::{Result, StoreError};
use super::Store;
use crate::engine::bank::Decision;
use mdle_wire::doc::DecisionReason;
use sqlx::{Row, Sqlite, Transaction};

/// What became of one decision once applied.
#[derive(Clone, Debug, PartialEq)]
pub struct AppliedDecision {
    /// The decision's reason after deduplication (`promoted` may become `duplicate`).
    pub reason: DecisionReason,
    /// The entry stored or updated.
    pub entry_id: Option<i64>,
}

/// Applies decisions of the bank rule inside `tx`: a `promoted` candidate whose
/// key exists becomes `duplicate` (`times_seen + 1`, the lower Θ kept), else it
/// is inserted; every decision is logged.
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
            match existing {
                Some(row) => {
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
                        sqlx::query(
                            "UPDATE bank_entries SET body = ?, performance = ?, theta = ?, effect = ?, \
                             interrupts = ?, source_mission = ?, start_state = ?, start_time = ?, \
                             end_state = ? WHERE id = ?",
                        )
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
                    }
                }
                None => {
                    let id: i64 = sqlx::query_scalar(
                        "INSERT INTO bank_entries (key, kind, name, model, alphabet_id, world_id, body, \
                         performance, theta, effect, interrupts, source_mission, start_state, start_time, \
                         end_state) VALUES (?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?) RETURNING id",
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
