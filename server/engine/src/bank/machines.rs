//! The bank rule for a mission with `machines` (§6.3): applied per machine
//! to what that machine executed, as if it had run alone. A node whose
//! expressions read another machine (`a.x`, `a.done`, or a signal reading
//! them) cannot run alone, so it is refused `coupled`. A machine's decisions
//! are named `machine.node`, so that its entries replay on its robot
//! ([`super::replay_machine_document`]).

use super::{decide as decide_one, BankError, Decision};
use crate::document::Mission;
use crate::expr::Expr;
use crate::language::{Behavior, PartialPlan};
use mdle_wire::doc::{DecisionReason, EntryKind, Execution};

/// The decisions of every machine, machine after machine.
pub(super) fn decide(mission: &Mission, execution: &Execution) -> Result<Vec<Decision>, BankError> {
    let mut out = Vec::new();
    for machine in &mission.machines {
        let Some(run) = execution.machines.iter().find(|m| m.name == machine.name) else {
            continue;
        };
        let alone = Execution {
            // The mission's outcome decides the refusals of a collision,
            // a chatter or an error, for every machine.
            outcome: execution.outcome,
            message: execution.message.clone(),
            performance: run.performance.clone(),
            final_state: run.final_state.clone(),
            final_time: run.final_time,
            events: run.events.clone(),
            trajectory: run.trajectory.clone(),
            planner: run.planner.clone(),
            machines: Vec::new(),
        };
        let m = &machine.mission;
        let coupled = coupled_slots(m);
        for mut d in decide_one(m, &alone)? {
            let reads_other = node_of(m, d.kind, &d.path).is_some_and(|n| match n {
                Node::Behavior(b) => behavior_reads(b, &coupled),
                Node::PartialPlan(p) => {
                    reads(&p.xi, &coupled)
                        || p.behaviors.iter().any(|b| behavior_reads(b, &coupled))
                }
            });
            let mission_wide = matches!(
                d.reason,
                DecisionReason::Collision | DecisionReason::Zeno | DecisionReason::Error
            );
            if reads_other && !mission_wide {
                d.reason = DecisionReason::Coupled;
                d.message = format!(
                    "it reads another machine of the mission: it cannot run alone, so it is no skill of `{}` alone",
                    machine.name
                );
                d.candidate = None;
            }
            d.name = format!("{}.{}", machine.name, d.name);
            out.push(d);
        }
    }
    Ok(out)
}

/// A node of the written plan.
enum Node<'a> {
    Behavior(&'a Behavior),
    PartialPlan(&'a PartialPlan),
}

fn node_of<'a>(m: &'a Mission, kind: EntryKind, path: &[usize]) -> Option<Node<'a>> {
    let pp = m.plan.get(*path.first()?)?;
    match kind {
        EntryKind::PartialPlan => Some(Node::PartialPlan(pp)),
        EntryKind::Behavior => pp.behaviors.get(*path.get(1)?).map(Node::Behavior),
    }
}

/// The slots that hold another machine's values, and the signals reading them.
fn coupled_slots(m: &Mission) -> Vec<bool> {
    let mut c = vec![false; m.layout.n_slots];
    for f in &m.foreign {
        c[f.slot] = true;
    }
    for (slot, e) in &m.signals {
        if reads(e, &c) {
            c[*slot] = true;
        }
    }
    c
}

fn reads(e: &Expr, coupled: &[bool]) -> bool {
    e.reads()
        .iter()
        .any(|&r| coupled.get(r).copied().unwrap_or(false))
}

fn behavior_reads(b: &Behavior, coupled: &[bool]) -> bool {
    (!b.atomic && reads(&b.xi, coupled))
        || b.word
            .iter()
            .any(|sa| reads(&sa.atom.xi, coupled) || sa.atom.u.iter().any(|u| reads(u, coupled)))
}
