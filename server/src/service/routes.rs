//! The handlers of docs/http.md: each parses its request, calls one use-case
//! of [`super::app`] and shapes the answer (status, headers, JSON).

use super::app::{self, check_cursor, page_limit, Submission, Submitted};
use super::auth::Caller;
use super::error::ApiError;
use super::extract::{AppJson, AppPath, AppQuery, RawBody};
use super::keys;
use super::notation::{self as http_notation, SizedDoc};
use super::{sse, AppState, OPENAPI};
use axum::extract::State;
use axum::http::{header, HeaderMap, HeaderValue, StatusCode};
use axum::response::sse::{Event as SseEvent, KeepAlive, KeepAliveStream, Sse};
use axum::response::{IntoResponse, Response};
use axum::Json;
use futures::stream::{BoxStream, StreamExt};
use mdle_wire::api::ErrorCode;
use mdle_wire::api::{BankQuery, CivRequest, Health, MissionRecord, MissionStatus, ReplayRequest};
use mdle_wire::doc::{AlphabetDoc, MissionDoc, WorldDoc};
use serde::Deserialize;
use std::convert::Infallible;

type ApiResult<T> = Result<T, ApiError>;

/// `?limit=&cursor=`.
#[derive(Debug, Deserialize)]
pub struct ListQuery {
    limit: Option<u32>,
    cursor: Option<String>,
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
    Ok(Json(app::health(&s).await?))
}

/// `GET /readyz`: 200 when the service takes missions now (the database
/// answers, it is not shutting down, the queue has room), else 503 with the reasons.
pub async fn ready(State(s): State<AppState>) -> Response {
    let body = app::readiness(&s).await;
    if body.reasons.is_empty() {
        return (StatusCode::OK, Json(body)).into_response();
    }
    let mut r = (StatusCode::SERVICE_UNAVAILABLE, Json(body)).into_response();
    r.headers_mut()
        .insert(header::RETRY_AFTER, HeaderValue::from_static("1"));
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
    SizedDoc(doc, _): SizedDoc<AlphabetDoc>,
) -> ApiResult<Response> {
    let stored = app::create_alphabet(&s, &doc).await?;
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
    let stored = app::create_world(&s, &doc).await?;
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
                ErrorCode::InvalidHeader,
                "Idempotency-Key must be 1 to 200 visible ASCII characters",
            )
        })?;
    Ok(Some(v.to_string()))
}

/// `POST /v1/missions`.
pub async fn submit_mission(
    State(s): State<AppState>,
    caller: Caller,
    AppQuery(q): AppQuery<WaitQuery>,
    headers: HeaderMap,
    SizedDoc(doc, size): SizedDoc<MissionDoc>,
) -> ApiResult<Response> {
    let key = idempotency_key(&headers)?;
    Ok(submitted(
        app::submit_as(&s, doc, Some(size), key, q.wait, &caller).await?,
    ))
}

/// The answer to a submission: 202 with the record (and `Location`), or 200
/// with the result when it ended while the request waited.
fn submitted(submission: Submission) -> Response {
    let mut r = match submission.state {
        Submitted::Accepted(record) => accepted(*record),
        Submitted::Ended(result) => Json(result).into_response(),
    };
    if submission.replayed {
        r.headers_mut()
            .insert("idempotent-replayed", HeaderValue::from_static("true"));
    }
    r
}

fn accepted(record: MissionRecord) -> Response {
    let location = format!("/v1/missions/{}", record.id);
    let mut r = (StatusCode::ACCEPTED, Json(record)).into_response();
    if let Ok(v) = HeaderValue::from_str(&location) {
        r.headers_mut().insert(header::LOCATION, v);
    }
    r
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

/// `GET /v1/missions/{id}`: the result; `include=` selects the heavy parts.
/// A finished mission has an `ETag` (`If-None-Match` answers 304).
pub async fn get_mission(
    State(s): State<AppState>,
    AppPath(id): AppPath<i64>,
    AppQuery(q): AppQuery<IncludeQuery>,
    headers: HeaderMap,
) -> ApiResult<Response> {
    let (body, ended) = app::result_json(&s, check_id(id)?, q.include.as_deref()).await?;
    if ended {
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

/// `GET /v1/missions/{id}/events`: progress and node events while the mission
/// runs, then `result` and `end`; for an ended mission, its stored events
/// ([`sse`]). A late subscriber first gets the nodes already ended (the last
/// `SSE_BACKLOG`), and `Last-Event-ID: k` resumes after node k. On shutdown a
/// running mission's stream ends with a `shutdown` event.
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
    let events = sse::events(s, id, after).await?.map(Ok).boxed();
    Ok(Sse::new(events).keep_alive(KeepAlive::default()))
}

/// `POST /v1/missions/{id}/civ`.
pub async fn mission_civ(
    State(s): State<AppState>,
    caller: Caller,
    AppPath(id): AppPath<i64>,
    AppJson(civ): AppJson<CivRequest>,
) -> ApiResult<Response> {
    keys::check_owner(&s, &caller, check_id(id)?).await?;
    let record = app::set_civ(&s, check_id(id)?, civ).await?;
    Ok((StatusCode::ACCEPTED, Json(record)).into_response())
}

/// `POST /v1/missions/{id}/cancel`: 202 with what will happen
/// (`cancelled` at once, or `cancelling` until the worker sees it).
pub async fn cancel_mission(
    State(s): State<AppState>,
    caller: Caller,
    AppPath(id): AppPath<i64>,
) -> ApiResult<Response> {
    keys::check_owner(&s, &caller, check_id(id)?).await?;
    let answer = app::cancel(&s, check_id(id)?).await?;
    Ok((StatusCode::ACCEPTED, Json(answer)).into_response())
}

fn svg_response(body: String) -> Response {
    ([(header::CONTENT_TYPE, "image/svg+xml")], body).into_response()
}

/// `GET /v1/missions/{id}/trajectory.svg`.
pub async fn mission_svg(
    State(s): State<AppState>,
    AppPath(id): AppPath<i64>,
) -> ApiResult<Response> {
    Ok(svg_response(app::mission_picture(&s, check_id(id)?).await?))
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
    Ok(json_bytes(app::bank_page(&s, &q).await?))
}

/// `GET /v1/bank/{id}`, with an `ETag` (`If-None-Match` answers 304); with
/// `Accept: text/x-mdle`, its program in the notation.
pub async fn get_bank(
    State(s): State<AppState>,
    AppPath(id): AppPath<i64>,
    headers: HeaderMap,
) -> ApiResult<Response> {
    if http_notation::wants_notation(&headers) {
        let entry = s.store.bank_entry(check_id(id)?).await?;
        return Ok(http_notation::bank_entry_text(&entry));
    }
    let body = s.store.bank_entry_json(check_id(id)?).await?;
    Ok(tagged(&headers, body, "application/json", REVALIDATE))
}

/// `GET /v1/bank/{id}/notation`: the entry's program in the notation (as
/// `GET /v1/bank/{id}` with `Accept: text/x-mdle`; its own operation, so that
/// clients generated from `openapi.yaml` read `GET /v1/bank/{id}` as JSON).
pub async fn bank_notation(
    State(s): State<AppState>,
    AppPath(id): AppPath<i64>,
) -> ApiResult<Response> {
    let entry = s.store.bank_entry(check_id(id)?).await?;
    Ok(http_notation::bank_entry_text(&entry))
}

/// `POST /v1/bank/{id}/replay`: simulates the entry again, by default from its
/// source start state and start time in its source world, with bank mode `off`.
pub async fn replay_bank(
    State(s): State<AppState>,
    caller: Caller,
    AppPath(id): AppPath<i64>,
    AppQuery(q): AppQuery<WaitQuery>,
    body: RawBody,
) -> ApiResult<Response> {
    let id = check_id(id)?;
    let req: ReplayRequest = body.json()?.unwrap_or_default();
    Ok(submitted(
        app::replay_as(&s, id, req, q.wait, &caller).await?,
    ))
}

/// `GET /v1/bank/{id}/trajectory.svg`: the source execution between the entry's
/// start and end.
pub async fn bank_svg(State(s): State<AppState>, AppPath(id): AppPath<i64>) -> ApiResult<Response> {
    Ok(svg_response(
        app::bank_picture(&s, check_id(id)?, false, Vec::new()).await?,
    ))
}
