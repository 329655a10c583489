//! Tracing boundaries at the global level (§6.5.2): a tracing episode at a hit
//! point (both directions, f_s ← α f_s), one direction's trace with its leave,
//! f ≥ f_s and closed-loop tests, and retracing by reversal (Remark 6.5.2).

use super::alphabet::{predict, reversal, theta, turn_move, Step};
use super::local::{Field, Scan};
use super::trace::{self, Side};
use super::*;
use crate::angle::wrap;
use crate::geometry::Point;
use crate::ksm::Driven;
use mdle_wire::planner::{PartialPlanInfo, PlanMode};

impl Planner<'_> {
    pub(super) fn trace_episode(&mut self, sim: &mut dyn Driven, scan: &Scan) -> Episode {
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
            // Back at a hit point: what the gaps toward the goal (and the
            // steps kept clear of ξ_nc's brake) led to did not get the robot
            // closer; every other visit traces without them.
            self.take_gaps = h.visits % 2 == 1;
        } else {
            self.take_gaps = true;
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
                let trace = (x_init, d_hit, f_s);
                let end = self.trace_direction(sim, side, trace, None);
                if let Some(ep) = self.ended(end) {
                    return ep;
                }
                match end {
                    TraceEnd::Loop => {
                        // Bug1: a closed trace proves the goal unreachable only
                        // when the traced boundary separates robot and goal.
                        if self.loop_separates_goal() && self.offset > self.prm.tight_offset() {
                            if let Some(ep) = self.trace_tight(sim, side, trace) {
                                return ep;
                            }
                        }
                        if self.loop_separates_goal() {
                            return Episode::GaveUp(format!(
                                "goal unreachable: the boundary traced from ({:.2}, {:.2}) closes on itself, also at the tight offset {:.2}, and separates the robot from the goal{}",
                                x_init.x, x_init.y, self.prm.tight_offset(), self.nearest_note()
                            ));
                        }
                        // Otherwise, at the loop's point nearest the goal, the
                        // goal lies off the traced boundary: go round again to
                        // it and leave there (what blocks the way next is
                        // another boundary, a new hit point). With no room
                        // toward the goal there, the reactive planner starts
                        // a new episode from this nearer point.
                        let best = self.loop_best.1;
                        if let Some(ep) = self.leave_at(sim, side, trace, best) {
                            return ep;
                        }
                    }
                    TraceEnd::Circled(best) => {
                        // Bug1 on the circled boundary: go round it to its
                        // point nearest the goal and leave there; when there
                        // is no room, or it is no nearer than X_init, this
                        // direction went wrong: retrace, as for f ≥ f_s.
                        if let Some(ep) = self.leave_at(sim, side, trace, best) {
                            return ep;
                        }
                        if let Some(ep) = self.retrace_or_end(sim, from, start_pose) {
                            return ep;
                        }
                    }
                    _ => {
                        if let Some(ep) = self.retrace_or_end(sim, from, start_pose) {
                            return ep;
                        }
                    }
                }
            }
            f_s *= self.prm.trace_growth;
        }
        Episode::GaveUp(format!(
            "no path found: boundary tracing from ({:.2}, {:.2}) failed in both directions up to f_s = {:.1}{}",
            x_init.x,
            x_init.y,
            f_s / self.prm.trace_growth,
            self.nearest_note()
        ))
    }

    /// The episode's end when a trace direction ended it: a leave, the end
    /// of the mission, the bound of partial plans.
    fn ended(&self, end: TraceEnd) -> Option<Episode> {
        match end {
            TraceEnd::Leave => Some(Episode::Left),
            TraceEnd::Over => Some(Episode::Over),
            TraceEnd::Cap => Some(Episode::GaveUp(self.cap_message())),
            _ => None,
        }
    }

    /// Before "goal unreachable", the closed loop traced again at the tight
    /// offset, once each way (the rays may miss a gap's edge from one side:
    /// a box corner between two rays), f_s long enough to go round it once
    /// more. `None` when both loops close and separate robot and goal;
    /// otherwise how the episode ends: a tight trace that does not close
    /// went elsewhere (a gap the usual offset did not pass) and the reactive
    /// planner carries on from where it ended.
    fn trace_tight(
        &mut self,
        sim: &mut dyn Driven,
        side: Side,
        (x_init, d_hit, f_s): (Point, f64, f64),
    ) -> Option<Episode> {
        self.offset = self.prm.tight_offset();
        let n = self.loop_path.len();
        let round: f64 = (0..n)
            .map(|i| (self.loop_path[(i + 1) % n] - self.loop_path[i]).norm())
            .sum();
        let mut out = None;
        for way in [side, side.other()] {
            let end = self.trace_direction(sim, way, (x_init, d_hit, f_s.max(round)), None);
            let separates = end == TraceEnd::Loop && self.loop_separates_goal();
            out = self.ended(end).or((!separates).then_some(Episode::Left));
            if out.is_some() {
                break;
            }
        }
        self.offset = self.prm.trace_offset();
        out
    }

    /// Goes round the traced loop again for `best` steps, to its point
    /// nearest the goal, and leaves there; `Some(Left)` also when there was
    /// no room to leave but that point is nearer the goal than X_init by
    /// 0.25 (a new episode starts there). `None`: no nearer, the direction
    /// went wrong.
    fn leave_at(
        &mut self,
        sim: &mut dyn Driven,
        side: Side,
        trace: (Point, f64, f64),
        best: usize,
    ) -> Option<Episode> {
        let end = self.trace_direction(sim, side, trace, Some(best));
        if let Some(ep) = self.ended(end) {
            return Some(ep);
        }
        let (x, y, _) = sim.pose();
        ((self.goal - Point::new(x, y)).norm() < trace.1 - 0.25).then_some(Episode::Left)
    }

    /// Retraces to where the direction began (Remark 6.5.2); `None` when
    /// that worked, otherwise how the episode ends.
    fn retrace_or_end(
        &mut self,
        sim: &mut dyn Driven,
        from: usize,
        start_pose: (f64, f64, f64),
    ) -> Option<Episode> {
        if self.retrace(sim, from, start_pose) {
            return None;
        }
        Some(if sim.is_over() {
            Episode::Over
        } else {
            Episode::GaveUp(self.gave_up.clone().unwrap_or_else(|| {
                if self.cap_reached() {
                    self.cap_message()
                } else {
                    "retracing failed".to_string()
                }
            }))
        })
    }

    pub(super) fn cap_message(&self) -> String {
        format!(
            "the bound of {} partial plans was reached before the goal{}",
            self.prm.max_partial_plans,
            self.nearest_note()
        )
    }

    /// "; nearest approach D m from the goal at (x, y)", for give-ups.
    pub(super) fn nearest_note(&self) -> String {
        if self.best_goal_distance.is_finite() && self.best_at.x.is_finite() {
            format!(
                "; nearest approach {:.2} m from the goal, at ({:.2}, {:.2})",
                self.best_goal_distance, self.best_at.x, self.best_at.y
            )
        } else {
            String::new()
        }
    }

    /// Whether the closed trace just completed separates the robot from the
    /// goal (Bug1's "goal unreachable"): the loop of the robot's centres
    /// either holds the traced boundary and the goal (the goal lies inside
    /// an obstacle or an enclosure of it) or holds neither (the robot is
    /// enclosed). Decided by winding numbers; a loop that holds the boundary
    /// but not the goal only went round an obstacle beside the way.
    pub(super) fn loop_separates_goal(&self) -> bool {
        let (poly, wall) = (&self.loop_path, &self.loop_wall);
        if poly.len() < 3 || wall.len() != poly.len() {
            return false;
        }
        let inside = |q: Point| trace::winding(poly, q) != 0;
        let n = poly.len();
        let walls_in = wall.iter().filter(|w| inside(**w)).count();
        let obstacle_inside = 2 * walls_in > n;
        // A circumnavigation keeps the boundary near and on one side, and
        // goes round the way that side implies (boundary on the left: round
        // an obstacle counter-clockwise, round an enclosure clockwise). A
        // loop that does not (the trace lost the boundary and circled in
        // free space, e.g. inside a pocket) proves nothing.
        let area: f64 = (0..n)
            .map(|i| {
                let (a, b) = (poly[i], poly[(i + 1) % n]);
                a.x * b.y - b.x * a.y
            })
            .sum();
        let mut left = 0usize;
        let mut near = 0usize;
        for i in 0..n {
            let m = poly[(i + 1) % n] - poly[i];
            let w = wall[i] - poly[i];
            if m.x * w.y - m.y * w.x > 0.0 {
                left += 1;
            }
            if w.norm() <= self.offset + 1.5 {
                near += 1;
            }
        }
        let wall_left = 2 * left > n;
        let consistent = obstacle_inside == (wall_left == (area > 0.0));
        if !consistent || 10 * near < 9 * n {
            return false;
        }
        inside(self.goal) == obstacle_inside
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
        sim: &mut dyn Driven,
        side: Side,
        (x_init, d_hit, f_s): (Point, f64, f64),
        to_best: Option<usize>,
    ) -> TraceEnd {
        let d_w = self.offset;
        let step = d_w.min(self.ring.max_range / 3.0);
        let max_steps = match to_best {
            Some(n) => n + 1,
            None => (8.0 * f_s / step).ceil() as usize + 16,
        };
        let mut went_far = false;
        let mut stuck = 0usize;
        let mut gap_steps = 0usize;
        self.loop_best = (f64::INFINITY, 0);
        if to_best.is_none() {
            self.loop_path.clear();
            self.loop_wall.clear();
        }
        for i in 0..max_steps {
            if sim.is_over() {
                return TraceEnd::Over;
            }
            if self.cap_reached() {
                return TraceEnd::Cap;
            }
            let scan = self.scan(sim);
            let x = scan.at();
            let dg = (self.goal - x).norm();
            if dg < self.loop_best.0 {
                self.loop_best = (dg, i);
            }
            if to_best.is_none() {
                self.loop_path.push(x);
                if let Some(w) = scan
                    .hits()
                    .map(|h| h.1)
                    .min_by(|a, b| (a - x).norm().total_cmp(&(b - x).norm()))
                {
                    self.loop_wall.push(w);
                }
            }
            if let Some(end) = self.try_leave(sim, &scan, side, (x_init, d_hit, f_s), to_best, i) {
                return end;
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
                if let Some(n) = trace::circled(&self.loop_path, self.goal, side, step) {
                    return TraceEnd::Circled(n);
                }
            }
            let Some(t) = self.trace_target(&scan, side, (d_w, step), stuck, &mut gap_steps) else {
                return TraceEnd::Blocked;
            };
            if let Some(end) = self.trace_step(sim, &scan, side, t, (f, f_s)) {
                return end;
            }
            // ξ_nc cut the move where it began: this side is blocked here
            // (trying again would only chatter).
            let (nx, ny, _) = sim.pose();
            if (Point::new(nx, ny) - x).norm() < 0.02 {
                stuck += 1;
                gap_steps = 0;
                if stuck >= 2 {
                    return TraceEnd::Blocked;
                }
            } else {
                stuck = 0;
            }
        }
        TraceEnd::Exceeded
    }

    /// The leave step of a trace (§6.5.2): straight toward the goal, off the
    /// boundary, when the goal direction is clear and (`to_best` none) the
    /// robot is nearer the goal than where tracing began, or (`to_best =
    /// Some(n)`) at the loop's point nearest the goal, with any room toward
    /// it. `Some` when the trace ends here (left, or the mission is over).
    fn try_leave(
        &mut self,
        sim: &mut dyn Driven,
        scan: &Scan,
        side: Side,
        (x_init, d_hit, f_s): (Point, f64, f64),
        to_best: Option<usize>,
        i: usize,
    ) -> Option<TraceEnd> {
        let d_w = self.offset;
        let x = scan.at();
        let to_goal = self.goal - x;
        let dg = to_goal.norm();
        let gb = to_goal.y.atan2(to_goal.x);
        let clear = scan.clear_along(gb, 1.01 * scan.spacing());
        let (leave_reach, may_leave) = match to_best {
            None => (
                dg.min(2.0 * d_w + self.prm.critical_radius),
                i > 0 && dg < d_hit - 0.25,
            ),
            // At the loop's point nearest the goal, any room toward it will do.
            Some(n) => (
                dg.min(d_w + 1.0)
                    .min((clear - self.prm.clearance()).max(0.25)),
                i == n,
            ),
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
            let field = Field::at(scan, self.goal, self.charges());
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
                    None => return Some(TraceEnd::Over),
                    Some(e) if e.mission_over => return Some(TraceEnd::Over),
                    Some(_) => {}
                }
            }
            Some(TraceEnd::Leave)
        } else {
            None
        }
    }

    /// The next point of a trace on `side` (`d_w` the offset in use, `step`
    /// the step): the usual step, or the one at the tight offset where a gap
    /// toward the goal calls for it (kept for `gap_steps` more steps); `None`
    /// when neither fits (this direction is blocked here).
    fn trace_target(
        &self,
        scan: &Scan,
        side: Side,
        (d_w, step): (f64, f64),
        stuck: usize,
        gap_steps: &mut usize,
    ) -> Option<Point> {
        let x = scan.at();
        let dg = (self.goal - x).norm();
        let extra = self.map_near(x, d_w + step + self.prm.clearance());
        // A gap narrower than twice the offset (a wall's end near another
        // boundary) blocks the step at d_w: pass it at the tight offset.
        let tight = self.prm.tight_offset();
        // At the tight offset, after a step that ξ_nc cut where it began
        // (round a corner the rays did not read exactly, the corner lies
        // within radius + ε of the move's line), the next one keeps a
        // quarter unit more.
        let d_now = if d_w <= tight {
            d_w + 0.25 * stuck as f64
        } else {
            d_w
        };
        // A step fits when ξ_nc will not cut it where it begins (its
        // brake ahead clear too); on the other visits of a hit point
        // (`take_gaps` false) the steps at the usual offset only keep
        // the clearance, as the paper's trace does.
        let c = (self.prm.clearance(), 2.0 * self.prm.epsilon);
        let cu = if self.take_gaps { c } else { (c.0, 0.0) };
        let usual = trace::next_point(scan, side, d_now, step, cu, &extra);
        let close = (d_w > tight)
            .then(|| trace::next_point(scan, side, tight, step, c, &extra))
            .flatten();
        // A gap toward the goal narrower than twice d_w (between a wall's
        // end and another boundary) turns the trace at d_w away from it:
        // when the step at the tight offset comes nearer the goal by
        // half a step than the usual one, and nearer than the robot is,
        // take the gap at the tight offset, and keep that offset for the
        // next few steps, until it is passed.
        let gains = |a: Point, b: Point| {
            let (ga, gb) = ((self.goal - a).norm(), (self.goal - b).norm());
            ga < gb - 0.5 * step && ga < dg
        };
        // (Not after a step ξ_nc cut where it began: that gap is too
        // narrow.)
        let t = match (usual, close) {
            (Some(u), Some(t))
                if self.take_gaps && stuck == 0 && (*gap_steps > 0 || gains(t, u)) =>
            {
                if gains(t, u) {
                    *gap_steps = GAP_STEPS;
                }
                t
            }
            (Some(u), _) => u,
            (None, Some(t)) => t,
            (None, None) => return None,
        };
        *gap_steps = gap_steps.saturating_sub(1);
        Some(t)
    }

    /// Runs one trace step to `t` (a turn-move partial plan, swept as every
    /// trace move is); `Some` when the trace ends (the mission is over, or
    /// no word reaches `t`).
    fn trace_step(
        &mut self,
        sim: &mut dyn Driven,
        scan: &Scan,
        side: Side,
        t: Point,
        (f, f_s): (f64, f64),
    ) -> Option<TraceEnd> {
        let x = scan.at();
        let field = Field::at(scan, self.goal, self.charges());
        let (v, w) = self.speeds(&field);
        let steps = turn_move(scan.pose, (t.x, t.y), v, w);
        if steps.is_empty() {
            return Some(TraceEnd::Blocked);
        }
        let disk = self.disk(scan);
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
            None => Some(TraceEnd::Over),
            Some(e) if e.mission_over => Some(TraceEnd::Over),
            Some(_) => None,
        }
    }

    /// Remark 6.5.2: runs the reversals of partial plans `from..` (latest
    /// first), which brings the robot back to `start`; a last exact
    /// turn-move-turn corrects any residual left by an interrupt. The
    /// reversals of up to [`RETRACE_CHUNK`] partial plans run as one partial
    /// plan (the same atoms in the same reverse order, each still guarded by
    /// its ξ_nc), so that retracing a long trace does not spend the bound of
    /// partial plans the trace itself already counted.
    pub(super) fn retrace(
        &mut self,
        sim: &mut dyn Driven,
        from: usize,
        start: (f64, f64, f64),
    ) -> bool {
        let to = self.plans.len();
        let mut p = to;
        for _ in 0..to.saturating_sub(from) {
            if p <= from {
                break;
            }
            if sim.is_over() || self.cap_reached() {
                return false;
            }
            let lo = p.saturating_sub(RETRACE_CHUNK).max(from);
            let mut steps = Vec::new();
            for q in (lo..p).rev() {
                let Some(rev) = reversal(sim, q) else {
                    self.gave_up = Some(format!(
                        "partial plan {q} has no reversal in the PNMR alphabet"
                    ));
                    return false;
                };
                steps.extend(rev);
            }
            p = lo;
            if steps.is_empty() {
                continue;
            }
            let planned = theta(&steps, self.prm.tau);
            let info = PartialPlanInfo {
                retraces: Some(lo),
                planned_theta: Some(planned),
                ..Default::default()
            };
            match self.exec(sim, &steps, PlanMode::Retrace, info) {
                None => return false,
                Some(e) if e.mission_over => return false,
                Some(_) => {}
            }
            // A reversal cut short by its ξ_nc leaves the robot off the path,
            // and the reversals after it would run from the wrong place (into
            // a wall): stop retracing there; the trace goes on from where the
            // robot is.
            let [ex, ey, _] = self.infos[lo].start;
            let (x, y, _) = sim.pose();
            let off = (x - ex).hypot(y - ey);
            if off > RETRACE_OFF_PATH {
                self.retrace_error = self.retrace_error.max(off);
                return !sim.is_over();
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
