//! The cost of several kinetic state machines on one clock (§6.3): 1, 2, 8,
//! 32 and 64 unicycles, each with a 16-ray sonar (range 30) that sees the
//! world and the other machines' disks, driving circles of radius 5 about
//! centres 15 apart on a grid inside a walled square, for 100 s of mission
//! time at dt = 0.01 (10 000 joint steps). Printed: the wall time (best of
//! `--runs`), simulated seconds per wall second, and the wall time per
//! machine-step, for centres 40 apart (`sparse`: no other disk within a
//! sonar's reach) and 15 apart (`dense`: each sonar sees its neighbours).
//! The single-robot document of one such machine is timed too (the
//! single-machine engine, unchanged).
//!
//! `cargo run --release -p mdle-engine --example machines_bench -- --runs 3`

use mdle_engine::document::{self, Resolved};
use mdle_engine::mission::{self, RunOptions};
use mdle_wire::doc::{MissionDoc, Outcome};
use serde_json::{json, Value};
use std::time::Instant;

const SIM: f64 = 100.0;
const DT: f64 = 0.01;
/// Centres 40 apart: no other disk within a sonar's reach (30).
const GAP_SPARSE: f64 = 40.0;
/// Centres 15 apart: every machine's sonar sees its neighbours' disks.
const GAP_DENSE: f64 = 15.0;

fn machine(k: usize, side: usize, gap: f64) -> Value {
    let (cx, cy) = (gap * (k % side) as f64, gap * (k / side) as f64);
    json!({
        "name": format!("m{k}"),
        "robot": {"model": "unicycle", "radius": 0.3,
                  "sensors": [{"name": "sonar", "type": "ring", "count": 16, "max_range": 30}]},
        // On its circle of radius 5 about (cx, cy), heading along it.
        "start": [cx + 5.0, cy, std::f64::consts::FRAC_PI_2],
        "alphabet": {"name": "circle", "model": "unicycle", "atoms": [
            {"name": "circle", "u": [1, 0.2], "xi": "sonar > 0.05", "t": 1}]},
        "plan": [{"name": "go", "behaviors": [{"atom": "circle", "beta": SIM}]}]
    })
}

fn walls(side: usize, gap: f64) -> Value {
    let hi = gap * side as f64 + 10.0;
    let lo = -10.0;
    json!({"name": "square", "obstacles": [
        {"type": "segment", "from": [lo, lo], "to": [hi, lo]},
        {"type": "segment", "from": [hi, lo], "to": [hi, hi]},
        {"type": "segment", "from": [hi, hi], "to": [lo, hi]},
        {"type": "segment", "from": [lo, hi], "to": [lo, lo]}]})
}

fn mission(n: usize, gap: f64) -> MissionDoc {
    let side = (n as f64).sqrt().ceil() as usize;
    let machines: Vec<Value> = (0..n).map(|k| machine(k, side, gap)).collect();
    serde_json::from_value(json!({
        "name": format!("bench-{n}"), "world": walls(side, gap), "machines": machines,
        "dt": DT, "max_time": SIM + 1.0, "bank": "off"}))
    .expect("bench mission")
}

fn single() -> MissionDoc {
    let mut m = machine(0, 1, GAP_SPARSE);
    let o = m.as_object_mut().expect("an object");
    o.remove("name");
    o.insert("name".into(), "bench-single".into());
    o.insert("world".into(), walls(1, GAP_SPARSE));
    o.insert("dt".into(), DT.into());
    o.insert("max_time".into(), (SIM + 1.0).into());
    o.insert("bank".into(), "off".into());
    serde_json::from_value(m).expect("bench mission")
}

/// The best wall time of `runs` runs, and the simulated time.
fn time(doc: &MissionDoc, runs: usize) -> (f64, f64) {
    let m = document::prepare(doc, &Resolved::default()).expect("valid");
    let mut best = f64::INFINITY;
    let mut sim = 0.0;
    for _ in 0..runs {
        let t0 = Instant::now();
        let e = mission::simulate(&m, RunOptions::default());
        best = best.min(t0.elapsed().as_secs_f64());
        assert_eq!(e.outcome, Some(Outcome::Completed), "{:?}", e.message);
        sim = e.final_time;
    }
    (best, sim)
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let runs = args
        .iter()
        .position(|a| a == "--runs")
        .and_then(|i| args.get(i + 1))
        .and_then(|v| v.parse().ok())
        .unwrap_or(3usize);
    println!("| machines | layout | wall (s) | sim-s per wall-s | per machine-step (ns) |");
    println!("|---|---|---|---|---|");
    let (w, sim) = time(&single(), runs);
    println!(
        "| 1 (single-robot document) | | {w:.3} | {:.0} | {:.0} |",
        sim / w,
        w / (sim / DT) * 1e9
    );
    for (layout, gap) in [("sparse", GAP_SPARSE), ("dense", GAP_DENSE)] {
        for n in [1usize, 2, 8, 32, 64] {
            let (w, sim) = time(&mission(n, gap), runs);
            println!(
                "| {n} | {layout} | {w:.3} | {:.0} | {:.0} |",
                sim / w,
                w / (sim / DT * n as f64) * 1e9
            );
        }
    }
}
