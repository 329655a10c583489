//! The parser of the paper's notation (docs/notation.md): a recursive descent
//! over the text, no backtracking beyond a few characters of look-ahead, every
//! loop advancing by at least one character or ending. Errors carry the line,
//! the column and what was expected there.

use super::NotationError;
use crate::doc::{
    AlphabetDoc, AtomDoc, BankBody, BankMode, BankRef, BehaviorDoc, BehaviorItem, CivDoc,
    CustomModelDoc, ExprSrc, GoalDoc, MissionDoc, ModelDoc, ObstacleDoc, PartialPlanDoc,
    PartialPlanItem, PlannerDoc, PnmrDoc, RobotDoc, ScaledAtomDoc, SensorDoc, Signals, WorldDoc,
    PER_MACHINE,
};

type R<T> = Result<T, NotationError>;

/// A number literal: JSON's number syntax (a leading `+` allowed), or `inf`,
/// `∞`, `NaN` with an optional sign.
pub(crate) fn number_literal(s: &str) -> Option<f64> {
    let body = s.strip_prefix(['-', '+']).unwrap_or(s);
    let neg = s.starts_with('-');
    match body {
        "inf" | "∞" => {
            return Some(if neg {
                f64::NEG_INFINITY
            } else {
                f64::INFINITY
            })
        }
        "NaN" => return Some(f64::NAN),
        _ => {}
    }
    let first = body.chars().next()?;
    if !(first.is_ascii_digit() || first == '.') {
        return None;
    }
    if !body
        .chars()
        .all(|c| c.is_ascii_digit() || matches!(c, '.' | 'e' | 'E' | '+' | '-'))
    {
        return None;
    }
    s.parse::<f64>().ok()
}

/// A plain name: `[A-Za-z_][A-Za-z0-9_.-]*`, not `_` alone.
pub(crate) fn is_bare_name(s: &str) -> bool {
    let mut chars = s.chars();
    match chars.next() {
        Some(c) if c.is_ascii_alphabetic() || c == '_' => {}
        _ => return false,
    }
    s != "_" && chars.all(|c| c.is_ascii_alphanumeric() || matches!(c, '_' | '.' | '-'))
}

fn word_char(c: char) -> bool {
    c.is_alphanumeric() || matches!(c, '_' | '.' | '-' | '^' | '∞')
}

/// Keyword aliases: the Unicode spellings of the paper and their ASCII twins.
fn canonical(word: &str) -> &str {
    match word {
        "Σ" => "alphabet",
        "Γ" => "plan",
        "τ" => "tau",
        "ξ" | "ξ^a" | "ξ^b" | "ξ^p" | "xi_a" | "xi_b" | "xi_p" => "xi",
        "α" => "alpha",
        "β" => "beta",
        "U" => "u",
        "T" | "T^a" | "T^b" | "T^p" => "t",
        other => other,
    }
}

pub(super) struct Parser<'a> {
    src: &'a str,
    pos: usize,
}

impl<'a> Parser<'a> {
    pub(super) fn new(src: &'a str) -> Self {
        Parser { src, pos: 0 }
    }

    fn rest(&self) -> &'a str {
        &self.src[self.pos..]
    }

    fn at(&self, pos: usize) -> (usize, usize) {
        let before = &self.src[..pos];
        let line = before.matches('\n').count() + 1;
        let col = before.rsplit('\n').next().map_or(0, |l| l.chars().count()) + 1;
        (line, col)
    }

    fn found(&self) -> String {
        let r = self.rest();
        if r.is_empty() {
            return "end of input".into();
        }
        let tok: String = r
            .chars()
            .take_while(|c| !c.is_whitespace())
            .take(16)
            .collect();
        if tok.is_empty() {
            "a line break".into()
        } else {
            format!("`{tok}`")
        }
    }

    fn err<T>(&self, expected: impl Into<String>) -> R<T> {
        let (line, column) = self.at(self.pos);
        Err(NotationError {
            line,
            column,
            expected: expected.into(),
            found: self.found(),
            path: None,
        })
    }

    fn err_at<T>(&self, pos: usize, expected: impl Into<String>, found: String) -> R<T> {
        let (line, column) = self.at(pos);
        Err(NotationError {
            line,
            column,
            expected: expected.into(),
            found,
            path: None,
        })
    }

    /// Skips white space and `#` comments (to the end of the line).
    fn ws(&mut self) {
        loop {
            let r = self.rest();
            let trimmed = r.trim_start();
            self.pos += r.len() - trimmed.len();
            if trimmed.starts_with('#') {
                self.pos += trimmed.find('\n').unwrap_or(trimmed.len());
            } else {
                return;
            }
        }
    }

    fn eof(&mut self) -> bool {
        self.ws();
        self.rest().is_empty()
    }

    fn peek(&mut self) -> Option<char> {
        self.ws();
        self.rest().chars().next()
    }

    fn eat(&mut self, s: &str) -> bool {
        self.ws();
        if self.rest().starts_with(s) {
            self.pos += s.len();
            true
        } else {
            false
        }
    }

    fn expect(&mut self, s: &str) -> R<()> {
        if self.eat(s) {
            Ok(())
        } else {
            self.err(format!("`{s}`"))
        }
    }

    /// The next word (letters, digits, `_ . - ^`), without consuming it.
    fn peek_word(&mut self) -> &'a str {
        self.ws();
        let r = self.rest();
        let end = r.find(|c: char| !word_char(c)).unwrap_or(r.len());
        &r[..end]
    }

    fn word(&mut self) -> &'a str {
        let w = self.peek_word();
        self.pos += w.len();
        w
    }

    /// The next keyword, in its ASCII spelling, consumed when it is `kw`.
    fn eat_kw(&mut self, kw: &str) -> bool {
        let save = self.pos;
        let w = self.peek_word();
        if canonical(w) == kw {
            self.pos += w.len();
            true
        } else {
            self.pos = save;
            false
        }
    }

    fn expect_kw(&mut self, kw: &str) -> R<()> {
        if self.eat_kw(kw) {
            Ok(())
        } else {
            self.err(format!("`{kw}`"))
        }
    }

    /// A quoted string with JSON's escapes.
    fn string(&mut self) -> R<String> {
        self.ws();
        let start = self.pos;
        let r = self.rest();
        if !r.starts_with('"') {
            return self.err("a quoted string");
        }
        let mut escaped = false;
        let mut end = None;
        for (i, c) in r.char_indices().skip(1) {
            match c {
                '\n' => break,
                '\\' if !escaped => escaped = true,
                '"' if !escaped => {
                    end = Some(i);
                    break;
                }
                _ => escaped = false,
            }
        }
        let Some(end) = end else {
            return self.err_at(
                start,
                "a closing `\"` on the same line",
                "an unterminated string".into(),
            );
        };
        match serde_json::from_str::<String>(&r[..=end]) {
            Ok(s) => {
                self.pos += end + 1;
                Ok(s)
            }
            Err(e) => self.err_at(start, "a valid string escape", format!("{e}")),
        }
    }

    /// Whether the next token is on the current line.
    fn same_line(&self) -> bool {
        let r = self.rest();
        let gap = r.len() - r.trim_start().len();
        !r[..gap].contains('\n')
    }

    /// A description: a quoted string on the same line as what it describes
    /// (a quoted string on the next line is the next definition's name).
    fn opt_string(&mut self) -> R<Option<String>> {
        let r = self.rest();
        let gap = r.len() - r.trim_start().len();
        if r[gap..].starts_with('"') && !r[..gap].contains('\n') {
            self.string().map(Some)
        } else {
            Ok(None)
        }
    }

    /// A name: bare (`forward`, `two-walls`) or quoted (`"my plan"`).
    fn name(&mut self, what: &str) -> R<String> {
        if self.peek() == Some('"') {
            return self.string();
        }
        let w = self.peek_word();
        if is_bare_name(w) {
            self.pos += w.len();
            Ok(w.to_string())
        } else {
            self.err(format!("{what} (a name, or a quoted string)"))
        }
    }

    /// Whether a definition `NAME =` follows (not consumed).
    fn definition_follows(&mut self) -> bool {
        let save = self.pos;
        let ok = self.name("").is_ok() && {
            self.ws();
            let r = self.rest();
            r.starts_with('=') && !r.starts_with("==")
        };
        self.pos = save;
        ok
    }

    fn number(&mut self, what: &str) -> R<f64> {
        self.ws();
        let r = self.rest();
        let end = r
            .find(|c: char| !(c.is_alphanumeric() || matches!(c, '.' | '+' | '-' | '∞')))
            .unwrap_or(r.len());
        match number_literal(&r[..end]) {
            Some(v) if end > 0 => {
                self.pos += end;
                Ok(v)
            }
            _ => self.err(format!("{what} (a number)")),
        }
    }

    fn integer<T: std::str::FromStr>(&mut self, what: &str) -> R<T> {
        self.ws();
        let r = self.rest();
        let neg = usize::from(r.starts_with('-'));
        let end = r[neg..]
            .find(|c: char| !c.is_ascii_digit())
            .map_or(r.len(), |e| e + neg);
        match r[..end].parse::<T>() {
            Ok(v) if end > neg => {
                self.pos += end;
                Ok(v)
            }
            _ => self.err(format!("{what} (an integer)")),
        }
    }

    fn boolean(&mut self, what: &str) -> R<bool> {
        if self.eat_kw("true") {
            Ok(true)
        } else if self.eat_kw("false") {
            Ok(false)
        } else {
            self.err(format!("{what} (`true` or `false`)"))
        }
    }

    /// `_` (the field's default) or a number.
    fn opt_number(&mut self, what: &str) -> R<Option<f64>> {
        if self.placeholder() {
            Ok(None)
        } else {
            self.number(what).map(Some)
        }
    }

    fn placeholder(&mut self) -> bool {
        self.ws();
        let r = self.rest();
        let after = r.get(1..).unwrap_or("");
        if r.starts_with('_')
            && (after.is_empty()
                || after.starts_with(|c: char| c.is_whitespace() || matches!(c, ',' | ')' | ']')))
        {
            self.pos += 1;
            true
        } else {
            false
        }
    }

    /// An optional label `xi:` before a tuple component (any spelling of `kw`).
    fn label(&mut self, kw: &str) {
        let save = self.pos;
        let w = self.peek_word();
        if !w.is_empty() && canonical(w) == kw {
            self.pos += w.len();
            if self.eat(":") {
                return;
            }
        }
        self.pos = save;
    }

    /// An expression: `"quoted"`, `@true`/`@false` (JSON booleans), a number
    /// literal (a JSON number) or the text up to the next `,`, `)` or `]` at
    /// bracket depth 0, the end of the line or a `#`; `_` when `allow_default`.
    fn expr(&mut self, what: &str, allow_default: bool) -> R<Option<ExprSrc>> {
        self.ws();
        let start = self.pos;
        if self.peek() == Some('"') {
            return self.string().map(|s| Some(ExprSrc::Text(s)));
        }
        if allow_default && self.placeholder() {
            return Ok(None);
        }
        let r = self.rest();
        let mut depth = 0usize;
        let mut end = r.len();
        for (i, c) in r.char_indices() {
            match c {
                '(' | '[' => depth += 1,
                ')' | ']' if depth == 0 => {
                    end = i;
                    break;
                }
                ')' | ']' => depth -= 1,
                ',' if depth == 0 => {
                    end = i;
                    break;
                }
                '\n' | '#' => {
                    end = i;
                    break;
                }
                _ => {}
            }
        }
        let text = r[..end].trim_end();
        if text.is_empty() {
            return self.err(format!("{what} (an expression)"));
        }
        if depth > 0 {
            return self.err_at(
                start,
                format!("{what}: a closing bracket on the same line"),
                format!("`{text}`"),
            );
        }
        self.pos += text.len();
        Ok(Some(match text {
            "@true" => ExprSrc::Bool(true),
            "@false" => ExprSrc::Bool(false),
            t => match number_literal(t) {
                Some(v) => ExprSrc::Number(v),
                None => ExprSrc::Text(t.to_string()),
            },
        }))
    }

    fn some_expr(&mut self, what: &str) -> R<ExprSrc> {
        Ok(self
            .expr(what, false)?
            .expect("an expression without a default"))
    }

    /// `(e1, e2, …)`.
    fn expr_tuple(&mut self, what: &str) -> R<Vec<ExprSrc>> {
        self.expect("(")?;
        let mut out = Vec::new();
        if self.eat(")") {
            return Ok(out);
        }
        loop {
            out.push(self.some_expr(what)?);
            if self.eat(")") {
                return Ok(out);
            }
            if !self.eat(",") {
                return self.err(format!("`,` or `)` in {what}"));
            }
        }
    }

    /// `(n1, n2, …)`.
    fn number_tuple(&mut self, what: &str) -> R<Vec<f64>> {
        self.expect("(")?;
        let mut out = Vec::new();
        if self.eat(")") {
            return Ok(out);
        }
        loop {
            out.push(self.number(what)?);
            if self.eat(")") {
                return Ok(out);
            }
            if !self.eat(",") {
                return self.err(format!("`,` or `)` in {what}"));
            }
        }
    }

    fn point(&mut self, what: &str) -> R<[f64; 2]> {
        self.expect("(")?;
        let x = self.number(what)?;
        self.expect(",")?;
        let y = self.number(what)?;
        self.expect(")")?;
        Ok([x, y])
    }

    fn name_tuple(&mut self, what: &str) -> R<Vec<String>> {
        self.expect("(")?;
        let mut out = Vec::new();
        if self.eat(")") {
            return Ok(out);
        }
        loop {
            out.push(self.name(what)?);
            if self.eat(")") {
                return Ok(out);
            }
            if !self.eat(",") {
                return self.err(format!("`,` or `)` in {what}"));
            }
        }
    }

    // -- the language --------------------------------------------------------

    /// σ = (U, ξ, T) [description].
    fn atom(&mut self) -> R<AtomDoc> {
        let name = self.name("an atom's name")?;
        self.expect("=")?;
        self.expect("(")?;
        self.label("u");
        let u = self.expr_tuple("the control law U")?;
        self.expect(",")?;
        self.label("xi");
        let xi = self.expr("ξ", true)?;
        self.expect(",")?;
        self.label("t");
        let t = self.number("the timer T")?;
        self.expect(")")?;
        let description = self.opt_string()?;
        Ok(AtomDoc {
            name,
            description,
            u,
            xi,
            t,
        })
    }

    /// (σ, α, β).
    fn scaled_atom(&mut self) -> R<ScaledAtomDoc> {
        self.expect("(")?;
        self.label("atom");
        let atom = self.name("an atom's name")?;
        self.expect(",")?;
        self.label("alpha");
        let alpha = if self.placeholder() {
            None
        } else {
            Some(self.number_tuple("α")?)
        };
        self.expect(",")?;
        self.label("beta");
        let beta = self.opt_number("β")?;
        self.expect(")")?;
        Ok(ScaledAtomDoc { atom, alpha, beta })
    }

    /// After a `(`: whether it opens a starred word rather than a scaled atom.
    fn group_follows(&mut self) -> bool {
        let save = self.pos;
        let mut group = false;
        if self.eat("(") {
            match self.peek() {
                Some('(') | Some(')') => group = true,
                _ if self.rest().starts_with("bank#") => group = true,
                _ => {
                    if self.name("").is_ok() {
                        group = !matches!(self.peek(), Some(',') | Some(':'));
                    }
                }
            }
        }
        self.pos = save;
        group
    }

    /// A word, starred when it repeats: `(σ1 σ2)*`. In a partial plan
    /// (`names`) its items may also be `bank#N` and behavior names.
    fn program_word(&mut self, names: bool) -> R<(Vec<WordItem>, bool)> {
        self.ws();
        if self.rest().starts_with('(') && self.group_follows() {
            self.expect("(")?;
            let items = self.word_items(names, ")")?;
            self.expect(")")?;
            if !self.eat("*") {
                return self.err("`*` after a parenthesized word (a repeated word is `(σ1 σ2)*`)");
            }
            Ok((items, true))
        } else {
            Ok((self.word_items(names, ",")?, false))
        }
    }

    fn word_items(&mut self, names: bool, until: &str) -> R<Vec<WordItem>> {
        let mut out = Vec::new();
        loop {
            self.ws();
            let r = self.rest();
            if r.starts_with(until) || r.is_empty() {
                return Ok(out);
            }
            if r.starts_with('(') {
                out.push(WordItem::Scaled(self.scaled_atom()?));
            } else if names && r.starts_with("bank#") {
                self.pos += "bank#".len();
                out.push(WordItem::Bank(self.integer("a bank entry id")?));
            } else if names {
                let at = self.pos;
                out.push(WordItem::Name(self.name("a behavior of the word")?, at));
            } else {
                return self.err(format!("a scaled atom (σ, α, β) or `{until}`"));
            }
        }
    }

    /// `, ξ, T)` closing a behavior's or partial plan's tuple.
    fn xi_t(&mut self) -> R<(Option<ExprSrc>, Option<f64>)> {
        self.expect(",")?;
        self.label("xi");
        let xi = self.expr("ξ", true)?;
        self.expect(",")?;
        self.label("t");
        let t = self.opt_number("the timer T")?;
        self.expect(")")?;
        Ok((xi, t))
    }

    /// π = (word, ξ^b, T^b) [description].
    fn behavior(&mut self) -> R<BehaviorDoc> {
        let name = self.name("a behavior's name")?;
        self.expect("=")?;
        self.expect("(")?;
        let (items, repeat) = self.program_word(false)?;
        let (xi, t) = self.xi_t()?;
        let description = self.opt_string()?;
        let atoms = items
            .into_iter()
            .filter_map(|i| match i {
                WordItem::Scaled(s) => Some(s),
                _ => None,
            })
            .collect();
        Ok(BehaviorDoc {
            name,
            description,
            atoms,
            xi,
            t,
            repeat,
        })
    }

    fn goal(&mut self) -> R<GoalDoc> {
        let [x, y] = self.point("the goal's centre")?;
        self.expect_kw("radius")?;
        let radius = self.number("the goal's radius")?;
        Ok(GoalDoc { x, y, radius })
    }

    /// Γ^p = (word, ξ^p, T^p) [goal (x, y) radius r] [description], then the
    /// behaviors its word names, one definition each, in order.
    fn partial_plan(&mut self) -> R<PartialPlanDoc> {
        let name = self.name("a partial plan's name")?;
        self.expect("=")?;
        self.expect("(")?;
        let (items, repeat) = self.program_word(true)?;
        let (xi, t) = self.xi_t()?;
        let goal = if self.same_line() && self.eat_kw("goal") {
            Some(self.goal()?)
        } else {
            None
        };
        let description = self.opt_string()?;
        let mut behaviors = Vec::with_capacity(items.len());
        for item in items {
            behaviors.push(match item {
                WordItem::Scaled(s) => BehaviorItem::Atomic(s),
                WordItem::Bank(id) => BehaviorItem::Bank(BankRef { bank: id }),
                WordItem::Name(n, at) => {
                    self.ws();
                    let def_at = self.pos;
                    if !self.definition_follows() {
                        let (l, c) = self.at(at);
                        return self.err(format!(
                            "the definition `{n} = (…)` of the behavior named at line {l}, column {c}"
                        ));
                    }
                    let b = self.behavior()?;
                    if b.name != n {
                        return self.err_at(
                            def_at,
                            format!("the definition of `{n}` (behaviors are defined in the order the word names them)"),
                            format!("`{}`", b.name),
                        );
                    }
                    BehaviorItem::Behavior(b)
                }
            });
        }
        Ok(PartialPlanDoc {
            name,
            description,
            behaviors,
            xi,
            t,
            repeat,
            goal,
        })
    }

    fn plan(&mut self) -> R<Vec<PartialPlanItem>> {
        let mut out = Vec::new();
        loop {
            self.ws();
            if self.rest().starts_with("bank#") {
                self.pos += "bank#".len();
                out.push(PartialPlanItem::Bank(BankRef {
                    bank: self.integer("a bank entry id")?,
                }));
            } else if self.definition_follows() {
                out.push(PartialPlanItem::PartialPlan(self.partial_plan()?));
            } else {
                return Ok(out);
            }
        }
    }

    // -- documents -----------------------------------------------------------

    fn model(&mut self) -> R<ModelDoc> {
        if self.peek() == Some('"') {
            return self.string().map(ModelDoc::Named);
        }
        let w = self.peek_word();
        if w == "custom" {
            self.pos += w.len();
            self.expect_kw("state")?;
            let state = self.name_tuple("the state names")?;
            self.expect_kw("inputs")?;
            let inputs = self.name_tuple("the input names")?;
            let f = if self.eat_kw("f") {
                self.expect("=")?;
                Some(self.expr_tuple("the drift f")?)
            } else {
                None
            };
            self.expect_kw("g")?;
            self.expect("=")?;
            self.expect("(")?;
            let mut g = Vec::new();
            if !self.eat(")") {
                loop {
                    g.push(self.expr_tuple("a vector field g_i")?);
                    if self.eat(")") {
                        break;
                    }
                    self.expect(",")?;
                }
            }
            return Ok(ModelDoc::Custom(CustomModelDoc {
                state,
                inputs,
                f,
                g,
            }));
        }
        self.name("a model (`unicycle`, `point2d` or `custom …`)")
            .map(ModelDoc::Named)
    }

    fn world(&mut self) -> R<WorldDoc> {
        let name = self.name("the world's name")?;
        let description = self.opt_string()?;
        let mut obstacles = Vec::new();
        loop {
            let o = if self.eat_kw("segment") {
                let from = self.point("a segment's end")?;
                let to = self.point("a segment's end")?;
                ObstacleDoc::Segment { from, to }
            } else if self.eat_kw("circle") {
                let center = self.point("a circle's centre")?;
                self.expect_kw("radius")?;
                let radius = self.number("a circle's radius")?;
                ObstacleDoc::Circle { center, radius }
            } else if self.eat_kw("polygon") {
                let mut points = Vec::new();
                while self.peek() == Some('(') {
                    points.push(self.point("a polygon's vertex")?);
                }
                ObstacleDoc::Polygon { points }
            } else {
                return Ok(WorldDoc {
                    name,
                    description,
                    obstacles,
                });
            };
            obstacles.push(o);
        }
    }

    fn sensor(&mut self) -> R<SensorDoc> {
        let name = self.name("the sensor's name")?;
        self.eat("=");
        let kind_at = self.pos;
        let kind = self.word();
        let (mut angle, mut count, mut max_range, mut rate) = (None, None, None, None);
        loop {
            let key_at = self.pos;
            if self.eat_kw("angle") {
                if kind != "range" {
                    return self.err_at(
                        key_at,
                        "a key of this sensor (`angle` is a range's)",
                        "`angle`".into(),
                    );
                }
                angle = Some(self.number("angle")?);
            } else if self.eat_kw("count") {
                if kind != "ring" {
                    return self.err_at(
                        key_at,
                        "a key of this sensor (`count` is a ring's)",
                        "`count`".into(),
                    );
                }
                count = Some(self.integer::<usize>("count")?);
            } else if self.eat_kw("max_range") {
                max_range = Some(self.number("max_range")?);
            } else if self.eat_kw("rate") {
                rate = Some(self.number("rate")?);
            } else {
                break;
            }
        }
        let Some(max_range) = max_range else {
            return self.err("`max_range` (every sensor has one)");
        };
        Ok(match kind {
            "range" => SensorDoc::Range {
                name,
                angle: angle.unwrap_or(0.0),
                max_range,
                rate,
            },
            "ring" => SensorDoc::Ring {
                name,
                count: match count {
                    Some(c) => c,
                    None => return self.err("`count` (a ring's number of rays)"),
                },
                max_range,
                rate,
            },
            "proximity" => SensorDoc::Proximity {
                name,
                max_range,
                rate,
            },
            other => {
                return self.err_at(
                    kind_at,
                    "a sensor type (`range`, `ring` or `proximity`)",
                    format!("`{other}`"),
                )
            }
        })
    }

    fn robot(&mut self) -> R<RobotDoc> {
        let model = self.model()?;
        let radius = if self.eat_kw("radius") {
            self.number("radius")?
        } else {
            0.0
        };
        let mut sensors = Vec::new();
        while self.eat_kw("sensor") {
            sensors.push(self.sensor()?);
        }
        Ok(RobotDoc {
            model,
            radius,
            sensors,
        })
    }

    fn alphabet(&mut self) -> R<AlphabetDoc> {
        let name = self.name("the alphabet's name")?;
        let description = self.opt_string()?;
        self.expect_kw("over")?;
        let model = self.model()?;
        let alpha_range = if self.eat_kw("alpha_range") {
            self.expect("[")?;
            let lo = self.number("the lower end of alpha_range")?;
            self.expect(",")?;
            let hi = self.number("the upper end of alpha_range")?;
            self.expect("]")?;
            Some([lo, hi])
        } else {
            None
        };
        let mut atoms = Vec::new();
        while self.definition_follows() {
            atoms.push(self.atom()?);
        }
        Ok(AlphabetDoc {
            name,
            description,
            model,
            atoms,
            alpha_range,
        })
    }

    fn planner(&mut self) -> R<PlannerDoc> {
        let kind_at = self.pos;
        if self.eat_kw("waypoints") {
            let (mut speed, mut move_atom, mut turn_atom) =
                (1.0, "move".to_string(), "turn".to_string());
            let mut waypoints = Vec::new();
            loop {
                if self.eat_kw("speed") {
                    speed = self.number("speed")?;
                } else if self.eat_kw("move") {
                    move_atom = self.name("the move atom")?;
                } else if self.eat_kw("turn") {
                    turn_atom = self.name("the turn atom")?;
                } else if self.peek() == Some('(') {
                    let v = self.number_tuple("a waypoint (x, y, θ)")?;
                    match <[f64; 3]>::try_from(v) {
                        Ok(w) => waypoints.push(w),
                        Err(_) => return self.err("a waypoint of three numbers (x, y, θ)"),
                    }
                } else {
                    break;
                }
            }
            return Ok(PlannerDoc::Waypoints {
                waypoints,
                speed,
                move_atom,
                turn_atom,
            });
        }
        if self.eat_kw("pnmr") {
            let mut d = PnmrDoc::default();
            loop {
                let w = self.peek_word();
                let slot = match w {
                    "v_max" => &mut d.v_max,
                    "k" => &mut d.k,
                    "critical_radius" => &mut d.critical_radius,
                    "epsilon" => &mut d.epsilon,
                    "trace_distance" => &mut d.trace_distance,
                    "trace_growth" => &mut d.trace_growth,
                    "sensor" => {
                        self.pos += w.len();
                        d.sensor = Some(self.name("the ring sensor")?);
                        continue;
                    }
                    "max_partial_plans" => {
                        self.pos += w.len();
                        d.max_partial_plans = Some(self.integer("max_partial_plans")?);
                        continue;
                    }
                    "guide" => {
                        self.pos += w.len();
                        let g = self.peek_word();
                        d.guide = Some(match g {
                            "map" => crate::doc::Guide::Map,
                            "potential" => crate::doc::Guide::Potential,
                            _ => return self.err("the guide (`map` or `potential`)"),
                        });
                        self.pos += g.len();
                        continue;
                    }
                    "learn" | "use_bank" => {
                        self.pos += w.len();
                        let v = Some(self.boolean(w)?);
                        if w == "learn" {
                            d.learn = v;
                        } else {
                            d.use_bank = v;
                        }
                        continue;
                    }
                    _ => break,
                };
                self.pos += w.len();
                *slot = Some(self.number(w)?);
            }
            return Ok(PlannerDoc::Pnmr(d));
        }
        self.err_at(kind_at, "a planner (`waypoints` or `pnmr`)", self.found())
    }

    fn mission(&mut self) -> R<MissionDoc> {
        self.expect_kw("mission")?;
        let name = self.name("the mission's name")?;
        let description = self.opt_string()?;
        let mut m = MissionDoc {
            name,
            description,
            world: None,
            world_id: None,
            robot: None,
            start: None,
            machines: None,
            start_time: None,
            start_readings: None,
            alphabet: None,
            alphabet_id: None,
            signals: None,
            plan: None,
            goal: None,
            planner: None,
            tau: crate::doc::DEFAULT_TAU,
            dt: crate::doc::DEFAULT_DT,
            max_time: crate::limits::DEFAULT_MAX_TIME,
            civ: Vec::new(),
            bank: BankMode::Append.into(),
            sample_interval: None,
        };
        let mut seen: Vec<&str> = Vec::new();
        // Several machines (§6.3): `machine NAME` opens a machine; its own
        // sections follow it (docs/notation.md).
        let mut machines: Vec<(PendingMachine, Vec<&str>)> = Vec::new();
        while !self.eof() {
            let at = self.pos;
            let w = self.word();
            let kw = canonical(w);
            if kw == "machine" {
                let name = self.name("the machine's name")?;
                let description = self.opt_string()?;
                machines.push((PendingMachine::new(name, description, at), Vec::new()));
                continue;
            }
            if let Some((pm, mseen)) = machines.last_mut().filter(|_| PER_MACHINE.contains(&kw)) {
                if kw != "civ" && mseen.contains(&kw) {
                    return self.err_at(
                        at,
                        "each section of a machine once",
                        format!("a second `{w}`"),
                    );
                }
                mseen.push(kw);
                self.machine_section(pm, kw)?;
                continue;
            }
            if kw != "civ" && seen.contains(&kw) {
                return self.err_at(at, "each section once", format!("a second `{w}`"));
            }
            self.mission_section(&mut m, kw, at)?;
            seen.push(kw);
        }
        if !machines.is_empty() {
            let mut out = Vec::with_capacity(machines.len());
            for (pm, _) in machines {
                out.push(self.finish_machine(pm)?);
            }
            m.machines = Some(out);
            return Ok(m);
        }
        for (given, field) in [(m.robot.is_some(), "robot"), (m.start.is_some(), "start")] {
            if !given {
                let (line, column) = self.at(self.pos);
                return Err(NotationError {
                    line,
                    column,
                    expected: format!("a `{field}` section (required)"),
                    found: "end of input".into(),
                    path: Some(field.into()),
                });
            }
        }
        Ok(m)
    }

    /// One top-level section of a mission (`kw` already read at `at`).
    fn mission_section(&mut self, m: &mut MissionDoc, kw: &str, at: usize) -> R<()> {
        match kw {
            "world" => m.world = Some(self.world()?),
            "world_id" => m.world_id = Some(self.integer("world_id")?),
            "robot" => m.robot = Some(self.robot()?),
            "start" => m.start = Some(self.number_tuple("the start state")?),
            "start_time" => m.start_time = Some(self.number("start_time")?),
            "start_readings" => m.start_readings = Some(self.number_tuple("start_readings")?),
            "alphabet" => m.alphabet = Some(self.alphabet()?),
            "alphabet_id" => m.alphabet_id = Some(self.integer("alphabet_id")?),
            "signals" => m.signals = Some(self.signals_section()?),
            "plan" => m.plan = Some(self.plan()?),
            "goal" => m.goal = Some(self.goal()?),
            "planner" => m.planner = Some(self.planner()?),
            "civ" => m.civ.push(self.civ_entry()?),
            "tau" => m.tau = self.number("tau")?,
            "dt" => m.dt = self.number("dt")?,
            "max_time" => m.max_time = self.number("max_time")?,
            "sample_interval" => m.sample_interval = Some(self.number("sample_interval")?),
            "bank" => m.bank = self.bank_section()?,
            _ => {
                self.pos = at;
                self.err(
                    "a section (world, world_id, robot, start, start_time, start_readings, \
                     alphabet, alphabet_id, signals, plan, goal, planner, civ, tau, dt, \
                     max_time, sample_interval, bank, machine)",
                )?
            }
        }
        Ok(())
    }

    /// A `bank` section: its mode, then the bank rule's thresholds, each
    /// optional, in any order.
    fn bank_section(&mut self) -> R<crate::doc::BankOptions> {
        let mode = if self.eat_kw("append") {
            BankMode::Append
        } else if self.eat_kw("off") {
            BankMode::Off
        } else {
            return self.err("a bank mode (`append` or `off`)");
        };
        let mut o = crate::doc::BankOptions::from(mode);
        for _ in 0..5 {
            let slot = if self.eat_kw("min_duration") {
                &mut o.min_duration
            } else if self.eat_kw("min_displacement") {
                &mut o.min_displacement
            } else if self.eat_kw("min_turn") {
                &mut o.min_turn
            } else if self.eat_kw("group_displacement") {
                &mut o.group_displacement
            } else if self.eat_kw("group_turn") {
                &mut o.group_turn
            } else {
                break;
            };
            *slot = Some(self.number("bank")?);
        }
        Ok(o)
    }

    /// A `signals` section: `name = expression` definitions.
    fn signals_section(&mut self) -> R<Signals> {
        let mut s = Vec::new();
        while self.definition_follows() {
            let n = self.name("a signal's name")?;
            self.expect("=")?;
            s.push((n, self.some_expr("the signal")?));
        }
        Ok(Signals(s))
    }

    /// A `civ` entry: `behavior on|off [at t]`.
    fn civ_entry(&mut self) -> R<CivDoc> {
        let behavior = self.name("the behavior whose CIV entry changes")?;
        let value = self.boolean("the CIV value")?;
        let at = if self.eat_kw("at") {
            Some(self.number("at")?)
        } else {
            None
        };
        Ok(CivDoc {
            at,
            behavior,
            value,
        })
    }

    /// One section of the machine opened last (`robot`, `start`, `alphabet`, ...).
    fn machine_section(&mut self, pm: &mut PendingMachine, kw: &str) -> R<()> {
        let m = &mut pm.doc;
        match kw {
            "robot" => pm.robot = Some(self.robot()?),
            "start" => pm.start = Some(self.number_tuple("the start state")?),
            "alphabet" => m.alphabet = Some(self.alphabet()?),
            "alphabet_id" => m.alphabet_id = Some(self.integer("alphabet_id")?),
            "signals" => m.signals = Some(self.signals_section()?),
            "plan" => m.plan = Some(self.plan()?),
            "goal" => m.goal = Some(self.goal()?),
            "planner" => m.planner = Some(self.planner()?),
            _ => m.civ.push(self.civ_entry()?),
        }
        Ok(())
    }

    /// A machine with its required `robot` and `start`.
    fn finish_machine(&self, pm: PendingMachine) -> R<crate::doc::MachineDoc> {
        let (Some(robot), Some(start)) = (pm.robot, pm.start) else {
            let (line, column) = self.at(pm.at);
            return Err(NotationError {
                line,
                column,
                expected: format!("`robot` and `start` sections for machine `{}`", pm.doc.name),
                found: "a machine without them".into(),
                path: Some("machines".into()),
            });
        };
        Ok(crate::doc::MachineDoc {
            robot,
            start,
            ..pm.doc
        })
    }

    fn bank_body(&mut self) -> R<BankBody> {
        self.expect_kw("atoms")?;
        let mut atoms = Vec::new();
        while self.definition_follows() {
            atoms.push(self.atom()?);
        }
        let (mut behavior, mut partial_plan) = (None, None);
        if self.eat_kw("behavior") {
            behavior = Some(self.behavior()?);
        } else if self.eat_kw("partial_plan") {
            partial_plan = Some(self.partial_plan()?);
        }
        let start_readings = if self.eat_kw("start_readings") {
            Some(self.number_tuple("start_readings")?)
        } else {
            None
        };
        Ok(BankBody {
            atoms,
            behavior,
            partial_plan,
            start_readings,
        })
    }

    fn finish<T>(&mut self, v: T) -> R<T> {
        if self.eof() {
            Ok(v)
        } else {
            self.err("end of input")
        }
    }

    pub(super) fn parse_mission(mut self) -> R<MissionDoc> {
        let m = self.mission()?;
        self.finish(m)
    }

    pub(super) fn parse_alphabet(mut self) -> R<AlphabetDoc> {
        self.expect_kw("alphabet")?;
        let a = self.alphabet()?;
        self.finish(a)
    }

    pub(super) fn parse_world(mut self) -> R<WorldDoc> {
        self.expect_kw("world")?;
        let w = self.world()?;
        self.finish(w)
    }

    pub(super) fn parse_bank_body(mut self) -> R<BankBody> {
        let b = self.bank_body()?;
        self.finish(b)
    }
}

/// One item of a word, before the behaviors it names are read.
enum WordItem {
    Scaled(ScaledAtomDoc),
    Bank(i64),
    /// A behavior's name and where it was written.
    Name(String, usize),
}

/// A machine being read: its sections so far.
struct PendingMachine {
    doc: crate::doc::MachineDoc,
    robot: Option<RobotDoc>,
    start: Option<Vec<f64>>,
    at: usize,
}

impl PendingMachine {
    fn new(name: String, description: Option<String>, at: usize) -> Self {
        PendingMachine {
            doc: crate::doc::MachineDoc {
                name,
                description,
                robot: RobotDoc {
                    model: ModelDoc::Named(String::new()),
                    radius: 0.0,
                    sensors: Vec::new(),
                },
                start: Vec::new(),
                alphabet: None,
                alphabet_id: None,
                signals: None,
                plan: None,
                goal: None,
                planner: None,
                civ: Vec::new(),
            },
            robot: None,
            start: None,
            at,
        }
    }
}
