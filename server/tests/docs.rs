//! Every fenced JSON block of `docs/*.md` is checked, so that the user's
//! reference cannot drift from the code.
//!
//! A JSON block's info string is ```` ```json TAG key=value ... ````; a block
//! without a tag or with an unknown tag fails the test. Tags:
//!
//! - `mission`: a whole mission document, validated as the service validates a
//!   submission (JSON shape with field paths, the service limits, then
//!   `document::prepare`). Stored documents it refers to (`world_id`,
//!   `alphabet_id`, `{"bank": id}`) are the blocks of the docs tagged with that
//!   `id=`. With `outcome=`, `theta=`, `duration=`, `length=`, `switches=`,
//!   `events=` or `decisions=` it is also run (with the service's limits) and
//!   the result compared; `decisions=a,b,c` are the bank log's reasons in
//!   order, on an empty bank.
//! - `patch`: some top-level fields of a mission, merged into a small valid
//!   mission (a unicycle with a `range` ray and a 16-ray `sonar` ring, atoms
//!   `forward` and `turn`), then validated as a `mission`.
//! - `alphabet`, `world`: documents as `POST /v1/alphabets` and
//!   `POST /v1/worlds` validate them; `id=N` makes them the stored document N.
//! - `entry id=N`: a bank entry as `GET /v1/bank/{id}` returns it; its body is
//!   the stored entry N that `{"bank": N}` resolves to.
//! - `fragment TYPE`: deserialized as that wire type (see [`fragment`]); every
//!   key written must survive a round trip (no ignored or misspelt field).
//! - `analyze`: a `POST /v1/models/analyze` request, answered as the service
//!   answers it; `rank=`, `controllable=` (`true`, `false`, `null`) and
//!   `alphabet_rank=` are compared with the answer.
//! - `expr`: `{"scope": {name: value}, "cases": [[src, value]], "errors":
//!   [[src, position, words]]}`: each case compiled against the scope and
//!   evaluated (`"nan"` for NaN), each error refused at that position with a
//!   message containing the words.
//!
//! Any document tag may carry `error=STATUS` (400 or 422) and `path=P`: the
//! block must then be refused with that status and, for a 422, a detail whose
//! path is `P`.
//!
//! Blocks in the paper's notation (```` ```mdle TAG ```` , docs/notation.md)
//! are parsed as the service parses a `text/x-mdle` body, printed and parsed
//! again (the same document must come back), then checked as the JSON block
//! of the same tag would be: `mission`, `patch` (sections added to a small
//! mission in the notation, see [`mdle_patched`]), `alphabet`, `world`, and
//! `body` (a bank entry's body). `error=400 at=LINE:COL` expects a syntax error
//! at that place. Every JSON document block (`mission`, `patch`, `alphabet`,
//! `world`, `entry`) must also survive JSON → notation → JSON.

use mdle_server::engine::bounds;
use mdle_server::engine::expr::{Expr, Scope};
use mdle_server::engine::mission::{self, RunOptions};
use mdle_server::engine::{bank, document};
use mdle_server::service::{error::ApiError, extract, notation as http_notation};
use mdle_wire::api::{self, FieldError};
use mdle_wire::doc::{self as wd, AlphabetDoc, MissionDoc, WorldDoc};
use mdle_wire::notation;
use serde::de::DeserializeOwned;
use serde::Serialize;
use serde_json::value::RawValue;
use serde_json::{json, Value};
use std::collections::{BTreeMap, HashMap, HashSet};
use std::path::PathBuf;

/// One fenced JSON block.
struct Block {
    /// `file:line` of the opening fence.
    at: String,
    /// The tag and its words after it (`fragment scaled_atom`).
    words: Vec<String>,
    /// `key=value` attributes.
    attrs: BTreeMap<String, String>,
    /// The block's text.
    text: String,
}

impl Block {
    fn attr(&self, k: &str) -> Option<&str> {
        self.attrs.get(k).map(String::as_str)
    }
    fn expected_error(&self) -> Option<(u16, Option<&str>)> {
        self.attr("error").map(|s| {
            let status = s
                .parse()
                .unwrap_or_else(|_| panic!("{}: error= needs a status", self.at));
            (status, self.attr("path"))
        })
    }
}

/// A fence being read: its line, its tag words and attributes (None when it
/// is not a JSON block), and the text so far.
type OpenFence = (
    usize,
    Option<(Vec<String>, BTreeMap<String, String>)>,
    String,
);

fn docs_dir() -> PathBuf {
    PathBuf::from(concat!(env!("CARGO_MANIFEST_DIR"), "/../docs"))
}

/// Every JSON block of every `docs/*.md`, in file order.
fn blocks() -> Vec<Block> {
    blocks_of("json")
}

/// Every fenced block of language `lang` of every `docs/*.md`, in file order.
fn blocks_of(lang: &str) -> Vec<Block> {
    let mut files: Vec<PathBuf> = std::fs::read_dir(docs_dir())
        .expect("docs/ exists")
        .map(|e| e.expect("readable docs/").path())
        .filter(|p| p.extension().is_some_and(|e| e == "md"))
        .collect();
    files.sort();
    let mut out = Vec::new();
    for f in files {
        let name = f.file_name().unwrap().to_string_lossy().to_string();
        let text = std::fs::read_to_string(&f).unwrap();
        let mut open: Option<OpenFence> = None;
        for (i, line) in text.lines().enumerate() {
            let trimmed = line.trim_start();
            match &mut open {
                None => {
                    if let Some(info) = trimmed.strip_prefix("```") {
                        let mut it = info.split_whitespace();
                        let json_block = it.next() == Some(lang);
                        let mut words = Vec::new();
                        let mut attrs = BTreeMap::new();
                        for w in it {
                            match w.split_once('=') {
                                Some((k, v)) => {
                                    attrs.insert(k.to_string(), v.to_string());
                                }
                                None => words.push(w.to_string()),
                            }
                        }
                        open = Some((i + 1, json_block.then_some((words, attrs)), String::new()));
                    }
                }
                Some((start, info, body)) => {
                    if trimmed.starts_with("```") {
                        if let Some((words, attrs)) = info.take() {
                            out.push(Block {
                                at: format!("docs/{name}:{start}"),
                                words,
                                attrs,
                                text: std::mem::take(body),
                            });
                        }
                        open = None;
                    } else {
                        body.push_str(line);
                        body.push('\n');
                    }
                }
            }
        }
        assert!(open.is_none(), "docs/{name}: a code fence is not closed");
    }
    out
}

/// A refusal: status and the paths of its details.
type Refusal = (u16, Vec<FieldError>);

fn refusal(e: ApiError) -> Refusal {
    let status = e.status().as_u16();
    match e {
        ApiError::Invalid { details, .. } => (status, details),
        other => (
            status,
            vec![FieldError {
                path: String::new(),
                message: other.to_string(),
            }],
        ),
    }
}

fn invalid(details: Vec<FieldError>) -> Refusal {
    (422, details)
}

fn from_validation(e: document::ValidationErrors) -> Refusal {
    invalid(
        e.0.into_iter()
            .map(|v| FieldError {
                path: v.path,
                message: v.message,
            })
            .collect(),
    )
}

/// The stored documents of the docs, by id.
#[derive(Default)]
struct Store {
    worlds: HashMap<i64, WorldDoc>,
    alphabets: HashMap<i64, AlphabetDoc>,
    entries: HashMap<i64, api::BankEntry>,
}

impl Store {
    fn resolved(&self, doc: &MissionDoc) -> document::Resolved {
        let refs = document::references(doc);
        document::Resolved {
            world: refs.world_id.and_then(|id| self.worlds.get(&id).cloned()),
            alphabet: refs
                .alphabet_id
                .and_then(|id| self.alphabets.get(&id).cloned()),
            bank: refs
                .bank_ids()
                .filter_map(|id| self.entries.get(&id).map(|e| (id, e.core.body.clone())))
                .collect(),
            ..Default::default()
        }
    }
}

/// A mission as the service validates a submission.
fn validate_mission(text: &str, store: &Store) -> Result<(MissionDoc, document::Mission), Refusal> {
    let doc: MissionDoc = extract::parse_json(text.as_bytes()).map_err(refusal)?;
    let problems = bounds::check_mission(&doc);
    if !problems.is_empty() {
        return Err(invalid(problems));
    }
    let m = document::prepare(&doc, &store.resolved(&doc)).map_err(from_validation)?;
    Ok((doc, m))
}

fn validate_alphabet(text: &str) -> Result<AlphabetDoc, Refusal> {
    let doc: AlphabetDoc = extract::parse_json(text.as_bytes()).map_err(refusal)?;
    let problems = bounds::check_alphabet(&doc);
    if !problems.is_empty() {
        return Err(invalid(problems));
    }
    document::validate_alphabet(&doc).map_err(from_validation)?;
    Ok(doc)
}

fn analyze(text: &str) -> Result<mdle_wire::analyze::Analysis, Refusal> {
    let req: mdle_wire::analyze::AnalyzeRequest =
        extract::parse_json(text.as_bytes()).map_err(refusal)?;
    let problems = bounds::check_analyze(&req);
    if !problems.is_empty() {
        return Err(invalid(problems));
    }
    document::analyze(&req).map_err(from_validation)
}

/// An `analyze` block's answer against its `rank=`, `controllable=` and `alphabet_rank=`.
fn check_analysis(b: &Block, a: &mdle_wire::analyze::Analysis) -> Result<(), String> {
    let got = [
        ("rank", a.rank.to_string()),
        (
            "controllable",
            a.controllable.map_or("null".into(), |c| c.to_string()),
        ),
        (
            "alphabet_rank",
            a.alphabet_rank.map_or("none".into(), |r| r.to_string()),
        ),
    ];
    for (k, v) in got {
        if let Some(want) = b.attr(k) {
            if want != v {
                return Err(format!("{k} is {v}, the block says {want}"));
            }
        }
    }
    Ok(())
}

fn validate_world(text: &str) -> Result<WorldDoc, Refusal> {
    let doc: WorldDoc = extract::parse_json(text.as_bytes()).map_err(refusal)?;
    let problems = bounds::check_world(&doc);
    if !problems.is_empty() {
        return Err(invalid(problems));
    }
    document::validate_world(&doc).map_err(from_validation)?;
    Ok(doc)
}

/// Compares a validation result with what the block expects.
fn expect<T>(b: &Block, r: Result<T, Refusal>) -> Result<Option<T>, String> {
    match (r, b.expected_error()) {
        (Ok(v), None) => Ok(Some(v)),
        (Err((status, details)), None) => Err(format!(
            "refused with {status}, expected to pass: {details:?}"
        )),
        (Ok(_), Some((status, _))) => Err(format!("accepted, expected a {status}")),
        (Err((got, details)), Some((status, path))) => {
            if got != status {
                return Err(format!(
                    "refused with {got}, expected {status}: {details:?}"
                ));
            }
            if let Some(p) = path {
                if !details.iter().any(|d| d.path == p) {
                    return Err(format!("refused, but no detail names `{p}`: {details:?}"));
                }
            }
            Ok(None)
        }
    }
}

/// The small valid mission a `patch` block is merged into.
fn base_mission() -> Value {
    json!({
        "name": "patched",
        "world": {"name": "empty", "obstacles": []},
        "robot": {"model": "unicycle", "radius": 0, "sensors": [
            {"name": "range", "type": "range", "angle": 0, "max_range": 100},
            {"name": "sonar", "type": "ring", "count": 16, "max_range": 8}]},
        "start": [0, 0, 0],
        "alphabet": {"name": "base", "model": "unicycle", "atoms": [
            {"name": "forward", "u": [1, 0], "xi": "range > 10", "t": 1},
            {"name": "turn", "u": [0, 1], "xi": "true", "t": 1}]},
        "plan": [{"name": "p", "behaviors": [{"atom": "forward"}]}]
    })
}

fn patched(text: &str) -> Result<String, String> {
    // Raw values keep the order of the keys inside them (signals are
    // evaluated in the order written).
    let patch: BTreeMap<String, Box<RawValue>> = serde_json::from_str(text)
        .map_err(|e| format!("a patch is a JSON object of mission fields: {e}"))?;
    let mut base = base_mission();
    let obj = base.as_object_mut().unwrap();
    if patch.contains_key("planner") {
        obj.remove("plan");
    }
    if patch.contains_key("alphabet_id") {
        obj.remove("alphabet");
    }
    if patch.contains_key("world_id") {
        obj.remove("world");
    }
    if let Some(planner) = patch.get("planner") {
        let kind: Value = serde_json::from_str(planner.get()).map_err(|e| e.to_string())?;
        obj.remove("alphabet");
        if kind.get("kind") == Some(&json!("waypoints")) {
            // The waypoint planner needs `move` and `turn`; PNMR brings its own.
            obj.insert(
                "alphabet".into(),
                json!({"name": "steer", "model": "unicycle", "atoms": [
                    {"name": "move", "u": [1, 0], "xi": "true", "t": 1},
                    {"name": "turn", "u": [0, 1], "xi": "true", "t": 1}]}),
            );
        }
    }
    let mut fields: Vec<String> = obj
        .iter()
        .filter(|(k, _)| !patch.contains_key(*k))
        .map(|(k, v)| format!("{}: {v}", Value::from(k.as_str())))
        .collect();
    fields.extend(
        patch
            .iter()
            .map(|(k, v)| format!("{}: {}", Value::from(k.as_str()), v.get())),
    );
    Ok(format!("{{{}}}", fields.join(", ")))
}

fn num_attr(b: &Block, k: &str) -> Option<f64> {
    b.attr(k).map(|v| {
        v.parse()
            .unwrap_or_else(|_| panic!("{}: {k}= needs a number", b.at))
    })
}

fn wire_name<T: Serialize>(v: &T) -> String {
    serde_json::to_value(v)
        .ok()
        .and_then(|v| v.as_str().map(str::to_string))
        .unwrap_or_default()
}

/// Runs a validated mission when the block states results, and compares them.
fn check_run(b: &Block, m: &document::Mission) -> Result<(), String> {
    const RUN_KEYS: &[&str] = &[
        "outcome",
        "theta",
        "duration",
        "length",
        "switches",
        "events",
        "decisions",
    ];
    if !RUN_KEYS.iter().any(|k| b.attrs.contains_key(*k)) {
        return Ok(());
    }
    let mut caps = mdle_server::Config::default().caps;
    caps.deadline = Some(std::time::Instant::now() + std::time::Duration::from_secs(60));
    let ex = mission::simulate(m, RunOptions::default().with_caps(caps));
    let mut errs = Vec::new();
    if let Some(o) = b.attr("outcome") {
        let got = ex.outcome.map(|o| wire_name(&o)).unwrap_or_default();
        if got != o {
            errs.push(format!("outcome {got}, documented {o} ({:?})", ex.message));
        }
    }
    let p = &ex.performance;
    for (k, got) in [
        ("theta", p.theta),
        ("duration", p.duration),
        ("length", p.length as f64),
        ("switches", p.switches as f64),
        ("events", ex.events.len() as f64),
    ] {
        if let Some(want) = num_attr(b, k) {
            if (got - want).abs() > 1e-6 * want.abs().max(1.0) {
                errs.push(format!("{k} {got}, documented {want}"));
            }
        }
    }
    if let Some(want) = b.attr("decisions") {
        // The store's deduplication: by key, then by structure and effect
        // within the mission's group tolerances (docs/bank.md).
        let mut seen = HashSet::new();
        let mut groups: Vec<(String, wd::Effect)> = Vec::new();
        let got: Vec<String> = bank::decide(m, &ex)
            .expect("bank rule")
            .iter()
            .map(|d| match &d.candidate {
                Some(c) if !seen.insert(c.core.key.clone()) => "duplicate".to_string(),
                Some(c) => {
                    let e = &c.core.effect;
                    let grouped = c.group[0] > 0.0 || c.group[1] > 0.0;
                    let near = grouped
                        && groups.iter().any(|(s, g)| {
                            *s == c.structure
                                && (g.dx - e.dx).hypot(g.dy - e.dy) <= c.group[0]
                                && api::effect_distance([0.0, 0.0, g.dtheta], [0.0, 0.0, e.dtheta])
                                    <= c.group[1]
                        });
                    if near {
                        "near_duplicate".to_string()
                    } else {
                        groups.push((c.structure.clone(), e.clone()));
                        wire_name(&d.reason)
                    }
                }
                None => wire_name(&d.reason),
            })
            .collect();
        let want: Vec<String> = want.split(',').map(str::to_string).collect();
        if got != want {
            errs.push(format!("decisions {got:?}, documented {want:?}"));
        }
    }
    if errs.is_empty() {
        Ok(())
    } else {
        Err(errs.join("; "))
    }
}

/// Whether every key and value written in `orig` survives in `back`.
fn covered(orig: &Value, back: &Value, at: &str) -> Result<(), String> {
    match (orig, back) {
        (Value::Object(a), Value::Object(b)) => {
            for (k, v) in a {
                let Some(w) = b.get(k) else {
                    // A field left out when it has its default value.
                    let default = match v {
                        Value::Bool(b) => !b,
                        Value::Null => true,
                        Value::Array(a) => a.is_empty(),
                        Value::Object(o) => o.is_empty(),
                        _ => false,
                    };
                    if default {
                        continue;
                    }
                    return Err(format!("`{at}.{k}` is not a field of this type"));
                };
                covered(v, w, &format!("{at}.{k}"))?;
            }
            Ok(())
        }
        (Value::Array(a), Value::Array(b)) if a.len() == b.len() => {
            for (i, (v, w)) in a.iter().zip(b).enumerate() {
                covered(v, w, &format!("{at}[{i}]"))?;
            }
            Ok(())
        }
        (Value::Number(a), Value::Number(b)) => {
            let (a, b) = (a.as_f64().unwrap(), b.as_f64().unwrap());
            if a == b || (a - b).abs() <= 1e-12 * a.abs().max(b.abs()) {
                Ok(())
            } else {
                Err(format!("`{at}`: {a} came back as {b}"))
            }
        }
        (a, b) if a == b => Ok(()),
        (a, b) => Err(format!("`{at}`: {a} came back as {b}")),
    }
}

fn typed<T: DeserializeOwned + Serialize>(text: &str) -> Result<(), String> {
    let v: Value = serde_json::from_str(text).map_err(|e| format!("not JSON: {e}"))?;
    let t: T = serde_json::from_value(v.clone()).map_err(|e| e.to_string())?;
    let back = serde_json::to_value(&t).map_err(|e| e.to_string())?;
    covered(&v, &back, "")
}

/// `fragment TYPE`: the wire type a fragment shows.
fn fragment(ty: &str, text: &str) -> Result<(), String> {
    match ty {
        "value" => serde_json::from_str::<Value>(text)
            .map(|_| ())
            .map_err(|e| e.to_string()),
        "atom" => typed::<wd::AtomDoc>(text),
        "scaled_atom" => typed::<wd::ScaledAtomDoc>(text),
        "behavior" => typed::<wd::BehaviorItem>(text),
        "behaviors" => typed::<Vec<wd::BehaviorItem>>(text),
        "partial_plan" => typed::<wd::PartialPlanItem>(text),
        "plan" => typed::<Vec<wd::PartialPlanItem>>(text),
        "robot" => typed::<wd::RobotDoc>(text),
        "sensor" => typed::<wd::SensorDoc>(text),
        "sensors" => typed::<Vec<wd::SensorDoc>>(text),
        "model" => typed::<wd::ModelDoc>(text),
        "obstacle" => typed::<wd::ObstacleDoc>(text),
        "obstacles" => typed::<Vec<wd::ObstacleDoc>>(text),
        "goal" => typed::<wd::GoalDoc>(text),
        "civ" => typed::<Vec<wd::CivDoc>>(text),
        "signals" => typed::<wd::Signals>(text),
        "planner" => typed::<wd::PlannerDoc>(text),
        "event" => typed::<wd::Event>(text),
        "events" => typed::<Vec<wd::Event>>(text),
        "execution" => typed::<wd::Execution>(text),
        "performance" => typed::<wd::Performance>(text),
        "effect" => typed::<wd::Effect>(text),
        "trajectory" => typed::<Vec<[f64; 4]>>(text),
        "bank_body" => typed::<wd::BankBody>(text),
        "bank_entry" => typed::<api::BankEntry>(text),
        "bank_log" => typed::<Vec<api::BankLogRow>>(text),
        "error_body" => typed::<api::ErrorBody>(text),
        "field_errors" => typed::<Vec<FieldError>>(text),
        "mission_record" => typed::<api::MissionRecord>(text),
        "mission_result" => typed::<api::MissionResult>(text),
        "civ_request" => typed::<api::CivRequest>(text),
        "replay_request" => typed::<api::ReplayRequest>(text),
        "health" => typed::<api::Health>(text),
        "analysis" => typed::<mdle_wire::analyze::Analysis>(text),
        "progress" => typed::<api::Progress>(text),
        "page" => typed::<api::Page<Value>>(text),
        "export_header" => typed::<mdle_wire::transfer::ExportHeader>(text),
        "export_entry" => typed::<mdle_wire::transfer::ExportEntry>(text),
        "import_report" => typed::<mdle_wire::transfer::ImportReport>(text),
        other => Err(format!("unknown fragment type `{other}`")),
    }
}

fn close(a: f64, b: f64) -> bool {
    (a.is_nan() && b.is_nan()) || a == b || (a - b).abs() <= 1e-12 * a.abs().max(b.abs())
}

/// `expr`: cases evaluated against a scope, errors refused where they say.
fn exprs(text: &str) -> Result<(), String> {
    let v: Value = serde_json::from_str(text).map_err(|e| format!("not JSON: {e}"))?;
    let obj = v.as_object().ok_or("an expr block is a JSON object")?;
    for k in obj.keys() {
        if !["scope", "cases", "errors"].contains(&k.as_str()) {
            return Err(format!("unknown key `{k}` in an expr block"));
        }
    }
    let mut scope = Scope::new();
    let mut slots = Vec::new();
    for (name, val) in obj
        .get("scope")
        .and_then(Value::as_object)
        .into_iter()
        .flatten()
    {
        scope.add(name);
        slots.push(number(val).ok_or(format!("scope `{name}`: not a number"))?);
    }
    let mut errs = Vec::new();
    for c in obj
        .get("cases")
        .and_then(Value::as_array)
        .into_iter()
        .flatten()
    {
        let (Some(src), Some(want)) = (c[0].as_str(), number(&c[1])) else {
            return Err(format!("a case is [source, value]: {c}"));
        };
        match Expr::compile(src, &scope) {
            Ok(e) => {
                let got = e.eval(&slots);
                if !close(got, want) {
                    errs.push(format!("`{src}` = {got}, documented {want}"));
                }
            }
            Err(e) => errs.push(format!("`{src}` refused: {e}")),
        }
    }
    for c in obj
        .get("errors")
        .and_then(Value::as_array)
        .into_iter()
        .flatten()
    {
        let (Some(src), Some(pos), Some(words)) = (c[0].as_str(), c[1].as_u64(), c[2].as_str())
        else {
            return Err(format!("an error is [source, position, words]: {c}"));
        };
        match Expr::compile(src, &scope) {
            Ok(_) => errs.push(format!("`{src}` compiled, documented as an error")),
            Err(e) => {
                if e.position as u64 != pos || !e.message.contains(words) {
                    errs.push(format!(
                        "`{src}`: {e} (position {}), documented position {pos} with `{words}`",
                        e.position
                    ));
                }
            }
        }
    }
    if errs.is_empty() {
        Ok(())
    } else {
        Err(errs.join("; "))
    }
}

fn number(v: &Value) -> Option<f64> {
    match v {
        Value::Number(n) => n.as_f64(),
        Value::Bool(b) => Some(f64::from(u8::from(*b))),
        Value::String(s) if s == "nan" => Some(f64::NAN),
        Value::String(s) if s == "inf" => Some(f64::INFINITY),
        _ => None,
    }
}

fn id_attr(b: &Block) -> Option<i64> {
    b.attr("id").map(|v| {
        v.parse()
            .unwrap_or_else(|_| panic!("{}: id= needs an integer", b.at))
    })
}

/// First pass: the stored documents (`id=`), so that missions anywhere in the
/// docs can refer to them.
fn store_of(blocks: &[Block]) -> Store {
    let mut store = Store::default();
    let mut seen = HashSet::new();
    for b in blocks {
        let Some(id) = id_attr(b) else { continue };
        let kind = b.words.first().cloned().unwrap_or_default();
        assert!(
            seen.insert((kind.clone(), id)),
            "{}: a second {kind} with id={id}",
            b.at
        );
        match b.words.first().map(String::as_str) {
            Some("world") => {
                if let Ok(w) = validate_world(&b.text) {
                    store.worlds.insert(id, w);
                }
            }
            Some("alphabet") => {
                if let Ok(a) = validate_alphabet(&b.text) {
                    store.alphabets.insert(id, a);
                }
            }
            Some("entry") => {
                if let Ok(e) = serde_json::from_str::<api::BankEntry>(&b.text) {
                    store.entries.insert(id, e);
                }
            }
            _ => {}
        }
    }
    store
}

fn check(b: &Block, store: &Store) -> Result<(), String> {
    let tag = b
        .words
        .first()
        .ok_or("a JSON block needs a tag (```json mission, ```json fragment TYPE, ...)")?;
    const KNOWN: &[&str] = &[
        "error",
        "path",
        "id",
        "outcome",
        "theta",
        "duration",
        "length",
        "switches",
        "events",
        "decisions",
        "rank",
        "controllable",
        "alphabet_rank",
    ];
    for k in b.attrs.keys() {
        if !KNOWN.contains(&k.as_str()) {
            return Err(format!("unknown attribute `{k}=`"));
        }
    }
    if b.attrs.contains_key("path") && !b.attrs.contains_key("error") {
        return Err("`path=` names the field of an expected error: add `error=`".into());
    }
    match tag.as_str() {
        "mission" | "patch" => {
            let text = if tag == "patch" {
                patched(&b.text)?
            } else {
                b.text.clone()
            };
            if let Some((_, m)) = expect(b, validate_mission(&text, store))? {
                check_run(b, &m)?;
            }
            Ok(())
        }
        "alphabet" => expect(b, validate_alphabet(&b.text)).map(|_| ()),
        "world" => expect(b, validate_world(&b.text)).map(|_| ()),
        "analyze" => match expect(b, analyze(&b.text))? {
            Some(a) => check_analysis(b, &a),
            None => Ok(()),
        },
        "entry" => {
            if id_attr(b).is_none() {
                return Err("an entry block needs id=".into());
            }
            typed::<api::BankEntry>(&b.text)
        }
        "fragment" => {
            let ty = b.words.get(1).ok_or("`fragment` needs a type")?;
            fragment(ty, &b.text)
        }
        "expr" => exprs(&b.text),
        other => Err(format!("unknown tag `{other}`")),
    }
}

#[test]
fn every_json_block_of_the_docs_holds() {
    let blocks = blocks();
    assert!(
        blocks.len() >= 20,
        "only {} JSON blocks found in docs/",
        blocks.len()
    );
    let store = store_of(&blocks);
    let failures: Vec<String> = blocks
        .iter()
        .filter_map(|b| check(b, &store).err().map(|e| format!("{}: {e}", b.at)))
        .collect();
    assert!(
        failures.is_empty(),
        "{} of {} blocks fail:\n{}",
        failures.len(),
        blocks.len(),
        failures.join("\n")
    );
}

#[test]
fn every_doc_is_linked_from_the_index() {
    let index = std::fs::read_to_string(docs_dir().join("README.md")).expect("docs/README.md");
    for e in std::fs::read_dir(docs_dir()).unwrap() {
        let name = e.unwrap().file_name().to_string_lossy().to_string();
        if name.ends_with(".md") && name != "README.md" {
            assert!(
                index.contains(&format!("({name})")),
                "docs/README.md does not link {name}"
            );
        }
    }
}

// ---------------------------------------------------------------------------
// The paper's notation (docs/notation.md)
// ---------------------------------------------------------------------------

/// The small mission of an `mdle patch` block, section by section: a section
/// is left out when the patch writes its own (`plan` also when it gives a
/// `planner`, `alphabet` when it gives `alphabet_id`).
fn mdle_patched(text: &str) -> String {
    let writes = |kw: &str| {
        text.lines().any(|l| {
            let l = l.trim_start();
            l.split_whitespace().next() == Some(kw)
        })
    };
    let mut out = String::from("mission patched\n");
    if !writes("world") && !writes("world_id") {
        out.push_str("world empty\n");
    }
    if !writes("robot") {
        out.push_str(
            "robot unicycle radius 0\n  sensor range = range angle 0 max_range 100\n  sensor sonar = ring count 16 max_range 8\n",
        );
    }
    if !writes("start") {
        out.push_str("start (0, 0, 0)\n");
    }
    if !writes("alphabet") && !writes("alphabet_id") && !writes("Σ") {
        if writes("planner") && text.contains("waypoints") {
            out.push_str("alphabet steer over unicycle\n  move = ((1, 0), true, 1)\n  turn = ((0, 1), true, 1)\n");
        } else if !writes("planner") {
            out.push_str("alphabet base over unicycle\n  forward = ((1, 0), range > 10, 1)\n  turn = ((0, 1), true, 1)\n");
        }
    }
    if !writes("plan") && !writes("Γ") && !writes("planner") {
        out.push_str("plan\n  p = ((forward, _, _), _, _)\n");
    }
    out.push_str(text);
    out
}

fn notation_refusal(e: notation::NotationError) -> Refusal {
    refusal(http_notation::notation_error(e))
}

/// Parses, prints, parses again: the same document must come back.
fn reread<T: PartialEq + std::fmt::Debug>(
    doc: T,
    print: impl Fn(&T) -> String,
    parse: impl Fn(&str) -> Result<T, notation::NotationError>,
) -> Result<T, String> {
    let text = print(&doc);
    let back = parse(&text).map_err(|e| format!("its printed form does not parse: {e}\n{text}"))?;
    if back != doc {
        return Err(format!("its printed form reads back differently:\n{text}"));
    }
    Ok(doc)
}

fn check_mdle(b: &Block, store: &Store) -> Result<(), String> {
    let tag = b
        .words
        .first()
        .ok_or("an mdle block needs a tag (```mdle mission, ```mdle alphabet, ...)")?;
    for k in b.attrs.keys() {
        if ![
            "error",
            "path",
            "at",
            "outcome",
            "theta",
            "duration",
            "length",
            "switches",
            "events",
            "decisions",
        ]
        .contains(&k.as_str())
        {
            return Err(format!("unknown attribute `{k}=`"));
        }
    }
    // A syntax error expected at a place.
    if let Some(at) = b.attr("at") {
        let text = if tag == "patch" {
            mdle_patched(&b.text)
        } else {
            b.text.clone()
        };
        let e = match notation::parse_any(&text) {
            Ok(_) => return Err(format!("parsed, expected a syntax error at {at}")),
            Err(e) => e,
        };
        if format!("{}:{}", e.line, e.column) != at {
            return Err(format!(
                "the error is at {}:{}, documented at {at}: {e}",
                e.line, e.column
            ));
        }
        return expect(b, Err::<(), _>(notation_refusal(e))).map(|_| ());
    }
    match tag.as_str() {
        "mission" | "patch" => {
            let text = if tag == "patch" {
                mdle_patched(&b.text)
            } else {
                b.text.clone()
            };
            let parsed = notation::parse_mission(&text).map_err(notation_refusal);
            let json = match parsed {
                Ok(doc) => {
                    let doc = reread(doc, notation::mission, notation::parse_mission)?;
                    Ok(serde_json::to_string(&doc).unwrap())
                }
                Err(r) => Err(r),
            };
            let r = json.and_then(|j| validate_mission(&j, store));
            if let Some((_, m)) = expect(b, r)? {
                check_run(b, &m)?;
            }
            Ok(())
        }
        "alphabet" => {
            let r = notation::parse_alphabet(&b.text)
                .map_err(notation_refusal)
                .and_then(|a| {
                    reread(a, notation::alphabet, notation::parse_alphabet).map_err(|e| {
                        (
                            0,
                            vec![FieldError {
                                path: String::new(),
                                message: e,
                            }],
                        )
                    })
                })
                .and_then(|a| validate_alphabet(&serde_json::to_string(&a).unwrap()));
            expect(b, r).map(|_| ())
        }
        "world" => {
            let r = notation::parse_world(&b.text)
                .map_err(notation_refusal)
                .and_then(|w| validate_world(&serde_json::to_string(&w).unwrap()));
            expect(b, r).map(|_| ())
        }
        "body" => {
            let body = notation::parse_bank_body(&b.text).map_err(|e| e.to_string())?;
            reread(body, notation::bank_body, notation::parse_bank_body).map(|_| ())
        }
        other => Err(format!("unknown tag `{other}`")),
    }
}

#[test]
fn every_notation_block_of_the_docs_holds() {
    let blocks = blocks_of("mdle");
    assert!(
        blocks.len() >= 10,
        "only {} mdle blocks found in docs/",
        blocks.len()
    );
    let store = store_of(&blocks_of("json"));
    let failures: Vec<String> = blocks
        .iter()
        .filter_map(|b| {
            check_mdle(b, &store)
                .err()
                .map(|e| format!("{}: {e}", b.at))
        })
        .collect();
    assert!(
        failures.is_empty(),
        "{} of {} blocks fail:\n{}",
        failures.len(),
        blocks.len(),
        failures.join("\n")
    );
}

/// JSON → notation → JSON gives the same document for every document of the docs.
#[test]
fn every_json_document_of_the_docs_round_trips_through_the_notation() {
    let mut checked = 0;
    let mut failures = Vec::new();
    for b in blocks() {
        let tag = b.words.first().map(String::as_str).unwrap_or("");
        let r = match tag {
            "mission" | "patch" => {
                let text = if tag == "patch" {
                    patched(&b.text).unwrap()
                } else {
                    b.text.clone()
                };
                match serde_json::from_str::<MissionDoc>(&text) {
                    Ok(d) => reread(d, notation::mission, notation::parse_mission).map(|_| ()),
                    Err(_) => continue,
                }
            }
            "alphabet" => match serde_json::from_str::<AlphabetDoc>(&b.text) {
                Ok(d) => reread(d, notation::alphabet, notation::parse_alphabet).map(|_| ()),
                Err(_) => continue,
            },
            "world" => match serde_json::from_str::<WorldDoc>(&b.text) {
                Ok(d) => reread(d, notation::world, notation::parse_world).map(|_| ()),
                Err(_) => continue,
            },
            "entry" => match serde_json::from_str::<api::BankEntry>(&b.text) {
                Ok(e) => {
                    reread(e.core.body, notation::bank_body, notation::parse_bank_body).map(|_| ())
                }
                Err(_) => continue,
            },
            _ => continue,
        };
        checked += 1;
        if let Err(e) = r {
            failures.push(format!("{}: {e}", b.at));
        }
    }
    assert!(checked >= 20, "only {checked} documents");
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}
