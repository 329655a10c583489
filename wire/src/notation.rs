//! The paper's notation for programs, as plain text: a pure printer of the
//! wire types (no validation, no resolution of names or bank references).
//!
//! - an atom σ = (U, ξ, T): `forward = ((1, 0), range > 10, 100)`;
//! - a scaled atom (σ, α, β): `(forward, (0.5, 0.5), 2)`, always the triple,
//!   α written `1` and β `1` when absent;
//! - a behavior π = (word, ξ^b, T^b), the word starred when it repeats:
//!   `pi = (((approach, (0.5, 0.5), 1) (retreat, (0.5, 0.5), 1))*, true, 60)`;
//! - a partial plan Γ = (π1 π2 …, ξ^p, T^p), starred when it repeats, with its
//!   goal disk when it has one;
//! - a bank reference as `bank#12`;
//! - behaviors written out under their partial plan; a name that occurs more
//!   than once in one plan is written `name_1`, `name_2`, … (cleaned bank
//!   entries unroll repetitions into such words).
//!
//! Absent ξ prints as `true`; an absent timer as `∞` for partial plans and as
//! `Σ` (the sum of the children's timers, SPEC's default) for behaviors.

use crate::doc::{
    AtomDoc, BankBody, BehaviorDoc, BehaviorItem, ExprSrc, PartialPlanDoc, PartialPlanItem,
    ScaledAtomDoc,
};

/// A number for a reader: six decimals at most, trailing zeros dropped
/// (`100`, `0.5`, `38`), scientific below 1e-4 (`1e-9`).
pub fn number(v: f64) -> String {
    if v == 0.0 {
        "0".into()
    } else if v.is_finite() && v.abs() < 1e-4 {
        format!("{v:e}")
    } else if v.is_finite() {
        let s = format!("{v:.6}");
        let s = s.trim_end_matches('0').trim_end_matches('.');
        if s == "-0" {
            "0".into()
        } else {
            s.into()
        }
    } else if v.is_nan() {
        "NaN".into()
    } else if v > 0.0 {
        "∞".into()
    } else {
        "-∞".into()
    }
}

/// An expression: literal numbers through [`number`], text as written.
pub fn expr(e: &ExprSrc) -> String {
    match e {
        ExprSrc::Number(v) => number(*v),
        other => other.to_source(),
    }
}

fn xi(x: &Option<ExprSrc>) -> String {
    x.as_ref().map_or_else(|| "true".into(), expr)
}

fn vector<T>(items: &[T], f: impl Fn(&T) -> String) -> String {
    if items.len() == 1 {
        f(&items[0])
    } else {
        let parts: Vec<String> = items.iter().map(f).collect();
        format!("({})", parts.join(", "))
    }
}

/// σ = (U, ξ, T).
pub fn atom(a: &AtomDoc) -> String {
    format!(
        "{} = ({}, {}, {})",
        a.name,
        vector(&a.u, expr),
        xi(&a.xi),
        number(a.t)
    )
}

/// (σ, α, β).
pub fn scaled_atom(s: &ScaledAtomDoc) -> String {
    let alpha = match &s.alpha {
        Some(a) if !a.is_empty() => vector(a, |v| number(*v)),
        _ => "1".into(),
    };
    format!("({}, {}, {})", s.atom, alpha, number(s.beta.unwrap_or(1.0)))
}

fn starred(word: String, repeat: bool) -> String {
    if repeat {
        format!("({word})*")
    } else {
        word
    }
}

/// π = (word, ξ^b, T^b).
pub fn behavior(b: &BehaviorDoc) -> String {
    let word: Vec<String> = b.atoms.iter().map(scaled_atom).collect();
    format!(
        "{} = ({}, {}, {})",
        b.name,
        starred(word.join(" "), b.repeat),
        xi(&b.xi),
        b.t.map_or_else(|| "Σ".into(), number)
    )
}

/// A behavior in a partial plan's word: a bank reference, a scaled atom
/// (an atomic behavior) or a behavior's name (written out by [`partial_plan_lines`]).
pub fn behavior_item(item: &BehaviorItem) -> String {
    match item {
        BehaviorItem::Bank(r) => format!("bank#{}", r.bank),
        BehaviorItem::Atomic(s) => scaled_atom(s),
        BehaviorItem::Behavior(b) => b.name.clone(),
    }
}

/// The names the behaviors of a partial plan are written with: their own, or
/// `name_k` (k-th of that name) when a name occurs more than once, so that each
/// written-out definition names one behavior.
fn behavior_labels(p: &PartialPlanDoc) -> Vec<String> {
    let name = |b: &BehaviorItem| match b {
        BehaviorItem::Behavior(b) => Some(b.name.clone()),
        _ => None,
    };
    let mut seen = std::collections::HashMap::<String, usize>::new();
    let mut total = std::collections::HashMap::<String, usize>::new();
    for b in &p.behaviors {
        if let Some(n) = name(b) {
            *total.entry(n).or_default() += 1;
        }
    }
    p.behaviors
        .iter()
        .map(|b| match name(b) {
            Some(n) if total[&n] > 1 => {
                let k = seen.entry(n.clone()).or_default();
                *k += 1;
                format!("{n}_{k}")
            }
            Some(n) => n,
            None => behavior_item(b),
        })
        .collect()
}

/// Γ = (π1 π2 …, ξ^p, T^p).
pub fn partial_plan(p: &PartialPlanDoc) -> String {
    let word = behavior_labels(p);
    let mut s = format!(
        "{} = ({}, {}, {})",
        p.name,
        starred(word.join(" "), p.repeat),
        xi(&p.xi),
        p.t.map_or_else(|| "∞".into(), number)
    );
    if let Some(g) = &p.goal {
        s.push_str(&format!(
            ", goal ({}, {}) r {}",
            number(g.x),
            number(g.y),
            number(g.radius)
        ));
    }
    s
}

/// A partial plan and, under it, each of its written-out behaviors.
pub fn partial_plan_lines(p: &PartialPlanDoc) -> Vec<String> {
    let mut out = vec![partial_plan(p)];
    for (b, label) in p.behaviors.iter().zip(behavior_labels(p)) {
        if let BehaviorItem::Behavior(b) = b {
            let written = behavior(b);
            let rest = written.strip_prefix(b.name.as_str()).unwrap_or(&written);
            out.push(format!("  {label}{rest}"));
        }
    }
    out
}

/// A mission's plan: its partial plans in order, each with its behaviors.
pub fn plan_lines(plan: &[PartialPlanItem]) -> Vec<String> {
    let mut out = Vec::new();
    for item in plan {
        match item {
            PartialPlanItem::Bank(r) => out.push(format!("bank#{}", r.bank)),
            PartialPlanItem::PartialPlan(p) => out.extend(partial_plan_lines(p)),
        }
    }
    out
}

/// A bank entry's body: its atoms, then its behavior or partial plan.
pub fn bank_body_lines(body: &BankBody) -> Vec<String> {
    let mut out: Vec<String> = body.atoms.iter().map(atom).collect();
    if let Some(b) = &body.behavior {
        out.push(behavior(b));
    }
    if let Some(p) = &body.partial_plan {
        out.extend(partial_plan_lines(p));
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sa(atom: &str, alpha: Option<Vec<f64>>, beta: Option<f64>) -> ScaledAtomDoc {
        ScaledAtomDoc {
            atom: atom.into(),
            alpha,
            beta,
        }
    }

    #[test]
    fn atoms_scaled_atoms_behaviors_and_plans() {
        let a = AtomDoc {
            name: "forward".into(),
            description: None,
            u: vec![1.0.into(), 0.0.into()],
            xi: Some("range > 10".into()),
            t: 100.0,
        };
        assert_eq!(atom(&a), "forward = ((1, 0), range > 10, 100)");
        assert_eq!(number(38.00000000000101), "38");
        assert_eq!(number(-1e-9), "-1e-9");
        assert_eq!(scaled_atom(&sa("turn", None, None)), "(turn, 1, 1)");
        assert_eq!(
            scaled_atom(&sa("go", Some(vec![0.5, 0.5]), Some(2.0))),
            "(go, (0.5, 0.5), 2)"
        );
        let b = BehaviorDoc {
            name: "pi".into(),
            description: None,
            atoms: vec![
                sa("approach", Some(vec![0.5]), None),
                sa("retreat", None, None),
            ],
            xi: None,
            t: Some(60.0),
            repeat: true,
        };
        assert_eq!(
            behavior(&b),
            "pi = (((approach, 0.5, 1) (retreat, 1, 1))*, true, 60)"
        );
        let p = PartialPlanDoc {
            name: "respond".into(),
            description: None,
            behaviors: vec![
                BehaviorItem::Behavior(b),
                BehaviorItem::Atomic(sa("turn", None, Some(0.5))),
                BehaviorItem::Bank(crate::doc::BankRef { bank: 3 }),
            ],
            xi: Some("t < 5".into()),
            t: None,
            repeat: false,
            goal: None,
        };
        let twice = PartialPlanDoc {
            name: "g".into(),
            behaviors: vec![p.behaviors[0].clone(), p.behaviors[0].clone()],
            ..p.clone()
        };
        let l = partial_plan_lines(&twice);
        assert_eq!(l[0], "g = (pi_1 pi_2, t < 5, ∞)");
        assert!(
            l[1].starts_with("  pi_1 = (") && l[2].starts_with("  pi_2 = ("),
            "{l:?}"
        );
        let lines = partial_plan_lines(&p);
        assert_eq!(lines[0], "respond = (pi (turn, 1, 0.5) bank#3, t < 5, ∞)");
        assert!(lines[1].starts_with("  pi = "));
    }
}
