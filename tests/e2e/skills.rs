//! Skills through the service (docs/bank.md, "Skills"): promoted with their
//! situation, retrieved by situation, offered to a later planner mission,
//! retired beyond the library bound and still readable and replayable.

use crate::helpers::TestApp;
use mdle_wire::api::{BankLogRow, BankQuery, MissionResult, ReplayRequest};
use mdle_wire::doc::{DecisionReason, MissionDoc, Outcome};
use serde_json::{json, Value};

/// A U trap opening toward the start: bottom at x = `bottom`, arms `half`
/// either side of y = `cy`, `depth` deep.
fn u_trap(bottom: f64, cy: f64, half: f64, depth: f64) -> Value {
    json!([
        {"type": "segment", "from": [bottom, cy - half], "to": [bottom, cy + half]},
        {"type": "segment", "from": [bottom - depth, cy + half], "to": [bottom, cy + half]},
        {"type": "segment", "from": [bottom - depth, cy - half], "to": [bottom, cy - half]}
    ])
}

/// A PNMR mission (the paper's guide) from (0, cy) to 12 m behind the trap,
/// skills only, with the library bound `library`.
fn mission(world: Value, cy: f64, goal_x: f64, library: u32) -> MissionDoc {
    serde_json::from_value(json!({
        "name": "skill-e2e",
        "world": {"name": "w", "obstacles": world},
        "robot": {"model": "unicycle", "radius": 0.5,
                  "sensors": [{"name": "sonar", "type": "ring", "count": 16, "max_range": 6}]},
        "start": [0, cy, 0],
        "goal": {"x": goal_x, "y": cy, "radius": 1},
        "planner": {"kind": "pnmr", "v_max": 1, "guide": "potential"},
        "bank": {"steps": false, "library": library},
        "dt": 0.01,
        "max_time": 3000
    }))
    .expect("a mission document")
}

async fn run(app: &TestApp, doc: &MissionDoc) -> MissionResult {
    app.client
        .submit(doc, true, None)
        .await
        .unwrap()
        .finished()
        .unwrap()
}

/// The whole bank log of mission `id` (the result holds its first page).
async fn log(app: &TestApp, id: i64) -> Vec<BankLogRow> {
    let mut out = Vec::new();
    let mut cursor: Option<String> = None;
    for _ in 0..100 {
        let page = app
            .client
            .bank_log(id, Some(500), cursor.as_deref())
            .await
            .unwrap();
        out.extend(page.items);
        match page.next {
            Some(n) => cursor = Some(n),
            None => break,
        }
    }
    out
}

#[tokio::test]
async fn skills_are_retrieved_by_situation_used_and_retired_beyond_the_library() {
    let app = TestApp::spawn().await;
    // The first mission learns one skill: the detour out of the trap.
    let first = run(&app, &mission(u_trap(20.0, 0.0, 6.0, 10.0), 0.0, 32.0, 10)).await;
    assert_eq!(first.outcome, Some(Outcome::GoalReached));
    let first_log = log(&app, first.id).await;
    let promoted: Vec<_> = first_log
        .iter()
        .filter(|l| l.reason == DecisionReason::Promoted)
        .collect();
    assert_eq!(promoted.len(), 1, "{:#?}", first_log);
    assert_eq!(promoted[0].name, "escape-pocket-left");
    let old_id = promoted[0].entry_id.unwrap();
    let old = app.client.bank_entry(old_id).await.unwrap();
    let situation = old.situation.clone().expect("a skill has its situation");
    assert!(!old.retired);

    // Retrieved by its own situation, at distance 0, first.
    let found = app
        .client
        .bank_situation(Some("unicycle"), &situation, None, Some(5))
        .await
        .unwrap();
    assert_eq!(found.first().map(|e| e.id), Some(old_id));
    // A situation of another layout finds nothing.
    let mut other = situation.clone();
    other.layout = "ring:16:8".into();
    assert!(app
        .client
        .bank_situation(None, &other, Some(2.5), None)
        .await
        .unwrap()
        .is_empty());

    // A second mission in another trap draws on it and records its use and
    // gain.
    let second = run(&app, &mission(u_trap(15.0, 7.0, 6.5, 10.0), 7.0, 27.0, 10)).await;
    assert_eq!(second.outcome, Some(Outcome::GoalReached));
    let used = second.planner.as_ref().unwrap().bank_used.clone();
    assert_eq!(used, [old_id]);
    let old = app.client.bank_entry(old_id).await.unwrap();
    assert_eq!(old.times_used, 1);
    assert!(old.gain.is_some_and(|g| g > 0.0), "{:?}", old.gain);
    // A third, round a lone wall, learns another skill; with a library of
    // one the lower ranked of the two (the new one: no measured gain yet,
    // against the first's positive gain) is retired.
    let wall = json!([{"type": "segment", "from": [12, -3], "to": [12, 9]}]);
    let third = run(&app, &mission(wall, 0.0, 24.0, 1)).await;
    assert_eq!(third.outcome, Some(Outcome::GoalReached));
    let second_log = log(&app, third.id).await;
    let learned = second_log
        .iter()
        .filter(|l| l.reason == DecisionReason::Promoted)
        .count();
    assert_eq!(learned, 1, "{second_log:#?}");
    let retired: Vec<_> = second_log
        .iter()
        .filter(|l| l.reason == DecisionReason::Retired)
        .collect();
    assert_eq!(retired.len(), 1, "{:#?}", second_log);
    let gone = retired[0].entry_id.unwrap();
    assert_ne!(gone, old_id, "the skill with a positive gain is kept");
    let kept = app
        .client
        .bank(&BankQuery::default())
        .await
        .unwrap()
        .items
        .into_iter()
        .filter(|e| e.situation.is_some() && !e.retired)
        .count();
    assert_eq!(kept, 1, "the library of one keeps one skill");
    // Retired: readable, replayable to its source end, never retrieved.
    let entry = app.client.bank_entry(gone).await.unwrap();
    assert!(entry.retired);
    let s = entry.situation.clone().unwrap();
    let found = app
        .client
        .bank_situation(None, &s, Some(2.5), Some(500))
        .await
        .unwrap();
    assert!(
        found.iter().all(|e| e.id != gone),
        "a retired skill is not retrieved"
    );
    let replay = app
        .client
        .replay(gone, &ReplayRequest::default(), true)
        .await
        .unwrap()
        .finished()
        .unwrap();
    for (x, y) in replay.final_state.iter().zip(&entry.core.end_state) {
        assert!(
            (x - y).abs() < 1e-6 * (1.0 + y.abs()),
            "{:?} against {:?}",
            replay.final_state,
            entry.core.end_state
        );
    }
    // The pages: the bank groups skills by what they do, with use and gain;
    // an entry page draws its situation as a polar plot.
    let base = app.client.base().to_string();
    let page = reqwest::get(format!("{base}/bank"))
        .await
        .unwrap()
        .text()
        .await
        .unwrap();
    assert!(
        page.contains("skill-groups") && page.contains("escape-pocket"),
        "{page}"
    );
    let page = reqwest::get(format!("{base}/bank/{old_id}"))
        .await
        .unwrap()
        .text()
        .await
        .unwrap();
    assert!(
        page.contains("situation-h") && page.contains("<polygon"),
        "{page}"
    );
    // A situation with the wrong number of readings is a 400 naming it.
    let bad = BankQuery {
        situation: Some("0,10,1,2".into()),
        layout: Some("ring:16:6".into()),
        ..Default::default()
    };
    let err = app.client.bank(&bad).await.unwrap_err().to_string();
    assert!(err.contains("situation"), "{err}");
    app.stop().await;
}
