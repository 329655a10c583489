//! The kinetic state machine executing a plan: eq. (2) with the interrupt
//! hierarchy of §6.2-§6.3 (Fig. 6.5).

use super::document::Mission;
use mdle_client::wire::{Event, Execution, Outcome};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Mutex;
use std::time::Instant;

/// Hard caps of the server on one simulation (every loop is bounded).
#[derive(Clone, Debug)]
pub struct Limits {
    /// Cap on simulated time, s, whatever the mission's `max_time` says.
    pub max_time: f64,
    /// Cap on integration steps.
    pub max_steps: u64,
    /// Cap on trajectory samples kept (the interval is widened to fit).
    pub max_samples: usize,
    /// Cap on events kept.
    pub max_events: usize,
    /// Wall-clock deadline, checked inside the simulation loop.
    pub deadline: Option<Instant>,
}

impl Default for Limits {
    fn default() -> Self {
        Limits {
            max_time: 100_000.0,
            max_steps: 20_000_000,
            max_samples: 20_000,
            max_events: 200_000,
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
    pub fn new() -> Self {
        Self::default()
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
    /// Simulated time advanced (called at most every few hundred steps).
    fn on_progress(&mut self, _time: f64, _state: &[f64]) {}
}

/// An observer that ignores everything.
pub struct NoObserver;
impl Observer for NoObserver {}

/// Runs a validated mission to its end.
pub fn run(
    mission: &Mission,
    _limits: &Limits,
    _control: &Control,
    _observer: &mut dyn Observer,
) -> Execution {
    Execution {
        outcome: Some(Outcome::Error),
        message: Some(format!("engine not built yet for {}", mission.doc.name)),
        ..Default::default()
    }
}
