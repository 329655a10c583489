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
//!
//! When the disk falls below the **critical radius** (or the field makes no
//! progress), the robot traces the boundary ([`trace`], §6.5.2): the heuristic
//! f = D(X_robot, X_init) against f_s, retracing by the past partial plans in
//! reverse order with −α scaling (Remark 6.5.2), the other direction, then
//! f_s ← α f_s; the hit points met en route (the world map) guard against cycles.
//! A stored world's memory ([`memory`], §6.5.3) gives later missions a plan
//! built by the shortcut rules. Every loop is bounded: `max_partial_plans`,
//! the mission's `max_time`, T^p, the growth count of f_s.

pub mod alphabet;
pub mod local;
pub mod memory;
pub mod trace;

use super::document::PoolEntry;
use super::executor::{Cause, PartialPlanEnd, Sim};
use super::geometry::Point;
use super::sensors::SensorKind;
use super::waypoints::wrap;
use alphabet::{partial_plan_doc, predict, reversal, theta, turn_move, Alphabet, Ring, Step};
use local::{control_point, Charges, Disk, Field, Scan};
use mdle_client::wire::{BehaviorItem, EntryKind, PartialPlanDoc, PnmrDoc};
use memory::{StoredPlan, WorldMemory};
use serde_json::{json, Value};
use std::collections::HashMap;
use trace::Side;

/// Most times f_s grows (×α) at one hit point before the planner gives up.
pub const MAX_TRACE_GROWTHS: usize = 5;
/// Most visits of one hit point before the planner calls it a cycle.
pub const MAX_HIT_VISITS: usize = 4;
/// Most times the plan from the world memory is rebuilt after a cut leg.
pub const MAX_REPLANS: usize = 4;
/// Free steps without progress toward the goal before tracing is forced.
pub const STALL_STEPS: usize = 4;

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
}

impl Params {
    fn new(cfg: &PnmrDoc, sim: &Sim, ring: &Ring) -> Params {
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

    fn as_json(&self) -> Value {
        json!({"v_max": self.v_max, "k": self.k, "critical_radius": self.critical_radius,
               "epsilon": self.epsilon, "trace_distance": self.trace_distance,
               "trace_growth": self.trace_growth, "max_partial_plans": self.max_partial_plans,
               "trace_offset": self.trace_offset(), "learn": self.learn, "use_bank": self.use_bank})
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
    infos: Vec<Value>,
    disks: Vec<Disk>,
    centres: Vec<[f64; 2]>,
    map: HashMap<(i64, i64), Point>,
    hits: Vec<Hit>,
    bank_used: Vec<i64>,
    reused: Value,
    best_goal_distance: f64,
    stall: usize,
    retrace_error: f64,
    gave_up: Option<String>,
    /// Goal distance and step index of the trace's point nearest the goal.
    loop_best: (f64, usize),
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
}

/// Runs the planner on `sim` until the goal is reached or it gives up; returns
/// its report: `atoms` and `partial_plans` (index = p, as executed; the bank
/// rule reads them), `disks`, `partial_plans_info`, `reused`, `bank_used`,
/// `world_memory`, `outcome`, `message`.
pub fn run(sim: &mut Sim, cfg: &PnmrDoc) -> Value {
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
        sim.abort(msg.clone());
        return json!({"kind": "pnmr", "atoms": [], "partial_plans": [], "disks": [],
                      "outcome": "error", "message": msg});
    };
    let Some(goal) = m.goal else {
        sim.abort("the PNMR planner needs a mission goal");
        return json!({"kind": "pnmr", "atoms": [], "partial_plans": [], "disks": []});
    };
    let prm = Params::new(cfg, sim, &ring);
    let proximity = m
        .sensors
        .iter()
        .find(|s| matches!(s.kind, SensorKind::Proximity))
        .map(|s| (s.name.clone(), prm.radius + 0.5 * prm.epsilon));
    let prox_ref = proximity.as_ref().map(|(n, f)| (n.as_str(), *f));
    let alpha = match Alphabet::new(sim, &ring, prm.clearance(), 2.0 * prm.epsilon, prox_ref) {
        Ok(a) => a,
        Err(e) => {
            sim.abort(e.clone());
            return json!({"kind": "pnmr", "atoms": [], "partial_plans": [], "disks": [],
                          "outcome": "error", "message": e});
        }
    };
    let memory = WorldMemory::from_value(m.resolved.world_memory.as_ref());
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
        map: HashMap::new(),
        hits: Vec::new(),
        bank_used: Vec::new(),
        reused: json!({"world_memory": false}),
        best_goal_distance: f64::INFINITY,
        stall: 0,
        retrace_error: 0.0,
        gave_up: None,
        loop_best: (f64::INFINITY, 0),
        links: Vec::new(),
        last_heading: None,
        sweep_sign: 1.0,
        unusable: Vec::new(),
        proximity,
        backoffs: 0,
    };
    if pl.prm.learn && !memory.disks.is_empty() {
        pl.follow_memory(sim, &memory);
    }
    pl.reactive(sim);
    pl.report(sim, memory)
}

impl Planner<'_> {
    // ----- execution ---------------------------------------------------------

    /// Builds partial plan p from `steps` and runs it; records it for the report.
    fn exec(
        &mut self,
        sim: &mut Sim,
        steps: &[Step],
        mode: &str,
        info: Value,
    ) -> Option<PartialPlanEnd> {
        let doc = partial_plan_doc(
            format!("pnmr{}_{mode}", self.plans.len()),
            steps,
            &format!("PNMR {mode} partial plan"),
        );
        let from = sim.pose();
        let end = self.exec_doc(sim, doc, mode, info, None);
        // A turn-move word moves the centre along one straight segment, known
        // free once run (even when ξ_nc cut it short): a link of the world memory.
        let (x, y, _) = sim.pose();
        let straight = steps.iter().filter(|s| s.atom != alphabet::TURN).count() <= 1;
        let moved = (x - from.0).hypot(y - from.1) > 1e-6;
        let collided = matches!(sim.mission_stop(), Some(st) if st.cause == Cause::Collision);
        if straight && moved && !collided && mode != "retrace" && end.is_some() {
            self.links.push([from.0, from.1, x, y]);
        }
        if mode != "retrace" && end.as_ref().is_some_and(|e| !e.mission_over) {
            self.back_off_if_blocked(sim, from);
        }
        end
    }

    /// When the proximity floor of ξ_nc stopped a move, something the rays do
    /// not see (a thin wall edge-on between two rays) lies within the floor:
    /// it enters the world map ahead of the robot and the robot backs off
    /// along the path it came by (σ_move⁻, a path known free).
    fn back_off_if_blocked(&mut self, sim: &mut Sim, from: (f64, f64, f64)) {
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
        let info = json!({"backs_off_from": [unseen.x, unseen.y], "proximity": near});
        self.exec(sim, &steps, "retrace", info);
    }

    fn exec_doc(
        &mut self,
        sim: &mut Sim,
        doc: PartialPlanDoc,
        mode: &str,
        mut info: Value,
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
        let (x1, y1, t1) = sim.pose();
        if let Value::Object(o) = &mut info {
            o.insert("p".into(), json!(p));
            o.insert("name".into(), json!(doc.name));
            o.insert("mode".into(), json!(mode));
            o.insert("start".into(), json!([x0, y0, t0]));
            o.insert("end".into(), json!([x1, y1, t1]));
            o.insert("time".into(), json!([time0, sim.time()]));
            o.insert("length".into(), json!(pp.length()));
            o.insert("reason".into(), json!(end.reason));
            o.insert("level".into(), json!(end.level));
            if let Some(id) = bank {
                o.insert("bank".into(), json!(id));
            }
        }
        self.plans.push(doc);
        self.infos.push(info);
        Some(end)
    }

    fn over(&self, sim: &Sim) -> bool {
        sim.is_over() || self.gave_up.is_some()
    }

    fn cap_reached(&self) -> bool {
        self.plans.len() >= self.prm.max_partial_plans
    }

    // ----- the world map -----------------------------------------------------

    /// Reads the ring and records the detected boundary points in the world map.
    fn scan(&mut self, sim: &Sim) -> Scan {
        let s = Scan::read(sim, &self.ring);
        for (_, p) in s.hits() {
            let key = ((p.x / 0.25).floor() as i64, (p.y / 0.25).floor() as i64);
            self.map.entry(key).or_insert(p);
        }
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

    // ----- §6.5.3: the plan from the world memory ----------------------------

    /// Follows the plan built from the world memory (§6.5.3). A leg cut by
    /// ξ_nc means a remembered disk was not free after all (an obstacle in a
    /// blind spot when it was seen): the disks holding what the rays now see
    /// are dropped and the plan is rebuilt from here, at most
    /// [`MAX_REPLANS`] times; then the reactive planner takes over.
    fn follow_memory(&mut self, sim: &mut Sim, mem: &WorldMemory) {
        let mut disks = memory::prune(mem.disk_list(), memory::MAX_DISKS);
        let known = disks.len();
        let (v, w) = (self.prm.v_max, self.prm.v_max);
        let goal_r = sim.mission().goal.map_or(0.0, |g| g.radius);
        let mut links = mem.link_list();
        let (mut legs, mut done, mut replans, mut dropped) = (0usize, 0usize, 0usize, 0usize);
        let mut used: Vec<Disk> = Vec::new();
        let mut planned_once = false;
        'plans: for attempt in 0..=MAX_REPLANS {
            if self.over(sim) || self.cap_reached() {
                break;
            }
            let Some(path) = memory::shortcut(
                &disks,
                &links,
                sim.pose(),
                (self.goal, goal_r),
                0.05,
                (v, w, self.prm.tau),
            ) else {
                break;
            };
            planned_once = true;
            replans = attempt;
            for win in path.windows(2) {
                for d in &disks {
                    let near = trace::segment_distance(win[0], win[1], d.c()) < d.r;
                    if near && !used.contains(d) {
                        used.push(*d);
                    }
                }
            }
            legs += path.len() - 1;
            for win in path.windows(2) {
                if self.over(sim) || self.cap_reached() {
                    break 'plans;
                }
                let pose = sim.pose();
                let to = (win[1].x, win[1].y);
                let steps = turn_move(pose, to, v, w);
                if steps.is_empty() {
                    done += 1;
                    continue;
                }
                let planned = theta(&steps, self.prm.tau);
                let info = json!({"control_point": [to.0, to.1], "planned_theta": planned,
                    "candidates": [{"kind": "turn_move", "theta": planned}], "chosen": "turn_move",
                    "plan": attempt});
                if self.exec(sim, &steps, "shortcut", info).is_none() {
                    return;
                }
                self.centres.push([pose.0, pose.1]);
                let (x, y, _) = sim.pose();
                if (Point::new(x, y) - win[1]).norm() > 1e-3 {
                    if sim.is_over() {
                        break 'plans;
                    }
                    // ξ_nc cut the leg: drop the disks that hold what is seen now.
                    let scan = self.scan(sim);
                    let seen: Vec<Point> = scan.hits().map(|h| h.1).collect();
                    let c = self.prm.clearance();
                    let before = disks.len();
                    disks.retain(|d| seen.iter().all(|p| (p - d.c()).norm() >= d.r + c - 1e-9));
                    dropped += before - disks.len();
                    // The part of the leg just run is known free: a link back.
                    links.push((Point::new(pose.0, pose.1), Point::new(x, y)));
                    continue 'plans;
                }
                done += 1;
            }
            break;
        }
        self.disks.extend(used.iter().copied());
        self.reused = if planned_once {
            json!({"world_memory": true, "used": true, "disks_known": known,
                "disks_used": used.len(), "disks_dropped": dropped, "replans": replans,
                "legs_planned": legs, "legs_completed": done,
                "links_known": links.len(), "plans_known": mem.plans.len(),
                "rules": ["(i) contained disks dropped", "(ii) C_i to C_i+2 inside B_i ∪ B_i+1",
                          "(iii) longer segments inside the union of disks"]})
        } else {
            json!({"world_memory": true, "disks_known": known, "used": false,
                "why": "start or goal outside the explored region, or no chain of segments inside it"})
        };
    }

    // ----- the reactive planner ----------------------------------------------

    fn reactive(&mut self, sim: &mut Sim) {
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
                self.stall = 0;
            }
            let stuck = self.stall >= STALL_STEPS;
            if dg > disk.r && (disk.r < self.prm.critical_radius || stuck) {
                self.stall = 0;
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

    /// One partial plan in the obstacle-free disk (§6.5.1, steps 1-5 of §6.5).
    fn free_step(&mut self, sim: &mut Sim, scan: &Scan, disk: Disk) -> bool {
        let x = scan.at();
        let pose = scan.pose;
        let field = Field::at(scan, self.goal, self.charges());
        let (v, w) = self.speeds(&field);
        let to_goal = self.goal - x;
        let (cp, dir) = if to_goal.norm() <= disk.r {
            (self.goal, to_goal.y.atan2(to_goal.x))
        } else {
            let mut dir = field.direction();
            // A heading kept from the last scan would keep the rays' blind
            // wedges where they were: offset the control point by a quarter of
            // the ray spacing (alternating sides) so the turn sweeps them.
            let kept = self
                .last_heading
                .is_some_and(|h| wrap(pose.2 - h).abs() < 0.05);
            if kept && wrap(dir - pose.2).abs() < 0.05 {
                self.sweep_sign = -self.sweep_sign;
                dir += self.sweep_sign * 0.25 * scan.spacing();
            }
            (control_point(&disk, dir), dir)
        };
        // Candidates from the alphabet, and the bank; least Θ plus the distance
        // still to cover to the control point at speed v.
        let mut cands: Vec<(String, Vec<Step>, f64, Option<usize>)> = Vec::new();
        let tm = turn_move(pose, (cp.x, cp.y), v, w);
        if tm.is_empty() {
            return false;
        }
        cands.push((
            "turn_move".into(),
            tm.clone(),
            theta(&tm, self.prm.tau),
            None,
        ));
        // Move alone keeps the heading, hence the rays' directions: a thin wall
        // inside the wedge between two rays stays unseen along a straight run,
        // so it is admissible only when the rays have turned since the last scan.
        let swept = self
            .last_heading
            .is_none_or(|h| wrap(pose.2 - h).abs() > 1e-3);
        if swept {
            let straight = vec![Step::forward(disk.r.max(1e-6), v)];
            let end = predict(pose, &straight);
            let miss = (Point::new(end.0, end.1) - cp).norm();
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
                let score = e.performance.theta + (endp - cp).norm() / v;
                cands.push((format!("bank:{}", e.id), Vec::new(), score, Some(i)));
            }
        }
        let cand_json: Vec<Value> = cands
            .iter()
            .map(|c| json!({"kind": c.0, "theta": c.2}))
            .collect();
        // The least Θ; a bank entry that does not compile here is set aside.
        let mut bank_doc = None;
        let (kind, steps, score, pool_i) = loop {
            let best = cands
                .iter()
                .enumerate()
                .min_by(|a, b| a.1 .2.total_cmp(&b.1 .2))
                .map(|(i, _)| i)
                .unwrap_or(0);
            let c = cands.swap_remove(best);
            match c.3 {
                None => break c,
                Some(i) => match self.bank_doc(sim, i) {
                    Some(d) => {
                        bank_doc = Some(d);
                        break c;
                    }
                    None => {
                        self.unusable.push(i);
                    }
                },
            }
        };
        let info = json!({"disk": disk.to_array(), "control_point": [cp.x, cp.y],
            "direction": dir, "speed": v, "turn_rate": w,
            "f_a": [field.fa.x, field.fa.y], "f_r": [field.fr.x, field.fr.y],
            "candidates": cand_json, "chosen": kind, "planned_theta": score});
        self.disks.push(disk);
        self.centres.push([x.x, x.y]);
        if let (Some(i), Some(doc)) = (pool_i, bank_doc) {
            let id = self.pool[i].id;
            self.bank_used.push(id);
            return self.exec_doc(sim, doc, "bank", info, Some(id)).is_some();
        }
        if steps.len() < 2 || steps[0].atom != alphabet::TURN {
            return self.exec(sim, &steps, "free", info).is_some();
        }
        // Turn first and read the rays again: the new heading sweeps the rays
        // over the old blind wedges; the move is cut to the disk seen from both.
        let Some(e) = self.exec(sim, &steps[..1], "free", info) else {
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
        let info2 = json!({"disk": disk2.to_array(), "control_point": [cp.x, cp.y], "direction": dir,
            "speed": v, "planned_theta": theta(&mv, self.prm.tau), "chosen": "move (after turn)",
            "candidates": [{"kind": "move", "theta": theta(&mv, self.prm.tau)}]});
        self.exec(sim, &mv, "free", info2).is_some()
    }

    /// Pool entry `i` as a partial plan of this mission: its atoms join the
    /// alphabet (an identical definition is shared, a different one is renamed
    /// `bank<id>_<name>`), and its ξ^p gains ξ_nc (eq. 11: the ring's minimum
    /// above radius + ε, and the forward corridor), Prop. 6.4.2 for a program
    /// not written with it. `None` (and the entry is set aside) when it does
    /// not compile in this mission.
    fn bank_doc(&mut self, sim: &Sim, i: usize) -> Option<PartialPlanDoc> {
        let e = &self.pool[i];
        let (id, body, kind) = (e.id, e.body.clone(), e.kind);
        let mut trial = self.alpha.clone();
        let names = trial.add(sim, &body.atoms, &format!("bank{id}"))?;
        let rename: HashMap<String, String> = body
            .atoms
            .iter()
            .map(|a| a.name.clone())
            .zip(names)
            .collect();
        let fix = |sa: &mut mdle_client::wire::ScaledAtomDoc| {
            if let Some(n) = rename.get(&sa.atom) {
                sa.atom = n.clone();
            }
        };
        let guard = format!(
            "{} > {:?} && {}",
            self.ring.name,
            self.prm.clearance(),
            self.ring
                .xi_nc(true, self.prm.clearance(), 2.0 * self.prm.epsilon)
        );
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
        doc.xi = Some(mdle_client::wire::ExprSrc::Text(match &doc.xi {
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

    // ----- §6.5.2: tracing boundaries ----------------------------------------

    fn trace_episode(&mut self, sim: &mut Sim, scan: &Scan) -> Episode {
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
                                Episode::GaveUp(
                                    self.gave_up
                                        .clone()
                                        .unwrap_or_else(|| "retracing failed".to_string()),
                                )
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

    fn cap_message(&self) -> String {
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
    fn trace_direction(
        &mut self,
        sim: &mut Sim,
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
                let info = json!({"control_point": [to.x, to.y], "side": side.name(), "f": (x - x_init).norm(),
                    "f_s": f_s, "speed": v, "turn_rate": w, "planned_theta": planned,
                    "candidates": [{"kind": "turn_move", "theta": planned}], "chosen": "leave"});
                if !steps.is_empty() {
                    match self.exec(sim, &steps, "trace", info) {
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
            let info = json!({"disk": disk.to_array(), "control_point": [t.x, t.y], "side": side.name(),
                "f": f, "f_s": f_s, "speed": v, "turn_rate": w, "planned_theta": planned,
                "candidates": [{"kind": "turn_move", "theta": planned}], "chosen": "turn_move"});
            self.disks.push(disk);
            self.centres.push([x.x, x.y]);
            match self.exec(sim, &steps, "trace", info) {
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
    fn retrace(&mut self, sim: &mut Sim, from: usize, start: (f64, f64, f64)) -> bool {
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
            let info = json!({"retraces": p, "planned_theta": planned});
            match self.exec(sim, &steps, "retrace", info) {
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
            let info = json!({"corrects_retrace_by": err});
            match self.exec(sim, &steps, "retrace", info) {
                None => return false,
                Some(e) if e.mission_over => return false,
                Some(_) => {}
            }
        }
        !sim.is_over()
    }

    // ----- the report ----------------------------------------------------------

    fn report(mut self, sim: &mut Sim, mut memory: WorldMemory) -> Value {
        if !sim.is_over() {
            let msg = self.gave_up.clone().unwrap_or_else(|| self.cap_message());
            sim.abort(msg);
        }
        let stop = sim.mission_stop().map(|s| s.cause.clone());
        let (outcome, message) = match &stop {
            Some(Cause::Goal) => ("goal_reached", None),
            Some(Cause::Collision) => (
                "collision",
                Some("the robot touched an obstacle".to_string()),
            ),
            Some(Cause::MaxTime) => (
                "max_time",
                Some("the mission's max_time was reached".to_string()),
            ),
            Some(Cause::Error(m)) => ("error", Some(m.clone())),
            Some(Cause::Zeno) => ("zeno", None),
            Some(Cause::Cancelled) => ("cancelled", None),
            _ => ("error", None),
        };
        let reached = matches!(stop, Some(Cause::Goal));
        let start = sim.mission().start.clone();
        let (sx, sy, sth) = sim.mission().model.pose_of(&start);
        let planned_theta: f64 = self
            .infos
            .iter()
            .filter_map(|i| i.get("planned_theta").and_then(Value::as_f64))
            .sum();
        let stored = reached.then(|| StoredPlan {
            start: [sx, sy, sth],
            goal: [self.goal.x, self.goal.y],
            theta: 0.0,
            centres: self.centres.clone(),
            atoms: self.alpha.docs.clone(),
            partial_plans: self.plans.clone(),
        });
        let mut stored = stored;
        if let Some(s) = &mut stored {
            s.theta = self.executed_theta();
        }
        memory.merge(&self.disks, &self.links, stored);
        self.bank_used.sort_unstable();
        self.bank_used.dedup();
        let modes = ["free", "trace", "retrace", "shortcut", "bank"];
        let counts: serde_json::Map<String, Value> = modes
            .iter()
            .map(|m| {
                let n = self
                    .infos
                    .iter()
                    .filter(|i| i.get("mode").and_then(Value::as_str) == Some(m))
                    .count();
                (m.to_string(), json!(n))
            })
            .collect();
        json!({
            "kind": "pnmr",
            "sensor": self.ring.name,
            "params": self.prm.as_json(),
            "atoms": self.alpha.docs,
            "partial_plans": self.plans,
            "partial_plans_info": self.infos,
            "modes": counts,
            "disks": self.disks.iter().map(|d| d.to_array()).collect::<Vec<_>>(),
            "world_map_points": self.map.len(),
            "hit_points": self.hits.iter().map(|h| json!({"at": [h.at.x, h.at.y], "visits": h.visits})).collect::<Vec<_>>(),
            "retrace_error": self.retrace_error,
            "proximity": self.proximity.as_ref().map(|p| p.0.clone()),
            "backoffs": self.backoffs,
            "reused": self.reused,
            "bank_used": self.bank_used,
            "planned_theta": planned_theta,
            "theta": self.executed_theta(),
            "world_memory": memory,
            "outcome": outcome,
            "message": message,
        })
    }

    /// Θ of what ran: executed durations of the partial plans plus τ|Γ|.
    fn executed_theta(&self) -> f64 {
        let dur: f64 = self
            .infos
            .iter()
            .filter_map(|i| {
                let t = i.get("time")?.as_array()?;
                Some(t.get(1)?.as_f64()? - t.first()?.as_f64()?)
            })
            .sum();
        let len: f64 = self
            .infos
            .iter()
            .filter_map(|i| i.get("length").and_then(Value::as_f64))
            .sum();
        dur + self.prm.tau * len
    }
}
