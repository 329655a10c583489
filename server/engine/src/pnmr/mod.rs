//! PNMR, the path planner for nonholonomic mobile robots (§6.4-§6.5).
//!
//! The robot knows nothing of the obstacles beyond its ring sensor's readings
//! (read between partial plans through the mission's scope). One planning
//! step (Fig. 6.7):
//! 1. from the readings, the **obstacle-free disk** B_ofd ([`local::Disk`]) and,
//!    with the Coulomb-like potential field ([`local::Field`]), the **control
//!    point** on its circumference;
//! 2. candidate **partial plans** from the alphabet ([`alphabet`]: turn-move,
//!    move alone, turn-move-turn, and bank entries whose effect fits inside the
//!    disk), their α from the velocity scaling g(f_a, f_r) and their β from the
//!    distances;
//! 3. the one of least **Θ** = T + τ|Γ^p| (eq. 5, step 4 of §6.5) is executed on
//!    the kinetic state machine, every moving atom guarded by the collision
//!    interrupt **ξ_nc** of eq. (11), so that execution is collision-free
//!    (Prop. 6.4.2) even where the feasible path only approximates the planned one.
//!    ξ_nc reads the ring's forward rays (a swept-corridor test, see
//!    [`alphabet::Ring::xi_nc`]) and, when the robot has one, a proximity
//!    sensor. A thin wall met edge-on between two rays stays in a blind spot
//!    of the ring (the paper's footnote 7), so the move of a free or trace
//!    step is preceded, in its partial plan, by a sweep of the rays over
//!    those wedges, under a ξ^p that certifies the corridor the move sweeps
//!    (`Planner::corridor_xi`).
//!
//! When the disk falls below the **critical radius** (or the field makes no
//! progress), the robot traces the boundary ([`trace`], §6.5.2): the heuristic
//! f = D(X_robot, X_init) against f_s, retracing by the past partial plans in
//! reverse order with −α scaling (Remark 6.5.2), the other direction, then
//! f_s ← α f_s; the hit points met en route (the world map) guard against cycles.
//! A trace that closes on itself ends the mission "goal unreachable" only in
//! Bug1's sense: the loop separates robot and goal, also when traced again
//! at the tight offset ([`Params::tight_offset`]); otherwise the robot
//! leaves the loop at its point nearest the goal (docs/planners.md).
//! A stored world's memory ([`memory`], §6.5.3) gives later missions a plan
//! built by the shortcut rules. Every loop is bounded: `max_partial_plans`,
//! the mission's `max_time`, every atom's timer βT^a, the growth count of
//! f_s, the visits of a hit point, the replans of a remembered plan.
//!
//! Files: [`alphabet`] (atoms, ξ_nc, partial plan words, reversal), [`local`]
//! (readings, B_ofd, the field), `free` (one step in the disk), [`trace`]
//! (boundary geometry), `boundary` (tracing episodes and retracing),
//! [`memory`] (world memory and the shortcut rules), `shortcut` (following
//! the remembered plan); this file holds the planner's state, the execution
//! of partial plans, the world map and the report.

pub mod alphabet;
mod boundary;
mod free;
mod guide;
pub mod local;
pub mod map;
pub mod memory;
pub mod moving;
mod shortcut;
pub mod skills;
pub mod trace;

use crate::angle::wrap;
use crate::document::{PoolEntry, SkillEntry};
use crate::geometry::Point;
use crate::ksm::{Cause, Driven, PartialPlanEnd};
use crate::sensors::SensorKind;
use alphabet::{partial_plan_doc, predict, Alphabet, Ring, Step};
use local::{Charges, Disk, Field, Scan};
use mdle_wire::doc::Reason;
use mdle_wire::doc::{BehaviorItem, EntryKind, Guide, Outcome, PartialPlanDoc, PnmrDoc};
use mdle_wire::planner::{
    CandidateInfo, HitPoint, PartialPlanInfo, PlanMode, PlannerReport, PnmrParams, Reuse,
    StoredPlan, WorldMemory,
};
use memory::Remember;
use std::collections::HashMap;
use trace::Side;

/// Most times f_s grows (×α) at one hit point before the planner gives up.
pub const MAX_TRACE_GROWTHS: usize = 5;
/// Most visits of one hit point before the planner calls it a cycle.
pub const MAX_HIT_VISITS: usize = 4;
/// A candidate partial plan fits the needed displacement when it ends within
/// this fraction of the disk's radius from the control point.
pub const FIT: f64 = 0.15;
/// The same for bank entries, tighter: a step that ends elsewhere than the
/// control point sends the reactive planner down another path, for better
/// or (as often) worse.
pub const BANK_FIT: f64 = 0.05;
/// Most times the plan from the world memory is rebuilt after a cut leg.
pub const MAX_REPLANS: usize = 4;
/// Free steps without progress toward the goal before tracing is forced.
pub const STALL_STEPS: usize = 4;
/// Most partial plans run for one move whose sweep finds its corridor
/// occupied (each after the first with a shorter move).
pub const MAX_SWEEPS: usize = 3;
/// Most partial plans whose reversals one retracing partial plan runs.
pub const RETRACE_CHUNK: usize = 16;
/// Trace steps kept at the tight offset after it was taken for a gap
/// toward the goal.
pub const GAP_STEPS: usize = 3;
/// How far from where the reversed partial plans began a retrace may end
/// before it stops (a reversal cut short by its ξ_nc), m.
pub const RETRACE_OFF_PATH: f64 = 0.1;
/// Half-width of the window round a move's heading that its sweep crosses
/// four times slower (1.5°).
pub const SWEEP_WINDOW: f64 = 0.026;
/// The same window for the map guide's moves (4°): they follow straight
/// stretches of the known path, so a thin wall nearly parallel to one, whose
/// end lies in its corridor, is met a few degrees off the move's line from
/// where it starts (and not at the varied headings of the field's steps).
pub const MAP_SWEEP_WINDOW: f64 = 0.07;
/// Shortest move worth a sweep, m.
pub const MIN_MOVE: f64 = 0.05;

/// The planner's parameters, resolved from [`PnmrDoc`] and the mission.
#[derive(Clone, Debug)]
pub struct Params {
    /// v_max of g(f_a, f_r) (default 1); also the turn rate bound, rad/s.
    pub v_max: f64,
    /// k of g(f_a, f_r) (default 1 / v_max: g = v_max with no obstacle in sight).
    pub k: f64,
    /// Critical radius of the obstacle-free disk (default 0.75).
    pub critical_radius: f64,
    /// ε of ξ_nc (default 0.25): the rays must read more than radius + ε.
    pub epsilon: f64,
    /// Robot radius.
    pub radius: f64,
    /// f_s, the permitted trace distance (default 2 × the sensor range).
    pub trace_distance: f64,
    /// α > 1 of f_s ← α f_s (default 2).
    pub trace_growth: f64,
    /// Bound on partial plans (default 600).
    pub max_partial_plans: usize,
    /// Reuse the world memory.
    pub learn: bool,
    /// Draw on the bank pool.
    pub use_bank: bool,
    /// τ of Θ.
    pub tau: f64,
    /// How a free step picks its control point (default: the map).
    pub guide: Guide,
    /// Other machines move in the robot's world: readings erase the
    /// remembered points they show gone ([`moving`]).
    pub moving: bool,
}

impl Params {
    fn new(cfg: &PnmrDoc, sim: &dyn Driven, ring: &Ring) -> Params {
        let m = sim.mission();
        let pos = |v: Option<f64>, d: f64| v.filter(|v| v.is_finite() && *v > 0.0).unwrap_or(d);
        let v_max = pos(cfg.v_max, 1.0);
        Params {
            v_max,
            k: pos(cfg.k, 1.0 / v_max),
            critical_radius: pos(cfg.critical_radius, 0.75),
            epsilon: pos(cfg.epsilon, 0.25),
            radius: m.radius,
            trace_distance: pos(cfg.trace_distance, (2.0 * ring.max_range).max(4.0)),
            trace_growth: pos(cfg.trace_growth, 2.0).max(1.1),
            max_partial_plans: cfg.max_partial_plans.unwrap_or(600).max(1),
            learn: cfg.learn.unwrap_or(true),
            use_bank: cfg.use_bank.unwrap_or(true),
            tau: m.tau,
            guide: cfg.guide.unwrap_or(Guide::Map),
            moving: sim.shares_world(),
        }
    }

    /// radius + ε: what every ray must read for ξ_nc to hold.
    pub fn clearance(&self) -> f64 {
        self.radius + self.epsilon
    }

    /// Distance kept from the traced boundary: the disk there is half a unit
    /// above the critical radius, so leaving the trace does not re-enter it.
    pub fn trace_offset(&self) -> f64 {
        self.clearance() + self.critical_radius + 0.5
    }

    /// The tight trace offset, radius + ε + 0.25: a closed trace at the usual
    /// offset cannot pass gaps narrower than twice that offset, so before
    /// "goal unreachable" the loop is traced again this close, which passes
    /// every gap of at least 2 (radius + ε + 0.25) (2 m for a robot of
    /// radius 0.5 and ε 0.25).
    pub fn tight_offset(&self) -> f64 {
        self.clearance() + 0.25
    }

    fn report(&self) -> PnmrParams {
        PnmrParams {
            v_max: self.v_max,
            k: self.k,
            critical_radius: self.critical_radius,
            epsilon: self.epsilon,
            trace_distance: self.trace_distance,
            trace_growth: self.trace_growth,
            max_partial_plans: self.max_partial_plans,
            trace_offset: self.trace_offset(),
            learn: self.learn,
            use_bank: self.use_bank,
            guide: self.guide,
        }
    }
}

/// The one candidate of a turn-move step, for the report.
fn turn_move_candidate(theta: f64) -> CandidateInfo {
    CandidateInfo {
        kind: "turn_move".into(),
        theta,
    }
}

/// How one boundary-tracing direction ended.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum TraceEnd {
    /// A leave point: goal direction clear and closer than the hit point.
    Leave,
    /// The mission ended (goal, collision, caps).
    Over,
    /// f ≥ f_s.
    Exceeded,
    /// No step along the boundary fits.
    Blocked,
    /// Back at X_init after going round: the boundary closes on itself.
    Loop,
    /// Back at an earlier point of the trace other than X_init, after going
    /// round: the trace circles a boundary beside the way (a small obstacle
    /// it latched onto), which would never bring it back to X_init. Carries
    /// the number of steps from here to the circled loop's point nearest the
    /// goal.
    Circled(usize),
    /// The partial plan bound was reached.
    Cap,
}

/// How a tracing episode (both directions, growing f_s) ended.
enum Episode {
    Left,
    Over,
    GaveUp(String),
}

/// A boundary point where tracing began (the world map's record against cycles).
struct Hit {
    at: Point,
    first: Side,
    visits: usize,
}

struct Planner<'m> {
    prm: Params,
    ring: Ring,
    alpha: Alphabet,
    goal: Point,
    pool: &'m [PoolEntry],
    plans: Vec<PartialPlanDoc>,
    infos: Vec<PartialPlanInfo>,
    disks: Vec<Disk>,
    centres: Vec<[f64; 2]>,
    map: map::Squares,
    hits: Vec<Hit>,
    bank_used: Vec<i64>,
    reused: Reuse,
    best_goal_distance: f64,
    stall: usize,
    retrace_error: f64,
    gave_up: Option<String>,
    /// Goal distance and step index of the trace's point nearest the goal.
    loop_best: (f64, usize),
    /// The robot's centres along the current trace direction, and the
    /// boundary point nearest each (the Bug1 test of a closed loop).
    loop_path: Vec<Point>,
    loop_wall: Vec<Point>,
    /// Where the robot came nearest the goal (for the give-up messages).
    best_at: Point,
    /// The trace offset in use (the usual one, or the tight one).
    offset: f64,
    /// Straight moves the robot's centre made (world memory links).
    links: Vec<[f64; 4]>,
    /// Heading of the last free-mode scan.
    last_heading: Option<f64>,
    /// Side of the last blind-wedge sweep offset.
    sweep_sign: f64,
    /// Pool entries that do not compile in this mission.
    unusable: Vec<usize>,
    /// The proximity sensor of ξ_nc and its floor, if the robot has one.
    proximity: Option<(String, f64)>,
    /// Back-offs after the proximity floor stopped a move.
    backoffs: usize,
    /// Whether this episode's traces take narrow gaps toward the goal at
    /// the tight offset and keep ξ_nc's brake clear at the usual offset
    /// (every other visit of a hit point they do not).
    take_gaps: bool,
    /// The known map of the map guide (none with the paper's rule).
    known: Option<map::KnownMap>,
    /// Map-guided steps in a row that did not move.
    map_stuck: usize,
    /// The skills offered (docs/bank.md, "Skills").
    skills: &'m [SkillEntry],
    /// Skills tried (indices), where, how many times, and the partial plans
    /// that ran them.
    skill_tried: Vec<usize>,
    skill_at: Vec<Point>,
    skill_tries: usize,
    skill_runs: Vec<(usize, usize)>,
}

/// A report of a mission the planner could not start.
fn refused(sim: &mut dyn Driven, message: String) -> PlannerReport {
    sim.abort(message.clone());
    PlannerReport {
        kind: "pnmr".into(),
        outcome: Some(Outcome::Error),
        message: Some(message),
        ..Default::default()
    }
}

/// Runs the planner on `sim` until the goal is reached or it gives up; returns
/// its report: the atoms and partial plans it generated (index = p, as
/// executed; the bank rule reads them), why each was chosen, the disks, what
/// it reused, the bank entries it ran and the world memory after it.
pub fn run(sim: &mut dyn Driven, cfg: &PnmrDoc) -> PlannerReport {
    let m = sim.mission();
    let ring = m
        .sensors
        .iter()
        .find(|s| match &cfg.sensor {
            Some(n) => &s.name == n,
            None => matches!(s.kind, SensorKind::Ring { .. }),
        })
        .and_then(|s| match s.kind {
            SensorKind::Ring { count } if count > 0 => Some(Ring {
                name: s.name.clone(),
                count,
                max_range: s.max_range,
                rays: (0..count).map(|k| format!("{}_{k}", s.name)).collect(),
            }),
            _ => None,
        });
    let Some(ring) = ring else {
        let msg = match &cfg.sensor {
            Some(n) => format!("the PNMR planner needs a ring sensor: `{n}` is not one"),
            None => "the PNMR planner needs a ring sensor on the robot".to_string(),
        };
        return refused(sim, msg);
    };
    let Some(goal) = m.goal else {
        return refused(sim, "the PNMR planner needs a mission goal".into());
    };
    let prm = Params::new(cfg, sim, &ring);
    let proximity = m
        .sensors
        .iter()
        .find(|s| matches!(s.kind, SensorKind::Proximity))
        .map(|s| (s.name.clone(), prm.radius + 0.5 * prm.epsilon));
    let prox_ref = proximity.as_ref().map(|(n, f)| (n.as_str(), *f));
    let guards = (
        prm.clearance(),
        2.0 * prm.epsilon,
        prm.radius + 0.5 * prm.epsilon,
    );
    let alpha = match Alphabet::new(sim, &ring, guards, prox_ref) {
        Ok(a) => a,
        Err(e) => return refused(sim, e),
    };
    let memory = m.resolved.world_memory.clone().unwrap_or_default();
    let mut pl = Planner {
        prm,
        ring,
        alpha,
        goal: Point::new(goal.x, goal.y),
        pool: &m.resolved.bank_pool,
        plans: Vec::new(),
        infos: Vec::new(),
        disks: Vec::new(),
        centres: Vec::new(),
        map: map::Squares::default(),
        hits: Vec::new(),
        bank_used: Vec::new(),
        reused: Reuse::default(),
        best_goal_distance: f64::INFINITY,
        stall: 0,
        retrace_error: 0.0,
        gave_up: None,
        loop_best: (f64::INFINITY, 0),
        loop_path: Vec::new(),
        loop_wall: Vec::new(),
        best_at: Point::new(f64::NAN, f64::NAN),
        offset: 0.0,
        links: Vec::new(),
        last_heading: None,
        sweep_sign: 1.0,
        unusable: Vec::new(),
        proximity,
        backoffs: 0,
        take_gaps: true,
        known: None,
        map_stuck: 0,
        skills: &m.resolved.skills,
        skill_tried: Vec::new(),
        skill_at: Vec::new(),
        skill_tries: 0,
        skill_runs: Vec::new(),
    };
    pl.offset = pl.prm.trace_offset();
    if pl.prm.guide == Guide::Map {
        pl.start_map(sim);
    }
    if pl.prm.learn && !memory.disks.is_empty() {
        pl.follow_memory(sim, &memory);
    }
    pl.reactive(sim);
    pl.report(sim, memory)
}

impl Planner<'_> {
    // ----- execution ---------------------------------------------------------

    /// Builds partial plan p from `steps` and runs it; records it for the report.
    /// In free and trace steps (retracing runs paths known free), the word's
    /// first forward σ_move is preceded by a sweep of the rays over its
    /// corridor ([`Planner::sweep_to`]) and
    /// the partial plan's ξ^p certifies that corridor ([`Planner::corridor_xi`]);
    /// a sweep that finds a point in it is run again for a move cut short of
    /// that point (at most [`MAX_SWEEPS`] times, each shorter).
    fn exec(
        &mut self,
        sim: &mut dyn Driven,
        steps: &[Step],
        mode: PlanMode,
        info: PartialPlanInfo,
    ) -> Option<PartialPlanEnd> {
        let first = steps.iter().position(|s| s.atom == alphabet::MOVE);
        // Free steps, the steps along a traced boundary and the leave move of
        // a trace head into space the rays' blind wedges may hide; the trace
        // again at the tight offset follows the loop already traced.
        let tight = self.offset <= self.prm.tight_offset();
        let swept = mode == PlanMode::Free || (mode == PlanMode::Trace && !tight);
        let Some(i) = first.filter(|_| swept) else {
            return self.exec_word(sim, steps, mode, info, None);
        };
        let pose = sim.pose();
        let h = predict(pose, &steps[..i]).2;
        let v = steps[i].alpha[0];
        let mut length = v * steps[i].beta;
        let mut info = info;
        let mut th = pose.2;
        let mut tries = 0;
        loop {
            tries += 1;
            let mut word = self.sweep_to(th, h, sim);
            word.push(Step::forward(length, v));
            word.extend(steps[i + 1..].iter().cloned());
            let xi = self.corridor_xi((pose.0, pose.1), h, length);
            let e = self.exec_word(sim, &word, mode, info.clone(), Some(xi))?;
            let (x, y, now) = sim.pose();
            th = now;
            let moved = (x - pose.0).hypot(y - pose.1) > 1e-9;
            if e.mission_over || e.reason != Reason::Interrupt || moved || e.level != Some(2) {
                return Some(e);
            }
            // The sweep found a point in the corridor: the robot faces it.
            self.scan(sim);
            length = length.min(self.corridor_free(sim, h, length));
            if length < MIN_MOVE || tries >= MAX_SWEEPS {
                return Some(e);
            }
            info = PartialPlanInfo {
                chosen: Some("move (cut by the sweep)".into()),
                ..info
            };
        }
    }

    /// The turns of a sweep from heading `th` to the move's heading h: fast
    /// to h ∓ δ/2, slowly across δ (the ray spacing) to h ± δ/2 (slower yet
    /// within [`SWEEP_WINDOW`] of h), fast back to h, the sign that of the turn (a disk turning in place comes nowhere
    /// near anything). Every ray covers the wedge it shares with a
    /// neighbour, so every direction passes under some ray.
    fn sweep_to(&self, th: f64, h: f64, sim: &dyn Driven) -> Vec<Step> {
        let half = 0.5 * std::f64::consts::TAU / self.ring.count as f64;
        let psi = wrap(h - th);
        let s = if psi < 0.0 { -1.0 } else { 1.0 };
        let fast = self.prm.v_max;
        let mut word = Vec::new();
        let lead = psi - s * half;
        if lead.abs() > 1e-12 {
            word.push(Step::turn(lead, fast));
        }
        // Across the window round h, four times slower still: a thin wall
        // in the line of the move, seen from near its line, subtends a
        // fraction of a degree there.
        let slow = self.sweep_rate(sim);
        let window = if self.known.is_some() {
            MAP_SWEEP_WINDOW
        } else {
            SWEEP_WINDOW
        };
        let w = window.min(half);
        word.push(Step::turn(s * (half - w), slow));
        word.push(Step::turn(2.0 * s * w, 0.25 * slow));
        word.push(Step::turn(s * (half - w), slow));
        word.push(Step::turn(-s * half, fast));
        word
    }

    /// Turn rate of the sweep: slow enough that the rays' directions advance by
    /// at most 0.15° per integration step, so that a thin wall met edge-on
    /// (subtending well under a degree) is read by some sample.
    fn sweep_rate(&self, sim: &dyn Driven) -> f64 {
        (0.0025 / sim.mission().dt.max(1e-6)).min(self.prm.v_max)
    }

    /// ξ^p of a partial plan whose move of `length` leaves `from` along the
    /// heading h, preceded by a sweep across h ± δ/2 (δ the ray spacing;
    /// a disk turning in place sweeps nothing), so that every
    /// direction ahead passes under some ray, the blind wedges between rays
    /// included (the paper's footnote 7: a thin wall edge-on between two
    /// rays). It is eq. (11) for the region the move sweeps, fixed in the
    /// world: it falls when a ray k (reading d at world angle θ + φ_k) reads a
    /// point (x + d cos, y + d sin) ahead of `from` and less than radius + ε
    /// from the segment of the move (the region the disk sweeps, widened by
    /// ε). A partial plan that gets past its sweep has its corridor certified
    /// free, and the guard holds on during the move.
    fn corridor_xi(&self, from: (f64, f64), h: f64, length: f64) -> String {
        let c = self.prm.clearance();
        let reach = self.ring.max_range - 1e-6;
        let (sh, ch) = h.sin_cos();
        // In the frame of the move: ahead = (x − x0) cos h + (y − y0) sin h +
        // d cos(θ + φ_k − h), beside = (y − y0) cos h − (x − x0) sin h +
        // d sin(θ + φ_k − h).
        let a0 = from.0 * ch + from.1 * sh;
        let s0 = from.1 * ch - from.0 * sh;
        // Only rays that can look ahead during the sweep (|φ_k| < 90° + δ/2)
        // can read a point of the corridor.
        let half = 0.5 * std::f64::consts::TAU / self.ring.count as f64;
        (0..self.ring.count)
            .filter(|&k| wrap(self.ring.angle(k)).abs() < std::f64::consts::FRAC_PI_2 + half)
            .map(|k| {
                let r = &self.ring.rays[k];
                let b = wrap(self.ring.angle(k) - h);
                let ahead = format!("x*{ch:.6}+y*{sh:.6}-{a0:.6}+{r}*cos(theta+{b:.6})");
                let side = format!("y*{ch:.6}-x*{sh:.6}-{s0:.6}+{r}*sin(theta+{b:.6})");
                format!(
                    "({r}>={reach:.5}||{ahead}<=0||hypot(max({ahead}-{length:.6},0),{side})>={c:.5})"
                )
            })
            .collect::<Vec<_>>()
            .join(" && ")
    }

    /// The longest move along h whose corridor ends a clearance short of every
    /// point the rays read now in the corridor of a move of `length` (after
    /// an interrupted sweep the robot faces one).
    fn corridor_free(&self, sim: &dyn Driven, h: f64, length: f64) -> f64 {
        let scan = Scan::read(sim, &self.ring);
        let c = self.prm.clearance();
        let (s, co) = h.sin_cos();
        let mut free = f64::INFINITY;
        for (_, p) in scan.hits() {
            let q = p - scan.at();
            let ahead = q.x * co + q.y * s;
            let side = -q.x * s + q.y * co;
            if ahead > 0.0 && (ahead - length).max(0.0).hypot(side) < c {
                // A boundary through that point may cross the corridor
                // slanted, nearer at its side (stop a clearance short of it),
                // or, a thin wall nearly in the line of sight, reach back
                // toward the robot between the sweep's samples: go at most
                // half way and sweep again from there, where it subtends twice
                // the angle.
                let short = ahead - self.prm.radius - 0.5 * self.prm.epsilon - c;
                free = free.min(short.min(0.5 * ahead));
            }
        }
        free.max(0.0)
    }

    /// Runs the word `steps` as one partial plan (with ξ^p `xi`).
    fn exec_word(
        &mut self,
        sim: &mut dyn Driven,
        steps: &[Step],
        mode: PlanMode,
        info: PartialPlanInfo,
        xi: Option<String>,
    ) -> Option<PartialPlanEnd> {
        let name = mode.as_str();
        let mut doc = partial_plan_doc(
            format!("pnmr{}_{name}", self.plans.len()),
            steps,
            &format!("PNMR {name} partial plan"),
        );
        doc.xi = xi.map(mdle_wire::doc::ExprSrc::Text);
        let from = sim.pose();
        let end = self.exec_doc(sim, doc, mode, info, None);
        // A turn-move word moves the centre along one straight segment, known
        // free once run (even when ξ_nc cut it short): a link of the world memory.
        let (x, y, _) = sim.pose();
        let straight = steps.iter().filter(|s| s.atom != alphabet::TURN).count() <= 1;
        let moved = (x - from.0).hypot(y - from.1) > 1e-6;
        let collided = matches!(sim.mission_stop(), Some(st) if st.cause == Cause::Collision);
        if straight && moved && !collided && mode != PlanMode::Retrace && end.is_some() {
            self.links.push([from.0, from.1, x, y]);
        }
        if mode != PlanMode::Retrace && end.as_ref().is_some_and(|e| !e.mission_over) {
            self.back_off_if_blocked(sim, from);
        }
        end
    }

    /// When the proximity floor of ξ_nc stopped a move, something the rays do
    /// not see (a thin wall edge-on between two rays) lies within the floor:
    /// it enters the world map ahead of the robot and the robot backs off
    /// along the path it came by (σ_move⁻, a path known free).
    fn back_off_if_blocked(&mut self, sim: &mut dyn Driven, from: (f64, f64, f64)) {
        let Some((name, floor)) = self.proximity.clone() else {
            return;
        };
        let Some(near) = sim.value(&name) else {
            return;
        };
        if near > floor + 1e-6 {
            return;
        }
        let (x, y, th) = sim.pose();
        let unseen = Point::new(x, y) + floor * Point::new(th.cos(), th.sin());
        let key = (
            (unseen.x / 0.25).floor() as i64,
            (unseen.y / 0.25).floor() as i64,
        );
        self.map.insert(key, unseen);
        self.backoffs += 1;
        let back = (x - from.0).hypot(y - from.1).min(2.0 * self.prm.epsilon);
        if back <= 1e-6 {
            return;
        }
        let v = 0.5 * self.prm.v_max;
        let steps = [Step {
            atom: alphabet::MOVE_BACK.into(),
            alpha: [v, 1.0],
            beta: back / v,
        }];
        let info = PartialPlanInfo {
            backs_off_from: Some([unseen.x, unseen.y]),
            proximity: Some(near),
            ..Default::default()
        };
        self.exec(sim, &steps, PlanMode::Retrace, info);
    }

    fn exec_doc(
        &mut self,
        sim: &mut dyn Driven,
        doc: PartialPlanDoc,
        mode: PlanMode,
        mut info: PartialPlanInfo,
        bank: Option<i64>,
    ) -> Option<PartialPlanEnd> {
        let p = self.plans.len();
        let pp = match sim.mission().build_partial_plan(&self.alpha.atoms, &doc) {
            Ok(pp) => pp,
            Err(e) => {
                sim.abort(format!("PNMR generated an invalid partial plan {p}: {e}"));
                return None;
            }
        };
        let (x0, y0, t0) = sim.pose();
        let time0 = sim.time();
        let end = sim.run_partial_plan(p, &pp);
        // What the ring read on the way; where it ended, the next scan reads
        // (every scan feeds the known map).
        self.ingest(sim);
        let (x1, y1, t1) = sim.pose();
        info.p = p;
        info.name = doc.name.clone();
        info.mode = Some(mode);
        info.start = [x0, y0, t0];
        info.end = [x1, y1, t1];
        info.time = [time0, sim.time()];
        info.length = pp.length();
        info.reason = Some(end.reason);
        info.level = end.level;
        info.bank = bank;
        self.plans.push(doc);
        self.infos.push(info);
        Some(end)
    }

    fn over(&self, sim: &dyn Driven) -> bool {
        sim.is_over() || self.gave_up.is_some()
    }

    fn cap_reached(&self) -> bool {
        self.plans.len() >= self.prm.max_partial_plans
    }

    // ----- the world map -----------------------------------------------------

    /// Reads the ring and records the detected boundary points in the world map.
    fn scan(&mut self, sim: &dyn Driven) -> Scan {
        let s = Scan::read(sim, &self.ring);
        self.erase_seen(s.pose, &s.d);
        for (_, p) in s.hits() {
            let key = ((p.x / 0.25).floor() as i64, (p.y / 0.25).floor() as i64);
            self.map.entry(key).or_insert(p);
        }
        self.add_reading(s.pose, &s.d);
        s
    }

    /// Map points within `reach` of `x` (blind spots of the current scan).
    fn map_near(&self, x: Point, reach: f64) -> Vec<Point> {
        let c = 0.25;
        let n = (reach / c).ceil() as i64 + 1;
        let (ix, iy) = ((x.x / c).floor() as i64, (x.y / c).floor() as i64);
        let mut out = Vec::new();
        for i in ix - n..=ix + n {
            for j in iy - n..=iy + n {
                if let Some(p) = self.map.get(&(i, j)) {
                    if (p - x).norm() <= reach {
                        out.push(*p);
                    }
                }
            }
        }
        out
    }

    /// B_ofd: the ring's smallest reading, also bounded by remembered boundary
    /// points in the rays' blind spots.
    fn disk(&self, scan: &Scan) -> Disk {
        let mut d = Disk::from_scan(scan, self.prm.clearance());
        let x = scan.at();
        for p in self.map_near(x, scan.max_range) {
            d.r = d.r.min(((p - x).norm() - self.prm.clearance()).max(0.0));
        }
        for e in scan.edges(self.gap()) {
            d.r =
                d.r.min((trace::segment_distance(e.0, e.1, x) - self.prm.clearance()).max(0.0));
        }
        d
    }

    /// Readings differing by more than this are different boundaries (a gap
    /// the robot's disk might pass).
    fn gap(&self) -> f64 {
        2.0 * self.prm.clearance() + 0.5
    }

    fn charges(&self) -> Charges {
        Charges {
            goal: 1.0,
            obstacle: 10.0,
            radius: self.prm.radius,
        }
    }

    fn speeds(&self, field: &Field) -> (f64, f64) {
        let g = field.speed(self.prm.v_max, self.prm.k, 0.2 * self.prm.v_max);
        (g, g.max(0.5 * self.prm.v_max))
    }

    // ----- the reactive planner ----------------------------------------------

    fn reactive(&mut self, sim: &mut dyn Driven) {
        let max = self.prm.max_partial_plans;
        for _ in 0..max {
            if self.over(sim) || self.cap_reached() {
                return;
            }
            let scan = self.scan(sim);
            let disk = self.disk(&scan);
            let x = scan.at();
            let dg = (self.goal - x).norm();
            if dg < self.best_goal_distance - 0.25 {
                self.best_goal_distance = dg;
                self.best_at = x;
                self.stall = 0;
            }
            if self.known.is_some() && self.try_skill(sim, &scan, false) {
                continue;
            }
            if self.known.is_some() {
                match self.map_step(sim, &scan, disk) {
                    guide::MapStep::Ran => continue,
                    guide::MapStep::Over => return,
                    // No straight move along the path fits: one step of the
                    // paper's field (from there the map plans again).
                    guide::MapStep::Stuck if disk.r >= self.prm.critical_radius => {
                        if !self.free_step(sim, &scan, disk) {
                            return;
                        }
                        continue;
                    }
                    // Too near a boundary for that: the paper's planner
                    // (boundary tracing) takes over, as where the map has no
                    // path.
                    guide::MapStep::Stuck => {}
                    // The known map separates robot and goal: the paper's
                    // planner, boundary tracing and its Bug1 test, decides.
                    guide::MapStep::NoPath => {}
                }
            }
            let stuck = self.stall >= STALL_STEPS;
            if dg > disk.r && (disk.r < self.prm.critical_radius || stuck) {
                self.stall = 0;
                if self.try_skill(sim, &scan, true) {
                    continue;
                }
                match self.trace_episode(sim, &scan) {
                    Episode::Left => continue,
                    Episode::Over => return,
                    Episode::GaveUp(msg) => {
                        self.gave_up = Some(msg);
                        return;
                    }
                }
            }
            self.stall += 1;
            if !self.free_step(sim, &scan, disk) {
                return;
            }
        }
    }

    // ----- the report ----------------------------------------------------------

    fn report(mut self, sim: &mut dyn Driven, mut memory: WorldMemory) -> PlannerReport {
        if !sim.is_over() {
            // A bounded give-up: the plan ran out without reaching the goal.
            let msg = self.gave_up.clone().unwrap_or_else(|| self.cap_message());
            sim.give_up(msg);
        }
        let stop = sim.mission_stop().map(|s| s.cause.clone());
        let (outcome, message) = match &stop {
            Some(Cause::Goal) => (Outcome::GoalReached, None),
            Some(Cause::Collision) => (
                Outcome::Collision,
                Some("the robot touched an obstacle".to_string()),
            ),
            Some(Cause::MaxTime) => (
                Outcome::MaxTime,
                Some("the mission's max_time was reached".to_string()),
            ),
            Some(Cause::Error(m)) => (Outcome::Error, Some(m.clone())),
            Some(Cause::Zeno(m)) => (Outcome::Zeno, Some(m.clone())),
            Some(Cause::Cancelled) => (Outcome::Cancelled, None),
            None => (Outcome::Completed, sim.gave_up().map(str::to_string)),
            _ => (Outcome::Error, None),
        };
        let reached = matches!(stop, Some(Cause::Goal));
        let start = sim.mission().start.clone();
        let (sx, sy, sth) = sim.mission().model.pose_of(&start);
        let planned_theta: f64 = self.infos.iter().filter_map(|i| i.planned_theta).sum();
        let theta = self.executed_theta();
        let stored = reached.then(|| StoredPlan {
            start: [sx, sy, sth],
            goal: [self.goal.x, self.goal.y],
            theta,
            centres: self.centres.clone(),
            atoms: self.alpha.docs.clone(),
            partial_plans: self.plans.clone(),
        });
        memory.merge(&self.disks, &self.links, stored);
        self.skill_gains();
        let skills = self.skill_spans(sim);
        let skill_library = sim.mission().bank.library;
        self.bank_used.sort_unstable();
        self.bank_used.dedup();
        let modes = PlanMode::ALL
            .iter()
            .map(|m| {
                let n = self.infos.iter().filter(|i| i.mode == Some(*m)).count();
                (m.as_str().to_string(), n)
            })
            .collect();
        PlannerReport {
            kind: "pnmr".into(),
            sensor: Some(self.ring.name.clone()),
            params: Some(self.prm.report()),
            atoms: self.alpha.docs.clone(),
            partial_plans: self.plans,
            partial_plans_info: self.infos,
            modes,
            disks: self.disks.iter().map(|d| d.to_array()).collect(),
            world_map_points: self.map.len(),
            hit_points: self
                .hits
                .iter()
                .map(|h| HitPoint {
                    at: [h.at.x, h.at.y],
                    visits: h.visits,
                })
                .collect(),
            retrace_error: self.retrace_error,
            proximity: self.proximity.as_ref().map(|p| p.0.clone()),
            backoffs: self.backoffs,
            known_map: self.known.as_ref().map(|k| k.report()),
            reused: self.reused,
            bank_used: self.bank_used,
            skills,
            skill_library,
            planned_theta,
            theta,
            world_memory: Some(memory),
            outcome: Some(outcome),
            message,
        }
    }

    /// Θ of what ran: executed durations of the partial plans plus τ|Γ|.
    fn executed_theta(&self) -> f64 {
        let dur: f64 = self.infos.iter().map(|i| i.time[1] - i.time[0]).sum();
        let len: usize = self.infos.iter().map(|i| i.length).sum();
        dur + self.prm.tau * len as f64
    }
}
