//! The peer: what a navigation-stack user would run instead of PNMR. Grid A*
//! replanning under the free-space assumption (the paths D* Lite computes),
//! with the same sensor as the PNMR robot.
//!
//! - **Map.** A grid of [`CELL`] = 0.25 m cells over the field's rectangle
//!   (outside it is blocked). Unknown cells are free. The robot's ring of
//!   [`SONAR_RAYS`] rays (range [`SONAR_RANGE`], ray k at k · 22.5° from the
//!   heading, read with [`Obstacles::ring_cast`], the engine's own ring
//!   sensor, on the same obstacles) is cast at the start and after every
//!   0.25 m of travel; each hit blocks the cells whose centre lies within
//!   [`ROBOT_RADIUS`] + [`EPSILON`] of the hit point.
//! - **Search.** A* from the robot's cell, 8-connected with octile costs and
//!   no corner cutting (a diagonal step needs both cells beside it free), to
//!   any cell whose centre lies within [`GOAL_RADIUS`] of the goal; the
//!   heuristic max(0, |c − goal| − goal radius) is consistent. Each search
//!   expands every cell at most once.
//! - **Motion.** The robot (a point robot of radius [`ROBOT_RADIUS`]) follows
//!   the shortest known path from cell centre to cell centre, heading along
//!   its direction of travel. It replans only when a newly blocked cell lies
//!   on the remaining path: at the next cell centre, or, when the cell it is
//!   driving into is itself blocked, back at the centre it came from.
//! - **Stops.** Goal reached, collision (the robot's disk touches the real
//!   world anywhere on a travelled segment, checked with
//!   [`Obstacles::disk_collides`] every 0.05 m), no path on the known map,
//!   or the step bound (4 edges per cell of the grid).
//! - **Θ**, comparable with PNMR's: the turn-move program of Example 6.2.3
//!   that drives the peer's polyline at v = [`V_MAX`] = 2 m/s and a turn rate
//!   of [`TURN_RATE`] = 2 rad/s, collinear consecutive moves merged:
//!   Θ = Σ (|turn| / 2 + d / 2) + τ · (atoms), τ = 1 (see [`theta`]).

use super::field::{Field, GOAL_RADIUS, ROBOT_RADIUS, SONAR_RANGE, SONAR_RAYS, V_MAX};
use crate::angle::wrap;
use crate::geometry::{Obstacles, Point};
use std::cmp::Reverse;
use std::collections::BinaryHeap;
use std::time::Instant;

/// The peer's grid cell, in metres.
pub const CELL: f64 = 0.25;
/// The margin ε beyond the robot's radius that a hit blocks (the clearance
/// PNMR's collision interrupt keeps), in metres.
pub const EPSILON: f64 = 0.25;
/// Travel between two casts of the ring, in metres.
pub const SCAN_EVERY: f64 = 0.25;
/// The turn rate of the turn atom Θ is measured with, in rad/s.
pub const TURN_RATE: f64 = 2.0;
/// τ of Θ(Γ) = T(Γ) + τ |Γ|.
pub const TAU: f64 = 1.0;
/// Spacing of the collision checks along a travelled segment, in metres.
const CHECK_EVERY: f64 = 0.05;

/// Why the peer stopped.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Stop {
    /// Its cell's centre lies in the goal disk.
    GoalReached,
    /// Its disk touched an obstacle on the last travelled segment.
    Collision,
    /// The known map has no path from its cell to the goal.
    NoKnownPath,
    /// It travelled 4 edges per grid cell without reaching the goal.
    StepLimit,
}

/// One run of the peer on a field.
#[derive(Clone, Debug, PartialEq)]
pub struct PeerRun {
    /// Why it stopped.
    pub stop: Stop,
    /// Whether it reached the goal disk.
    pub reached: bool,
    /// Whether the robot's disk touched the real world on its path.
    pub collided: bool,
    /// Distance travelled, in metres.
    pub distance: f64,
    /// Searches after the first one.
    pub replans: usize,
    /// Cells expanded over all searches.
    pub expansions: usize,
    /// Wall time of the run (sensing, searching, moving, checking), in µs.
    pub wall_us: f64,
    /// Θ of the turn-move program driving `path` (see [`theta`]).
    pub theta: f64,
    /// The travelled polyline, from the start.
    pub path: Vec<[f64; 2]>,
}

/// Θ of the turn-move program (Example 6.2.3) that drives `path` from
/// heading `heading`: consecutive collinear moves are one move, each change
/// of direction one turn (wrapped to (−π, π]); a move of d takes d / [`V_MAX`]
/// and a turn of θ takes |θ| / [`TURN_RATE`]; Θ = T + [`TAU`] · (moves + turns).
pub fn theta(path: &[[f64; 2]], heading: f64) -> f64 {
    let (mut t, mut atoms, mut dir) = (0.0, 0usize, heading);
    let mut moving = false;
    for w in path.windows(2) {
        let (dx, dy) = (w[1][0] - w[0][0], w[1][1] - w[0][1]);
        let d = dx.hypot(dy);
        if d < 1e-12 {
            continue;
        }
        let turn = wrap(dy.atan2(dx) - dir);
        if turn.abs() > 1e-9 {
            t += turn.abs() / TURN_RATE;
            atoms += 1;
            moving = false;
        }
        if !moving {
            atoms += 1;
            moving = true;
        }
        t += d / V_MAX;
        dir = dy.atan2(dx);
    }
    t + TAU * atoms as f64
}

/// The peer's known map: which cells are blocked.
struct Map {
    nx: usize,
    ny: usize,
    blocked: Vec<bool>,
}

impl Map {
    fn centre(&self, k: usize) -> Point {
        Point::new(
            ((k % self.nx) as f64 + 0.5) * CELL,
            ((k / self.nx) as f64 + 0.5) * CELL,
        )
    }

    /// The cell holding `p` (clamped into the grid).
    fn cell_of(&self, p: Point) -> usize {
        let i = ((p.x / CELL).floor().max(0.0) as usize).min(self.nx - 1);
        let j = ((p.y / CELL).floor().max(0.0) as usize).min(self.ny - 1);
        j * self.nx + i
    }

    /// Blocks the cells whose centre lies within `r` of `q`; whether any of
    /// them was free.
    fn block_around(&mut self, q: Point, r: f64) -> bool {
        let lo = |v: f64| ((v - r) / CELL - 0.5).ceil().max(0.0) as usize;
        let hi =
            |v: f64, n: usize| (((v + r) / CELL - 0.5).floor().max(-1.0) as i64).min(n as i64 - 1);
        let mut changed = false;
        let (i1, j1) = (hi(q.x, self.nx), hi(q.y, self.ny));
        for j in lo(q.y) as i64..=j1 {
            for i in lo(q.x) as i64..=i1 {
                let k = j as usize * self.nx + i as usize;
                if !self.blocked[k] && (self.centre(k) - q).norm() <= r {
                    self.blocked[k] = true;
                    changed = true;
                }
            }
        }
        changed
    }
}

/// A* over the known map, its buffers reused between searches.
struct Search {
    g: Vec<f64>,
    parent: Vec<usize>,
    stamp: Vec<u32>,
    closed: Vec<u32>,
    round: u32,
}

const MOVES: [(i64, i64); 8] = [
    (1, 0),
    (-1, 0),
    (0, 1),
    (0, -1),
    (1, 1),
    (1, -1),
    (-1, 1),
    (-1, -1),
];

impl Search {
    fn new(n: usize) -> Search {
        Search {
            g: vec![f64::INFINITY; n],
            parent: vec![usize::MAX; n],
            stamp: vec![0; n],
            closed: vec![0; n],
            round: 0,
        }
    }

    /// The shortest known path from `from` to a goal cell (cells after
    /// `from`, in order), or `None`; adds the cells it expanded to `expanded`.
    fn path(
        &mut self,
        map: &Map,
        from: usize,
        goal: Point,
        expanded: &mut usize,
    ) -> Option<Vec<usize>> {
        self.round += 1;
        let round = self.round;
        let h = |k: usize| ((map.centre(k) - goal).norm() - GOAL_RADIUS).max(0.0);
        let is_goal = |k: usize| (map.centre(k) - goal).norm() <= GOAL_RADIUS;
        let key = |f: f64| Reverse((f * 1e9) as u64);
        self.g[from] = 0.0;
        self.stamp[from] = round;
        self.parent[from] = usize::MAX;
        let mut heap = BinaryHeap::new();
        heap.push((key(h(from)), from));
        let (nx, ny) = (map.nx as i64, map.ny as i64);
        let free = |i: i64, j: i64| {
            i >= 0 && j >= 0 && i < nx && j < ny && !map.blocked[(j * nx + i) as usize]
        };
        while let Some((_, k)) = heap.pop() {
            if self.closed[k] == round {
                continue;
            }
            self.closed[k] = round;
            *expanded += 1;
            if is_goal(k) {
                let mut out = Vec::new();
                let mut c = k;
                while c != from {
                    out.push(c);
                    c = self.parent[c];
                }
                out.reverse();
                return Some(out);
            }
            let (i, j) = ((k % map.nx) as i64, (k / map.nx) as i64);
            for (di, dj) in MOVES {
                let (a, b) = (i + di, j + dj);
                if !free(a, b) || (di != 0 && dj != 0 && !(free(a, j) && free(i, b))) {
                    continue;
                }
                let n = (b * nx + a) as usize;
                if self.closed[n] == round {
                    continue;
                }
                let step = if di != 0 && dj != 0 {
                    CELL * std::f64::consts::SQRT_2
                } else {
                    CELL
                };
                let g = self.g[k] + step;
                if self.stamp[n] != round || g < self.g[n] {
                    self.stamp[n] = round;
                    self.g[n] = g;
                    self.parent[n] = k;
                    heap.push((key(g + h(n)), n));
                }
            }
        }
        None
    }
}

/// The robot on its way: where it is, what it has seen, what it travelled.
struct Robot<'a> {
    world: &'a Obstacles,
    map: Map,
    p: Point,
    since_scan: f64,
    rays: [f64; SONAR_RAYS],
    path: Vec<[f64; 2]>,
    distance: f64,
    collided: bool,
}

impl Robot<'_> {
    /// Casts the ring at the robot's pose, heading `heading`; whether a
    /// cell was newly blocked.
    fn scan(&mut self, heading: f64) -> bool {
        self.since_scan = 0.0;
        self.world
            .ring_cast(self.p, heading, SONAR_RANGE, &mut self.rays);
        let mut changed = false;
        for (k, &d) in self.rays.iter().enumerate() {
            if d < SONAR_RANGE {
                let a = heading + std::f64::consts::TAU * k as f64 / SONAR_RAYS as f64;
                let q = self.p + Point::new(a.cos(), a.sin()) * d;
                changed |= self.map.block_around(q, ROBOT_RADIUS + EPSILON);
            }
        }
        changed
    }

    /// Drives straight to `to`, checking the disk along the way; whether it
    /// touched the world.
    fn drive(&mut self, to: Point) -> bool {
        let v = to - self.p;
        let d = v.norm();
        let n = (d / CHECK_EVERY).ceil().max(1.0) as usize;
        for s in 1..=n {
            let q = self.p + v * (s as f64 / n as f64);
            if self.world.disk_collides(q, ROBOT_RADIUS) {
                self.collided = true;
            }
        }
        self.distance += d;
        self.p = to;
        self.path.push([to.x, to.y]);
        self.collided
    }
}

/// Runs the peer on `field` in its own geometry.
pub fn run(field: &Field) -> PeerRun {
    run_in(field, &field.world())
}

/// Runs the peer on `field` in `world` (the field's geometry, built once by
/// the caller).
pub fn run_in(field: &Field, world: &Obstacles) -> PeerRun {
    let t0 = Instant::now();
    let (nx, ny) = (
        ((field.w / CELL).ceil() as usize).max(1),
        ((field.h / CELL).ceil() as usize).max(1),
    );
    let goal = Point::new(field.goal[0], field.goal[1]);
    let start = Point::new(field.start[0], field.start[1]);
    let mut robot = Robot {
        world,
        map: Map {
            nx,
            ny,
            blocked: vec![false; nx * ny],
        },
        p: start,
        since_scan: 0.0,
        rays: [SONAR_RANGE; SONAR_RAYS],
        path: vec![[start.x, start.y]],
        distance: 0.0,
        collided: world.disk_collides(start, ROBOT_RADIUS),
    };
    let mut search = Search::new(nx * ny);
    let (mut replans, mut expansions, mut searches) = (0usize, 0usize, 0usize);
    let max_edges = 4 * nx * ny;
    robot.scan(field.start[2]);
    let mut cur = robot.map.cell_of(start);
    // Into the start cell's centre first (a hop of at most half a diagonal).
    let c0 = robot.map.centre(cur);
    if (c0 - start).norm() > 1e-12 {
        let heading = (c0.y - start.y).atan2(c0.x - start.x);
        robot.drive(c0);
        robot.scan(heading);
    }
    let mut plan: Vec<usize> = Vec::new();
    let mut next = 0usize;
    let mut need_plan = true;
    let mut edges = 0usize;
    let stop = loop {
        if robot.collided {
            break Stop::Collision;
        }
        if (robot.map.centre(cur) - goal).norm() <= GOAL_RADIUS {
            break Stop::GoalReached;
        }
        if edges >= max_edges {
            break Stop::StepLimit;
        }
        if need_plan || next >= plan.len() {
            match search.path(&robot.map, cur, goal, &mut expansions) {
                Some(p) => plan = p,
                None => break Stop::NoKnownPath,
            }
            if searches > 0 {
                replans += 1;
            }
            searches += 1;
            next = 0;
            need_plan = false;
        }
        // One edge, cell centre to cell centre, casting every SCAN_EVERY.
        edges += 1;
        let (a, target) = (robot.p, plan[next]);
        let b = robot.map.centre(target);
        let (len, heading) = ((b - a).norm(), (b.y - a.y).atan2(b.x - a.x));
        let mut s = 0.0;
        let mut turned_back = false;
        while robot.since_scan + (len - s) >= SCAN_EVERY - 1e-9 {
            s += SCAN_EVERY - robot.since_scan;
            robot.drive(a + (b - a) * (s / len).min(1.0));
            if robot.collided {
                break;
            }
            if robot.scan(heading) && robot.map.blocked[target] {
                // Driving into a cell just found blocked: back to where it came from.
                robot.drive(a);
                turned_back = true;
                break;
            }
        }
        if robot.collided {
            continue;
        }
        if turned_back {
            need_plan = true;
            continue;
        }
        if (robot.p - b).norm() > 1e-12 {
            let rest = (b - robot.p).norm();
            robot.drive(b);
            robot.since_scan += rest;
        }
        cur = target;
        next += 1;
        need_plan = plan[next..].iter().any(|&k| robot.map.blocked[k]);
    };
    let theta = theta(&robot.path, field.start[2]);
    PeerRun {
        stop,
        reached: stop == Stop::GoalReached,
        collided: robot.collided,
        distance: robot.distance,
        replans,
        expansions,
        wall_us: t0.elapsed().as_secs_f64() * 1e6,
        theta,
        path: robot.path,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use mdle_wire::doc::ObstacleDoc;

    fn field(
        w: f64,
        h: f64,
        start: [f64; 3],
        goal: [f64; 2],
        obstacles: Vec<ObstacleDoc>,
    ) -> Field {
        Field {
            w,
            h,
            obstacles,
            start,
            goal,
        }
    }

    fn seg(a: [f64; 2], b: [f64; 2]) -> ObstacleDoc {
        ObstacleDoc::Segment { from: a, to: b }
    }

    #[test]
    fn theta_of_a_turn_move_program() {
        // 2 m (two collinear moves merged), a quarter turn, 1 m.
        let path = [[0.0, 0.0], [1.0, 0.0], [2.0, 0.0], [2.0, 1.0]];
        let t = 2.0 / 2.0 + (std::f64::consts::FRAC_PI_2) / 2.0 + 1.0 / 2.0;
        assert!((theta(&path, 0.0) - (t + 3.0)).abs() < 1e-12);
        // Starting at heading π/2 adds a first turn of −π/2 (one more atom).
        let t2 = t + std::f64::consts::FRAC_PI_2 / 2.0;
        assert!((theta(&path, std::f64::consts::FRAC_PI_2) - (t2 + 4.0)).abs() < 1e-12);
    }

    #[test]
    fn straight_in_an_empty_field() {
        // Start on a cell centre, goal 8 m east: the goal disk (radius 1) is
        // entered at the cell centre 7 m on; one move atom, nothing sensed.
        let f = field(20.0, 10.0, [2.125, 2.125, 0.0], [10.125, 2.125], vec![]);
        let r = run(&f);
        assert_eq!(r.stop, Stop::GoalReached);
        assert!((r.distance - 7.0).abs() < 1e-9, "{}", r.distance);
        assert_eq!(r.replans, 0);
        assert!((r.theta - (7.0 / 2.0 + 1.0)).abs() < 1e-9, "{}", r.theta);
    }

    #[test]
    fn empty_field_path_is_the_octile_distance_to_the_nearest_goal_cell() {
        // Start cell (8, 8), goal centre at cell (48, 28): the path is the
        // octile distance to the nearest cell (48 + a, 28 + b) with
        // (a² + b²) · 0.25² ≤ 1.
        let f = field(20.0, 10.0, [2.125, 2.125, 0.3], [12.125, 7.125], vec![]);
        let r = run(&f);
        assert_eq!(r.stop, Stop::GoalReached);
        let mut best = f64::INFINITY;
        for a in -4i32..=4 {
            for b in -4i32..=4 {
                if (a * a + b * b) as f64 * 0.0625 <= 1.0 {
                    let (dx, dy) = ((40 + a) as f64, (20 + b) as f64);
                    let oct = (dx - dy).abs() + std::f64::consts::SQRT_2 * dx.min(dy);
                    best = best.min(0.25 * oct);
                }
            }
        }
        // By hand: a = −4, b = 0: 0.25 (16 + 20 √2) = 11.071 m.
        assert!((best - 0.25 * (16.0 + 20.0 * std::f64::consts::SQRT_2)).abs() < 1e-9);
        assert!((r.distance - best).abs() < 1e-9, "{} vs {best}", r.distance);
        assert!(!r.collided);
    }

    #[test]
    fn a_wall_across_is_gone_round_with_a_replan() {
        // A fenced 20 x 10 m field, a wall at x = 10 from the floor to y = 7.
        let mut obs = vec![
            seg([0.0, 0.0], [20.0, 0.0]),
            seg([20.0, 0.0], [20.0, 10.0]),
            seg([20.0, 10.0], [0.0, 10.0]),
            seg([0.0, 10.0], [0.0, 0.0]),
        ];
        obs.push(seg([10.0, 0.0], [10.0, 7.0]));
        let f = field(20.0, 10.0, [2.125, 2.125, 0.0], [17.875, 2.125], obs);
        let r = run(&f);
        assert_eq!(r.stop, Stop::GoalReached);
        assert!(!r.collided);
        assert!(r.replans >= 1);
        // No shorter than over the wall's end: 2 · hypot(7.875, 4.875) − 1.
        let lower = 2.0 * 7.875f64.hypot(4.875) - 1.0;
        assert!(
            r.distance >= lower && r.distance <= 1.5 * lower,
            "{}",
            r.distance
        );
        assert!(r
            .path
            .iter()
            .any(|p| p[0] > 9.0 && p[0] < 11.0 && p[1] > 7.0));
    }

    #[test]
    fn a_closed_wall_stops_with_no_known_path() {
        let obs = vec![
            seg([0.0, 0.0], [20.0, 0.0]),
            seg([20.0, 0.0], [20.0, 10.0]),
            seg([20.0, 10.0], [0.0, 10.0]),
            seg([0.0, 10.0], [0.0, 0.0]),
            seg([10.0, 0.0], [10.0, 10.0]),
        ];
        let f = field(20.0, 10.0, [2.125, 2.125, 0.0], [17.875, 2.125], obs);
        let r = run(&f);
        assert_eq!(r.stop, Stop::NoKnownPath);
        assert!(!r.reached && !r.collided);
    }
}
