//! The expression language of interrupts ξ, control laws U, signals and model
//! vector fields (docs/expressions.md).
//!
//! An expression string is parsed once against a [`Scope`] (identifier → slot
//! table), constant-folded, and compiled into a tree of specialised closures.
//! Evaluation reads a slot-indexed `&[f64]`: no string or hash-map lookups and
//! no heap allocation per evaluation, so a compiled [`Expr`] is cheap enough to
//! run inside every integration step of a simulated mission.
//!
//! Grammar, precedence lowest to highest:
//!
//! | level | operators | associativity |
//! | --- | --- | --- |
//! | 1 | `\|\|` | left |
//! | 2 | `&&` | left |
//! | 3 | `== != < <= > >=` | left |
//! | 4 | `+ -` | left |
//! | 5 | `* / %` | left |
//! | 6 | unary `-` `!` | prefix |
//! | 7 | `^` | right (`-x^2 = -(x^2)`, `2^3^2 = 2^9`, `2^-1 = 0.5`) |
//!
//! Literals: numbers (`3`, `2.5`, `.5`, `1e-9`, `1.5E+3`), `true` (1), `false`
//! (0), `pi`, `e`; a scope name shadows these constants. `%` is the floored
//! remainder `a - b*floor(a/b)`. Comparisons and logic give 1 or 0; a value is
//! true when it is non-zero and not NaN.
//!
//! Functions: `sin cos tan asin acos atan sqrt abs exp ln floor ceil sign wrap`
//! (1 argument), `atan2(y, x)`, `hypot(x, y)`, `min`/`max` (2 or more),
//! `clamp(v, lo, hi)`, `if(cond, a, b)`. `wrap` maps an angle to (-π, π].
//! `min`, `max` and `clamp` propagate NaN (unlike `f64::min`), so a lost
//! sensor reading is not silently replaced by a bound.
//!
//! Hostile input is rejected, never a panic or a stack overflow: sources are
//! capped at [`MAX_SOURCE_LEN`] characters and nesting at [`MAX_DEPTH`] levels.

use std::collections::HashMap;
use std::f64::consts::{E, PI};
use std::fmt;
use std::sync::Arc;

pub mod diff;

/// Longest accepted expression source and deepest nesting (bounds the
/// parser's and the evaluator's recursion).
pub use mdle_wire::limits::{MAX_EXPR_DEPTH as MAX_DEPTH, MAX_EXPR_LEN as MAX_SOURCE_LEN};

/// Chains of one left-associative operator longer than this are evaluated by
/// one looping closure instead of nested ones (bounds evaluation recursion).
const NESTED_CHAIN_MAX: usize = 8;

/// `min`/`max` with more arguments than this are evaluated by a loop.
const NESTED_MINMAX_MAX: usize = 4;

// ---------------------------------------------------------------------------
// Scope
// ---------------------------------------------------------------------------

/// Identifier table: names to slot indices in the evaluation slice.
///
/// Built once per robot/model (states, `t`, `time`, sensors, signals); every
/// [`Expr`] compiled against it reads `slots[scope.slot(name)]` for `name`.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Scope {
    names: Vec<String>,
    index: HashMap<String, usize>,
}

impl Scope {
    /// An empty scope: only the constants `pi`, `e`, `true`, `false` resolve.
    pub fn new() -> Scope {
        Scope::default()
    }

    /// Adds a name and returns its slot (the next index); an existing name
    /// returns its slot. A name that is not `[A-Za-z_][A-Za-z0-9_]*` can be
    /// added but never referenced by an expression.
    pub fn add(&mut self, name: &str) -> usize {
        if let Some(&slot) = self.index.get(name) {
            return slot;
        }
        let slot = self.names.len();
        self.names.push(name.to_string());
        self.index.insert(name.to_string(), slot);
        slot
    }

    /// The slot of `name`, if the scope defines it.
    pub fn slot(&self, name: &str) -> Option<usize> {
        self.index.get(name).copied()
    }

    /// Number of slots; the evaluation slice must be at least this long.
    pub fn len(&self) -> usize {
        self.names.len()
    }

    /// True when no name is defined.
    pub fn is_empty(&self) -> bool {
        self.names.is_empty()
    }

    /// The names, indexed by slot.
    pub fn names(&self) -> &[String] {
        &self.names
    }
}

impl<S: AsRef<str>> FromIterator<S> for Scope {
    /// A scope whose slots follow the iteration order (duplicates keep their first slot).
    fn from_iter<I: IntoIterator<Item = S>>(iter: I) -> Scope {
        let mut scope = Scope::new();
        for name in iter {
            scope.add(name.as_ref());
        }
        scope
    }
}

// ---------------------------------------------------------------------------
// Errors
// ---------------------------------------------------------------------------

/// Why an expression was rejected: a message, the 0-based character position
/// it refers to, and the expression text (cut short only for over-long input).
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
#[error("{message} at position {position} in `{source_text}`")]
pub struct ExprError {
    /// What is wrong, e.g. ``unknown identifier `foo` ``.
    pub message: String,
    /// 0-based character (not byte) position in the source.
    pub position: usize,
    /// The expression as given (its first 40 characters and `…` when longer
    /// than [`MAX_SOURCE_LEN`]).
    pub source_text: String,
}

type PResult<T> = Result<T, (String, usize)>;

// ---------------------------------------------------------------------------
// Compiled expression
// ---------------------------------------------------------------------------

type Fun = Box<dyn Fn(&[f64]) -> f64 + Send + Sync>;
type SharedFun = Arc<dyn Fn(&[f64]) -> f64 + Send + Sync>;

struct Info {
    source: String,
    normalized: String,
    reads: Vec<usize>,
    constant: Option<f64>,
}

/// A compiled expression: parsed once, constant-folded, evaluated many times
/// against a slot slice laid out by the [`Scope`] it was compiled with.
/// Cloning is cheap (shared, immutable).
#[derive(Clone)]
pub struct Expr {
    f: SharedFun,
    info: Arc<Info>,
}

impl fmt::Debug for Expr {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("Expr")
            .field("source", &self.info.source)
            .field("reads", &self.info.reads)
            .finish_non_exhaustive()
    }
}

impl Expr {
    /// Parses `src` against `scope`, folds constants and compiles it.
    ///
    /// Errors (unknown identifier or function, wrong arity, syntax, too long,
    /// too deep) name the expression and the 0-based character position.
    pub fn compile(src: &str, scope: &Scope) -> Result<Expr, ExprError> {
        let (node, _) = parse(src, Names::Scope(scope))?;
        let mut normalized = String::with_capacity(src.len() + 8);
        print(&node, scope.names(), &mut normalized);
        let folded = fold(node);
        let mut reads = Vec::new();
        collect_reads(&folded, &mut reads);
        reads.sort_unstable();
        reads.dedup();
        let constant = match folded {
            Node::Num(v) => Some(v),
            _ => None,
        };
        let f: SharedFun = Arc::from(into_fun(operand(&folded)));
        Ok(Expr {
            f,
            info: Arc::new(Info {
                source: src.to_string(),
                normalized,
                reads,
                constant,
            }),
        })
    }

    /// An expression that always evaluates to `v` (e.g. a default interrupt
    /// `1`). Its [`source`](Expr::source) is the number's text, which compiles
    /// back to the same value (`1e999` for ∞, `(0/0)` for NaN).
    pub fn constant(v: f64) -> Expr {
        let source = fmt_num(v);
        let normalized = if v.is_nan() {
            "(0 / 0)".to_string()
        } else if v.is_sign_negative() {
            format!("(-{})", fmt_num(-v))
        } else {
            source.clone()
        };
        Expr {
            f: Arc::new(move |_: &[f64]| v),
            info: Arc::new(Info {
                source,
                normalized,
                reads: Vec::new(),
                constant: Some(v),
            }),
        }
    }

    /// Evaluates against `slots` (laid out by the compile-time scope);
    /// booleans come out as 1/0. Never allocates. A slot beyond the end of
    /// `slots` reads as NaN (and trips a debug assertion).
    #[inline]
    pub fn eval(&self, slots: &[f64]) -> f64 {
        debug_assert!(
            self.info.reads.last().is_none_or(|&s| s < slots.len()),
            "slot slice of length {} too short for `{}`",
            slots.len(),
            self.info.source
        );
        (self.f)(slots)
    }

    /// Evaluates as a condition: true when the value is non-zero and not NaN.
    #[inline]
    pub fn holds(&self, slots: &[f64]) -> bool {
        truthy(self.eval(slots))
    }

    /// The source text as given.
    pub fn source(&self) -> &str {
        &self.info.source
    }

    /// Sorted, unique slots the expression reads (after constant folding, so
    /// `if(1, x, y)` reads only `x`).
    pub fn reads(&self) -> &[usize] {
        &self.info.reads
    }

    /// True when the expression reads `slot` (e.g. to know a law depends on `t`).
    pub fn reads_slot(&self, slot: usize) -> bool {
        self.info.reads.binary_search(&slot).is_ok()
    }

    /// The value when the expression reads no slot after folding.
    pub fn as_constant(&self) -> Option<f64> {
        self.info.constant
    }

    /// Canonical, fully parenthesised text: identical for expressions that
    /// differ only in whitespace, redundant parentheses or number spelling
    /// (`range>10` and `( range > 10.0 )` both give `(range > 10)`). Built
    /// from names, not slots, so it compares across scopes; it compiles back
    /// to an equivalent expression.
    pub fn normalized(&self) -> String {
        self.info.normalized.clone()
    }
}

/// Syntax-only parse with no scope (every identifier accepted): the
/// identifiers used, in order of first use. Used to validate stored alphabets
/// before the robot's sensors are known.
///
/// Function names and the constants `pi`, `e`, `true`, `false` are not
/// listed. Unknown functions and wrong arities are still errors, so
/// compiling against a scope defining every listed name succeeds.
pub fn identifiers(src: &str) -> Result<Vec<String>, ExprError> {
    match parse(src, Names::Collect(Vec::new()))? {
        (_, Names::Collect(names)) => Ok(names),
        (_, Names::Scope(_)) => Ok(Vec::new()),
    }
}

// ---------------------------------------------------------------------------
// Semantics shared by folding and evaluation
// ---------------------------------------------------------------------------

#[inline(always)]
fn truthy(v: f64) -> bool {
    // False for 0, -0 and NaN.
    v.abs() > 0.0
}

#[inline(always)]
fn b2f(b: bool) -> f64 {
    if b {
        1.0
    } else {
        0.0
    }
}

#[inline(always)]
fn rd(s: &[f64], i: usize) -> f64 {
    match s.get(i) {
        Some(v) => *v,
        None => f64::NAN,
    }
}

#[inline(always)]
fn rem_floor(a: f64, b: f64) -> f64 {
    a - b * (a / b).floor()
}

#[inline(always)]
fn nmin(a: f64, b: f64) -> f64 {
    if a < b || a.is_nan() {
        a
    } else {
        b
    }
}

#[inline(always)]
fn nmax(a: f64, b: f64) -> f64 {
    if a > b || a.is_nan() {
        a
    } else {
        b
    }
}

#[inline(always)]
fn clamp3(v: f64, lo: f64, hi: f64) -> f64 {
    nmin(nmax(v, lo), hi)
}

fn sign(x: f64) -> f64 {
    if x > 0.0 {
        1.0
    } else if x < 0.0 {
        -1.0
    } else {
        x // 0, -0 or NaN
    }
}

use crate::angle::wrap as wrap_angle;

// ---------------------------------------------------------------------------
// Syntax tree
// ---------------------------------------------------------------------------

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum BinOp {
    Or,
    And,
    Eq,
    Ne,
    Lt,
    Le,
    Gt,
    Ge,
    Add,
    Sub,
    Mul,
    Div,
    Rem,
    Pow,
}

impl BinOp {
    /// Precedence level for the left-associative levels 0..=4; `^` is 5.
    fn level(self) -> u8 {
        match self {
            BinOp::Or => 0,
            BinOp::And => 1,
            BinOp::Eq | BinOp::Ne | BinOp::Lt | BinOp::Le | BinOp::Gt | BinOp::Ge => 2,
            BinOp::Add | BinOp::Sub => 3,
            BinOp::Mul | BinOp::Div | BinOp::Rem => 4,
            BinOp::Pow => 5,
        }
    }

    fn symbol(self) -> &'static str {
        match self {
            BinOp::Or => "||",
            BinOp::And => "&&",
            BinOp::Eq => "==",
            BinOp::Ne => "!=",
            BinOp::Lt => "<",
            BinOp::Le => "<=",
            BinOp::Gt => ">",
            BinOp::Ge => ">=",
            BinOp::Add => "+",
            BinOp::Sub => "-",
            BinOp::Mul => "*",
            BinOp::Div => "/",
            BinOp::Rem => "%",
            BinOp::Pow => "^",
        }
    }

    #[inline]
    fn apply(self, a: f64, b: f64) -> f64 {
        match self {
            BinOp::Or => b2f(truthy(a) || truthy(b)),
            BinOp::And => b2f(truthy(a) && truthy(b)),
            BinOp::Eq => b2f(a == b),
            BinOp::Ne => b2f(a != b),
            BinOp::Lt => b2f(a < b),
            BinOp::Le => b2f(a <= b),
            BinOp::Gt => b2f(a > b),
            BinOp::Ge => b2f(a >= b),
            BinOp::Add => a + b,
            BinOp::Sub => a - b,
            BinOp::Mul => a * b,
            BinOp::Div => a / b,
            BinOp::Rem => rem_floor(a, b),
            BinOp::Pow => pow(a, b),
        }
    }
}

#[inline(always)]
fn pow(a: f64, b: f64) -> f64 {
    a.powf(b)
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Func {
    Sin,
    Cos,
    Tan,
    Asin,
    Acos,
    Atan,
    Sqrt,
    Abs,
    Exp,
    Ln,
    Floor,
    Ceil,
    Sign,
    Wrap,
    Atan2,
    Hypot,
    Min,
    Max,
    Clamp,
    If,
}

const FUNCS: &[(&str, Func)] = &[
    ("sin", Func::Sin),
    ("cos", Func::Cos),
    ("tan", Func::Tan),
    ("asin", Func::Asin),
    ("acos", Func::Acos),
    ("atan", Func::Atan),
    ("sqrt", Func::Sqrt),
    ("abs", Func::Abs),
    ("exp", Func::Exp),
    ("ln", Func::Ln),
    ("floor", Func::Floor),
    ("ceil", Func::Ceil),
    ("sign", Func::Sign),
    ("wrap", Func::Wrap),
    ("atan2", Func::Atan2),
    ("hypot", Func::Hypot),
    ("min", Func::Min),
    ("max", Func::Max),
    ("clamp", Func::Clamp),
    ("if", Func::If),
];

impl Func {
    fn lookup(name: &str) -> Option<Func> {
        FUNCS.iter().find(|(n, _)| *n == name).map(|&(_, f)| f)
    }

    fn name(self) -> &'static str {
        FUNCS
            .iter()
            .find(|(_, f)| *f == self)
            .map_or("?", |(n, _)| n)
    }

    /// (minimum, maximum) argument counts; `None` = unbounded.
    fn arity(self) -> (usize, Option<usize>) {
        match self {
            Func::Atan2 | Func::Hypot => (2, Some(2)),
            Func::Min | Func::Max => (2, None),
            Func::Clamp | Func::If => (3, Some(3)),
            _ => (1, Some(1)),
        }
    }

    /// Evaluates on already-computed arguments (constant folding).
    fn call(self, a: &[f64]) -> f64 {
        let x = |i: usize| a.get(i).copied().unwrap_or(f64::NAN);
        match self {
            Func::Sin => x(0).sin(),
            Func::Cos => x(0).cos(),
            Func::Tan => x(0).tan(),
            Func::Asin => x(0).asin(),
            Func::Acos => x(0).acos(),
            Func::Atan => x(0).atan(),
            Func::Sqrt => x(0).sqrt(),
            Func::Abs => x(0).abs(),
            Func::Exp => x(0).exp(),
            Func::Ln => x(0).ln(),
            Func::Floor => x(0).floor(),
            Func::Ceil => x(0).ceil(),
            Func::Sign => sign(x(0)),
            Func::Wrap => wrap_angle(x(0)),
            Func::Atan2 => x(0).atan2(x(1)),
            Func::Hypot => x(0).hypot(x(1)),
            Func::Min => a.iter().copied().reduce(nmin).unwrap_or(f64::NAN),
            Func::Max => a.iter().copied().reduce(nmax).unwrap_or(f64::NAN),
            Func::Clamp => clamp3(x(0), x(1), x(2)),
            Func::If => {
                if truthy(x(0)) {
                    x(1)
                } else {
                    x(2)
                }
            }
        }
    }
}

#[derive(Debug)]
enum Node {
    Num(f64),
    /// `pi`, `e`, `true`, `false` (kept by name for the normalized text).
    Named(&'static str, f64),
    Var(usize),
    Neg(Box<Node>),
    Not(Box<Node>),
    /// `first op1 r1 op2 r2 …`, evaluated left to right; all ops of one level
    /// (or a single `^`). Flat so long chains do not make deep trees.
    Chain(Box<Node>, Vec<(BinOp, Node)>),
    Call(Func, Vec<Node>),
}

fn named_constant(name: &str) -> Option<Node> {
    match name {
        "pi" => Some(Node::Named("pi", PI)),
        "e" => Some(Node::Named("e", E)),
        "true" => Some(Node::Named("true", 1.0)),
        "false" => Some(Node::Named("false", 0.0)),
        _ => None,
    }
}

// ---------------------------------------------------------------------------
// Lexer
// ---------------------------------------------------------------------------

#[derive(Clone, Debug, PartialEq)]
enum Tok {
    Num(f64),
    Ident(String),
    Op(BinOp),
    Bang,
    LParen,
    RParen,
    Comma,
    End,
}

fn describe(t: &Tok) -> String {
    match t {
        Tok::Num(_) => "number".to_string(),
        Tok::Ident(n) => format!("identifier `{n}`"),
        Tok::Op(op) => format!("`{}`", op.symbol()),
        Tok::Bang => "`!`".to_string(),
        Tok::LParen => "`(`".to_string(),
        Tok::RParen => "`)`".to_string(),
        Tok::Comma => "`,`".to_string(),
        Tok::End => "end of expression".to_string(),
    }
}

fn lex(c: &[char]) -> PResult<Vec<(Tok, usize)>> {
    let n = c.len();
    let digit = |i: usize| i < n && c[i].is_ascii_digit();
    let mut out = Vec::new();
    let mut i = 0;
    while i < n {
        let ch = c[i];
        let start = i;
        if ch.is_whitespace() {
            i += 1;
            continue;
        }
        if ch.is_ascii_digit() || (ch == '.' && digit(i + 1)) {
            while digit(i) {
                i += 1;
            }
            if i < n && c[i] == '.' {
                i += 1;
                while digit(i) {
                    i += 1;
                }
            }
            if i < n && (c[i] == 'e' || c[i] == 'E') {
                let mut j = i + 1;
                if j < n && (c[j] == '+' || c[j] == '-') {
                    j += 1;
                }
                if digit(j) {
                    i = j;
                    while digit(i) {
                        i += 1;
                    }
                }
            }
            let text: String = c[start..i].iter().collect();
            match text.parse::<f64>() {
                Ok(v) => out.push((Tok::Num(v), start)),
                Err(_) => return Err((format!("invalid number `{text}`"), start)),
            }
            continue;
        }
        if ch.is_ascii_alphabetic() || ch == '_' {
            while i < n && (c[i].is_ascii_alphanumeric() || c[i] == '_') {
                i += 1;
            }
            // Another machine's name (§6.3): `a.x`, `lead.sonar_3`, `a.done`.
            if i + 1 < n && c[i] == '.' && (c[i + 1].is_ascii_alphabetic() || c[i + 1] == '_') {
                i += 1;
                while i < n && (c[i].is_ascii_alphanumeric() || c[i] == '_') {
                    i += 1;
                }
            }
            out.push((Tok::Ident(c[start..i].iter().collect()), start));
            continue;
        }
        let next = c.get(i + 1).copied();
        let (tok, len) = match (ch, next) {
            ('<', Some('=')) => (Tok::Op(BinOp::Le), 2),
            ('>', Some('=')) => (Tok::Op(BinOp::Ge), 2),
            ('=', Some('=')) => (Tok::Op(BinOp::Eq), 2),
            ('!', Some('=')) => (Tok::Op(BinOp::Ne), 2),
            ('&', Some('&')) => (Tok::Op(BinOp::And), 2),
            ('|', Some('|')) => (Tok::Op(BinOp::Or), 2),
            ('<', _) => (Tok::Op(BinOp::Lt), 1),
            ('>', _) => (Tok::Op(BinOp::Gt), 1),
            ('+', _) => (Tok::Op(BinOp::Add), 1),
            ('-', _) => (Tok::Op(BinOp::Sub), 1),
            ('*', _) => (Tok::Op(BinOp::Mul), 1),
            ('/', _) => (Tok::Op(BinOp::Div), 1),
            ('%', _) => (Tok::Op(BinOp::Rem), 1),
            ('^', _) => (Tok::Op(BinOp::Pow), 1),
            ('!', _) => (Tok::Bang, 1),
            ('(', _) => (Tok::LParen, 1),
            (')', _) => (Tok::RParen, 1),
            (',', _) => (Tok::Comma, 1),
            ('=', _) => return Err(("unexpected `=` (equality is `==`)".to_string(), i)),
            ('&', _) => return Err(("unexpected `&` (logical and is `&&`)".to_string(), i)),
            ('|', _) => return Err(("unexpected `|` (logical or is `||`)".to_string(), i)),
            _ => return Err((format!("unexpected character {ch:?}"), i)),
        };
        out.push((tok, start));
        i += len;
    }
    out.push((Tok::End, n));
    Ok(out)
}

// ---------------------------------------------------------------------------
// Parser
// ---------------------------------------------------------------------------

enum Names<'a> {
    /// Resolve against a scope; unknown names are errors.
    Scope(&'a Scope),
    /// Accept every name, collecting them in order of first use.
    Collect(Vec<String>),
}

struct Parser<'a> {
    toks: Vec<(Tok, usize)>,
    at: usize,
    depth: usize,
    names: Names<'a>,
}

fn parse<'a>(src: &str, names: Names<'a>) -> Result<(Node, Names<'a>), ExprError> {
    if src.chars().nth(MAX_SOURCE_LEN).is_some() {
        let head: String = src.chars().take(40).collect();
        return Err(ExprError {
            message: format!("expression longer than {MAX_SOURCE_LEN} characters"),
            position: MAX_SOURCE_LEN,
            source_text: format!("{head}…"),
        });
    }
    let fail = |(message, position): (String, usize)| ExprError {
        message,
        position,
        source_text: src.to_string(),
    };
    let chars: Vec<char> = src.chars().collect();
    let toks = lex(&chars).map_err(fail)?;
    let mut p = Parser {
        toks,
        at: 0,
        depth: 0,
        names,
    };
    let node = p.top().map_err(fail)?;
    Ok((node, p.names))
}

impl Parser<'_> {
    fn peek(&self) -> &Tok {
        &self.toks[self.at].0
    }

    fn pos(&self) -> usize {
        self.toks[self.at].1
    }

    fn bump(&mut self) {
        if self.at + 1 < self.toks.len() {
            self.at += 1;
        }
    }

    fn enter(&mut self, pos: usize) -> PResult<()> {
        self.depth += 1;
        if self.depth > MAX_DEPTH {
            Err((format!("nesting deeper than {MAX_DEPTH} levels"), pos))
        } else {
            Ok(())
        }
    }

    fn leave(&mut self) {
        self.depth -= 1;
    }

    fn top(&mut self) -> PResult<Node> {
        if *self.peek() == Tok::End {
            return Err(("empty expression".to_string(), self.pos()));
        }
        let node = self.level(0)?;
        match self.peek() {
            Tok::End => Ok(node),
            Tok::RParen => Err(("unmatched `)`".to_string(), self.pos())),
            t => Err((
                format!("unexpected {}, expected an operator", describe(t)),
                self.pos(),
            )),
        }
    }

    /// Left-associative binary levels 0 (`||`) to 4 (`* / %`); 5 is unary.
    fn level(&mut self, lvl: u8) -> PResult<Node> {
        if lvl >= 5 {
            return self.unary();
        }
        let first = self.level(lvl + 1)?;
        let mut rest = Vec::new();
        loop {
            let op = match self.peek() {
                Tok::Op(op) if op.level() == lvl => *op,
                _ => break,
            };
            self.bump();
            let rhs = self.level(lvl + 1)?;
            rest.push((op, rhs));
        }
        Ok(if rest.is_empty() {
            first
        } else {
            Node::Chain(Box::new(first), rest)
        })
    }

    fn unary(&mut self) -> PResult<Node> {
        let pos = self.pos();
        let neg = match self.peek() {
            Tok::Op(BinOp::Sub) => true,
            Tok::Bang => false,
            _ => return self.power(),
        };
        self.bump();
        self.enter(pos)?;
        let a = Box::new(self.unary()?);
        self.leave();
        Ok(if neg { Node::Neg(a) } else { Node::Not(a) })
    }

    fn power(&mut self) -> PResult<Node> {
        let base = self.primary()?;
        if *self.peek() != Tok::Op(BinOp::Pow) {
            return Ok(base);
        }
        let pos = self.pos();
        self.bump();
        self.enter(pos)?;
        let exponent = self.unary()?; // right-assoc; allows `2^-x`
        self.leave();
        Ok(Node::Chain(Box::new(base), vec![(BinOp::Pow, exponent)]))
    }

    fn primary(&mut self) -> PResult<Node> {
        let pos = self.pos();
        match self.peek() {
            Tok::Num(v) => {
                let v = *v;
                self.bump();
                Ok(Node::Num(v))
            }
            Tok::Ident(name) => {
                let name = name.clone();
                self.bump();
                if *self.peek() == Tok::LParen {
                    self.call(&name, pos)
                } else {
                    self.resolve(&name)
                        .ok_or_else(|| (format!("unknown identifier `{name}`"), pos))
                }
            }
            Tok::LParen => {
                self.bump();
                self.enter(pos)?;
                let e = self.level(0)?;
                match self.peek() {
                    Tok::RParen => self.bump(),
                    Tok::End => {
                        return Err((
                            format!("expected `)` to close `(` at position {pos}"),
                            self.pos(),
                        ))
                    }
                    t => {
                        return Err((
                            format!("expected `)` but found {}", describe(t)),
                            self.pos(),
                        ))
                    }
                }
                self.leave();
                Ok(e)
            }
            Tok::End => Err(("unexpected end of expression".to_string(), pos)),
            t => Err((format!("unexpected {}", describe(t)), pos)),
        }
    }

    fn call(&mut self, name: &str, pos: usize) -> PResult<Node> {
        let func = Func::lookup(name).ok_or_else(|| (format!("unknown function `{name}`"), pos))?;
        let open = self.pos();
        self.bump(); // `(`
        self.enter(open)?;
        let mut args = Vec::new();
        if *self.peek() == Tok::RParen {
            self.bump();
        } else {
            loop {
                args.push(self.level(0)?);
                match self.peek() {
                    Tok::Comma => self.bump(),
                    Tok::RParen => {
                        self.bump();
                        break;
                    }
                    Tok::End => {
                        return Err((
                            format!("expected `)` to close `{name}(` at position {open}"),
                            self.pos(),
                        ))
                    }
                    t => {
                        return Err((
                            format!("expected `,` or `)` but found {}", describe(t)),
                            self.pos(),
                        ))
                    }
                }
            }
        }
        self.leave();
        let n = args.len();
        let plural = |k: usize| if k == 1 { "argument" } else { "arguments" };
        match func.arity() {
            (min, Some(max)) if n < min || n > max => Err((
                format!("`{name}` takes {min} {}, got {n}", plural(min)),
                pos,
            )),
            (min, None) if n < min => Err((
                format!("`{name}` takes at least {min} {}, got {n}", plural(min)),
                pos,
            )),
            _ => Ok(Node::Call(func, args)),
        }
    }

    fn resolve(&mut self, name: &str) -> Option<Node> {
        match &mut self.names {
            Names::Scope(scope) => match scope.slot(name) {
                Some(slot) => Some(Node::Var(slot)),
                None => named_constant(name),
            },
            Names::Collect(seen) => {
                if let Some(c) = named_constant(name) {
                    return Some(c);
                }
                let idx = match seen.iter().position(|s| s == name) {
                    Some(i) => i,
                    None => {
                        seen.push(name.to_string());
                        seen.len() - 1
                    }
                };
                Some(Node::Var(idx))
            }
        }
    }
}

// ---------------------------------------------------------------------------
// Normalized text
// ---------------------------------------------------------------------------

/// Shortest text that parses back to exactly `v`.
fn fmt_num(v: f64) -> String {
    if v.is_nan() {
        "(0/0)".to_string()
    } else if v.is_infinite() {
        if v > 0.0 { "1e999" } else { "-1e999" }.to_string()
    } else {
        let a = v.abs();
        if a == 0.0 || (1e-4..1e16).contains(&a) {
            format!("{v}")
        } else {
            format!("{v:?}")
        }
    }
}

fn print(node: &Node, names: &[String], out: &mut String) {
    match node {
        Node::Num(v) => out.push_str(&fmt_num(*v)),
        Node::Named(name, _) => out.push_str(name),
        Node::Var(i) => out.push_str(names.get(*i).map_or("?", String::as_str)),
        Node::Neg(a) | Node::Not(a) => {
            out.push_str(if matches!(node, Node::Neg(_)) {
                "(-"
            } else {
                "(!"
            });
            print(a, names, out);
            out.push(')');
        }
        Node::Chain(first, rest) => {
            for _ in rest {
                out.push('(');
            }
            print(first, names, out);
            for (op, r) in rest {
                out.push(' ');
                out.push_str(op.symbol());
                out.push(' ');
                print(r, names, out);
                out.push(')');
            }
        }
        Node::Call(f, args) => {
            out.push_str(f.name());
            out.push('(');
            for (k, a) in args.iter().enumerate() {
                if k > 0 {
                    out.push_str(", ");
                }
                print(a, names, out);
            }
            out.push(')');
        }
    }
}

// ---------------------------------------------------------------------------
// Constant folding
// ---------------------------------------------------------------------------

/// Folds every subtree that reads no slot; keeps evaluation order (no
/// reassociation), so folded and unfolded results are bit-identical.
fn fold(node: Node) -> Node {
    match node {
        Node::Num(_) | Node::Var(_) => node,
        Node::Named(_, v) => Node::Num(v),
        Node::Neg(a) => match fold(*a) {
            Node::Num(v) => Node::Num(-v),
            a => Node::Neg(Box::new(a)),
        },
        Node::Not(a) => match fold(*a) {
            Node::Num(v) => Node::Num(b2f(!truthy(v))),
            a => Node::Not(Box::new(a)),
        },
        Node::Chain(first, rest) => {
            let mut acc = fold(*first);
            let mut out: Vec<(BinOp, Node)> = Vec::new();
            for (op, r) in rest {
                if out.is_empty() {
                    if let Node::Num(a) = acc {
                        // A chain holds one level, so `0 && …` / `1 || …` decide it all.
                        if op == BinOp::And && !truthy(a) {
                            return Node::Num(0.0);
                        }
                        if op == BinOp::Or && truthy(a) {
                            return Node::Num(1.0);
                        }
                    }
                }
                let r = fold(r);
                match (&acc, &r) {
                    (Node::Num(a), Node::Num(b)) if out.is_empty() => {
                        acc = Node::Num(op.apply(*a, *b));
                    }
                    _ => out.push((op, r)),
                }
            }
            if out.is_empty() {
                acc
            } else {
                Node::Chain(Box::new(acc), out)
            }
        }
        Node::Call(Func::If, args) => {
            let mut it = args.into_iter();
            let (Some(c), Some(a), Some(b)) = (it.next(), it.next(), it.next()) else {
                return Node::Num(f64::NAN); // unreachable: arity checked by the parser
            };
            match fold(c) {
                Node::Num(c) => fold(if truthy(c) { a } else { b }),
                c => Node::Call(Func::If, vec![c, fold(a), fold(b)]),
            }
        }
        Node::Call(f, args) => {
            let args: Vec<Node> = args.into_iter().map(fold).collect();
            let values: Option<Vec<f64>> = args
                .iter()
                .map(|a| match a {
                    Node::Num(v) => Some(*v),
                    _ => None,
                })
                .collect();
            match values {
                Some(v) => Node::Num(f.call(&v)),
                None => Node::Call(f, args),
            }
        }
    }
}

fn collect_reads(node: &Node, out: &mut Vec<usize>) {
    match node {
        Node::Num(_) | Node::Named(..) => {}
        Node::Var(i) => out.push(*i),
        Node::Neg(a) | Node::Not(a) => collect_reads(a, out),
        Node::Chain(first, rest) => {
            collect_reads(first, out);
            for (_, r) in rest {
                collect_reads(r, out);
            }
        }
        Node::Call(_, args) => {
            for a in args {
                collect_reads(a, out);
            }
        }
    }
}

// ---------------------------------------------------------------------------
// Closure compilation
// ---------------------------------------------------------------------------

/// A compiled operand: constants and slot reads are inlined into the parent
/// closure instead of costing a call.
enum Operand {
    C(f64),
    S(usize),
    N(Fun),
}

fn into_fun(op: Operand) -> Fun {
    match op {
        Operand::C(v) => Box::new(move |_: &[f64]| v),
        Operand::S(i) => Box::new(move |s: &[f64]| rd(s, i)),
        Operand::N(f) => f,
    }
}

fn un<G>(g: G, a: Operand) -> Operand
where
    G: Fn(f64) -> f64 + Copy + Send + Sync + 'static,
{
    match a {
        Operand::C(v) => Operand::C(g(v)),
        Operand::S(i) => Operand::N(Box::new(move |s: &[f64]| g(rd(s, i)))),
        Operand::N(f) => Operand::N(Box::new(move |s: &[f64]| g(f(s)))),
    }
}

fn bin<G>(g: G, l: Operand, r: Operand) -> Operand
where
    G: Fn(f64, f64) -> f64 + Copy + Send + Sync + 'static,
{
    use Operand::{C, N, S};
    Operand::N(match (l, r) {
        (C(a), C(b)) => return C(g(a, b)),
        (S(i), C(b)) => Box::new(move |s: &[f64]| g(rd(s, i), b)),
        (C(a), S(j)) => Box::new(move |s: &[f64]| g(a, rd(s, j))),
        (S(i), S(j)) => Box::new(move |s: &[f64]| g(rd(s, i), rd(s, j))),
        (N(f), C(b)) => Box::new(move |s: &[f64]| g(f(s), b)),
        (C(a), N(h)) => Box::new(move |s: &[f64]| g(a, h(s))),
        (N(f), S(j)) => Box::new(move |s: &[f64]| g(f(s), rd(s, j))),
        (S(i), N(h)) => Box::new(move |s: &[f64]| g(rd(s, i), h(s))),
        (N(f), N(h)) => Box::new(move |s: &[f64]| g(f(s), h(s))),
    })
}

fn bin_op(op: BinOp, l: Operand, r: Operand) -> Operand {
    match op {
        BinOp::Add => bin(|a, b| a + b, l, r),
        BinOp::Sub => bin(|a, b| a - b, l, r),
        BinOp::Mul => bin(|a, b| a * b, l, r),
        BinOp::Div => bin(|a, b| a / b, l, r),
        BinOp::Rem => bin(rem_floor, l, r),
        BinOp::Pow => match r {
            // x*x is the correctly rounded x², and much cheaper than powf.
            Operand::C(2.0) => un(|a| a * a, l),
            r => bin(pow, l, r),
        },
        BinOp::Lt => bin(|a, b| b2f(a < b), l, r),
        BinOp::Le => bin(|a, b| b2f(a <= b), l, r),
        BinOp::Gt => bin(|a, b| b2f(a > b), l, r),
        BinOp::Ge => bin(|a, b| b2f(a >= b), l, r),
        BinOp::Eq => bin(|a, b| b2f(a == b), l, r),
        BinOp::Ne => bin(|a, b| b2f(a != b), l, r),
        BinOp::And => match r {
            Operand::N(h) => {
                let f = into_fun(l);
                Operand::N(Box::new(move |s: &[f64]| b2f(truthy(f(s)) && truthy(h(s)))))
            }
            r => bin(|a, b| b2f(truthy(a) && truthy(b)), l, r),
        },
        BinOp::Or => match r {
            Operand::N(h) => {
                let f = into_fun(l);
                Operand::N(Box::new(move |s: &[f64]| b2f(truthy(f(s)) || truthy(h(s)))))
            }
            r => bin(|a, b| b2f(truthy(a) || truthy(b)), l, r),
        },
    }
}

fn operand(node: &Node) -> Operand {
    match node {
        Node::Num(v) | Node::Named(_, v) => Operand::C(*v),
        Node::Var(i) => Operand::S(*i),
        Node::Neg(a) => un(|x| -x, operand(a)),
        Node::Not(a) => un(|x| b2f(!truthy(x)), operand(a)),
        Node::Chain(first, rest) if rest.len() <= NESTED_CHAIN_MAX => {
            let mut acc = operand(first);
            for (op, r) in rest {
                acc = bin_op(*op, acc, operand(r));
            }
            acc
        }
        Node::Chain(first, rest) => {
            let first = into_fun(operand(first));
            let rest: Vec<(BinOp, Fun)> = rest
                .iter()
                .map(|(op, r)| (*op, into_fun(operand(r))))
                .collect();
            Operand::N(Box::new(move |s: &[f64]| {
                let mut acc = first(s);
                for (op, f) in &rest {
                    acc = op.apply(acc, f(s));
                }
                acc
            }))
        }
        Node::Call(f, args) => call(*f, args),
    }
}

fn call(f: Func, args: &[Node]) -> Operand {
    let arg = |i: usize| args.get(i).map_or(Operand::C(f64::NAN), operand);
    match f {
        Func::Sin => un(f64::sin, arg(0)),
        Func::Cos => un(f64::cos, arg(0)),
        Func::Tan => un(f64::tan, arg(0)),
        Func::Asin => un(f64::asin, arg(0)),
        Func::Acos => un(f64::acos, arg(0)),
        Func::Atan => un(f64::atan, arg(0)),
        Func::Sqrt => un(f64::sqrt, arg(0)),
        Func::Abs => un(f64::abs, arg(0)),
        Func::Exp => un(f64::exp, arg(0)),
        Func::Ln => un(f64::ln, arg(0)),
        Func::Floor => un(f64::floor, arg(0)),
        Func::Ceil => un(f64::ceil, arg(0)),
        Func::Sign => un(sign, arg(0)),
        Func::Wrap => un(wrap_angle, arg(0)),
        Func::Atan2 => bin(f64::atan2, arg(0), arg(1)),
        Func::Hypot => bin(f64::hypot, arg(0), arg(1)),
        Func::Min | Func::Max if args.len() <= NESTED_MINMAX_MAX => {
            let mut acc = arg(0);
            for k in 1..args.len() {
                acc = if f == Func::Min {
                    bin(nmin, acc, arg(k))
                } else {
                    bin(nmax, acc, arg(k))
                };
            }
            acc
        }
        Func::Min | Func::Max => {
            let funs: Vec<Fun> = args.iter().map(|a| into_fun(operand(a))).collect();
            let pick: fn(f64, f64) -> f64 = if f == Func::Min { nmin } else { nmax };
            Operand::N(Box::new(move |s: &[f64]| {
                let mut acc = funs[0](s);
                for g in &funs[1..] {
                    acc = pick(acc, g(s));
                }
                acc
            }))
        }
        Func::Clamp => match (arg(1), arg(2)) {
            (Operand::C(lo), Operand::C(hi)) => un(move |x| clamp3(x, lo, hi), arg(0)),
            (lo, hi) => {
                let (v, lo, hi) = (into_fun(arg(0)), into_fun(lo), into_fun(hi));
                Operand::N(Box::new(move |s: &[f64]| clamp3(v(s), lo(s), hi(s))))
            }
        },
        Func::If => {
            let (c, a, b) = (into_fun(arg(0)), into_fun(arg(1)), into_fun(arg(2)));
            Operand::N(Box::new(
                move |s: &[f64]| {
                    if truthy(c(s)) {
                        a(s)
                    } else {
                        b(s)
                    }
                },
            ))
        }
    }
}

// ---------------------------------------------------------------------------
// Tests
// ---------------------------------------------------------------------------

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;
    use std::f64::consts::TAU;

    fn scope() -> Scope {
        ["x", "y", "z", "range", "object_x", "dist", "nan"]
            .into_iter()
            .collect()
    }

    fn slots() -> Vec<f64> {
        vec![2.0, -3.0, 0.5, 12.0, 5.0, 4.0, f64::NAN]
    }

    fn ev(src: &str) -> f64 {
        Expr::compile(src, &scope())
            .unwrap_or_else(|e| panic!("{e}"))
            .eval(&slots())
    }

    fn close(a: f64, b: f64) -> bool {
        (a.is_nan() && b.is_nan())
            || a == b
            || (a - b).abs() <= 1e-9 * a.abs().max(b.abs()).max(1.0)
    }

    #[track_caller]
    fn check(src: &str, want: f64) {
        let got = ev(src);
        assert!(close(got, want), "`{src}` = {got}, want {want}");
    }

    fn err(src: &str) -> ExprError {
        match Expr::compile(src, &scope()) {
            Ok(e) => panic!("`{src}` compiled: {e:?}"),
            Err(e) => e,
        }
    }

    #[track_caller]
    fn check_err(src: &str, position: usize, fragment: &str) {
        let e = err(src);
        assert_eq!(e.position, position, "{e}");
        assert!(e.message.contains(fragment), "{e}");
        assert_eq!(e.source_text, src);
    }

    #[test]
    fn literals() {
        check("3", 3.0);
        check("2.5", 2.5);
        check(".5", 0.5);
        check("1e-9", 1e-9);
        check("1.5E+3", 1500.0);
        check("3.", 3.0);
        check("true", 1.0);
        check("false", 0.0);
        check("pi", PI);
        check("e", E);
        check("1e999", f64::INFINITY);
    }

    #[test]
    fn operators() {
        check("7 + 2", 9.0);
        check("7 - 2", 5.0);
        check("7 * 2", 14.0);
        check("7 / 2", 3.5);
        check("2 ^ 10", 1024.0);
        check("x ^ 2", 4.0);
        check("y ^ 2", 9.0);
        check("7 % 3", 1.0);
        check("-x", -2.0);
        check("!x", 0.0);
        check("!0", 1.0);
        check("1 < 2", 1.0);
        check("2 < 1", 0.0);
        check("2 <= 2", 1.0);
        check("3 > 2", 1.0);
        check("2 >= 3", 0.0);
        check("2 == 2", 1.0);
        check("2 != 2", 0.0);
        check("x && y", 1.0);
        check("x && 0", 0.0);
        check("0 || y", 1.0);
        check("0 || 0", 0.0);
        check("x > 1 && y < 0", 1.0);
        check("x > 5 || y > 5", 0.0);
    }

    #[test]
    fn precedence_and_associativity() {
        check("1 + 2 * 3", 7.0);
        check("(1 + 2) * 3", 9.0);
        check("2 ^ 3 ^ 2", 512.0);
        check("(2 ^ 3) ^ 2", 64.0);
        check("-2 ^ 2", -4.0);
        check("-x^2", -4.0);
        check("(-x)^2", 4.0);
        check("2 ^ -1", 0.5);
        check("2^-1^2", 0.5);
        check("10 - 4 - 3", 3.0);
        check("100 / 10 / 5", 2.0);
        check("2 * 3 % 4", 2.0);
        check("1 - -1", 2.0);
        check("--x", 2.0);
        check("!!x", 1.0);
        check("!0 + 1", 2.0);
        check("!1 == 0", 1.0);
        check("3 > 2 > 1", 0.0);
        check("1 < 2 == 1", 1.0);
        check("1 + 2 < 4", 1.0);
        check("1 || 0 && 0", 1.0);
        check("(1 || 0) && 0", 0.0);
        check("0 && 1 || 1", 1.0);
        check("1 == 1 && 2 == 2", 1.0);
    }

    #[test]
    fn functions() {
        check("sin(pi/2)", 1.0);
        check("cos(0)", 1.0);
        check("tan(pi/4)", 1.0);
        check("asin(1)", PI / 2.0);
        check("acos(1)", 0.0);
        check("atan(1)", PI / 4.0);
        check("sqrt(16)", 4.0);
        check("sqrt(-1)", f64::NAN);
        check("abs(y)", 3.0);
        check("exp(1)", E);
        check("ln(e)", 1.0);
        check("floor(-1.5)", -2.0);
        check("ceil(-1.5)", -1.0);
        check("sign(y)", -1.0);
        check("sign(x)", 1.0);
        check("sign(0)", 0.0);
        check("sign(nan)", f64::NAN);
        check("atan2(1, 0)", PI / 2.0);
        check("atan2(y, -1)", (-3.0f64).atan2(-1.0));
        check("hypot(3, 4)", 5.0);
        check("hypot(y, 4)", 5.0);
        check("min(x, y)", -3.0);
        check("max(x, y)", 2.0);
        check("min(3, x, 1, z)", 0.5);
        check("max(1, 2, 3, 4, x, y, 9, z)", 9.0);
        check("min(1, 2, 3, 4, x, y, 9, z)", -3.0);
        check("min(x, nan)", f64::NAN);
        check("max(nan, x)", f64::NAN);
        check("max(x, 1, 2, 3, 4, nan)", f64::NAN);
        check("clamp(range, 0, 10)", 10.0);
        check("clamp(y, 0, 10)", 0.0);
        check("clamp(z, 0, 10)", 0.5);
        check("clamp(range, y, x)", 2.0);
        check("clamp(nan, 0, 1)", f64::NAN);
        check("if(x > 1, 10, 20)", 10.0);
        check("if(x < 1, 10, 20)", 20.0);
        check("if(nan, 10, 20)", 20.0);
        check("if(1, x, y)", 2.0);
        check("if(0, x, y)", -3.0);
    }

    #[test]
    fn wrap_edges() {
        check("wrap(0)", 0.0);
        check("wrap(pi)", PI);
        check("wrap(-pi)", PI);
        check("wrap(3*pi)", PI);
        check("wrap(-3*pi)", PI);
        check("wrap(2*pi)", 0.0);
        check("wrap(pi/2)", PI / 2.0);
        check("wrap(-pi/2)", -PI / 2.0);
        check("wrap(3*pi/2)", -PI / 2.0);
        check("wrap(1e-20)", 1e-20);
        check("wrap(-1e-20)", -1e-20);
        check("wrap(nan)", f64::NAN);
        check("wrap(1e999)", f64::NAN);
        for k in -2000..2000 {
            let a = f64::from(k) * 0.01 + 0.003;
            let w = wrap_angle(a);
            assert!(w > -PI && w <= PI, "wrap({a}) = {w}");
            assert!(
                close((w - a) / TAU, ((w - a) / TAU).round()),
                "wrap({a}) = {w}"
            );
        }
        assert_eq!(wrap_angle(-1e-300), -1e-300);
        assert!(wrap_angle(-PI + 1e-15) > -PI);
    }

    #[test]
    fn floored_remainder_sign() {
        check("5 % 3", 2.0);
        check("-5 % 3", 1.0);
        check("5 % -3", -1.0);
        check("-5 % -3", -2.0);
        check("5.5 % 2", 1.5);
        check("x % 0", f64::NAN);
        check("y % x", 1.0);
        check("-0.5 % 1", 0.5);
    }

    #[test]
    fn nan_truthiness() {
        let s = scope();
        let sl = slots();
        let holds = |src: &str| Expr::compile(src, &s).unwrap().holds(&sl);
        assert!(!holds("nan"));
        assert!(holds("!nan"));
        assert!(!holds("nan && 1"));
        assert!(!holds("nan || 0"));
        assert!(holds("nan || 1"));
        assert!(!holds("nan == nan"));
        assert!(holds("nan != nan"));
        assert!(!holds("nan > 0"));
        assert!(!holds("0"));
        assert!(!holds("-0"));
        assert!(holds("x"));
        assert!(holds("y"));
        assert!(holds("1e999"));
        assert!(!holds("x - 2"));
        check("nan && 1", 0.0);
        check("!nan", 1.0);
    }

    #[test]
    fn scope_shadows_constants() {
        let mut s = Scope::new();
        let e = s.add("e");
        let pi = s.add("pi");
        let t = s.add("true");
        assert_eq!((e, pi, t), (0, 1, 2));
        let sl = [10.0, 20.0, 30.0];
        assert_eq!(Expr::compile("e + pi + true", &s).unwrap().eval(&sl), 60.0);
        assert_eq!(Expr::compile("false", &s).unwrap().eval(&sl), 0.0);
        let x = Expr::compile("e * 2", &s).unwrap();
        assert_eq!(x.reads(), &[0]);
        assert_eq!(x.as_constant(), None);
        // Without the scope, they are constants.
        assert_eq!(
            Expr::compile("e", &Scope::new()).unwrap().as_constant(),
            Some(E)
        );
    }

    #[test]
    fn scope_api() {
        let mut s = Scope::new();
        assert!(s.is_empty());
        assert_eq!(s.add("x"), 0);
        assert_eq!(s.add("y"), 1);
        assert_eq!(s.add("x"), 0);
        assert_eq!(s.len(), 2);
        assert_eq!(s.slot("y"), Some(1));
        assert_eq!(s.slot("z"), None);
        assert_eq!(s.names(), &["x".to_string(), "y".to_string()]);
        assert_eq!(s, ["x", "y", "x"].into_iter().collect::<Scope>());
    }

    #[test]
    fn reads_and_constants() {
        let s = scope();
        let x = Expr::compile("z + x * z - x", &s).unwrap();
        assert_eq!(x.reads(), &[0, 2]);
        assert!(x.reads_slot(2));
        assert!(!x.reads_slot(1));
        assert_eq!(x.as_constant(), None);
        let c = Expr::compile("1 + 2 * 3", &s).unwrap();
        assert_eq!(c.as_constant(), Some(7.0));
        assert!(c.reads().is_empty());
        assert_eq!(c.eval(&[]), 7.0);
        let c = Expr::compile("sin(pi / 2) * max(1, 2, 3)", &s).unwrap();
        assert_eq!(c.as_constant(), Some(3.0));
        let c = Expr::compile("if(1, x, y)", &s).unwrap();
        assert_eq!(c.reads(), &[0]);
        let c = Expr::compile("0 && y", &s).unwrap();
        assert_eq!(c.as_constant(), Some(0.0));
        let c = Expr::compile("1 || y || z", &s).unwrap();
        assert_eq!(c.as_constant(), Some(1.0));
        let c = Expr::compile("1 && y", &s).unwrap();
        assert_eq!(c.reads(), &[1]);
        assert_eq!(c.eval(&slots()), 1.0);
        let c = Expr::compile("1 + 2 + x + 3", &s).unwrap();
        assert_eq!(c.eval(&slots()), 8.0);
        assert_eq!(c.source(), "1 + 2 + x + 3");
    }

    #[test]
    fn constant_expr() {
        for v in [
            1.0,
            0.0,
            -2.5,
            1e-9,
            1e300,
            -0.0,
            f64::INFINITY,
            f64::NEG_INFINITY,
            0.1,
        ] {
            let c = Expr::constant(v);
            assert_eq!(c.eval(&[]).to_bits(), v.to_bits());
            assert_eq!(c.as_constant(), Some(v));
            assert!(c.reads().is_empty());
            let back = Expr::compile(c.source(), &Scope::new()).unwrap();
            assert_eq!(
                back.as_constant().map(f64::to_bits),
                Some(v.to_bits()),
                "{v}"
            );
            assert_eq!(back.normalized(), c.normalized(), "{v}");
        }
        assert_eq!(Expr::constant(1.0).source(), "1");
        assert_eq!(Expr::constant(2.5).source(), "2.5");
        let n = Expr::constant(f64::NAN);
        assert!(n.eval(&[]).is_nan());
        let back = Expr::compile(n.source(), &Scope::new()).unwrap();
        assert!(back.as_constant().unwrap().is_nan());
        assert_eq!(back.normalized(), n.normalized());
    }

    #[test]
    fn normalized_text() {
        let s = scope();
        let n = |src: &str| Expr::compile(src, &s).unwrap().normalized();
        assert_eq!(n("range>10"), "(range > 10)");
        assert_eq!(n("range>10"), n("( range > 10.0 )"));
        assert_eq!(n("range>10"), n("((range)) > 1e1"));
        assert_eq!(n("(object_x - x)/dist"), "((object_x - x) / dist)");
        assert_eq!(n("x + y + z"), "((x + y) + z)");
        assert_eq!(n("x + y + z"), n("(x + y) + z"));
        assert_ne!(n("x - y - z"), n("x - (y - z)"));
        assert_eq!(n("-x^2"), "(-(x ^ 2))");
        assert_eq!(n("2^3^2"), "(2 ^ (3 ^ 2))");
        assert_eq!(n("max(x,y , 1.50)"), "max(x, y, 1.5)");
        assert_eq!(n("!pi"), "(!pi)");
        assert_eq!(n("1e-9 + 1e20"), "(1e-9 + 1e20)");
        for src in ["range>10", "if(x, -y, z % 2)", "x || y && !z", "-2^-x"] {
            let once = n(src);
            assert_eq!(n(&once), once);
        }
    }

    #[test]
    fn identifiers_syntax_only() {
        assert_eq!(
            identifiers("sonar_3 < 2 && x + sonar_3 * pi > theta").unwrap(),
            ["sonar_3", "x", "theta"]
        );
        assert_eq!(identifiers("sin(e) + true").unwrap(), Vec::<String>::new());
        assert_eq!(identifiers("(1 + ").unwrap_err().position, 5);
        assert_eq!(identifiers("foo(x)").unwrap_err().position, 0);
        assert_eq!(identifiers("atan2(x)").unwrap_err().position, 0);
    }

    #[test]
    fn error_positions() {
        check_err("range >", 7, "unexpected end");
        check_err("foo + 1", 0, "unknown identifier `foo`");
        check_err("x + foo", 4, "unknown identifier `foo`");
        check_err("atan2(1)", 0, "`atan2` takes 2 arguments, got 1");
        check_err("sin(1,2)", 0, "`sin` takes 1 argument, got 2");
        check_err("1 +* 2", 3, "unexpected `*`");
        check_err("(1", 2, "expected `)`");
        check_err("1)", 1, "unmatched `)`");
        check_err("", 0, "empty expression");
        check_err("   ", 3, "empty expression");
        check_err("max(1)", 0, "`max` takes at least 2 arguments, got 1");
        check_err("min()", 0, "at least 2");
        check_err("bogus(1)", 0, "unknown function `bogus`");
        check_err("x y", 2, "unexpected identifier `y`");
        check_err("2x", 1, "unexpected identifier `x`");
        check_err("x = 1", 2, "`==`");
        check_err("x & y", 2, "`&&`");
        check_err("x | y", 2, "`||`");
        check_err("x # y", 2, "unexpected character");
        check_err("é + 1", 0, "unexpected character");
        check_err("1 + é", 4, "unexpected character");
        check_err("max(1,2,)", 8, "unexpected `)`");
        check_err("max(1 2)", 6, "expected `,` or `)`");
        check_err("sin(1", 5, "expected `)`");
        check_err("(1 2)", 3, "expected `)`");
        check_err("+1", 0, "unexpected `+`");
        check_err("1.2.3", 3, "unexpected");
        check_err(".", 0, "unexpected character");
        check_err("sin", 0, "unknown identifier `sin`");
        let e = err("range >");
        assert_eq!(
            e.to_string(),
            "unexpected end of expression at position 7 in `range >`"
        );
    }

    #[test]
    fn hostile_input() {
        let open = "(".repeat(100_000);
        let e = Expr::compile(&open, &scope()).unwrap_err();
        assert_eq!(e.position, MAX_SOURCE_LEN);
        assert!(e.source_text.chars().count() < 50);
        assert!(identifiers(&open).is_err());

        let ok = format!("{}x{}", "(".repeat(MAX_DEPTH), ")".repeat(MAX_DEPTH));
        assert_eq!(ev(&ok), 2.0);
        let deep = format!(
            "{}x{}",
            "(".repeat(MAX_DEPTH + 1),
            ")".repeat(MAX_DEPTH + 1)
        );
        check_err(&deep, MAX_DEPTH, "nesting");
        let neg = format!("{}x", "-".repeat(MAX_DEPTH + 1));
        check_err(&neg, MAX_DEPTH, "nesting");
        assert_eq!(ev(&format!("{}x", "-".repeat(MAX_DEPTH))), 2.0);
        let pow = vec!["1"; MAX_DEPTH + 2].join("^");
        assert!(Expr::compile(&pow, &scope()).is_err());
        let calls = format!(
            "{}x{}",
            "sin(".repeat(MAX_DEPTH + 1),
            ")".repeat(MAX_DEPTH + 1)
        );
        assert!(Expr::compile(&calls, &scope()).is_err());

        // Long flat chains are fine: 4999 operators, within the length cap.
        let sum = vec!["x"; 5000].join("+");
        assert_eq!(sum.len(), 9999);
        assert_eq!(ev(&sum), 10_000.0);
        let and = vec!["x"; 3000].join("&&");
        assert_eq!(ev(&and), 1.0);
        let args = format!("max({})", vec!["y"; 4000].join(","));
        assert_eq!(ev(&args), -3.0);
        assert!(Expr::compile(&"1+".repeat(5001), &scope()).is_err());
    }

    #[test]
    fn long_chains_keep_left_to_right_order() {
        check("x - 1 - 1 - 1 - 1 - 1 - 1 - 1 - 1 - 1 - 1 - 1", -9.0);
        check(
            "x * 2 / 4 * 2 / 4 * 2 / 4 * 2 / 4 * 2 / 4 * 3 % 5",
            (2.0f64 / 32.0 * 3.0) % 5.0,
        );
        check("1 < x < 2 < 3 < 4 < 5 < 6 < 7 < 8 < 9 < 10", 1.0);
    }

    #[test]
    fn expr_is_clone_send_sync_debug() {
        fn assert_traits<T: Clone + std::fmt::Debug + Send + Sync + 'static>() {}
        assert_traits::<Expr>();
        assert_traits::<Scope>();
        assert_traits::<ExprError>();
        let e = Expr::compile("x + 1", &scope()).unwrap();
        let c = e.clone();
        assert_eq!(c.eval(&slots()), 3.0);
        assert!(format!("{e:?}").contains("x + 1"));
        let h = std::thread::spawn(move || c.eval(&[5.0]));
        assert_eq!(h.join().unwrap(), 6.0);
    }

    // ---------------------------------------------------------------------
    // Property tests against an independent tree-walking evaluator
    // ---------------------------------------------------------------------

    /// A random expression tree, independent of the module's own types.
    #[derive(Clone, Debug)]
    enum T {
        Num(usize),
        Var(usize),
        Const(usize),
        Un(char, Box<T>),
        Bin(&'static str, Box<T>, Box<T>),
        Call(&'static str, Vec<T>),
    }

    /// Values with several spellings each.
    const NUMS: &[(f64, &[&str])] = &[
        (3.0, &["3", "3.0", "3e0", "0.3e1", "30E-1", "3."]),
        (2.5, &["2.5", "2.50", "25e-1", "0.25E+1"]),
        (0.5, &[".5", "0.5", "5e-1", "5.0E-1"]),
        (1e-9, &["1e-9", "0.000000001", "1E-9", "10e-10"]),
        (1500.0, &["1.5E+3", "1500", "1500.0", "15e2"]),
        (0.0, &["0", "0.0", "0e5", ".0"]),
        (1.0, &["1", "1.0", "1e0", "10E-1"]),
        (2.0, &["2", "2.000", "0.2e1"]),
    ];
    const VARS: &[&str] = &["x", "y", "z"];
    const CONSTS: &[(&str, f64)] = &[("pi", PI), ("e", E), ("true", 1.0), ("false", 0.0)];
    const BINS: &[&str] = &[
        "+", "-", "*", "/", "^", "%", "<", "<=", ">", ">=", "==", "!=", "&&", "||",
    ];
    const FN1: &[&str] = &[
        "sin", "cos", "tan", "asin", "acos", "atan", "sqrt", "abs", "exp", "ln", "floor", "ceil",
        "sign", "wrap",
    ];

    fn tree() -> impl Strategy<Value = T> {
        let leaf = prop_oneof![
            (0..NUMS.len()).prop_map(T::Num),
            (0..VARS.len()).prop_map(T::Var),
            (0..CONSTS.len()).prop_map(T::Const),
        ];
        leaf.prop_recursive(5, 40, 5, |inner| {
            prop_oneof![
                (prop_oneof![Just('-'), Just('!')], inner.clone())
                    .prop_map(|(c, a)| T::Un(c, Box::new(a))),
                (0..BINS.len(), inner.clone(), inner.clone()).prop_map(|(k, a, b)| T::Bin(
                    BINS[k],
                    Box::new(a),
                    Box::new(b)
                )),
                (0..BINS.len(), inner.clone(), inner.clone()).prop_map(|(k, a, b)| T::Bin(
                    BINS[k],
                    Box::new(a),
                    Box::new(b)
                )),
                (0..FN1.len(), inner.clone()).prop_map(|(k, a)| T::Call(FN1[k], vec![a])),
                (
                    prop_oneof![Just("atan2"), Just("hypot")],
                    inner.clone(),
                    inner.clone()
                )
                    .prop_map(|(f, a, b)| T::Call(f, vec![a, b])),
                (
                    prop_oneof![Just("min"), Just("max")],
                    prop::collection::vec(inner.clone(), 2..7)
                )
                    .prop_map(|(f, v)| T::Call(f, v)),
                (
                    prop_oneof![Just("clamp"), Just("if")],
                    inner.clone(),
                    inner.clone(),
                    inner
                )
                    .prop_map(|(f, a, b, c)| T::Call(f, vec![a, b, c])),
            ]
        })
    }

    fn var_value() -> impl Strategy<Value = f64> {
        prop_oneof![
            Just(0.0),
            Just(1.0),
            Just(-1.0),
            Just(f64::NAN),
            Just(PI),
            -10.0..10.0f64,
        ]
    }

    fn t_truthy(v: f64) -> bool {
        v != 0.0 && !v.is_nan()
    }

    fn t_bool(b: bool) -> f64 {
        if b {
            1.0
        } else {
            0.0
        }
    }

    fn t_minmax(vals: &[f64], want_min: bool) -> f64 {
        if vals.iter().any(|v| v.is_nan()) {
            return f64::NAN;
        }
        let mut best = vals[0];
        for &v in &vals[1..] {
            if (want_min && v < best) || (!want_min && v > best) {
                best = v;
            }
        }
        best
    }

    fn t_wrap(a: f64) -> f64 {
        if !a.is_finite() {
            return f64::NAN;
        }
        let mut r = a % TAU; // (-τ, τ)
        if r < 0.0 {
            r += TAU;
        }
        if r > PI {
            r -= TAU;
        }
        r
    }

    /// The reference semantics, written straight from the spec.
    fn t_eval(t: &T, vars: &[f64]) -> f64 {
        match t {
            T::Num(k) => NUMS[*k].0,
            T::Var(k) => vars[*k],
            T::Const(k) => CONSTS[*k].1,
            T::Un('-', a) => -t_eval(a, vars),
            T::Un(_, a) => t_bool(!t_truthy(t_eval(a, vars))),
            T::Bin(op, a, b) => {
                let (x, y) = (t_eval(a, vars), t_eval(b, vars));
                match *op {
                    "+" => x + y,
                    "-" => x - y,
                    "*" => x * y,
                    "/" => x / y,
                    "^" => x.powf(y),
                    "%" => x - y * (x / y).floor(),
                    "<" => t_bool(x < y),
                    "<=" => t_bool(x <= y),
                    ">" => t_bool(x > y),
                    ">=" => t_bool(x >= y),
                    "==" => t_bool(x == y),
                    "!=" => t_bool(x != y),
                    "&&" => t_bool(t_truthy(x) && t_truthy(y)),
                    "||" => t_bool(t_truthy(x) || t_truthy(y)),
                    _ => unreachable!(),
                }
            }
            T::Call(f, args) => {
                let v: Vec<f64> = args.iter().map(|a| t_eval(a, vars)).collect();
                match *f {
                    "sin" => v[0].sin(),
                    "cos" => v[0].cos(),
                    "tan" => v[0].tan(),
                    "asin" => v[0].asin(),
                    "acos" => v[0].acos(),
                    "atan" => v[0].atan(),
                    "sqrt" => v[0].sqrt(),
                    "abs" => v[0].abs(),
                    "exp" => v[0].exp(),
                    "ln" => v[0].ln(),
                    "floor" => v[0].floor(),
                    "ceil" => v[0].ceil(),
                    "sign" => {
                        if v[0].is_nan() || v[0] == 0.0 {
                            v[0]
                        } else {
                            v[0].signum()
                        }
                    }
                    "wrap" => t_wrap(v[0]),
                    "atan2" => v[0].atan2(v[1]),
                    "hypot" => v[0].hypot(v[1]),
                    "min" => t_minmax(&v, true),
                    "max" => t_minmax(&v, false),
                    "clamp" => t_minmax(&[t_minmax(&[v[0], v[1]], false), v[2]], true),
                    "if" => {
                        if t_truthy(v[0]) {
                            v[1]
                        } else {
                            v[2]
                        }
                    }
                    _ => unreachable!(),
                }
            }
        }
    }

    fn prec(t: &T) -> u8 {
        match t {
            T::Num(_) | T::Var(_) | T::Const(_) | T::Call(..) => 8,
            T::Un(..) => 6,
            T::Bin(op, ..) => match *op {
                "^" => 7,
                "*" | "/" | "%" => 5,
                "+" | "-" => 4,
                "&&" => 2,
                "||" => 1,
                _ => 3,
            },
        }
    }

    /// Prints `t`; `noise` (when given) adds whitespace, redundant
    /// parentheses and alternative number spellings.
    struct Printer {
        noise: Option<u64>,
    }

    impl Printer {
        fn roll(&mut self, n: u64) -> u64 {
            match &mut self.noise {
                None => 0,
                Some(s) => {
                    *s ^= *s << 13;
                    *s ^= *s >> 7;
                    *s ^= *s << 17;
                    *s % n
                }
            }
        }

        fn ws(&mut self, out: &mut String) {
            match self.roll(6) {
                1 => out.push(' '),
                2 => out.push_str("  "),
                3 => out.push('\t'),
                4 => out.push('\n'),
                _ => {}
            }
        }

        fn sub(&mut self, t: &T, parens: bool, out: &mut String) {
            let extra = self.roll(4) == 1;
            if parens || extra {
                out.push('(');
                self.ws(out);
                self.print(t, out);
                self.ws(out);
                out.push(')');
            } else {
                self.print(t, out);
            }
        }

        fn print(&mut self, t: &T, out: &mut String) {
            match t {
                T::Num(k) => {
                    let spellings = NUMS[*k].1;
                    let i = self.roll(spellings.len() as u64) as usize;
                    out.push_str(spellings[i]);
                }
                T::Var(k) => out.push_str(VARS[*k]),
                T::Const(k) => out.push_str(CONSTS[*k].0),
                T::Un(c, a) => {
                    out.push(*c);
                    self.ws(out);
                    self.sub(a, prec(a) < 6, out);
                }
                T::Bin(op, a, b) => {
                    let p = prec(t);
                    let (lp, rp) = if *op == "^" {
                        (prec(a) <= 7, prec(b) < 6)
                    } else {
                        (prec(a) < p, prec(b) <= p)
                    };
                    self.sub(a, lp, out);
                    self.ws(out);
                    out.push_str(op);
                    self.ws(out);
                    self.sub(b, rp, out);
                }
                T::Call(f, args) => {
                    out.push_str(f);
                    self.ws(out);
                    out.push('(');
                    for (k, a) in args.iter().enumerate() {
                        if k > 0 {
                            self.ws(out);
                            out.push(',');
                        }
                        self.ws(out);
                        self.sub(a, false, out);
                    }
                    self.ws(out);
                    out.push(')');
                }
            }
        }
    }

    fn show(t: &T, noise: Option<u64>) -> String {
        let mut out = String::new();
        Printer {
            noise: noise.map(|s| s | 1),
        }
        .print(t, &mut out);
        out
    }

    fn xyz() -> Scope {
        VARS.iter().collect()
    }

    proptest! {
        #[test]
        fn compiled_matches_tree_walker(t in tree(), vars in prop::collection::vec(var_value(), 3)) {
            let src = show(&t, None);
            let e = Expr::compile(&src, &xyz()).map_err(|e| TestCaseError::fail(e.to_string()))?;
            let want = t_eval(&t, &vars);
            let got = e.eval(&vars);
            prop_assert!(close(got, want), "`{}` = {}, reference {}", src, got, want);
            if let Some(c) = e.as_constant() {
                prop_assert!(close(c, want));
            }
            // The normalized text compiles to an equivalent expression.
            let n = Expr::compile(&e.normalized(), &xyz()).map_err(|e| TestCaseError::fail(e.to_string()))?;
            prop_assert!(close(n.eval(&vars), want), "normalized `{}`", e.normalized());
            prop_assert_eq!(n.normalized(), e.normalized());
        }

        #[test]
        fn normalized_ignores_spacing_parens_spelling(t in tree(), seed in any::<u64>(), vars in prop::collection::vec(var_value(), 3)) {
            let plain = show(&t, None);
            let noisy = show(&t, Some(seed));
            let a = Expr::compile(&plain, &xyz()).map_err(|e| TestCaseError::fail(e.to_string()))?;
            let b = Expr::compile(&noisy, &xyz()).map_err(|e| TestCaseError::fail(format!("{e} (noisy)")))?;
            prop_assert_eq!(a.normalized(), b.normalized(), "`{}` vs `{}`", plain, noisy);
            prop_assert!(close(a.eval(&vars), b.eval(&vars)));
            prop_assert_eq!(a.reads(), b.reads());
            let ids = identifiers(&noisy).map_err(|e| TestCaseError::fail(e.to_string()))?;
            prop_assert!(ids.iter().all(|id| VARS.contains(&id.as_str())));
        }

        #[test]
        fn compile_never_panics(src in ".*") {
            let _ = Expr::compile(&src, &scope());
            let _ = identifiers(&src);
        }

        #[test]
        fn compile_never_panics_on_operator_soup(src in "[-+*/^%!<>=&|(),.0-9e xyzsinmaxif]{0,60}") {
            if let Ok(e) = Expr::compile(&src, &scope()) {
                let _ = e.eval(&slots());
                let _ = e.normalized();
                // Whatever compiles also passes the syntax-only check.
                prop_assert!(identifiers(&src).is_ok());
            }
        }
    }
}
