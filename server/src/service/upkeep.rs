//! Storage that scales with the work (docs/limits.md, "Storage"):
//! `DELETE /v1/missions/{id}`, the background sweeper that applies the
//! retention policy and gives the space back, and the database's size in
//! `/metrics` and `/healthz`.
//!
//! Deleting a mission never loses bank knowledge: the entries it promoted,
//! their bank log lines and their replays stay, their `source_mission` still
//! names it, and reading it answers 410 `gone`.

use super::error::ApiError;
use super::extract::AppPath;
use super::AppState;
use crate::store::{Deletion, Retention, Store};
use axum::extract::State;
use axum::http::StatusCode;
use axum::response::{IntoResponse, Response};
use mdle_wire::api::{ErrorCode, StorageHealth};
use std::fmt::Write;
use std::sync::atomic::{AtomicU64, Ordering};
use std::time::Duration;

/// How often the sweeper runs by default, seconds.
pub const DEFAULT_SWEEP_INTERVAL_S: u64 = 60;

/// The name of the store lease the sweeper holds while it sweeps.
const LEASE: &str = "retention";

/// Missions the sweepers of this process deleted since it started.
static SWEPT: AtomicU64 = AtomicU64::new(0);

/// `DELETE /v1/missions/{id}`: 204 when deleted; 404 for an unknown id, 410
/// when deleted before, 409 `still_running` while it is queued or running.
/// A write: it needs the bearer token when one is configured.
pub async fn delete_mission(
    State(s): State<AppState>,
    AppPath(id): AppPath<i64>,
) -> Result<Response, ApiError> {
    if id < 1 {
        return Err(ApiError::NotFound(format!("no resource with id {id}")));
    }
    match s.store.delete_mission(id).await? {
        Deletion::Deleted => {
            tracing::info!(mission = id, "mission deleted");
            Ok(StatusCode::NO_CONTENT.into_response())
        }
        Deletion::Gone => Err(ApiError::Gone(format!("mission {id} was deleted before"))),
        Deletion::NotEnded => Err(ApiError::Conflict {
            code: ErrorCode::StillRunning,
            message: format!("mission {id} has not ended: cancel it first, then delete it"),
        }),
    }
}

/// 410 for a deleted mission's row (its result, events and picture are gone).
pub fn not_deleted(row: &crate::store::MissionRow) -> Result<(), ApiError> {
    match row.deleted_at {
        Some(_) => Err(ApiError::Gone(format!(
            "mission {} deleted: its result is gone (the bank entries it promoted stay)",
            row.id
        ))),
        None => Ok(()),
    }
}

/// Runs the sweeper until the task is dropped: every `interval`, if this
/// process holds (or takes) the store's retention lease, one sweep of
/// `policy`; then, when missions were deleted (by it or by `DELETE`), an
/// incremental vacuum. Errors are logged and the next round tries again.
pub async fn sweeper(store: Store, policy: Retention, owner: String, interval: Duration) {
    // The lease outlives a round, so that the holder keeps it from round to round.
    let lease_ms = i64::try_from(interval.as_millis().saturating_mul(3)).unwrap_or(i64::MAX);
    let mut tick = tokio::time::interval(interval);
    tick.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Delay);
    loop {
        tick.tick().await;
        if policy.is_active() {
            match store.take_lease(LEASE, &owner, lease_ms).await {
                Ok(true) => match store.sweep(&policy).await {
                    Ok(0) => {}
                    Ok(n) => {
                        SWEPT.fetch_add(n, Ordering::Relaxed);
                        tracing::info!(deleted = n, "retention: missions deleted");
                    }
                    Err(e) => tracing::warn!(error = %e, "retention sweep failed"),
                },
                Ok(false) => {}
                Err(e) => tracing::warn!(error = %e, "retention: the lease could not be taken"),
            }
        }
        if let Err(e) = store.vacuum().await {
            tracing::warn!(error = %e, "vacuum after deletions failed");
        }
    }
}

/// The storage part of `/healthz`; `None` when the database does not say.
pub async fn storage_health(s: &AppState) -> Option<StorageHealth> {
    let st = s.store.storage_stats().await.ok()?;
    Some(StorageHealth {
        database_bytes: st.database_bytes,
        free_bytes: st.free_bytes,
        missions: st.missions,
        deleted_missions: st.deleted,
        bytes_per_mission: st.bytes_per_mission(),
        retain_days: s.config.retention.max_age_s.map(|v| v / 86_400.0),
        retain_missions: s.config.retention.max_missions,
    })
}

/// Appends the storage metrics to a `/metrics` answer (nothing when the
/// database does not answer; `mdle_database_up` says so).
pub async fn render_metrics(s: &AppState, out: &mut String) {
    let Ok(st) = s.store.storage_stats().await else {
        return;
    };
    let mut gauge = |name: &str, help: &str, kind: &str, v: i64| {
        let _ = writeln!(
            out,
            "# HELP {name} {help}\n# TYPE {name} {kind}\n{name} {v}"
        );
    };
    gauge(
        "mdle_database_bytes",
        "Size of the database, bytes (SQLite: the file without its WAL).",
        "gauge",
        st.database_bytes,
    );
    if let Some(free) = st.free_bytes {
        gauge(
            "mdle_database_free_bytes",
            "Free pages inside the SQLite file, bytes (given back by the vacuum after deletions).",
            "gauge",
            free,
        );
    }
    gauge(
        "mdle_missions_stored",
        "Missions stored (not deleted).",
        "gauge",
        st.missions,
    );
    gauge(
        "mdle_missions_deleted",
        "Missions deleted (their rows stay for the bank's source_mission).",
        "gauge",
        st.deleted,
    );
    gauge(
        "mdle_bytes_per_mission",
        "Used bytes of the database per stored mission (the bank included).",
        "gauge",
        st.bytes_per_mission(),
    );
    gauge(
        "mdle_missions_swept_total",
        "Missions deleted by this process's retention sweeps.",
        "counter",
        i64::try_from(SWEPT.load(Ordering::Relaxed)).unwrap_or(i64::MAX),
    );
}
