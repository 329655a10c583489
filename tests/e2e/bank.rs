//! The behavior bank after Γ1 (Example 6.2.2), computed by hand:
//!
//! The robot starts at (0, 0) heading +x; `forward` (α = 5) runs while the range
//! ahead exceeds 10, `turn` (α = -1°/s, β = 90) turns 90° clockwise. Walls: x = 200
//! and y = -130. Pass 1: forward for 38 s (to x = 190; level-0 interrupt), turn 90 s.
//! Pass 2: forward 24 s (to y = -120; level 0), turn 90 s. Pass 3: forward west,
//! nothing ahead: its 100 s timer; turn 90 s. Pass 4: forward north, 100 s timer;
//! the turn is cut at t = 600 by the partial plan's timer.
//!
//! Behaviors: forward·38 promoted, turn·90 promoted, forward·24 promoted, turn·90
//! duplicate, forward·100 promoted, turn·90 duplicate, forward·100 duplicate, the
//! last turn refused (`not_finished`, cut by its parent). The partial plan ran to
//! its own timer with only level-0 interrupts: promoted. So 5 entries:
//! 4 behaviors and 1 partial plan; `turn`·90 seen 3 times, forward·100 twice.

use crate::helpers::{example, TestApp};
use crate::schema::Spec;
use mdle_wire::api::{BankQuery, BankSort, ReplayRequest};
use mdle_wire::doc::{BankMode, DecisionReason, EntryKind, MissionDoc, Outcome};

fn count(log: &[mdle_wire::api::BankLogRow], reason: DecisionReason) -> usize {
    log.iter().filter(|l| l.reason == reason).count()
}

#[tokio::test]
async fn gamma1_promotes_exactly_what_the_rule_gives() {
    let app = TestApp::spawn().await;
    let spec = Spec::load();
    let r = app
        .client
        .submit(&example("wander-gamma1.json"), true, None)
        .await
        .unwrap()
        .finished()
        .unwrap();
    assert_eq!(r.outcome, Some(Outcome::Completed));
    let bank = app.client.bank(&BankQuery::default()).await.unwrap();
    assert_eq!(bank.items.len(), 5, "{:#?}", bank.items);
    for e in &bank.items {
        spec.validate_named("BankEntry", &serde_json::to_value(e).unwrap())
            .unwrap_or_else(|err| panic!("entry {}: {err}", e.id));
        assert_eq!(e.source_mission, r.id);
        assert_eq!(e.core.model, "unicycle");
    }
    let behaviors: Vec<_> = bank
        .items
        .iter()
        .filter(|e| e.kind == EntryKind::Behavior)
        .collect();
    let plans: Vec<_> = bank
        .items
        .iter()
        .filter(|e| e.kind == EntryKind::PartialPlan)
        .collect();
    assert_eq!(behaviors.len(), 4);
    assert_eq!(plans.len(), 1);
    let mut durations: Vec<(String, i64, i64)> = behaviors
        .iter()
        .map(|e| {
            (
                e.name.clone(),
                e.core.performance.duration.round() as i64,
                e.times_seen,
            )
        })
        .collect();
    durations.sort();
    assert_eq!(
        durations
            .iter()
            .map(|(n, d, s)| (n.as_str(), *d, *s))
            .collect::<Vec<_>>(),
        vec![
            ("forward", 24, 1),
            ("forward", 38, 1),
            ("forward", 100, 2),
            ("turn", 90, 3)
        ],
        "{durations:?}"
    );
    // Θ = T + τ|π| with |π| = 1 for a behavior of one scaled atom.
    for e in &behaviors {
        assert_eq!(e.core.performance.length, 1);
        assert!((e.core.performance.theta - (e.core.performance.duration + 1.0)).abs() < 1e-6);
    }
    // The partial plan: the whole 600 s.
    assert!((plans[0].core.performance.duration - 600.0).abs() < 1e-6);
    assert_eq!(plans[0].times_seen, 1);
    // The log: every decision, also the refusal.
    let log = &r.bank_log;
    assert_eq!(count(log, DecisionReason::Promoted), 5, "{log:#?}");
    assert_eq!(count(log, DecisionReason::Duplicate), 3, "{log:#?}");
    assert_eq!(count(log, DecisionReason::NotFinished), 1, "{log:#?}");
    assert_eq!(log.len(), 9, "{log:#?}");
    assert!(log.iter().all(|l| l.mission_id == r.id));
    let refused = log
        .iter()
        .find(|l| l.reason == DecisionReason::NotFinished)
        .unwrap();
    assert_eq!(refused.name, "turn");
    assert!(refused.entry_id.is_none());
    assert_eq!(r.promoted.len(), 5);

    // Filters and sorts.
    let only_plans = app
        .client
        .bank(&BankQuery {
            kind: Some(EntryKind::PartialPlan),
            ..Default::default()
        })
        .await
        .unwrap();
    assert_eq!(only_plans.items.len(), 1);
    let none = app
        .client
        .bank(&BankQuery {
            model: Some("point2d".into()),
            ..Default::default()
        })
        .await
        .unwrap();
    assert!(none.items.is_empty());
    let mut by_theta = Vec::new();
    let mut cursor = None;
    loop {
        let page = app
            .client
            .bank(&BankQuery {
                sort: Some(BankSort::Theta),
                limit: Some(2),
                cursor,
                ..Default::default()
            })
            .await
            .unwrap();
        by_theta.extend(page.items.iter().map(|e| e.core.performance.theta));
        match page.next {
            Some(n) => cursor = Some(n),
            None => break,
        }
    }
    assert_eq!(by_theta.len(), 5);
    assert!(by_theta.windows(2).all(|w| w[0] <= w[1]), "{by_theta:?}");

    // A second Γ1 finds only duplicates.
    let again = app
        .client
        .submit(&example("wander-gamma1.json"), true, None)
        .await
        .unwrap()
        .finished()
        .unwrap();
    assert_eq!(
        count(&again.bank_log, DecisionReason::Promoted),
        0,
        "{:#?}",
        again.bank_log
    );
    assert_eq!(count(&again.bank_log, DecisionReason::Duplicate), 8);
    assert_eq!(
        app.client
            .bank(&BankQuery::default())
            .await
            .unwrap()
            .items
            .len(),
        5
    );

    // Bank mode off: nothing decided, nothing logged.
    let mut off = example("wander-gamma1.json");
    off.bank = BankMode::Off.into();
    let off = app
        .client
        .submit(&off, true, None)
        .await
        .unwrap()
        .finished()
        .unwrap();
    assert!(off.bank_log.is_empty());
    let seen: i64 = app
        .client
        .bank(&BankQuery::default())
        .await
        .unwrap()
        .items
        .iter()
        .map(|e| e.times_seen)
        .sum();
    assert_eq!(seen, 8 + 8, "bank mode off changed times_seen");
    app.stop().await;
}

#[tokio::test]
async fn replaying_an_entry_ends_where_its_source_ended() {
    let app = TestApp::spawn().await;
    let source = app
        .client
        .submit(&example("wander-gamma1.json"), true, None)
        .await
        .unwrap()
        .finished()
        .unwrap();
    let bank = app.client.bank(&BankQuery::default()).await.unwrap();
    for entry in &bank.items {
        let replay = app
            .client
            .replay(entry.id, &ReplayRequest::default(), true)
            .await
            .unwrap()
            .finished()
            .unwrap_or_else(|| panic!("replay of {} did not end", entry.id));
        assert!(
            replay.bank_log.is_empty(),
            "a replay must not touch the bank"
        );
        let (a, b) = (&replay.final_state, &entry.core.end_state);
        assert_eq!(a.len(), b.len());
        for (x, y) in a.iter().zip(b) {
            assert!(
                (x - y).abs() < 1e-3 * (1.0 + y.abs()),
                "entry {} ({}): replay ended at {a:?}, source at {b:?}",
                entry.id,
                entry.name
            );
        }
        let svg = app.client.bank_svg(entry.id).await.unwrap();
        assert!(svg.contains("<svg"));
    }
    // The partial plan ends where Γ1 ended.
    let plan = bank
        .items
        .iter()
        .find(|e| e.kind == EntryKind::PartialPlan)
        .unwrap();
    for (x, y) in plan.core.end_state.iter().zip(&source.final_state) {
        assert!((x - y).abs() < 1e-6 * (1.0 + y.abs()));
    }
    // A plan may use the entry by id.
    let mut doc = example("wander-gamma1.json");
    let forward38 = bank
        .items
        .iter()
        .find(|e| e.name == "forward" && (e.core.performance.duration - 38.0).abs() < 1e-3)
        .unwrap();
    doc.plan = Some(
        serde_json::from_value(serde_json::json!([
            {"name": "from-bank", "behaviors": [{"bank": forward38.id}]}
        ]))
        .unwrap(),
    );
    let r = app
        .client
        .submit(&doc, true, None)
        .await
        .unwrap()
        .finished()
        .unwrap();
    assert_eq!(r.outcome, Some(Outcome::Completed), "{:?}", r.message);
    assert!(
        (r.final_state[0] - 190.0).abs() < 1e-3,
        "{:?}",
        r.final_state
    );
    // Regression: the entry's distance is what its source travelled (forward
    // at 5 units/s for 38 s), not 0; and a document's use counts in
    // times_used, once per mission.
    assert!(
        (forward38.core.performance.distance - 190.0).abs() < 1e-6,
        "{:?}",
        forward38.core.performance
    );
    assert_eq!(forward38.times_used, 0);
    let used = app.client.bank_entry(forward38.id).await.unwrap();
    assert_eq!(
        used.times_used, 1,
        "one mission named it with {{\"bank\": id}}"
    );
    // Replay with an unknown world id is a 422, an unknown entry a 404.
    let e = app
        .client
        .replay(
            forward38.id,
            &ReplayRequest {
                world_id: Some(987_654),
                ..Default::default()
            },
            true,
        )
        .await
        .unwrap_err();
    assert_eq!(e.status(), Some(422));
    let e = app
        .client
        .replay(987_654, &ReplayRequest::default(), true)
        .await
        .unwrap_err();
    assert_eq!(e.status(), Some(404));
    app.stop().await;
}

/// Bank reads serve the stored JSON without decoding it: the documents must be
/// those of the typed entries (the mission result's `promoted` goes through the
/// typed path of the store), with the same fields. (Not byte for byte:
/// serde_json's default float parser may land one ulp off, so the typed path
/// could print `…783` for a stored `…785`; the raw path serves what was stored.)
#[tokio::test]
async fn bank_reads_serve_the_same_json_as_the_typed_entries() {
    let app = TestApp::spawn().await;
    let r = app
        .client
        .submit(&example("wander-gamma1.json"), true, None)
        .await
        .unwrap()
        .finished()
        .unwrap();
    assert_eq!(r.promoted.len(), 5);
    for entry in &r.promoted {
        let raw = app
            .client
            .raw(
                reqwest::Method::GET,
                &format!("/v1/bank/{}", entry.id),
                None,
                Vec::new(),
            )
            .await
            .unwrap();
        assert_eq!(raw.status, 200);
        assert_eq!(raw.content_type.as_deref(), Some("application/json"));
        let served: serde_json::Value = serde_json::from_slice(&raw.body).unwrap();
        same_json(&served, &serde_json::to_value(entry).unwrap(), "$");
    }
    for path in [
        "/v1/bank?limit=2",
        "/v1/bank?sort=theta&limit=3",
        "/v1/bank?kind=partial_plan",
    ] {
        let raw = app
            .client
            .raw(reqwest::Method::GET, path, None, Vec::new())
            .await
            .unwrap();
        assert_eq!(raw.status, 200, "{path}");
        assert_eq!(raw.content_type.as_deref(), Some("application/json"));
        let page: mdle_wire::api::Page<mdle_wire::api::BankEntry> =
            serde_json::from_slice(&raw.body).unwrap();
        assert!(!page.items.is_empty(), "{path}");
        let served: serde_json::Value = serde_json::from_slice(&raw.body).unwrap();
        assert_eq!(keys(&served), ["items", "next"], "{path}");
        for item in served["items"].as_array().unwrap() {
            let id = item["id"].as_i64().unwrap();
            let typed = r.promoted.iter().find(|e| e.id == id).unwrap();
            same_json(item, &serde_json::to_value(typed).unwrap(), path);
        }
    }
    app.stop().await;
}

/// The keys of a JSON object (sorted: serde_json without `preserve_order`).
fn keys(v: &serde_json::Value) -> Vec<String> {
    v.as_object()
        .map(|o| o.keys().cloned().collect())
        .unwrap_or_default()
}

/// Equal JSON documents, numbers within a few ulps (serde_json's default float
/// parser is not always correctly rounded, and the typed path parses twice).
fn same_json(a: &serde_json::Value, b: &serde_json::Value, at: &str) {
    use serde_json::Value;
    match (a, b) {
        (Value::Number(x), Value::Number(y)) => {
            let (x, y) = (x.as_f64().unwrap(), y.as_f64().unwrap());
            assert!(
                (x - y).abs() <= 4.0 * f64::EPSILON * x.abs().max(y.abs()),
                "{at}: {x} != {y}"
            );
        }
        (Value::Array(x), Value::Array(y)) => {
            assert_eq!(x.len(), y.len(), "{at}");
            for (i, (x, y)) in x.iter().zip(y).enumerate() {
                same_json(x, y, &format!("{at}[{i}]"));
            }
        }
        (Value::Object(x), Value::Object(y)) => {
            assert_eq!(keys(a), keys(b), "{at}");
            for (k, x) in x {
                same_json(x, &y[k], &format!("{at}.{k}"));
            }
        }
        _ => assert_eq!(a, b, "{at}"),
    }
}

/// A point robot with the atoms `east` (u = (1, 0)), `north` (u = (0, 1)) and
/// `wait` (u = 0, ξ = x < 1000) and `dash` (u = (1, 0), ξ = y < 1000: neither
/// is a scaled copy of `east`), each with T^a = 1, and a plan of one partial plan whose
/// behaviors are the atomic behaviors `items` (atom, α, β).
fn point_mission(
    name: &str,
    items: &[(&str, [f64; 2], f64)],
    bank: serde_json::Value,
) -> MissionDoc {
    let behaviors: Vec<serde_json::Value> = items
        .iter()
        .map(|(a, alpha, beta)| serde_json::json!({"atom": a, "alpha": alpha, "beta": beta}))
        .collect();
    serde_json::from_value(serde_json::json!({
        "name": name,
        "robot": {"model": "point2d"},
        "start": [0, 0],
        "alphabet": {"name": "a", "model": "point2d", "atoms": [
            {"name": "east", "u": [1, 0], "t": 1},
            {"name": "north", "u": [0, 1], "t": 1},
            {"name": "wait", "u": [0, 0], "xi": "x < 1000", "t": 1},
            {"name": "dash", "u": [1, 0], "xi": "y < 1000", "t": 1}]},
        "plan": [{"name": "p", "behaviors": behaviors}],
        "bank": bank
    }))
    .unwrap()
}

async fn run(app: &TestApp, doc: &MissionDoc) -> mdle_wire::api::MissionResult {
    app.client
        .submit(doc, true, None)
        .await
        .unwrap()
        .finished()
        .unwrap()
}

fn reasons(r: &mdle_wire::api::MissionResult) -> Vec<DecisionReason> {
    r.bank_log.iter().map(|l| l.reason).collect()
}

/// With dt = 0.01 (the default min_duration), an east of β = 0.005 lasted half
/// a step: too small; a wait of 5 s moved nothing: too small; an east of 2 s
/// moved 2: promoted, and so is the partial plan (7.005 s, 2 units east).
/// With every threshold 0 the same document promotes all three behaviors.
#[tokio::test]
async fn too_small_nodes_are_refused_and_thresholds_are_per_mission() {
    let app = TestApp::spawn().await;
    let items = [
        ("east", [1.0, 0.0], 0.005),
        ("wait", [1.0, 1.0], 5.0),
        ("east", [1.0, 0.0], 2.0),
    ];
    use DecisionReason as D;
    let r = run(
        &app,
        &point_mission("small", &items, serde_json::json!("append")),
    )
    .await;
    assert_eq!(r.outcome, Some(Outcome::Completed));
    assert_eq!(
        reasons(&r),
        [D::TooSmall, D::TooSmall, D::Promoted, D::Promoted],
        "{:#?}",
        r.bank_log
    );
    assert!(
        r.bank_log[0].message.contains("min_duration"),
        "{}",
        r.bank_log[0].message
    );
    assert!(
        r.bank_log[1].message.contains("min_displacement"),
        "{}",
        r.bank_log[1].message
    );
    assert!(r.bank_log[0].entry_id.is_none());
    let plan = r
        .promoted
        .iter()
        .find(|e| e.kind == EntryKind::PartialPlan)
        .unwrap();
    assert!((plan.core.performance.duration - 7.005).abs() < 1e-9);
    assert!(
        (plan.core.effect.dx - 2.005).abs() < 1e-9,
        "{:?}",
        plan.core.effect
    );

    // The object form: every threshold 0 (the mode defaults to append). The
    // 2 s east and the partial plan (which holds all three) are in the bank.
    let zero = serde_json::json!({"min_duration": 0, "min_displacement": 0, "min_turn": 0});
    let r = run(&app, &point_mission("all", &items, zero)).await;
    assert_eq!(
        reasons(&r),
        [D::Promoted, D::Promoted, D::Duplicate, D::Duplicate],
        "{:#?}",
        r.bank_log
    );
    // A longer minimum refuses the 2 s east and the 7 s partial plan too.
    let long = serde_json::json!({"mode": "append", "min_duration": 10});
    let r = run(&app, &point_mission("long", &items, long)).await;
    assert_eq!(reasons(&r), [D::TooSmall; 4], "{:#?}", r.bank_log);
    // Mode off in the object form decides nothing.
    let off = serde_json::json!({"mode": "off", "min_duration": 0});
    assert!(run(&app, &point_mission("off", &items, off))
        .await
        .bank_log
        .is_empty());
    app.stop().await;
}

/// Bad options are 422s naming the field.
#[tokio::test]
async fn bad_bank_options_name_the_field() {
    let app = TestApp::spawn().await;
    let items = [("east", [1.0, 0.0], 1.0)];
    for (bank, path) in [
        (serde_json::json!({"min_duration": -1}), "bank.min_duration"),
        (serde_json::json!({"min_turn": 4}), "bank.min_turn"),
        (
            serde_json::json!({"group_displacement": -0.5}),
            "bank.group_displacement",
        ),
        (serde_json::json!({"min_durration": 1}), "bank"),
        (serde_json::json!("sometimes"), "bank"),
        (serde_json::json!(3), "bank"),
    ] {
        let mut doc =
            serde_json::to_value(point_mission("bad", &items, serde_json::json!("append")))
                .unwrap();
        doc["bank"] = bank.clone();
        let r = reqwest::Client::new()
            .post(format!("{}/v1/missions", app.client.base()))
            .json(&doc)
            .send()
            .await
            .unwrap();
        assert_eq!(r.status(), 422, "{bank}");
        let body: serde_json::Value = r.json().await.unwrap();
        let paths: Vec<&str> = body["error"]["details"]
            .as_array()
            .map(|d| d.iter().filter_map(|e| e["path"].as_str()).collect())
            .unwrap_or_default();
        assert!(paths.iter().any(|p| p.starts_with(path)), "{bank}: {body}");
    }
    app.stop().await;
}

/// Near-duplicates (the default tolerances 0.1 and 0.05 rad): east for 2 s at
/// speed 1 (dx = 2, Θ = 3), then east for 1.02 s at speed 2 (dx = 2.04,
/// Θ = 2.02): same structure, effects 0.04 apart, so one group whose
/// representative becomes the cheaper one; then east 2.5 s (dx = 2.5, a group
/// of its own); then the first mission again (dx = 2, within 0.04 of the
/// representative): near_duplicate, the representative keeps Θ = 2.02. With
/// tolerances 0 an east of 2.01 s is a new entry.
#[tokio::test]
async fn near_duplicates_form_one_group_represented_by_the_lowest_theta() {
    let app = TestApp::spawn().await;
    use DecisionReason as D;
    let append = || serde_json::json!("append");
    let a = run(
        &app,
        &point_mission("a", &[("east", [1.0, 0.0], 2.0)], append()),
    )
    .await;
    assert_eq!(reasons(&a), [D::Promoted, D::Promoted]);
    let group = a.bank_log[0].entry_id.unwrap();
    let b = run(
        &app,
        &point_mission("b", &[("east", [2.0, 0.0], 1.02)], append()),
    )
    .await;
    assert_eq!(
        reasons(&b),
        [D::NearDuplicate, D::NearDuplicate],
        "{:#?}",
        b.bank_log
    );
    assert_eq!(b.bank_log[0].entry_id, Some(group));
    assert!(b.bank_log[0]
        .message
        .contains(&format!("bank entry {group}")));
    let rep = app.client.bank_entry(group).await.unwrap();
    assert_eq!(rep.times_seen, 2);
    assert_eq!(rep.source_mission, b.id);
    assert!(
        (rep.core.performance.theta - 2.02).abs() < 1e-9,
        "{:?}",
        rep.core.performance
    );
    assert!((rep.core.effect.dx - 2.04).abs() < 1e-9);
    let c = run(
        &app,
        &point_mission("c", &[("east", [1.0, 0.0], 2.5)], append()),
    )
    .await;
    assert_eq!(reasons(&c), [D::Promoted, D::Promoted]);
    assert_ne!(c.bank_log[0].entry_id, Some(group));
    let again = run(
        &app,
        &point_mission("a2", &[("east", [1.0, 0.0], 2.0)], append()),
    )
    .await;
    assert_eq!(reasons(&again), [D::NearDuplicate, D::NearDuplicate]);
    let rep = app.client.bank_entry(group).await.unwrap();
    assert_eq!(rep.times_seen, 3);
    assert_eq!(
        rep.source_mission, b.id,
        "the representative keeps its lower Θ"
    );
    // Another structure (the atom `dash`) with the same effect is not in the group.
    let n = run(
        &app,
        &point_mission("n", &[("dash", [1.0, 0.0], 2.0)], append()),
    )
    .await;
    assert_eq!(reasons(&n), [D::Promoted, D::Promoted], "{:#?}", n.bank_log);
    // Tolerances 0: exact duplicates only.
    let exact = serde_json::json!({"group_displacement": 0, "group_turn": 0});
    let e = run(
        &app,
        &point_mission("e", &[("east", [1.0, 0.0], 2.01)], exact),
    )
    .await;
    assert_eq!(reasons(&e), [D::Promoted, D::Promoted]);
    // The representative replays to where its (new) source ended.
    let replay = app
        .client
        .replay(group, &ReplayRequest::default(), true)
        .await
        .unwrap()
        .finished()
        .unwrap();
    assert!(
        (replay.final_state[0] - 2.04).abs() < 1e-6,
        "{:?}",
        replay.final_state
    );
    assert!(replay.final_state[1].abs() < 1e-9);
    app.stop().await;
}

/// `near=`: effects (computed by hand) of point-robot behaviors: east 1 s
/// (1, 0), east 3 s (3, 0), north 2 s (0, 2), and east 2 s then north 2 s as
/// one partial plan (2, 2). From (0, 0, 0) the distances are 1, 3, 2 and
/// 2.83; from (2.9, 0.1, 0) the nearest is (3, 0) at 0.141. For the
/// unicycle, turns of +3 rad and −3 rad seen from dtheta = 3.1 are 0.1 and
/// 2π − 6.1 = 0.183 away (across ±π).
#[tokio::test]
async fn near_orders_entries_by_the_distance_of_their_effect() {
    let app = TestApp::spawn().await;
    let append = || serde_json::json!("append");
    for (name, items) in [
        ("e1", vec![("east", [1.0, 0.0], 1.0)]),
        ("e3", vec![("east", [1.0, 0.0], 3.0)]),
        ("n2", vec![("north", [0.0, 1.0], 2.0)]),
    ] {
        run(&app, &point_mission(name, &items, append())).await;
    }
    let mut en: MissionDoc = point_mission("en", &[], append());
    en.plan = Some(
        serde_json::from_value(serde_json::json!([{"name": "en", "behaviors": [
            {"name": "en", "atoms": [{"atom": "east", "alpha": [1, 0], "beta": 2},
                                      {"atom": "north", "alpha": [0, 1], "beta": 2}]}]}]))
        .unwrap(),
    );
    run(&app, &en).await;
    let effects = |items: &[mdle_wire::api::BankEntry]| -> Vec<(f64, f64)> {
        items
            .iter()
            .map(|e| {
                (
                    (e.core.effect.dx * 1e6).round() / 1e6,
                    (e.core.effect.dy * 1e6).round() / 1e6,
                )
            })
            .collect()
    };
    let q = BankQuery {
        model: Some("point2d".into()),
        kind: Some(EntryKind::Behavior),
        limit: Some(3),
        ..BankQuery::near(0.0, 0.0, 0.0)
    };
    let page = app.client.bank(&q).await.unwrap();
    assert_eq!(effects(&page.items), [(1.0, 0.0), (0.0, 2.0), (2.0, 2.0)]);
    assert_eq!(page.next, None);
    let all = app
        .client
        .bank_near(Some("point2d"), [0.0, 0.0, 0.0], None, Some(500))
        .await
        .unwrap();
    // Each mission's partial plan has its behavior's effect: 8 entries.
    assert_eq!(all.len(), 8);
    let d: Vec<f64> = all
        .iter()
        .map(|e| e.core.effect.dx.hypot(e.core.effect.dy))
        .collect();
    assert!(d.windows(2).all(|w| w[0] <= w[1] + 1e-12), "{d:?}");
    let near3 = app
        .client
        .bank_near(Some("point2d"), [2.9, 0.1, 0.0], Some(0.5), None)
        .await
        .unwrap();
    assert_eq!(effects(&near3), [(3.0, 0.0), (3.0, 0.0)]);
    let none = app
        .client
        .bank_near(Some("point2d"), [10.0, 10.0, 0.0], Some(1.0), None)
        .await
        .unwrap();
    assert!(none.is_empty());

    // Headings across ±π (unicycle turns of +3 and −3 rad).
    for (name, w) in [("left", 1.0), ("right", -1.0)] {
        let doc: MissionDoc = serde_json::from_value(serde_json::json!({
            "name": name, "robot": {"model": "unicycle"}, "start": [0, 0, 0],
            "alphabet": {"name": "t", "model": "unicycle", "atoms": [{"name": "turn", "u": [0, 1], "t": 1}]},
            "plan": [{"name": "p", "behaviors": [{"atom": "turn", "alpha": [0, w], "beta": 3}]}]
        }))
        .unwrap();
        run(&app, &doc).await;
    }
    let turns = |tol: f64| {
        let mut q = BankQuery::near(0.0, 0.0, 3.1);
        q.model = Some("unicycle".into());
        q.kind = Some(EntryKind::Behavior);
        q.tolerance = Some(tol);
        q
    };
    let both = app.client.bank(&turns(0.5)).await.unwrap().items;
    let th: Vec<f64> = both
        .iter()
        .map(|e| (e.core.effect.dtheta * 1e6).round() / 1e6)
        .collect();
    assert_eq!(th, [3.0, -3.0]);
    let one = app.client.bank(&turns(0.15)).await.unwrap().items;
    assert_eq!(one.len(), 1);

    // Bad queries are 400s naming the parameter.
    for (query, word) in [
        ("near=1,2", "near"),
        ("near=1,2,x", "dtheta"),
        ("near=1,2,3&sort=theta", "sort"),
        ("near=1,2,3&cursor=i5", "cursor"),
        ("near=1,2,3&tolerance=-1", "tolerance"),
        ("near=1,2,3&tolerance=0", "tolerance"),
        ("tolerance=1", "tolerance"),
        ("near=1,2,3&tolerance=abc", "tolerance"),
    ] {
        let r = reqwest::get(format!("{}/v1/bank?{query}", app.client.base()))
            .await
            .unwrap();
        assert_eq!(r.status(), 400, "{query}");
        let body: serde_json::Value = r.json().await.unwrap();
        let msg = body["error"]["message"].as_str().unwrap_or_default();
        assert!(msg.contains(word), "{query}: {body}");
    }
    app.stop().await;
}

/// A PNMR mission's promoted entries, near-duplicate groups included, each
/// replay from their source start in their source world to where their
/// source ended.
#[tokio::test]
async fn every_entry_of_a_pnmr_mission_replays_to_its_source_end() {
    let app = TestApp::spawn().await;
    let r = run(&app, &example("pnmr-field.json")).await;
    assert_eq!(r.outcome, Some(Outcome::GoalReached));
    assert!(
        r.bank_log
            .iter()
            .any(|l| l.reason == DecisionReason::NearDuplicate),
        "{:#?}",
        r.bank_log
    );
    let entries = app
        .client
        .bank(&BankQuery {
            limit: Some(500),
            ..Default::default()
        })
        .await
        .unwrap()
        .items;
    assert!(!entries.is_empty());
    for entry in &entries {
        let replay = app
            .client
            .replay(entry.id, &ReplayRequest::default(), true)
            .await
            .unwrap()
            .finished()
            .unwrap_or_else(|| panic!("replay of {} did not end", entry.id));
        for (x, y) in replay.final_state.iter().zip(&entry.core.end_state) {
            assert!(
                (x - y).abs() < 1e-3 * (1.0 + y.abs()),
                "entry {} ({}): replay ended at {:?}, source at {:?}",
                entry.id,
                entry.name,
                replay.final_state,
                entry.core.end_state
            );
        }
    }
    app.stop().await;
}
