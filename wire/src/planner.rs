//! What a planner reports about the partial plans it generated (§6.4-§6.5):
//! typed, so that the bank rule and the service read named fields, and
//! serialized only at the edge (in a mission's result under `planner`).

use crate::doc::{AtomDoc, Guide, Outcome, PartialPlanDoc, Reason};
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;

/// A planner's report of one mission.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct PlannerReport {
    /// Which planner (`pnmr`).
    pub kind: String,
    /// The ring sensor it read.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub sensor: Option<String>,
    /// Its parameters as resolved from the document and the robot.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub params: Option<PnmrParams>,
    /// The atoms of the partial plans it generated (its own alphabet).
    pub atoms: Vec<AtomDoc>,
    /// The partial plans generated, in execution order: index p is the p-th
    /// partial plan of the executed plan (the `path[0]` of its events).
    pub partial_plans: Vec<PartialPlanDoc>,
    /// Why each partial plan was chosen and how it ended, same order.
    #[serde(default)]
    pub partial_plans_info: Vec<PartialPlanInfo>,
    /// Partial plans per mode (`free`, `trace`, `retrace`, `shortcut`, `bank`).
    #[serde(default)]
    pub modes: BTreeMap<String, usize>,
    /// The obstacle-free disks `[x, y, r]` it steered in.
    #[serde(default)]
    pub disks: Vec<[f64; 3]>,
    /// Boundary points in its world map.
    #[serde(default)]
    pub world_map_points: usize,
    /// Where boundary tracing began, and how often.
    #[serde(default)]
    pub hit_points: Vec<HitPoint>,
    /// Largest pose error after retracing (Remark 6.5.2).
    #[serde(default)]
    pub retrace_error: f64,
    /// The proximity sensor ξ_nc also read, if any.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub proximity: Option<String>,
    /// Back-offs after the proximity floor stopped a move.
    #[serde(default)]
    pub backoffs: usize,
    /// The known map of the map guide, when it steered.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub known_map: Option<KnownMapReport>,
    /// What it reused of the world memory (§6.5.3).
    #[serde(default)]
    pub reused: Reuse,
    /// Bank entries whose programs it ran (each counts as a use).
    #[serde(default)]
    pub bank_used: Vec<i64>,
    /// The local situations this mission resolved (docs/bank.md, "Skills"):
    /// runs of consecutive partial plans from where the robot stopped getting
    /// nearer the goal to where it was nearer again, each with what the ring
    /// read where it began. The bank rule judges each as one partial plan.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub skills: Vec<SkillSpan>,
    /// The mission's bound on the skills kept per model and sensor layout
    /// (its bank option `library`), if it set one.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub skill_library: Option<u32>,
    /// Σ of the planned Θ of its partial plans.
    #[serde(default)]
    pub planned_theta: f64,
    /// Θ of what ran: executed durations plus τ|Γ|.
    #[serde(default)]
    pub theta: f64,
    /// The world memory after this mission (stored per world by the service).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub world_memory: Option<WorldMemory>,
    /// How the mission ended, as the planner saw it.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub outcome: Option<Outcome>,
    /// Why the goal was not reached, when it was not.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub message: Option<String>,
}

/// What the map guide's known map held at the end, and what its searches cost.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct KnownMapReport {
    /// Boundary points known (one per 0.1 m square).
    pub points: usize,
    /// Cells of its grid.
    pub cells: usize,
    /// Shortest-path searches run (the cached path was reused otherwise).
    pub searches: usize,
    /// Cells those searches expanded.
    pub expansions: usize,
}

/// PNMR's parameters after defaults.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct PnmrParams {
    /// v_max of g(f_a, f_r).
    pub v_max: f64,
    /// k of g(f_a, f_r).
    pub k: f64,
    /// Critical radius of the obstacle-free disk.
    pub critical_radius: f64,
    /// ε of ξ_nc.
    pub epsilon: f64,
    /// f_s, the permitted trace distance.
    pub trace_distance: f64,
    /// α of f_s ← α f_s.
    pub trace_growth: f64,
    /// Bound on partial plans.
    pub max_partial_plans: usize,
    /// Distance kept from a traced boundary.
    pub trace_offset: f64,
    /// Whether the world memory is used.
    pub learn: bool,
    /// Whether the bank is drawn on.
    pub use_bank: bool,
    /// How free steps pick their control point (reports stored before the
    /// map guide existed read `potential`).
    #[serde(default = "Guide::potential")]
    pub guide: Guide,
}

/// The planning modes of PNMR.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum PlanMode {
    /// A step in the obstacle-free disk (§6.5.1).
    Free,
    /// Boundary tracing (§6.5.2).
    Trace,
    /// Retracing with −α (Remark 6.5.2), or a back-off.
    Retrace,
    /// Following the remembered plan (§6.5.3).
    Shortcut,
    /// A bank entry run as a step.
    Bank,
}

impl PlanMode {
    /// Every mode, in report order.
    pub const ALL: [PlanMode; 5] = [
        PlanMode::Free,
        PlanMode::Trace,
        PlanMode::Retrace,
        PlanMode::Shortcut,
        PlanMode::Bank,
    ];

    /// The wire name.
    pub fn as_str(self) -> &'static str {
        match self {
            PlanMode::Free => "free",
            PlanMode::Trace => "trace",
            PlanMode::Retrace => "retrace",
            PlanMode::Shortcut => "shortcut",
            PlanMode::Bank => "bank",
        }
    }
}

/// A candidate partial plan weighed by its Θ.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct CandidateInfo {
    /// `turn_move`, `move`, `turn_move_turn`, `bank:<id>`...
    pub kind: String,
    /// Its score (planned Θ, plus the miss of the control point).
    pub theta: f64,
}

/// One generated partial plan: why it was chosen (planner side) and how it
/// ended (kinetic state machine side).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct PartialPlanInfo {
    /// Its index p in the executed plan.
    pub p: usize,
    /// Its name.
    pub name: String,
    /// Its mode.
    pub mode: Option<PlanMode>,
    /// Pose `[x, y, θ]` when it started.
    pub start: [f64; 3],
    /// Pose when it ended.
    pub end: [f64; 3],
    /// Mission time `[start, end]`.
    pub time: [f64; 2],
    /// |Γ^p| as generated.
    pub length: usize,
    /// The reason on its event.
    pub reason: Option<Reason>,
    /// The level on its event.
    pub level: Option<u8>,
    /// The bank entry it ran, for mode `bank`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub bank: Option<i64>,
    /// For a skill the planner ran (mode `bank`): its measured gain in Θ,
    /// what the planner's own way would take for the progress the skill
    /// made minus what the skill took (docs/bank.md, "Gain").
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub gain: Option<f64>,
    /// Planned Θ.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub planned_theta: Option<f64>,
    /// The obstacle-free disk `[x, y, r]` it was planned in.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub disk: Option<[f64; 3]>,
    /// The control point it steered to.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub control_point: Option<[f64; 2]>,
    /// Direction of the field, rad.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub direction: Option<f64>,
    /// Speed g(f_a, f_r).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub speed: Option<f64>,
    /// Turn rate.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub turn_rate: Option<f64>,
    /// Attractive force f_a.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub f_a: Option<[f64; 2]>,
    /// Repulsive force f_r.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub f_r: Option<[f64; 2]>,
    /// The candidates weighed.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub candidates: Vec<CandidateInfo>,
    /// The candidate chosen.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub chosen: Option<String>,
    /// Tracing: the side (`left`, `right`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub side: Option<String>,
    /// Tracing: f = D(X, X_init).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub f: Option<f64>,
    /// Tracing: f_s.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub f_s: Option<f64>,
    /// Retracing: the partial plan retraced.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub retraces: Option<usize>,
    /// Retracing: the pose error corrected.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub corrects_retrace_by: Option<f64>,
    /// Back-off: the unseen boundary point.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub backs_off_from: Option<[f64; 2]>,
    /// Back-off: the proximity reading.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub proximity: Option<f64>,
    /// Shortcut: the attempt of the remembered plan.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub plan: Option<usize>,
}

/// A boundary point where tracing began.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct HitPoint {
    /// Where.
    pub at: [f64; 2],
    /// How many times tracing began there.
    pub visits: usize,
}

/// What a mission reused of its world's memory (§6.5.3).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Reuse {
    /// Whether a memory was there to use.
    pub world_memory: bool,
    /// Whether a plan was built from it and followed.
    #[serde(default)]
    pub used: bool,
    /// Disks known.
    #[serde(default)]
    pub disks_known: usize,
    /// Disks in the plan built.
    #[serde(default)]
    pub disks_used: usize,
    /// Disks dropped after a cut leg.
    #[serde(default)]
    pub disks_dropped: usize,
    /// Plans rebuilt.
    #[serde(default)]
    pub replans: usize,
    /// Legs planned.
    #[serde(default)]
    pub legs_planned: usize,
    /// Legs completed.
    #[serde(default)]
    pub legs_completed: usize,
    /// Links known.
    #[serde(default)]
    pub links_known: usize,
    /// Successful plans known.
    #[serde(default)]
    pub plans_known: usize,
    /// Why the memory was not used, when it was not.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub why: Option<String>,
}

/// One successful plan of a world: where it went and how.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct StoredPlan {
    /// Start pose.
    pub start: [f64; 3],
    /// Goal centre.
    pub goal: [f64; 2],
    /// Θ of the executed plan.
    pub theta: f64,
    /// The centres C_i of the disks its partial plans steered through.
    pub centres: Vec<[f64; 2]>,
    /// Its atoms.
    pub atoms: Vec<AtomDoc>,
    /// Its partial plans, in execution order.
    pub partial_plans: Vec<PartialPlanDoc>,
}

/// What the planner keeps for a world (§6.5.3; the service stores it per world).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct WorldMemory {
    /// Format version.
    pub version: u32,
    /// Obstacle-free disks `[x, y, r]` (radius for the robot's centre).
    pub disks: Vec<[f64; 3]>,
    /// Straight moves `[x0, y0, x1, y1]` the robot's centre made in full:
    /// known free segments joining the disks.
    #[serde(default)]
    pub links: Vec<[f64; 4]>,
    /// Successful plans.
    pub plans: Vec<StoredPlan>,
    /// Missions that contributed.
    pub missions: usize,
}

/// A run of consecutive partial plans that resolved a local situation: a
/// skill candidate for the bank rule (docs/bank.md, "Skills").
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SkillSpan {
    /// Its first and last partial plan (p), inclusive.
    pub partial_plans: [usize; 2],
    /// Its readable name, from its effect and situation (`escape-pocket-left`).
    pub name: String,
    /// What the ring read where it began, and where the goal lay.
    pub situation: crate::skill::Situation,
}
