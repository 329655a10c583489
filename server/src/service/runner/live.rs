//! What a queued or running mission tells its watchers: the messages, the
//! live entry handlers read through its methods, and the engine observer
//! that feeds it.

use super::replicas::RelayTo;
use crate::engine::ksm::{Control, Observer};
use crate::service::relay::Msg;
use mdle_wire::api::{MissionStatus, Progress};
use mdle_wire::doc::Event;
use std::collections::{HashSet, VecDeque};
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::{Arc, Mutex, OnceLock};
use std::time::{Duration, Instant};
use tokio::sync::broadcast;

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

/// A mission that is queued or running in this process. Handlers read it
/// through its methods; the runner's parts (same module tree) set its flags.
#[derive(Debug)]
pub struct Live {
    /// Cancellation and live CIV changes.
    pub(super) control: Arc<Control>,
    /// Messages for watchers.
    pub(super) events: broadcast::Sender<LiveMsg>,
    /// Whether a worker is simulating it.
    pub(super) running: AtomicBool,
    /// The last `SSE_BACKLOG` node events, numbered from 1, for late subscribers.
    backlog: Mutex<VecDeque<(u64, Arc<Event>)>>,
    /// The behavior names its control interrupt vector knows, once it runs
    /// (`None` for a planner mission, whose behaviors are generated).
    pub(super) behaviors: OnceLock<Option<HashSet<String>>>,
    /// Whether this entry mirrors a mission another replica runs (its
    /// messages arrive through the database, docs/limits.md "Many replicas").
    pub(super) remote: AtomicBool,
    /// For a mission run here: until when (ms since the epoch) another
    /// replica asked for its progress.
    pub(super) watched_until: AtomicU64,
}

impl Live {
    /// A mission just queued (or mirrored): not running, nothing sent yet.
    pub(super) fn new() -> Live {
        Live {
            control: Arc::new(Control::new()),
            events: broadcast::channel(1024).0,
            running: AtomicBool::new(false),
            backlog: Mutex::new(VecDeque::new()),
            behaviors: OnceLock::new(),
            remote: AtomicBool::new(false),
            watched_until: AtomicU64::new(0),
        }
    }

    /// The messages of this mission from now on.
    pub fn subscribe(&self) -> broadcast::Receiver<LiveMsg> {
        self.events.subscribe()
    }

    /// Whether a worker of this process simulates it now.
    pub fn is_running(&self) -> bool {
        self.running.load(Ordering::Relaxed)
    }

    /// The behavior names its control interrupt vector knows, once it runs
    /// (`None` before, and for a planner mission, whose behaviors are generated).
    pub fn behaviors(&self) -> Option<&HashSet<String>> {
        self.behaviors.get().and_then(Option::as_ref)
    }

    /// Asks its simulation to stop at the next step.
    pub fn cancel(&self) {
        self.control.cancel();
    }

    /// Sets entry `behavior` of its control interrupt vector.
    pub fn set_civ(&self, behavior: &str, value: bool) {
        self.control.set_civ(behavior, value);
    }

    /// The node events kept for late subscribers (at most `SSE_BACKLOG`),
    /// numbered from 1, oldest first.
    pub fn backlog(&self) -> Vec<(u64, Arc<Event>)> {
        self.backlog
            .lock()
            .unwrap_or_else(|e| e.into_inner())
            .iter()
            .cloned()
            .collect()
    }

    /// Whether another replica asked for its progress lately.
    pub(super) fn watched(&self) -> bool {
        self.watched_until.load(Ordering::Relaxed) > epoch_ms()
    }

    /// Keeps node event `n`, dropping the oldest beyond `SSE_BACKLOG`.
    pub(super) fn push_backlog(&self, n: u64, event: Arc<Event>) {
        let mut backlog = self.backlog.lock().unwrap_or_else(|e| e.into_inner());
        if backlog.len() >= mdle_wire::limits::SSE_BACKLOG {
            backlog.pop_front();
        }
        backlog.push_back((n, event));
    }
}

/// Milliseconds since the epoch, by this machine's clock (watches only; the
/// leases use the database's clock).
pub(super) fn epoch_ms() -> u64 {
    std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map(|d| d.as_millis() as u64)
        .unwrap_or(0)
}

/// How long a watch lasts unless renewed (renewed every third of it).
pub(super) const WATCH: Duration = Duration::from_secs(6);

/// Forwards the engine's progress to the mission's watchers, and keeps the
/// last node events for late subscribers.
pub(super) struct LiveObserver {
    live: Arc<Live>,
    /// With a shared database: where to publish for watching replicas.
    relay: Option<RelayTo>,
    nodes: u64,
    last: Instant,
    max_time: f64,
    /// The first machine of a mission with `machines` (it opens each round of progress).
    round: Option<String>,
    /// Whether the current round of progress is sent.
    sending: bool,
}

impl LiveObserver {
    /// The observer of `live`'s simulation, which ends at `max_time`.
    pub(super) fn new(live: Arc<Live>, relay: Option<RelayTo>, max_time: f64) -> LiveObserver {
        LiveObserver {
            live,
            relay,
            nodes: 0,
            last: Instant::now(),
            max_time,
            round: None,
            sending: false,
        }
    }
}

impl Observer for LiveObserver {
    fn on_event(&mut self, event: &Event) {
        self.nodes += 1;
        let event = Arc::new(event.clone());
        self.live.push_backlog(self.nodes, event.clone());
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

    fn on_machine_event(&mut self, machine: &str, event: &Event) {
        let mut e = event.clone();
        e.machine = Some(machine.to_string());
        self.on_event(&e);
    }

    fn on_machine_progress(&mut self, machine: &str, time: f64, state: &[f64], atom: &str) {
        self.progress(time, state, atom, Some(machine));
    }

    fn on_progress(&mut self, time: f64, state: &[f64], atom: &str) {
        self.progress(time, state, atom, None);
    }
}

impl LiveObserver {
    /// A progress message, at most every 100 ms per machine (one timer for
    /// all machines: each round of machines reports together).
    fn progress(&mut self, time: f64, state: &[f64], atom: &str, machine: Option<&str>) {
        let watched = self.relay.is_some() && self.live.watched();
        // A round of machines (every machine's progress at one instant) is
        // sent whole or not at all; the first machine opens the round.
        let opens = match machine {
            None => true,
            Some(m) => self.round.get_or_insert_with(|| m.to_string()) == m,
        };
        if opens {
            self.sending = (self.live.events.receiver_count() > 0 || watched)
                && self.last.elapsed() >= Duration::from_millis(100);
            if self.sending {
                self.last = Instant::now();
            }
        }
        if self.sending {
            let p = Progress {
                time,
                state: state.to_vec(),
                max_time: self.max_time,
                atom: atom.to_string(),
                machine: machine.map(str::to_string),
            };
            if let Some(r) = self.relay.as_ref().filter(|_| watched) {
                r.send(Msg::Progress { p: p.clone() });
            }
            let _ = self.live.events.send(LiveMsg::Progress(p));
        }
    }
}
