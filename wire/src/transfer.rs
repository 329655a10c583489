//! A bank that travels (docs/bank.md, "Export and import"): the JSON Lines
//! format of `GET /v1/bank/export` and `POST /v1/bank/import`, and the import
//! report.
//!
//! Line 1 is an [`ExportHeader`]; every further line is one [`ExportEntry`]:
//! the bank entry (the cleaned behavior or partial plan of §6.3, its measures
//! and provenance) with what a replay needs on another server: the replay
//! document (its source world, robot, start and the entry's atoms as its
//! alphabet) and the stored world and alphabet it refers to, matched by
//! content on import.

use crate::doc::{AlphabetDoc, EntryCore, EntryKind, MissionDoc, WorldDoc};
use serde::{Deserialize, Serialize};

/// The `format` of an export.
pub const FORMAT: &str = "mdle-bank";
/// The version of the export format this server writes and reads.
pub const VERSION: u32 = 1;
/// The media type of an export.
pub const MEDIA_TYPE: &str = "application/x-ndjson";

/// Line 1 of an export.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ExportHeader {
    /// Always [`FORMAT`].
    pub format: String,
    /// [`VERSION`].
    pub version: u32,
    /// The exporting store's identity (random, made when its database was
    /// created): a re-import of the same export is recognised by it.
    pub origin: String,
}

/// One bank entry of an export.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ExportEntry {
    /// The entry's id on the exporting store.
    pub origin_id: i64,
    /// Behavior or partial plan.
    pub kind: EntryKind,
    /// Its name.
    pub name: String,
    /// Key, model, the cleaned program with the definitions of its atoms,
    /// its measures and where its source execution ran.
    #[serde(flatten)]
    pub core: EntryCore,
    /// Executions promoted to it on the exporting store.
    pub times_seen: i64,
    /// Missions that ran it on the exporting store.
    pub times_used: i64,
    /// When it entered the exporting bank.
    pub created_at: String,
    /// The mission a replay runs (`POST /v1/bank/{id}/replay`): the source
    /// world (inline, or `world_id` of [`ExportEntry::world`]), robot, signals,
    /// goal and timing, the entry's start, its atoms as the alphabet and its
    /// program as the plan.
    pub replay: MissionDoc,
    /// The stored world `replay.world_id` names, if any.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub world: Option<WorldDoc>,
    /// The stored alphabet the source mission used, if any.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub alphabet: Option<AlphabetDoc>,
}

/// `GET /v1/bank/export` filters (as `GET /v1/bank`).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ExportQuery {
    /// Only this kind.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub kind: Option<EntryKind>,
    /// Only this model.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub model: Option<String>,
    /// Only entries whose source used this stored alphabet.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub alphabet_id: Option<i64>,
    /// Only entries whose source ran in this stored world.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub world_id: Option<i64>,
}

/// One refused line of an import.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ImportError {
    /// 1-based line number in the uploaded stream (the header is line 1).
    pub line: usize,
    /// The offending field, when validation names one (`replay.plan[0].t`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub path: Option<String>,
    /// What is wrong.
    pub message: String,
}

/// What `POST /v1/bank/import` did. Lines are applied one by one: a refused
/// line changes nothing and does not stop the others.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct ImportReport {
    /// The format version read.
    pub version: u32,
    /// Entry lines read (the header and blank lines not counted).
    pub lines: usize,
    /// New entries stored.
    pub inserted: usize,
    /// Entries already present by canonical key that gained `times_seen`
    /// or a lower Θ.
    pub merged: usize,
    /// Lines that changed nothing (already imported from the same origin with
    /// the same count, or exported by this very store).
    pub unchanged: usize,
    /// Lines refused.
    pub failed: usize,
    /// The refused lines (at most `limits::MAX_IMPORT_ERRORS_LISTED`).
    pub errors: Vec<ImportError>,
    /// Set when the import stopped before the end of the stream (the body
    /// could not be read, or the store failed): the lines counted above are
    /// applied, the rest is not. Importing the file again completes it.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub aborted: Option<String>,
}

#[cfg(test)]
mod tests {
    use super::*;
    use serde_json::{json, Value};

    /// An export line as the format documents it: every field at the top
    /// level (the entry's core flattened, no `core` key).
    fn line() -> Value {
        let replay: Value = serde_json::from_str(include_str!("../../examples/frog.json")).unwrap();
        json!({
            "origin_id": 7, "kind": "behavior", "name": "b", "key": "k", "model": "unicycle",
            "body": {"atoms": []},
            "performance": {"duration": 1.5, "length": 2, "tau": 0.1, "theta": 1.7},
            "effect": {"dx": 1.0, "dy": 0.0, "dtheta": 0.25},
            "interrupts": {"level0": 1, "level1": 0},
            "start_state": [0.0, 0.0, 0.0], "start_time": 2.0, "end_state": [1.0, 0.0, 0.25],
            "times_seen": 3, "times_used": 1, "created_at": "2026-01-01T00:00:00Z",
            "replay": replay,
        })
    }

    #[test]
    fn an_export_line_reads_flat_and_writes_back_flat() {
        let e: ExportEntry = serde_json::from_value(line()).unwrap();
        assert_eq!((e.core.key.as_str(), e.core.start_time), ("k", 2.0));
        assert_eq!(e.core.effect.dtheta, 0.25);
        let back = serde_json::to_value(&e).unwrap();
        assert!(back.get("core").is_none(), "{back}");
        assert_eq!(back["end_state"], json!([1.0, 0.0, 0.25]));
        assert_eq!(serde_json::from_value::<ExportEntry>(back).unwrap(), e);
    }

    #[test]
    fn an_export_line_refuses_unknown_and_missing_fields() {
        let mut extra = line();
        extra["kee"] = json!("k");
        let err = serde_json::from_value::<ExportEntry>(extra).unwrap_err();
        assert!(err.to_string().contains("unknown field `kee`"), "{err}");
        let mut missing = line();
        missing.as_object_mut().unwrap().remove("end_state");
        let err = serde_json::from_value::<ExportEntry>(missing).unwrap_err();
        assert!(err.to_string().contains("end_state"), "{err}");
    }
}
