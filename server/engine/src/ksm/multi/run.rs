//! One machine of a mission with several (§6.3): its state, clock-free
//! records and its place in its plan, with the plan hierarchy of §6.2 written
//! as resumable steps. The single-machine runner ([`super::super::hierarchy`])
//! walks the hierarchy by recursion inside one integration loop; here the
//! machines share one integration loop, so each machine's walk stops where it
//! must integrate ([`Next::Integrate`]) and resumes when a condition of its
//! atom fails. The steps, reasons and levels are those of the recursive
//! runner, line for line.

use super::super::recorder::Recorder;
use super::super::sensing::{Civ, Sensing};
use super::super::zeno::ZenoGuard;
use super::super::{AtomFrame, BehaviorFrame, Cause, Frames, Level, PlanFrame, Stop};
use crate::document::Mission;
use crate::language::{PartialPlan, ScaledAtom};
use mdle_wire::doc::{Event, NodeKind, Reason};

/// What a node's event needs from when it started.
pub(super) struct Node<'m> {
    kind: NodeKind,
    name: &'m str,
    path: Vec<usize>,
    pp_pass: usize,
    start: f64,
    atom: Option<&'m ScaledAtom>,
    composite: Option<(Vec<f64>, Option<Vec<f64>>, f64)>,
}

/// The next step of a machine's walk through its plan.
#[derive(Clone, Debug)]
pub(super) enum Next {
    /// Start partial plan `cur.p`.
    StartPp,
    /// Begin a pass of the running partial plan.
    PpPass,
    /// Start behavior `cur.b` of the partial plan, or end its pass.
    PpBehavior,
    /// Begin a pass of the running behavior.
    BehaviorPass,
    /// Start atom `cur.a` of the behavior's word, or end its pass.
    BehaviorAtom,
    /// The running atom ended with this stop.
    AfterAtom(Stop),
    /// The atom ended (or was skipped) with this stop: the behavior goes on or ends.
    ContinueBehavior(Stop),
    /// The behavior ends: `Ok` its own reason, `Err` a stop above it.
    EndBehavior(Result<(Reason, Option<u8>), Stop>),
    /// The partial plan ends with this stop.
    EndPp(Stop),
    /// The partial plan ended: the next one, or the plan's end.
    FollowingPp,
    /// The atom runs: integrate until a condition fails.
    Integrate,
    /// A planner machine's partial plan ended (or it has not begun): its
    /// planner decides the next one at this instant ([`super::planned`]).
    Await,
    /// The machine's plan is over (or the mission is).
    Done,
}

/// Where the machine is in its plan.
#[derive(Default)]
pub(super) struct Cursor {
    pub(super) p: usize,
    pp_pass: usize,
    pp_pass_start: f64,
    b: usize,
    b_pass: usize,
    b_pass_start: f64,
    b_start: f64,
    a: usize,
}

/// One machine while the mission runs.
pub(super) struct Run<'m> {
    /// Its name.
    pub(super) name: &'m str,
    /// Its validated mission.
    pub(super) m: &'m Mission,
    /// Its evaluation vector (its scope's slots, foreign ones included).
    pub(super) env: Vec<f64>,
    pub(super) sensing: Sensing,
    pub(super) civ: Civ,
    pub(super) rec: Recorder,
    pub(super) zeno: ZenoGuard,
    /// RK4 scratch: step start, stages, stage state, input.
    pub(super) x0: Vec<f64>,
    pub(super) k: [Vec<f64>; 4],
    pub(super) xs: Vec<f64>,
    pub(super) u: Vec<f64>,
    pub(super) cur: Cursor,
    pub(super) f: Frames<'m>,
    pp_node: Option<Node<'m>>,
    b_node: Option<Node<'m>>,
    a_node: Option<Node<'m>>,
    /// The walk's next step.
    pub(super) next: Next,
    /// Its own end (plan over, goal reached) or the mission's stop.
    pub(super) stop: Option<Stop>,
    /// Mission time when its plan ended.
    pub(super) end_time: Option<f64>,
    /// A machine-level stop decided between checks (its Zeno guard).
    pub(super) pending: Option<Stop>,
    /// A planner machine's side: the partial plan its planner handed over,
    /// how the last one ended, its link to the planner and its report.
    pub(super) planned: Option<super::planned::Planned<'m>>,
}

impl<'m> Run<'m> {
    /// Machine `name` at its start state, keeping at most `max_samples`
    /// trajectory samples and `max_events` events.
    pub(super) fn new(
        name: &'m str,
        m: &'m Mission,
        max_samples: usize,
        max_events: usize,
    ) -> Self {
        let n = m.model.dim();
        let mut env = vec![0.0; m.layout.n_slots];
        env[..n].copy_from_slice(&m.start);
        let inputs = m.model.inputs.len();
        Run {
            name,
            m,
            env,
            sensing: Sensing::new(m),
            civ: Civ::new(m),
            rec: Recorder::new(
                m.start_time,
                m.sample_interval.max(m.dt),
                max_samples,
                max_events,
            ),
            zeno: ZenoGuard::new(m.dt),
            x0: vec![0.0; n],
            k: std::array::from_fn(|_| vec![0.0; n]),
            xs: vec![0.0; n],
            u: vec![0.0; inputs],
            cur: Cursor::default(),
            f: Frames::default(),
            pp_node: None,
            b_node: None,
            a_node: None,
            next: if m.planner.is_some() {
                Next::Await
            } else if m.plan.is_empty() {
                Next::Done
            } else {
                Next::StartPp
            },
            stop: None,
            end_time: None,
            pending: None,
            planned: None,
        }
    }

    /// The pose (x, y, θ).
    pub(super) fn pose(&self) -> (f64, f64, f64) {
        self.m.model.pose_of(&self.env)
    }

    /// `a.pp`: the running partial plan's index (their count once the plan ended).
    pub(super) fn pp_value(&self) -> f64 {
        if self.end_time.is_some() && self.stop.as_ref().is_none_or(|s| s.cause != Cause::Goal) {
            match &self.planned {
                Some(p) => p.count as f64,
                None => self.m.plan.len() as f64,
            }
        } else {
            self.cur.p as f64
        }
    }

    /// `a.done`: 1 once its plan ended or it reached its goal.
    pub(super) fn done_value(&self) -> f64 {
        let goal = self.stop.as_ref().is_some_and(|s| s.cause == Cause::Goal);
        if self.end_time.is_some() || goal {
            1.0
        } else {
            0.0
        }
    }

    /// Whether it integrates now.
    pub(super) fn running(&self) -> bool {
        matches!(self.next, Next::Integrate)
    }

    /// A trajectory sample at `time`.
    pub(super) fn sample(&mut self, time: f64, event: bool) {
        let (x, y, th) = self.pose();
        self.rec.sample([time, x, y, th], event);
    }

    fn node(
        &self,
        time: f64,
        kind: NodeKind,
        name: &'m str,
        path: Vec<usize>,
        pp_pass: usize,
    ) -> Node<'m> {
        let composite = (kind != NodeKind::Atom).then(|| {
            (
                self.env[..self.m.model.dim()].to_vec(),
                self.sensing.held_readings(),
                self.rec.distance,
            )
        });
        Node {
            kind,
            name,
            path,
            pp_pass,
            start: time,
            atom: None,
            composite,
        }
    }

    /// Records the event of a node that ends at `time`.
    fn end_node(
        &mut self,
        time: f64,
        n: Node,
        reason: Reason,
        level: Option<u8>,
        out: &mut Vec<Event>,
    ) {
        let n_state = self.m.model.dim();
        let (start_state, end_state, start_readings, distance) = match n.composite {
            Some((s, r, d)) => (
                Some(s),
                Some(self.env[..n_state].to_vec()),
                r,
                Some(self.rec.distance - d),
            ),
            None => (None, None, None, None),
        };
        let ev = Event {
            kind: n.kind,
            name: n.name.to_string(),
            path: n.path,
            pp_pass: n.pp_pass,
            start: n.start,
            end: time,
            reason,
            level,
            alpha: n.atom.map(|a| a.alpha.clone()),
            beta: n.atom.map(|a| a.beta),
            start_state,
            end_state,
            start_readings,
            distance,
            machine: None,
        };
        out.push(ev.clone());
        self.sample(time, true);
        self.rec.push_event(ev);
    }

    fn pp(&self) -> &'m PartialPlan {
        match self.planned.as_ref().and_then(|p| p.current) {
            Some(pp) => pp,
            None => &self.m.plan[self.cur.p],
        }
    }

    /// Walks the plan at instant `time` until the machine integrates or is
    /// done. `stop_now` judges every condition at this instant (the mission's
    /// rows included); ended nodes' events go to `out`. Bounded: every step
    /// either moves along the finite word or ends a node, and zero-time
    /// passes end `stalled`; endless skipping trips the Zeno guard.
    pub(super) fn walk(
        &mut self,
        time: f64,
        stop_now: &dyn Fn(&Run<'m>) -> Option<Stop>,
        out: &mut Vec<Event>,
    ) {
        loop {
            let next = std::mem::replace(&mut self.next, Next::Done);
            self.next = match next {
                Next::Integrate | Next::Done | Next::Await => {
                    self.next = next;
                    return;
                }
                Next::StartPp => self.start_pp(time),
                Next::PpPass => {
                    self.cur.pp_pass_start = time;
                    self.cur.b = 0;
                    match stop_now(self) {
                        Some(s) => Next::EndPp(s),
                        None => Next::PpBehavior,
                    }
                }
                Next::PpBehavior => self.pp_behavior(time, stop_now, out),
                Next::BehaviorPass => {
                    self.cur.b_pass_start = time;
                    self.cur.a = 0;
                    match stop_now(self) {
                        Some(s) if s.level == Level::Behavior => {
                            Next::EndBehavior(Ok(s.recorded_on(Level::Behavior)))
                        }
                        Some(s) => Next::EndBehavior(Err(s)),
                        None => Next::BehaviorAtom,
                    }
                }
                Next::BehaviorAtom => self.behavior_atom(time, stop_now, out),
                Next::AfterAtom(s) => {
                    self.f.a = None;
                    let (reason, level) = s.recorded_on(Level::Atom);
                    if let Some(n) = self.a_node.take() {
                        self.end_node(time, n, reason, level, out);
                    }
                    self.zeno_check(time, &s);
                    Next::ContinueBehavior(s)
                }
                Next::ContinueBehavior(s) => match s.level {
                    Level::Atom => {
                        self.cur.a += 1;
                        Next::BehaviorAtom
                    }
                    Level::Behavior => Next::EndBehavior(Ok(s.recorded_on(Level::Behavior))),
                    _ => Next::EndBehavior(Err(s)),
                },
                Next::EndBehavior(r) => self.end_behavior(time, r, out),
                Next::EndPp(s) => self.end_pp(time, s, out),
                Next::FollowingPp if self.planned.is_some() => Next::Await,
                Next::FollowingPp => {
                    self.cur.p += 1;
                    if self.cur.p < self.m.plan.len() {
                        Next::StartPp
                    } else {
                        self.end_time = Some(time);
                        Next::Done
                    }
                }
            };
        }
    }

    fn start_pp(&mut self, time: f64) -> Next {
        let pp = self.pp();
        self.pp_node = Some(self.node(
            time,
            NodeKind::PartialPlan,
            &pp.name,
            vec![self.cur.p, 0],
            0,
        ));
        self.rec.length += pp.length();
        self.f = Frames {
            pp: Some(PlanFrame {
                xi: &pp.xi,
                deadline: if pp.timer_armed {
                    time + pp.timer
                } else {
                    f64::INFINITY
                },
                goal: pp.goal,
            }),
            ..Default::default()
        };
        self.cur.pp_pass = 0;
        Next::PpPass
    }

    fn pp_behavior(
        &mut self,
        time: f64,
        stop_now: &dyn Fn(&Run<'m>) -> Option<Stop>,
        out: &mut Vec<Event>,
    ) -> Next {
        let pp = self.pp();
        if let Some(beh) = pp.behaviors.get(self.cur.b) {
            let (p, b, pass) = (self.cur.p, self.cur.b, self.cur.pp_pass);
            self.b_node =
                Some(self.node(time, NodeKind::Behavior, &beh.name, vec![p, b, pass], pass));
            self.cur.b_start = time;
            let civ = Some(self.civ.slot(&beh.name));
            self.f.b = Some(BehaviorFrame {
                xi: (!beh.atomic).then_some(&beh.xi),
                civ,
                deadline: if beh.timer_armed {
                    time + beh.timer
                } else {
                    f64::INFINITY
                },
            });
            self.cur.b_pass = 0;
            return Next::BehaviorPass;
        }
        if !pp.repeat {
            return match stop_now(self) {
                Some(s) if s.level >= Level::PartialPlan => Next::EndPp(s),
                _ => {
                    self.finish_pp(time, Reason::Completed, None, out);
                    Next::FollowingPp
                }
            };
        }
        if time == self.cur.pp_pass_start {
            self.finish_pp(time, Reason::Stalled, Some(2), out);
            return Next::FollowingPp;
        }
        self.cur.pp_pass += 1;
        Next::PpPass
    }

    fn behavior_atom(
        &mut self,
        time: f64,
        stop_now: &dyn Fn(&Run<'m>) -> Option<Stop>,
        out: &mut Vec<Event>,
    ) -> Next {
        let beh = &self.pp().behaviors[self.cur.b];
        let Some(sa) = beh.word.get(self.cur.a) else {
            if !beh.repeat {
                return Next::EndBehavior(Ok((Reason::Completed, None)));
            }
            if time == self.cur.b_pass_start {
                return Next::EndBehavior(Ok((Reason::Stalled, Some(1))));
            }
            self.cur.b_pass += 1;
            return Next::BehaviorPass;
        };
        let path = vec![self.cur.p, self.cur.b, self.cur.a, self.cur.b_pass];
        let mut node = self.node(time, NodeKind::Atom, &sa.atom.name, path, self.cur.pp_pass);
        node.atom = Some(sa);
        let reads = sa.atom.u.iter().flat_map(|e| e.reads().iter().copied());
        let (mut needs_sensors, mut needs_signals) = (false, false);
        for r in reads {
            needs_sensors |= self.sensing.sensor_dep[r];
            needs_signals |= self.sensing.signal_slot[r];
        }
        self.f.a = Some(AtomFrame {
            sa,
            start: time,
            deadline: time + sa.timer(),
            needs_sensors,
            needs_signals,
        });
        let l = &self.m.layout;
        self.env[l.t] = 0.0;
        match stop_now(self) {
            Some(s) if s.level == Level::Atom && s.cause == Cause::Interrupt => {
                self.f.a = None;
                self.end_node(time, node, Reason::Skipped, Some(0), out);
                self.zeno_check(time, &s);
                Next::ContinueBehavior(s)
            }
            Some(s) => {
                self.f.a = None;
                if s.level == Level::Atom {
                    self.rec.switches += 1;
                    self.end_node(time, node, Reason::Timer, Some(0), out);
                }
                Next::ContinueBehavior(s)
            }
            None => {
                self.rec.switches += 1;
                self.sample(time, true);
                self.a_node = Some(node);
                Next::Integrate
            }
        }
    }

    fn end_behavior(
        &mut self,
        time: f64,
        r: Result<(Reason, Option<u8>), Stop>,
        out: &mut Vec<Event>,
    ) -> Next {
        self.f.b = None;
        self.rec.duration += time - self.cur.b_start;
        let (reason, level, err) = match r {
            Ok((r, l)) => (r, l, None),
            Err(s) => {
                let (r, l) = s.recorded_on(Level::Behavior);
                (r, l, Some(s))
            }
        };
        if let Some(n) = self.b_node.take() {
            self.end_node(time, n, reason, level, out);
        }
        match err {
            Some(s) => Next::EndPp(s),
            None => {
                self.cur.b += 1;
                Next::PpBehavior
            }
        }
    }

    fn finish_pp(&mut self, time: f64, reason: Reason, level: Option<u8>, out: &mut Vec<Event>) {
        if let Some(p) = self.planned.as_mut() {
            p.last_end = Some((reason, level));
        }
        if let Some(mut n) = self.pp_node.take() {
            n.pp_pass = self.cur.pp_pass;
            self.end_node(time, n, reason, level, out);
        }
        self.f = Frames::default();
    }

    fn end_pp(&mut self, time: f64, s: Stop, out: &mut Vec<Event>) -> Next {
        let (reason, level) = s.recorded_on(Level::PartialPlan);
        self.finish_pp(time, reason, level, out);
        if s.level == Level::Mission {
            if s.cause == Cause::Goal {
                self.end_time = Some(time);
            }
            self.stop = Some(s);
            // A planner hears how its partial plan ended before it reports.
            return if self.planned.is_some() {
                Next::Await
            } else {
                Next::Done
            };
        }
        Next::FollowingPp
    }

    /// The Zeno guard counts the atoms an interrupt ended (timers are progress).
    fn zeno_check(&mut self, time: f64, s: &Stop) {
        if matches!(s.cause, Cause::Interrupt | Cause::Inhibited) && self.pending.is_none() {
            let pose = self.pose();
            if let Some(chatter) = self.zeno.record(time, pose, &self.f_atom_name(s)) {
                self.pending = Some(Stop {
                    level: Level::Mission,
                    cause: Cause::Zeno(format!("machine `{}`: {}", self.name, chatter.message())),
                });
            }
        }
    }

    fn f_atom_name(&self, _s: &Stop) -> String {
        self.pp()
            .behaviors
            .get(self.cur.b)
            .and_then(|b| b.word.get(self.cur.a))
            .map(|sa| sa.atom.name.clone())
            .unwrap_or_default()
    }
}
