//! The handlers of docs/http.md. They parse, call the store and the runner, and answer;
//! no SQL here, no simulation on the async threads.

use super::error::ApiError;
use super::extract::{AppJson, AppPath, AppQuery, RawBody};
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
    parse_near, BankQuery, CancelAnswer, CancelState, CivRequest, Health, MissionStatus, Readiness,
    ReplayRequest, StatusEvent,
};
use mdle_wire::doc::{AlphabetDoc, BankMode, Execution, GoalDoc, MissionDoc, WorldDoc};
use serde::Deserialize;
use std::convert::Infallible;
use tokio::sync::broadcast;

use mdle_wire::limits::MAX_ABS_NUMBER;
use mdle_wire::limits::{DEFAULT_PAGE, MAX_PAGE};

type ApiResult<T> = Result<T, ApiError>;

/// `?limit=&cursor=`.
#[derive(Debug, Deserialize)]
pub struct ListQuery {
    limit: Option<u32>,
    cursor: Option<String>,
}

fn page_limit(limit: Option<u32>) -> ApiResult<u32> {
    match limit {
        None => Ok(DEFAULT_PAGE),
        Some(l) if (1..=MAX_PAGE).contains(&l) => Ok(l),
        Some(l) => Err(ApiError::bad_request(
            "invalid_query",
            format!("limit must be within 1..={MAX_PAGE}, got {l}"),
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
        message: format!(
            "the {} database does not answer: {e}",
            s.store.kind().as_str()
        ),
        retry_after: 1,
    })?;
    Ok(Json(Health {
        status: "ok".into(),
        version: env!("CARGO_PKG_VERSION").into(),
        queued: s.runner.queued(),
        queue_capacity: s.runner.config.queue_capacity,
        workers: s.runner.config.workers,
        database: "ok".into(),
        database_kind: s.store.kind().as_str().into(),
        replica: s.runner.replica.to_string(),
    }))
}

/// `GET /readyz`: 200 when the service takes missions now (the database
/// answers, it is not shutting down, the queue has room), else 503 with the reasons.
pub async fn ready(State(s): State<AppState>) -> Response {
    let mut reasons = Vec::new();
    if s.store.ping().await.is_err() {
        reasons.push("database_unavailable".to_string());
    }
    if s.runner.is_shutting_down() {
        reasons.push("shutting_down".to_string());
    }
    if s.runner.queued() >= s.runner.config.queue_capacity {
        reasons.push("queue_full".to_string());
    }
    let status = if reasons.is_empty() {
        StatusCode::OK
    } else {
        StatusCode::SERVICE_UNAVAILABLE
    };
    let body = Readiness {
        status: if reasons.is_empty() {
            "ready"
        } else {
            "not_ready"
        }
        .into(),
        reasons,
    };
    let mut r = (status, Json(body)).into_response();
    if status != StatusCode::OK {
        r.headers_mut()
            .insert(header::RETRY_AFTER, HeaderValue::from_static("1"));
    }
    r
}

/// `GET /openapi.yaml`: the contract, always as YAML text (whatever `Accept` asks).
pub async fn openapi() -> impl IntoResponse {
    (
        [(
            header::CONTENT_TYPE,
            HeaderValue::from_static("application/yaml"),
        )],
        OPENAPI,
    )
}

/// A weak entity tag of a body (FNV-1a, 64 bits): equal bodies, equal tags.
fn etag_of(body: &[u8]) -> String {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for b in body {
        h ^= u64::from(*b);
        h = h.wrapping_mul(0x0100_0000_01b3);
    }
    format!("W/\"{h:016x}-{}\"", body.len())
}

/// Whether `If-None-Match` names `tag` (weak comparison, `*` matches any).
fn none_match(headers: &HeaderMap, tag: &str) -> bool {
    headers
        .get_all(header::IF_NONE_MATCH)
        .iter()
        .filter_map(|v| v.to_str().ok())
        .flat_map(|v| v.split(','))
        .map(|t| t.trim())
        .any(|t| t == "*" || t.trim_start_matches("W/") == tag.trim_start_matches("W/"))
}

/// A 200 with `ETag` and `Cache-Control`, or a 304 when the client's copy is current.
fn tagged(
    headers: &HeaderMap,
    body: Vec<u8>,
    content_type: &'static str,
    cache: &'static str,
) -> Response {
    let tag = etag_of(&body);
    let mut r = if none_match(headers, &tag) {
        StatusCode::NOT_MODIFIED.into_response()
    } else {
        (
            [(header::CONTENT_TYPE, HeaderValue::from_static(content_type))],
            body,
        )
            .into_response()
    };
    if let Ok(v) = HeaderValue::from_str(&tag) {
        r.headers_mut().insert(header::ETAG, v);
    }
    r.headers_mut()
        .insert(header::CACHE_CONTROL, HeaderValue::from_static(cache));
    r
}

/// `Cache-Control` of a stored thing that may still change in small ways
/// (a finished mission's promoted entries, a bank entry's counters): keep it,
/// revalidate with its `ETag`.
const REVALIDATE: &str = "no-cache";

/// Fallback: no such route (a web page saying so when a browser asks outside `/v1`).
pub async fn no_route(req: axum::extract::Request) -> Response {
    let browser = req
        .headers()
        .get(header::ACCEPT)
        .and_then(|v| v.to_str().ok())
        .is_some_and(|v| v.contains("text/html"));
    let path = req.uri().path();
    if browser && !path.starts_with("/v1/") {
        return crate::web::not_found_page(path);
    }
    ApiError::NoRoute(format!("no route for {} {}", req.method(), path)).into_response()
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
    super::notation::SizedDoc(doc, _): super::notation::SizedDoc<AlphabetDoc>,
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
    super::notation::SizedDoc(doc, size): super::notation::SizedDoc<MissionDoc>,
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
    let permit = reserve(s)?;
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

/// A slot of the mission queue, or 503 `queue_full` (before anything is stored).
fn reserve(s: &AppState) -> ApiResult<tokio::sync::mpsc::Permit<'_, i64>> {
    s.runner.reserve().ok_or_else(|| ApiError::Unavailable {
        code: "queue_full",
        message: format!(
            "the mission queue is full ({} waiting); retry later",
            s.runner.config.queue_capacity
        ),
        retry_after: 1,
    })
}

/// Validates, stores and queues a mission document from a web page; its id.
pub(crate) async fn queue(s: &AppState, doc: MissionDoc, size: Option<usize>) -> ApiResult<i64> {
    validate(s, &doc, size).await?;
    let permit = reserve(s)?;
    let (row, _) = s.store.insert_mission(&doc, None).await?;
    drop(s.runner.enqueue(permit, row.id));
    Ok(row.id)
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
        match s.runner.follow(&s.store, row.id) {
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
            Ok(Ok(LiveMsg::Finished | LiveMsg::Shutdown))
            | Ok(Err(broadcast::error::RecvError::Closed)) => break,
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

/// `?include=`: which parts of a mission's result to send.
#[derive(Debug, Deserialize)]
pub struct IncludeQuery {
    include: Option<String>,
}

/// The parts of a result that `include=` selects; the others are always sent.
const PARTS: [&str; 5] = ["events", "trajectory", "planner", "promoted", "bank_log"];

/// The parts to leave out: every part not named by `include` (all kept without it).
fn excluded(include: Option<&str>) -> ApiResult<Vec<&'static str>> {
    let Some(list) = include else {
        return Ok(Vec::new());
    };
    if list.len() > 64 {
        return Err(ApiError::bad_request(
            "invalid_query",
            "include: at most 64 characters (each part once)",
        ));
    }
    let mut named = Vec::new();
    for part in list.split(',').map(str::trim).filter(|p| !p.is_empty()) {
        match PARTS.iter().find(|p| **p == part) {
            Some(p) => named.push(*p),
            None => {
                return Err(ApiError::bad_request(
                    "invalid_query",
                    format!(
                        "include: unknown part `{part}`, expected some of {}",
                        PARTS.join(", ")
                    ),
                ))
            }
        }
    }
    Ok(PARTS.into_iter().filter(|p| !named.contains(p)).collect())
}

/// A mission's result as JSON, without the `excluded` parts (and without
/// `bank_log_next` when the bank log is left out).
fn result_json(result: &mdle_wire::api::MissionResult, excluded: &[&str]) -> ApiResult<Vec<u8>> {
    let mut v = serde_json::to_value(result)
        .map_err(|e| ApiError::Internal(format!("serializing a result: {e}")))?;
    if let Some(o) = v.as_object_mut() {
        for part in excluded {
            o.remove(*part);
            if *part == "bank_log" {
                o.remove("bank_log_next");
            }
        }
    }
    serde_json::to_vec(&v).map_err(|e| ApiError::Internal(format!("serializing a result: {e}")))
}

/// `GET /v1/missions/{id}`: the result; `include=` selects the heavy parts.
/// A finished mission has an `ETag` (`If-None-Match` answers 304).
pub async fn get_mission(
    State(s): State<AppState>,
    AppPath(id): AppPath<i64>,
    AppQuery(q): AppQuery<IncludeQuery>,
    headers: HeaderMap,
) -> ApiResult<Response> {
    let excluded = excluded(q.include.as_deref())?;
    let result = s.store.mission_result(check_id(id)?).await?;
    let body = result_json(&result, &excluded)?;
    if result.status.is_final() {
        Ok(tagged(&headers, body, "application/json", REVALIDATE))
    } else {
        let mut r = json_bytes(body);
        r.headers_mut()
            .insert(header::CACHE_CONTROL, HeaderValue::from_static("no-store"));
        Ok(r)
    }
}

/// `GET /v1/missions/{id}/bank_log`: the bank log of a mission by pages, in decision order.
pub async fn mission_bank_log(
    State(s): State<AppState>,
    AppPath(id): AppPath<i64>,
    AppQuery(q): AppQuery<ListQuery>,
) -> ApiResult<Response> {
    let id = check_id(id)?;
    check_cursor(&q.cursor)?;
    let limit = page_limit(q.limit)?;
    s.store.mission(id).await?;
    Ok(Json(
        s.store
            .bank_log_page(id, limit, q.cursor.as_deref())
            .await?,
    )
    .into_response())
}

fn sse<T: serde::Serialize>(name: &str, data: &T, id: u64) -> SseEvent {
    SseEvent::default()
        .event(name)
        .id(id.to_string())
        .json_data(data)
        .unwrap_or_else(|_| SseEvent::default().event(name).data("null"))
}

fn end_event(id: u64) -> SseEvent {
    SseEvent::default()
        .event("end")
        .id(id.to_string())
        .data("{}")
}

/// The stored events of a mission after node `after`, its result and `end`.
async fn replay_events(s: AppState, id: i64, after: u64) -> Vec<SseEvent> {
    match s.store.mission_result(id).await {
        Ok(result) => {
            let n = result.events.len() as u64;
            let last = after.min(n);
            let mut out = vec![sse(
                "status",
                &StatusEvent {
                    status: result.status,
                },
                last,
            )];
            out.extend(
                result
                    .events
                    .iter()
                    .enumerate()
                    .skip(last as usize)
                    .map(|(i, e)| sse("node", e, i as u64 + 1)),
            );
            out.push(sse("result", &result, n.max(last)));
            out.push(end_event(n.max(last)));
            out
        }
        Err(e) => vec![
            sse(
                "error",
                &serde_json::json!({"message": e.to_string()}),
                after,
            ),
            end_event(after),
        ],
    }
}

/// The state of a live event stream.
struct Follow {
    rx: broadcast::Receiver<LiveMsg>,
    live: std::sync::Arc<super::runner::Live>,
    s: AppState,
    id: i64,
    /// Number of the last node sent (the `id:` of every event).
    last: u64,
}

impl Follow {
    /// Node events of the backlog after `last` (a `gap` first if some were dropped).
    fn take_backlog(&mut self) -> Vec<SseEvent> {
        let backlog = self.live.backlog.lock().unwrap_or_else(|e| e.into_inner());
        let mut out = Vec::new();
        if let Some((first, _)) = backlog.front() {
            if *first > self.last + 1 {
                out.push(sse(
                    "gap",
                    &serde_json::json!({"from": self.last + 1, "to": first - 1}),
                    first - 1,
                ));
                self.last = first - 1;
            }
        }
        for (k, e) in backlog.iter() {
            if *k > self.last {
                out.push(sse("node", &**e, *k));
                self.last = *k;
            }
        }
        out
    }

    /// The next events to send, `None` once the stream is over.
    async fn next(mut self) -> Option<(Vec<SseEvent>, Option<Follow>)> {
        loop {
            match self.rx.recv().await {
                Ok(LiveMsg::Status(status)) => {
                    let e = sse("status", &StatusEvent { status }, self.last);
                    return Some((vec![e], Some(self)));
                }
                Ok(LiveMsg::Progress(p)) => {
                    let e = sse("progress", &p, self.last);
                    return Some((vec![e], Some(self)));
                }
                Ok(LiveMsg::Node(k, e)) => {
                    if k <= self.last {
                        continue;
                    }
                    if k > self.last + 1 {
                        // Missed while lagging: the backlog has them.
                        let out = self.take_backlog();
                        return Some((out, Some(self)));
                    }
                    self.last = k;
                    return Some((vec![sse("node", &*e, k)], Some(self)));
                }
                Err(broadcast::error::RecvError::Lagged(_)) => {
                    let out = self.take_backlog();
                    if out.is_empty() {
                        continue;
                    }
                    return Some((out, Some(self)));
                }
                Ok(LiveMsg::Shutdown) => {
                    let e = sse(
                        "shutdown",
                        &serde_json::json!({
                            "message": "the server is shutting down; the mission stays running and runs again after a restart"
                        }),
                        self.last,
                    );
                    return Some((vec![e], None));
                }
                Ok(LiveMsg::Finished) | Err(broadcast::error::RecvError::Closed) => {
                    if self.s.runner.is_shutting_down() {
                        let e = sse(
                            "shutdown",
                            &serde_json::json!({"message": "the server is shutting down"}),
                            self.last,
                        );
                        return Some((vec![e], None));
                    }
                    let tail = match self.s.store.mission_result(self.id).await {
                        Ok(r) => {
                            let n = (r.events.len() as u64).max(self.last);
                            vec![sse("result", &r, n), end_event(n)]
                        }
                        Err(e) => vec![
                            sse(
                                "error",
                                &serde_json::json!({"message": e.to_string()}),
                                self.last,
                            ),
                            end_event(self.last),
                        ],
                    };
                    return Some((tail, None));
                }
            }
        }
    }
}

/// `GET /v1/missions/{id}/events`: progress and node events while the mission
/// runs, then `result` and `end`; for an ended mission, its stored events.
/// Every event has an `id:`, the number of the last node event sent (nodes
/// are numbered from 1 in the order they ended); a late subscriber first gets
/// the nodes already ended (the last `SSE_BACKLOG`), and `Last-Event-ID: k`
/// resumes after node k. On shutdown a running mission's stream ends with a
/// `shutdown` event.
pub async fn mission_events(
    State(s): State<AppState>,
    AppPath(id): AppPath<i64>,
    headers: HeaderMap,
) -> ApiResult<Sse<KeepAliveStream<BoxStream<'static, Result<SseEvent, Infallible>>>>> {
    let id = check_id(id)?;
    let after: u64 = headers
        .get("last-event-id")
        .and_then(|v| v.to_str().ok())
        .and_then(|v| v.trim().parse().ok())
        .unwrap_or(0);
    // Subscribe before reading the status, so that no end is missed.
    let live = s.runner.follow(&s.store, id);
    let rx = live.as_ref().map(|l| l.events.subscribe());
    let row = s.store.mission(id).await?;
    let status = row.status()?;
    let stream: BoxStream<'static, Vec<SseEvent>> = match (live, rx) {
        (Some(live), Some(rx)) if !status.is_final() => {
            let mut follow = Follow {
                rx,
                live,
                s,
                id,
                last: after,
            };
            let backlog = follow.take_backlog();
            let mut first = vec![sse("status", &StatusEvent { status }, after)];
            first.extend(backlog);
            let rest =
                stream::unfold(Some(follow), |state| async move { state?.next().await }).fuse();
            stream::iter([first]).chain(rest).boxed()
        }
        _ => stream::once(replay_events(s, id, after)).boxed(),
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
            if let Some(Some(names)) = l.behaviors.get() {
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
            l.control.set_civ(&civ.behavior, civ.value);
            Ok((StatusCode::ACCEPTED, Json(row.record()?)).into_response())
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
            Ok((StatusCode::ACCEPTED, Json(row.record()?)).into_response())
        }
        _ => Err(ApiError::Conflict {
            code: "not_running",
            message: format!("mission {id} is {}, not running", row.status),
        }),
    }
}

/// `POST /v1/missions/{id}/cancel`: 202 with what will happen
/// (`cancelled` at once, or `cancelling` until the worker sees it).
pub async fn cancel_mission(
    State(s): State<AppState>,
    AppPath(id): AppPath<i64>,
) -> ApiResult<Response> {
    let answer = cancel(&s, check_id(id)?).await?;
    Ok((StatusCode::ACCEPTED, Json(answer)).into_response())
}

/// Cancels a queued or running mission (409 when it has ended); shared by
/// the JSON route and the web pages.
pub(crate) async fn cancel(s: &AppState, id: i64) -> ApiResult<CancelAnswer> {
    let row = s.store.mission(id).await?;
    let status = row.status()?;
    if status.is_final() {
        return Err(ApiError::Conflict {
            code: "already_finished",
            message: format!("mission {id} is already {}", row.status),
        });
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
        .filter(|l| !s.runner.is_shared() || l.running.load(std::sync::atomic::Ordering::Relaxed));
    if let Some(live) = here {
        live.control.cancel();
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
        return Err(ApiError::Conflict {
            code: "already_finished",
            message: format!("mission {id} is already {}", row.status),
        });
    }
    Ok(answer(
        CancelState::Cancelling,
        "it ends `cancelled` once its worker sees the request",
    ))
}

fn svg_response(body: String) -> Response {
    ([(header::CONTENT_TYPE, "image/svg+xml")], body).into_response()
}

/// The world a mission ran in (inline or stored; empty if neither).
pub(crate) async fn world_of(s: &AppState, doc: &MissionDoc) -> ApiResult<WorldDoc> {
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

async fn render(world: WorldDoc, execution: Execution, goal: Option<GoalDoc>) -> ApiResult<String> {
    tokio::task::spawn_blocking(move || svg::render(&world, &execution, goal.as_ref()))
        .await
        .map_err(|e| ApiError::Internal(format!("rendering failed: {e}")))
}

/// `GET /v1/missions/{id}/trajectory.svg`.
pub async fn mission_svg(
    State(s): State<AppState>,
    AppPath(id): AppPath<i64>,
) -> ApiResult<Response> {
    Ok(svg_response(mission_picture(&s, check_id(id)?).await?))
}

/// The picture of mission `id` (empty path while it has not ended).
pub(crate) async fn mission_picture(s: &AppState, id: i64) -> ApiResult<String> {
    let row = s.store.mission(id).await?;
    let doc = row.doc()?;
    let world = world_of(s, &doc).await?;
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

/// `GET /v1/bank/{id}`, with an `ETag` (`If-None-Match` answers 304); with
/// `Accept: text/x-mdle`, its program in the notation.
pub async fn get_bank(
    State(s): State<AppState>,
    AppPath(id): AppPath<i64>,
    headers: HeaderMap,
) -> ApiResult<Response> {
    if super::notation::wants_notation(&headers) {
        let entry = s.store.bank_entry(check_id(id)?).await?;
        return Ok(super::notation::bank_entry_text(&entry));
    }
    let body = s.store.bank_entry_json(check_id(id)?).await?;
    Ok(tagged(&headers, body, "application/json", REVALIDATE))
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
    let mut doc = replay_doc(&s, id, req.start).await?;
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

/// The replay of bank entry `id` (from `start`, by default its source's start
/// state), in its source's world, with bank mode `off`.
pub(crate) async fn replay_doc(
    s: &AppState,
    id: i64,
    start: Option<Vec<f64>>,
) -> ApiResult<MissionDoc> {
    let entry = s.store.bank_entry(id).await?;
    let source = s.store.mission(entry.source_mission).await?.doc()?;
    let start = start.unwrap_or_else(|| entry.start_state.clone());
    let mut doc = bank::replay_document(&source, &entry.body, start, entry.start_time);
    doc.bank = BankMode::Off.into();
    Ok(doc)
}

/// `GET /v1/bank/{id}/trajectory.svg`: the source execution between the entry's
/// start and end.
pub async fn bank_svg(State(s): State<AppState>, AppPath(id): AppPath<i64>) -> ApiResult<Response> {
    Ok(svg_response(bank_picture(&s, check_id(id)?, false).await?))
}

/// The picture of bank entry `id`: its source execution between its start and
/// end, framed on it (`thumb`: the small picture of the lists).
pub(crate) async fn bank_picture(s: &AppState, id: i64, thumb: bool) -> ApiResult<String> {
    let entry = s.store.bank_entry(id).await?;
    let row = s.store.mission(entry.source_mission).await?;
    let doc = row.doc()?;
    let world = world_of(s, &doc).await?;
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
    tokio::task::spawn_blocking(move || {
        if thumb {
            svg::thumbnail(&world, &e)
        } else {
            svg::render_focused(&world, &e, doc.goal.as_ref())
        }
    })
    .await
    .map_err(|e| ApiError::Internal(format!("rendering failed: {e}")))
}
