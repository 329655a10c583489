//! The bank options: the mode and the thresholds of what is worth promoting
//! (docs/bank.md), each finite and non-negative, defaults filled in.

use super::Errors;
use mdle_wire::doc::{BankMode, MissionDoc};
use mdle_wire::limits::{
    DEFAULT_GROUP_DISPLACEMENT, DEFAULT_GROUP_TURN, DEFAULT_MIN_DISPLACEMENT, DEFAULT_MIN_TURN,
    MAX_ABS_NUMBER, MAX_SKILL_LIBRARY, MAX_TIMER,
};
use std::f64::consts::PI;

/// The bank options of a mission with every default filled in.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BankRule {
    /// `append` or `off`.
    pub mode: BankMode,
    /// Least executed duration of a promoted node, s.
    pub min_duration: f64,
    /// Least displacement (net or along the path, or of another state variable).
    pub min_displacement: f64,
    /// Least heading change, rad.
    pub min_turn: f64,
    /// Near-duplicate tolerance on `(dx, dy)`.
    pub group_displacement: f64,
    /// Near-duplicate tolerance on `dtheta`, rad.
    pub group_turn: f64,
    /// The mission's bound on the skill library, if it set one.
    pub library: Option<u32>,
    /// Promote a planner mission's single steps besides its skills.
    pub steps: bool,
}

impl BankRule {
    /// The defaults for a mission integrated with step `dt`: a node must last
    /// at least one step (what is shorter was cut between two steps by a
    /// located interrupt), move a hundredth of a unit or turn 0.01 rad.
    pub fn defaults(mode: BankMode, dt: f64) -> BankRule {
        BankRule {
            mode,
            min_duration: dt,
            min_displacement: DEFAULT_MIN_DISPLACEMENT,
            min_turn: DEFAULT_MIN_TURN,
            group_displacement: DEFAULT_GROUP_DISPLACEMENT,
            group_turn: DEFAULT_GROUP_TURN,
            library: None,
            steps: true,
        }
    }
}

/// Checks `bank` and fills in its defaults.
pub(super) fn bank(errs: &mut Errors, doc: &MissionDoc) -> BankRule {
    let o = &doc.bank;
    let mut rule = BankRule::defaults(o.mode, doc.dt);
    let mut take = |name: &str, v: Option<f64>, hi: f64, slot: &mut f64| {
        if let Some(v) = v {
            if errs.range(&format!("bank.{name}"), v, 0.0, hi, false) {
                *slot = v;
            }
        }
    };
    take(
        "min_duration",
        o.min_duration,
        MAX_TIMER,
        &mut rule.min_duration,
    );
    take(
        "min_displacement",
        o.min_displacement,
        MAX_ABS_NUMBER,
        &mut rule.min_displacement,
    );
    take("min_turn", o.min_turn, PI, &mut rule.min_turn);
    take(
        "group_displacement",
        o.group_displacement,
        MAX_ABS_NUMBER,
        &mut rule.group_displacement,
    );
    take("group_turn", o.group_turn, PI, &mut rule.group_turn);
    if let Some(n) = o.library {
        if (1..=MAX_SKILL_LIBRARY).contains(&n) {
            rule.library = Some(n);
        } else {
            errs.push(
                "bank.library",
                format!("must be within [1, {MAX_SKILL_LIBRARY}]"),
            );
        }
    }
    rule.steps = o.steps.unwrap_or(true);
    rule
}
