//! Documents parsed once into validated domain types (SPEC §2-§4, §7).
//!
//! Every error names the path of the offending field, e.g.
//! `plan[0].behaviors[1].atoms[0].alpha`.

use mdle_wire::doc::{AlphabetDoc, BankBody, MissionDoc, WorldDoc};
use serde::Serialize;
use std::collections::HashMap;

/// One problem in a document: where and what.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct ValidationError {
    /// Path of the offending field, e.g. `plan[0].behaviors[1].atoms[0].alpha`.
    pub path: String,
    /// What is wrong.
    pub message: String,
}

/// All problems found in a document (at least one).
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct ValidationErrors(pub Vec<ValidationError>);

impl std::fmt::Display for ValidationErrors {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        for (i, e) in self.0.iter().enumerate() {
            if i > 0 {
                f.write_str("; ")?;
            }
            write!(f, "{}: {}", e.path, e.message)?;
        }
        Ok(())
    }
}

impl std::error::Error for ValidationErrors {}

/// Stored documents a mission refers to by id.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct References {
    /// `world_id`, when given.
    pub world_id: Option<i64>,
    /// `alphabet_id`, when given.
    pub alphabet_id: Option<i64>,
    /// Every `{"bank": id}` in the plan.
    pub bank_ids: Vec<i64>,
}

/// The stored documents behind [`References`], fetched by the caller.
#[derive(Clone, Debug, Default)]
pub struct Resolved {
    /// The world of `world_id`.
    pub world: Option<WorldDoc>,
    /// The alphabet of `alphabet_id`.
    pub alphabet: Option<AlphabetDoc>,
    /// Bank entries by id.
    pub bank: HashMap<i64, BankBody>,
    /// What earlier planner missions learned in the stored world (§6.5.3), opaque
    /// to the caller: the value an earlier execution left in `planner.world_memory`.
    pub world_memory: Option<serde_json::Value>,
    /// Bank entries a planner may draw on (same model), best Θ first.
    pub bank_pool: Vec<PoolEntry>,
}

/// A bank entry offered to a planner as a candidate behavior or partial plan.
#[derive(Clone, Debug)]
pub struct PoolEntry {
    /// Bank entry id.
    pub id: i64,
    /// Behavior or partial plan.
    pub kind: mdle_wire::doc::EntryKind,
    /// The cleaned program.
    pub body: BankBody,
    /// Its displacement in its start frame.
    pub effect: mdle_wire::doc::Effect,
    /// Its measures.
    pub performance: mdle_wire::doc::Performance,
}

/// The ids a mission document refers to.
pub fn references(doc: &MissionDoc) -> References {
    use mdle_wire::doc::{BehaviorItem, PartialPlanItem};
    let mut bank_ids = Vec::new();
    for pp in doc.plan.iter().flatten() {
        match pp {
            PartialPlanItem::Bank(b) => bank_ids.push(b.bank),
            PartialPlanItem::PartialPlan(p) => {
                for b in &p.behaviors {
                    if let BehaviorItem::Bank(b) = b {
                        bank_ids.push(b.bank);
                    }
                }
            }
        }
    }
    References {
        world_id: doc.world_id,
        alphabet_id: doc.alphabet_id,
        bank_ids,
    }
}

// ---------------------------------------------------------------------------
// The validated mission
// ---------------------------------------------------------------------------

use super::expr::{Expr, Scope};
use super::geometry::{Obstacles, Point, Shape};
use super::language::{Alphabet, Atom, Behavior, Goal, PartialPlan, ScaledAtom};
use super::model::{Dynamics, Model};
use super::sensors::{Sensor, SensorKind};
use mdle_wire::doc::{
    AtomDoc, BankMode, BehaviorDoc, BehaviorItem, ExprSrc, ModelDoc, ObstacleDoc, PartialPlanDoc,
    PartialPlanItem, PlannerDoc, PnmrDoc, RobotDoc, ScaledAtomDoc, SensorDoc,
};
use std::sync::Arc;

/// Where each identifier lives in the evaluation vector.
#[derive(Clone, Debug)]
pub struct Layout {
    /// Slots `0..n_state` hold the state.
    pub n_state: usize,
    /// Slot of `t` (seconds since the current atom began).
    pub t: usize,
    /// Slot of `time` (mission time).
    pub time: usize,
    /// First slot of each sensor's values (see [`Sensor::value_names`]).
    pub sensor_base: Vec<usize>,
    /// First of the four slots `goal_x goal_y goal_distance goal_bearing`.
    pub goal: Option<usize>,
    /// Slot of each signal, in evaluation order.
    pub signal_slots: Vec<usize>,
    /// Total slots.
    pub n_slots: usize,
}

/// A scheduled change of the control interrupt vector.
#[derive(Clone, Debug, PartialEq)]
pub struct CivChange {
    /// Mission time.
    pub at: f64,
    /// Behavior name.
    pub behavior: String,
    /// New value.
    pub value: bool,
}

/// A planner that generates partial plans while the mission runs.
#[derive(Clone, Debug)]
pub enum Planner {
    /// PNMR (§6.5).
    Pnmr(PnmrDoc),
}

/// A validated mission, ready to run: every expression compiled, every atom
/// resolved, every number checked.
#[derive(Clone, Debug)]
pub struct Mission {
    /// The document as submitted.
    pub doc: MissionDoc,
    /// The world (inline or stored).
    pub world_doc: WorldDoc,
    /// The world's obstacles, indexed.
    pub world: Arc<Obstacles>,
    /// The kinetic state machine.
    pub model: Model,
    /// Radius of the robot's disk.
    pub radius: f64,
    /// The robot's sensors.
    pub sensors: Vec<Sensor>,
    /// Identifier table of every expression in the mission.
    pub scope: Scope,
    /// Slot layout of the evaluation vector.
    pub layout: Layout,
    /// Signals in evaluation order: (slot, expression).
    pub signals: Vec<(usize, Expr)>,
    /// The alphabet (empty when a planner brings its own).
    pub alphabet: Alphabet,
    /// The plan Γ (written, or generated by the waypoint planner).
    pub plan: Vec<PartialPlan>,
    /// A planner that generates the plan while running.
    pub planner: Option<Planner>,
    /// The mission goal.
    pub goal: Option<Goal>,
    /// Initial state (full length).
    pub start: Vec<f64>,
    /// Mission time at the start.
    pub start_time: f64,
    /// τ of Θ.
    pub tau: f64,
    /// Integration step.
    pub dt: f64,
    /// Cap on mission time (relative to the start).
    pub max_time: f64,
    /// Scheduled CIV changes, sorted by time.
    pub civ: Vec<CivChange>,
    /// Bank mode.
    pub bank: BankMode,
    /// Trajectory sampling interval.
    pub sample_interval: f64,
    /// What the caller resolved (bank pool and world memory for planners).
    pub resolved: Resolved,
}

/// Collects errors with their field paths.
#[derive(Default)]
struct Errors(Vec<ValidationError>);

impl Errors {
    fn push(&mut self, path: impl Into<String>, message: impl Into<String>) {
        self.0.push(ValidationError {
            path: path.into(),
            message: message.into(),
        });
    }

    fn finite(&mut self, path: &str, v: f64) -> bool {
        if v.is_finite() {
            true
        } else {
            self.push(path, "must be a finite number");
            false
        }
    }

    /// `lo < v <= hi` (lo exclusive when `open`).
    fn range(&mut self, path: &str, v: f64, lo: f64, hi: f64, open: bool) -> bool {
        if !self.finite(path, v) {
            return false;
        }
        let ok = if open { v > lo } else { v >= lo } && v <= hi;
        if !ok {
            let l = if open { "(" } else { "[" };
            self.push(path, format!("must be in {l}{lo}, {hi}], got {v}"));
        }
        ok
    }

    fn compile(&mut self, path: &str, src: &ExprSrc, scope: &Scope) -> Option<Expr> {
        match Expr::compile(&src.to_source(), scope) {
            Ok(e) => Some(e),
            Err(e) => {
                self.push(path, e.to_string());
                None
            }
        }
    }
}

/// Largest magnitude accepted for coordinates and similar numbers.
pub const MAX_COORD: f64 = 1e7;
/// Cap on a mission's `max_time`, s.
pub const MAX_MISSION_TIME: f64 = 1e6;
/// Cap on obstacles in a world.
pub const MAX_OBSTACLES: usize = 100_000;
/// Cap on rays of a ring sensor.
pub const MAX_RING_COUNT: usize = 360;
/// Cap on the integration steps a mission may need (its horizon over `dt`):
/// a mission that would hit the executor's step cap is refused up front.
pub const MAX_STEPS: u64 = 20_000_000;

const RESERVED: &[&str] = &[
    "t",
    "time",
    "pi",
    "e",
    "true",
    "false",
    "goal_x",
    "goal_y",
    "goal_distance",
    "goal_bearing",
    "sin",
    "cos",
    "tan",
    "asin",
    "acos",
    "atan",
    "atan2",
    "sqrt",
    "abs",
    "min",
    "max",
    "hypot",
    "exp",
    "ln",
    "floor",
    "ceil",
    "sign",
    "clamp",
    "if",
    "wrap",
];

fn is_identifier(s: &str) -> bool {
    let mut c = s.chars();
    matches!(c.next(), Some(ch) if ch.is_ascii_alphabetic() || ch == '_')
        && c.all(|ch| ch.is_ascii_alphanumeric() || ch == '_')
}

fn check_name(errs: &mut Errors, path: &str, name: &str, what: &str) -> bool {
    if !is_identifier(name) {
        errs.push(
            path,
            format!("{what} `{name}` is not an identifier ([A-Za-z_][A-Za-z0-9_]*)"),
        );
        false
    } else if RESERVED.contains(&name) {
        errs.push(path, format!("{what} `{name}` is a reserved name"));
        false
    } else {
        true
    }
}

fn world_shapes(errs: &mut Errors, path: &str, doc: &WorldDoc) -> Vec<Shape> {
    let mut shapes = Vec::with_capacity(doc.obstacles.len());
    if doc.obstacles.len() > MAX_OBSTACLES {
        errs.push(
            format!("{path}.obstacles"),
            format!("at most {MAX_OBSTACLES} obstacles"),
        );
        return shapes;
    }
    let pt = |errs: &mut Errors, p: &str, v: [f64; 2]| -> Option<Point> {
        let ok = errs.range(&format!("{p}[0]"), v[0], -MAX_COORD, MAX_COORD, false)
            & errs.range(&format!("{p}[1]"), v[1], -MAX_COORD, MAX_COORD, false);
        ok.then(|| Point::new(v[0], v[1]))
    };
    for (i, o) in doc.obstacles.iter().enumerate() {
        let p = format!("{path}.obstacles[{i}]");
        match o {
            ObstacleDoc::Segment { from, to } => {
                if let (Some(a), Some(b)) = (
                    pt(errs, &format!("{p}.from"), *from),
                    pt(errs, &format!("{p}.to"), *to),
                ) {
                    shapes.push(Shape::Segment { a, b });
                }
            }
            ObstacleDoc::Circle { center, radius } => {
                let c = pt(errs, &format!("{p}.center"), *center);
                let r = errs.range(&format!("{p}.radius"), *radius, 0.0, MAX_COORD, true);
                if let (Some(c), true) = (c, r) {
                    shapes.push(Shape::Circle {
                        center: c,
                        radius: *radius,
                    });
                }
            }
            ObstacleDoc::Polygon { points } => {
                if points.len() < 3 {
                    errs.push(format!("{p}.points"), "a polygon needs at least 3 points");
                    continue;
                }
                let pts: Vec<Option<Point>> = points
                    .iter()
                    .enumerate()
                    .map(|(k, v)| pt(errs, &format!("{p}.points[{k}]"), *v))
                    .collect();
                if pts.iter().all(Option::is_some) {
                    shapes.push(Shape::Polygon {
                        points: pts.into_iter().flatten().collect(),
                    });
                }
            }
        }
    }
    shapes
}

/// Validates a world document on its own (for `POST /v1/worlds`).
pub fn validate_world(doc: &WorldDoc) -> Result<(), ValidationErrors> {
    let mut errs = Errors::default();
    world_shapes(&mut errs, "world", doc);
    finish(errs, ())
}

fn finish<T>(errs: Errors, v: T) -> Result<T, ValidationErrors> {
    if errs.0.is_empty() {
        Ok(v)
    } else {
        Err(ValidationErrors(errs.0))
    }
}

fn build_model(errs: &mut Errors, path: &str, doc: &ModelDoc) -> Option<Model> {
    match doc {
        ModelDoc::Named(n) if n == "unicycle" => Some(Model::unicycle()),
        ModelDoc::Named(n) if n == "point2d" => Some(Model::point2d()),
        ModelDoc::Named(n) => {
            errs.push(
                path,
                format!(
                    "unknown model `{n}` (expected `unicycle`, `point2d` or a custom model object)"
                ),
            );
            None
        }
        ModelDoc::Custom(c) => {
            let before = errs.0.len();
            let mut scope = Scope::new();
            for (i, s) in c.state.iter().enumerate() {
                let p = format!("{path}.state[{i}]");
                if check_name(errs, &p, s, "state") && scope.slot(s).is_some() {
                    errs.push(p, format!("state `{s}` is named twice"));
                }
                scope.add(s);
            }
            let find = |n: &str| c.state.iter().position(|s| s == n);
            let (ix, iy, it) = (find("x"), find("y"), find("theta"));
            if ix.is_none() || iy.is_none() {
                errs.push(format!("{path}.state"), "a model must name `x` and `y`");
            }
            if c.inputs.is_empty() {
                errs.push(format!("{path}.inputs"), "a model needs at least one input");
            }
            for (i, s) in c.inputs.iter().enumerate() {
                check_name(errs, &format!("{path}.inputs[{i}]"), s, "input");
            }
            let n = c.state.len();
            let f = c.f.as_ref().map(|f| {
                if f.len() != n {
                    errs.push(
                        format!("{path}.f"),
                        format!("needs one expression per state ({n}), got {}", f.len()),
                    );
                }
                f.iter()
                    .enumerate()
                    .filter_map(|(k, e)| errs.compile(&format!("{path}.f[{k}]"), e, &scope))
                    .collect::<Vec<_>>()
            });
            if c.g.len() != c.inputs.len() {
                errs.push(
                    format!("{path}.g"),
                    format!(
                        "needs one vector field per input ({}), got {}",
                        c.inputs.len(),
                        c.g.len()
                    ),
                );
            }
            let g: Vec<Vec<Expr>> =
                c.g.iter()
                    .enumerate()
                    .map(|(i, gi)| {
                        if gi.len() != n {
                            errs.push(
                                format!("{path}.g[{i}]"),
                                format!("needs one expression per state ({n}), got {}", gi.len()),
                            );
                        }
                        gi.iter()
                            .enumerate()
                            .filter_map(|(k, e)| {
                                errs.compile(&format!("{path}.g[{i}][{k}]"), e, &scope)
                            })
                            .collect()
                    })
                    .collect();
            if errs.0.len() > before {
                return None;
            }
            let key = format!(
                "custom:{}",
                fnv_hex(&serde_json::to_string(c).unwrap_or_default())
            );
            Some(Model {
                key,
                state: c.state.clone(),
                inputs: c.inputs.clone(),
                pose: (ix?, iy?, it),
                dynamics: Dynamics::Custom { f, g },
            })
        }
    }
}

/// A short stable digest (FNV-1a, 64 bit) as hex.
pub fn fnv_hex(s: &str) -> String {
    let mut h: u64 = 0xcbf29ce484222325;
    for b in s.bytes() {
        h ^= u64::from(b);
        h = h.wrapping_mul(0x100000001b3);
    }
    format!("{h:016x}")
}

fn build_sensors(errs: &mut Errors, path: &str, robot: &RobotDoc) -> Vec<Sensor> {
    let mut out: Vec<Sensor> = Vec::new();
    for (i, s) in robot.sensors.iter().enumerate() {
        let p = format!("{path}.sensors[{i}]");
        let name = s.name();
        if !check_name(errs, &format!("{p}.name"), name, "sensor") {
            continue;
        }
        let (kind, max_range, rate) = match s {
            SensorDoc::Range {
                angle,
                max_range,
                rate,
                ..
            } => {
                errs.finite(&format!("{p}.angle"), *angle);
                (SensorKind::Range { angle: *angle }, *max_range, *rate)
            }
            SensorDoc::Ring {
                count,
                max_range,
                rate,
                ..
            } => {
                if *count == 0 || *count > MAX_RING_COUNT {
                    errs.push(
                        format!("{p}.count"),
                        format!("must be in [1, {MAX_RING_COUNT}], got {count}"),
                    );
                }
                (SensorKind::Ring { count: *count }, *max_range, *rate)
            }
            SensorDoc::Proximity {
                max_range, rate, ..
            } => (SensorKind::Proximity, *max_range, *rate),
        };
        errs.range(&format!("{p}.max_range"), max_range, 0.0, MAX_COORD, true);
        if let Some(r) = rate {
            errs.range(&format!("{p}.rate"), r, 0.0, 1000.0, true);
        }
        out.push(Sensor {
            name: name.to_string(),
            kind,
            max_range,
            rate,
        });
    }
    out
}

/// Compiles the atoms of an alphabet document against `scope`, checking names,
/// arity, timers and the independence of Def. 6.2.2.
fn build_atoms(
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
        errs.range(&format!("{p}.t"), a.t, 0.0, MAX_MISSION_TIME, true);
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
fn scaled_copy(a: &Atom, b: &Atom) -> bool {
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
            if let Ok(ids) = super::expr::identifiers(&src.to_source()) {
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

/// Resolves atoms by name while converting plan documents.
struct Lang<'a> {
    atoms: &'a [Arc<Atom>],
    inputs: usize,
    alpha_range: Option<(f64, f64)>,
    scope: &'a Scope,
}

impl Lang<'_> {
    fn scaled(&self, errs: &mut Errors, p: &str, d: &ScaledAtomDoc) -> Option<ScaledAtom> {
        let Some(atom) = self.atoms.iter().find(|a| a.name == d.atom) else {
            let known: Vec<&str> = self.atoms.iter().map(|a| a.name.as_str()).collect();
            errs.push(
                format!("{p}.atom"),
                format!(
                    "unknown atom `{}` (the alphabet has: {})",
                    d.atom,
                    known.join(", ")
                ),
            );
            return None;
        };
        let alpha = d.alpha.clone().unwrap_or_else(|| vec![1.0; self.inputs]);
        let mut ok = true;
        if alpha.len() != self.inputs {
            errs.push(
                format!("{p}.alpha"),
                format!(
                    "needs one entry per model input ({}), got {}",
                    self.inputs,
                    alpha.len()
                ),
            );
            ok = false;
        }
        for (k, a) in alpha.iter().enumerate() {
            let pk = format!("{p}.alpha[{k}]");
            match self.alpha_range {
                Some((lo, hi)) => ok &= errs.range(&pk, *a, lo, hi, false),
                None => ok &= errs.range(&pk, *a, -MAX_COORD, MAX_COORD, false),
            }
        }
        let beta = d.beta.unwrap_or(1.0);
        ok &= errs.range(&format!("{p}.beta"), beta, 0.0, MAX_MISSION_TIME, true);
        ok.then(|| ScaledAtom {
            atom: atom.clone(),
            alpha,
            beta,
        })
    }

    fn behavior(&self, errs: &mut Errors, p: &str, d: &BehaviorDoc) -> Option<Behavior> {
        if d.atoms.is_empty() {
            errs.push(
                format!("{p}.atoms"),
                "a behavior needs at least one scaled atom",
            );
        }
        let word: Vec<Option<ScaledAtom>> = d
            .atoms
            .iter()
            .enumerate()
            .map(|(i, a)| self.scaled(errs, &format!("{p}.atoms[{i}]"), a))
            .collect();
        let xi = errs.compile(
            &format!("{p}.xi"),
            d.xi.as_ref().unwrap_or(&ExprSrc::Bool(true)),
            self.scope,
        );
        let (timer, armed) = timer(errs, p, d.t, d.repeat, "behavior")?;
        let word: Vec<ScaledAtom> = word.into_iter().collect::<Option<_>>()?;
        let sum: f64 = word.iter().map(ScaledAtom::timer).sum();
        let armed = armed && !redundant(d.repeat, timer, sum);
        Some(Behavior {
            name: d.name.clone(),
            timer: if armed { timer } else { sum },
            timer_armed: armed,
            word,
            xi: xi?,
            repeat: d.repeat,
            atomic: false,
            bank: None,
        })
    }

    fn atomic(&self, errs: &mut Errors, p: &str, d: &ScaledAtomDoc) -> Option<Behavior> {
        let s = self.scaled(errs, p, d)?;
        Some(Behavior {
            name: s.atom.name.clone(),
            timer: s.timer(),
            timer_armed: false,
            xi: Expr::constant(1.0),
            word: vec![s],
            repeat: false,
            atomic: true,
            bank: None,
        })
    }

    fn partial_plan(
        &self,
        errs: &mut Errors,
        p: &str,
        d: &PartialPlanDoc,
        bank: &BankSource,
    ) -> Option<PartialPlan> {
        if d.behaviors.is_empty() {
            errs.push(
                format!("{p}.behaviors"),
                "a partial plan needs at least one behavior",
            );
        }
        let behaviors: Vec<Option<Behavior>> = d
            .behaviors
            .iter()
            .enumerate()
            .map(|(i, b)| {
                let pb = format!("{p}.behaviors[{i}]");
                match b {
                    BehaviorItem::Atomic(a) => self.atomic(errs, &pb, a),
                    BehaviorItem::Behavior(b) => self.behavior(errs, &pb, b),
                    BehaviorItem::Bank(r) => {
                        bank.behavior(errs, &format!("{pb}.bank"), r.bank, self)
                    }
                }
            })
            .collect();
        let xi = errs.compile(
            &format!("{p}.xi"),
            d.xi.as_ref().unwrap_or(&ExprSrc::Bool(true)),
            self.scope,
        );
        let goal = d
            .goal
            .as_ref()
            .and_then(|g| goal(errs, &format!("{p}.goal"), g));
        let (timer, armed) = timer(errs, p, d.t, d.repeat, "partial plan")?;
        let behaviors: Vec<Behavior> = behaviors.into_iter().collect::<Option<_>>()?;
        let sum: f64 = behaviors.iter().map(|b| b.timer).sum();
        let armed = armed && !redundant(d.repeat, timer, sum);
        Some(PartialPlan {
            name: d.name.clone(),
            timer: if armed { timer } else { sum },
            timer_armed: armed,
            behaviors,
            xi: xi?,
            repeat: d.repeat,
            goal,
            bank: None,
        })
    }
}

/// **Decision**: the timer of a non-repeating node that is at least the sum of
/// its children's timers (to 1e-9 relative) can never expire before its
/// children run out, only at the same instant; it is not armed, so that the
/// node ends `completed` and its last child by its own timer (a cleaned-up
/// bank entry, whose timer equals its executed duration, replays with the
/// same reasons as its source).
fn redundant(repeat: bool, timer: f64, children: f64) -> bool {
    !repeat && timer >= children * (1.0 - 1e-9)
}

fn timer(
    errs: &mut Errors,
    p: &str,
    t: Option<f64>,
    repeat: bool,
    what: &str,
) -> Option<(f64, bool)> {
    match t {
        Some(t) => errs
            .range(&format!("{p}.t"), t, 0.0, MAX_MISSION_TIME, true)
            .then_some((t, true)),
        None if repeat => {
            errs.push(
                format!("{p}.t"),
                format!("a repeating {what} needs a timer `t`: no behavior may run forever (§6.2)"),
            );
            None
        }
        None => Some((0.0, false)),
    }
}

fn goal(errs: &mut Errors, p: &str, g: &mdle_wire::doc::GoalDoc) -> Option<Goal> {
    let ok = errs.range(&format!("{p}.x"), g.x, -MAX_COORD, MAX_COORD, false)
        & errs.range(&format!("{p}.y"), g.y, -MAX_COORD, MAX_COORD, false)
        & errs.range(&format!("{p}.radius"), g.radius, 0.0, MAX_COORD, true);
    ok.then_some(Goal {
        x: g.x,
        y: g.y,
        radius: g.radius,
    })
}

/// Bank entries resolved by the caller, compiled on demand.
struct BankSource<'a> {
    bank: &'a HashMap<i64, BankBody>,
}

impl BankSource<'_> {
    fn lang_for<'s>(
        &self,
        errs: &mut Errors,
        p: &str,
        body: &BankBody,
        outer: &Lang<'s>,
    ) -> Option<Vec<Arc<Atom>>> {
        let before = errs.0.len();
        let atoms = build_atoms(
            errs,
            &format!("{p}(entry).atoms"),
            &body.atoms,
            outer.inputs,
            outer.scope,
        );
        (errs.0.len() == before).then_some(atoms)
    }

    /// Resolves `{"bank": id}`: the entry's body must hold the wanted kind of
    /// program (`pick`); its atoms are compiled on their own and `build`
    /// converts the program with them.
    #[allow(clippy::too_many_arguments)]
    fn resolve<D, T>(
        &self,
        errs: &mut Errors,
        p: &str,
        id: i64,
        outer: &Lang,
        pick: fn(&BankBody) -> Option<&D>,
        wrong_kind: &str,
        build: impl FnOnce(&Lang, &mut Errors, &str, &D) -> Option<T>,
    ) -> Option<T> {
        let Some(body) = self.bank.get(&id) else {
            errs.push(p, format!("unknown bank entry {id}"));
            return None;
        };
        let Some(doc) = pick(body) else {
            errs.push(p, format!("bank entry {id} is {wrong_kind}"));
            return None;
        };
        let atoms = self.lang_for(errs, p, body, outer)?;
        let lang = Lang {
            atoms: &atoms,
            alpha_range: None,
            ..*outer
        };
        build(&lang, errs, &format!("{p}(entry)"), doc)
    }

    fn behavior(&self, errs: &mut Errors, p: &str, id: i64, outer: &Lang) -> Option<Behavior> {
        let mut b = self.resolve(
            errs,
            p,
            id,
            outer,
            |b| b.behavior.as_ref(),
            "a partial plan, not a behavior",
            |lang, errs, p, doc| lang.behavior(errs, p, doc),
        )?;
        b.bank = Some(id);
        Some(b)
    }

    fn partial_plan(
        &self,
        errs: &mut Errors,
        p: &str,
        id: i64,
        outer: &Lang,
    ) -> Option<PartialPlan> {
        let mut pp = self.resolve(
            errs,
            p,
            id,
            outer,
            |b| b.partial_plan.as_ref(),
            "a behavior, not a partial plan",
            |lang, errs, p, doc| lang.partial_plan(errs, p, doc, self),
        )?;
        pp.bank = Some(id);
        Some(pp)
    }
}

/// Validates a mission document against the stored documents it refers to,
/// parsing it once into a [`Mission`]. Every error names its field.
pub fn prepare(doc: &MissionDoc, resolved: &Resolved) -> Result<Mission, ValidationErrors> {
    let mut errs = Errors::default();
    errs.range("tau", doc.tau, 0.0, MAX_MISSION_TIME, false);
    errs.range("dt", doc.dt, 0.0, 1.0, true);
    errs.range("max_time", doc.max_time, 0.0, MAX_MISSION_TIME, true);
    if let Some(s) = doc.sample_interval {
        errs.range("sample_interval", s, 0.0, MAX_MISSION_TIME, true);
    }
    let start_time = doc.start_time.unwrap_or(0.0);
    errs.range(
        "start_time",
        start_time,
        -MAX_MISSION_TIME,
        MAX_MISSION_TIME,
        false,
    );

    // World.
    let world_doc = match (&doc.world, doc.world_id) {
        (Some(_), Some(_)) => {
            errs.push("world", "give either `world` or `world_id`, not both");
            None
        }
        (Some(w), None) => Some(w.clone()),
        (None, Some(id)) => match &resolved.world {
            Some(w) => Some(w.clone()),
            None => {
                errs.push("world_id", format!("unknown world {id}"));
                None
            }
        },
        (None, None) => Some(WorldDoc {
            name: "empty".into(),
            description: None,
            obstacles: vec![],
        }),
    };
    let shapes = world_doc
        .as_ref()
        .map(|w| world_shapes(&mut errs, "world", w))
        .unwrap_or_default();

    // Robot.
    let model = build_model(&mut errs, "robot.model", &doc.robot.model);
    errs.range("robot.radius", doc.robot.radius, 0.0, MAX_COORD, false);
    let sensors = build_sensors(&mut errs, "robot", &doc.robot);
    let Some(model) = model else {
        return Err(ValidationErrors(errs.0));
    };

    // Scope: state, t, time, sensors, goal, signals.
    let mut scope = Scope::new();
    for s in &model.state {
        scope.add(s);
    }
    let t = scope.add("t");
    let time = scope.add("time");
    let mut sensor_base = Vec::new();
    for (i, s) in sensors.iter().enumerate() {
        sensor_base.push(scope.len());
        for n in s.value_names() {
            if scope.slot(&n).is_some() {
                errs.push(
                    format!("robot.sensors[{i}].name"),
                    format!("`{n}` is already defined"),
                );
            }
            scope.add(&n);
        }
    }
    let mission_goal = doc.goal.as_ref().and_then(|g| goal(&mut errs, "goal", g));
    let goal_base = mission_goal.map(|_| {
        let b = scope.len();
        for n in ["goal_x", "goal_y", "goal_distance", "goal_bearing"] {
            scope.add(n);
        }
        b
    });
    let mut signals = Vec::new();
    let mut signal_slots = Vec::new();
    if let Some(sig) = &doc.signals {
        for (name, src) in &sig.0 {
            let p = format!("signals.{name}");
            if !check_name(&mut errs, &p, name, "signal") {
                continue;
            }
            if scope.slot(name).is_some() {
                errs.push(
                    &p,
                    format!("signal `{name}` clashes with a state, sensor or earlier name"),
                );
                continue;
            }
            let e = errs.compile(&p, src, &scope);
            let slot = scope.add(name);
            signal_slots.push(slot);
            if let Some(e) = e {
                signals.push((slot, e));
            }
        }
    }
    let layout = Layout {
        n_state: model.dim(),
        t,
        time,
        sensor_base,
        goal: goal_base,
        signal_slots,
        n_slots: scope.len(),
    };

    // Start.
    let mut start = doc.start.clone();
    if model.key == "unicycle" && start.len() == 2 {
        start.push(0.0);
    }
    if start.len() != model.dim() {
        errs.push(
            "start",
            format!(
                "needs one value per state {:?}, got {}",
                model.state,
                doc.start.len()
            ),
        );
    }
    for (i, v) in start.iter().enumerate() {
        errs.range(&format!("start[{i}]"), *v, -MAX_COORD, MAX_COORD, false);
    }

    // Alphabet.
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
        if a.model != doc.robot.model {
            errs.push(
                "alphabet.model",
                "the alphabet's model differs from the robot's model",
            );
        }
        let alpha_range = check_alpha_range(&mut errs, a.alpha_range);
        let atoms = build_atoms(
            &mut errs,
            "alphabet.atoms",
            &a.atoms,
            model.inputs.len(),
            &scope,
        );
        alphabet = Alphabet {
            name: a.name.clone(),
            atoms,
            alpha_range,
        };
    }

    // Plan or planner.
    let lang = Lang {
        atoms: &alphabet.atoms,
        inputs: model.inputs.len(),
        alpha_range: alphabet.alpha_range,
        scope: &scope,
    };
    let bank = BankSource {
        bank: &resolved.bank,
    };
    let mut plan = Vec::new();
    let mut planner = None;
    match (&doc.plan, &doc.planner) {
        (Some(_), Some(_)) => errs.push("planner", "give either `plan` or `planner`, not both"),
        (None, None) => errs.push("plan", "a mission needs a `plan` or a `planner`"),
        (Some(items), None) => {
            if items.is_empty() {
                errs.push("plan", "a plan needs at least one partial plan");
            }
            for (i, item) in items.iter().enumerate() {
                let p = format!("plan[{i}]");
                let pp = match item {
                    PartialPlanItem::PartialPlan(d) => lang.partial_plan(&mut errs, &p, d, &bank),
                    PartialPlanItem::Bank(r) => {
                        bank.partial_plan(&mut errs, &format!("{p}.bank"), r.bank, &lang)
                    }
                };
                plan.extend(pp);
            }
        }
        (
            None,
            Some(PlannerDoc::Waypoints {
                waypoints,
                speed,
                move_atom,
                turn_atom,
            }),
        ) => {
            if alphabet_doc.is_none() {
                errs.push(
                    "alphabet",
                    "the waypoint planner needs an alphabet with its move and turn atoms",
                );
            }
            if model.key != "unicycle" {
                errs.push("robot.model", "the waypoint planner steers a unicycle");
            }
            let range = alphabet.alpha_range.unwrap_or((-MAX_COORD, MAX_COORD));
            if errs.range("planner.speed", *speed, 0.0, MAX_COORD, true)
                && (*speed > range.1 || -*speed < range.0)
            {
                errs.push(
                    "planner.speed",
                    format!("±{speed} lies outside the alphabet's alpha_range"),
                );
            }
            for (i, w) in waypoints.iter().enumerate() {
                for (k, v) in w.iter().enumerate() {
                    errs.range(
                        &format!("planner.waypoints[{i}][{k}]"),
                        *v,
                        -MAX_COORD,
                        MAX_COORD,
                        false,
                    );
                }
            }
            if waypoints.is_empty() {
                errs.push(
                    "planner.waypoints",
                    "the waypoint planner needs at least one waypoint",
                );
            }
            // Example 6.2.3's atoms: σ_move = ((1, 0), true, T), σ_turn = ((0, 1), true, T).
            for (n, what, want) in [
                (move_atom, "move", [1.0, 0.0]),
                (turn_atom, "turn", [0.0, 1.0]),
            ] {
                match alphabet.atom(n) {
                    None if !alphabet.atoms.is_empty() => {
                        errs.push(
                            format!("planner.{what}"),
                            format!("the alphabet has no atom `{n}`"),
                        );
                    }
                    Some(a)
                        if a.constant_u.as_deref() != Some(&want[..])
                            || a.xi.as_constant().is_none_or(|v| v == 0.0) =>
                    {
                        errs.push(
                            format!("planner.{what}"),
                            format!("atom `{n}` must have u = {want:?} and xi = true to {what} (Example 6.2.3)"),
                        );
                    }
                    _ => {}
                }
            }
            if errs.0.is_empty() {
                let (x, y, th) = model.pose_of(&start);
                let t_of = |n: &str| alphabet.atom(n).map_or(1.0, |a| a.t);
                let docs = super::waypoints::partial_plans(
                    (x, y, th),
                    waypoints,
                    *speed,
                    (move_atom, t_of(move_atom)),
                    (turn_atom, t_of(turn_atom)),
                );
                for (i, d) in docs.iter().enumerate() {
                    plan.extend(lang.partial_plan(
                        &mut errs,
                        &format!("planner.waypoints[{i}]"),
                        d,
                        &bank,
                    ));
                }
            }
        }
        (None, Some(PlannerDoc::Pnmr(cfg))) => {
            if model.key != "unicycle" {
                errs.push("robot.model", "the PNMR planner steers a unicycle");
            }
            if mission_goal.is_none() {
                errs.push("goal", "the PNMR planner needs a mission `goal`");
            }
            let ring = |s: &Sensor| matches!(s.kind, SensorKind::Ring { .. });
            match &cfg.sensor {
                Some(n) if !sensors.iter().any(|s| s.name == *n && ring(s)) => {
                    errs.push("planner.sensor", format!("the PNMR planner reads a ring sensor: the robot has no ring sensor `{n}`"));
                }
                None if !sensors.iter().any(ring) => {
                    errs.push(
                        "planner.sensor",
                        "the PNMR planner needs a ring sensor on the robot",
                    );
                }
                _ => {}
            }
            planner = Some(Planner::Pnmr(cfg.clone()));
        }
    }

    // CIV schedule.
    let mut civ = Vec::new();
    for (i, c) in doc.civ.iter().enumerate() {
        let Some(at) = c.at else {
            errs.push(format!("civ[{i}].at"), "a scheduled change needs `at`");
            continue;
        };
        errs.range(
            &format!("civ[{i}].at"),
            at,
            -MAX_MISSION_TIME,
            MAX_MISSION_TIME,
            false,
        );
        if planner.is_none()
            && !plan
                .iter()
                .any(|p| p.behaviors.iter().any(|b| b.name == c.behavior))
        {
            errs.push(
                format!("civ[{i}].behavior"),
                format!("the plan has no behavior `{}`", c.behavior),
            );
        }
        civ.push(CivChange {
            at,
            behavior: c.behavior.clone(),
            value: c.value,
        });
    }
    civ.sort_by(|a, b| a.at.total_cmp(&b.at));

    // Every run is bounded: refuse a horizon the step cap cannot cover.
    let plan_horizon: f64 = if planner.is_some() {
        f64::INFINITY
    } else {
        plan.iter().map(|p| p.timer).sum()
    };
    let horizon = doc.max_time.min(plan_horizon);
    if doc.dt > 0.0 && horizon.is_finite() && horizon / doc.dt > MAX_STEPS as f64 {
        errs.push(
            "dt",
            format!(
                "this mission may need {:.0} integration steps (horizon {horizon} s / dt {}), more than the cap of {MAX_STEPS}: raise dt or lower max_time",
                horizon / doc.dt,
                doc.dt
            ),
        );
    }
    if !errs.0.is_empty() {
        return Err(ValidationErrors(errs.0));
    }
    let sample_interval = doc.sample_interval.unwrap_or((10.0 * doc.dt).max(0.05));
    Ok(Mission {
        doc: doc.clone(),
        world_doc: world_doc.unwrap_or(WorldDoc {
            name: "empty".into(),
            description: None,
            obstacles: vec![],
        }),
        world: Arc::new(Obstacles::new(shapes)),
        radius: doc.robot.radius,
        model,
        sensors,
        scope,
        layout,
        signals,
        alphabet,
        plan,
        planner,
        goal: mission_goal,
        start,
        start_time,
        tau: doc.tau,
        dt: doc.dt,
        max_time: doc.max_time,
        civ,
        bank: doc.bank,
        sample_interval,
        resolved: resolved.clone(),
    })
}

impl Mission {
    /// Compiles an expression against the mission's scope (planners build
    /// partial plans while the mission runs).
    pub fn compile(&self, src: &str) -> Result<Expr, super::expr::ExprError> {
        Expr::compile(src, &self.scope)
    }

    /// The atoms and partial plans of a generated plan, validated like a written
    /// one (used by planners).
    pub fn build_partial_plan(
        &self,
        atoms: &[Arc<Atom>],
        doc: &PartialPlanDoc,
    ) -> Result<PartialPlan, ValidationErrors> {
        let mut errs = Errors::default();
        let lang = Lang {
            atoms,
            inputs: self.model.inputs.len(),
            alpha_range: None,
            scope: &self.scope,
        };
        let bank = BankSource {
            bank: &self.resolved.bank,
        };
        let pp = lang.partial_plan(&mut errs, "partial_plan", doc, &bank);
        match pp {
            Some(pp) if errs.0.is_empty() => Ok(pp),
            _ => Err(ValidationErrors(errs.0)),
        }
    }

    /// Compiles atom definitions against the mission's scope (no alphabet-level checks
    /// beyond those of [`validate_alphabet`]).
    pub fn build_atoms(&self, docs: &[AtomDoc]) -> Result<Vec<Arc<Atom>>, ValidationErrors> {
        let mut errs = Errors::default();
        let atoms = build_atoms(
            &mut errs,
            "atoms",
            docs,
            self.model.inputs.len(),
            &self.scope,
        );
        finish(errs, atoms)
    }
}

/// Parses a JSON value into a document type, reporting the path of the
/// offending field (`plan[0].behaviors[1].atoms[0].alpah: unknown field ...`).
pub fn parse<T: serde::de::DeserializeOwned>(
    value: serde_json::Value,
) -> Result<T, ValidationErrors> {
    serde_path_to_error::deserialize(value).map_err(|e| {
        let path = e.path().to_string();
        let message = e.into_inner().to_string();
        // Errors raised inside a dispatching item (a behavior or partial plan
        // item) carry their inner path first: `behaviors[0]: alpah: unknown ...`.
        let mut path = if path == "." { String::new() } else { path };
        let mut message = message;
        while let Some((inner, rest)) = message.split_once(": ") {
            if inner.is_empty() || inner.contains(' ') || inner.contains('`') {
                break;
            }
            path = if path.is_empty() {
                inner.to_string()
            } else {
                format!("{path}.{inner}")
            };
            message = rest.to_string();
        }
        ValidationErrors(vec![ValidationError { path, message }])
    })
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
