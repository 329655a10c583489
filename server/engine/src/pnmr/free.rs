//! One planning step in the obstacle-free disk (§6.5.1, steps 1-5 of §6.5):
//! the control point from the field, the candidate partial plans of the
//! alphabet and of the bank, the least Θ, and its execution.

use super::super::geometry::Point;
use super::alphabet::{self, predict, theta, turn_move, Step};
use super::local::{control_point, Disk, Field, Scan};
use super::*;
use crate::angle::wrap;
use crate::ksm::Driven;
use mdle_wire::planner::{CandidateInfo, PartialPlanInfo, PlanMode};

/// A candidate partial plan of a free step: its kind, its word (empty for a
/// bank entry), its score (planned Θ plus the miss of the control point)
/// and the pool entry it comes from.
type Candidate = (String, Vec<Step>, f64, Option<usize>);

impl Planner<'_> {
    /// One partial plan in the obstacle-free disk (§6.5.1, steps 1-5 of §6.5).
    pub(super) fn free_step(&mut self, sim: &mut dyn Driven, scan: &Scan, disk: Disk) -> bool {
        let x = scan.at();
        let pose = scan.pose;
        let field = Field::at(scan, self.goal, self.charges());
        let (v, w) = self.speeds(&field);
        let (cp, dir) = self.free_control_point(scan, &disk, &field);
        let tm = turn_move(pose, (cp.x, cp.y), v, w);
        if tm.is_empty() {
            self.gave_up =
                Some("no partial plan: the control point is where the robot stands".into());
            return false;
        }
        let mut cands = self.free_candidates(pose, &disk, cp, tm, (v, w));
        let candidates: Vec<CandidateInfo> = cands
            .iter()
            .map(|c| CandidateInfo {
                kind: c.0.clone(),
                theta: c.2,
            })
            .collect();
        let (kind, steps, score, pool_i, bank_doc) = self.least_theta(sim, &mut cands);
        let info = PartialPlanInfo {
            disk: Some(disk.to_array()),
            control_point: Some([cp.x, cp.y]),
            direction: Some(dir),
            speed: Some(v),
            turn_rate: Some(w),
            f_a: Some([field.fa.x, field.fa.y]),
            f_r: Some([field.fr.x, field.fr.y]),
            candidates,
            chosen: Some(kind),
            planned_theta: Some(score),
            ..Default::default()
        };
        self.disks.push(disk);
        self.centres.push([x.x, x.y]);
        if let (Some(i), Some(doc)) = (pool_i, bank_doc) {
            let id = self.pool[i].id;
            self.bank_used.push(id);
            return self
                .exec_doc(sim, doc, PlanMode::Bank, info, Some(id))
                .is_some();
        }
        if steps.len() < 2 || steps[0].atom != alphabet::TURN {
            return self.exec(sim, &steps, PlanMode::Free, info).is_some();
        }
        self.turn_then_move(sim, &steps, info, (x, &disk), (cp, dir, v))
    }

    /// The control point and its direction (§6.5.1): the goal when it lies in
    /// the disk, else where the field's resultant meets the disk's rim. A
    /// heading kept from the last scan would keep the rays' blind wedges where
    /// they were: the direction is then offset by a quarter of the ray
    /// spacing (alternating sides) so the turn sweeps them.
    fn free_control_point(&mut self, scan: &Scan, disk: &Disk, field: &Field) -> (Point, f64) {
        let to_goal = self.goal - scan.at();
        if to_goal.norm() <= disk.r {
            return (self.goal, to_goal.y.atan2(to_goal.x));
        }
        let pose = scan.pose;
        let mut dir = field.direction();
        let kept = self
            .last_heading
            .is_some_and(|h| wrap(pose.2 - h).abs() < 0.05);
        if kept && wrap(dir - pose.2).abs() < 0.05 {
            self.sweep_sign = -self.sweep_sign;
            dir += self.sweep_sign * 0.25 * scan.spacing();
        }
        (control_point(disk, dir), dir)
    }

    /// The candidates from the alphabet (turn-move `tm`, move alone,
    /// turn-move-turn) and from the bank, each scored by its planned Θ plus
    /// the distance still to cover to the control point at speed v.
    fn free_candidates(
        &mut self,
        pose: (f64, f64, f64),
        disk: &Disk,
        cp: Point,
        tm: Vec<Step>,
        (v, w): (f64, f64),
    ) -> Vec<Candidate> {
        let mut cands: Vec<Candidate> = vec![(
            "turn_move".into(),
            tm.clone(),
            theta(&tm, self.prm.tau),
            None,
        )];
        // Move alone keeps the heading, hence the rays' directions: a thin wall
        // inside the wedge between two rays stays unseen along a straight run,
        // so it is admissible only when the rays have turned since the last scan.
        let swept = self
            .last_heading
            .is_none_or(|h| wrap(pose.2 - h).abs() > 1e-3);
        // A candidate must fit the needed displacement: end within `fit` of
        // the control point (the rest of the score is its Θ and the miss).
        let fit = FIT * disk.r;
        let straight = vec![Step::forward(disk.r.max(1e-6), v)];
        let end = predict(pose, &straight);
        let miss = (Point::new(end.0, end.1) - cp).norm();
        if swept && miss <= fit {
            cands.push((
                "move".into(),
                straight.clone(),
                theta(&straight, self.prm.tau) + miss / v,
                None,
            ));
        }
        self.last_heading = Some(pose.2);
        let mut tmt = tm.clone();
        let gb = (self.goal.y - cp.y).atan2(self.goal.x - cp.x);
        let last = wrap(gb - predict(pose, &tm).2);
        if last.abs() > 1e-9 {
            tmt.push(Step::turn(last, w));
            cands.push((
                "turn_move_turn".into(),
                tmt.clone(),
                theta(&tmt, self.prm.tau),
                None,
            ));
        }
        if self.prm.use_bank {
            cands.extend(self.bank_candidates(pose, disk, cp, v));
        }
        cands
    }

    /// Bank entries whose effect, applied at `pose`, ends within
    /// [`BANK_FIT`] of the disk's radius from the control point.
    fn bank_candidates(
        &self,
        pose: (f64, f64, f64),
        disk: &Disk,
        cp: Point,
        v: f64,
    ) -> Vec<Candidate> {
        let x = Point::new(pose.0, pose.1);
        let mut out = Vec::new();
        for (i, e) in self.pool.iter().enumerate() {
            if self.unusable.contains(&i) {
                continue;
            }
            let (dx, dy) = (e.effect.dx, e.effect.dy);
            let reach = dx.hypot(dy);
            if !(reach > 1e-6 && reach <= disk.r && e.performance.theta.is_finite()) {
                continue;
            }
            let (s, c) = pose.2.sin_cos();
            let endp = x + Point::new(c * dx - s * dy, s * dx + c * dy);
            let miss = (endp - cp).norm();
            if miss > BANK_FIT * disk.r {
                continue;
            }
            let score = e.performance.theta + miss / v;
            out.push((format!("bank:{}", e.id), Vec::new(), score, Some(i)));
        }
        out
    }

    /// The candidate of least score; a bank entry that does not compile here
    /// is set aside (and the next best taken). Returns its kind, word, score,
    /// pool index and, for a bank entry, its partial plan.
    #[allow(clippy::type_complexity)]
    fn least_theta(
        &mut self,
        sim: &dyn Driven,
        cands: &mut Vec<Candidate>,
    ) -> (
        String,
        Vec<Step>,
        f64,
        Option<usize>,
        Option<PartialPlanDoc>,
    ) {
        loop {
            let best = cands
                .iter()
                .enumerate()
                .min_by(|a, b| a.1 .2.total_cmp(&b.1 .2))
                .map(|(i, _)| i)
                .unwrap_or(0);
            let c = cands.swap_remove(best);
            match c.3 {
                None => return (c.0, c.1, c.2, None, None),
                Some(i) => match self.bank_doc(sim, i) {
                    Some(d) => return (c.0, c.1, c.2, Some(i), Some(d)),
                    None => self.unusable.push(i),
                },
            }
        }
    }

    /// Turn first and read the rays again: the new heading sweeps the rays
    /// over the old blind wedges; the move is cut to the disk seen from both.
    fn turn_then_move(
        &mut self,
        sim: &mut dyn Driven,
        steps: &[Step],
        info: PartialPlanInfo,
        (x, disk): (Point, &Disk),
        (cp, dir, v): (Point, f64, f64),
    ) -> bool {
        let Some(e) = self.exec(sim, &steps[..1], PlanMode::Free, info) else {
            return false;
        };
        if e.mission_over {
            return true;
        }
        let scan2 = self.scan(sim);
        let disk2 = self.disk(&scan2);
        self.last_heading = Some(scan2.pose.2);
        let planned = steps[1].alpha[0] * steps[1].beta;
        let target = if (self.goal - x).norm() <= disk.r {
            (self.goal - x).norm()
        } else {
            planned
        };
        let len = target.min(disk2.r.max(0.0));
        if len < 0.05 {
            return true;
        }
        let mv = [Step::forward(len, steps[1].alpha[0])];
        let planned = theta(&mv, self.prm.tau);
        let info2 = PartialPlanInfo {
            disk: Some(disk2.to_array()),
            control_point: Some([cp.x, cp.y]),
            direction: Some(dir),
            speed: Some(v),
            planned_theta: Some(planned),
            chosen: Some("move (after turn)".into()),
            candidates: vec![CandidateInfo {
                kind: "move".into(),
                theta: planned,
            }],
            ..Default::default()
        };
        self.exec(sim, &mv, PlanMode::Free, info2).is_some()
    }

    /// Pool entry `i` as a partial plan of this mission: its atoms join the
    /// alphabet (an identical definition is shared, a different one is renamed
    /// `bank<id>_<name>`), and its ξ^p gains ξ_nc (eq. 11: the ring's minimum
    /// above radius + ε, and the forward corridor), Prop. 6.4.2 for a program
    /// not written with it. `None` (and the entry is set aside) when it does
    /// not compile in this mission.
    pub(super) fn bank_doc(&mut self, sim: &dyn Driven, i: usize) -> Option<PartialPlanDoc> {
        let e = &self.pool[i];
        let (id, body, kind) = (e.id, e.body.clone(), e.kind);
        self.entry_doc(sim, id, kind, body, true)
    }

    /// Bank entry `id` (its kind and cleaned body) as a partial plan of this
    /// mission, as [`Planner::bank_doc`] describes.
    pub(super) fn entry_doc(
        &mut self,
        sim: &dyn Driven,
        id: i64,
        kind: EntryKind,
        body: mdle_wire::doc::BankBody,
        forward: bool,
    ) -> Option<PartialPlanDoc> {
        let mut trial = self.alpha.clone();
        let names = trial.add(sim, &body.atoms, &format!("bank{id}"))?;
        let rename: HashMap<String, String> = body
            .atoms
            .iter()
            .map(|a| a.name.clone())
            .zip(names)
            .collect();
        let fix = |sa: &mut mdle_wire::doc::ScaledAtomDoc| {
            if let Some(n) = rename.get(&sa.atom) {
                sa.atom = n.clone();
            }
        };
        // A skill begins near a boundary, often facing it, with a turn: its
        // guard is the ring's minimum alone (nothing within radius + ε in
        // any direction), and each of its moves keeps its own ξ_nc.
        let guard = if forward {
            format!(
                "{} > {:?} && {}",
                self.ring.name,
                self.prm.clearance(),
                self.ring
                    .xi_nc(true, self.prm.clearance(), 2.0 * self.prm.epsilon)
            )
        } else {
            format!("{} > {:?}", self.ring.name, self.prm.clearance())
        };
        let mut doc = match (kind, body.behavior, body.partial_plan) {
            (EntryKind::Behavior, Some(mut b), _) => {
                b.atoms.iter_mut().for_each(fix);
                b.name = format!("bank{id}");
                PartialPlanDoc {
                    name: String::new(),
                    description: None,
                    behaviors: vec![BehaviorItem::Behavior(b)],
                    xi: None,
                    t: None,
                    repeat: false,
                    goal: None,
                }
            }
            (_, _, Some(mut pp)) => {
                for b in pp.behaviors.iter_mut() {
                    match b {
                        BehaviorItem::Atomic(sa) => fix(sa),
                        BehaviorItem::Behavior(b) => b.atoms.iter_mut().for_each(fix),
                        BehaviorItem::Bank(_) => return None,
                    }
                }
                pp
            }
            _ => return None,
        };
        doc.xi = Some(mdle_wire::doc::ExprSrc::Text(match &doc.xi {
            Some(x) => format!("({}) && {guard}", x.to_source()),
            None => guard,
        }));
        doc.name = format!("pnmr{}_bank{id}", self.plans.len());
        doc.description = Some(format!(
            "PNMR: bank entry {id} as a partial plan, guarded by ξ_nc"
        ));
        sim.mission().build_partial_plan(&trial.atoms, &doc).ok()?;
        self.alpha = trial;
        Some(doc)
    }
}
