//! How the behavior bank grows, and whether it transfers (§6.3, §6.5).
//!
//! `cargo run --release -p mdle-server --example bank_growth -- --fields 100 --seed S`
//!
//! The real service runs in this process (in-memory SQLite, one worker) and
//! is driven through `mdle_client`, so the bank rule, its thresholds, the
//! near-duplicate groups, the planner's bank pool and `times_used` are the
//! service's own. Every mission is a first PNMR mission (inline world, no
//! world memory) on a seeded 60 x 30 m field inside a fence, a 1 m robot with
//! a 16-ray sonar of range 6 and a goal disk of radius 1. Four classes of
//! field, in turn: clutter (circles, rotated boxes, segments), U traps (open
//! toward the start or sideways), thin walls at random angles, corridors
//! (walls across the field with one gap each). A field is kept only when a
//! grid search (cell 0.25 m) finds a path for the robot's disk with 0.1 m of
//! clearance; otherwise the next sub-seed is drawn.
//!
//! Growth: `--fields N` missions in N fields, once with the bank's default
//! thresholds and groups and once with every threshold and tolerance 0 (the
//! former rule: exact duplicates only). Printed: the bank's size every tenth
//! of the run, decisions by reason, entries reused (`times_used` ≥ 1) and
//! seen more than once.
//!
//! Transfer (`--transfer K`): a bank learned in 50 fields (default rule),
//! then the first mission in each of K new fields per class run twice with
//! bank mode `off` (so the bank stays as learned): with the learned bank and
//! with an empty one, same planner, same field. Printed per class: Θ with the
//! learned bank / Θ with the empty bank (mean, median), how many missions
//! drew on the bank, reached counts; and the same field run by the engine
//! with a pool chosen by effect (`near=` around the displacements a PNMR step
//! makes) instead of the service's 200 entries of lowest Θ.

use mdle_client::client::Submitted;
use mdle_client::Client;
use mdle_server::engine::bank::structure_of;
use mdle_server::engine::document::{self, PoolEntry, Resolved};
use mdle_server::engine::geometry::{Obstacles, Point, Shape};
use mdle_server::engine::mission::{self, RunOptions};
use mdle_server::Config;
use mdle_wire::api::{BankEntry, BankQuery, MissionResult};
use mdle_wire::doc::{MissionDoc, ObstacleDoc, Outcome};
use std::collections::{BTreeMap, VecDeque};
use std::f64::consts::PI;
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

const W: f64 = 60.0;
const H: f64 = 30.0;
const RADIUS: f64 = 0.5;
const CLEARANCE: f64 = 0.1;
const CLASSES: [&str; 4] = ["clutter", "traps", "walls", "corridors"];

/// A field of class `class`: obstacles (fence included), start and goal.
fn field(class: usize, rng: &mut Rng) -> (Vec<ObstacleDoc>, [f64; 2], [f64; 2]) {
    let start = [3.0, rng.range(7.0, H - 7.0)];
    let goal = [W - 3.0, rng.range(7.0, H - 7.0)];
    let seg = |a: [f64; 2], b: [f64; 2]| ObstacleDoc::Segment { from: a, to: b };
    let mut obs = vec![
        seg([0.0, 0.0], [W, 0.0]),
        seg([W, 0.0], [W, H]),
        seg([W, H], [0.0, H]),
        seg([0.0, H], [0.0, 0.0]),
    ];
    let clear = |c: [f64; 2], r: f64| {
        let d = |p: [f64; 2]| (p[0] - c[0]).hypot(p[1] - c[1]);
        d(start) > r + 2.5 && d(goal) > r + 2.5
    };
    let clutter = |rng: &mut Rng, obs: &mut Vec<ObstacleDoc>, n: usize| {
        let mut placed = 0;
        for _ in 0..20 * n {
            if placed == n {
                break;
            }
            let c = [rng.range(8.0, W - 8.0), rng.range(2.0, H - 2.0)];
            let k = rng.next();
            if k < 0.4 {
                let r = rng.range(0.8, 2.5);
                if clear(c, r) {
                    obs.push(ObstacleDoc::Circle {
                        center: c,
                        radius: r,
                    });
                    placed += 1;
                }
            } else if k < 0.75 {
                let (w, h, a) = (rng.range(1.0, 4.0), rng.range(1.0, 4.0), rng.range(0.0, PI));
                let (s, co) = a.sin_cos();
                let points = [(-1.0, -1.0), (1.0, -1.0), (1.0, 1.0), (-1.0, 1.0)]
                    .iter()
                    .map(|(u, v)| {
                        let (x, y) = (0.5 * w * u, 0.5 * h * v);
                        [c[0] + co * x - s * y, c[1] + s * x + co * y]
                    })
                    .collect();
                if clear(c, 0.5 * w.hypot(h)) {
                    obs.push(ObstacleDoc::Polygon { points });
                    placed += 1;
                }
            } else {
                let (l, a) = (rng.range(2.0, 6.0), rng.range(0.0, PI));
                let (dx, dy) = (0.5 * l * a.cos(), 0.5 * l * a.sin());
                if clear(c, 0.5 * l) {
                    obs.push(seg([c[0] - dx, c[1] - dy], [c[0] + dx, c[1] + dy]));
                    placed += 1;
                }
            }
        }
    };
    match class {
        0 => clutter(rng, &mut obs, 22),
        1 => {
            // U traps: the bottom at c, open toward −x (the start) or ±y.
            for _ in 0..60 {
                if obs.len() >= 4 + 3 * 3 {
                    break;
                }
                let c = [rng.range(15.0, W - 12.0), rng.range(6.0, H - 6.0)];
                let (w, depth) = (rng.range(3.5, 6.0), rng.range(3.5, 6.0));
                if !clear(c, depth.max(w)) {
                    continue;
                }
                // Direction the U opens toward: −x, +y or −y.
                let open = match (rng.next() * 3.0) as usize {
                    0 => (-1.0, 0.0),
                    1 => (0.0, 1.0),
                    _ => (0.0, -1.0),
                };
                let (ox, oy): (f64, f64) = open;
                let (nx, ny) = (-oy, ox);
                let p = |a: f64, b: f64| [c[0] + ox * a + nx * b, c[1] + oy * a + ny * b];
                obs.push(seg(p(0.0, -0.5 * w), p(0.0, 0.5 * w)));
                obs.push(seg(p(0.0, -0.5 * w), p(depth, -0.5 * w)));
                obs.push(seg(p(0.0, 0.5 * w), p(depth, 0.5 * w)));
            }
            clutter(rng, &mut obs, 8);
        }
        2 => {
            for _ in 0..200 {
                if obs.len() >= 4 + 10 {
                    break;
                }
                let c = [rng.range(8.0, W - 8.0), rng.range(3.0, H - 3.0)];
                let (l, a) = (rng.range(6.0, 14.0), rng.range(-0.6, 0.6));
                // Mostly along the way to the goal: met at grazing angles.
                let (dx, dy) = (0.5 * l * a.cos(), 0.5 * l * a.sin());
                if clear(c, 0.5 * l) {
                    obs.push(seg([c[0] - dx, c[1] - dy], [c[0] + dx, c[1] + dy]));
                }
            }
        }
        _ => {
            // Walls across the field, each with one gap of 2.2 to 3 m.
            let n = 3 + (rng.next() * 2.0) as usize;
            for k in 0..n {
                let x = 10.0 + (W - 20.0) * (k as f64 + 0.5) / n as f64;
                let g = rng.range(2.2, 3.0);
                let y0 = rng.range(2.0, H - 2.0 - g);
                obs.push(seg([x, 0.0], [x, y0]));
                obs.push(seg([x, y0 + g], [x, H]));
            }
            clutter(rng, &mut obs, 4);
        }
    }
    (obs, start, goal)
}

fn shapes(obs: &[ObstacleDoc]) -> Obstacles {
    Obstacles::new(
        obs.iter()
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
            .collect(),
    )
}

/// Whether a 4-connected grid search (cell 0.25 m) finds a way for the
/// robot's disk, grown by the clearance, from the start into the goal disk.
fn solvable(obs: &[ObstacleDoc], start: [f64; 2], goal: [f64; 2]) -> bool {
    let world = shapes(obs);
    let c = 0.25;
    let (nx, ny) = ((W / c) as usize, (H / c) as usize);
    let centre = |i: usize, j: usize| Point::new((i as f64 + 0.5) * c, (j as f64 + 0.5) * c);
    let cell = |p: [f64; 2]| ((p[0] / c) as usize, (p[1] / c) as usize);
    let mut seen = vec![false; nx * ny];
    let (si, sj) = cell(start);
    let mut queue = VecDeque::from([(si, sj)]);
    seen[sj * nx + si] = true;
    let g = Point::new(goal[0], goal[1]);
    // Each cell enters the queue at most once.
    while let Some((i, j)) = queue.pop_front() {
        if (centre(i, j) - g).norm() <= 1.0 {
            return true;
        }
        for (di, dj) in [(-1i64, 0i64), (1, 0), (0, -1), (0, 1)] {
            let (a, b) = (i as i64 + di, j as i64 + dj);
            if a < 0 || b < 0 || a >= nx as i64 || b >= ny as i64 {
                continue;
            }
            let (a, b) = (a as usize, b as usize);
            if seen[b * nx + a] || world.disk_collides(centre(a, b), RADIUS + CLEARANCE) {
                continue;
            }
            seen[b * nx + a] = true;
            queue.push_back((a, b));
        }
    }
    false
}

/// Field `k` of a run: its class (k mod 4) and a solvable field from the
/// sub-seeds of `seed`.
fn solvable_field(seed: u64, k: usize) -> (usize, Vec<ObstacleDoc>, [f64; 2], [f64; 2]) {
    let class = k % CLASSES.len();
    for sub in 0..50u64 {
        let mut rng = Rng::new(seed.wrapping_mul(1_000_003) ^ (k as u64 * 7919 + sub));
        let (obs, s, g) = field(class, &mut rng);
        if solvable(&obs, s, g) {
            return (class, obs, s, g);
        }
    }
    panic!(
        "no solvable field of class {} for seed {seed}, field {k}",
        CLASSES[class]
    );
}

fn mission(
    name: String,
    obs: Vec<ObstacleDoc>,
    start: [f64; 2],
    goal: [f64; 2],
    bank: serde_json::Value,
) -> MissionDoc {
    serde_json::from_value(serde_json::json!({
        "name": name,
        "world": {"name": "field", "obstacles": obs},
        "robot": {"model": "unicycle", "radius": RADIUS,
                  "sensors": [{"name": "sonar", "type": "ring", "count": 16, "max_range": 6}]},
        "start": [start[0], start[1], 0.0],
        "goal": {"x": goal[0], "y": goal[1], "radius": 1},
        "planner": {"kind": "pnmr", "sensor": "sonar", "v_max": 2},
        "dt": 0.02,
        "max_time": 3000,
        "bank": bank
    }))
    .expect("benchmark mission")
}

/// A service in this process on 127.0.0.1, in-memory database, one worker.
async fn service() -> Client {
    let listener = tokio::net::TcpListener::bind("127.0.0.1:0")
        .await
        .expect("bind 127.0.0.1:0");
    let addr = listener.local_addr().expect("address");
    let config = Config {
        database_url: "sqlite::memory:".into(),
        workers: 1,
        ..Config::default()
    };
    tokio::spawn(async move {
        mdle_server::launch(config, listener, std::future::pending())
            .await
            .expect("server");
    });
    let client = Client::new(format!("http://{addr}"));
    for _ in 0..500 {
        if client.health().await.is_ok() {
            break;
        }
        tokio::time::sleep(std::time::Duration::from_millis(10)).await;
    }
    client
}

async fn submit(client: &Client, doc: &MissionDoc) -> MissionResult {
    match client.submit(doc, true, None).await.expect("submitted") {
        Submitted::Finished(r) => *r,
        other => panic!("mission did not finish within the wait: {other:?}"),
    }
}

/// Every entry of the bank (pages of 500; bounded by the bank's size).
async fn all_entries(client: &Client) -> Vec<BankEntry> {
    let mut out = Vec::new();
    let mut cursor = None;
    loop {
        let page = client
            .bank(&BankQuery {
                limit: Some(500),
                cursor,
                ..Default::default()
            })
            .await
            .expect("bank page");
        out.extend(page.items);
        match page.next {
            Some(n) => cursor = Some(n),
            None => return out,
        }
    }
}

fn median(v: &mut [f64]) -> f64 {
    if v.is_empty() {
        return f64::NAN;
    }
    v.sort_by(f64::total_cmp);
    let n = v.len();
    if n % 2 == 1 {
        v[n / 2]
    } else {
        0.5 * (v[n / 2 - 1] + v[n / 2])
    }
}

async fn growth(seed: u64, n: usize, rule: &str, bank: serde_json::Value, verbose: bool) {
    let client = service().await;
    let t0 = Instant::now();
    let mut reasons: BTreeMap<String, usize> = BTreeMap::new();
    let (mut reached, mut collisions) = (0, 0);
    let mut sizes = Vec::new();
    for k in 0..n {
        let (class, obs, s, g) = solvable_field(seed, k);
        let doc = mission(format!("{}-{k}", CLASSES[class]), obs, s, g, bank.clone());
        let r = submit(&client, &doc).await;
        reached += usize::from(r.outcome == Some(Outcome::GoalReached));
        collisions += usize::from(r.outcome == Some(Outcome::Collision));
        for l in &r.bank_log {
            *reasons.entry(l.reason.as_str().to_string()).or_default() += 1;
        }
        if (k + 1) % (n / 10).max(1) == 0 {
            sizes.push((k + 1, all_entries(&client).await.len()));
        }
    }
    let entries = all_entries(&client).await;
    let used = entries.iter().filter(|e| e.times_used >= 1).count();
    let seen2 = entries.iter().filter(|e| e.times_seen >= 2).count();
    let behaviors = entries
        .iter()
        .filter(|e| e.kind == mdle_wire::doc::EntryKind::Behavior)
        .count();
    let mut durations: Vec<f64> = entries.iter().map(|e| e.performance.duration).collect();
    let shortest = durations.iter().cloned().fold(f64::INFINITY, f64::min);
    let med = median(&mut durations);
    println!(
        "\n== growth, {rule}: {n} PNMR missions in {n} fields (seed {seed}), {:.1} s",
        t0.elapsed().as_secs_f64()
    );
    println!("reached {reached}/{n}, collisions {collisions}");
    println!(
        "bank: {} entries ({behaviors} behaviors, {} partial plans); reused (times_used >= 1): {used}; seen more than once: {seen2}",
        entries.len(),
        entries.len() - behaviors
    );
    println!("entry duration: shortest {shortest:.3e} s, median {med:.3} s");
    let mut structures: BTreeMap<String, usize> = BTreeMap::new();
    for e in &entries {
        *structures.entry(structure_of(&e.key)).or_default() += 1;
    }
    let mut top: Vec<(&String, &usize)> = structures.iter().collect();
    top.sort_by(|a, b| b.1.cmp(a.1));
    println!("distinct structures: {}", structures.len());
    if verbose {
        for (s, n) in top.iter().take(8) {
            println!("  {n:>5}  {}", s.chars().take(220).collect::<String>());
        }
    }
    let sz: Vec<String> = sizes.iter().map(|(k, s)| format!("{k}:{s}")).collect();
    println!("size after missions: {}", sz.join(" "));
    let rs: Vec<String> = reasons.iter().map(|(k, v)| format!("{k} {v}")).collect();
    println!("decisions: {}", rs.join(", "));
}

async fn transfer(seed: u64, per_class: usize) {
    let learned = service().await;
    let t0 = Instant::now();
    for k in 0..50 {
        let (class, obs, s, g) = solvable_field(seed.wrapping_add(1000), k);
        let doc = mission(
            format!("learn-{}-{k}", CLASSES[class]),
            obs,
            s,
            g,
            "append".into(),
        );
        submit(&learned, &doc).await;
    }
    let size = all_entries(&learned).await.len();
    let empty = service().await;
    let by_effect = effect_pool(&learned).await;
    println!(
        "\n== transfer: a bank learned in 50 fields (seed {}; {size} entries) against an empty bank, {} new fields per class (seed {})",
        seed.wrapping_add(1000),
        per_class,
        seed.wrapping_add(2000)
    );
    println!(
        "{:<10} {:>6} {:>8} {:>10} {:>10} {:>15} {:>6} {:>6}  by effect",
        "class", "fields", "reached", "Θ mean", "Θ median", "Θ range", "drew", "coll."
    );
    println!("(reached: with the learned bank / with the empty one; Θ: learned / empty over the fields both reached;");
    println!(
        " drew: missions whose planner ran at least one bank entry; coll.: collisions in all runs;"
    );
    println!(
        " last column: a pool of {} entries chosen by effect (near=), Θ / Θ empty mean/median (reached))",
        by_effect.len()
    );
    let mut all = Vec::new();
    for (class, name) in CLASSES.iter().enumerate() {
        let mut ratios = Vec::new();
        let (mut drew, mut reached_l, mut reached_e, mut collisions) = (0, 0, 0, 0);
        let (mut ratios_x, mut reached_x) = (Vec::new(), 0);
        for j in 0..per_class {
            let k = j * CLASSES.len() + class;
            let (_, obs, s, g) = solvable_field(seed.wrapping_add(2000), k);
            let doc = mission(format!("test-{name}-{j}"), obs, s, g, "off".into());
            let with = submit(&learned, &doc).await;
            let without = submit(&empty, &doc).await;
            let used = with
                .planner
                .as_ref()
                .is_some_and(|p| !p.bank_used.is_empty());
            drew += usize::from(used);
            reached_l += usize::from(with.outcome == Some(Outcome::GoalReached));
            reached_e += usize::from(without.outcome == Some(Outcome::GoalReached));
            let (a, b) = (
                with.performance.map(|p| p.theta).unwrap_or(f64::NAN),
                without.performance.map(|p| p.theta).unwrap_or(f64::NAN),
            );
            // Θ compares missions that did the same task: both reached the goal.
            let both = with.outcome == Some(Outcome::GoalReached)
                && without.outcome == Some(Outcome::GoalReached);
            if both {
                ratios.push(a / b);
            }
            collisions += usize::from(with.outcome == Some(Outcome::Collision))
                + usize::from(without.outcome == Some(Outcome::Collision));
            // The same field with a pool chosen by effect (engine, no service).
            let (o, t) = run_engine(&doc, by_effect.clone());
            collisions += usize::from(o == Some(Outcome::Collision));
            reached_x += usize::from(o == Some(Outcome::GoalReached));
            if o == Some(Outcome::GoalReached) && without.outcome == Some(Outcome::GoalReached) {
                ratios_x.push(t / b);
            }
        }
        all.extend(ratios.iter().copied());
        let mean = ratios.iter().sum::<f64>() / ratios.len() as f64;
        let (lo, hi) = ratios
            .iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(l, h), r| {
                (l.min(*r), h.max(*r))
            });
        let (mean, med, range) = if ratios.is_empty() {
            ("-".to_string(), "-".to_string(), "-".to_string())
        } else {
            (
                format!("{mean:.3}"),
                format!("{:.3}", median(&mut ratios)),
                format!("{lo:.3}-{hi:.3}"),
            )
        };
        let by_effect = if ratios_x.is_empty() {
            "-".to_string()
        } else {
            let m = ratios_x.iter().sum::<f64>() / ratios_x.len() as f64;
            format!("{m:.3}/{:.3} ({reached_x})", median(&mut ratios_x))
        };
        println!(
            "{name:<10} {per_class:>6} {:>8} {mean:>10} {med:>10} {range:>15} {drew:>6} {collisions:>6}  {by_effect}",
            format!("{reached_l}/{reached_e}"),
        );
    }
    let mean = all.iter().sum::<f64>() / all.len() as f64;
    println!(
        "{:<10} {:>6} {:>8} {mean:>10.3} {:>10.3}   ({:.1} s)",
        "all",
        CLASSES.len() * per_class,
        all.len(),
        median(&mut all),
        t0.elapsed().as_secs_f64()
    );
}

/// A pool chosen by effect instead of by Θ: for the displacements a PNMR
/// step makes (a turn-move to a point at distance d in direction φ of the
/// heading, ending heading φ: effect (d cos φ, d sin φ, φ)), the 3 nearest
/// entries of the learned bank (`near=`), d = 1..6 m, 12 directions.
async fn effect_pool(client: &Client) -> Vec<PoolEntry> {
    let mut ids = std::collections::BTreeSet::new();
    let mut out = Vec::new();
    for d in 1..=6 {
        for k in 0..12 {
            let phi = -PI + (k as f64 + 0.5) * PI / 6.0;
            let d = d as f64;
            let near = [d * phi.cos(), d * phi.sin(), phi];
            let items = client
                .bank_near(Some("unicycle"), near, None, Some(3))
                .await
                .expect("near query");
            for e in items {
                if ids.insert(e.id) {
                    out.push(PoolEntry {
                        id: e.id,
                        kind: e.kind,
                        body: e.body,
                        effect: e.effect,
                        performance: e.performance,
                    });
                }
            }
        }
    }
    out
}

/// The first mission of `doc` run by the engine itself with the bank pool
/// `pool` (what the service's resolver would hand the planner): (outcome, Θ).
fn run_engine(doc: &MissionDoc, pool: Vec<PoolEntry>) -> (Option<Outcome>, f64) {
    let resolved = Resolved {
        bank_pool: pool,
        ..Default::default()
    };
    let m = document::prepare(doc, &resolved).expect("valid mission");
    let ex = mission::simulate(&m, RunOptions::default());
    (ex.outcome, ex.performance.theta)
}

fn arg(args: &[String], name: &str) -> Option<String> {
    args.iter()
        .position(|a| a == name)
        .and_then(|i| args.get(i + 1).cloned())
}

#[tokio::main]
async fn main() {
    let args: Vec<String> = std::env::args().collect();
    let n: usize = arg(&args, "--fields")
        .and_then(|v| v.parse().ok())
        .unwrap_or(100);
    let seed: u64 = arg(&args, "--seed")
        .and_then(|v| v.parse().ok())
        .unwrap_or(1);
    let per_class: usize = arg(&args, "--transfer")
        .and_then(|v| v.parse().ok())
        .unwrap_or(0);
    println!(
        "command: cargo run --release -p mdle-server --example bank_growth -- {}",
        args[1..].join(" ")
    );
    if !args.iter().any(|a| a == "--no-growth") {
        let verbose = args.iter().any(|a| a == "--verbose");
        growth(
            seed,
            n,
            "default thresholds and groups",
            "append".into(),
            verbose,
        )
        .await;
        if args.iter().any(|a| a == "--raw") {
            let raw = serde_json::json!({"min_duration": 0, "min_displacement": 0, "min_turn": 0,
                                         "group_displacement": 0, "group_turn": 0});
            growth(
                seed,
                n,
                "every threshold and tolerance 0 (exact duplicates only)",
                raw,
                verbose,
            )
            .await;
        }
    }
    if per_class > 0 {
        transfer(seed, per_class).await;
    }
}
