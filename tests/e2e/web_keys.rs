//! A `--private` server's pages in headless Chromium (docs/http.md, "Keys and
//! scopes"): the sign-in form takes a key, the mission page then shows who
//! submitted it, follows it live over its event stream (the cookie), and its
//! Cancel form carries the key; once the key is revoked, the pages ask again.

use crate::helpers::{long_mission, test_config, TestApp};
use crate::web::SERIAL;
use crate::webdriver::Browser;
use mdle_client::Client;
use mdle_wire::api::MissionStatus;
use mdle_wire::keys::Scope;
use serde_json::json;
use std::time::Duration;

const WAIT: Duration = Duration::from_secs(30);

#[tokio::test]
async fn web_a_private_server_signs_in_with_a_key_and_follows_its_mission() {
    let _serial = SERIAL.lock().await;
    let Some(b) = Browser::start().await else {
        return;
    };
    let app = TestApp::spawn_with(mdle_server::Config {
        token: Some("boot".into()),
        private: true,
        ..test_config()
    })
    .await;
    let base = app.client.base().to_string();
    let admin = Client::new(base.clone()).with_token(Some("boot".into()));
    let alice = admin.create_key("alice", &[Scope::Submit]).await.unwrap();
    let as_alice = Client::new(base.clone()).with_token(Some(alice.secret.clone()));
    let id = as_alice
        .submit(&long_mission(15_000.0), false, None)
        .await
        .unwrap()
        .id();

    // Without a key: the sign-in form, for the page asked for.
    b.goto(&format!("{base}/missions/{id}")).await;
    assert!(b.text("h1").await.contains("Sign in"));
    b.goto(&format!("{base}/bank")).await;
    assert!(b.text("h1").await.contains("Sign in"));
    // A wrong key is refused on the form, saying so.
    b.type_into("#signin-token", "mdle_1_nope").await;
    b.click_and_load("#signin").await;
    assert!(b.text("main").await.contains("malformed API key"));
    b.goto(&format!("{base}/missions/{id}")).await;
    b.type_into("#signin-token", &alice.secret).await;
    b.click_and_load("#signin").await;
    b.wait_for_url(
        |u| u.ends_with(&format!("/missions/{id}")),
        WAIT,
        "the mission page",
    )
    .await;
    assert!(b.text("#submitted-by").await.contains("alice"));
    // The list names the key too, and the cookie opens every page.
    b.goto(&format!("{base}/missions")).await;
    assert!(b
        .text("#missions-table [data-field=submitted-by]")
        .await
        .contains(&format!("key {} (alice)", alice.id)));
    b.goto(&format!("{base}/missions/{id}")).await;
    // Followed live: the event stream (a /v1 GET) is read with the cookie.
    b.wait_until(
        "return Number(document.querySelector('#live').getAttribute('data-updates') || 0) > 0;",
        WAIT,
        "a progress event",
    )
    .await;
    // The secret is in no attribute or text of the page (the token field's
    // value is set by the script, a property, from the tab's storage).
    let html = b
        .js("return document.documentElement.outerHTML;", json!([]))
        .await;
    let secret_part = alice.secret.rsplit('_').next().unwrap();
    assert!(!html.as_str().unwrap().contains(secret_part));
    assert_eq!(
        b.js(
            "return document.querySelector('#cancel-token').value;",
            json!([])
        )
        .await,
        json!(alice.secret),
        "the Cancel form carries the key kept for the tab"
    );
    // Alice cancels her own mission from its page.
    b.click("#cancel").await;
    let until = tokio::time::Instant::now() + WAIT;
    loop {
        let r = app.client.mission(id).await;
        // Anonymous reads are refused on a private server: read as admin.
        let r = match r {
            Ok(r) => r,
            Err(_) => admin.mission(id).await.unwrap(),
        };
        if r.status == MissionStatus::Cancelled {
            break;
        }
        assert!(tokio::time::Instant::now() < until, "still {:?}", r.status);
        tokio::time::sleep(Duration::from_millis(100)).await;
    }
    // Revoked: the next page asks for a key again.
    admin.revoke_key(alice.id).await.unwrap();
    b.goto(&format!("{base}/missions/{id}")).await;
    assert!(b.text("h1").await.contains("Sign in"));
    assert!(b.text("main").await.contains("revoked"));
    b.close().await;
    app.stop().await;
}
