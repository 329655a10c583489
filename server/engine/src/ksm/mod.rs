//! The kinetic state machine (§6.3, Fig. 6.5) running one plan: eq. (2) with
//! the interrupt hierarchy of §6.2. It knows no planner: the mission loop
//! ([`crate::mission`]) or a planner drives it one partial plan at a time with
//! [`Ksm::run_partial_plan`].
//!
//! An atom started at `t0` inside behavior B inside partial plan P runs
//! `x' = f(x) + G(x)(α∘U)` while all of these hold: ξ^a and `t - t0 < βT^a`
//! (level 0); ξ^b ∧ CIV_B and `t - t_B < T^b` (level 1); ξ^p and
//! `t - t_P < T^p` (level 2). The first to fail ends the atom; the highest
//! level wins, and at one level an interrupt wins over a timer; timers are not
//! interrupts (docs/semantics.md).
//!
//! Files by concern: [`hierarchy`] (the partial plan, behavior and atom
//! runners), [`integrator`] (RK4, breakpoints, bisection), [`conditions`]
//! (the one ordered table of conditions), [`sensing`] (sensor sampling, the
//! CIV and its schedule, polling), [`recorder`] (events, trajectory,
//! measures), [`zeno`] (the chattering guard), [`control`] (caps, directed
//! control, observers).

mod conditions;
pub mod control;
mod driven;
mod hierarchy;
pub mod integrator;
mod log;
pub mod multi;
mod recorder;
mod sensing;
pub mod zeno;

pub use control::{Caps, Control, NoObserver, Observer};
pub use driven::Driven;
pub use integrator::LOCATE_TOL;
pub use log::LoggedReading;
pub use zeno::ZENO_ATOMS;

use crate::document::Mission;
use crate::expr::Expr;
use crate::language::{Goal, PartialPlan, ScaledAtom};
use integrator::Rk4;
use mdle_wire::doc::{Event, Execution, Outcome, Performance, Reason};
use recorder::Recorder;
use sensing::{Civ, Sensing};
use zeno::ZenoGuard;

/// The level of the node a stop belongs to.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord)]
pub enum Level {
    /// An atom (level-0 interrupts).
    Atom = 0,
    /// A behavior (level-1 interrupts).
    Behavior = 1,
    /// A partial plan (level-2 interrupts).
    PartialPlan = 2,
    /// The mission itself (collision, goal, caps, cancellation).
    Mission = 3,
}

/// What made a node stop.
#[derive(Clone, Debug, PartialEq)]
pub enum Cause {
    /// Its ξ fell.
    Interrupt,
    /// Its timer expired.
    Timer,
    /// The CIV inhibited it (behaviors).
    Inhibited,
    /// The goal disk was entered (partial plan or mission).
    Goal,
    /// The robot touched an obstacle.
    Collision,
    /// Mission time cap.
    MaxTime,
    /// Cancelled by the user.
    Cancelled,
    /// Endless chattering, with the message naming where it began.
    Zeno(String),
    /// A server cap (steps, wall clock) or an engine error, with a message.
    Error(String),
}

/// A stop: which level's condition failed and why.
#[derive(Clone, Debug, PartialEq)]
pub struct Stop {
    /// The level of the failed condition.
    pub level: Level,
    /// Its cause.
    pub cause: Cause,
}

impl Stop {
    /// Reason and level recorded on a node of `own` level that this stop
    /// ended: its own reason and level when the stop is at `own`, else
    /// `parent` (or the mission's reason: collision, max time, goal), one
    /// rule for one machine and for several.
    pub(crate) fn recorded_on(&self, own: Level) -> (Reason, Option<u8>) {
        if self.level == own {
            let r = match &self.cause {
                Cause::Interrupt => Reason::Interrupt,
                Cause::Timer => Reason::Timer,
                Cause::Inhibited => Reason::Inhibited,
                Cause::Goal => Reason::Goal,
                _ => Reason::Parent,
            };
            return (r, Some(own as u8));
        }
        match (&self.level, &self.cause) {
            (Level::Mission, Cause::Collision) => (Reason::Collision, None),
            (Level::Mission, Cause::MaxTime) => (Reason::MaxTime, None),
            (Level::Mission, Cause::Goal) => (Reason::Goal, None),
            (Level::Mission, _) => (Reason::Parent, None),
            (l, _) => (Reason::Parent, Some(*l as u8)),
        }
    }
}

/// How a partial plan ended (for planners).
#[derive(Clone, Debug, PartialEq)]
pub struct PartialPlanEnd {
    /// The reason recorded on its event.
    pub reason: Reason,
    /// The level recorded on its event.
    pub level: Option<u8>,
    /// Whether the mission is over (collision, goal, caps...).
    pub mission_over: bool,
}

/// The running partial plan's conditions (level 2).
struct PlanFrame<'a> {
    xi: &'a Expr,
    deadline: f64,
    goal: Option<Goal>,
}

/// The running behavior's conditions (level 1).
struct BehaviorFrame<'a> {
    /// ξ^b (none for an atomic behavior: its ξ is the atom's, level 0).
    xi: Option<&'a Expr>,
    civ: Option<usize>,
    deadline: f64,
}

/// The running atom's conditions (level 0) and what its control law reads.
struct AtomFrame<'a> {
    sa: &'a ScaledAtom,
    start: f64,
    deadline: f64,
    needs_sensors: bool,
    needs_signals: bool,
}

/// The nodes running now, one per level.
#[derive(Default)]
struct Frames<'a> {
    pp: Option<PlanFrame<'a>>,
    b: Option<BehaviorFrame<'a>>,
    a: Option<AtomFrame<'a>>,
}

/// The kinetic state machine of one mission: state, clock, sensors, the CIV,
/// records.
pub struct Ksm<'m> {
    m: &'m Mission,
    caps: &'m Caps,
    control: &'m Control,
    observer: &'m mut dyn Observer,
    /// The evaluation vector: the state first, then `t`, `time`, sensors,
    /// goal identifiers and signals (the mission's scope).
    env: Vec<f64>,
    time: f64,
    end_time: f64,
    sensing: Sensing,
    civ: Civ,
    rec: Recorder,
    rk: Rk4,
    zeno: ZenoGuard,
    steps: u64,
    polls: u32,
    /// A mission-level stop decided between checks (cancel, caps, Zeno...).
    pending: Option<Stop>,
    /// The mission's stop, once over.
    stop: Option<Stop>,
    /// A planner's reason for giving up.
    note: Option<String>,
    /// The sensor log a planner asked for, if any.
    log: Option<log::ReadingLog>,
}

impl<'m> Ksm<'m> {
    /// A kinetic state machine at the mission's start state.
    pub fn new(
        m: &'m Mission,
        caps: &'m Caps,
        control: &'m Control,
        observer: &'m mut dyn Observer,
    ) -> Self {
        let n = m.model.dim();
        let mut env = vec![0.0; m.layout.n_slots];
        env[..n].copy_from_slice(&m.start);
        let time = m.start_time;
        Ksm {
            m,
            caps,
            control,
            observer,
            env,
            time,
            end_time: time + m.max_time.min(caps.max_time),
            sensing: Sensing::new(m),
            civ: Civ::new(m),
            rec: Recorder::new(
                time,
                m.sample_interval.max(m.dt),
                caps.max_samples,
                caps.max_events,
            ),
            rk: Rk4::new(n, m.model.inputs.len()),
            zeno: ZenoGuard::new(m.dt),
            steps: 0,
            polls: 0,
            pending: None,
            stop: None,
            note: None,
            log: None,
        }
    }

    /// Starts logging the `count` values from identifier `first` on (a ring's
    /// rays `sonar_0 … sonar_15`) along the way, one reading per `spacing` m
    /// moved or `turn` rad turned, at most `cap` held. A planner takes them
    /// with [`Ksm::take_log`] between partial plans: what the robot read while
    /// it moved, not only where it stopped. `false` for an unknown identifier.
    pub fn log_readings(
        &mut self,
        first: &str,
        count: usize,
        spacing: f64,
        turn: f64,
        cap: usize,
    ) -> bool {
        let Some(slot) = self.m.scope.slot(first) else {
            return false;
        };
        if slot + count > self.env.len() {
            return false;
        }
        self.log = Some(log::ReadingLog::new(slot, count, spacing, turn, cap));
        true
    }

    /// The readings logged since the last call (empty without a log).
    pub fn take_log(&mut self) -> Vec<LoggedReading> {
        self.log.as_mut().map(|l| l.take()).unwrap_or_default()
    }

    /// Offers the current readings to the log (after each accepted step).
    fn log_step(&mut self) {
        if let Some(l) = self.log.as_mut() {
            let pose = self.m.model.pose_of(&self.env);
            l.offer(pose, &self.env);
        }
    }

    /// The mission being run.
    pub fn mission(&self) -> &'m Mission {
        self.m
    }

    /// Current mission time.
    pub fn time(&self) -> f64 {
        self.time
    }

    /// Current state.
    pub fn state(&self) -> &[f64] {
        &self.env[..self.m.model.dim()]
    }

    /// Current pose (x, y, theta).
    pub fn pose(&self) -> (f64, f64, f64) {
        self.m.model.pose_of(&self.env)
    }

    /// The current value of a named identifier (sensor, signal, state...).
    pub fn value(&self, name: &str) -> Option<f64> {
        self.m.scope.slot(name).map(|s| self.env[s])
    }

    /// The whole evaluation vector (slots of the mission's scope).
    pub fn env(&self) -> &[f64] {
        &self.env
    }

    /// Whether the mission has ended (collision, goal, caps, cancellation).
    pub fn is_over(&self) -> bool {
        self.stop.is_some()
    }

    /// The mission-level stop, once over.
    pub fn mission_stop(&self) -> Option<&Stop> {
        self.stop.as_ref()
    }

    /// Events so far.
    pub fn events(&self) -> &[Event] {
        &self.rec.events
    }

    /// Starts the mission: samples the sensors and checks the start state.
    /// Returns false when the mission is over at once (e.g. starts in collision).
    pub fn begin(&mut self) -> bool {
        self.civ.apply_schedule(self.m, self.time);
        let resample = !self.sensing.seeded;
        self.refresh(self.time, resample);
        self.sample(true);
        if let Some(s) = self.first_failing(&Frames::default(), None, conditions::Rows::All) {
            self.stop = Some(s);
            return false;
        }
        true
    }

    /// A trajectory sample at the current instant.
    fn sample(&mut self, event: bool) {
        let (x, y, th) = self.pose();
        self.rec.sample([self.time, x, y, th], event);
    }

    /// After the plan ran out: a mission goal reached at that very instant
    /// (by a partial plan's own goal) still makes the outcome `goal_reached`.
    pub fn settle(&mut self) {
        if self.stop.is_none() && self.m.goal.is_some_and(|g| self.in_goal(&g, None)) {
            self.stop = Some(Stop {
                level: Level::Mission,
                cause: Cause::Goal,
            });
        }
    }

    /// Ends the simulation and builds the execution (without a planner report).
    pub fn finish(mut self) -> Execution {
        self.sample(true);
        let (outcome, mut message) = match &self.stop {
            None => (Outcome::Completed, self.note.clone()),
            Some(s) => match &s.cause {
                Cause::Collision => (
                    Outcome::Collision,
                    Some("the robot touched an obstacle".to_string()),
                ),
                Cause::Goal => (Outcome::GoalReached, None),
                Cause::MaxTime => (
                    Outcome::MaxTime,
                    Some(format!("mission time reached {}", self.time)),
                ),
                Cause::Cancelled => (Outcome::Cancelled, None),
                Cause::Zeno(msg) => (Outcome::Zeno, Some(msg.clone())),
                Cause::Error(msg) => (Outcome::Error, Some(msg.clone())),
                _ => (Outcome::Error, Some("unexpected mission-level stop".into())),
            },
        };
        if let Some(note) = self.rec.dropped_note() {
            message = Some(match message {
                Some(m) => format!("{m}; {note}"),
                None => note,
            });
        }
        let tau = self.m.tau;
        if self.m.planner.is_none() {
            // |Γ| of a written plan: as written, whether or not every partial plan ran.
            self.rec.length = self.m.plan.iter().map(PartialPlan::length).sum();
        }
        let rec = &mut self.rec;
        let performance = Performance {
            duration: rec.duration,
            length: rec.length,
            tau,
            theta: rec.duration + tau * rec.length as f64,
            switches: rec.switches,
            distance: rec.distance,
        };
        Execution {
            outcome: Some(outcome),
            message,
            performance,
            final_state: self.env[..self.m.model.dim()].to_vec(),
            final_time: self.time,
            events: std::mem::take(&mut rec.events),
            trajectory: std::mem::take(&mut rec.traj),
            planner: None,
            machines: Vec::new(),
        }
    }

    /// Ends a planner's plan without reaching its goal, for a reason it states
    /// (the goal is unreachable, a bound on partial plans was hit): the outcome
    /// is `completed` — the plan ran out — with `message` saying why, not an
    /// engine `error`.
    pub fn give_up(&mut self, message: impl Into<String>) {
        if self.stop.is_none() && self.note.is_none() {
            self.note = Some(message.into());
        }
    }

    /// Whether a planner gave up (see [`Ksm::give_up`]).
    pub fn gave_up(&self) -> Option<&str> {
        self.note.as_deref()
    }

    /// Ends the mission with an engine or planner error (planners use this
    /// when they cannot go on).
    pub fn abort(&mut self, message: impl Into<String>) {
        if self.stop.is_none() {
            self.stop = Some(Stop {
                level: Level::Mission,
                cause: Cause::Error(message.into()),
            });
        }
    }
}
