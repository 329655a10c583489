//! Skills in the store (docs/bank.md, "Skills"): the situation of each
//! promoted skill, the gains its uses measured, the bounded library per
//! model and sensor layout (what falls out is `retired`), the skills offered
//! to a planner, and retrieval by situation (`GET /v1/bank?situation=`).

use super::bank::{page_json, EntryRow, ENTRY_COLUMNS};
use super::skill_index::log_changes;
use super::Backend;
use super::Db;
use crate::engine::bank::Decision;
use crate::engine::document::SkillEntry;
use crate::store::codec::to_json;
use crate::store::error::Result;
use crate::store::AppliedDecision;
use mdle_wire::api::{BankEntry, BankQuery, Page};
use mdle_wire::doc::{DecisionReason, EntryKind, Execution};
use mdle_wire::limits::DEFAULT_SKILL_LIBRARY;
use mdle_wire::skill::Situation;
use sqlx::{Row, Transaction};
use std::collections::BTreeSet;

/// The rank of a skill in its library, best first: mean measured gain (0
/// before its first measured use, so that a new skill ranks with the
/// neutral ones and above those that lost), then uses, then the newest.
const RANK: &str = "(CASE WHEN gain_uses > 0 THEN gain_sum / gain_uses ELSE 0 END) DESC, \
     times_used DESC, id DESC";

/// Most skills one mission's end retires (a mission adds a few).
const MAX_RETIRE: i64 = 1000;

/// After the decisions of mission `mission_id` are applied, in the same
/// transaction: the measured gains of the skills its planner ran, the
/// situation of each skill it promoted, and the library bound of each
/// model and layout it touched.
pub(super) async fn record_skills_tx(
    tx: &mut Transaction<'_, Db>,
    mission_id: i64,
    execution: Option<&Execution>,
    decisions: &[Decision],
    applied: &[AppliedDecision],
) -> Result<()> {
    let Some(rep) = execution.and_then(|e| e.planner.as_ref()) else {
        return Ok(());
    };
    for i in &rep.partial_plans_info {
        if let (Some(id), Some(g)) = (i.bank, i.gain) {
            if g.is_finite() {
                sqlx::query(
                    "UPDATE bank_entries SET gain_sum = gain_sum + $1, gain_uses = gain_uses + 1 \
                     WHERE id = $2 AND situation IS NOT NULL",
                )
                .bind(g)
                .bind(id)
                .execute(&mut **tx)
                .await?;
            }
        }
    }
    let mut touched: BTreeSet<(String, String)> = BTreeSet::new();
    let mut changed: Vec<i64> = Vec::new();
    for (d, a) in decisions.iter().zip(applied) {
        let kept = matches!(
            a.reason,
            DecisionReason::Promoted | DecisionReason::Duplicate | DecisionReason::NearDuplicate
        );
        let (Some(id), Some(c), true) = (a.entry_id, &d.candidate, kept) else {
            continue;
        };
        if d.kind != EntryKind::PartialPlan || d.path.len() != 2 {
            continue;
        }
        let Some(span) = rep
            .skills
            .iter()
            .find(|s| s.partial_plans.as_slice() == d.path.as_slice())
        else {
            continue;
        };
        let s = &span.situation;
        let set = sqlx::query(
            "UPDATE bank_entries SET situation = $1, layout = $2 \
             WHERE id = $3 AND situation IS NULL",
        )
        .bind(to_json(s))
        .bind(&s.layout)
        .bind(id)
        .execute(&mut **tx)
        .await?;
        if set.rows_affected() == 1 {
            changed.push(id);
        }
        touched.insert((c.core.model.clone(), s.layout.clone()));
    }
    let cap = rep.skill_library.unwrap_or(DEFAULT_SKILL_LIBRARY);
    for (model, layout) in touched {
        changed.extend(retire_beyond(tx, mission_id, &model, &layout, cap).await?);
    }
    log_changes(tx, &changed).await
}

/// Retires the skills of (model, layout) ranked below the first `cap`: each
/// is marked, leaves the situation index and gets a bank log line (reason
/// `retired`) under the mission whose end pushed it out. Returns their ids.
async fn retire_beyond(
    tx: &mut Transaction<'_, Db>,
    mission_id: i64,
    model: &str,
    layout: &str,
    cap: u32,
) -> Result<Vec<i64>> {
    let rows = sqlx::query(&format!(
        "SELECT id, name FROM bank_entries WHERE model = $1 AND layout = $2 AND retired = 0 \
         ORDER BY {RANK} LIMIT $3 OFFSET $4"
    ))
    .bind(model)
    .bind(layout)
    .bind(MAX_RETIRE)
    .bind(i64::from(cap))
    .fetch_all(&mut **tx)
    .await?;
    let mut retired = Vec::with_capacity(rows.len());
    for row in rows {
        let id: i64 = row.get(0);
        retired.push(id);
        let name: String = row.get(1);
        sqlx::query("UPDATE bank_entries SET retired = 1 WHERE id = $1")
            .bind(id)
            .execute(&mut **tx)
            .await?;
        sqlx::query(
            "INSERT INTO bank_log (mission_id, kind, name, path, reason, message, entry_id) \
             VALUES ($1, $2, $3, $4, $5, $6, $7)",
        )
        .bind(mission_id)
        .bind(EntryKind::PartialPlan.as_str())
        .bind(&name)
        .bind("[]")
        .bind(DecisionReason::Retired.as_str())
        .bind(format!(
            "the library of {model} with {layout} keeps {cap} skills, ranked by measured gain and use: this one fell out (kept, no longer retrieved)"
        ))
        .bind(id)
        .execute(&mut **tx)
        .await?;
    }
    Ok(retired)
}

impl Backend {
    /// Up to `limit` skills of a model and sensor layout, not retired, best
    /// ranked first (mean measured gain, uses, newest), for a planner.
    pub async fn skill_pool(
        &self,
        model: &str,
        layout: &str,
        limit: u32,
    ) -> Result<Vec<SkillEntry>> {
        let sql = format!(
            "SELECT {ENTRY_COLUMNS} FROM bank_entries \
             WHERE model = $1 AND layout = $2 AND retired = 0 ORDER BY {RANK} LIMIT $3"
        );
        let rows: Vec<EntryRow> = sqlx::query_as(&sql)
            .bind(model)
            .bind(layout)
            .bind(i64::from(limit))
            .fetch_all(&self.reader)
            .await?;
        let mut out = Vec::with_capacity(rows.len());
        for r in rows {
            let e = r.entry()?;
            let Some(situation) = e.situation else {
                continue;
            };
            out.push(SkillEntry {
                id: e.id,
                name: e.name,
                body: e.core.body,
                situation,
                effect: e.core.effect,
                performance: e.core.performance,
                gain: e.gain,
            });
        }
        Ok(out)
    }

    /// `GET /v1/bank?situation=`: the skills passing the query's filters,
    /// not retired, whose situation is nearest `s` ([`distance`]), nearest
    /// first (ties by id), at most `limit`, with a `tolerance` only those
    /// within it. Searched in the situation index (`skill_index.rs`), then
    /// the entries found are read.
    pub async fn bank_situation_json(
        &self,
        query: &BankQuery,
        s: &Situation,
        tolerance: Option<f64>,
        limit: u32,
    ) -> Result<Vec<u8>> {
        let rows = self.situation_rows(query, s, tolerance, limit).await?;
        page_json(&rows, None)
    }

    /// [`Store::bank_situation_json`] as typed entries.
    pub async fn bank_situation(
        &self,
        query: &BankQuery,
        s: &Situation,
        tolerance: Option<f64>,
        limit: u32,
    ) -> Result<Page<BankEntry>> {
        let rows = self.situation_rows(query, s, tolerance, limit).await?;
        super::bank::entries_page(rows, None)
    }

    /// The rows of [`Store::bank_situation_json`], nearest first.
    async fn situation_rows(
        &self,
        query: &BankQuery,
        s: &Situation,
        tolerance: Option<f64>,
        limit: u32,
    ) -> Result<Vec<EntryRow>> {
        self.situation_entries(query, s, tolerance, limit as usize)
            .await
    }
}
