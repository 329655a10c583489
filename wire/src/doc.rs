//! The JSON vocabulary of the mission documents (docs/mission.md), shared by the server and the client.
//!
//! Input documents reject unknown fields (`deny_unknown_fields`) so that a typo
//! such as `alpah` is a validation error instead of a silently ignored key.
//! These types only describe shape; the server parses them once more into
//! validated domain types (compiled expressions, resolved atoms, checked ranges).

use serde::de::{self, Deserializer, MapAccess, Visitor};
use serde::ser::{SerializeMap, Serializer};
use serde::{Deserialize, Serialize};
use std::fmt;

/// An expression as written in a document: a string such as `"range > 10"`, or a
/// JSON number or boolean, accepted wherever a numeric expression is (docs/expressions.md).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(untagged)]
pub enum ExprSrc {
    /// A literal number, e.g. `5`.
    Number(f64),
    /// A literal boolean, 1/0 in numeric context.
    Bool(bool),
    /// An expression string.
    Text(String),
}

impl ExprSrc {
    /// The expression as source text (numbers and booleans printed as literals).
    pub fn to_source(&self) -> String {
        match self {
            ExprSrc::Number(v) => {
                if v.is_finite() {
                    format!("{v:?}")
                } else {
                    "0".to_string()
                }
            }
            ExprSrc::Bool(b) => b.to_string(),
            ExprSrc::Text(s) => s.clone(),
        }
    }
}

impl From<&str> for ExprSrc {
    fn from(s: &str) -> Self {
        ExprSrc::Text(s.to_string())
    }
}

impl From<f64> for ExprSrc {
    fn from(v: f64) -> Self {
        ExprSrc::Number(v)
    }
}

// ---------------------------------------------------------------------------
// Worlds and robots (docs/mission.md)
// ---------------------------------------------------------------------------

/// A world: a named set of static obstacles.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct WorldDoc {
    /// Human-readable name.
    pub name: String,
    /// Free text.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    #[serde(deserialize_with = "some")]
    pub description: Option<String>,
    /// The obstacles; their boundaries are what sensors see and what collides.
    #[serde(default)]
    pub obstacles: Vec<ObstacleDoc>,
}

impl WorldDoc {
    /// The world without obstacles, named `empty` (a mission without a world
    /// runs in it).
    pub fn empty() -> WorldDoc {
        WorldDoc {
            name: "empty".into(),
            description: None,
            obstacles: Vec::new(),
        }
    }
}

/// One obstacle of a world.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "type", rename_all = "snake_case", deny_unknown_fields)]
pub enum ObstacleDoc {
    /// A wall from `from` to `to`.
    Segment {
        /// One end.
        from: [f64; 2],
        /// The other end.
        to: [f64; 2],
    },
    /// A solid disk.
    Circle {
        /// Centre.
        center: [f64; 2],
        /// Radius, > 0.
        radius: f64,
    },
    /// A solid simple polygon, vertices in order (closed implicitly).
    Polygon {
        /// At least three vertices.
        points: Vec<[f64; 2]>,
    },
}

/// A kinetic state machine (docs/mission.md): a built-in name or a custom
/// control-affine model.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(untagged)]
pub enum ModelDoc {
    /// `"unicycle"` or `"point2d"`.
    Named(String),
    /// `x' = f(x) + sum_i g_i(x) u_i`.
    Custom(CustomModelDoc),
}

/// A built-in kinetic state machine, by the name a [`ModelDoc::Named`] gives.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum ModelName {
    /// The unicycle of eq. (4): state `(x, y, theta)`, inputs `(v, omega)`.
    Unicycle,
    /// The planar point: state `(x, y)`, inputs `(vx, vy)`.
    Point2d,
}

impl ModelName {
    /// Every built-in model.
    pub const ALL: [ModelName; 2] = [ModelName::Unicycle, ModelName::Point2d];

    /// Indices of `x`, `y` and (if present) `theta` in its state.
    pub fn pose(self) -> (usize, usize, Option<usize>) {
        match self {
            ModelName::Unicycle => (0, 1, Some(2)),
            ModelName::Point2d => (0, 1, None),
        }
    }
}

impl ModelDoc {
    /// The built-in model it names (`None` for a custom model or an unknown name).
    pub fn named(&self) -> Option<ModelName> {
        match self {
            ModelDoc::Named(n) => ModelName::parse(n),
            ModelDoc::Custom(_) => None,
        }
    }
}

/// A custom control-affine model, eq. (1): `x' = f(x) + sum_i g_i(x) u_i`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CustomModelDoc {
    /// State names; must include `x` and `y` (and may include `theta`).
    pub state: Vec<String>,
    /// Input names, one per control-law component.
    pub inputs: Vec<String>,
    /// Drift vector field, one expression per state (default all zero).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    #[serde(deserialize_with = "some")]
    pub f: Option<Vec<ExprSrc>>,
    /// One vector field per input, each with one expression per state.
    pub g: Vec<Vec<ExprSrc>>,
}

/// A robot: a model, a disk radius for collisions, and its sensors.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RobotDoc {
    /// The kinetic state machine.
    pub model: ModelDoc,
    /// Radius of the robot's disk (0 = a point).
    #[serde(default)]
    pub radius: f64,
    /// Limited-range sensors.
    #[serde(default)]
    pub sensors: Vec<SensorDoc>,
}

/// A limited-range sensor (docs/mission.md).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "type", rename_all = "snake_case", deny_unknown_fields)]
pub enum SensorDoc {
    /// One ray at `angle` from the heading.
    Range {
        /// Identifier in expressions.
        name: String,
        /// Ray angle relative to the heading, radians.
        #[serde(default)]
        angle: f64,
        /// Reading when nothing is within reach.
        max_range: f64,
        /// Sampling rate in Hz (held between samples); continuous when absent.
        #[serde(default, skip_serializing_if = "Option::is_none")]
        #[serde(deserialize_with = "some")]
        rate: Option<f64>,
    },
    /// `count` rays evenly spaced from the heading: `name_0 … name_{count-1}`
    /// and `name`, their minimum.
    Ring {
        /// Identifier prefix.
        name: String,
        /// Number of rays.
        count: usize,
        /// Reading when nothing is within reach.
        max_range: f64,
        /// Sampling rate in Hz.
        #[serde(default, skip_serializing_if = "Option::is_none")]
        #[serde(deserialize_with = "some")]
        rate: Option<f64>,
    },
    /// Distance to the nearest obstacle boundary in any direction.
    Proximity {
        /// Identifier in expressions.
        name: String,
        /// Cap of the reading.
        max_range: f64,
        /// Sampling rate in Hz.
        #[serde(default, skip_serializing_if = "Option::is_none")]
        #[serde(deserialize_with = "some")]
        rate: Option<f64>,
    },
}

impl SensorDoc {
    /// The sensor's name.
    pub fn name(&self) -> &str {
        match self {
            SensorDoc::Range { name, .. }
            | SensorDoc::Ring { name, .. }
            | SensorDoc::Proximity { name, .. } => name,
        }
    }
}

// ---------------------------------------------------------------------------
// The language (docs/mission.md)
// ---------------------------------------------------------------------------

/// An atom σ = (U, ξ^a, T^a) (§6.2).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct AtomDoc {
    /// Unique within the alphabet.
    pub name: String,
    /// Free text.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    #[serde(deserialize_with = "some")]
    pub description: Option<String>,
    /// The control law U, one entry per model input.
    pub u: Vec<ExprSrc>,
    /// The run-while condition ξ^a (default `true`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    #[serde(deserialize_with = "some")]
    pub xi: Option<ExprSrc>,
    /// The nominal timer T^a > 0.
    pub t: f64,
}

/// An alphabet Σ (Def. 6.2.2): independent atoms over one model.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct AlphabetDoc {
    /// Human-readable name.
    pub name: String,
    /// Free text.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    #[serde(deserialize_with = "some")]
    pub description: Option<String>,
    /// The model the atoms drive.
    pub model: ModelDoc,
    /// The atoms.
    pub atoms: Vec<AtomDoc>,
    /// Allowed range of every α component, `[lo, hi]`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    #[serde(deserialize_with = "some")]
    pub alpha_range: Option<[f64; 2]>,
}

/// A scaled atom (α, β)σ (Def. 6.2.1).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ScaledAtomDoc {
    /// Name of an atom of the alphabet.
    pub atom: String,
    /// Componentwise input scaling (default all ones).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    #[serde(deserialize_with = "some")]
    pub alpha: Option<Vec<f64>>,
    /// Timer scaling (default 1): the atom runs at most β T^a.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    #[serde(deserialize_with = "some")]
    pub beta: Option<f64>,
}

/// A behavior π (Def. 6.2.5): a word of scaled atoms with its own ξ^b and T^b.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BehaviorDoc {
    /// Name (also the key of its control interrupt vector entry).
    pub name: String,
    /// Free text.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    #[serde(deserialize_with = "some")]
    pub description: Option<String>,
    /// The word.
    pub atoms: Vec<ScaledAtomDoc>,
    /// ξ^b (default `true`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    #[serde(deserialize_with = "some")]
    pub xi: Option<ExprSrc>,
    /// T^b; required when `repeat`, otherwise defaults to the sum of the atoms' timers.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    #[serde(deserialize_with = "some")]
    pub t: Option<f64>,
    /// `true`: the word repeats, `(σ1 σ2)*`.
    #[serde(default, skip_serializing_if = "is_false")]
    pub repeat: bool,
}

/// A reference to a stored bank entry, usable in place of a behavior or a partial plan.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BankRef {
    /// The bank entry id.
    pub bank: i64,
}

/// What may stand where a behavior is expected.
#[derive(Clone, Debug, PartialEq)]
pub enum BehaviorItem {
    /// `{"bank": id}`.
    Bank(BankRef),
    /// A scaled atom: the atomic behavior with ξ^b = ξ^a and T^b = β T^a.
    Atomic(ScaledAtomDoc),
    /// A full behavior.
    Behavior(BehaviorDoc),
}

/// A goal disk.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GoalDoc {
    /// Centre x.
    pub x: f64,
    /// Centre y.
    pub y: f64,
    /// Radius, > 0.
    pub radius: f64,
}

/// A partial plan Γ^p (§6.2.1).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PartialPlanDoc {
    /// Name.
    pub name: String,
    /// Free text.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    #[serde(deserialize_with = "some")]
    pub description: Option<String>,
    /// Its behaviors, in order.
    pub behaviors: Vec<BehaviorItem>,
    /// ξ^p (default `true`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    #[serde(deserialize_with = "some")]
    pub xi: Option<ExprSrc>,
    /// T^p; required when `repeat`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    #[serde(deserialize_with = "some")]
    pub t: Option<f64>,
    /// `true`: the behaviors repeat.
    #[serde(default, skip_serializing_if = "is_false")]
    pub repeat: bool,
    /// Ends the partial plan, reason `goal`, when the robot's centre enters it.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    #[serde(deserialize_with = "some")]
    pub goal: Option<GoalDoc>,
}

/// What may stand where a partial plan is expected.
#[derive(Clone, Debug, PartialEq)]
pub enum PartialPlanItem {
    /// `{"bank": id}`.
    Bank(BankRef),
    /// A partial plan.
    PartialPlan(PartialPlanDoc),
}

fn is_false(b: &bool) -> bool {
    !*b
}

/// Dispatches an object on its keys, so that errors name the field of the
/// variant the user meant instead of "did not match any variant".
fn expect_object<E: de::Error>(
    value: serde_json::Value,
    what: &str,
) -> Result<serde_json::Map<String, serde_json::Value>, E> {
    match value {
        serde_json::Value::Object(map) => Ok(map),
        other => Err(E::custom(format!(
            "expected {what} (a JSON object), found {}",
            json_kind(&other)
        ))),
    }
}

fn json_kind(v: &serde_json::Value) -> &'static str {
    match v {
        serde_json::Value::Null => "null",
        serde_json::Value::Bool(_) => "a boolean",
        serde_json::Value::Number(_) => "a number",
        serde_json::Value::String(_) => "a string",
        serde_json::Value::Array(_) => "an array",
        serde_json::Value::Object(_) => "an object",
    }
}

fn from_map<T: serde::de::DeserializeOwned, E: de::Error>(
    map: serde_json::Map<String, serde_json::Value>,
) -> Result<T, E> {
    serde_path_to_error::deserialize(serde_json::Value::Object(map)).map_err(|e| {
        let path = e.path().to_string();
        if path == "." || path.is_empty() {
            E::custom(e.into_inner())
        } else {
            E::custom(format!("{path}: {}", e.into_inner()))
        }
    })
}

impl<'de> Deserialize<'de> for BehaviorItem {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        let v = serde_json::Value::deserialize(d)?;
        let map = expect_object::<D::Error>(v, "a behavior, a scaled atom or {\"bank\": id}")?;
        if map.contains_key("bank") {
            from_map(map).map(BehaviorItem::Bank)
        } else if map.contains_key("atom") {
            from_map(map).map(BehaviorItem::Atomic)
        } else if map.contains_key("atoms") {
            from_map(map).map(BehaviorItem::Behavior)
        } else {
            Err(de::Error::custom(
                "expected a behavior (with `atoms`), a scaled atom (with `atom`) or a bank reference (with `bank`)",
            ))
        }
    }
}

impl Serialize for BehaviorItem {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        match self {
            BehaviorItem::Bank(b) => b.serialize(s),
            BehaviorItem::Atomic(a) => a.serialize(s),
            BehaviorItem::Behavior(b) => b.serialize(s),
        }
    }
}

impl<'de> Deserialize<'de> for PartialPlanItem {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        let v = serde_json::Value::deserialize(d)?;
        let map = expect_object::<D::Error>(v, "a partial plan or {\"bank\": id}")?;
        if map.contains_key("bank") {
            from_map(map).map(PartialPlanItem::Bank)
        } else if map.contains_key("behaviors") {
            from_map(map).map(PartialPlanItem::PartialPlan)
        } else {
            Err(de::Error::custom(
                "expected a partial plan (with `behaviors`) or a bank reference (with `bank`)",
            ))
        }
    }
}

impl Serialize for PartialPlanItem {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        match self {
            PartialPlanItem::Bank(b) => b.serialize(s),
            PartialPlanItem::PartialPlan(p) => p.serialize(s),
        }
    }
}

/// Named signals, evaluated in the order written (each may use the ones before it).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Signals(pub Vec<(String, ExprSrc)>);

impl<'de> Deserialize<'de> for Signals {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct V;
        impl<'de> Visitor<'de> for V {
            type Value = Signals;
            fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
                f.write_str("an object of signal name to expression")
            }
            fn visit_map<A: MapAccess<'de>>(self, mut m: A) -> Result<Signals, A::Error> {
                let mut out: Vec<(String, ExprSrc)> = Vec::new();
                while let Some((k, v)) = m.next_entry::<String, ExprSrc>()? {
                    if out.iter().any(|(n, _)| *n == k) {
                        return Err(de::Error::custom(format!("signal `{k}` is defined twice")));
                    }
                    out.push((k, v));
                }
                Ok(Signals(out))
            }
        }
        d.deserialize_map(V)
    }
}

impl Serialize for Signals {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        let mut m = s.serialize_map(Some(self.0.len()))?;
        for (k, v) in &self.0 {
            m.serialize_entry(k, v)?;
        }
        m.end()
    }
}

// ---------------------------------------------------------------------------
// Missions (docs/mission.md)
// ---------------------------------------------------------------------------

/// A scheduled change of the control interrupt vector (§6.3).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CivDoc {
    /// Mission time of the change, s (absent in a live change: now).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    #[serde(deserialize_with = "some")]
    pub at: Option<f64>,
    /// Name of the behavior whose CIV entry changes.
    pub behavior: String,
    /// New value; `false` inhibits the behavior.
    pub value: bool,
}

/// Whether the mission's successful executions enter the behavior bank.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum BankMode {
    /// Promote by the emergent-behavior rule (default).
    #[default]
    Append,
    /// Do not touch the bank.
    Off,
}

/// The mission's `bank` field (docs/bank.md): the mode alone (`"append"`,
/// `"off"`), or an object with the mode and the thresholds of what is worth
/// promoting and of near-duplicate groups. A threshold left out takes its
/// default ([`crate::limits`]); a document without thresholds is written
/// back as the mode string.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BankOptions {
    /// `append` (default) or `off`.
    #[serde(default)]
    pub mode: BankMode,
    /// Least executed duration of a promoted node, s (default: the mission's `dt`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub min_duration: Option<f64>,
    /// Least displacement: a node must move its robot at least this far
    /// (net, or along its path) or turn it by `min_turn`, or change another
    /// state variable by this much (default [`crate::limits::DEFAULT_MIN_DISPLACEMENT`]).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub min_displacement: Option<f64>,
    /// Least heading change, rad (default [`crate::limits::DEFAULT_MIN_TURN`]).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub min_turn: Option<f64>,
    /// Near-duplicate tolerance on the displacement `(dx, dy)` of the effect
    /// (default [`crate::limits::DEFAULT_GROUP_DISPLACEMENT`]; 0 groups exact duplicates only).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub group_displacement: Option<f64>,
    /// Near-duplicate tolerance on `dtheta`, rad (default [`crate::limits::DEFAULT_GROUP_TURN`]).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub group_turn: Option<f64>,
    /// Most skills the library keeps per model and sensor layout after this
    /// mission (default: the server's `--skill-library`); the others are
    /// retired (docs/bank.md, "A bounded library").
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub library: Option<u32>,
    /// Whether a planner mission's single partial plans and behaviors are
    /// promoted besides its skills (default true; false: skills only, the
    /// others refused `step`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub steps: Option<bool>,
}

impl BankOptions {
    /// No threshold given: the document's `bank` is the mode string.
    pub fn is_mode_only(&self) -> bool {
        self.min_duration.is_none()
            && self.min_displacement.is_none()
            && self.min_turn.is_none()
            && self.group_displacement.is_none()
            && self.group_turn.is_none()
            && self.library.is_none()
            && self.steps.is_none()
    }
}

impl From<BankMode> for BankOptions {
    fn from(mode: BankMode) -> BankOptions {
        BankOptions {
            mode,
            ..BankOptions::default()
        }
    }
}

/// `doc.bank == BankMode::Append` reads the mode.
impl PartialEq<BankMode> for BankOptions {
    fn eq(&self, other: &BankMode) -> bool {
        self.mode == *other
    }
}

/// The `bank` field of a mission: a mode string or a [`BankOptions`] object.
pub mod bank_field {
    use super::{from_map, json_kind, BankMode, BankOptions};
    use serde::{de, Deserialize, Deserializer, Serialize, Serializer};

    /// Reads `"append"`, `"off"` or an options object.
    pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<BankOptions, D::Error> {
        match serde_json::Value::deserialize(d)? {
            serde_json::Value::String(s) => BankMode::deserialize(serde_json::Value::String(s))
                .map(BankOptions::from)
                .map_err(de::Error::custom),
            serde_json::Value::Object(map) => from_map(map),
            other => Err(de::Error::custom(format!(
                "expected \"append\", \"off\" or an object of bank options, found {}",
                json_kind(&other)
            ))),
        }
    }

    /// Writes the mode string when no threshold is given, else the object.
    pub fn serialize<S: Serializer>(v: &BankOptions, s: S) -> Result<S::Ok, S::Error> {
        if v.is_mode_only() {
            v.mode.serialize(s)
        } else {
            v.serialize(s)
        }
    }
}

/// A planner that generates the plan instead of a written one.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum PlannerDoc {
    /// Example 6.2.3: one turn-move-turn partial plan per leg.
    Waypoints {
        /// `[x, y, theta]` per waypoint.
        waypoints: Vec<[f64; 3]>,
        /// |α| of every atom (default 1).
        #[serde(default = "one")]
        speed: f64,
        /// Name of the alphabet's move atom (default `move`).
        #[serde(default = "default_move", rename = "move")]
        move_atom: String,
        /// Name of the alphabet's turn atom (default `turn`).
        #[serde(default = "default_turn", rename = "turn")]
        turn_atom: String,
    },
    /// §6.5: the reactive planner for nonholonomic mobile robots.
    Pnmr(PnmrDoc),
}

/// Parameters of the PNMR planner (§6.5); every one has a default.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PnmrDoc {
    /// Name of the ring sensor the planner reads.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    #[serde(deserialize_with = "some")]
    pub sensor: Option<String>,
    /// Speed bound v_max of g(f_a, f_r).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    #[serde(deserialize_with = "some")]
    pub v_max: Option<f64>,
    /// Gain k of g(f_a, f_r) = 1 / (k (|f_a| + |f_r|)).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    #[serde(deserialize_with = "some")]
    pub k: Option<f64>,
    /// Critical radius of the obstacle-free disk below which the robot traces boundaries.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    #[serde(deserialize_with = "some")]
    pub critical_radius: Option<f64>,
    /// Safety margin ε of the collision interrupt ξ_nc (eq. 11).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    #[serde(deserialize_with = "some")]
    pub epsilon: Option<f64>,
    /// Permitted trace distance f_s before retracing (§6.5.2).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    #[serde(deserialize_with = "some")]
    pub trace_distance: Option<f64>,
    /// Growth factor α > 1 of f_s after a failed pair of traces.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    #[serde(deserialize_with = "some")]
    pub trace_growth: Option<f64>,
    /// Upper bound on partial plans generated.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    #[serde(deserialize_with = "some")]
    pub max_partial_plans: Option<usize>,
    /// Reuse what earlier missions learned in the stored world (§6.5.3), default true.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    #[serde(deserialize_with = "some")]
    pub learn: Option<bool>,
    /// Draw on bank entries for candidate behaviors, default true.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    #[serde(deserialize_with = "some")]
    pub use_bank: Option<bool>,
    /// How each free step picks its control point: `map` (the default: on the
    /// shortest path through what the robot has seen) or `potential` (the
    /// paper's Coulomb-like field of §6.5.1).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    #[serde(deserialize_with = "some")]
    pub guide: Option<Guide>,
}

/// The rule a PNMR free step picks its control point by.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Guide {
    /// The shortest path through the known map (hit points inflated by the
    /// robot's clearance, unknown space taken as free), cut to what the rays
    /// certify free.
    #[default]
    Map,
    /// The paper's rule (§6.5.1): the resultant of the Coulomb-like field
    /// meets the obstacle-free disk's circumference.
    Potential,
}

impl Guide {
    /// The paper's rule (for reports stored before the map guide).
    pub fn potential() -> Guide {
        Guide::Potential
    }

    /// The name used in documents and reports.
    pub fn as_str(self) -> &'static str {
        match self {
            Guide::Map => "map",
            Guide::Potential => "potential",
        }
    }
}

fn one() -> f64 {
    1.0
}
fn default_move() -> String {
    "move".into()
}
fn default_turn() -> String {
    "turn".into()
}
fn default_tau() -> f64 {
    DEFAULT_TAU
}
fn default_dt() -> f64 {
    DEFAULT_DT
}
fn default_max_time() -> f64 {
    crate::limits::DEFAULT_MAX_TIME
}

/// τ of a mission that gives none (the price of one switch in Θ = T + τ|π|).
pub const DEFAULT_TAU: f64 = 1.0;
/// The integration step of a mission that gives none, s.
pub const DEFAULT_DT: f64 = 0.01;

/// A mission document (docs/mission.md).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, try_from = "MissionDocShape")]
pub struct MissionDoc {
    /// Name.
    pub name: String,
    /// Free text.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    #[serde(deserialize_with = "some")]
    pub description: Option<String>,
    /// An inline world (or give `world_id`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    #[serde(deserialize_with = "some")]
    pub world: Option<WorldDoc>,
    /// A stored world.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    #[serde(deserialize_with = "some")]
    pub world_id: Option<i64>,
    /// The robot (required unless the mission gives `machines`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    #[serde(deserialize_with = "some")]
    pub robot: Option<RobotDoc>,
    /// Initial state, one value per model state (a unicycle may omit theta;
    /// required unless the mission gives `machines`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    #[serde(deserialize_with = "some")]
    pub start: Option<Vec<f64>>,
    /// Several kinetic state machines on one clock (§6.3, docs/mission.md),
    /// instead of the top-level `robot`, `start`, `alphabet`, `signals`,
    /// `plan`, `goal`, `planner` and `civ`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    #[serde(deserialize_with = "some")]
    pub machines: Option<Vec<MachineDoc>>,
    /// Mission time at the start, s (default 0; a bank replay starts at its
    /// source's start time so that time-dependent signals agree).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    #[serde(deserialize_with = "some")]
    pub start_time: Option<f64>,
    /// Held readings of the sampled sensors (those with a `rate`) at the
    /// start, concatenated in sensor order: a bank replay continues its
    /// source's samples instead of sampling afresh between two sample instants.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    #[serde(deserialize_with = "some")]
    pub start_readings: Option<Vec<f64>>,
    /// An inline alphabet (or give `alphabet_id`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    #[serde(deserialize_with = "some")]
    pub alphabet: Option<AlphabetDoc>,
    /// A stored alphabet.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    #[serde(deserialize_with = "some")]
    pub alphabet_id: Option<i64>,
    /// Named signals.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    #[serde(deserialize_with = "some")]
    pub signals: Option<Signals>,
    /// The plan Γ: partial plans in order (or give `planner`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    #[serde(deserialize_with = "some")]
    pub plan: Option<Vec<PartialPlanItem>>,
    /// Mission goal: the mission ends `goal_reached` when the centre enters it.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    #[serde(deserialize_with = "some")]
    pub goal: Option<GoalDoc>,
    /// A planner instead of a written plan.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    #[serde(deserialize_with = "some")]
    pub planner: Option<PlannerDoc>,
    /// τ of Θ = T + τ|Γ| (eq. 5), default 1.
    #[serde(default = "default_tau")]
    pub tau: f64,
    /// Integration step, s (default 0.01).
    #[serde(default = "default_dt")]
    pub dt: f64,
    /// Cap on mission time, s (default 10 000).
    #[serde(default = "default_max_time")]
    pub max_time: f64,
    /// Scheduled control-interrupt-vector changes.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub civ: Vec<CivDoc>,
    /// Bank mode and thresholds (default `append` with the default thresholds).
    #[serde(default, with = "bank_field")]
    pub bank: BankOptions,
    /// Trajectory sampling interval, s (default: every integration step's
    /// multiple that keeps at most a few thousand samples; event instants are always kept).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    #[serde(deserialize_with = "some")]
    pub sample_interval: Option<f64>,
}

/// The shape of a mission document as read, before the rule that a mission
/// without `machines` gives `robot` and `start` ([`MissionDoc`]).
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct MissionDocShape {
    name: String,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    #[serde(deserialize_with = "some")]
    description: Option<String>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    #[serde(deserialize_with = "some")]
    world: Option<WorldDoc>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    #[serde(deserialize_with = "some")]
    world_id: Option<i64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    #[serde(deserialize_with = "some")]
    robot: Option<RobotDoc>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    #[serde(deserialize_with = "some")]
    start: Option<Vec<f64>>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    #[serde(deserialize_with = "some")]
    machines: Option<Vec<MachineDoc>>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    #[serde(deserialize_with = "some")]
    start_time: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    #[serde(deserialize_with = "some")]
    start_readings: Option<Vec<f64>>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    #[serde(deserialize_with = "some")]
    alphabet: Option<AlphabetDoc>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    #[serde(deserialize_with = "some")]
    alphabet_id: Option<i64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    #[serde(deserialize_with = "some")]
    signals: Option<Signals>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    #[serde(deserialize_with = "some")]
    plan: Option<Vec<PartialPlanItem>>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    #[serde(deserialize_with = "some")]
    goal: Option<GoalDoc>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    #[serde(deserialize_with = "some")]
    planner: Option<PlannerDoc>,
    #[serde(default = "default_tau")]
    tau: f64,
    #[serde(default = "default_dt")]
    dt: f64,
    #[serde(default = "default_max_time")]
    max_time: f64,
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    civ: Vec<CivDoc>,
    #[serde(default, with = "bank_field")]
    bank: BankOptions,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    #[serde(deserialize_with = "some")]
    sample_interval: Option<f64>,
}

impl TryFrom<MissionDocShape> for MissionDoc {
    type Error = String;

    fn try_from(d: MissionDocShape) -> Result<Self, String> {
        if d.machines.is_none() {
            for (field, given) in [("robot", d.robot.is_some()), ("start", d.start.is_some())] {
                if !given {
                    return Err(format!("missing field `{field}`"));
                }
            }
        }
        Ok(MissionDoc {
            name: d.name,
            description: d.description,
            world: d.world,
            world_id: d.world_id,
            robot: d.robot,
            start: d.start,
            machines: d.machines,
            start_time: d.start_time,
            start_readings: d.start_readings,
            alphabet: d.alphabet,
            alphabet_id: d.alphabet_id,
            signals: d.signals,
            plan: d.plan,
            goal: d.goal,
            planner: d.planner,
            tau: d.tau,
            dt: d.dt,
            max_time: d.max_time,
            civ: d.civ,
            bank: d.bank,
            sample_interval: d.sample_interval,
        })
    }
}

/// The top-level fields of a single-robot mission that a mission with
/// `machines` gives inside each machine instead (the notation's sections
/// of a machine, the validator's per-machine paths).
pub const PER_MACHINE: [&str; 9] = [
    "robot",
    "start",
    "alphabet",
    "alphabet_id",
    "signals",
    "plan",
    "goal",
    "planner",
    "civ",
];

/// One kinetic state machine of a mission with `machines` (§6.3): its own
/// robot, start, alphabet, signals, plan or planner, goal and CIV schedule;
/// the world, `dt`, `tau`, `max_time` and `bank` are the mission's.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MachineDoc {
    /// Its name: other machines read its state as `name.x`, `name.pp`, `name.done`.
    pub name: String,
    /// Free text.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    #[serde(deserialize_with = "some")]
    pub description: Option<String>,
    /// The robot.
    pub robot: RobotDoc,
    /// Initial state, one value per model state (a unicycle may omit theta).
    pub start: Vec<f64>,
    /// An inline alphabet (or give `alphabet_id`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    #[serde(deserialize_with = "some")]
    pub alphabet: Option<AlphabetDoc>,
    /// A stored alphabet.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    #[serde(deserialize_with = "some")]
    pub alphabet_id: Option<i64>,
    /// Named signals.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    #[serde(deserialize_with = "some")]
    pub signals: Option<Signals>,
    /// The plan Γ (or give `planner`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    #[serde(deserialize_with = "some")]
    pub plan: Option<Vec<PartialPlanItem>>,
    /// This machine's goal.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    #[serde(deserialize_with = "some")]
    pub goal: Option<GoalDoc>,
    /// A planner instead of a written plan.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    #[serde(deserialize_with = "some")]
    pub planner: Option<PlannerDoc>,
    /// Scheduled changes of this machine's control interrupt vector.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub civ: Vec<CivDoc>,
}

/// What one machine of a mission with `machines` did (docs/mission.md).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct MachineExecution {
    /// The machine's name.
    pub name: String,
    /// How this machine ended: `completed` (its plan ran out),
    /// `goal_reached`, or the mission's ending outcome.
    pub outcome: Option<Outcome>,
    /// A note on the outcome.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    #[serde(deserialize_with = "some")]
    pub message: Option<String>,
    /// T, |Γ|, τ, Θ, switches of its plan.
    pub performance: Performance,
    /// Its state at the end.
    pub final_state: Vec<f64>,
    /// Mission time when its plan ended (or the mission's end).
    pub final_time: f64,
    /// Its executed nodes, in the order they ended.
    pub events: Vec<Event>,
    /// Its `[time, x, y, theta]` samples.
    pub trajectory: Vec<[f64; 4]>,
    /// A planner machine's report.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    #[serde(deserialize_with = "some")]
    pub planner: Option<crate::planner::PlannerReport>,
}

// ---------------------------------------------------------------------------
// Results (docs/semantics.md, docs/mission.md)
// ---------------------------------------------------------------------------

/// Kind of an executed node.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum NodeKind {
    /// An atom.
    Atom,
    /// A behavior.
    Behavior,
    /// A partial plan.
    PartialPlan,
}

/// Why a node stopped.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Reason {
    /// Its own timer expired (not an interrupt).
    Timer,
    /// Its own ξ (or, for a behavior, ξ^b ∧ CIV) fell.
    Interrupt,
    /// ξ^a was false when the atom would start: zero duration.
    Skipped,
    /// The control interrupt vector inhibited the behavior.
    Inhibited,
    /// An enclosing node ended.
    Parent,
    /// A repeating node whose whole pass took zero time.
    Stalled,
    /// Its children ran out.
    Completed,
    /// The goal disk was entered.
    Goal,
    /// The robot touched an obstacle.
    Collision,
    /// The mission's time cap was reached.
    MaxTime,
}

/// One executed node (docs/semantics.md).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Event {
    /// Atom, behavior or partial plan.
    pub kind: NodeKind,
    /// The node's name.
    pub name: String,
    /// `[p]`, `[p, b]` or `[p, b, a]` followed by the pass of the innermost
    /// repeating container (the behavior's pass for an atom, the partial plan's
    /// pass for a behavior, 0 for a partial plan).
    pub path: Vec<usize>,
    /// The pass of the enclosing partial plan.
    #[serde(default)]
    pub pp_pass: usize,
    /// Start, mission time.
    pub start: f64,
    /// End, mission time.
    pub end: f64,
    /// Why it stopped.
    pub reason: Reason,
    /// The interrupt level of what stopped it, null when nothing did.
    pub level: Option<u8>,
    /// For atoms: the α it ran with.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    #[serde(deserialize_with = "some")]
    pub alpha: Option<Vec<f64>>,
    /// For atoms: the β it was given.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    #[serde(deserialize_with = "some")]
    pub beta: Option<f64>,
    /// For behaviors and partial plans: the state when it started.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    #[serde(deserialize_with = "some")]
    pub start_state: Option<Vec<f64>>,
    /// For behaviors and partial plans: the state when it ended.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    #[serde(deserialize_with = "some")]
    pub end_state: Option<Vec<f64>>,
    /// For behaviors and partial plans of a robot with sampled sensors: their
    /// held readings when it started (see [`MissionDoc::start_readings`]).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    #[serde(deserialize_with = "some")]
    pub start_readings: Option<Vec<f64>>,
    /// For behaviors and partial plans: the path length the robot's centre
    /// travelled while it ran.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    #[serde(deserialize_with = "some")]
    pub distance: Option<f64>,
    /// The machine whose node it is, in a mission with `machines` (set on
    /// the live Server-Sent Events; the result lists events per machine).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    #[serde(deserialize_with = "some")]
    pub machine: Option<String>,
}

/// How a mission ended.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Outcome {
    /// The plan ran out.
    Completed,
    /// The mission goal was reached.
    GoalReached,
    /// The robot touched an obstacle.
    Collision,
    /// The time (or step) cap was reached.
    MaxTime,
    /// Endless chattering: too many atom starts in too short a time.
    Zeno,
    /// Cancelled by a user.
    Cancelled,
    /// The engine or the planner could not go on.
    Error,
}

/// The measures of an execution (§6.2.1).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Performance {
    /// T(Γ) = Σ T(π), s.
    pub duration: f64,
    /// |Γ| = Σ |π|.
    pub length: usize,
    /// τ.
    pub tau: f64,
    /// Θ(Γ) = T(Γ) + τ|Γ| (eq. 5).
    pub theta: f64,
    /// Atoms actually executed.
    #[serde(default)]
    pub switches: usize,
    /// Length of the path travelled by the robot's centre.
    #[serde(default)]
    pub distance: f64,
}

/// The displacement of a bank entry, in the frame of its start pose.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Effect {
    /// Forward displacement.
    pub dx: f64,
    /// Leftward displacement.
    pub dy: f64,
    /// Heading change.
    pub dtheta: f64,
}

// ---------------------------------------------------------------------------
// The behavior bank (docs/bank.md)
// ---------------------------------------------------------------------------

/// Kind of a bank entry.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum EntryKind {
    /// A promoted behavior.
    Behavior,
    /// A promoted partial plan.
    PartialPlan,
}

/// The cleaned-up program of a bank entry, self-contained: it carries the
/// definitions of the atoms it uses, so a plan can inline it with any alphabet.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BankBody {
    /// The atoms the program uses, as defined in the source alphabet.
    pub atoms: Vec<AtomDoc>,
    /// The program: a behavior ...
    #[serde(default, skip_serializing_if = "Option::is_none")]
    #[serde(deserialize_with = "some")]
    pub behavior: Option<BehaviorDoc>,
    /// ... or a partial plan.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    #[serde(deserialize_with = "some")]
    pub partial_plan: Option<PartialPlanDoc>,
    /// Held readings of the source robot's sampled sensors when it started,
    /// so that a replay continues the same samples.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    #[serde(deserialize_with = "some")]
    pub start_readings: Option<Vec<f64>>,
}

/// Interrupts a promoted execution received, by level.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct InterruptCounts {
    /// Level-0 interrupts (including skipped atoms).
    pub level0: usize,
    /// Level-1 interrupts (partial plans only).
    pub level1: usize,
}

/// What a bank entry is, wherever it is held: the bank rule's candidate
/// (engine), a stored entry (`GET /v1/bank/{id}`) and a line of an export
/// (docs/bank.md). One home for these fields; the three flatten it, so the
/// JSON of an entry is unchanged.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct EntryCore {
    /// Canonical key for deduplication (atom identities, α, β rounded to
    /// 1e-9 relative): entries merge by it.
    pub key: String,
    /// The model's canonical name (`unicycle`, `point2d` or `custom:<digest>`).
    pub model: String,
    /// The cleaned program, with the definitions of its atoms.
    pub body: BankBody,
    /// T, |π|, τ, Θ of the cleaned program.
    pub performance: Performance,
    /// Displacement in the frame of the start pose.
    pub effect: Effect,
    /// Interrupts received, by level.
    pub interrupts: InterruptCounts,
    /// State when it started in the source mission.
    pub start_state: Vec<f64>,
    /// Mission time when it started in the source mission.
    pub start_time: f64,
    /// State when it ended in the source mission.
    pub end_state: Vec<f64>,
}

/// Why the bank rule promoted or refused one executed behavior or partial plan.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum DecisionReason {
    /// Stored as a new entry.
    Promoted,
    /// Equal (by canonical key) to an existing entry: `times_seen` went up.
    Duplicate,
    /// A behavior that received a level-1 interrupt (or stalled).
    Level1Interrupt,
    /// Ended or cut by a level-2 interrupt.
    Level2Interrupt,
    /// Inhibited by the control interrupt vector.
    Inhibited,
    /// The mission had a collision: nothing is promoted.
    Collision,
    /// The mission ended `zeno` (endless chattering): nothing is promoted.
    Zeno,
    /// The mission ended `error` (a cap or an engine fault): nothing is promoted.
    Error,
    /// Did not run to its end (cut by its parent's timer or by the mission's end).
    NotFinished,
    /// A partial plan with a goal that it did not reach.
    GoalMissed,
    /// Nothing executed (every atom skipped): nothing to store.
    Empty,
    /// A single partial plan or behavior of a planner mission with bank
    /// option `steps` false: only its skills are promoted.
    Step,
    /// Ran to its end but did too little to be a skill: shorter than the
    /// mission's `min_duration`, or moved and turned less than
    /// `min_displacement` and `min_turn`.
    TooSmall,
    /// Same structure (the same atoms in the same order) as a bank entry,
    /// with an effect within the group tolerance: `times_seen` of that entry,
    /// the group's representative, went up (a lower Θ replaces its body).
    NearDuplicate,
    /// The mission's bank mode is `off`.
    BankOff,
    /// It reads another machine of the mission (`a.x`, `a.done`...): it
    /// cannot run alone, so it is no skill of its own (§6.3, docs/bank.md).
    Coupled,
    /// A skill that fell out of its bounded library (per model and sensor
    /// layout, ranked by measured gain and use): kept and browsable, no
    /// longer retrieved.
    Retired,
}

/// What the engine reports of one simulated mission (the part of a mission
/// result that does not depend on the store).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Execution {
    /// How the mission ended.
    pub outcome: Option<Outcome>,
    /// A human-readable note on the outcome (e.g. which cap was hit).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    #[serde(deserialize_with = "some")]
    pub message: Option<String>,
    /// T, |Γ|, τ, Θ, switches.
    pub performance: Performance,
    /// The state at the end.
    pub final_state: Vec<f64>,
    /// Mission time at the end.
    pub final_time: f64,
    /// Every executed node, in the order they ended.
    pub events: Vec<Event>,
    /// `[time, x, y, theta]` samples, always including the event instants.
    pub trajectory: Vec<[f64; 4]>,
    /// Planner missions: the partial plans generated, their obstacle-free disks, what was reused.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    #[serde(deserialize_with = "some")]
    pub planner: Option<crate::planner::PlannerReport>,
    /// A mission with `machines`: what each machine did (the top-level
    /// `events` and `trajectory` are then empty).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub machines: Vec<MachineExecution>,
}

/// Reads an optional field that, when present, must hold a value: `null` is
/// refused like any other wrong type (the contract gives these fields no
/// `null`; leave the field out instead).
fn some<'de, D, T>(d: D) -> Result<Option<T>, D::Error>
where
    D: serde::Deserializer<'de>,
    T: Deserialize<'de>,
{
    T::deserialize(d).map(Some)
}

#[cfg(test)]
mod bank_options_tests {
    use super::{BankMode, BankOptions};
    use serde::{Deserialize, Serialize};

    #[derive(Serialize, Deserialize)]
    struct Holder {
        #[serde(default, with = "super::bank_field")]
        bank: BankOptions,
    }

    fn read(v: serde_json::Value) -> Result<BankOptions, String> {
        serde_json::from_value::<Holder>(serde_json::json!({ "bank": v }))
            .map(|h| h.bank)
            .map_err(|e| e.to_string())
    }

    #[test]
    fn the_string_and_the_object_forms() {
        assert_eq!(
            read("append".into()).unwrap(),
            BankOptions::from(BankMode::Append)
        );
        assert_eq!(
            read("off".into()).unwrap(),
            BankOptions::from(BankMode::Off)
        );
        let o = read(serde_json::json!({"min_duration": 0.5, "group_turn": 0.1})).unwrap();
        assert_eq!(o.mode, BankMode::Append);
        assert_eq!((o.min_duration, o.group_turn), (Some(0.5), Some(0.1)));
        assert_eq!(o.min_turn, None);
        // Written back: the mode string when no threshold is given.
        let back =
            |b: BankOptions| serde_json::to_value(Holder { bank: b }).unwrap()["bank"].clone();
        assert_eq!(back(BankMode::Off.into()), serde_json::json!("off"));
        assert_eq!(
            back(o),
            serde_json::json!({"mode": "append", "min_duration": 0.5, "group_turn": 0.1})
        );
        let e = read(serde_json::json!({"min_durration": 1})).unwrap_err();
        assert!(e.contains("min_durration"), "{e}");
        let e = read(serde_json::json!(true)).unwrap_err();
        assert!(e.contains("a boolean"), "{e}");
        assert!(read("sometimes".into()).is_err());
    }
}
