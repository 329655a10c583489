//! Several kinetic state machines in one mission (§6.3) over HTTP, through
//! the client: the door example end to end (results per machine, the bank
//! rule per machine, a replay alone), a stored alphabet named by a machine,
//! the 422s naming the field, and the SSE events naming their machine.

use crate::helpers::{examples_dir, TestApp};
use crate::schema::Spec;
use futures::StreamExt;
use mdle_client::client::{Error, MissionEvent};
use mdle_wire::api::{MissionStatus, ReplayRequest};
use mdle_wire::doc::{AlphabetDoc, DecisionReason, MissionDoc, NodeKind, Outcome};
use serde_json::Value;

fn door_json() -> Value {
    let text = std::fs::read_to_string(examples_dir().join("machines/door.json")).unwrap();
    serde_json::from_str(&text).unwrap()
}

fn doc(v: Value) -> MissionDoc {
    serde_json::from_value(v).unwrap()
}

#[tokio::test]
async fn the_door_runs_over_http_with_results_and_bank_decisions_per_machine() {
    let app = TestApp::spawn().await;
    let r = app
        .client
        .submit(&doc(door_json()), true, None)
        .await
        .unwrap()
        .finished()
        .unwrap();
    assert_eq!(r.status, MissionStatus::Succeeded, "{:?}", r.message);
    assert_eq!(r.outcome, Some(Outcome::Completed));
    Spec::load()
        .validate_named("MissionResult", &serde_json::to_value(&r).unwrap())
        .unwrap();
    // Read back from the store: the same machines.
    let back = app.client.mission(r.id).await.unwrap();
    assert_eq!(back.machines.len(), 2);
    let find = |name: &str| back.machines.iter().find(|m| m.name == name).unwrap();
    let (a, b) = (find("a"), find("b"));
    let through = a
        .events
        .iter()
        .find(|e| e.kind == NodeKind::PartialPlan && e.name == "through")
        .unwrap();
    let wait = b.events.iter().find(|e| e.name == "wait").unwrap();
    assert!((through.end - 8.0).abs() < 1e-9);
    assert!((wait.end - through.end).abs() < 1e-10);
    assert!((b.final_state[0] - 8.0).abs() < 1e-8);
    // The bank rule per machine.
    let reason = |n: &str| back.bank_log.iter().find(|l| l.name == n).map(|l| l.reason);
    assert_eq!(reason("b.hold"), Some(DecisionReason::Coupled));
    assert_eq!(reason("a.go"), Some(DecisionReason::Promoted));
    // a's `go` replays alone on a's robot to where it ended beside b.
    let entry = back
        .bank_log
        .iter()
        .find(|l| l.name == "a.go")
        .and_then(|l| l.entry_id)
        .unwrap();
    let replay = app
        .client
        .replay(entry, &ReplayRequest::default(), true)
        .await
        .unwrap()
        .finished()
        .unwrap();
    assert_eq!(
        replay.outcome,
        Some(Outcome::Completed),
        "{:?}",
        replay.message
    );
    assert!(
        (replay.final_state[0] - 8.0).abs() < 1e-6,
        "{:?}",
        replay.final_state
    );
    // One colour per machine in the picture, named in its legend.
    let svg = app.client.mission_svg(r.id).await.unwrap();
    for name in ["a", "b"] {
        assert!(svg.contains(&format!(r#"data-machine="{name}""#)), "{name}");
        assert!(
            svg.contains(&format!("machine {name}</text>")),
            "legend of {name}"
        );
    }
    // The web page: a row and a timeline per machine, in the same colours.
    let html = reqwest::get(format!("{}/missions/{}", app.client.base(), r.id))
        .await
        .unwrap()
        .text()
        .await
        .unwrap();
    assert!(html.contains(r#"id="machines""#));
    for (k, name) in ["a", "b"].iter().enumerate() {
        assert!(html.contains(&format!("Timeline of {name}")), "{name}");
        assert!(
            html.contains(mdle_server::engine::svg::MACHINE_COLORS[k]),
            "{name}"
        );
    }
    app.stop().await;
}

#[tokio::test]
async fn a_machine_may_name_a_stored_alphabet() {
    let app = TestApp::spawn().await;
    let mut v = door_json();
    let alphabet: AlphabetDoc =
        serde_json::from_value(v["machines"][0]["alphabet"].clone()).unwrap();
    let stored = app.client.create_alphabet(&alphabet).await.unwrap();
    let m0 = v["machines"][0].as_object_mut().unwrap();
    m0.remove("alphabet");
    m0.insert("alphabet_id".into(), stored.id.into());
    let r = app
        .client
        .submit(&doc(v), true, None)
        .await
        .unwrap()
        .finished()
        .unwrap();
    assert_eq!(r.outcome, Some(Outcome::Completed), "{:?}", r.message);
    app.stop().await;
}

/// What is wrong, how the door example is changed, the field the 422 names.
type Case = (&'static str, fn(&mut Value), &'static str);

#[tokio::test]
async fn bad_machine_references_are_422s_naming_the_field() {
    let app = TestApp::spawn().await;
    let cases: [Case; 4] = [
        (
            "unknown machine",
            |v| v["machines"][1]["alphabet"]["atoms"][0]["xi"] = "c.pp < 1".into(),
            "machines[1].alphabet.atoms[0].xi",
        ),
        (
            "naming itself",
            |v| v["machines"][1]["alphabet"]["atoms"][0]["xi"] = "b.pp < 1".into(),
            "machines[1].alphabet.atoms[0].xi",
        ),
        (
            "duplicate names",
            |v| v["machines"][1]["name"] = "a".into(),
            "machines[1].name",
        ),
        (
            "mixing with a top-level robot",
            |v| v["robot"] = serde_json::json!({"model": "unicycle"}),
            "robot",
        ),
    ];
    for (what, f, field) in cases {
        let mut v = door_json();
        f(&mut v);
        let err = app.client.submit(&doc(v), true, None).await.unwrap_err();
        let Error::Api {
            status, details, ..
        } = err
        else {
            panic!("{what}: not an API error");
        };
        assert_eq!(status, 422, "{what}");
        let paths: Vec<&str> = details
            .as_array()
            .into_iter()
            .flatten()
            .filter_map(|d| d["path"].as_str())
            .collect();
        assert!(paths.contains(&field), "{what}: {paths:?}");
    }
    app.stop().await;
}

#[tokio::test]
async fn live_events_name_their_machine() {
    let app = TestApp::spawn().await;
    let mut v = door_json();
    v["dt"] = 0.0005.into();
    let rec = match app.client.submit(&doc(v), false, None).await.unwrap() {
        mdle_client::client::Submitted::Accepted(r) => r,
        mdle_client::client::Submitted::Finished(_) => panic!("accepted expected"),
    };
    let mut stream = app.client.events(rec.id).await.unwrap();
    let mut named = std::collections::BTreeSet::new();
    let mut live = Vec::new();
    while let Some(ev) = stream.next().await {
        match ev.unwrap() {
            MissionEvent::Node(e) => {
                named.insert(e.machine.clone().unwrap_or_default());
                live.push(*e);
            }
            MissionEvent::Result(_) | MissionEvent::End => break,
            _ => {}
        }
    }
    assert!(named.contains("a") && named.contains("b"), "{named:?}");
    // Once ended, the stream replays the same node events, in the same order,
    // each naming its machine; `Last-Event-ID: k` resumes after the k-th.
    let replayed = node_events(&app, rec.id, 0).await;
    let key =
        |e: &mdle_wire::doc::Event| (e.machine.clone(), e.name.clone(), e.path.clone(), e.end);
    let stored = app.client.mission(rec.id).await.unwrap();
    let total: usize = stored.machines.iter().map(|m| m.events.len()).sum();
    assert_eq!(replayed.len(), total);
    assert_eq!(
        replayed.iter().map(key).collect::<Vec<_>>(),
        live.iter().map(key).collect::<Vec<_>>()
    );
    let after = node_events(&app, rec.id, 3).await;
    assert_eq!(after.len(), total - 3);
    assert_eq!(key(&after[0]), key(&replayed[3]));
    app.stop().await;
}

/// The node events of an ended mission's stream after node `after`.
async fn node_events(app: &TestApp, id: i64, after: u64) -> Vec<mdle_wire::doc::Event> {
    let mut stream = app.client.events_after(id, Some(after)).await.unwrap();
    let mut out = Vec::new();
    while let Some(ev) = stream.next().await {
        match ev.unwrap() {
            MissionEvent::Node(e) => out.push(*e),
            MissionEvent::Result(_) | MissionEvent::End => break,
            _ => {}
        }
    }
    out
}

/// Chromium: the page of a running mission with two machines moves both
/// robots live, each in its machine's colour (from the `progress` events
/// that name their machine).
#[tokio::test]
async fn the_live_page_moves_every_machine_in_its_colour() {
    let Some(b) = crate::webdriver::Browser::start().await else {
        return;
    };
    let app = TestApp::spawn().await;
    let spin = |name: &str, y: f64| {
        serde_json::json!({"name": name, "robot": {"model": "unicycle", "radius": 0.2},
            "start": [0, y, 0],
            "alphabet": {"name": name, "model": "unicycle",
                         "atoms": [{"name": "spin", "u": [0.5, 1], "xi": "true", "t": 1}]},
            "plan": [{"name": "p", "repeat": true, "t": 4000, "behaviors": [{"atom": "spin"}]}]})
    };
    let v = serde_json::json!({"name": "spin-two", "dt": 0.0005, "max_time": 4000,
        "world": {"name": "box", "obstacles": [{"type": "segment", "from": [-20, -20], "to": [20, -20]}]},
        "machines": [spin("a", 0.0), spin("b", 6.0)]});
    let id = app.client.submit(&doc(v), false, None).await.unwrap().id();
    app.wait_running(id).await;
    b.goto(&format!("{}/missions/{id}", app.client.base()))
        .await;
    b.wait_until(
        "return [...document.querySelectorAll('#picture .live-robot')].filter(r => r.getAttribute('cx') !== null).length === 2;",
        std::time::Duration::from_secs(30),
        "both machines drawn live",
    )
    .await;
    let fills = b
        .js(
            "return [...document.querySelectorAll('#picture .live-robot')].map(r => r.getAttribute('fill'));",
            serde_json::json!([]),
        )
        .await;
    let want: Vec<&str> = (0..2)
        .map(mdle_server::engine::svg::machine_color)
        .collect();
    assert_eq!(fills, serde_json::json!(want));
    app.client.cancel(id).await.unwrap();
    app.stop().await;
}

/// A live CIV change names `machine.behavior`: b's `hold` (a dummy atom on
/// `a.done`, while a drives for 2000 s) is inhibited while it runs, and a's
/// behavior of the same name runs on; an unknown `machine.behavior` is a 422.
#[tokio::test]
async fn a_live_civ_change_addresses_one_machines_behavior() {
    let app = TestApp::spawn().await;
    let one = |name: &str, atom: Value| {
        serde_json::json!({"name": name, "robot": {"model": "unicycle"}, "start": [0, 0, 0],
            "alphabet": {"name": name, "model": "unicycle", "atoms": [atom]},
            "plan": [{"name": "p", "behaviors": [{"name": "hold", "atoms": [{"atom": "x", "beta": 2000}]}]}]})
    };
    let v = serde_json::json!({"name": "live-civ", "dt": 0.0005, "max_time": 3000, "machines": [
        one("a", serde_json::json!({"name": "x", "u": [0, 1], "xi": "true", "t": 1})),
        one("b", serde_json::json!({"name": "x", "u": [0, 0], "xi": "a.done < 1", "t": 1}))]});
    let id = app.client.submit(&doc(v), false, None).await.unwrap().id();
    app.wait_running(id).await;
    let bad = app.client.civ(id, "c.hold", false).await.unwrap_err();
    assert!(matches!(bad, Error::Api { status: 422, .. }), "{bad}");
    app.client.civ(id, "b.hold", false).await.unwrap();
    // b ended, a still runs: wait for b's behavior event, then cancel.
    let mut stream = app.client.events(id).await.unwrap();
    let mut inhibited = None;
    while let Some(ev) = stream.next().await {
        if let MissionEvent::Node(e) = ev.unwrap() {
            if e.kind == NodeKind::Behavior && e.name == "hold" {
                inhibited = Some((e.machine.clone(), e.reason));
                break;
            }
        }
    }
    assert_eq!(
        inhibited,
        Some((Some("b".to_string()), mdle_wire::doc::Reason::Inhibited))
    );
    app.client.cancel(id).await.unwrap();
    let r = app.wait_final(id, std::time::Duration::from_secs(60)).await;
    let a = r.machines.iter().find(|m| m.name == "a").unwrap();
    let ha = a
        .events
        .iter()
        .find(|e| e.kind == NodeKind::Behavior)
        .unwrap();
    assert_ne!(ha.reason, mdle_wire::doc::Reason::Inhibited);
    app.stop().await;
}

/// examples/machines/crossing.json over HTTP: two PNMR machines cross a
/// field toward each other's start; both reach their goals (each final
/// state within its goal disk, computed here), and each machine's result
/// carries its planner's report, read back from the store.
#[tokio::test]
async fn two_pnmr_machines_cross_over_http() {
    let app = TestApp::spawn().await;
    let text = std::fs::read_to_string(examples_dir().join("machines/crossing.json")).unwrap();
    let d: MissionDoc = serde_json::from_str(&text).unwrap();
    let r = app
        .client
        .submit(&d, true, None)
        .await
        .unwrap()
        .finished()
        .unwrap();
    assert_eq!(r.status, MissionStatus::Succeeded, "{:?}", r.message);
    assert_eq!(r.outcome, Some(Outcome::GoalReached), "{:?}", r.message);
    Spec::load()
        .validate_named("MissionResult", &serde_json::to_value(&r).unwrap())
        .unwrap();
    let back = app.client.mission(r.id).await.unwrap();
    assert_eq!(back.machines.len(), 2);
    for (md, m) in d.machines.as_ref().unwrap().iter().zip(&back.machines) {
        assert_eq!(m.name, md.name);
        assert_eq!(m.outcome, Some(Outcome::GoalReached), "{}", m.name);
        let g = md.goal.as_ref().unwrap();
        let dist = (m.final_state[0] - g.x).hypot(m.final_state[1] - g.y);
        assert!(dist <= g.radius, "{}: {dist} from its goal", m.name);
        let report = m.planner.as_ref().expect("its planner report");
        assert_eq!(report.outcome, Some(Outcome::GoalReached));
        assert!(!report.partial_plans.is_empty());
        // The bank rule judged this machine's generated partial plans.
        let prefix = format!("{}.", m.name);
        assert!(
            back.bank_log.iter().any(|l| l.name.starts_with(&prefix)),
            "{}",
            m.name
        );
    }
    app.stop().await;
}
