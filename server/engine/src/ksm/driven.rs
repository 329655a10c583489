//! The planner's view of its kinetic state machine: what a planner (PNMR,
//! §6.5) reads and drives between partial plans. [`Ksm`] implements it for
//! a mission of one robot; a machine of a mission with `machines` (§6.3)
//! implements it by a proxy that hands each partial plan to the hybrid
//! system of all machines ([`super::multi`]), so one planner drives either.

use super::{Ksm, LoggedReading, PartialPlanEnd, Stop};
use crate::document::Mission;
use crate::language::PartialPlan;
use mdle_wire::doc::Event;

/// A kinetic state machine as a planner drives it: its mission, its state
/// and readings now, and the execution of one partial plan at a time.
pub trait Driven<'m> {
    /// The (machine's) mission being run.
    fn mission(&self) -> &'m Mission;
    /// Current mission time.
    fn time(&self) -> f64;
    /// Current pose (x, y, θ).
    fn pose(&self) -> (f64, f64, f64);
    /// The current value of a named identifier of the mission's scope.
    fn value(&self, name: &str) -> Option<f64>;
    /// Whether the machine's run has ended (collision, goal, caps...).
    fn is_over(&self) -> bool;
    /// The stop that ended it, once over.
    fn mission_stop(&self) -> Option<&Stop>;
    /// The machine's events so far.
    fn events(&self) -> &[Event];
    /// Runs partial plan `pp` as the `p`-th of the plan; how it ended.
    fn run_partial_plan(&mut self, p: usize, pp: &PartialPlan) -> PartialPlanEnd;
    /// Starts the sensor log (see [`Ksm::log_readings`]).
    fn log_readings(
        &mut self,
        first: &str,
        count: usize,
        spacing: f64,
        turn: f64,
        cap: usize,
    ) -> bool;
    /// The readings logged since the last call.
    fn take_log(&mut self) -> Vec<LoggedReading>;
    /// Ends the plan without its goal, for a stated reason (see [`Ksm::give_up`]).
    fn give_up(&mut self, message: String);
    /// Why the planner gave up, if it did.
    fn gave_up(&self) -> Option<&str>;
    /// Ends the run with an engine or planner error.
    fn abort(&mut self, message: String);
    /// Whether other machines move in this machine's world (their disks
    /// are boundaries that move); false for a robot alone.
    fn shares_world(&self) -> bool {
        false
    }
}

impl<'m> Driven<'m> for Ksm<'m> {
    fn mission(&self) -> &'m Mission {
        Ksm::mission(self)
    }
    fn time(&self) -> f64 {
        Ksm::time(self)
    }
    fn pose(&self) -> (f64, f64, f64) {
        Ksm::pose(self)
    }
    fn value(&self, name: &str) -> Option<f64> {
        Ksm::value(self, name)
    }
    fn is_over(&self) -> bool {
        Ksm::is_over(self)
    }
    fn mission_stop(&self) -> Option<&Stop> {
        Ksm::mission_stop(self)
    }
    fn events(&self) -> &[Event] {
        Ksm::events(self)
    }
    fn run_partial_plan(&mut self, p: usize, pp: &PartialPlan) -> PartialPlanEnd {
        Ksm::run_partial_plan(self, p, pp)
    }
    fn log_readings(
        &mut self,
        first: &str,
        count: usize,
        spacing: f64,
        turn: f64,
        cap: usize,
    ) -> bool {
        Ksm::log_readings(self, first, count, spacing, turn, cap)
    }
    fn take_log(&mut self) -> Vec<LoggedReading> {
        Ksm::take_log(self)
    }
    fn give_up(&mut self, message: String) {
        Ksm::give_up(self, message)
    }
    fn gave_up(&self) -> Option<&str> {
        Ksm::gave_up(self)
    }
    fn abort(&mut self, message: String) {
        Ksm::abort(self, message)
    }
}
