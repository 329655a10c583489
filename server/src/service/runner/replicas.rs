//! Replicas sharing one database (docs/limits.md, "Many replicas"): the
//! leases of running missions, the live messages published for the other
//! replicas and taken from them, and the watch of a mission another replica runs.

use super::live::{epoch_ms, Live, LiveMsg, WATCH};
use super::Runner;
use crate::service::relay::{Msg, Relay};
use crate::store::{Store, StoreError};
use mdle_wire::api::MissionStatus;
use std::collections::HashMap;
use std::sync::atomic::Ordering;
use std::sync::Arc;
use std::time::Duration;
use tokio::sync::mpsc;

/// Live messages waiting to be published (beyond, progress is dropped).
pub(super) const RELAY_QUEUE: usize = 4096;

impl Runner {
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
    pub(super) async fn publish(self: Arc<Self>, store: Store, mut rx: mpsc::Receiver<String>) {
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
    pub(super) async fn renew(self: Arc<Self>, store: Store) {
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
    pub(super) async fn listen(self: Arc<Self>, store: Store) {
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
                    l.push_backlog(n, e.clone());
                    let _ = l.events.send(LiveMsg::Node(n, e));
                }
            }
            Msg::Finished => {
                if mirror(m).is_some() {
                    self.remove_mirror(m);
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
                        for (n, e) in l.backlog() {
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
                Err(StoreError::NotFound(_)) => true,
                Err(_) => false,
            };
            if ended || live.events.receiver_count() == 0 {
                self.remove_mirror(id);
                return;
            }
        }
    }
}

/// The publishing end of [`Runner::relay`] for one mission (used from the
/// simulation's thread).
pub(super) struct RelayTo {
    tx: mpsc::Sender<String>,
    replica: Arc<str>,
    mission: i64,
}

impl Runner {
    /// Where the simulation of mission `mission` publishes for watching
    /// replicas (`None` without a shared database).
    pub(super) fn relay_to(&self, mission: i64) -> Option<RelayTo> {
        self.is_shared().then(|| RelayTo {
            tx: self.relay_tx.clone(),
            replica: self.replica.clone(),
            mission,
        })
    }
}

impl RelayTo {
    pub(super) fn send(&self, msg: Msg) {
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
