//! Skills (docs/bank.md, "Skills"): a run of consecutive partial plans of a
//! planner mission that resolved a local situation (the planner's report
//! names the runs, `skills`), judged by the emergent-behavior rule as one
//! partial plan. Every partial plan of the run must have run to its end with
//! level-0 and level-1 interrupts only (§6.3: "a partial plan could
//! successfully execute with interrupts of level zero or level 1"); the
//! cleaned version is the concatenation of their cleaned behaviors (unrolled,
//! what did not run removed, merged, timers rescaled), one partial plan
//! without ξ^p (each part's ξ^p held throughout, or the run is refused) whose
//! T^p is the run's executed duration.

use super::*;
use mdle_wire::planner::{PartialPlanInfo, PlanMode};

/// Adds the skill decisions of a planner mission to `out`, and, with the
/// mission's bank option `steps` false, turns every promoted single step
/// into a `step` refusal (only skills are what the planner reaches for).
pub(super) fn planner_decisions(
    mission: &Mission,
    plan: &[PartialPlan],
    execution: &Execution,
    refusal: Option<(DecisionReason, &str)>,
    out: &mut Vec<Decision>,
) {
    if !mission.bank.steps {
        for d in out.iter_mut() {
            if d.reason == DecisionReason::Promoted {
                d.reason = DecisionReason::Step;
                d.message = "a single step of the planner: only its skills are promoted (bank option steps)".into();
                d.candidate = None;
            }
        }
    }
    let Some(rep) = &execution.planner else {
        return;
    };
    for span in &rep.skills {
        let [a, b] = span.partial_plans;
        let mut d = Decision {
            kind: EntryKind::PartialPlan,
            name: span.name.clone(),
            path: vec![a, b],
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
        let dropped = retraced(&rep.partial_plans_info, a, b);
        match clean_skill(mission, plan, &execution.events, (a, b), &dropped) {
            Err((reason, message)) => {
                d.reason = reason;
                d.message = message;
            }
            Ok(c) => promote_unless_small(
                mission,
                &mut d,
                c,
                &format!("a skill: partial plans {a}-{b} ran to their ends"),
            ),
        }
        out.push(d);
    }
}

/// The event index of partial plan p (its last pass).
fn pp_event(events: &[Event], p: usize) -> Option<usize> {
    events
        .iter()
        .rposition(|e| e.kind == NodeKind::PartialPlan && e.path.first() == Some(&p))
}

/// Pose agreement of an exact retrace: a partial plan and its reversal
/// (Remark 6.5.2) compose to the identity for a drift-free system, to
/// integration tolerance.
pub const RETRACE_EXACT: f64 = 1e-6;

/// The partial plans of `a..=b` that the cleanup removes as unnecessary:
/// partial plans that a retrace in the span undid (a run of retracing
/// partial plans whose reversals brought the robot back, within
/// [`RETRACE_EXACT`] in position and heading, to where the first partial
/// plan it reversed began), with that retrace. What is left runs from the
/// same state to the same end.
pub(super) fn retraced(infos: &[PartialPlanInfo], a: usize, b: usize) -> Vec<bool> {
    let mut drop = vec![false; b + 1 - a];
    let close = |x: [f64; 3], y: [f64; 3]| {
        (x[0] - y[0]).hypot(x[1] - y[1]) <= RETRACE_EXACT
            && crate::angle::wrap(x[2] - y[2]).abs() <= RETRACE_EXACT
    };
    let retrace_of = |q: usize| {
        infos
            .get(q)
            .filter(|i| i.mode == Some(PlanMode::Retrace))
            .and_then(|i| i.retraces)
    };
    let mut p = a;
    while p <= b {
        let Some(_) = retrace_of(p) else {
            p += 1;
            continue;
        };
        // Chunk q reverses [lo_q, hi_q), hi of the first chunk its own index.
        let (mut hi, mut q, mut exact, mut lowest) = (p, p, true, p);
        while q <= b {
            match retrace_of(q) {
                Some(lo) if lo < hi => {
                    exact &= close(infos[q].end, infos[lo].start);
                    hi = lo;
                    lowest = lo;
                    q += 1;
                }
                _ => break,
            }
        }
        if exact && lowest >= a && q > p {
            for flag in &mut drop[lowest - a..q - a] {
                *flag = true;
            }
        }
        p = q.max(p + 1);
    }
    drop
}

/// The cleaned skill of partial plans `a..=b` (those `dropped` left out),
/// or why the rule refuses it.
fn clean_skill(
    mission: &Mission,
    plan: &[PartialPlan],
    events: &[Event],
    (a, b): (usize, usize),
    dropped: &[bool],
) -> Result<Candidate, (DecisionReason, String)> {
    let mut behaviors: Vec<BehaviorItem> = Vec::new();
    let mut words = KeyText::default();
    let mut all: Vec<Exec> = Vec::new();
    let (mut level0, mut level1) = (0, 0);
    let (mut duration, mut distance) = (0.0, 0.0);
    let mut first: Option<&Event> = None;
    let mut last: Option<&Event> = None;
    for p in a..=b {
        let Some(i) = pp_event(events, p) else {
            return Err((
                DecisionReason::NotFinished,
                format!("partial plan {p} of the skill did not run"),
            ));
        };
        let e = &events[i];
        pp_verdict(e, events, i, plan.get(p))
            .map_err(|(r, m)| (r, format!("partial plan {p} of the skill: {m}")))?;
        first.get_or_insert(e);
        last = Some(e);
        if dropped[p - a] {
            continue;
        }
        let c = cleaned_behaviors(mission, plan, e, events, i);
        if !c.behaviors.is_empty() && !behaviors.is_empty() {
            words.text(" ");
        }
        words.key.push_str(&c.words.key);
        words.shape.push_str(&c.words.shape);
        behaviors.extend(c.behaviors);
        all.extend(c.all);
        level0 += c.level0;
        level1 += c.level1;
        duration += e.end - e.start;
        distance += e.distance.unwrap_or(0.0);
    }
    let (Some(first), Some(last)) = (first, last) else {
        return Err((
            DecisionReason::Empty,
            "the skill spans no partial plan".into(),
        ));
    };
    if behaviors.is_empty() {
        return Err((
            DecisionReason::Empty,
            "no atom executed: nothing to store".into(),
        ));
    }
    let length = all.len();
    let mut text = KeyText::default();
    text.text(&format!(
        "partial_plan|{}|xi=true|goal=|",
        mission.model.key
    ));
    let (key, structure) = KeyText {
        key: text.key + &words.key,
        shape: text.shape + &words.shape,
    }
    .finish();
    let doc = PartialPlanDoc {
        name: format!("skill_{a}_{b}"),
        description: None,
        behaviors,
        xi: None,
        t: Some(duration),
        repeat: false,
        goal: None,
    };
    let body = BankBody {
        atoms: atom_docs(all.iter()),
        behavior: None,
        partial_plan: Some(doc),
        start_readings: first.start_readings.clone(),
    };
    let ran = Ran {
        start_time: first.start,
        start_state: first.start_state.clone().unwrap_or_default(),
        end_state: last.end_state.clone().unwrap_or_default(),
        duration,
        length,
        distance,
        interrupts: InterruptCounts { level0, level1 },
    };
    Ok(candidate(mission, (key, structure), body, ran))
}
