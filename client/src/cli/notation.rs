//! `mdle fmt`: a document between JSON and the paper's notation (docs/notation.md).

use mdle_wire::notation::{self, Document};
use std::path::Path;

/// Which form `fmt` writes.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Form {
    /// JSON, pretty.
    Json,
    /// The notation.
    Mdle,
}

impl Form {
    /// `json` or `mdle`.
    pub fn parse(s: &str) -> Option<Form> {
        match s {
            "json" => Some(Form::Json),
            "mdle" | "text" => Some(Form::Mdle),
            _ => None,
        }
    }
}

/// Whether a file is in the notation, by its extension.
pub fn is_notation(path: &Path) -> bool {
    path.extension().is_some_and(|e| e == "mdle")
}

/// Reads a document in either form (by extension; content when the extension says neither).
pub fn read(path: &Path) -> Result<Document, String> {
    let text = std::fs::read_to_string(path)
        .map_err(|e| format!("cannot read {}: {e}", path.display()))?;
    let json = !is_notation(path)
        && (path.extension().is_some_and(|e| e == "json") || text.trim_start().starts_with('{'));
    if json {
        Document::from_json(&text).map_err(|e| format!("{}: {e}", path.display()))
    } else {
        notation::parse_any(&text).map_err(|e| format!("{}: {e}", path.display()))
    }
}

/// `mdle fmt FILE [--to json|mdle]`: the other form by default (a `.mdle`
/// file prints as JSON, anything else as the notation).
pub fn fmt(path: &Path, to: Option<Form>) -> Result<String, String> {
    let doc = read(path)?;
    let to = to.unwrap_or(if is_notation(path) {
        Form::Json
    } else {
        Form::Mdle
    });
    Ok(match to {
        Form::Json => {
            let mut s = doc.to_json();
            s.push('\n');
            s
        }
        Form::Mdle => doc.to_text(),
    })
}

/// A mission document from a file in either form (`mdle submit`).
pub fn read_mission(path: &Path) -> Result<mdle_wire::doc::MissionDoc, String> {
    match read(path)? {
        Document::Mission(m) => Ok(*m),
        _ => Err(format!("{}: not a mission document", path.display())),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn example(name: &str) -> std::path::PathBuf {
        std::path::PathBuf::from(concat!(env!("CARGO_MANIFEST_DIR"), "/../examples")).join(name)
    }

    /// `mdle fmt` both ways: JSON to the notation and back gives the example.
    #[test]
    fn fmt_goes_either_way_by_extension() {
        let json: mdle_wire::doc::MissionDoc =
            serde_json::from_str(&std::fs::read_to_string(example("frog.json")).unwrap()).unwrap();
        let text = fmt(&example("frog.json"), None).unwrap();
        assert!(text.starts_with("mission "), "{text}");
        assert_eq!(notation::parse_mission(&text).unwrap(), json);
        let back = fmt(&example("frog.mdle"), None).unwrap();
        let back: mdle_wire::doc::MissionDoc = serde_json::from_str(&back).unwrap();
        assert_eq!(back, json);
        // --to mdle on a .mdle file reformats it.
        let again = fmt(&example("wander-gamma1.mdle"), Some(Form::Mdle)).unwrap();
        assert_eq!(
            notation::parse_mission(&again).unwrap(),
            read_mission(&example("wander-gamma1.json")).unwrap()
        );
    }
}
