//! Printed notation for people: the numbers of a printed line rounded to six
//! significant digits, each with its exact text beside it (the pages show it
//! on hover). Files and the API keep the exact printer's round trips.

use super::parse::number_literal;
use super::print::number;

/// A piece of a printed line.
#[derive(Clone, Debug, PartialEq)]
pub enum Piece {
    /// Text as printed.
    Text(String),
    /// A number literal: `shown` rounded to six significant digits, `exact`
    /// as printed (they differ).
    Number {
        /// For people.
        shown: String,
        /// The exact literal.
        exact: String,
    },
}

/// `v` rounded to six significant digits, printed as the notation prints numbers.
pub fn rounded(v: f64) -> String {
    if !v.is_finite() || v == 0.0 {
        return number(v);
    }
    let r: f64 = format!("{v:.5e}").parse().unwrap_or(v);
    number(r)
}

/// A line printed by this module's printer, cut into text and the number
/// literals longer than six significant digits (outside names and quoted
/// strings, by the notation's own lexical rules).
pub fn for_people(line: &str) -> Vec<Piece> {
    let b = line.as_bytes();
    let mut out = Vec::new();
    let mut text = String::new();
    let (mut i, mut quoted) = (0, false);
    let ident = |c: u8| c.is_ascii_alphanumeric() || matches!(c, b'_' | b'.');
    while i < b.len() {
        let c = b[i];
        if quoted {
            if c == b'\\' && i + 1 < b.len() {
                text.push_str(&line[i..i + 2]);
                i += 2;
                continue;
            }
            quoted = c != b'"';
        } else if c == b'"' {
            quoted = true;
        } else if c.is_ascii_digit() && (i == 0 || !ident(b[i - 1])) {
            let end = literal_end(b, i);
            let lit = &line[i..end];
            if let Some(v) = number_literal(lit) {
                let shown = rounded(v);
                if shown != lit {
                    if !text.is_empty() {
                        out.push(Piece::Text(std::mem::take(&mut text)));
                    }
                    out.push(Piece::Number {
                        shown,
                        exact: lit.to_string(),
                    });
                    i = end;
                    continue;
                }
            }
            text.push_str(lit);
            i = end;
            continue;
        }
        let ch = line[i..].chars().next().expect("a char");
        text.push(ch);
        i += ch.len_utf8();
    }
    if !text.is_empty() {
        out.push(Piece::Text(text));
    }
    out
}

/// The end of the number literal starting at `b[i]`: digits and points, then
/// an exponent if one follows (also read by the engine's structure keys).
pub fn literal_end(b: &[u8], mut i: usize) -> usize {
    while i < b.len() && (b[i].is_ascii_digit() || b[i] == b'.') {
        i += 1;
    }
    if i < b.len() && (b[i] == b'e' || b[i] == b'E') {
        let mut j = i + 1;
        if j < b.len() && (b[j] == b'+' || b[j] == b'-') {
            j += 1;
        }
        if j < b.len() && b[j].is_ascii_digit() {
            i = j;
            while i < b.len() && b[i].is_ascii_digit() {
                i += 1;
            }
        }
    }
    i
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn long_numbers_are_rounded_to_six_digits_with_the_exact_text_kept() {
        assert_eq!(rounded(38.00000000000101), "38");
        assert_eq!(rounded(-0.017453292519943295), "-0.0174533");
        assert_eq!(rounded(1.5), "1.5");
        assert_eq!(rounded(123456789.0), "123457000");
        let line =
            "(forward, (1, -0.017453292519943295), 38.00000000000101) sonar_3 \"a 0.123456789\"";
        let pieces = for_people(line);
        assert_eq!(
            pieces,
            [
                Piece::Text("(forward, (1, -".into()),
                Piece::Number {
                    shown: "0.0174533".into(),
                    exact: "0.017453292519943295".into()
                },
                Piece::Text("), ".into()),
                Piece::Number {
                    shown: "38".into(),
                    exact: "38.00000000000101".into()
                },
                Piece::Text(") sonar_3 \"a 0.123456789\"".into()),
            ]
        );
        // Short numbers and names stay text.
        assert_eq!(
            for_people("(go2, (1, 0.5), 2)"),
            [Piece::Text("(go2, (1, 0.5), 2)".into())]
        );
    }
}
