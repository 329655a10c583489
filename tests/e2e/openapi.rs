//! `openapi.yaml` and the router agree, and the file's examples match its schemas.

use crate::helpers::TestApp;
use crate::schema::Spec;
use mdle_server::service::ROUTES;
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

#[test]
fn every_route_is_documented_and_every_documented_path_is_routed() {
    let spec = Spec::load();
    assert_eq!(spec.doc["openapi"], "3.0.3");
    let routed: BTreeSet<(String, String)> = ROUTES
        .iter()
        .map(|(m, p)| (m.to_string(), p.to_string()))
        .collect();
    let documented = documented(&spec);
    let missing: Vec<_> = routed.difference(&documented).collect();
    let extra: Vec<_> = documented.difference(&routed).collect();
    assert!(
        missing.is_empty(),
        "routes not in openapi.yaml: {missing:?}"
    );
    assert!(
        extra.is_empty(),
        "paths of openapi.yaml not routed: {extra:?}"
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
    for (method, path) in ROUTES {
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
