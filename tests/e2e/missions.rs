//! Missions over HTTP: the examples, idempotency, pagination, auth, SSE, CIV,
//! cancellation and a full queue.

use crate::helpers::{example, examples_dir, long_mission, small_mission, test_config, TestApp};
use crate::schema::Spec;
use futures::StreamExt;
use mdle_client::client::{MissionEvent, Submitted};
use mdle_server::Config;
use mdle_wire::api::MissionStatus;
use mdle_wire::doc::{Outcome, WorldDoc};
use reqwest::Method;
use std::time::Duration;

#[tokio::test]
async fn every_example_runs_to_an_end() {
    let app = TestApp::spawn().await;
    let spec = Spec::load();
    let mut names: Vec<_> = std::fs::read_dir(examples_dir())
        .unwrap()
        .filter_map(|e| e.ok())
        .map(|e| e.file_name().to_string_lossy().to_string())
        .filter(|n| n.ends_with(".json"))
        .collect();
    names.sort();
    assert!(names.len() >= 6, "examples missing: {names:?}");
    for name in names {
        let doc = example(&name);
        let r = app
            .client
            .submit(&doc, true, None)
            .await
            .unwrap_or_else(|e| panic!("{name}: {e}"))
            .finished()
            .unwrap_or_else(|| panic!("{name}: did not end within the wait"));
        assert!(r.status.is_final(), "{name}: {:?}", r.status);
        let v = serde_json::to_value(&r).unwrap();
        spec.validate_named("MissionResult", &v)
            .unwrap_or_else(|e| panic!("{name}: result does not match the schema: {e}"));
        if name.starts_with("pnmr-") {
            assert_eq!(
                r.outcome,
                Some(Outcome::GoalReached),
                "{name}: {:?}",
                r.message
            );
            continue;
        }
        assert_eq!(
            r.status,
            MissionStatus::Succeeded,
            "{name}: {:?}",
            r.message
        );
        assert!(
            matches!(r.outcome, Some(Outcome::Completed)),
            "{name}: {:?}",
            r.outcome
        );
        assert!(!r.events.is_empty() && !r.trajectory.is_empty(), "{name}");
        let svg = app.client.mission_svg(r.id).await.unwrap();
        assert!(svg.contains("<svg"), "{name}: not an SVG");
    }
    app.stop().await;
}

#[tokio::test]
async fn pnmr_reaches_its_goal() {
    let app = TestApp::spawn().await;
    let r = app
        .client
        .submit(&example("pnmr-field.json"), true, None)
        .await
        .unwrap()
        .finished()
        .unwrap();
    assert_eq!(r.outcome, Some(Outcome::GoalReached), "{:?}", r.message);
    app.stop().await;
}

#[tokio::test]
async fn gamma1_completes_at_600() {
    let app = TestApp::spawn().await;
    let r = app
        .client
        .submit(&example("wander-gamma1.json"), true, None)
        .await
        .unwrap()
        .finished()
        .unwrap();
    assert_eq!(r.status, MissionStatus::Succeeded);
    assert_eq!(r.outcome, Some(Outcome::Completed));
    assert!((r.final_time - 600.0).abs() < 1e-6, "{}", r.final_time);
    let p = r.performance.unwrap();
    // Γ1 as written: two scaled atoms, T = 600 (the partial plan's timer), Θ = T + τ|Γ|.
    assert_eq!(p.length, 2);
    assert!((p.theta - (p.duration + p.tau * p.length as f64)).abs() < 1e-9);
    app.stop().await;
}

#[tokio::test]
async fn idempotency_key_returns_the_first_submission() {
    let app = TestApp::spawn().await;
    let doc = small_mission();
    let a = app.client.submit(&doc, false, Some("key-1")).await.unwrap();
    let b = app.client.submit(&doc, false, Some("key-1")).await.unwrap();
    assert_eq!(a.id(), b.id());
    let c = app.client.submit(&doc, true, Some("key-1")).await.unwrap();
    assert_eq!(c.id(), a.id());
    assert!(
        matches!(c, Submitted::Finished(_)),
        "wait on a retry waits for the first"
    );
    let page = app.client.missions(None, None, None).await.unwrap();
    assert_eq!(page.items.len(), 1, "a retry stored a duplicate");
    // The same key with another document is a conflict, not a silent replay.
    let mut other = doc.clone();
    other.name = "other".into();
    let e = app
        .client
        .submit(&other, false, Some("key-1"))
        .await
        .unwrap_err();
    assert_eq!(e.status(), Some(409));
    assert_eq!(e.code(), Some("idempotency_mismatch"));
    // Another key is another mission.
    let d = app.client.submit(&doc, false, Some("key-2")).await.unwrap();
    assert_ne!(d.id(), a.id());
    app.stop().await;
}

#[tokio::test]
async fn lists_paginate_without_gaps_or_repeats() {
    let app = TestApp::spawn().await;
    let mut created = Vec::new();
    for i in 0..7 {
        let w = WorldDoc {
            name: format!("w{i}"),
            description: None,
            obstacles: vec![],
        };
        created.push(app.client.create_world(&w).await.unwrap().id);
    }
    let mut seen = Vec::new();
    let mut cursor: Option<String> = None;
    let mut pages = 0;
    loop {
        let page = app.client.worlds(Some(3), cursor.as_deref()).await.unwrap();
        pages += 1;
        assert!(page.items.len() <= 3);
        seen.extend(page.items.iter().map(|w| w.id));
        match page.next {
            Some(n) => cursor = Some(n),
            None => break,
        }
    }
    assert_eq!(pages, 3);
    assert_eq!(seen, created);
    // Missions: newest first, status filter.
    let mut ids = Vec::new();
    for _ in 0..5 {
        ids.push(
            app.client
                .submit(&small_mission(), true, None)
                .await
                .unwrap()
                .id(),
        );
    }
    let first = app.client.missions(None, Some(2), None).await.unwrap();
    assert_eq!(
        first.items.iter().map(|m| m.id).collect::<Vec<_>>(),
        vec![ids[4], ids[3]]
    );
    let second = app
        .client
        .missions(None, Some(2), first.next.as_deref())
        .await
        .unwrap();
    assert_eq!(
        second.items.iter().map(|m| m.id).collect::<Vec<_>>(),
        vec![ids[2], ids[1]]
    );
    let queued = app
        .client
        .missions(Some(MissionStatus::Queued), None, None)
        .await
        .unwrap();
    assert!(queued.items.is_empty());
    let done = app
        .client
        .missions(Some(MissionStatus::Succeeded), Some(500), None)
        .await
        .unwrap();
    assert_eq!(done.items.len(), 5);
    assert!(done.next.is_none());
    app.stop().await;
}

#[tokio::test]
async fn writes_need_the_token_reads_do_not() {
    let app = TestApp::spawn_with(Config {
        token: Some("s3cret".into()),
        ..test_config()
    })
    .await;
    let w = WorldDoc {
        name: "w".into(),
        description: None,
        obstacles: vec![],
    };
    let e = app.client.create_world(&w).await.unwrap_err();
    assert_eq!(e.status(), Some(401));
    assert_eq!(e.code(), Some("unauthorized"));
    let wrong = app.client.clone().with_token(Some("guess".into()));
    assert_eq!(
        wrong.create_world(&w).await.unwrap_err().status(),
        Some(401)
    );
    let e = app
        .client
        .submit(&small_mission(), false, None)
        .await
        .unwrap_err();
    assert_eq!(e.status(), Some(401));
    let authed = app.client.clone().with_token(Some("s3cret".into()));
    let stored = authed.create_world(&w).await.unwrap();
    // Reads stay open.
    assert_eq!(app.client.world(stored.id).await.unwrap().document, w);
    app.client.health().await.unwrap();
    app.stop().await;
}

#[tokio::test]
async fn events_stream_while_running_and_replay_after() {
    let app = TestApp::spawn().await;
    let sub = app
        .client
        .submit(&example("wander-gamma1.json"), false, None)
        .await
        .unwrap();
    assert_eq!(sub.status(), MissionStatus::Queued);
    let mut events = app.client.events(sub.id()).await.unwrap();
    let (mut nodes, mut result, mut ended) = (0, None, false);
    while let Some(ev) = tokio::time::timeout(Duration::from_secs(60), events.next())
        .await
        .expect("event stream stalled")
    {
        match ev.unwrap() {
            MissionEvent::Node(_) => nodes += 1,
            MissionEvent::Result(r) => result = Some(r),
            MissionEvent::End => {
                ended = true;
                break;
            }
            _ => {}
        }
    }
    assert!(ended, "no end event");
    let result = result.expect("no result event");
    assert!(result.status.is_final());
    assert!(nodes <= result.events.len());
    // A finished mission replays its stored events.
    let mut replay = app.client.events(sub.id()).await.unwrap();
    let mut replayed = 0;
    let mut replay_ended = false;
    while let Some(ev) = replay.next().await {
        match ev.unwrap() {
            MissionEvent::Node(_) => replayed += 1,
            MissionEvent::End => {
                replay_ended = true;
                break;
            }
            _ => {}
        }
    }
    assert!(replay_ended);
    assert_eq!(replayed, result.events.len());
    app.stop().await;
}

#[tokio::test]
async fn civ_and_cancel_act_on_a_running_mission() {
    let app = TestApp::spawn().await;
    let id = app
        .client
        .submit(&long_mission(50_000.0), false, None)
        .await
        .unwrap()
        .id();
    app.wait_running(id).await;
    let r = app.client.civ(id, "spinning", false).await.unwrap();
    assert_eq!(r.id, id);
    let r = app.wait_final(id, Duration::from_secs(30)).await;
    // Inhibiting the only behavior ends it (level 1, `inhibited`), and with it the plan.
    assert_eq!(r.status, MissionStatus::Succeeded, "{:?}", r.message);
    assert!(
        r.events
            .iter()
            .any(|e| e.name == "spinning" && e.reason == mdle_wire::doc::Reason::Inhibited),
        "no inhibited event"
    );
    assert!(r.final_time < 50_000.0);
    // CIV on a finished mission is a conflict.
    let e = app.client.civ(id, "spinning", true).await.unwrap_err();
    assert_eq!(e.status(), Some(409));
    assert_eq!(e.code(), Some("not_running"));
    // Cancel a running one.
    let id = app
        .client
        .submit(&long_mission(50_000.0), false, None)
        .await
        .unwrap()
        .id();
    app.wait_running(id).await;
    app.client.cancel(id).await.unwrap();
    let r = app.wait_final(id, Duration::from_secs(30)).await;
    assert_eq!(r.status, MissionStatus::Cancelled);
    assert_eq!(r.outcome, Some(Outcome::Cancelled));
    let e = app.client.cancel(id).await.unwrap_err();
    assert_eq!(e.status(), Some(409));
    app.stop().await;
}

#[tokio::test]
async fn a_full_queue_answers_503_with_retry_after() {
    let app = TestApp::spawn_with(Config {
        workers: 1,
        queue_capacity: 1,
        ..test_config()
    })
    .await;
    let running = app
        .client
        .submit(&long_mission(50_000.0), false, None)
        .await
        .unwrap()
        .id();
    app.wait_running(running).await;
    let queued = app
        .client
        .submit(&long_mission(50_000.0), false, None)
        .await
        .unwrap()
        .id();
    let body = serde_json::to_vec(&small_mission()).unwrap();
    let r = app
        .client
        .raw(Method::POST, "/v1/missions", Some("application/json"), body)
        .await
        .unwrap();
    assert_eq!(r.status, 503, "{}", String::from_utf8_lossy(&r.body));
    assert_eq!(r.json()["error"]["code"], "queue_full");
    assert!(r.retry_after.is_some(), "no Retry-After");
    // The refused submission was not stored.
    assert_eq!(
        app.client
            .missions(None, None, None)
            .await
            .unwrap()
            .items
            .len(),
        2
    );
    // Cancelling the queued one frees the slot at once.
    let c = app.client.cancel(queued).await.unwrap();
    assert_eq!(c.status, mdle_wire::api::CancelState::Cancelled);
    // A running one: the answer says what will happen.
    let c = app.client.cancel(running).await.unwrap();
    assert_eq!(c.status, mdle_wire::api::CancelState::Cancelling);
    app.wait_final(running, Duration::from_secs(30)).await;
    let r = app
        .client
        .submit(&small_mission(), true, None)
        .await
        .unwrap();
    assert_eq!(r.status(), MissionStatus::Succeeded);
    app.stop().await;
}

#[tokio::test]
async fn stored_world_and_alphabet_are_used_by_id() {
    let app = TestApp::spawn().await;
    let mut doc = example("wander-gamma1.json");
    let world = app
        .client
        .create_world(doc.world.as_ref().unwrap())
        .await
        .unwrap();
    let alphabet = app
        .client
        .create_alphabet(doc.alphabet.as_ref().unwrap())
        .await
        .unwrap();
    assert_eq!(app.client.alphabet(alphabet.id).await.unwrap(), alphabet);
    assert_eq!(
        app.client.alphabets(None, None).await.unwrap().items,
        vec![alphabet.clone()]
    );
    doc.world = None;
    doc.world_id = Some(world.id);
    doc.alphabet = None;
    doc.alphabet_id = Some(alphabet.id);
    let r = app
        .client
        .submit(&doc, true, None)
        .await
        .unwrap()
        .finished()
        .unwrap();
    assert_eq!(r.outcome, Some(Outcome::Completed), "{:?}", r.message);
    assert_eq!(r.world_id, Some(world.id));
    assert_eq!(r.alphabet_id, Some(alphabet.id));
    assert!(r
        .promoted
        .iter()
        .all(|e| e.world_id == Some(world.id) && e.alphabet_id == Some(alphabet.id)));
    let svg = app.client.mission_svg(r.id).await.unwrap();
    assert!(svg.contains("<svg"));
    app.stop().await;
}

/// Concurrent submissions are stored together by the insert batcher: each
/// answer must carry the id of its own document, on a file database as on the
/// in-memory one.
#[tokio::test]
async fn concurrent_submissions_each_get_their_own_row() {
    let (path, url) = crate::helpers::temp_db("batch");
    for database_url in ["sqlite::memory:".to_string(), url] {
        let app = TestApp::spawn_with(Config {
            database_url,
            queue_capacity: 1000,
            ..test_config()
        })
        .await;
        let submissions = (0..64).map(|i| {
            let client = app.client.clone();
            async move {
                let mut doc = small_mission();
                doc.name = format!("batch-{i}");
                let answer = client.submit(&doc, false, None).await.unwrap();
                (doc.name, answer.id())
            }
        });
        let answers = futures::future::join_all(submissions).await;
        let mut ids: Vec<i64> = answers.iter().map(|(_, id)| *id).collect();
        ids.sort_unstable();
        ids.dedup();
        assert_eq!(ids.len(), 64, "every submission got its own id");
        for (name, id) in &answers {
            let stored = app.client.mission(*id).await.unwrap();
            assert_eq!(&stored.name, name, "mission {id}");
            assert_eq!(&stored.document.name, name, "mission {id}");
        }
        app.stop().await;
    }
    crate::helpers::remove_db(&path);
}

/// The paper's Γ2 with its range sensor continuous (no `rate`) chatters at the
/// wall: over HTTP it ends `zeno` at once, with a small stored result, a
/// message naming the chattering atoms, and nothing promoted.
#[tokio::test]
async fn the_continuous_gamma2_ends_zeno_over_http_with_a_small_result() {
    let app = TestApp::spawn().await;
    let mut v = crate::helpers::example_json("wander-gamma2.json");
    v["robot"]["sensors"][0]
        .as_object_mut()
        .unwrap()
        .remove("rate");
    let doc: mdle_wire::doc::MissionDoc = serde_json::from_value(v).unwrap();
    let r = app
        .client
        .submit(&doc, true, None)
        .await
        .unwrap()
        .finished()
        .expect("it ends within the wait");
    assert_eq!(r.outcome, Some(Outcome::Zeno), "{:?}", r.message);
    let msg = r.message.clone().unwrap_or_default();
    assert!(
        msg.contains("forward") && msg.contains("turn_while_blocked") && msg.contains("t = 3.8"),
        "{msg}"
    );
    assert!(r.events.len() < 2000, "{} events stored", r.events.len());
    assert!(r.promoted.is_empty());
    // The ended nodes are judged and refused `zeno` (an empty log would pass
    // the `all` below without judging anything).
    assert!(!r.bank_log.is_empty(), "no decision logged");
    assert!(r
        .bank_log
        .iter()
        .all(|d| d.reason == mdle_wire::doc::DecisionReason::Zeno));
    app.stop().await;
}

/// Progress events name the atom running now (the web pages show it).
#[tokio::test]
async fn progress_events_name_the_running_atom() {
    let app = TestApp::spawn().await;
    let sub = app
        .client
        .submit(&long_mission(100_000.0), false, None)
        .await
        .unwrap();
    app.wait_running(sub.id()).await;
    let mut events = app.client.events(sub.id()).await.unwrap();
    let mut atom = None;
    while let Some(ev) = tokio::time::timeout(Duration::from_secs(30), events.next())
        .await
        .expect("event stream stalled")
    {
        if let MissionEvent::Progress(p) = ev.unwrap() {
            atom = Some(p.atom);
            break;
        }
    }
    assert_eq!(atom.as_deref(), Some("turn"));
    app.client.cancel(sub.id()).await.unwrap();
    app.stop().await;
}
