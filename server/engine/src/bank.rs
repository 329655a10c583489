//! The behavior bank's emergent-behavior rule (§6.3, docs/bank.md): which executed
//! behaviors and partial plans are promoted, and their cleaned-up versions.
//!
//! "If a behavior successfully completes its tasks receiving only zero level
//! interrupts, then this behavior in its cleaned up version (removing
//! unnecessary atoms, and scaling T_i^a appropriately) is loaded into the
//! behavior bank. Alternatively a partial plan could successfully execute with
//! interrupts of level zero or level 1." The rule reads only the events: every
//! stop of every node records why it stopped.
//!
//! A node that ran to its end but completed nothing (shorter than
//! `min_duration`, or moving and turning less than `min_displacement` and
//! `min_turn`) is refused `too_small`: the paper's "successfully completes its
//! tasks" asks for a task done. Each candidate carries its **structure** (its
//! canonical key without α and β: the same atoms in the same order) and the
//! mission's group tolerances, by which the store gathers near-duplicates.

mod groups;
mod machines;
mod skills;

pub use groups::{nearest, place, stored_meanwhile, Found, Placement};

use super::document::Mission;
use super::language::{Atom, PartialPlan};
use crate::angle::wrap;
use mdle_wire::doc::{
    AlphabetDoc, AtomDoc, BankBody, BankMode, BehaviorDoc, BehaviorItem, DecisionReason, Effect,
    EntryCore, EntryKind, Event, Execution, InterruptCounts, MissionDoc, ModelDoc, NodeKind,
    Outcome, PartialPlanDoc, PartialPlanItem, Performance, Reason, ScaledAtomDoc,
};
use std::sync::Arc;

/// A cleaned-up execution ready to be stored.
#[derive(Clone, Debug, PartialEq)]
pub struct Candidate {
    /// Key, model, the cleaned program, its measures and where it ran: what
    /// the store keeps of it.
    pub core: EntryCore,
    /// The key without α and β (written with it; [`structure_of`] of the
    /// key): near-duplicates share it.
    pub structure: String,
    /// Near-duplicate tolerances `[displacement, turn]` of the source mission.
    pub group: [f64; 2],
}

/// One decision of the bank rule, also a refusal.
#[derive(Clone, Debug, PartialEq)]
pub struct Decision {
    /// Behavior or partial plan.
    pub kind: EntryKind,
    /// Its name.
    pub name: String,
    /// Its event path.
    pub path: Vec<usize>,
    /// Promoted (the store may turn it into `duplicate`) or why not.
    pub reason: DecisionReason,
    /// Details for a human.
    pub message: String,
    /// The entry to store, for `promoted`.
    pub candidate: Option<Candidate>,
}

/// One executed atom of a cleaned word.
#[derive(Clone)]
struct Exec {
    atom: Arc<Atom>,
    alpha: Vec<f64>,
    duration: f64,
}

/// The bank rule could not read what a mission executed: an engine fault
/// (a planner's report that does not compile), never "nothing to promote".
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
#[error("the bank rule cannot read the executed plan: {0}")]
pub struct BankError(String);

/// The partial plans that ran: the written plan, or those a planner generated
/// (its report's partial plans, index = p, with the atoms it defined).
fn executed_plan(mission: &Mission, execution: &Execution) -> Result<Vec<PartialPlan>, BankError> {
    if mission.planner.is_none() {
        return Ok(mission.plan.clone());
    }
    let Some(rep) = &execution.planner else {
        return Err(BankError(
            "a planner mission without the planner's report".into(),
        ));
    };
    let atoms = mission
        .build_atoms(&rep.atoms)
        .map_err(|e| BankError(format!("the planner's atoms: {e}")))?;
    rep.partial_plans
        .iter()
        .enumerate()
        .map(|(p, d)| {
            mission
                .build_partial_plan(&atoms, d)
                .map_err(|e| BankError(format!("the planner's partial plan {p}: {e}")))
        })
        .collect()
}

/// Applies the emergent-behavior rule to a finished execution. Returns one
/// decision per executed behavior and partial plan (none in bank mode `off`).
pub fn decide(mission: &Mission, execution: &Execution) -> Result<Vec<Decision>, BankError> {
    if mission.bank.mode == BankMode::Off {
        return Ok(Vec::new());
    }
    if !mission.machines.is_empty() {
        return machines::decide(mission, execution);
    }
    let plan = executed_plan(mission, execution)?;
    // A mission that collided, chattered or failed promotes nothing.
    let refusal = match execution.outcome {
        Some(Outcome::Collision) => Some((
            DecisionReason::Collision,
            "the mission had a collision: nothing it did is promoted",
        )),
        Some(Outcome::Zeno) => Some((
            DecisionReason::Zeno,
            "the mission ended zeno (endless chattering): nothing it did is promoted",
        )),
        Some(Outcome::Error) => Some((
            DecisionReason::Error,
            "the mission ended with an error: nothing it did is promoted",
        )),
        _ => None,
    };
    let events = &execution.events;
    let mut out = Vec::new();
    for (i, e) in events.iter().enumerate() {
        let kind = match e.kind {
            NodeKind::Atom => continue,
            NodeKind::Behavior => EntryKind::Behavior,
            NodeKind::PartialPlan => EntryKind::PartialPlan,
        };
        let mut d = Decision {
            kind,
            name: e.name.clone(),
            path: e.path.clone(),
            reason: DecisionReason::Promoted,
            message: String::new(),
            candidate: None,
        };
        if let Some((reason, message)) = refusal {
            d.reason = reason;
            d.message = message.into();
            out.push(d);
            continue;
        }
        let verdict = match kind {
            EntryKind::Behavior => behavior_verdict(e, events, i),
            EntryKind::PartialPlan => pp_verdict(e, events, i, plan.get(e.path[0])),
        };
        if let Err((reason, message)) = verdict {
            d.reason = reason;
            d.message = message;
            out.push(d);
            continue;
        }
        let cleaned = match kind {
            EntryKind::Behavior => clean_behavior(mission, &plan, e, events, i),
            EntryKind::PartialPlan => clean_partial_plan(mission, &plan, e, events, i),
        };
        match cleaned {
            Some(c) => promote_unless_small(mission, &mut d, c, "ran to its end"),
            None => {
                d.reason = DecisionReason::Empty;
                d.message = "no atom executed: nothing to store".into();
            }
        }
        out.push(d);
    }
    if mission.planner.is_some() {
        skills::planner_decisions(mission, &plan, execution, refusal, &mut out);
    }
    Ok(out)
}

/// Why a cleaned candidate did too little to be a skill, if it did: shorter
/// than `min_duration`, or no displacement (net or along its path) of
/// `min_displacement`, no turn of `min_turn` and no change of another state
/// variable (a custom model's) of `min_displacement`.
/// The last step of the rule for a cleaned candidate `c`: `too_small`, or
/// promoted with a message saying `what` it did and the interrupts it took.
fn promote_unless_small(mission: &Mission, d: &mut Decision, c: Candidate, what: &str) {
    match too_small(mission, &c) {
        Some(why) => {
            d.reason = DecisionReason::TooSmall;
            d.message = why;
        }
        None => {
            d.message = format!(
                "{what} with {} level-0 and {} level-1 interrupts",
                c.core.interrupts.level0, c.core.interrupts.level1
            );
            d.candidate = Some(c);
        }
    }
}

fn too_small(mission: &Mission, c: &Candidate) -> Option<String> {
    let rule = &mission.bank;
    let t = c.core.performance.duration;
    if t < rule.min_duration {
        return Some(format!(
            "executed for {t:.3e} s, less than min_duration = {} s",
            rule.min_duration
        ));
    }
    let net = c.core.effect.dx.hypot(c.core.effect.dy);
    let moved = net.max(c.core.performance.distance);
    let turned = c.core.effect.dtheta.abs();
    let (ix, iy, it) = mission.model.pose;
    let other = c
        .core
        .start_state
        .iter()
        .zip(&c.core.end_state)
        .enumerate()
        .filter(|(k, _)| *k != ix && *k != iy && Some(*k) != it)
        .map(|(_, (a, b))| (b - a).abs())
        .fold(0.0, f64::max);
    if moved < rule.min_displacement && turned < rule.min_turn && other < rule.min_displacement {
        return Some(format!(
            "moved {moved:.3e} and turned {turned:.3e} rad, less than min_displacement = {} and min_turn = {} rad",
            rule.min_displacement, rule.min_turn
        ));
    }
    None
}

/// The structure of a canonical key: the key with the `(α;β)` of every
/// scaled atom removed, i.e. kind, model, ξ, goal and the identities of the
/// atoms in order. Entries of one structure whose effects agree within the
/// group tolerances are near-duplicates (docs/bank.md).
pub fn structure_of(key: &str) -> String {
    // An atom identity is `name#<16 hex digits>`, followed in a key by its
    // `(α;β)`, which holds numbers, commas and a semicolon only.
    let b = key.as_bytes();
    let mut out = String::with_capacity(key.len());
    let mut i = 0;
    let mut copied = 0;
    while i < b.len() {
        if is_identity(b, i) && b.get(i + 17) == Some(&b'(') {
            if let Some(close) = key[i + 17..].find(')') {
                out.push_str(&key[copied..i + 17]);
                i += 17 + close + 1;
                copied = i;
                continue;
            }
        }
        i += 1;
    }
    out.push_str(&key[copied..]);
    numbers_as_parameters(&out)
}

/// Whether `b[i..]` begins the hash of an atom identity, `#` and 16 hex digits.
fn is_identity(b: &[u8], i: usize) -> bool {
    b[i] == b'#' && b.len() >= i + 17 && b[i + 1..i + 17].iter().all(|c| c.is_ascii_hexdigit())
}

/// Every numeric literal of `s` outside identifiers (atom identities,
/// sensor names like `sonar_3`) replaced by `N`: the constants of a ξ or a
/// goal are parameters of a structure as α and β are (the PNMR sweep's ξ^p
/// holds the coordinates of the corridor it certifies, new at every step).
fn numbers_as_parameters(s: &str) -> String {
    let b = s.as_bytes();
    let mut out = String::with_capacity(s.len());
    let mut i = 0;
    let ident = |c: u8| c.is_ascii_alphanumeric() || c == b'_';
    while i < b.len() {
        let c = b[i];
        if is_identity(b, i) {
            out.push_str(&s[i..i + 17]);
            i += 17;
            continue;
        }
        let starts =
            c.is_ascii_digit() || (c == b'.' && b.get(i + 1).is_some_and(|d| d.is_ascii_digit()));
        if starts && (i == 0 || !ident(b[i - 1])) {
            i = mdle_wire::notation::literal_end(b, i);
            out.push('N');
            continue;
        }
        let ch = s[i..].chars().next().expect("a char");
        out.push(ch);
        i += ch.len_utf8();
    }
    out
}

/// The events of the children of the node whose event is `events[i]`: those
/// before it, inside its time span, whose path extends its path.
fn children(events: &[Event], i: usize, kind: NodeKind) -> impl Iterator<Item = &Event> {
    let e = &events[i];
    let prefix: &[usize] = match e.kind {
        NodeKind::PartialPlan => &e.path[..1],
        _ => &e.path[..2],
    };
    let pp_pass = e.pp_pass;
    let pp_node = e.kind == NodeKind::PartialPlan;
    events[..i]
        .iter()
        .rev()
        .take_while(move |c| c.end >= e.start)
        .filter(move |c| {
            c.kind == kind
                && c.path.starts_with(prefix)
                && c.start >= e.start
                && c.end <= e.end
                && (pp_node || c.pp_pass == pp_pass)
        })
}

/// Why the node did not run to its end, from its own reason and level.
fn unfinished(e: &Event, events: &[Event], i: usize) -> (DecisionReason, String) {
    match (e.reason, e.level) {
        (Reason::Inhibited, _) => (
            DecisionReason::Inhibited,
            "inhibited by the control interrupt vector".into(),
        ),
        (Reason::Interrupt, Some(1)) | (Reason::Stalled, Some(1)) => (
            DecisionReason::Level1Interrupt,
            format!("received a level-1 interrupt ({})", e.reason.as_str()),
        ),
        (Reason::Interrupt, Some(2)) | (Reason::Stalled, Some(2)) => (
            DecisionReason::Level2Interrupt,
            format!("received a level-2 interrupt ({})", e.reason.as_str()),
        ),
        (Reason::Parent, Some(2)) => {
            // Cut by its partial plan: by a level-2 interrupt or by its timer?
            let pp = events[i..]
                .iter()
                .find(|p| p.kind == NodeKind::PartialPlan && p.path[0] == e.path[0]);
            match pp {
                Some(p) if p.reason == Reason::Interrupt || p.reason == Reason::Stalled => (
                    DecisionReason::Level2Interrupt,
                    "cut by a level-2 interrupt of its partial plan".into(),
                ),
                _ => (
                    DecisionReason::NotFinished,
                    "cut by its partial plan's timer".into(),
                ),
            }
        }
        (r, _) => (
            DecisionReason::NotFinished,
            format!("did not run to its end ({})", r.as_str()),
        ),
    }
}

fn behavior_verdict(e: &Event, events: &[Event], i: usize) -> Result<(), (DecisionReason, String)> {
    let ran_to_end = matches!(
        (e.reason, e.level),
        (Reason::Completed, _) | (Reason::Timer, Some(1))
    );
    if !ran_to_end {
        return Err(unfinished(e, events, i));
    }
    Ok(())
}

fn pp_verdict(
    e: &Event,
    events: &[Event],
    i: usize,
    pp: Option<&PartialPlan>,
) -> Result<(), (DecisionReason, String)> {
    // Its own goal, not the mission's (a node cut by the mission's end did not
    // run to its end).
    let ran_to_end = matches!(
        (e.reason, e.level),
        (Reason::Completed, _) | (Reason::Timer, Some(2)) | (Reason::Goal, Some(2))
    );
    if !ran_to_end {
        return Err(unfinished(e, events, i));
    }
    if pp.and_then(|p| p.goal).is_some() && !(e.reason == Reason::Goal && e.level == Some(2)) {
        return Err((
            DecisionReason::GoalMissed,
            "it has a goal and did not reach it".into(),
        ));
    }
    // A partial plan that ended by its own timer, goal or completion received
    // no level-2 interrupt (that would have been its own end); behaviors it cut
    // at its end count for the behaviors' decisions, not for its own.
    Ok(())
}

/// The cleaned word of one behavior execution: skipped atoms removed,
/// consecutive executions of the same atom with the same α merged (when U does
/// not read `t`), in order.
fn executed_word(plan: &[PartialPlan], events: &[Event], i: usize) -> (Vec<Exec>, usize) {
    let mut atoms: Vec<&Event> = children(events, i, NodeKind::Atom).collect();
    atoms.reverse();
    let level0 = atoms
        .iter()
        .filter(|a| matches!(a.reason, Reason::Interrupt | Reason::Skipped) && a.level == Some(0))
        .count();
    let mut word: Vec<Exec> = Vec::new();
    for a in atoms {
        let d = a.end - a.start;
        if a.reason == Reason::Skipped || d <= 0.0 {
            continue;
        }
        let Some(sa) = plan
            .get(a.path[0])
            .and_then(|p| p.behaviors.get(a.path[1]))
            .and_then(|b| b.word.get(a.path[2]))
        else {
            continue;
        };
        let alpha = a.alpha.clone().unwrap_or_else(|| sa.alpha.clone());
        if let Some(last) = word.last_mut() {
            // Not when U or ξ^a reads `t`: merging would change what they see.
            if Arc::ptr_eq(&last.atom, &sa.atom) && last.alpha == alpha && !sa.atom.uses_t {
                last.duration += d;
                continue;
            }
        }
        word.push(Exec {
            atom: sa.atom.clone(),
            alpha,
            duration: d,
        });
    }
    (word, level0)
}

fn scaled_doc(x: &Exec) -> ScaledAtomDoc {
    ScaledAtomDoc {
        atom: x.atom.name.clone(),
        alpha: Some(x.alpha.clone()),
        beta: Some(x.duration / x.atom.t),
    }
}

fn cleaned_behavior_doc(
    plan: &[PartialPlan],
    e: &Event,
    events: &[Event],
    i: usize,
) -> Option<(BehaviorDoc, Vec<Exec>, usize)> {
    let (word, level0) = executed_word(plan, events, i);
    if word.is_empty() {
        return None;
    }
    let beh = plan
        .get(e.path[0])
        .and_then(|p| p.behaviors.get(e.path[1]))?;
    let xi = if beh.atomic { None } else { beh.to_doc().xi };
    Some((
        BehaviorDoc {
            name: e.name.clone(),
            description: None,
            atoms: word.iter().map(scaled_doc).collect(),
            xi,
            t: Some(e.end - e.start),
            repeat: false,
        },
        word,
        level0,
    ))
}

fn atom_docs<'a>(words: impl Iterator<Item = &'a Exec>) -> Vec<AtomDoc> {
    let mut out: Vec<AtomDoc> = Vec::new();
    for x in words {
        if !out.iter().any(|a| a.name == x.atom.name) {
            out.push(x.atom.doc.clone());
        }
    }
    out
}

/// Number formatting for canonical keys: 10 significant digits (β and α
/// rounded to better than 1e-9 relative).
fn num(v: f64) -> String {
    if v == 0.0 {
        "0".into()
    } else {
        format!("{v:.9e}")
    }
}

fn atom_identity(a: &Atom) -> String {
    let def = serde_json::json!({"u": a.doc.u, "xi": a.xi.normalized(), "t": a.t});
    format!("{}#{}", a.name, super::document::fnv_hex(&def.to_string()))
}

/// A canonical key and its structure, written together from the typed
/// parts of a candidate: the structure leaves out every scaled atom's
/// `(α;β)` (the word's numbers, never written into it) and reads the numeric
/// literals of the text around them (ξ, a goal) as parameters. Equal to
/// [`structure_of`] of the key, which reads old keys back.
#[derive(Default)]
struct KeyText {
    key: String,
    /// The structure before its numeric literals become parameters.
    shape: String,
}

impl KeyText {
    /// Text of both the key and the structure (kind, model, ξ, goal, separators).
    fn text(&mut self, s: &str) -> &mut Self {
        self.key.push_str(s);
        self.shape.push_str(s);
        self
    }

    /// A cleaned word: each atom's identity, with its `(α;β)` in the key only.
    fn word(&mut self, word: &[Exec]) -> &mut Self {
        for (i, x) in word.iter().enumerate() {
            let id = atom_identity(&x.atom);
            let alpha: Vec<String> = x.alpha.iter().map(|v| num(*v)).collect();
            let sep = if i == 0 { "" } else { " " };
            self.key.push_str(&format!(
                "{sep}{id}({};{})",
                alpha.join(","),
                num(x.duration / x.atom.t)
            ));
            self.shape.push_str(sep);
            self.shape.push_str(&id);
        }
        self
    }

    /// The key and its structure.
    fn finish(&mut self) -> (String, String) {
        let key = std::mem::take(&mut self.key);
        let structure = numbers_as_parameters(&std::mem::take(&mut self.shape));
        debug_assert_eq!(structure, structure_of(&key), "the structure of {key}");
        (key, structure)
    }
}

fn effect(mission: &Mission, start: &[f64], end: &[f64]) -> Effect {
    let (x0, y0, t0) = mission.model.pose_of(start);
    let (x1, y1, t1) = mission.model.pose_of(end);
    let (s, c) = t0.sin_cos();
    let (dx, dy) = (x1 - x0, y1 - y0);
    Effect {
        dx: c * dx + s * dy,
        dy: -s * dx + c * dy,
        dtheta: wrap(t1 - t0),
    }
}

fn clean_behavior(
    mission: &Mission,
    plan: &[PartialPlan],
    e: &Event,
    events: &[Event],
    i: usize,
) -> Option<Candidate> {
    let (doc, word, level0) = cleaned_behavior_doc(plan, e, events, i)?;
    let length = word.len();
    let xi = doc
        .xi
        .as_ref()
        .map(|x| x.to_source())
        .unwrap_or_else(|| "true".into());
    let (key, structure) = KeyText::default()
        .text(&format!(
            "behavior|{}|xi={}|",
            mission.model.key,
            normalize_src(mission, &xi)
        ))
        .word(&word)
        .finish();
    let body = BankBody {
        atoms: atom_docs(word.iter()),
        behavior: Some(doc),
        partial_plan: None,
        start_readings: e.start_readings.clone(),
    };
    let interrupts = InterruptCounts { level0, level1: 0 };
    Some(candidate(
        mission,
        (key, structure),
        body,
        Ran::of(e, length, interrupts),
    ))
}

/// What a cleaned program's source execution did: where and when it ran,
/// its word length, the path its robot's centre travelled and the
/// interrupts it received.
struct Ran {
    start_time: f64,
    start_state: Vec<f64>,
    end_state: Vec<f64>,
    duration: f64,
    length: usize,
    distance: f64,
    interrupts: InterruptCounts,
}

impl Ran {
    /// The run of node event `e`, whose cleaned word has `length` atoms.
    fn of(e: &Event, length: usize, interrupts: InterruptCounts) -> Ran {
        Ran {
            start_time: e.start,
            start_state: e.start_state.clone().unwrap_or_default(),
            end_state: e.end_state.clone().unwrap_or_default(),
            duration: e.end - e.start,
            length,
            distance: e.distance.unwrap_or(0.0),
            interrupts,
        }
    }
}

/// The candidate of a cleaned program `body` with its canonical key and
/// structure: Θ = T + τ|π| of the cleaned word (eq. 5), the effect in the
/// start frame, and where its source ran (one home for every cleanup).
fn candidate(
    mission: &Mission,
    (key, structure): (String, String),
    body: BankBody,
    r: Ran,
) -> Candidate {
    Candidate {
        structure,
        group: [mission.bank.group_displacement, mission.bank.group_turn],
        core: EntryCore {
            key,
            body,
            performance: Performance {
                duration: r.duration,
                length: r.length,
                tau: mission.tau,
                theta: r.duration + mission.tau * r.length as f64,
                switches: r.length,
                distance: r.distance,
            },
            effect: effect(mission, &r.start_state, &r.end_state),
            interrupts: r.interrupts,
            start_time: r.start_time,
            start_state: r.start_state,
            end_state: r.end_state,
            model: mission.model.key.clone(),
        },
    }
}

fn normalize_src(mission: &Mission, src: &str) -> String {
    mission
        .compile(src)
        .map(|e| e.normalized())
        .unwrap_or_else(|_| src.to_string())
}

/// The executed behaviors of the partial plan whose event is `events[i]`,
/// each cleaned (in order, those that executed nothing left out), with the
/// key text of their words, every executed atom, and the level-0 and level-1
/// interrupts they received.
struct CleanedBehaviors {
    behaviors: Vec<BehaviorItem>,
    words: KeyText,
    all: Vec<Exec>,
    level0: usize,
    level1: usize,
}

fn cleaned_behaviors(
    mission: &Mission,
    plan: &[PartialPlan],
    e: &Event,
    events: &[Event],
    i: usize,
) -> CleanedBehaviors {
    let mut behaviors: Vec<BehaviorItem> = Vec::new();
    let mut words = KeyText::default();
    let mut all: Vec<Exec> = Vec::new();
    let (mut level0, mut level1) = (0, 0);
    let mut kids: Vec<(usize, &Event)> = Vec::new();
    for (j, c) in events[..i].iter().enumerate().rev() {
        if c.end < e.start {
            break;
        }
        if c.kind == NodeKind::Behavior
            && c.path[0] == e.path[0]
            && c.start >= e.start
            && c.end <= e.end
        {
            kids.push((j, c));
        }
    }
    kids.reverse();
    for (j, b) in kids {
        // Timers are not interrupts.
        if b.level == Some(1)
            && matches!(
                b.reason,
                Reason::Interrupt | Reason::Inhibited | Reason::Stalled
            )
        {
            level1 += 1;
        }
        let Some((doc, word, l0)) = cleaned_behavior_doc(plan, b, events, j) else {
            continue;
        };
        level0 += l0;
        let xi = doc
            .xi
            .as_ref()
            .map(|x| x.to_source())
            .unwrap_or_else(|| "true".into());
        if !behaviors.is_empty() {
            words.text(" ");
        }
        words
            .text(&format!("[xi={}|", normalize_src(mission, &xi)))
            .word(&word)
            .text("]");
        all.extend(word);
        behaviors.push(BehaviorItem::Behavior(doc));
    }
    CleanedBehaviors {
        behaviors,
        words,
        all,
        level0,
        level1,
    }
}

fn clean_partial_plan(
    mission: &Mission,
    plan: &[PartialPlan],
    e: &Event,
    events: &[Event],
    i: usize,
) -> Option<Candidate> {
    let pp = plan.get(e.path[0])?;
    let CleanedBehaviors {
        behaviors,
        words,
        all,
        level0,
        level1,
    } = cleaned_behaviors(mission, plan, e, events, i);
    if behaviors.is_empty() {
        return None;
    }
    let duration = e.end - e.start;
    let length = all.len();
    let goal = pp.goal.map(|g| g.to_doc());
    let xi = pp.to_doc().xi;
    let xi_src = xi
        .as_ref()
        .map(|x| x.to_source())
        .unwrap_or_else(|| "true".into());
    let goal_key = goal
        .as_ref()
        .map(|g| format!("{},{},{}", num(g.x), num(g.y), num(g.radius)))
        .unwrap_or_default();
    let mut text = KeyText::default();
    text.text(&format!(
        "partial_plan|{}|xi={}|goal={}|",
        mission.model.key,
        normalize_src(mission, &xi_src),
        goal_key,
    ));
    let (key, structure) = KeyText {
        key: text.key + &words.key,
        shape: text.shape + &words.shape,
    }
    .finish();
    let doc = PartialPlanDoc {
        name: e.name.clone(),
        description: None,
        behaviors,
        xi,
        t: Some(duration),
        repeat: false,
        goal,
    };
    let body = BankBody {
        atoms: atom_docs(all.iter()),
        behavior: None,
        partial_plan: Some(doc),
        start_readings: e.start_readings.clone(),
    };
    let interrupts = InterruptCounts { level0, level1 };
    Some(candidate(
        mission,
        (key, structure),
        body,
        Ran::of(e, length, interrupts),
    ))
}

/// [`replay_document`] for the entry named `entry_name`: when the source
/// mission has `machines`, the entry of machine `a` is named `a.<name>` and
/// replays alone on machine `a`'s robot, with its signals and goal (an
/// uncoupled node reads nothing of the others, §6.3).
pub fn replay_machine_document(
    source: &MissionDoc,
    entry_name: &str,
    body: &BankBody,
    start: Vec<f64>,
    start_time: f64,
) -> MissionDoc {
    let machine = source.machines.as_deref().and_then(|ms| {
        let (who, _) = entry_name.split_once('.')?;
        ms.iter().find(|m| m.name == who)
    });
    match machine {
        Some(m) => {
            let single = crate::document::single_document(source, m);
            replay_document(&single, body, start, start_time)
        }
        None => replay_document(source, body, start, start_time),
    }
}

/// A mission document that replays a bank entry from `start` (at mission time
/// `start_time`) in the world, with the robot, signals and goal of `source`.
/// The entry's atoms form the alphabet; the bank mode is `off` (a replay does
/// not promote itself again) and no CIV change is scheduled.
pub fn replay_document(
    source: &MissionDoc,
    body: &BankBody,
    start: Vec<f64>,
    start_time: f64,
) -> MissionDoc {
    // A machine of a mission with `machines` replays alone, on its own robot
    // (see [`replay_machine_document`]; without the entry's name, the first).
    let own;
    let source = match source.machines.as_deref().and_then(|ms| ms.first()) {
        Some(m) => {
            own = crate::document::single_document(source, m);
            &own
        }
        None => source,
    };
    let mut doc = source.clone();
    doc.name = format!("replay of {}", source.name);
    doc.start = Some(start);
    doc.start_time = Some(start_time);
    doc.start_readings = body.start_readings.clone();
    doc.alphabet_id = None;
    doc.alphabet = Some(AlphabetDoc {
        name: "bank entry".into(),
        description: None,
        model: source
            .robot
            .as_ref()
            .map(|r| r.model.clone())
            .unwrap_or(ModelDoc::Named(String::new())),
        atoms: body.atoms.clone(),
        alpha_range: None,
    });
    let pp = match (&body.partial_plan, &body.behavior) {
        (Some(pp), _) => pp.clone(),
        (None, Some(b)) => PartialPlanDoc {
            name: b.name.clone(),
            description: None,
            behaviors: vec![BehaviorItem::Behavior(b.clone())],
            xi: None,
            t: None,
            repeat: false,
            goal: None,
        },
        (None, None) => PartialPlanDoc {
            name: "empty".into(),
            description: None,
            behaviors: vec![],
            xi: None,
            t: None,
            repeat: false,
            goal: None,
        },
    };
    doc.plan = Some(vec![PartialPlanItem::PartialPlan(pp)]);
    doc.planner = None;
    doc.civ = Vec::new();
    doc.bank = BankMode::Off.into();
    doc
}

#[cfg(test)]
mod tests {
    use super::structure_of;

    /// The structure drops every atom's `(α;β)` and the constants of ξ and
    /// goal, and keeps the rest: kind, model, the form of ξ (parentheses,
    /// sensor names included) and the atom identities in order.
    #[test]
    fn the_structure_is_the_key_without_alpha_beta_and_constants() {
        let key = "behavior|unicycle|xi=(range > 10)|forward#1d080a74996ed344(5.000000000e0,0;3.800000000e1) \
                   turn#3c376e232ea69c53(0,-1.745329252e-2;9.000000000e1)";
        assert_eq!(
            structure_of(key),
            "behavior|unicycle|xi=(range > N)|forward#1d080a74996ed344 turn#3c376e232ea69c53"
        );
        let pp = "partial_plan|point2d|xi=true|goal=1.000000000e0,0,1.000000000e0|\
                  [xi=min(x, y) > 0|east#0123456789abcdef(1.000000000e0,0;2.000000000e0)]";
        assert_eq!(
            structure_of(pp),
            "partial_plan|point2d|xi=true|goal=N,N,N|[xi=min(x, y) > N|east#0123456789abcdef]"
        );
        // A sweep's corridor ξ^p: sensor names and the hex of identities
        // stay, the corridor's coordinates go.
        let sweep = "partial_plan|unicycle|xi=(sonar_0>=5.99999||x*0.998+y*0.05-12.5+sonar_0*cos(theta+0)<=0)|goal=|\
                     [xi=true|move#00000000000000a1(1,0;2.5e0)]";
        assert_eq!(
            structure_of(sweep),
            "partial_plan|unicycle|xi=(sonar_0>=N||x*N+y*N-N+sonar_0*cos(theta+N)<=N)|goal=|[xi=true|move#00000000000000a1]"
        );
        // Two keys that differ only in α and β share their structure.
        let a = "behavior|point2d|xi=true|east#0123456789abcdef(1.000000000e0,0;2.000000000e0)";
        let b = "behavior|point2d|xi=true|east#0123456789abcdef(2.000000000e0,0;1.020000000e0)";
        assert_eq!(structure_of(a), structure_of(b));
        assert_eq!(structure_of("no atoms here"), "no atoms here");
    }
}
