//! `POST /v1/models/analyze` (docs/controllability.md): the rank of a model's
//! control Lie algebra, Prop. 6.4.1's simple alphabet for it and, with an
//! alphabet, the rank its atoms reach (§6.4).

use super::alphabet::validate_alphabet;
use super::robot::build_model;
use super::{finish, Errors, ValidationErrors};
use crate::expr::diff::{DiffError, Sym};
use crate::lie::{lie_rank, sample_states, Field, LieRank, ModelFields, RankError};
use crate::model::Model;
use mdle_wire::analyze::{Analysis, AnalyzeRequest};
use mdle_wire::doc::{AlphabetDoc, AtomDoc, ExprSrc, ModelDoc};
use mdle_wire::limits::{MAX_COORD, MAX_STATE};

/// Analyses a model (and an alphabet for it). Errors name the field: an
/// expression that cannot be differentiated (`model.g[0][2]`), a wrong `at`
/// length, an atom reading something else than the state, a state where the
/// fields are not finite.
pub fn analyze(req: &AnalyzeRequest) -> Result<Analysis, ValidationErrors> {
    let mut errs = Errors::default();
    let Some(model) = build_model(&mut errs, "model", &req.model) else {
        return Err(ValidationErrors(errs.0));
    };
    let n = model.dim();
    if n > MAX_STATE {
        errs.push("model.state", format!("at most {MAX_STATE} states"));
    }
    if let Some(at) = &req.at {
        if at.len() != n {
            errs.push(
                "at",
                format!(
                    "needs one value per state ({n}: {}), got {}",
                    model.state.join(", "),
                    at.len()
                ),
            );
        }
        for (i, v) in at.iter().enumerate() {
            errs.range(&format!("at[{i}]"), *v, -MAX_COORD, MAX_COORD, false);
        }
    }
    let fields = match ModelFields::of(&model) {
        Ok(f) => Some(f),
        Err(list) => {
            for (path, e) in list {
                errs.push(format!("model.{path}"), e.to_string());
            }
            None
        }
    };
    let atoms = match (&req.alphabet, &fields) {
        (Some(a), Some(fields)) => atom_fields(&mut errs, req, a, fields),
        _ => Vec::new(),
    };
    let Some(fields) = fields else {
        return Err(ValidationErrors(errs.0));
    };
    if !errs.0.is_empty() {
        return Err(ValidationErrors(errs.0));
    }
    let states = match &req.at {
        Some(at) => vec![at.clone()],
        None => sample_states(n),
    };
    let model_rank = rank(&mut errs, "model", &fields.generators(), n, &states);
    let alphabet_rank = match &req.alphabet {
        Some(_) => {
            let mut gens = atoms;
            gens.extend(fields.drift.clone());
            rank(&mut errs, "alphabet", &gens, n, &states)
        }
        None => None,
    };
    let Some(r) = model_rank else {
        return Err(ValidationErrors(errs.0));
    };
    if req.alphabet.is_some() && alphabet_rank.is_none() {
        return Err(ValidationErrors(errs.0));
    }
    let drift_free = fields.drift.is_none();
    let mut notes = Vec::new();
    if !drift_free {
        notes.push(format!(
            "the model has drift (f ≠ 0): {} is the rank of its accessibility algebra (f, the b_i and their brackets), which does not decide controllability; Chow's theorem is about drift-free models",
            r.rank
        ));
    } else if r.rank < n {
        notes.push(format!(
            "the fields and their brackets span {} of the {n} directions at {:?}: the rank condition of Chow's theorem fails, and no alphabet steers this model to every state",
            r.rank, r.at
        ));
    }
    if let Some(cut) = &r.cut {
        notes.push(format!("{cut}: the rank may be higher"));
    }
    if let Some(a) = &alphabet_rank {
        if a.rank < n {
            notes.push(format!(
                "the alphabet's atoms reach rank {} of {n} (by {}): they cannot steer the model to every state{}",
                a.rank,
                a.brackets.join(", "),
                if drift_free && r.rank == n {
                    "; the simple alphabet of Prop. 6.4.1 can"
                } else {
                    ""
                }
            ));
        }
        if let Some(cut) = &a.cut {
            notes.push(format!("alphabet: {cut}: its rank may be higher"));
        }
    }
    finish(
        errs,
        Analysis {
            dimension: n,
            drift_free,
            rank: r.rank,
            controllable: drift_free.then_some(r.rank == n),
            brackets: r.brackets,
            at: r.at,
            alphabet: simple_alphabet(&req.model, &model),
            message: (!notes.is_empty()).then(|| notes.join("; ")),
            alphabet_steers: alphabet_rank
                .as_ref()
                .filter(|_| drift_free)
                .map(|a| a.rank == n),
            alphabet_rank: alphabet_rank.as_ref().map(|a| a.rank),
            alphabet_brackets: alphabet_rank.map(|a| a.brackets),
        },
    )
}

/// Why a stored alphabet cannot steer its model to every state: its atoms'
/// rank short of n (drift-free models only), or None — also when its atoms
/// cannot be analysed (they read sensors or signals, the model has a jump).
pub fn steering_warning(doc: &AlphabetDoc) -> Option<String> {
    let a = analyze(&AnalyzeRequest {
        model: doc.model.clone(),
        at: None,
        alphabet: Some(doc.clone()),
    })
    .ok()?;
    let rank = a.alphabet_rank?;
    (a.alphabet_steers == Some(false)).then(|| {
        format!(
            "the atoms reach rank {rank} of {} (by {}): this alphabet cannot steer its model to every state{} (docs/controllability.md)",
            a.dimension,
            a.alphabet_brackets.unwrap_or_default().join(", "),
            if a.controllable == Some(true) {
                "; the model's own rank is full, so another alphabet can"
            } else {
                ""
            }
        )
    })
}

/// The rank, or an error at `at` (given) or `path` (nowhere finite).
fn rank(
    errs: &mut Errors,
    path: &str,
    gens: &[Field],
    n: usize,
    states: &[Vec<f64>],
) -> Option<LieRank> {
    match lie_rank(gens, n, states) {
        Ok(r) => Some(r),
        Err(e @ RankError::NotFinite { .. }) => {
            errs.push("at", format!("{path}: {e}"));
            None
        }
        Err(e @ RankError::NowhereFinite) => {
            errs.push(path, e.to_string());
            None
        }
    }
}

/// The direction each atom drives, `G(x)·u(x)` with its `u` as written, named
/// after the atom; the alphabet checked as `POST /v1/alphabets` does, and for
/// this model.
fn atom_fields(
    errs: &mut Errors,
    req: &AnalyzeRequest,
    a: &AlphabetDoc,
    fields: &ModelFields,
) -> Vec<Field> {
    if a.model != req.model {
        errs.push("alphabet.model", "the alphabet is for another model");
        return Vec::new();
    }
    if let Err(e) = validate_alphabet(a) {
        for v in e.0 {
            errs.push(format!("alphabet.{}", v.path), v.message);
        }
        return Vec::new();
    }
    let mut out = Vec::new();
    for (i, atom) in a.atoms.iter().enumerate() {
        let mut u = Vec::new();
        for (k, src) in atom.u.iter().enumerate() {
            match Sym::parse(&src.to_source(), &fields.scope) {
                Ok(s) => u.push(s),
                Err(DiffError::Syntax(e)) => errs.push(
                    format!("alphabet.atoms[{i}].u[{k}]"),
                    format!("{e}: the direction an atom drives is analysed as a function of the state alone"),
                ),
                Err(e) => errs.push(format!("alphabet.atoms[{i}].u[{k}]"), e.to_string()),
            }
        }
        if u.len() == atom.u.len() {
            out.push(fields.driven(atom.name.clone(), &u));
        }
    }
    out
}

/// Prop. 6.4.1's simple alphabet: atoms `(U_i, 1, 1)`, `U_i` the i-th unit
/// input, named after the input (or `u1`, `u2`, … when two inputs share a name).
pub fn simple_alphabet(doc: &ModelDoc, model: &Model) -> AlphabetDoc {
    let m = model.inputs.len();
    let distinct = (0..m).all(|i| !model.inputs[..i].contains(&model.inputs[i]));
    let atoms = (0..m)
        .map(|i| AtomDoc {
            name: if distinct {
                model.inputs[i].clone()
            } else {
                format!("u{}", i + 1)
            },
            description: Some(format!(
                "U_{} = e_{}: input `{}` at 1, the others at 0",
                i + 1,
                i + 1,
                model.inputs[i]
            )),
            u: (0..m)
                .map(|k| ExprSrc::Number(if k == i { 1.0 } else { 0.0 }))
                .collect(),
            xi: Some(ExprSrc::Text("true".into())),
            t: 1.0,
        })
        .collect();
    AlphabetDoc {
        name: "simple".into(),
        description: Some(
            "Prop. 6.4.1: one atom (U_i, 1, 1) per input, U_i the unit vector".into(),
        ),
        model: doc.clone(),
        atoms,
        alpha_range: None,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use serde_json::json;

    fn req(v: serde_json::Value) -> AnalyzeRequest {
        serde_json::from_value(v).unwrap()
    }

    fn ok(v: serde_json::Value) -> Analysis {
        analyze(&req(v)).unwrap_or_else(|e| panic!("{e}"))
    }

    fn err(v: serde_json::Value) -> ValidationErrors {
        analyze(&req(v)).unwrap_err()
    }

    #[test]
    fn the_unicycle_is_controllable_by_its_bracket() {
        let a = ok(json!({"model": "unicycle"}));
        assert_eq!((a.dimension, a.rank), (3, 3));
        assert!(a.drift_free);
        assert_eq!(a.controllable, Some(true));
        assert_eq!(a.brackets, ["b1", "b2", "[b1,b2]"]);
        assert_eq!(a.message, None);
        let names: Vec<&str> = a.alphabet.atoms.iter().map(|x| x.name.as_str()).collect();
        assert_eq!(names, ["v", "omega"]);
        validate_alphabet(&a.alphabet).unwrap();
        assert!(crate::bounds::check_alphabet(&a.alphabet).is_empty());
    }

    #[test]
    fn point2d_has_rank_2_without_brackets() {
        let a = ok(json!({"model": "point2d", "at": [3, 4]}));
        assert_eq!((a.rank, a.controllable), (2, Some(true)));
        assert_eq!(a.brackets, ["b1", "b2"]);
        assert_eq!(a.at, [3.0, 4.0]);
    }

    #[test]
    fn one_input_on_x_and_y_has_rank_1() {
        let a = ok(json!({"model": {"state": ["x", "y"], "inputs": ["u"], "g": [["1", "1"]]}}));
        assert_eq!((a.rank, a.controllable), (1, Some(false)));
        assert!(a.message.unwrap().contains("1 of the 2 directions"));
    }

    #[test]
    fn drift_answers_null_with_the_accessibility_rank() {
        // A double integrator x'' = u (x' = v, v' = u) with y' = w, at rest
        // (v = 0, so f = 0 there): [b1, f] = Df·b1 − Db1·f = (1, 0, 0).
        let a = ok(
            json!({"model": {"state": ["x", "y", "v"], "inputs": ["u", "w"],
            "f": ["v", "0", "0"], "g": [["0", "0", "1"], ["0", "1", "0"]]}, "at": [0.5, 0.5, 0]}),
        );
        assert!(!a.drift_free);
        assert_eq!(a.controllable, None);
        assert_eq!(a.rank, 3);
        assert!(a.message.unwrap().contains("accessibility"));
        assert_eq!(a.brackets, ["b1", "b2", "[b1,f]"]);
    }

    #[test]
    fn an_alphabet_with_only_forward_does_not_steer_a_unicycle() {
        let a = ok(
            json!({"model": "unicycle", "alphabet": {"name": "fwd", "model": "unicycle",
            "atoms": [{"name": "forward", "u": [1, 0], "t": 1}]}}),
        );
        assert_eq!(a.rank, 3);
        assert_eq!(a.alphabet_rank, Some(1));
        assert_eq!(a.alphabet_steers, Some(false));
        assert_eq!(
            a.alphabet_brackets.as_deref(),
            Some(&["forward".to_string()][..])
        );
        assert!(a.message.unwrap().contains("rank 1 of 3"));
        let b = ok(
            json!({"model": "unicycle", "alphabet": {"name": "s", "model": "unicycle",
            "atoms": [{"name": "move", "u": [1, 0], "t": 1}, {"name": "turn", "u": [0, 1], "t": 1}]}}),
        );
        assert_eq!((b.alphabet_rank, b.alphabet_steers), (Some(3), Some(true)));
        assert_eq!(
            b.alphabet_brackets.unwrap(),
            ["move", "turn", "[move,turn]"]
        );
        // An atom that turns while it moves (u = (1, 1)) alone: rank 1.
        let c = ok(
            json!({"model": "unicycle", "alphabet": {"name": "s", "model": "unicycle",
            "atoms": [{"name": "arc", "u": [1, 1], "t": 1}]}}),
        );
        assert_eq!(c.alphabet_rank, Some(1));
    }

    #[test]
    fn the_simple_alphabet_steers_what_is_controllable() {
        let car = json!({"state": ["x", "y", "theta", "phi"], "inputs": ["v", "w"],
            "g": [["cos(theta)", "sin(theta)", "tan(phi)/2.5", "0"], ["0", "0", "0", "1"]]});
        let a = ok(json!({"model": car}));
        assert_eq!(a.rank, 4);
        let b = ok(json!({"model": car, "alphabet": a.alphabet}));
        assert_eq!(b.alphabet_steers, Some(true));
    }

    /// The model of the benchmark (benches/engine.rs): 6 states, 3 inputs,
    /// rank 6 at depth 3: [b1,b2] = (sin θ, −cos θ, 0, 0, 0, 0) is the
    /// unicycle's sideways direction, [b1,b3] = (0, 0, 0, 0, −cos φ, 0),
    /// [b1,[b1,b2]] = 0 (neither moves what the other reads), and
    /// [b2,[b1,b2]] = ∂[b1,b2]/∂θ = (cos θ, sin θ, 0, 0, 0, 0) = b1 − (0, 0, 0, 0, sin φ, z)
    /// brings the sixth direction.
    #[test]
    fn six_states_three_inputs() {
        let a = ok(six_states_three_inputs_model());
        assert_eq!((a.rank, a.controllable), (6, Some(true)));
        assert_eq!(
            a.brackets,
            ["b1", "b2", "b3", "[b1,b2]", "[b1,b3]", "[b2,[b1,b2]]"]
        );
    }

    pub(crate) fn six_states_three_inputs_model() -> serde_json::Value {
        json!({"model": {"state": ["x", "y", "theta", "phi", "z", "w"], "inputs": ["v", "omega", "s"],
            "g": [["cos(theta)", "sin(theta)", "0", "0", "sin(phi)", "z"],
                  ["0", "0", "1", "0", "0", "0"],
                  ["0", "0", "0", "1", "0", "0"]]}})
    }

    #[test]
    fn a_warning_names_the_rank_an_alphabet_reaches() {
        let doc = |atoms: serde_json::Value| -> AlphabetDoc {
            serde_json::from_value(json!({"name": "a", "model": "unicycle", "atoms": atoms}))
                .unwrap()
        };
        let w = steering_warning(&doc(json!([{"name": "forward", "u": [1, 0], "t": 1}])));
        assert!(w.unwrap().contains("rank 1 of 3 (by forward)"));
        let both =
            json!([{"name": "move", "u": [1, 0], "t": 1}, {"name": "turn", "u": [0, 1], "t": 1}]);
        assert_eq!(steering_warning(&doc(both)), None);
        // Atoms reading a sensor: not analysed, no warning.
        let sensed = json!([{"name": "f", "u": ["range", 0], "xi": "range > 1", "t": 1}]);
        assert_eq!(steering_warning(&doc(sensed)), None);
    }

    #[test]
    fn bad_inputs_name_the_field() {
        let e =
            err(json!({"model": {"state": ["x", "y"], "inputs": ["u"], "g": [["1", "floor(y)"]]}}));
        assert_eq!(e.0[0].path, "model.g[0][1]");
        assert!(
            e.0[0].message.contains("`floor` cannot be differentiated"),
            "{e}"
        );
        let e = err(json!({"model": "unicycle", "at": [1, 2]}));
        assert_eq!(e.0[0].path, "at");
        assert!(e.0[0].message.contains("3: x, y, theta"), "{e}");
        let e = err(
            json!({"model": "unicycle", "alphabet": {"name": "a", "model": "point2d",
            "atoms": [{"name": "m", "u": [1, 0], "t": 1}]}}),
        );
        assert_eq!(e.0[0].path, "alphabet.model");
        let e = err(
            json!({"model": "unicycle", "alphabet": {"name": "a", "model": "unicycle",
            "atoms": [{"name": "m", "u": ["range", 0], "t": 1}]}}),
        );
        assert_eq!(e.0[0].path, "alphabet.atoms[0].u[0]");
        let e = err(
            json!({"model": {"state": ["x", "y", "phi"], "inputs": ["u"],
            "g": [["1", "0", "1/phi"]]}, "at": [0, 0, 0]}),
        );
        assert_eq!(e.0[0].path, "at");
        assert!(e.0[0].message.contains("`b1` is not finite"), "{e}");
    }
}
