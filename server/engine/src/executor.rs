//! The kinetic state machine executing a plan: eq. (2) with the interrupt
//! hierarchy of §6.2-§6.3 (Fig. 6.5).
//!
//! An atom started at `t0` inside behavior B inside partial plan P runs
//! `x' = f(x) + G(x)(α∘U)` while all of these hold: ξ^a and `t - t0 < βT^a`
//! (level 0); ξ^b ∧ CIV_B and `t - t_B < T^b` (level 1); ξ^p and
//! `t - t_P < T^p` (level 2). The first to fail ends the atom; the highest
//! level wins, and at one level an interrupt wins over a timer. Timers are not
//! interrupts. The integrator (fixed-step RK4) steps exactly onto every timer
//! expiry, sensor sample instant and scheduled CIV change, and locates every
//! interrupt instant inside the step by bisection to [`LOCATE_TOL`] seconds,
//! ending the atom at the first instant where the condition has flipped.

use super::document::{Mission, Planner};
use super::expr::Expr;
use super::geometry::Point;
use super::language::{Goal, PartialPlan, ScaledAtom};
use super::waypoints::wrap;
use mdle_wire::doc::{Event, Execution, NodeKind, Outcome, Performance, Reason};
use std::collections::{HashMap, VecDeque};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Mutex;
use std::time::Instant;

/// Interrupt instants are located to this many seconds (SPEC §5 asks for
/// 1e-9; a tenth of it keeps a sliding-mode chatter's atoms well under the Zeno
/// guard's 1e-6 s / 1000 starts, so that chattering is caught as Zeno).
pub const LOCATE_TOL: f64 = 1e-10;
/// More than this many atom starts within [`ZENO_WINDOW`] is a Zeno execution.
pub const ZENO_STARTS: usize = 1000;
/// See [`ZENO_STARTS`].
pub const ZENO_WINDOW: f64 = 1e-6;

/// Hard caps of the server on one simulation (every loop is bounded).
#[derive(Clone, Debug)]
pub struct Limits {
    /// Cap on simulated time, s, whatever the mission's `max_time` says.
    pub max_time: f64,
    /// Cap on integration steps.
    pub max_steps: u64,
    /// Cap on trajectory samples kept (the interval is widened to fit).
    pub max_samples: usize,
    /// Cap on events kept (further events still count in the measures).
    pub max_events: usize,
    /// Wall-clock deadline, checked inside the simulation loop.
    pub deadline: Option<Instant>,
}

impl Default for Limits {
    fn default() -> Self {
        Limits {
            max_time: 1_000_000.0,
            max_steps: super::document::MAX_STEPS,
            max_samples: 20_000,
            max_events: 200_000,
            deadline: None,
        }
    }
}

/// Directed control of a running mission (§6.3): cancellation and live changes
/// of the control interrupt vector. Shared between the runner and the service.
#[derive(Debug, Default)]
pub struct Control {
    cancelled: AtomicBool,
    civ: Mutex<Vec<(String, bool)>>,
}

impl Control {
    /// A control with nothing requested.
    pub fn new() -> Self {
        Self::default()
    }
    /// Asks the simulation to stop; it ends with outcome `cancelled`.
    pub fn cancel(&self) {
        self.cancelled.store(true, Ordering::Relaxed);
    }
    /// Whether cancellation was requested.
    pub fn is_cancelled(&self) -> bool {
        self.cancelled.load(Ordering::Relaxed)
    }
    /// Sets the CIV entry of `behavior` at the current simulated time.
    pub fn set_civ(&self, behavior: &str, value: bool) {
        self.civ
            .lock()
            .unwrap_or_else(|e| e.into_inner())
            .push((behavior.to_string(), value));
    }
    /// Takes the live CIV changes requested since the last call.
    pub fn take_civ(&self) -> Vec<(String, bool)> {
        std::mem::take(&mut *self.civ.lock().unwrap_or_else(|e| e.into_inner()))
    }
}

/// Receives progress while a mission runs (for Server-Sent Events).
pub trait Observer {
    /// A node ended.
    fn on_event(&mut self, _event: &Event) {}
    /// Simulated time advanced (called every few hundred steps).
    fn on_progress(&mut self, _time: f64, _state: &[f64]) {}
}

/// An observer that ignores everything.
pub struct NoObserver;
impl Observer for NoObserver {}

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
    /// Endless chattering.
    Zeno,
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

struct PpFrame<'a> {
    xi: &'a Expr,
    deadline: f64,
    goal: Option<Goal>,
}

struct BFrame<'a> {
    xi: Option<&'a Expr>,
    civ: Option<usize>,
    deadline: f64,
}

struct AFrame<'a> {
    sa: &'a ScaledAtom,
    start: f64,
    deadline: f64,
    needs_sensors: bool,
    needs_signals: bool,
}

#[derive(Default)]
struct Frames<'a> {
    pp: Option<PpFrame<'a>>,
    b: Option<BFrame<'a>>,
    a: Option<AFrame<'a>>,
}

/// Per-sensor sampling state.
struct SensorHold {
    rate: Option<f64>,
    /// Index k of the next sample instant k / rate.
    next_k: f64,
    /// Held readings.
    held: Vec<f64>,
}

impl SensorHold {
    fn next_sample(&self) -> f64 {
        match self.rate {
            Some(r) => self.next_k / r,
            None => f64::INFINITY,
        }
    }
}

/// The running simulation: state, clock, records. Planners drive it one
/// partial plan at a time with [`Sim::run_partial_plan`].
pub struct Sim<'m> {
    m: &'m Mission,
    limits: &'m Limits,
    control: &'m Control,
    observer: &'m mut dyn Observer,
    env: Vec<f64>,
    time: f64,
    end_time: f64,
    holds: Vec<SensorHold>,
    sensor_dep: Vec<bool>,
    signal_slot: Vec<bool>,
    civ_index: HashMap<String, usize>,
    civ_values: Vec<bool>,
    civ_cursor: usize,
    events: Vec<Event>,
    dropped_events: usize,
    traj: Vec<[f64; 4]>,
    traj_event: Vec<bool>,
    sample_interval: f64,
    next_traj: f64,
    steps: u64,
    starts: VecDeque<f64>,
    distance: f64,
    stop: Option<Stop>,
    length: usize,
    duration: f64,
    switches: usize,
    pending: Option<Stop>,
    k: [Vec<f64>; 4],
    x0: Vec<f64>,
    xs: Vec<f64>,
    u: Vec<f64>,
    wall_check: u32,
    note: Option<String>,
    seeded: bool,
    n_held: usize,
}

/// Runs a validated mission to its end.
pub fn run(
    mission: &Mission,
    limits: &Limits,
    control: &Control,
    observer: &mut dyn Observer,
) -> Execution {
    let mut sim = Sim::new(mission, limits, control, observer);
    let mut planner_report = None;
    if sim.begin() {
        match &mission.planner {
            None => {
                for (p, pp) in mission.plan.iter().enumerate() {
                    sim.run_partial_plan(p, pp);
                    if sim.is_over() {
                        break;
                    }
                }
                sim.settle();
            }
            Some(Planner::Pnmr(cfg)) => {
                planner_report = Some(super::pnmr::run(&mut sim, cfg));
            }
        }
    }
    sim.finish(planner_report)
}

impl<'m> Sim<'m> {
    /// A simulation at the mission's start state.
    pub fn new(
        m: &'m Mission,
        limits: &'m Limits,
        control: &'m Control,
        observer: &'m mut dyn Observer,
    ) -> Self {
        let n = m.model.dim();
        let mut env = vec![0.0; m.layout.n_slots];
        env[..n].copy_from_slice(&m.start);
        let mut sensor_dep = vec![false; m.layout.n_slots];
        let mut signal_slot = vec![false; m.layout.n_slots];
        for (i, s) in m.sensors.iter().enumerate() {
            let b = m.layout.sensor_base[i];
            for slot in sensor_dep.iter_mut().skip(b).take(s.value_count()) {
                *slot = true;
            }
        }
        if let Some(g) = m.layout.goal {
            for s in signal_slot.iter_mut().skip(g).take(4) {
                *s = true;
            }
        }
        for (slot, e) in &m.signals {
            signal_slot[*slot] = true;
            if e.reads().iter().any(|&r| sensor_dep[r]) {
                sensor_dep[*slot] = true;
            }
        }
        let mut holds: Vec<SensorHold> = m
            .sensors
            .iter()
            .map(|s| SensorHold {
                rate: s.rate,
                next_k: 0.0,
                held: vec![s.max_range; s.value_count()],
            })
            .collect();
        // A replay continues its source's samples: seed the held readings and
        // take the next sample at the next k / rate after the start.
        let n_held: usize = holds
            .iter()
            .filter(|h| h.rate.is_some())
            .map(|h| h.held.len())
            .sum();
        let mut seeded = false;
        if let Some(r) = m
            .doc
            .start_readings
            .as_ref()
            .filter(|r| r.len() == n_held && n_held > 0)
        {
            let mut it = r.iter();
            for h in holds.iter_mut() {
                if let Some(rate) = h.rate {
                    for v in h.held.iter_mut() {
                        *v = *it.next().unwrap_or(v);
                    }
                    h.next_k = (m.start_time * rate).floor() + 1.0;
                    while h.next_k / rate <= m.start_time {
                        h.next_k += 1.0;
                    }
                }
            }
            seeded = true;
        }
        let mut civ_index = HashMap::new();
        let mut civ_values = Vec::new();
        for name in m
            .plan
            .iter()
            .flat_map(|p| p.behaviors.iter().map(|b| b.name.clone()))
            .chain(m.civ.iter().map(|c| c.behavior.clone()))
        {
            civ_index.entry(name).or_insert_with(|| {
                civ_values.push(true);
                civ_values.len() - 1
            });
        }
        let time = m.start_time;
        let end_time = time + m.max_time.min(limits.max_time);
        let sample_interval = m.sample_interval.max(m.dt);
        Sim {
            m,
            limits,
            control,
            observer,
            env,
            time,
            end_time,
            holds,
            sensor_dep,
            signal_slot,
            civ_index,
            civ_values,
            civ_cursor: 0,
            events: Vec::new(),
            dropped_events: 0,
            traj: Vec::new(),
            traj_event: Vec::new(),
            sample_interval,
            next_traj: time,
            steps: 0,
            starts: VecDeque::with_capacity(ZENO_STARTS + 1),
            distance: 0.0,
            stop: None,
            length: 0,
            duration: 0.0,
            switches: 0,
            pending: None,
            k: std::array::from_fn(|_| vec![0.0; n]),
            x0: vec![0.0; n],
            xs: vec![0.0; n],
            u: vec![0.0; m.model.inputs.len()],
            wall_check: 0,
            note: None,
            seeded,
            n_held,
        }
    }

    /// The held readings of the sampled sensors, concatenated (None without any).
    fn held_readings(&self) -> Option<Vec<f64>> {
        (self.n_held > 0).then(|| {
            self.holds
                .iter()
                .filter(|h| h.rate.is_some())
                .flat_map(|h| h.held.iter().copied())
                .collect()
        })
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
        &self.events
    }

    /// Starts the mission: samples the sensors and checks the start state.
    /// Returns false when the mission is over at once (e.g. starts in collision).
    pub fn begin(&mut self) -> bool {
        self.apply_civ_schedule();
        let resample = !self.seeded;
        self.refresh(self.time, resample);
        self.sample(true);
        let frames = Frames::default();
        if let Some(s) = self.check(&frames, None) {
            self.stop = Some(s);
            return false;
        }
        true
    }

    // ----- evaluation ------------------------------------------------------

    /// Recomputes sensors (resampling those due), goal slots and signals at
    /// the current state and time.
    fn refresh(&mut self, atom_start: f64, resample: bool) {
        let m = self.m;
        let l = &m.layout;
        self.env[l.t] = self.time - atom_start;
        self.env[l.time] = self.time;
        let (x, y, th) = m.model.pose_of(&self.env);
        for (i, s) in m.sensors.iter().enumerate() {
            let b = l.sensor_base[i];
            let n = s.value_count();
            let h = &mut self.holds[i];
            match h.rate {
                None => s.read(&m.world, x, y, th, &mut self.env[b..b + n]),
                Some(rate) => {
                    if resample && self.time >= h.next_k / rate {
                        s.read(&m.world, x, y, th, &mut h.held);
                        h.next_k = (self.time * rate).floor() + 1.0;
                        while h.next_k / rate <= self.time {
                            h.next_k += 1.0;
                        }
                    }
                    self.env[b..b + n].copy_from_slice(&h.held);
                }
            }
        }
        self.goal_and_signals(x, y, th);
    }

    fn goal_and_signals(&mut self, x: f64, y: f64, th: f64) {
        let m = self.m;
        if let (Some(g), Some(b)) = (m.goal, m.layout.goal) {
            self.env[b] = g.x;
            self.env[b + 1] = g.y;
            self.env[b + 2] = (g.x - x).hypot(g.y - y);
            self.env[b + 3] = wrap((g.y - y).atan2(g.x - x) - th);
        }
        for (slot, e) in &m.signals {
            self.env[*slot] = e.eval(&self.env);
        }
    }

    /// `x' = f(x) + G(x)(α∘U)` at (`t`, `state`) into `out`.
    fn derivative(&mut self, a: &AFrame, t: f64, which: Buf, out: usize) {
        let m = self.m;
        let n = m.model.dim();
        {
            let src: &[f64] = match which {
                Buf::Xs => &self.xs,
                Buf::X0 => &self.x0,
            };
            self.env[..n].copy_from_slice(src);
        }
        let l = &m.layout;
        self.env[l.t] = t - a.start;
        self.env[l.time] = t;
        if a.needs_sensors || a.needs_signals {
            let (x, y, th) = m.model.pose_of(&self.env);
            if a.needs_sensors {
                for (i, s) in m.sensors.iter().enumerate() {
                    if s.rate.is_none() {
                        let b = l.sensor_base[i];
                        let c = s.value_count();
                        s.read(&m.world, x, y, th, &mut self.env[b..b + c]);
                    }
                }
            }
            self.goal_and_signals(x, y, th);
        }
        let atom = &a.sa.atom;
        match &atom.constant_u {
            Some(cu) => {
                for (i, (c, al)) in cu.iter().zip(&a.sa.alpha).enumerate() {
                    self.u[i] = c * al;
                }
            }
            None => {
                for (i, (e, al)) in atom.u.iter().zip(&a.sa.alpha).enumerate() {
                    self.u[i] = e.eval(&self.env) * al;
                }
            }
        }
        let (k, env, u) = (&mut self.k[out], &self.env, &self.u);
        m.model.derivative(env, u, k);
    }

    /// One RK4 step of size `h` from (`t0`, `x0`); the result is left in the
    /// state slots of the evaluation vector.
    fn rk4(&mut self, a: &AFrame, t0: f64, h: f64) {
        let n = self.m.model.dim();
        self.derivative(a, t0, Buf::X0, 0);
        for i in 0..n {
            self.xs[i] = self.x0[i] + 0.5 * h * self.k[0][i];
        }
        self.derivative(a, t0 + 0.5 * h, Buf::Xs, 1);
        for i in 0..n {
            self.xs[i] = self.x0[i] + 0.5 * h * self.k[1][i];
        }
        self.derivative(a, t0 + 0.5 * h, Buf::Xs, 2);
        for i in 0..n {
            self.xs[i] = self.x0[i] + h * self.k[2][i];
        }
        self.derivative(a, t0 + h, Buf::Xs, 3);
        for i in 0..n {
            self.env[i] = self.x0[i]
                + h / 6.0 * (self.k[0][i] + 2.0 * self.k[1][i] + 2.0 * self.k[2][i] + self.k[3][i]);
        }
    }

    // ----- conditions ------------------------------------------------------

    fn collided(&self, chord_from: Option<Point>) -> bool {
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
    fn in_goal(&self, g: &Goal, chord_from: Option<Point>) -> bool {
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

    /// The interrupt-type conditions (everything but timers and the CIV, which
    /// only change at step boundaries): true when one of them fails.
    fn interrupt_fails(&self, f: &Frames, chord_from: Option<Point>) -> bool {
        let env = &self.env;
        if self.collided(chord_from) || self.m.goal.is_some_and(|g| self.in_goal(&g, chord_from)) {
            return true;
        }
        if let Some(pp) = &f.pp {
            if pp.goal.is_some_and(|g| self.in_goal(&g, chord_from)) || !pp.xi.holds(env) {
                return true;
            }
        }
        if let Some(b) = &f.b {
            if b.xi.is_some_and(|xi| !xi.holds(env)) {
                return true;
            }
        }
        if let Some(a) = &f.a {
            if !a.sa.atom.xi.holds(env) {
                return true;
            }
        }
        false
    }

    /// The first failing condition, highest level first; at one level an
    /// interrupt wins over a timer.
    fn check(&self, f: &Frames, chord_from: Option<Point>) -> Option<Stop> {
        let stop = |level, cause| Some(Stop { level, cause });
        if let Some(p) = &self.pending {
            return Some(p.clone());
        }
        let env = &self.env;
        if self.collided(chord_from) {
            return stop(Level::Mission, Cause::Collision);
        }
        // A partial plan's own goal, entered at the same instant as the
        // mission's, is its own success (the mission ends right after it).
        let pp_goal =
            f.pp.as_ref()
                .and_then(|pp| pp.goal)
                .is_some_and(|g| self.in_goal(&g, chord_from));
        if !pp_goal && self.m.goal.is_some_and(|g| self.in_goal(&g, chord_from)) {
            return stop(Level::Mission, Cause::Goal);
        }
        if self.time >= self.end_time {
            return stop(Level::Mission, Cause::MaxTime);
        }
        if let Some(pp) = &f.pp {
            if pp_goal {
                return stop(Level::PartialPlan, Cause::Goal);
            }
            if !pp.xi.holds(env) {
                return stop(Level::PartialPlan, Cause::Interrupt);
            }
            if self.time >= pp.deadline {
                return stop(Level::PartialPlan, Cause::Timer);
            }
        }
        if let Some(b) = &f.b {
            if b.civ.is_some_and(|i| !self.civ_values[i]) {
                return stop(Level::Behavior, Cause::Inhibited);
            }
            if b.xi.is_some_and(|xi| !xi.holds(env)) {
                return stop(Level::Behavior, Cause::Interrupt);
            }
            if self.time >= b.deadline {
                return stop(Level::Behavior, Cause::Timer);
            }
        }
        if let Some(a) = &f.a {
            if !a.sa.atom.xi.holds(env) {
                return stop(Level::Atom, Cause::Interrupt);
            }
            if self.time >= a.deadline {
                return stop(Level::Atom, Cause::Timer);
            }
        }
        None
    }

    // ----- directed control, caps ------------------------------------------

    fn apply_civ_schedule(&mut self) {
        let m = self.m;
        while let Some(c) = m.civ.get(self.civ_cursor) {
            if c.at > self.time {
                break;
            }
            let i = self.civ_slot(&c.behavior);
            self.civ_values[i] = c.value;
            self.civ_cursor += 1;
        }
    }

    fn civ_slot(&mut self, name: &str) -> usize {
        if let Some(&i) = self.civ_index.get(name) {
            return i;
        }
        self.civ_values.push(true);
        self.civ_index
            .insert(name.to_string(), self.civ_values.len() - 1);
        self.civ_values.len() - 1
    }

    /// Polls cancellation, live CIV changes and the wall-clock deadline.
    fn poll(&mut self) {
        if self.pending.is_some() {
            return;
        }
        if self.control.is_cancelled() {
            self.pending = Some(Stop {
                level: Level::Mission,
                cause: Cause::Cancelled,
            });
            return;
        }
        for (name, v) in self.control.take_civ() {
            let i = self.civ_slot(&name);
            self.civ_values[i] = v;
        }
        if let Some(d) = self.limits.deadline {
            if Instant::now() >= d {
                self.pending = Some(Stop {
                    level: Level::Mission,
                    cause: Cause::Error(
                        "the wall-clock limit of the simulation was reached".into(),
                    ),
                });
            }
        }
    }

    // ----- records -----------------------------------------------------------

    fn sample(&mut self, event: bool) {
        let (x, y, th) = self.pose();
        let row = [self.time, x, y, th];
        if let Some(last) = self.traj.last() {
            if last[0] == row[0] && last[1] == row[1] && last[2] == row[2] {
                if event {
                    if let Some(e) = self.traj_event.last_mut() {
                        *e = true;
                    }
                }
                return;
            }
        }
        self.traj.push(row);
        self.traj_event.push(event);
        if !event {
            self.next_traj = self.time + self.sample_interval;
        }
        if self.traj.len() > self.limits.max_samples {
            self.thin();
        }
    }

    /// Halves the periodic samples (event instants are kept) and doubles the interval.
    fn thin(&mut self) {
        let mut keep = true;
        let mut out = Vec::with_capacity(self.traj.len());
        let mut out_e = Vec::with_capacity(self.traj.len());
        let last = self.traj.len() - 1;
        for (i, (row, ev)) in self.traj.iter().zip(&self.traj_event).enumerate() {
            if *ev || i == 0 || i == last {
                out.push(*row);
                out_e.push(*ev);
            } else {
                if keep {
                    out.push(*row);
                    out_e.push(false);
                }
                keep = !keep;
            }
        }
        if out.len() > self.limits.max_samples {
            // Too many event instants: keep every other one too.
            let n = out.len();
            let mut o2 = Vec::new();
            let mut e2 = Vec::new();
            for (i, (r, e)) in out.into_iter().zip(out_e).enumerate() {
                if i % 2 == 0 || i == n - 1 {
                    o2.push(r);
                    e2.push(e);
                }
            }
            out = o2;
            out_e = e2;
        }
        self.traj = out;
        self.traj_event = out_e;
        self.sample_interval *= 2.0;
    }

    #[allow(clippy::too_many_arguments)]
    fn event(
        &mut self,
        kind: NodeKind,
        name: &str,
        path: Vec<usize>,
        pp_pass: usize,
        start: f64,
        reason: Reason,
        level: Option<u8>,
        atom: Option<&ScaledAtom>,
        start_state: Option<Vec<f64>>,
        start_readings: Option<Vec<f64>>,
    ) {
        let end_state = start_state.as_ref().map(|_| self.state().to_vec());
        let start_readings = start_readings.filter(|_| start_state.is_some());
        let ev = Event {
            kind,
            name: name.to_string(),
            path,
            pp_pass,
            start,
            end: self.time,
            reason,
            level,
            alpha: atom.map(|a| a.alpha.clone()),
            beta: atom.map(|a| a.beta),
            start_state,
            end_state,
            start_readings,
        };
        self.observer.on_event(&ev);
        self.sample(true);
        if self.events.len() < self.limits.max_events {
            self.events.push(ev);
        } else {
            self.dropped_events += 1;
        }
    }

    /// Reason and level recorded on a node of `own` level ended by `stop`.
    fn reason_for(own: Level, stop: &Stop) -> (Reason, Option<u8>) {
        if stop.level == own {
            let r = match &stop.cause {
                Cause::Interrupt => Reason::Interrupt,
                Cause::Timer => Reason::Timer,
                Cause::Inhibited => Reason::Inhibited,
                Cause::Goal => Reason::Goal,
                _ => Reason::Parent,
            };
            return (r, Some(own as u8));
        }
        match (&stop.level, &stop.cause) {
            (Level::Mission, Cause::Collision) => (Reason::Collision, None),
            (Level::Mission, Cause::MaxTime) => (Reason::MaxTime, None),
            (Level::Mission, Cause::Goal) => (Reason::Goal, None),
            (Level::Mission, _) => (Reason::Parent, None),
            (l, _) => (Reason::Parent, Some(*l as u8)),
        }
    }

    // ----- the hierarchy -----------------------------------------------------

    /// Runs partial plan `pp` as the `p`-th of the plan. Returns how it ended.
    pub fn run_partial_plan(&mut self, p: usize, pp: &PartialPlan) -> PartialPlanEnd {
        let start = self.time;
        let start_state = self.state().to_vec();
        let start_readings = self.held_readings();
        self.length += pp.length();
        let mut f = Frames {
            pp: Some(PpFrame {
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
            if let Some(s) = self.check(&f, None) {
                break 'outer s;
            }
            for (b, beh) in pp.behaviors.iter().enumerate() {
                if let Some(s) = self.run_behavior(&mut f, p, b, pass, beh) {
                    break 'outer s;
                }
            }
            if !pp.repeat {
                // Its behaviors ran out.
                let end = self.check(&f, None);
                match end {
                    Some(s) if s.level >= Level::PartialPlan => break 'outer s,
                    _ => {
                        self.event(
                            NodeKind::PartialPlan,
                            &pp.name,
                            vec![p, 0],
                            pass,
                            start,
                            Reason::Completed,
                            None,
                            None,
                            Some(start_state),
                            start_readings,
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
                self.event(
                    NodeKind::PartialPlan,
                    &pp.name,
                    vec![p, 0],
                    pass,
                    start,
                    Reason::Stalled,
                    Some(2),
                    None,
                    Some(start_state),
                    start_readings,
                );
                return PartialPlanEnd {
                    reason: Reason::Stalled,
                    level: Some(2),
                    mission_over: false,
                };
            }
            pass += 1;
        };
        let (reason, level) = Self::reason_for(Level::PartialPlan, &outcome);
        self.event(
            NodeKind::PartialPlan,
            &pp.name,
            vec![p, 0],
            pass,
            start,
            reason,
            level,
            None,
            Some(start_state),
            start_readings,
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
        beh: &'a super::language::Behavior,
    ) -> Option<Stop> {
        let start = self.time;
        let start_state = self.state().to_vec();
        let start_readings = self.held_readings();
        let civ = Some(self.civ_slot(&beh.name));
        f.b = Some(BFrame {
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
            if let Some(s) = self.check(f, None) {
                if s.level == Level::Behavior {
                    break 'outer Ok(Self::reason_for(Level::Behavior, &s));
                }
                break 'outer Err(s);
            }
            for (a, sa) in beh.word.iter().enumerate() {
                let s = self.run_atom(f, p, b, a, pass, pp_pass, sa);
                match s.level {
                    Level::Atom => {}
                    Level::Behavior => break 'outer Ok(Self::reason_for(Level::Behavior, &s)),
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
                let (r, l) = Self::reason_for(Level::Behavior, &s);
                (r, l, Some(s))
            }
        };
        self.duration += self.time - start;
        self.event(
            NodeKind::Behavior,
            &beh.name,
            vec![p, b, pp_pass],
            pp_pass,
            start,
            reason,
            level,
            None,
            Some(start_state),
            start_readings,
        );
        ret
    }

    /// Runs one scaled atom until a condition of any level fails; returns that stop.
    #[allow(clippy::too_many_arguments)]
    fn run_atom<'a>(
        &mut self,
        f: &mut Frames<'a>,
        p: usize,
        b: usize,
        a: usize,
        b_pass: usize,
        pp_pass: usize,
        sa: &'a ScaledAtom,
    ) -> Stop {
        let start = self.time;
        let path = vec![p, b, a, b_pass];
        // Zeno guard: too many atom starts in too short a time.
        self.starts.push_back(start);
        if self.starts.len() > ZENO_STARTS {
            let first = self.starts.pop_front().unwrap_or(start);
            if start - first < ZENO_WINDOW {
                self.pending = Some(Stop {
                    level: Level::Mission,
                    cause: Cause::Zeno,
                });
            }
        }
        self.poll();
        let reads = sa.atom.u.iter().flat_map(|e| e.reads().iter().copied());
        let (mut needs_sensors, mut needs_signals) = (false, false);
        for r in reads {
            needs_sensors |= self.sensor_dep[r];
            needs_signals |= self.signal_slot[r];
        }
        f.a = Some(AFrame {
            sa,
            start,
            deadline: start + sa.timer(),
            needs_sensors,
            needs_signals,
        });
        self.refresh(start, false);
        // Skipped: ξ^a already false when it would start.
        if let Some(s) = self.check(f, None) {
            f.a = None;
            if s.level == Level::Atom && s.cause == Cause::Interrupt {
                self.event(
                    NodeKind::Atom,
                    &sa.atom.name,
                    path,
                    pp_pass,
                    start,
                    Reason::Skipped,
                    Some(0),
                    Some(sa),
                    None,
                    None,
                );
                return s;
            }
            if s.level == Level::Atom {
                // A zero timer: it ran for no time.
                self.switches += 1;
                self.event(
                    NodeKind::Atom,
                    &sa.atom.name,
                    path,
                    pp_pass,
                    start,
                    Reason::Timer,
                    Some(0),
                    Some(sa),
                    None,
                    None,
                );
            }
            return s;
        }
        self.switches += 1;
        self.sample(true);
        let stop = self.integrate(f);
        f.a = None;
        let (reason, level) = Self::reason_for(Level::Atom, &stop);
        self.event(
            NodeKind::Atom,
            &sa.atom.name,
            path,
            pp_pass,
            start,
            reason,
            level,
            Some(sa),
            None,
            None,
        );
        stop
    }

    /// The next instant the integrator must land on exactly.
    fn next_breakpoint(&self, f: &Frames) -> f64 {
        let mut bp = self.end_time;
        let mut take = |v: f64| {
            if v > self.time && v < bp {
                bp = v;
            }
        };
        if let Some(a) = &f.a {
            take(a.deadline);
        }
        if let Some(b) = &f.b {
            take(b.deadline);
        }
        if let Some(pp) = &f.pp {
            take(pp.deadline);
        }
        for h in &self.holds {
            take(h.next_sample());
        }
        if let Some(c) = self.m.civ.get(self.civ_cursor) {
            take(c.at);
        }
        bp
    }

    /// Integrates the current atom until a condition fails.
    fn integrate(&mut self, f: &Frames) -> Stop {
        let m = self.m;
        let n = m.model.dim();
        let dt = m.dt;
        let a = f.a.as_ref().expect("integrate runs inside an atom");
        let a_start = a.start;
        loop {
            self.steps += 1;
            if self.steps > self.limits.max_steps {
                self.pending = Some(Stop {
                    level: Level::Mission,
                    cause: Cause::Error(format!(
                        "the server's cap of {} integration steps was reached",
                        self.limits.max_steps
                    )),
                });
            }
            self.wall_check = self.wall_check.wrapping_add(1);
            if self.wall_check.is_multiple_of(16) {
                // Cancellation, live CIV changes (at most 16 steps late) and the deadline.
                self.poll();
            }
            if self.wall_check.is_multiple_of(256) {
                let (t, st) = (self.time, self.env[..n].to_vec());
                self.observer.on_progress(t, &st);
            }
            if let Some(p) = &self.pending {
                return p.clone();
            }
            let bp = self.next_breakpoint(f);
            let remaining = bp - self.time;
            let (h, snap) = if remaining <= dt * (1.0 + 1e-6) {
                (remaining, true)
            } else {
                (dt, false)
            };
            let t0 = self.time;
            self.x0.copy_from_slice(&self.env[..n]);
            let (x0p, y0p, _) = m.model.pose_of(&self.x0);
            let chord_from = Point::new(x0p, y0p);
            self.rk4(a, t0, h);
            if !self.env[..n].iter().all(|v| v.is_finite()) {
                self.env[..n].copy_from_slice(&self.x0);
                self.refresh(a_start, false);
                self.pending = Some(Stop {
                    level: Level::Mission,
                    cause: Cause::Error(format!(
                        "the state became non-finite in the step after t = {t0} (atom `{}`): the last finite state is kept",
                        a.sa.atom.name
                    )),
                });
                return self.pending.clone().expect("just set");
            }
            let t_end = if snap { bp } else { t0 + h };
            self.time = t_end;
            // Sampled sensors due at t_end take their new reading there; the
            // continuous conditions are first judged with the held samples.
            let resample_due = self.holds.iter().any(|h| h.next_sample() <= t_end);
            self.refresh(a_start, !resample_due);
            let mut fails = self.interrupt_fails(f, Some(chord_from));
            let mut located = false;
            if fails {
                // Locate the first instant inside (t0, t_end] where one fails.
                let (mut lo, mut hi) = (0.0f64, h);
                while hi - lo > LOCATE_TOL {
                    let mid = 0.5 * (lo + hi);
                    if mid <= lo || mid >= hi {
                        break;
                    }
                    self.rk4(a, t0, mid);
                    self.time = t0 + mid;
                    self.refresh(a_start, false);
                    if self.interrupt_fails(f, Some(chord_from)) {
                        hi = mid;
                    } else {
                        lo = mid;
                    }
                }
                if hi < h {
                    self.rk4(a, t0, hi);
                    self.time = t0 + hi;
                    self.refresh(a_start, false);
                    located = true;
                } else {
                    self.rk4(a, t0, h);
                    self.time = t_end;
                }
            }
            if !located {
                self.time = t_end;
                let civ_due = m.civ.get(self.civ_cursor).is_some_and(|c| c.at <= t_end);
                self.apply_civ_schedule();
                if resample_due || fails || civ_due {
                    self.refresh(a_start, true);
                    fails = fails || self.interrupt_fails(f, Some(chord_from));
                }
            }
            let (x, y, _) = self.pose();
            self.distance += (x - x0p).hypot(y - y0p);
            if self.time >= self.next_traj {
                self.sample(false);
            }
            let stop = if fails {
                self.check(f, Some(chord_from))
            } else {
                self.check_timers(f)
            };
            if let Some(s) = stop {
                return s;
            }
        }
    }

    /// [`Sim::check`] when no interrupt-type condition fails: timers, the CIV,
    /// the mission's caps.
    fn check_timers(&self, f: &Frames) -> Option<Stop> {
        let stop = |level, cause| Some(Stop { level, cause });
        if let Some(p) = &self.pending {
            return Some(p.clone());
        }
        if self.time >= self.end_time {
            return stop(Level::Mission, Cause::MaxTime);
        }
        if f.pp.as_ref().is_some_and(|pp| self.time >= pp.deadline) {
            return stop(Level::PartialPlan, Cause::Timer);
        }
        if let Some(b) = &f.b {
            if b.civ.is_some_and(|i| !self.civ_values[i]) {
                return stop(Level::Behavior, Cause::Inhibited);
            }
            if self.time >= b.deadline {
                return stop(Level::Behavior, Cause::Timer);
            }
        }
        if f.a.as_ref().is_some_and(|a| self.time >= a.deadline) {
            return stop(Level::Atom, Cause::Timer);
        }
        None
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

    /// Ends the simulation and builds the report.
    pub fn finish(mut self, planner: Option<serde_json::Value>) -> Execution {
        self.sample(true);
        let (outcome, mut message) = match &self.stop {
            None => (Outcome::Completed, self.note.clone()),
            Some(s) => match &s.cause {
                Cause::Collision => (Outcome::Collision, Some("the robot touched an obstacle".to_string())),
                Cause::Goal => (Outcome::GoalReached, None),
                Cause::MaxTime => (Outcome::MaxTime, Some(format!("mission time reached {}", self.time))),
                Cause::Cancelled => (Outcome::Cancelled, None),
                Cause::Zeno => (
                    Outcome::Zeno,
                    Some(format!("more than {ZENO_STARTS} atom starts within {ZENO_WINDOW} s: endless chattering")),
                ),
                Cause::Error(msg) => (Outcome::Error, Some(msg.clone())),
                _ => (Outcome::Error, Some("unexpected mission-level stop".into())),
            },
        };
        if self.dropped_events > 0 {
            let note = format!(
                "{} events beyond the cap of {} were not kept",
                self.dropped_events, self.limits.max_events
            );
            message = Some(match message {
                Some(m) => format!("{m}; {note}"),
                None => note,
            });
        }
        let tau = self.m.tau;
        if self.m.planner.is_none() {
            // |Γ| of a written plan: as written, whether or not every partial plan ran.
            self.length = self.m.plan.iter().map(PartialPlan::length).sum();
        }
        let performance = Performance {
            duration: self.duration,
            length: self.length,
            tau,
            theta: self.duration + tau * self.length as f64,
            switches: self.switches,
            distance: self.distance,
        };
        Execution {
            outcome: Some(outcome),
            message,
            performance,
            final_state: self.state().to_vec(),
            final_time: self.time,
            events: std::mem::take(&mut self.events),
            trajectory: std::mem::take(&mut self.traj),
            planner,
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

    /// Whether a planner gave up (see [`Sim::give_up`]).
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

#[derive(Clone, Copy)]
enum Buf {
    X0,
    Xs,
}
