//! Two PNMR robots crossing seeded fields toward each other's start (§6.3
//! with §6.5), on the fields of `mdle_engine::fields`.
//!
//! `cargo run --release -p mdle-engine --example crossing_bench -- --seeds 1001..1040 [--class clutter | --classes A,B] [--verbose]`
//!
//! For each seed s of the range, the first field of the class for seed s
//! that the oracle solves (`fields::solvable_fields(class, s, 1)`): machine
//! `a` is the field's PNMR robot (`fields::mission_doc`: unicycle of radius
//! 0.5, 16-ray sonar of range 6, v_max 2, goal disk of radius 1, dt 0.02,
//! max_time 6000) from the field's start to its goal; machine `b` the same
//! robot from the goal (facing the start) to the start. Each sees the other
//! only through its sonar. `--class clutter` is `clutter-sparse` and
//! `clutter-dense`.
//!
//! Columns per class: `fields`; `both reached` (the mission's outcome
//! `goal_reached`: each final state in its goal disk); `collisions`
//! (outcome `collision`, with the world or between the robots); `closest`
//! (the least distance between the two centres over the trajectories, the
//! minimum over the fields, checked ≥ 1, the sum of the radii); `T mean`
//! (mean of the two robots' final times on the reached fields); `wall ms
//! med, max`; `alone a, b`: how many of the fields each robot's mission
//! reaches with the other robot absent (a mission of one robot, same
//! planner), the share of the failures the other robot is the cause of.

use mdle_engine::document::{self, Resolved};
use mdle_engine::fields::{self, Class, MissionOptions};
use mdle_engine::mission::{self, RunOptions};
use mdle_wire::doc::{Execution, MissionDoc, Outcome};
use serde_json::json;
use std::time::Instant;

/// The crossing mission on `field`: `a` start → goal, `b` goal → start.
fn crossing(field: &fields::Field, name: &str) -> MissionDoc {
    let one = serde_json::to_value(fields::mission_doc(field, name, &MissionOptions::default()))
        .expect("a document");
    let (s, g) = (field.start, field.goal);
    let back = (s[1] - g[1]).atan2(s[0] - g[0]);
    let machine = |n: &str, start: [f64; 3], goal: [f64; 2]| {
        json!({"name": n, "robot": one["robot"], "start": start,
               "goal": {"x": goal[0], "y": goal[1], "radius": one["goal"]["radius"]},
               "planner": one["planner"]})
    };
    let doc = json!({
        "name": name, "world": one["world"], "dt": one["dt"], "max_time": one["max_time"],
        "machines": [machine("a", s, [g[0], g[1]]), machine("b", [g[0], g[1], back], [s[0], s[1]])]
    });
    serde_json::from_value(doc).expect("the crossing mission is a document")
}

/// Machine `k` of the crossing as a mission of one robot on the same field
/// (the other robot absent): whether it reaches its goal alone.
fn alone(doc: &MissionDoc, k: usize) -> bool {
    let mut v = serde_json::to_value(doc).expect("a document");
    let m = v["machines"][k].take();
    let obj = v.as_object_mut().expect("an object");
    obj.remove("machines");
    for f in ["robot", "start", "goal", "planner"] {
        obj.insert(f.into(), m[f].clone());
    }
    let one: MissionDoc = serde_json::from_value(v).expect("a mission of one robot");
    let m = document::prepare(&one, &Resolved::default()).expect("a valid mission");
    mission::simulate(&m, RunOptions::default()).outcome == Some(Outcome::GoalReached)
}

/// The position of trajectory `[t, x, y, θ]` at t, linear between samples.
fn at(traj: &[[f64; 4]], t: f64) -> (f64, f64) {
    let k = traj.partition_point(|s| s[0] <= t);
    if k == 0 || k >= traj.len() {
        let s = traj[if k == 0 { 0 } else { traj.len() - 1 }];
        return (s[1], s[2]);
    }
    let (a, b) = (traj[k - 1], traj[k]);
    let w = if b[0] > a[0] {
        (t - a[0]) / (b[0] - a[0])
    } else {
        0.0
    };
    (a[1] + w * (b[1] - a[1]), a[2] + w * (b[2] - a[2]))
}

/// The least distance between the two machines' centres.
fn closest(e: &Execution) -> f64 {
    let (a, b) = (&e.machines[0].trajectory, &e.machines[1].trajectory);
    a.iter()
        .chain(b)
        .map(|s| {
            let (p, q) = (at(a, s[0]), at(b, s[0]));
            (p.0 - q.0).hypot(p.1 - q.1)
        })
        .fold(f64::INFINITY, f64::min)
}

fn seeds(args: &[String]) -> (u64, u64) {
    let spec = args
        .iter()
        .position(|a| a == "--seeds")
        .and_then(|i| args.get(i + 1))
        .map_or("1001..1040", String::as_str);
    let (a, b) = spec.split_once("..").expect("--seeds A..B");
    (a.parse().expect("a seed"), b.parse().expect("a seed"))
}

fn classes(args: &[String]) -> Vec<Class> {
    let names = args
        .iter()
        .position(|a| a == "--class" || a == "--classes")
        .and_then(|i| args.get(i + 1))
        .map_or("clutter", String::as_str);
    names
        .split(',')
        .flat_map(|n| match n {
            "clutter" => vec![Class::ClutterSparse, Class::ClutterDense],
            n => vec![Class::parse(n).unwrap_or_else(|| panic!("no class `{n}`"))],
        })
        .collect()
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let (lo, hi) = seeds(&args);
    let verbose = args.iter().any(|a| a == "--verbose");
    println!("| class | fields | both reached | collisions | closest (m) | T mean (s) | wall ms med, max | alone a, b |");
    println!("|---|---|---|---|---|---|---|---|");
    for class in classes(&args) {
        let (mut n, mut reached, mut collisions) = (0, 0, 0);
        let (mut near, mut t_sum, mut walls) = (f64::INFINITY, 0.0, Vec::new());
        let mut solo = [0usize; 2];
        for seed in lo..=hi {
            let (sample, _) = fields::solvable_fields(class, seed, 1);
            let Some(sample) = sample.first() else {
                continue;
            };
            let doc = crossing(&sample.field, &format!("{class}-{seed}"));
            let m = document::prepare(&doc, &Resolved::default()).expect("a valid mission");
            let t0 = Instant::now();
            let e = mission::simulate(&m, RunOptions::default());
            walls.push(t0.elapsed().as_secs_f64() * 1e3);
            n += 1;
            for (k, s) in solo.iter_mut().enumerate() {
                *s += usize::from(alone(&doc, k));
            }
            let c = closest(&e);
            near = near.min(c);
            match e.outcome {
                Some(Outcome::GoalReached) => {
                    reached += 1;
                    t_sum += e.machines.iter().map(|m| m.final_time).sum::<f64>() / 2.0;
                }
                Some(Outcome::Collision) => collisions += 1,
                _ => {}
            }
            if verbose || e.outcome != Some(Outcome::GoalReached) {
                let own: Vec<String> = e
                    .machines
                    .iter()
                    .map(|m| format!("{}: {:?} {:?}", m.name, m.outcome, m.message))
                    .collect();
                eprintln!(
                    "{class} seed {seed}: {:?} {:?} closest {c:.3} [{}]",
                    e.outcome,
                    e.message,
                    own.join("; ")
                );
            }
        }
        walls.sort_by(f64::total_cmp);
        let med = walls.get(walls.len() / 2).copied().unwrap_or(0.0);
        let max = walls.last().copied().unwrap_or(0.0);
        let t_mean = if reached > 0 {
            t_sum / reached as f64
        } else {
            0.0
        };
        println!(
            "| {class} | {n} | {reached} ({:.1}%) | {collisions} | {near:.3} | {t_mean:.1} | {med:.0}, {max:.0} | {}, {} |",
            100.0 * reached as f64 / n.max(1) as f64,
            solo[0],
            solo[1]
        );
    }
}
