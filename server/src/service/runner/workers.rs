//! The workers: each takes a mission from this replica's queue (or, with a
//! shared database, from the shared queue), claims it, simulates it on the
//! blocking pool and hands its end to [`finish`](super::finish).

use super::live::{Live, LiveMsg, LiveObserver};
use super::{Runner, MAX_ATTEMPTS};
use crate::engine::bank;
use crate::engine::document::{self, Mission};
use crate::engine::mission::{self, RunOptions};
use crate::service::relay::Msg;
use crate::service::resolve::resolve;
use crate::store::{MissionRow, Store, StoreError};
use mdle_wire::api::MissionStatus;
use mdle_wire::doc::{BankMode, Execution, MissionDoc};
use std::collections::HashSet;
use std::panic::AssertUnwindSafe;
use std::sync::atomic::Ordering;
use std::sync::Arc;
use std::time::{Duration, Instant};

/// How often an idle worker looks for missions of the shared queue that no
/// replica holds (submitted to a replica that stopped, or whose lease expired).
const POLL: Duration = Duration::from_millis(250);

impl Runner {
    /// One worker: takes missions from this replica's queue and, with a
    /// shared database, when that is empty for [`POLL`], from the shared
    /// queue; claims each (so that no two replicas run one mission) and runs it.
    pub(super) async fn work(self: Arc<Self>, store: Store) {
        let mut stop = self.shutdown.subscribe();
        let shared = self.is_shared();
        loop {
            let job = {
                let mut rx = self.rx.lock().await;
                tokio::select! {
                    id = rx.recv() => id.map(Job::Queued),
                    _ = tokio::time::sleep(POLL), if shared => Some(Job::Poll),
                    _ = stop.wait_for(|s| *s) => None,
                }
            };
            let Some(job) = job else { break };
            if let Job::Queued(_) = job {
                self.queued.fetch_sub(1, Ordering::Relaxed);
            }
            if self.is_shutting_down() {
                break;
            }
            let claimed = match job {
                Job::Queued(id) => store
                    .start_mission(id, &self.replica, self.lease_ms())
                    .await
                    .map(|row| (id, row)),
                Job::Poll => match store
                    .claim_next(&self.replica, self.lease_ms(), MAX_ATTEMPTS)
                    .await
                {
                    Ok((row, abandoned)) => {
                        for a in abandoned {
                            tracing::warn!(mission = a, "the replica running the mission stopped: ended (cancelled if asked, else failed after {MAX_ATTEMPTS} starts)");
                            self.relay(a, Msg::Finished);
                        }
                        match row {
                            Some(row) => Ok((row.id, Some(row))),
                            None => continue,
                        }
                    }
                    Err(e) => {
                        tracing::warn!(error = %e, "cannot claim from the shared queue");
                        continue;
                    }
                },
            };
            let id = match claimed {
                Ok((id, Some(row))) => {
                    if let Err(e) = self.run_one(&store, row).await {
                        tracing::error!(mission = id, error = %e, "mission bookkeeping failed");
                    }
                    id
                }
                Ok((id, None)) => {
                    // Cancelled while queued, or another replica claimed it:
                    // watchers here then follow it there.
                    if shared && self.live(id).is_some_and(|l| l.events.receiver_count() > 0) {
                        if let Ok(row) = store.mission(id).await {
                            if row.status().is_ok_and(|s| !s.is_final()) {
                                self.watch_remote(&store, id);
                                continue;
                            }
                        }
                    }
                    id
                }
                Err(e) => {
                    tracing::error!(error = %e, "cannot claim a mission");
                    continue;
                }
            };
            if !self.is_shutting_down() {
                self.remove(id);
            }
        }
    }

    /// Runs one claimed mission to its stored end.
    async fn run_one(&self, store: &Store, row: MissionRow) -> Result<(), StoreError> {
        let id = row.id;
        let live = self.register_running(id);
        let _ = live.events.send(LiveMsg::Status(MissionStatus::Running));
        self.relay(
            id,
            Msg::Status {
                status: MissionStatus::Running,
            },
        );
        let (doc, mission) = match prepare(store, &row).await {
            Ok(prepared) => prepared,
            Err(message) => return self.store_end(store, self.failed(id, message), &live).await,
        };
        let _ = live.behaviors.set(behavior_names(&mission));
        let joined = self.simulate(id, &doc, mission, &live).await;
        if self.is_shutting_down() {
            // Cancelled by the shutdown: leave it `running` for the next start.
            return Ok(());
        }
        let finish = self.finish_of_run(id, &doc, joined);
        self.store_end(store, finish, &live).await
    }

    /// Simulates a prepared mission on the blocking pool (and applies the
    /// bank rule when its bank mode is `append`), counting it in the metrics.
    async fn simulate(
        &self,
        id: i64,
        doc: &MissionDoc,
        mission: Mission,
        live: &Arc<Live>,
    ) -> Joined {
        let (t0, dt) = (mission.start_time, mission.dt);
        let mut caps = self.config.caps.clone();
        caps.deadline = Some(Instant::now() + self.config.deadline);
        let control = live.control.clone();
        let observer = LiveObserver::new(live.clone(), self.relay_to(id), doc.max_time);
        let bank_on = doc.bank == BankMode::Append;
        let began = Instant::now();
        self.metrics.busy_workers.fetch_add(1, Ordering::Relaxed);
        let joined = tokio::task::spawn_blocking(move || {
            std::panic::catch_unwind(AssertUnwindSafe(|| {
                let mut observer = observer;
                let opts = RunOptions::new(&control, &mut observer).with_caps(caps);
                let execution = mission::simulate(&mission, opts);
                let decisions = if bank_on {
                    bank::decide(&mission, &execution)
                } else {
                    Ok(Vec::new())
                };
                (execution, decisions)
            }))
        })
        .await;
        self.metrics.busy_workers.fetch_sub(1, Ordering::Relaxed);
        let wall = u64::try_from(began.elapsed().as_millis()).unwrap_or(u64::MAX);
        self.metrics
            .simulation_wall_millis
            .fetch_add(wall, Ordering::Relaxed);
        if let Ok(Ok((e, _))) = &joined {
            let simulated = (e.final_time - t0).max(0.0);
            if simulated.is_finite() && dt > 0.0 {
                self.metrics
                    .simulated_steps
                    .fetch_add((simulated / dt).round() as u64, Ordering::Relaxed);
                self.metrics
                    .simulated_millis
                    .fetch_add((simulated * 1e3).round() as u64, Ordering::Relaxed);
            }
        }
        joined
    }
}

/// What the simulation task gave back: the execution and the bank rule's
/// decisions, a panic, or the task's failure.
pub(super) type Joined = Result<
    std::thread::Result<(Execution, Result<Vec<bank::Decision>, bank::BankError>)>,
    tokio::task::JoinError,
>;

/// The stored document of a claimed mission and the mission it prepares
/// (its references resolved), or why it cannot run.
async fn prepare(store: &Store, row: &MissionRow) -> Result<(MissionDoc, Mission), String> {
    let doc = row.doc().map_err(|e| e.to_string())?;
    let resolved = resolve(store, &doc)
        .await
        .map_err(|e| format!("cannot resolve references: {e}"))?;
    let mission = document::prepare(&doc, &resolved).map_err(|e| format!("invalid: {e}"))?;
    Ok((doc, mission))
}

/// The behavior names a mission's control interrupt vector knows (`None`
/// for a planner mission, whose behaviors are generated).
fn behavior_names(mission: &Mission) -> Option<HashSet<String>> {
    if !mission.machines.is_empty() {
        // A mission with `machines`: `machine.behavior` (§6.3).
        return Some(
            mission
                .machines
                .iter()
                .flat_map(|m| {
                    behavior_names(&m.mission)
                        .into_iter()
                        .flatten()
                        .map(move |b| format!("{}.{b}", m.name))
                })
                .collect(),
        );
    }
    mission.planner.is_none().then(|| {
        mission
            .plan
            .iter()
            .flat_map(|p| p.behaviors.iter().map(|b| b.name.clone()))
            .chain(mission.civ.iter().map(|c| c.behavior.clone()))
            .collect()
    })
}

/// Where a worker's next mission comes from.
enum Job {
    /// This replica's queue.
    Queued(i64),
    /// The shared queue (a shared database only).
    Poll,
}
