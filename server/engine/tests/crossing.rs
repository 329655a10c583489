//! Two PNMR machines crossing a field toward each other's start
//! (examples/machines/crossing.json, §6.3 with §6.5): each planner sees the
//! other robot only through its ring sensor, as a moving obstacle. Checked
//! from the results by independent computations: no collision, each final
//! state within its goal disk, and the centres never nearer than the sum of
//! the radii along the two trajectories.

use mdle_engine::document::{self, Resolved};
use mdle_engine::mission::{self, RunOptions};
use mdle_wire::doc::{Execution, MachineExecution, MissionDoc, Outcome, Reason};
use serde_json::{json, Value};

fn example() -> Value {
    let path = format!(
        "{}/../../examples/machines/crossing.json",
        env!("CARGO_MANIFEST_DIR")
    );
    serde_json::from_str(&std::fs::read_to_string(path).expect("the example")).expect("JSON")
}

fn run(v: &Value) -> (MissionDoc, Execution) {
    let doc: MissionDoc = serde_json::from_value(v.clone()).expect("a mission document");
    let m = document::prepare(&doc, &Resolved::default()).expect("a valid mission");
    let e = mission::simulate(&m, RunOptions::default());
    (doc, e)
}

/// The position of a trajectory `[t, x, y, θ]` at time t, linear between
/// samples (held at its last sample after it ends).
fn at(traj: &[[f64; 4]], t: f64) -> (f64, f64) {
    let k = traj.partition_point(|s| s[0] <= t);
    if k == 0 {
        return (traj[0][1], traj[0][2]);
    }
    if k >= traj.len() {
        let s = traj[traj.len() - 1];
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

/// The least distance between the two machines' centres at every sample
/// instant of either.
fn closest(a: &MachineExecution, b: &MachineExecution) -> f64 {
    let mut best = f64::INFINITY;
    for t in a.trajectory.iter().chain(&b.trajectory).map(|s| s[0]) {
        let (p, q) = (at(&a.trajectory, t), at(&b.trajectory, t));
        best = best.min((p.0 - q.0).hypot(p.1 - q.1));
    }
    best
}

fn check_crossing(v: &Value) {
    let (doc, e) = run(v);
    assert_eq!(e.outcome, Some(Outcome::GoalReached), "{:?}", e.message);
    let docs = doc.machines.as_ref().expect("machines");
    assert_eq!(e.machines.len(), 2);
    let mut radii = 0.0;
    for (d, m) in docs.iter().zip(&e.machines) {
        assert_eq!(m.name, d.name);
        assert_eq!(
            m.outcome,
            Some(Outcome::GoalReached),
            "{}: {:?}",
            m.name,
            m.message
        );
        assert!(
            m.events.iter().all(|ev| ev.reason != Reason::Collision),
            "{}",
            m.name
        );
        let g = d.goal.as_ref().expect("a goal");
        let dist = (m.final_state[0] - g.x).hypot(m.final_state[1] - g.y);
        assert!(dist <= g.radius + 1e-9, "{}: {dist} from its goal", m.name);
        // Its planner's report: what it generated, all of it run.
        let report = m.planner.as_ref().expect("the planner's report");
        assert_eq!(report.kind, "pnmr");
        assert_eq!(report.outcome, Some(Outcome::GoalReached));
        assert!(!report.partial_plans.is_empty());
        assert_eq!(
            m.performance.length,
            report
                .partial_plans_info
                .iter()
                .map(|i| i.length)
                .sum::<usize>()
        );
        let p = report.params.as_ref().expect("params");
        assert!(!p.learn && !p.use_bank);
        radii += serde_json::to_value(&d.robot).unwrap()["radius"]
            .as_f64()
            .unwrap();
    }
    let near = closest(&e.machines[0], &e.machines[1]);
    assert!(
        near >= radii,
        "the centres came {near} apart (radii {radii})"
    );
}

#[test]
fn two_pnmr_robots_cross_without_collision_and_reach_their_goals() {
    check_crossing(&example());
}

/// The two robots start facing each other on one line in an empty field:
/// each sees the other's disk head-on and must pass it.
#[test]
fn head_on_in_an_empty_field() {
    let mut v = example();
    v["world"]["obstacles"] = json!([]);
    check_crossing(&v);
}

/// The same mission run twice gives the same result (the planners decide
/// while the clock waits, in machine order).
#[test]
fn a_crossing_is_deterministic() {
    let a = run(&example()).1;
    let b = run(&example()).1;
    assert_eq!(
        serde_json::to_value(&a).unwrap(),
        serde_json::to_value(&b).unwrap()
    );
}

/// What a PNMR machine cannot do beside others is a 422 naming the field.
#[test]
fn learning_beside_others_is_refused_at_its_field() {
    let mut v = example();
    v["machines"][1]["planner"]["learn"] = json!(true);
    v["machines"][0]["planner"]["use_bank"] = json!(true);
    let doc: MissionDoc = serde_json::from_value(v).unwrap();
    let err = document::prepare(&doc, &Resolved::default()).expect_err("refused");
    let paths: Vec<&str> = err.0.iter().map(|e| e.path.as_str()).collect();
    assert!(paths.contains(&"machines[1].planner.learn"), "{paths:?}");
    assert!(paths.contains(&"machines[0].planner.use_bank"), "{paths:?}");
}

/// A written machine beside a PNMR one: its dummy atom waits on
/// `east.done`, which turns 1 at the instant east's planner reaches its
/// goal (east's final time); then it drives 1 s at speed 1.
#[test]
fn a_written_machine_waits_for_a_pnmr_machine_to_arrive() {
    let mut v = example();
    let east = v["machines"][0].clone();
    let w = json!({"name": "w", "robot": {"model": "unicycle", "radius": 0.5},
        "start": [0, 30, 0],
        "alphabet": {"name": "w", "model": "unicycle", "atoms": [
            {"name": "wait", "u": [0, 0], "xi": "east.done < 1", "t": 1},
            {"name": "go", "u": [1, 0], "xi": "true", "t": 1}]},
        "plan": [{"name": "p", "behaviors": [
            {"name": "b", "atoms": [{"atom": "wait", "beta": 1000}, {"atom": "go"}]}]}]});
    v["machines"] = json!([east, w]);
    let (_, e) = run(&v);
    assert_eq!(e.outcome, Some(Outcome::GoalReached), "{:?}", e.message);
    let (east, w) = (&e.machines[0], &e.machines[1]);
    assert_eq!(east.outcome, Some(Outcome::GoalReached));
    let wait = w
        .events
        .iter()
        .find(|ev| ev.name == "wait")
        .expect("the wait");
    assert!(
        (wait.end - east.final_time).abs() < 1e-9,
        "{} vs {}",
        wait.end,
        east.final_time
    );
    assert!((w.final_time - (east.final_time + 1.0)).abs() < 1e-9);
    assert!((w.final_state[0] - 1.0).abs() < 1e-9, "{:?}", w.final_state);
}
