//! The handlers of docs/http.md. They parse, call the store and the runner, and answer;
//! no SQL here, no simulation on the async threads.

use super::error::ApiError;
use super::extract::{AppJson, AppPath, AppQuery, RawBody, SizedJson};
use super::resolve::resolve;
use super::runner::LiveMsg;
use super::{AppState, OPENAPI};
use crate::engine::bounds;
use crate::engine::{bank, document, svg};
use crate::store::MissionRow;
use axum::extract::State;
use axum::http::{header, HeaderMap, HeaderValue, StatusCode};
use axum::response::sse::{Event as SseEvent, KeepAlive, KeepAliveStream, Sse};
use axum::response::{IntoResponse, Response};
use axum::Json;
use futures::stream::{self, BoxStream, StreamExt};
use mdle_wire::api::{
    parse_near, BankQuery, CivRequest, Health, MissionStatus, ReplayRequest, StatusEvent,
};
use mdle_wire::doc::{AlphabetDoc, BankMode, Execution, GoalDoc, MissionDoc, WorldDoc};
use serde::Deserialize;
use std::convert::Infallible;
use tokio::sync::broadcast;

pub use mdle_wire::limits::DEFAULT_PAGE as DEFAULT_LIMIT;
use mdle_wire::limits::MAX_ABS_NUMBER;
pub use mdle_wire::limits::MAX_PAGE as MAX_LIMIT;

type ApiResult<T> = Result<T, ApiError>;

/// `?limit=&cursor=`.
#[derive(Debug, Deserialize)]
pub struct ListQuery {
    limit: Option<u32>,
    cursor: Option<String>,
}

fn page_limit(limit: Option<u32>) -> ApiResult<u32> {
    match limit {
        None => Ok(DEFAULT_LIMIT),
        Some(l) if (1..=MAX_LIMIT).contains(&l) => Ok(l),
        Some(l) => Err(ApiError::bad_request(
            "invalid_query",
            format!("limit must be within 1..={MAX_LIMIT}, got {l}"),
        )),
    }
}

fn check_cursor(cursor: &Option<String>) -> ApiResult<()> {
    if cursor.as_ref().is_some_and(|c| c.len() > 200) {
        return Err(ApiError::bad_request("invalid_cursor", "cursor too long"));
    }
    Ok(())
}

fn check_id(id: i64) -> ApiResult<i64> {
    if id < 1 {
        return Err(ApiError::NotFound(format!("no resource with id {id}")));
    }
    Ok(id)
}

/// A 200 with a JSON body the store already wrote.
fn json_bytes(body: Vec<u8>) -> Response {
    // The content type `axum::Json` sets.
    let json = HeaderValue::from_static("application/json");
    ([(header::CONTENT_TYPE, json)], body).into_response()
}

fn created<T: serde::Serialize>(location: String, body: T) -> Response {
    let mut r = (StatusCode::CREATED, Json(body)).into_response();
    if let Ok(v) = HeaderValue::from_str(&location) {
        r.headers_mut().insert(header::LOCATION, v);
    }
    r
}

// ---------------------------------------------------------------------------
// Service
// ---------------------------------------------------------------------------

/// `GET /healthz`.
pub async fn health(State(s): State<AppState>) -> ApiResult<Json<Health>> {
    s.store.ping().await.map_err(|e| ApiError::Unavailable {
        code: "database_unavailable",
        message: format!("database does not answer: {e}"),
        retry_after: 1,
    })?;
    Ok(Json(Health {
        status: "ok".into(),
        version: env!("CARGO_PKG_VERSION").into(),
        queued: s.runner.queued(),
        queue_capacity: s.runner.config.queue_capacity,
        workers: s.runner.config.workers,
    }))
}

/// `GET /openapi.yaml`.
pub async fn openapi() -> impl IntoResponse {
    ([(header::CONTENT_TYPE, "application/yaml")], OPENAPI)
}

/// Fallback: no such route.
pub async fn no_route(req: axum::extract::Request) -> ApiError {
    ApiError::NoRoute(format!(
        "no route for {} {}",
        req.method(),
        req.uri().path()
    ))
}

/// Fallback: the route exists, not with this method.
pub async fn method_not_allowed() -> ApiError {
    ApiError::MethodNotAllowed
}

// ---------------------------------------------------------------------------
// Alphabets and worlds
// ---------------------------------------------------------------------------

/// `POST /v1/alphabets`.
pub async fn create_alphabet(
    State(s): State<AppState>,
    AppJson(doc): AppJson<AlphabetDoc>,
) -> ApiResult<Response> {
    let problems = bounds::check_alphabet(&doc);
    if !problems.is_empty() {
        return Err(ApiError::invalid_all(problems));
    }
    document::validate_alphabet(&doc)?;
    let stored = s.store.insert_alphabet(&doc).await?;
    Ok(created(format!("/v1/alphabets/{}", stored.id), stored))
}

/// `GET /v1/alphabets`.
pub async fn list_alphabets(
    State(s): State<AppState>,
    AppQuery(q): AppQuery<ListQuery>,
) -> ApiResult<Response> {
    check_cursor(&q.cursor)?;
    let page = s
        .store
        .alphabets(page_limit(q.limit)?, q.cursor.as_deref())
        .await?;
    Ok(Json(page).into_response())
}

/// `GET /v1/alphabets/{id}`.
pub async fn get_alphabet(
    State(s): State<AppState>,
    AppPath(id): AppPath<i64>,
) -> ApiResult<Response> {
    Ok(Json(s.store.alphabet(check_id(id)?).await?).into_response())
}

/// `POST /v1/worlds`.
pub async fn create_world(
    State(s): State<AppState>,
    AppJson(doc): AppJson<WorldDoc>,
) -> ApiResult<Response> {
    let problems = bounds::check_world(&doc);
    if !problems.is_empty() {
        return Err(ApiError::invalid_all(problems));
    }
    document::validate_world(&doc)?;
    let stored = s.store.insert_world(&doc).await?;
    Ok(created(format!("/v1/worlds/{}", stored.id), stored))
}

/// `GET /v1/worlds`.
pub async fn list_worlds(
    State(s): State<AppState>,
    AppQuery(q): AppQuery<ListQuery>,
) -> ApiResult<Response> {
    check_cursor(&q.cursor)?;
    let page = s
        .store
        .worlds(page_limit(q.limit)?, q.cursor.as_deref())
        .await?;
    Ok(Json(page).into_response())
}

/// `GET /v1/worlds/{id}`.
pub async fn get_world(
    State(s): State<AppState>,
    AppPath(id): AppPath<i64>,
) -> ApiResult<Response> {
    Ok(Json(s.store.world(check_id(id)?).await?).into_response())
}

// ---------------------------------------------------------------------------
// Missions
// ---------------------------------------------------------------------------

/// `?wait=true`.
#[derive(Debug, Deserialize)]
pub struct WaitQuery {
    #[serde(default)]
    wait: bool,
}

/// Submitted documents up to this size are prepared on the async thread: with
/// no stored world nor planner, that is a few tens of µs at most (the engine
/// bench prepares a 200-obstacle world in ~0.4 ms), less than the round trip to
/// the blocking pool costs under load.
const INLINE_PREPARE_BYTES: usize = 8 * 1024;

/// Validates a mission as the workers will run it: limits, references, meaning.
/// `size` is the size of the submitted JSON, when the document came in a body.
async fn validate(s: &AppState, doc: &MissionDoc, size: Option<usize>) -> ApiResult<()> {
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

fn idempotency_key(headers: &HeaderMap) -> ApiResult<Option<String>> {
    let Some(v) = headers.get("idempotency-key") else {
        return Ok(None);
    };
    let v = v
        .to_str()
        .ok()
        .filter(|v| !v.is_empty() && v.len() <= 200)
        .ok_or_else(|| {
            ApiError::bad_request(
                "invalid_header",
                "Idempotency-Key must be 1 to 200 visible ASCII characters",
            )
        })?;
    Ok(Some(v.to_string()))
}

/// `POST /v1/missions`.
pub async fn submit_mission(
    State(s): State<AppState>,
    AppQuery(q): AppQuery<WaitQuery>,
    headers: HeaderMap,
    SizedJson(doc, size): SizedJson<MissionDoc>,
) -> ApiResult<Response> {
    let key = idempotency_key(&headers)?;
    submit(&s, doc, Some(size), key, q.wait).await
}

/// Stores and queues a mission document; answers 202, or 200 with the result when `wait`.
async fn submit(
    s: &AppState,
    doc: MissionDoc,
    size: Option<usize>,
    key: Option<String>,
    wait: bool,
) -> ApiResult<Response> {
    if let Some(k) = &key {
        if let Some(existing) = s.store.mission_by_key(k).await? {
            return replayed(s, existing, &doc, wait).await;
        }
    }
    validate(s, &doc, size).await?;
    let permit = s.runner.reserve().ok_or_else(|| ApiError::Unavailable {
        code: "queue_full",
        message: format!(
            "the mission queue is full ({} waiting); retry later",
            s.runner.config.queue_capacity
        ),
        retry_after: 1,
    })?;
    let (row, new) = s.store.insert_mission(&doc, key.as_deref()).await?;
    if !new {
        drop(permit);
        return replayed(s, row, &doc, wait).await;
    }
    let live = s.runner.enqueue(permit, row.id);
    let rx = wait.then(|| live.events.subscribe());
    drop(live);
    match rx {
        Some(rx) => wait_for(s, row.id, rx).await,
        None => accepted(row),
    }
}

/// A retry with a known idempotency key: the first submission.
async fn replayed(
    s: &AppState,
    row: MissionRow,
    doc: &MissionDoc,
    wait: bool,
) -> ApiResult<Response> {
    if row.doc()? != *doc {
        return Err(ApiError::Conflict {
            code: "idempotency_mismatch",
            message: format!(
                "Idempotency-Key was first used for mission {} with a different document",
                row.id
            ),
        });
    }
    let mut r = if wait {
        match s.runner.live(row.id) {
            Some(live) => {
                let rx = live.events.subscribe();
                drop(live);
                wait_for(s, row.id, rx).await?
            }
            None => finished_or_accepted(s, row.id).await?,
        }
    } else {
        accepted(row)?
    };
    r.headers_mut()
        .insert("idempotent-replayed", HeaderValue::from_static("true"));
    Ok(r)
}

fn accepted(row: MissionRow) -> ApiResult<Response> {
    let mut r = (StatusCode::ACCEPTED, Json(row.record()?)).into_response();
    if let Ok(v) = HeaderValue::from_str(&format!("/v1/missions/{}", row.id)) {
        r.headers_mut().insert(header::LOCATION, v);
    }
    Ok(r)
}

/// 200 with the result if the mission has ended, else 202 with its record.
async fn finished_or_accepted(s: &AppState, id: i64) -> ApiResult<Response> {
    let row = s.store.mission(id).await?;
    if row.status()?.is_final() {
        Ok(Json(s.store.mission_result(id).await?).into_response())
    } else {
        accepted(row)
    }
}

async fn wait_for(
    s: &AppState,
    id: i64,
    mut rx: broadcast::Receiver<LiveMsg>,
) -> ApiResult<Response> {
    let deadline = tokio::time::Instant::now() + s.config.wait_timeout;
    loop {
        match tokio::time::timeout_at(deadline, rx.recv()).await {
            Err(_) => break,
            Ok(Ok(LiveMsg::Finished)) | Ok(Err(broadcast::error::RecvError::Closed)) => break,
            Ok(Ok(_)) | Ok(Err(broadcast::error::RecvError::Lagged(_))) => {}
        }
    }
    finished_or_accepted(s, id).await
}

/// `?status=&limit=&cursor=`.
#[derive(Debug, Deserialize)]
pub struct MissionListQuery {
    status: Option<MissionStatus>,
    limit: Option<u32>,
    cursor: Option<String>,
}

/// `GET /v1/missions`.
pub async fn list_missions(
    State(s): State<AppState>,
    AppQuery(q): AppQuery<MissionListQuery>,
) -> ApiResult<Response> {
    check_cursor(&q.cursor)?;
    let page = s
        .store
        .missions(q.status, page_limit(q.limit)?, q.cursor.as_deref())
        .await?;
    Ok(Json(page).into_response())
}

/// `GET /v1/missions/{id}`.
pub async fn get_mission(
    State(s): State<AppState>,
    AppPath(id): AppPath<i64>,
) -> ApiResult<Response> {
    Ok(Json(s.store.mission_result(check_id(id)?).await?).into_response())
}

fn sse<T: serde::Serialize>(name: &str, data: &T) -> SseEvent {
    SseEvent::default()
        .event(name)
        .json_data(data)
        .unwrap_or_else(|_| SseEvent::default().event(name).data("null"))
}

/// The stored events of a mission, its result and `end`.
async fn replay_events(s: AppState, id: i64) -> Vec<SseEvent> {
    match s.store.mission_result(id).await {
        Ok(result) => {
            let mut out = vec![sse(
                "status",
                &StatusEvent {
                    status: result.status,
                },
            )];
            out.extend(result.events.iter().map(|e| sse("node", e)));
            out.push(sse("result", &result));
            out.push(SseEvent::default().event("end").data("{}"));
            out
        }
        Err(e) => vec![
            sse("error", &serde_json::json!({"message": e.to_string()})),
            SseEvent::default().event("end").data("{}"),
        ],
    }
}

/// `GET /v1/missions/{id}/events`: progress and node events while the mission
/// runs, then `result` and `end`; for an ended mission, its stored events.
pub async fn mission_events(
    State(s): State<AppState>,
    AppPath(id): AppPath<i64>,
) -> ApiResult<Sse<KeepAliveStream<BoxStream<'static, Result<SseEvent, Infallible>>>>> {
    let id = check_id(id)?;
    // Subscribe before reading the status, so that no end is missed.
    let rx = s.runner.live(id).map(|l| l.events.subscribe());
    let row = s.store.mission(id).await?;
    let status = row.status()?;
    let stream: BoxStream<'static, Vec<SseEvent>> = match rx {
        Some(rx) if !status.is_final() => {
            let first = vec![sse("status", &StatusEvent { status })];
            let live = stream::unfold(Some((rx, s)), move |state| async move {
                let (mut rx, s) = state?;
                loop {
                    match rx.recv().await {
                        Ok(LiveMsg::Status(status)) => {
                            return Some((
                                vec![sse("status", &StatusEvent { status })],
                                Some((rx, s)),
                            ))
                        }
                        Ok(LiveMsg::Progress(p)) => {
                            return Some((vec![sse("progress", &p)], Some((rx, s))))
                        }
                        Ok(LiveMsg::Node(e)) => {
                            return Some((vec![sse("node", &*e)], Some((rx, s))))
                        }
                        Err(broadcast::error::RecvError::Lagged(_)) => continue,
                        Ok(LiveMsg::Finished) | Err(broadcast::error::RecvError::Closed) => {
                            let tail = match s.store.mission_result(id).await {
                                Ok(r) => vec![
                                    sse("result", &r),
                                    SseEvent::default().event("end").data("{}"),
                                ],
                                Err(e) => vec![
                                    sse("error", &serde_json::json!({"message": e.to_string()})),
                                    SseEvent::default().event("end").data("{}"),
                                ],
                            };
                            return Some((tail, None));
                        }
                    }
                }
            });
            stream::iter([first]).chain(live).boxed()
        }
        _ => stream::once(replay_events(s, id)).boxed(),
    };
    let events = stream
        .flat_map(|v| stream::iter(v.into_iter().map(Ok)))
        .boxed();
    Ok(Sse::new(events).keep_alive(KeepAlive::default()))
}

/// `POST /v1/missions/{id}/civ`.
pub async fn mission_civ(
    State(s): State<AppState>,
    AppPath(id): AppPath<i64>,
    AppJson(civ): AppJson<CivRequest>,
) -> ApiResult<Response> {
    let id = check_id(id)?;
    if civ.behavior.is_empty() || civ.behavior.len() > mdle_wire::limits::MAX_STRING {
        return Err(ApiError::invalid("behavior", "must be a behavior name"));
    }
    let row = s.store.mission(id).await?;
    let live = s
        .runner
        .live(id)
        .filter(|l| l.running.load(std::sync::atomic::Ordering::Relaxed));
    match live {
        Some(l) if row.status()? == MissionStatus::Running => {
            l.control.set_civ(&civ.behavior, civ.value);
            Ok((StatusCode::ACCEPTED, Json(row.record()?)).into_response())
        }
        _ => Err(ApiError::Conflict {
            code: "not_running",
            message: format!("mission {id} is {}, not running", row.status),
        }),
    }
}

/// `POST /v1/missions/{id}/cancel`.
pub async fn cancel_mission(
    State(s): State<AppState>,
    AppPath(id): AppPath<i64>,
) -> ApiResult<Response> {
    let id = check_id(id)?;
    let row = s.store.mission(id).await?;
    let status = row.status()?;
    if status.is_final() {
        return Err(ApiError::Conflict {
            code: "already_finished",
            message: format!("mission {id} is already {}", row.status),
        });
    }
    if s.store.cancel_queued(id).await? {
        s.runner.cancelled_while_queued(id);
    } else if let Some(live) = s.runner.live(id) {
        live.control.cancel();
    }
    let row = s.store.mission(id).await?;
    Ok((StatusCode::ACCEPTED, Json(row.record()?)).into_response())
}

fn svg_response(body: String) -> Response {
    ([(header::CONTENT_TYPE, "image/svg+xml")], body).into_response()
}

/// The world a mission ran in (inline or stored; empty if neither).
async fn world_of(s: &AppState, doc: &MissionDoc) -> ApiResult<WorldDoc> {
    if let Some(w) = &doc.world {
        return Ok(w.clone());
    }
    if let Some(id) = doc.world_id {
        return Ok(s.store.world(id).await?.document);
    }
    Ok(WorldDoc {
        name: "empty".into(),
        description: None,
        obstacles: Vec::new(),
    })
}

async fn render(
    world: WorldDoc,
    execution: Execution,
    goal: Option<GoalDoc>,
) -> ApiResult<Response> {
    let body = tokio::task::spawn_blocking(move || svg::render(&world, &execution, goal.as_ref()))
        .await
        .map_err(|e| ApiError::Internal(format!("rendering failed: {e}")))?;
    Ok(svg_response(body))
}

/// `GET /v1/missions/{id}/trajectory.svg`.
pub async fn mission_svg(
    State(s): State<AppState>,
    AppPath(id): AppPath<i64>,
) -> ApiResult<Response> {
    let id = check_id(id)?;
    let row = s.store.mission(id).await?;
    let doc = row.doc()?;
    let world = world_of(&s, &doc).await?;
    let execution = s.store.mission_execution(id).await?.unwrap_or_default();
    render(world, execution, doc.goal).await
}

// ---------------------------------------------------------------------------
// The bank
// ---------------------------------------------------------------------------

/// `GET /v1/bank`.
pub async fn list_bank(
    State(s): State<AppState>,
    AppQuery(q): AppQuery<BankQuery>,
) -> ApiResult<Response> {
    check_cursor(&q.cursor)?;
    if q.model.as_ref().is_some_and(|m| m.len() > 200) {
        return Err(ApiError::bad_request("invalid_query", "model too long"));
    }
    if q.near.as_ref().is_some_and(|m| m.len() > 200) {
        return Err(ApiError::bad_request("invalid_query", "near too long"));
    }
    let limit = page_limit(q.limit)?;
    let Some(near) = &q.near else {
        if q.tolerance.is_some() {
            return Err(ApiError::bad_request(
                "invalid_query",
                "tolerance is given only with near",
            ));
        }
        return Ok(json_bytes(s.store.bank_json(&q, limit).await?));
    };
    let near = parse_near(near).map_err(|m| ApiError::bad_request("invalid_query", m))?;
    if let Some(t) = q.tolerance {
        if !(t.is_finite() && t > 0.0 && t <= MAX_ABS_NUMBER) {
            return Err(ApiError::bad_request(
                "invalid_query",
                format!("tolerance must be in (0, {MAX_ABS_NUMBER:e}], got {t}"),
            ));
        }
    }
    if q.sort.is_some() || q.cursor.is_some() {
        return Err(ApiError::bad_request(
            "invalid_query",
            "near orders by distance in one page: sort and cursor are not allowed with it",
        ));
    }
    Ok(json_bytes(
        s.store.bank_near_json(&q, near, q.tolerance, limit).await?,
    ))
}

/// `GET /v1/bank/{id}`.
pub async fn get_bank(State(s): State<AppState>, AppPath(id): AppPath<i64>) -> ApiResult<Response> {
    Ok(json_bytes(s.store.bank_entry_json(check_id(id)?).await?))
}

/// `POST /v1/bank/{id}/replay`: simulates the entry again, by default from its
/// source start state and start time in its source world, with bank mode `off`.
pub async fn replay_bank(
    State(s): State<AppState>,
    AppPath(id): AppPath<i64>,
    AppQuery(q): AppQuery<WaitQuery>,
    body: RawBody,
) -> ApiResult<Response> {
    let id = check_id(id)?;
    let req: ReplayRequest = body.json()?.unwrap_or_default();
    if req.world.is_some() && req.world_id.is_some() {
        return Err(ApiError::invalid(
            "world_id",
            "give either `world` or `world_id`, not both",
        ));
    }
    let entry = s.store.bank_entry(id).await?;
    let source = s.store.mission(entry.source_mission).await?.doc()?;
    let start = req.start.unwrap_or_else(|| entry.start_state.clone());
    let mut doc = bank::replay_document(&source, &entry.body, start, entry.start_time);
    if let Some(w) = req.world {
        doc.world = Some(w);
        doc.world_id = None;
    } else if let Some(w) = req.world_id {
        doc.world = None;
        doc.world_id = Some(w);
    }
    doc.bank = BankMode::Off.into();
    submit(&s, doc, None, None, q.wait).await
}

/// `GET /v1/bank/{id}/trajectory.svg`: the source execution between the entry's
/// start and end.
pub async fn bank_svg(State(s): State<AppState>, AppPath(id): AppPath<i64>) -> ApiResult<Response> {
    let entry = s.store.bank_entry(check_id(id)?).await?;
    let row = s.store.mission(entry.source_mission).await?;
    let doc = row.doc()?;
    let world = world_of(&s, &doc).await?;
    let mut e = s
        .store
        .mission_execution(entry.source_mission)
        .await?
        .unwrap_or_default();
    let (t0, t1) = (
        entry.start_time,
        entry.start_time + entry.performance.duration,
    );
    let eps = 1e-9 * (1.0 + t1.abs());
    e.trajectory
        .retain(|p| p[0] >= t0 - eps && p[0] <= t1 + eps);
    e.events
        .retain(|ev| ev.start >= t0 - eps && ev.end <= t1 + eps);
    e.final_state = entry.end_state.clone();
    e.final_time = t1;
    render(world, e, doc.goal).await
}
