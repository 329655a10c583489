//! The horizon: the mission's times (τ of Θ, the integration step `dt`, the
//! cap `max_time`, the start time, the sampling interval) and the number of
//! integration steps they imply. Every run is bounded.

use super::plan::Planned;
use super::{Errors, MAX_DT, MAX_STEPS, MAX_TIME, MAX_TIMER, MIN_DT};
use mdle_wire::doc::MissionDoc;

/// The times the document leaves to defaults, resolved.
pub(super) struct Horizon {
    /// Mission time at the start (default 0).
    pub start_time: f64,
    /// Trajectory sampling interval (default 10 `dt`, at least 0.05 s).
    pub sample_interval: f64,
}

/// Checks the mission's times and refuses a horizon (`max_time`, or the sum
/// of the plan's timers if shorter) that needs more than [`MAX_STEPS`]
/// integration steps.
pub(super) fn horizon(errs: &mut Errors, doc: &MissionDoc, planned: &Planned) -> Horizon {
    errs.range("tau", doc.tau, 0.0, MAX_TIMER, false);
    errs.range("dt", doc.dt, MIN_DT, MAX_DT, false);
    errs.range("max_time", doc.max_time, 0.0, MAX_TIME, true);
    if let Some(s) = doc.sample_interval {
        errs.range("sample_interval", s, 0.0, MAX_TIMER, true);
    }
    let start_time = doc.start_time.unwrap_or(0.0);
    errs.range("start_time", start_time, -MAX_TIMER, MAX_TIMER, false);
    let plan_horizon: f64 = if planned.planner.is_some() {
        f64::INFINITY
    } else {
        planned.plan.iter().map(|p| p.timer).sum()
    };
    let horizon = doc.max_time.min(plan_horizon);
    if doc.dt > 0.0 && horizon.is_finite() && horizon / doc.dt > MAX_STEPS as f64 {
        errs.push(
            "dt",
            format!(
                "this mission may need {:.0} integration steps (horizon {horizon} s / dt {}), more than the cap of {MAX_STEPS}: raise dt or lower max_time",
                horizon / doc.dt,
                doc.dt
            ),
        );
    }
    Horizon {
        start_time,
        sample_interval: doc.sample_interval.unwrap_or((10.0 * doc.dt).max(0.05)),
    }
}
