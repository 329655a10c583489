//! The plan hierarchy (§6.2, Fig. 6.5): a partial plan runs its behaviors,
//! a behavior its word of scaled atoms, an atom until a condition of any level
//! fails. Each node ends with an event saying why (its reason and level).

use super::{AtomFrame, BehaviorFrame, Cause, Frames, Ksm, Level, PartialPlanEnd, PlanFrame, Stop};
use crate::language::{Behavior, PartialPlan, ScaledAtom};
use mdle_wire::doc::{Event, NodeKind, Reason};

/// What a node's event needs from when it started.
struct NodeStart<'a> {
    kind: NodeKind,
    name: &'a str,
    path: Vec<usize>,
    pp_pass: usize,
    start: f64,
    /// The scaled atom, for atoms.
    atom: Option<&'a ScaledAtom>,
    /// For behaviors and partial plans: state, held readings and the
    /// distance travelled so far, when it started.
    composite: Option<(Vec<f64>, Option<Vec<f64>>, f64)>,
}

impl<'m> Ksm<'m> {
    fn node_start<'a>(
        &self,
        kind: NodeKind,
        name: &'a str,
        path: Vec<usize>,
        pp_pass: usize,
    ) -> NodeStart<'a> {
        let composite = (kind != NodeKind::Atom).then(|| {
            (
                self.state().to_vec(),
                self.sensing.held_readings(),
                self.rec.distance,
            )
        });
        NodeStart {
            kind,
            name,
            path,
            pp_pass,
            start: self.time,
            atom: None,
            composite,
        }
    }

    /// Records the event of a node that ends now.
    fn end_node(&mut self, n: NodeStart, reason: Reason, level: Option<u8>) {
        let (start_state, end_state, start_readings, distance) = match n.composite {
            Some((s, r, d)) => (
                Some(s),
                Some(self.state().to_vec()),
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
            end: self.time,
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
        self.observer.on_event(&ev);
        self.sample(true);
        self.rec.push_event(ev);
    }

    /// Runs partial plan `pp` as the `p`-th of the plan. Returns how it ended.
    pub fn run_partial_plan(&mut self, p: usize, pp: &PartialPlan) -> PartialPlanEnd {
        let node = self.node_start(NodeKind::PartialPlan, &pp.name, vec![p, 0], 0);
        let start = node.start;
        self.rec.length += pp.length();
        let mut f = Frames {
            pp: Some(PlanFrame {
                xi: &pp.xi,
                deadline: if pp.timer_armed {
                    start + pp.timer
                } else {
                    f64::INFINITY
                },
                goal: pp.goal,
            }),
            ..Default::default()
        };
        let mut pass = 0usize;
        let outcome: Stop = 'outer: loop {
            let pass_start = self.time;
            if let Some(s) = self.stop_now(&f) {
                break 'outer s;
            }
            for (b, beh) in pp.behaviors.iter().enumerate() {
                if let Some(s) = self.run_behavior(&mut f, p, b, pass, beh) {
                    break 'outer s;
                }
            }
            if !pp.repeat {
                // Its behaviors ran out.
                match self.stop_now(&f) {
                    Some(s) if s.level >= Level::PartialPlan => break 'outer s,
                    _ => {
                        self.end_node(
                            NodeStart {
                                pp_pass: pass,
                                ..node
                            },
                            Reason::Completed,
                            None,
                        );
                        return PartialPlanEnd {
                            reason: Reason::Completed,
                            level: None,
                            mission_over: false,
                        };
                    }
                }
            }
            if self.time == pass_start {
                self.end_node(
                    NodeStart {
                        pp_pass: pass,
                        ..node
                    },
                    Reason::Stalled,
                    Some(2),
                );
                return PartialPlanEnd {
                    reason: Reason::Stalled,
                    level: Some(2),
                    mission_over: false,
                };
            }
            pass += 1;
        };
        let (reason, level) = outcome.recorded_on(Level::PartialPlan);
        self.end_node(
            NodeStart {
                pp_pass: pass,
                ..node
            },
            reason,
            level,
        );
        let over = outcome.level == Level::Mission;
        if over {
            self.stop = Some(outcome);
        }
        PartialPlanEnd {
            reason,
            level,
            mission_over: over,
        }
    }

    /// Runs one behavior; returns the stop when a level above it ended it.
    fn run_behavior<'a>(
        &mut self,
        f: &mut Frames<'a>,
        p: usize,
        b: usize,
        pp_pass: usize,
        beh: &'a Behavior,
    ) -> Option<Stop> {
        let node = self.node_start(NodeKind::Behavior, &beh.name, vec![p, b, pp_pass], pp_pass);
        let start = node.start;
        let civ = Some(self.civ.slot(&beh.name));
        f.b = Some(BehaviorFrame {
            xi: (!beh.atomic).then_some(&beh.xi),
            civ,
            deadline: if beh.timer_armed {
                start + beh.timer
            } else {
                f64::INFINITY
            },
        });
        let mut pass = 0usize;
        let result: Result<(Reason, Option<u8>), Stop> = 'outer: loop {
            let pass_start = self.time;
            if let Some(s) = self.stop_now(f) {
                if s.level == Level::Behavior {
                    break 'outer Ok(s.recorded_on(Level::Behavior));
                }
                break 'outer Err(s);
            }
            for (a, sa) in beh.word.iter().enumerate() {
                let s = self.run_atom(f, [p, b, a, pass], pp_pass, sa);
                match s.level {
                    Level::Atom => {}
                    Level::Behavior => break 'outer Ok(s.recorded_on(Level::Behavior)),
                    _ => break 'outer Err(s),
                }
            }
            if !beh.repeat {
                break 'outer Ok((Reason::Completed, None));
            }
            if self.time == pass_start {
                break 'outer Ok((Reason::Stalled, Some(1)));
            }
            pass += 1;
        };
        f.b = None;
        let (reason, level, ret) = match result {
            Ok((r, l)) => (r, l, None),
            Err(s) => {
                let (r, l) = s.recorded_on(Level::Behavior);
                (r, l, Some(s))
            }
        };
        self.rec.duration += self.time - start;
        self.end_node(node, reason, level);
        ret
    }

    /// Runs one scaled atom at `path` (`[p, b, a, behavior pass]`) until a
    /// condition of any level fails; returns that stop.
    fn run_atom<'a>(
        &mut self,
        f: &mut Frames<'a>,
        path: [usize; 4],
        pp_pass: usize,
        sa: &'a ScaledAtom,
    ) -> Stop {
        let mut node = self.node_start(NodeKind::Atom, &sa.atom.name, path.to_vec(), pp_pass);
        node.atom = Some(sa);
        let start = node.start;
        self.poll();
        let reads = sa.atom.u.iter().flat_map(|e| e.reads().iter().copied());
        let (mut needs_sensors, mut needs_signals) = (false, false);
        for r in reads {
            needs_sensors |= self.sensing.sensor_dep[r];
            needs_signals |= self.sensing.signal_slot[r];
        }
        f.a = Some(AtomFrame {
            sa,
            start,
            deadline: start + sa.timer(),
            needs_sensors,
            needs_signals,
        });
        self.refresh(start, false);
        let stop = match self.stop_now(f) {
            // Skipped: ξ^a already false when it would start.
            Some(s) if s.level == Level::Atom && s.cause == Cause::Interrupt => {
                f.a = None;
                self.end_node(node, Reason::Skipped, Some(0));
                s
            }
            Some(s) => {
                f.a = None;
                if s.level == Level::Atom {
                    // A zero timer: it ran for no time.
                    self.rec.switches += 1;
                    self.end_node(node, Reason::Timer, Some(0));
                }
                return s;
            }
            None => {
                self.rec.switches += 1;
                self.sample(true);
                let stop = self.integrate(f);
                f.a = None;
                let (reason, level) = stop.recorded_on(Level::Atom);
                self.end_node(node, reason, level);
                stop
            }
        };
        // The Zeno guard counts the atoms an interrupt ended (timers are progress).
        if matches!(stop.cause, Cause::Interrupt | Cause::Inhibited) && self.pending.is_none() {
            let pose = self.pose();
            if let Some(chatter) = self.zeno.record(self.time, pose, &sa.atom.name) {
                self.pending = Some(Stop {
                    level: Level::Mission,
                    cause: Cause::Zeno(chatter.message()),
                });
            }
        }
        stop
    }

    /// The stop, if any, at the current instant (all conditions).
    fn stop_now(&self, f: &Frames) -> Option<Stop> {
        self.first_failing(f, None, super::conditions::Rows::All)
    }
}
