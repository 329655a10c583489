//! The mission queue and its workers, one file per concern:
//!
//! - this file: the runner, its bounded queue and the registry of live missions;
//! - `live`: what a queued or running mission tells its watchers ([`Live`], [`LiveMsg`]);
//! - `workers`: the workers, which claim a mission and simulate it;
//! - `replicas`: the coordination of replicas sharing a database (leases,
//!   live messages, watches of missions another replica runs);
//! - `finish`: the end of a mission: its result bounded to what is stored,
//!   stored by one transaction and retried while that fails, and the sweeper
//!   of orphaned missions.
//!
//! Admission is bounded: a submission reserves a slot of the bounded queue
//! *before* it is stored, so a full queue answers 503 without storing anything.
//! A fixed number of worker tasks take ids from the queue and run each
//! simulation on the blocking pool (`spawn_blocking`), never on the async
//! threads; so at most `workers` simulations run at once. Each run has a
//! wall-clock deadline checked by the engine, and a panic marks the mission
//! failed instead of killing the worker.
//!
//! The end of a mission is stored by one transaction; when it fails (a full
//! disk) it is retried with backoff for `finish_retry`, then replaced by a
//! small `failed` end, retried as long again; a cancel asked meanwhile turns
//! it into a `cancelled` end. A sweeper marks `failed` any mission stored as
//! `running` that no worker of this process runs, so none stays `running`
//! without a live worker (docs/limits.md, "Faults").

mod finish;
mod live;
mod replicas;
mod workers;

pub use finish::bound_result;
pub use live::{Live, LiveMsg};

use super::observe::Metrics;
use super::relay::replica_id;
use crate::engine::ksm::Caps;
use crate::store::Store;
use replicas::RELAY_QUEUE;
use std::collections::HashMap;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::{Arc, Mutex};
use std::time::Duration;
use tokio::sync::{mpsc, watch};

/// How often a mission may be started before a restart gives up on it.
pub const MAX_ATTEMPTS: i64 = 3;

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
    /// How long the end of a mission is retried when it cannot be stored.
    pub finish_retry: Duration,
    /// The lease on a running mission (`limits::DEFAULT_LEASE_S`).
    pub lease: Duration,
    /// The default bound of a skill library (`Config::skill_library`).
    pub skill_library: u32,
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
    config: RunnerConfig,
    /// The service's counters.
    metrics: Arc<Metrics>,
    /// This process's replica id: the owner of its leases.
    replica: Arc<str>,
    /// Whether the database is shared with other replicas (set by `start`).
    shared: AtomicBool,
    /// Live messages for the other replicas, published by one task.
    relay_tx: mpsc::Sender<String>,
    relay_rx: Mutex<Option<mpsc::Receiver<String>>>,
}

impl Runner {
    /// A runner with an empty queue; call [`Runner::start`] to spawn its workers.
    pub fn new(config: RunnerConfig, metrics: Arc<Metrics>) -> Arc<Runner> {
        let (tx, rx) = mpsc::channel(config.queue_capacity.max(1));
        let (relay_tx, relay_rx) = mpsc::channel(RELAY_QUEUE);
        Arc::new(Runner {
            replica: replica_id().into(),
            shared: AtomicBool::new(false),
            relay_tx,
            relay_rx: Mutex::new(Some(relay_rx)),
            tx,
            rx: tokio::sync::Mutex::new(rx),
            live: Mutex::new(HashMap::new()),
            queued: AtomicUsize::new(0),
            shutdown: watch::channel(false).0,
            config,
            metrics,
        })
    }

    /// Spawns the workers and the sweeper of orphaned missions; with a
    /// shared database also the lease renewer, the publisher and the
    /// listener of live messages.
    pub fn start(self: &Arc<Self>, store: Store) -> Vec<tokio::task::JoinHandle<()>> {
        self.shared.store(store.is_shared(), Ordering::Relaxed);
        let mut tasks: Vec<_> = (0..self.config.workers)
            .map(|_| {
                let runner = self.clone();
                let store = store.clone();
                tokio::spawn(async move { runner.work(store).await })
            })
            .collect();
        if self.is_shared() {
            let (runner, st) = (self.clone(), store.clone());
            tasks.push(tokio::spawn(async move { runner.renew(st).await }));
            let (runner, st) = (self.clone(), store.clone());
            tasks.push(tokio::spawn(async move { runner.listen(st).await }));
            let rx = self
                .relay_rx
                .lock()
                .unwrap_or_else(|e| e.into_inner())
                .take();
            if let Some(rx) = rx {
                let (runner, st) = (self.clone(), store.clone());
                tasks.push(tokio::spawn(async move { runner.publish(st, rx).await }));
            }
        }
        let runner = self.clone();
        tasks.push(tokio::spawn(async move { runner.sweep(store).await }));
        tasks
    }

    /// Whether the database is shared with other replicas.
    pub fn is_shared(&self) -> bool {
        self.shared.load(Ordering::Relaxed)
    }

    fn lease_ms(&self) -> i64 {
        i64::try_from(self.config.lease.as_millis()).unwrap_or(i64::MAX)
    }

    /// Capacity of the queue of missions waiting for a worker.
    pub fn queue_capacity(&self) -> usize {
        self.config.queue_capacity
    }

    /// Number of concurrent simulations.
    pub fn workers(&self) -> usize {
        self.config.workers
    }

    /// This process's replica id: the owner of its leases.
    pub fn replica(&self) -> &str {
        &self.replica
    }

    /// Whether the queue is full (`/readyz` then says so).
    pub fn is_full(&self) -> bool {
        self.queued() >= self.config.queue_capacity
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
            .or_insert_with(|| Arc::new(Live::new()))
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

    /// Registers mission `id` as running here, in one step under the lock, so
    /// that a mirror being dropped ([`Runner::remove_mirror`]) never takes
    /// the entry of a worker that just claimed it.
    fn register_running(&self, id: i64) -> Arc<Live> {
        let mut live = self.live.lock().unwrap_or_else(|e| e.into_inner());
        let l = live
            .entry(id)
            .or_insert_with(|| Arc::new(Live::new()))
            .clone();
        l.remote.store(false, Ordering::Relaxed);
        l.running.store(true, Ordering::Relaxed);
        l
    }

    /// Removes the entry of mission `id` only while it is a mirror of another
    /// replica's run (not a worker's here), ending its streams.
    fn remove_mirror(&self, id: i64) {
        let mut live = self.live.lock().unwrap_or_else(|e| e.into_inner());
        let mirror = live
            .get(&id)
            .is_some_and(|l| !l.running.load(Ordering::Relaxed));
        if mirror {
            if let Some(l) = live.remove(&id) {
                l.remote.store(false, Ordering::Relaxed);
                let _ = l.events.send(LiveMsg::Finished);
            }
        }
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
            let _ = l.events.send(LiveMsg::Shutdown);
        }
    }
}
