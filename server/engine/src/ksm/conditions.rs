//! The conditions an atom runs under (eq. 2, Fig. 6.5), in one table ordered
//! by precedence: the mission's own stops first, then level 2, level 1 and
//! level 0; at one level an interrupt before a timer. The first failing row
//! of the table is the stop. Rows marked `located` can change inside a step
//! (they read the state): their instant is located by bisection. The others
//! change only at instants the integrator lands on exactly (timers, the CIV
//! schedule, caps).

use super::{Cause, Frames, Ksm, Level, Stop};
use crate::geometry::Point;
use crate::language::Goal;

/// One condition of the table.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Row {
    /// A mission-level stop already decided (cancel, caps, Zeno, errors).
    Pending,
    /// The robot's disk touched an obstacle.
    Collision,
    /// The mission goal entered (unless the partial plan's own goal was too:
    /// that is the partial plan's success, and the mission ends right after).
    MissionGoal,
    /// Mission time reached `max_time`.
    MaxTime,
    /// Level 2: the partial plan's goal entered.
    PlanGoal,
    /// Level 2: ξ^p fell.
    PlanXi,
    /// Level 2: T^p expired.
    PlanTimer,
    /// Level 1: the control interrupt vector inhibits the behavior.
    Inhibited,
    /// Level 1: ξ^b fell.
    BehaviorXi,
    /// Level 1: T^b expired.
    BehaviorTimer,
    /// Level 0: ξ^a fell.
    AtomXi,
    /// Level 0: βT^a expired.
    AtomTimer,
}

/// The table, in precedence order, with whether each row is located.
const TABLE: [(Row, bool); 12] = [
    (Row::Pending, false),
    (Row::Collision, true),
    (Row::MissionGoal, true),
    (Row::MaxTime, false),
    (Row::PlanGoal, true),
    (Row::PlanXi, true),
    (Row::PlanTimer, false),
    (Row::Inhibited, false),
    (Row::BehaviorXi, true),
    (Row::BehaviorTimer, false),
    (Row::AtomXi, true),
    (Row::AtomTimer, false),
];

/// The rows of [`TABLE`] with the given `located` flag, in table order
/// (computed at compile time, so the hot loop walks a short array).
const fn select<const N: usize>(located: bool) -> [Row; N] {
    let mut out = [Row::Pending; N];
    let (mut i, mut n) = (0, 0);
    while i < TABLE.len() {
        if TABLE[i].1 == located {
            out[n] = TABLE[i].0;
            n += 1;
        }
        i += 1;
    }
    assert!(n == N, "the row count of a selection");
    out
}

const ALL: [Row; 12] = {
    let mut out = [Row::Pending; 12];
    let mut i = 0;
    while i < TABLE.len() {
        out[i] = TABLE[i].0;
        i += 1;
    }
    out
};
const LOCATED: [Row; 6] = select(true);
const LANDED: [Row; 6] = select(false);

/// Which rows to consult.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(super) enum Rows {
    /// All of them: the stop, if any.
    All,
    /// Only those that can change inside a step (to locate an instant).
    Located,
    /// Only those that change at landed instants.
    Landed,
}

impl Ksm<'_> {
    /// The first failing condition of `rows`, by precedence. `chord_from` is
    /// the start of the step's chord, for collisions and goals crossed inside it.
    #[inline(always)]
    pub(super) fn first_failing(
        &self,
        f: &Frames,
        chord_from: Option<Point>,
        rows: Rows,
    ) -> Option<Stop> {
        let rows: &[Row] = match rows {
            Rows::All => &ALL,
            Rows::Located => &LOCATED,
            Rows::Landed => &LANDED,
        };
        for &row in rows {
            if self.fails(row, f, chord_from) {
                return Some(self.stop_of(row));
            }
        }
        None
    }

    #[inline(always)]
    fn fails(&self, row: Row, f: &Frames, chord_from: Option<Point>) -> bool {
        let env = &self.env;
        let pp_goal = || {
            f.pp.as_ref()
                .and_then(|pp| pp.goal)
                .is_some_and(|g| self.in_goal(&g, chord_from))
        };
        match row {
            Row::Pending => self.pending.is_some(),
            Row::Collision => self.collided(chord_from),
            Row::MissionGoal => {
                self.m.goal.is_some_and(|g| self.in_goal(&g, chord_from)) && !pp_goal()
            }
            Row::MaxTime => self.time >= self.end_time,
            Row::PlanGoal => pp_goal(),
            Row::PlanXi => f.pp.as_ref().is_some_and(|pp| !pp.xi.holds(env)),
            Row::PlanTimer => f.pp.as_ref().is_some_and(|pp| self.time >= pp.deadline),
            Row::Inhibited => {
                f.b.as_ref()
                    .is_some_and(|b| b.civ.is_some_and(|i| !self.civ.value(i)))
            }
            Row::BehaviorXi => {
                f.b.as_ref()
                    .is_some_and(|b| b.xi.is_some_and(|xi| !xi.holds(env)))
            }
            Row::BehaviorTimer => f.b.as_ref().is_some_and(|b| self.time >= b.deadline),
            Row::AtomXi => f.a.as_ref().is_some_and(|a| !a.sa.atom.xi.holds(env)),
            Row::AtomTimer => f.a.as_ref().is_some_and(|a| self.time >= a.deadline),
        }
    }

    fn stop_of(&self, row: Row) -> Stop {
        let (level, cause) = match row {
            Row::Pending => return self.pending.clone().expect("a pending stop"),
            Row::Collision => (Level::Mission, Cause::Collision),
            Row::MissionGoal => (Level::Mission, Cause::Goal),
            Row::MaxTime => (Level::Mission, Cause::MaxTime),
            Row::PlanGoal => (Level::PartialPlan, Cause::Goal),
            Row::PlanXi => (Level::PartialPlan, Cause::Interrupt),
            Row::PlanTimer => (Level::PartialPlan, Cause::Timer),
            Row::Inhibited => (Level::Behavior, Cause::Inhibited),
            Row::BehaviorXi => (Level::Behavior, Cause::Interrupt),
            Row::BehaviorTimer => (Level::Behavior, Cause::Timer),
            Row::AtomXi => (Level::Atom, Cause::Interrupt),
            Row::AtomTimer => (Level::Atom, Cause::Timer),
        };
        Stop { level, cause }
    }

    /// Whether the robot's disk overlaps an obstacle at the current state, or
    /// did along the step's chord from `chord_from`.
    pub(super) fn collided(&self, chord_from: Option<Point>) -> bool {
        let m = self.m;
        if m.world.shapes().is_empty() {
            return false;
        }
        let (x, y, _) = m.model.pose_of(&self.env);
        let c = Point::new(x, y);
        if m.world.disk_collides(c, m.radius) {
            return true;
        }
        let Some(a) = chord_from else { return false };
        // The centre's chord crossing a boundary (a point robot, or a step
        // longer than the disk).
        let len = (c - a).norm();
        if len > 0.0 && m.world.segment_first_contact(a, c).is_some() {
            return true;
        }
        // The disk swept along the chord, sampled at a quarter of its radius
        // (an overlap shallower than 1% of the radius can slip between samples).
        if m.radius > 0.0 && len > 0.25 * m.radius {
            let n = ((len / (0.25 * m.radius)).ceil() as usize).min(10_000);
            for k in 1..n {
                let p = a + (c - a) * (k as f64 / n as f64);
                if m.world.disk_collides(p, m.radius) {
                    return true;
                }
            }
        }
        false
    }

    /// Whether the goal disk was entered at the current state or crossed by
    /// the chord from `chord_from` (so a small goal is not stepped over).
    pub(super) fn in_goal(&self, g: &Goal, chord_from: Option<Point>) -> bool {
        let (x, y, _) = self.m.model.pose_of(&self.env);
        if g.contains(x, y) {
            return true;
        }
        let Some(a) = chord_from else { return false };
        let (c, o) = (Point::new(x, y), Point::new(g.x, g.y));
        let d = c - a;
        let l2 = d.norm_squared();
        if l2 == 0.0 {
            return false;
        }
        let s = ((o - a).dot(&d) / l2).clamp(0.0, 1.0);
        (a + d * s - o).norm() <= g.radius
    }
}
