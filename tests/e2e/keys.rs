//! API keys end to end (docs/http.md, "Keys and scopes"): made, listed, used
//! and revoked through the client; 401 against 403; a submit key on its own
//! missions only; `submitted_by`; `--private`; each key's share of the queue;
//! per-key metrics; the secret in no answer, page or database file; 1 000 keys.
//! On SQLite, and on PostgreSQL with `MDLE_E2E_POSTGRES`.

use crate::helpers::{long_mission, remove_db, small_mission, temp_db, test_config, TestApp};
use mdle_client::{Client, Error};
use mdle_server::Config;
use mdle_wire::api::MissionStatus;
use mdle_wire::keys::Scope;
use reqwest::Method;
use std::time::Duration;

const TOKEN: &str = "bootstrap-admin-token";

fn with_token() -> Config {
    Config {
        token: Some(TOKEN.into()),
        ..test_config()
    }
}

/// A client of `app` presenting `bearer`.
fn as_key(app: &TestApp, bearer: &str) -> Client {
    Client::new(app.client.base().to_string()).with_token(Some(bearer.to_string()))
}

fn admin(app: &TestApp) -> Client {
    as_key(app, TOKEN)
}

/// The status and code of a client error.
fn refused<T: std::fmt::Debug>(r: Result<T, Error>) -> (u16, String) {
    let e = r.expect_err("refused");
    (e.status().unwrap_or(0), e.code().unwrap_or("").to_string())
}

#[tokio::test]
async fn keys_are_made_listed_used_and_revoked() {
    let app = TestApp::spawn_with(with_token()).await;
    let admin = admin(&app);
    let made = admin.create_key("ci", &[Scope::Submit]).await.unwrap();
    assert_eq!(made.name, "ci");
    assert_eq!(made.scopes, [Scope::Submit]);
    assert!(made.secret.starts_with(&format!("mdle_{}_", made.id)));
    let ci = as_key(&app, &made.secret);
    let sub = ci.submit(&small_mission(), true, None).await.unwrap();
    let by = sub.clone().finished().expect("ended").submitted_by.unwrap();
    assert_eq!((by.id, by.name.as_str()), (made.id, "ci"));
    let listed = app.client.missions(None, None, None).await.unwrap();
    assert_eq!(listed.items[0].submitted_by.as_ref().unwrap().id, made.id);
    // The bootstrap token submits as nobody.
    let boot = admin.submit(&small_mission(), false, None).await.unwrap();
    let mine = app.client.mission(boot.id()).await.unwrap();
    assert_eq!(mine.submitted_by, None);

    let keys = admin.keys(None, None).await.unwrap();
    assert_eq!(keys.items.len(), 1);
    assert_eq!(keys.items[0].id, made.id);
    assert!(
        keys.items[0].last_used_at.is_some(),
        "used once: {:?}",
        keys.items[0]
    );
    let raw = admin
        .raw(Method::GET, "/v1/keys", None, Vec::new())
        .await
        .unwrap();
    let secret_part = made.secret.rsplit('_').next().unwrap();
    assert!(!String::from_utf8_lossy(&raw.body).contains(secret_part));

    admin.revoke_key(made.id).await.unwrap();
    let (status, code) = refused(ci.submit(&small_mission(), false, None).await);
    assert_eq!((status, code.as_str()), (401, "unauthorized"));
    // A read with it is refused too: the key no longer exists for the server.
    assert_eq!(refused(ci.missions(None, None, None).await).0, 401);
    assert!(admin.keys(None, None).await.unwrap().items.is_empty());
    assert_eq!(refused(admin.revoke_key(made.id).await).0, 404);
    assert_eq!(refused(admin.revoke_key(987_654).await).0, 404);
    // The mission keeps naming the revoked key.
    let still = app.client.mission(sub.id()).await.unwrap();
    assert_eq!(still.submitted_by.unwrap().id, made.id);
    app.stop().await;
}

#[tokio::test]
async fn unknown_malformed_revoked_and_wrong_case_keys_are_401() {
    let app = TestApp::spawn_with(with_token()).await;
    let admin = admin(&app);
    let live = admin.create_key("live", &[Scope::Admin]).await.unwrap();
    let gone = admin.create_key("gone", &[Scope::Admin]).await.unwrap();
    admin.revoke_key(gone.id).await.unwrap();
    let secret = live.secret.rsplit('_').next().unwrap().to_string();
    let mut flipped = secret.clone().into_bytes();
    flipped[63] = if flipped[63] == b'0' { b'1' } else { b'0' };
    let flipped = String::from_utf8(flipped).unwrap();
    let bad = [
        // Unknown: no such id; a known id with another secret.
        format!("mdle_999999_{secret}"),
        format!("mdle_{}_{flipped}", live.id),
        // The secret of one key under another's id.
        format!("mdle_{}_{secret}", gone.id),
        // Malformed.
        "mdle_".to_string(),
        format!("mdle_{}_{}", live.id, &secret[..63]),
        format!("mdle_{}_{secret}x", live.id),
        "not-a-key".to_string(),
        format!("{TOKEN}x"),
        // Wrong case.
        live.secret.to_uppercase(),
        format!("mdle_{}_{}", live.id, secret.to_uppercase()),
        format!("Mdle_{}_{secret}", live.id),
        TOKEN.to_uppercase(),
        // Revoked.
        gone.secret.clone(),
    ];
    for b in &bad {
        let c = as_key(&app, b);
        for r in [
            c.raw(
                Method::POST,
                "/v1/missions",
                Some("application/json"),
                b"{}".to_vec(),
            )
            .await
            .unwrap(),
            c.raw(Method::GET, "/v1/keys", None, Vec::new())
                .await
                .unwrap(),
            // A read presenting a bad bearer is refused too, not served as anonymous.
            c.raw(Method::GET, "/v1/bank", None, Vec::new())
                .await
                .unwrap(),
        ] {
            assert_eq!(r.status, 401, "{b}");
            let body = String::from_utf8_lossy(&r.body).to_string();
            assert_eq!(r.error().unwrap().error.code, "unauthorized", "{body}");
            assert!(
                !body.contains(&secret) && !body.contains(&flipped),
                "{body}"
            );
            assert!(!body.to_lowercase().contains(&secret), "{body}");
        }
    }
    let revoked = as_key(&app, &gone.secret)
        .raw(Method::GET, "/v1/bank", None, Vec::new())
        .await
        .unwrap();
    assert!(revoked.error().unwrap().error.message.contains("revoked"));
    // The live key and the token still work; the scheme's case does not matter.
    as_key(&app, &live.secret).keys(None, None).await.unwrap();
    let http = reqwest::Client::new();
    let r = http
        .get(format!("{}/v1/keys", app.client.base()))
        .header("authorization", format!("bEaReR {}", live.secret))
        .send()
        .await
        .unwrap();
    assert_eq!(r.status(), 200);
    app.stop().await;
}

#[tokio::test]
async fn each_route_needs_its_scope() {
    let app = TestApp::spawn_with(with_token()).await;
    let admin = admin(&app);
    let read = as_key(
        &app,
        &admin.create_key("r", &[Scope::Read]).await.unwrap().secret,
    );
    let submit = as_key(
        &app,
        &admin
            .create_key("s", &[Scope::Submit])
            .await
            .unwrap()
            .secret,
    );
    let boss = as_key(
        &app,
        &admin.create_key("a", &[Scope::Admin]).await.unwrap().secret,
    );
    let json = Some("application/json");
    let mission = serde_json::to_vec(&small_mission()).unwrap();
    let world = br#"{"name": "w", "obstacles": []}"#.to_vec();
    let key = br#"{"name": "k", "scopes": ["read"]}"#.to_vec();
    // (client, method, path, body, expected status)
    let cases: Vec<(&Client, Method, &str, Vec<u8>, u16)> = vec![
        (&read, Method::GET, "/v1/missions", vec![], 200),
        (&read, Method::GET, "/v1/bank", vec![], 200),
        (&read, Method::POST, "/v1/missions", mission.clone(), 403),
        (&read, Method::POST, "/v1/worlds", world.clone(), 403),
        (&read, Method::GET, "/v1/keys", vec![], 403),
        (&submit, Method::POST, "/v1/missions", mission.clone(), 202),
        (&submit, Method::POST, "/v1/worlds", world.clone(), 201),
        (&submit, Method::POST, "/v1/bank/import", vec![], 403),
        (&submit, Method::GET, "/v1/keys", vec![], 403),
        (&submit, Method::POST, "/v1/keys", key.clone(), 403),
        (&submit, Method::DELETE, "/v1/keys/1", vec![], 403),
        (&boss, Method::POST, "/v1/keys", key.clone(), 201),
        (&boss, Method::GET, "/v1/keys", vec![], 200),
        // Past the scope check: an empty import is no export (400).
        (&boss, Method::POST, "/v1/bank/import", vec![], 400),
        // No bearer: reads open, writes 401 (as before keys).
        (&app.client, Method::GET, "/v1/missions", vec![], 200),
        (
            &app.client,
            Method::POST,
            "/v1/missions",
            mission.clone(),
            401,
        ),
        (&app.client, Method::GET, "/v1/keys", vec![], 401),
    ];
    for (c, method, path, body, want) in cases {
        let ct = if body.is_empty() { None } else { json };
        let r = c.raw(method.clone(), path, ct, body).await.unwrap();
        assert_eq!(r.status, want, "{method} {path}: {:?}", r.json());
        if want == 403 {
            assert_eq!(r.error().unwrap().error.code, "forbidden");
        }
    }
    app.stop().await;
}

#[tokio::test]
async fn a_submit_key_cancels_and_steers_only_its_own_missions() {
    let app = TestApp::spawn_with(Config {
        workers: 1,
        ..with_token()
    })
    .await;
    let admin = admin(&app);
    let alice = as_key(
        &app,
        &admin
            .create_key("alice", &[Scope::Submit])
            .await
            .unwrap()
            .secret,
    );
    let bob = as_key(
        &app,
        &admin
            .create_key("bob", &[Scope::Submit])
            .await
            .unwrap()
            .secret,
    );
    let boss = as_key(
        &app,
        &admin
            .create_key("boss", &[Scope::Admin])
            .await
            .unwrap()
            .secret,
    );
    let a1 = alice
        .submit(&long_mission(1e5), false, None)
        .await
        .unwrap()
        .id();
    app.wait_running(a1).await;
    let a2 = alice
        .submit(&long_mission(1e5), false, None)
        .await
        .unwrap()
        .id();
    let by_token = admin
        .submit(&long_mission(1e5), false, None)
        .await
        .unwrap()
        .id();

    assert_eq!(refused(bob.cancel(a1).await), (403, "forbidden".into()));
    assert_eq!(
        refused(bob.civ(a1, "spinning", false).await),
        (403, "forbidden".into())
    );
    assert_eq!(refused(bob.cancel(by_token).await).0, 403);
    assert_eq!(refused(bob.cancel(999_999).await).0, 404);
    // Alice steers her running mission (enabling what runs keeps it running)
    // and cancels both of hers.
    alice.civ(a1, "spinning", true).await.unwrap();
    alice.cancel(a1).await.unwrap();
    alice.cancel(a2).await.unwrap();
    // An admin key and the token act on anyone's.
    let b1 = bob
        .submit(&long_mission(1e5), false, None)
        .await
        .unwrap()
        .id();
    boss.cancel(b1).await.unwrap();
    admin.cancel(by_token).await.unwrap();
    for id in [a1, a2, b1, by_token] {
        let r = app.wait_final(id, Duration::from_secs(60)).await;
        assert_eq!(r.status, MissionStatus::Cancelled, "mission {id}");
    }
    app.stop().await;
}

#[tokio::test]
async fn a_key_name_must_be_short_text_and_scopes_known() {
    let app = TestApp::spawn_with(with_token()).await;
    let admin = admin(&app);
    let long = "x".repeat(mdle_wire::keys::MAX_KEY_NAME + 1);
    let cases = [
        (serde_json::json!({"name": "", "scopes": ["read"]}), "name"),
        (
            serde_json::json!({"name": "  ", "scopes": ["read"]}),
            "name",
        ),
        (
            serde_json::json!({"name": long, "scopes": ["read"]}),
            "name",
        ),
        (serde_json::json!({"name": 42, "scopes": ["read"]}), "name"),
        (
            serde_json::json!({"name": ["ci"], "scopes": ["read"]}),
            "name",
        ),
        (
            serde_json::json!({"name": "a\u{7}b", "scopes": ["read"]}),
            "name",
        ),
        (serde_json::json!({"name": "ci", "scopes": []}), "scopes"),
        (
            serde_json::json!({"name": "ci", "scopes": ["root"]}),
            "scopes[0]",
        ),
        (
            serde_json::json!({"name": "ci", "scopes": "read"}),
            "scopes",
        ),
        (serde_json::json!({"scopes": ["read"]}), ""),
    ];
    for (body, field) in cases {
        let r = admin
            .raw(
                Method::POST,
                "/v1/keys",
                Some("application/json"),
                serde_json::to_vec(&body).unwrap(),
            )
            .await
            .unwrap();
        assert_eq!(r.status, 422, "{body}: {:?}", r.json());
        let e = r.error().unwrap().error;
        let paths: Vec<&str> = e
            .details
            .as_array()
            .unwrap()
            .iter()
            .filter_map(|d| d["path"].as_str())
            .collect();
        assert!(
            paths.contains(&field) || (field.is_empty() && e.message.contains("name")),
            "{body}: {paths:?} {}",
            e.message
        );
    }
    assert!(admin.keys(None, None).await.unwrap().items.is_empty());
    app.stop().await;
}

#[tokio::test]
async fn a_private_server_needs_a_read_key_for_every_read() {
    let app = TestApp::spawn_with(Config {
        private: true,
        ..with_token()
    })
    .await;
    let admin = admin(&app);
    let reader = admin.create_key("reader", &[Scope::Read]).await.unwrap();
    let id = admin
        .submit(&small_mission(), true, None)
        .await
        .unwrap()
        .id();
    let anon = &app.client;
    let reads = [
        "/v1/missions".to_string(),
        format!("/v1/missions/{id}"),
        format!("/v1/missions/{id}/events"),
        format!("/v1/missions/{id}/trajectory.svg"),
        "/v1/bank".into(),
        "/v1/worlds".into(),
        "/v1/alphabets".into(),
        "/v1/bank/export".into(),
        "/metrics".into(),
    ];
    let key = as_key(&app, &reader.secret);
    for path in &reads {
        let r = anon.raw(Method::GET, path, None, Vec::new()).await.unwrap();
        assert_eq!(r.status, 401, "{path}");
        assert_eq!(r.error().unwrap().error.code, "unauthorized");
        let r = key.raw(Method::GET, path, None, Vec::new()).await.unwrap();
        assert_eq!(r.status, 200, "{path} with a read key");
    }
    for public in ["/healthz", "/readyz", "/openapi.yaml"] {
        let r = anon
            .raw(Method::GET, public, None, Vec::new())
            .await
            .unwrap();
        assert_eq!(r.status, 200, "{public}");
    }
    // The web pages: a page saying how to sign in, then the page with the key's cookie.
    let http = reqwest::Client::new();
    let page = format!("{}/missions/{id}", app.client.base());
    let r = http.get(&page).send().await.unwrap();
    assert_eq!(r.status(), 401);
    let text = r.text().await.unwrap();
    assert!(text.contains("name=\"token\""), "{text}");
    let cookie = format!("mdle_key={}", reader.secret);
    let r = http
        .get(&page)
        .header("cookie", &cookie)
        .send()
        .await
        .unwrap();
    assert_eq!(r.status(), 200);
    let text = r.text().await.unwrap();
    assert!(!text.contains(reader.secret.rsplit('_').next().unwrap()));
    // The cookie is a read credential only: a write with it alone is 401.
    let r = http
        .post(format!("{}/v1/missions", app.client.base()))
        .header("cookie", &cookie)
        .json(&small_mission())
        .send()
        .await
        .unwrap();
    assert_eq!(r.status(), 401);
    app.stop().await;
}

#[tokio::test]
async fn a_key_holds_at_most_its_share_of_the_queue() {
    // A queue of 4 and a share of 1/2: two missions per key.
    let app = TestApp::spawn_with(Config {
        workers: 1,
        queue_capacity: 4,
        key_queue_share: 0.5,
        ..with_token()
    })
    .await;
    let admin = admin(&app);
    let greedy = admin.create_key("greedy", &[Scope::Submit]).await.unwrap();
    let other = admin.create_key("other", &[Scope::Submit]).await.unwrap();
    let g = as_key(&app, &greedy.secret);
    let o = as_key(&app, &other.secret);
    let g1 = g
        .submit(&long_mission(1e5), false, None)
        .await
        .unwrap()
        .id();
    let g2 = g
        .submit(&long_mission(1e5), false, None)
        .await
        .unwrap()
        .id();
    let over = g
        .raw(
            Method::POST,
            "/v1/missions",
            Some("application/json"),
            serde_json::to_vec(&long_mission(1e5)).unwrap(),
        )
        .await
        .unwrap();
    assert_eq!(over.status, 429, "{:?}", over.json());
    assert_eq!(over.error().unwrap().error.code, "key_queue_full");
    let wait: u64 = over.retry_after.as_deref().unwrap().parse().unwrap();
    assert!(wait >= 1);
    // Another key still submits, and the token is not counted.
    let o1 = o
        .submit(&long_mission(1e5), false, None)
        .await
        .unwrap()
        .id();
    let t1 = admin
        .submit(&long_mission(1e5), false, None)
        .await
        .unwrap()
        .id();
    // Once one of its missions ends, the key submits again.
    g.cancel(g1).await.unwrap();
    app.wait_final(g1, Duration::from_secs(60)).await;
    let g3 = g
        .submit(&long_mission(1e5), false, None)
        .await
        .unwrap()
        .id();
    // The counters name the key by id; no secret in /metrics.
    let metrics = app
        .client
        .raw(Method::GET, "/metrics", None, Vec::new())
        .await
        .unwrap();
    let text = String::from_utf8_lossy(&metrics.body).to_string();
    let gid = greedy.id;
    assert!(
        text.contains(&format!("mdle_key_submissions_total{{key=\"{gid}\"}} 3")),
        "{text}"
    );
    assert!(text.contains(&format!(
        "mdle_key_refusals_total{{key=\"{gid}\",reason=\"key_queue_full\"}} 1"
    )));
    assert!(text.contains(&format!(
        "mdle_key_submissions_total{{key=\"{}\"}} 1",
        other.id
    )));
    for secret in [&greedy.secret, &other.secret] {
        assert!(!text.contains(secret.rsplit('_').next().unwrap()));
    }
    for id in [g2, g3, o1, t1] {
        admin.cancel(id).await.unwrap();
    }
    app.stop().await;
}

#[tokio::test]
async fn the_secret_is_in_no_database_file() {
    let (path, url) = temp_db("keys");
    let app = TestApp::spawn_with(Config {
        database_url: url,
        ..with_token()
    })
    .await;
    let admin = admin(&app);
    let made = admin.create_key("ci", &[Scope::Submit]).await.unwrap();
    let ci = as_key(&app, &made.secret);
    ci.submit(&small_mission(), true, None).await.unwrap();
    app.stop().await;
    let secret = made.secret.rsplit('_').next().unwrap();
    let hash = mdle_server::service::auth::hash_secret(secret);
    let mut bytes = Vec::new();
    for suffix in ["", "-wal", "-shm"] {
        if let Ok(b) = std::fs::read(format!("{}{suffix}", path.display())) {
            bytes.extend(b);
        }
    }
    let has = |needle: &[u8]| bytes.windows(needle.len()).any(|w| w == needle);
    // The search finds what is there (the hash), and not the secret in any form.
    assert!(has(hash.as_bytes()), "the hash is stored");
    assert!(!has(secret.as_bytes()));
    assert!(!has(made.secret.as_bytes()));
    assert!(!has(secret.to_uppercase().as_bytes()));
    remove_db(&path);
}

#[tokio::test]
async fn a_thousand_keys_each_still_work() {
    let app = TestApp::spawn_with(with_token()).await;
    let admin = admin(&app);
    let mut made = Vec::new();
    for i in 0..1000 {
        made.push(
            admin
                .create_key(&format!("k{i}"), &[Scope::Read])
                .await
                .unwrap(),
        );
    }
    // Every page of the list, and the first, middle and last keys in use.
    let mut seen = 0;
    let mut cursor: Option<String> = None;
    for _ in 0..100 {
        let p = admin.keys(Some(100), cursor.as_deref()).await.unwrap();
        seen += p.items.len();
        cursor = p.next;
        if cursor.is_none() {
            break;
        }
    }
    assert_eq!(seen, 1000);
    for k in [&made[0], &made[500], &made[999]] {
        as_key(&app, &k.secret)
            .missions(None, None, None)
            .await
            .unwrap();
        let (status, _) = refused(
            as_key(&app, &k.secret)
                .submit(&small_mission(), false, None)
                .await,
        );
        assert_eq!(status, 403, "a read key does not submit");
    }
    app.stop().await;
}

/// Two replicas on one PostgreSQL database: a key made on one works on the
/// other, and a revocation on one holds on the other's next request (no
/// cache). Runs with `MDLE_E2E_POSTGRES` (SQLite has one process).
#[tokio::test]
async fn a_revocation_holds_at_once_on_every_replica() {
    let url = crate::helpers::test_database();
    if !url.starts_with("postgres") {
        eprintln!("PostgreSQL not tested: MDLE_E2E_POSTGRES is not set");
        return;
    }
    let a = TestApp::spawn_with(Config {
        database_url: url.clone(),
        ..with_token()
    })
    .await;
    let b = TestApp::spawn_with(Config {
        database_url: url,
        ..with_token()
    })
    .await;
    let made = admin(&a).create_key("ci", &[Scope::Submit]).await.unwrap();
    let on_b = as_key(&b, &made.secret);
    let id = on_b
        .submit(&small_mission(), true, None)
        .await
        .unwrap()
        .id();
    let seen_on_a = a.client.mission(id).await.unwrap();
    assert_eq!(seen_on_a.submitted_by.unwrap().id, made.id);
    admin(&a).revoke_key(made.id).await.unwrap();
    let (status, code) = refused(on_b.missions(None, None, None).await);
    assert_eq!((status, code.as_str()), (401, "unauthorized"));
    b.stop().await;
    a.stop().await;
}
