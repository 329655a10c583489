//! Exact derivatives of expressions: the parsed, constant-folded tree of an
//! expression is turned into a symbolic term ([`Sym`]) that can be
//! differentiated with respect to any slot, evaluated, and differentiated
//! again (Lie brackets of brackets need derivatives of derivatives).
//!
//! Differentiable: numbers, slots, `+ - * / ^`, unary `-`, `sin cos tan asin
//! acos atan sqrt exp ln atan2 hypot`. Refused, naming the construct and the
//! expression: comparisons (`< <= > >= == !=`), logic (`&& || !`), `%`,
//! `floor ceil sign abs min max clamp if wrap`: each has a jump in its value
//! or in its slope, where a Lie bracket means nothing. Only the folded tree
//! counts: `if(1, x, y)` is `x`, and `(2 > 1) * x` is `x`.
//!
//! Long chains of `+ -` and `* /` are rebuilt as balanced trees, so terms stay
//! shallow whatever the length of the source (the value may differ from the
//! compiled expression's in the last bits).

use super::{fold, parse, BinOp, Expr, ExprError, Func, Names, Node, Scope};
use std::collections::HashMap;
use std::fmt;
use std::sync::Arc;

/// Why an expression has no derivative here.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum DiffError {
    /// It does not parse against the scope.
    #[error(transparent)]
    Syntax(#[from] ExprError),
    /// It uses a construct with a jump in its value or slope.
    #[error("`{construct}` cannot be differentiated (in `{source_text}`): only + - * / ^, sin cos tan asin acos atan sqrt exp ln atan2 hypot can")]
    NotDifferentiable {
        /// The operator or function, e.g. `floor` or `<`.
        construct: &'static str,
        /// The expression as given.
        source_text: String,
    },
}

/// A one-argument differentiable function.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Fn1 {
    /// `sin`.
    Sin,
    /// `cos`.
    Cos,
    /// `tan`.
    Tan,
    /// `asin`.
    Asin,
    /// `acos`.
    Acos,
    /// `atan`.
    Atan,
    /// `sqrt`.
    Sqrt,
    /// `exp`.
    Exp,
    /// `ln`.
    Ln,
}

impl Fn1 {
    fn name(self) -> &'static str {
        match self {
            Fn1::Sin => "sin",
            Fn1::Cos => "cos",
            Fn1::Tan => "tan",
            Fn1::Asin => "asin",
            Fn1::Acos => "acos",
            Fn1::Atan => "atan",
            Fn1::Sqrt => "sqrt",
            Fn1::Exp => "exp",
            Fn1::Ln => "ln",
        }
    }

    fn apply(self, a: f64) -> f64 {
        match self {
            Fn1::Sin => a.sin(),
            Fn1::Cos => a.cos(),
            Fn1::Tan => a.tan(),
            Fn1::Asin => a.asin(),
            Fn1::Acos => a.acos(),
            Fn1::Atan => a.atan(),
            Fn1::Sqrt => a.sqrt(),
            Fn1::Exp => a.exp(),
            Fn1::Ln => a.ln(),
        }
    }

    /// The derivative at `a` (for the error scale of [`Sym::eval_scaled`]).
    fn slope(self, a: f64) -> f64 {
        match self {
            Fn1::Sin => a.cos(),
            Fn1::Cos => -a.sin(),
            Fn1::Tan => 1.0 / (a.cos() * a.cos()),
            Fn1::Asin => 1.0 / (1.0 - a * a).sqrt(),
            Fn1::Acos => -1.0 / (1.0 - a * a).sqrt(),
            Fn1::Atan => 1.0 / (1.0 + a * a),
            Fn1::Sqrt => 0.5 / a.sqrt(),
            Fn1::Exp => a.exp(),
            Fn1::Ln => 1.0 / a,
        }
    }
}

#[derive(Debug)]
enum Op {
    Num(f64),
    Var(usize),
    Neg(Sym),
    Add(Sym, Sym),
    Sub(Sym, Sym),
    Mul(Sym, Sym),
    Div(Sym, Sym),
    Pow(Sym, Sym),
    Call(Fn1, Sym),
    Atan2(Sym, Sym),
    Hypot(Sym, Sym),
}

#[derive(Debug)]
struct SymNode {
    op: Op,
    /// Nodes of the tree, shared subterms counted each time (saturating):
    /// the cost of one evaluation.
    size: u64,
}

/// A differentiable term over slots, immutable and cheap to clone (subterms
/// are shared). Built by the smart constructors, which fold numbers and drop
/// `0 +`, `1 *`, `0 *` (so `0 * (1/0)` is 0: a term is the derivative of a
/// smooth field, not a replay of IEEE arithmetic).
#[derive(Clone, Debug)]
pub struct Sym(Arc<SymNode>);

fn mk(op: Op) -> Sym {
    let size = 1 + match &op {
        Op::Num(_) | Op::Var(_) => 0,
        Op::Neg(a) | Op::Call(_, a) => a.size(),
        Op::Add(a, b)
        | Op::Sub(a, b)
        | Op::Mul(a, b)
        | Op::Div(a, b)
        | Op::Pow(a, b)
        | Op::Atan2(a, b)
        | Op::Hypot(a, b) => a.size().saturating_add(b.size()),
    };
    Sym(Arc::new(SymNode { op, size }))
}

impl Sym {
    /// The derivable term of an expression source compiled against `scope`.
    pub fn parse(src: &str, scope: &Scope) -> Result<Sym, DiffError> {
        let (node, _) = parse(src, Names::Scope(scope))?;
        from_node(&fold(node)).map_err(|construct| DiffError::NotDifferentiable {
            construct,
            source_text: src.to_string(),
        })
    }

    /// The term of a compiled expression (its source parsed again against
    /// `scope`, which must be the scope it was compiled with).
    pub fn of(expr: &Expr, scope: &Scope) -> Result<Sym, DiffError> {
        Sym::parse(expr.source(), scope)
    }

    /// The number `v`.
    pub fn num(v: f64) -> Sym {
        mk(Op::Num(v))
    }

    /// Slot `i`.
    pub fn var(i: usize) -> Sym {
        mk(Op::Var(i))
    }

    /// The value when the term is a number.
    pub fn as_num(&self) -> Option<f64> {
        match self.0.op {
            Op::Num(v) => Some(v),
            _ => None,
        }
    }

    /// Whether the term is the number 0.
    pub fn is_zero(&self) -> bool {
        self.as_num() == Some(0.0)
    }

    /// Tree size (shared subterms counted each time they are read): the cost
    /// of one evaluation.
    pub fn size(&self) -> u64 {
        self.0.size
    }

    /// `-a`.
    pub fn neg(&self) -> Sym {
        match &self.0.op {
            Op::Num(v) => Sym::num(-v),
            Op::Neg(a) => a.clone(),
            _ => mk(Op::Neg(self.clone())),
        }
    }

    /// `a + b`.
    pub fn add(&self, b: &Sym) -> Sym {
        match (self.as_num(), b.as_num()) {
            (Some(x), Some(y)) => Sym::num(x + y),
            (Some(0.0), _) => b.clone(),
            (_, Some(0.0)) => self.clone(),
            _ => match &b.0.op {
                Op::Neg(c) => mk(Op::Sub(self.clone(), c.clone())),
                _ => mk(Op::Add(self.clone(), b.clone())),
            },
        }
    }

    /// `a - b`.
    pub fn sub(&self, b: &Sym) -> Sym {
        match (self.as_num(), b.as_num()) {
            (Some(x), Some(y)) => Sym::num(x - y),
            (Some(0.0), _) => b.neg(),
            (_, Some(0.0)) => self.clone(),
            _ if Arc::ptr_eq(&self.0, &b.0) => Sym::num(0.0),
            _ => match &b.0.op {
                Op::Neg(c) => mk(Op::Add(self.clone(), c.clone())),
                _ => mk(Op::Sub(self.clone(), b.clone())),
            },
        }
    }

    /// `a * b`.
    pub fn mul(&self, b: &Sym) -> Sym {
        match (self.as_num(), b.as_num()) {
            (Some(x), Some(y)) => Sym::num(x * y),
            (Some(0.0), _) | (_, Some(0.0)) => Sym::num(0.0),
            (Some(1.0), _) => b.clone(),
            (_, Some(1.0)) => self.clone(),
            (Some(-1.0), _) => b.neg(),
            (_, Some(-1.0)) => self.neg(),
            _ => mk(Op::Mul(self.clone(), b.clone())),
        }
    }

    /// `a / b`.
    pub fn div(&self, b: &Sym) -> Sym {
        match (self.as_num(), b.as_num()) {
            (Some(x), Some(y)) => Sym::num(x / y),
            (Some(0.0), _) => Sym::num(0.0),
            (_, Some(1.0)) => self.clone(),
            _ => mk(Op::Div(self.clone(), b.clone())),
        }
    }

    /// `a ^ b`.
    pub fn pow(&self, b: &Sym) -> Sym {
        match (self.as_num(), b.as_num()) {
            (Some(x), Some(y)) => Sym::num(x.powf(y)),
            (_, Some(0.0)) => Sym::num(1.0),
            (_, Some(1.0)) => self.clone(),
            _ => mk(Op::Pow(self.clone(), b.clone())),
        }
    }

    /// `f(a)`.
    pub fn call(f: Fn1, a: &Sym) -> Sym {
        match a.as_num() {
            Some(v) => Sym::num(f.apply(v)),
            None => mk(Op::Call(f, a.clone())),
        }
    }

    fn call2(op: fn(Sym, Sym) -> Op, g: fn(f64, f64) -> f64, a: &Sym, b: &Sym) -> Sym {
        match (a.as_num(), b.as_num()) {
            (Some(x), Some(y)) => Sym::num(g(x, y)),
            _ => mk(op(a.clone(), b.clone())),
        }
    }

    /// The partial derivative with respect to slot `j`.
    pub fn derivative(&self, j: usize) -> Sym {
        let mut memo = HashMap::new();
        d(self, j, &mut memo)
    }

    /// The value at `slots` (a slot beyond the end reads as NaN).
    pub fn eval(&self, slots: &[f64]) -> f64 {
        self.eval_scaled(slots).0
    }

    /// The value at `slots` and the scale μ of its rounding error, by running
    /// error analysis: every leaf and every operation contributes the size of
    /// its value, carried to the result by the size of the partial derivatives
    /// on the way (`μ(a·b) = |ab| + |b| μ(a) + |a| μ(b)`). The computed value
    /// is within a small multiple of `ε μ` (ε = 2.2e-16) of the exact value
    /// of the term at `slots`: a value far below μ is rounding noise.
    /// μ scales with the term, so a test `|v| <= tol * μ` does not depend on
    /// the units of the state or of the fields.
    pub fn eval_scaled(&self, slots: &[f64]) -> (f64, f64) {
        let (v, mu) = match &self.0.op {
            Op::Num(c) => (*c, c.abs()),
            Op::Var(i) => {
                let x = slots.get(*i).copied().unwrap_or(f64::NAN);
                (x, x.abs())
            }
            Op::Neg(a) => {
                let (a, ma) = a.eval_scaled(slots);
                (-a, ma)
            }
            Op::Add(a, b) | Op::Sub(a, b) => {
                let ((a, ma), (b, mb)) = (a.eval_scaled(slots), b.eval_scaled(slots));
                let v = if matches!(self.0.op, Op::Add(..)) {
                    a + b
                } else {
                    a - b
                };
                (v, v.abs() + ma + mb)
            }
            Op::Mul(a, b) => {
                let ((a, ma), (b, mb)) = (a.eval_scaled(slots), b.eval_scaled(slots));
                let v = a * b;
                (v, v.abs() + b.abs() * ma + a.abs() * mb)
            }
            Op::Div(a, b) => {
                let ((a, ma), (b, mb)) = (a.eval_scaled(slots), b.eval_scaled(slots));
                let v = a / b;
                (v, v.abs() + ma / b.abs() + (v / b).abs() * mb)
            }
            Op::Pow(a, e) => {
                let ((a, ma), (b, mb)) = (a.eval_scaled(slots), e.eval_scaled(slots));
                let v = a.powf(b);
                let da = if b == 0.0 { 0.0 } else { b * a.powf(b - 1.0) };
                // A number exponent is exact (`x^2`), and `ln` of a negative base is NaN.
                let db = if e.as_num().is_some() {
                    0.0
                } else {
                    v * a.ln()
                };
                (v, v.abs() + da.abs() * ma + db.abs() * mb)
            }
            Op::Call(f, a) => {
                let (a, ma) = a.eval_scaled(slots);
                let v = f.apply(a);
                (v, v.abs() + f.slope(a).abs() * ma)
            }
            Op::Atan2(y, x) => {
                let ((y, my), (x, mx)) = (y.eval_scaled(slots), x.eval_scaled(slots));
                let r2 = x * x + y * y;
                let v = y.atan2(x);
                // At the origin the slope is undefined: carry the inputs' scales.
                let carried = if r2 > 0.0 {
                    (x.abs() * my + y.abs() * mx) / r2
                } else {
                    mx + my
                };
                (v, v.abs() + carried)
            }
            Op::Hypot(x, y) => {
                let ((x, mx), (y, my)) = (x.eval_scaled(slots), y.eval_scaled(slots));
                let v = x.hypot(y);
                let carried = if v > 0.0 {
                    (x.abs() * mx + y.abs() * my) / v
                } else {
                    mx + my
                };
                (v, v + carried)
            }
        };
        (v, mu)
    }

    fn write(&self, names: &[String], out: &mut String) {
        let bin = |out: &mut String, a: &Sym, s: &str, b: &Sym| {
            out.push('(');
            a.write(names, out);
            out.push_str(s);
            b.write(names, out);
            out.push(')');
        };
        match &self.0.op {
            Op::Num(v) => out.push_str(&super::fmt_num(*v)),
            Op::Var(i) => match names.get(*i) {
                Some(n) => out.push_str(n),
                None => out.push_str(&format!("${i}")),
            },
            Op::Neg(a) => {
                out.push_str("(-");
                a.write(names, out);
                out.push(')');
            }
            Op::Add(a, b) => bin(out, a, " + ", b),
            Op::Sub(a, b) => bin(out, a, " - ", b),
            Op::Mul(a, b) => bin(out, a, " * ", b),
            Op::Div(a, b) => bin(out, a, " / ", b),
            Op::Pow(a, b) => bin(out, a, " ^ ", b),
            Op::Call(f, a) => {
                out.push_str(f.name());
                out.push('(');
                a.write(names, out);
                out.push(')');
            }
            Op::Atan2(a, b) | Op::Hypot(a, b) => {
                out.push_str(if matches!(self.0.op, Op::Atan2(..)) {
                    "atan2("
                } else {
                    "hypot("
                });
                a.write(names, out);
                out.push_str(", ");
                b.write(names, out);
                out.push(')');
            }
        }
    }

    /// The term as expression text, slots named by `names` (it compiles back
    /// against a scope with those names).
    pub fn to_source(&self, names: &[String]) -> String {
        let mut out = String::new();
        self.write(names, &mut out);
        out
    }
}

impl fmt::Display for Sym {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.to_source(&[]))
    }
}

/// The derivative, shared subterms differentiated once.
fn d(s: &Sym, j: usize, memo: &mut HashMap<*const SymNode, Sym>) -> Sym {
    let key = Arc::as_ptr(&s.0);
    if let Some(r) = memo.get(&key) {
        return r.clone();
    }
    let r = match &s.0.op {
        Op::Num(_) => Sym::num(0.0),
        Op::Var(i) => Sym::num(if *i == j { 1.0 } else { 0.0 }),
        Op::Neg(a) => d(a, j, memo).neg(),
        Op::Add(a, b) => d(a, j, memo).add(&d(b, j, memo)),
        Op::Sub(a, b) => d(a, j, memo).sub(&d(b, j, memo)),
        Op::Mul(a, b) => {
            let (da, db) = (d(a, j, memo), d(b, j, memo));
            da.mul(b).add(&a.mul(&db))
        }
        Op::Div(a, b) => {
            let (da, db) = (d(a, j, memo), d(b, j, memo));
            if db.is_zero() {
                da.div(b)
            } else {
                // (a/b)' = (a' - (a/b) b') / b
                da.sub(&s.mul(&db)).div(b)
            }
        }
        Op::Pow(a, b) => {
            let (da, db) = (d(a, j, memo), d(b, j, memo));
            match b.as_num() {
                // (a^c)' = c a^(c-1) a'
                Some(c) => Sym::num(c).mul(&a.pow(&Sym::num(c - 1.0))).mul(&da),
                // (a^b)' = a^b (b' ln a + b a' / a)
                None => {
                    let ln_a = Sym::call(Fn1::Ln, a);
                    s.mul(&db.mul(&ln_a).add(&b.mul(&da).div(a)))
                }
            }
        }
        Op::Call(f, a) => {
            let da = d(a, j, memo);
            if da.is_zero() {
                Sym::num(0.0)
            } else {
                let one = Sym::num(1.0);
                let slope = match f {
                    Fn1::Sin => Sym::call(Fn1::Cos, a),
                    Fn1::Cos => Sym::call(Fn1::Sin, a).neg(),
                    Fn1::Tan => {
                        let c = Sym::call(Fn1::Cos, a);
                        one.div(&c.mul(&c))
                    }
                    Fn1::Asin | Fn1::Acos => {
                        let r = one.div(&Sym::call(Fn1::Sqrt, &one.sub(&a.mul(a))));
                        if *f == Fn1::Acos {
                            r.neg()
                        } else {
                            r
                        }
                    }
                    Fn1::Atan => one.div(&one.add(&a.mul(a))),
                    Fn1::Sqrt => one.div(&Sym::num(2.0).mul(s)),
                    Fn1::Exp => s.clone(),
                    Fn1::Ln => one.div(a),
                };
                slope.mul(&da)
            }
        }
        Op::Atan2(y, x) => {
            // (y' x - y x') / (x² + y²)
            let (dy, dx) = (d(y, j, memo), d(x, j, memo));
            let r2 = x.mul(x).add(&y.mul(y));
            dy.mul(x).sub(&y.mul(&dx)).div(&r2)
        }
        Op::Hypot(x, y) => {
            // (x x' + y y') / hypot(x, y)
            let (dx, dy) = (d(x, j, memo), d(y, j, memo));
            x.mul(&dx).add(&y.mul(&dy)).div(s)
        }
    };
    memo.insert(key, r.clone());
    r
}

/// The term of a folded tree, or the construct that has no derivative.
fn from_node(node: &Node) -> Result<Sym, &'static str> {
    Ok(match node {
        Node::Num(v) | Node::Named(_, v) => Sym::num(*v),
        Node::Var(i) => Sym::var(*i),
        Node::Neg(a) => from_node(a)?.neg(),
        Node::Not(_) => return Err("!"),
        Node::Chain(first, rest) => {
            let (op, _) = rest[0];
            match op {
                BinOp::Add | BinOp::Sub => {
                    let mut terms = vec![(false, from_node(first)?)];
                    for (op, r) in rest {
                        terms.push((*op == BinOp::Sub, from_node(r)?));
                    }
                    balanced(&terms, Sym::neg, Sym::add)
                }
                BinOp::Mul | BinOp::Div => {
                    let mut num = vec![(false, from_node(first)?)];
                    let mut den = Vec::new();
                    for (op, r) in rest {
                        let f = from_node(r)?;
                        if *op == BinOp::Div {
                            den.push((false, f));
                        } else {
                            num.push((false, f));
                        }
                    }
                    let n = balanced(&num, Sym::clone, Sym::mul);
                    if den.is_empty() {
                        n
                    } else {
                        n.div(&balanced(&den, Sym::clone, Sym::mul))
                    }
                }
                BinOp::Pow => from_node(first)?.pow(&from_node(&rest[0].1)?),
                other => return Err(other.symbol()),
            }
        }
        Node::Call(f, args) => {
            let arg = |i: usize| args.get(i).map_or(Ok(Sym::num(f64::NAN)), from_node);
            let one = |g: Fn1| Ok::<_, &'static str>(Sym::call(g, &arg(0)?));
            match f {
                Func::Sin => one(Fn1::Sin)?,
                Func::Cos => one(Fn1::Cos)?,
                Func::Tan => one(Fn1::Tan)?,
                Func::Asin => one(Fn1::Asin)?,
                Func::Acos => one(Fn1::Acos)?,
                Func::Atan => one(Fn1::Atan)?,
                Func::Sqrt => one(Fn1::Sqrt)?,
                Func::Exp => one(Fn1::Exp)?,
                Func::Ln => one(Fn1::Ln)?,
                Func::Atan2 => Sym::call2(Op::Atan2, f64::atan2, &arg(0)?, &arg(1)?),
                Func::Hypot => Sym::call2(Op::Hypot, f64::hypot, &arg(0)?, &arg(1)?),
                other => return Err(other.name()),
            }
        }
    })
}

/// `t1 ∘ t2 ∘ …` as a balanced tree; a term flagged true is negated first.
fn balanced(terms: &[(bool, Sym)], neg: fn(&Sym) -> Sym, join: fn(&Sym, &Sym) -> Sym) -> Sym {
    match terms {
        [] => Sym::num(f64::NAN),
        [(flip, t)] => {
            if *flip {
                neg(t)
            } else {
                t.clone()
            }
        }
        _ => {
            let (l, r) = terms.split_at(terms.len() / 2);
            join(&balanced(l, neg, join), &balanced(r, neg, join))
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn scope() -> Scope {
        ["x", "y", "theta", "phi"].into_iter().collect()
    }

    fn sym(src: &str) -> Sym {
        Sym::parse(src, &scope()).unwrap_or_else(|e| panic!("{e}"))
    }

    #[track_caller]
    fn close(a: f64, b: f64, tol: f64) {
        assert!(
            (a - b).abs() <= tol * a.abs().max(b.abs()).max(1.0),
            "{a} != {b}"
        );
    }

    #[test]
    fn values_match_the_compiled_expression() {
        let s = [0.3, -1.2, 0.7, 0.4];
        for src in [
            "x + y - theta * 2 / phi",
            "x ^ 2 + 2 ^ x + x ^ y",
            "sin(theta) * cos(phi) - tan(x) + asin(0.5 * phi) + acos(phi) + atan(y)",
            "sqrt(x) + exp(y) + ln(theta) + atan2(y, x) + hypot(x, y)",
            "-x - -y",
            "if(1, x, floor(y))",
            "(2 > 1) * x",
            "1 + x + y + theta + phi - x - y - 2 * theta",
        ] {
            let e = Expr::compile(src, &scope()).unwrap();
            close(sym(src).eval(&s), e.eval(&s), 1e-14);
        }
    }

    /// The unicycle's and the car's Jacobian entries, derived by hand.
    #[test]
    fn derivatives_match_hand_derivations() {
        let s = [0.3, -1.2, 0.7, 0.4];
        let (th, ph) = (0.7f64, 0.4f64);
        close(sym("cos(theta)").derivative(2).eval(&s), -th.sin(), 1e-15);
        close(sym("sin(theta)").derivative(2).eval(&s), th.cos(), 1e-15);
        close(sym("cos(theta)").derivative(0).eval(&s), 0.0, 0.0);
        // d/dφ tan(φ)/2.5 = sec²φ / 2.5
        close(
            sym("tan(phi)/2.5").derivative(3).eval(&s),
            1.0 / (ph.cos().powi(2) * 2.5),
            1e-15,
        );
        // d/dx x^3 y = 3 x² y; d/dy = x³
        close(
            sym("x^3 * y").derivative(0).eval(&s),
            3.0 * 0.09 * -1.2,
            1e-14,
        );
        close(sym("x^3 * y").derivative(1).eval(&s), 0.027, 1e-14);
        // d/dx atan2(y, x) = -y / (x² + y²)
        close(
            sym("atan2(y, x)").derivative(0).eval(&s),
            1.2 / (0.09 + 1.44),
            1e-14,
        );
        // d/dx x^y = y x^(y-1); d/dy x^y = x^y ln x
        close(
            sym("x^y").derivative(0).eval(&s),
            -1.2 * 0.3f64.powf(-2.2),
            1e-14,
        );
        close(
            sym("x^y").derivative(1).eval(&s),
            0.3f64.powf(-1.2) * 0.3f64.ln(),
            1e-14,
        );
        assert!(sym("x + 2 * y").derivative(2).is_zero());
        assert_eq!(sym("3 * x").derivative(0).as_num(), Some(3.0));
    }

    #[test]
    fn jumps_are_refused_naming_the_construct() {
        for (src, construct) in [
            ("floor(x)", "floor"),
            ("x < y", "<"),
            ("sign(theta) * x", "sign"),
            ("if(x > 0, x, y)", "if"),
            ("x % 2", "%"),
            ("abs(x)", "abs"),
            ("min(x, y)", "min"),
            ("wrap(theta)", "wrap"),
            ("!x", "!"),
            ("x && y", "&&"),
        ] {
            match Sym::parse(src, &scope()) {
                Err(DiffError::NotDifferentiable {
                    construct: c,
                    source_text,
                }) => {
                    assert_eq!(c, construct);
                    assert_eq!(source_text, src);
                }
                other => panic!("`{src}`: {other:?}"),
            }
        }
        assert!(matches!(
            Sym::parse("nope + 1", &scope()),
            Err(DiffError::Syntax(_))
        ));
    }

    #[test]
    fn long_chains_stay_shallow() {
        let src = vec!["x"; 2400].join(" + ");
        let s = sym(&src);
        close(s.eval(&[1.5]), 3600.0, 1e-12);
        assert_eq!(s.derivative(0).eval(&[1.5]), 2400.0);
    }

    #[test]
    fn the_error_scale_follows_the_units() {
        // sin(x)² + cos(x)² - 1 is rounding noise, far below its scale.
        let s = sym("sin(x)^2 + cos(x)^2 - 1");
        for x in [0.1, 1.0, 2.5, 1e3] {
            let (v, mu) = s.eval_scaled(&[x]);
            assert!(v.abs() <= 1e-15 * mu, "{v} {mu}");
            assert!(mu >= 1.0);
        }
        let (v, mu) = sym("1e-12 * x").eval_scaled(&[3.0]);
        assert!(v.abs() > 0.1 * mu);
        // hypot and atan2 at the origin: a value and a finite scale.
        assert_eq!(sym("hypot(x, y)").eval_scaled(&[0.0, 0.0]), (0.0, 0.0));
        assert_eq!(sym("atan2(y, x)").eval_scaled(&[0.0, 0.0]), (0.0, 0.0));
    }

    const SOURCES: &[&str] = &[
        "x * cos(theta) - y * sin(theta)",
        "tan(phi) / 2.5 + x^2 * y",
        "sqrt(1 + x^2) * exp(-y / 3) - ln(2 + sin(x))",
        "atan2(y, x + 3) * hypot(x, y - 4)",
        "asin(0.4 * sin(x)) + acos(0.3 * cos(y)) + atan(x * y)",
        "(x + 2)^(y / 4 + 1) / (3 + theta^2)",
    ];

    proptest! {
        #[test]
        fn derivatives_agree_with_finite_differences(
            x in -1.0f64..1.0, y in -1.0f64..1.0, theta in -3.0f64..3.0, phi in -1.2f64..1.2,
            k in 0usize..6, j in 0usize..4,
        ) {
            let s = sym(SOURCES[k]);
            let at = [x, y, theta, phi];
            let h = 1e-6;
            let (mut p, mut m) = (at, at);
            p[j] += h;
            m[j] -= h;
            let fd = (s.eval(&p) - s.eval(&m)) / (2.0 * h);
            let exact = s.derivative(j).eval(&at);
            prop_assert!((fd - exact).abs() <= 1e-6 * exact.abs().max(1.0), "{} d/d{j}: {exact} vs {fd}", SOURCES[k]);
        }
    }
}
