//! The mission loop: one owner for choosing how a validated mission runs —
//! its written plan (waypoint steering of Example 6.2.3 is expanded into one
//! at validation) or the PNMR planner (§6.5) — on the kinetic state machine
//! ([`crate::ksm`]), which knows no planner.

use crate::document::{Mission, Planner};
use crate::ksm::{Caps, Control, Ksm, NoObserver, Observer};
use crate::pnmr;
use mdle_wire::doc::Execution;

/// Nothing asked of a run: no cancellation, no live CIV change.
static NO_CONTROL: Control = Control::new();

/// How to run a mission besides the mission itself.
pub struct RunOptions<'a> {
    /// The caps (simulated time, steps, events, samples, wall clock).
    pub caps: Caps,
    /// Directed control: cancellation and live CIV changes.
    pub control: &'a Control,
    /// Receives events and progress while it runs.
    pub observer: &'a mut dyn Observer,
}

impl Default for RunOptions<'_> {
    fn default() -> Self {
        RunOptions {
            caps: Caps::default(),
            control: &NO_CONTROL,
            // A zero-sized observer: leaking it allocates nothing.
            observer: Box::leak(Box::new(NoObserver)),
        }
    }
}

impl<'a> RunOptions<'a> {
    /// The default caps with this control and observer.
    pub fn new(control: &'a Control, observer: &'a mut dyn Observer) -> Self {
        RunOptions {
            caps: Caps::default(),
            control,
            observer,
        }
    }

    /// The same with other caps.
    pub fn with_caps(mut self, caps: Caps) -> Self {
        self.caps = caps;
        self
    }
}

/// Runs a validated mission to its end: the events, trajectory, measures and
/// outcome, and the planner's report for planner missions.
pub fn simulate(mission: &Mission, opts: RunOptions<'_>) -> Execution {
    let RunOptions {
        caps,
        control,
        observer,
    } = opts;
    if !mission.machines.is_empty() {
        return crate::ksm::multi::simulate(mission, &caps, control, observer);
    }
    let mut ksm = Ksm::new(mission, &caps, control, observer);
    let mut report = None;
    if ksm.begin() {
        match &mission.planner {
            None => {
                for (p, pp) in mission.plan.iter().enumerate() {
                    ksm.run_partial_plan(p, pp);
                    if ksm.is_over() {
                        break;
                    }
                }
                ksm.settle();
            }
            Some(Planner::Pnmr(cfg)) => report = Some(pnmr::run(&mut ksm, cfg)),
        }
    }
    let mut execution = ksm.finish();
    execution.planner = report;
    execution
}
