//! The contract's bounds on documents ([`mdle_wire::limits`]), checked before
//! validation reads their meaning, by `mdle-server run` and the service alike.
//! Every violation names its field.

use mdle_wire::api::FieldError;
use mdle_wire::doc::{AlphabetDoc, MissionDoc, WorldDoc};
use mdle_wire::limits::{
    MAX_ABS_NUMBER, MAX_DT, MAX_ITEMS, MAX_STATE, MAX_STRING, MAX_TIME, MIN_DT,
};
use serde_json::Value;

/// Keys whose string values are names, which must not be empty.
const NAME_KEYS: &[&str] = &["name", "atom", "behavior", "sensor", "move", "turn"];

fn push(out: &mut Vec<FieldError>, path: &str, message: impl Into<String>) {
    out.push(FieldError {
        path: path.to_string(),
        message: message.into(),
    });
}

/// Walks a document: numbers within ±[`MAX_ABS_NUMBER`], strings within
/// [`MAX_STRING`], arrays within [`MAX_ITEMS`].
fn walk(v: &Value, path: &mut String, out: &mut Vec<FieldError>) {
    if out.len() >= 20 {
        return;
    }
    match v {
        Value::Number(n) => {
            if n.as_f64().is_none_or(|x| x.abs() > MAX_ABS_NUMBER) {
                push(
                    out,
                    path,
                    format!("number out of range: |{n}| > {MAX_ABS_NUMBER:e}"),
                );
            }
        }
        Value::String(s) => {
            if s.len() > MAX_STRING {
                push(out, path, format!("string longer than {MAX_STRING} bytes"));
            }
        }
        Value::Array(a) => {
            if a.len() > MAX_ITEMS {
                push(out, path, format!("more than {MAX_ITEMS} items"));
                return;
            }
            for (i, x) in a.iter().enumerate() {
                let len = path.len();
                path.push_str(&format!("[{i}]"));
                walk(x, path, out);
                path.truncate(len);
            }
        }
        Value::Object(m) => {
            for (k, x) in m {
                let len = path.len();
                if !path.is_empty() {
                    path.push('.');
                }
                path.push_str(k);
                if NAME_KEYS.contains(&k.as_str()) && x.as_str() == Some("") {
                    push(out, path, "must not be empty");
                }
                walk(x, path, out);
                path.truncate(len);
            }
        }
        Value::Bool(_) | Value::Null => {}
    }
}

fn generic<T: serde::Serialize>(doc: &T) -> Vec<FieldError> {
    let mut out = Vec::new();
    if let Ok(v) = serde_json::to_value(doc) {
        walk(&v, &mut String::new(), &mut out);
    }
    out
}

/// A start state of 1 to [`MAX_STATE`] components.
fn check_start(out: &mut Vec<FieldError>, path: &str, start: &[f64]) {
    if start.is_empty() || start.len() > MAX_STATE {
        push(out, path, format!("must have 1 to {MAX_STATE} components"));
    }
}

/// Scheduled CIV changes at times >= 0.
fn check_civ(out: &mut Vec<FieldError>, path: &str, civ: &[mdle_wire::doc::CivDoc]) {
    for (i, c) in civ.iter().enumerate() {
        if c.at.is_some_and(|t| t < 0.0) {
            push(out, &format!("{path}[{i}].at"), "must be >= 0");
        }
    }
}

/// The contract's limits on a mission document.
pub fn check_mission(doc: &MissionDoc) -> Vec<FieldError> {
    let mut out = generic(doc);
    if !(doc.dt >= MIN_DT && doc.dt <= MAX_DT) {
        push(
            &mut out,
            "dt",
            format!("must be within [{MIN_DT:e}, {MAX_DT}] s"),
        );
    }
    if !(doc.max_time > 0.0 && doc.max_time <= MAX_TIME) {
        push(
            &mut out,
            "max_time",
            format!("must be within (0, {MAX_TIME}] s"),
        );
    }
    if doc.tau.is_nan() || doc.tau < 0.0 {
        push(&mut out, "tau", "must be >= 0");
    }
    if let Some(start) = &doc.start {
        check_start(&mut out, "start", start);
    }
    if let Some(s) = doc.sample_interval {
        if s.is_nan() || s <= 0.0 {
            push(&mut out, "sample_interval", "must be > 0");
        }
    }
    if doc.robot.as_ref().is_some_and(|r| r.radius < 0.0) {
        push(&mut out, "robot.radius", "must be >= 0");
    }
    check_civ(&mut out, "civ", &doc.civ);
    for (k, m) in doc.machines.iter().flatten().enumerate() {
        let p = format!("machines[{k}]");
        check_start(&mut out, &format!("{p}.start"), &m.start);
        if m.robot.radius < 0.0 {
            push(&mut out, &format!("{p}.robot.radius"), "must be >= 0");
        }
        check_civ(&mut out, &format!("{p}.civ"), &m.civ);
    }
    if doc.world.is_some() && doc.world_id.is_some() {
        push(
            &mut out,
            "world_id",
            "give either `world` or `world_id`, not both",
        );
    }
    if doc.alphabet.is_some() && doc.alphabet_id.is_some() {
        push(
            &mut out,
            "alphabet_id",
            "give either `alphabet` or `alphabet_id`, not both",
        );
    }
    out
}

/// The contract's limits on a world document.
pub fn check_world(doc: &WorldDoc) -> Vec<FieldError> {
    generic(doc)
}

/// The contract's limits on an alphabet document.
pub fn check_alphabet(doc: &AlphabetDoc) -> Vec<FieldError> {
    generic(doc)
}

/// The contract's limits on an analysis request (`POST /v1/models/analyze`).
pub fn check_analyze(doc: &mdle_wire::analyze::AnalyzeRequest) -> Vec<FieldError> {
    generic(doc)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn mission(extra: &str) -> MissionDoc {
        serde_json::from_str(&format!(
            r#"{{"name":"m","world":{{"name":"w"}},"robot":{{"model":"unicycle"}},"start":[0,0,0],
               "plan":[]{extra}}}"#
        ))
        .unwrap()
    }

    #[test]
    fn empty_names_are_refused() {
        let w: WorldDoc = serde_json::from_str(r#"{"name": ""}"#).unwrap();
        assert_eq!(check_world(&w)[0].path, "name");
    }

    #[test]
    fn defaults_pass() {
        assert!(check_mission(&mission("")).is_empty());
    }

    #[test]
    fn negative_dt_and_huge_numbers_are_named() {
        let e = check_mission(&mission(r#","dt":-0.01,"tau":1e300"#));
        let paths: Vec<&str> = e.iter().map(|e| e.path.as_str()).collect();
        assert!(paths.contains(&"dt"), "{paths:?}");
        assert!(paths.contains(&"tau"), "{paths:?}");
    }
}
