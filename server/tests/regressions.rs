//! Regression tests, each named after the defect it pins (found in review).

mod common;

use common::{mission, run};
use mdle_server::engine::{bank, document};
use mdle_wire::doc::{DecisionReason, EntryKind, Execution, MissionDoc, NodeKind, Outcome, Reason};
use serde_json::{json, Value};

fn point(atoms: Value, plan: Value, extra: Value) -> MissionDoc {
    let mut v = json!({
        "name": "r", "robot": {"model": "point2d"}, "start": [0, 0],
        "alphabet": {"name": "a", "model": "point2d", "atoms": atoms},
        "plan": plan
    });
    for (k, x) in extra.as_object().unwrap() {
        v[k] = x.clone();
    }
    mission(v)
}

#[test]
fn a_small_goal_is_not_stepped_over() {
    let doc = point(
        json!([{"name": "go", "u": [1, 0], "t": 1}]),
        json!([{"name": "p", "behaviors": [{"atom": "go"}]}]),
        json!({"dt": 0.1, "goal": {"x": 0.55, "y": 0, "radius": 0.01}}),
    );
    let (_, ex) = run(&doc);
    assert_eq!(ex.outcome, Some(Outcome::GoalReached));
    assert!((ex.final_time - 0.54).abs() < 1e-8, "{}", ex.final_time);
}

#[test]
fn a_disk_robot_sweeping_past_an_obstacle_collides() {
    // The centre passes 0.25 from a circle of radius 0.1: the disks (0.2 + 0.1) overlap.
    let doc = mission(json!({
        "name": "capsule", "world": {"name": "w", "obstacles": [{"type": "circle", "center": [0, 0], "radius": 0.1}]},
        "robot": {"model": "point2d", "radius": 0.2}, "start": [-0.75, 0.25],
        "alphabet": {"name": "a", "model": "point2d", "atoms": [{"name": "go", "u": [5, 0], "t": 1}]},
        "plan": [{"name": "p", "behaviors": [{"atom": "go"}]}], "dt": 0.1
    }));
    let (_, ex) = run(&doc);
    assert_eq!(ex.outcome, Some(Outcome::Collision));
    // First contact: centre distance 0.3 from (0, 0) at y = 0.25, x = -sqrt(0.3² - 0.25²).
    let x = -(0.09f64 - 0.0625).sqrt();
    assert!(
        (ex.final_state[0] - x).abs() < 0.01,
        "{:?} vs {x}",
        ex.final_state
    );
}

#[test]
fn a_state_that_blows_up_ends_the_mission_with_an_error() {
    let doc = mission(json!({
        "name": "blowup", "robot": {"model": {"state": ["x", "y"], "inputs": ["u"], "f": ["x*x", "0"], "g": [["1", "0"]]}},
        "start": [1, 0],
        "alphabet": {"name": "a", "model": {"state": ["x", "y"], "inputs": ["u"], "f": ["x*x", "0"], "g": [["1", "0"]]},
                     "atoms": [{"name": "rest", "u": [0], "t": 5}]},
        "plan": [{"name": "p", "behaviors": [{"atom": "rest"}]}]
    }));
    let (_, ex) = run(&doc);
    assert_eq!(ex.outcome, Some(Outcome::Error));
    assert!(
        ex.message.as_deref().unwrap_or("").contains("non-finite"),
        "{:?}",
        ex.message
    );
    assert!(ex.final_state.iter().all(|v| v.is_finite()));
    assert!(ex.trajectory.iter().flatten().all(|v| v.is_finite()));
    assert!(ex.performance.distance.is_finite());
    // The execution survives a round trip (a NaN would come back as null and fail).
    let text = serde_json::to_string(&ex).unwrap();
    serde_json::from_str::<Execution>(&text).expect("round trip");
}

#[test]
fn executions_of_an_atom_whose_xi_reads_t_are_not_merged() {
    // σ = (u = (1, 0), ξ = t < 0.5, T = 1) repeated for 2 s: four 0.5 s pulses.
    let doc = point(
        json!([{"name": "pulse", "u": [1, 0], "xi": "t < 0.5", "t": 1}]),
        json!([{"name": "p", "behaviors": [{"name": "b", "repeat": true, "t": 2, "atoms": [{"atom": "pulse"}]}]}]),
        json!({}),
    );
    let (m, ex) = run(&doc);
    let d = bank::decide(&m, &ex).expect("bank rule");
    let b = d.iter().find(|x| x.kind == EntryKind::Behavior).unwrap();
    let c = b.candidate.as_ref().expect("promoted");
    assert_eq!(c.core.body.behavior.as_ref().unwrap().atoms.len(), 4);
    let replay = bank::replay_document(
        &doc,
        &c.core.body,
        c.core.start_state.clone(),
        c.core.start_time,
    );
    let (_, rx) = run(&replay);
    assert!(
        (rx.final_state[0] - c.core.end_state[0]).abs() < 1e-9,
        "{:?} vs {:?}",
        rx.final_state,
        c.core.end_state
    );
    // The partial plan's behavior ended by its own timer: not an interrupt.
    let pp = d.iter().find(|x| x.kind == EntryKind::PartialPlan).unwrap();
    assert_eq!(pp.candidate.as_ref().unwrap().core.interrupts.level1, 0);
}

#[test]
fn nodes_cut_by_the_mission_goal_are_not_promoted_but_a_partial_plan_reaching_its_goal_is() {
    let atoms = json!([{"name": "go", "u": [1, 0], "t": 1}]);
    let doc = point(
        atoms.clone(),
        json!([{"name": "p", "behaviors": [{"atom": "go"}]}]),
        json!({"goal": {"x": 0.5, "y": 0, "radius": 0.1}}),
    );
    let (m, ex) = run(&doc);
    assert_eq!(ex.outcome, Some(Outcome::GoalReached));
    for d in bank::decide(&m, &ex).expect("bank rule") {
        assert_eq!(d.reason, DecisionReason::NotFinished, "{d:?}");
    }
    let doc = point(
        atoms,
        json!([{"name": "p", "goal": {"x": 0.5, "y": 0, "radius": 0.1}, "behaviors": [{"atom": "go"}]}]),
        json!({"goal": {"x": 0.5, "y": 0, "radius": 0.1}}),
    );
    let (m, ex) = run(&doc);
    assert_eq!(ex.outcome, Some(Outcome::GoalReached));
    let pp = ex
        .events
        .iter()
        .find(|e| e.kind == NodeKind::PartialPlan)
        .unwrap();
    assert_eq!((pp.reason, pp.level), (Reason::Goal, Some(2)));
    let d = bank::decide(&m, &ex).expect("bank rule");
    let p = d.iter().find(|x| x.kind == EntryKind::PartialPlan).unwrap();
    assert_eq!(p.reason, DecisionReason::Promoted, "{p:?}");
}

#[test]
fn waypoint_planner_checks_its_atoms_and_waypoints() {
    let doc = |atoms: Value, wps: Value| {
        mission(json!({
            "name": "w", "robot": {"model": "unicycle"}, "start": [0, 0, 0],
            "alphabet": {"name": "s", "model": "unicycle", "atoms": atoms},
            "planner": {"kind": "waypoints", "waypoints": wps}
        }))
    };
    let good =
        json!([{"name": "move", "u": [1, 0], "t": 1}, {"name": "turn", "u": [0, 1], "t": 1}]);
    assert!(document::prepare(&doc(good.clone(), json!([[1, 1, 0]])), &Default::default()).is_ok());
    let e = document::prepare(&doc(good, json!([])), &Default::default()).unwrap_err();
    assert_eq!(e.0[0].path, "planner.waypoints");
    let swapped =
        json!([{"name": "move", "u": [0, 1], "t": 1}, {"name": "turn", "u": [1, 0], "t": 1}]);
    let e = document::prepare(&doc(swapped, json!([[1, 1, 0]])), &Default::default()).unwrap_err();
    assert!(
        e.0.iter().any(|x| x.path == "planner.move")
            && e.0.iter().any(|x| x.path == "planner.turn"),
        "{e:?}"
    );
}

#[test]
fn a_mission_needing_more_steps_than_the_cap_is_refused() {
    let doc = point(
        json!([{"name": "go", "u": [1, 0], "t": 1}]),
        json!([{"name": "p", "behaviors": [{"atom": "go", "beta": 100000}]}]),
        json!({"dt": 1e-6, "max_time": 100000}),
    );
    let e = document::prepare(&doc, &Default::default()).unwrap_err();
    assert_eq!(e.0[0].path, "dt");
    assert!(e.0[0].message.contains("integration steps"));
}

#[test]
fn plan_length_counts_the_plan_as_written() {
    // The mission ends (max_time) before the second partial plan starts: |Γ| is still 3.
    let doc = point(
        json!([{"name": "go", "u": [1, 0], "t": 1}]),
        json!([
            {"name": "p1", "behaviors": [{"atom": "go", "beta": 10}]},
            {"name": "p2", "behaviors": [{"name": "b", "atoms": [{"atom": "go"}, {"atom": "go"}]}]}
        ]),
        json!({"max_time": 5}),
    );
    let (_, ex) = run(&doc);
    assert_eq!(ex.outcome, Some(Outcome::MaxTime));
    assert_eq!(ex.performance.length, 3);
}

#[test]
fn a_replay_continues_the_samples_of_its_source() {
    // Range sampled at 1 Hz; the wall at x = 8.7. b1 starts at t = 0.25 on the
    // reading taken at t = 0 (8.7 > 8.5) and runs until the sample at t = 1.
    let doc = mission(json!({
        "name": "sampled", "world": {"name": "w", "obstacles": [{"type": "segment", "from": [8.7, -5], "to": [8.7, 5]}]},
        "robot": {"model": "point2d", "sensors": [{"name": "range", "type": "range", "max_range": 20, "rate": 1}]},
        "start": [0, 0],
        "alphabet": {"name": "a", "model": "point2d", "atoms": [{"name": "go", "u": [1, 0], "xi": "range > 8.5", "t": 1}]},
        "plan": [{"name": "p", "behaviors": [{"name": "b0", "atoms": [{"atom": "go", "beta": 0.25}]}, {"name": "b1", "atoms": [{"atom": "go"}]}]}]
    }));
    let (m, ex) = run(&doc);
    let b1 = ex.events.iter().find(|e| e.name == "b1").unwrap();
    assert_eq!((b1.start, b1.end), (0.25, 1.0));
    let d = bank::decide(&m, &ex).expect("bank rule");
    let c = d
        .iter()
        .find(|x| x.name == "b1")
        .and_then(|x| x.candidate.as_ref())
        .expect("b1 promoted");
    assert_eq!(c.core.body.start_readings.as_deref(), Some(&[8.7][..]));
    let replay = bank::replay_document(
        &doc,
        &c.core.body,
        c.core.start_state.clone(),
        c.core.start_time,
    );
    let (_, rx) = run(&replay);
    assert!(
        (rx.final_state[0] - 1.0).abs() < 1e-9,
        "{:?}",
        rx.final_state
    );
}

#[test]
fn a_mission_that_ends_zeno_promotes_nothing() {
    // Outward inside the unit circle, inward outside: chattering on the circle.
    let doc = point(
        json!([{"name": "out", "u": ["x", "y"], "xi": "x^2 + y^2 < 1", "t": 1},
               {"name": "in", "u": ["-x", "-y"], "xi": "x^2 + y^2 >= 1", "t": 1}]),
        json!([{"name": "p", "behaviors": [
            {"name": "first", "atoms": [{"atom": "out", "beta": 0.1}]},
            {"name": "b", "repeat": true, "t": 50,
             "atoms": [{"atom": "out", "beta": 50}, {"atom": "in", "beta": 50}]}]}]),
        json!({"start": [0.5, 0], "dt": 0.001}),
    );
    let (m, ex) = run(&doc);
    assert_eq!(ex.outcome, Some(Outcome::Zeno), "{:?}", ex.message);
    let d = bank::decide(&m, &ex).expect("bank rule");
    assert!(!d.is_empty(), "the behavior that finished is judged");
    assert!(
        d.iter()
            .all(|d| d.reason == DecisionReason::Zeno && d.candidate.is_none()),
        "{d:?}"
    );
}

#[test]
fn a_bank_entry_reports_the_distance_its_source_travelled() {
    // East for 2 s then north for 1 s at unit speed: 3 units of path, 2.236 of displacement.
    let doc = point(
        json!([{"name": "east", "u": [1, 0], "t": 1}, {"name": "north", "u": [0, 1], "t": 1}]),
        json!([{"name": "p", "behaviors": [{"name": "l", "atoms": [
            {"atom": "east", "beta": 2}, {"atom": "north", "beta": 1}]}]}]),
        json!({"dt": 0.01}),
    );
    let (m, ex) = run(&doc);
    let d = bank::decide(&m, &ex).expect("bank rule");
    let beh = d
        .iter()
        .find(|d| d.kind == EntryKind::Behavior)
        .and_then(|d| d.candidate.as_ref())
        .expect("promoted");
    assert!(
        (beh.core.performance.distance - 3.0).abs() < 1e-9,
        "{:?}",
        beh.core.performance
    );
    assert!((ex.performance.distance - 3.0).abs() < 1e-9);
}

#[test]
fn a_planner_mission_without_its_report_is_a_bank_error_not_an_empty_promotion() {
    let doc = mission(json!({
        "name": "pnmr", "world": {"name": "w"},
        "robot": {"model": "unicycle", "radius": 0.5,
                  "sensors": [{"name": "sonar", "type": "ring", "count": 16, "max_range": 8}]},
        "start": [0, 0, 0], "goal": {"x": 5, "y": 0, "radius": 1},
        "planner": {"kind": "pnmr"}, "dt": 0.01, "max_time": 100
    }));
    let (m, mut ex) = run(&doc);
    assert_eq!(ex.outcome, Some(Outcome::GoalReached));
    assert!(!bank::decide(&m, &ex).expect("bank rule").is_empty());
    ex.planner = None;
    assert!(bank::decide(&m, &ex).is_err());
    // A report whose partial plans do not compile is an error too.
    let (_, mut ex) = run(&doc);
    if let Some(r) = ex.planner.as_mut() {
        r.atoms.clear();
    }
    assert!(bank::decide(&m, &ex).is_err());
}
