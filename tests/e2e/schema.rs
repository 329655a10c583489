//! A small validator for the OpenAPI 3.0 schema subset that `openapi.yaml` uses:
//! `$ref`, `type`, `nullable`, `enum`, `properties`, `required`,
//! `additionalProperties`, `items`, `minItems`/`maxItems`, `minimum`/`maximum`
//! (with the 3.0 boolean `exclusiveMinimum`/`exclusiveMaximum`),
//! `minLength`/`maxLength`, `oneOf`, `anyOf`, `allOf`.

use serde_json::Value;

/// The parsed `openapi.yaml`.
pub struct Spec {
    pub doc: Value,
}

impl Spec {
    /// Reads `openapi.yaml` at the repository root.
    pub fn load() -> Spec {
        let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("openapi.yaml");
        let text = std::fs::read_to_string(path).expect("openapi.yaml exists");
        Spec::parse(&text)
    }

    /// Parses an OpenAPI document.
    pub fn parse(text: &str) -> Spec {
        let yaml: serde_yaml::Value = serde_yaml::from_str(text).expect("openapi.yaml is YAML");
        Spec {
            doc: serde_json::to_value(yaml).expect("openapi.yaml maps to JSON"),
        }
    }

    /// Validates `value` against `#/components/schemas/{name}`.
    pub fn validate_named(&self, name: &str, value: &Value) -> Result<(), String> {
        let schema = json_ref(&self.doc, &format!("#/components/schemas/{name}"))
            .ok_or_else(|| format!("no schema {name}"))?
            .clone();
        self.validate(&schema, value)
    }

    /// Validates `value` against `schema`.
    pub fn validate(&self, schema: &Value, value: &Value) -> Result<(), String> {
        let mut errors = Vec::new();
        self.check(schema, value, "$", &mut errors, 0);
        if errors.is_empty() {
            Ok(())
        } else {
            errors.truncate(10);
            Err(errors.join("; "))
        }
    }

    fn check(&self, schema: &Value, v: &Value, at: &str, out: &mut Vec<String>, depth: usize) {
        if depth > 64 {
            out.push(format!("{at}: schema recursion too deep"));
            return;
        }
        if let Some(r) = schema.get("$ref").and_then(Value::as_str) {
            match json_ref(&self.doc, r) {
                Some(s) => self.check(s, v, at, out, depth + 1),
                None => out.push(format!("{at}: dangling $ref {r}")),
            }
            return;
        }
        if v.is_null() && schema.get("nullable").and_then(Value::as_bool) == Some(true) {
            return;
        }
        if let Some(all) = schema.get("allOf").and_then(Value::as_array) {
            for s in all {
                self.check(s, v, at, out, depth + 1);
            }
        }
        for key in ["oneOf", "anyOf"] {
            if let Some(alts) = schema.get(key).and_then(Value::as_array) {
                let passing = alts
                    .iter()
                    .filter(|s| {
                        let mut e = Vec::new();
                        self.check(s, v, at, &mut e, depth + 1);
                        e.is_empty()
                    })
                    .count();
                let ok = if key == "oneOf" {
                    passing == 1
                } else {
                    passing >= 1
                };
                if !ok {
                    out.push(format!(
                        "{at}: {passing} alternatives of {key} match {}",
                        short(v)
                    ));
                }
            }
        }
        if let Some(e) = schema.get("enum").and_then(Value::as_array) {
            if !e.contains(v) {
                out.push(format!("{at}: {} not in enum {e:?}", short(v)));
            }
        }
        if let Some(t) = schema.get("type").and_then(Value::as_str) {
            let ok = match t {
                "string" => v.is_string(),
                "number" => v.is_number(),
                "integer" => v.is_i64() || v.is_u64(),
                "boolean" => v.is_boolean(),
                "array" => v.is_array(),
                "object" => v.is_object(),
                _ => false,
            };
            if !ok {
                out.push(format!("{at}: expected {t}, got {}", short(v)));
                return;
            }
        }
        if let Some(x) = v.as_f64() {
            let excl_min = schema.get("exclusiveMinimum").and_then(Value::as_bool) == Some(true);
            let excl_max = schema.get("exclusiveMaximum").and_then(Value::as_bool) == Some(true);
            if let Some(m) = schema.get("minimum").and_then(Value::as_f64) {
                if x < m || (excl_min && x == m) {
                    out.push(format!("{at}: {x} below minimum {m}"));
                }
            }
            if let Some(m) = schema.get("maximum").and_then(Value::as_f64) {
                if x > m || (excl_max && x == m) {
                    out.push(format!("{at}: {x} above maximum {m}"));
                }
            }
        }
        if let Some(s) = v.as_str() {
            let n = s.chars().count() as u64;
            if schema
                .get("minLength")
                .and_then(Value::as_u64)
                .is_some_and(|m| n < m)
            {
                out.push(format!("{at}: string shorter than minLength"));
            }
            if schema
                .get("maxLength")
                .and_then(Value::as_u64)
                .is_some_and(|m| n > m)
            {
                out.push(format!("{at}: string longer than maxLength"));
            }
        }
        if let Some(a) = v.as_array() {
            let n = a.len() as u64;
            if schema
                .get("minItems")
                .and_then(Value::as_u64)
                .is_some_and(|m| n < m)
            {
                out.push(format!("{at}: fewer than minItems"));
            }
            if schema
                .get("maxItems")
                .and_then(Value::as_u64)
                .is_some_and(|m| n > m)
            {
                out.push(format!("{at}: more than maxItems"));
            }
            if let Some(items) = schema.get("items") {
                for (i, x) in a.iter().enumerate() {
                    self.check(items, x, &format!("{at}[{i}]"), out, depth + 1);
                }
            }
        }
        if let Some(o) = v.as_object() {
            let props = schema.get("properties").and_then(Value::as_object);
            if let Some(req) = schema.get("required").and_then(Value::as_array) {
                for r in req.iter().filter_map(Value::as_str) {
                    if !o.contains_key(r) {
                        out.push(format!("{at}: missing required `{r}`"));
                    }
                }
            }
            for (k, x) in o {
                let here = format!("{at}.{k}");
                match props.and_then(|p| p.get(k)) {
                    Some(s) => self.check(s, x, &here, out, depth + 1),
                    None => match schema.get("additionalProperties") {
                        Some(Value::Bool(false)) => out.push(format!("{here}: not in the schema")),
                        Some(s @ Value::Object(_)) => self.check(s, x, &here, out, depth + 1),
                        _ => {}
                    },
                }
            }
        }
    }
}

fn short(v: &Value) -> String {
    let s = v.to_string();
    if s.len() > 80 {
        format!("{}...", &s[..80])
    } else {
        s
    }
}

/// Resolves a local JSON reference `#/a/b`.
pub fn json_ref<'a>(doc: &'a Value, r: &str) -> Option<&'a Value> {
    let path = r.strip_prefix("#/")?;
    let mut cur = doc;
    for part in path.split('/') {
        let part = part.replace("~1", "/").replace("~0", "~");
        cur = cur.get(&part)?;
    }
    Some(cur)
}

#[test]
fn the_validator_rejects_what_it_should() {
    let spec = Spec::parse(
        r#"
openapi: 3.0.3
components:
  schemas:
    P:
      type: object
      additionalProperties: false
      required: [id]
      properties:
        id: {type: integer, minimum: 1}
        tag: {type: string, nullable: true, maxLength: 3}
        xs: {type: array, items: {type: number}, maxItems: 2}
"#,
    );
    assert!(spec
        .validate_named("P", &serde_json::json!({"id": 1, "tag": null}))
        .is_ok());
    for bad in [
        serde_json::json!({"tag": "a"}),
        serde_json::json!({"id": 0}),
        serde_json::json!({"id": 1.5}),
        serde_json::json!({"id": 1, "tag": "long"}),
        serde_json::json!({"id": 1, "xs": [1, 2, 3]}),
        serde_json::json!({"id": 1, "xs": ["a"]}),
        serde_json::json!({"id": 1, "other": 1}),
    ] {
        assert!(spec.validate_named("P", &bad).is_err(), "{bad} passed");
    }
}
