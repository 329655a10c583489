//! The alphabet (§6.2): the atoms σ = (U, ξ^a, T^a) the mission's behaviors
//! are written with, and the range of α their scaled atoms may use.

use super::robot::build_model;
use super::scope::is_identifier;
use super::{finish, Errors, Resolved, ValidationErrors, MAX_TIMER};
use crate::expr::{Expr, Scope};
use crate::language::{Alphabet, Atom};
use mdle_wire::doc::{AlphabetDoc, AtomDoc, ExprSrc, MissionDoc, ModelDoc};
use std::sync::Arc;

/// The mission's alphabet, inline (`alphabet`) or stored (`alphabet_id`), its
/// atoms compiled against the mission's scope. Without either the alphabet is
/// empty (a planner may bring its own atoms); the document is `None` then, or
/// when both or an unknown id are given.
pub(super) fn alphabet(
    errs: &mut Errors,
    doc: &MissionDoc,
    robot_model: &ModelDoc,
    resolved: &Resolved,
    inputs: usize,
    scope: &Scope,
) -> (Option<AlphabetDoc>, Alphabet) {
    let alphabet_doc = match (&doc.alphabet, doc.alphabet_id) {
        (Some(_), Some(_)) => {
            errs.push(
                "alphabet",
                "give either `alphabet` or `alphabet_id`, not both",
            );
            None
        }
        (Some(a), None) => Some(a.clone()),
        (None, Some(id)) => match &resolved.alphabet {
            Some(a) => Some(a.clone()),
            None => {
                errs.push("alphabet_id", format!("unknown alphabet {id}"));
                None
            }
        },
        (None, None) => None,
    };
    let mut alphabet = Alphabet {
        name: String::new(),
        atoms: vec![],
        alpha_range: None,
    };
    if let Some(a) = &alphabet_doc {
        if a.model != *robot_model {
            errs.push(
                "alphabet.model",
                "the alphabet's model differs from the robot's model",
            );
        }
        let alpha_range = check_alpha_range(errs, a.alpha_range);
        let atoms = build_atoms(errs, "alphabet.atoms", &a.atoms, inputs, scope);
        alphabet = Alphabet {
            name: a.name.clone(),
            atoms,
            alpha_range,
        };
    }
    (alphabet_doc, alphabet)
}

/// Compiles the atoms of an alphabet document against `scope`, checking names,
/// arity, timers and the independence of Def. 6.2.2.
pub(super) fn build_atoms(
    errs: &mut Errors,
    path: &str,
    atoms: &[AtomDoc],
    inputs: usize,
    scope: &Scope,
) -> Vec<Arc<Atom>> {
    let mut out: Vec<Arc<Atom>> = Vec::new();
    let t_slot = scope.slot("t");
    for (i, a) in atoms.iter().enumerate() {
        let p = format!("{path}[{i}]");
        if !is_identifier(&a.name) {
            errs.push(
                format!("{p}.name"),
                format!("atom `{}` is not an identifier", a.name),
            );
        }
        if out.iter().any(|o| o.name == a.name) || atoms[..i].iter().any(|o| o.name == a.name) {
            errs.push(
                format!("{p}.name"),
                format!("atom `{}` is defined twice", a.name),
            );
            continue;
        }
        if a.u.len() != inputs {
            errs.push(
                format!("{p}.u"),
                format!(
                    "needs one entry per model input ({inputs}), got {}",
                    a.u.len()
                ),
            );
        }
        errs.range(&format!("{p}.t"), a.t, 0.0, MAX_TIMER, true);
        let u: Vec<Option<Expr>> =
            a.u.iter()
                .enumerate()
                .map(|(k, e)| errs.compile(&format!("{p}.u[{k}]"), e, scope))
                .collect();
        let xi = errs.compile(
            &format!("{p}.xi"),
            a.xi.as_ref().unwrap_or(&ExprSrc::Bool(true)),
            scope,
        );
        let (Some(xi), true) = (xi, u.iter().all(Option::is_some)) else {
            continue;
        };
        let u: Vec<Expr> = u.into_iter().flatten().collect();
        // Whether U or ξ^a reads `t` (then consecutive executions must not be
        // merged by the bank's cleanup: the merged run would see another `t`).
        let uses_t = t_slot.is_some_and(|s| u.iter().any(|e| e.reads_slot(s)) || xi.reads_slot(s));
        let constant_u = u
            .iter()
            .map(Expr::as_constant)
            .collect::<Option<Vec<f64>>>();
        out.push(Arc::new(Atom {
            name: a.name.clone(),
            u,
            xi,
            t: a.t,
            doc: a.clone(),
            uses_t,
            constant_u,
        }));
    }
    // Def. 6.2.2: no atom is a scaled copy of another.
    for i in 0..out.len() {
        for j in 0..out.len() {
            if i != j && scaled_copy(&out[i], &out[j]) {
                let (a, b) = (&out[i].name, &out[j].name);
                let pi = atoms.iter().position(|d| d.name == *a).unwrap_or(i);
                errs.push(
                    format!("{path}[{pi}]"),
                    format!("atom `{a}` is a scaled copy of atom `{b}` (same ξ and U_{a} = α ∘ U_{b}): an alphabet's atoms must be independent (Def. 6.2.2)"),
                );
                return out;
            }
        }
    }
    out
}

/// Whether `a = (α, β) b` for some α (componentwise) and β: same normalised ξ
/// and every component of U_a a constant multiple of U_b's (`2*x` of `x`).
/// A dummy atom (§6.3) — every `u` component the constant 0 — is exempt:
/// it waits, and two waits on different machines' events are not copies of
/// a moving atom (SPEC of several machines, docs/semantics.md).
fn scaled_copy(a: &Atom, b: &Atom) -> bool {
    if is_dummy(a) || is_dummy(b) {
        return false;
    }
    if a.xi.normalized() != b.xi.normalized() || a.u.len() != b.u.len() {
        return false;
    }
    a.u.iter()
        .zip(&b.u)
        .all(|(ua, ub)| match (ua.as_constant(), ub.as_constant()) {
            (Some(0.0), _) => true,
            (Some(_), Some(y)) => y != 0.0,
            (Some(_), None) | (None, Some(_)) => false,
            (None, None) => {
                let (na, nb) = (ua.normalized(), ub.normalized());
                let ((_, ra), (cb, rb)) = (factor(&na), factor(&nb));
                ra == rb && cb != 0.0
            }
        })
}

/// Whether every input of the atom is the constant 0 (a dummy atom, §6.3).
pub(crate) fn is_dummy(a: &Atom) -> bool {
    a.u.iter().all(|u| u.as_constant() == Some(0.0))
}

/// Splits a normalised expression into a constant factor and the rest:
/// `(2 * x)` → (2, `x`), `(-(x * 3))` → (-3, `x`), `y` → (1, `y`).
fn factor(norm: &str) -> (f64, String) {
    let Some(inner) = norm.strip_prefix('(').and_then(|r| r.strip_suffix(')')) else {
        return (1.0, norm.to_string());
    };
    if !balanced(inner) {
        return (1.0, norm.to_string());
    }
    if let Some(rest) = inner.strip_prefix('-') {
        if balanced(rest) && rest.starts_with('(') {
            let (c, r) = factor(rest);
            return (-c, r);
        }
    }
    let mut depth = 0i32;
    for (i, ch) in inner.char_indices() {
        match ch {
            '(' => depth += 1,
            ')' => depth -= 1,
            '*' if depth == 0 && inner[..i].ends_with(' ') && inner[i + 1..].starts_with(' ') => {
                let (l, r) = (inner[..i].trim(), inner[i + 1..].trim());
                if let Ok(c) = l.parse::<f64>() {
                    let (c2, rest) = factor(r);
                    return (c * c2, rest);
                }
                if let Ok(c) = r.parse::<f64>() {
                    let (c2, rest) = factor(l);
                    return (c * c2, rest);
                }
                return (1.0, norm.to_string());
            }
            _ => {}
        }
    }
    (1.0, norm.to_string())
}

/// Whether the parentheses of `s` are balanced and never close below zero.
fn balanced(s: &str) -> bool {
    let mut d = 0i32;
    for ch in s.chars() {
        match ch {
            '(' => d += 1,
            ')' => {
                d -= 1;
                if d < 0 {
                    return false;
                }
            }
            _ => {}
        }
    }
    d == 0
}

/// Validates an alphabet document on its own (for `POST /v1/alphabets`): syntax,
/// arity, unique names, α range and the independence of Def. 6.2.2. Identifiers
/// are checked against the model's state names, `t`, `time` and any name that
/// could be a sensor or signal (those are checked again when a mission uses it).
pub fn validate_alphabet(doc: &AlphabetDoc) -> Result<(), ValidationErrors> {
    let mut errs = Errors::default();
    let Some(model) = build_model(&mut errs, "model", &doc.model) else {
        return finish(errs, ());
    };
    let mut scope = Scope::new();
    for s in &model.state {
        scope.add(s);
    }
    scope.add("t");
    scope.add("time");
    for a in &doc.atoms {
        let srcs = a.u.iter().chain(a.xi.iter());
        for src in srcs {
            if let Ok(ids) = crate::expr::identifiers(&src.to_source()) {
                for id in ids {
                    scope.add(&id);
                }
            }
        }
    }
    check_alpha_range(&mut errs, doc.alpha_range);
    if doc.atoms.is_empty() {
        errs.push("atoms", "an alphabet needs at least one atom");
    }
    build_atoms(&mut errs, "atoms", &doc.atoms, model.inputs.len(), &scope);
    finish(errs, ())
}

fn check_alpha_range(errs: &mut Errors, r: Option<[f64; 2]>) -> Option<(f64, f64)> {
    let [lo, hi] = r?;
    let ok =
        errs.finite("alphabet.alpha_range[0]", lo) & errs.finite("alphabet.alpha_range[1]", hi);
    if ok && lo > hi {
        errs.push(
            "alphabet.alpha_range",
            format!("lower bound {lo} is above upper bound {hi}"),
        );
    }
    Some((lo, hi))
}

#[cfg(test)]
mod tests {
    use super::factor;

    #[test]
    fn constant_factors_are_split_off() {
        assert_eq!(factor("(2 * x)"), (2.0, "x".into()));
        assert_eq!(factor("(x * 2)"), (2.0, "x".into()));
        assert_eq!(factor("(-(x * 3))"), (-3.0, "x".into()));
        assert_eq!(factor("(2 * (0.5 * (x + y)))"), (1.0, "(x + y)".into()));
        assert_eq!(factor("((0.5 * x) * y)"), (1.0, "((0.5 * x) * y)".into()));
        assert_eq!(factor("(x * y)"), (1.0, "(x * y)".into()));
        assert_eq!(factor("(x + 2)"), (1.0, "(x + 2)".into()));
        assert_eq!(factor("(a) * (b)"), (1.0, "(a) * (b)".into()));
    }
}
