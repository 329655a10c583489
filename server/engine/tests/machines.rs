//! Several kinetic state machines in one mission (§6.3, docs/semantics.md):
//! closed-form cases exact to the location tolerance, the examples with
//! values derived by hand, and the 422s of the document.

use mdle_engine::document::{self, Resolved};
use mdle_engine::ksm::LOCATE_TOL;
use mdle_engine::mission::{self, RunOptions};
use mdle_wire::doc::{Event, Execution, MachineExecution, MissionDoc, NodeKind, Outcome, Reason};
use serde_json::{json, Value};
use std::f64::consts::{FRAC_PI_2, PI};

/// Within the location tolerance (1e-9 s promised) plus rounding.
const TOL: f64 = 1e-9;

fn doc(v: Value) -> MissionDoc {
    serde_json::from_value(v).expect("a mission document")
}

fn run(v: Value) -> Execution {
    let m = document::prepare(&doc(v), &Resolved::default()).expect("a valid mission");
    mission::simulate(&m, RunOptions::default())
}

fn load(name: &str) -> Execution {
    let path = format!(
        "{}/../../examples/machines/{name}",
        env!("CARGO_MANIFEST_DIR")
    );
    let text = std::fs::read_to_string(path).expect("the example");
    run(serde_json::from_str(&text).expect("JSON"))
}

fn machine<'a>(e: &'a Execution, name: &str) -> &'a MachineExecution {
    e.machines
        .iter()
        .find(|m| m.name == name)
        .expect("the machine")
}

fn event<'a>(m: &'a MachineExecution, kind: NodeKind, name: &str) -> &'a Event {
    m.events
        .iter()
        .find(|e| e.kind == kind && e.name == name)
        .unwrap_or_else(|| panic!("no {kind:?} `{name}` in {}", m.name))
}

fn errors(v: Value) -> Vec<(String, String)> {
    match document::prepare(&doc(v), &Resolved::default()) {
        Ok(_) => panic!("the document should be refused"),
        Err(e) => e.0.into_iter().map(|e| (e.path, e.message)).collect(),
    }
}

fn unicycle(name: &str, start: [f64; 3], radius: f64, atoms: Value, plan: Value) -> Value {
    json!({"name": name, "robot": {"model": "unicycle", "radius": radius},
           "start": start,
           "alphabet": {"name": name, "model": "unicycle", "atoms": atoms},
           "plan": plan})
}

/// b waits in a dummy atom on `a.done`; a's plan ends when its ξ `x < 2.5`
/// falls at t* = 2.5 (speed 1). b's wait ends at t* itself, within the same
/// instant, and b then drives 1 s: it ends at x = 1 at t = 3.5.
#[test]
fn a_wait_on_done_ends_at_the_instant_the_other_plan_ends() {
    let a = unicycle(
        "a",
        [0.0, 0.0, 0.0],
        0.0,
        json!([{"name": "go", "u": [1, 0], "xi": "x < 2.5", "t": 1}]),
        json!([{"name": "p", "behaviors": [{"atom": "go", "beta": 10}]}]),
    );
    let b = unicycle(
        "b",
        [0.0, 5.0, 0.0],
        0.0,
        json!([{"name": "wait", "u": [0, 0], "xi": "a.done < 1", "t": 1},
               {"name": "go", "u": [1, 0], "xi": "true", "t": 1}]),
        json!([{"name": "q", "behaviors": [{"name": "seq", "atoms": [
            {"atom": "wait", "beta": 100}, {"atom": "go"}]}]}]),
    );
    let e = run(json!({"name": "wait", "machines": [a, b], "max_time": 50}));
    assert_eq!(e.outcome, Some(Outcome::Completed), "{:?}", e.message);
    let (ma, mb) = (machine(&e, "a"), machine(&e, "b"));
    let pa = event(ma, NodeKind::PartialPlan, "p");
    assert!((pa.end - 2.5).abs() < TOL, "a's plan ends at {}", pa.end);
    let wait = event(mb, NodeKind::Atom, "wait");
    assert_eq!(wait.reason, Reason::Interrupt);
    // The same instant, not a step later.
    assert!(
        (wait.end - pa.end).abs() < LOCATE_TOL,
        "{} vs {}",
        wait.end,
        pa.end
    );
    assert!((mb.final_state[0] - 1.0).abs() < 1e-9);
    assert!((mb.final_time - 3.5).abs() < TOL);
    // a stands still once its plan ended.
    assert!((ma.final_state[0] - 2.5).abs() < 1e-9);
}

/// a's range ray (angle 0, from its centre) meets b's disk of radius 1
/// centred at x = 10: it reads 9 - x. Driving at 1 with ξ `range > 3`, a
/// stops at x = 6, t = 6.
#[test]
fn a_range_sensor_reads_another_machines_disk() {
    let mut a = unicycle(
        "a",
        [0.0, 0.0, 0.0],
        0.0,
        json!([{"name": "go", "u": [1, 0], "xi": "range > 3", "t": 1}]),
        json!([{"name": "p", "behaviors": [{"atom": "go", "beta": 20}]}]),
    );
    a["robot"]["sensors"] = json!([{"name": "range", "type": "range", "max_range": 50}]);
    let b = unicycle(
        "b",
        [10.0, 0.0, 0.0],
        1.0,
        json!([{"name": "stay", "u": [0, 0], "xi": "true", "t": 1}]),
        json!([{"name": "q", "behaviors": [{"atom": "stay", "beta": 8}]}]),
    );
    let e = run(json!({"name": "see", "machines": [a, b], "max_time": 50}));
    assert_eq!(e.outcome, Some(Outcome::Completed), "{:?}", e.message);
    let go = event(machine(&e, "a"), NodeKind::Atom, "go");
    assert_eq!(go.reason, Reason::Interrupt);
    assert!((go.end - 6.0).abs() < TOL, "ended at {}", go.end);
    assert!((machine(&e, "a").final_state[0] - 6.0).abs() < 1e-8);
}

/// Two disks of radius 0.5 head-on at speed 1 from x = 0 and x = 10: the
/// gap 10 - 2t reaches 1 at t = 4.5, a collision naming both.
#[test]
fn a_head_on_contact_is_located_at_its_analytic_instant() {
    let go = json!([{"name": "go", "u": [1, 0], "xi": "true", "t": 1}]);
    let plan = json!([{"name": "p", "behaviors": [{"atom": "go", "beta": 20}]}]);
    let a = unicycle("a", [0.0, 0.0, 0.0], 0.5, go.clone(), plan.clone());
    let b = unicycle("b", [10.0, 0.0, PI], 0.5, go, plan);
    let e = run(json!({"name": "head-on", "machines": [a, b], "max_time": 50}));
    assert_eq!(e.outcome, Some(Outcome::Collision));
    let msg = e.message.clone().unwrap_or_default();
    assert!(msg.contains("`a`") && msg.contains("`b`"), "{msg}");
    assert!(
        (e.final_time - 4.5).abs() < TOL,
        "contact at {}",
        e.final_time
    );
    for m in &e.machines {
        assert_eq!(m.outcome, Some(Outcome::Collision));
        assert_eq!(event(m, NodeKind::Atom, "go").reason, Reason::Collision);
    }
    assert!((machine(&e, "a").final_state[0] - 4.5).abs() < 1e-8);
    assert!((machine(&e, "b").final_state[0] - 5.5).abs() < 1e-8);
}

/// examples/machines/door.json: a reaches x = 8 at t = 8 (speed 1), ending
/// `through`; b's dummy atom on `a.pp < 1` ends then; b drives 3 s north,
/// turns π/2 in π/2 s and drives east from x = 0 to x = 8: it ends at
/// t = 8 + 3 + π/2 + 8. a turns π/2 and drives 3 north: (8, 3, π/2) at
/// 8 + π/2 + 3. T = (8 + π/2 + 3) + (8 + 3 + π/2 + 8), |Γ| = 3 + 4.
#[test]
fn the_door_example_takes_the_robots_through_in_turn() {
    let e = load("door.json");
    assert_eq!(e.outcome, Some(Outcome::Completed), "{:?}", e.message);
    let (a, b) = (machine(&e, "a"), machine(&e, "b"));
    let through = event(a, NodeKind::PartialPlan, "through");
    assert!((through.end - 8.0).abs() < TOL);
    let wait = event(b, NodeKind::Atom, "wait");
    assert!((wait.end - through.end).abs() < LOCATE_TOL);
    let ta = 8.0 + FRAC_PI_2 + 3.0;
    let tb = 8.0 + 3.0 + FRAC_PI_2 + 8.0;
    assert!((a.final_time - ta).abs() < 1e-8, "{}", a.final_time);
    assert!((b.final_time - tb).abs() < 1e-8, "{}", b.final_time);
    for (got, want) in a.final_state.iter().zip([8.0, 3.0, FRAC_PI_2]) {
        assert!((got - want).abs() < 1e-8, "{:?}", a.final_state);
    }
    for (got, want) in b.final_state.iter().zip([8.0, 0.0, 0.0]) {
        assert!((got - want).abs() < 1e-8, "{:?}", b.final_state);
    }
    assert!((e.performance.duration - (ta + tb)).abs() < 1e-7);
    assert_eq!(e.performance.length, 7);
    assert!((e.performance.theta - (ta + tb + 7.0)).abs() < 1e-7);
}

/// examples/machines/convoy.json: the lead at x = t; mid follows with
/// x' = 2 (lead.x - x - 2) from -2: x = t - 2 - (1 - e^(-2t))/2; tail
/// follows mid from -4: x = t - 5 + (t + 1) e^(-2t) (solved by hand). At t = 10.
#[test]
fn the_convoy_keeps_its_distance_as_solved_by_hand() {
    let e = load("convoy.json");
    assert_eq!(e.outcome, Some(Outcome::Completed), "{:?}", e.message);
    let t: f64 = 10.0;
    let mid = t - 2.0 - (1.0 - (-2.0 * t).exp()) / 2.0;
    let tail = t - 5.0 + (t + 1.0) * (-2.0 * t).exp();
    assert!((machine(&e, "lead").final_state[0] - t).abs() < 1e-9);
    assert!((machine(&e, "mid").final_state[0] - mid).abs() < 1e-9);
    assert!((machine(&e, "tail").final_state[0] - tail).abs() < 1e-9);
}

fn two(a_xi: &str) -> Value {
    json!({"name": "v", "machines": [
        unicycle("a", [0.0, 0.0, 0.0], 0.0,
            json!([{"name": "go", "u": [1, 0], "xi": a_xi, "t": 1}]),
            json!([{"name": "p", "behaviors": [{"atom": "go"}]}])),
        unicycle("b", [0.0, 5.0, 0.0], 0.0,
            json!([{"name": "go", "u": [1, 0], "xi": "true", "t": 1}]),
            json!([{"name": "p", "behaviors": [{"atom": "go"}]}]))]})
}

#[test]
fn references_to_machines_are_checked_at_their_field() {
    let path = "machines[0].alphabet.atoms[0].xi";
    let e = errors(two("c.x < 1"));
    assert!(
        e.iter()
            .any(|(p, m)| p == path && m.contains("unknown machine `c`")),
        "{e:?}"
    );
    let e = errors(two("a.x < 1"));
    assert!(
        e.iter()
            .any(|(p, m)| p == path && m.contains("names itself")),
        "{e:?}"
    );
    let e = errors(two("b.speed < 1"));
    assert!(
        e.iter()
            .any(|(p, m)| p == path && m.contains("has no `speed`")),
        "{e:?}"
    );
    // What a machine shows is accepted.
    for ok in ["b.x < 1", "b.theta < 1", "b.pp < 1", "b.done < 1"] {
        let m = document::prepare(&doc(two(ok)), &Resolved::default());
        assert!(m.is_ok(), "{ok}: {:?}", m.err());
    }
}

#[test]
fn names_counts_and_mixing_are_checked() {
    let mut v = two("true");
    v["machines"][1]["name"] = json!("a");
    let e = errors(v);
    assert!(
        e.iter()
            .any(|(p, m)| p == "machines[1].name" && m.contains("twice")),
        "{e:?}"
    );
    let mut v = two("true");
    v["robot"] = json!({"model": "unicycle"});
    v["plan"] = json!([]);
    let e = errors(v);
    assert!(e.iter().any(|(p, _)| p == "robot"), "{e:?}");
    assert!(e.iter().any(|(p, _)| p == "plan"), "{e:?}");
    let mut v = two("true");
    v["machines"] = json!([]);
    assert!(errors(v).iter().any(|(p, _)| p == "machines"));
    let mut v = two("true");
    let one = v["machines"][0].clone();
    v["machines"] = Value::Array(
        (0..65)
            .map(|k| {
                let mut m = one.clone();
                m["name"] = json!(format!("m{k}"));
                m
            })
            .collect(),
    );
    assert!(errors(v)
        .iter()
        .any(|(p, m)| p == "machines" && m.contains("1 to 64")));
    // A machine's own error names its path.
    let mut v = two("true");
    v["machines"][1]["start"] = json!([0, 0]);
    let e = errors(v);
    assert!(e.iter().any(|(p, _)| p == "machines[1].start"), "{e:?}");
    // Without machines, robot and start are required (already by the document's shape).
    let e = serde_json::from_value::<MissionDoc>(json!({"name": "x", "start": [0]})).unwrap_err();
    assert!(e.to_string().contains("missing field `robot`"), "{e}");
    let e = document::prepare(
        &MissionDoc {
            machines: None,
            ..doc(two("true"))
        },
        &Resolved::default(),
    )
    .unwrap_err();
    assert!(e.0.iter().any(|v| v.path == "robot"), "{e:?}");
}

/// A dummy atom (u = 0) beside another with the same ξ is no scaled copy
/// of it (Def. 6.2.2 exempts it, §6.3).
#[test]
fn dummy_atoms_are_exempt_from_the_scaled_copy_check() {
    let v = json!({"name": "d", "machines": [
        unicycle("a", [0.0, 0.0, 0.0], 0.0,
            json!([{"name": "wait", "u": [0, 0], "xi": "true", "t": 1},
                   {"name": "go", "u": [1, 0], "xi": "true", "t": 1}]),
            json!([{"name": "p", "behaviors": [{"atom": "go"}]}]))]});
    assert!(document::prepare(&doc(v), &Resolved::default()).is_ok());
}

/// The bank rule per machine (docs/bank.md): in the door example b's wait
/// reads `a.pp`, so `hold` and its partial plan `queue` are refused
/// `coupled`; a's `go` and b's `line_up` read nothing of the other and are
/// promoted, named after their machine, and replay alone on their machine's
/// robot to the end state they reached beside the other.
#[test]
fn the_bank_refuses_coupled_nodes_and_promotes_the_others_as_if_alone() {
    use mdle_engine::bank;
    use mdle_wire::doc::DecisionReason;
    let path = format!(
        "{}/../../examples/machines/door.json",
        env!("CARGO_MANIFEST_DIR")
    );
    let d: MissionDoc = serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap();
    let m = document::prepare(&d, &Resolved::default()).unwrap();
    let e = mission::simulate(&m, RunOptions::default());
    let decisions = bank::decide(&m, &e).unwrap();
    let reason = |n: &str| {
        decisions
            .iter()
            .find(|d| d.name == n)
            .unwrap_or_else(|| panic!("no decision on {n}"))
            .reason
    };
    assert_eq!(reason("b.hold"), DecisionReason::Coupled);
    assert_eq!(reason("b.queue"), DecisionReason::Coupled);
    assert_eq!(reason("a.go"), DecisionReason::Promoted);
    assert_eq!(reason("b.line_up"), DecisionReason::Promoted);
    for name in ["a.go", "b.line_up"] {
        let c = decisions
            .iter()
            .find(|d| d.name == name)
            .and_then(|d| d.candidate.as_ref())
            .unwrap();
        let replay = bank::replay_machine_document(
            &d,
            name,
            &c.core.body,
            c.core.start_state.clone(),
            c.core.start_time,
        );
        let rm = document::prepare(&replay, &Resolved::default()).expect("a valid replay");
        assert!(rm.machines.is_empty(), "a replay runs one machine");
        let re = mission::simulate(&rm, RunOptions::default());
        for (got, want) in re.final_state.iter().zip(&c.core.end_state) {
            assert!(
                (got - want).abs() < 1e-6,
                "{name}: {:?} vs {:?}",
                re.final_state,
                c.core.end_state
            );
        }
    }
}

/// The paper's notation for several machines (docs/notation.md): each
/// example prints and parses back to the same document, and its `.mdle`
/// twin parses to it.
#[test]
fn the_examples_round_trip_through_the_notation() {
    use mdle_wire::notation::{mission as print, parse_mission};
    for name in ["door", "convoy", "crossing"] {
        let dir = format!("{}/../../examples/machines", env!("CARGO_MANIFEST_DIR"));
        let json: MissionDoc =
            serde_json::from_str(&std::fs::read_to_string(format!("{dir}/{name}.json")).unwrap())
                .unwrap();
        assert!(json.machines.is_some());
        let text = print(&json);
        assert_eq!(parse_mission(&text).unwrap(), json, "{name}:\n{text}");
        let twin = std::fs::read_to_string(format!("{dir}/{name}.mdle")).unwrap();
        assert_eq!(parse_mission(&twin).unwrap(), json, "{name}.mdle");
    }
    // A machine without its robot is an error of the notation.
    let bad = "mission m\n\nmachine a\n\nstart (0, 0)\n";
    assert!(parse_mission(bad).is_err());
}

/// A waypoint machine (Example 6.2.3) beside a written one: its leg from
/// (0, 0, 0) to (4, 0, 0) is one move of 4 s at speed 1 (no turn), its
/// partial plan `a.pp` = 0 ends at t = 4, when b's wait on `a.pp < 1` ends.
#[test]
fn a_waypoint_machine_runs_beside_a_written_one() {
    let a = json!({"name": "a", "robot": {"model": "unicycle"}, "start": [0, 0, 0],
        "alphabet": {"name": "steer", "model": "unicycle", "atoms": [
            {"name": "move", "u": [1, 0], "xi": "true", "t": 1},
            {"name": "turn", "u": [0, 1], "xi": "true", "t": 1}]},
        "planner": {"kind": "waypoints", "speed": 1, "waypoints": [[4, 0, 0], [4, 3, std::f64::consts::FRAC_PI_2]]}});
    let b = unicycle(
        "b",
        [0.0, 5.0, 0.0],
        0.0,
        json!([{"name": "wait", "u": [0, 0], "xi": "a.pp < 1", "t": 1}]),
        json!([{"name": "q", "behaviors": [{"atom": "wait", "beta": 100}]}]),
    );
    let e = run(json!({"name": "wp", "machines": [a, b], "max_time": 50}));
    assert_eq!(e.outcome, Some(Outcome::Completed), "{:?}", e.message);
    let wait = event(machine(&e, "b"), NodeKind::Atom, "wait");
    assert!((wait.end - 4.0).abs() < TOL, "{}", wait.end);
    let fa = &machine(&e, "a").final_state;
    assert!(
        (fa[0] - 4.0).abs() < 1e-9 && (fa[1] - 3.0).abs() < 1e-9,
        "{fa:?}"
    );
}

/// A chatter in one machine (two atoms on complementary ξ of a continuous
/// range: each lasts as long as the bisection) ends the whole mission `zeno`,
/// the message naming the machine; the other machine's nodes end `parent`.
#[test]
fn a_chattering_machine_ends_the_mission_zeno() {
    let mut a = unicycle(
        "a",
        [0.0, 0.0, 0.0],
        0.0,
        json!([{"name": "fwd", "u": [1, 0], "xi": "range > 10", "t": 1},
               {"name": "back", "u": [-1, 0], "xi": "range <= 10", "t": 1}]),
        json!([{"name": "p", "repeat": true, "t": 100, "behaviors": [
            {"name": "b", "repeat": true, "t": 100, "atoms": [{"atom": "fwd", "beta": 100}, {"atom": "back", "beta": 100}]}]}]),
    );
    a["robot"]["sensors"] = json!([{"name": "range", "type": "range", "max_range": 50}]);
    let b = unicycle(
        "b",
        [0.0, 5.0, 0.0],
        0.0,
        json!([{"name": "stay", "u": [0, 0], "xi": "true", "t": 1}]),
        json!([{"name": "q", "behaviors": [{"atom": "stay", "beta": 100}]}]),
    );
    let world =
        json!({"name": "w", "obstacles": [{"type": "segment", "from": [15, -3], "to": [15, 3]}]});
    let t0 = std::time::Instant::now();
    let e = run(json!({"name": "zeno", "world": world, "machines": [a, b], "max_time": 100}));
    assert!(t0.elapsed().as_secs_f64() < 10.0, "bounded");
    assert_eq!(e.outcome, Some(Outcome::Zeno), "{:?}", e.message);
    assert!(e
        .message
        .clone()
        .unwrap_or_default()
        .contains("machine `a`"));
    assert!(
        e.final_time < 6.0,
        "caught at the chatter (x = 5 at t = 5): {}",
        e.final_time
    );
    assert_eq!(
        event(machine(&e, "b"), NodeKind::Atom, "stay").reason,
        Reason::Parent
    );
}

/// Each machine's CIV schedule addresses its own behaviors: b's `hold`
/// (a dummy atom waiting for ever) is inhibited at t = 3, level 1.
#[test]
fn a_machines_civ_schedule_inhibits_its_behavior() {
    let a = unicycle(
        "a",
        [0.0, 0.0, 0.0],
        0.0,
        json!([{"name": "go", "u": [1, 0], "xi": "true", "t": 1}]),
        json!([{"name": "p", "behaviors": [{"name": "hold", "atoms": [{"atom": "go", "beta": 10}]}]}]),
    );
    let mut b = unicycle(
        "b",
        [0.0, 5.0, 0.0],
        0.0,
        json!([{"name": "wait", "u": [0, 0], "xi": "a.done < 1", "t": 1}]),
        json!([{"name": "q", "behaviors": [{"name": "hold", "atoms": [{"atom": "wait", "beta": 100}]}]}]),
    );
    b["civ"] = json!([{"at": 3, "behavior": "hold", "value": false}]);
    let e = run(json!({"name": "civ", "machines": [a, b], "max_time": 50}));
    let hb = event(machine(&e, "b"), NodeKind::Behavior, "hold");
    assert_eq!((hb.reason, hb.level), (Reason::Inhibited, Some(1)));
    assert!((hb.end - 3.0).abs() < 1e-12);
    // a's behavior of the same name is not inhibited: it runs its 10 s.
    let ha = event(machine(&e, "a"), NodeKind::Behavior, "hold");
    assert_eq!(ha.reason, Reason::Completed);
    assert!((ha.end - 10.0).abs() < 1e-9);
}

/// The step cap holds for the whole mission: three machines of 1e7 steps
/// each (100 000 s at dt = 0.01) need 3e7 machine-steps, over the cap of
/// 2e7 that one of them alone is within: a 422 on `dt`.
#[test]
fn the_step_cap_counts_every_machine() {
    let one = |name: &str| {
        unicycle(
            name,
            [0.0, 0.0, 0.0],
            0.0,
            json!([{"name": "spin", "u": [0, 1], "xi": "true", "t": 1}]),
            json!([{"name": "p", "repeat": true, "t": 100000, "behaviors": [{"atom": "spin"}]}]),
        )
    };
    let v = |n: usize| {
        let ms: Vec<Value> = (0..n).map(|k| one(&format!("m{k}"))).collect();
        json!({"name": "cap", "machines": ms, "dt": 0.01, "max_time": 100000})
    };
    assert!(document::prepare(&doc(v(1)), &Resolved::default()).is_ok());
    let e = errors(v(3));
    assert!(
        e.iter()
            .any(|(p, m)| p == "dt" && m.contains("machine-steps")),
        "{e:?}"
    );
}

/// Names and descriptions are not read as expressions: a description
/// "e.g" names no machine `e`.
#[test]
fn descriptions_are_not_references() {
    let mut v = two("true");
    v["machines"][0]["description"] = json!("e.g");
    v["machines"][0]["alphabet"]["description"] = json!("b.x");
    assert!(document::prepare(&doc(v), &Resolved::default()).is_ok());
}

/// A sampled range sensor (10 Hz) on another machine's disk: the reading
/// 9 - x is held between samples k / 10, so ξ `range > 3.05` first fails at
/// the sample where 9 - t <= 3.05, t = 6.0 (at t = 5.9 it reads 3.1).
#[test]
fn a_sampled_sensor_sees_another_disk_at_its_sample_instants() {
    let mut a = unicycle(
        "a",
        [0.0, 0.0, 0.0],
        0.0,
        json!([{"name": "go", "u": [1, 0], "xi": "range > 3.05", "t": 1}]),
        json!([{"name": "p", "behaviors": [{"atom": "go", "beta": 20}]}]),
    );
    a["robot"]["sensors"] =
        json!([{"name": "range", "type": "range", "max_range": 50, "rate": 10}]);
    let b = unicycle(
        "b",
        [10.0, 0.0, 0.0],
        1.0,
        json!([{"name": "stay", "u": [0, 0], "xi": "true", "t": 1}]),
        json!([{"name": "q", "behaviors": [{"atom": "stay", "beta": 8}]}]),
    );
    let e = run(json!({"name": "sampled", "machines": [a, b], "max_time": 50}));
    let go = event(machine(&e, "a"), NodeKind::Atom, "go");
    assert_eq!(go.reason, Reason::Interrupt);
    assert!((go.end - 6.0).abs() < TOL, "ended at {}", go.end);
}
