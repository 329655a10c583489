//! The map-guided step (`"guide": "map"`, the default): the control point
//! lies on the shortest path through what the robot has seen
//! ([`super::map::KnownMap`]), as far along it as the known points leave a
//! straight move clear and the rays can certify ([`REACH`] of their range).
//! The move runs as the free step's partial plan does: its sweep
//! and the ξ^p of its corridor, every move guarded by ξ_nc, so the executed
//! path stays collision-free (Prop. 6.4.2). Where the known map has no path,
//! or no straight move along it fits, the paper's step (the potential field,
//! boundary tracing and its Bug1 test) takes over for that step.

use super::alphabet::{theta, turn_move};
use super::local::{Disk, Scan};
use super::map::KnownMap;
use super::*;
use crate::geometry::Point;
use crate::ksm::Driven;
use mdle_wire::planner::{CandidateInfo, PartialPlanInfo, PlanMode};

/// The ring's readings are logged every this far moved, m.
pub const LOG_SPACING: f64 = 0.25;
/// ... or turned, rad (2°).
pub const LOG_TURN: f64 = 0.035;
/// Most readings the log holds between two partial plans.
pub const LOG_CAP: usize = 8192;
/// A map-guided move is at most this share of the rays' reach. Its sweep
/// certifies the corridor by sampling directions, and a thin wall met end-on
/// whose end lies near the reach subtends almost nothing from the start (it
/// reaches on past the rays' range): from half the range, a wall end 0.01 m
/// beside the line of the move subtends more than the sweep's step (0.04°).
pub const REACH: f64 = 0.55;
/// What a map-guided move keeps beyond the clearance from known points, m.
pub const MARGIN: f64 = 0.1;
/// Largest lateral offset of a map move's end from the grid path, m.
pub const JITTER: f64 = 0.08;
/// Directions tried for a short move when no path point in sight fits.
const FAN: usize = 24;
/// Path points tried past the last one in sight before the search stops.
const SIGHT_MISSES: usize = 12;

/// How a map-guided step went.
pub(super) enum MapStep {
    /// A partial plan ran.
    Ran,
    /// The mission is over.
    Over,
    /// The known map separates robot and goal.
    NoPath,
    /// No straight move along the path fits.
    Stuck,
}

impl Planner<'_> {
    /// Starts the known map and the ring's sensor log (map guide only).
    pub(super) fn start_map(&mut self, sim: &mut dyn Driven) {
        let Some(goal) = sim.mission().goal else {
            return;
        };
        let logging = sim.log_readings(
            &self.ring.rays[0],
            self.ring.count,
            LOG_SPACING,
            LOG_TURN,
            LOG_CAP,
        );
        if !logging {
            return;
        }
        let (x, y, _) = sim.pose();
        self.known = Some(KnownMap::new(
            Point::new(x, y),
            self.goal,
            goal.radius,
            self.prm.clearance(),
        ));
    }

    /// Adds what the ring read since the last call (the sensor log) to the
    /// known map; after every partial plan, whatever its mode.
    pub(super) fn ingest(&mut self, sim: &mut dyn Driven) {
        let log = sim.take_log();
        for r in &log {
            self.erase_seen(r.pose, &r.values);
            self.add_reading(r.pose, &r.values);
        }
    }

    /// Adds one reading of the ring at `pose` to the known map: every hit,
    /// and the chord between the hits of neighbouring rays when it is too
    /// short for the robot to pass anyway (shorter than twice the blocking
    /// radius), so the sparse hits of a far boundary do not leave holes the
    /// path would try; a longer chord may span a real gap and is left out.
    pub(super) fn add_reading(&mut self, pose: (f64, f64, f64), d: &[f64]) {
        let Some(known) = self.known.as_mut() else {
            return;
        };
        let reach = self.ring.max_range;
        let (x, y, th) = pose;
        let pt = |k: usize| {
            let a = th + self.ring.angle(k);
            Point::new(x + d[k] * a.cos(), y + d[k] * a.sin())
        };
        let n = d.len().min(self.ring.count);
        let span = 2.0 * known.inflate();
        for k in 0..n {
            if d[k] >= reach {
                continue;
            }
            let p = pt(k);
            known.add(p);
            let j = (k + 1) % n;
            if j != k && d[j] < reach {
                let q = pt(j);
                let len = (q - p).norm();
                if len < span {
                    let steps = (len / map::POINT_KEY).ceil() as usize;
                    for s in 1..steps {
                        known.add(p + (q - p) * (s as f64 / steps as f64));
                    }
                }
            }
        }
    }

    /// One map-guided step from the pose of `scan` (B_ofd `disk` is kept for
    /// the world memory and the report). `scan` is the planner's own
    /// [`Planner::scan`], which has fed the known map.
    pub(super) fn map_step(&mut self, sim: &mut dyn Driven, scan: &Scan, disk: Disk) -> MapStep {
        let x = scan.at();
        let pose = scan.pose;
        let Some(target) = self.map_target(scan) else {
            return self.stuck_at(x);
        };
        let v = self.prm.v_max;
        let steps = turn_move(pose, (target.x, target.y), v, v);
        if steps.is_empty() {
            return MapStep::Stuck;
        }
        let planned = theta(&steps, self.prm.tau);
        let to = target - x;
        let info = PartialPlanInfo {
            disk: Some(disk.to_array()),
            control_point: Some([target.x, target.y]),
            direction: Some(to.y.atan2(to.x)),
            speed: Some(v),
            turn_rate: Some(v),
            candidates: vec![CandidateInfo {
                kind: "turn_move".into(),
                theta: planned,
            }],
            chosen: Some("map".into()),
            planned_theta: Some(planned),
            ..Default::default()
        };
        self.disks.push(disk);
        self.centres.push([x.x, x.y]);
        // A corridor the sweep finds occupied (a boundary between two hits
        // the map did not join) is run again cut short of what it found, as
        // the free step's is: nearer, the hits are denser.
        let end = self.exec(sim, &steps, PlanMode::Free, info);
        let (x1, y1, _) = sim.pose();
        match end {
            Some(e) if !e.mission_over => {
                // A step that did not move (ξ_nc cut it where it began) twice
                // in a row: the paper's step takes over once.
                if (x1 - x.x).hypot(y1 - x.y) < MIN_MOVE {
                    self.map_stuck += 1;
                    if self.map_stuck >= 2 {
                        self.map_stuck = 0;
                        return self.stuck_at(Point::new(x1, y1));
                    }
                } else {
                    self.map_stuck = 0;
                }
                MapStep::Ran
            }
            _ => MapStep::Over,
        }
    }

    /// No move along the known path fits from `x` (a passage the guards do
    /// not let the robot into): the path's way in is marked blocked in the
    /// known map, a point a little beyond the robot's own blocking radius on
    /// it, as a D* Lite robot marks an edge it could not traverse, so the
    /// next search takes another way (or finds none, and the paper's planner
    /// decides). Bounded: one point per step.
    fn stuck_at(&mut self, x: Point) -> MapStep {
        let Some(known) = self.known.as_mut() else {
            return MapStep::Stuck;
        };
        let Some(path) = known.path(x) else {
            return MapStep::NoPath;
        };
        let beyond = known.inflate() + 2.0 * map::CELL;
        if let Some(p) = path.iter().find(|p| (**p - x).norm() >= beyond) {
            known.add(*p);
        }
        MapStep::Stuck
    }

    /// The control point: the farthest point of the known shortest path that
    /// is in sight on the grid, within what the rays certify, and whose
    /// straight move keeps the clearance from every known point and the
    /// boundary the rays sample now. `None` without a path or such a point.
    fn map_target(&mut self, scan: &Scan) -> Option<Point> {
        let x = scan.at();
        let c = self.prm.clearance();
        let reach = (REACH * self.ring.max_range).max(MIN_MOVE);
        let hits: Vec<Point> = scan.hits().map(|(_, p)| p).collect();
        let known = self.known.as_mut()?;
        let path = known.path(x)?;
        let mut sight = Vec::new();
        let mut misses = 0;
        for q in path.iter().skip(1) {
            if (*q - x).norm() > reach {
                break;
            }
            if known.line_free(x, *q) {
                sight.push(*q);
                misses = 0;
            } else {
                misses += 1;
                if misses > SIGHT_MISSES {
                    break;
                }
            }
        }
        if path.len() == 1 && (self.goal - x).norm() <= reach {
            sight.push(self.goal);
        }
        // The farthest in sight whose move is clear of what is known, as the
        // guards judge it: extended by the brake ξ_nc keeps clear ahead, it
        // keeps the clearance (a move ξ_nc would cut where it begins is no
        // move), and along the move itself a margin more (between two known
        // points the boundary may bulge toward it; more after a step that
        // did not move). Where no such point is in sight (a narrow gap, a
        // corner near the path), the margin is left out.
        let brake = 2.0 * self.prm.epsilon;
        let margin = MARGIN * (1 + self.map_stuck) as f64;
        let fits = |q: &Point, margin: f64| {
            let d = (*q - x).norm();
            if d < MIN_MOVE {
                return false;
            }
            let u = (*q - x) / d;
            let mut pts = known.points_near(x, *q + u * (c + brake), c + margin + 0.1);
            pts.extend(hits.iter().copied());
            brake_clear(x, u, d + c + brake, &pts, c) && corridor_clear(x, u, d, &pts, c + margin)
        };
        let chosen = sight
            .iter()
            .rev()
            .find(|q| fits(q, margin))
            .or_else(|| sight.iter().rev().find(|q| fits(q, 0.0)))
            .copied();
        if let Some(q) = chosen {
            // Off the grid's rows: a path along a row of cell centres runs,
            // step after step, along one line, and a thin wall on that line
            // met end-on is seen by no ray and no sweep from points on it.
            // A small lateral offset, different at each step, keeps the
            // points the robot sweeps from off any one line.
            let d = (q - x).norm();
            let n = Point::new(-(q.y - x.y), q.x - x.x) / d.max(1e-9);
            let k = self.plans.len() as f64;
            let off = JITTER * (std::f64::consts::TAU * (0.618_034 * k).fract()).sin();
            let jittered = q + n * off;
            if fits(&jittered, margin) {
                return Some(jittered);
            }
            return Some(q);
        }
        // None in sight fits (a channel the path enters at an angle the
        // guards refuse): the short move in any direction that fits and ends
        // nearest a point farthest along the path.
        let mut best: Option<(f64, Point)> = None;
        for k in 0..FAN {
            let a = std::f64::consts::TAU * k as f64 / FAN as f64;
            for len in [0.25, 0.5, 1.0, 1.5] {
                let q = x + Point::new(a.cos(), a.sin()) * len;
                if !fits(&q, 0.0) {
                    continue;
                }
                let along = path
                    .iter()
                    .enumerate()
                    .skip(1)
                    .map(|(i, p)| (i, (*p - q).norm()))
                    .filter(|(_, d)| *d <= 0.6)
                    .map(|(i, d)| i as f64 * map::CELL - d)
                    .fold(f64::NEG_INFINITY, f64::max);
                if along > 0.0 && best.is_none_or(|b| along > b.0) {
                    best = Some((along, q));
                }
            }
        }
        if let Some((_, q)) = best {
            return Some(q);
        }
        // Stopped within the clearance of a point (the path leaves past it):
        // first straight away from the points that near, out to the clearance.
        let mut near = known.points_near(x, x, c + 0.1);
        near.extend(hits.iter().copied().filter(|p| (*p - x).norm() <= c + 0.1));
        let away = near
            .iter()
            .map(|p| {
                let v = x - *p;
                v / v.norm().max(1e-9)
            })
            .fold(Point::new(0.0, 0.0), |a, b| a + b);
        let closest = near
            .iter()
            .map(|p| (*p - x).norm())
            .fold(f64::INFINITY, f64::min);
        if near.is_empty() || away.norm() < 1e-6 {
            return None;
        }
        let u = away / away.norm();
        let d = (c + 0.1 - closest).max(MIN_MOVE);
        let mut pts = known.points_near(x, x + u * (d + c + brake), c + 0.1);
        pts.extend(hits.iter().copied());
        brake_clear(x, u, d + c + brake, &pts, c).then_some(x + u * d)
    }
}

/// Whether a straight move from `from` along the unit vector `u` for
/// `length` keeps `clearance` from every point of `pts` ahead of `from`, as
/// the sweep's ξ^p of the corridor tests it (`Planner::corridor_xi`): a point
/// behind the start (or beside it) does not count, any other within the
/// capsule round the move does.
pub fn corridor_clear(from: Point, u: Point, length: f64, pts: &[Point], clearance: f64) -> bool {
    pts.iter().all(|p| {
        let q = *p - from;
        let ahead = q.x * u.x + q.y * u.y;
        let side = q.y * u.x - q.x * u.y;
        ahead <= 0.0 || (ahead - length).max(0.0).hypot(side) >= clearance
    })
}

/// Whether a straight move from `from` along `u` keeps every point of `pts`
/// out of the box ξ_nc of the move atom guards ahead of the robot (less than
/// `clearance` beside its line and less than clearance + brake ahead, from
/// each position of the move, [`super::alphabet::Ring::xi_nc`]): the
/// rectangle `reach` = length + clearance + brake long ahead of `from`.
pub fn brake_clear(from: Point, u: Point, reach: f64, pts: &[Point], clearance: f64) -> bool {
    pts.iter().all(|p| {
        let q = *p - from;
        let ahead = q.x * u.x + q.y * u.y;
        let side = q.y * u.x - q.x * u.y;
        ahead <= 0.0 || ahead > reach || side.abs() >= clearance
    })
}
