//! HTTP-level wire types of the MDLe behavior bank (docs/http.md): the error body,
//! the list envelope, mission records and results, bank entries and the bank
//! log, stored alphabets and worlds. Shared by the server and the client; the
//! documents themselves are in [`crate::doc`].

use crate::doc::{
    AlphabetDoc, DecisionReason, EntryCore, EntryKind, Event, MissionDoc, Outcome, Performance,
    WorldDoc,
};
use serde::{Deserialize, Serialize};

/// Every failure: `{"error": {"code", "message", "details"}}`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ErrorBody {
    /// The error.
    pub error: ErrorDetail,
}

/// The content of an [`ErrorBody`].
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ErrorDetail {
    /// Machine-readable code, e.g. `invalid_document`, `not_found` (text,
    /// so that a code newer than this crate still reads; see [`ErrorDetail::kind`]).
    pub code: String,
    /// Human-readable message.
    pub message: String,
    /// Structured details (e.g. a list of `{path, message}`), `null` when none.
    #[serde(default)]
    pub details: serde_json::Value,
}

/// The machine-readable `code` of an [`ErrorDetail`], one per kind of error
/// the service answers (docs/http.md, "Errors").
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ErrorCode {
    /// 400: a request the server cannot read (answered by a layer).
    BadRequest,
    /// 401: a write without the right bearer token.
    Unauthorized,
    /// 404: no such resource.
    NotFound,
    /// 404: no such route.
    NoRoute,
    /// 405: the route exists, not with this method.
    MethodNotAllowed,
    /// 409: the store refused a write that conflicts with what it holds.
    Conflict,
    /// 413: the request body is larger than the limit.
    PayloadTooLarge,
    /// 415: the body's content type is not one the route takes.
    UnsupportedMediaType,
    /// 422: a document that parses but is invalid (`details` lists `{path, message}`).
    InvalidDocument,
    /// 503 or 408: the request took too long.
    Timeout,
    /// 503: too many requests in flight.
    Overloaded,
    /// 503: the mission queue is full.
    QueueFull,
    /// 503: the database does not answer.
    DatabaseUnavailable,
    /// 503: too many open connections (answered before HTTP is read).
    TooManyConnections,
    /// 503: the server is shutting down (a `/readyz` reason).
    ShuttingDown,
    /// 408: the request body did not arrive within the body timeout.
    BodyTimeout,
    /// 507: the database's disk is full; nothing was stored.
    StorageFull,
    /// 500: a bug or a failing database (logged, never detailed).
    Internal,
    /// Any other error status answered by a layer.
    Error,
    /// 400: the body is not well-formed JSON.
    MalformedJson,
    /// 400: the body is not well-formed MDLe text.
    MalformedMdle,
    /// 400: the body could not be read.
    BadBody,
    /// 400: a path parameter of the wrong type.
    InvalidPath,
    /// 400: a header with a value out of its range.
    InvalidHeader,
    /// 400: a bad query string.
    InvalidQuery,
    /// 400: a cursor this server did not hand out.
    InvalidCursor,
    /// 400: an import whose header line is not an export's.
    InvalidExport,
    /// 409: an `Idempotency-Key` first used with another document.
    IdempotencyMismatch,
    /// 409: a CIV change for a mission that is not running.
    NotRunning,
    /// 409: a cancel of a mission that has ended.
    AlreadyFinished,
    /// 403: a valid API key without the scope the route needs, or another key's mission.
    Forbidden,
    /// 429: the key already holds its share of the mission queue (`Retry-After`).
    KeyQueueFull,
    /// 410: a mission that was deleted (its result is gone; the bank entries it promoted stay).
    Gone,
    /// 409: a delete of a mission that is queued or running (cancel it first).
    StillRunning,
}

impl ErrorCode {
    /// Every code.
    pub const ALL: [ErrorCode; 34] = [
        ErrorCode::BadRequest,
        ErrorCode::Unauthorized,
        ErrorCode::NotFound,
        ErrorCode::NoRoute,
        ErrorCode::MethodNotAllowed,
        ErrorCode::Conflict,
        ErrorCode::PayloadTooLarge,
        ErrorCode::UnsupportedMediaType,
        ErrorCode::InvalidDocument,
        ErrorCode::Timeout,
        ErrorCode::Overloaded,
        ErrorCode::QueueFull,
        ErrorCode::DatabaseUnavailable,
        ErrorCode::TooManyConnections,
        ErrorCode::ShuttingDown,
        ErrorCode::BodyTimeout,
        ErrorCode::StorageFull,
        ErrorCode::Internal,
        ErrorCode::Error,
        ErrorCode::MalformedJson,
        ErrorCode::MalformedMdle,
        ErrorCode::BadBody,
        ErrorCode::InvalidPath,
        ErrorCode::InvalidHeader,
        ErrorCode::InvalidQuery,
        ErrorCode::InvalidCursor,
        ErrorCode::InvalidExport,
        ErrorCode::IdempotencyMismatch,
        ErrorCode::NotRunning,
        ErrorCode::AlreadyFinished,
        ErrorCode::Forbidden,
        ErrorCode::KeyQueueFull,
        ErrorCode::Gone,
        ErrorCode::StillRunning,
    ];
}

impl std::fmt::Display for ErrorCode {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.as_str())
    }
}

impl ErrorDetail {
    /// Its code as an [`ErrorCode`] (`None` for a code this crate does not know).
    pub fn kind(&self) -> Option<ErrorCode> {
        ErrorCode::parse(&self.code)
    }
}

/// One problem of a document, as reported in `details` of a 422.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct FieldError {
    /// Path of the offending field, e.g. `plan[0].behaviors[1].atoms[0].alpha`.
    pub path: String,
    /// What is wrong.
    pub message: String,
}

/// A page of a list: `{"items": [...], "next": cursor-or-null}`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Page<T> {
    /// The items of this page.
    pub items: Vec<T>,
    /// Opaque cursor of the next page, `null` on the last one.
    pub next: Option<String>,
}

/// `GET /healthz`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Health {
    /// `ok`.
    pub status: String,
    /// Server version.
    pub version: String,
    /// Missions waiting for a worker.
    pub queued: usize,
    /// Capacity of the mission queue.
    pub queue_capacity: usize,
    /// Number of simulation workers.
    pub workers: usize,
    /// `ok` when the database answered (otherwise the check answers 503).
    #[serde(default)]
    pub database: String,
    /// The database this replica uses: `sqlite` or `postgres`.
    #[serde(default)]
    pub database_kind: String,
    /// This process's replica id (the owner of its leases on a shared database).
    #[serde(default)]
    pub replica: String,
    /// The database's size and the missions it holds (left out when it does not say).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub storage: Option<StorageHealth>,
}

/// The storage part of `GET /healthz` (docs/limits.md, "Storage").
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct StorageHealth {
    /// Size of the database, bytes (SQLite: the file without its WAL).
    pub database_bytes: i64,
    /// Of which free pages, bytes (SQLite; null on PostgreSQL).
    pub free_bytes: Option<i64>,
    /// Missions stored (not deleted).
    pub missions: i64,
    /// Missions deleted (their rows stay for the bank's `source_mission`).
    pub deleted_missions: i64,
    /// Used bytes per stored mission, the bank included (0 with none).
    pub bytes_per_mission: i64,
    /// `--retain-days`, null when off.
    pub retain_days: Option<f64>,
    /// `--retain-missions`, null when off.
    pub retain_missions: Option<u64>,
}

/// `GET /readyz`: whether the service takes missions now.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Readiness {
    /// `ready`, or `not_ready` (answered with 503).
    pub status: String,
    /// Why it is not ready (`database_unavailable`, `shutting_down`, `queue_full`), empty when ready.
    #[serde(default)]
    pub reasons: Vec<String>,
}

/// What `POST /v1/missions/{id}/cancel` will do.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum CancelState {
    /// It was queued: it is `cancelled` now.
    Cancelled,
    /// It is running: its worker stops it at its next step and it ends `cancelled`.
    Cancelling,
}

/// The answer of `POST /v1/missions/{id}/cancel` (202).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct CancelAnswer {
    /// The mission.
    pub id: i64,
    /// What happens.
    pub status: CancelState,
    /// For a human.
    pub message: String,
}

/// Where a mission is in its life.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum MissionStatus {
    /// Accepted and waiting for a worker.
    Queued,
    /// A worker is simulating it.
    Running,
    /// The simulation ran to an outcome (see `outcome`; a collision is a successful simulation).
    Succeeded,
    /// The simulation could not run or the engine reported `error`.
    Failed,
    /// Cancelled by a user.
    Cancelled,
}

impl MissionStatus {
    // `as_str` and `parse`: see `crate::names`.

    /// Whether the mission will not change any more.
    pub fn is_final(self) -> bool {
        matches!(
            self,
            MissionStatus::Succeeded | MissionStatus::Failed | MissionStatus::Cancelled
        )
    }
}

/// A mission as listed (without its execution details).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct MissionRecord {
    /// Id.
    pub id: i64,
    /// The document's name.
    pub name: String,
    /// Where it is in its life.
    pub status: MissionStatus,
    /// How it ended, once it has.
    pub outcome: Option<Outcome>,
    /// A note on the outcome or the failure.
    pub message: Option<String>,
    /// Measures, once it has ended.
    pub performance: Option<Performance>,
    /// The stored world it used.
    pub world_id: Option<i64>,
    /// The stored alphabet it used.
    pub alphabet_id: Option<i64>,
    /// When it was accepted (RFC 3339).
    pub created_at: String,
    /// When a worker started it.
    pub started_at: Option<String>,
    /// When it ended.
    pub finished_at: Option<String>,
    /// The API key that submitted it (null for the bootstrap token or no token).
    #[serde(default)]
    pub submitted_by: Option<crate::keys::Submitter>,
}

/// A heavy part of a [`MissionResult`] that `GET /v1/missions/{id}?include=`
/// selects; the parts not named are left out, the others are always sent.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ResultPart {
    /// `events`.
    Events,
    /// `trajectory`.
    Trajectory,
    /// `planner`.
    Planner,
    /// `promoted`.
    Promoted,
    /// `bank_log` (with `bank_log_next`).
    BankLog,
}

impl ResultPart {
    /// Every part, in the order of the result.
    pub const ALL: [ResultPart; 5] = [
        ResultPart::Events,
        ResultPart::Trajectory,
        ResultPart::Planner,
        ResultPart::Promoted,
        ResultPart::BankLog,
    ];

    /// The fields of a [`MissionResult`] this part is made of.
    pub fn fields(self) -> &'static [&'static str] {
        match self {
            ResultPart::BankLog => &["bank_log", "bank_log_next"],
            ResultPart::Events => &["events"],
            ResultPart::Trajectory => &["trajectory"],
            ResultPart::Planner => &["planner"],
            ResultPart::Promoted => &["promoted"],
        }
    }

    /// `include=` of these parts.
    pub fn include(parts: &[ResultPart]) -> String {
        let names: Vec<&str> = parts.iter().map(|p| p.as_str()).collect();
        names.join(",")
    }

    /// The parts to leave out of a result: every part not named by
    /// `include` (none without it); an error for an unknown part or a list
    /// over 64 characters.
    pub fn excluded(include: Option<&str>) -> Result<Vec<ResultPart>, String> {
        let Some(list) = include else {
            return Ok(Vec::new());
        };
        if list.len() > 64 {
            return Err("include: at most 64 characters (each part once)".into());
        }
        let mut named = Vec::new();
        for part in list.split(',').map(str::trim).filter(|p| !p.is_empty()) {
            match ResultPart::parse(part) {
                Some(p) => named.push(p),
                None => {
                    let all: Vec<&str> = ResultPart::ALL.iter().map(|p| p.as_str()).collect();
                    return Err(format!(
                        "include: unknown part `{part}`, expected some of {}",
                        all.join(", ")
                    ));
                }
            }
        }
        Ok(ResultPart::ALL
            .into_iter()
            .filter(|p| !named.contains(p))
            .collect())
    }
}

/// A mission with everything it produced (docs/mission.md).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct MissionResult {
    /// Id.
    pub id: i64,
    /// The document's name.
    pub name: String,
    /// Where it is in its life.
    pub status: MissionStatus,
    /// How it ended, once it has.
    pub outcome: Option<Outcome>,
    /// A note on the outcome or the failure.
    pub message: Option<String>,
    /// T, |Γ|, τ, Θ, switches, once it has ended.
    pub performance: Option<Performance>,
    /// The state at the end.
    pub final_state: Vec<f64>,
    /// Mission time at the end.
    pub final_time: f64,
    /// Every executed node, in the order they ended.
    #[serde(default)]
    pub events: Vec<Event>,
    /// `[time, x, y, theta]` samples.
    #[serde(default)]
    pub trajectory: Vec<[f64; 4]>,
    /// Planner missions: generated partial plans, obstacle-free disks, reuse.
    #[serde(default)]
    pub planner: Option<crate::planner::PlannerReport>,
    /// Bank entries named by the decisions in `bank_log` (new or deduplicated), as stored now.
    #[serde(default)]
    pub promoted: Vec<BankEntry>,
    /// The first decisions of the bank rule on this mission (at most
    /// `BANK_LOG_IN_RESULT`), also the refusals; the rest by pages from
    /// `/v1/missions/{id}/bank_log`.
    #[serde(default)]
    pub bank_log: Vec<BankLogRow>,
    /// The cursor of the rest of the bank log, `null` when `bank_log` is all of it.
    #[serde(default)]
    pub bank_log_next: Option<String>,
    /// Number of decisions by reason (`promoted`, `duplicate`, refusals), over the whole log.
    #[serde(default)]
    pub bank_summary: std::collections::BTreeMap<String, i64>,
    /// The stored world it used.
    pub world_id: Option<i64>,
    /// The stored alphabet it used.
    pub alphabet_id: Option<i64>,
    /// The document as submitted.
    pub document: MissionDoc,
    /// When it was accepted (RFC 3339).
    pub created_at: String,
    /// When a worker started it.
    pub started_at: Option<String>,
    /// When it ended.
    pub finished_at: Option<String>,
    /// The API key that submitted it (null for the bootstrap token or no token).
    #[serde(default)]
    pub submitted_by: Option<crate::keys::Submitter>,
    /// A mission with `machines` (§6.3): what each machine did.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub machines: Vec<crate::doc::MachineExecution>,
}

/// A bank entry (docs/bank.md).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct BankEntry {
    /// Id, usable as `{"bank": id}` in a plan.
    pub id: i64,
    /// Behavior or partial plan.
    pub kind: EntryKind,
    /// Name of the promoted node.
    pub name: String,
    /// The stored alphabet of the source mission, if it used one.
    pub alphabet_id: Option<i64>,
    /// The stored world of the source mission, if it used one.
    pub world_id: Option<i64>,
    /// The mission it was first promoted from (or the one that gave its current, lowest Θ).
    pub source_mission: i64,
    /// Key, model, the cleaned program, its measures and where it ran.
    #[serde(flatten)]
    pub core: EntryCore,
    /// How many executions were promoted to this entry (duplicates and the
    /// near-duplicates of its group included).
    pub times_seen: i64,
    /// How many missions ran it: a planner drawing on it, or a document
    /// naming it with `{"bank": id}` (once per mission).
    pub times_used: i64,
    /// When it was first stored (RFC 3339).
    pub created_at: String,
    /// For a skill: what the ring read where it began, and where the goal
    /// lay (docs/bank.md, "Skills"); null for any other entry.
    #[serde(default)]
    pub situation: Option<crate::skill::Situation>,
    /// For a skill: the mean gain in Θ measured over its uses by a planner
    /// (docs/bank.md, "Gain"); null before its first measured use.
    #[serde(default)]
    pub gain: Option<f64>,
    /// A skill that fell out of its bounded library: kept, browsable,
    /// replayable, never retrieved.
    #[serde(default)]
    pub retired: bool,
}

/// One decision of the bank rule, also a refusal.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct BankLogRow {
    /// Id.
    pub id: i64,
    /// The mission whose execution was judged.
    pub mission_id: i64,
    /// Behavior or partial plan.
    pub kind: EntryKind,
    /// The node's name.
    pub name: String,
    /// Its event path.
    pub path: Vec<usize>,
    /// `promoted`, `duplicate` or why not.
    pub reason: DecisionReason,
    /// Details for a human.
    pub message: String,
    /// The entry stored or updated, for `promoted` and `duplicate`; for
    /// `near_duplicate` the representative of the group it joined.
    pub entry_id: Option<i64>,
    /// When (RFC 3339).
    pub created_at: String,
}

/// A stored alphabet.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct StoredAlphabet {
    /// Id, usable as `alphabet_id`.
    pub id: i64,
    /// The document's name.
    pub name: String,
    /// The document.
    pub document: AlphabetDoc,
    /// When it was stored (RFC 3339).
    pub created_at: String,
    /// In the answer to `POST /v1/alphabets` only: the atoms cannot steer the
    /// model to every state, and the rank they reach (docs/controllability.md).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub warning: Option<String>,
}

/// A stored world.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct StoredWorld {
    /// Id, usable as `world_id`.
    pub id: i64,
    /// The document's name.
    pub name: String,
    /// The document.
    pub document: WorldDoc,
    /// When it was stored (RFC 3339).
    pub created_at: String,
}

/// `POST /v1/missions/{id}/civ`: a live change of the control interrupt vector.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CivRequest {
    /// Name of the behavior whose CIV entry changes.
    pub behavior: String,
    /// New value; `false` inhibits the behavior.
    pub value: bool,
}

/// `POST /v1/bank/{id}/replay`: where to replay the entry (every field optional).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ReplayRequest {
    /// Start state (default: the entry's start state in its source mission).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub start: Option<Vec<f64>>,
    /// An inline world (default: the source mission's world).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub world: Option<WorldDoc>,
    /// A stored world.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub world_id: Option<i64>,
}

/// Sort order of `GET /v1/bank`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum BankSort {
    /// Newest first (default).
    #[default]
    CreatedAt,
    /// Lowest Θ first.
    Theta,
}

/// Filters of `GET /v1/bank`.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct BankQuery {
    /// Only this kind.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub kind: Option<EntryKind>,
    /// Only this model.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub model: Option<String>,
    /// Only entries from this stored alphabet.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub alphabet_id: Option<i64>,
    /// Only entries from this stored world.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub world_id: Option<i64>,
    /// Sort order.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub sort: Option<BankSort>,
    /// Page size, 1..=500 (default 50).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub limit: Option<u32>,
    /// Cursor from the previous page's `next`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub cursor: Option<String>,
    /// `dx,dy,dtheta`: entries ordered by the distance of their effect to
    /// this one (see [`effect_distance`]), nearest first, in one page.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub near: Option<String>,
    /// With `near`: only entries whose effect lies within this distance.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub tolerance: Option<f64>,
    /// `goal_bearing,goal_distance,r0,…`: skills ordered by the distance of
    /// their situation to this one ([`crate::skill::distance`]), nearest
    /// first, in one page; retired skills are left out. Needs `layout`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub situation: Option<String>,
    /// The sensor layout of `situation`, `ring:<count>:<max_range>`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub layout: Option<String>,
}

impl BankQuery {
    /// A query for the entries whose effect is nearest `(dx, dy, dtheta)`.
    pub fn near(dx: f64, dy: f64, dtheta: f64) -> BankQuery {
        BankQuery {
            near: Some(format!("{dx:?},{dy:?},{dtheta:?}")),
            ..BankQuery::default()
        }
    }
}

/// Reads the `near` parameter: three finite numbers `dx,dy,dtheta`, each of
/// magnitude at most [`crate::limits::MAX_ABS_NUMBER`].
pub fn parse_near(text: &str) -> Result<[f64; 3], String> {
    let parts: Vec<&str> = text.split(',').map(str::trim).collect();
    if parts.len() != 3 {
        return Err(format!(
            "near must be three numbers `dx,dy,dtheta`, got {} value(s)",
            parts.len()
        ));
    }
    let mut out = [0.0; 3];
    for (i, (p, name)) in parts.iter().zip(["dx", "dy", "dtheta"]).enumerate() {
        let v: f64 = p
            .parse()
            .map_err(|_| format!("near: {name} is not a number: `{p}`"))?;
        if !v.is_finite() || v.abs() > crate::limits::MAX_ABS_NUMBER {
            return Err(format!(
                "near: {name} must be finite and at most {:e} in magnitude",
                crate::limits::MAX_ABS_NUMBER
            ));
        }
        out[i] = v;
    }
    Ok(out)
}

/// The distance between two effects `(dx, dy, dtheta)` used by `near`:
/// `sqrt(Δdx² + Δdy² + Δθ²)` with Δθ the heading difference wrapped to
/// `[0, π]` and counted one length unit per radian.
pub fn effect_distance(a: [f64; 3], b: [f64; 3]) -> f64 {
    let dth = crate::angle::diff(a[2], b[2]);
    ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + dth * dth).sqrt()
}

/// Data of the `progress` Server-Sent Event.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Progress {
    /// Mission time, s.
    pub time: f64,
    /// The state.
    pub state: Vec<f64>,
    /// The mission's `max_time`, s (for a progress bar).
    pub max_time: f64,
    /// The atom running now.
    #[serde(default)]
    pub atom: String,
    /// The machine this progress is of, in a mission with `machines`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub machine: Option<String>,
}

/// Data of the `status` Server-Sent Event.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct StatusEvent {
    /// The new status.
    pub status: MissionStatus,
}

#[cfg(test)]
mod near_tests {
    use super::{effect_distance, parse_near, BankQuery};
    use std::f64::consts::PI;

    #[test]
    fn near_parses_three_finite_numbers() {
        assert_eq!(parse_near("1, -2.5,3e-1").unwrap(), [1.0, -2.5, 0.3]);
        assert!(parse_near("1,2").unwrap_err().contains("three"));
        assert!(parse_near("1,2,x").unwrap_err().contains("dtheta"));
        assert!(parse_near("1,NaN,0").unwrap_err().contains("dy"));
        assert!(parse_near("2e9,0,0").unwrap_err().contains("dx"));
        let q = BankQuery::near(0.5, -1.0, 3.0);
        assert_eq!(
            parse_near(q.near.as_deref().unwrap()).unwrap(),
            [0.5, -1.0, 3.0]
        );
    }

    #[test]
    fn the_heading_difference_is_wrapped() {
        // 3 and -3 rad are 2π - 6 apart; (3, 4) in the plane is 5.
        assert!(
            (effect_distance([0.0, 0.0, 3.0], [0.0, 0.0, -3.0]) - (2.0 * PI - 6.0)).abs() < 1e-12
        );
        assert_eq!(effect_distance([3.0, 4.0, 0.0], [0.0, 0.0, 0.0]), 5.0);
        assert!((effect_distance([0.0, 0.0, PI], [0.0, 0.0, -PI])).abs() < 1e-12);
    }
}

#[cfg(test)]
mod name_tests {
    use super::{ErrorCode, ResultPart};

    #[test]
    fn error_codes_and_result_parts_are_sent_by_their_names() {
        for c in ErrorCode::ALL {
            assert_eq!(serde_json::to_value(c).unwrap(), c.as_str());
            assert_eq!(ErrorCode::parse(c.as_str()), Some(c));
        }
        for p in ResultPart::ALL {
            assert_eq!(serde_json::to_value(p).unwrap(), p.as_str());
            assert_eq!(ResultPart::parse(p.as_str()), Some(p));
        }
        assert_eq!(
            ResultPart::excluded(Some("events, bank_log")).unwrap(),
            [
                ResultPart::Trajectory,
                ResultPart::Planner,
                ResultPart::Promoted
            ]
        );
        assert!(ResultPart::excluded(Some("nope")).is_err());
    }
}
