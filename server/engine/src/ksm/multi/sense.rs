//! What a machine of several reads and touches: its sensors see the world
//! and the other machines' disks where they are at that instant; its
//! collisions are with the world and with the other disks; its conditions
//! (eq. 2) are those of one machine, judged on its own evaluation vector.

use super::super::{Cause, Level, Stop};
use super::run::Run;
use crate::geometry::Point;
use crate::language::Goal;
use crate::sensors::{Sensor, SensorKind};

/// A machine's disk at an instant: centre, radius, owner.
#[derive(Clone, Copy, Debug)]
pub(super) struct Disk {
    pub(super) c: Point,
    pub(super) r: f64,
    pub(super) owner: usize,
}

/// Distance along the unit ray (o, d) to the boundary of the circle (c, r),
/// from inside too, if it lies within `max`.
fn ray_circle(o: Point, d: Point, c: Point, r: f64, max: f64) -> Option<f64> {
    let oc = o - c;
    let b = oc.dot(&d);
    let q = oc.norm_squared() - r * r;
    let disc = b * b - q;
    if disc < 0.0 {
        return None;
    }
    let s = disc.sqrt();
    let t = if q > 0.0 { -b - s } else { -b + s };
    (t >= 0.0 && t <= max).then_some(t)
}

/// Lowers a sensor's world reading at (x, y, θ) to the nearest other disk
/// (`own` excluded), as the contract asks: other machines are circular
/// obstacles where they are now.
pub(super) fn with_disks(
    s: &Sensor,
    x: f64,
    y: f64,
    th: f64,
    disks: &[Disk],
    own: usize,
    out: &mut [f64],
) {
    let o = Point::new(x, y);
    let max = s.max_range;
    let near = |dk: &Disk| dk.owner != own && dk.r > 0.0 && (dk.c - o).norm() <= max + dk.r;
    match s.kind {
        SensorKind::Range { angle } => {
            let (sn, cs) = (th + angle).sin_cos();
            let d = Point::new(cs, sn);
            for dk in disks.iter().filter(|d| near(d)) {
                if let (Some(t), Some(slot)) = (ray_circle(o, d, dk.c, dk.r, max), out.first_mut())
                {
                    *slot = slot.min(t);
                }
            }
        }
        SensorKind::Proximity => {
            for dk in disks.iter().filter(|d| near(d)) {
                let v = ((dk.c - o).norm() - dk.r).abs();
                if let Some(slot) = out.first_mut() {
                    *slot = slot.min(v.min(max));
                }
            }
        }
        SensorKind::Ring { count } => {
            let mut any = false;
            for dk in disks.iter().filter(|d| near(d)) {
                any = true;
                for k in 0..count {
                    let a = th + std::f64::consts::TAU * k as f64 / count as f64;
                    let (sn, cs) = a.sin_cos();
                    if let (Some(t), Some(slot)) = (
                        ray_circle(o, Point::new(cs, sn), dk.c, dk.r, max),
                        out.get_mut(k + 1),
                    ) {
                        *slot = slot.min(t);
                    }
                }
            }
            if any && out.len() > count {
                out[0] = out[1..=count].iter().copied().fold(max, f64::min);
            }
        }
    }
}

/// The rows of a machine's own conditions, in precedence order after the
/// mission's (pending, collision): its goal, then levels 2, 1, 0.
#[derive(Clone, Copy, PartialEq, Eq)]
enum Row {
    MachineGoal,
    MaxTime,
    PlanGoal,
    PlanXi,
    PlanTimer,
    Inhibited,
    BehaviorXi,
    BehaviorTimer,
    AtomXi,
    AtomTimer,
}

const ROWS: [(Row, bool); 10] = [
    (Row::MachineGoal, true),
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

/// Which of a machine's rows to judge.
#[derive(Clone, Copy, PartialEq, Eq)]
pub(super) enum Which {
    /// All of them.
    All,
    /// Those that change inside a step (to locate an instant).
    Located,
    /// Those that change at instants the integrator lands on.
    Landed,
}

/// Whether the goal disk was entered at `c` or crossed by the chord from `a`.
fn goal_hit(g: &Goal, c: Point, chord_from: Option<Point>) -> bool {
    if g.contains(c.x, c.y) {
        return true;
    }
    let Some(a) = chord_from else { return false };
    let o = Point::new(g.x, g.y);
    let d = c - a;
    let l2 = d.norm_squared();
    if l2 == 0.0 {
        return false;
    }
    let s = ((o - a).dot(&d) / l2).clamp(0.0, 1.0);
    (a + d * s - o).norm() <= g.radius
}

impl Run<'_> {
    /// The first of its own failing conditions at `time` (after the
    /// mission's rows), `max_time` saying whether the mission's horizon is reached.
    pub(super) fn own_failing(
        &self,
        time: f64,
        max_time: bool,
        chord_from: Option<Point>,
        which: Which,
    ) -> Option<Stop> {
        let env = &self.env;
        let (x, y, _) = self.pose();
        let c = Point::new(x, y);
        let f = &self.f;
        let pp_goal = || {
            f.pp.as_ref()
                .and_then(|pp| pp.goal)
                .is_some_and(|g| goal_hit(&g, c, chord_from))
        };
        for (row, located) in ROWS {
            let judged = match which {
                Which::All => true,
                Which::Located => located,
                Which::Landed => !located,
            };
            if !judged {
                continue;
            }
            let fails = match row {
                Row::MachineGoal => {
                    self.m.goal.is_some_and(|g| goal_hit(&g, c, chord_from)) && !pp_goal()
                }
                Row::MaxTime => max_time,
                Row::PlanGoal => pp_goal(),
                Row::PlanXi => f.pp.as_ref().is_some_and(|pp| !pp.xi.holds(env)),
                Row::PlanTimer => f.pp.as_ref().is_some_and(|pp| time >= pp.deadline),
                Row::Inhibited => {
                    f.b.as_ref()
                        .is_some_and(|b| b.civ.is_some_and(|i| !self.civ.value(i)))
                }
                Row::BehaviorXi => {
                    f.b.as_ref()
                        .is_some_and(|b| b.xi.is_some_and(|xi| !xi.holds(env)))
                }
                Row::BehaviorTimer => f.b.as_ref().is_some_and(|b| time >= b.deadline),
                Row::AtomXi => f.a.as_ref().is_some_and(|a| !a.sa.atom.xi.holds(env)),
                Row::AtomTimer => f.a.as_ref().is_some_and(|a| time >= a.deadline),
            };
            if fails {
                let (level, cause) = match row {
                    Row::MachineGoal => (Level::Mission, Cause::Goal),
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
                return Some(Stop { level, cause });
            }
        }
        None
    }

    /// Whether its disk overlaps the world at the current state, or did
    /// along the chord from `chord_from` (the single machine's rule).
    pub(super) fn hits_world(&self, chord_from: Option<Point>) -> bool {
        let m = self.m;
        if m.world.shapes().is_empty() {
            return false;
        }
        let (x, y, _) = self.pose();
        let c = Point::new(x, y);
        if m.world.disk_collides(c, m.radius) {
            return true;
        }
        let Some(a) = chord_from else { return false };
        let len = (c - a).norm();
        if len > 0.0 && m.world.segment_first_contact(a, c).is_some() {
            return true;
        }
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
}
