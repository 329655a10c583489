//! Storage that scales with the work (docs/limits.md, "Storage"): deleting
//! missions through the API, what stays of them, the retention sweeper and
//! the sizes in `/healthz` and `/metrics`.

use crate::helpers::{example, long_mission, small_mission, test_config, TestApp};
use mdle_client::client::Client;
use mdle_server::store::Retention;
use mdle_server::Config;
use mdle_wire::api::{BankQuery, MissionStatus, ReplayRequest};
use mdle_wire::doc::DecisionReason;
use reqwest::Method;
use std::time::Duration;

/// Status and error code of a raw request.
async fn answer(c: &Client, method: Method, path: &str) -> (u16, String) {
    let r = c.raw(method, path, None, Vec::new()).await.unwrap();
    let code = r.json()["error"]["code"].as_str().unwrap_or("").to_string();
    (r.status, code)
}

/// A deleted mission answers 410 `gone` (its result, events and picture),
/// a second delete 410, an unknown id 404; the entries it promoted stay,
/// name it, keep their bank log lines (its other lines go) and replay.
#[tokio::test]
async fn a_deleted_mission_is_gone_and_its_bank_knowledge_stays() {
    let app = TestApp::spawn().await;
    let c = &app.client;
    let r = c
        .submit(&example("wander-gamma1.json"), true, None)
        .await
        .unwrap()
        .finished()
        .unwrap();
    assert!(!r.promoted.is_empty(), "the example promotes entries");
    let log = c.bank_log(r.id, Some(500), None).await.unwrap();
    c.delete_mission(r.id).await.unwrap();
    let path = format!("/v1/missions/{}", r.id);
    assert_eq!(answer(c, Method::GET, &path).await, (410, "gone".into()));
    for sub in ["events", "trajectory.svg"] {
        let (status, code) = answer(c, Method::GET, &format!("{path}/{sub}")).await;
        assert_eq!((status, code.as_str()), (410, "gone"), "{sub}");
    }
    assert_eq!(answer(c, Method::DELETE, &path).await, (410, "gone".into()));
    let unknown = format!("/v1/missions/{}", r.id + 1000);
    assert_eq!(
        answer(c, Method::DELETE, &unknown).await,
        (404, "not_found".into())
    );
    assert_eq!(
        answer(c, Method::DELETE, "/v1/missions/0").await.0,
        404,
        "ids start at 1"
    );
    assert!(c.missions(None, None, None).await.unwrap().items.is_empty());
    let own: Vec<i64> = r.promoted.iter().map(|e| e.id).collect();
    let kept: Vec<_> = log
        .items
        .iter()
        .filter(|l| {
            l.reason == DecisionReason::Promoted || l.entry_id.is_some_and(|e| own.contains(&e))
        })
        .cloned()
        .collect();
    assert!(!kept.is_empty());
    assert_eq!(c.bank_log(r.id, Some(500), None).await.unwrap().items, kept);
    for promoted in &r.promoted {
        let entry = c.bank_entry(promoted.id).await.unwrap();
        assert_eq!(entry.source_mission, r.id);
        let replay = c
            .replay(entry.id, &ReplayRequest::default(), true)
            .await
            .unwrap()
            .finished()
            .unwrap();
        assert_eq!(replay.status, MissionStatus::Succeeded);
        assert!(c.bank_svg(entry.id).await.unwrap().starts_with("<svg"));
    }
    let bank = c.bank(&BankQuery::default()).await.unwrap();
    assert_eq!(bank.items.len(), r.promoted.len());
    app.stop().await;
}

/// A queued or running mission is not deleted (409 `still_running`); once
/// cancelled it is.
#[tokio::test]
async fn a_running_mission_is_not_deleted() {
    let app = TestApp::spawn().await;
    let c = &app.client;
    let id = c
        .submit(&long_mission(50_000.0), false, None)
        .await
        .unwrap()
        .id();
    app.wait_running(id).await;
    let e = c.delete_mission(id).await.unwrap_err();
    assert_eq!((e.status(), e.code()), (Some(409), Some("still_running")));
    c.cancel(id).await.unwrap();
    app.wait_final(id, Duration::from_secs(30)).await;
    c.delete_mission(id).await.unwrap();
    app.stop().await;
}

/// With a token configured, a delete without it is refused (401).
#[tokio::test]
async fn a_delete_needs_the_write_token() {
    let app = TestApp::spawn_with(Config {
        token: Some("s3cret".into()),
        ..test_config()
    })
    .await;
    let writer = app.client.clone().with_token(Some("s3cret".into()));
    let id = writer
        .submit(&small_mission(), true, None)
        .await
        .unwrap()
        .id();
    let e = app.client.delete_mission(id).await.unwrap_err();
    assert_eq!(e.status(), Some(401));
    assert!(app.client.mission(id).await.is_ok(), "not deleted");
    writer.delete_mission(id).await.unwrap();
    app.stop().await;
}

/// `--retain-missions 2`: the sweeper deletes all but the newest two, and
/// `/healthz` and `/metrics` say what is stored.
#[tokio::test]
async fn the_sweeper_keeps_the_newest_missions() {
    let app = TestApp::spawn_with(Config {
        retention: Retention {
            max_age_s: None,
            max_missions: Some(2),
        },
        sweep_interval: Duration::from_millis(50),
        ..test_config()
    })
    .await;
    let c = &app.client;
    let mut ids = Vec::new();
    for _ in 0..5 {
        ids.push(c.submit(&small_mission(), true, None).await.unwrap().id());
    }
    let mut kept = Vec::new();
    for _ in 0..200 {
        kept = c.missions(None, None, None).await.unwrap().items;
        if kept.len() == 2 {
            break;
        }
        tokio::time::sleep(Duration::from_millis(25)).await;
    }
    let kept: Vec<i64> = kept.iter().map(|m| m.id).collect();
    assert_eq!(kept, vec![ids[4], ids[3]]);
    for id in &ids[..3] {
        assert_eq!(c.mission(*id).await.unwrap_err().status(), Some(410));
    }
    let storage = c
        .health()
        .await
        .unwrap()
        .storage
        .expect("storage in /healthz");
    assert_eq!((storage.missions, storage.deleted_missions), (2, 3));
    assert_eq!(storage.retain_missions, Some(2));
    assert!(storage.database_bytes > 0);
    let metrics = c
        .raw(Method::GET, "/metrics", None, Vec::new())
        .await
        .unwrap();
    let text = String::from_utf8(metrics.body).unwrap();
    assert!(text.contains("\nmdle_missions_deleted 3\n"), "{text}");
    assert!(text.contains("\nmdle_missions_stored 2\n"), "{text}");
    assert!(text.contains("\nmdle_database_bytes "), "{text}");
    assert!(text.contains("\nmdle_bytes_per_mission "), "{text}");
    app.stop().await;
}

/// A mission's result whose stored blob was damaged answers 500 (logged
/// with its id); the server stays up and other missions still read.
#[tokio::test]
async fn a_corrupt_result_answers_500_and_the_server_stays_up() {
    let path = std::env::temp_dir().join(format!("mdle-e2e-corrupt-{}.db", std::process::id()));
    let url = format!("sqlite://{}", path.display());
    let app = TestApp::spawn_with(Config {
        database_url: url,
        ..test_config()
    })
    .await;
    let c = &app.client;
    let good = c.submit(&small_mission(), true, None).await.unwrap().id();
    let bad = c.submit(&small_mission(), true, None).await.unwrap().id();
    {
        use sqlx::ConnectOptions;
        let mut conn = sqlx::sqlite::SqliteConnectOptions::new()
            .filename(&path)
            .connect()
            .await
            .unwrap();
        sqlx::query("UPDATE missions SET parts = X'4D445A3128B52FFD00' WHERE id = $1")
            .bind(bad)
            .execute(&mut conn)
            .await
            .unwrap();
    }
    let path_of = format!("/v1/missions/{bad}");
    assert_eq!(
        answer(c, Method::GET, &path_of).await,
        (500, "internal".into())
    );
    assert!(c.health().await.is_ok());
    assert!(c.mission(good).await.is_ok());
    // A damaged mission can still be deleted.
    c.delete_mission(bad).await.unwrap();
    app.stop().await;
    for suffix in ["", "-wal", "-shm"] {
        let _ = std::fs::remove_file(format!("{}{suffix}", path.display()));
    }
}
