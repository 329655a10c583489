//! Several kinetic state machines in one mission (§6.3): `machines` instead
//! of the top-level `robot`, `start`, `alphabet`, `signals`, `plan`, `goal`,
//! `planner` and `civ`. Each machine is validated as a mission of its own
//! (the world, `dt`, `tau`, `max_time` and `bank` are the mission's), its
//! scope extended by the other machines' names it reads: `a.x`, `a.theta`,
//! `a.sonar` (state and sensor values), `a.pp` and `a.done`. Errors name the
//! machine's field path (`machines[1].plan[0].xi`).

use super::scope::check_name;
use super::{prepare_one, Errors, Mission, Resolved, ValidationErrors};
use crate::expr;
use mdle_wire::doc::{MachineDoc, MissionDoc, PER_MACHINE};
use std::collections::{HashMap, HashSet};

/// At most this many machines in one mission (the contract's bound: the
/// step and event limits scale with it and stay bounded).
pub const MAX_MACHINES: usize = 64;

/// One validated machine: its name and its mission.
#[derive(Clone, Debug)]
pub struct Machine {
    /// The machine's name (others read it as `name.x`).
    pub name: String,
    /// Its mission: robot, start, alphabet, signals, plan or planner, goal,
    /// CIV schedule, and the scope with the names it reads of others.
    pub mission: Mission,
}

/// What a foreign slot holds: a value of machine `machine`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum ForeignValue {
    /// The slot `slot` of that machine's evaluation vector (a state or a sensor value).
    Slot(usize),
    /// `a.pp`: the index of the partial plan it runs (their count once its plan ended).
    Pp,
    /// `a.done`: 1 once its plan ended or it reached its goal.
    Done,
}

/// One slot of a machine's scope holding another machine's value.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ForeignRead {
    /// The slot in the reading machine's evaluation vector.
    pub slot: usize,
    /// The machine read (index in `machines`).
    pub machine: usize,
    /// Which of its values.
    pub value: ForeignValue,
}

/// The paths of a machine's own fields (errors from them are prefixed with
/// `machines[k].`; the others — world, dt, tau, ... — are the mission's).
fn machine_field(path: &str) -> bool {
    let head = path.split(['.', '[']).next().unwrap_or("");
    PER_MACHINE.contains(&head)
}

/// Validates a mission with `machines`.
pub(super) fn prepare(doc: &MissionDoc, resolved: &Resolved) -> Result<Mission, ValidationErrors> {
    let mut errs = Errors::default();
    let machines = doc.machines.as_deref().unwrap_or_default();
    structure(&mut errs, doc, machines);
    if !errs.0.is_empty() {
        return Err(ValidationErrors(errs.0));
    }
    let exports: Vec<Vec<String>> = machines.iter().map(exported_names).collect();
    let index: HashMap<&str, usize> = machines
        .iter()
        .enumerate()
        .map(|(k, m)| (m.name.as_str(), k))
        .collect();
    let mut built = Vec::with_capacity(machines.len());
    for (k, m) in machines.iter().enumerate() {
        let resolved_k = machine_resolved(resolved, m);
        let reads = foreign_names(
            &mut errs,
            k,
            m,
            resolved_k.alphabet.as_ref(),
            &index,
            &exports,
        );
        let single = single_document(doc, m);
        let names: Vec<String> = reads.iter().map(|(n, _, _)| n.clone()).collect();
        match prepare_one(&single, &m.robot, &m.start, &resolved_k, &names) {
            Ok(mut mission) => {
                mission.foreign = reads
                    .iter()
                    .filter_map(|(n, j, v)| {
                        Some(ForeignRead {
                            slot: mission.scope.slot(n)?,
                            machine: *j,
                            value: *v,
                        })
                    })
                    .collect();
                built.push(Machine {
                    name: m.name.clone(),
                    mission,
                });
            }
            Err(e) => {
                for mut v in e.0 {
                    if machine_field(&v.path) {
                        v.path = format!("machines[{k}].{}", v.path);
                    } else if k > 0 {
                        // The mission's own fields: reported once, by the first machine.
                        continue;
                    }
                    errs.0.push(v);
                }
            }
        }
    }
    if !errs.0.is_empty() {
        return Err(ValidationErrors(errs.0));
    }
    machine_steps(&mut errs, doc, &built);
    if !errs.0.is_empty() {
        return Err(ValidationErrors(errs.0));
    }
    // Resolve every foreign slot's source in the machine it reads.
    let slots: Vec<HashMap<String, usize>> = built
        .iter()
        .map(|m| {
            m.mission
                .scope
                .names()
                .iter()
                .enumerate()
                .map(|(i, n)| (n.clone(), i))
                .collect()
        })
        .collect();
    let names: Vec<Vec<String>> = built
        .iter()
        .map(|m| m.mission.scope.names().to_vec())
        .collect();
    for (k, m) in built.iter_mut().enumerate() {
        for f in m.mission.foreign.iter_mut() {
            if let ForeignValue::Slot(_) = f.value {
                let full = &names[k][f.slot];
                let own = full.split_once('.').map(|(_, n)| n).unwrap_or("");
                f.value = ForeignValue::Slot(slots[f.machine][own]);
            }
        }
    }
    // One world for all.
    let world = built[0].mission.world.clone();
    for m in built.iter_mut() {
        m.mission.world = world.clone();
    }
    let mut outer = built[0].mission.clone();
    outer.doc = doc.clone();
    outer.machines = built;
    Ok(outer)
}

/// The step cap over the whole mission: every joint step integrates every
/// machine, so the machine-steps — the machines times the joint steps of the
/// longest horizon (`max_time`, or the longest plan's timers) — are held to
/// the cap of one mission ([`super::MAX_STEPS`]), a 422 on `dt` otherwise.
fn machine_steps(errs: &mut Errors, doc: &MissionDoc, built: &[Machine]) {
    let longest = built
        .iter()
        .map(|m| {
            if m.mission.planner.is_some() {
                f64::INFINITY
            } else {
                m.mission.plan.iter().map(|p| p.timer).sum()
            }
        })
        .fold(0.0, f64::max);
    let horizon = doc.max_time.min(longest);
    let steps = built.len() as f64 * horizon / doc.dt;
    if doc.dt > 0.0 && horizon.is_finite() && steps > super::MAX_STEPS as f64 {
        errs.push(
            "dt",
            format!(
                "these {} machines may need {steps:.0} machine-steps ({} machines × horizon {horizon} s / dt {}), more than the cap of {}: raise dt or lower max_time",
                built.len(),
                built.len(),
                doc.dt,
                super::MAX_STEPS
            ),
        );
    }
}

/// Count, names, and no top-level field that belongs to a machine.
fn structure(errs: &mut Errors, doc: &MissionDoc, machines: &[MachineDoc]) {
    if machines.is_empty() || machines.len() > MAX_MACHINES {
        errs.push(
            "machines",
            format!("needs 1 to {MAX_MACHINES} machines, got {}", machines.len()),
        );
    }
    let given = [
        doc.robot.is_some(),
        doc.start.is_some(),
        doc.alphabet.is_some(),
        doc.alphabet_id.is_some(),
        doc.signals.is_some(),
        doc.plan.is_some(),
        doc.goal.is_some(),
        doc.planner.is_some(),
        !doc.civ.is_empty(),
    ];
    for (field, g) in PER_MACHINE.iter().zip(given) {
        if g {
            errs.push(
                *field,
                format!("a mission with `machines` gives `{field}` inside each machine, not at the top level"),
            );
        }
    }
    let mut seen = HashSet::new();
    for (k, m) in machines.iter().enumerate() {
        if let Some(mdle_wire::doc::PlannerDoc::Pnmr(cfg)) = &m.planner {
            // Beside other machines a PNMR machine draws on no world
            // memory, bank pool or skills (docs/mission.md).
            for (field, on) in [("learn", cfg.learn), ("use_bank", cfg.use_bank)] {
                if on == Some(true) {
                    errs.push(
                        format!("machines[{k}].planner.{field}"),
                        format!("a PNMR machine beside others neither learns nor draws on the bank: `{field}` must be false or left out"),
                    );
                }
            }
        }
        let p = format!("machines[{k}].name");
        if check_name(errs, &p, &m.name, "machine") && !seen.insert(m.name.as_str()) {
            errs.push(p, format!("machine `{}` is named twice", m.name));
        }
    }
}

/// The names a machine shows the others: its state names, its sensors'
/// values, `pp` and `done` (read from a scratch build of its robot: the
/// robot's own errors are reported by its validation).
fn exported_names(m: &MachineDoc) -> Vec<String> {
    let mut scratch = Errors::default();
    let (model, sensors) = super::robot::robot(&mut scratch, &m.robot);
    let mut out: Vec<String> = model.map(|md| md.state.clone()).unwrap_or_default();
    for s in &sensors {
        out.extend(s.value_names());
    }
    out.push("pp".into());
    out.push("done".into());
    out
}

/// The stored documents as machine `m` sees them: its own stored alphabet.
fn machine_resolved(resolved: &Resolved, m: &MachineDoc) -> Resolved {
    let mut r = resolved.clone();
    r.alphabet = m
        .alphabet_id
        .and_then(|id| resolved.alphabets.get(&id).cloned());
    r
}

/// The single-machine mission document of machine `m`: its own fields and
/// the mission's world, times, τ and bank rule.
pub fn single_document(doc: &MissionDoc, m: &MachineDoc) -> MissionDoc {
    MissionDoc {
        name: format!("{}.{}", doc.name, m.name),
        description: m.description.clone(),
        robot: Some(m.robot.clone()),
        start: Some(m.start.clone()),
        machines: None,
        alphabet: m.alphabet.clone(),
        alphabet_id: m.alphabet_id,
        signals: m.signals.clone(),
        plan: m.plan.clone(),
        goal: m.goal.clone(),
        planner: m.planner.clone(),
        civ: m.civ.clone(),
        ..doc.clone()
    }
}

/// The other machines' names machine `k` reads (`b.x`), each with the
/// machine and value it stands for, in first-use order; a reference to an
/// unknown machine or name, or to itself, is an error at its field path.
fn foreign_names(
    errs: &mut Errors,
    k: usize,
    m: &MachineDoc,
    stored_alphabet: Option<&mdle_wire::doc::AlphabetDoc>,
    index: &HashMap<&str, usize>,
    exports: &[Vec<String>],
) -> Vec<(String, usize, ForeignValue)> {
    let mut texts = Vec::new();
    if let Ok(v) = serde_json::to_value(m) {
        strings(&v, &mut format!("machines[{k}]"), &mut texts);
    }
    if let Some(a) = stored_alphabet {
        if let Ok(v) = serde_json::to_value(a) {
            strings(&v, &mut format!("machines[{k}].alphabet_id"), &mut texts);
        }
    }
    let mut out: Vec<(String, usize, ForeignValue)> = Vec::new();
    for (path, text) in texts {
        let Ok(ids) = expr::identifiers(&text) else {
            continue;
        };
        for id in ids {
            let Some((who, what)) = id.split_once('.') else {
                continue;
            };
            if out.iter().any(|(n, _, _)| *n == id) {
                continue;
            }
            let Some(&j) = index.get(who) else {
                errs.push(&path, format!("unknown machine `{who}` in `{id}`"));
                continue;
            };
            if j == k {
                errs.push(
                    &path,
                    format!("machine `{who}` names itself in `{id}`: write `{what}`"),
                );
                continue;
            }
            if !exports[j].iter().any(|n| n == what) {
                errs.push(
                    &path,
                    format!(
                        "machine `{who}` has no `{what}` (it shows {})",
                        exports[j].join(", ")
                    ),
                );
                continue;
            }
            let value = match what {
                "pp" => ForeignValue::Pp,
                "done" => ForeignValue::Done,
                _ => ForeignValue::Slot(0),
            };
            out.push((id, j, value));
        }
    }
    out
}

/// The keys whose string values are names or free text, never expressions.
const NOT_EXPRESSIONS: [&str; 10] = [
    "name",
    "description",
    "atom",
    "behavior",
    "model",
    "kind",
    "type",
    "move",
    "turn",
    "guide",
];

/// Every string of a JSON document with its field path (the texts that may
/// be expressions: ξ, U, signals, a model's fields).
fn strings(v: &serde_json::Value, path: &mut String, out: &mut Vec<(String, String)>) {
    match v {
        serde_json::Value::String(s) => out.push((path.clone(), s.clone())),
        serde_json::Value::Array(a) => {
            for (i, x) in a.iter().enumerate() {
                let len = path.len();
                path.push_str(&format!("[{i}]"));
                strings(x, path, out);
                path.truncate(len);
            }
        }
        serde_json::Value::Object(o) => {
            for (key, x) in o {
                // Names and free text are no expressions (`"description": "e.g"`).
                if NOT_EXPRESSIONS.contains(&key.as_str()) && x.is_string() {
                    continue;
                }
                let len = path.len();
                path.push('.');
                path.push_str(key);
                strings(x, path, out);
                path.truncate(len);
            }
        }
        _ => {}
    }
}
