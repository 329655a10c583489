//! What operators and HTTP clients expect (docs/http.md, "Operations" and
//! "Conventions"): metrics, request ids, compression, `include=`, entity
//! tags, CORS, event ids with a backlog, the live CIV's names, cancel's
//! answer, the bearer scheme in any case, bodies that must be objects, the
//! bank log by pages.

use crate::helpers::{small_mission, test_config, TestApp};
use futures::StreamExt;
use mdle_client::client::MissionEvent;
use mdle_server::Config;
use mdle_wire::api::{MissionStatus, Page, ResultPart};
use mdle_wire::doc::MissionDoc;
use std::time::Duration;

fn http() -> reqwest::Client {
    reqwest::Client::new()
}

async fn metrics(app: &TestApp) -> String {
    http()
        .get(format!("{}/metrics", app.client.base()))
        .send()
        .await
        .unwrap()
        .text()
        .await
        .unwrap()
}

/// The value of one sample line `name{labels} value`.
fn sample(text: &str, series: &str) -> Option<f64> {
    text.lines()
        .find_map(|l| l.strip_prefix(series)?.strip_prefix(' ')?.parse().ok())
}

/// A mission whose atoms end every simulated second for `secs` seconds, at
/// a step small enough that it runs for a while in a debug build.
fn ticking(secs: f64) -> MissionDoc {
    serde_json::from_value(serde_json::json!({
        "name": "ticking",
        "robot": {"model": "unicycle", "radius": 0, "sensors": []},
        "start": [0, 0, 0],
        "alphabet": {"name": "a", "model": "unicycle",
                     "atoms": [{"name": "turn", "u": [0, 1], "xi": "true", "t": 1}]},
        "plan": [{"name": "p", "behaviors": [
            {"name": "spinning", "repeat": true, "t": secs, "atoms": [{"atom": "turn"}]}]}],
        "dt": 0.0002,
        "max_time": secs,
        "bank": "off"
    }))
    .unwrap()
}

#[tokio::test]
async fn metrics_count_requests_missions_steps_and_queue() {
    let app = TestApp::spawn_with(Config {
        queue_capacity: 7,
        ..test_config()
    })
    .await;
    let base = app.client.base().to_string();
    // TestApp polled /healthz until it answered: count from a fresh line.
    let before = metrics(&app).await;
    let h0 = sample(
        &before,
        "mdle_http_requests_total{method=\"GET\",route=\"/healthz\",status=\"200\"}",
    )
    .unwrap_or(0.0);
    for _ in 0..3 {
        app.client.health().await.unwrap();
    }
    let missing = http()
        .get(format!("{base}/v1/missions/999"))
        .send()
        .await
        .unwrap();
    assert_eq!(missing.status(), 404);
    let r = app
        .client
        .submit(&small_mission(), true, None)
        .await
        .unwrap()
        .finished()
        .unwrap();
    assert_eq!(r.status, MissionStatus::Succeeded);
    let m = metrics(&app).await;
    assert_eq!(
        sample(
            &m,
            "mdle_http_requests_total{method=\"GET\",route=\"/healthz\",status=\"200\"}"
        ),
        Some(h0 + 3.0),
        "{m}"
    );
    assert_eq!(
        sample(
            &m,
            "mdle_http_requests_total{method=\"GET\",route=\"/v1/missions/{id}\",status=\"404\"}"
        ),
        Some(1.0),
        "{m}"
    );
    assert_eq!(
        sample(
            &m,
            "mdle_http_requests_total{method=\"POST\",route=\"/v1/missions\",status=\"200\"}"
        ),
        Some(1.0),
        "{m}"
    );
    // The +Inf bucket of a route counts all its requests.
    assert_eq!(
        sample(
            &m,
            "mdle_http_request_duration_seconds_bucket{method=\"GET\",route=\"/v1/missions/{id}\",le=\"+Inf\"}"
        ),
        Some(1.0)
    );
    assert_eq!(
        sample(
            &m,
            "mdle_missions{status=\"succeeded\",outcome=\"completed\"}"
        ),
        Some(1.0),
        "{m}"
    );
    assert_eq!(sample(&m, "mdle_queue_capacity"), Some(7.0));
    assert_eq!(sample(&m, "mdle_queue_depth"), Some(0.0));
    assert_eq!(sample(&m, "mdle_workers"), Some(2.0));
    assert_eq!(sample(&m, "mdle_workers_busy"), Some(0.0));
    // One atom of T = 1 s at dt = 0.01: 100 steps, 1 simulated second.
    assert_eq!(sample(&m, "mdle_simulated_steps_total"), Some(100.0));
    assert_eq!(sample(&m, "mdle_simulated_seconds_total"), Some(1.0));
    assert_eq!(sample(&m, "mdle_database_up"), Some(1.0));
    app.stop().await;
}

#[tokio::test]
async fn request_ids_are_echoed_or_made_and_health_says_the_database_answers() {
    let app = TestApp::spawn().await;
    let url = format!("{}/healthz", app.client.base());
    let r = http()
        .get(&url)
        .header("x-request-id", "trace-42")
        .send()
        .await
        .unwrap();
    assert_eq!(r.headers()["x-request-id"], "trace-42");
    let a = http().get(&url).send().await.unwrap();
    let b = http().get(&url).send().await.unwrap();
    let (a, b) = (
        a.headers()["x-request-id"].to_str().unwrap().to_string(),
        b.headers()["x-request-id"].to_str().unwrap().to_string(),
    );
    assert!(!a.is_empty());
    assert_ne!(a, b);
    // An unusable id (a space) is replaced, not echoed.
    let r = http()
        .get(&url)
        .header("x-request-id", "two words")
        .send()
        .await
        .unwrap();
    assert_ne!(r.headers()["x-request-id"], "two words");
    // Errors carry it too.
    let r = http()
        .get(format!("{}/nowhere", app.client.base()))
        .header("x-request-id", "e-1")
        .send()
        .await
        .unwrap();
    assert_eq!(r.status(), 404);
    assert_eq!(r.headers()["x-request-id"], "e-1");
    assert_eq!(app.client.health().await.unwrap().database, "ok");
    let ready = http()
        .get(format!("{}/readyz", app.client.base()))
        .send()
        .await
        .unwrap();
    assert_eq!(ready.status(), 200);
    app.stop().await;
}

#[tokio::test]
async fn include_etag_compression_and_bank_log_pages() {
    let app = TestApp::spawn().await;
    let base = app.client.base().to_string();
    let mut doc = serde_json::to_value(small_mission()).unwrap();
    doc["bank"] = "append".into();
    let doc: MissionDoc = serde_json::from_value(doc).unwrap();
    let r = app
        .client
        .submit(&doc, true, None)
        .await
        .unwrap()
        .finished()
        .unwrap();
    let id = r.id;
    // The one-atom plan gives the bank rule two nodes to judge (the atomic
    // behavior and its partial plan).
    let log_len = r.bank_log.len();
    assert!(log_len >= 2, "{:?}", r.bank_log);
    assert_eq!(r.bank_summary.values().sum::<i64>(), log_len as i64);

    // include=: only the parts named.
    let get = |q: &str| http().get(format!("{base}/v1/missions/{id}{q}")).send();
    let all: serde_json::Value = get("").await.unwrap().json().await.unwrap();
    for part in ["events", "trajectory", "promoted", "bank_log"] {
        assert!(all.get(part).is_some(), "{part} sent by default");
    }
    let none: serde_json::Value = get("?include=").await.unwrap().json().await.unwrap();
    for part in ["events", "trajectory", "planner", "promoted", "bank_log"] {
        assert!(none.get(part).is_none(), "{part} left out: {none}");
    }
    assert_eq!(none["status"], "succeeded");
    let some: serde_json::Value = get("?include=events").await.unwrap().json().await.unwrap();
    assert!(some.get("events").is_some() && some.get("trajectory").is_none());
    let bad = get("?include=everything").await.unwrap();
    assert_eq!(bad.status(), 400);
    // The client reads a trimmed result.
    let trimmed = app
        .client
        .mission_with(id, &[ResultPart::Events])
        .await
        .unwrap();
    assert!(trimmed.trajectory.is_empty() && !trimmed.events.is_empty());

    // ETag: the same answer, then 304 with it.
    let first = get("").await.unwrap();
    let tag = first.headers()["etag"].to_str().unwrap().to_string();
    assert_eq!(first.headers()["cache-control"], "no-cache");
    let again = http()
        .get(format!("{base}/v1/missions/{id}"))
        .header("if-none-match", &tag)
        .send()
        .await
        .unwrap();
    assert_eq!(again.status(), 304);
    assert!(again.bytes().await.unwrap().is_empty());
    let other = http()
        .get(format!("{base}/v1/missions/{id}"))
        .header("if-none-match", "W/\"0000000000000000-1\"")
        .send()
        .await
        .unwrap();
    assert_eq!(other.status(), 200);
    // A bank entry too.
    let entry = r.promoted.first().expect("a promoted entry").id;
    let e = http()
        .get(format!("{base}/v1/bank/{entry}"))
        .send()
        .await
        .unwrap();
    let etag = e.headers()["etag"].to_str().unwrap().to_string();
    let e = http()
        .get(format!("{base}/v1/bank/{entry}"))
        .header("if-none-match", &etag)
        .send()
        .await
        .unwrap();
    assert_eq!(e.status(), 304);

    // gzip and br when asked, not otherwise.
    for enc in ["gzip", "br"] {
        let z = http()
            .get(format!("{base}/v1/missions/{id}"))
            .header("accept-encoding", enc)
            .send()
            .await
            .unwrap();
        assert_eq!(z.headers()["content-encoding"], enc);
    }
    let plain = get("").await.unwrap();
    assert!(plain.headers().get("content-encoding").is_none());

    // The bank log by pages of one: every decision once, in order.
    let mut seen = Vec::new();
    let mut cursor: Option<String> = None;
    for _ in 0..100 {
        let page: Page<mdle_wire::api::BankLogRow> = app
            .client
            .bank_log(id, Some(1), cursor.as_deref())
            .await
            .unwrap();
        assert!(page.items.len() <= 1);
        seen.extend(page.items.iter().map(|r| r.id));
        cursor = page.next;
        if cursor.is_none() {
            break;
        }
    }
    let expected: Vec<i64> = r.bank_log.iter().map(|r| r.id).collect();
    assert_eq!(seen, expected);
    app.stop().await;
}

#[tokio::test]
async fn cors_is_off_by_default_and_on_for_configured_origins() {
    let app = TestApp::spawn().await;
    let r = http()
        .get(format!("{}/healthz", app.client.base()))
        .header("origin", "https://app.example")
        .send()
        .await
        .unwrap();
    assert!(r.headers().get("access-control-allow-origin").is_none());
    app.stop().await;

    let app = TestApp::spawn_with(Config {
        cors_origins: vec!["https://app.example".into()],
        ..test_config()
    })
    .await;
    let url = format!("{}/v1/missions", app.client.base());
    let pre = http()
        .request(reqwest::Method::OPTIONS, &url)
        .header("origin", "https://app.example")
        .header("access-control-request-method", "POST")
        .header(
            "access-control-request-headers",
            "content-type,authorization",
        )
        .send()
        .await
        .unwrap();
    assert!(pre.status().is_success(), "{}", pre.status());
    assert_eq!(
        pre.headers()["access-control-allow-origin"],
        "https://app.example"
    );
    let other = http()
        .get(&url)
        .header("origin", "https://evil.example")
        .send()
        .await
        .unwrap();
    assert!(other.headers().get("access-control-allow-origin").is_none());
    app.stop().await;
}

#[tokio::test]
async fn bearer_scheme_is_case_insensitive() {
    let app = TestApp::spawn_with(Config {
        token: Some("s3cret".into()),
        ..test_config()
    })
    .await;
    let body = serde_json::to_vec(&small_mission()).unwrap();
    for (auth, want) in [
        ("bearer s3cret", 202),
        ("BEARER s3cret", 202),
        ("Bearer s3cret", 202),
        ("Bearer wrong", 401),
        ("Basic s3cret", 401),
    ] {
        let r = http()
            .post(format!("{}/v1/missions", app.client.base()))
            .header("authorization", auth)
            .header("content-type", "application/json")
            .body(body.clone())
            .send()
            .await
            .unwrap();
        assert_eq!(r.status().as_u16(), want, "{auth}");
    }
    app.stop().await;
}

#[tokio::test]
async fn bodies_must_be_objects_and_optional_fields_not_null() {
    let app = TestApp::spawn().await;
    let post = |path: &str, body: &str| {
        http()
            .post(format!("{}{path}", app.client.base()))
            .header("content-type", "application/json")
            .body(body.to_string())
            .send()
    };
    let r = post("/v1/worlds", r#"["w", null, []]"#).await.unwrap();
    assert_eq!(r.status(), 422);
    let r = post("/v1/worlds", r#"{"name": "w", "description": null}"#)
        .await
        .unwrap();
    assert_eq!(r.status(), 422);
    let e: serde_json::Value = r.json().await.unwrap();
    assert_eq!(e["error"]["details"][0]["path"], "description", "{e}");
    let r = post("/v1/bank/1/replay", "[]").await.unwrap();
    assert!(
        r.status() == 422 || r.status() == 404,
        "an array is refused (or the entry is missing first): {}",
        r.status()
    );
    app.stop().await;
}

/// A late subscriber gets the nodes already ended, numbered from 1; with
/// `Last-Event-ID` it resumes after that node; the live CIV refuses a
/// behavior the mission does not have and takes one it has; cancel says
/// `cancelling`.
#[tokio::test]
async fn event_ids_backlog_civ_names_and_cancel() {
    let app = TestApp::spawn().await;
    let id = app
        .client
        .submit(&ticking(2000.0), false, None)
        .await
        .unwrap()
        .id();
    app.wait_running(id).await;
    // Let a few nodes end before subscribing.
    tokio::time::sleep(Duration::from_millis(800)).await;

    let e = app
        .client
        .civ(id, "no-such-behavior", false)
        .await
        .unwrap_err();
    assert_eq!(e.status(), Some(422), "{e}");
    match &e {
        mdle_client::Error::Api { details, .. } => assert_eq!(details[0]["path"], "behavior"),
        other => panic!("{other}"),
    }
    app.client.civ(id, "spinning", true).await.unwrap();

    let mut s = app.client.events(id).await.unwrap();
    let mut nodes = Vec::new();
    // Bounded: the first 3 node events (the backlog has them at once).
    for _ in 0..1000 {
        match s.next().await {
            Some(Ok(MissionEvent::Node(n))) => {
                nodes.push(n);
                if nodes.len() == 3 {
                    break;
                }
            }
            Some(Ok(_)) => {}
            other => panic!("stream ended early: {other:?}"),
        }
    }
    drop(s);
    // The first node a late subscriber sees is the first that ended: the
    // turn atom from t = 0 to t = 1.
    assert_eq!(nodes[0].name, "turn");
    assert_eq!(nodes[0].start, 0.0);
    assert!((nodes[0].end - 1.0).abs() < 1e-9, "{:?}", nodes[0]);

    // Raw: ids are node numbers; Last-Event-ID: 2 resumes at node 3.
    let resp = http()
        .get(format!("{}/v1/missions/{id}/events", app.client.base()))
        .header("last-event-id", "2")
        .send()
        .await
        .unwrap();
    let mut bytes = resp.bytes_stream();
    let mut parser = mdle_client::client::SseParser::default();
    let mut first_node_id = None;
    for _ in 0..1000 {
        if let Some((event, _)) = parser.next_event() {
            if event == "node" {
                first_node_id = parser.last_id().map(str::to_string);
                break;
            }
            continue;
        }
        match bytes.next().await {
            Some(Ok(chunk)) => parser.push(&chunk),
            _ => break,
        }
    }
    assert_eq!(first_node_id.as_deref(), Some("3"));

    let c = app.client.cancel(id).await.unwrap();
    assert_eq!(c.status, mdle_wire::api::CancelState::Cancelling);
    let r = app.wait_final(id, Duration::from_secs(60)).await;
    assert_eq!(r.status, MissionStatus::Cancelled);
    // The ended mission's stream: node ids 1.. and, after Last-Event-ID: n, nothing before n+1.
    let n = r.events.len() as u64;
    let mut s = app.client.events_after(id, Some(n - 1)).await.unwrap();
    let mut got = Vec::new();
    for _ in 0..100 {
        match s.next().await {
            Some(Ok(MissionEvent::Node(e))) => got.push(e),
            Some(Ok(MissionEvent::End)) | None => break,
            Some(Ok(_)) => {}
            Some(Err(e)) => panic!("{e}"),
        }
    }
    assert_eq!(got.len(), 1, "only the last node after Last-Event-ID: n-1");
    assert_eq!(*got[0], r.events[r.events.len() - 1]);
    app.stop().await;
}
