//! Skills (docs/bank.md, "Skills"): learned where a mission resolved a local
//! situation, judged by the emergent-behavior rule as one partial plan,
//! replayed exactly, and used by a later mission in another field.

mod common;

use common::run_with as run;
use mdle_server::engine::bank::{self, replay_document, Candidate};
use mdle_server::engine::document::{self, Mission, Resolved, SkillEntry};
use mdle_server::engine::mission::{self, RunOptions};
use mdle_wire::doc::{DecisionReason, EntryKind, Execution, MissionDoc, Outcome};
use mdle_wire::planner::{PlanMode, PlannerReport};
use serde_json::{json, Value};

/// A U trap opening toward the start: its bottom at x = `bottom`, arms
/// `half` either side of y = `cy`, `depth` deep.
fn u_trap(bottom: f64, cy: f64, half: f64, depth: f64) -> Value {
    json!([
        {"type": "segment", "from": [bottom, cy - half], "to": [bottom, cy + half]},
        {"type": "segment", "from": [bottom - depth, cy + half], "to": [bottom, cy + half]},
        {"type": "segment", "from": [bottom - depth, cy - half], "to": [bottom, cy - half]}
    ])
}

/// A PNMR mission (default guide) from (0, cy) heading east to the goal
/// 12 m behind the trap's bottom.
fn mission(world: Value, cy: f64, goal_x: f64, guide: &str) -> MissionDoc {
    serde_json::from_value(json!({
        "name": "skill-test",
        "world": {"name": "w", "obstacles": world},
        "robot": {"model": "unicycle", "radius": 0.5,
                  "sensors": [{"name": "sonar", "type": "ring", "count": 16, "max_range": 6}]},
        "start": [0, cy, 0],
        "goal": {"x": goal_x, "y": cy, "radius": 1},
        "planner": {"kind": "pnmr", "v_max": 1, "guide": guide},
        "dt": 0.01,
        "max_time": 3000
    }))
    .expect("a mission document")
}

fn report(ex: &Execution) -> &PlannerReport {
    ex.planner.as_ref().expect("a planner report")
}

/// The promoted skill candidates of an execution, with their spans' situations.
fn skills_of(m: &Mission, ex: &Execution) -> Vec<SkillEntry> {
    let decisions = bank::decide(m, ex).expect("bank rule");
    let rep = report(ex);
    let mut out = Vec::new();
    for (k, d) in decisions.iter().enumerate() {
        let Some(c) = &d.candidate else { continue };
        // A skill is a partial plan decision whose path is its first and
        // last partial plans (a behavior's path also has two numbers).
        if d.kind != EntryKind::PartialPlan || d.path.len() != 2 {
            continue;
        }
        // (A single partial plan's path is [p, 0]: no span ends before it begins.)
        let Some(span) = rep
            .skills
            .iter()
            .find(|s| s.partial_plans.to_vec() == d.path)
        else {
            continue;
        };
        out.push(entry(100 + k as i64, &d.name, c, span.situation.clone()));
    }
    out
}

fn entry(id: i64, name: &str, c: &Candidate, situation: mdle_wire::skill::Situation) -> SkillEntry {
    SkillEntry {
        id,
        name: name.into(),
        body: c.core.body.clone(),
        situation,
        effect: c.core.effect.clone(),
        performance: c.core.performance.clone(),
        gain: None,
    }
}

/// The skill learned in the U trap of `u_trap(20, 0, 6, 10)` with the
/// paper's guide (trace, retrace, the other side: the cleanup removes the
/// partial plans the retraces undid), its mission and its execution.
fn learned() -> (MissionDoc, Mission, Execution, Vec<SkillEntry>) {
    let doc = mission(u_trap(20.0, 0.0, 6.0, 10.0), 0.0, 32.0, "potential");
    let (m, ex) = run(&doc, &Resolved::default());
    assert_eq!(ex.outcome, Some(Outcome::GoalReached), "{:?}", ex.message);
    let skills = skills_of(&m, &ex);
    (doc, m, ex, skills)
}

#[test]
fn a_detour_is_promoted_as_one_skill_named_after_what_it_did() {
    let (_, m, ex, skills) = learned();
    let rep = report(&ex);
    assert_eq!(rep.skills.len(), 1, "{:?}", rep.skills);
    let [a, b] = rep.skills[0].partial_plans;
    assert!(b > a + 1, "several partial plans: {a}-{b}");
    // It began at the trap's bottom, the wall ahead, the arms on both sides.
    assert_eq!(skills.len(), 1);
    assert_eq!(skills[0].name, "escape-pocket-left");
    let s = &skills[0].situation;
    assert_eq!(s.layout, "ring:16:6");
    assert!(s.readings[0] < 3.0 && s.goal_bearing.abs() < 0.5, "{s:?}");
    // One partial plan: the behaviors of the run, without those the
    // retraces undid, so cheaper than what the mission spent on that run.
    let pp = skills[0]
        .body
        .partial_plan
        .as_ref()
        .expect("a partial plan");
    assert!(pp.xi.is_none() && pp.behaviors.len() > b - a);
    let spent: f64 = rep.partial_plans_info[a..=b]
        .iter()
        .map(|i| i.time[1] - i.time[0] + m.tau * i.length as f64)
        .sum();
    assert!(
        skills[0].performance.theta < 0.5 * spent,
        "{} of {spent}",
        skills[0].performance.theta
    );
    // With bank option steps false, the single steps are not promoted.
    let mut doc = mission(u_trap(20.0, 0.0, 6.0, 10.0), 0.0, 32.0, "potential");
    doc.bank = serde_json::from_value(json!({"steps": false})).unwrap();
    let only = document::prepare(&doc, &Resolved::default()).unwrap();
    let decisions = bank::decide(&only, &ex).unwrap();
    assert_eq!(
        decisions
            .iter()
            .filter(|d| d.reason == DecisionReason::Promoted)
            .count(),
        1
    );
    assert!(decisions
        .iter()
        .filter(|d| d.path.len() != 2 || d.kind != EntryKind::PartialPlan)
        .all(|d| d.reason != DecisionReason::Promoted));
}

/// The stored skill replays from its source start in its source world to
/// where its source ended (the removed partial plans and their retraces
/// composed to the identity).
#[test]
fn a_skill_replays_to_where_its_source_ended() {
    let (doc, m, ex, _) = learned();
    let decisions = bank::decide(&m, &ex).unwrap();
    let c = decisions
        .iter()
        .find_map(|d| {
            d.candidate.as_ref().filter(|_| {
                d.kind == EntryKind::PartialPlan && d.path.len() == 2 && d.path[1] > d.path[0]
            })
        })
        .expect("a skill");
    let replay = replay_document(
        &doc,
        &c.core.body,
        c.core.start_state.clone(),
        c.core.start_time,
    );
    let rm = document::prepare(&replay, &Resolved::default()).expect("a valid replay");
    let rx = mission::simulate(&rm, RunOptions::default());
    let end = rx.trajectory.last().expect("a trajectory");
    for (k, want) in c.core.end_state.iter().enumerate() {
        assert!(
            (end[k + 1] - want).abs() < 1e-6,
            "state {k}: {} against {want}",
            end[k + 1]
        );
    }
}

/// Learned in one U trap, used in another of another size and place: the
/// mission with the skill reaches the goal at a lower Θ than with none.
#[test]
fn a_skill_learned_in_one_u_trap_lowers_theta_in_another() {
    let (_, _, _, skills) = learned();
    let doc = mission(u_trap(15.0, 7.0, 6.5, 10.0), 7.0, 27.0, "potential");
    let (m0, empty) = run(&doc, &Resolved::default());
    let with_skills = Resolved {
        skills: skills.clone(),
        ..Default::default()
    };
    let (m1, with) = run(&doc, &with_skills);
    assert_eq!(empty.outcome, Some(Outcome::GoalReached));
    assert_eq!(with.outcome, Some(Outcome::GoalReached));
    assert_eq!(report(&with).bank_used, [skills[0].id]);
    assert!(
        with.performance.theta < empty.performance.theta,
        "{} against {}",
        with.performance.theta,
        empty.performance.theta
    );
    // Its use is measured: a positive gain.
    let used = report(&with)
        .partial_plans_info
        .iter()
        .find(|i| i.mode == Some(PlanMode::Bank))
        .expect("the skill ran");
    assert!(used.gain.unwrap() > 0.0, "{used:?}");
    for (m, ex) in [(&m0, &empty), (&m1, &with)] {
        for r in &ex.trajectory {
            let c = mdle_server::engine::geometry::Point::new(r[1], r[2]);
            assert!(!m.world.disk_collides(c, m.radius), "collision at {r:?}");
        }
    }
}

/// A field whose situation is not the skill's (a lone wall across the way,
/// no pocket): the skill is not used, and the mission is the empty bank's.
#[test]
fn a_skill_whose_situation_does_not_match_is_not_used() {
    let (_, _, _, skills) = learned();
    let wall = json!([{"type": "segment", "from": [12, -3], "to": [12, 9]}]);
    let doc = mission(wall, 0.0, 24.0, "potential");
    let (_, empty) = run(&doc, &Resolved::default());
    let (_, with) = run(
        &doc,
        &Resolved {
            skills,
            ..Default::default()
        },
    );
    assert!(report(&with).bank_used.is_empty());
    assert_eq!(with.performance.theta, empty.performance.theta);
}
