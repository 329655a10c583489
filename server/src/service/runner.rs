//! The mission queue and its workers.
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

use super::observe::Metrics;
use super::relay::{replica_id, Msg, Relay};
use super::resolve::{bank_refs, resolve};
use crate::engine::ksm::{Caps, Control, Observer};
use crate::engine::mission::{self, RunOptions};
use crate::engine::{bank, document};
use crate::store::{Finish, Store, StoreError};
use mdle_wire::api::{MissionStatus, Progress};
use mdle_wire::doc::{BankMode, Event, Execution, Outcome};
use std::collections::{HashMap, HashSet, VecDeque};
use std::panic::AssertUnwindSafe;
use std::sync::atomic::{AtomicBool, AtomicU64, AtomicUsize, Ordering};
use std::sync::{Arc, Mutex, OnceLock};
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
    /// A node ended: its number (1 for the first node to end) and its event.
    Node(u64, Arc<Event>),
    /// The mission's end is stored.
    Finished,
    /// The server is shutting down: the mission stays `running` and runs
    /// again after a restart.
    Shutdown,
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
    /// The last `SSE_BACKLOG` node events, numbered from 1, for late subscribers.
    pub backlog: Mutex<VecDeque<(u64, Arc<Event>)>>,
    /// The behavior names its control interrupt vector knows, once it runs
    /// (`None` for a planner mission, whose behaviors are generated).
    pub behaviors: OnceLock<Option<HashSet<String>>>,
    /// Whether this entry mirrors a mission another replica runs (its
    /// messages arrive through the database, docs/limits.md "Many replicas").
    pub remote: AtomicBool,
    /// For a mission run here: until when (ms since the epoch) another
    /// replica asked for its progress.
    pub watched_until: AtomicU64,
}

impl Live {
    fn watched(&self) -> bool {
        self.watched_until.load(Ordering::Relaxed) > epoch_ms()
    }
}

/// Milliseconds since the epoch, by this machine's clock (watches only; the
/// leases use the database's clock).
fn epoch_ms() -> u64 {
    std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map(|d| d.as_millis() as u64)
        .unwrap_or(0)
}

/// How long a watch lasts unless renewed (renewed every third of it).
const WATCH: Duration = Duration::from_secs(6);

/// How often an idle worker looks for missions of the shared queue that no
/// replica holds (submitted to a replica that stopped, or whose lease expired).
const POLL: Duration = Duration::from_millis(250);

/// Live messages waiting to be published (beyond, progress is dropped).
const RELAY_QUEUE: usize = 4096;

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
    /// The service's counters.
    pub metrics: Arc<Metrics>,
    /// This process's replica id: the owner of its leases.
    pub replica: Arc<str>,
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

    /// Queues a live message for the other replicas (dropped when the queue
    /// is full: progress is best-effort, the end is stored).
    pub fn relay(&self, m: i64, msg: Msg) {
        if self.is_shared() {
            let relay = Relay {
                r: self.replica.to_string(),
                m,
                msg,
            };
            if let Some(p) = relay.payload() {
                let _ = self.relay_tx.try_send(p);
            }
        }
    }

    /// Publishes the queued live messages, in order.
    async fn publish(self: Arc<Self>, store: Store, mut rx: mpsc::Receiver<String>) {
        let mut stop = self.shutdown.subscribe();
        loop {
            let payload = tokio::select! {
                p = rx.recv() => p,
                _ = stop.wait_for(|s| *s) => None,
            };
            let Some(payload) = payload else { return };
            if let Err(e) = store.notify(&payload).await {
                tracing::debug!(error = %e, "cannot publish a live message");
            }
        }
    }

    /// Every third of the lease: renews this replica's leases, cancels the
    /// missions whose cancel was recorded by another replica, and stops
    /// those whose lease it lost (another replica runs them now).
    async fn renew(self: Arc<Self>, store: Store) {
        let period = self.config.lease / 3;
        let mut stop = self.shutdown.subscribe();
        loop {
            tokio::select! {
                _ = tokio::time::sleep(period) => {}
                _ = stop.wait_for(|s| *s) => return,
            }
            // Those running before the renewal: each was claimed (committed)
            // before, so the renewal sees it unless the lease is lost.
            let running: Vec<(i64, Arc<Live>)> = self
                .live
                .lock()
                .unwrap_or_else(|e| e.into_inner())
                .iter()
                .filter(|(_, l)| l.running.load(Ordering::Relaxed))
                .map(|(id, l)| (*id, l.clone()))
                .collect();
            let held = match store.renew_leases(&self.replica, self.lease_ms()).await {
                Ok(h) => h,
                Err(e) => {
                    tracing::warn!(error = %e, "cannot renew the leases of running missions");
                    continue;
                }
            };
            let held: HashMap<i64, bool> = held.into_iter().collect();
            for (id, live) in running {
                match held.get(&id) {
                    Some(true) => live.control.cancel(),
                    Some(false) => {}
                    None => {
                        tracing::warn!(mission = id, "lease lost: another replica runs it now");
                        live.control.cancel();
                    }
                }
            }
        }
    }

    /// Takes the live messages of the other replicas until shutdown,
    /// listening again after a failure.
    async fn listen(self: Arc<Self>, store: Store) {
        let mut stop = self.shutdown.subscribe();
        for attempt in 0u64.. {
            if self.is_shutting_down() {
                return;
            }
            if attempt > 0 {
                tokio::select! {
                    _ = tokio::time::sleep(Duration::from_secs(1)) => {}
                    _ = stop.wait_for(|s| *s) => return,
                }
            }
            let mut listener = match store.listen().await {
                Ok(Some(l)) => l,
                Ok(None) => return,
                Err(e) => {
                    tracing::warn!(error = %e, "cannot listen for live messages");
                    continue;
                }
            };
            loop {
                let msg = tokio::select! {
                    m = listener.recv() => m,
                    _ = stop.wait_for(|s| *s) => return,
                };
                match msg {
                    Ok(payload) => match serde_json::from_str::<Relay>(&payload) {
                        Ok(m) if m.r != *self.replica => self.on_relay(m),
                        Ok(_) => {}
                        Err(e) => tracing::debug!(error = %e, "unreadable live message"),
                    },
                    Err(e) => {
                        tracing::warn!(error = %e, "live messages interrupted");
                        break;
                    }
                }
            }
        }
    }

    /// Acts on one message of another replica.
    fn on_relay(&self, Relay { m, msg, .. }: Relay) {
        let here = |m: i64| self.live(m).filter(|l| l.running.load(Ordering::Relaxed));
        let mirror = |m: i64| self.live(m).filter(|l| l.remote.load(Ordering::Relaxed));
        match msg {
            Msg::Status { status } => {
                if let Some(l) = mirror(m) {
                    let _ = l.events.send(LiveMsg::Status(status));
                }
            }
            Msg::Progress { p } => {
                if let Some(l) = mirror(m) {
                    let _ = l.events.send(LiveMsg::Progress(p));
                }
            }
            Msg::Node { n, e } => {
                if let Some(l) = mirror(m) {
                    let e = Arc::new(e);
                    push_backlog(&l, n, e.clone());
                    let _ = l.events.send(LiveMsg::Node(n, e));
                }
            }
            Msg::Finished => {
                if mirror(m).is_some() {
                    self.remove(m);
                }
            }
            Msg::Watch => {
                if let Some(l) = here(m) {
                    let first = !l.watched();
                    l.watched_until
                        .store(epoch_ms() + WATCH.as_millis() as u64, Ordering::Relaxed);
                    if first {
                        self.relay(
                            m,
                            Msg::Status {
                                status: MissionStatus::Running,
                            },
                        );
                        let backlog: Vec<(u64, Arc<Event>)> = l
                            .backlog
                            .lock()
                            .unwrap_or_else(|e| e.into_inner())
                            .iter()
                            .cloned()
                            .collect();
                        for (n, e) in backlog {
                            self.relay(m, Msg::Node { n, e: (*e).clone() });
                        }
                    }
                }
            }
            Msg::Cancel => {
                if let Some(l) = here(m) {
                    l.control.cancel();
                }
            }
            Msg::Civ { behavior, value } => {
                if let Some(l) = here(m) {
                    l.control.set_civ(&behavior, value);
                }
            }
        }
    }

    /// The live view to follow mission `id` from here: its entry when it
    /// runs here (or the database is not shared), else a mirror of the
    /// replica that runs it ([`Runner::watch_remote`]).
    pub fn follow(self: &Arc<Self>, store: &Store, id: i64) -> Option<Arc<Live>> {
        match self.live(id) {
            Some(l) if l.running.load(Ordering::Relaxed) || !self.is_shared() => Some(l),
            _ if self.is_shared() => self.watch_remote(store, id),
            other => other,
        }
    }

    /// The live view of a mission another replica runs (or will run): a
    /// mirror fed by that replica's messages, asked for and renewed while
    /// someone here follows it, removed (ending its streams) once the
    /// stored status is final. `None` when the database is not shared.
    pub fn watch_remote(self: &Arc<Self>, store: &Store, id: i64) -> Option<Arc<Live>> {
        if !self.is_shared() {
            return None;
        }
        let live = self.register(id);
        if live.running.load(Ordering::Relaxed) {
            return Some(live);
        }
        if live.remote.swap(true, Ordering::Relaxed) {
            return Some(live); // already watched
        }
        let (runner, store) = (self.clone(), store.clone());
        tokio::spawn(async move { runner.keep_watching(store, id).await });
        Some(live)
    }

    /// Renews the watch of a mirrored mission while it has followers and
    /// its stored status is not final; then removes the mirror.
    async fn keep_watching(self: Arc<Self>, store: Store, id: i64) {
        let mut stop = self.shutdown.subscribe();
        // Bounded by the mission's own bounds: it ends, or nobody follows.
        loop {
            self.relay(id, Msg::Watch);
            tokio::select! {
                _ = tokio::time::sleep(WATCH / 3) => {}
                _ = stop.wait_for(|s| *s) => return,
            }
            let Some(live) = self.live(id) else { return };
            if !live.remote.load(Ordering::Relaxed) {
                return; // a worker here took it
            }
            let ended = match store.mission(id).await {
                Ok(row) => row.status().map(|s| s.is_final()).unwrap_or(true),
                Err(crate::store::StoreError::NotFound(_)) => true,
                Err(_) => false,
            };
            if ended || live.events.receiver_count() == 0 {
                live.remote.store(false, Ordering::Relaxed);
                self.remove(id);
                return;
            }
        }
    }

    /// Every few seconds until shutdown: a mission stored as `running` that
    /// is not live here (its worker gave up storing its end, or a write was
    /// lost) is marked `failed`, or `cancelled` if a cancel is recorded for
    /// it. A failed write is tried again at the next round.
    async fn sweep(self: Arc<Self>, store: Store) {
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
                    backlog: Mutex::new(VecDeque::new()),
                    behaviors: OnceLock::new(),
                    remote: AtomicBool::new(false),
                    watched_until: AtomicU64::new(0),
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
            let _ = l.events.send(LiveMsg::Shutdown);
        }
    }

    /// One worker: takes missions from this replica's queue and, with a
    /// shared database, when that is empty for [`POLL`], from the shared
    /// queue; claims each (so that no two replicas run one mission) and runs it.
    async fn work(self: Arc<Self>, store: Store) {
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

    async fn run_one(
        &self,
        store: &Store,
        row: crate::store::MissionRow,
    ) -> Result<(), crate::store::StoreError> {
        let id = row.id;
        let live = self.register(id);
        live.remote.store(false, Ordering::Relaxed);
        live.running.store(true, Ordering::Relaxed);
        let _ = live.events.send(LiveMsg::Status(MissionStatus::Running));
        self.relay(
            id,
            Msg::Status {
                status: MissionStatus::Running,
            },
        );
        let failed = |message: String| {
            let owner = Some(self.replica.to_string());
            Finish::without_result(id, MissionStatus::Failed, Outcome::Error, message, owner)
        };
        let doc = match row.doc() {
            Ok(d) => d,
            Err(e) => return self.store_end(store, failed(e.to_string()), &live).await,
        };
        let mission = match resolve(store, &doc).await {
            Ok(resolved) => match document::prepare(&doc, &resolved) {
                Ok(m) => m,
                Err(e) => {
                    return self
                        .store_end(store, failed(format!("invalid: {e}")), &live)
                        .await
                }
            },
            Err(e) => {
                return self
                    .store_end(
                        store,
                        failed(format!("cannot resolve references: {e}")),
                        &live,
                    )
                    .await
            }
        };
        let names = mission.planner.is_none().then(|| {
            mission
                .plan
                .iter()
                .flat_map(|p| p.behaviors.iter().map(|b| b.name.clone()))
                .chain(mission.civ.iter().map(|c| c.behavior.clone()))
                .collect::<HashSet<String>>()
        });
        let _ = live.behaviors.set(names);
        let (t0, dt) = (mission.start_time, mission.dt);
        let mut caps = self.config.caps.clone();
        caps.deadline = Some(Instant::now() + self.config.deadline);
        let control = live.control.clone();
        let observed = live.clone();
        let relay = self.is_shared().then(|| RelayTo {
            tx: self.relay_tx.clone(),
            replica: self.replica.clone(),
            mission: id,
        });
        let max_time = doc.max_time;
        let bank_on = doc.bank == BankMode::Append;
        let began = Instant::now();
        self.metrics.busy_workers.fetch_add(1, Ordering::Relaxed);
        let joined = tokio::task::spawn_blocking(move || {
            std::panic::catch_unwind(AssertUnwindSafe(|| {
                let mut observer = LiveObserver {
                    live: observed,
                    relay,
                    nodes: 0,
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
        if self.is_shutting_down() {
            // Cancelled by the shutdown: leave it `running` for the next start.
            return Ok(());
        }
        let finish = match joined {
            Ok(Ok((mut execution, Ok(decisions)))) => {
                bound_result(&mut execution, mdle_wire::limits::MAX_RESULT_BYTES);
                finish_of(id, &doc, execution, decisions, &self.replica)
            }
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
        self.store_end(store, finish, &live).await
    }

    /// Stores the end of a mission, retrying with backoff while the store
    /// fails (a full disk): first the end as it is for `finish_retry`, then a
    /// small `failed` end (no result) for as long again; a cancel asked
    /// meanwhile makes it a `cancelled` end. If every try failed, the error
    /// is returned and the sweeper marks the mission once a write succeeds.
    async fn store_end(
        &self,
        store: &Store,
        mut finish: Finish,
        live: &Live,
    ) -> Result<(), crate::store::StoreError> {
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

/// Keeps the stored result of an execution within `max` bytes of JSON: the
/// latest events are dropped first (the measures still count them), then
/// the trajectory is thinned to every k-th sample (first and last kept); the
/// message says what was left out.
pub fn bound_result(e: &mut Execution, max: usize) {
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

/// What to store of a finished execution. `times_used` goes up once per
/// mission for every bank entry it ran: those its document names with
/// `{"bank": id}` and those a planner drew on.
fn finish_of(
    id: i64,
    doc: &mdle_wire::doc::MissionDoc,
    execution: Execution,
    decisions: Vec<bank::Decision>,
    owner: &str,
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
        owner: Some(owner.to_string()),
    }
}

/// Where a worker's next mission comes from.
enum Job {
    /// This replica's queue.
    Queued(i64),
    /// The shared queue (a shared database only).
    Poll,
}

/// The publishing end of [`Runner::relay`] for one mission (used from the
/// simulation's thread).
struct RelayTo {
    tx: mpsc::Sender<String>,
    replica: Arc<str>,
    mission: i64,
}

impl RelayTo {
    fn send(&self, msg: Msg) {
        let relay = Relay {
            r: self.replica.to_string(),
            m: self.mission,
            msg,
        };
        if let Some(p) = relay.payload() {
            let _ = self.tx.try_send(p);
        }
    }
}

/// Keeps at most `SSE_BACKLOG` node events of a live mission.
fn push_backlog(live: &Live, n: u64, event: Arc<Event>) {
    let mut backlog = live.backlog.lock().unwrap_or_else(|e| e.into_inner());
    if backlog.len() >= mdle_wire::limits::SSE_BACKLOG {
        backlog.pop_front();
    }
    backlog.push_back((n, event));
}

/// Forwards the engine's progress to the mission's watchers, and keeps the
/// last node events for late subscribers.
struct LiveObserver {
    live: Arc<Live>,
    /// With a shared database: where to publish for watching replicas.
    relay: Option<RelayTo>,
    nodes: u64,
    last: Instant,
    max_time: f64,
}

impl Observer for LiveObserver {
    fn on_event(&mut self, event: &Event) {
        self.nodes += 1;
        let event = Arc::new(event.clone());
        push_backlog(&self.live, self.nodes, event.clone());
        if self.live.events.receiver_count() > 0 {
            let _ = self
                .live
                .events
                .send(LiveMsg::Node(self.nodes, event.clone()));
        }
        if let Some(r) = self.relay.as_ref().filter(|_| self.live.watched()) {
            r.send(Msg::Node {
                n: self.nodes,
                e: (*event).clone(),
            });
        }
    }

    fn on_progress(&mut self, time: f64, state: &[f64], atom: &str) {
        let watched = self.relay.is_some() && self.live.watched();
        if (self.live.events.receiver_count() > 0 || watched)
            && self.last.elapsed() >= Duration::from_millis(100)
        {
            self.last = Instant::now();
            let p = Progress {
                time,
                state: state.to_vec(),
                max_time: self.max_time,
                atom: atom.to_string(),
            };
            if let Some(r) = self.relay.as_ref().filter(|_| watched) {
                r.send(Msg::Progress { p: p.clone() });
            }
            let _ = self.live.events.send(LiveMsg::Progress(p));
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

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
