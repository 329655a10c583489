//! API keys over HTTP (docs/http.md, "Keys and scopes"): `POST/GET/DELETE
//! /v1/keys` (admin), each key's share of the mission queue (fair use: 429
//! `key_queue_full`), a submit key's hold on its own missions only, and what
//! the keys did here (`/metrics`: submissions and refusals by key id, never a
//! secret). Who is asking is [`super::auth`]'s.

use super::app::{check_cursor, page_limit, AppResult};
use super::auth::{self, Caller};
use super::error::ApiError;
use super::extract::{AppJson, AppPath, AppQuery};
use super::observe::escape;
use super::AppState;
use crate::store::Store;
use axum::extract::State;
use axum::http::{header, HeaderValue, StatusCode};
use axum::response::{IntoResponse, Response};
use axum::Json;
use mdle_wire::keys::{CreatedKey, NewKey, MAX_KEY_NAME};
use serde::Deserialize;
use std::collections::{BTreeMap, HashMap};
use std::fmt::Write as _;
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

/// The share of the mission queue one key may hold by default (`--key-queue-share`):
/// a quarter. One runaway key (a CI loop) then leaves three quarters of the
/// waiting room to everyone else, while a person alone still queues 16
/// missions on the default queue of 64, more than the 2 to 16 workers of a
/// usual machine run at once, so a lone key is not slowed.
pub const DEFAULT_KEY_QUEUE_SHARE: f64 = 0.25;

/// `Retry-After` of a 429 `key_queue_full`, s: about the time a short
/// mission takes to free its slot.
pub const KEY_QUEUE_RETRY_AFTER_S: u32 = 2;

/// A key's `last_used_at` is written at most this often per replica (a
/// write per request would queue every read behind SQLite's one writer).
const TOUCH_EVERY: Duration = Duration::from_secs(60);

/// What one key did here.
#[derive(Clone, Debug, Default)]
struct KeyCounts {
    submissions: u64,
    refusals: BTreeMap<&'static str, u64>,
}

/// What the API keys did on this replica: counters for `/metrics`, when each
/// was last written as used, and one turn per key for its share check.
#[derive(Debug, Default)]
pub struct KeyActivity {
    counts: Mutex<BTreeMap<i64, KeyCounts>>,
    touched: Mutex<HashMap<i64, Instant>>,
    turns: Mutex<HashMap<i64, Arc<tokio::sync::Mutex<()>>>>,
}

impl KeyActivity {
    /// A mission submitted with key `id`.
    pub fn submitted(&self, id: i64) {
        let mut c = self.counts.lock().unwrap_or_else(|e| e.into_inner());
        c.entry(id).or_default().submissions += 1;
    }

    /// A request of key `id` refused, by `reason` (an error code).
    pub fn refused(&self, id: i64, reason: &'static str) {
        let mut c = self.counts.lock().unwrap_or_else(|e| e.into_inner());
        *c.entry(id).or_default().refusals.entry(reason).or_default() += 1;
    }

    /// Key `id` authenticated a request: its `last_used_at` is written (off
    /// the request) unless this replica wrote it within [`TOUCH_EVERY`].
    pub fn used(&self, store: &Store, id: i64) {
        let now = Instant::now();
        {
            let mut t = self.touched.lock().unwrap_or_else(|e| e.into_inner());
            if t.get(&id)
                .is_some_and(|at| now.duration_since(*at) < TOUCH_EVERY)
            {
                return;
            }
            t.insert(id, now);
        }
        let store = store.clone();
        tokio::spawn(async move {
            if let Err(e) = store.touch_key(id).await {
                tracing::warn!(key = id, error = %e, "could not record a key's use");
            }
        });
    }

    /// Key `id`'s turn: its share is counted and its mission stored while it
    /// is held, so that two submissions of one key at once cannot both take
    /// the last slot of its share (on one replica; replicas sharing a
    /// database may each let one more through).
    async fn turn(&self, id: i64) -> tokio::sync::OwnedMutexGuard<()> {
        let lock = {
            let mut turns = self.turns.lock().unwrap_or_else(|e| e.into_inner());
            turns.entry(id).or_default().clone()
        };
        lock.lock_owned().await
    }

    /// The counters, Prometheus text format.
    pub fn render(&self, out: &mut String) {
        let counts = self
            .counts
            .lock()
            .unwrap_or_else(|e| e.into_inner())
            .clone();
        out.push_str("# HELP mdle_key_submissions_total Missions submitted, by API key id.\n");
        out.push_str("# TYPE mdle_key_submissions_total counter\n");
        for (id, c) in &counts {
            let _ = writeln!(
                out,
                "mdle_key_submissions_total{{key=\"{id}\"}} {}",
                c.submissions
            );
        }
        out.push_str(
            "# HELP mdle_key_refusals_total Requests refused, by API key id and reason.\n",
        );
        out.push_str("# TYPE mdle_key_refusals_total counter\n");
        for (id, c) in &counts {
            for (reason, n) in &c.refusals {
                let _ = writeln!(
                    out,
                    "mdle_key_refusals_total{{key=\"{id}\",reason=\"{}\"}} {n}",
                    escape(reason)
                );
            }
        }
    }
}

/// The most missions one key may hold in the queue, waiting or running:
/// its share of the queue's capacity, rounded up, at least one.
pub fn key_queue_limit(config: &super::Config) -> i64 {
    let share = config.key_queue_share.clamp(f64::MIN_POSITIVE, 1.0);
    ((share * config.queue_capacity as f64).ceil() as i64).max(1)
}

/// Holds `caller`'s turn when it is a key and checks its share of the
/// queue: 429 `key_queue_full` when it already holds its limit. Keep the
/// guard until the mission is stored. Not keys (the bootstrap token, no
/// token) are not counted.
pub async fn hold_share(
    s: &AppState,
    caller: &Caller,
) -> AppResult<Option<tokio::sync::OwnedMutexGuard<()>>> {
    let Some(id) = caller.key_id() else {
        return Ok(None);
    };
    let turn = s.keys.turn(id).await;
    let held = s.store.key_queue_count(id).await?;
    let limit = key_queue_limit(&s.config);
    if held >= limit {
        s.keys.refused(id, "key_queue_full");
        return Err(ApiError::KeyQueueFull {
            message: format!(
                "key {id} already holds {held} missions in the queue, its share ({limit} of {}); \
                 retry when one ends",
                s.config.queue_capacity
            ),
            retry_after: KEY_QUEUE_RETRY_AFTER_S,
        });
    }
    Ok(Some(turn))
}

/// 403 unless `caller` may cancel or steer mission `id` (a key without
/// `admin` only its own); 404 when there is no such mission.
pub async fn check_owner(s: &AppState, caller: &Caller, id: i64) -> AppResult<()> {
    let Some(key) = caller.key_id() else {
        return Ok(());
    };
    let row = s.store.mission(id).await?;
    caller
        .check_owner(id, row.submitted_key_id)
        .inspect_err(|_| {
            s.keys.refused(key, "forbidden");
        })
}

/// Checks a new key's name and scopes (422 naming the field).
fn check_new_key(k: &NewKey) -> AppResult<()> {
    let chars = k.name.chars().count();
    if k.name.trim().is_empty() {
        return Err(ApiError::invalid("name", "must not be empty"));
    }
    if chars > MAX_KEY_NAME {
        return Err(ApiError::invalid(
            "name",
            format!("must be at most {MAX_KEY_NAME} characters, got {chars}"),
        ));
    }
    if k.name.chars().any(char::is_control) {
        return Err(ApiError::invalid(
            "name",
            "must be text without control characters",
        ));
    }
    if k.scopes.is_empty() {
        return Err(ApiError::invalid(
            "scopes",
            "must name at least one of read, submit, admin",
        ));
    }
    Ok(())
}

/// `POST /v1/keys` (admin): a new key; its secret is in this answer only.
pub async fn create_key(
    State(s): State<AppState>,
    AppJson(new): AppJson<NewKey>,
) -> AppResult<Response> {
    check_new_key(&new)?;
    let secret = auth::new_secret()?;
    let row = s
        .store
        .insert_key(&new.name, &new.scopes, &auth::hash_secret(&secret))
        .await?;
    let key = row.key()?;
    tracing::info!(key = key.id, "API key made");
    let body = CreatedKey {
        id: key.id,
        name: key.name,
        scopes: key.scopes,
        created_at: key.created_at,
        secret: format!("{}{}_{secret}", auth::KEY_PREFIX, row.id),
    };
    let mut r = (StatusCode::CREATED, Json(body)).into_response();
    if let Ok(v) = HeaderValue::from_str(&format!("/v1/keys/{}", row.id)) {
        r.headers_mut().insert(header::LOCATION, v);
    }
    // The secret must not stay in a cache on the way.
    r.headers_mut()
        .insert(header::CACHE_CONTROL, HeaderValue::from_static("no-store"));
    Ok(r)
}

/// `?limit=&cursor=`.
#[derive(Debug, Deserialize)]
pub struct KeyListQuery {
    limit: Option<u32>,
    cursor: Option<String>,
}

/// `GET /v1/keys` (admin): the keys not revoked, without secrets.
pub async fn list_keys(
    State(s): State<AppState>,
    AppQuery(q): AppQuery<KeyListQuery>,
) -> AppResult<Response> {
    check_cursor(&q.cursor)?;
    let page = s
        .store
        .keys(page_limit(q.limit)?, q.cursor.as_deref())
        .await?;
    Ok(Json(page).into_response())
}

/// `DELETE /v1/keys/{id}` (admin): revokes the key at once (204); the next
/// request with it, on any replica, is 401.
pub async fn revoke_key(
    State(s): State<AppState>,
    AppPath(id): AppPath<i64>,
) -> AppResult<Response> {
    if id < 1 {
        return Err(ApiError::NotFound(format!("no key with id {id}")));
    }
    s.store.revoke_key(id).await?;
    tracing::info!(key = id, "API key revoked");
    Ok(StatusCode::NO_CONTENT.into_response())
}

#[cfg(test)]
mod tests {
    use super::*;
    use mdle_wire::keys::Scope;

    fn new(name: &str, scopes: Vec<Scope>) -> NewKey {
        NewKey {
            name: name.into(),
            scopes,
        }
    }

    fn field_of(e: ApiError) -> String {
        match e {
            ApiError::Invalid { details, .. } => details[0].path.clone(),
            other => panic!("not a 422: {other:?}"),
        }
    }

    #[test]
    fn a_key_needs_a_short_text_name_and_a_scope() {
        assert!(check_new_key(&new("ci", vec![Scope::Submit])).is_ok());
        let long = "é".repeat(MAX_KEY_NAME);
        assert!(check_new_key(&new(&long, vec![Scope::Read])).is_ok());
        for bad in ["", "   ", &"x".repeat(MAX_KEY_NAME + 1), "a\nb", "\u{0}"] {
            let e = check_new_key(&new(bad, vec![Scope::Read])).unwrap_err();
            assert_eq!(field_of(e), "name", "{bad:?}");
        }
        let e = check_new_key(&new("ci", vec![])).unwrap_err();
        assert_eq!(field_of(e), "scopes");
    }

    #[test]
    fn the_share_is_rounded_up_and_at_least_one() {
        let mut c = super::super::Config {
            queue_capacity: 64,
            ..Default::default()
        };
        assert_eq!(key_queue_limit(&c), 16);
        c.key_queue_share = 0.1;
        assert_eq!(key_queue_limit(&c), 7);
        c.queue_capacity = 1;
        assert_eq!(key_queue_limit(&c), 1);
        c.key_queue_share = 1.0;
        c.queue_capacity = 10;
        assert_eq!(key_queue_limit(&c), 10);
    }
}
