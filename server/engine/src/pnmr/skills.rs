//! Skills (docs/bank.md, "Skills"; docs/planners.md, "Skills"): the local
//! situations a mission resolved, found in its partial plans for the bank
//! rule, their readable names, and their use by later missions.
//!
//! A **skill span** is a run of at least two consecutive partial plans from
//! where the robot stopped getting nearer the goal (the start of a partial
//! plan at its least goal distance so far: a hit point, the bottom of a
//! pocket) to the first partial plan that ends [`LEAVE`] nearer the goal than
//! that (a leave point), along which the robot travelled at least
//! [`DETOUR`] more than the progress it made: a detour round what blocked
//! it. Its situation is what the ring read where it began.
//!
//! With `use_bank`, where the planner would begin a trace (the disk below the
//! critical radius) or, with the map guide, where a boundary lies between the
//! robot and the goal within half the rays' reach, it asks its skills for
//! those whose situation is within [`SKILL_MATCH`] of the one it reads and
//! whose effect, applied at its pose, ends [`TOWARD`] nearer the goal, and
//! runs the nearest (ties: the larger measured gain), guarded by ξ_nc; a
//! skill whose mean measured gain is negative is not used. Cut short, the
//! reactive planner goes on from where it stopped.

use super::local::Scan;
use super::*;
use crate::document::SkillEntry;
use mdle_wire::doc::Effect;
use mdle_wire::planner::SkillSpan;
use mdle_wire::skill::{distance, layout_key, Situation};

/// Goal distance a span must gain back below where it began, m.
pub const LEAVE: f64 = 0.5;
/// Least excess of the path travelled over the progress made for a span to
/// be a detour, m.
pub const DETOUR: f64 = 1.5;
/// Most partial plans one span holds.
pub const MAX_SPAN: usize = 200;
/// Largest situation distance at which a skill is used.
pub const SKILL_MATCH: f64 = 0.12;
/// A skill is used only when its effect ends at least this much nearer the
/// goal than the robot is, m.
pub const TOWARD: f64 = 1.0;
/// Most skills tried in one mission.
pub const MAX_SKILL_TRIES: usize = 8;

impl Planner<'_> {
    /// The situation at `pose` with ring readings `d`.
    pub(super) fn situation_at(&self, pose: (f64, f64, f64), d: &[f64]) -> Situation {
        let to = self.goal - Point::new(pose.0, pose.1);
        Situation {
            layout: layout_key(self.ring.count, self.ring.max_range),
            readings: d.to_vec(),
            goal_bearing: wrap(to.y.atan2(to.x) - pose.2),
            goal_distance: to.norm(),
        }
    }

    /// Whether a boundary the rays see lies between the robot and the goal,
    /// within half their reach (the map guide's pocket or wall ahead).
    fn blocked_toward_goal(&self, scan: &Scan) -> bool {
        let x = scan.at();
        let dg = (self.goal - x).norm();
        let gb = (self.goal.y - x.y).atan2(self.goal.x - x.x);
        let near = dg.min(0.5 * self.ring.max_range);
        (0..self.ring.count).any(|k| {
            crate::angle::wrap(scan.angle[k] - gb).abs() <= std::f64::consts::FRAC_PI_6
                && scan.d[k] < near
        })
    }

    /// Where the planner would begin a trace or enter a pocket: tries the
    /// skill that fits the situation of `scan` best. True when one ran.
    pub(super) fn try_skill(&mut self, sim: &mut dyn Driven, scan: &Scan, tracing: bool) -> bool {
        if !self.prm.use_bank || self.skills.is_empty() || self.skill_tries >= MAX_SKILL_TRIES {
            return false;
        }
        if !tracing && !self.blocked_toward_goal(scan) {
            return false;
        }
        let x = scan.at();
        if self.skill_at.iter().any(|p| (*p - x).norm() < 2.0) {
            return false;
        }
        let here = self.situation_at(scan.pose, &scan.d);
        let dg = (self.goal - x).norm();
        let (s, c) = scan.pose.2.sin_cos();
        let best = self
            .skills
            .iter()
            .enumerate()
            .filter(|(i, _)| !self.skill_tried.contains(i))
            // One that lost Θ on average where it was used is not used again.
            .filter(|(_, e)| e.gain.is_none_or(|g| g >= 0.0))
            .filter_map(|(i, e)| {
                let d = distance(&here, &e.situation);
                let (dx, dy) = (e.effect.dx, e.effect.dy);
                let end = x + Point::new(c * dx - s * dy, s * dx + c * dy);
                let toward = (self.goal - end).norm() <= dg - TOWARD;
                (d <= SKILL_MATCH && toward).then_some((i, d, e.gain.unwrap_or(0.0)))
            })
            .min_by(|a, b| a.1.total_cmp(&b.1).then(b.2.total_cmp(&a.2)));
        let Some((i, d, _)) = best else {
            return false;
        };
        self.skill_tried.push(i);
        self.skill_at.push(x);
        self.skill_tries += 1;
        let e: &SkillEntry = &self.skills[i];
        let (id, name, body) = (e.id, e.name.clone(), e.body.clone());
        let Some(doc) = self.entry_doc(sim, id, EntryKind::PartialPlan, body, false) else {
            return false;
        };
        let info = PartialPlanInfo {
            chosen: Some(format!("skill {id} ({name}), situation {d:.3} away")),
            ..Default::default()
        };
        self.bank_used.push(id);
        self.skill_runs.push((self.plans.len(), i));
        let end = self.exec_doc(sim, doc, PlanMode::Bank, info, Some(id));
        end.is_some()
    }

    /// The skill spans of this mission's partial plans, with their situations
    /// (the ring read again at each span's start pose from the world, what
    /// the robot's ring read there) and names.
    pub(super) fn skill_spans(&self, sim: &dyn Driven) -> Vec<SkillSpan> {
        let m = sim.mission();
        let Some(sensor) = m.sensors.iter().find(|s| s.name == self.ring.name) else {
            return Vec::new();
        };
        let goal = self.goal;
        let dist = |p: [f64; 3]| (Point::new(p[0], p[1]) - goal).norm();
        let n = self.infos.len();
        let mut out = Vec::new();
        let mut best = f64::INFINITY;
        let mut a = 0;
        while a < n {
            let da = dist(self.infos[a].start);
            best = best.min(da);
            if da > best + 0.05 {
                a += 1;
                continue;
            }
            let mut travelled = 0.0;
            let mut found = None;
            for j in a..n.min(a + MAX_SPAN) {
                let (s, e) = (self.infos[j].start, self.infos[j].end);
                travelled += (e[0] - s[0]).hypot(e[1] - s[1]);
                if dist(e) < da - LEAVE {
                    found = Some(j);
                    break;
                }
            }
            match found {
                Some(b) if b > a && travelled >= da - dist(self.infos[b].end) + DETOUR => {
                    let s = self.infos[a].start;
                    let mut v = vec![0.0; sensor.value_count()];
                    sensor.read(&m.world, s[0], s[1], s[2], &mut v);
                    let situation = self.situation_at((s[0], s[1], s[2]), &v[1..]);
                    let e = self.infos[b].end;
                    let (sn, cs) = s[2].sin_cos();
                    let (ddx, ddy) = (e[0] - s[0], e[1] - s[1]);
                    let effect = Effect {
                        dx: cs * ddx + sn * ddy,
                        dy: -sn * ddx + cs * ddy,
                        dtheta: wrap(e[2] - s[2]),
                    };
                    out.push(SkillSpan {
                        partial_plans: [a, b],
                        name: skill_name(&effect, &situation),
                        situation,
                    });
                    best = best.min(dist(e));
                    a = b + 1;
                }
                _ => a += 1,
            }
        }
        out
    }

    /// The measured gain of each skill this mission ran: what the planner's
    /// own way took for the same displacement where the skill was learned
    /// (its Θ), in proportion to the progress toward the goal made here
    /// against the progress made there, minus the Θ the skill took here. A
    /// skill run to its end in a situation like its own gains about 0 over
    /// its source; one cut short after little progress loses what it took.
    pub(super) fn skill_gains(&mut self) {
        let goal = self.goal;
        let dist = |p: [f64; 3]| (Point::new(p[0], p[1]) - goal).norm();
        let tau = self.prm.tau;
        for &(p, k) in &self.skill_runs {
            let (Some(i), Some(e)) = (self.infos.get_mut(p), self.skills.get(k)) else {
                continue;
            };
            let s = &e.situation;
            let g = Point::new(s.goal_bearing.cos(), s.goal_bearing.sin()) * s.goal_distance;
            let learned = s.goal_distance - (g - Point::new(e.effect.dx, e.effect.dy)).norm();
            let made = dist(i.start) - dist(i.end);
            let own = if learned > 1e-9 {
                e.performance.theta * (made / learned).max(0.0)
            } else {
                0.0
            };
            let theta = (i.time[1] - i.time[0]) + tau * i.length as f64;
            i.gain = Some(own - theta);
        }
    }
}

/// The side an effect turns to: `left` for a displacement to the left of
/// the start heading (dy ≥ 0), `right` otherwise.
fn side(effect: &Effect) -> &'static str {
    if effect.dy >= 0.0 {
        "left"
    } else {
        "right"
    }
}

/// Least reading of the rays whose angle from the heading lies in [lo, hi]
/// (degrees; the bounds left out when `open`), the range when none does.
/// Angles are compared to a millionth of a degree, so that a ray at 45° is
/// at 45° whatever the rounding of 2πk/n.
fn sector_min(s: &Situation, lo: f64, hi: f64, open: bool) -> f64 {
    let n = s.readings.len().max(1);
    let range = mdle_wire::skill::parse_layout(&s.layout).map_or(f64::INFINITY, |l| l.1);
    s.readings
        .iter()
        .enumerate()
        .filter(|(k, _)| {
            let a = wrap(std::f64::consts::TAU * *k as f64 / n as f64).to_degrees();
            let a = (a * 1e6).round() / 1e6;
            if open {
                a > lo && a < hi
            } else {
                a >= lo && a <= hi
            }
        })
        .map(|(_, d)| *d)
        .fold(range, f64::min)
}

/// The width of the gap the effect's direction passes through at the start,
/// if there is one: the rays within 60° of that direction on each side
/// reading less than half the range, the ray along it reading more; the
/// width is the distance between the nearest hit on each side.
fn gap_width(effect: &Effect, s: &Situation) -> Option<f64> {
    let (_, range) = mdle_wire::skill::parse_layout(&s.layout)?;
    let n = s.readings.len();
    let dir = effect.dy.atan2(effect.dx);
    let hit = |k: usize| {
        let a = std::f64::consts::TAU * k as f64 / n as f64;
        Point::new(s.readings[k] * a.cos(), s.readings[k] * a.sin())
    };
    let rel = |k: usize| wrap(std::f64::consts::TAU * k as f64 / n as f64 - dir);
    let along = (0..n).min_by(|a, b| rel(*a).abs().total_cmp(&rel(*b).abs()))?;
    if s.readings[along] < 0.5 * range {
        return None;
    }
    let pick = |left: bool| {
        (0..n)
            .filter(|k| {
                let r = rel(*k);
                (if left { r > 0.0 } else { r < 0.0 }) && r.abs() <= std::f64::consts::FRAC_PI_3
            })
            .filter(|k| s.readings[*k] < 0.5 * range)
            .min_by(|a, b| rel(*a).abs().total_cmp(&rel(*b).abs()))
    };
    let (l, r) = (pick(true)?, pick(false)?);
    Some((hit(l) - hit(r)).norm())
}

/// A skill's readable name from its effect and situation:
/// `escape-pocket-<side>` when the ring read boundaries ahead (within half
/// its range, strictly within ±45°) and on both sides (within three
/// quarters, 45°-135°),
/// `pass-gap-<w>m` when it heads through a gap of width w (one decimal),
/// `follow-wall-<side>-<d>m` when a boundary was ahead (d the net
/// displacement, whole metres), `detour-<side>-<d>m` otherwise. The side is
/// where the skill took the robot (left of its start heading or right).
pub fn skill_name(effect: &Effect, s: &Situation) -> String {
    let range = mdle_wire::skill::parse_layout(&s.layout).map_or(f64::INFINITY, |l| l.1);
    let front = sector_min(s, -45.0, 45.0, true);
    let left = sector_min(s, 45.0, 135.0, false);
    let right = sector_min(s, -135.0, -45.0, false);
    let d = effect.dx.hypot(effect.dy).round();
    let side = side(effect);
    if front < 0.5 * range && left < 0.75 * range && right < 0.75 * range {
        return format!("escape-pocket-{side}");
    }
    if let Some(w) = gap_width(effect, s) {
        return format!("pass-gap-{w:.1}m");
    }
    if front < 0.5 * range {
        return format!("follow-wall-{side}-{d}m");
    }
    format!("detour-{side}-{d}m")
}

/// A single step's readable name from its effect: `turn-<deg>-<side>` for a
/// turn in place (moving less than 0.1, degrees rounded to 5),
/// `move-<d>m` for a straight move (turning less than 0.05 rad, d to one
/// decimal), `turn-<deg>-<side>-move-<d>m` otherwise.
pub fn step_name(effect: &Effect) -> String {
    let d = effect.dx.hypot(effect.dy);
    let deg = (effect.dtheta.abs().to_degrees() / 5.0).round() * 5.0;
    let side = if effect.dtheta >= 0.0 {
        "left"
    } else {
        "right"
    };
    if d < 0.1 {
        format!("turn-{deg}-{side}")
    } else if effect.dtheta.abs() < 0.05 {
        format!("move-{d:.1}m")
    } else {
        format!("turn-{deg}-{side}-move-{d:.1}m")
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sit(readings: Vec<f64>, bearing: f64) -> Situation {
        Situation {
            layout: layout_key(readings.len(), 6.0),
            readings,
            goal_bearing: bearing,
            goal_distance: 10.0,
        }
    }

    fn fx(dx: f64, dy: f64, dtheta: f64) -> Effect {
        Effect { dx, dy, dtheta }
    }

    /// Rays 0..8 (45° apart): ahead (0), left (1-3), behind (4), right (5-7).
    #[test]
    fn names_follow_the_situation_and_the_effect() {
        // Walls ahead and on both sides: a pocket; the skill went right.
        let pocket = sit(vec![2.0, 2.5, 3.0, 3.0, 6.0, 3.0, 3.0, 2.5], 0.0);
        assert_eq!(
            skill_name(&fx(3.0, -6.0, 0.5), &pocket),
            "escape-pocket-right"
        );
        // A wall ahead only: following it to the left for 6 m.
        let wall = sit(vec![2.0, 6.0, 6.0, 6.0, 6.0, 6.0, 6.0, 6.0], 0.0);
        assert_eq!(skill_name(&fx(5.2, 3.0, 0.0), &wall), "follow-wall-left-6m");
        // Open ahead between two close posts at ±45°, 2 m out: the gap is
        // the chord between (√2, √2) and (√2, −√2), 2√2 ≈ 2.8.
        let gap = sit(vec![6.0, 2.0, 6.0, 6.0, 6.0, 6.0, 6.0, 2.0], 0.0);
        assert_eq!(skill_name(&fx(4.0, 0.0, 0.0), &gap), "pass-gap-2.8m");
        let open = sit(vec![6.0; 8], 0.0);
        assert_eq!(skill_name(&fx(3.0, -4.0, 0.0), &open), "detour-right-5m");
        assert_eq!(
            step_name(&fx(0.0, 0.0, std::f64::consts::FRAC_PI_2)),
            "turn-90-left"
        );
        assert_eq!(step_name(&fx(2.5, 0.0, 0.0)), "move-2.5m");
        assert_eq!(step_name(&fx(0.0, 0.01, -0.79)), "turn-45-right");
    }
}
