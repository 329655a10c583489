//! The paper's notation over HTTP (docs/notation.md): `text/x-mdle` bodies
//! and bank entries read with `Accept: text/x-mdle`.

use crate::helpers::{example, examples_dir, TestApp};
use mdle_wire::api::BankQuery;
use mdle_wire::notation;
use reqwest::Method;

#[tokio::test]
async fn a_mission_in_the_notation_runs_as_its_json_twin() {
    let app = TestApp::spawn().await;
    let text = std::fs::read_to_string(examples_dir().join("wander-gamma1.mdle")).unwrap();
    let r = app
        .client
        .submit_text(&text, true)
        .await
        .unwrap()
        .finished()
        .expect("ended");
    // The document stored is the JSON twin's, and it ran as Example 6.2.2 does.
    assert_eq!(r.document, example("wander-gamma1.json"));
    assert_eq!(r.performance.as_ref().map(|p| p.theta), Some(602.0));

    // Every bank entry reads in the notation, and that text is its body.
    let bank = app.client.bank(&BankQuery::default()).await.unwrap();
    assert!(!bank.items.is_empty());
    for e in &bank.items {
        let text = app.client.bank_entry_notation(e.id).await.unwrap();
        assert!(
            text.starts_with(&format!("# bank entry {}", e.id)),
            "{text}"
        );
        assert_eq!(
            notation::parse_bank_body(&text).unwrap(),
            e.core.body,
            "{text}"
        );
        // `GET /v1/bank/{id}` still answers the same text to `Accept: text/x-mdle`.
        let by_accept = reqwest::Client::new()
            .get(format!("{}/v1/bank/{}", app.client.base(), e.id))
            .header("Accept", "text/x-mdle")
            .send()
            .await
            .unwrap()
            .text()
            .await
            .unwrap();
        assert_eq!(by_accept, text);
    }
    app.stop().await;
}

#[tokio::test]
async fn text_errors_give_the_place_or_the_field_path() {
    let app = TestApp::spawn().await;
    let post = |body: &str| {
        app.client.raw(
            Method::POST,
            "/v1/missions",
            Some("text/x-mdle"),
            body.as_bytes().to_vec(),
        )
    };
    // A syntax error: 400 with the line and column.
    let r =
        post("mission m\nrobot unicycle\nstart (0, 0, 0)\nplan\n  p = ((go, (1, 0) 5), _, _)\n")
            .await
            .unwrap();
    assert_eq!(r.status, 400);
    let e = r.error().unwrap();
    assert_eq!(e.error.code, "malformed_mdle");
    assert!(
        e.error.message.contains("line 5, column 20"),
        "{}",
        e.error.message
    );
    // A validation error: 422 naming the field path, as for JSON.
    let r = post(
        "mission m\nrobot unicycle\n  sensor range = range max_range 100\nstart (0, 0, 0)\n\
         alphabet a over unicycle alpha_range [-5, 5]\n  forward = ((1, 0), range > 10, 1)\n\
         plan\n  p = ((forward, (6, 0), _), _, _)\n",
    )
    .await
    .unwrap();
    assert_eq!(r.status, 422);
    let e = r.error().unwrap();
    let paths: Vec<String> = e
        .error
        .details
        .as_array()
        .unwrap()
        .iter()
        .map(|d| d["path"].as_str().unwrap_or("").to_string())
        .collect();
    assert!(
        paths.iter().any(|p| p == "plan[0].behaviors[0].alpha[0]"),
        "{paths:?}"
    );
    // A missing section: 422 on the field.
    let r = post("mission m\nrobot unicycle\n").await.unwrap();
    assert_eq!(r.status, 422);
    assert_eq!(r.error().unwrap().error.details[0]["path"], "start");
    app.stop().await;
}

#[tokio::test]
async fn an_alphabet_in_the_notation_is_stored_as_its_json() {
    let app = TestApp::spawn().await;
    let text = "Σ wander over unicycle alpha_range [-5, 5]\n  forward = ((1, 0), range > 10, 1)\n  turn = (U: (0, 1), ξ: true, T: 1)\n";
    let stored = app.client.create_alphabet_text(text).await.unwrap();
    assert_eq!(stored.document, notation::parse_alphabet(text).unwrap());
    assert_eq!(stored.document.atoms[1].xi, Some("true".into()));
    let r = app
        .client
        .raw(
            Method::POST,
            "/v1/alphabets",
            Some("text/x-mdle"),
            b"alphabet a over unicycle\n  f = ((1, 0), x > 1, 1)\n  g = ((2, 0), x>1, 1)\n"
                .to_vec(),
        )
        .await
        .unwrap();
    assert_eq!(r.status, 422);
    app.stop().await;
}
