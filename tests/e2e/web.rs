//! The web pages in a real browser: headless Chromium through chromedriver,
//! against the real server on 127.0.0.1:0. Screenshots of every page at 1280
//! and 400 px go to `target/web-screenshots/`.
//!
//! Without a chromium binary these tests skip (saying so) unless `CI` is set.

use crate::helpers::{example, long_mission, small_mission, test_config, TestApp};
use crate::webdriver::Browser;
use mdle_client::client::Submitted;
use mdle_wire::doc::{AlphabetDoc, WorldDoc};
use serde_json::json;
use std::time::Duration;

/// One browser at a time: the machine has two cores.
pub(crate) static SERIAL: tokio::sync::Mutex<()> = tokio::sync::Mutex::const_new(());

const WAIT: Duration = Duration::from_secs(30);

/// Screenshots at 1280 and 400 px, and the basics of accessibility: a language,
/// one h1, a label on every control, text on every image, nothing wider than
/// the window at 400 px.
async fn both_widths(b: &Browser, name: &str) {
    let problems = b
        .js(
            r#"const out = [];
            if (!document.documentElement.lang) out.push('no lang');
            if (document.querySelectorAll('h1').length !== 1) out.push('not one h1');
            document.querySelectorAll('input:not([type=hidden]), select, textarea, progress').forEach(c => {
              if (!(c.labels && c.labels.length) && !c.getAttribute('aria-label')) out.push('unlabelled ' + c.outerHTML.slice(0, 80));
            });
            document.querySelectorAll('img').forEach(i => { if (!i.alt) out.push('image without alt ' + i.src); });
            document.querySelectorAll('button, a').forEach(c => { if (!c.textContent.trim() && !c.querySelector('img[alt]')) out.push('empty ' + c.outerHTML.slice(0, 80)); });
            return out;"#,
            json!([]),
        )
        .await;
    assert_eq!(problems, json!([]), "{name}: accessibility basics");
    b.screenshot(name, 1280).await;
    b.screenshot(name, 400).await;
    b.call_window(400).await;
    let wide = b
        .js("return document.documentElement.scrollWidth;", json!([]))
        .await
        .as_u64()
        .unwrap_or(0);
    b.call_window(1280).await;
    assert!(
        wide <= 400,
        "{name}: the page is {wide} px wide in a 400 px window"
    );
}

async fn gamma1(app: &TestApp) {
    let r = app
        .client
        .submit(&example("wander-gamma1.json"), true, None)
        .await
        .expect("submit gamma1");
    assert!(matches!(r, Submitted::Finished(_)), "gamma1 did not finish");
}

/// The ids of the bank table's rows, in order.
async fn rows(b: &Browser) -> Vec<i64> {
    let v = b
        .js(
            "return Array.from(document.querySelectorAll('#bank-table tbody tr')).map(r => Number(r.dataset.entry));",
            json!([]),
        )
        .await;
    v.as_array()
        .map(|a| a.iter().filter_map(|x| x.as_i64()).collect())
        .unwrap_or_default()
}

async fn column(b: &Browser, index: usize) -> Vec<String> {
    let v = b
        .js(
            "return Array.from(document.querySelectorAll('#bank-table tbody tr')).map(r => r.children[arguments[0]].textContent.trim());",
            json!([index]),
        )
        .await;
    v.as_array()
        .map(|a| {
            a.iter()
                .filter_map(|x| x.as_str().map(str::to_string))
                .collect()
        })
        .unwrap_or_default()
}

async fn select(b: &Browser, name: &str, value: &str) {
    b.js(
        "document.querySelector(`select[name=${arguments[0]}]`).value = arguments[1];",
        json!([name, value]),
    )
    .await;
}

#[tokio::test]
async fn web_bank_lists_filters_sorts_and_pages() {
    let _serial = SERIAL.lock().await;
    let Some(b) = Browser::start().await else {
        return;
    };
    let app = TestApp::spawn().await;
    let base = app.client.base().to_string();
    gamma1(&app).await;
    let frog = app
        .client
        .submit(&example("frog.json"), true, None)
        .await
        .expect("frog");
    assert!(matches!(frog, Submitted::Finished(_)));
    let all = app
        .client
        .bank(&Default::default())
        .await
        .expect("bank")
        .items;
    assert!(all.len() >= 6, "gamma1 and the frog promote entries");

    // `/` is the bank page and lists every entry.
    b.goto(&format!("{base}/")).await;
    let shown = rows(&b).await;
    assert_eq!(shown.len(), all.len(), "the first page lists every entry");
    assert!(b.text("h1").await.contains("Behavior bank"));
    both_widths(&b, "bank").await;

    // Filter by kind through the form.
    select(&b, "kind", "partial_plan").await;
    b.click_and_load("form.filters button[type=submit]").await;
    let kinds = column(&b, 2).await;
    assert!(!kinds.is_empty() && kinds.len() < all.len(), "{kinds:?}");
    assert!(kinds.iter().all(|k| k == "partial_plan"), "{kinds:?}");

    // Filter by model.
    select(&b, "kind", "").await;
    b.type_into("input[name=model]", "point2d").await;
    b.click_and_load("form.filters button[type=submit]").await;
    let models = column(&b, 3).await;
    assert!(!models.is_empty() && models.len() < all.len());
    assert!(models.iter().all(|m| m == "point2d"), "{models:?}");

    // Sort by Θ: the order changes and Θ does not decrease.
    b.goto(&format!("{base}/bank")).await;
    let newest = rows(&b).await;
    select(&b, "sort", "theta").await;
    b.click_and_load("form.filters button[type=submit]").await;
    let by_theta = rows(&b).await;
    assert_ne!(newest, by_theta, "sorting by Θ changes the order");
    let thetas = b
        .js(
            "return Array.from(document.querySelectorAll('#bank-table td[data-theta]')).map(t => Number(t.dataset.theta));",
            json!([]),
        )
        .await;
    let thetas: Vec<f64> = thetas
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_f64().unwrap())
        .collect();
    assert!(thetas.windows(2).all(|w| w[0] <= w[1]), "{thetas:?}");

    // Two per page: following "Next page" reaches the last page, every entry once.
    b.type_into("input[name=limit]", "2").await;
    b.click_and_load("form.filters button[type=submit]").await;
    let mut seen = rows(&b).await;
    assert_eq!(seen.len(), 2);
    let mut pages = 1;
    while b
        .js(
            "return document.querySelector('#next-page') !== null;",
            json!([]),
        )
        .await
        == json!(true)
    {
        assert!(pages < 50, "pagination does not end");
        b.click_and_load("#next-page").await;
        seen.extend(rows(&b).await);
        pages += 1;
    }
    assert!(b.text("#last-page").await.contains("Last page"));
    let mut sorted = seen.clone();
    sorted.sort();
    sorted.dedup();
    assert_eq!(sorted.len(), seen.len(), "no entry twice: {seen:?}");
    assert_eq!(seen.len(), all.len(), "every entry once over the pages");
    assert_eq!(pages, all.len().div_ceil(2));

    b.close().await;
    app.stop().await;
}

#[tokio::test]
async fn web_entry_page_shows_notation_svg_with_axes_and_replays() {
    let _serial = SERIAL.lock().await;
    let Some(b) = Browser::start().await else {
        return;
    };
    let app = TestApp::spawn().await;
    let base = app.client.base().to_string();
    gamma1(&app).await;
    let entries = app.client.bank(&Default::default()).await.unwrap().items;
    let plan = entries
        .iter()
        .find(|e| e.name == "gamma1")
        .expect("the Γ1 partial plan is in the bank");
    let turn = entries.iter().find(|e| e.name == "turn").expect("turn");

    b.goto(&format!("{base}/bank/{}", turn.id)).await;
    let notation = b.text("#notation").await;
    assert!(
        notation.contains("turn = ((0, 1)") || notation.contains("turn = ("),
        "{notation}"
    );
    assert!(
        notation.contains("(turn, "),
        "a scaled atom (σ, α, β): {notation}"
    );
    assert!(b.text("#json").await.contains("\"atoms\""));
    // The picture is an inline SVG with axes and a legend.
    assert_eq!(
        b.js(
            "return document.querySelectorAll('#picture svg .axes text').length > 2;",
            json!([])
        )
        .await,
        json!(true),
        "the SVG has labelled axes"
    );
    assert_eq!(
        b.js(
            "return document.querySelector('#picture svg .legend') !== null;",
            json!([])
        )
        .await,
        json!(true),
        "the SVG has a legend"
    );
    assert!(b.text("#bank-log").await.contains("promoted"));
    b.click_and_load("#replay").await;
    b.wait_until(
        "return document.querySelector('#replay-diff') !== null;",
        WAIT,
        "the replay's end pose",
    )
    .await;
    let diff = b.text("#replay-diff").await;
    let worst = diff
        .trim_matches(|c| c == '(' || c == ')')
        .split(", ")
        .map(|v| v.parse::<f64>().unwrap().abs())
        .fold(0.0, f64::max);
    assert!(worst < 1e-3, "a replay ends where its source ended: {diff}");
    assert_eq!(
        b.js(
            "return document.querySelector('#picture svg .marked') !== null;",
            json!([])
        )
        .await,
        json!(true),
        "the replay's end is marked on the picture"
    );
    both_widths(&b, "entry").await;

    b.goto(&format!("{base}/bank/{}", plan.id)).await;
    let notation = b.text("#notation").await;
    assert!(notation.contains("gamma1 = ("), "{notation}");
    // The notation of docs/notation.md: behaviors in order with their timers,
    // scaled atoms with α and β (β T^a of the first forward: 38 s).
    assert!(
        notation.contains("gamma1 = (forward turn forward turn")
            && notation.contains("forward = ((forward, (5, 0), 38")
            && notation.contains("forward = ((1, 0), range > 10, 1)"),
        "behaviors with their timers, scaled atoms with α and β: {notation}"
    );
    // The source mission's written plan repeats its word: starred.
    b.goto(&format!("{base}/missions/{}", plan.source_mission))
        .await;
    let written = b.text("#plan").await;
    assert!(written.contains(")*, true, 600)"), "{written}");

    b.close().await;
    app.stop().await;
}

#[tokio::test]
async fn web_mission_page_updates_live_and_cancel_ends_it() {
    let _serial = SERIAL.lock().await;
    let Some(b) = Browser::start().await else {
        return;
    };
    let app = TestApp::spawn().await;
    let base = app.client.base().to_string();
    gamma1(&app).await;
    let id = app
        .client
        .submit(&long_mission(15_000.0), false, None)
        .await
        .unwrap()
        .id();
    app.wait_running(id).await;

    b.goto(&format!("{base}/missions/{id}")).await;
    b.wait_until(
        "return Number(document.querySelector('#live').dataset.updates || 0) >= 3;",
        WAIT,
        "live progress on the mission page",
    )
    .await;
    let t1 = b
        .js(
            "return document.querySelector('#live progress').value;",
            json!([]),
        )
        .await
        .as_f64()
        .unwrap();
    b.wait_until(
        &format!("return document.querySelector('#live progress').value > {t1};"),
        WAIT,
        "the mission time to advance",
    )
    .await;
    assert!(b
        .text("#live [data-field=time]")
        .await
        .contains("/ 15000 s"));
    assert_eq!(
        b.js(
            "const r = document.querySelector('#picture .live-robot'); return r !== null && r.getAttribute('cx') !== null;",
            json!([])
        )
        .await,
        json!(true),
        "the robot is drawn live on the picture"
    );
    both_widths(&b, "mission-running").await;

    b.click_and_load("#cancel").await;
    b.wait_until(
        "return document.readyState === 'complete' && document.querySelector('#live:not([data-live]) [data-field=status]')?.textContent === 'cancelled';",
        WAIT,
        "the mission to be cancelled",
    )
    .await;
    let r = app.wait_final(id, WAIT).await;
    assert_eq!(r.status, mdle_wire::api::MissionStatus::Cancelled);

    // A finished mission: picture, timeline, bank decisions.
    b.goto(&format!("{base}/missions/1")).await;
    assert_eq!(
        b.js(
            "return document.querySelectorAll('.timeline svg rect').length > 8;",
            json!([])
        )
        .await,
        json!(true)
    );
    assert!(b.text("#decisions").await.contains("promoted"));
    both_widths(&b, "mission").await;

    b.close().await;
    app.stop().await;
}

#[tokio::test]
async fn web_missions_page_follows_two_running_missions() {
    let _serial = SERIAL.lock().await;
    let Some(b) = Browser::start().await else {
        return;
    };
    let app = TestApp::spawn().await; // two workers
    let base = app.client.base().to_string();
    let mut ids = Vec::new();
    for _ in 0..2 {
        let id = app
            .client
            .submit(&long_mission(15_000.0), false, None)
            .await
            .unwrap()
            .id();
        ids.push(id);
    }
    for id in &ids {
        app.wait_running(*id).await;
    }
    b.goto(&format!("{base}/missions")).await;
    for id in &ids {
        b.wait_until(
            &format!(
                "const r = document.querySelector('tr[data-mission=\"{id}\"]'); return r !== null && Number(r.dataset.updates || 0) >= 3;"
            ),
            WAIT,
            &format!("live progress of mission {id} on the missions page"),
        )
        .await;
    }
    both_widths(&b, "missions").await;
    for id in &ids {
        app.client.cancel(*id).await.unwrap();
        app.wait_final(*id, WAIT).await;
    }
    // Their ends reach the page too.
    for id in &ids {
        b.wait_until(
            &format!(
                "const r = document.querySelector('tr[data-mission=\"{id}\"]'); return r.dataset.ended === 'cancelled' && r.querySelector('[data-field=status]').textContent === 'cancelled';"
            ),
            WAIT,
            &format!("mission {id} shown cancelled on the missions page"),
        )
        .await;
    }
    b.close().await;
    app.stop().await;
}

#[tokio::test]
async fn web_submit_shows_field_errors_and_accepts_a_good_document() {
    let _serial = SERIAL.lock().await;
    let Some(b) = Browser::start().await else {
        return;
    };
    let app = TestApp::spawn().await;
    let base = app.client.base().to_string();
    // Stored resources for the worlds and alphabets pages.
    let world: WorldDoc = example("pnmr-field.json").world.expect("an inline world");
    let w = app.client.create_world(&world).await.unwrap();
    let alphabet: AlphabetDoc = example("wander-gamma1.json").alphabet.unwrap();
    let a = app.client.create_alphabet(&alphabet).await.unwrap();

    let mut bad = serde_json::to_value(small_mission()).unwrap();
    bad["dt"] = json!(-1);
    bad["robot"]["radius"] = json!(-2);
    b.goto(&format!("{base}/submit")).await;
    b.js(
        "document.querySelector('#document').value = arguments[0];",
        json!([bad.to_string()]),
    )
    .await;
    b.click_and_load("#submit").await;
    b.wait_until(
        "return document.querySelector('#field-errors') !== null;",
        WAIT,
        "the field errors",
    )
    .await;
    let errors = b.text("#field-errors").await;
    assert!(errors.contains("dt"), "{errors}");
    both_widths(&b, "submit-errors").await;

    let good = serde_json::to_value(small_mission()).unwrap();
    b.js(
        "document.querySelector('#document').value = arguments[0];",
        json!([good.to_string()]),
    )
    .await;
    b.click_and_load("#submit").await;
    // The new mission's page, once it has ended (a live page reloads itself at the end).
    b.wait_until(
        "return /\\/missions\\/\\d+$/.test(location.pathname) && document.readyState === 'complete' && document.querySelector('#live:not([data-live])') !== null;",
        WAIT,
        "the new mission's page, ended",
    )
    .await;

    b.goto(&format!("{base}/worlds")).await;
    assert!(b.text("main").await.contains(&w.name));
    both_widths(&b, "worlds").await;
    b.goto(&format!("{base}/worlds/{}", w.id)).await;
    assert_eq!(
        b.js(
            "return document.querySelector('#picture svg') !== null;",
            json!([])
        )
        .await,
        json!(true)
    );
    both_widths(&b, "world").await;
    b.goto(&format!("{base}/alphabets")).await;
    both_widths(&b, "alphabets").await;
    b.goto(&format!("{base}/alphabets/{}", a.id)).await;
    assert!(b.text("#notation").await.contains("forward = ("));
    both_widths(&b, "alphabet").await;

    b.close().await;
    app.stop().await;
}

#[tokio::test]
async fn web_writes_need_the_token_when_one_is_configured() {
    let _serial = SERIAL.lock().await;
    let Some(b) = Browser::start().await else {
        return;
    };
    let app = TestApp::spawn_with(mdle_server::Config {
        token: Some("s3cret".into()),
        ..test_config()
    })
    .await;
    let base = app.client.base().to_string();
    let doc = serde_json::to_value(small_mission()).unwrap().to_string();

    // A write without the token, from the page itself: refused.
    b.goto(&format!("{base}/submit")).await;
    b.js(
        "document.querySelector('#document').value = arguments[0]; document.querySelector('#submit-token').required = false;",
        json!([doc]),
    )
    .await;
    b.click_and_load("#submit").await;
    b.wait_until(
        "return document.title.startsWith('Unauthorized');",
        WAIT,
        "the refusal page",
    )
    .await;
    assert!(b.text("main").await.contains("token"));
    // Reads stay open.
    b.goto(&format!("{base}/missions")).await;
    assert!(b.text("h1").await.contains("Missions"));

    // With the token in the field: accepted, and kept for the tab.
    b.goto(&format!("{base}/submit")).await;
    b.js(
        "document.querySelector('#document').value = arguments[0];",
        json!([doc]),
    )
    .await;
    b.type_into("#submit-token", "s3cret").await;
    b.click_and_load("#submit").await;
    // The new mission's page, once it has ended (a live page reloads itself at the end).
    b.wait_until(
        "return /\\/missions\\/\\d+$/.test(location.pathname) && document.readyState === 'complete' && document.querySelector('#live:not([data-live])') !== null;",
        WAIT,
        "the new mission's page, ended",
    )
    .await;
    assert_eq!(
        b.js("return sessionStorage.getItem('mdle-token');", json!([]))
            .await,
        json!("s3cret")
    );
    b.goto(&format!("{base}/submit")).await;
    assert_eq!(
        b.js(
            "return document.querySelector('#submit-token').value;",
            json!([])
        )
        .await,
        json!("s3cret"),
        "the token field is filled from the tab's storage"
    );
    b.close().await;

    // A cross-site form post is refused even with the token.
    let http = reqwest::Client::new();
    let r = http
        .post(format!("{base}/submit"))
        .header("Origin", "http://evil.example")
        .form(&[("document", doc.as_str()), ("token", "s3cret")])
        .send()
        .await
        .unwrap();
    assert_eq!(r.status(), 403);
    app.stop().await;
}

#[tokio::test]
async fn web_browsing_and_forms_work_without_javascript() {
    let _serial = SERIAL.lock().await;
    let Some(b) = Browser::start_without_js().await else {
        return;
    };
    let app = TestApp::spawn().await;
    let base = app.client.base().to_string();
    gamma1(&app).await;

    b.goto(&format!("{base}/")).await;
    assert!(b.element_text("#bank-table").await.contains("gamma1"));
    b.type_into("input[name=model]", "unicycle").await;
    b.click("form.filters button[type=submit]").await;
    b.wait_for_url(|u| u.contains("model=unicycle"), WAIT, "the filtered bank")
        .await;
    assert!(b.element_text("#bank-table").await.contains("unicycle"));

    b.goto(&format!("{base}/bank/1")).await;
    assert!(b.element_text("#notation").await.contains("forward = ("));

    // A submission by form, then the mission's page refreshes itself until it ends.
    b.goto(&format!("{base}/submit")).await;
    let doc = serde_json::to_value(small_mission()).unwrap().to_string();
    b.type_into("#document", &doc).await;
    b.click("#submit").await;
    b.wait_for_url(|u| u.contains("/missions/"), WAIT, "the new mission's page")
        .await;
    let until = tokio::time::Instant::now() + WAIT;
    loop {
        let status = b.element_text_or_empty("[data-field=status]").await;
        if status == "succeeded" {
            break;
        }
        assert!(
            tokio::time::Instant::now() < until,
            "the page still shows {status:?}"
        );
        tokio::time::sleep(Duration::from_millis(100)).await;
    }

    // A long mission: no script follows it (JavaScript is off), Cancel is a plain form.
    let id = app
        .client
        .submit(&long_mission(15_000.0), false, None)
        .await
        .unwrap()
        .id();
    app.wait_running(id).await;
    b.goto(&format!("{base}/missions/{id}")).await;
    tokio::time::sleep(Duration::from_millis(1500)).await;
    assert_eq!(
        b.attribute("#live", "data-updates").await,
        serde_json::Value::Null,
        "no script ran"
    );
    b.click("#cancel").await;
    let until = tokio::time::Instant::now() + WAIT;
    loop {
        if b.element_text_or_empty("[data-field=status]").await == "cancelled" {
            break;
        }
        assert!(tokio::time::Instant::now() < until, "not cancelled");
        tokio::time::sleep(Duration::from_millis(100)).await;
    }
    b.close().await;
    app.stop().await;
}

/// Without a browser: every page route answers, with the right content type;
/// none of them is part of the JSON API's contract.
#[tokio::test]
async fn web_every_page_route_answers_and_none_is_in_the_api_contract() {
    let app = TestApp::spawn().await;
    let base = app.client.base().to_string();
    gamma1(&app).await;
    let world = example("pnmr-field.json").world.unwrap();
    let w = app.client.create_world(&world).await.unwrap();
    let a = app
        .client
        .create_alphabet(&example("wander-gamma1.json").alphabet.unwrap())
        .await
        .unwrap();
    let spec =
        std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/openapi.yaml")).unwrap();
    let http = reqwest::Client::new();
    for (method, path) in mdle_server::web::PAGES {
        assert!(
            !spec.contains(&format!("\n  {path}:")),
            "{path} is a page, not an API path"
        );
        if *method != "GET" {
            continue;
        }
        let id = if path.starts_with("/worlds") {
            w.id
        } else if path.starts_with("/alphabets") {
            a.id
        } else {
            1
        };
        let url = format!("{base}{}", path.replace("{id}", &id.to_string()));
        let r = http.get(&url).send().await.unwrap();
        assert_eq!(r.status(), 200, "{url}");
        let ct = r.headers()["content-type"].to_str().unwrap().to_string();
        let want = if path.ends_with(".css") {
            "text/css"
        } else if path.ends_with(".js") {
            "text/javascript"
        } else if path.ends_with(".svg") {
            "image/svg+xml"
        } else if path.ends_with("/live") {
            "text/event-stream"
        } else {
            "text/html"
        };
        assert!(ct.starts_with(want), "{url}: {ct}");
    }
    // A browser asking for a missing page gets a page; the API keeps its JSON errors.
    let r = http
        .get(format!("{base}/nowhere"))
        .header("Accept", "text/html")
        .send()
        .await
        .unwrap();
    assert_eq!(r.status(), 404);
    assert!(r.headers()["content-type"]
        .to_str()
        .unwrap()
        .starts_with("text/html"));
    let r = http
        .get(format!("{base}/v1/nowhere"))
        .header("Accept", "text/html")
        .send()
        .await
        .unwrap();
    assert_eq!(r.status(), 404);
    assert!(r.headers()["content-type"]
        .to_str()
        .unwrap()
        .starts_with("application/json"));
    let r = http.get(format!("{base}/bank/999")).send().await.unwrap();
    assert_eq!(r.status(), 404);
    assert!(r.text().await.unwrap().contains("not found"));
    app.stop().await;
}

/// The bank page searches by effect (`near=`, nearest first, one page) and
/// names a malformed effect; no browser needed.
#[tokio::test]
async fn web_bank_searches_by_effect() {
    let app = TestApp::spawn().await;
    let base = app.client.base().to_string();
    gamma1(&app).await;
    let http = reqwest::Client::new();
    // Γ1's first forward behavior moved 190 straight ahead: its effect is (190, 0, 0).
    let page = http
        .get(format!("{base}/bank?near=190,0,0&limit=1"))
        .send()
        .await
        .unwrap();
    assert_eq!(page.status(), 200);
    let html = page.text().await.unwrap();
    let nearest = app
        .client
        .bank(&mdle_wire::api::BankQuery {
            limit: Some(1),
            ..mdle_wire::api::BankQuery::near(190.0, 0.0, 0.0)
        })
        .await
        .unwrap();
    let first = &nearest.items[0];
    assert!(
        (first.core.effect.dx - 190.0).abs() < 1e-6,
        "{:?}",
        first.core.effect
    );
    assert!(
        html.contains(&format!("/bank/{}\"", first.id)),
        "the page lists the nearest entry {}",
        first.id
    );
    assert!(
        html.contains("value=\"190,0,0\""),
        "the search is kept in the form"
    );
    let bad = http
        .get(format!("{base}/bank?near=1,2"))
        .send()
        .await
        .unwrap();
    assert_eq!(bad.status(), 400);
    assert!(bad.text().await.unwrap().contains("effect"));
    app.stop().await;
}

/// One bearer check for the API and the pages: a form posted with the token
/// in `Authorization` (no token field) is accepted whatever the case of the
/// scheme (RFC 9110), as the API accepts it; a wrong token is refused.
#[tokio::test]
async fn web_forms_take_the_bearer_scheme_in_any_case() {
    let app = TestApp::spawn_with(mdle_server::Config {
        token: Some("s3cret".into()),
        ..test_config()
    })
    .await;
    let base = app.client.base().to_string();
    let doc = serde_json::to_value(small_mission()).unwrap().to_string();
    let http = reqwest::Client::builder()
        .redirect(reqwest::redirect::Policy::none())
        .build()
        .unwrap();
    for (authorization, accepted) in [
        ("bearer s3cret", true),
        ("BEARER s3cret", true),
        ("Bearer s3cret", true),
        ("bearer wrong", false),
    ] {
        let r = http
            .post(format!("{base}/submit"))
            .header("Authorization", authorization)
            .form(&[("document", doc.as_str())])
            .send()
            .await
            .unwrap();
        if accepted {
            assert!(
                r.status().is_redirection(),
                "{authorization}: {}",
                r.status()
            );
        } else {
            assert_eq!(r.status(), 401, "{authorization}");
        }
    }
    app.stop().await;
}

/// The pages print the notation's numbers for people: six significant
/// digits, the exact literal on hover; the API keeps the exact value.
#[tokio::test]
async fn web_notation_numbers_are_rounded_with_the_exact_value_on_hover() {
    let app = TestApp::spawn().await;
    let base = app.client.base().to_string();
    let mut alphabet: AlphabetDoc = example("wander-gamma1.json").alphabet.unwrap();
    alphabet.atoms[0].t = 38.00000000000101;
    let a = app.client.create_alphabet(&alphabet).await.unwrap();
    let html = reqwest::get(format!("{base}/alphabets/{}", a.id))
        .await
        .unwrap()
        .text()
        .await
        .unwrap();
    assert!(
        html.contains(r#"<span class="exact" title="38.00000000000101">38</span>"#),
        "{html}"
    );
    assert_eq!(
        app.client.alphabet(a.id).await.unwrap().document.atoms[0].t,
        38.00000000000101
    );
    app.stop().await;
}
