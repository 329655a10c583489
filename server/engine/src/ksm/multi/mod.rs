//! Several kinetic state machines on one clock as one hybrid system (§6.3):
//! the motor system drives every machine of a mission with `machines`, and
//! where one depends on another, dummy atoms (zero input) wait on interrupt
//! functions the others activate (`a.done`, `a.pp`, `a.x`).
//!
//! One fixed-step RK4 integrates every running machine together (a control
//! law reading `lead.x` sees the leader's stage state), landing exactly on
//! every machine's breakpoints (timers, sensor samples, CIV changes) and
//! locating by one bisection the first instant a located condition of any
//! machine fails — an interrupt, a goal, a collision with the world or with
//! another machine's disk — so every machine's switch is located across
//! machines exactly as within one. At an instant, machines whose conditions
//! failed walk their plans (zero-time transitions, see [`run`]); their new
//! `pp` and `done` are seen by the others within the same instant, until no
//! condition fails. The Zeno rule, the step cap and the caps on events and
//! samples hold for the whole mission.

mod planned;
mod run;
mod sense;

use super::control::{Caps, Control, Observer};
use super::integrator::LOCATE_TOL;
use super::{Cause, Level, Stop};
use crate::angle::wrap;
use crate::document::{ForeignValue, Machine, Mission};
use crate::geometry::Point;
use mdle_wire::doc::{Execution, MachineExecution, Outcome, Performance};
use run::{Next, Run};
use sense::{Disk, Which};
use std::time::Instant;

/// Progress is reported every this many joint steps.
const PROGRESS_EVERY: u64 = 256;
/// Cancellation, live CIV changes and the deadline are polled every this many steps.
const POLL_EVERY: u64 = 16;
/// Rounds of zero-time transitions at one instant before the mission is
/// judged to chatter (each round at least one machine's node ends).
const MAX_ROUNDS: usize = 10_000;

/// The hybrid system of a mission's machines.
pub struct Hybrid<'m> {
    runs: Vec<Run<'m>>,
    caps: &'m Caps,
    control: &'m Control,
    observer: &'m mut dyn Observer,
    dt: f64,
    time: f64,
    end_time: f64,
    steps: u64,
    /// A mission-wide stop decided between checks.
    pending: Option<Stop>,
    /// The mission's stop, once over.
    stop: Option<Stop>,
    /// Who touched whom (a collision's message).
    contact: Option<String>,
    /// The disks, refreshed with the states.
    disks: Vec<Disk>,
    /// Whether another machine reads machine i's sensors.
    sensors_read: Vec<bool>,
    /// The partial plans the planner machines handed over.
    store: &'m planned::PlanStore,
}

/// Runs a validated mission with `machines` to its end.
pub fn simulate(
    mission: &Mission,
    caps: &Caps,
    control: &Control,
    observer: &mut dyn Observer,
) -> Execution {
    let store = planned::PlanStore::default();
    planned::with_planners(mission, |links| {
        let mut h = Hybrid::new(&mission.machines, caps, control, observer, mission, &store);
        h.attach(links);
        h.run();
        h.finish(mission)
    })
}

impl<'m> Hybrid<'m> {
    fn new(
        machines: &'m [Machine],
        caps: &'m Caps,
        control: &'m Control,
        observer: &'m mut dyn Observer,
        mission: &'m Mission,
        store: &'m planned::PlanStore,
    ) -> Self {
        let n = machines.len().max(1);
        // The caps on kept events and samples are shared by the machines.
        let (samples, events) = (
            (caps.max_samples / n).max(64),
            (caps.max_events / n).max(64),
        );
        let runs: Vec<Run> = machines
            .iter()
            .map(|m| Run::new(&m.name, &m.mission, samples, events))
            .collect();
        let mut sensors_read = vec![false; runs.len()];
        for m in machines {
            for f in &m.mission.foreign {
                if let ForeignValue::Slot(s) = f.value {
                    if s >= machines[f.machine].mission.layout.n_state {
                        sensors_read[f.machine] = true;
                    }
                }
            }
        }
        let time = mission.start_time;
        Hybrid {
            runs,
            caps,
            control,
            observer,
            dt: mission.dt,
            time,
            end_time: time + mission.max_time.min(caps.max_time),
            steps: 0,
            pending: None,
            stop: None,
            contact: None,
            disks: Vec::new(),
            sensors_read,
            store,
        }
    }

    // -----------------------------------------------------------------------
    // Reading: disks, sensors, foreign slots, signals
    // -----------------------------------------------------------------------

    fn update_disks(&mut self) {
        self.disks.clear();
        for (i, r) in self.runs.iter().enumerate() {
            let (x, y, _) = r.pose();
            self.disks.push(Disk {
                c: Point::new(x, y),
                r: r.m.radius,
                owner: i,
            });
        }
    }

    /// Reads machine i's sensors (continuous ones; sampled ones when due and
    /// `resample`) at its current state.
    fn read_sensors(&mut self, i: usize, resample: bool) {
        let disks = &self.disks;
        let r = &mut self.runs[i];
        let m = r.m;
        let (x, y, th) = m.model.pose_of(&r.env);
        let time = self.time;
        for (k, s) in m.sensors.iter().enumerate() {
            let b = m.layout.sensor_base[k];
            let n = s.value_count();
            let h = &mut r.sensing.holds[k];
            match h.rate {
                None => {
                    s.read(&m.world, x, y, th, &mut r.env[b..b + n]);
                    sense::with_disks(s, x, y, th, disks, i, &mut r.env[b..b + n]);
                }
                Some(_) => {
                    if resample && time >= h.next_sample() {
                        s.read(&m.world, x, y, th, &mut h.held);
                        sense::with_disks(s, x, y, th, disks, i, &mut h.held);
                        h.advance_past(time);
                    }
                    r.env[b..b + n].copy_from_slice(&h.held);
                }
            }
        }
    }

    /// Fills machine i's foreign slots, goal identifiers and signals.
    fn derived(&mut self, i: usize) {
        let m = self.runs[i].m;
        for f in &m.foreign {
            let v = match f.value {
                ForeignValue::Slot(s) => self.runs[f.machine].env[s],
                ForeignValue::Pp => self.runs[f.machine].pp_value(),
                ForeignValue::Done => self.runs[f.machine].done_value(),
            };
            self.runs[i].env[f.slot] = v;
        }
        let r = &mut self.runs[i];
        let (x, y, th) = m.model.pose_of(&r.env);
        if let (Some(g), Some(b)) = (m.goal, m.layout.goal) {
            r.env[b] = g.x;
            r.env[b + 1] = g.y;
            r.env[b + 2] = (g.x - x).hypot(g.y - y);
            r.env[b + 3] = wrap((g.y - y).atan2(g.x - x) - th);
        }
        for (slot, e) in &m.signals {
            r.env[*slot] = e.eval(&r.env);
        }
    }

    /// Recomputes every machine's readings at the current states and time.
    fn refresh_all(&mut self, resample: bool) {
        self.update_disks();
        for i in 0..self.runs.len() {
            let l = &self.runs[i].m.layout;
            let (lt, ltime) = (l.t, l.time);
            let start = self.runs[i].f.a.as_ref().map_or(self.time, |a| a.start);
            self.runs[i].env[lt] = self.time - start;
            self.runs[i].env[ltime] = self.time;
            self.read_sensors(i, resample);
        }
        for i in 0..self.runs.len() {
            self.derived(i);
        }
    }

    // -----------------------------------------------------------------------
    // Mission-wide rows: pending, collisions
    // -----------------------------------------------------------------------

    /// The first contact of machine i with the world or another disk, at the
    /// current states (or along the step's chords from `chords`).
    fn contact_of(&self, i: usize, chords: Option<&[Point]>) -> Option<String> {
        let r = &self.runs[i];
        if r.hits_world(chords.map(|c| c[i])) {
            return Some(format!("machine `{}` touched an obstacle", r.name));
        }
        let me = self.disks[i];
        for d in &self.disks {
            if d.owner == i || me.r + d.r <= 0.0 {
                continue;
            }
            let reach = me.r + d.r;
            let touch = match chords {
                // The relative motion's chord against the sum of the radii.
                Some(c) => {
                    let a = c[i] - c[d.owner];
                    let b = me.c - d.c;
                    let ab = b - a;
                    let l2 = ab.norm_squared();
                    let s = if l2 > 0.0 {
                        (-a.dot(&ab) / l2).clamp(0.0, 1.0)
                    } else {
                        1.0
                    };
                    (a + ab * s).norm() <= reach
                }
                None => (me.c - d.c).norm() <= reach,
            };
            if touch {
                let (a, b) = (r.name, self.runs[d.owner].name);
                let (a, b) = if i < d.owner { (a, b) } else { (b, a) };
                return Some(format!("machines `{a}` and `{b}` touched"));
            }
        }
        None
    }

    /// The mission's rows for machine i: a pending stop, then a collision.
    fn mission_row(&self, i: usize, chords: Option<&[Point]>) -> Option<(Stop, Option<String>)> {
        if let Some(p) = &self.pending {
            return Some((p.clone(), None));
        }
        self.contact_of(i, chords).map(|msg| {
            (
                Stop {
                    level: Level::Mission,
                    cause: Cause::Collision,
                },
                Some(msg),
            )
        })
    }

    /// The first failing condition of running machine i.
    fn failing(
        &self,
        i: usize,
        chords: Option<&[Point]>,
        which: Which,
    ) -> Option<(Stop, Option<String>)> {
        if which != Which::Landed {
            if let Some(s) = self.mission_row(i, chords) {
                return Some(s);
            }
        } else if let Some(p) = &self.pending {
            return Some((p.clone(), None));
        }
        self.runs[i]
            .own_failing(
                self.time,
                self.time >= self.end_time,
                chords.map(|c| c[i]),
                which,
            )
            .map(|s| (s, None))
    }

    // -----------------------------------------------------------------------
    // The walk at an instant
    // -----------------------------------------------------------------------

    /// Lets every machine whose condition fails walk its plan at this
    /// instant, round after round, until none fails (each round's `pp` and
    /// `done` are seen by the next). `first` judges the first round (all
    /// rows, or the landed ones when nothing located failed).
    fn settle(&mut self, chords: Option<&[Point]>, first: Which) {
        let mut which = first;
        for _ in 0..MAX_ROUNDS {
            let mut moved = false;
            for i in 0..self.runs.len() {
                let stop = match &self.runs[i].next {
                    Next::Integrate => self.failing(i, chords, which).map(|(s, msg)| {
                        if msg.is_some() && self.contact.is_none() {
                            self.contact = msg;
                        }
                        s
                    }),
                    Next::Done => continue,
                    Next::Await => {
                        self.exchange(i);
                        moved = true;
                        if matches!(self.runs[i].next, Next::Done) {
                            continue;
                        }
                        None
                    }
                    _ => None,
                };
                if let Some(s) = stop {
                    if s.level == Level::Mission && s.cause != Cause::Goal && self.pending.is_none()
                    {
                        self.pending = Some(s.clone());
                    }
                    self.runs[i].next = Next::AfterAtom(s);
                } else if matches!(self.runs[i].next, Next::Integrate) {
                    continue;
                }
                moved = true;
                self.walk(i, chords);
            }
            if !moved {
                return;
            }
            which = Which::All;
            for i in 0..self.runs.len() {
                self.derived(i);
            }
        }
        self.pending.get_or_insert(Stop {
            level: Level::Mission,
            cause: Cause::Zeno(format!(
                "more than {MAX_ROUNDS} rounds of switches at t = {} without time advancing",
                self.time
            )),
        });
    }

    /// Walks machine i's plan at this instant.
    fn walk(&mut self, i: usize, chords: Option<&[Point]>) {
        self.derived(i);
        let pre = self.mission_row(i, chords).map(|(s, _)| s);
        let (time, max_time) = (self.time, self.time >= self.end_time);
        let stop_now = move |r: &Run| {
            pre.clone().or_else(|| {
                let which = Which::All;
                r.own_failing(time, max_time, None, which)
            })
        };
        let mut events = Vec::new();
        self.runs[i].walk(time, &stop_now, &mut events);
        let r = &mut self.runs[i];
        if let Some(p) = r.pending.take() {
            self.pending.get_or_insert(p);
        }
        if matches!(r.next, Next::Integrate) {
            r.env[r.m.layout.t] = 0.0;
        }
        for e in &events {
            self.observer.on_machine_event(r.name, e);
        }
        if let Some(p) = r.planned.as_mut() {
            p.fresh.extend(events);
        }
    }

    // -----------------------------------------------------------------------
    // The joint integration
    // -----------------------------------------------------------------------

    /// The next instant the integrator must land on exactly.
    fn next_breakpoint(&self) -> f64 {
        let mut bp = self.end_time;
        let time = self.time;
        let mut take = |v: f64| {
            if v > time && v < bp {
                bp = v;
            }
        };
        for r in self.runs.iter().filter(|r| r.running()) {
            if let Some(a) = &r.f.a {
                take(a.deadline);
            }
            if let Some(b) = &r.f.b {
                take(b.deadline);
            }
            if let Some(pp) = &r.f.pp {
                take(pp.deadline);
            }
            for h in &r.sensing.holds {
                take(h.next_sample());
            }
            if let Some(at) = r.civ.next_change(r.m) {
                take(at);
            }
        }
        // A stopped machine's sampled sensors still sample (others may read them).
        for r in self.runs.iter().filter(|r| !r.running()) {
            for h in &r.sensing.holds {
                take(h.next_sample());
            }
        }
        bp
    }

    /// One stage of the joint RK4: every running machine's derivative at
    /// its stage state (in its state slots) and time `t`, into stage `out`.
    fn stage(&mut self, t: f64, out: usize) {
        let any_sensors = self
            .runs
            .iter()
            .any(|r| r.running() && r.f.a.as_ref().is_some_and(|a| a.needs_sensors));
        if any_sensors || !self.runs.iter().all(|r| r.m.foreign.is_empty()) {
            self.update_disks();
        }
        for i in 0..self.runs.len() {
            let r = &self.runs[i];
            let Some(a) = r.f.a.as_ref().filter(|_| r.running()) else {
                continue;
            };
            let read = a.needs_sensors || self.sensors_read[i];
            let (lt, ltime, start) = (r.m.layout.t, r.m.layout.time, a.start);
            self.runs[i].env[lt] = t - start;
            self.runs[i].env[ltime] = t;
            if read {
                let saved = self.time;
                self.time = t;
                self.read_sensors(i, false);
                self.time = saved;
            }
        }
        for i in 0..self.runs.len() {
            let r = &self.runs[i];
            let Some(a) = r.f.a.as_ref().filter(|_| r.running()) else {
                continue;
            };
            let atom = &a.sa.atom;
            if atom.constant_u.is_none() || a.needs_signals {
                self.derived(i);
            }
            let r = &mut self.runs[i];
            let a = r.f.a.as_ref().expect("a running atom");
            match &a.sa.atom.constant_u {
                Some(cu) => {
                    for (k, (c, al)) in cu.iter().zip(&a.sa.alpha).enumerate() {
                        r.u[k] = c * al;
                    }
                }
                None => {
                    for (k, (e, al)) in a.sa.atom.u.iter().zip(&a.sa.alpha).enumerate() {
                        r.u[k] = e.eval(&r.env) * al;
                    }
                }
            }
            let (kk, env, u) = (&mut r.k[out], &r.env, &r.u);
            r.m.model.derivative(env, u, kk);
        }
    }

    /// One joint RK4 step of size `h` from (`t0`, every `x0`); the results
    /// are left in the state slots.
    fn rk4(&mut self, t0: f64, h: f64) {
        let set = |runs: &mut [Run], from: Option<(usize, f64)>| {
            for r in runs.iter_mut().filter(|r| r.running()) {
                let n = r.m.model.dim();
                match from {
                    None => {
                        let x0 = std::mem::take(&mut r.x0);
                        r.env[..n].copy_from_slice(&x0);
                        r.x0 = x0;
                    }
                    Some((k, c)) => {
                        for j in 0..n {
                            r.xs[j] = r.x0[j] + c * r.k[k][j];
                        }
                        let xs = std::mem::take(&mut r.xs);
                        r.env[..n].copy_from_slice(&xs);
                        r.xs = xs;
                    }
                }
            }
        };
        set(&mut self.runs, None);
        self.stage(t0, 0);
        set(&mut self.runs, Some((0, 0.5 * h)));
        self.stage(t0 + 0.5 * h, 1);
        set(&mut self.runs, Some((1, 0.5 * h)));
        self.stage(t0 + 0.5 * h, 2);
        set(&mut self.runs, Some((2, h)));
        self.stage(t0 + h, 3);
        for r in self.runs.iter_mut().filter(|r| r.running()) {
            let n = r.m.model.dim();
            for j in 0..n {
                r.env[j] =
                    r.x0[j] + h / 6.0 * (r.k[0][j] + 2.0 * r.k[1][j] + 2.0 * r.k[2][j] + r.k[3][j]);
            }
        }
    }

    fn any_located_fails(&self, chords: &[Point]) -> bool {
        (0..self.runs.len())
            .filter(|&i| self.runs[i].running())
            .any(|i| self.failing(i, Some(chords), Which::Located).is_some())
    }

    /// Bisects (t0, t0 + h] for the first instant a located condition of
    /// any machine fails; leaves the states there and returns true when it
    /// lies inside the step.
    fn locate(&mut self, t0: f64, h: f64, chords: &[Point]) -> bool {
        let (mut lo, mut hi) = (0.0f64, h);
        while hi - lo > LOCATE_TOL {
            let mid = 0.5 * (lo + hi);
            if mid <= lo || mid >= hi {
                break;
            }
            self.rk4(t0, mid);
            self.time = t0 + mid;
            self.refresh_all(false);
            if self.any_located_fails(chords) {
                hi = mid;
            } else {
                lo = mid;
            }
        }
        if hi < h {
            self.rk4(t0, hi);
            self.time = t0 + hi;
            self.refresh_all(false);
            return true;
        }
        false
    }

    /// Polls cancellation, live CIV changes (`machine.behavior` or a
    /// behavior name of any machine) and the wall-clock deadline.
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
            match name.split_once('.') {
                Some((who, beh)) => {
                    if let Some(r) = self.runs.iter_mut().find(|r| r.name == who) {
                        r.civ.set(beh, v);
                    }
                }
                None => {
                    for r in self.runs.iter_mut() {
                        r.civ.set(&name, v);
                    }
                }
            }
        }
        if self.caps.deadline.is_some_and(|d| Instant::now() >= d) {
            self.pending = Some(Stop {
                level: Level::Mission,
                cause: Cause::Error("the wall-clock limit of the simulation was reached".into()),
            });
        }
    }

    /// Runs every machine until every plan ended or the mission stopped.
    fn run(&mut self) {
        for r in self.runs.iter_mut() {
            r.civ.apply_schedule(r.m, self.time);
        }
        self.refresh_all(true);
        for r in self.runs.iter_mut() {
            r.sample(self.time, true);
        }
        // The start: a collision at once ends the mission before any node.
        for i in 0..self.runs.len() {
            if let Some((s, msg)) = self.mission_row(i, None) {
                self.contact = msg;
                self.stop = Some(s);
                return;
            }
        }
        self.settle(None, Which::All);
        while self.runs.iter().any(Run::running) {
            self.step();
        }
        self.stop = self.pending.clone();
    }

    /// One joint integration step, its located instant and the walks there.
    fn step(&mut self) {
        self.steps += 1;
        // The cap counts machine-steps: every joint step integrates every machine.
        let cap = self.caps.max_steps / self.runs.len().max(1) as u64;
        if self.steps > cap {
            self.pending.get_or_insert(Stop {
                level: Level::Mission,
                cause: Cause::Error(format!(
                    "the server's cap of {} integration steps was reached ({cap} joint steps of {} machines)",
                    self.caps.max_steps,
                    self.runs.len()
                )),
            });
        }
        if self.steps.is_multiple_of(POLL_EVERY) {
            self.poll();
        }
        if self.steps.is_multiple_of(PROGRESS_EVERY) {
            for r in &self.runs {
                let atom = r.f.a.as_ref().map_or("", |a| a.sa.atom.name.as_str());
                self.observer.on_machine_progress(
                    r.name,
                    self.time,
                    &r.env[..r.m.model.dim()],
                    atom,
                );
            }
        }
        if self.pending.is_some() {
            self.settle(None, Which::All);
            return;
        }
        let bp = self.next_breakpoint();
        let remaining = bp - self.time;
        let (h, snap) = if remaining <= self.dt * (1.0 + 1e-6) {
            (remaining, true)
        } else {
            (self.dt, false)
        };
        let t0 = self.time;
        let mut chords = Vec::with_capacity(self.runs.len());
        for r in self.runs.iter_mut() {
            let n = r.m.model.dim();
            let x0 = r.env[..n].to_vec();
            r.x0.copy_from_slice(&x0);
            let (x, y, _) = r.pose();
            chords.push(Point::new(x, y));
        }
        self.rk4(t0, h);
        if let Some(r) = self
            .runs
            .iter_mut()
            .find(|r| r.running() && !r.env[..r.m.model.dim()].iter().all(|v| v.is_finite()))
        {
            let msg = format!(
                "the state of machine `{}` became non-finite in the step after t = {t0}: the last finite state is kept",
                r.name
            );
            for r in self.runs.iter_mut().filter(|r| r.running()) {
                let x0 = r.x0.clone();
                r.env[..x0.len()].copy_from_slice(&x0);
            }
            self.refresh_all(false);
            self.pending = Some(Stop {
                level: Level::Mission,
                cause: Cause::Error(msg),
            });
            self.settle(None, Which::All);
            return;
        }
        let t_end = if snap { bp } else { t0 + h };
        self.time = t_end;
        let resample_due = self.runs.iter().any(|r| r.sensing.due_by(t_end));
        self.refresh_all(!resample_due);
        let mut fails = self.any_located_fails(&chords);
        let mut located = false;
        if fails {
            located = self.locate(t0, h, &chords);
            if !located {
                self.rk4(t0, h);
                self.time = t_end;
            }
        }
        if !located {
            self.time = t_end;
            let mut civ_due = false;
            for r in self.runs.iter_mut() {
                civ_due |= r.civ.next_change(r.m).is_some_and(|at| at <= t_end);
                r.civ.apply_schedule(r.m, t_end);
            }
            if resample_due || fails || civ_due {
                self.refresh_all(true);
                fails = fails || self.any_located_fails(&chords);
            }
        }
        let time = self.time;
        for (i, r) in self.runs.iter_mut().enumerate() {
            if !r.running() {
                continue;
            }
            let (x, y, th) = r.pose();
            r.rec.distance += (x - chords[i].x).hypot(y - chords[i].y);
            if let Some(l) = r.planned.as_mut().and_then(|p| p.log.as_mut()) {
                l.offer((x, y, th), &r.env);
            }
            if time >= r.rec.next_traj {
                r.sample(time, false);
            }
        }
        self.settle(
            Some(&chords),
            if fails { Which::All } else { Which::Landed },
        );
    }

    // -----------------------------------------------------------------------
    // The result
    // -----------------------------------------------------------------------

    /// The mission's outcome (SPEC of several machines): a mission-wide stop's
    /// outcome; else `goal_reached` when every machine with a goal reached
    /// it (and the others' plans ended), else `completed`.
    fn outcome(&self) -> (Outcome, Option<String>) {
        match &self.stop {
            Some(s) => match &s.cause {
                Cause::Collision => (Outcome::Collision, self.contact.clone()),
                Cause::MaxTime => (
                    Outcome::MaxTime,
                    Some(format!("mission time reached {}", self.time)),
                ),
                Cause::Cancelled => (Outcome::Cancelled, None),
                Cause::Zeno(m) => (Outcome::Zeno, Some(m.clone())),
                Cause::Error(m) => (Outcome::Error, Some(m.clone())),
                _ => (Outcome::Error, Some("unexpected mission-level stop".into())),
            },
            None => {
                let with_goal: Vec<&Run> =
                    self.runs.iter().filter(|r| r.m.goal.is_some()).collect();
                if !with_goal.is_empty() && with_goal.iter().all(|r| reached(r)) {
                    (Outcome::GoalReached, None)
                } else {
                    (Outcome::Completed, None)
                }
            }
        }
    }

    fn finish(mut self, mission: &Mission) -> Execution {
        let (outcome, message) = self.outcome();
        let time = self.time;
        let mut machines = Vec::with_capacity(self.runs.len());
        let mut sum = Performance {
            tau: mission.tau,
            ..Default::default()
        };
        for r in self.runs.iter_mut() {
            r.sample(time, true);
            let own = if reached(r) {
                Outcome::GoalReached
            } else if r.end_time.is_some() {
                Outcome::Completed
            } else {
                outcome
            };
            let tau = r.m.tau;
            let (length, report, note) = match r.planned.as_mut() {
                // A planner's |Γ|: what it generated and ran.
                Some(p) => (r.rec.length, p.report.take(), p.note.take()),
                None => (r.m.plan.iter().map(|p| p.length()).sum(), None, None),
            };
            let rec = &mut r.rec;
            let performance = Performance {
                duration: rec.duration,
                length,
                tau,
                theta: rec.duration + tau * length as f64,
                switches: rec.switches,
                distance: rec.distance,
            };
            sum.duration += performance.duration;
            sum.length += performance.length;
            sum.switches += performance.switches;
            sum.distance += performance.distance;
            machines.push(MachineExecution {
                name: r.name.to_string(),
                outcome: Some(own),
                message: match (note, rec.dropped_note()) {
                    (Some(n), Some(d)) => Some(format!("{n}; {d}")),
                    (n, d) => n.or(d),
                },
                performance,
                final_state: r.env[..r.m.model.dim()].to_vec(),
                final_time: r.end_time.unwrap_or(time),
                events: std::mem::take(&mut rec.events),
                trajectory: std::mem::take(&mut rec.traj),
                planner: report,
            });
        }
        sum.theta = sum.duration + sum.tau * sum.length as f64;
        Execution {
            outcome: Some(outcome),
            message,
            performance: sum,
            final_state: Vec::new(),
            final_time: time,
            events: Vec::new(),
            trajectory: Vec::new(),
            planner: None,
            machines,
        }
    }
}

/// Whether a machine reached its goal (its goal stop, or its goal disk at
/// the end of its plan).
fn reached(r: &Run) -> bool {
    if r.stop.as_ref().is_some_and(|s| s.cause == Cause::Goal) {
        return true;
    }
    let (x, y, _) = r.pose();
    r.end_time.is_some() && r.m.goal.is_some_and(|g| g.contains(x, y))
}
