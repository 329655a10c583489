//! The event stream of a mission (`GET /v1/missions/{id}/events`): while it
//! runs, its live messages as server-sent events (with the backlog of node
//! events for a late subscriber, and a `gap` when some were dropped); once it
//! has ended, its stored events replayed. Every event's `id:` is the number
//! of the last node event sent (nodes numbered from 1 in the order they
//! ended), so `Last-Event-ID: k` resumes after node k.

use super::app::AppResult;
use super::runner::{Live, LiveMsg};
use super::AppState;
use axum::response::sse::Event as SseEvent;
use futures::stream::{self, BoxStream, StreamExt};
use mdle_wire::api::StatusEvent;
use std::sync::Arc;
use tokio::sync::broadcast;

/// The events of mission `id` after node `after`: followed live while it is
/// queued or running (here or, with a shared database, on another replica),
/// else replayed from the store; each stream ends with `result` and `end`
/// (or `shutdown`).
pub async fn events(s: AppState, id: i64, after: u64) -> AppResult<BoxStream<'static, SseEvent>> {
    // Subscribe before reading the status, so that no end is missed.
    let live = s.runner.follow(&s.store, id);
    let rx = live.as_ref().map(|l| l.subscribe());
    let row = s.store.mission(id).await?;
    super::upkeep::not_deleted(&row)?;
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
    Ok(stream.flat_map(stream::iter).boxed())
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
            let events = node_events(&result);
            let n = events.len() as u64;
            let last = after.min(n);
            let mut out = vec![sse(
                "status",
                &StatusEvent {
                    status: result.status,
                },
                last,
            )];
            out.extend(
                events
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

/// The node events of a stored result in the order a live stream sent them:
/// a mission's events, or for a mission with `machines` every machine's
/// events tagged with its name and merged by the instant they ended (machines
/// in document order at one instant, each machine's own order kept).
fn node_events(result: &mdle_wire::api::MissionResult) -> Vec<mdle_wire::doc::Event> {
    if result.machines.is_empty() {
        return result.events.clone();
    }
    let mut all: Vec<(f64, usize, usize, mdle_wire::doc::Event)> = Vec::new();
    for (k, m) in result.machines.iter().enumerate() {
        for (i, e) in m.events.iter().enumerate() {
            let mut e = e.clone();
            e.machine = Some(m.name.clone());
            all.push((e.end, k, i, e));
        }
    }
    all.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)).then(a.2.cmp(&b.2)));
    all.into_iter().map(|(_, _, _, e)| e).collect()
}

/// The state of a live event stream.
struct Follow {
    rx: broadcast::Receiver<LiveMsg>,
    live: Arc<Live>,
    s: AppState,
    id: i64,
    /// Number of the last node sent (the `id:` of every event).
    last: u64,
}

impl Follow {
    /// Node events of the backlog after `last` (a `gap` first if some were dropped).
    fn take_backlog(&mut self) -> Vec<SseEvent> {
        let backlog = self.live.backlog();
        let mut out = Vec::new();
        if let Some((first, _)) = backlog.first() {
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
