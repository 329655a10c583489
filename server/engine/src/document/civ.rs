//! The control interrupt vector's schedule (§6.2): changes that disable or
//! enable a behavior of the plan at given mission times.

use super::plan::Planned;
use super::{CivChange, Errors, MAX_TIMER};
use mdle_wire::doc::MissionDoc;

/// The scheduled CIV changes, sorted by time. Each names a behavior of the
/// plan (any name, when a planner generates the plan while running).
pub(super) fn civ(errs: &mut Errors, doc: &MissionDoc, planned: &Planned) -> Vec<CivChange> {
    let mut civ = Vec::new();
    for (i, c) in doc.civ.iter().enumerate() {
        let Some(at) = c.at else {
            errs.push(format!("civ[{i}].at"), "a scheduled change needs `at`");
            continue;
        };
        errs.range(&format!("civ[{i}].at"), at, -MAX_TIMER, MAX_TIMER, false);
        if planned.planner.is_none()
            && !planned
                .plan
                .iter()
                .any(|p| p.behaviors.iter().any(|b| b.name == c.behavior))
        {
            errs.push(
                format!("civ[{i}].behavior"),
                format!("the plan has no behavior `{}`", c.behavior),
            );
        }
        civ.push(CivChange {
            at,
            behavior: c.behavior.clone(),
            value: c.value,
        });
    }
    civ.sort_by(|a, b| a.at.total_cmp(&b.at));
    civ
}
