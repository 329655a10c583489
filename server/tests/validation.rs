//! Bad documents give typed validation errors naming the field, never a panic.

use mdle_server::engine::document::{self, ValidationErrors};
use mdle_wire::doc::MissionDoc;
use proptest::prelude::*;
use serde_json::{json, Value};

fn base() -> Value {
    json!({
        "name": "ok",
        "world": {"name": "w", "obstacles": [{"type": "segment", "from": [200, -400], "to": [200, 400]}]},
        "robot": {"model": "unicycle", "radius": 0, "sensors": [{"name": "range", "type": "range", "angle": 0, "max_range": 100}]},
        "start": [0, 0, 0],
        "alphabet": {"name": "wander", "model": "unicycle", "alpha_range": [-5, 5], "atoms": [
            {"name": "forward", "u": [1, 0], "xi": "range > 10", "t": 1},
            {"name": "turn", "u": [0, 1], "xi": "true", "t": 1}]},
        "plan": [{"name": "p", "repeat": true, "t": 600, "behaviors": [
            {"atom": "forward", "alpha": [5, 0], "beta": 100},
            {"name": "b", "atoms": [{"atom": "turn", "alpha": [0, -1], "beta": 90}]}]}],
        "dt": 0.01, "max_time": 1000
    })
}

fn check(v: Value) -> Result<(), ValidationErrors> {
    let doc: MissionDoc = document::parse(v)?;
    document::prepare(&doc, &Default::default()).map(|_| ())
}

/// An edit of the base document.
type Edit = Box<dyn Fn(&mut Value)>;

/// (what to change, expected path, a word of the expected message)
fn cases() -> Vec<(Edit, &'static str, &'static str)> {
    vec![
        (
            Box::new(|v| v["alphabet"]["atoms"][0]["xi"] = json!("range >")),
            "alphabet.atoms[0].xi",
            "position",
        ),
        (
            Box::new(|v| v["alphabet"]["atoms"][0]["xi"] = json!("rnage > 10")),
            "alphabet.atoms[0].xi",
            "unknown identifier",
        ),
        (
            Box::new(|v| v["alphabet"]["atoms"][0]["u"] = json!(["atan2(1)", 0])),
            "alphabet.atoms[0].u[0]",
            "argument",
        ),
        (
            Box::new(|v| v["alphabet"]["atoms"][0]["u"] = json!([1])),
            "alphabet.atoms[0].u",
            "one entry per model input",
        ),
        (
            Box::new(|v| v["alphabet"]["atoms"][0]["t"] = json!(0)),
            "alphabet.atoms[0].t",
            "must be in",
        ),
        (
            Box::new(|v| v["alphabet"]["atoms"][1]["name"] = json!("forward")),
            "alphabet.atoms[1].name",
            "defined twice",
        ),
        (
            Box::new(|v| {
                v["alphabet"]["atoms"][1] =
                    json!({"name": "fast", "u": [5, 0], "xi": "range>10", "t": 3})
            }),
            "alphabet.atoms[0]",
            "scaled copy",
        ),
        (
            Box::new(|v| {
                v["alphabet"]["atoms"][0] =
                    json!({"name": "steer", "u": ["x", 0], "xi": "true", "t": 1});
                v["alphabet"]["atoms"][1] =
                    json!({"name": "steer2", "u": ["-(x * 3)", 0], "xi": "true", "t": 1});
                v["plan"] = json!([{"name": "p", "behaviors": [{"atom": "steer"}]}]);
            }),
            "alphabet.atoms[0]",
            "scaled copy",
        ),
        (
            Box::new(|v| v["plan"][0]["behaviors"][0]["atom"] = json!("fly")),
            "plan[0].behaviors[0].atom",
            "unknown atom",
        ),
        (
            Box::new(|v| v["plan"][0]["behaviors"][0]["alpha"] = json!([6, 0])),
            "plan[0].behaviors[0].alpha[0]",
            "must be in",
        ),
        (
            Box::new(|v| v["plan"][0]["behaviors"][0]["alpha"] = json!([1])),
            "plan[0].behaviors[0].alpha",
            "one entry",
        ),
        (
            Box::new(|v| v["plan"][0]["behaviors"][0]["beta"] = json!(-1)),
            "plan[0].behaviors[0].beta",
            "must be in",
        ),
        (
            Box::new(|v| v["plan"][0]["behaviors"][0]["alpah"] = json!([1, 1])),
            "plan[0].behaviors[0].alpah",
            "unknown field",
        ),
        (
            Box::new(|v| v["plan"][0]["behaviors"][1]["atoms"][0]["alpah"] = json!([1, 1])),
            "plan[0].behaviors[1].atoms[0].alpah",
            "unknown field",
        ),
        (
            Box::new(|v| {
                v["plan"][0]
                    .as_object_mut()
                    .unwrap()
                    .remove("t")
                    .map(|_| ())
                    .unwrap_or(())
            }),
            "plan[0].t",
            "timer",
        ),
        (
            Box::new(|v| v["plan"][0]["behaviors"][1]["repeat"] = json!(true)),
            "plan[0].behaviors[1].t",
            "timer",
        ),
        (
            Box::new(|v| v["plan"][0]["behaviors"] = json!([])),
            "plan[0].behaviors",
            "at least one",
        ),
        (Box::new(|v| v["plan"] = json!([])), "plan", "at least one"),
        (Box::new(|v| v["dt"] = json!(-0.01)), "dt", "must be in"),
        (Box::new(|v| v["dt"] = json!(0)), "dt", "must be in"),
        (
            Box::new(|v| v["max_time"] = json!(1e300)),
            "max_time",
            "must be in",
        ),
        (Box::new(|v| v["tau"] = json!(-1)), "tau", "must be in"),
        (
            Box::new(|v| v["start"] = json!([0, 0, 0, 0])),
            "start",
            "one value per state",
        ),
        (
            Box::new(|v| v["start"] = json!([1e300, 0, 0])),
            "start[0]",
            "must be in",
        ),
        (
            Box::new(|v| v["robot"]["model"] = json!("tricycle")),
            "robot.model",
            "unknown model",
        ),
        (
            Box::new(|v| v["robot"]["sensors"][0]["max_range"] = json!(-5)),
            "robot.sensors[0].max_range",
            "must be in",
        ),
        (
            Box::new(|v| v["robot"]["sensors"][0]["type"] = json!("laser")),
            "robot.sensors[0].type",
            "unknown variant",
        ),
        (
            Box::new(|v| v["robot"]["radius"] = json!(-1)),
            "robot.radius",
            "must be in",
        ),
        (
            Box::new(|v| {
                v["world"]["obstacles"][0] =
                    json!({"type": "circle", "center": [0, 0], "radius": 0})
            }),
            "world.obstacles[0].radius",
            "must be in",
        ),
        (
            Box::new(|v| {
                v["world"]["obstacles"][0] = json!({"type": "polygon", "points": [[0, 0], [1, 1]]})
            }),
            "world.obstacles[0].points",
            "at least 3",
        ),
        (Box::new(|v| v["world_id"] = json!(7)), "world", "not both"),
        (
            Box::new(|v| v["signals"] = json!({"near": "range < 5", "far": "!nearr"})),
            "signals.far",
            "unknown identifier",
        ),
        (
            Box::new(|v| v["signals"] = json!({"x": "1"})),
            "signals.x",
            "clashes",
        ),
        (
            Box::new(|v| v["civ"] = json!([{"at": 5, "behavior": "nobody", "value": false}])),
            "civ[0].behavior",
            "no behavior",
        ),
        (
            Box::new(|v| v["plan"][0]["goal"] = json!({"x": 1, "y": 1, "radius": -1})),
            "plan[0].goal.radius",
            "must be in",
        ),
        (
            Box::new(|v| v["planner"] = json!({"kind": "waypoints", "waypoints": []})),
            "planner",
            "not both",
        ),
        (
            Box::new(|v| v["alphabet"]["model"] = json!("point2d")),
            "alphabet.model",
            "differs",
        ),
        (
            Box::new(|v| v["plan"][0]["behaviors"][0] = json!({"bank": 99})),
            "plan[0].behaviors[0].bank",
            "unknown bank entry",
        ),
        (
            Box::new(|v| v["plan"][0]["behaviors"][0] = json!(5)),
            "plan[0].behaviors[0]",
            "expected",
        ),
        (
            Box::new(|v| v["plan"][0]["behaviors"][0] = json!({"beta": 5})),
            "plan[0].behaviors[0]",
            "expected a behavior",
        ),
    ]
}

#[test]
fn the_base_document_is_valid() {
    check(base()).expect("base is valid");
}

#[test]
fn bad_documents_name_the_field() {
    for (i, (edit, path, word)) in cases().into_iter().enumerate() {
        let mut v = base();
        edit(&mut v);
        let errs = check(v.clone()).expect_err(&format!("case {i} ({path}) should fail: {v}"));
        let hit = errs
            .0
            .iter()
            .any(|e| e.path == path && e.message.contains(word));
        assert!(hit, "case {i}: wanted `{path}` with `{word}`, got {errs:?}");
    }
}

#[test]
fn stored_alphabets_are_checked_on_their_own() {
    let ok: mdle_wire::doc::AlphabetDoc =
        serde_json::from_value(base()["alphabet"].clone()).unwrap();
    document::validate_alphabet(&ok).unwrap();
    let mut bad = ok.clone();
    bad.atoms[1] =
        serde_json::from_value(json!({"name": "slow", "u": [0.5, 0], "xi": "range > 10", "t": 1}))
            .unwrap();
    let e = document::validate_alphabet(&bad).unwrap_err();
    assert!(
        e.0[0].message.contains("`forward`") && e.0[0].message.contains("`slow`"),
        "{e:?}"
    );
    let mut bad = ok;
    bad.atoms[0].xi = Some("range >>".into());
    assert!(document::validate_alphabet(&bad).is_err());
}

proptest! {
    /// No input panics the validator: random edits of a valid document.
    #[test]
    fn random_documents_never_panic(path in proptest::collection::vec(0usize..8, 1..4), value in proptest::prop_oneof![
        proptest::num::f64::ANY.prop_map(|f| json!(f)),
        ".{0,12}".prop_map(|s| json!(s)),
        proptest::bool::ANY.prop_map(|b| json!(b)),
        proptest::strategy::Just(json!(null)),
        proptest::strategy::Just(json!([])),
        proptest::strategy::Just(json!({})),
    ]) {
        let mut v = base();
        // Walk down by index to a JSON pointer, then replace what is there.
        let mut ptr = String::new();
        for k in path {
            let cur = v.pointer(&ptr).cloned().unwrap_or(Value::Null);
            let step = match &cur {
                Value::Object(m) if !m.is_empty() => m.keys().nth(k % m.len()).cloned(),
                Value::Array(a) if !a.is_empty() => Some((k % a.len()).to_string()),
                _ => None,
            };
            match step {
                Some(st) => ptr = format!("{ptr}/{}", st.replace('~', "~0").replace('/', "~1")),
                None => break,
            }
        }
        if let Some(slot) = v.pointer_mut(&ptr) {
            *slot = value;
        }
        // Either outcome is fine; what matters is that it returns.
        let _ = check(v);
    }
}

/// Regression: an atom that fails validation (here an unknown identifier in its
/// ξ^a) was reported, and then every behavior using it added a false "unknown
/// atom" error. Only the atom's own error is reported.
#[test]
fn an_invalid_atom_adds_no_unknown_atom_error_to_the_behaviors_using_it() {
    let mut v = base();
    v["alphabet"]["atoms"][1]["xi"] = json!("rnage > 10");
    // `turn` is used by an atomic behavior and inside the word of behavior `b`.
    v["plan"][0]["behaviors"][0] = json!({"atom": "turn"});
    let errs = check(v).expect_err("the atom is invalid");
    assert_eq!(errs.0.len(), 1, "{errs:?}");
    assert_eq!(errs.0[0].path, "alphabet.atoms[1].xi", "{errs:?}");
    assert!(errs.0[0].message.contains("unknown identifier"), "{errs:?}");
}

/// Regression: the waypoint planner named an invalid move atom missing from the
/// alphabet (a false error on top of the atom's own).
#[test]
fn an_invalid_atom_adds_no_missing_atom_error_to_the_waypoint_planner() {
    let v = json!({
        "name": "w", "robot": {"model": "unicycle"}, "start": [0, 0, 0],
        "alphabet": {"name": "s", "model": "unicycle", "atoms": [
            {"name": "move", "u": [1, 0], "xi": "nowhere", "t": 1},
            {"name": "turn", "u": [0, 1], "t": 1}]},
        "planner": {"kind": "waypoints", "waypoints": [[1, 1, 0]]},
        "dt": 0.01, "max_time": 100
    });
    let errs = check(v).expect_err("the atom is invalid");
    assert_eq!(errs.0.len(), 1, "{errs:?}");
    assert_eq!(errs.0[0].path, "alphabet.atoms[0].xi", "{errs:?}");
}

/// Regression: a two-value `start` for a unicycle (state `[x, y, theta]`) was
/// silently accepted with heading 0; it is refused like any wrong-sized state.
#[test]
fn a_two_value_start_for_a_unicycle_is_refused() {
    let mut v = base();
    v["start"] = json!([0, 0]);
    let errs = check(v).expect_err("the start lacks the heading");
    assert!(
        errs.0
            .iter()
            .any(|e| e.path == "start" && e.message.contains("one value per state")),
        "{errs:?}"
    );
}
