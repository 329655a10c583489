//! `mdle analyze MODEL [--alphabet FILE] [--at x,y,…]` (docs/controllability.md).

use mdle_wire::analyze::{Analysis, AnalyzeRequest};
use mdle_wire::doc::{AlphabetDoc, ModelDoc, ModelName};
use serde_json::Value;
use std::path::Path;

/// The request of `mdle analyze`: `model` is a built-in name or a file holding a
/// model document, an analysis request (`{"model": …}`) or a mission (its
/// `robot.model`, and its inline `alphabet` unless `--alphabet` is given).
pub fn request(
    model: &Path,
    alphabet: Option<&Path>,
    at: Option<Vec<f64>>,
) -> Result<AnalyzeRequest, String> {
    let name = model.to_string_lossy();
    let (model_doc, own_alphabet) = match ModelName::parse(&name) {
        Some(n) if !model.exists() => (ModelDoc::Named(n.as_str().into()), None),
        _ => model_of(&read(model)?).map_err(|e| format!("{}: {e}", model.display()))?,
    };
    let alphabet = match alphabet {
        Some(p) => Some(
            serde_json::from_value::<AlphabetDoc>(read(p)?)
                .map_err(|e| format!("{} is not an alphabet document: {e}", p.display()))?,
        ),
        None => own_alphabet,
    };
    Ok(AnalyzeRequest {
        model: model_doc,
        at,
        alphabet,
    })
}

fn read(p: &Path) -> Result<Value, String> {
    let text =
        std::fs::read_to_string(p).map_err(|e| format!("cannot read {}: {e}", p.display()))?;
    serde_json::from_str(&text).map_err(|e| format!("{} is not JSON: {e}", p.display()))
}

/// The model (and an alphabet) of a model document, a request or a mission.
fn model_of(v: &Value) -> Result<(ModelDoc, Option<AlphabetDoc>), String> {
    let parse =
        |v: &Value| serde_json::from_value::<ModelDoc>(v.clone()).map_err(|e| e.to_string());
    let alphabet = |v: Option<&Value>| {
        v.map(|a| {
            serde_json::from_value::<AlphabetDoc>(a.clone()).map_err(|e| format!("alphabet: {e}"))
        })
        .transpose()
    };
    if let Some(m) = v.get("robot").and_then(|r| r.get("model")) {
        return Ok((parse(m)?, alphabet(v.get("alphabet"))?));
    }
    if let Some(m) = v.get("model") {
        return Ok((parse(m)?, alphabet(v.get("alphabet"))?));
    }
    Ok((parse(v)?, None))
}

/// The analysis for a person.
pub fn print(a: &Analysis) {
    let at: Vec<String> = a.at.iter().map(|x| format!("{x:.3}")).collect();
    let verdict = match a.controllable {
        Some(true) => "controllable (Chow's theorem)",
        Some(false) => "not controllable",
        None => "accessibility rank (the model has drift)",
    };
    println!(
        "rank {} of {} at ({}): {verdict}",
        a.rank,
        a.dimension,
        at.join(", ")
    );
    println!("  by {}", a.brackets.join(", "));
    let atoms: Vec<&str> = a.alphabet.atoms.iter().map(|x| x.name.as_str()).collect();
    println!("simple alphabet (Prop. 6.4.1): {}", atoms.join(", "));
    if let Some(r) = a.alphabet_rank {
        let steers = match a.alphabet_steers {
            Some(true) => "steers the model",
            Some(false) => "does not steer the model",
            None => "(drift: not decided)",
        };
        println!("the alphabet: rank {r} of {}, {steers}", a.dimension);
        if let Some(b) = &a.alphabet_brackets {
            println!("  by {}", b.join(", "));
        }
    }
    if let Some(m) = &a.message {
        println!("note: {m}");
    }
}
