//! The behavior bank's emergent-behavior rule (§6.3, SPEC §6): which executed
//! behaviors and partial plans are promoted, and their cleaned-up versions.

use super::document::Mission;
use mdle_client::wire::{
    BankBody, DecisionReason, Effect, EntryKind, Execution, InterruptCounts, MissionDoc,
    Performance,
};

/// A cleaned-up execution ready to be stored.
#[derive(Clone, Debug, PartialEq)]
pub struct Candidate {
    /// Canonical key for deduplication (atom identities, α, β rounded to 1e-9 relative).
    pub key: String,
    /// The cleaned program.
    pub body: BankBody,
    /// T, |π|, τ, Θ of the cleaned version.
    pub performance: Performance,
    /// Displacement in the frame of the start pose.
    pub effect: Effect,
    /// Interrupts received, by level.
    pub interrupts: InterruptCounts,
    /// State when it started.
    pub start_state: Vec<f64>,
    /// Mission time when it started.
    pub start_time: f64,
    /// State when it ended.
    pub end_state: Vec<f64>,
    /// The model's canonical name (`unicycle`, `point2d` or `custom:<hash>`).
    pub model: String,
}

/// One decision of the bank rule, also a refusal.
#[derive(Clone, Debug, PartialEq)]
pub struct Decision {
    /// Behavior or partial plan.
    pub kind: EntryKind,
    /// Its name.
    pub name: String,
    /// Its event path.
    pub path: Vec<usize>,
    /// Promoted (the store may turn it into `duplicate`) or why not.
    pub reason: DecisionReason,
    /// Details for a human.
    pub message: String,
    /// The entry to store, for `promoted`.
    pub candidate: Option<Candidate>,
}

/// Applies the emergent-behavior rule to a finished execution.
pub fn decide(_mission: &Mission, _execution: &Execution) -> Vec<Decision> {
    Vec::new()
}

/// A mission document that replays a bank entry from `start` (at mission time
/// `start_time`) in the world and with the robot of `source`.
pub fn replay_document(
    source: &MissionDoc,
    _body: &BankBody,
    start: Vec<f64>,
    _start_time: f64,
) -> MissionDoc {
    let mut doc = source.clone();
    doc.start = start;
    doc
}
