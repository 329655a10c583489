//! `POST /v1/models/analyze` (docs/controllability.md) through the client: the
//! rank of the control Lie algebra, the simple alphabet of Prop. 6.4.1 (which
//! the server then stores), an alphabet's own rank, and the 422s naming the field.

use crate::helpers::TestApp;
use crate::schema::Spec;
use mdle_client::client::Error;
use mdle_wire::analyze::AnalyzeRequest;
use serde_json::{json, Value};

fn req(v: Value) -> AnalyzeRequest {
    serde_json::from_value(v).expect("an analysis request")
}

/// The path of the first detail of a 422.
fn field_of(e: &Error) -> String {
    match e {
        Error::Api {
            status: 422,
            details,
            ..
        } => details[0]["path"].as_str().unwrap_or_default().to_string(),
        other => panic!("expected a 422, got {other}"),
    }
}

#[tokio::test]
async fn the_unicycle_is_controllable_and_its_simple_alphabet_is_stored() {
    let app = TestApp::spawn().await;
    let spec = Spec::load();
    let a = app
        .client
        .analyze_model(&req(json!({"model": "unicycle"})))
        .await
        .unwrap();
    spec.validate_named("Analysis", &serde_json::to_value(&a).unwrap())
        .unwrap();
    assert_eq!((a.dimension, a.rank, a.controllable), (3, 3, Some(true)));
    assert_eq!(a.brackets, ["b1", "b2", "[b1,b2]"]);
    assert_eq!(a.at.len(), 3);
    // Prop. 6.4.1's alphabet is a valid document for POST /v1/alphabets.
    let stored = app.client.create_alphabet(&a.alphabet).await.unwrap();
    assert_eq!(stored.document.atoms.len(), 2);
    app.stop().await;
}

#[tokio::test]
async fn an_alphabet_with_only_forward_does_not_steer_a_unicycle() {
    let app = TestApp::spawn().await;
    let a = app
        .client
        .analyze_model(&req(json!({"model": "unicycle", "at": [1, 2, 0.5],
            "alphabet": {"name": "fwd", "model": "unicycle",
                "atoms": [{"name": "forward", "u": [1, 0], "xi": "true", "t": 1}]}})))
        .await
        .unwrap();
    assert_eq!(a.rank, 3);
    assert_eq!(a.at, [1.0, 2.0, 0.5]);
    assert_eq!((a.alphabet_rank, a.alphabet_steers), (Some(1), Some(false)));
    assert!(a.message.unwrap().contains("rank 1 of 3"));
    app.stop().await;
}

#[tokio::test]
async fn the_car_drift_and_rank_deficient_models() {
    let app = TestApp::spawn().await;
    let car = json!({"state": ["x", "y", "theta", "phi"], "inputs": ["v", "w"],
        "g": [["cos(theta)", "sin(theta)", "tan(phi)/2.5", "0"], ["0", "0", "0", "1"]]});
    let a = app
        .client
        .analyze_model(&req(json!({"model": car})))
        .await
        .unwrap();
    assert_eq!((a.rank, a.controllable), (4, Some(true)));
    assert_eq!(a.brackets, ["b1", "b2", "[b1,b2]", "[b1,[b1,b2]]"]);
    let line = json!({"state": ["x", "y"], "inputs": ["u"], "g": [["1", "1"]]});
    let a = app
        .client
        .analyze_model(&req(json!({"model": line})))
        .await
        .unwrap();
    assert_eq!((a.rank, a.controllable), (1, Some(false)));
    let drift = json!({"state": ["x", "y"], "inputs": ["u"], "f": ["y", "0"], "g": [["0", "1"]]});
    let a = app
        .client
        .analyze_model(&req(json!({"model": drift})))
        .await
        .unwrap();
    assert_eq!((a.drift_free, a.controllable, a.rank), (false, None, 2));
    assert!(a.message.unwrap().contains("accessibility"));
    // The JSON says `null`, not an absent field.
    let raw = app
        .client
        .raw(
            reqwest::Method::POST,
            "/v1/models/analyze",
            Some("application/json"),
            serde_json::to_vec(&json!({"model": drift})).unwrap(),
        )
        .await
        .unwrap();
    assert_eq!(raw.status, 200);
    assert_eq!(raw.json()["controllable"], Value::Null);
    app.stop().await;
}

#[tokio::test]
async fn bad_inputs_are_422_naming_the_field() {
    let app = TestApp::spawn().await;
    for (body, path) in [
        (
            json!({"model": {"state": ["x", "y"], "inputs": ["u"], "g": [["1", "sign(y)"]]}}),
            "model.g[0][1]",
        ),
        (json!({"model": "unicycle", "at": [0, 0]}), "at"),
        (
            json!({"model": "unicycle", "alphabet": {"name": "a", "model": "unicycle",
                "atoms": [{"name": "seek", "u": ["goal_bearing", 1], "t": 1}]}}),
            "alphabet.atoms[0].u[0]",
        ),
    ] {
        let e = app.client.analyze_model(&req(body)).await.unwrap_err();
        assert_eq!(field_of(&e), path, "{e}");
    }
    let e = app
        .client
        .analyze_model(&req(
            json!({"model": {"state": ["x", "y"], "inputs": ["u"], "g": [["1", "y < 0"]]}}),
        ))
        .await
        .unwrap_err();
    assert!(
        e.to_string().contains("`<` cannot be differentiated"),
        "{e}"
    );
    app.stop().await;
}

/// An alphabet whose atoms cannot steer its model is stored (a sub-task may
/// need no more) with a `warning` naming the rank reached.
#[tokio::test]
async fn storing_an_alphabet_that_cannot_steer_answers_201_with_a_warning() {
    let app = TestApp::spawn().await;
    let doc = |atoms: Value| -> mdle_wire::doc::AlphabetDoc {
        serde_json::from_value(json!({"name": "a", "model": "unicycle", "atoms": atoms})).unwrap()
    };
    let stored = app
        .client
        .create_alphabet(&doc(json!([{"name": "forward", "u": [1, 0], "t": 1}])))
        .await
        .unwrap();
    let w = stored.warning.expect("a warning");
    assert!(w.contains("rank 1 of 3 (by forward)"), "{w}");
    // Read back, the stored alphabet carries no warning: it is the answer's.
    let again = app.client.alphabet(stored.id).await.unwrap();
    assert_eq!(again.warning, None);
    let steer = app
        .client
        .create_alphabet(&doc(json!([{"name": "move", "u": [1, 0], "t": 1},
            {"name": "turn", "u": [0, 1], "t": 1}])))
        .await
        .unwrap();
    assert_eq!(steer.warning, None);
    app.stop().await;
}

/// The alphabet's page shows the model's rank and brackets beside its atoms' rank.
#[tokio::test]
async fn the_alphabet_page_shows_what_its_atoms_can_steer() {
    let app = TestApp::spawn().await;
    let doc: mdle_wire::doc::AlphabetDoc = serde_json::from_value(json!({"name": "a",
        "model": "unicycle", "atoms": [{"name": "forward", "u": [1, 0], "t": 1}]}))
    .unwrap();
    let a = app.client.create_alphabet(&doc).await.unwrap();
    let html = reqwest::get(format!("{}/alphabets/{}", app.client.base(), a.id))
        .await
        .unwrap()
        .text()
        .await
        .unwrap();
    assert!(html.contains("Steering (§6.4)"), "{html}");
    assert!(html.contains("rank 3 of 3, controllable"), "{html}");
    assert!(html.contains("b1, b2, [b1,b2]"), "{html}");
    assert!(
        html.contains("rank 1 of 3, they cannot steer the model to every state"),
        "{html}"
    );
    app.stop().await;
}
