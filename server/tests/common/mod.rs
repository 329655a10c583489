//! Helpers shared by the engine-level tests (`mod common;` in each test file):
//! building a mission from JSON or from `examples/`, preparing and running it,
//! finding its events; a free port for tests that start server processes.
//! Each test file uses some of them.
#![allow(dead_code)]

use mdle_server::engine::document::{self, Mission, Resolved};
use mdle_server::engine::mission::{self, RunOptions};
use mdle_wire::doc::{Event, Execution, MissionDoc, NodeKind};
use serde_json::Value;

pub mod fixtures;

/// A mission document from JSON.
pub fn mission(v: Value) -> MissionDoc {
    serde_json::from_value(v).expect("mission document")
}

/// A mission document of `examples/`, e.g. `load("gamma1.json")`.
pub fn load(name: &str) -> MissionDoc {
    let path = format!("{}/../examples/{name}", env!("CARGO_MANIFEST_DIR"));
    let text = std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{path}: {e}"));
    serde_json::from_str(&text).unwrap_or_else(|e| panic!("{path}: {e}"))
}

/// The prepared mission (panics with the validation errors).
pub fn prepare(doc: &MissionDoc) -> Mission {
    prepare_with(doc, &Default::default())
}

/// [`prepare`] with resolved references (bank pool, world memory...).
pub fn prepare_with(doc: &MissionDoc, resolved: &Resolved) -> Mission {
    document::prepare(doc, resolved).unwrap_or_else(|e| panic!("{e}"))
}

/// Prepares and runs a mission with the default caps.
pub fn run(doc: &MissionDoc) -> (Mission, Execution) {
    run_with(doc, &Default::default())
}

/// [`run`] with resolved references.
pub fn run_with(doc: &MissionDoc, resolved: &Resolved) -> (Mission, Execution) {
    let m = prepare_with(doc, resolved);
    let ex = mission::simulate(&m, RunOptions::default());
    (m, ex)
}

/// Only the execution of [`run`].
pub fn execute(doc: &MissionDoc) -> Execution {
    run(doc).1
}

/// The events of one kind, in order.
pub fn events(ex: &Execution, kind: NodeKind) -> Vec<&Event> {
    ex.events.iter().filter(|e| e.kind == kind).collect()
}

/// The atom events, in order.
pub fn atoms(ex: &Execution) -> Vec<&Event> {
    events(ex, NodeKind::Atom)
}
