//! Tracing boundaries at the global level (§6.5.2): a tracing episode at a hit
//! point (both directions, f_s ← α f_s), one direction's trace with its leave,
//! f ≥ f_s and closed-loop tests, and retracing by reversal (Remark 6.5.2).

use super::alphabet::{predict, reversal, theta, turn_move, Step};
use super::local::{Field, Scan};
use super::trace::{self, Side};
use super::*;
use crate::angle::wrap;
use crate::geometry::Point;
use crate::ksm::Ksm;
use mdle_wire::planner::{PartialPlanInfo, PlanMode};

impl Planner<'_> {
    pub(super) fn trace_episode(&mut self, sim: &mut Ksm, scan: &Scan) -> Episode {
        let x_init = scan.at();
        let d_hit = (self.goal - x_init).norm();
        let reach = self.prm.trace_offset();
        let mut first = trace::first_side(scan, self.goal, self.gap());
        if let Some(h) = self
            .hits
            .iter_mut()
            .find(|h| (h.at - x_init).norm() < reach)
        {
            h.visits += 1;
            if h.visits > MAX_HIT_VISITS {
                return Episode::GaveUp(format!(
                    "cycle: boundary tracing began near ({:.2}, {:.2}) {} times without getting closer to the goal",
                    h.at.x, h.at.y, h.visits
                ));
            }
            h.first = h.first.other();
            first = h.first;
        } else {
            self.hits.push(Hit {
                at: x_init,
                first,
                visits: 1,
            });
        }
        let mut f_s = self.prm.trace_distance;
        for _ in 0..MAX_TRACE_GROWTHS {
            for side in [first, first.other()] {
                let from = self.plans.len();
                let start_pose = sim.pose();
                match self.trace_direction(sim, side, (x_init, d_hit, f_s), None) {
                    TraceEnd::Leave => return Episode::Left,
                    TraceEnd::Over => return Episode::Over,
                    TraceEnd::Cap => return Episode::GaveUp(self.cap_message()),
                    TraceEnd::Loop => {
                        // Bug1's rule: go round again to the point nearest the goal and leave there.
                        let best = self.loop_best.1;
                        match self.trace_direction(sim, side, (x_init, d_hit, f_s), Some(best)) {
                            TraceEnd::Leave => return Episode::Left,
                            TraceEnd::Over => return Episode::Over,
                            TraceEnd::Cap => return Episode::GaveUp(self.cap_message()),
                            _ => {}
                        }
                        return Episode::GaveUp(format!(
                            "goal unreachable: the boundary traced from ({:.2}, {:.2}) closes on itself without a point from which the goal is clear",
                            x_init.x, x_init.y
                        ));
                    }
                    TraceEnd::Exceeded | TraceEnd::Blocked => {
                        if !self.retrace(sim, from, start_pose) {
                            return if sim.is_over() {
                                Episode::Over
                            } else {
                                Episode::GaveUp(self.gave_up.clone().unwrap_or_else(|| {
                                    if self.cap_reached() {
                                        self.cap_message()
                                    } else {
                                        "retracing failed".to_string()
                                    }
                                }))
                            };
                        }
                    }
                }
            }
            f_s *= self.prm.trace_growth;
        }
        Episode::GaveUp(format!(
            "no path found: boundary tracing from ({:.2}, {:.2}) failed in both directions up to f_s = {:.1}",
            x_init.x,
            x_init.y,
            f_s / self.prm.trace_growth
        ))
    }

    pub(super) fn cap_message(&self) -> String {
        format!(
            "the bound of {} partial plans was reached before the goal",
            self.prm.max_partial_plans
        )
    }

    /// Traces the boundary on `side` until a leave point, f ≥ f_s, a block, a
    /// closed loop or the end of the mission.
    ///
    /// With `to_best = Some(n)` (after a closed loop) it retraces the same
    /// boundary for `n` steps, to the point of the loop nearest the goal, and
    /// leaves there if the goal direction is clear for `d_w + 1`; otherwise
    /// the loop stands (the goal is enclosed).
    pub(super) fn trace_direction(
        &mut self,
        sim: &mut Ksm,
        side: Side,
        (x_init, d_hit, f_s): (Point, f64, f64),
        to_best: Option<usize>,
    ) -> TraceEnd {
        let d_w = self.prm.trace_offset();
        let step = d_w.min(self.ring.max_range / 3.0);
        let max_steps = match to_best {
            Some(n) => n + 1,
            None => (8.0 * f_s / step).ceil() as usize + 16,
        };
        let mut went_far = false;
        self.loop_best = (f64::INFINITY, 0);
        for i in 0..max_steps {
            if sim.is_over() {
                return TraceEnd::Over;
            }
            if self.cap_reached() {
                return TraceEnd::Cap;
            }
            let scan = self.scan(sim);
            let x = scan.at();
            let to_goal = self.goal - x;
            let dg = to_goal.norm();
            let gb = to_goal.y.atan2(to_goal.x);
            let clear = scan.clear_along(gb, 1.01 * scan.spacing());
            if dg < self.loop_best.0 {
                self.loop_best = (dg, i);
            }
            let (leave_reach, may_leave) = match to_best {
                None => (
                    dg.min(2.0 * d_w + self.prm.critical_radius),
                    i > 0 && dg < d_hit - 0.25,
                ),
                Some(n) => (dg.min(d_w + 1.0), i == n),
            };
            let len = dg
                .min(clear - self.prm.clearance())
                .min(leave_reach)
                .max(0.0);
            let leave_to = x + len * to_goal / dg.max(1e-12);
            let corridor = || {
                let pts: Vec<Point> = scan
                    .hits()
                    .map(|h| h.1)
                    .chain(self.map_near(x, len + self.prm.clearance()))
                    .collect();
                let edges = scan.edges(self.gap());
                trace::path_clear(x, leave_to, &pts, &edges, self.prm.clearance() + 0.05)
            };
            if may_leave && clear >= leave_reach && corridor() {
                // The leave step: straight toward the goal, off the boundary.
                let to = leave_to;
                let field = Field::at(&scan, self.goal, self.charges());
                let (v, w) = self.speeds(&field);
                let steps = turn_move(scan.pose, (to.x, to.y), v, w);
                let planned = theta(&steps, self.prm.tau);
                let info = PartialPlanInfo {
                    control_point: Some([to.x, to.y]),
                    side: Some(side.name().into()),
                    f: Some((x - x_init).norm()),
                    f_s: Some(f_s),
                    speed: Some(v),
                    turn_rate: Some(w),
                    planned_theta: Some(planned),
                    candidates: vec![turn_move_candidate(planned)],
                    chosen: Some("leave".into()),
                    ..Default::default()
                };
                if !steps.is_empty() {
                    match self.exec(sim, &steps, PlanMode::Trace, info) {
                        None => return TraceEnd::Over,
                        Some(e) if e.mission_over => return TraceEnd::Over,
                        Some(_) => {}
                    }
                }
                return TraceEnd::Leave;
            }
            if to_best.is_some_and(|n| i >= n) {
                return TraceEnd::Loop;
            }
            let f = (x - x_init).norm();
            if f > 2.0 * step {
                went_far = true;
            }
            if to_best.is_none() {
                if f >= f_s {
                    return TraceEnd::Exceeded;
                }
                if went_far && f < 0.75 * step {
                    return TraceEnd::Loop;
                }
            }
            let extra = self.map_near(x, d_w + step + self.prm.clearance());
            let Some(t) = trace::next_point(&scan, side, d_w, step, self.prm.clearance(), &extra)
            else {
                return TraceEnd::Blocked;
            };
            let field = Field::at(&scan, self.goal, self.charges());
            let (v, w) = self.speeds(&field);
            let steps = turn_move(scan.pose, (t.x, t.y), v, w);
            if steps.is_empty() {
                return TraceEnd::Blocked;
            }
            let disk = self.disk(&scan);
            let planned = theta(&steps, self.prm.tau);
            let info = PartialPlanInfo {
                disk: Some(disk.to_array()),
                control_point: Some([t.x, t.y]),
                side: Some(side.name().into()),
                f: Some(f),
                f_s: Some(f_s),
                speed: Some(v),
                turn_rate: Some(w),
                planned_theta: Some(planned),
                candidates: vec![turn_move_candidate(planned)],
                chosen: Some("turn_move".into()),
                ..Default::default()
            };
            self.disks.push(disk);
            self.centres.push([x.x, x.y]);
            match self.exec(sim, &steps, PlanMode::Trace, info) {
                None => return TraceEnd::Over,
                Some(e) if e.mission_over => return TraceEnd::Over,
                Some(_) => {}
            }
        }
        TraceEnd::Exceeded
    }

    /// Remark 6.5.2: runs the reversals of partial plans `from..` (latest
    /// first), which brings the robot back to `start`; a last exact
    /// turn-move-turn corrects any residual left by an interrupt.
    pub(super) fn retrace(&mut self, sim: &mut Ksm, from: usize, start: (f64, f64, f64)) -> bool {
        let to = self.plans.len();
        for p in (from..to).rev() {
            if sim.is_over() || self.cap_reached() {
                return false;
            }
            let Some(steps) = reversal(sim, p) else {
                self.gave_up = Some(format!(
                    "partial plan {p} has no reversal in the PNMR alphabet"
                ));
                return false;
            };
            if steps.is_empty() {
                continue;
            }
            let planned = theta(&steps, self.prm.tau);
            let info = PartialPlanInfo {
                retraces: Some(p),
                planned_theta: Some(planned),
                ..Default::default()
            };
            match self.exec(sim, &steps, PlanMode::Retrace, info) {
                None => return false,
                Some(e) if e.mission_over => return false,
                Some(_) => {}
            }
        }
        let (x, y, th) = sim.pose();
        let err = (x - start.0).hypot(y - start.1);
        self.retrace_error = self.retrace_error.max(err + wrap(th - start.2).abs());
        if err > 1e-6 {
            let w = self.prm.v_max;
            let mut steps = turn_move((x, y, th), (start.0, start.1), 0.5 * self.prm.v_max, w);
            let end = predict((x, y, th), &steps);
            let last = wrap(start.2 - end.2);
            if last.abs() > 1e-9 {
                steps.push(Step::turn(last, w));
            }
            let info = PartialPlanInfo {
                corrects_retrace_by: Some(err),
                ..Default::default()
            };
            match self.exec(sim, &steps, PlanMode::Retrace, info) {
                None => return false,
                Some(e) if e.mission_over => return false,
                Some(_) => {}
            }
        }
        !sim.is_over()
    }
}
