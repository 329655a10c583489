//! The mission queue and its workers.
//!
//! Admission is bounded: a submission reserves a slot of the bounded queue
//! *before* it is stored, so a full queue answers 503 without storing anything.
//! A fixed number of worker tasks take ids from the queue and run each
//! simulation on the blocking pool (`spawn_blocking`), never on the async
//! threads; so at most `workers` simulations run at once. Each run has a
//! wall-clock deadline checked by the engine, and a panic marks the mission
//! failed instead of killing the worker.

use super::resolve::{bank_refs, resolve};
use crate::engine::ksm::{Caps, Control, Observer};
use crate::engine::mission::{self, RunOptions};
use crate::engine::{bank, document};
use crate::store::{Finish, Store};
use mdle_wire::api::{MissionStatus, Progress};
use mdle_wire::doc::{BankMode, Event, Execution, Outcome};
use std::collections::HashMap;
use std::panic::AssertUnwindSafe;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};
use tokio::sync::{broadcast, mpsc, watch};

/// How often a mission may be started before a restart gives up on it.
pub const MAX_ATTEMPTS: i64 = 3;

/// What a live mission tells its watchers (SSE, `?wait=true`).
#[derive(Clone, Debug)]
pub enum LiveMsg {
    /// The status changed.
    Status(MissionStatus),
    /// Simulated time advanced.
    Progress(Progress),
    /// A node ended.
    Node(Box<Event>),
    /// The mission's end is stored.
    Finished,
}

/// A mission that is queued or running in this process.
#[derive(Debug)]
pub struct Live {
    /// Cancellation and live CIV changes.
    pub control: Arc<Control>,
    /// Messages for watchers.
    pub events: broadcast::Sender<LiveMsg>,
    /// Whether a worker is simulating it.
    pub running: AtomicBool,
}

/// Settings of the runner.
#[derive(Clone, Debug)]
pub struct RunnerConfig {
    /// Number of concurrent simulations.
    pub workers: usize,
    /// Capacity of the queue of missions waiting for a worker.
    pub queue_capacity: usize,
    /// Wall-clock budget of one simulation.
    pub deadline: Duration,
    /// Caps of the engine.
    pub caps: Caps,
}

/// The queue, its workers and the registry of live missions.
#[derive(Debug)]
pub struct Runner {
    tx: mpsc::Sender<i64>,
    rx: tokio::sync::Mutex<mpsc::Receiver<i64>>,
    live: Mutex<HashMap<i64, Arc<Live>>>,
    queued: AtomicUsize,
    shutdown: watch::Sender<bool>,
    /// Its settings.
    pub config: RunnerConfig,
}

impl Runner {
    /// A runner with an empty queue; call [`Runner::start`] to spawn its workers.
    pub fn new(config: RunnerConfig) -> Arc<Runner> {
        let (tx, rx) = mpsc::channel(config.queue_capacity.max(1));
        Arc::new(Runner {
            tx,
            rx: tokio::sync::Mutex::new(rx),
            live: Mutex::new(HashMap::new()),
            queued: AtomicUsize::new(0),
            shutdown: watch::channel(false).0,
            config,
        })
    }

    /// Spawns the workers.
    pub fn start(self: &Arc<Self>, store: Store) -> Vec<tokio::task::JoinHandle<()>> {
        (0..self.config.workers)
            .map(|_| {
                let runner = self.clone();
                let store = store.clone();
                tokio::spawn(async move { runner.work(store).await })
            })
            .collect()
    }

    /// Missions waiting for a worker.
    pub fn queued(&self) -> usize {
        self.queued.load(Ordering::Relaxed)
    }

    /// Reserves a queue slot, `None` when the queue is full or closing.
    pub fn reserve(&self) -> Option<mpsc::Permit<'_, i64>> {
        if *self.shutdown.borrow() {
            return None;
        }
        self.tx.try_reserve().ok()
    }

    /// Registers a stored mission as live and sends it to the workers through `permit`.
    pub fn enqueue(&self, permit: mpsc::Permit<'_, i64>, id: i64) -> Arc<Live> {
        let live = self.register(id);
        self.queued.fetch_add(1, Ordering::Relaxed);
        permit.send(id);
        live
    }

    /// Queues a recovered mission, waiting for room (used at start-up).
    pub async fn enqueue_waiting(&self, id: i64) -> bool {
        self.register(id);
        self.queued.fetch_add(1, Ordering::Relaxed);
        if self.tx.send(id).await.is_err() {
            self.queued.fetch_sub(1, Ordering::Relaxed);
            return false;
        }
        true
    }

    fn register(&self, id: i64) -> Arc<Live> {
        let mut live = self.live.lock().unwrap_or_else(|e| e.into_inner());
        live.entry(id)
            .or_insert_with(|| {
                Arc::new(Live {
                    control: Arc::new(Control::new()),
                    events: broadcast::channel(1024).0,
                    running: AtomicBool::new(false),
                })
            })
            .clone()
    }

    /// The live mission, if it is queued or running here.
    pub fn live(&self, id: i64) -> Option<Arc<Live>> {
        self.live
            .lock()
            .unwrap_or_else(|e| e.into_inner())
            .get(&id)
            .cloned()
    }

    fn remove(&self, id: i64) {
        let removed = self
            .live
            .lock()
            .unwrap_or_else(|e| e.into_inner())
            .remove(&id);
        if let Some(l) = removed {
            let _ = l.events.send(LiveMsg::Finished);
        }
    }

    /// Tells a watcher of a queued mission that it was cancelled before it ran.
    pub fn cancelled_while_queued(&self, id: i64) {
        self.remove(id);
    }

    /// Whether shutdown began.
    pub fn is_shutting_down(&self) -> bool {
        *self.shutdown.borrow()
    }

    /// Stops taking missions and cancels the running ones; their rows stay
    /// `running`, so the next start re-queues them.
    pub fn shutdown(&self) {
        self.shutdown.send_replace(true);
        for l in self.live.lock().unwrap_or_else(|e| e.into_inner()).values() {
            l.control.cancel();
            let _ = l.events.send(LiveMsg::Finished);
        }
    }

    async fn work(self: Arc<Self>, store: Store) {
        let mut stop = self.shutdown.subscribe();
        loop {
            let id = {
                let mut rx = self.rx.lock().await;
                tokio::select! {
                    id = rx.recv() => id,
                    _ = stop.wait_for(|s| *s) => None,
                }
            };
            let Some(id) = id else { break };
            self.queued.fetch_sub(1, Ordering::Relaxed);
            if self.is_shutting_down() {
                break;
            }
            if let Err(e) = self.run_one(&store, id).await {
                tracing::error!(mission = id, error = %e, "mission bookkeeping failed");
            }
            if !self.is_shutting_down() {
                self.remove(id);
            }
        }
    }

    async fn run_one(&self, store: &Store, id: i64) -> Result<(), crate::store::StoreError> {
        let Some(row) = store.start_mission(id).await? else {
            return Ok(()); // cancelled while queued
        };
        let live = self.register(id);
        live.running.store(true, Ordering::Relaxed);
        let _ = live.events.send(LiveMsg::Status(MissionStatus::Running));
        let failed = |message: String| Finish {
            id,
            status: MissionStatus::Failed,
            outcome: Some(Outcome::Error),
            message: Some(message),
            execution: None,
            decisions: Vec::new(),
            world_memory: None,
            bank_used: Vec::new(),
        };
        let doc = match row.doc() {
            Ok(d) => d,
            Err(e) => {
                store.finish_mission(failed(e.to_string())).await?;
                return Ok(());
            }
        };
        let mission = match resolve(store, &doc).await {
            Ok(resolved) => match document::prepare(&doc, &resolved) {
                Ok(m) => m,
                Err(e) => {
                    store
                        .finish_mission(failed(format!("invalid: {e}")))
                        .await?;
                    return Ok(());
                }
            },
            Err(e) => {
                store
                    .finish_mission(failed(format!("cannot resolve references: {e}")))
                    .await?;
                return Ok(());
            }
        };
        let mut caps = self.config.caps.clone();
        caps.deadline = Some(Instant::now() + self.config.deadline);
        let control = live.control.clone();
        let tx = live.events.clone();
        let max_time = doc.max_time;
        let bank_on = doc.bank == BankMode::Append;
        let joined = tokio::task::spawn_blocking(move || {
            std::panic::catch_unwind(AssertUnwindSafe(|| {
                let mut observer = LiveObserver {
                    tx,
                    last: Instant::now(),
                    max_time,
                };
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
        if self.is_shutting_down() {
            // Cancelled by the shutdown: leave it `running` for the next start.
            return Ok(());
        }
        let finish = match joined {
            Ok(Ok((execution, Ok(decisions)))) => finish_of(id, &doc, execution, decisions),
            Ok(Ok((_, Err(e)))) => {
                tracing::error!(mission = id, error = %e, "the bank rule failed");
                failed(e.to_string())
            }
            Ok(Err(panic)) => {
                let what = panic
                    .downcast_ref::<&str>()
                    .map(|s| s.to_string())
                    .or_else(|| panic.downcast_ref::<String>().cloned())
                    .unwrap_or_default();
                tracing::error!(mission = id, panic = %what, "the simulation panicked");
                failed("internal error in the simulation".into())
            }
            Err(e) => {
                tracing::error!(mission = id, error = %e, "the simulation task failed");
                failed("internal error in the simulation".into())
            }
        };
        let status = finish.status;
        store.finish_mission(finish).await?;
        let _ = live.events.send(LiveMsg::Status(status));
        tracing::debug!(mission = id, status = status.as_str(), "mission ended");
        Ok(())
    }
}

/// What to store of a finished execution. `times_used` goes up once per
/// mission for every bank entry it ran: those its document names with
/// `{"bank": id}` and those a planner drew on.
fn finish_of(
    id: i64,
    doc: &mdle_wire::doc::MissionDoc,
    execution: Execution,
    decisions: Vec<bank::Decision>,
) -> Finish {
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
    let mut bank_used: Vec<i64> = bank_refs(doc).into_iter().map(|(_, id)| id).collect();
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
    }
}

/// Forwards the engine's progress to the mission's watchers.
struct LiveObserver {
    tx: broadcast::Sender<LiveMsg>,
    last: Instant,
    max_time: f64,
}

impl Observer for LiveObserver {
    fn on_event(&mut self, event: &Event) {
        if self.tx.receiver_count() > 0 {
            let _ = self.tx.send(LiveMsg::Node(Box::new(event.clone())));
        }
    }

    fn on_progress(&mut self, time: f64, state: &[f64], atom: &str) {
        if self.tx.receiver_count() > 0 && self.last.elapsed() >= Duration::from_millis(100) {
            self.last = Instant::now();
            let _ = self.tx.send(LiveMsg::Progress(Progress {
                time,
                state: state.to_vec(),
                max_time: self.max_time,
                atom: atom.to_string(),
            }));
        }
    }
}
