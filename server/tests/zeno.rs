//! The Zeno guard (docs/semantics.md, "Chattering"): more than ZENO_ATOMS
//! atoms ended by interrupts within one step `dt` ends the mission `zeno`,
//! whatever the location tolerance; legitimate fast switching runs to its end.

mod common;

use common::{execute, load, mission};
use mdle_server::engine::ksm::ZENO_ATOMS;
use mdle_wire::doc::{Execution, MissionDoc, Outcome};
use serde_json::json;

/// Γ2 of Example 6.2.2 with its range sensor sampled at `rate` (continuous
/// when `None`).
fn gamma2_at(rate: Option<f64>) -> MissionDoc {
    let mut v = serde_json::to_value(load("wander-gamma2.json")).expect("serializable");
    let sensor = &mut v["robot"]["sensors"][0];
    match rate {
        Some(r) => sensor["rate"] = json!(r),
        None => {
            sensor.as_object_mut().expect("a sensor").remove("rate");
        }
    }
    mission(v)
}

/// Γ2 of Example 6.2.2 with its range sensor continuous (no `rate`).
fn continuous_gamma2() -> MissionDoc {
    gamma2_at(None)
}

/// A chatter ends `zeno` early, with a small result and a message naming the
/// chattering atoms, the mission time and the pose where it began.
fn assert_caught(ex: &Execution, atoms: &[&str]) {
    assert_eq!(ex.outcome, Some(Outcome::Zeno), "{:?}", ex.message);
    let msg = ex.message.clone().unwrap_or_default();
    for a in atoms {
        assert!(msg.contains(a), "the message names `{a}`: {msg}");
    }
    assert!(
        msg.contains("t = ") && msg.contains("(x, y, θ) = ("),
        "{msg}"
    );
    // Caught within a few windows of its start: the result stays small.
    assert!(
        ex.events.len() < 20 * ZENO_ATOMS,
        "{} events kept",
        ex.events.len()
    );
    assert!(ex.trajectory.len() < 20 * ZENO_ATOMS);
}

/// The time in the message: where the chatter began.
fn since(ex: &Execution) -> f64 {
    let msg = ex.message.as_deref().unwrap_or_default();
    let at = msg.find("t = ").expect("a time") + 4;
    msg[at..]
        .split_whitespace()
        .next()
        .and_then(|t| t.parse().ok())
        .expect("a number")
}

#[test]
fn the_continuous_gamma2_ends_zeno_at_the_wall() {
    let ex = execute(&continuous_gamma2());
    assert_caught(&ex, &["forward", "turn_while_blocked"]);
    // It begins where the robot first meets range = 10 in front of the wall at
    // x = 200, moving at 50 units/s from x = 0: t = 190 / 50 = 3.8 s.
    let t = since(&ex);
    assert!((t - 3.8).abs() < 1e-6, "began at {t}");
    assert!(
        (ex.final_state[0] - 190.0).abs() < 1e-3,
        "{:?}",
        ex.final_state
    );
    assert!(
        ex.final_time - t <= 0.01 + 1e-12,
        "within one dt of its start"
    );
}

/// A unicycle with a continuous range sensor and complementary interrupts
/// `range > 10` / `range <= 10` (forward, then turn left while blocked),
/// heading `theta` toward a wall at x = 50.
fn wall(theta: f64) -> MissionDoc {
    mission(json!({
        "name": "wall",
        "world": {"name": "wall", "obstacles": [{"type": "segment", "from": [50, -500], "to": [50, 500]}]},
        "robot": {"model": "unicycle", "sensors": [{"name": "range", "type": "range", "max_range": 100}]},
        "start": [0, 0, theta],
        "alphabet": {"name": "a", "model": "unicycle", "atoms": [
            {"name": "go", "u": [1, 0], "xi": "range > 10", "t": 1},
            {"name": "avoid", "u": [0, 1], "xi": "range <= 10", "t": 1}]},
        "plan": [{"name": "p", "repeat": true, "t": 500, "behaviors": [{"name": "wander", "repeat": true, "t": 500,
            "atoms": [{"atom": "go", "alpha": [5, 0], "beta": 100}, {"atom": "avoid", "alpha": [0, 0.5], "beta": 100}]}]}],
        "dt": 0.01,
        "max_time": 500
    }))
}

#[test]
fn a_wall_approached_head_on_with_a_continuous_sensor_is_zeno() {
    let ex = execute(&wall(0.0));
    assert_caught(&ex, &["go", "avoid"]);
    // range = 10 at x = 40, reached at 5 units/s after 8 s.
    assert!((since(&ex) - 8.0).abs() < 1e-6, "{:?}", ex.message);
}

#[test]
fn a_wall_approached_at_an_angle_with_a_continuous_sensor_is_zeno() {
    let th = 0.6f64;
    let ex = execute(&wall(th));
    assert_caught(&ex, &["go", "avoid"]);
    // The ray along the heading reads 10 when (50 - x) / cos θ = 10.
    let x_hit = 50.0 - 10.0 * th.cos();
    let t_hit = x_hit / (5.0 * th.cos());
    assert!(
        (since(&ex) - t_hit).abs() < 1e-6,
        "{:?} vs {t_hit}",
        ex.message
    );
}

#[test]
fn a_point_chattering_on_a_circle_is_zeno() {
    // Outward while inside the unit circle, inward while outside: a sliding
    // mode on the circle, reached at r = 0.5 e^t = 1, t = ln 2.
    let doc = mission(json!({
        "name": "circle",
        "world": {"name": "empty"},
        "robot": {"model": "point2d"},
        "start": [0.5, 0],
        "alphabet": {"name": "a", "model": "point2d", "atoms": [
            {"name": "out", "u": ["x", "y"], "xi": "x^2 + y^2 < 1", "t": 1},
            {"name": "in", "u": ["-x", "-y"], "xi": "x^2 + y^2 >= 1", "t": 1}]},
        "plan": [{"name": "p", "behaviors": [{"name": "b", "repeat": true, "t": 50,
            "atoms": [{"atom": "out", "beta": 50}, {"atom": "in", "beta": 50}]}]}],
        "dt": 0.001,
        "max_time": 50
    }));
    let ex = execute(&doc);
    assert_caught(&ex, &["out", "in"]);
    assert!((since(&ex) - 2f64.ln()).abs() < 1e-6, "{:?}", ex.message);
    let r = ex.final_state[0].hypot(ex.final_state[1]);
    assert!((r - 1.0).abs() < 1e-6, "on the circle: r = {r}");
}

#[test]
fn the_sampled_gamma2_chatters_at_its_sample_rate_and_runs_to_the_end() {
    let ex = execute(&load("wander-gamma2.json"));
    assert_ne!(ex.outcome, Some(Outcome::Zeno), "{:?}", ex.message);
    assert!(
        ex.final_time >= 60.0 - 1e-9,
        "ran to T^p: {}",
        ex.final_time
    );
}

#[test]
fn a_sensor_sampled_at_100_hz_switches_fast_and_is_not_zeno() {
    let ex = execute(&gamma2_at(Some(100.0)));
    assert_ne!(ex.outcome, Some(Outcome::Zeno), "{:?}", ex.message);
    assert!(ex.final_time >= 60.0 - 1e-9, "{}", ex.final_time);
    // It did chatter along the wall, faster than at 10 Hz.
    let slow = execute(&load("wander-gamma2.json")).performance.switches;
    assert!(
        ex.performance.switches > slow,
        "{} at 100 Hz, {slow} at 10 Hz",
        ex.performance.switches
    );
}

#[test]
fn many_short_timed_atoms_per_step_are_progress_not_zeno() {
    // Atoms of 1e-4 s (a hundredth of dt) ended by their timers, ten thousand
    // a second: timers do not count toward the guard.
    let doc = mission(json!({
        "name": "short-atoms",
        "world": {"name": "empty"},
        "robot": {"model": "point2d"},
        "start": [0, 0],
        "alphabet": {"name": "a", "model": "point2d", "atoms": [
            {"name": "east", "u": [1, 0], "t": 1},
            {"name": "north", "u": [0, 1], "t": 1}]},
        "plan": [{"name": "p", "behaviors": [{"name": "b", "repeat": true, "t": 2,
            "atoms": [{"atom": "east", "beta": 1e-4}, {"atom": "north", "beta": 1e-4}]}]}],
        "dt": 0.01,
        "max_time": 10
    }));
    let ex = execute(&doc);
    assert_eq!(ex.outcome, Some(Outcome::Completed), "{:?}", ex.message);
    assert!(
        (ex.final_state[0] - 1.0).abs() < 1e-6,
        "{:?}",
        ex.final_state
    );
    assert!(
        (ex.final_state[1] - 1.0).abs() < 1e-6,
        "{:?}",
        ex.final_state
    );
}
