//! Documents parsed once into validated domain types: a mission document
//! becomes a [`Mission`] whose atoms, scaled atoms, behaviors and partial plans
//! (§6.2) are compiled and resolved, every number checked.
//!
//! [`prepare`] checks the sections of a mission in order, one module each:
//! `world`, `robot` (model and sensors), `scope` (identifiers, slots,
//! signals), `start`, `alphabet`, `plan` (behaviors, partial plans, bank
//! references, the waypoint and PNMR planners), `civ`, `bank` (the
//! thresholds of the bank rule) and `horizon` (the
//! times and the step count). Every error names the path of the offending
//! field, e.g. `plan[0].behaviors[1].atoms[0].alpha`, and all of a document's
//! errors are reported at once.

mod alphabet;
mod analyze;
mod bank;
mod civ;
mod horizon;
mod machines;
mod plan;
mod robot;
mod scope;
mod start;
mod world;

pub use alphabet::validate_alphabet;
pub use analyze::{analyze, simple_alphabet, steering_warning};
pub use bank::BankRule;
pub use machines::{single_document, ForeignRead, ForeignValue, Machine, MAX_MACHINES};
pub use robot::fnv_hex;
pub use world::validate_world;

use crate::expr::{Expr, Scope};
use crate::geometry::Obstacles;
use crate::language::{Alphabet, Atom, Goal, PartialPlan};
use crate::model::Model;
use crate::sensors::Sensor;
use mdle_wire::doc::{
    AlphabetDoc, AtomDoc, BankBody, ExprSrc, MissionDoc, PartialPlanDoc, PnmrDoc, WorldDoc,
};
use serde::Serialize;
use std::collections::HashMap;
use std::sync::Arc;

pub use mdle_wire::limits::{
    MAX_COORD, MAX_DT, MAX_OBSTACLES, MAX_RING_COUNT, MAX_STEPS, MAX_TIME, MAX_TIMER, MIN_DT,
};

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
    /// Every `{"bank": id}` in the plan, in order, with its field path.
    pub bank: Vec<BankRef>,
    /// Every machine's `alphabet_id` (a mission with `machines`), with its field path.
    pub machine_alphabets: Vec<(String, i64)>,
}

/// A `{"bank": id}` of a plan.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct BankRef {
    /// Its field path (`plan[0].bank`, `plan[1].behaviors[2].bank`).
    pub path: String,
    /// The bank entry.
    pub id: i64,
}

impl References {
    /// The bank entries referred to, in order (an entry named twice is listed twice).
    pub fn bank_ids(&self) -> impl Iterator<Item = i64> + '_ {
        self.bank.iter().map(|r| r.id)
    }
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
    pub world_memory: Option<mdle_wire::planner::WorldMemory>,
    /// Bank entries a planner may draw on (same model), best Θ first.
    pub bank_pool: Vec<PoolEntry>,
    /// The stored alphabets of a mission's machines, by id.
    pub alphabets: HashMap<i64, AlphabetDoc>,
    /// Skills a planner may draw on where it would begin a trace or enter a
    /// pocket (same model and sensor layout, not retired; docs/bank.md).
    pub skills: Vec<SkillEntry>,
}

/// A skill offered to a planner: a bank entry with the situation it solved.
#[derive(Clone, Debug)]
pub struct SkillEntry {
    /// Bank entry id.
    pub id: i64,
    /// Its readable name.
    pub name: String,
    /// The cleaned program (a partial plan).
    pub body: BankBody,
    /// What the ring read where it began, and where the goal lay.
    pub situation: mdle_wire::skill::Situation,
    /// Its displacement in its start frame.
    pub effect: mdle_wire::doc::Effect,
    /// Its measures.
    pub performance: mdle_wire::doc::Performance,
    /// Mean measured gain in Θ over its uses, if it was used.
    pub gain: Option<f64>,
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

/// The ids a mission document refers to (with `machines`, every machine's).
pub fn references(doc: &MissionDoc) -> References {
    let mut bank = Vec::new();
    plan_bank_refs(&mut bank, "", doc.plan.as_deref());
    let mut machine_alphabets = Vec::new();
    for (k, m) in doc.machines.iter().flatten().enumerate() {
        let prefix = format!("machines[{k}].");
        plan_bank_refs(&mut bank, &prefix, m.plan.as_deref());
        if let Some(id) = m.alphabet_id {
            machine_alphabets.push((format!("{prefix}alphabet_id"), id));
        }
    }
    References {
        world_id: doc.world_id,
        alphabet_id: doc.alphabet_id,
        bank,
        machine_alphabets,
    }
}

/// The `{"bank": id}` of a plan, their paths prefixed with `prefix`.
fn plan_bank_refs(
    bank: &mut Vec<BankRef>,
    prefix: &str,
    plan: Option<&[mdle_wire::doc::PartialPlanItem]>,
) {
    use mdle_wire::doc::{BehaviorItem, PartialPlanItem};
    for (i, pp) in plan.into_iter().flatten().enumerate() {
        match pp {
            PartialPlanItem::Bank(b) => bank.push(BankRef {
                path: format!("{prefix}plan[{i}].bank"),
                id: b.bank,
            }),
            PartialPlanItem::PartialPlan(p) => {
                for (j, b) in p.behaviors.iter().enumerate() {
                    if let BehaviorItem::Bank(b) = b {
                        bank.push(BankRef {
                            path: format!("{prefix}plan[{i}].behaviors[{j}].bank"),
                            id: b.bank,
                        });
                    }
                }
            }
        }
    }
}

// ---------------------------------------------------------------------------
// The validated mission
// ---------------------------------------------------------------------------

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
    /// Bank mode and thresholds, defaults filled in.
    pub bank: BankRule,
    /// Trajectory sampling interval.
    pub sample_interval: f64,
    /// What the caller resolved (bank pool and world memory for planners).
    pub resolved: Resolved,
    /// The slots of this machine's scope that hold another machine's values
    /// (`a.x`, `a.pp`, `a.done`), filled by the engine of several machines;
    /// empty for a mission of one robot.
    pub foreign: Vec<ForeignRead>,
    /// A mission with `machines` (§6.3): each machine validated as a mission
    /// of its own (sharing the world, `dt`, `tau`, `max_time` and `bank`).
    /// The single-robot fields above then describe the first machine.
    pub machines: Vec<Machine>,
}

/// Validates a mission document against the stored documents it refers to,
/// parsing it once into a [`Mission`]. Every error names its field.
pub fn prepare(doc: &MissionDoc, resolved: &Resolved) -> Result<Mission, ValidationErrors> {
    if doc.machines.is_some() {
        return machines::prepare(doc, resolved);
    }
    let mut errs = Errors::default();
    let (Some(robot), Some(start)) = (&doc.robot, &doc.start) else {
        for (field, given) in [
            ("robot", doc.robot.is_some()),
            ("start", doc.start.is_some()),
        ] {
            if !given {
                errs.push(field, "required (or give `machines`)");
            }
        }
        return Err(ValidationErrors(errs.0));
    };
    prepare_one(doc, robot, start, resolved, &[])
}

/// Validates one kinetic state machine's mission: `robot` and `start` are
/// the document's (or a machine's), `foreign` the other machines' names its
/// expressions may read (placed before the signals, which may read them).
fn prepare_one(
    doc: &MissionDoc,
    robot_doc: &mdle_wire::doc::RobotDoc,
    start_doc: &[f64],
    resolved: &Resolved,
    foreign: &[String],
) -> Result<Mission, ValidationErrors> {
    let mut errs = Errors::default();
    let (world_doc, shapes) = world::world(&mut errs, doc, resolved);
    let (model, sensors) = robot::robot(&mut errs, robot_doc);
    let Some(model) = model else {
        // Nothing else can be checked without the model but the times.
        horizon::horizon(&mut errs, doc, &plan::Planned::default());
        return Err(ValidationErrors(errs.0));
    };
    let scoped = scope::scope(&mut errs, doc, &model, &sensors, foreign);
    let start = start::start(&mut errs, start_doc, &model);
    let (alphabet_doc, alphabet) = alphabet::alphabet(
        &mut errs,
        doc,
        &robot_doc.model,
        resolved,
        model.inputs.len(),
        &scoped.scope,
    );
    let planned = plan::plan(
        &mut errs,
        doc,
        resolved,
        &plan::Context {
            model: &model,
            sensors: &sensors,
            scoped: &scoped,
            alphabet_doc: alphabet_doc.as_ref(),
            alphabet: &alphabet,
            start: &start,
        },
    );
    let civ = civ::civ(&mut errs, doc, &planned);
    let bank = bank::bank(&mut errs, doc);
    let horizon = horizon::horizon(&mut errs, doc, &planned);
    if !errs.0.is_empty() {
        return Err(ValidationErrors(errs.0));
    }
    Ok(Mission {
        doc: doc.clone(),
        world_doc: world_doc.unwrap_or_else(world::empty),
        world: Arc::new(Obstacles::new(shapes)),
        radius: robot_doc.radius,
        model,
        sensors,
        scope: scoped.scope,
        layout: scoped.layout,
        signals: scoped.signals,
        alphabet,
        plan: planned.plan,
        planner: planned.planner,
        goal: scoped.goal,
        start,
        start_time: horizon.start_time,
        tau: doc.tau,
        dt: doc.dt,
        max_time: doc.max_time,
        civ,
        bank,
        sample_interval: horizon.sample_interval,
        resolved: resolved.clone(),
        foreign: Vec::new(),
        machines: Vec::new(),
    })
}

impl Mission {
    /// Compiles an expression against the mission's scope (planners build
    /// partial plans while the mission runs).
    pub fn compile(&self, src: &str) -> Result<Expr, crate::expr::ExprError> {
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
        let lang = plan::Lang {
            atoms,
            invalid: &[],
            inputs: self.model.inputs.len(),
            alpha_range: None,
            scope: &self.scope,
        };
        let bank = plan::BankSource {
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
        let atoms = alphabet::build_atoms(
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

fn finish<T>(errs: Errors, v: T) -> Result<T, ValidationErrors> {
    if errs.0.is_empty() {
        Ok(v)
    } else {
        Err(ValidationErrors(errs.0))
    }
}
