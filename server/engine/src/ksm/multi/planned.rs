//! Planner machines beside the others (§6.3 with §6.5): each PNMR machine of
//! a mission with `machines` is driven by the one PNMR planner
//! ([`crate::pnmr::run`]), on a thread of its own, through a proxy of its
//! kinetic state machine ([`Proxy`], a [`Driven`]). The planner and the
//! hybrid system of all machines run as coroutines joined by channels: the
//! proxy hands each partial plan over and blocks; the hybrid system runs it
//! jointly with every other machine's plan on the one clock and, at the
//! instant it ends (its own end, an interrupt, the machine's goal, the
//! mission's end), replies with how it ended and the machine's state,
//! readings, events and time there, and waits for the planner's next
//! partial plan. No simulated time passes while a planner decides and the
//! machines are served in their order, so a run is deterministic. The
//! planner sees the other machines' disks through its ring sensor (moving
//! obstacles) and every move stays guarded by its ξ_nc.

use super::super::log::ReadingLog;
use super::super::{Cause, Driven, Level, LoggedReading, PartialPlanEnd, Stop};
use super::run::{Next, Run};
use super::Hybrid;
use crate::document::{Mission, Planner};
use crate::language::PartialPlan;
use mdle_wire::doc::{Event, PnmrDoc, Reason};
use mdle_wire::planner::PlannerReport;
use std::cell::{Cell, OnceCell};
use std::sync::mpsc::{channel, Receiver, Sender};

/// Most requests a planner makes at one instant besides handing over a
/// partial plan (a log, a give-up, an abort): more is a planner error.
const MAX_REQUESTS: usize = 64;
/// Chunks of the plan store; chunk k holds 64 · 2^k partial plans.
const STORE_CHUNKS: usize = 24;

/// What a planner asks of its machine.
pub(super) enum Req {
    /// Start the sensor log ([`crate::ksm::Ksm::log_readings`]).
    Log {
        first: String,
        count: usize,
        spacing: f64,
        turn: f64,
        cap: usize,
    },
    /// The planner gives up, for this reason.
    GiveUp(String),
    /// The planner cannot go on: the mission ends in error.
    Abort(String),
    /// Run this partial plan as the p-th.
    Run(usize, Box<PartialPlan>),
    /// The planner is done: its report.
    Finish(Box<PlannerReport>),
}

/// The machine as its planner sees it after a request.
pub(super) struct Reply {
    env: Vec<f64>,
    time: f64,
    /// Events since the last reply.
    events: Vec<Event>,
    /// Logged readings since the last reply.
    log: Vec<LoggedReading>,
    stop: Option<Stop>,
    note: Option<String>,
    /// How the partial plan handed over ended (for `Run`).
    end: Option<PartialPlanEnd>,
    /// The answer of `Log`.
    ok: bool,
}

/// The hybrid system's end of a planner's channels.
pub(super) struct Link {
    req: Receiver<Req>,
    rep: Sender<Reply>,
}

/// A planner machine's side of its run.
pub(super) struct Planned<'m> {
    /// The partial plan running (or last run).
    pub(super) current: Option<&'m PartialPlan>,
    /// Reason and level of the last partial plan that ended.
    pub(super) last_end: Option<(Reason, Option<u8>)>,
    /// Partial plans handed over so far.
    pub(super) count: usize,
    /// The planner's report, once it finished.
    pub(super) report: Option<PlannerReport>,
    /// Why the planner gave up, if it did.
    pub(super) note: Option<String>,
    /// The sensor log it asked for.
    pub(super) log: Option<ReadingLog>,
    /// Events not yet shown to the planner.
    pub(super) fresh: Vec<Event>,
    /// None once the planner finished.
    link: Option<Link>,
}

/// An append-only store of the partial plans planners hand over: each stays
/// in place, borrowed by its machine's frames, for the mission's lifetime
/// (chunks that never move, filled once each: no unsafe code).
pub struct PlanStore {
    chunks: Vec<OnceCell<Vec<OnceCell<PartialPlan>>>>,
    used: Cell<usize>,
}

impl Default for PlanStore {
    fn default() -> Self {
        PlanStore {
            chunks: (0..STORE_CHUNKS).map(|_| OnceCell::new()).collect(),
            used: Cell::new(0),
        }
    }
}

impl PlanStore {
    /// Keeps `pp` for the store's lifetime; `None` once full.
    fn keep(&self, pp: PartialPlan) -> Option<&PartialPlan> {
        let n = self.used.get();
        // Chunk k starts at 64 (2^k − 1).
        let k = (n / 64 + 1).ilog2() as usize;
        let at = n - 64 * ((1usize << k) - 1);
        let chunk = self.chunks.get(k)?.get_or_init(|| {
            let size = 64usize << k;
            (0..size).map(|_| OnceCell::new()).collect()
        });
        let slot = chunk.get(at)?;
        slot.set(pp).ok()?;
        self.used.set(n + 1);
        slot.get()
    }
}

/// Runs `body` with one planner thread per PNMR machine of `mission` (their
/// links in machine order, `None` for the others); the threads end when it
/// returns.
pub(super) fn with_planners<R>(mission: &Mission, body: impl FnOnce(Vec<Option<Link>>) -> R) -> R {
    std::thread::scope(|s| {
        let mut links = Vec::with_capacity(mission.machines.len());
        for m in &mission.machines {
            let Some(Planner::Pnmr(cfg)) = &m.mission.planner else {
                links.push(None);
                continue;
            };
            // No world memory, bank pool or skills beside other machines
            // (docs/mission.md): the report says so.
            let cfg = PnmrDoc {
                learn: Some(false),
                use_bank: Some(false),
                ..cfg.clone()
            };
            let (req_tx, req_rx) = channel();
            let (rep_tx, rep_rx) = channel();
            let mm = &m.mission;
            // A thread that cannot start drops its channels: its machine
            // ends the mission in error (see `exchange`).
            let _ = std::thread::Builder::new()
                .name(format!("pnmr-{}", m.name))
                .spawn_scoped(s, move || drive(mm, &cfg, req_tx, rep_rx));
            links.push(Some(Link {
                req: req_rx,
                rep: rep_tx,
            }));
        }
        body(links)
    })
}

/// A planner thread: waits for the machine's start, runs the planner on
/// the proxy, hands over its report. A panic of the planner drops the
/// channels (the mission ends in error) instead of crossing threads.
fn drive(m: &Mission, cfg: &PnmrDoc, req: Sender<Req>, rep: Receiver<Reply>) {
    let Ok(first) = rep.recv() else {
        return;
    };
    let _ = std::panic::catch_unwind(std::panic::AssertUnwindSafe(move || {
        let mut proxy = Proxy {
            m,
            req,
            rep,
            env: Vec::new(),
            time: 0.0,
            events: Vec::new(),
            log: Vec::new(),
            stop: None,
            note: None,
        };
        proxy.apply(first);
        let report = crate::pnmr::run(&mut proxy, cfg);
        let _ = proxy.req.send(Req::Finish(Box::new(report)));
    }));
}

/// A machine of the hybrid system as its planner drives it.
struct Proxy<'m> {
    m: &'m Mission,
    req: Sender<Req>,
    rep: Receiver<Reply>,
    env: Vec<f64>,
    time: f64,
    events: Vec<Event>,
    log: Vec<LoggedReading>,
    stop: Option<Stop>,
    note: Option<String>,
}

impl Proxy<'_> {
    /// Takes in a reply; returns its partial plan's end and its answer.
    fn apply(&mut self, r: Reply) -> (Option<PartialPlanEnd>, bool) {
        self.env = r.env;
        self.time = r.time;
        self.events.extend(r.events);
        self.log.extend(r.log);
        self.stop = r.stop;
        self.note = r.note;
        (r.end, r.ok)
    }

    /// Sends `q` and waits for the machine's reply; a hybrid system gone
    /// (the mission ended) ends the planner's run.
    fn ask(&mut self, q: Req) -> (Option<PartialPlanEnd>, bool) {
        let got = self.req.send(q).ok().and_then(|_| self.rep.recv().ok());
        match got {
            Some(r) => self.apply(r),
            None => {
                self.stop.get_or_insert(Stop {
                    level: Level::Mission,
                    cause: Cause::Error("the mission ended".into()),
                });
                (None, false)
            }
        }
    }
}

/// The end a planner hears when its machine is over.
fn over_end() -> PartialPlanEnd {
    PartialPlanEnd {
        reason: Reason::Parent,
        level: None,
        mission_over: true,
    }
}

impl<'m> Driven<'m> for Proxy<'m> {
    fn mission(&self) -> &'m Mission {
        self.m
    }
    fn time(&self) -> f64 {
        self.time
    }
    fn pose(&self) -> (f64, f64, f64) {
        self.m.model.pose_of(&self.env)
    }
    fn value(&self, name: &str) -> Option<f64> {
        self.m
            .scope
            .slot(name)
            .and_then(|s| self.env.get(s).copied())
    }
    fn is_over(&self) -> bool {
        self.stop.is_some()
    }
    fn mission_stop(&self) -> Option<&Stop> {
        self.stop.as_ref()
    }
    fn events(&self) -> &[Event] {
        &self.events
    }
    fn run_partial_plan(&mut self, p: usize, pp: &PartialPlan) -> PartialPlanEnd {
        if self.is_over() {
            return over_end();
        }
        self.ask(Req::Run(p, Box::new(pp.clone())))
            .0
            .unwrap_or_else(over_end)
    }
    fn log_readings(
        &mut self,
        first: &str,
        count: usize,
        spacing: f64,
        turn: f64,
        cap: usize,
    ) -> bool {
        self.ask(Req::Log {
            first: first.to_string(),
            count,
            spacing,
            turn,
            cap,
        })
        .1
    }
    fn take_log(&mut self) -> Vec<LoggedReading> {
        std::mem::take(&mut self.log)
    }
    fn give_up(&mut self, message: String) {
        if self.stop.is_none() && self.note.is_none() {
            self.ask(Req::GiveUp(message));
        }
    }
    fn gave_up(&self) -> Option<&str> {
        self.note.as_deref()
    }
    fn abort(&mut self, message: String) {
        if self.stop.is_none() {
            self.ask(Req::Abort(message));
        }
    }
    fn shares_world(&self) -> bool {
        true
    }
}

impl<'m> Planned<'m> {
    /// A planner machine's side, linked to its planner thread.
    pub(super) fn new(link: Link) -> Self {
        Planned {
            current: None,
            last_end: None,
            count: 0,
            report: None,
            note: None,
            log: None,
            fresh: Vec::new(),
            link: Some(link),
        }
    }
}

/// The machine's state for its planner.
fn snapshot(r: &mut Run, time: f64, end: Option<PartialPlanEnd>, ok: bool) -> Reply {
    let pl = r.planned.as_mut();
    let (events, log, note) = match pl {
        Some(p) => (
            std::mem::take(&mut p.fresh),
            p.log.as_mut().map(|l| l.take()).unwrap_or_default(),
            p.note.clone(),
        ),
        None => (Vec::new(), Vec::new(), None),
    };
    Reply {
        env: r.env.clone(),
        time,
        events,
        log,
        stop: r.stop.clone(),
        note,
        end,
        ok,
    }
}

impl<'m> Hybrid<'m> {
    /// Links the planner machines to their planner threads.
    pub(super) fn attach(&mut self, links: Vec<Option<Link>>) {
        for (r, l) in self.runs.iter_mut().zip(links) {
            if let Some(l) = l {
                r.planned = Some(Planned::new(l));
            } else if matches!(r.next, Next::Await) {
                r.next = Next::Done;
            }
        }
    }

    /// Machine i awaits its planner at this instant: tells it how its
    /// partial plan ended (or where it starts) and serves its requests
    /// until it hands over the next partial plan (the machine walks it) or
    /// finishes (the machine is done). Zero simulated time passes.
    pub(super) fn exchange(&mut self, i: usize) {
        let time = self.time;
        let store = self.store;
        let r = &mut self.runs[i];
        let Some(pl) = r.planned.as_mut() else {
            r.next = Next::Done;
            return;
        };
        if r.stop.is_none() {
            if let Some(s) = &self.pending {
                r.stop = Some(s.clone());
            }
        }
        let over = r.stop.is_some();
        let end = pl.last_end.take().map(|(reason, level)| PartialPlanEnd {
            reason,
            level,
            mission_over: over,
        });
        let mut reply = snapshot(r, time, end, true);
        for _ in 0..MAX_REQUESTS {
            let pl = r.planned.as_mut().expect("a planner machine");
            let got = pl.link.as_ref().and_then(|l| {
                l.rep.send(reply).ok()?;
                l.req.recv().ok()
            });
            let Some(q) = got else {
                break;
            };
            let ok = match q {
                Req::Log {
                    first,
                    count,
                    spacing,
                    turn,
                    cap,
                } => match r.m.scope.slot(&first) {
                    Some(slot) if slot + count <= r.env.len() => {
                        pl.log = Some(ReadingLog::new(slot, count, spacing, turn, cap));
                        true
                    }
                    _ => false,
                },
                Req::GiveUp(msg) => {
                    pl.note.get_or_insert(msg);
                    true
                }
                Req::Abort(msg) => {
                    let s = Stop {
                        level: Level::Mission,
                        cause: Cause::Error(format!("machine `{}`: {msg}", r.name)),
                    };
                    r.stop.get_or_insert(s.clone());
                    self.pending.get_or_insert(s);
                    true
                }
                Req::Run(p, pp) if r.stop.is_none() => {
                    let Some(pp) = store.keep(*pp) else {
                        break;
                    };
                    pl.current = Some(pp);
                    pl.count += 1;
                    r.cur.p = p;
                    r.next = Next::StartPp;
                    return;
                }
                Req::Run(..) => {
                    reply = snapshot(r, time, Some(over_end()), true);
                    continue;
                }
                Req::Finish(report) => {
                    pl.report = Some(*report);
                    pl.link = None;
                    if r.stop.is_none() {
                        r.end_time = Some(time);
                    }
                    r.next = Next::Done;
                    return;
                }
            };
            reply = snapshot(r, time, None, ok);
        }
        // The planner stopped without its report, asked too much at one
        // instant, or the store is full: the mission ends in error.
        let s = Stop {
            level: Level::Mission,
            cause: Cause::Error(format!(
                "the planner of machine `{}` stopped unexpectedly at t = {time}",
                r.name
            )),
        };
        r.stop.get_or_insert(s.clone());
        self.pending.get_or_insert(s);
        if let Some(pl) = r.planned.as_mut() {
            pl.link = None;
        }
        r.next = Next::Done;
    }
}
