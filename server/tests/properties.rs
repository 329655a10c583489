//! Invariants of the executor (docs/semantics.md) as property tests, and an independent
//! check of the integrator against closed forms.

mod common;

use common::{execute as run, mission};
use mdle_server::engine::document;
use mdle_server::engine::ksm::{Caps, Control, NoObserver};
use mdle_server::engine::mission::{self, RunOptions};
use mdle_wire::doc::{Execution, MissionDoc, NodeKind, Outcome, Reason};
use proptest::prelude::*;
use serde_json::json;

fn unicycle(
    atoms: serde_json::Value,
    plan: serde_json::Value,
    world: serde_json::Value,
    dt: f64,
) -> MissionDoc {
    mission(json!({
        "name": "prop",
        "world": world,
        "robot": {"model": "unicycle", "radius": 0, "sensors": [{"name": "range", "type": "range", "max_range": 50}]},
        "start": [0, 0, 0],
        "alphabet": {"name": "a", "model": "unicycle", "atoms": atoms},
        "plan": plan,
        "dt": dt,
        "max_time": 500
    }))
}

/// Closed form of the unicycle under constant (v, ω): an arc.
fn arc(v: f64, w: f64, th0: f64, t: f64) -> (f64, f64, f64) {
    if w.abs() < 1e-12 {
        return (v * t * th0.cos(), v * t * th0.sin(), th0);
    }
    let th = th0 + w * t;
    (
        v / w * (th.sin() - th0.sin()),
        -v / w * (th.cos() - th0.cos()),
        th,
    )
}

#[test]
fn rk4_matches_the_arc_in_closed_form() {
    let (v, w, t) = (2.0, 0.7, 13.3);
    let doc = unicycle(
        json!([{"name": "go", "u": [1, 1], "t": 1}]),
        json!([{"name": "p", "behaviors": [{"atom": "go", "alpha": [v, w], "beta": t}]}]),
        json!({"name": "empty", "obstacles": []}),
        0.01,
    );
    let ex = run(&doc);
    let (x, y, th) = arc(v, w, 0.0, t);
    let f = &ex.final_state;
    // RK4's global error at dt = 0.01 on this arc is ~1e-9.
    assert!(
        (f[0] - x).abs() < 1e-7 && (f[1] - y).abs() < 1e-7 && (f[2] - th).abs() < 1e-12,
        "{f:?} vs {x} {y} {th}"
    );
    assert_eq!(ex.final_time, t);
}

/// A custom model with drift, `x' = -x + u`, `y' = u`: with u = 0 the state
/// decays as e^{-t}; compare to the closed form, and check RK4's fourth order
/// (halving dt divides the error by about 16).
#[test]
fn custom_model_with_drift_and_fourth_order() {
    let err = |dt: f64| {
        let doc = mission(json!({
            "name": "decay",
            "robot": {"model": {"state": ["x", "y"], "inputs": ["u"], "f": ["-x", "0"], "g": [["1", "1"]]}},
            "start": [1, 0],
            "alphabet": {"name": "a", "model": {"state": ["x", "y"], "inputs": ["u"], "f": ["-x", "0"], "g": [["1", "1"]]},
                         "atoms": [{"name": "rest", "u": [0], "t": 1}]},
            "plan": [{"name": "p", "behaviors": [{"atom": "rest", "beta": 5}]}],
            "dt": dt
        }));
        let ex = run(&doc);
        (ex.final_state[0] - (-5.0f64).exp()).abs()
    };
    let (e1, e2) = (err(0.2), err(0.1));
    assert!(e1 < 1e-4, "{e1}");
    let ratio = e1 / e2;
    assert!(
        (12.0..20.0).contains(&ratio),
        "order ratio {ratio} ({e1} / {e2})"
    );
}

/// Closed loop: steering to a point, against a much finer step (an
/// independent reference) — the same path to 1e-9.
#[test]
fn closed_loop_against_a_tighter_step() {
    let end = |dt: f64| {
        let doc = unicycle(
            json!([{"name": "home", "u": ["1", "2*wrap(atan2(20 - y, 30 - x) - theta)"], "t": 1}]),
            json!([{"name": "p", "behaviors": [{"atom": "home", "beta": 12}]}]),
            json!({"name": "empty", "obstacles": []}),
            dt,
        );
        run(&doc).final_state
    };
    let (a, b) = (end(0.01), end(0.0005));
    for k in 0..3 {
        assert!((a[k] - b[k]).abs() < 1e-8, "{a:?} vs {b:?}");
    }
}

fn check_tiling(ex: &Execution) {
    let atoms: Vec<_> = ex
        .events
        .iter()
        .filter(|e| e.kind == NodeKind::Atom)
        .collect();
    let mut t = atoms.first().map_or(0.0, |a| a.start);
    let mut sum = 0.0;
    for a in &atoms {
        assert!(a.end >= a.start, "{a:?}");
        assert_eq!(a.start, t, "gap or overlap before {a:?}");
        t = a.end;
        sum += a.end - a.start;
    }
    let behaviors: f64 = ex
        .events
        .iter()
        .filter(|e| e.kind == NodeKind::Behavior)
        .map(|e| e.end - e.start)
        .sum();
    assert!(
        (sum - ex.performance.duration).abs() < 1e-9,
        "{sum} vs {}",
        ex.performance.duration
    );
    assert!((behaviors - ex.performance.duration).abs() < 1e-9);
    assert!(
        (ex.performance.theta
            - ex.performance.duration
            - ex.performance.tau * ex.performance.length as f64)
            .abs()
            < 1e-9
    );
}

fn atom_strategy() -> impl Strategy<Value = (f64, f64, f64, u8, f64)> {
    // (v, ω, β, condition kind, threshold)
    (
        -3.0..3.0f64,
        -1.0..1.0f64,
        0.1..8.0f64,
        0u8..4,
        1.0..40.0f64,
    )
}

fn xi_of(i: usize, kind: u8, c: f64) -> String {
    // Distinct conditions keep the random alphabet independent (Def. 6.2.2).
    match kind {
        0 => format!("x > -1e9 - {i}"),
        1 => format!("range > {}", c / 4.0),
        2 => format!("time < {c}"),
        _ => format!("hypot(x, y) < {c}"),
    }
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 48, .. ProptestConfig::default() })]

    /// Events tile the mission's time without gaps or overlaps; durations are
    /// ≥ 0 and sum to T; Θ = T + τ|Γ|.
    #[test]
    fn events_tile_time(atoms in prop::collection::vec(atom_strategy(), 1..5), repeat in any::<bool>(), tp in 5.0..60.0f64) {
        let defs: Vec<_> = atoms.iter().enumerate().map(|(i, (_, _, _, k, c))| json!({"name": format!("a{i}"), "u": [1, 1], "xi": xi_of(i, *k, *c + i as f64 * 1e-3), "t": 1})).collect();
        let word: Vec<_> = atoms.iter().enumerate().map(|(i, (v, w, b, _, _))| json!({"atom": format!("a{i}"), "alpha": [v, w], "beta": b})).collect();
        let plan = json!([{"name": "p", "repeat": repeat, "t": tp, "behaviors": [{"name": "b", "atoms": word, "repeat": repeat, "t": tp}]}]);
        let world = json!({"name": "box", "obstacles": [{"type": "segment", "from": [30, -100], "to": [30, 100]}, {"type": "circle", "center": [-20, 5], "radius": 4}]});
        let ex = run(&unicycle(json!(defs), plan, world, 0.01));
        prop_assert!(ex.outcome.is_some());
        check_tiling(&ex);
    }

    /// Example 6.2.3's remark: an open-loop behavior scaled by (kα, β/k)
    /// reaches the same end state.
    #[test]
    fn open_loop_scaling_is_invariant(word in prop::collection::vec((-2.0..2.0f64, -1.0..1.0f64, 0.1..5.0f64), 1..4), k in 0.25..4.0f64) {
        let defs = json!([{"name": "go", "u": [1, 1], "t": 1}]);
        let end = |k: f64| {
            let w: Vec<_> = word.iter().map(|(v, om, b)| json!({"atom": "go", "alpha": [k * v, k * om], "beta": b / k})).collect();
            let plan = json!([{"name": "p", "behaviors": [{"name": "b", "atoms": w}]}]);
            run(&unicycle(defs.clone(), plan, json!({"name": "empty", "obstacles": []}), 0.01)).final_state
        };
        let (a, b) = (end(1.0), end(k));
        for i in 0..3 {
            prop_assert!((a[i] - b[i]).abs() < 1e-6, "{:?} vs {:?}", a, b);
        }
    }

    /// A located interrupt instant is within 1e-9 s of where the condition
    /// flips: moving along x at speed v with ξ = `x < c` flips at c / v.
    #[test]
    fn interrupt_instants_are_located(v in 0.3..20.0f64, c in 0.5..50.0f64, dt in prop::sample::select(vec![0.01, 0.05, 0.1])) {
        let defs = json!([{"name": "go", "u": [1, 0], "xi": format!("x < {c}"), "t": 1}]);
        let plan = json!([{"name": "p", "behaviors": [{"atom": "go", "alpha": [v, 0], "beta": 1000}]}]);
        let ex = run(&unicycle(defs, plan, json!({"name": "empty", "obstacles": []}), dt));
        let a = ex.events.iter().find(|e| e.kind == NodeKind::Atom).unwrap();
        prop_assert_eq!(a.reason, Reason::Interrupt);
        let flip = c / v;
        prop_assert!(a.end >= flip - 1e-12 && a.end - flip <= 1e-9 + 1e-12, "end {} flip {}", a.end, flip);
        prop_assert!(ex.final_state[0] >= c);
    }

    /// Interrupts on a curved path: ξ = `y < c` on an arc, against the arc's closed form.
    #[test]
    fn interrupt_on_an_arc(c in 0.2..1.8f64) {
        let (v, w) = (1.0, 0.5); // radius 2 circle: y(t) = 2 (1 - cos(t/2))
        let defs = json!([{"name": "go", "u": [1, 1], "xi": format!("y < {c}"), "t": 1}]);
        let plan = json!([{"name": "p", "behaviors": [{"atom": "go", "alpha": [v, w], "beta": 100}]}]);
        let ex = run(&unicycle(defs, plan, json!({"name": "empty", "obstacles": []}), 0.01));
        let a = ex.events.iter().find(|e| e.kind == NodeKind::Atom).unwrap();
        let flip = 2.0 * (1.0 - c / 2.0).acos();
        prop_assert!((a.end - flip).abs() < 1e-8, "end {} flip {}", a.end, flip);
    }

    /// A collision ends the mission at the first contact, never inside the wall.
    #[test]
    fn collision_at_first_contact(v in 0.5..60.0f64, r in 0.0..2.0f64) {
        let doc = mission(json!({
            "name": "crash", "world": {"name": "w", "obstacles": [{"type": "segment", "from": [10, -5], "to": [10, 5]}]},
            "robot": {"model": "unicycle", "radius": r}, "start": [0, 0, 0],
            "alphabet": {"name": "a", "model": "unicycle", "atoms": [{"name": "go", "u": [1, 0], "t": 1}]},
            "plan": [{"name": "p", "behaviors": [{"atom": "go", "alpha": [v, 0], "beta": 100}]}]
        }));
        let ex = run(&doc);
        prop_assert_eq!(ex.outcome, Some(Outcome::Collision));
        let contact = (10.0 - r) / v;
        prop_assert!((ex.final_time - contact).abs() < 2e-9, "{} vs {}", ex.final_time, contact);
        prop_assert!(ex.final_state[0] <= 10.0 - r + 1e-6);
    }
}

#[test]
fn zeno_chattering_is_caught() {
    // A sliding surface at x = 0: each atom pushes across it, so each runs for
    // about the location tolerance and the switches accumulate without bound.
    let doc = mission(json!({
        "name": "zeno", "robot": {"model": "point2d"}, "start": [0, 0],
        "alphabet": {"name": "a", "model": "point2d", "atoms": [
            {"name": "right", "u": [1, 0], "xi": "x <= 0", "t": 1},
            {"name": "left", "u": [-1, 1], "xi": "x >= 0", "t": 1}]},
        "plan": [{"name": "p", "behaviors": [{"name": "b", "repeat": true, "t": 10, "atoms": [{"atom": "right"}, {"atom": "left"}]}]}]
    }));
    let ex = run(&doc);
    assert_eq!(
        ex.outcome,
        Some(Outcome::Zeno),
        "{:?} at {}",
        ex.message,
        ex.final_time
    );
    assert!(ex.final_time < 1e-4);
}

#[test]
fn an_all_skipped_repeat_stalls() {
    // Both atoms are skipped at once: the pass takes zero time.
    let doc = mission(json!({
        "name": "zeno", "robot": {"model": "point2d"}, "start": [0, 0],
        "alphabet": {"name": "a", "model": "point2d", "atoms": [
            {"name": "a1", "u": [0, 0], "xi": "x > 1", "t": 1},
            {"name": "a2", "u": [0, 1], "xi": "x > 2", "t": 1}]},
        "plan": [{"name": "p", "repeat": true, "t": 10, "behaviors": [{"name": "b", "repeat": true, "t": 10, "atoms": [{"atom": "a1"}, {"atom": "a2"}]}]}]
    }));
    let ex = run(&doc);
    // Every atom is skipped: the repeating behavior stalls (a level-1 event),
    // then the repeating partial plan stalls (level 2); no endless loop.
    let b = ex
        .events
        .iter()
        .find(|e| e.kind == NodeKind::Behavior)
        .unwrap();
    assert_eq!((b.reason, b.level), (Reason::Stalled, Some(1)));
    let p = ex
        .events
        .iter()
        .find(|e| e.kind == NodeKind::PartialPlan)
        .unwrap();
    assert_eq!((p.reason, p.level), (Reason::Stalled, Some(2)));
}

#[test]
fn civ_inhibits_a_behavior_at_the_scheduled_instant() {
    let doc = mission(json!({
        "name": "civ", "robot": {"model": "point2d"}, "start": [0, 0],
        "alphabet": {"name": "a", "model": "point2d", "atoms": [{"name": "go", "u": [1, 0], "t": 1}]},
        "plan": [{"name": "p", "behaviors": [
            {"name": "b1", "atoms": [{"atom": "go", "beta": 100}]},
            {"name": "b2", "atoms": [{"atom": "go", "beta": 5}]}]}],
        "civ": [{"at": 12.345, "behavior": "b1", "value": false}]
    }));
    let ex = run(&doc);
    let b1 = ex
        .events
        .iter()
        .find(|e| e.kind == NodeKind::Behavior && e.name == "b1")
        .unwrap();
    assert_eq!((b1.reason, b1.level), (Reason::Inhibited, Some(1)));
    assert_eq!(b1.end, 12.345);
    assert!((ex.final_state[0] - 17.345).abs() < 1e-9);
}

#[test]
fn live_cancel_ends_with_cancelled() {
    let doc = unicycle(
        json!([{"name": "go", "u": [1, 0], "t": 1}]),
        json!([{"name": "p", "behaviors": [{"atom": "go", "beta": 400}]}]),
        json!({"name": "empty", "obstacles": []}),
        0.01,
    );
    let m = document::prepare(&doc, &Default::default()).unwrap();
    let control = Control::new();
    control.cancel();
    let ex = mission::simulate(&m, RunOptions::new(&control, &mut NoObserver));
    assert_eq!(ex.outcome, Some(Outcome::Cancelled));
    assert!(ex.final_time < 1.0);
}

#[test]
fn step_cap_and_max_time_bound_every_run() {
    let doc = unicycle(
        json!([{"name": "go", "u": [1, 0], "t": 1}]),
        json!([{"name": "p", "repeat": true, "t": 1e5, "behaviors": [{"atom": "go", "beta": 1}]}]),
        json!({"name": "empty", "obstacles": []}),
        0.01,
    );
    let ex = run(&doc);
    assert_eq!(ex.outcome, Some(Outcome::MaxTime));
    assert_eq!(ex.final_time, 500.0);
    let m = document::prepare(&doc, &Default::default()).unwrap();
    let caps = Caps {
        max_steps: 1000,
        ..Default::default()
    };
    let ex = mission::simulate(&m, RunOptions::default().with_caps(caps));
    assert_eq!(ex.outcome, Some(Outcome::Error));
    assert!(ex.message.unwrap().contains("integration steps"));
}
