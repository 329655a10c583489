//! Field benchmark of the PNMR planner (§6.5): five seeded classes of worlds
//! the planner has never seen, each field checked solvable by an oracle.
//!
//! `cargo run --release -p mdle-engine --example pnmr_bench -- --seed S [--fields N] [--class C]`
//!
//! Robot: a unicycle of radius 0.5 (1 m across) with a 16-ray sonar of range
//! 6 and nothing else (no proximity sensor), v_max 2, goal disk of radius 1.
//! Classes (`--class` takes the name before the colon):
//! 1. `clutter-sparse`, `clutter-dense`: circles, rotated boxes and segments
//!    inside a 60 x 30 m fence, 12 or 28 of them;
//! 2. `traps`: U and nested-U traps open toward the start, U traps open
//!    sideways, across the way to the goal, among a little clutter;
//! 3. `thin-walls`: segments met at grazing angles (3-15° off the way to the
//!    goal), wall ends, and barriers whose gap is just wider than the robot
//!    plus the clearance;
//! 4. `mazes`: baffled corridors and small mazes of 7.5 m cells;
//! 5. `large`: a 200 x 200 m field of 200 obstacles.
//!
//! **Oracle** (here, never in the planner): a field is kept only when a
//! 16-connected grid search finds a path for the robot's disk inflated by the
//! clearance `CLEARANCE` = 0.5 m (every passage used is at least
//! 2 (0.5 + 0.5) = 2 m wide). Its length is the shortest path through the free
//! cells (cell 0.1 m, 0.2 m on the large field) to the goal disk; the
//! 16-neighbourhood's directions are at most 13.3° apart, so it is at most
//! 1/cos(13.3°) − 1 ≈ 2.7 % longer than the shortest Euclidean path through
//! the same cells, and the cells move the walls by at most half a diagonal
//! (0.07 m, 0.14 m). The robot's path ratio is its travelled distance over
//! this length.
//!
//! Every field is run twice: the first mission knows nothing, the second
//! is given the first's world memory (§6.5.3, as a second mission in the
//! same stored world would be). Per class: reached (first mission),
//! collisions (both missions), path length / oracle (median, p90) of the
//! first and the second mission, Θ2/Θ1, mean and max wall time of the first
//! mission (planning and simulation, one thread). The three worst first
//! missions of each class (not reached first, then by path ratio) are
//! drawn as SVG under `--svg-dir` (default `target/pnmr-bench`).
//!
//! `--verbose` prints every field; `--dump CLASS:K` prints field K's mission
//! document and exits; `--inspect CLASS:K` runs field K alone, prints its
//! partial plans and draws it as `inspect.svg` under `--svg-dir` (with
//! `--second`, the second mission in the world memory the first left);
//! `--mission FILE` does the same for a mission document. The
//! environment variable `PNMR_MAX_PLANS` overrides the planner's
//! `max_partial_plans` (default 600) in every mission.

use mdle_engine::document::{self, Resolved};
use mdle_engine::geometry::{Obstacles, Point, Shape};
use mdle_engine::mission::{self, RunOptions};
use mdle_wire::doc::{Execution, MissionDoc, ObstacleDoc, Outcome, WorldDoc};
use mdle_wire::planner::WorldMemory;
use std::cmp::Reverse;
use std::collections::BinaryHeap;
use std::f64::consts::PI;
use std::time::Instant;

/// Robot radius (the robot is 1 m across).
const RADIUS: f64 = 0.5;
/// The oracle's clearance: the disk it plans for has radius RADIUS + CLEARANCE.
const CLEARANCE: f64 = 0.5;
/// Goal disk radius.
const GOAL_RADIUS: f64 = 1.0;
/// Sonar reach.
const RANGE: f64 = 6.0;

/// xorshift64*: small, seeded, reproducible.
struct Rng(u64);
impl Rng {
    fn new(seed: u64) -> Rng {
        let mut r = Rng(seed.wrapping_mul(0x9E37_79B9_7F4A_7C15) | 1);
        r.next();
        r
    }
    fn next(&mut self) -> f64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        (self.0.wrapping_mul(0x2545_F491_4F6C_DD1D) >> 11) as f64 / (1u64 << 53) as f64
    }
    fn range(&mut self, a: f64, b: f64) -> f64 {
        a + (b - a) * self.next()
    }
    fn below(&mut self, n: usize) -> usize {
        ((self.next() * n as f64) as usize).min(n.saturating_sub(1))
    }
}

/// One generated field.
#[derive(Clone)]
struct Field {
    w: f64,
    h: f64,
    obs: Vec<ObstacleDoc>,
    start: [f64; 3],
    goal: [f64; 2],
}

fn seg(a: [f64; 2], b: [f64; 2]) -> ObstacleDoc {
    ObstacleDoc::Segment { from: a, to: b }
}

fn fence(w: f64, h: f64) -> Vec<ObstacleDoc> {
    vec![
        seg([0.0, 0.0], [w, 0.0]),
        seg([w, 0.0], [w, h]),
        seg([w, h], [0.0, h]),
        seg([0.0, h], [0.0, 0.0]),
    ]
}

/// A rotated box of half-sides (a, b) at c, turned by `rot`.
fn rbox(c: [f64; 2], a: f64, b: f64, rot: f64) -> ObstacleDoc {
    let (s, co) = rot.sin_cos();
    let points = [(-a, -b), (a, -b), (a, b), (-a, b)]
        .iter()
        .map(|&(x, y)| [c[0] + co * x - s * y, c[1] + s * x + co * y])
        .collect();
    ObstacleDoc::Polygon { points }
}

/// One random clutter obstacle (circle, rotated box or segment) centred at c;
/// its bounding radius.
fn clutter_one(rng: &mut Rng, c: [f64; 2], scale: f64) -> (ObstacleDoc, f64) {
    let k = rng.next();
    if k < 0.35 {
        let r = scale * rng.range(0.6, 2.2);
        (
            ObstacleDoc::Circle {
                center: c,
                radius: r,
            },
            r,
        )
    } else if k < 0.7 {
        let (a, b) = (scale * rng.range(0.4, 2.5), scale * rng.range(0.4, 2.5));
        (rbox(c, a, b, rng.range(0.0, PI)), a.hypot(b))
    } else {
        let l = scale * rng.range(2.0, 8.0);
        let a = rng.range(0.0, PI);
        let (dx, dy) = (0.5 * l * a.cos(), 0.5 * l * a.sin());
        (seg([c[0] - dx, c[1] - dy], [c[0] + dx, c[1] + dy]), 0.5 * l)
    }
}

/// Start on the left, goal on the right, both at least 2 m inside the fence.
fn ends(rng: &mut Rng, w: f64, h: f64) -> ([f64; 3], [f64; 2]) {
    let start = [rng.range(2.0, 4.0), rng.range(3.0, h - 3.0), 0.0];
    let goal = [rng.range(w - 4.0, w - 2.0), rng.range(3.0, h - 3.0)];
    (start, goal)
}

/// Whether an obstacle of bounding radius r at c keeps 3 m from start and goal.
fn away(f: &Field, c: [f64; 2], r: f64) -> bool {
    let d = |p: [f64; 2]| (p[0] - c[0]).hypot(p[1] - c[1]);
    d([f.start[0], f.start[1]]) > r + 3.0 && d(f.goal) > r + 3.0
}

fn add_clutter(rng: &mut Rng, f: &mut Field, n: usize, scale: f64) {
    let mut tries = 0;
    let target = f.obs.len() + n;
    while f.obs.len() < target && tries < 50 * n {
        tries += 1;
        let c = [rng.range(1.0, f.w - 1.0), rng.range(1.0, f.h - 1.0)];
        let (o, r) = clutter_one(rng, c, scale);
        if away(f, c, r) {
            f.obs.push(o);
        }
    }
}

fn clutter(rng: &mut Rng, n: usize) -> Field {
    let (w, h) = (60.0, 30.0);
    let (start, goal) = ends(rng, w, h);
    let mut f = Field {
        w,
        h,
        obs: fence(w, h),
        start,
        goal,
    };
    add_clutter(rng, &mut f, n, 1.0);
    f
}

/// A U of width `wd` and depth `dp` whose bottom is at `c`, opening toward
/// the direction `open` (radians).
fn u_shape(c: [f64; 2], wd: f64, dp: f64, open: f64) -> Vec<ObstacleDoc> {
    let (s, co) = open.sin_cos();
    let at = |x: f64, y: f64| [c[0] + co * x - s * y, c[1] + s * x + co * y];
    vec![
        seg(at(0.0, -0.5 * wd), at(0.0, 0.5 * wd)),
        seg(at(0.0, -0.5 * wd), at(dp, -0.5 * wd)),
        seg(at(0.0, 0.5 * wd), at(dp, 0.5 * wd)),
    ]
}

fn traps(rng: &mut Rng) -> Field {
    let (w, h) = (60.0, 30.0);
    let (start, goal) = ends(rng, w, h);
    let mut f = Field {
        w,
        h,
        obs: fence(w, h),
        start,
        goal,
    };
    // On the way from start to goal, about a third or two thirds of the way.
    let along = rng.range(0.35, 0.65);
    let line = |s: f64| {
        [
            start[0] + s * (goal[0] - start[0]),
            start[1] + s * (goal[1] - start[1]),
        ]
    };
    let c = line(along);
    let c = [c[0], c[1].clamp(9.0, h - 9.0)];
    match rng.below(3) {
        0 => {
            // Open toward the start (−x).
            let (wd, dp) = (rng.range(5.0, 12.0), rng.range(4.0, 10.0));
            f.obs.extend(u_shape(c, wd, dp, PI));
        }
        1 => {
            // Nested: an inner U inside an outer one, both open toward the start.
            let (wd, dp) = (rng.range(11.0, 15.0), rng.range(9.0, 12.0));
            f.obs.extend(u_shape(c, wd, dp, PI));
            let (wi, di) = (rng.range(4.0, wd - 6.0), rng.range(3.0, dp - 4.0));
            f.obs.extend(u_shape([c[0] - 2.5, c[1]], wi, di, PI));
        }
        _ => {
            // Open sideways (±y), the goal behind it.
            let (wd, dp) = (rng.range(5.0, 10.0), rng.range(4.0, 9.0));
            let open = if rng.next() < 0.5 {
                PI / 2.0
            } else {
                -PI / 2.0
            };
            let c2 = [c[0] + 0.5 * wd, c[1] - open.sin() * 0.5 * dp];
            f.obs.extend(u_shape(c2, wd, dp, open));
        }
    }
    add_clutter(rng, &mut f, 5, 1.0);
    f
}

fn thin_walls(rng: &mut Rng) -> Field {
    let (w, h) = (60.0, 30.0);
    let (start, goal) = ends(rng, w, h);
    let mut f = Field {
        w,
        h,
        obs: fence(w, h),
        start,
        goal,
    };
    let dir = (goal[1] - start[1]).atan2(goal[0] - start[0]);
    // A barrier across the field with a gap just wider than 2 (r + clearance).
    if rng.next() < 0.6 {
        let x = rng.range(20.0, 40.0);
        let tilt = rng.range(-0.5, 0.5);
        let gap = 2.0 * (RADIUS + CLEARANCE) + rng.range(0.15, 0.6);
        let yc = rng.range(4.0, h - 4.0);
        let at = |y: f64| [x + (y - yc) * tilt.tan(), y];
        let (lo, hi) = (yc - 0.5 * gap, yc + 0.5 * gap);
        f.obs.push(seg(at(0.0), at(lo)));
        if rng.next() < 0.7 {
            f.obs.push(seg(at(hi), at(h)));
        } else {
            // An open end near the top as well.
            f.obs.push(seg(at(hi), at(h - rng.range(3.0, 6.0))));
        }
    }
    // Walls met nearly edge-on: within 3-15° of the way to the goal.
    let n = 4 + rng.below(4);
    let mut tries = 0;
    let target = f.obs.len() + n;
    while f.obs.len() < target && tries < 200 {
        tries += 1;
        let s = rng.range(0.15, 0.85);
        let c = [
            start[0] + s * (goal[0] - start[0]) + rng.range(-3.0, 3.0),
            start[1] + s * (goal[1] - start[1]) + rng.range(-4.0, 4.0),
        ];
        let off = rng.range(3f64.to_radians(), 15f64.to_radians())
            * if rng.next() < 0.5 { 1.0 } else { -1.0 };
        let a = dir + off;
        let l = rng.range(4.0, 14.0);
        let (dx, dy) = (0.5 * l * a.cos(), 0.5 * l * a.sin());
        if away(&f, c, 0.5 * l) {
            f.obs
                .push(seg([c[0] - dx, c[1] - dy], [c[0] + dx, c[1] + dy]));
        }
    }
    add_clutter(rng, &mut f, 3, 0.8);
    f
}

fn mazes(rng: &mut Rng) -> Field {
    if rng.next() < 0.5 {
        // Baffles: walls from the fence, alternating top and bottom.
        let (w, h) = (60.0, 30.0);
        let start = [3.0, rng.range(5.0, h - 5.0), 0.0];
        let goal = [w - 3.0, rng.range(5.0, h - 5.0)];
        let mut f = Field {
            w,
            h,
            obs: fence(w, h),
            start,
            goal,
        };
        let k = 2 + rng.below(3);
        let dx = (w - 16.0) / k as f64;
        let mut top = rng.next() < 0.5;
        for i in 0..k {
            let x = 8.0 + dx * (i as f64 + 0.5) + rng.range(-1.5, 1.5);
            let l = h - rng.range(3.0, 7.0);
            let ob = if top {
                seg([x, h], [x + rng.range(-2.0, 2.0), h - l])
            } else {
                seg([x, 0.0], [x + rng.range(-2.0, 2.0), l])
            };
            f.obs.push(ob);
            top = !top;
        }
        add_clutter(rng, &mut f, 3, 0.7);
        return f;
    }
    // A maze of 8 x 4 cells of 7.5 m (a random spanning tree plus a few loops).
    let (nx, ny, c) = (8usize, 4usize, 7.5);
    let (w, h) = (nx as f64 * c, ny as f64 * c);
    let mut seen = vec![false; nx * ny];
    // Walls: right[i][j] between (i,j) and (i+1,j); up[i][j] between (i,j) and (i,j+1).
    let mut right = vec![true; nx * ny];
    let mut up = vec![true; nx * ny];
    let mut stack = vec![(0usize, rng.below(ny))];
    seen[stack[0].1 * nx] = true;
    let mut guard = 0;
    while let Some(&(i, j)) = stack.last() {
        guard += 1;
        if guard > 10 * nx * ny {
            break;
        }
        let mut next = Vec::new();
        if i + 1 < nx && !seen[j * nx + i + 1] {
            next.push((i + 1, j));
        }
        if i > 0 && !seen[j * nx + i - 1] {
            next.push((i - 1, j));
        }
        if j + 1 < ny && !seen[(j + 1) * nx + i] {
            next.push((i, j + 1));
        }
        if j > 0 && !seen[(j - 1) * nx + i] {
            next.push((i, j - 1));
        }
        if next.is_empty() {
            stack.pop();
            continue;
        }
        let (a, b) = next[rng.below(next.len())];
        if a > i {
            right[j * nx + i] = false;
        } else if a < i {
            right[j * nx + a] = false;
        } else if b > j {
            up[j * nx + i] = false;
        } else {
            up[b * nx + i] = false;
        }
        seen[b * nx + a] = true;
        stack.push((a, b));
    }
    for k in 0..nx * ny {
        if rng.next() < 0.12 {
            right[k] = false;
        }
        if rng.next() < 0.12 {
            up[k] = false;
        }
    }
    let mut obs = fence(w, h);
    for j in 0..ny {
        for i in 0..nx {
            let (x, y) = (i as f64 * c, j as f64 * c);
            if i + 1 < nx && right[j * nx + i] {
                obs.push(seg([x + c, y], [x + c, y + c]));
            }
            if j + 1 < ny && up[j * nx + i] {
                obs.push(seg([x, y + c], [x + c, y + c]));
            }
        }
    }
    let start = [0.5 * c, (rng.below(ny) as f64 + 0.5) * c, 0.0];
    let goal = [w - 0.5 * c, (rng.below(ny) as f64 + 0.5) * c];
    Field {
        w,
        h,
        obs,
        start,
        goal,
    }
}

fn large(rng: &mut Rng) -> Field {
    let (w, h) = (200.0, 200.0);
    let start = [rng.range(3.0, 10.0), rng.range(3.0, h - 3.0), 0.0];
    let goal = [rng.range(w - 10.0, w - 3.0), rng.range(3.0, h - 3.0)];
    let mut f = Field {
        w,
        h,
        obs: fence(w, h),
        start,
        goal,
    };
    add_clutter(rng, &mut f, 200, 1.2);
    f
}

const CLASSES: [&str; 6] = [
    "clutter-sparse",
    "clutter-dense",
    "traps",
    "thin-walls",
    "mazes",
    "large",
];

fn generate(class: &str, rng: &mut Rng) -> Field {
    match class {
        "clutter-sparse" => clutter(rng, 12),
        "clutter-dense" => clutter(rng, 28),
        "traps" => traps(rng),
        "thin-walls" => thin_walls(rng),
        "mazes" => mazes(rng),
        _ => large(rng),
    }
}

fn shapes(obs: &[ObstacleDoc]) -> Obstacles {
    let s = obs
        .iter()
        .map(|o| match o {
            ObstacleDoc::Segment { from, to } => Shape::Segment {
                a: Point::new(from[0], from[1]),
                b: Point::new(to[0], to[1]),
            },
            ObstacleDoc::Circle { center, radius } => Shape::Circle {
                center: Point::new(center[0], center[1]),
                radius: *radius,
            },
            ObstacleDoc::Polygon { points } => Shape::Polygon {
                points: points.iter().map(|p| Point::new(p[0], p[1])).collect(),
            },
        })
        .collect();
    Obstacles::new(s)
}

/// The oracle: shortest path for the disk of radius RADIUS + CLEARANCE on a
/// 16-connected grid of cell `c`, from the start to the goal disk (see the
/// header for its error). `None` when no path exists.
fn oracle(f: &Field, world: &Obstacles, c: f64) -> Option<f64> {
    let (nx, ny) = ((f.w / c).ceil() as usize, (f.h / c).ceil() as usize);
    let centre = |i: usize, j: usize| Point::new((i as f64 + 0.5) * c, (j as f64 + 0.5) * c);
    let inflated = RADIUS + CLEARANCE;
    let free: Vec<bool> = (0..nx * ny)
        .map(|k| !world.disk_collides(centre(k % nx, k / nx), inflated))
        .collect();
    let cell = |x: f64, y: f64| ((x / c) as usize, (y / c) as usize);
    let (si, sj) = cell(f.start[0], f.start[1]);
    if si >= nx || sj >= ny || !free[sj * nx + si] {
        return None;
    }
    let g = Point::new(f.goal[0], f.goal[1]);
    let mut moves = Vec::new();
    for (a, b) in [(1i64, 0i64), (1, 1), (2, 1), (1, 2)] {
        for (sa, sb) in [(1, 1), (-1, 1), (1, -1), (-1, -1)] {
            for (p, q) in [(a * sa, b * sb), (b * sb, a * sa)] {
                if !moves.contains(&(p, q)) {
                    moves.push((p, q));
                }
            }
        }
    }
    let mut dist = vec![f64::INFINITY; nx * ny];
    let mut heap = BinaryHeap::new();
    dist[sj * nx + si] = 0.0;
    heap.push((Reverse(0u64), si, sj));
    let free_at = |i: i64, j: i64| {
        i >= 0
            && j >= 0
            && (i as usize) < nx
            && (j as usize) < ny
            && free[j as usize * nx + i as usize]
    };
    let mut pops = 0usize;
    while let Some((Reverse(dk), i, j)) = heap.pop() {
        pops += 1;
        if pops > 40 * nx * ny {
            return None;
        }
        let d = dk as f64 * 1e-9;
        if d > dist[j * nx + i] + 1e-9 {
            continue;
        }
        if (centre(i, j) - g).norm() <= GOAL_RADIUS {
            return Some(d);
        }
        for &(di, dj) in &moves {
            let (a, b) = (i as i64 + di, j as i64 + dj);
            if !free_at(a, b) {
                continue;
            }
            // A knight's move passes through the two cells beside its chord.
            let (ii, jj) = (i as i64, j as i64);
            let knight_ok = if di.abs() == 2 {
                free_at(ii + di.signum(), jj) && free_at(ii + di.signum(), jj + dj)
            } else if dj.abs() == 2 {
                free_at(ii, jj + dj.signum()) && free_at(ii + di, jj + dj.signum())
            } else {
                true
            };
            if !knight_ok {
                continue;
            }
            if di.abs() == 1 && dj.abs() == 1 && !(free_at(a, j as i64) && free_at(i as i64, b)) {
                continue;
            }
            let nd = d + c * ((di * di + dj * dj) as f64).sqrt();
            let (a, b) = (a as usize, b as usize);
            if nd < dist[b * nx + a] {
                dist[b * nx + a] = nd;
                heap.push((Reverse((nd * 1e9) as u64), a, b));
            }
        }
    }
    None
}

fn mission_doc(f: &Field, name: String) -> MissionDoc {
    let max_plans: Option<usize> = std::env::var("PNMR_MAX_PLANS")
        .ok()
        .and_then(|v| v.parse().ok());
    let doc = serde_json::json!({
        "name": name,
        "world": {"name": "bench-field", "obstacles": []},
        "robot": {"model": "unicycle", "radius": RADIUS,
                  "sensors": [{"name": "sonar", "type": "ring", "count": 16, "max_range": RANGE}]},
        "start": f.start,
        "goal": {"x": f.goal[0], "y": f.goal[1], "radius": GOAL_RADIUS},
        "planner": {"kind": "pnmr", "sensor": "sonar", "v_max": 2},
        "dt": 0.02,
        "max_time": 6000
    });
    let mut m: MissionDoc = serde_json::from_value(doc).expect("benchmark mission");
    if let (Some(n), Some(mdle_wire::doc::PlannerDoc::Pnmr(p))) = (max_plans, &mut m.planner) {
        p.max_partial_plans = Some(n);
    }
    m.world = Some(WorldDoc {
        name: "bench-field".into(),
        description: None,
        obstacles: f.obs.clone(),
    });
    m
}

struct Run {
    outcome: Option<Outcome>,
    theta: f64,
    distance: f64,
    wall_ms: f64,
    memory: Option<WorldMemory>,
    message: Option<String>,
    execution: Execution,
}

fn run(doc: &MissionDoc, memory: Option<WorldMemory>) -> Run {
    let resolved = Resolved {
        world_memory: memory,
        ..Default::default()
    };
    let m = document::prepare(doc, &resolved).expect("valid mission");
    let t0 = Instant::now();
    let ex = mission::simulate(&m, RunOptions::default());
    let wall_ms = t0.elapsed().as_secs_f64() * 1e3;
    Run {
        outcome: ex.outcome,
        theta: ex.performance.theta,
        distance: ex.performance.distance,
        wall_ms,
        memory: ex.planner.as_ref().and_then(|p| p.world_memory.clone()),
        message: ex.message.clone(),
        execution: ex,
    }
}

fn arg(args: &[String], name: &str) -> Option<String> {
    args.iter()
        .position(|a| a == name)
        .and_then(|i| args.get(i + 1).cloned())
}

fn quantile(v: &[f64], q: f64) -> f64 {
    if v.is_empty() {
        return f64::NAN;
    }
    let mut s = v.to_vec();
    s.sort_by(f64::total_cmp);
    // Nearest rank.
    let k = ((q * s.len() as f64).ceil() as usize).clamp(1, s.len());
    s[k - 1]
}

fn mean(v: &[f64]) -> f64 {
    if v.is_empty() {
        f64::NAN
    } else {
        v.iter().sum::<f64>() / v.len() as f64
    }
}

/// One field's result, for the worst-three pictures.
struct Case {
    k: usize,
    reached: bool,
    ratio: f64,
    doc: MissionDoc,
    execution: Execution,
}

/// Runs one mission alone, prints its partial plans and draws it as
/// `inspect.svg` under `svg_dir`.
fn inspect_doc(doc: &MissionDoc, svg_dir: &str) {
    let mut r = run(doc, None);
    if std::env::args().any(|a| a == "--second") {
        // The second mission, in the world memory the first one left.
        println!(
            "first: {:?} {:?} len {:.1}",
            r.outcome, r.message, r.distance
        );
        r = run(doc, r.memory.clone());
    }
    println!("{:?} {:?} len {:.1}", r.outcome, r.message, r.distance);
    for i in &r
        .execution
        .planner
        .as_ref()
        .expect("report")
        .partial_plans_info
    {
        println!(
            "p{} {:?} {:?} [{:.2},{:.2},{:.2}] -> [{:.2},{:.2},{:.2}] {:?} {:?} side {:?} f {:?} f_s {:?} cp {:?}",
            i.p,
            i.mode,
            i.chosen,
            i.start[0],
            i.start[1],
            i.start[2],
            i.end[0],
            i.end[1],
            i.end[2],
            i.reason,
            i.level,
            i.side,
            i.f.map(|f| (f * 100.0).round() / 100.0),
            i.f_s,
            i.control_point
        );
    }
    let m = document::prepare(doc, &Resolved::default()).expect("valid mission");
    let svg = mdle_engine::svg::render(&m.world_doc, &r.execution, m.doc.goal.as_ref());
    let _ = std::fs::write(format!("{svg_dir}/inspect.svg"), svg);
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    if let Some(path) = arg(&args, "--mission") {
        let text = std::fs::read_to_string(&path).expect("a mission file");
        let doc: MissionDoc = serde_json::from_str(&text).expect("a mission document");
        let svg_dir = arg(&args, "--svg-dir").unwrap_or_else(|| "target/pnmr-bench".into());
        let _ = std::fs::create_dir_all(&svg_dir);
        inspect_doc(&doc, &svg_dir);
        return;
    }
    let seed: u64 = arg(&args, "--seed")
        .and_then(|v| v.parse().ok())
        .unwrap_or(1);
    let n: usize = arg(&args, "--fields")
        .and_then(|v| v.parse().ok())
        .unwrap_or(34);
    let only = arg(&args, "--class");
    let verbose = args.iter().any(|a| a == "--verbose");
    let dump = arg(&args, "--dump");
    let inspect = arg(&args, "--inspect");
    let svg_dir = arg(&args, "--svg-dir").unwrap_or_else(|| "target/pnmr-bench".into());
    let _ = std::fs::create_dir_all(&svg_dir);
    if dump.is_none() && inspect.is_none() {
        println!(
        "PNMR field benchmark, seed {seed}: unicycle r = {RADIUS}, 16-ray sonar range {RANGE}, no proximity sensor, goal radius {GOAL_RADIUS}; oracle clearance {CLEARANCE} m"
    );
        println!("| class | fields | reached | collisions | length / oracle, median / p90 | 2nd mission: median / p90 | Θ2/Θ1 mean | wall ms, 1st: mean / max |");
        println!("|---|---|---|---|---|---|---|---|");
    }
    let mut notes = Vec::new();
    for (ci, class) in CLASSES.iter().enumerate() {
        if only.as_deref().is_some_and(|c| c != *class) {
            continue;
        }
        let count = if *class == "large" { n.div_ceil(2) } else { n };
        let cell = if *class == "large" { 0.2 } else { 0.1 };
        // Each class has its own stream: adding a class does not move the others.
        let mut rng = Rng::new(seed.wrapping_mul(1000).wrapping_add(ci as u64));
        let (mut reached, mut collisions, mut unsolvable) = (0usize, 0usize, 0usize);
        let (mut r1s, mut r2s, mut thetas, mut walls) = (vec![], vec![], vec![], vec![]);
        let mut cases: Vec<Case> = Vec::new();
        let mut k = 0;
        let mut attempts = 0;
        while k < count && attempts < 20 * count {
            attempts += 1;
            let f = generate(class, &mut rng);
            let world = shapes(&f.obs);
            let Some(shortest) = oracle(&f, &world, cell) else {
                unsolvable += 1;
                continue;
            };
            let doc = mission_doc(&f, format!("{class}-{seed}-{k}"));
            if let Some(d) = &dump {
                if *d == format!("{class}:{k}") {
                    println!("{}", serde_json::to_string_pretty(&doc).expect("json"));
                    return;
                }
                k += 1;
                continue;
            }
            if let Some(d) = &inspect {
                if *d != format!("{class}:{k}") {
                    k += 1;
                    continue;
                }
                print!("oracle {shortest:.1}: ");
                inspect_doc(&doc, &svg_dir);
                return;
            }
            let r1 = run(&doc, None);
            walls.push(r1.wall_ms);
            let ok1 = r1.outcome == Some(Outcome::GoalReached);
            let ratio = r1.distance / shortest;
            if ok1 {
                reached += 1;
                r1s.push(ratio);
            } else {
                notes.push(format!(
                    "  {class} field {k}: {:?} {}",
                    r1.outcome,
                    r1.message.clone().unwrap_or_default()
                ));
            }
            if r1.outcome == Some(Outcome::Collision) {
                collisions += 1;
            }
            let r2 = run(&doc, r1.memory.clone());
            if r2.outcome == Some(Outcome::Collision) {
                collisions += 1;
                notes.push(format!("  {class} field {k}: second mission collided"));
            }
            if ok1 && r2.outcome == Some(Outcome::GoalReached) {
                r2s.push(r2.distance / shortest);
                thetas.push(r2.theta / r1.theta);
            }
            if verbose {
                println!(
                    "{class} {k}: {:?} len {:.1} / oracle {:.1} = {:.2}; 2nd {:?} {:.2}, Θ {:.0} -> {:.0}; {:.1} ms",
                    r1.outcome,
                    r1.distance,
                    shortest,
                    ratio,
                    r2.outcome,
                    r2.distance / shortest,
                    r1.theta,
                    r2.theta,
                    r1.wall_ms
                );
            }
            cases.push(Case {
                k,
                reached: ok1,
                ratio,
                doc,
                execution: r1.execution,
            });
            k += 1;
        }
        if dump.is_some() || inspect.is_some() {
            continue;
        }
        // The three worst: not reached first, then the longest relative path.
        cases.sort_by(|a, b| a.reached.cmp(&b.reached).then(b.ratio.total_cmp(&a.ratio)));
        for (rank, c) in cases.iter().take(3).enumerate() {
            let m = document::prepare(&c.doc, &Resolved::default()).expect("valid mission");
            let svg = mdle_engine::svg::render(&m.world_doc, &c.execution, m.doc.goal.as_ref());
            let path = format!("{svg_dir}/{class}-worst{}-field{}.svg", rank + 1, c.k);
            let _ = std::fs::write(&path, svg);
        }
        let wall_max = walls.iter().copied().fold(f64::NAN, f64::max);
        println!(
            "| {class} | {k} | {reached}/{k} = {:.1} % | {collisions} | {:.2} / {:.2} | {:.2} / {:.2} | {:.2} | {:.1} / {:.0} |",
            100.0 * reached as f64 / k.max(1) as f64,
            quantile(&r1s, 0.5),
            quantile(&r1s, 0.9),
            quantile(&r2s, 0.5),
            quantile(&r2s, 0.9),
            mean(&thetas),
            mean(&walls),
            wall_max
        );
        if unsolvable > 0 {
            notes.push(format!(
                "  {class}: {unsolvable} generated fields had no path for the oracle and were replaced"
            ));
        }
    }
    for n in notes {
        println!("{n}");
    }
}
