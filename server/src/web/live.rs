//! `GET /missions/live?ids=1,2,3`: one Server-Sent Events stream for every
//! listed mission that is queued or running in this process, so that the
//! missions page follows all of them over a single connection (browsers allow
//! six per server over HTTP/1.1).
//!
//! Events (JSON data, each with the mission's `id`): `progress` `{id, time,
//! max_time}`, `node` `{id, kind, name, reason, level, end}`, `status` `{id,
//! status}`, `finished` `{id, status, outcome}`; then `end` once every mission
//! has finished.

use crate::service::runner::LiveMsg;
use crate::service::AppState;
use axum::extract::{Query, State};
use axum::response::sse::{Event as SseEvent, KeepAlive, Sse};
use axum::response::IntoResponse;
use axum::response::Response;
use futures::stream::{self, BoxStream, StreamExt};
use serde::Deserialize;
use serde_json::json;
use std::convert::Infallible;
use tokio::sync::broadcast;

/// At most this many missions per stream.
const MAX_IDS: usize = 50;

/// `?ids=1,2,3`.
#[derive(Debug, Deserialize)]
pub struct LiveQuery {
    #[serde(default)]
    ids: String,
}

fn event(name: &str, data: serde_json::Value) -> SseEvent {
    SseEvent::default().event(name).data(data.to_string())
}

/// What one mission's stream sends as its last event.
async fn finished(s: &AppState, id: i64) -> SseEvent {
    match s.store.mission(id).await.and_then(|r| r.record()) {
        Ok(r) => event(
            "finished",
            json!({"id": id, "status": r.status, "outcome": r.outcome}),
        ),
        Err(e) => event("finished", json!({"id": id, "error": e.to_string()})),
    }
}

/// The events of mission `id` until it finishes.
fn one(s: AppState, id: i64) -> BoxStream<'static, SseEvent> {
    let Some(live) = s.runner.follow(&s.store, id) else {
        return stream::once(async move { finished(&s, id).await }).boxed();
    };
    let rx = live.subscribe();
    drop(live);
    stream::unfold(Some((rx, s)), move |state| async move {
        let (mut rx, s) = state?;
        loop {
            let msg = match rx.recv().await {
                Ok(m) => m,
                Err(broadcast::error::RecvError::Lagged(_)) => continue,
                Err(broadcast::error::RecvError::Closed) => LiveMsg::Finished,
            };
            let ev = match msg {
                LiveMsg::Progress(p) => event(
                    "progress",
                    json!({"id": id, "time": p.time, "max_time": p.max_time, "atom": p.atom}),
                ),
                LiveMsg::Node(_, e) => event(
                    "node",
                    json!({"id": id, "kind": e.kind, "name": e.name, "reason": e.reason,
                           "level": e.level, "end": e.end}),
                ),
                LiveMsg::Status(st) => event("status", json!({"id": id, "status": st})),
                LiveMsg::Finished => return Some((finished(&s, id).await, None)),
                LiveMsg::Shutdown => {
                    let msg = json!({"id": id, "message": "the server is shutting down"});
                    return Some((event("shutdown", msg), None));
                }
            };
            return Some((ev, Some((rx, s))));
        }
    })
    .fuse()
    .boxed()
}

/// `GET /missions/live?ids=`.
pub async fn missions(State(s): State<AppState>, Query(q): Query<LiveQuery>) -> Response {
    let mut ids: Vec<i64> = q
        .ids
        .split(',')
        .filter_map(|p| p.trim().parse::<i64>().ok())
        .filter(|id| *id >= 1)
        .collect();
    ids.sort_unstable();
    ids.dedup();
    ids.truncate(MAX_IDS);
    let streams: Vec<_> = ids.iter().map(|id| one(s.clone(), *id)).collect();
    let merged = stream::select_all(streams)
        .chain(stream::once(async {
            SseEvent::default().event("end").data("{}")
        }))
        .map(Ok::<_, Infallible>);
    Sse::new(merged)
        .keep_alive(KeepAlive::default())
        .into_response()
}
