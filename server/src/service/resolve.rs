//! Fetches the stored documents a mission refers to (`world_id`, `alphabet_id`,
//! `{"bank": id}`, and for the PNMR planner the bank pool and the world memory).

use super::error::ApiError;
use crate::engine::document::{self, Resolved};
use crate::store::{Store, StoreError};
use mdle_wire::doc::{MissionDoc, ModelName, PlannerDoc};

/// Size of the bank pool offered to a planner.
pub const BANK_POOL: u32 = 200;

/// Resolves the references of `doc`; an unknown id is a 422 naming the field.
pub async fn resolve(store: &Store, doc: &MissionDoc) -> Result<Resolved, ApiError> {
    let refs = document::references(doc);
    let mut resolved = Resolved::default();
    let missing = |e: StoreError, path: &str, what: &str, id: i64| match e {
        StoreError::NotFound(_) => {
            ApiError::invalid(path, format!("no stored {what} with id {id}"))
        }
        other => other.into(),
    };
    if let Some(id) = refs.world_id {
        let w = store
            .world(id)
            .await
            .map_err(|e| missing(e, "world_id", "world", id))?;
        resolved.world = Some(w.document);
    }
    if let Some(id) = refs.alphabet_id {
        let a = store
            .alphabet(id)
            .await
            .map_err(|e| missing(e, "alphabet_id", "alphabet", id))?;
        resolved.alphabet = Some(a.document);
    }
    for (path, id) in &refs.machine_alphabets {
        if resolved.alphabets.contains_key(id) {
            continue;
        }
        let a = store
            .alphabet(*id)
            .await
            .map_err(|e| missing(e, path, "alphabet", *id))?;
        resolved.alphabets.insert(*id, a.document);
    }
    for r in &refs.bank {
        if resolved.bank.contains_key(&r.id) {
            continue;
        }
        let entry = store
            .bank_entry(r.id)
            .await
            .map_err(|e| missing(e, &r.path, "bank entry", r.id))?;
        let id = r.id;
        resolved.bank.insert(id, entry.core.body);
    }
    if let Some(PlannerDoc::Pnmr(_)) = &doc.planner {
        resolved.bank_pool = store
            .bank_pool(ModelName::Unicycle.as_str(), BANK_POOL)
            .await?;
        if let Some(w) = doc.world_id {
            resolved.world_memory = store.world_memory(w).await?;
        }
        if let Some(layout) = planner_layout(doc) {
            resolved.skills = store
                .skill_pool(ModelName::Unicycle.as_str(), &layout, SKILL_POOL)
                .await?;
        }
    }
    Ok(resolved)
}

/// Most skills offered to a planner: a whole library of the default bound
/// (`limits::DEFAULT_SKILL_LIBRARY`), best ranked first.
pub const SKILL_POOL: u32 = 200;

/// The sensor layout of the ring a PNMR mission's planner reads (the one it
/// names, or the robot's first ring), as `ring:<count>:<max_range>`.
fn planner_layout(doc: &MissionDoc) -> Option<String> {
    let Some(PlannerDoc::Pnmr(cfg)) = &doc.planner else {
        return None;
    };
    doc.robot.as_ref()?.sensors.iter().find_map(|s| match s {
        mdle_wire::doc::SensorDoc::Ring {
            name,
            count,
            max_range,
            ..
        } if cfg.sensor.as_ref().is_none_or(|n| n == name) => {
            Some(mdle_wire::skill::layout_key(*count, *max_range))
        }
        _ => None,
    })
}
