//! MDLe in the paper's notation, as plain text (docs/notation.md): atoms
//! σ = (U, ξ, T), scaled atoms (σ, α, β), behaviors π = ((σ1 σ2)*, ξ^b, T^b),
//! partial plans Γ^p = (π1 π2, ξ^p, T^p) and whole mission, alphabet and world
//! documents, in ASCII with optional Unicode spellings (`xi` or `ξ`, `Σ`, `Γ`, `τ`).
//!
//! [`parse_mission`] and its siblings read the text into the same
//! [`crate::doc`] types as JSON, so a document goes through the same validation
//! whichever form it came in (and its errors name the same field paths); the
//! printer ([`mission`], [`atom`], [`bank_body_lines`], …) writes what the
//! parser reads back into an equal document. Pure: no I/O.

mod parse;
mod people;
mod print;

pub use people::{for_people, literal_end, rounded, Piece};
pub use print::{
    alphabet, alphabet_lines, atom, bank_body, bank_body_lines, behavior, behavior_item, expr,
    mission, name, number, partial_plan, partial_plan_lines, plan_lines, scaled_atom, world,
    world_lines,
};

use crate::doc::{AlphabetDoc, BankBody, MissionDoc, WorldDoc};
use std::fmt;

/// The media type of the notation over HTTP.
pub const MEDIA_TYPE: &str = "text/x-mdle";

/// A text that is not in the notation: where, what was expected, what was found.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct NotationError {
    /// 1-based line.
    pub line: usize,
    /// 1-based column, in characters.
    pub column: usize,
    /// What the grammar allows there.
    pub expected: String,
    /// What the text holds there.
    pub found: String,
    /// The document field that is missing, when the text is well formed but
    /// lacks a required section (`robot`, `start`).
    pub path: Option<String>,
}

impl fmt::Display for NotationError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "line {}, column {}: expected {}, found {}",
            self.line, self.column, self.expected, self.found
        )
    }
}

impl std::error::Error for NotationError {}

/// A mission document (`mission NAME …`).
pub fn parse_mission(text: &str) -> Result<MissionDoc, NotationError> {
    parse::Parser::new(text).parse_mission()
}

/// An alphabet document (`alphabet NAME over MODEL …`).
pub fn parse_alphabet(text: &str) -> Result<AlphabetDoc, NotationError> {
    parse::Parser::new(text).parse_alphabet()
}

/// A world document (`world NAME …`).
pub fn parse_world(text: &str) -> Result<WorldDoc, NotationError> {
    parse::Parser::new(text).parse_world()
}

/// A bank entry's body (`atoms … behavior …` or `atoms … partial_plan …`).
pub fn parse_bank_body(text: &str) -> Result<BankBody, NotationError> {
    parse::Parser::new(text).parse_bank_body()
}

/// Any document of the notation, told apart by its first keyword.
#[derive(Clone, Debug, PartialEq)]
pub enum Document {
    /// `mission …`.
    Mission(Box<MissionDoc>),
    /// `alphabet …` (or `Σ …`).
    Alphabet(AlphabetDoc),
    /// `world …`.
    World(WorldDoc),
    /// `atoms …`.
    BankBody(BankBody),
}

/// Reads any document, by its first keyword (after comments).
pub fn parse_any(text: &str) -> Result<Document, NotationError> {
    let first = text
        .lines()
        .map(|l| l.split('#').next().unwrap_or("").trim())
        .find(|l| !l.is_empty())
        .and_then(|l| l.split_whitespace().next())
        .unwrap_or("");
    match first {
        "alphabet" | "Σ" => parse_alphabet(text).map(Document::Alphabet),
        "world" => parse_world(text).map(Document::World),
        "atoms" => parse_bank_body(text).map(Document::BankBody),
        _ => parse_mission(text).map(|m| Document::Mission(Box::new(m))),
    }
}

impl Document {
    /// The document printed in the notation.
    pub fn to_text(&self) -> String {
        match self {
            Document::Mission(m) => mission(m),
            Document::Alphabet(a) => alphabet(a),
            Document::World(w) => world(w),
            Document::BankBody(b) => bank_body(b),
        }
    }

    /// The document as pretty JSON.
    pub fn to_json(&self) -> String {
        let r = match self {
            Document::Mission(m) => serde_json::to_string_pretty(m),
            Document::Alphabet(a) => serde_json::to_string_pretty(a),
            Document::World(w) => serde_json::to_string_pretty(w),
            Document::BankBody(b) => serde_json::to_string_pretty(b),
        };
        r.unwrap_or_default()
    }

    /// Reads a JSON document of any of the four kinds (mission, alphabet,
    /// world, bank body), told apart by their required fields.
    pub fn from_json(text: &str) -> Result<Document, String> {
        // The kind from a probe of the keys; the document itself from the text,
        // so that the order of `signals` is kept.
        let v: serde_json::Value = serde_json::from_str(text).map_err(|e| e.to_string())?;
        let has = |k: &str| v.get(k).is_some();
        let r = if has("robot") || has("start") || has("machines") {
            serde_json::from_str(text).map(|m| Document::Mission(Box::new(m)))
        } else if has("atoms") && has("model") {
            serde_json::from_str(text).map(Document::Alphabet)
        } else if has("atoms") {
            serde_json::from_str(text).map(Document::BankBody)
        } else {
            serde_json::from_str(text).map(Document::World)
        };
        r.map_err(|e| e.to_string())
    }
}

#[cfg(test)]
mod tests;
