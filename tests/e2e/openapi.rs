//! `openapi.yaml` and the router agree, and the file's examples match its schemas.

use crate::helpers::TestApp;
use crate::schema::Spec;
use mdle_server::service::{api, route_table};
use reqwest::Method;
use std::collections::BTreeSet;

const METHODS: &[&str] = &["get", "post", "put", "patch", "delete", "head", "options"];

fn documented(spec: &Spec) -> BTreeSet<(String, String)> {
    let mut out = BTreeSet::new();
    for (path, item) in spec.doc["paths"].as_object().expect("paths") {
        for m in METHODS {
            if item.get(*m).is_some() {
                out.insert((m.to_uppercase(), path.clone()));
            }
        }
    }
    out
}

/// How the routes of a router and the operations of `openapi.yaml` differ.
#[derive(Debug, Default, PartialEq)]
struct Mismatch {
    /// Routed, not in the spec.
    undocumented: Vec<(String, String)>,
    /// In the spec, not routed.
    unrouted: Vec<(String, String)>,
}

/// Compares a router's table of `(method, path)` with the documented operations.
fn compare(routed: &[(&str, &str)], documented: &BTreeSet<(String, String)>) -> Mismatch {
    let routed: BTreeSet<(String, String)> = routed
        .iter()
        .map(|(m, p)| (m.to_string(), p.to_string()))
        .collect();
    Mismatch {
        undocumented: routed.difference(documented).cloned().collect(),
        unrouted: documented.difference(&routed).cloned().collect(),
    }
}

fn pairs(v: &[(&str, &str)]) -> Vec<(String, String)> {
    v.iter()
        .map(|(m, p)| (m.to_string(), p.to_string()))
        .collect()
}

#[test]
fn every_route_is_documented_and_every_documented_path_is_routed() {
    let spec = Spec::load();
    assert_eq!(spec.doc["openapi"], "3.0.3");
    let table = route_table();
    assert!(table.len() >= 19, "only {} routes recorded", table.len());
    let m = compare(&table, &documented(&spec));
    assert!(
        m.undocumented.is_empty(),
        "routes not in openapi.yaml: {:?}",
        m.undocumented
    );
    assert!(
        m.unrouted.is_empty(),
        "paths of openapi.yaml not routed: {:?}",
        m.unrouted
    );
}

/// The table is read from the router as it is built: a route added to it and
/// to no spec is reported, and so is a documented path that nothing routes.
#[test]
fn a_route_missing_from_the_spec_is_reported_and_so_is_a_path_missing_from_the_router() {
    let spec = Spec::load();
    let documented = documented(&spec);
    let routes = api()
        .get("/v1/undocumented", || async {})
        .post("/healthz", || async {});
    let m = compare(routes.table(), &documented);
    assert_eq!(
        m,
        Mismatch {
            undocumented: pairs(&[("GET", "/v1/undocumented"), ("POST", "/healthz")]),
            unrouted: vec![],
        }
    );
    // The recorded routes are a real router.
    let _ = routes.into_router();
    let without_bank: Vec<_> = route_table()
        .into_iter()
        .filter(|(_, p)| *p != "/v1/bank/{id}")
        .collect();
    let m = compare(&without_bank, &documented);
    assert_eq!(
        m,
        Mismatch {
            undocumented: vec![],
            unrouted: pairs(&[("GET", "/v1/bank/{id}")]),
        }
    );
}

#[test]
fn examples_in_the_file_validate_against_their_schemas() {
    let spec = Spec::load();
    let mut checked = 0;
    let mut failures = Vec::new();
    for (path, item) in spec.doc["paths"].as_object().unwrap() {
        for (method, op) in item.as_object().unwrap() {
            let Some(responses) = op.get("responses").and_then(|r| r.as_object()) else {
                continue;
            };
            for (status, resp) in responses {
                let resp = match resp.get("$ref").and_then(|r| r.as_str()) {
                    Some(r) => crate::schema::json_ref(&spec.doc, r).expect("response ref"),
                    None => resp,
                };
                let Some(content) = resp.get("content").and_then(|c| c.as_object()) else {
                    continue;
                };
                for (ct, media) in content {
                    let Some(example) = media.get("example") else {
                        continue;
                    };
                    checked += 1;
                    if let Err(e) = spec.validate(&media["schema"], example) {
                        failures.push(format!("{method} {path} {status} {ct}: {e}"));
                    }
                }
            }
        }
    }
    assert!(failures.is_empty(), "{}", failures.join("\n"));
    assert!(checked >= 10, "only {checked} examples in openapi.yaml");
}

#[tokio::test]
async fn every_documented_route_is_served_and_the_file_is_served() {
    let app = TestApp::spawn().await;
    let served = app.client.openapi().await.unwrap();
    assert_eq!(served, mdle_server::service::OPENAPI);
    for (method, path) in route_table() {
        let path = path.replace("{id}", "1");
        let method = Method::from_bytes(method.as_bytes()).unwrap();
        let r = app
            .client
            .raw(
                method.clone(),
                &path,
                Some("application/json"),
                b"{}".to_vec(),
            )
            .await
            .unwrap();
        let code = r.json()["error"]["code"].clone();
        assert!(
            code != "no_route" && r.status != 405,
            "{method} {path} is not routed: {} {code}",
            r.status
        );
        assert!(r.status < 500, "{method} {path}: {}", r.status);
    }
    app.stop().await;
}

/// `1234567` → `1 234 567`, the way the file writes large numbers in prose.
fn spaced(n: u64) -> String {
    let s = n.to_string();
    let mut out = String::new();
    for (i, c) in s.chars().enumerate() {
        if i > 0 && (s.len() - i).is_multiple_of(3) {
            out.push(' ');
        }
        out.push(c);
    }
    out
}

/// Every limit `openapi.yaml` states is the one the code enforces
/// (`mdle_wire::limits`, the one home of limits).
#[test]
fn the_spec_states_the_limits_of_the_code() {
    use mdle_wire::limits::*;
    let spec = Spec::load();
    let doc = &spec.doc;
    let num = |v: &serde_json::Value| v.as_f64().unwrap_or(f64::NAN);
    let schemas = &doc["components"]["schemas"];
    let m = &schemas["Mission"]["properties"];
    assert_eq!(num(&m["dt"]["minimum"]), MIN_DT);
    assert_eq!(num(&m["dt"]["maximum"]), MAX_DT);
    assert_eq!(num(&m["max_time"]["maximum"]), MAX_TIME);
    assert_eq!(num(&m["max_time"]["default"]), DEFAULT_MAX_TIME);
    assert_eq!(m["start"]["maxItems"], MAX_STATE);
    let caps = m["max_time"]["description"].as_str().unwrap_or_default();
    for text in [
        format!("{} s", spaced(MAX_TIME as u64)),
        format!("{} steps", spaced(MAX_STEPS)),
        format!("{} trajectory samples", spaced(MAX_SAMPLES as u64)),
        format!("{} events", spaced(MAX_EVENTS as u64)),
        format!("{DEFAULT_MISSION_DEADLINE_S} s of wall-clock"),
    ] {
        assert!(
            caps.contains(&text),
            "max_time's description lacks `{text}`: {caps}"
        );
    }
    let info = doc["info"]["description"].as_str().unwrap_or_default();
    for text in [
        format!("{} MiB", BODY_LIMIT >> 20),
        format!("±{MAX_ABS_NUMBER:e}"),
        format!("{MAX_STRING} bytes"),
        format!("{} items", spaced(MAX_ITEMS as u64)),
        format!("at most {} MiB of JSON", MAX_RESULT_BYTES >> 20),
        format!("the first {BANK_LOG_IN_RESULT} decisions"),
        format!("{DEFAULT_REQUEST_TIMEOUT_S} s until a response starts"),
        format!("{DEFAULT_WAIT_TIMEOUT_S} s for `?wait=true`"),
        format!("{DEFAULT_BODY_TIMEOUT_S} s for a request body"),
        format!("{DEFAULT_HEADER_TIMEOUT_S} s for a request head"),
        format!("{DEFAULT_IDLE_TIMEOUT_S} s idle"),
        format!("{DEFAULT_MAX_CONNECTIONS} open connections"),
        format!("{DEFAULT_MAX_IN_FLIGHT} requests in flight"),
    ] {
        assert!(info.contains(&text), "info lacks `{text}`: {info}");
    }
    let events = doc["paths"]["/v1/missions/{id}/events"]["get"]["responses"]["200"]["description"]
        .as_str()
        .unwrap_or_default();
    assert!(
        events.contains(&format!("the last {SSE_BACKLOG})")),
        "the events' description states the backlog: {events}"
    );
    assert_eq!(
        schemas["Sensor"]["oneOf"][1]["properties"]["count"]["maximum"],
        MAX_RING_COUNT
    );
    let import = doc["paths"]["/v1/bank/import"]["post"]["description"]
        .as_str()
        .unwrap_or_default();
    for text in [
        format!("lines of at most {} MiB", MAX_IMPORT_LINE >> 20),
        format!("at most {} lines", spaced(MAX_IMPORT_LINES as u64)),
        format!("at most {MAX_IMPORT_ERRORS_LISTED} listed"),
    ] {
        assert!(
            import.contains(&text),
            "the import's description lacks `{text}`: {import}"
        );
    }
    let b = &schemas["BankOptions"]["properties"];
    assert_eq!(
        num(&b["min_displacement"]["default"]),
        DEFAULT_MIN_DISPLACEMENT
    );
    assert_eq!(num(&b["min_turn"]["default"]), DEFAULT_MIN_TURN);
    assert_eq!(
        num(&b["group_displacement"]["default"]),
        DEFAULT_GROUP_DISPLACEMENT
    );
    assert_eq!(num(&b["group_turn"]["default"]), DEFAULT_GROUP_TURN);
    assert_eq!(num(&b["min_duration"]["maximum"]), MAX_TIMER);
    assert_eq!(num(&b["min_turn"]["maximum"]), std::f64::consts::PI);
    // Every page size, every number bound and every long array.
    let mut pages = 0;
    let mut stack = vec![doc];
    while let Some(v) = stack.pop() {
        match v {
            serde_json::Value::Object(o) => {
                if o.get("name").and_then(|n| n.as_str()) == Some("limit")
                    && o.get("in").and_then(|n| n.as_str()) == Some("query")
                {
                    pages += 1;
                    assert_eq!(o["schema"]["maximum"], MAX_PAGE, "{v}");
                    let d = o["description"].as_str().unwrap_or_default();
                    assert!(d.contains(&format!("default {DEFAULT_PAGE}")), "{d}");
                }
                if let Some(x) = o.get("maximum").and_then(|x| x.as_f64()) {
                    assert!(x < 1e8 || x == MAX_ABS_NUMBER, "a number bound {x} in {v}");
                }
                if let Some(n) = o.get("maxItems").and_then(|x| x.as_u64()) {
                    assert!(
                        n <= 64 || n == MAX_ITEMS as u64,
                        "an array bound {n} in {v}"
                    );
                }
                if let Some(n) = o.get("maxLength").and_then(|x| x.as_u64()) {
                    assert!(n <= MAX_STRING as u64, "a string bound {n} in {v}");
                }
                stack.extend(o.values());
            }
            serde_json::Value::Array(a) => stack.extend(a),
            _ => {}
        }
    }
    assert!(pages >= 4, "the listings' `limit` parameters were found");
}

/// What a generated client reads: `GET /v1/bank/{id}` declares only its JSON
/// model (the notation is `GET /v1/bank/{id}/notation`), and `/openapi.yaml`
/// declares the YAML text it serves whatever `Accept` asks.
#[tokio::test]
async fn the_spec_declares_the_media_types_served() {
    let spec = Spec::load();
    let media = |path: &str| -> Vec<String> {
        spec.doc["paths"][path]["get"]["responses"]["200"]["content"]
            .as_object()
            .unwrap()
            .keys()
            .cloned()
            .collect()
    };
    assert_eq!(media("/v1/bank/{id}"), ["application/json"]);
    assert_eq!(media("/v1/bank/{id}/notation"), ["text/x-mdle"]);
    assert_eq!(media("/openapi.yaml"), ["application/yaml"]);
    let app = TestApp::spawn().await;
    let r = reqwest::Client::new()
        .get(format!("{}/openapi.yaml", app.client.base()))
        .header("Accept", "application/json")
        .send()
        .await
        .unwrap();
    assert_eq!(r.headers()["content-type"], "application/yaml");
    app.stop().await;
}
