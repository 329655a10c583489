//! The use-cases of the service, once each: what a request does (validate,
//! submit, queue, cancel, change a CIV, replay, draw, query the bank), called
//! by the JSON routes (`routes`) and by the web pages (`crate::web`)
//! alike. They return typed values; the callers parse requests and shape the
//! answers. No SQL here (the store), no simulation on the async threads.

use super::auth::Caller;
use super::error::ApiError;
use super::resolve::resolve;
use super::runner::LiveMsg;
use super::AppState;
use crate::engine::{bank, bounds, document, svg};
use crate::store::MissionRow;
use mdle_wire::api::ErrorCode;
use mdle_wire::api::{
    parse_near, BankQuery, CancelAnswer, CancelState, CivRequest, Health, MissionRecord,
    MissionResult, MissionStatus, Readiness, ReplayRequest, ResultPart, StoredAlphabet,
    StoredWorld,
};
use mdle_wire::doc::{AlphabetDoc, BankMode, Execution, GoalDoc, MissionDoc, WorldDoc};
use mdle_wire::limits::{DEFAULT_PAGE, MAX_ABS_NUMBER, MAX_PAGE};
use tokio::sync::broadcast;

/// What a use-case answers, or the error the callers show.
pub type AppResult<T> = Result<T, ApiError>;

/// The page size `?limit=` asks for (within `1..=MAX_PAGE`, `DEFAULT_PAGE` without it).
pub fn page_limit(limit: Option<u32>) -> AppResult<u32> {
    match limit {
        None => Ok(DEFAULT_PAGE),
        Some(l) if (1..=MAX_PAGE).contains(&l) => Ok(l),
        Some(l) => Err(ApiError::bad_request(
            ErrorCode::InvalidQuery,
            format!("limit must be within 1..={MAX_PAGE}, got {l}"),
        )),
    }
}

/// Refuses a cursor too long to be one of ours.
pub fn check_cursor(cursor: &Option<String>) -> AppResult<()> {
    if cursor.as_ref().is_some_and(|c| c.len() > 200) {
        return Err(ApiError::bad_request(
            ErrorCode::InvalidCursor,
            "cursor too long",
        ));
    }
    Ok(())
}

// ---------------------------------------------------------------------------
// The service itself
// ---------------------------------------------------------------------------

/// The health of the service (`GET /healthz`): an error when the database
/// does not answer.
pub async fn health(s: &AppState) -> AppResult<Health> {
    s.store.ping().await.map_err(|e| ApiError::Unavailable {
        code: ErrorCode::DatabaseUnavailable,
        message: format!(
            "the {} database does not answer: {e}",
            s.store.kind().as_str()
        ),
        retry_after: 1,
    })?;
    Ok(Health {
        status: "ok".into(),
        version: env!("CARGO_PKG_VERSION").into(),
        queued: s.runner.queued(),
        queue_capacity: s.runner.queue_capacity(),
        workers: s.runner.workers(),
        database: "ok".into(),
        database_kind: s.store.kind().as_str().into(),
        replica: s.runner.replica().to_string(),
        storage: super::upkeep::storage_health(s).await,
    })
}

/// Whether the service takes missions now (`GET /readyz`): the database
/// answers, it is not shutting down, the queue has room; else the reasons.
pub async fn readiness(s: &AppState) -> Readiness {
    let mut reasons = Vec::new();
    if s.store.ping().await.is_err() {
        reasons.push(ErrorCode::DatabaseUnavailable.to_string());
    }
    if s.runner.is_shutting_down() {
        reasons.push(ErrorCode::ShuttingDown.to_string());
    }
    if s.runner.is_full() {
        reasons.push(ErrorCode::QueueFull.to_string());
    }
    Readiness {
        status: if reasons.is_empty() {
            "ready"
        } else {
            "not_ready"
        }
        .into(),
        reasons,
    }
}

// ---------------------------------------------------------------------------
// Alphabets and worlds
// ---------------------------------------------------------------------------

/// Checks and stores an alphabet.
pub async fn create_alphabet(s: &AppState, doc: &AlphabetDoc) -> AppResult<StoredAlphabet> {
    let problems = bounds::check_alphabet(doc);
    if !problems.is_empty() {
        return Err(ApiError::invalid_all(problems));
    }
    document::validate_alphabet(doc)?;
    let warning = super::analyze::steering_warning(doc).await;
    let stored = s.store.insert_alphabet(doc).await?;
    Ok(StoredAlphabet { warning, ..stored })
}

/// Checks and stores a world.
pub async fn create_world(s: &AppState, doc: &WorldDoc) -> AppResult<StoredWorld> {
    let problems = bounds::check_world(doc);
    if !problems.is_empty() {
        return Err(ApiError::invalid_all(problems));
    }
    document::validate_world(doc)?;
    Ok(s.store.insert_world(doc).await?)
}

// ---------------------------------------------------------------------------
// Missions
// ---------------------------------------------------------------------------

/// Submitted documents up to this size are prepared on the async thread: with
/// no stored world nor planner, that is a few tens of µs at most (the engine
/// bench prepares a 200-obstacle world in ~0.4 ms), less than the round trip to
/// the blocking pool costs under load.
const INLINE_PREPARE_BYTES: usize = 8 * 1024;

/// Validates a mission as the workers will run it: limits, references, meaning.
/// `size` is the size of the submitted JSON, when the document came in a body.
pub async fn validate(s: &AppState, doc: &MissionDoc, size: Option<usize>) -> AppResult<()> {
    let problems = bounds::check_mission(doc);
    if !problems.is_empty() {
        return Err(ApiError::invalid_all(problems));
    }
    let resolved = resolve(&s.store, doc).await?;
    let small = size.is_some_and(|n| n <= INLINE_PREPARE_BYTES)
        && doc.world_id.is_none()
        && doc.alphabet_id.is_none()
        && doc.planner.is_none()
        && resolved.bank.is_empty();
    if small {
        document::prepare(doc, &resolved)?;
        return Ok(());
    }
    let doc = doc.clone();
    // Larger documents compile more: keep that off the async threads.
    tokio::task::spawn_blocking(move || document::prepare(&doc, &resolved).map(|_| ()))
        .await
        .map_err(|e| ApiError::Internal(format!("validation task failed: {e}")))??;
    Ok(())
}

/// Where a submitted mission stands when the submission is answered.
#[derive(Debug)]
pub enum Submitted {
    /// Stored and queued (or still running): its record.
    Accepted(Box<MissionRecord>),
    /// Ended while the submission waited: its result.
    Ended(Box<MissionResult>),
}

/// A submission's answer: where the mission stands, and whether it is the
/// first submission of a known idempotency key (`idempotent-replayed`).
#[derive(Debug)]
pub struct Submission {
    /// Accepted, or ended.
    pub state: Submitted,
    /// Whether an earlier submission with the same key is answered.
    pub replayed: bool,
}

/// Stores and queues a mission document (with `key`, at most once per key);
/// with `wait`, waits up to the configured time for its end.
pub async fn submit(
    s: &AppState,
    doc: MissionDoc,
    size: Option<usize>,
    key: Option<String>,
    wait: bool,
) -> AppResult<Submission> {
    submit_as(s, doc, size, key, wait, &Caller::Anonymous).await
}

/// [`submit`] by `caller`: the mission records its key (`submitted_by`),
/// within the key's share of the queue (429 `key_queue_full` beyond it).
pub async fn submit_as(
    s: &AppState,
    doc: MissionDoc,
    size: Option<usize>,
    key: Option<String>,
    wait: bool,
    caller: &Caller,
) -> AppResult<Submission> {
    if let Some(k) = &key {
        if let Some(existing) = s.store.mission_by_key(k).await? {
            return replayed(s, existing, &doc, wait).await;
        }
    }
    validate(s, &doc, size).await?;
    let turn = super::keys::hold_share(s, caller).await?;
    let permit = reserve(s)?;
    let by = caller.submitter();
    let (row, new) = s
        .store
        .insert_mission_by(&doc, key.as_deref(), by.as_ref())
        .await?;
    drop(turn);
    if !new {
        drop(permit);
        return replayed(s, row, &doc, wait).await;
    }
    if let Some(id) = caller.key_id() {
        s.keys.submitted(id);
    }
    let live = s.runner.enqueue(permit, row.id);
    let rx = wait.then(|| live.subscribe());
    drop(live);
    let state = match rx {
        Some(rx) => wait_for(s, row.id, rx).await?,
        None => Submitted::Accepted(Box::new(row.record()?)),
    };
    Ok(Submission {
        state,
        replayed: false,
    })
}

/// Validates, stores and queues a mission document (no key, no wait); its id.
pub async fn queue(s: &AppState, doc: MissionDoc, size: Option<usize>) -> AppResult<i64> {
    queue_as(s, doc, size, &Caller::Anonymous).await
}

/// [`queue`] by `caller` (its key recorded, within its share of the queue).
pub async fn queue_as(
    s: &AppState,
    doc: MissionDoc,
    size: Option<usize>,
    caller: &Caller,
) -> AppResult<i64> {
    validate(s, &doc, size).await?;
    let turn = super::keys::hold_share(s, caller).await?;
    let permit = reserve(s)?;
    let by = caller.submitter();
    let (row, _) = s.store.insert_mission_by(&doc, None, by.as_ref()).await?;
    drop(turn);
    if let Some(id) = caller.key_id() {
        s.keys.submitted(id);
    }
    drop(s.runner.enqueue(permit, row.id));
    Ok(row.id)
}

/// A slot of the mission queue, or 503 `queue_full` (before anything is stored).
fn reserve(s: &AppState) -> AppResult<tokio::sync::mpsc::Permit<'_, i64>> {
    s.runner.reserve().ok_or_else(|| ApiError::Unavailable {
        code: ErrorCode::QueueFull,
        message: format!(
            "the mission queue is full ({} waiting); retry later",
            s.runner.queue_capacity()
        ),
        retry_after: 1,
    })
}

/// A retry with a known idempotency key: the first submission.
async fn replayed(
    s: &AppState,
    row: MissionRow,
    doc: &MissionDoc,
    wait: bool,
) -> AppResult<Submission> {
    if row.doc()? != *doc {
        return Err(ApiError::Conflict {
            code: ErrorCode::IdempotencyMismatch,
            message: format!(
                "Idempotency-Key was first used for mission {} with a different document",
                row.id
            ),
        });
    }
    let state = if wait {
        match s.runner.follow(&s.store, row.id) {
            Some(live) => {
                let rx = live.subscribe();
                drop(live);
                wait_for(s, row.id, rx).await?
            }
            None => ended_or_accepted(s, row.id).await?,
        }
    } else {
        Submitted::Accepted(Box::new(row.record()?))
    };
    Ok(Submission {
        state,
        replayed: true,
    })
}

/// The result if the mission has ended, else its record.
async fn ended_or_accepted(s: &AppState, id: i64) -> AppResult<Submitted> {
    let row = s.store.mission(id).await?;
    if row.status()?.is_final() {
        Ok(Submitted::Ended(Box::new(
            s.store.mission_result(id).await?,
        )))
    } else {
        Ok(Submitted::Accepted(Box::new(row.record()?)))
    }
}

/// Waits for the end of mission `id` (at most the configured wait timeout).
async fn wait_for(
    s: &AppState,
    id: i64,
    mut rx: broadcast::Receiver<LiveMsg>,
) -> AppResult<Submitted> {
    let deadline = tokio::time::Instant::now() + s.config.wait_timeout;
    loop {
        match tokio::time::timeout_at(deadline, rx.recv()).await {
            Err(_) => break,
            Ok(Ok(LiveMsg::Finished | LiveMsg::Shutdown))
            | Ok(Err(broadcast::error::RecvError::Closed)) => break,
            Ok(Ok(_)) | Ok(Err(broadcast::error::RecvError::Lagged(_))) => {}
        }
    }
    ended_or_accepted(s, id).await
}

/// A mission's result as JSON, without the parts `include` leaves out (and
/// without `bank_log_next` when the bank log is left out); whether it ended.
pub async fn result_json(
    s: &AppState,
    id: i64,
    include: Option<&str>,
) -> AppResult<(Vec<u8>, bool)> {
    let excluded = ResultPart::excluded(include)
        .map_err(|m| ApiError::bad_request(ErrorCode::InvalidQuery, m))?;
    let result = s.store.mission_result(id).await?;
    let mut v = serde_json::to_value(&result)
        .map_err(|e| ApiError::Internal(format!("serializing a result: {e}")))?;
    if let Some(o) = v.as_object_mut() {
        for part in &excluded {
            for field in part.fields() {
                o.remove(*field);
            }
        }
    }
    let body = serde_json::to_vec(&v)
        .map_err(|e| ApiError::Internal(format!("serializing a result: {e}")))?;
    Ok((body, result.status.is_final()))
}

/// Changes one entry of a running mission's control interrupt vector (here,
/// or through the replica that runs it); its record.
pub async fn set_civ(s: &AppState, id: i64, civ: CivRequest) -> AppResult<MissionRecord> {
    if civ.behavior.is_empty() || civ.behavior.len() > mdle_wire::limits::MAX_STRING {
        return Err(ApiError::invalid("behavior", "must be a behavior name"));
    }
    let row = s.store.mission(id).await?;
    let live = s.runner.live(id).filter(|l| l.is_running());
    match live {
        Some(l) if row.status()? == MissionStatus::Running => {
            if let Some(names) = l.behaviors() {
                if !names.contains(&civ.behavior) {
                    let mut known: Vec<&str> = names.iter().map(String::as_str).collect();
                    known.sort_unstable();
                    known.truncate(20);
                    return Err(ApiError::invalid(
                        "behavior",
                        format!(
                            "mission {id} has no behavior named `{}`; its behaviors: {}",
                            civ.behavior,
                            known.join(", ")
                        ),
                    ));
                }
            }
            l.set_civ(&civ.behavior, civ.value);
            Ok(row.record()?)
        }
        // Another replica runs it: the change goes there (its names are
        // checked there; an unknown one changes nothing).
        None if s.runner.is_shared() && row.status()? == MissionStatus::Running => {
            s.runner.relay(
                id,
                super::relay::Msg::Civ {
                    behavior: civ.behavior,
                    value: civ.value,
                },
            );
            Ok(row.record()?)
        }
        _ => Err(ApiError::Conflict {
            code: ErrorCode::NotRunning,
            message: format!("mission {id} is {}, not running", row.status),
        }),
    }
}

/// 409 `already_finished` for mission `row`.
fn already_finished(row: &MissionRow) -> ApiError {
    ApiError::Conflict {
        code: ErrorCode::AlreadyFinished,
        message: format!("mission {} is already {}", row.id, row.status),
    }
}

/// Cancels a queued or running mission (409 when it has ended).
pub async fn cancel(s: &AppState, id: i64) -> AppResult<CancelAnswer> {
    let row = s.store.mission(id).await?;
    if row.status()?.is_final() {
        return Err(already_finished(&row));
    }
    let answer = |status, message: &str| CancelAnswer {
        id,
        status,
        message: message.to_string(),
    };
    if s.store.cancel_queued(id).await? {
        s.runner.cancelled_while_queued(id);
        return Ok(answer(
            CancelState::Cancelled,
            "cancelled before it started",
        ));
    }
    let here = s
        .runner
        .live(id)
        .filter(|l| !s.runner.is_shared() || l.is_running());
    if let Some(live) = here {
        live.cancel();
        return Ok(answer(
            CancelState::Cancelling,
            "its worker stops it at the next step; it ends `cancelled`",
        ));
    }
    // Another replica runs it: recorded (read when it renews its lease) and
    // sent to it at once.
    if s.runner.is_shared() && s.store.request_cancel(id).await? {
        s.runner.relay(id, super::relay::Msg::Cancel);
        return Ok(answer(
            CancelState::Cancelling,
            "the replica running it stops it; it ends `cancelled`",
        ));
    }
    // Stored as running, yet no worker runs it here: end it now.
    if s.store
        .end_orphan(id, true, "cancelled; no worker was running it")
        .await?
    {
        return Ok(answer(
            CancelState::Cancelled,
            "cancelled; no worker was running it",
        ));
    }
    let row = s.store.mission(id).await?;
    if row.status()?.is_final() {
        return Err(already_finished(&row));
    }
    Ok(answer(
        CancelState::Cancelling,
        "it ends `cancelled` once its worker sees the request",
    ))
}

// ---------------------------------------------------------------------------
// Pictures
// ---------------------------------------------------------------------------

/// The world a mission ran in (inline or stored; empty if neither).
pub async fn world_of(s: &AppState, doc: &MissionDoc) -> AppResult<WorldDoc> {
    if let Some(w) = &doc.world {
        return Ok(w.clone());
    }
    if let Some(id) = doc.world_id {
        return Ok(s.store.world(id).await?.document);
    }
    Ok(WorldDoc::empty())
}

/// Draws a picture on the blocking pool.
async fn draw(picture: impl FnOnce() -> String + Send + 'static) -> AppResult<String> {
    tokio::task::spawn_blocking(picture)
        .await
        .map_err(|e| ApiError::Internal(format!("rendering failed: {e}")))
}

/// What a picture of a mission is drawn from.
#[derive(Debug)]
pub struct MissionPicture {
    /// The mission's document.
    pub doc: MissionDoc,
    /// The world it ran in.
    pub world: WorldDoc,
    /// What it did (empty while it has not ended).
    pub execution: Execution,
}

impl MissionPicture {
    /// Reads what the picture of mission `id` is drawn from.
    pub async fn of(s: &AppState, id: i64) -> AppResult<MissionPicture> {
        let row = s.store.mission(id).await?;
        let doc = row.doc()?;
        let world = world_of(s, &doc).await?;
        let execution = s.store.mission_execution(id).await?.unwrap_or_default();
        Ok(MissionPicture {
            doc,
            world,
            execution,
        })
    }

    /// The SVG picture (`svg::render`).
    pub async fn render(self) -> AppResult<String> {
        let MissionPicture {
            doc,
            world,
            execution,
        } = self;
        let goal: Option<GoalDoc> = doc.goal;
        draw(move || svg::render(&world, &execution, goal.as_ref())).await
    }
}

/// The picture of mission `id` (empty path while it has not ended).
pub async fn mission_picture(s: &AppState, id: i64) -> AppResult<String> {
    super::upkeep::not_deleted(&s.store.mission(id).await?)?;
    MissionPicture::of(s, id).await?.render().await
}

/// The picture of bank entry `id`: its source execution between its start and
/// end, framed on it, with `marks` on it (`thumb`: the small picture of the
/// lists, without marks).
pub async fn bank_picture(
    s: &AppState,
    id: i64,
    thumb: bool,
    marks: Vec<svg::Mark>,
) -> AppResult<String> {
    let entry = s.store.bank_entry(id).await?;
    let MissionPicture {
        doc,
        world,
        execution: mut e,
    } = MissionPicture::of(s, entry.source_mission).await?;
    let (t0, t1) = (
        entry.core.start_time,
        entry.core.start_time + entry.core.performance.duration,
    );
    let eps = 1e-9 * (1.0 + t1.abs());
    e.trajectory
        .retain(|p| p[0] >= t0 - eps && p[0] <= t1 + eps);
    e.events
        .retain(|ev| ev.start >= t0 - eps && ev.end <= t1 + eps);
    e.final_state = entry.core.end_state.clone();
    e.final_time = t1;
    draw(move || {
        if thumb {
            svg::thumbnail(&world, &e)
        } else {
            svg::render_focused(&world, &e, doc.goal.as_ref(), &marks)
        }
    })
    .await
}

// ---------------------------------------------------------------------------
// The bank
// ---------------------------------------------------------------------------

/// One page of the bank as JSON: filtered and sorted by `q`, or with `near`
/// the entries nearest an effect (one page, no sort nor cursor).
pub async fn bank_page(s: &AppState, q: &BankQuery) -> AppResult<Vec<u8>> {
    if q.model.as_ref().is_some_and(|m| m.len() > 200) {
        return Err(ApiError::bad_request(
            ErrorCode::InvalidQuery,
            "model too long",
        ));
    }
    if q.near.as_ref().is_some_and(|m| m.len() > 200) {
        return Err(ApiError::bad_request(
            ErrorCode::InvalidQuery,
            "near too long",
        ));
    }
    if q.situation.is_some() || q.layout.is_some() {
        return super::skills::situation_page(s, q).await;
    }
    let limit = page_limit(q.limit)?;
    let Some(near) = &q.near else {
        if q.tolerance.is_some() {
            return Err(ApiError::bad_request(
                ErrorCode::InvalidQuery,
                "tolerance is given only with near",
            ));
        }
        return Ok(s.store.bank_json(q, limit).await?);
    };
    let near = parse_near(near).map_err(|m| ApiError::bad_request(ErrorCode::InvalidQuery, m))?;
    if let Some(t) = q.tolerance {
        if !(t.is_finite() && t > 0.0 && t <= MAX_ABS_NUMBER) {
            return Err(ApiError::bad_request(
                ErrorCode::InvalidQuery,
                format!("tolerance must be in (0, {MAX_ABS_NUMBER:e}], got {t}"),
            ));
        }
    }
    if q.sort.is_some() || q.cursor.is_some() {
        return Err(ApiError::bad_request(
            ErrorCode::InvalidQuery,
            "near orders by distance in one page: sort and cursor are not allowed with it",
        ));
    }
    Ok(s.store.bank_near_json(q, near, q.tolerance, limit).await?)
}

/// The replay of bank entry `id` (from `start`, by default its source's start
/// state), in its source's world, with bank mode `off`.
pub async fn replay_doc(s: &AppState, id: i64, start: Option<Vec<f64>>) -> AppResult<MissionDoc> {
    let entry = s.store.bank_entry(id).await?;
    let source = s.store.mission(entry.source_mission).await?.doc()?;
    let start = start.unwrap_or_else(|| entry.core.start_state.clone());
    let mut doc = bank::replay_machine_document(
        &source,
        &entry.name,
        &entry.core.body,
        start,
        entry.core.start_time,
    );
    doc.bank = BankMode::Off.into();
    Ok(doc)
}

/// Simulates bank entry `id` again as `req` asks (by default from its source
/// start state and start time in its source world), with bank mode `off`.
pub async fn replay(
    s: &AppState,
    id: i64,
    req: ReplayRequest,
    wait: bool,
) -> AppResult<Submission> {
    replay_as(s, id, req, wait, &Caller::Anonymous).await
}

/// [`replay`] by `caller` (a submission of its key, see [`submit_as`]).
pub async fn replay_as(
    s: &AppState,
    id: i64,
    req: ReplayRequest,
    wait: bool,
    caller: &Caller,
) -> AppResult<Submission> {
    if req.world.is_some() && req.world_id.is_some() {
        return Err(ApiError::invalid(
            "world_id",
            "give either `world` or `world_id`, not both",
        ));
    }
    let mut doc = replay_doc(s, id, req.start).await?;
    if let Some(w) = req.world {
        doc.world = Some(w);
        doc.world_id = None;
    } else if let Some(w) = req.world_id {
        doc.world = None;
        doc.world_id = Some(w);
    }
    doc.bank = BankMode::Off.into();
    submit_as(s, doc, None, None, wait, caller).await
}
