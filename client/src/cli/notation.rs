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
