//! Engine benchmarks (divan): integration steps of a unicycle with a 16-ray
//! ring sonar (range 30) in a world of 100 circles and 100 segments, and the
//! wall time of a 100 s mission at dt = 0.01; the analysis of a model's control
//! Lie algebra (6 states, 3 inputs).
//!
//! `cargo bench -p mdle-server --bench engine`

use mdle_engine::document;
use mdle_engine::mission::{self, RunOptions};
use mdle_wire::doc::MissionDoc;
use serde_json::json;

fn main() {
    divan::main();
}

/// A small xorshift generator: fixed seed, no dependency.
struct Rng(u64);
impl Rng {
    fn next(&mut self) -> f64 {
        self.0 ^= self.0 << 13;
        self.0 ^= self.0 >> 7;
        self.0 ^= self.0 << 17;
        (self.0 >> 11) as f64 / (1u64 << 53) as f64
    }
}

/// 100 circles (radius 1-4) and 100 segments (length 5-20) in [0, 400]^2,
/// with a clear disk of radius 15 around the start (200, 200).
fn world() -> serde_json::Value {
    let mut r = Rng(0x9e3779b97f4a7c15);
    let mut obstacles = Vec::new();
    let clear = |x: f64, y: f64| (x - 200.0).hypot(y - 200.0) > 15.0;
    while obstacles.len() < 100 {
        let (x, y, rad) = (400.0 * r.next(), 400.0 * r.next(), 1.0 + 3.0 * r.next());
        if (x - 200.0).hypot(y - 200.0) > 15.0 + rad {
            obstacles.push(json!({"type": "circle", "center": [x, y], "radius": rad}));
        }
    }
    while obstacles.len() < 200 {
        let (x, y, len, a) = (
            400.0 * r.next(),
            400.0 * r.next(),
            5.0 + 15.0 * r.next(),
            std::f64::consts::TAU * r.next(),
        );
        let (x2, y2) = (x + len * a.cos(), y + len * a.sin());
        if clear(x, y) && clear(x2, y2) && clear(0.5 * (x + x2), 0.5 * (y + y2)) {
            obstacles.push(json!({"type": "segment", "from": [x, y], "to": [x2, y2]}));
        }
    }
    json!({"name": "bench", "obstacles": obstacles})
}

/// A wander mission: forward at 1 u/s while the front rays see nothing close,
/// turning otherwise; 100 s at dt = 0.01 (10 000 steps).
fn mission() -> MissionDoc {
    serde_json::from_value(json!({
        "name": "bench-wander",
        "world": world(),
        "robot": {"model": "unicycle", "radius": 0.3,
                  "sensors": [{"name": "sonar", "type": "ring", "count": 16, "max_range": 30}]},
        "start": [200, 200, 0.3],
        "alphabet": {"name": "wander", "model": "unicycle", "atoms": [
            {"name": "forward", "u": [1, 0], "xi": "sonar_0 > 3 && sonar_1 > 2 && sonar_15 > 2", "t": 1},
            {"name": "turn", "u": [0, 1], "xi": "sonar_0 <= 3 || sonar_1 <= 2 || sonar_15 <= 2", "t": 1}]},
        "plan": [{"name": "wander", "repeat": true, "t": 100, "behaviors": [
            {"atom": "forward", "beta": 100}, {"atom": "turn", "alpha": [1, 1.5], "beta": 10}]}],
        "dt": 0.01,
        "max_time": 100,
        "bank": "off"
    }))
    .expect("bench mission")
}

/// One 100 s mission; the throughput counter is in integration steps
/// (100 s / dt = 10 000), so divan also prints the rate of steps.
#[divan::bench(sample_count = 20)]
fn mission_100s(b: divan::Bencher) {
    let m = document::prepare(&mission(), &Default::default()).expect("valid");
    b.counter(divan::counter::ItemsCount::new(10_000usize))
        .bench(|| {
            let ex = mission::simulate(&m, RunOptions::default());
            assert!(
                ex.final_time > 99.0,
                "the bench mission ended early: {:?} at {}",
                ex.outcome,
                ex.final_time
            );
            ex
        });
}

/// Validation of the document (parsing once into domain types, indexing the world).
#[divan::bench(sample_count = 20)]
fn prepare(b: divan::Bencher) {
    let doc = mission();
    b.bench(|| document::prepare(&doc, &Default::default()).expect("valid"));
}

/// `POST /v1/models/analyze` of a 6-state, 3-input model over the eight
/// sample states (rank 6 at depth 3; docs/controllability.md). Target: < 10 ms.
#[divan::bench(sample_count = 20)]
fn analyze_six_states_three_inputs(b: divan::Bencher) {
    let req: mdle_wire::analyze::AnalyzeRequest = serde_json::from_value(json!({
        "model": {"state": ["x", "y", "theta", "phi", "z", "w"], "inputs": ["v", "omega", "s"],
            "g": [["cos(theta)", "sin(theta)", "0", "0", "sin(phi)", "z"],
                  ["0", "0", "1", "0", "0", "0"],
                  ["0", "0", "0", "1", "0", "0"]]}
    }))
    .expect("bench model");
    b.bench(|| {
        let a = document::analyze(&req).expect("valid");
        assert_eq!(a.rank, 6);
        a
    });
}
