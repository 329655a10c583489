//! The store's types shared by both databases (the SQL of each is in
//! `sql/`, compiled once per database).

use super::codec::{from_json, from_name};
use super::error::Result;
use crate::engine::bank::Decision;
use mdle_wire::api::{MissionRecord, MissionStatus};
use mdle_wire::doc::{DecisionReason, Execution, MissionDoc, Outcome, Performance};
use mdle_wire::transfer::{ImportError, ImportReport};
use std::collections::HashMap;

/// A mission row as stored.
#[derive(Clone, Debug, sqlx::FromRow)]
pub struct MissionRow {
    /// Id.
    pub id: i64,
    /// Name.
    pub name: String,
    /// The document (JSON).
    pub document: String,
    /// Status name.
    pub status: String,
    /// Outcome name.
    pub outcome: Option<String>,
    /// Note.
    pub message: Option<String>,
    /// The execution without its events (JSON).
    pub result: Option<String>,
    /// Stored world.
    pub world_id: Option<i64>,
    /// Stored alphabet.
    pub alphabet_id: Option<i64>,
    /// Times a worker started it.
    pub attempts: i64,
    /// Accepted at.
    pub created_at: String,
    /// Started at.
    pub started_at: Option<String>,
    /// Ended at.
    pub finished_at: Option<String>,
    /// The API key that submitted it (null: the bootstrap token or no token).
    pub submitted_key_id: Option<i64>,
    /// That key's name when it submitted.
    pub submitted_key_name: Option<String>,
    /// Deleted at (its result is gone, `GET` answers 410).
    pub deleted_at: Option<String>,
}

pub(super) const COLUMNS: &str =
    "id, name, document, status, outcome, message, result, world_id, alphabet_id, \
                       attempts, created_at, started_at, finished_at, submitted_key_id, submitted_key_name, \
                       deleted_at";

/// A mission row with its compressed heavy parts (`store::compact`), for
/// reading its result back.
#[derive(Debug, sqlx::FromRow)]
pub(super) struct FullRow {
    #[sqlx(flatten)]
    pub(super) row: MissionRow,
    /// The heavy parts, `None` for a result stored before they were compressed.
    pub(super) parts: Option<Vec<u8>>,
}

impl MissionRow {
    /// The mission's status.
    pub fn status(&self) -> Result<MissionStatus> {
        from_name("mission status", &self.status, MissionStatus::parse)
    }

    /// The stored document.
    pub fn doc(&self) -> Result<MissionDoc> {
        from_json("mission document", &self.document)
    }

    pub(super) fn outcome(&self) -> Result<Option<Outcome>> {
        self.outcome
            .as_deref()
            .map(|o| from_name("outcome", o, Outcome::parse))
            .transpose()
    }

    pub(super) fn execution(&self) -> Result<Option<Execution>> {
        self.result
            .as_deref()
            .map(|r| from_json("mission result", r))
            .transpose()
    }

    /// The list view of the row.
    pub fn record(&self) -> Result<MissionRecord> {
        let performance: Option<Performance> = self.execution()?.map(|e| e.performance);
        Ok(MissionRecord {
            id: self.id,
            name: self.name.clone(),
            status: self.status()?,
            outcome: self.outcome()?,
            message: self.message.clone(),
            performance,
            world_id: self.world_id,
            alphabet_id: self.alphabet_id,
            created_at: self.created_at.clone(),
            started_at: self.started_at.clone(),
            finished_at: self.finished_at.clone(),
            submitted_by: self.submitted_by(),
        })
    }

    /// The key that submitted it (`submitted_by`).
    pub fn submitted_by(&self) -> Option<mdle_wire::keys::Submitter> {
        self.submitted_key_id.map(|id| mdle_wire::keys::Submitter {
            id,
            name: self.submitted_key_name.clone().unwrap_or_default(),
        })
    }
}

/// Everything written when a mission ends, in one transaction.
#[derive(Debug)]
pub struct Finish {
    /// The mission.
    pub id: i64,
    /// Its final status.
    pub status: MissionStatus,
    /// Its outcome.
    pub outcome: Option<Outcome>,
    /// A note on the outcome or the failure.
    pub message: Option<String>,
    /// What the engine reported (events included), when it ran.
    pub execution: Option<Execution>,
    /// Decisions of the bank rule to apply (empty with bank mode `off`).
    pub decisions: Vec<Decision>,
    /// New planner memory of the mission's stored world.
    pub world_memory: Option<(i64, mdle_wire::planner::WorldMemory)>,
    /// Bank entries a planner drew on (their `times_used` goes up).
    pub bank_used: Vec<i64>,
    /// The replica whose lease it runs under: the end is stored only if
    /// that replica still holds it (`None`: whoever holds it).
    pub owner: Option<String>,
}

impl Finish {
    /// An end with no result to store (the mission failed or was cancelled
    /// before or while its result could be stored): nothing for the bank.
    pub fn without_result(
        id: i64,
        status: MissionStatus,
        outcome: Outcome,
        message: String,
        owner: Option<String>,
    ) -> Finish {
        Finish {
            id,
            status,
            outcome: Some(outcome),
            message: Some(message),
            execution: None,
            decisions: Vec::new(),
            world_memory: None,
            bank_used: Vec::new(),
            owner,
        }
    }
}

/// A mission to store, waiting in the insert batcher.
#[derive(Debug)]
pub(super) struct NewMission {
    pub(super) name: String,
    pub(super) document: String,
    pub(super) world_id: Option<i64>,
    pub(super) alphabet_id: Option<i64>,
    pub(super) submitted_by: Option<mdle_wire::keys::Submitter>,
    pub(super) reply: tokio::sync::oneshot::Sender<Result<MissionRow>>,
}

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
    let centre = mdle_wire::angle::wrap(centre);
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

/// What became of one decision once applied.
#[derive(Clone, Debug, PartialEq)]
pub struct AppliedDecision {
    /// The decision's reason after deduplication (`promoted` may become `duplicate`).
    pub reason: DecisionReason,
    /// The entry stored or updated.
    pub entry_id: Option<i64>,
}

/// Counts read by `GET /metrics`.
#[derive(Clone, Debug, Default)]
pub struct Stats {
    /// Missions by (status, outcome).
    pub missions: Vec<(String, Option<String>, i64)>,
    /// Bank entries by kind.
    pub bank: Vec<(String, i64)>,
    /// Decisions of the bank rule by reason.
    pub decisions: Vec<(String, i64)>,
}

/// Stored worlds and alphabets matched by content during one import
/// (document JSON → id), so that each is looked up once.
#[derive(Debug, Default)]
pub struct ImportCache {
    pub(super) worlds: HashMap<String, i64>,
    pub(super) alphabets: HashMap<String, i64>,
}

/// Entries of the cache above at most; beyond, it is emptied (lookups stay correct).
pub(super) const CACHE_MAX: usize = 4096;

/// Counts a refused line and lists it while the list is short.
pub fn push_error(report: &mut ImportReport, err: ImportError) {
    report.failed += 1;
    if report.errors.len() < mdle_wire::limits::MAX_IMPORT_ERRORS_LISTED {
        report.errors.push(err);
    }
}
