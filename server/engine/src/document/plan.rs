//! The plan Γ (§6.2): partial plans of behaviors of scaled atoms, written out,
//! drawn from the bank (`{"bank": id}`), expanded from waypoints (Example
//! 6.2.3), or left to a planner that generates them while the mission runs
//! (PNMR, §6.5).

use super::scope::{goal, Scoped};
use super::{alphabet::build_atoms, Errors, Planner, Resolved, MAX_COORD, MAX_TIMER};
use crate::expr::{Expr, Scope};
use crate::language::{Alphabet, Atom, Behavior, PartialPlan, ScaledAtom};
use crate::model::Model;
use crate::sensors::{Sensor, SensorKind};
use mdle_wire::doc::ModelName;
use mdle_wire::doc::{
    AlphabetDoc, BankBody, BehaviorDoc, BehaviorItem, ExprSrc, MissionDoc, PartialPlanDoc,
    PartialPlanItem, PlannerDoc, PnmrDoc, ScaledAtomDoc,
};
use std::collections::HashMap;
use std::sync::Arc;

/// What the plan is checked against: the sections before it.
pub(super) struct Context<'a> {
    /// The robot's model.
    pub model: &'a Model,
    /// The robot's sensors.
    pub sensors: &'a [Sensor],
    /// The scope and the mission goal.
    pub scoped: &'a Scoped,
    /// The alphabet document, when the mission has one.
    pub alphabet_doc: Option<&'a AlphabetDoc>,
    /// The alphabet, its valid atoms compiled.
    pub alphabet: &'a Alphabet,
    /// The start state.
    pub start: &'a [f64],
}

/// The plan Γ, or the planner that will generate it.
#[derive(Default)]
pub(super) struct Planned {
    /// The partial plans, written or expanded from waypoints.
    pub plan: Vec<PartialPlan>,
    /// A planner that generates the plan while the mission runs.
    pub planner: Option<Planner>,
}

/// Converts the mission's `plan`, or checks its `planner` (expanding the
/// waypoint planner's partial plans here, before the mission runs).
pub(super) fn plan(
    errs: &mut Errors,
    doc: &MissionDoc,
    resolved: &Resolved,
    cx: &Context,
) -> Planned {
    let invalid: Vec<&str> = cx.alphabet_doc.map_or(vec![], |a| {
        a.atoms
            .iter()
            .map(|d| d.name.as_str())
            .filter(|n| cx.alphabet.atom(n).is_none())
            .collect()
    });
    let lang = Lang {
        atoms: &cx.alphabet.atoms,
        invalid: &invalid,
        inputs: cx.model.inputs.len(),
        alpha_range: cx.alphabet.alpha_range,
        scope: &cx.scoped.scope,
    };
    let bank = BankSource {
        bank: &resolved.bank,
    };
    let mut out = Planned::default();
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
                    PartialPlanItem::PartialPlan(d) => lang.partial_plan(errs, &p, d, &bank),
                    PartialPlanItem::Bank(r) => {
                        bank.partial_plan(errs, &format!("{p}.bank"), r.bank, &lang)
                    }
                };
                out.plan.extend(pp);
            }
        }
        (None, Some(PlannerDoc::Waypoints { .. })) => {
            out.plan = waypoints(errs, doc, cx, &lang, &bank);
        }
        (None, Some(PlannerDoc::Pnmr(cfg))) => {
            out.planner = Some(pnmr(errs, cx, cfg));
        }
    }
    out
}

/// The waypoint planner of Example 6.2.3: one turn-move-turn partial plan per
/// leg, generated from the start pose and validated like a written plan.
fn waypoints(
    errs: &mut Errors,
    doc: &MissionDoc,
    cx: &Context,
    lang: &Lang,
    bank: &BankSource,
) -> Vec<PartialPlan> {
    let Some(PlannerDoc::Waypoints {
        waypoints,
        speed,
        move_atom,
        turn_atom,
    }) = &doc.planner
    else {
        return vec![];
    };
    let alphabet = cx.alphabet;
    if cx.alphabet_doc.is_none() {
        errs.push(
            "alphabet",
            "the waypoint planner needs an alphabet with its move and turn atoms",
        );
    }
    if !cx.model.is(ModelName::Unicycle) {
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
            None if !alphabet.atoms.is_empty() && !lang.invalid.contains(&n.as_str()) => {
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
                    format!(
                        "atom `{n}` must have u = {want:?} and xi = true to {what} (Example 6.2.3)"
                    ),
                );
            }
            _ => {}
        }
    }
    // Expand only a mission valid so far (a finite start pose, speed and
    // waypoints, and both atoms).
    let mut plan = Vec::new();
    if errs.0.is_empty() {
        let (x, y, th) = cx.model.pose_of(cx.start);
        let t_of = |n: &str| alphabet.atom(n).map_or(1.0, |a| a.t);
        let docs = crate::waypoints::partial_plans(
            (x, y, th),
            waypoints,
            *speed,
            (move_atom, t_of(move_atom)),
            (turn_atom, t_of(turn_atom)),
        );
        for (i, d) in docs.iter().enumerate() {
            plan.extend(lang.partial_plan(errs, &format!("planner.waypoints[{i}]"), d, bank));
        }
    }
    plan
}

/// The PNMR planner (§6.5): it steers a unicycle to the mission's goal reading
/// a ring sensor; its partial plans are generated while the mission runs.
fn pnmr(errs: &mut Errors, cx: &Context, cfg: &PnmrDoc) -> Planner {
    if !cx.model.is(ModelName::Unicycle) {
        errs.push("robot.model", "the PNMR planner steers a unicycle");
    }
    if cx.scoped.goal.is_none() {
        errs.push("goal", "the PNMR planner needs a mission `goal`");
    }
    let ring = |s: &Sensor| matches!(s.kind, SensorKind::Ring { .. });
    match &cfg.sensor {
        Some(n) if !cx.sensors.iter().any(|s| s.name == *n && ring(s)) => {
            errs.push(
                "planner.sensor",
                format!("the PNMR planner reads a ring sensor: the robot has no ring sensor `{n}`"),
            );
        }
        None if !cx.sensors.iter().any(ring) => {
            errs.push(
                "planner.sensor",
                "the PNMR planner needs a ring sensor on the robot",
            );
        }
        _ => {}
    }
    Planner::Pnmr(cfg.clone())
}

/// Converts behaviors and partial plans of a document, resolving their scaled
/// atoms by name in an alphabet.
pub(super) struct Lang<'a> {
    /// The alphabet's atoms.
    pub atoms: &'a [Arc<Atom>],
    /// Atoms the alphabet defines that failed validation: their own errors
    /// are reported, so a scaled atom using one adds none.
    pub invalid: &'a [&'a str],
    /// Number of model inputs (the length of α).
    pub inputs: usize,
    /// The range of every α component, if the alphabet bounds it.
    pub alpha_range: Option<(f64, f64)>,
    /// The mission's scope.
    pub scope: &'a Scope,
}

impl Lang<'_> {
    fn scaled(&self, errs: &mut Errors, p: &str, d: &ScaledAtomDoc) -> Option<ScaledAtom> {
        let Some(atom) = self.atoms.iter().find(|a| a.name == d.atom) else {
            if self.invalid.contains(&d.atom.as_str()) {
                return None;
            }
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
        ok &= errs.range(&format!("{p}.beta"), beta, 0.0, MAX_TIMER, true);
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

    pub(super) fn partial_plan(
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
            .range(&format!("{p}.t"), t, 0.0, MAX_TIMER, true)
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

/// Bank entries resolved by the caller, compiled on demand.
pub(super) struct BankSource<'a> {
    /// Entries by id.
    pub bank: &'a HashMap<i64, BankBody>,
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
            invalid: &[],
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
