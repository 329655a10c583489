//! Bad inputs: each answered with the right 4xx and error body, the server still serving.

use crate::helpers::{example_json, TestApp};
use crate::schema::Spec;
use reqwest::Method;
use serde_json::{json, Value};

struct Case {
    what: &'static str,
    method: Method,
    path: String,
    content_type: Option<&'static str>,
    body: Vec<u8>,
    status: u16,
    code: &'static str,
    /// A substring of one of the `details[].path`.
    field: Option<&'static str>,
}

fn case(
    what: &'static str,
    path: &str,
    body: Value,
    status: u16,
    code: &'static str,
    field: Option<&'static str>,
) -> Case {
    Case {
        what,
        method: Method::POST,
        path: path.to_string(),
        content_type: Some("application/json"),
        body: serde_json::to_vec(&body).unwrap(),
        status,
        code,
        field,
    }
}

fn gamma1_with(f: impl FnOnce(&mut Value)) -> Value {
    let mut v = example_json("wander-gamma1.json");
    f(&mut v);
    v
}

#[tokio::test]
async fn every_bad_input_gets_its_4xx_and_error_body() {
    let app = TestApp::spawn().await;
    let spec = Spec::load();
    let mut cases = vec![
        Case {
            what: "malformed JSON",
            method: Method::POST,
            path: "/v1/missions".into(),
            content_type: Some("application/json"),
            body: b"{\"name\": \"m\", ".to_vec(),
            status: 400,
            code: "malformed_json",
            field: None,
        },
        Case {
            what: "trailing garbage",
            method: Method::POST,
            path: "/v1/worlds".into(),
            content_type: Some("application/json"),
            body: b"{\"name\": \"w\"} x".to_vec(),
            status: 400,
            code: "malformed_json",
            field: None,
        },
        Case {
            what: "wrong content type",
            method: Method::POST,
            path: "/v1/missions".into(),
            content_type: Some("text/plain"),
            body: serde_json::to_vec(&example_json("wander-gamma1.json")).unwrap(),
            status: 415,
            code: "unsupported_media_type",
            field: None,
        },
        Case {
            what: "no content type",
            method: Method::POST,
            path: "/v1/worlds".into(),
            content_type: None,
            body: b"{\"name\": \"w\"}".to_vec(),
            status: 415,
            code: "unsupported_media_type",
            field: None,
        },
        Case {
            what: "body over the limit",
            method: Method::POST,
            path: "/v1/worlds".into(),
            content_type: Some("application/json"),
            body: {
                let mut b = b"{\"name\": \"".to_vec();
                b.extend(std::iter::repeat_n(b'a', 5 * 1024 * 1024));
                b.extend(b"\"}");
                b
            },
            status: 413,
            code: "payload_too_large",
            field: None,
        },
        case(
            "unknown field alpah",
            "/v1/missions",
            gamma1_with(|v| {
                let b = &mut v["plan"][0]["behaviors"][0];
                let alpha = b["alpha"].take();
                b.as_object_mut().unwrap().remove("alpha");
                b["alpah"] = alpha;
            }),
            422,
            "invalid_document",
            Some("plan[0].behaviors[0].alpah"),
        ),
        case(
            "unknown top-level field",
            "/v1/missions",
            gamma1_with(|v| v["max_tme"] = json!(5)),
            422,
            "invalid_document",
            Some("max_tme"),
        ),
        case(
            "missing field",
            "/v1/missions",
            gamma1_with(|v| {
                v.as_object_mut().unwrap().remove("robot");
            }),
            422,
            "invalid_document",
            Some("robot"),
        ),
        case(
            "wrong type",
            "/v1/missions",
            gamma1_with(|v| v["dt"] = json!("fast")),
            422,
            "invalid_document",
            Some("dt"),
        ),
        case(
            "a unicycle start without its heading",
            "/v1/missions",
            gamma1_with(|v| v["start"] = json!([0, 0])),
            422,
            "invalid_document",
            Some("start"),
        ),
        case(
            "unknown atom",
            "/v1/missions",
            gamma1_with(|v| v["plan"][0]["behaviors"][0]["atom"] = json!("fly")),
            422,
            "invalid_document",
            Some("plan[0].behaviors[0]"),
        ),
        case(
            "missing timer on a repeat",
            "/v1/missions",
            gamma1_with(|v| {
                v["plan"][0].as_object_mut().unwrap().remove("t");
            }),
            422,
            "invalid_document",
            Some("plan[0]"),
        ),
        case(
            "negative dt",
            "/v1/missions",
            gamma1_with(|v| v["dt"] = json!(-0.01)),
            422,
            "invalid_document",
            Some("dt"),
        ),
        case(
            "huge number",
            "/v1/missions",
            gamma1_with(|v| v["plan"][0]["behaviors"][0]["beta"] = json!(1e300)),
            422,
            "invalid_document",
            Some("plan[0].behaviors[0].beta"),
        ),
        case(
            "huge max_time",
            "/v1/missions",
            gamma1_with(|v| v["max_time"] = json!(1e8)),
            422,
            "invalid_document",
            Some("max_time"),
        ),
        case(
            "wrong arity of u",
            "/v1/missions",
            gamma1_with(|v| v["alphabet"]["atoms"][0]["u"] = json!([1, 0, 0])),
            422,
            "invalid_document",
            Some("alphabet.atoms[0].u"),
        ),
        case(
            "expression syntax error",
            "/v1/missions",
            gamma1_with(|v| v["alphabet"]["atoms"][0]["xi"] = json!("range >")),
            422,
            "invalid_document",
            Some("alphabet.atoms[0].xi"),
        ),
        case(
            "unknown identifier",
            "/v1/missions",
            gamma1_with(|v| v["alphabet"]["atoms"][0]["xi"] = json!("rnage > 10")),
            422,
            "invalid_document",
            Some("alphabet.atoms[0].xi"),
        ),
        case(
            "unknown world id",
            "/v1/missions",
            gamma1_with(|v| {
                v.as_object_mut().unwrap().remove("world");
                v["world_id"] = json!(987654);
            }),
            422,
            "invalid_document",
            Some("world_id"),
        ),
        case(
            "unknown alphabet id",
            "/v1/missions",
            gamma1_with(|v| {
                v.as_object_mut().unwrap().remove("alphabet");
                v["alphabet_id"] = json!(987654);
            }),
            422,
            "invalid_document",
            Some("alphabet_id"),
        ),
        case(
            "unknown bank entry",
            "/v1/missions",
            gamma1_with(|v| v["plan"][0]["behaviors"][0] = json!({"bank": 987654})),
            422,
            "invalid_document",
            Some("plan[0].behaviors[0].bank"),
        ),
        case(
            "dependent atoms",
            "/v1/alphabets",
            json!({"name": "dep", "model": "unicycle", "atoms": [
                {"name": "slow", "u": [1, 0], "xi": "true", "t": 1},
                {"name": "fast", "u": [3, 0], "xi": "true", "t": 1}]}),
            422,
            "invalid_document",
            None,
        ),
        case(
            "world with a bad obstacle",
            "/v1/worlds",
            json!({"name": "w", "obstacles": [{"type": "circle", "center": [0, 0], "radius": -1}]}),
            422,
            "invalid_document",
            Some("obstacles[0]"),
        ),
        case(
            "civ with unknown field",
            "/v1/missions/1/civ",
            json!({"behavior": "b", "vlaue": true}),
            422,
            "invalid_document",
            Some("vlaue"),
        ),
    ];
    let get = |what, path: &str, status, code| Case {
        what,
        method: Method::GET,
        path: path.to_string(),
        content_type: None,
        body: Vec::new(),
        status,
        code,
        field: None,
    };
    cases.extend([
        get("unknown mission", "/v1/missions/987654", 404, "not_found"),
        get("unknown bank entry", "/v1/bank/987654", 404, "not_found"),
        get("unknown world", "/v1/worlds/987654", 404, "not_found"),
        get("unknown alphabet", "/v1/alphabets/987654", 404, "not_found"),
        get(
            "unknown mission svg",
            "/v1/missions/987654/trajectory.svg",
            404,
            "not_found",
        ),
        get("id not an integer", "/v1/missions/abc", 400, "invalid_path"),
        get("unknown route", "/v2/nothing", 404, "no_route"),
        get("limit 0", "/v1/missions?limit=0", 400, "invalid_query"),
        get(
            "limit too large",
            "/v1/bank?limit=501",
            400,
            "invalid_query",
        ),
        get(
            "foreign cursor",
            "/v1/bank?cursor=zzz",
            400,
            "invalid_cursor",
        ),
        get(
            "bad theta cursor",
            "/v1/bank?sort=theta&cursor=tNaN:1",
            400,
            "invalid_cursor",
        ),
        get(
            "unknown status",
            "/v1/missions?status=flying",
            400,
            "invalid_query",
        ),
        get("unknown kind", "/v1/bank?kind=robot", 400, "invalid_query"),
    ]);
    cases.push(Case {
        what: "wrong method",
        method: Method::DELETE,
        path: "/v1/missions".into(),
        content_type: None,
        body: Vec::new(),
        status: 405,
        code: "method_not_allowed",
        field: None,
    });
    let mut failures = Vec::new();
    for c in &cases {
        let r = app
            .client
            .raw(c.method.clone(), &c.path, c.content_type, c.body.clone())
            .await
            .unwrap_or_else(|e| panic!("{}: request failed: {e}", c.what));
        let body = r.json();
        let ok_status = r.status == c.status;
        let ok_code = body["error"]["code"] == c.code;
        let ok_field = c.field.is_none_or(|f| {
            body["error"]["details"].as_array().is_some_and(|d| {
                d.iter()
                    .any(|d| d["path"].as_str().is_some_and(|p| p.contains(f)))
            })
        });
        if let Err(e) = spec.validate_named("Error", &body) {
            failures.push(format!(
                "{}: error body does not match the schema: {e}",
                c.what
            ));
        }
        if !(ok_status && ok_code && ok_field) {
            failures.push(format!(
                "{}: expected {} {} {:?}, got {} {}",
                c.what,
                c.status,
                c.code,
                c.field,
                r.status,
                String::from_utf8_lossy(&r.body[..r.body.len().min(400)])
            ));
        }
        // Still serving.
        app.client
            .health()
            .await
            .unwrap_or_else(|e| panic!("after {}: server not healthy: {e}", c.what));
    }
    assert!(failures.is_empty(), "{}", failures.join("\n"));
    // Nothing was stored by the rejected submissions.
    let missions = app.client.missions(None, None, None).await.unwrap();
    assert!(
        missions.items.is_empty(),
        "rejected missions were stored: {:?}",
        missions.items
    );
    app.stop().await;
}

/// Regression: with `--body-limit` set, a body over it is a 413 that names the
/// configured limit (it named the default 4 MiB), for JSON and for the
/// notation (`text/x-mdle`, whose extractor had its own copy of the mapping).
#[tokio::test]
async fn a_configured_body_limit_is_the_one_a_413_names() {
    let mut config = crate::helpers::test_config();
    config.body_limit = 1000;
    let app = TestApp::spawn_with(config).await;
    let http = reqwest::Client::new();
    let big = format!("{{\"name\": \"{}\"}}", "a".repeat(2000));
    for (path, ct) in [
        ("/v1/worlds", "application/json"),
        ("/v1/missions", "text/x-mdle"),
    ] {
        let r = http
            .post(format!("{}{path}", app.client.base()))
            .header("content-type", ct)
            .body(big.clone())
            .send()
            .await
            .unwrap();
        assert_eq!(r.status(), 413, "{path} {ct}");
        let v: Value = r.json().await.unwrap();
        assert_eq!(v["error"]["code"], "payload_too_large");
        let msg = v["error"]["message"].as_str().unwrap_or_default();
        assert!(msg.contains("1000 bytes"), "{path} {ct}: {msg}");
    }
    app.stop().await;
}
