//! Benchmark of the PNMR planner (§6.5) on seeded random fields.
//!
//! `cargo run --release -p mdle-server --example pnmr_fields -- --fields N --seed S`
//!
//! Each field holds ~20 obstacles (circles, polygons, segments, some U-shaped
//! traps opening toward the start) between a start and a goal in free space; a
//! field is kept only when an 8-connected grid search (cell 0.25) finds a path
//! for the robot's disk. The planner knows nothing of the obstacles; the grid
//! path is ground truth for the path-length ratio. Every field is run twice:
//! the first mission explores, the second is given the first's world memory
//! (§6.5.3); a third one has no memory but is offered the bank entries the
//! first one promoted. Printed: share reached, collisions (all runs), path
//! length over the grid shortest path, wall time per mission (planning and
//! simulation), Θ second / first, and Θ with the bank / first.
//!
//! Other options: `--proximity` gives the robot a proximity sensor as well
//! (then ξ_nc also reads it, eq. 11 literally); `--mission FILE` runs one
//! mission document (first and second time) and prints its summary,
//! `--verbose` the partial plans, `--svg PREFIX` writes both pictures,
//! `--repeat K` runs K missions in its world from shifted starts, the world
//! memory growing;
//! `--dump K` prints field K's mission document.

use mdle_server::engine::document::{self, PoolEntry, Resolved};
use mdle_server::engine::geometry::{Obstacles, Point, Shape};
use mdle_server::engine::mission::{self, RunOptions};
use mdle_wire::doc::{MissionDoc, ObstacleDoc, Outcome, WorldDoc};
use std::collections::BinaryHeap;
use std::time::Instant;

/// xorshift64*: small, seeded, reproducible.
struct Rng(u64);
impl Rng {
    fn new(seed: u64) -> Rng {
        Rng(seed.wrapping_mul(0x9E37_79B9_7F4A_7C15) | 1)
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
}

const W: f64 = 100.0;
const H: f64 = 60.0;
const RADIUS: f64 = 0.5;

/// A random field: obstacles, start and goal.
fn field(rng: &mut Rng) -> (Vec<ObstacleDoc>, [f64; 2], [f64; 2]) {
    let start = [rng.range(2.0, 8.0), rng.range(8.0, H - 8.0)];
    let goal = [rng.range(W - 8.0, W - 2.0), rng.range(8.0, H - 8.0)];
    let mut obs = Vec::new();
    let far = |c: [f64; 2], r: f64| {
        let d = |p: [f64; 2]| (p[0] - c[0]).hypot(p[1] - c[1]);
        d(start) > r + 3.0 && d(goal) > r + 3.0
    };
    let n = 18 + (rng.next() * 5.0) as usize;
    let mut tries = 0;
    while obs.len() < n && tries < 1000 {
        tries += 1;
        let c = [rng.range(12.0, W - 12.0), rng.range(2.0, H - 2.0)];
        let kind = rng.next();
        if kind < 0.3 {
            let r = rng.range(1.5, 5.0);
            if far(c, r) {
                obs.push(ObstacleDoc::Circle {
                    center: c,
                    radius: r,
                });
            }
        } else if kind < 0.55 {
            let k = 3 + (rng.next() * 3.0) as usize;
            let r = rng.range(2.0, 5.0);
            let a0 = rng.range(0.0, std::f64::consts::TAU);
            let points = (0..k)
                .map(|i| {
                    let a = a0 + std::f64::consts::TAU * i as f64 / k as f64;
                    let rr = r * rng.range(0.7, 1.0);
                    [c[0] + rr * a.cos(), c[1] + rr * a.sin()]
                })
                .collect();
            if far(c, r) {
                obs.push(ObstacleDoc::Polygon { points });
            }
        } else if kind < 0.82 {
            let l = rng.range(4.0, 14.0);
            let a = rng.range(0.0, std::f64::consts::PI);
            let (dx, dy) = (0.5 * l * a.cos(), 0.5 * l * a.sin());
            if far(c, 0.5 * l) {
                obs.push(ObstacleDoc::Segment {
                    from: [c[0] - dx, c[1] - dy],
                    to: [c[0] + dx, c[1] + dy],
                });
            }
        } else {
            // A U-shaped trap opening toward the start (−x): bottom at c.
            let w = rng.range(5.0, 9.0);
            let depth = rng.range(5.0, 9.0);
            if far(c, depth.max(w)) {
                let (x, y) = (c[0], c[1]);
                let (y0, y1) = (y - 0.5 * w, y + 0.5 * w);
                obs.push(ObstacleDoc::Segment {
                    from: [x, y0],
                    to: [x, y1],
                });
                obs.push(ObstacleDoc::Segment {
                    from: [x - depth, y0],
                    to: [x, y0],
                });
                obs.push(ObstacleDoc::Segment {
                    from: [x - depth, y1],
                    to: [x, y1],
                });
            }
        }
    }
    (obs, start, goal)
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

/// Shortest path length for the robot's disk on an 8-connected grid.
fn grid_shortest(world: &Obstacles, start: [f64; 2], goal: [f64; 2], goal_r: f64) -> Option<f64> {
    let c = 0.25;
    let (x0, y0) = (-15.0, -15.0);
    let (nx, ny) = (((W + 30.0) / c) as usize, ((H + 30.0) / c) as usize);
    let idx = |i: usize, j: usize| j * nx + i;
    let centre =
        |i: usize, j: usize| Point::new(x0 + (i as f64 + 0.5) * c, y0 + (j as f64 + 0.5) * c);
    let free: Vec<bool> = (0..nx * ny)
        .map(|k| !world.disk_collides(centre(k % nx, k / nx), RADIUS))
        .collect();
    let cell = |p: [f64; 2]| (((p[0] - x0) / c) as usize, ((p[1] - y0) / c) as usize);
    let (si, sj) = cell(start);
    let mut dist = vec![f64::INFINITY; nx * ny];
    let mut heap = BinaryHeap::new();
    dist[idx(si, sj)] = 0.0;
    heap.push((std::cmp::Reverse(0u64), si, sj));
    let g = Point::new(goal[0], goal[1]);
    while let Some((std::cmp::Reverse(dk), i, j)) = heap.pop() {
        let d = dk as f64 * 1e-9;
        if d > dist[idx(i, j)] + 1e-9 {
            continue;
        }
        if (centre(i, j) - g).norm() <= goal_r {
            return Some(d);
        }
        for (di, dj) in [
            (-1i64, 0i64),
            (1, 0),
            (0, -1),
            (0, 1),
            (-1, -1),
            (-1, 1),
            (1, -1),
            (1, 1),
        ] {
            let (a, b) = (i as i64 + di, j as i64 + dj);
            if a < 0 || b < 0 || a >= nx as i64 || b >= ny as i64 {
                continue;
            }
            let (a, b) = (a as usize, b as usize);
            if !free[idx(a, b)] {
                continue;
            }
            let nd = d + c * ((di * di + dj * dj) as f64).sqrt();
            if nd < dist[idx(a, b)] {
                dist[idx(a, b)] = nd;
                heap.push((std::cmp::Reverse((nd * 1e9) as u64), a, b));
            }
        }
    }
    None
}

fn mission(
    obs: Vec<ObstacleDoc>,
    start: [f64; 2],
    goal: [f64; 2],
    name: String,
    proximity: bool,
) -> MissionDoc {
    let doc = serde_json::json!({
        "name": name,
        "world": {"name": "random-field", "obstacles": []},
        "robot": {"model": "unicycle", "radius": RADIUS,
                  "sensors": [{"name": "sonar", "type": "ring", "count": 16, "max_range": 8}]},
        "start": [start[0], start[1], 0.0],
        "goal": {"x": goal[0], "y": goal[1], "radius": 1},
        "planner": {"kind": "pnmr", "sensor": "sonar", "v_max": 2},
        "dt": 0.02,
        "max_time": 3000
    });
    let mut m: MissionDoc = serde_json::from_value(doc).expect("benchmark mission");
    if proximity {
        m.robot.sensors.push(
            serde_json::from_value(serde_json::json!(
                {"name": "near", "type": "proximity", "max_range": 2}
            ))
            .expect("a proximity sensor"),
        );
    }
    m.world = Some(WorldDoc {
        name: "random-field".into(),
        description: None,
        obstacles: obs,
    });
    m
}

struct Run {
    outcome: Option<Outcome>,
    theta: f64,
    distance: f64,
    wall_ms: f64,
    memory: Option<mdle_wire::planner::WorldMemory>,
    message: Option<String>,
    report: Option<mdle_wire::planner::PlannerReport>,
    execution: mdle_wire::doc::Execution,
}

/// The bank pool the service would offer after `ex`: its promoted entries.
fn pool_of(doc: &MissionDoc, ex: &mdle_wire::doc::Execution) -> Vec<PoolEntry> {
    let m = document::prepare(doc, &Resolved::default()).expect("valid mission");
    mdle_server::engine::bank::decide(&m, ex)
        .expect("bank rule")
        .into_iter()
        .filter_map(|d| d.candidate.map(|c| (d.kind, c)))
        .enumerate()
        .map(|(i, (kind, c))| PoolEntry {
            id: i as i64 + 1,
            kind,
            body: c.body,
            effect: c.effect,
            performance: c.performance,
        })
        .collect()
}

fn run(doc: &MissionDoc, memory: Option<mdle_wire::planner::WorldMemory>) -> Run {
    run_with(doc, memory, Vec::new())
}

fn run_with(
    doc: &MissionDoc,
    memory: Option<mdle_wire::planner::WorldMemory>,
    pool: Vec<PoolEntry>,
) -> Run {
    let resolved = Resolved {
        world_memory: memory,
        bank_pool: pool,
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
        report: ex.planner.clone(),
        execution: ex,
    }
}

fn arg(args: &[String], name: &str) -> Option<String> {
    args.iter()
        .position(|a| a == name)
        .and_then(|i| args.get(i + 1).cloned())
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    if let Some(path) = arg(&args, "--mission") {
        let text = std::fs::read_to_string(&path).expect("readable mission file");
        let doc: MissionDoc = serde_json::from_str(&text).expect("a mission document");
        if let Some(k) = arg(&args, "--repeat").and_then(|v| v.parse::<usize>().ok()) {
            // K missions in the same world from shifted starts, the memory growing.
            let mut memory = None;
            for i in 0..k {
                let mut d = doc.clone();
                d.start[1] += (i % 5) as f64 * 2.0 - 4.0;
                let r = run(&d, memory.clone());
                let m = r.memory.clone().unwrap_or_default();
                println!(
                    "mission {i}: {:?} theta {:.2} wall {:.2} ms, memory: {} disks, {} links",
                    r.outcome,
                    r.theta,
                    r.wall_ms,
                    m.disks.len(),
                    m.links.len()
                );
                memory = r.memory;
            }
            return;
        }
        let r1 = run(&doc, None);
        let r2 = run(&doc, r1.memory.clone());
        if let Some(prefix) = arg(&args, "--svg") {
            // The world, the path and the obstacle-free disks (cf. Fig. 6.8, 6.9).
            let m = document::prepare(&doc, &Resolved::default()).expect("valid mission");
            for (k, ex) in [("first", &r1.execution), ("second", &r2.execution)] {
                let svg = mdle_server::engine::svg::render(&m.world_doc, ex, m.doc.goal.as_ref());
                std::fs::write(format!("{prefix}-{k}.svg"), svg).expect("writable SVG");
            }
        }
        // A third run without the world memory but with the bank the first
        // one filled (what a mission in another world would be offered).
        let mut doc3 = doc.clone();
        if let Some(mdle_wire::doc::PlannerDoc::Pnmr(p)) = &mut doc3.planner {
            p.learn = Some(false);
        }
        let r3 = run_with(&doc3, None, pool_of(&doc, &r1.execution));
        for (k, r) in [("first", &r1), ("second", &r2), ("bank", &r3)] {
            println!(
                "{k}: {:?} {:?} theta {:.2} distance {:.2} wall {:.2} ms",
                r.outcome, r.message, r.theta, r.distance, r.wall_ms
            );
            if args.iter().any(|a| a == "--verbose") {
                print_report(r.report.as_ref());
            }
        }
        return;
    }
    let n: usize = arg(&args, "--fields")
        .and_then(|v| v.parse().ok())
        .unwrap_or(50);
    let seed: u64 = arg(&args, "--seed")
        .and_then(|v| v.parse().ok())
        .unwrap_or(1);
    let dump: Option<usize> = arg(&args, "--dump").and_then(|v| v.parse().ok());
    let verbose = args.iter().any(|a| a == "--verbose");
    let proximity = args.iter().any(|a| a == "--proximity");
    let mut rng = Rng::new(seed);
    let (mut reached, mut collisions, mut rejected) = (0usize, 0usize, 0usize);
    let (mut ratios, mut walls, mut walls2, mut thetas) = (vec![], vec![], vec![], vec![]);
    let (mut walls3, mut bank_thetas, mut bank_reached, mut bank_entries) =
        (vec![], vec![], 0usize, 0usize);
    let mut fails: Vec<String> = vec![];
    let mut k = 0;
    let mut attempts = 0;
    while k < n && attempts < 20 * n + 20 {
        attempts += 1;
        let (obs, start, goal) = field(&mut rng);
        let world = shapes(&obs);
        let Some(shortest) = grid_shortest(&world, start, goal, 1.0) else {
            rejected += 1;
            continue;
        };
        let doc = mission(obs, start, goal, format!("field-{seed}-{k}"), proximity);
        if dump == Some(k) {
            println!("{}", serde_json::to_string_pretty(&doc).expect("json"));
            return;
        }
        if dump.is_some() {
            k += 1;
            continue;
        }
        let r1 = run(&doc, None);
        walls.push(r1.wall_ms);
        match r1.outcome {
            Some(Outcome::GoalReached) => {
                reached += 1;
                ratios.push(r1.distance / shortest);
            }
            Some(Outcome::Collision) => collisions += 1,
            _ => {}
        }
        if r1.outcome != Some(Outcome::GoalReached) {
            fails.push(format!(
                "field {k}: {:?} {}",
                r1.outcome,
                r1.message.clone().unwrap_or_default()
            ));
        }
        let r2 = run(&doc, r1.memory.clone());
        walls2.push(r2.wall_ms);
        if r2.outcome == Some(Outcome::Collision) {
            collisions += 1;
        }
        if r1.outcome == Some(Outcome::GoalReached) && r2.outcome == Some(Outcome::GoalReached) {
            thetas.push(r2.theta / r1.theta);
        }
        // Without the world memory but offered the bank the first mission filled.
        let mut doc3 = doc.clone();
        if let Some(mdle_wire::doc::PlannerDoc::Pnmr(p)) = &mut doc3.planner {
            p.learn = Some(false);
        }
        let r3 = run_with(&doc3, None, pool_of(&doc, &r1.execution));
        walls3.push(r3.wall_ms);
        match r3.outcome {
            Some(Outcome::GoalReached) => bank_reached += 1,
            Some(Outcome::Collision) => collisions += 1,
            _ => {}
        }
        let used = r3.report.as_ref().map_or(0, |p| p.bank_used.len());
        bank_entries += used;
        if r1.outcome == Some(Outcome::GoalReached) && r3.outcome == Some(Outcome::GoalReached) {
            bank_thetas.push(r3.theta / r1.theta);
        }
        if verbose {
            println!(
                "field {k}: {:?} Θ1 {:.1} Θ2 {:.1} ({:?}) len {:.1} / grid {:.1}, {:.1} ms + {:.1} ms",
                r1.outcome, r1.theta, r2.theta, r2.outcome, r1.distance, shortest, r1.wall_ms, r2.wall_ms
            );
        }
        k += 1;
    }
    let mean = |v: &[f64]| {
        if v.is_empty() {
            f64::NAN
        } else {
            v.iter().sum::<f64>() / v.len() as f64
        }
    };
    let median = |v: &[f64]| {
        let mut s = v.to_vec();
        s.sort_by(f64::total_cmp);
        s.get(s.len() / 2).copied().unwrap_or(f64::NAN)
    };
    let max = |v: &[f64]| v.iter().copied().fold(f64::NAN, f64::max);
    println!(
        "PNMR benchmark: {k} fields, seed {seed}, robot: 16-ray sonar (range 8){} ({rejected} generated fields without a grid path skipped)",
        if proximity { " + proximity sensor (range 2)" } else { "" }
    );
    println!("| measure | value |");
    println!("|---|---|");
    println!(
        "| reached (first mission) | {reached}/{k} = {:.1}% |",
        100.0 * reached as f64 / k.max(1) as f64
    );
    println!("| collisions (all three runs) | {collisions} |");
    println!(
        "| path length / grid shortest (reached) | mean {:.2}, median {:.2}, max {:.2} |",
        mean(&ratios),
        median(&ratios),
        max(&ratios)
    );
    println!(
        "| wall time, first mission | mean {:.2} ms, median {:.2} ms, max {:.2} ms |",
        mean(&walls),
        median(&walls),
        max(&walls)
    );
    println!(
        "| wall time, second mission | mean {:.2} ms, median {:.2} ms, max {:.2} ms |",
        mean(&walls2),
        median(&walls2),
        max(&walls2)
    );
    println!(
        "| Θ second / first (both reached, n={}) | mean {:.2}, median {:.2}, max {:.2} |",
        thetas.len(),
        mean(&thetas),
        median(&thetas),
        max(&thetas)
    );
    println!(
        "| with the first mission's bank, no memory: reached | {bank_reached}/{k}, bank entries used {bank_entries} |"
    );
    println!(
        "| Θ with the bank / first (both reached, n={}) | mean {:.2}, median {:.2}, max {:.2} |",
        bank_thetas.len(),
        mean(&bank_thetas),
        median(&bank_thetas),
        max(&bank_thetas)
    );
    println!(
        "| wall time, mission with the bank | mean {:.2} ms, median {:.2} ms, max {:.2} ms |",
        mean(&walls3),
        median(&walls3),
        max(&walls3)
    );
    for f in fails {
        println!("  not reached: {f}");
    }
}

fn print_report(rep: Option<&mdle_wire::planner::PlannerReport>) {
    let Some(rep) = rep.and_then(|r| serde_json::to_value(r).ok()) else {
        return;
    };
    println!("  reused: {}", rep["reused"]);
    println!(
        "  modes: {}  bank_used: {}  backoffs: {}",
        rep["modes"], rep["bank_used"], rep["backoffs"]
    );
    for i in rep["partial_plans_info"].as_array().into_iter().flatten() {
        let f = |k: &str| i.get(k).cloned().unwrap_or_default();
        let arr = |k: &str| {
            i.get(k)
                .and_then(|v| v.as_array())
                .map(|a| {
                    a.iter()
                        .map(|x| format!("{:.2}", x.as_f64().unwrap_or(f64::NAN)))
                        .collect::<Vec<_>>()
                        .join(",")
                })
                .unwrap_or_default()
        };
        println!(
            "  p{} {} [{}] -> [{}] disk [{}] cp [{}] {} {} {}/{} side {}",
            f("p"),
            f("mode"),
            arr("start"),
            arr("end"),
            arr("disk"),
            arr("control_point"),
            f("chosen"),
            f("speed"),
            f("reason"),
            f("level"),
            f("side")
        );
    }
}
