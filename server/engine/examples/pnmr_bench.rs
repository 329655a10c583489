//! Field benchmark of the PNMR planner (§6.5) against a peer, on the seeded
//! classes of `mdle_engine::fields`, each field checked solvable by the
//! oracle.
//!
//! `cargo run --release -p mdle-engine --example pnmr_bench -- --seed S [--fields N] [--class C | --classes A,B,C] [--guide map|potential]`
//!
//! **Robot** (`fields::mission_doc`): a unicycle of radius 0.5 (1 m across)
//! with a 16-ray sonar of range 6 and nothing else (`--proximity` adds a
//! proximity sensor of range 2, which ξ_nc then reads too), v_max 2, goal
//! disk of radius 1, dt 0.02, max_time 6000.
//!
//! **Classes** (`fields::Class`, default all; the `large` class runs
//! ⌈N / 2⌉ fields): `clutter-sparse`, `clutter-dense`, `traps`, `thin-walls`,
//! `mazes`, `large` (the classes the planner was tuned on), and `slalom`,
//! `sideways-u`, `perfect-maze` (those of issue 17 it never was). Each class
//! draws from its own stream, `Rng::new(seed · 1000 + class index)`.
//!
//! **Oracle** (`fields::oracle`, known only here): the shortest 16-connected
//! grid path (cell 0.1 m, 0.2 m on the large field) for the robot's disk
//! grown by a clearance of 0.5 m, start to goal disk; a field it cannot solve
//! is replaced by the next one of the stream.
//!
//! **Planners**, on the same fields:
//! - `PNMR 1st`: the first mission, knowing nothing;
//! - `PNMR 2nd`: the same mission given the first's world memory (§6.5.3, as
//!   a second mission in the same stored world would be);
//! - `PNMR bank` (with `--bank`): no world memory, learning off, offered the
//!   bank entries the first mission promoted (what a mission in another
//!   world would be offered);
//! - `peer` (`fields::peer`): what a navigation-stack user would run instead,
//!   grid A* replanning under the free-space assumption (the paths D* Lite
//!   computes). The same ring (16 rays, range 6, the engine's ray cast on the
//!   same obstacles) is cast every 0.25 m of travel; each hit blocks the
//!   0.25 m cells whose centre lies within 0.5 + 0.25 m of it; unknown cells
//!   are free; 8-connected, octile costs, no corner cutting; the robot
//!   follows the shortest known path and replans when a newly blocked cell
//!   lies on it. Its Θ is that of the turn-move program (Example 6.2.3)
//!   driving its polyline at 2 m/s and 2 rad/s, collinear moves merged,
//!   τ = 1 per atom.
//!
//! **Columns**, one row per class and planner:
//! - `fields`: fields run; `reached`: missions that reached the goal disk;
//!   `collisions`: missions whose robot touched an obstacle;
//! - `path/oracle med, p90`: travelled distance over the oracle's length, on
//!   the fields the planner reached (nearest-rank quantiles);
//! - `Θ mean`: mean Θ = T + τ|Γ| over the reached fields;
//! - `wall ms med, max`: wall time per mission (planning and simulation, or
//!   the peer's sensing, search and motion), one thread;
//! - `÷peer med, p90` (PNMR rows): the row's path/oracle quantile over the
//!   peer's; `per-field ÷peer med, p90`: quantiles of PNMR distance / peer
//!   distance over the fields both reached;
//! - `Θ/Θ1 mean`: the mean of Θ over the first mission's Θ, on fields both
//!   reached (the `PNMR 2nd` row's is Θ2/Θ1).
//!
//! The three worst first missions of each class (not reached first, then by
//! path ratio) are drawn as SVG under `--svg-dir` (default
//! `target/pnmr-bench`).
//!
//! Other options: `--verbose` prints every field; `--dump CLASS:K` prints
//! field K's mission document and exits; `--inspect CLASS:K` runs field K
//! alone, prints its partial plans and draws it as `inspect.svg` under
//! `--svg-dir` (with `--second`, the second mission in the world memory the
//! first left); `--mission FILE` does the same for a mission document; with
//! `--inspect` or `--mission`, `--repeat K` instead runs K missions in that
//! world from starts shifted by −4, −2, 0, 2, 4 m in y, the world memory
//! growing. The environment variable `PNMR_MAX_PLANS` overrides the
//! planner's `max_partial_plans` (default 600) in every mission.

use mdle_engine::document::{self, PoolEntry, Resolved};
use mdle_engine::fields::{self, peer, Class, MissionOptions};
use mdle_engine::mission::{self, RunOptions};
use mdle_wire::doc::{Execution, Guide, MissionDoc, Outcome, PlannerDoc, PnmrDoc};
use mdle_wire::planner::WorldMemory;
use std::time::Instant;

/// One PNMR mission's result.
struct Run {
    outcome: Option<Outcome>,
    theta: f64,
    distance: f64,
    wall_ms: f64,
    memory: Option<WorldMemory>,
    message: Option<String>,
    execution: Execution,
}

impl Run {
    fn reached(&self) -> bool {
        self.outcome == Some(Outcome::GoalReached)
    }
}

fn run(doc: &MissionDoc, memory: Option<WorldMemory>, pool: Vec<PoolEntry>) -> Run {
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
        execution: ex,
    }
}

/// The bank pool the service would offer after `ex`: the entries it promoted.
fn pool_of(doc: &MissionDoc, ex: &Execution) -> Vec<PoolEntry> {
    let m = document::prepare(doc, &Resolved::default()).expect("valid mission");
    mdle_engine::bank::decide(&m, ex)
        .expect("bank rule")
        .into_iter()
        .filter_map(|d| d.candidate.map(|c| (d.kind, c)))
        .enumerate()
        .map(|(i, (kind, c))| PoolEntry {
            id: i as i64 + 1,
            kind,
            body: c.core.body,
            effect: c.core.effect,
            performance: c.core.performance,
        })
        .collect()
}

/// `doc` with the planner's learning off (for the mission offered the bank).
fn without_learning(doc: &MissionDoc) -> MissionDoc {
    let mut d = doc.clone();
    if let Some(PlannerDoc::Pnmr(p)) = &mut d.planner {
        p.learn = Some(false);
    }
    d
}

/// The command line.
struct Args {
    seed: u64,
    fields: usize,
    classes: Vec<Class>,
    verbose: bool,
    second: bool,
    bank: bool,
    repeat: Option<usize>,
    dump: Option<String>,
    inspect: Option<String>,
    mission: Option<String>,
    svg_dir: String,
    options: MissionOptions,
}

fn parse_args() -> Args {
    let args: Vec<String> = std::env::args().collect();
    let value = |name: &str| {
        args.iter()
            .position(|a| a == name)
            .and_then(|i| args.get(i + 1).cloned())
    };
    let flag = |name: &str| args.iter().any(|a| a == name);
    let class = |name: &str| {
        Class::parse(name).unwrap_or_else(|| {
            let known: Vec<_> = Class::ALL.iter().map(|c| c.name()).collect();
            panic!("unknown class {name:?}; the classes: {}", known.join(", "))
        })
    };
    let classes = match (value("--class"), value("--classes")) {
        (Some(c), _) => vec![class(&c)],
        (None, Some(list)) => list.split(',').map(|c| class(c.trim())).collect(),
        (None, None) => Class::ALL.to_vec(),
    };
    let guide = value("--guide").map(|g| match g.as_str() {
        "map" => Guide::Map,
        "potential" => Guide::Potential,
        _ => panic!("--guide takes map or potential, not {g:?}"),
    });
    let max_partial_plans = std::env::var("PNMR_MAX_PLANS")
        .ok()
        .and_then(|v| v.parse().ok());
    Args {
        seed: value("--seed").and_then(|v| v.parse().ok()).unwrap_or(1),
        fields: value("--fields").and_then(|v| v.parse().ok()).unwrap_or(34),
        classes,
        verbose: flag("--verbose"),
        second: flag("--second"),
        bank: flag("--bank"),
        repeat: value("--repeat").and_then(|v| v.parse().ok()),
        dump: value("--dump"),
        inspect: value("--inspect"),
        mission: value("--mission"),
        svg_dir: value("--svg-dir").unwrap_or_else(|| "target/pnmr-bench".into()),
        options: MissionOptions {
            planner: PnmrDoc {
                guide,
                max_partial_plans,
                ..PnmrDoc::default()
            },
            proximity: flag("--proximity"),
        },
    }
}

/// Nearest-rank quantile; NaN for no values.
fn quantile(v: &[f64], q: f64) -> f64 {
    if v.is_empty() {
        return f64::NAN;
    }
    let mut s = v.to_vec();
    s.sort_by(f64::total_cmp);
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

/// One planner's figures over a class.
#[derive(Default)]
struct Tally {
    fields: usize,
    reached: usize,
    collisions: usize,
    ratios: Vec<f64>,
    thetas: Vec<f64>,
    walls: Vec<f64>,
    /// Distance over the peer's, on fields both reached.
    per_field: Vec<f64>,
    /// Θ over the first mission's, on fields both reached.
    theta_ratio: Vec<f64>,
}

impl Tally {
    fn add(&mut self, reached: bool, collided: bool, ratio: f64, theta: f64, wall_ms: f64) {
        self.fields += 1;
        self.walls.push(wall_ms);
        if collided {
            self.collisions += 1;
        }
        if reached {
            self.reached += 1;
            self.ratios.push(ratio);
            self.thetas.push(theta);
        }
    }

    fn row(&self, class: Class, planner: &str, peer: Option<&Tally>) {
        let f2 = |x: f64| {
            if x.is_nan() {
                "—".to_string()
            } else {
                format!("{x:.2}")
            }
        };
        let vs = |q: f64| match peer {
            Some(p) => f2(quantile(&self.ratios, q) / quantile(&p.ratios, q)),
            None => "—".into(),
        };
        let per_field = |q: f64| match peer {
            Some(_) => f2(quantile(&self.per_field, q)),
            None => "—".into(),
        };
        println!(
            "| {class} | {planner} | {} | {}/{} = {:.1} % | {} | {} / {} | {:.1} | {:.1} / {:.0} | {} / {} | {} / {} | {} |",
            self.fields,
            self.reached,
            self.fields,
            100.0 * self.reached as f64 / self.fields.max(1) as f64,
            self.collisions,
            f2(quantile(&self.ratios, 0.5)),
            f2(quantile(&self.ratios, 0.9)),
            mean(&self.thetas),
            quantile(&self.walls, 0.5),
            self.walls.iter().copied().fold(f64::NAN, f64::max),
            vs(0.5),
            vs(0.9),
            per_field(0.5),
            per_field(0.9),
            f2(mean(&self.theta_ratio)),
        );
    }
}

/// One field's first mission, for the worst-three pictures.
struct Case {
    k: usize,
    reached: bool,
    ratio: f64,
    doc: MissionDoc,
    execution: Execution,
}

/// Runs one mission alone, prints its partial plans and draws it as
/// `inspect.svg` under `svg_dir` (with `second`, the second mission).
fn inspect_doc(doc: &MissionDoc, second: bool, svg_dir: &str) {
    let mut r = run(doc, None, Vec::new());
    if second {
        println!(
            "first: {:?} {:?} len {:.1}",
            r.outcome, r.message, r.distance
        );
        r = run(doc, r.memory.clone(), Vec::new());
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

/// K missions in `doc`'s world from shifted starts, the world memory growing.
fn repeat(doc: &MissionDoc, k: usize) {
    let mut memory = None;
    for i in 0..k {
        let mut d = doc.clone();
        if let Some(s) = d.start.as_mut() {
            s[1] += (i % 5) as f64 * 2.0 - 4.0;
        }
        let r = run(&d, memory.clone(), Vec::new());
        let m = r.memory.clone().unwrap_or_default();
        println!(
            "mission {i}: {:?} Θ {:.2} len {:.1} wall {:.2} ms, memory: {} disks, {} links",
            r.outcome,
            r.theta,
            r.distance,
            r.wall_ms,
            m.disks.len(),
            m.links.len()
        );
        memory = r.memory;
    }
}

/// Runs every planner on the fields of `class`; prints its rows.
fn bench_class(a: &Args, class: Class, notes: &mut Vec<String>) {
    let count = if class == Class::Large {
        a.fields.div_ceil(2)
    } else {
        a.fields
    };
    let (samples, rejected) = fields::solvable_fields(class, a.seed, count);
    let (mut first, mut second, mut banked, mut peer) = (
        Tally::default(),
        Tally::default(),
        Tally::default(),
        Tally::default(),
    );
    let mut per_field_2 = Vec::new();
    let mut cases = Vec::new();
    for s in &samples {
        let (k, shortest) = (s.k, s.oracle);
        let doc = fields::mission_doc(&s.field, &format!("{class}-{}-{k}", a.seed), &a.options);
        let p = peer::run(&s.field);
        peer.add(
            p.reached,
            p.collided,
            p.distance / shortest,
            p.theta,
            p.wall_us * 1e-3,
        );
        if !p.reached {
            notes.push(format!("  {class} field {k}: peer stopped {:?}", p.stop));
        }
        let r1 = run(&doc, None, Vec::new());
        first.add(
            r1.reached(),
            r1.outcome == Some(Outcome::Collision),
            r1.distance / shortest,
            r1.theta,
            r1.wall_ms,
        );
        if !r1.reached() {
            notes.push(format!(
                "  {class} field {k}: {:?} {}",
                r1.outcome,
                r1.message.clone().unwrap_or_default()
            ));
        }
        let r2 = run(&doc, r1.memory.clone(), Vec::new());
        second.add(
            r2.reached(),
            r2.outcome == Some(Outcome::Collision),
            r2.distance / shortest,
            r2.theta,
            r2.wall_ms,
        );
        if r2.outcome == Some(Outcome::Collision) {
            notes.push(format!("  {class} field {k}: second mission collided"));
        }
        if r1.reached() && r2.reached() {
            second.theta_ratio.push(r2.theta / r1.theta);
        }
        if p.reached && r1.reached() {
            first.per_field.push(r1.distance / p.distance);
        }
        if p.reached && r2.reached() {
            per_field_2.push(r2.distance / p.distance);
        }
        if a.bank {
            let r3 = run(&without_learning(&doc), None, pool_of(&doc, &r1.execution));
            banked.add(
                r3.reached(),
                r3.outcome == Some(Outcome::Collision),
                r3.distance / shortest,
                r3.theta,
                r3.wall_ms,
            );
            if r1.reached() && r3.reached() {
                banked.theta_ratio.push(r3.theta / r1.theta);
            }
            if p.reached && r3.reached() {
                banked.per_field.push(r3.distance / p.distance);
            }
        }
        if a.verbose {
            println!(
                "{class} {k}: oracle {shortest:.1}; 1st {:?} {:.2}, 2nd {:?} {:.2}, peer {:?} {:.2} ({} replans); Θ {:.0} -> {:.0}, peer {:.0}; {:.1} ms, peer {:.1} ms",
                r1.outcome,
                r1.distance / shortest,
                r2.outcome,
                r2.distance / shortest,
                p.stop,
                p.distance / shortest,
                p.replans,
                r1.theta,
                r2.theta,
                p.theta,
                r1.wall_ms,
                p.wall_us * 1e-3,
            );
        }
        cases.push(Case {
            k,
            reached: r1.reached(),
            ratio: r1.distance / shortest,
            doc,
            execution: r1.execution,
        });
    }
    second.per_field = per_field_2;
    // The three worst: not reached first, then the longest relative path.
    cases.sort_by(|a, b| a.reached.cmp(&b.reached).then(b.ratio.total_cmp(&a.ratio)));
    for (rank, c) in cases.iter().take(3).enumerate() {
        let m = document::prepare(&c.doc, &Resolved::default()).expect("valid mission");
        let svg = mdle_engine::svg::render(&m.world_doc, &c.execution, m.doc.goal.as_ref());
        let path = format!("{}/{class}-worst{}-field{}.svg", a.svg_dir, rank + 1, c.k);
        let _ = std::fs::write(&path, svg);
    }
    first.row(class, "PNMR 1st", Some(&peer));
    second.row(class, "PNMR 2nd", Some(&peer));
    if a.bank {
        banked.row(class, "PNMR bank", Some(&peer));
    }
    peer.row(class, "peer", None);
    if rejected > 0 {
        notes.push(format!(
            "  {class}: {rejected} generated fields had no path for the oracle and were replaced"
        ));
    }
}

/// `--dump` / `--inspect`: the field `CLASS:K` named, its sample.
fn named_field(a: &Args, name: &str) -> (Class, fields::Sample) {
    let (c, k) = name
        .split_once(':')
        .expect("a field is named CLASS:K, e.g. traps:3");
    let class = Class::parse(c).unwrap_or_else(|| panic!("unknown class {c:?}"));
    let k: usize = k.parse().expect("K is a field number");
    let (mut samples, _) = fields::solvable_fields(class, a.seed, k + 1);
    assert!(samples.len() > k, "{class} has no solvable field {k}");
    (class, samples.swap_remove(k))
}

fn main() {
    let a = parse_args();
    let _ = std::fs::create_dir_all(&a.svg_dir);
    if let Some(path) = &a.mission {
        let text = std::fs::read_to_string(path).expect("a mission file");
        let doc: MissionDoc = serde_json::from_str(&text).expect("a mission document");
        match a.repeat {
            Some(k) => repeat(&doc, k),
            None => inspect_doc(&doc, a.second, &a.svg_dir),
        }
        return;
    }
    if let Some(name) = a.dump.as_ref().or(a.inspect.as_ref()) {
        let (class, s) = named_field(&a, name);
        let doc = fields::mission_doc(&s.field, &format!("{class}-{}-{}", a.seed, s.k), &a.options);
        if a.dump.is_some() {
            println!("{}", serde_json::to_string_pretty(&doc).expect("json"));
        } else if let Some(k) = a.repeat {
            repeat(&doc, k);
        } else {
            let p = peer::run(&s.field);
            println!(
                "oracle {:.1}; peer {:?} at {:.2?}, {:.1} m ({} replans, Θ {:.1})",
                s.oracle,
                p.stop,
                p.path.last(),
                p.distance,
                p.replans,
                p.theta
            );
            inspect_doc(&doc, a.second, &a.svg_dir);
        }
        return;
    }
    let guide = a
        .options
        .planner
        .guide
        .map_or("engine default", Guide::as_str);
    println!(
        "PNMR field benchmark, seed {}: unicycle r = {}, {}-ray sonar range {}{}, goal radius {}; oracle clearance {} m; PNMR guide: {guide}; peer: grid A* replanning, cell {} m, blocking {} m around each hit",
        a.seed,
        fields::field::ROBOT_RADIUS,
        fields::field::SONAR_RAYS,
        fields::field::SONAR_RANGE,
        if a.options.proximity { " + proximity sensor (range 2)" } else { ", no proximity sensor" },
        fields::field::GOAL_RADIUS,
        fields::field::CLEARANCE,
        peer::CELL,
        fields::field::ROBOT_RADIUS + peer::EPSILON,
    );
    println!();
    println!("| class | planner | fields | reached | collisions | path/oracle med / p90 | Θ mean | wall ms med / max | ÷peer med / p90 | per-field ÷peer med / p90 | Θ/Θ1 mean |");
    println!("|---|---|---|---|---|---|---|---|---|---|---|");
    let mut notes = Vec::new();
    for &class in &a.classes {
        bench_class(&a, class, &mut notes);
    }
    for n in notes {
        println!("{n}");
    }
}
