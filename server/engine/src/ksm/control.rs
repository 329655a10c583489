//! What the caller gives a run besides the mission: the caps, directed
//! control (§6.3: cancellation, live changes of the control interrupt vector)
//! and an observer of progress.

use mdle_wire::doc::Event;
use mdle_wire::limits;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Mutex;
use std::time::Instant;

/// Caps of the server on one simulation (every loop is bounded). The defaults
/// are the contract's limits ([`mdle_wire::limits`]), the same for
/// `mdle-server run` and the service.
#[derive(Clone, Debug)]
pub struct Caps {
    /// Cap on simulated time, s, whatever the mission's `max_time` says.
    pub max_time: f64,
    /// Cap on integration steps.
    pub max_steps: u64,
    /// Cap on trajectory samples kept (the interval is widened to fit).
    pub max_samples: usize,
    /// Cap on events kept (further events still count in the measures).
    pub max_events: usize,
    /// Wall-clock deadline, checked inside the simulation loop.
    pub deadline: Option<Instant>,
}

impl Default for Caps {
    fn default() -> Self {
        Caps {
            max_time: limits::MAX_TIME,
            max_steps: limits::MAX_STEPS,
            max_samples: limits::MAX_SAMPLES,
            max_events: limits::MAX_EVENTS,
            deadline: None,
        }
    }
}

/// Directed control of a running mission (§6.3): cancellation and live changes
/// of the control interrupt vector. Shared between the runner and the service.
#[derive(Debug, Default)]
pub struct Control {
    cancelled: AtomicBool,
    civ: Mutex<Vec<(String, bool)>>,
}

impl Control {
    /// A control with nothing requested.
    pub const fn new() -> Self {
        Control {
            cancelled: AtomicBool::new(false),
            civ: Mutex::new(Vec::new()),
        }
    }
    /// Asks the simulation to stop; it ends with outcome `cancelled`.
    pub fn cancel(&self) {
        self.cancelled.store(true, Ordering::Relaxed);
    }
    /// Whether cancellation was requested.
    pub fn is_cancelled(&self) -> bool {
        self.cancelled.load(Ordering::Relaxed)
    }
    /// Sets the CIV entry of `behavior` at the current simulated time.
    pub fn set_civ(&self, behavior: &str, value: bool) {
        self.civ
            .lock()
            .unwrap_or_else(|e| e.into_inner())
            .push((behavior.to_string(), value));
    }
    /// Takes the live CIV changes requested since the last call.
    pub fn take_civ(&self) -> Vec<(String, bool)> {
        std::mem::take(&mut *self.civ.lock().unwrap_or_else(|e| e.into_inner()))
    }
}

/// Receives progress while a mission runs (for Server-Sent Events).
pub trait Observer {
    /// A node ended.
    fn on_event(&mut self, _event: &Event) {}
    /// Simulated time advanced (called every few hundred steps), with the
    /// state and the name of the atom running now.
    fn on_progress(&mut self, _time: f64, _state: &[f64], _atom: &str) {}
    /// A node of machine `machine` ended (a mission with `machines`); by
    /// default reported as [`Observer::on_event`].
    fn on_machine_event(&mut self, _machine: &str, event: &Event) {
        self.on_event(event);
    }
    /// Progress of machine `machine` (a mission with `machines`); by default
    /// nothing (a single progress line cannot tell the machines apart).
    fn on_machine_progress(&mut self, _machine: &str, _time: f64, _state: &[f64], _atom: &str) {}
}

/// An observer that ignores everything.
pub struct NoObserver;
impl Observer for NoObserver {}
