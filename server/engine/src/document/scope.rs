//! The scope: every identifier an expression (ξ, U or a signal) may read, and
//! its slot in the evaluation vector: the state, `t`, `time`, the sensors'
//! values, the goal's values and the signals, in that order.

use super::{Errors, Layout, MAX_COORD};
use crate::expr::{Expr, Scope};
use crate::language::Goal;
use crate::model::Model;
use crate::sensors::Sensor;
use mdle_wire::doc::{GoalDoc, MissionDoc};

/// The identifiers of a mission and their slots, its signals compiled in
/// evaluation order, and its goal (which defines `goal_x goal_y goal_distance
/// goal_bearing`).
pub(super) struct Scoped {
    /// Every identifier and its slot.
    pub scope: Scope,
    /// Where the state, sensors, goal and signals sit.
    pub layout: Layout,
    /// Signals in evaluation order: (slot, expression).
    pub signals: Vec<(usize, Expr)>,
    /// The mission goal.
    pub goal: Option<Goal>,
}

/// Lays out the evaluation vector: state, `t`, `time`, sensors, goal, signals
/// (each signal may read the names before it).
pub(super) fn scope(
    errs: &mut Errors,
    doc: &MissionDoc,
    model: &Model,
    sensors: &[Sensor],
    foreign: &[String],
) -> Scoped {
    let mut scope = Scope::new();
    for s in &model.state {
        scope.add(s);
    }
    let t = scope.add("t");
    let time = scope.add("time");
    let mut sensor_base = Vec::new();
    for (i, s) in sensors.iter().enumerate() {
        sensor_base.push(scope.len());
        for n in s.value_names() {
            if scope.slot(&n).is_some() {
                errs.push(
                    format!("robot.sensors[{i}].name"),
                    format!("`{n}` is already defined"),
                );
            }
            scope.add(&n);
        }
    }
    let mission_goal = doc.goal.as_ref().and_then(|g| goal(errs, "goal", g));
    let goal_base = mission_goal.map(|_| {
        let b = scope.len();
        for n in ["goal_x", "goal_y", "goal_distance", "goal_bearing"] {
            scope.add(n);
        }
        b
    });
    // Other machines' names (`a.x`, `a.done`), read by this machine (§6.3).
    for n in foreign {
        scope.add(n);
    }
    let mut signals = Vec::new();
    let mut signal_slots = Vec::new();
    if let Some(sig) = &doc.signals {
        for (name, src) in &sig.0 {
            let p = format!("signals.{name}");
            if !check_name(errs, &p, name, "signal") {
                continue;
            }
            if scope.slot(name).is_some() {
                errs.push(
                    &p,
                    format!("signal `{name}` clashes with a state, sensor or earlier name"),
                );
                continue;
            }
            let e = errs.compile(&p, src, &scope);
            let slot = scope.add(name);
            signal_slots.push(slot);
            if let Some(e) = e {
                signals.push((slot, e));
            }
        }
    }
    let layout = Layout {
        n_state: model.dim(),
        t,
        time,
        sensor_base,
        goal: goal_base,
        signal_slots,
        n_slots: scope.len(),
    };
    Scoped {
        scope,
        layout,
        signals,
        goal: mission_goal,
    }
}

/// A goal disk (of the mission or of a partial plan), every number in range.
pub(super) fn goal(errs: &mut Errors, p: &str, g: &GoalDoc) -> Option<Goal> {
    let ok = errs.range(&format!("{p}.x"), g.x, -MAX_COORD, MAX_COORD, false)
        & errs.range(&format!("{p}.y"), g.y, -MAX_COORD, MAX_COORD, false)
        & errs.range(&format!("{p}.radius"), g.radius, 0.0, MAX_COORD, true);
    ok.then_some(Goal {
        x: g.x,
        y: g.y,
        radius: g.radius,
    })
}

/// Names the expression language or the scope defines: no state, input,
/// sensor or signal may take them.
const RESERVED: &[&str] = &[
    "t",
    "time",
    "pi",
    "e",
    "true",
    "false",
    "goal_x",
    "goal_y",
    "goal_distance",
    "goal_bearing",
    "sin",
    "cos",
    "tan",
    "asin",
    "acos",
    "atan",
    "atan2",
    "sqrt",
    "abs",
    "min",
    "max",
    "hypot",
    "exp",
    "ln",
    "floor",
    "ceil",
    "sign",
    "clamp",
    "if",
    "wrap",
];

/// `[A-Za-z_][A-Za-z0-9_]*`.
pub(super) fn is_identifier(s: &str) -> bool {
    let mut c = s.chars();
    matches!(c.next(), Some(ch) if ch.is_ascii_alphabetic() || ch == '_')
        && c.all(|ch| ch.is_ascii_alphanumeric() || ch == '_')
}

/// Whether `name` may name a `what` (state, input, sensor, signal): an
/// identifier and not reserved; if not, says so at `path`.
pub(super) fn check_name(errs: &mut Errors, path: &str, name: &str, what: &str) -> bool {
    if !is_identifier(name) {
        errs.push(
            path,
            format!("{what} `{name}` is not an identifier ([A-Za-z_][A-Za-z0-9_]*)"),
        );
        false
    } else if RESERVED.contains(&name) {
        errs.push(path, format!("{what} `{name}` is a reserved name"));
        false
    } else {
        true
    }
}
