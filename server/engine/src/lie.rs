//! The control Lie algebra of a model (§6.4, Prop. 6.4.1; docs/controllability.md).
//!
//! For a drift-free model `x' = Σ b_i(x) u_i` (eq. 9), Chow's theorem: when the
//! fields `b_i` and their iterated Lie brackets span `R^n` the model is
//! controllable, and the simple alphabet of Prop. 6.4.1 steers it.
//!
//! - [`Field`]: a vector field as exact terms ([`Sym`]), its Jacobian;
//! - [`bracket`]: `[X, Y] = DY·X − DX·Y`;
//! - [`lie_rank`]: the rank of the span of the fields and their brackets up
//!   to depth n, at given states, the least over them, and the brackets that
//!   reach it in the order chosen;
//! - [`sample_states`]: the states used when no state is given.
//!
//! The rank at a state is numerical, and sound about rounding:
//! - a component `v` of a field or bracket counts as zero when
//!   `|v| <= ZERO_TOL · μ`, where μ is the running error scale of its evaluation
//!   ([`Sym::eval_scaled`]): its rounding error is a small multiple of `ε μ`,
//!   ε = 2.2e-16, so the test depends neither on the units of the state nor on
//!   the scale of the fields (a unicycle driven in km/s has rank 3 too);
//! - each remaining column is scaled to unit length, and the rank is the number
//!   of singular values (SVD) above `RANK_TOL` times the largest: two directions
//!   within 1e-6 rad of each other count as one.

use crate::expr::diff::{DiffError, Sym};
use crate::expr::{Expr, Scope};
use crate::model::{Dynamics, Model};
use nalgebra::{DMatrix, DVector};

/// A component of a field at a state is zero when `|v| <= ZERO_TOL · μ`
/// (μ: the running error scale of its evaluation).
pub const ZERO_TOL: f64 = 1e-9;
/// A singular value of the unit columns counts when above `RANK_TOL` times the largest.
pub const RANK_TOL: f64 = 1e-6;
/// States sampled when none is given (see [`sample_states`]).
pub const SAMPLE_STATES: usize = 8;
/// Most fields and brackets computed in one search.
pub const MAX_BRACKETS: usize = 2000;
/// Largest bracket, in nodes of its terms (shared subterms counted each time read).
pub const MAX_BRACKET_SIZE: u64 = 4_000_000;
/// Most work of one search, in nodes of terms built or evaluated (about a
/// second): bounds the time of any request.
pub const MAX_WORK: u64 = 100_000_000;

/// A vector field as exact terms over the state slots, with its name
/// (`b1`, `[b1,b2]`, an atom's name).
#[derive(Clone, Debug)]
pub struct Field {
    /// `b1`, `f`, `[b1,[b1,b2]]`.
    pub name: String,
    /// One term per state.
    pub components: Vec<Sym>,
}

impl Field {
    /// A named field.
    pub fn new(name: impl Into<String>, components: Vec<Sym>) -> Field {
        Field {
            name: name.into(),
            components,
        }
    }

    /// The Jacobian: `jacobian()[k][j] = ∂X_k/∂x_j`.
    pub fn jacobian(&self) -> Vec<Vec<Sym>> {
        let n = self.components.len();
        self.components
            .iter()
            .map(|c| (0..n).map(|j| c.derivative(j)).collect())
            .collect()
    }

    /// Whether every component is the number 0.
    pub fn is_zero(&self) -> bool {
        self.components.iter().all(Sym::is_zero)
    }

    /// The cost of one evaluation, in nodes.
    pub fn size(&self) -> u64 {
        self.components
            .iter()
            .fold(0u64, |s, c| s.saturating_add(c.size()))
    }

    /// The values at `x`.
    pub fn at(&self, x: &[f64]) -> Vec<f64> {
        self.components.iter().map(|c| c.eval(x)).collect()
    }

    /// The unit direction at `x`, rounding noise set to zero (`Some(None)`:
    /// the field vanishes at `x`); `None` when a component is not finite.
    fn direction(&self, x: &[f64]) -> Option<Option<DVector<f64>>> {
        let mut v = DVector::zeros(self.components.len());
        for (k, c) in self.components.iter().enumerate() {
            let (value, mu) = c.eval_scaled(x);
            if !value.is_finite() || !mu.is_finite() {
                return None;
            }
            if value.abs() > ZERO_TOL * mu {
                v[k] = value;
            }
        }
        let norm = v.norm();
        Some((norm > 0.0).then(|| v / norm))
    }
}

/// The Lie bracket `[X, Y] = DY·X − DX·Y`, named `[X,Y]`.
pub fn bracket(x: &Field, y: &Field) -> Field {
    bracket_of(x, &x.jacobian(), y, &y.jacobian())
}

/// [`bracket`] with the Jacobians already computed.
fn bracket_of(x: &Field, dx: &[Vec<Sym>], y: &Field, dy: &[Vec<Sym>]) -> Field {
    let n = x.components.len();
    let components = (0..n)
        .map(|k| {
            let mut acc = Sym::num(0.0);
            for j in 0..n {
                acc = acc
                    .add(&dy[k][j].mul(&x.components[j]))
                    .sub(&dx[k][j].mul(&y.components[j]));
            }
            acc
        })
        .collect();
    Field::new(format!("[{},{}]", x.name, y.name), components)
}

/// The states used when none is given: [`SAMPLE_STATES`] fixed, generic states
/// in (−1, 1)^n, component j of state s being
/// `2 frac(0.5 + (s+1) φ + (j+1) (√2 − 1)) − 1`, φ = 0.618… (a Weyl sequence:
/// no component is 0, ±π/2 or equal to another by construction).
pub fn sample_states(n: usize) -> Vec<Vec<f64>> {
    const PHI: f64 = 0.618_033_988_749_894_9;
    const SQRT2_1: f64 = std::f64::consts::SQRT_2 - 1.0;
    (0..SAMPLE_STATES)
        .map(|s| {
            (0..n)
                .map(|j| {
                    let t = 0.5 + (s + 1) as f64 * PHI + (j + 1) as f64 * SQRT2_1;
                    2.0 * t.fract() - 1.0
                })
                .collect()
        })
        .collect()
}

/// A model's vector fields as exact terms (eq. 1): the drift `f` (None when
/// zero) and one field `b_i` per input.
#[derive(Clone, Debug)]
pub struct ModelFields {
    /// `f`, when the model has drift.
    pub drift: Option<Field>,
    /// `b1`, `b2`, … in input order.
    pub inputs: Vec<Field>,
    /// The state names (the scope of the terms).
    pub scope: Scope,
}

impl ModelFields {
    /// The fields of `model`; a custom model's expressions that cannot be
    /// differentiated are listed with their path (`f[k]`, `g[i][k]`).
    pub fn of(model: &Model) -> Result<ModelFields, Vec<(String, DiffError)>> {
        let scope: Scope = model.state.iter().collect();
        let parse = |src: &str| Sym::parse(src, &scope);
        let field = |name: String, srcs: &[&str]| {
            let c = srcs.iter().map(|s| parse(s)).collect::<Result<Vec<_>, _>>();
            c.map(|c| Field::new(name, c))
        };
        let built_in = |g: &[&[&str]]| -> ModelFields {
            let inputs = g
                .iter()
                .enumerate()
                .filter_map(|(i, c)| field(format!("b{}", i + 1), c).ok())
                .collect();
            ModelFields {
                drift: None,
                inputs,
                scope: scope.clone(),
            }
        };
        match &model.dynamics {
            Dynamics::Unicycle => Ok(built_in(&[
                &["cos(theta)", "sin(theta)", "0"],
                &["0", "0", "1"],
            ])),
            Dynamics::Point2d => Ok(built_in(&[&["1", "0"], &["0", "1"]])),
            Dynamics::Custom { f, g } => {
                let mut errs = Vec::new();
                let mut terms = |path: &dyn Fn(usize) -> String, exprs: &[Expr]| -> Vec<Sym> {
                    let mut out = Vec::new();
                    for (k, e) in exprs.iter().enumerate() {
                        match Sym::of(e, &scope) {
                            Ok(s) => out.push(s),
                            Err(e) => errs.push((path(k), e)),
                        }
                    }
                    out
                };
                let drift = match f {
                    Some(f) if !model.drift_free() => {
                        Some(Field::new("f", terms(&|k| format!("f[{k}]"), f)))
                    }
                    _ => None,
                };
                let inputs: Vec<Field> = g
                    .iter()
                    .enumerate()
                    .map(|(i, gi)| {
                        Field::new(
                            format!("b{}", i + 1),
                            terms(&|k| format!("g[{i}][{k}]"), gi),
                        )
                    })
                    .collect();
                if errs.is_empty() {
                    Ok(ModelFields {
                        drift,
                        inputs,
                        scope: scope.clone(),
                    })
                } else {
                    Err(errs)
                }
            }
        }
    }

    /// The generators of the control Lie algebra: the `b_i`, then `f` when
    /// there is drift (the accessibility algebra).
    pub fn generators(&self) -> Vec<Field> {
        self.inputs.iter().chain(&self.drift).cloned().collect()
    }

    /// The direction an input `u(x)` drives, `G(x)·u(x) = Σ_i b_i(x) u_i(x)`.
    pub fn driven(&self, name: impl Into<String>, u: &[Sym]) -> Field {
        let n = self.scope.len();
        let components = (0..n)
            .map(|k| {
                self.inputs
                    .iter()
                    .zip(u)
                    .fold(Sym::num(0.0), |acc, (b, ui)| {
                        acc.add(&b.components[k].mul(ui))
                    })
            })
            .collect();
        Field::new(name, components)
    }
}

/// What [`lie_rank`] found.
#[derive(Clone, Debug, PartialEq)]
pub struct LieRank {
    /// The least rank over the states.
    pub rank: usize,
    /// The fields and brackets that reach it at [`LieRank::at`], in the order chosen.
    pub brackets: Vec<String>,
    /// The state where the least rank was found.
    pub at: Vec<f64>,
    /// The deepest bracket computed.
    pub depth: usize,
    /// Why the search stopped short of depth n without full rank (a cap), if it did.
    pub cut: Option<String>,
}

/// Why no rank could be computed.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum RankError {
    /// A field or bracket is not finite at the given state.
    #[error("`{field}` is not finite at this state")]
    NotFinite {
        /// The field or bracket.
        field: String,
    },
    /// The fields are not finite at any sample state.
    #[error(
        "the fields or their brackets are not finite at any of the {SAMPLE_STATES} sample states"
    )]
    NowhereFinite,
}

/// The rank of the span of `generators` (fields over `n` states) and their
/// iterated brackets up to depth n, the least over `states` (a state where a
/// field is not finite is skipped, unless it is the only one: then it is an
/// error), and the fields that reach it, chosen greedily in the order
/// generated: the generators, then the brackets `[X_i, B]` of depth k + 1
/// for every generator `X_i` and every bracket `B` of depth k (depth 2: `i < j`
/// only), brackets that are identically zero skipped. The search stops at full
/// rank at every state, at depth n, or at a cap ([`MAX_BRACKETS`],
/// [`MAX_BRACKET_SIZE`], [`MAX_WORK`], then said in [`LieRank::cut`]).
pub fn lie_rank(generators: &[Field], n: usize, states: &[Vec<f64>]) -> Result<LieRank, RankError> {
    let strict = states.len() == 1;
    let mut fields: Vec<Field> = generators.to_vec();
    // Per state still in use: (state, unit columns of fields[..]).
    let mut cols: Vec<(&Vec<f64>, Columns)> = states.iter().map(|s| (s, Vec::new())).collect();
    let mut level: Vec<usize> = (0..fields.len()).collect();
    let mut depth = 1;
    let mut cut = None;
    let mut evaluated = 0;
    let generator_jacobians: Vec<Vec<Vec<Sym>>> = generators.iter().map(Field::jacobian).collect();
    let mut work: u64 = generators
        .iter()
        .map(|g| g.size() * (n as u64 + states.len() as u64))
        .sum();
    loop {
        // Evaluate the fields new since the last round at every state.
        let mut keep = Vec::with_capacity(cols.len());
        for (state, c) in cols {
            let mut ok = true;
            let mut c = c;
            for f in &fields[evaluated..] {
                match f.direction(state) {
                    Some(d) => c.push(d),
                    None if strict => {
                        return Err(RankError::NotFinite {
                            field: f.name.clone(),
                        })
                    }
                    None => {
                        ok = false;
                        break;
                    }
                }
            }
            if ok {
                keep.push((state, c));
            }
        }
        cols = keep;
        if cols.is_empty() {
            return Err(RankError::NowhereFinite);
        }
        evaluated = fields.len();
        let least = cols.iter().map(|(_, c)| chosen(c, n).len()).min();
        if least == Some(n) || depth >= n {
            break;
        }
        let mut next = Vec::new();
        'gen: for &b in &level {
            let db = fields[b].jacobian();
            work = work.saturating_add(n as u64 * fields[b].size());
            for (i, x) in generators.iter().enumerate() {
                if depth == 1 && i >= b {
                    continue;
                }
                if fields.len() + next.len() >= MAX_BRACKETS {
                    cut = Some(format!(
                        "the search stopped at depth {depth}: more than {MAX_BRACKETS} brackets"
                    ));
                    break 'gen;
                }
                if work > MAX_WORK {
                    cut = Some(format!(
                        "the search stopped at depth {depth}: more than {MAX_WORK} terms evaluated"
                    ));
                    break 'gen;
                }
                let c = bracket_of(x, &generator_jacobians[i], &fields[b], &db);
                work = work.saturating_add(c.size().saturating_mul(cols.len() as u64 + 1));
                if c.is_zero() {
                    continue;
                }
                if c.size() > MAX_BRACKET_SIZE {
                    cut = Some(format!(
                        "the search stopped at depth {depth}: `{}` is larger than {MAX_BRACKET_SIZE} terms",
                        c.name
                    ));
                    break 'gen;
                }
                next.push(c);
            }
        }
        if next.is_empty() {
            break;
        }
        let start = fields.len();
        fields.extend(next);
        level = (start..fields.len()).collect();
        depth += 1;
        if cut.is_some() {
            // Evaluate what was built, then stop.
            for (state, c) in &mut cols {
                for f in &fields[evaluated..] {
                    c.push(f.direction(state).unwrap_or(None));
                }
            }
            break;
        }
    }
    let (at, best) = cols
        .iter()
        .map(|(s, c)| (s, chosen(c, n)))
        .min_by_key(|(_, ch)| ch.len())
        .ok_or(RankError::NowhereFinite)?;
    Ok(LieRank {
        rank: best.len(),
        brackets: best.iter().map(|&i| fields[i].name.clone()).collect(),
        at: at.to_vec(),
        depth,
        cut,
    })
}

/// The unit direction of each field at one state (`None`: zero there).
type Columns = Vec<Option<DVector<f64>>>;

/// The columns chosen greedily, each kept when it raises the rank.
fn chosen(cols: &[Option<DVector<f64>>], n: usize) -> Vec<usize> {
    let mut kept: Vec<DVector<f64>> = Vec::new();
    let mut out = Vec::new();
    for (i, c) in cols.iter().enumerate() {
        if kept.len() == n {
            break;
        }
        let Some(c) = c else { continue };
        kept.push(c.clone());
        if rank(&kept) == kept.len() {
            out.push(i);
        } else {
            kept.pop();
        }
    }
    out
}

/// The numerical rank of unit columns.
fn rank(cols: &[DVector<f64>]) -> usize {
    let m = DMatrix::from_columns(cols);
    let sv = m.svd(false, false).singular_values;
    let top = sv.max();
    sv.iter().filter(|&&s| s > RANK_TOL * top).count()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn field(name: &str, state: &[&str], src: &[&str]) -> Field {
        let scope: Scope = state.iter().collect();
        Field::new(
            name,
            src.iter()
                .map(|s| Sym::parse(s, &scope).unwrap_or_else(|e| panic!("{e}")))
                .collect(),
        )
    }

    const UNI: &[&str] = &["x", "y", "theta"];

    fn unicycle() -> Vec<Field> {
        vec![
            field("b1", UNI, &["cos(theta)", "sin(theta)", "0"]),
            field("b2", UNI, &["0", "0", "1"]),
        ]
    }

    #[track_caller]
    fn close(a: &[f64], b: &[f64]) {
        for (x, y) in a.iter().zip(b) {
            assert!((x - y).abs() < 1e-14, "{a:?} != {b:?}");
        }
    }

    /// By hand: Db2 = 0 and ∂b1/∂θ = (−sin θ, cos θ, 0), so
    /// [b1, b2] = Db2·b1 − Db1·b2 = (sin θ, −cos θ, 0).
    #[test]
    fn the_unicycle_bracket_by_hand() {
        let [b1, b2] = <[Field; 2]>::try_from(unicycle()).unwrap();
        let c = bracket(&b1, &b2);
        assert_eq!(c.name, "[b1,b2]");
        for th in [0.0, 0.7, -2.0, 3.0] {
            let s = [1.0, 2.0, th];
            close(&c.at(&s), &[th.sin(), -th.cos(), 0.0]);
            close(&bracket(&b2, &b1).at(&s), &[-th.sin(), th.cos(), 0.0]);
        }
        // Jacobian of b1: only the θ column is non-zero.
        let j = b1.jacobian();
        assert!(j[0][0].is_zero() && j[0][1].is_zero() && j[2][2].is_zero());
        assert_eq!(j[0][2].eval(&[0.0, 0.0, 0.5]), -(0.5f64).sin());
        assert_eq!(j[1][2].eval(&[0.0, 0.0, 0.5]), (0.5f64).cos());
    }

    #[test]
    fn unicycle_has_rank_3() {
        let r = lie_rank(&unicycle(), 3, &sample_states(3)).unwrap();
        assert_eq!(r.rank, 3);
        assert_eq!(r.brackets, ["b1", "b2", "[b1,b2]"]);
        assert_eq!(r.cut, None);
        let r = lie_rank(&unicycle(), 3, &[vec![0.0, 0.0, std::f64::consts::PI]]).unwrap();
        assert_eq!(r.rank, 3);
    }

    #[test]
    fn point2d_has_rank_2() {
        let p = ["x", "y"];
        let g = [field("b1", &p, &["1", "0"]), field("b2", &p, &["0", "1"])];
        let r = lie_rank(&g, 2, &sample_states(2)).unwrap();
        assert_eq!((r.rank, r.brackets.len()), (2, 2));
    }

    /// The kinematic car (x, y, θ, φ), L = 2.5: [b1, b2] = −∂b1/∂φ =
    /// (0, 0, −sec²φ / L, 0); [b1, [b1, b2]] = (−sin θ, cos θ, 0, 0) sec²φ / L.
    #[test]
    fn the_car_has_rank_4_away_from_a_right_angle_of_the_wheels() {
        let s = ["x", "y", "theta", "phi"];
        let g = [
            field("b1", &s, &["cos(theta)", "sin(theta)", "tan(phi)/2.5", "0"]),
            field("b2", &s, &["0", "0", "0", "1"]),
        ];
        let (th, ph) = (0.3f64, 0.5f64);
        let sec2 = 1.0 / ph.cos().powi(2);
        let at = [1.0, -1.0, th, ph];
        let b12 = bracket(&g[0], &g[1]);
        close(&b12.at(&at), &[0.0, 0.0, -sec2 / 2.5, 0.0]);
        let b112 = bracket(&g[0], &b12);
        close(
            &b112.at(&at),
            &[-th.sin() * sec2 / 2.5, th.cos() * sec2 / 2.5, 0.0, 0.0],
        );
        let r = lie_rank(&g, 4, &sample_states(4)).unwrap();
        assert_eq!(r.rank, 4);
        assert_eq!(r.brackets, ["b1", "b2", "[b1,b2]", "[b1,[b1,b2]]"]);
        assert_eq!(r.depth, 3);
    }

    /// A trailer (x, y, θ0, θ1), hitch length 1: rank 4.
    #[test]
    fn a_trailer_has_rank_4() {
        let s = ["x", "y", "theta0", "theta1"];
        let g = [
            field(
                "b1",
                &s,
                &["cos(theta0)", "sin(theta0)", "0", "sin(theta0 - theta1)"],
            ),
            field("b2", &s, &["0", "0", "1", "0"]),
        ];
        let r = lie_rank(&g, 4, &sample_states(4)).unwrap();
        assert_eq!(r.rank, 4);
    }

    #[test]
    fn x_and_y_driven_by_one_input_have_rank_1() {
        let g = [field("b1", &["x", "y"], &["1", "1"])];
        let r = lie_rank(&g, 2, &sample_states(2)).unwrap();
        assert_eq!((r.rank, r.depth), (1, 1));
    }

    /// The rank does not depend on the units: a unicycle whose speeds are
    /// 1e-12 of the unit has rank 3 (a fixed absolute tolerance would see its
    /// bracket, 1e-24, as zero), and rounding noise is not a direction: with
    /// b2 = (0, 1, y ((3x + 0.7)² − 9x² − 4.2 x)) = (0, 1, 0.49 y),
    /// [b1, b2] = (0, 0, y (6 (3x + 0.7) − 18 x − 4.2)) is zero up to rounding.
    #[test]
    fn the_tolerance_follows_the_scale_of_the_fields() {
        let tiny = [
            field(
                "b1",
                UNI,
                &["1e-12 * cos(theta)", "1e-12 * sin(theta)", "0"],
            ),
            field("b2", UNI, &["0", "0", "1e-12"]),
        ];
        assert_eq!(lie_rank(&tiny, 3, &sample_states(3)).unwrap().rank, 3);
        let s = ["x", "y", "z"];
        let g = [
            field("b1", &s, &["1", "0", "0"]),
            field(
                "b2",
                &s,
                &["0", "1", "y * ((3 * x + 0.7)^2 - 9 * x^2 - 4.2 * x)"],
            ),
        ];
        let b12 = bracket(&g[0], &g[1]);
        let noisy: Vec<Vec<f64>> = sample_states(3)
            .into_iter()
            .filter(|x| b12.at(x)[2] != 0.0)
            .collect();
        assert!(!noisy.is_empty(), "the noise must be there to be tested");
        for x in noisy {
            let r = lie_rank(&g, 3, std::slice::from_ref(&x)).unwrap();
            assert_eq!(r.rank, 2, "at {x:?}: {:?}", b12.at(&x));
        }
    }

    #[test]
    fn a_singular_state_is_refused_when_it_is_the_only_one() {
        let s = ["x", "y", "theta", "phi"];
        let g = [
            field("b1", &s, &["cos(theta)", "sin(theta)", "1/phi", "0"]),
            field("b2", &s, &["0", "0", "0", "1"]),
        ];
        let e = lie_rank(&g, 4, &[vec![0.0, 0.0, 0.0, 0.0]]).unwrap_err();
        assert_eq!(e, RankError::NotFinite { field: "b1".into() });
    }

    /// Fields that stay in the (x, y) plane of a 12-state model: the search
    /// cannot reach rank 12 and would go to depth 12 with 6^k brackets; a
    /// cap stops it, and says so.
    #[test]
    fn a_deep_search_is_cut_and_says_so() {
        let names: Vec<String> = ["x", "y"]
            .into_iter()
            .map(String::from)
            .chain((2..12).map(|k| format!("s{k}")))
            .collect();
        let state: Vec<&str> = names.iter().map(String::as_str).collect();
        let g: Vec<Field> = (0..6)
            .map(|i| {
                let mut c = vec![format!("sin(x + {i} * y)"), format!("cos(x * y + {i})")];
                c.extend((2..12).map(|_| "0".to_string()));
                let c: Vec<&str> = c.iter().map(String::as_str).collect();
                field(&format!("b{}", i + 1), &state, &c)
            })
            .collect();
        let t = std::time::Instant::now();
        let r = lie_rank(&g, 12, &sample_states(12)).unwrap();
        assert_eq!(r.rank, 2);
        assert!(r.cut.is_some(), "{r:?}");
        assert!(t.elapsed().as_secs() < 30, "{:?}", t.elapsed());
    }

    proptest::proptest! {
        /// `[X, Y] = DY·X − DX·Y` against central differences of the fields,
        /// for the car's and the trailer's fields at random states.
        #[test]
        fn brackets_agree_with_finite_differences(
            x in -2.0f64..2.0, y in -2.0f64..2.0, a in -3.0f64..3.0, b in -1.2f64..1.2,
        ) {
            let s = ["x", "y", "theta", "phi"];
            let pairs = [
                (
                    field("b1", &s, &["cos(theta)", "sin(theta)", "tan(phi)/2.5", "0"]),
                    field("b2", &s, &["0", "0", "0", "1"]),
                ),
                (
                    field("b1", &s, &["cos(theta)", "sin(theta)", "0", "sin(theta - phi)"]),
                    field("b2", &s, &["x * y", "0", "1", "exp(-x)"]),
                ),
            ];
            let at = [x, y, a, b];
            let h = 1e-6;
            let jac_fd = |f: &Field| -> Vec<Vec<f64>> {
                let mut out = vec![vec![0.0; 4]; 4];
                for j in 0..4 {
                    let (mut p, mut m) = (at, at);
                    p[j] += h;
                    m[j] -= h;
                    let (fp, fm) = (f.at(&p), f.at(&m));
                    for k in 0..4 {
                        out[k][j] = (fp[k] - fm[k]) / (2.0 * h);
                    }
                }
                out
            };
            for (f, g) in &pairs {
                let (df, dg, fv, gv) = (jac_fd(f), jac_fd(g), f.at(&at), g.at(&at));
                let exact = bracket(f, g).at(&at);
                for k in 0..4 {
                    let fd: f64 = (0..4).map(|j| dg[k][j] * fv[j] - df[k][j] * gv[j]).sum();
                    proptest::prop_assert!(
                        (fd - exact[k]).abs() <= 1e-5 * exact[k].abs().max(1.0),
                        "component {k}: {} vs {fd}", exact[k]
                    );
                }
            }
        }
    }

    /// docs/controllability.md states the numbers of this module.
    #[test]
    fn the_docs_state_the_tolerances_and_caps() {
        let doc = include_str!("../../../docs/controllability.md");
        let spaced = |n: u64| {
            let s = n.to_string();
            let mut out = String::new();
            for (i, c) in s.chars().enumerate() {
                if i > 0 && (s.len() - i).is_multiple_of(3) {
                    out.push(' ');
                }
                out.push(c);
            }
            out
        };
        for text in [
            format!("`|v| ≤ {ZERO_TOL:e} μ`"),
            format!("above {RANK_TOL:e}\ntimes the largest"),
            format!("{MAX_BRACKETS} brackets"),
            format!("{} terms", spaced(MAX_BRACKET_SIZE)),
            format!("{} terms built and evaluated", spaced(MAX_WORK)),
        ] {
            assert!(
                doc.contains(&text),
                "docs/controllability.md lacks `{text}`"
            );
        }
        assert_eq!(SAMPLE_STATES, 8, "the docs say eight sample states");
    }

    #[test]
    fn sample_states_are_generic() {
        let s = sample_states(6);
        assert_eq!(s.len(), SAMPLE_STATES);
        for x in s.iter().flatten() {
            assert!(x.abs() < 1.0 && *x != 0.0);
        }
    }
}
