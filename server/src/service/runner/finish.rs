//! The end of a mission: what is stored of it ([`finish_of`], the result
//! bounded by [`bound_result`] to `MAX_RESULT_BYTES`), stored by one
//! transaction and retried while that fails ([`Runner::store_end`]), and the
//! sweeper that ends a mission no worker runs any more.

use super::live::{Live, LiveMsg};
use super::workers::Joined;
use super::Runner;
use crate::engine::bank;
use crate::service::relay::Msg;
use crate::store::{Finish, Store, StoreError};
use mdle_wire::api::MissionStatus;
use mdle_wire::doc::{Execution, MissionDoc, Outcome};
use std::collections::HashSet;
use std::sync::atomic::Ordering;
use std::sync::Arc;
use std::time::{Duration, Instant};

impl Runner {
    /// A `failed` end of mission `id` with no result, under this replica's lease.
    pub(super) fn failed(&self, id: i64, message: String) -> Finish {
        let owner = Some(self.replica.to_string());
        Finish::without_result(id, MissionStatus::Failed, Outcome::Error, message, owner)
    }

    /// The end to store of a simulation that returned (or panicked).
    pub(super) fn finish_of_run(&self, id: i64, doc: &MissionDoc, joined: Joined) -> Finish {
        match joined {
            Ok(Ok((mut execution, Ok(decisions)))) => {
                // The library bound of the skills this mission may add: its
                // bank option `library`, else the server's.
                if let Some(p) = execution.planner.as_mut() {
                    p.skill_library.get_or_insert(self.config.skill_library);
                }
                finish_of(id, doc, execution, decisions, &self.replica)
            }
            Ok(Ok((_, Err(e)))) => {
                tracing::error!(mission = id, error = %e, "the bank rule failed");
                self.failed(id, e.to_string())
            }
            Ok(Err(panic)) => {
                let what = panic
                    .downcast_ref::<&str>()
                    .map(|s| s.to_string())
                    .or_else(|| panic.downcast_ref::<String>().cloned())
                    .unwrap_or_default();
                tracing::error!(mission = id, panic = %what, "the simulation panicked");
                self.failed(id, "internal error in the simulation".into())
            }
            Err(e) => {
                tracing::error!(mission = id, error = %e, "the simulation task failed");
                self.failed(id, "internal error in the simulation".into())
            }
        }
    }

    /// Every few seconds until shutdown: a mission stored as `running` that
    /// is not live here (its worker gave up storing its end, or a write was
    /// lost) is marked `failed`, or `cancelled` if a cancel is recorded for
    /// it. A failed write is tried again at the next round.
    pub(super) async fn sweep(self: Arc<Self>, store: Store) {
        let period = (self.config.finish_retry / 10)
            .clamp(Duration::from_millis(100), Duration::from_secs(5));
        let mut stop = self.shutdown.subscribe();
        let mut suspects: HashSet<i64> = HashSet::new();
        loop {
            tokio::select! {
                _ = tokio::time::sleep(period) => {}
                _ = stop.wait_for(|s| *s) => return,
            }
            let Ok(running) = store.running_missions(&self.replica).await else {
                continue;
            };
            // Seen orphaned twice in a row, so that a worker between its
            // `start_mission` and its registration is never taken for one.
            let mut now = HashSet::new();
            for id in running {
                if self.is_shutting_down() {
                    return;
                }
                if self.live(id).is_some() {
                    continue;
                }
                if suspects.contains(&id) {
                    let message =
                        "failed: no worker runs it any more (its end could not be stored)";
                    match store.end_orphan(id, false, message).await {
                        Ok(_) => {
                            tracing::warn!(mission = id, "orphaned running mission marked failed");
                            self.metrics
                                .finish_abandoned
                                .fetch_add(1, Ordering::Relaxed);
                        }
                        Err(e) => {
                            tracing::warn!(mission = id, error = %e, "cannot mark an orphaned mission failed yet");
                            now.insert(id);
                        }
                    }
                } else {
                    now.insert(id);
                }
            }
            suspects = now;
        }
    }

    /// Stores the end of a mission, retrying with backoff while the store
    /// fails (a full disk): first the end as it is for `finish_retry`, then a
    /// small `failed` end (no result) for as long again; a cancel asked
    /// meanwhile makes it a `cancelled` end. If every try failed, the error
    /// is returned and the sweeper marks the mission once a write succeeds.
    pub(super) async fn store_end(
        &self,
        store: &Store,
        mut finish: Finish,
        live: &Live,
    ) -> Result<(), StoreError> {
        let id = finish.id;
        let mut wait = Duration::from_millis(50);
        let mut until = Instant::now() + self.config.finish_retry;
        let mut degraded = false;
        let mut cancelled = finish.status == MissionStatus::Cancelled;
        let mut tries = 0u32;
        loop {
            // A cancel asked while the end could not be stored wins over it.
            if tries > 0 && !cancelled && live.control.is_cancelled() {
                cancelled = true;
                finish = Finish::without_result(
                    id,
                    MissionStatus::Cancelled,
                    Outcome::Cancelled,
                    "cancelled while its end could not be stored".into(),
                    finish.owner.take(),
                );
            }
            tries += 1;
            match store.finish_mission(&mut finish).await {
                Ok(_) => {
                    if tries > 1 {
                        tracing::info!(mission = id, tries, "mission end stored after retries");
                    }
                    let status = finish.status;
                    // Ended: no longer this replica's to renew or to stop.
                    live.running.store(false, Ordering::Relaxed);
                    let _ = live.events.send(LiveMsg::Status(status));
                    self.relay(id, Msg::Status { status });
                    // Only the run that stored the end says so: one that lost
                    // its lease leaves the watchers to the run replacing it.
                    self.relay(id, Msg::Finished);
                    tracing::debug!(mission = id, status = status.as_str(), "mission ended");
                    return Ok(());
                }
                Err(e @ (StoreError::NotFound(_) | StoreError::Corrupt(_))) => return Err(e),
                Err(e) => {
                    self.metrics.finish_retries.fetch_add(1, Ordering::Relaxed);
                    if self.is_shutting_down() {
                        // Left `running`: the next start runs it again.
                        return Err(e);
                    }
                    let now = Instant::now();
                    if now >= until && degraded {
                        tracing::error!(mission = id, error = %e, tries, "giving up storing the end of a mission; the sweeper will mark it");
                        return Err(e);
                    }
                    if now >= until && !degraded && !cancelled {
                        degraded = true;
                        until = now + self.config.finish_retry;
                        finish = Finish::without_result(
                            id,
                            MissionStatus::Failed,
                            Outcome::Error,
                            format!("its result could not be stored: {e}"),
                            finish.owner.take(),
                        );
                    } else if now >= until {
                        degraded = true;
                        until = now + self.config.finish_retry;
                    }
                    tracing::warn!(mission = id, error = %e, tries, retry_in_ms = wait.as_millis() as u64, "cannot store the end of a mission; retrying");
                    tokio::time::sleep(wait).await;
                    wait = (wait * 2).min(Duration::from_secs(2));
                }
            }
        }
    }
}

/// What to store of a finished execution, its result bounded to
/// `MAX_RESULT_BYTES` ([`bound_result`]). `times_used` goes up once per
/// mission for every bank entry it ran: those its document names with
/// `{"bank": id}` and those a planner drew on.
fn finish_of(
    id: i64,
    doc: &MissionDoc,
    mut execution: Execution,
    decisions: Vec<bank::Decision>,
    owner: &str,
) -> Finish {
    bound_result(&mut execution, mdle_wire::limits::MAX_RESULT_BYTES);
    let outcome = execution.outcome.unwrap_or(Outcome::Error);
    let status = match outcome {
        Outcome::Error => MissionStatus::Failed,
        Outcome::Cancelled => MissionStatus::Cancelled,
        _ => MissionStatus::Succeeded,
    };
    let report = execution.planner.as_ref();
    let world_memory = match (doc.world_id, report.and_then(|p| p.world_memory.as_ref())) {
        (Some(w), Some(m)) => Some((w, m.clone())),
        _ => None,
    };
    let mut bank_used: Vec<i64> = crate::engine::document::references(doc)
        .bank_ids()
        .collect();
    bank_used.extend(report.iter().flat_map(|p| p.bank_used.iter().copied()));
    bank_used.sort_unstable();
    bank_used.dedup();
    Finish {
        id,
        status,
        outcome: Some(outcome),
        message: execution.message.clone(),
        execution: Some(execution),
        decisions,
        world_memory,
        bank_used,
        owner: Some(owner.to_string()),
    }
}

/// Keeps the stored result of an execution within `max` bytes of JSON: the
/// latest events are dropped first (the measures still count them), then
/// the trajectory is thinned to every k-th sample (first and last kept); the
/// message says what was left out.
pub fn bound_result(e: &mut Execution, max: usize) {
    // A mission with `machines`: each machine's share of the bound.
    if !e.machines.is_empty() {
        let share = max / e.machines.len();
        for m in e.machines.iter_mut() {
            let mut one = Execution {
                events: std::mem::take(&mut m.events),
                trajectory: std::mem::take(&mut m.trajectory),
                ..Default::default()
            };
            bound_result(&mut one, share);
            m.events = one.events;
            m.trajectory = one.trajectory;
            if let Some(note) = one.message {
                m.message = Some(match m.message.take() {
                    Some(old) => format!("{old}; {note}"),
                    None => note,
                });
            }
        }
        return;
    }
    let size = |v: &dyn erased::Json| v.json_len();
    // (`&dyn` so that one closure measures events, samples and the rest.)
    let events: Vec<usize> = e.events.iter().map(|ev| size(ev) + 1).collect();
    let events_total: usize = events.iter().sum();
    let trajectory = size(&e.trajectory);
    let others = {
        let events = std::mem::take(&mut e.events);
        let trajectory = std::mem::take(&mut e.trajectory);
        let n = size(&*e);
        e.events = events;
        e.trajectory = trajectory;
        n
    };
    if others + trajectory + events_total <= max {
        return;
    }
    let mut notes = Vec::new();
    // Keep the trajectory whole when it fits in half the budget.
    let trajectory_budget = (max / 2).max(max.saturating_sub(others + events_total));
    if trajectory > trajectory_budget && e.trajectory.len() > 2 {
        let k = trajectory.div_ceil(trajectory_budget.max(1)).max(2);
        let n = e.trajectory.len();
        let kept: Vec<[f64; 4]> = e
            .trajectory
            .iter()
            .enumerate()
            .filter(|(i, _)| i % k == 0 || *i == n - 1)
            .map(|(_, p)| *p)
            .collect();
        notes.push(format!(
            "trajectory thinned from {n} to {} samples",
            kept.len()
        ));
        e.trajectory = kept;
    }
    let used = others + size(&e.trajectory) + 256;
    let budget = max.saturating_sub(used);
    let mut total = 0;
    let keep = events
        .iter()
        .take_while(|n| {
            total += **n;
            total <= budget
        })
        .count();
    if keep < e.events.len() {
        notes.push(format!(
            "{} of {} events not stored",
            e.events.len() - keep,
            e.events.len()
        ));
        e.events.truncate(keep);
    }
    if !notes.is_empty() {
        let note = format!(
            "{} (a stored result is at most {} MiB)",
            notes.join(", "),
            max >> 20
        );
        e.message = Some(match e.message.take() {
            Some(m) => format!("{m}; {note}"),
            None => note,
        });
    }
}

/// Size of a value as JSON without building the text.
mod erased {
    /// Counts the bytes serde_json would write.
    pub trait Json {
        fn json_len(&self) -> usize;
    }
    impl<T: serde::Serialize> Json for T {
        fn json_len(&self) -> usize {
            let mut w = Counter(0);
            let _ = serde_json::to_writer(&mut w, self);
            w.0
        }
    }
    struct Counter(usize);
    impl std::io::Write for Counter {
        fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
            self.0 += buf.len();
            Ok(buf.len())
        }
        fn flush(&mut self) -> std::io::Result<()> {
            Ok(())
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use mdle_wire::doc::Event;

    fn event(i: usize) -> Event {
        serde_json::from_value(serde_json::json!({
            "kind": "atom", "name": format!("a{i}"), "path": [0, 0, 0, 0], "pp_pass": 0,
            "start": i as f64, "end": i as f64 + 1.0, "reason": "timer", "level": null,
            "alpha": [1.0, 1.0], "beta": 1.0
        }))
        .unwrap()
    }

    fn json_len<T: serde::Serialize>(v: &T) -> usize {
        serde_json::to_vec(v).unwrap().len()
    }

    /// 20 000 events of ~150 bytes (3 MB) against a 1 MiB bound: the latest
    /// are dropped, the stored result fits, the message counts them.
    #[test]
    fn a_result_over_the_bound_keeps_its_first_events_and_says_so() {
        let mut e = Execution {
            outcome: Some(Outcome::Completed),
            events: (0..20_000).map(event).collect(),
            trajectory: (0..1000).map(|i| [i as f64, 0.0, 0.0, 0.0]).collect(),
            ..Default::default()
        };
        let before = json_len(&e);
        assert!(before > 2 << 20, "{before}");
        let max = 1 << 20;
        bound_result(&mut e, max);
        let after = json_len(&e);
        assert!(after <= max, "{after} > {max}");
        assert_eq!(
            e.trajectory.len(),
            1000,
            "the trajectory fitted: kept whole"
        );
        let kept = e.events.len();
        assert!(kept > 1000 && kept < 20_000, "{kept}");
        assert_eq!(
            e.events[kept - 1].name,
            format!("a{}", kept - 1),
            "the first ones kept"
        );
        let m = e.message.unwrap();
        assert!(
            m.contains(&format!("{} of 20000 events not stored", 20_000 - kept)),
            "{m}"
        );
        // Within the bound: untouched.
        let mut small = Execution {
            events: (0..10).map(event).collect(),
            ..Default::default()
        };
        bound_result(&mut small, max);
        assert_eq!(small.events.len(), 10);
        assert!(small.message.is_none());
    }

    /// A trajectory alone over the bound is thinned (first and last kept).
    #[test]
    fn a_trajectory_over_the_bound_is_thinned() {
        let mut e = Execution {
            trajectory: (0..100_000)
                .map(|i| [i as f64 * 0.001, 1.5, -2.25, 0.125])
                .collect(),
            ..Default::default()
        };
        let max = 512 * 1024;
        bound_result(&mut e, max);
        assert!(json_len(&e) <= max);
        assert_eq!(e.trajectory[0][0], 0.0);
        assert_eq!(e.trajectory.last().unwrap()[0], 99.999);
        assert!(e
            .message
            .unwrap()
            .contains("trajectory thinned from 100000"));
    }
}
