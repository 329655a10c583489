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
use mdle_wire::doc::{BankMode, DecisionReason, EntryKind, Outcome};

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
        assert_eq!(e.model, "unicycle");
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
                e.performance.duration.round() as i64,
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
        assert_eq!(e.performance.length, 1);
        assert!((e.performance.theta - (e.performance.duration + 1.0)).abs() < 1e-6);
    }
    // The partial plan: the whole 600 s.
    assert!((plans[0].performance.duration - 600.0).abs() < 1e-6);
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
        by_theta.extend(page.items.iter().map(|e| e.performance.theta));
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
    off.bank = BankMode::Off;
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
        let (a, b) = (&replay.final_state, &entry.end_state);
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
    for (x, y) in plan.end_state.iter().zip(&source.final_state) {
        assert!((x - y).abs() < 1e-6 * (1.0 + y.abs()));
    }
    // A plan may use the entry by id.
    let mut doc = example("wander-gamma1.json");
    let forward38 = bank
        .items
        .iter()
        .find(|e| e.name == "forward" && (e.performance.duration - 38.0).abs() < 1e-3)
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
        (forward38.performance.distance - 190.0).abs() < 1e-6,
        "{:?}",
        forward38.performance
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
