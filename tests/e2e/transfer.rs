//! Export and import of the bank (docs/bank.md, "Export and import"): from one
//! server into another, replayed there; twice is once; a bad line is reported
//! with its number and the rest is stored; merges add `times_seen` and keep the
//! lower Θ. The Γ1 counts are the hand-derived ones of `bank.rs`: 5 entries,
//! `turn`·90 seen 3 times, `forward`·100 twice, the others once.

use crate::helpers::{example, TestApp};
use futures::StreamExt;
use mdle_client::Client;
use mdle_wire::api::{BankEntry, BankQuery, ReplayRequest};
use mdle_wire::doc::MissionDoc;
use mdle_wire::transfer::{ExportEntry, ExportQuery, ImportReport};
use std::collections::HashMap;

async fn export(c: &Client, q: &ExportQuery) -> String {
    let mut s = c.bank_export(q).await.unwrap();
    let mut out = Vec::new();
    while let Some(chunk) = s.next().await {
        out.extend(chunk.unwrap());
    }
    String::from_utf8(out).unwrap()
}

async fn import(c: &Client, text: String) -> ImportReport {
    let body = futures::stream::iter(vec![Ok::<_, std::io::Error>(text.into_bytes())]);
    c.bank_import(body).await.unwrap()
}

async fn all_entries(c: &Client) -> Vec<BankEntry> {
    let q = BankQuery {
        limit: Some(500),
        ..Default::default()
    };
    let mut items = c.bank(&q).await.unwrap().items;
    items.sort_by(|a, b| a.core.key.cmp(&b.core.key));
    items
}

/// Γ1 in a stored world with a stored alphabet, and the frog with inline ones.
async fn learn(app: &TestApp) {
    let mut g = example("wander-gamma1.json");
    let w = app
        .client
        .create_world(g.world.as_ref().unwrap())
        .await
        .unwrap();
    let a = app
        .client
        .create_alphabet(g.alphabet.as_ref().unwrap())
        .await
        .unwrap();
    g.world = None;
    g.world_id = Some(w.id);
    g.alphabet = None;
    g.alphabet_id = Some(a.id);
    for doc in [g, example("frog.json")] {
        app.client
            .submit(&doc, true, None)
            .await
            .unwrap()
            .finished()
            .unwrap();
    }
}

#[tokio::test]
async fn a_bank_moves_to_an_empty_server_and_replays_there() {
    let a = TestApp::spawn().await;
    learn(&a).await;
    let source = all_entries(&a.client).await;
    let gamma1: Vec<&BankEntry> = source
        .iter()
        .filter(|e| e.core.model == "unicycle")
        .collect();
    assert_eq!(gamma1.len(), 5);
    let text = export(&a.client, &ExportQuery::default()).await;
    let lines: Vec<&str> = text.lines().collect();
    assert_eq!(
        lines.len(),
        1 + source.len(),
        "a header and one line per entry"
    );
    let header: serde_json::Value = serde_json::from_str(lines[0]).unwrap();
    assert_eq!(header["format"], "mdle-bank");
    assert_eq!(header["version"], 1);
    // Filters as on GET /v1/bank.
    let only = export(
        &a.client,
        &ExportQuery {
            model: Some("unicycle".into()),
            ..Default::default()
        },
    )
    .await;
    assert_eq!(only.lines().count(), 1 + 5);

    // The target already holds another world and, later, the same world by
    // content: entries must land on that one, not on a new copy.
    let b = TestApp::spawn().await;
    let g = example("wander-gamma1.json");
    let mut other = g.world.clone().unwrap();
    other.name = "another".into();
    other.obstacles.pop();
    b.client.create_world(&other).await.unwrap();
    let same = b
        .client
        .create_world(g.world.as_ref().unwrap())
        .await
        .unwrap();
    let r = import(&b.client, text.clone()).await;
    assert_eq!(
        (r.lines, r.inserted, r.merged, r.unchanged, r.failed),
        (source.len(), source.len(), 0, 0, 0),
        "{r:?}"
    );
    assert_eq!(b.client.worlds(None, None).await.unwrap().items.len(), 2);
    let moved = all_entries(&b.client).await;
    assert_eq!(moved.len(), source.len());
    for (s, m) in source.iter().zip(&moved) {
        assert_eq!(
            (&s.core.key, &s.core.body, s.times_seen),
            (&m.core.key, &m.core.body, m.times_seen)
        );
        assert_eq!(m.world_id, s.world_id.map(|_| same.id), "{}", m.name);
        assert_eq!(m.alphabet_id.is_some(), s.alphabet_id.is_some());
        // Replayed on the target, from its source start in its source world.
        let replay = b
            .client
            .replay(m.id, &ReplayRequest::default(), true)
            .await
            .unwrap()
            .finished()
            .unwrap();
        for (x, y) in replay.final_state.iter().zip(&s.core.end_state) {
            assert!(
                (x - y).abs() < 1e-6 * (1.0 + y.abs()),
                "{}: replay on the target ended at {:?}, source at {:?}",
                s.name,
                replay.final_state,
                s.core.end_state
            );
        }
    }
    let counts: HashMap<String, i64> = gamma1
        .iter()
        .map(|e| (e.core.key.clone(), e.times_seen))
        .collect();
    assert_eq!(counts.values().filter(|&&n| n == 3).count(), 1);
    assert_eq!(counts.values().filter(|&&n| n == 2).count(), 1);

    // Twice is once.
    let again = import(&b.client, text.clone()).await;
    assert_eq!(
        (again.inserted, again.merged, again.unchanged, again.failed),
        (0, 0, source.len(), 0),
        "{again:?}"
    );
    assert_eq!(all_entries(&b.client).await, moved);
    assert_eq!(b.client.worlds(None, None).await.unwrap().items.len(), 2);
    // A server's own export changes nothing there.
    let own = import(&a.client, text).await;
    assert_eq!(own.unchanged, source.len());
    assert_eq!(all_entries(&a.client).await, source);
    a.stop().await;
    b.stop().await;
}

#[tokio::test]
async fn a_bad_line_is_reported_and_the_others_are_stored() {
    let a = TestApp::spawn().await;
    learn(&a).await;
    let text = export(&a.client, &ExportQuery::default()).await;
    let mut lines: Vec<String> = text.lines().map(String::from).collect();
    let n = lines.len() - 1;
    assert!(n >= 4);
    // Line 3: not JSON. Line 5: a valid shape whose replay has dt = 0.
    lines[2] = "{not json".into();
    let mut e: ExportEntry = serde_json::from_str(&lines[4]).unwrap();
    e.replay.dt = 0.0;
    lines[4] = serde_json::to_string(&e).unwrap();
    let b = TestApp::spawn().await;
    let r = import(&b.client, lines.join("\n")).await;
    assert_eq!((r.lines, r.inserted, r.failed), (n, n - 2, 2), "{r:?}");
    assert_eq!(r.errors[0].line, 3);
    assert_eq!(r.errors[0].path, None, "a syntax error names no field");
    assert_eq!(r.errors[1].line, 5);
    assert_eq!(r.errors[1].path.as_deref(), Some("replay.dt"), "{r:?}");
    assert_eq!(all_entries(&b.client).await.len(), n - 2);
    // No header: the whole stream is refused and nothing is stored.
    let c = TestApp::spawn().await;
    let body = futures::stream::iter(vec![Ok::<_, std::io::Error>(
        lines[1..].join("\n").into_bytes(),
    )]);
    let err = c.client.bank_import(body).await.unwrap_err();
    assert_eq!(err.status(), Some(400));
    assert!(all_entries(&c.client).await.is_empty());
    a.stop().await;
    b.stop().await;
    c.stop().await;
}

#[tokio::test]
async fn a_known_entry_adds_times_seen_and_keeps_the_lower_theta() {
    let a = TestApp::spawn().await;
    learn(&a).await;
    let text = export(&a.client, &ExportQuery::default()).await;
    // The target learned Γ1 itself (inline world and alphabet: other ids).
    let b = TestApp::spawn().await;
    let g: MissionDoc = example("wander-gamma1.json");
    b.client
        .submit(&g, true, None)
        .await
        .unwrap()
        .finished()
        .unwrap();
    let before: HashMap<String, BankEntry> = all_entries(&b.client)
        .await
        .into_iter()
        .map(|e| (e.core.key.clone(), e))
        .collect();
    assert_eq!(before.len(), 5);
    // One imported entry claims a lower Θ, another a higher one.
    let mut lines: Vec<String> = text.lines().map(String::from).collect();
    let mut lowered = None;
    let mut raised = None;
    for l in lines.iter_mut().skip(1) {
        let mut e: ExportEntry = serde_json::from_str(l).unwrap();
        if !before.contains_key(&e.core.key) {
            continue;
        }
        if lowered.is_none() {
            e.core.performance.theta -= 1.0;
            lowered = Some((e.core.key.clone(), e.core.performance.theta));
        } else if raised.is_none() {
            e.core.performance.theta += 1.0;
            raised = Some(e.core.key.clone());
        }
        *l = serde_json::to_string(&e).unwrap();
    }
    let r = import(&b.client, lines.join("\n")).await;
    assert_eq!(
        (r.merged, r.inserted, r.failed),
        (5, r.lines - 5, 0),
        "{r:?}"
    );
    let after: HashMap<String, BankEntry> = all_entries(&b.client)
        .await
        .into_iter()
        .map(|e| (e.core.key.clone(), e))
        .collect();
    let source: HashMap<String, BankEntry> = all_entries(&a.client)
        .await
        .into_iter()
        .map(|e| (e.core.key.clone(), e))
        .collect();
    for (k, e) in &before {
        assert_eq!(
            after[k].times_seen,
            e.times_seen + source[k].times_seen,
            "{}",
            e.name
        );
    }
    let (k, theta) = lowered.unwrap();
    assert_eq!(after[&k].core.performance.theta, theta);
    let k = raised.unwrap();
    assert_eq!(
        after[&k].core.performance.theta,
        before[&k].core.performance.theta
    );
    // The same file again adds nothing.
    let again = import(&b.client, lines.join("\n")).await;
    assert_eq!(again.unchanged, again.lines, "{again:?}");
    a.stop().await;
    b.stop().await;
}

/// The report comes after every line even when that takes longer than the
/// request timeout (the answer starts once the header is read).
#[tokio::test]
async fn an_import_longer_than_the_request_timeout_still_reports() {
    let a = TestApp::spawn().await;
    learn(&a).await;
    let text = export(&a.client, &ExportQuery::default()).await;
    let mut lines = text.lines();
    let header = lines.next().unwrap().to_string();
    let templates: Vec<ExportEntry> = lines.map(|l| serde_json::from_str(l).unwrap()).collect();
    let n = 1500;
    let mut body = header;
    for i in 0..n {
        let mut e = templates[i % templates.len()].clone();
        e.origin_id = 10_000 + i as i64;
        e.core.key = format!("{}|copy{i}", e.core.key);
        body.push('\n');
        body.push_str(&serde_json::to_string(&e).unwrap());
    }
    let config = mdle_server::Config {
        request_timeout: std::time::Duration::from_millis(50),
        ..crate::helpers::test_config()
    };
    let b = TestApp::spawn_with(config).await;
    let r = import(&b.client, body).await;
    assert_eq!((r.lines, r.inserted, r.failed), (n, n, 0), "{r:?}");
    assert_eq!(r.aborted, None);
    a.stop().await;
    b.stop().await;
}

/// Regression (found by schemathesis): a compressed export ended with a
/// broken chunk — the compression layer polls the body once more after its
/// end, and the export's page stream panicked when polled after it finished.
#[tokio::test]
async fn a_compressed_export_ends_cleanly() {
    let app = crate::helpers::TestApp::spawn().await;
    let base = app.client.base().to_string();
    let http = reqwest::Client::new();
    for enc in ["gzip", "br", "identity"] {
        let r = http
            .get(format!("{base}/v1/bank/export?kind=behavior"))
            .header("accept-encoding", enc)
            .send()
            .await
            .unwrap();
        assert_eq!(r.status(), 200, "{enc}");
        let body = r.bytes().await;
        assert!(body.is_ok(), "{enc}: the body ends cleanly: {body:?}");
    }
    app.stop().await;
}
