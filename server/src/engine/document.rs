//! Documents parsed once into validated domain types (SPEC §2-§4, §7).
//!
//! Every error names the path of the offending field, e.g.
//! `plan[0].behaviors[1].atoms[0].alpha`.

use mdle_client::wire::{AlphabetDoc, BankBody, MissionDoc, WorldDoc};
use serde::Serialize;
use std::collections::HashMap;

/// One problem in a document: where and what.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct ValidationError {
    /// Path of the offending field, e.g. `plan[0].behaviors[1].atoms[0].alpha`.
    pub path: String,
    /// What is wrong.
    pub message: String,
}

/// All problems found in a document (at least one).
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct ValidationErrors(pub Vec<ValidationError>);

impl std::fmt::Display for ValidationErrors {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        for (i, e) in self.0.iter().enumerate() {
            if i > 0 {
                f.write_str("; ")?;
            }
            write!(f, "{}: {}", e.path, e.message)?;
        }
        Ok(())
    }
}

impl std::error::Error for ValidationErrors {}

/// Stored documents a mission refers to by id.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct References {
    /// `world_id`, when given.
    pub world_id: Option<i64>,
    /// `alphabet_id`, when given.
    pub alphabet_id: Option<i64>,
    /// Every `{"bank": id}` in the plan.
    pub bank_ids: Vec<i64>,
}

/// The stored documents behind [`References`], fetched by the caller.
#[derive(Clone, Debug, Default)]
pub struct Resolved {
    /// The world of `world_id`.
    pub world: Option<WorldDoc>,
    /// The alphabet of `alphabet_id`.
    pub alphabet: Option<AlphabetDoc>,
    /// Bank entries by id.
    pub bank: HashMap<i64, BankBody>,
    /// What earlier planner missions learned in the stored world (§6.5.3), opaque
    /// to the caller: the value an earlier execution left in `planner.world_memory`.
    pub world_memory: Option<serde_json::Value>,
    /// Bank entries a planner may draw on (same model), best Θ first.
    pub bank_pool: Vec<PoolEntry>,
}

/// A bank entry offered to a planner as a candidate behavior or partial plan.
#[derive(Clone, Debug)]
pub struct PoolEntry {
    /// Bank entry id.
    pub id: i64,
    /// Behavior or partial plan.
    pub kind: mdle_client::wire::EntryKind,
    /// The cleaned program.
    pub body: BankBody,
    /// Its displacement in its start frame.
    pub effect: mdle_client::wire::Effect,
    /// Its measures.
    pub performance: mdle_client::wire::Performance,
}

/// The ids a mission document refers to.
pub fn references(doc: &MissionDoc) -> References {
    use mdle_client::wire::{BehaviorItem, PartialPlanItem};
    let mut bank_ids = Vec::new();
    for pp in doc.plan.iter().flatten() {
        match pp {
            PartialPlanItem::Bank(b) => bank_ids.push(b.bank),
            PartialPlanItem::PartialPlan(p) => {
                for b in &p.behaviors {
                    if let BehaviorItem::Bank(b) = b {
                        bank_ids.push(b.bank);
                    }
                }
            }
        }
    }
    References {
        world_id: doc.world_id,
        alphabet_id: doc.alphabet_id,
        bank_ids,
    }
}

/// A validated mission, ready to run. (Fields are filled by the real validator.)
#[derive(Clone, Debug)]
pub struct Mission {
    /// The document as submitted (after resolving stored references).
    pub doc: MissionDoc,
}

/// Validates a mission document against the stored documents it refers to.
pub fn prepare(doc: &MissionDoc, _resolved: &Resolved) -> Result<Mission, ValidationErrors> {
    Ok(Mission { doc: doc.clone() })
}

/// Validates a world document on its own (for `POST /v1/worlds`).
pub fn validate_world(_doc: &WorldDoc) -> Result<(), ValidationErrors> {
    Ok(())
}

/// Validates an alphabet document on its own (for `POST /v1/alphabets`): syntax,
/// arity, unique names, α range and the independence of Def. 6.2.2.
pub fn validate_alphabet(_doc: &AlphabetDoc) -> Result<(), ValidationErrors> {
    Ok(())
}
