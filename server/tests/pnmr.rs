//! The PNMR planner (§6.5) end to end through `document::prepare` and
//! `mission::simulate`: the shared example, a U-shaped trap, exact retracing
//! (Remark 6.5.2), world memory (§6.5.3), the bank, and a field with no path.

mod common;

use common::{load, run_with as run};
use mdle_server::engine::bank;
use mdle_server::engine::document::{Mission, PoolEntry, Resolved};
use mdle_wire::doc::{
    Effect, EntryKind, Execution, ExprSrc, MissionDoc, NodeKind, Outcome, Performance, Reason,
};
use mdle_wire::planner::{PartialPlanInfo, PlanMode, PlannerReport};
use serde_json::{json, Value};

fn shared_example() -> MissionDoc {
    load("pnmr-field.json")
}

/// A PNMR mission on `world`; the paper's rule (`"guide": "potential"`)
/// unless `planner` names a guide: these tests pin the behaviour of §6.5's
/// field, boundary tracing and retracing.
fn mission(world: Value, start: [f64; 3], goal: [f64; 2], planner: Value) -> MissionDoc {
    let mut planner = planner;
    planner["kind"] = json!("pnmr");
    if planner.get("guide").is_none() {
        planner["guide"] = json!("potential");
    }
    serde_json::from_value(json!({
        "name": "pnmr-test",
        "world": {"name": "w", "obstacles": world},
        "robot": {"model": "unicycle", "radius": 0.5,
                  "sensors": [{"name": "sonar", "type": "ring", "count": 16, "max_range": 8}]},
        "start": start,
        "goal": {"x": goal[0], "y": goal[1], "radius": 1},
        "planner": planner,
        "dt": 0.01,
        "max_time": 3000
    }))
    .expect("a mission document")
}

/// The typed planner report (read by field: a missing one does not read as 0).
fn report(ex: &Execution) -> &PlannerReport {
    ex.planner.as_ref().expect("a planner report")
}

fn infos(ex: &Execution) -> &[PartialPlanInfo] {
    &report(ex).partial_plans_info
}

fn count_mode(ex: &Execution, mode: PlanMode) -> usize {
    infos(ex).iter().filter(|i| i.mode == Some(mode)).count()
}

/// Whether a ξ is an expression text (not absent, nor a literal).
fn is_text(xi: &Option<ExprSrc>) -> bool {
    matches!(xi, Some(ExprSrc::Text(_)))
}

/// A ξ's text.
fn xi_text(xi: &Option<ExprSrc>) -> &str {
    match xi {
        Some(ExprSrc::Text(t)) => t,
        other => panic!("no ξ text: {other:?}"),
    }
}

/// The report's partial plans rebuild with its atoms, one per executed partial
/// plan, in order (the bank rule relies on it).
fn assert_report_validates(m: &Mission, ex: &Execution) {
    let rep = report(ex);
    let atoms = m
        .build_atoms(&rep.atoms)
        .expect("the reported atoms compile");
    let pps = &rep.partial_plans;
    for (p, d) in pps.iter().enumerate() {
        m.build_partial_plan(&atoms, d)
            .unwrap_or_else(|e| panic!("partial plan {p} does not validate: {e}"));
    }
    let ran = ex
        .events
        .iter()
        .filter(|e| e.kind == NodeKind::PartialPlan)
        .count();
    assert_eq!(pps.len(), ran, "one reported partial plan per executed one");
    assert_eq!(infos(ex).len(), ran);
}

#[test]
fn shared_example_reaches_its_goal_without_collision() {
    let (m, ex) = run(&shared_example(), &Resolved::default());
    assert_eq!(ex.outcome, Some(Outcome::GoalReached), "{:?}", ex.message);
    let rep = report(&ex);
    assert_eq!(rep.kind, "pnmr");
    assert_eq!(rep.outcome, Some(Outcome::GoalReached));
    assert!(
        !rep.disks.is_empty(),
        "the obstacle-free disks are reported"
    );
    assert_report_validates(&m, &ex);
    // Every free partial plan reports its disk, control point and how it ended.
    for i in infos(&ex).iter().filter(|i| i.mode == Some(PlanMode::Free)) {
        assert!(i.disk.is_some() && i.control_point.is_some(), "{i:?}");
        assert!(i.reason.is_some(), "{i:?}");
    }
    // The robot's centre never came within its radius of an obstacle: the
    // trajectory samples all keep the disk clear.
    let world = &m.world;
    for r in &ex.trajectory {
        let c = mdle_server::engine::geometry::Point::new(r[1], r[2]);
        assert!(!world.disk_collides(c, m.radius), "collision at {r:?}");
    }
    // Promotion (the emergent rule) reads the same report.
    let decisions = bank::decide(&m, &ex).expect("bank rule");
    assert!(
        decisions
            .iter()
            .any(|d| d.kind == EntryKind::PartialPlan && d.candidate.is_some()),
        "some of the planner's partial plans are promoted"
    );
}

/// A U-shaped trap opening toward the start, the goal behind its bottom.
fn u_trap() -> Value {
    json!([
        {"type": "segment", "from": [20, -6], "to": [20, 6]},
        {"type": "segment", "from": [10, 6], "to": [20, 6]},
        {"type": "segment", "from": [10, -6], "to": [20, -6]}
    ])
}

#[test]
fn a_u_trap_is_escaped_by_tracing() {
    let doc = mission(u_trap(), [0.0, 0.0, 0.0], [32.0, 0.0], json!({"v_max": 2}));
    let (m, ex) = run(&doc, &Resolved::default());
    assert_eq!(ex.outcome, Some(Outcome::GoalReached), "{:?}", ex.message);
    assert!(
        count_mode(&ex, PlanMode::Trace) > 0,
        "the planner traced the trap's boundary"
    );
    // It went inside the trap (the field pulls it there) and came out.
    assert!(
        ex.trajectory
            .iter()
            .any(|r| r[1] > 12.0 && r[2].abs() < 5.0),
        "the robot entered the trap"
    );
    assert_report_validates(&m, &ex);
    let rep = report(&ex);
    assert!(rep.hit_points.iter().all(|h| h.visits <= 4));
}

#[test]
fn a_retrace_reverses_its_partial_plans_exactly() {
    // A small f_s makes the first direction fail at once: the planner retraces
    // (Remark 6.5.2), tries the other way, then grows f_s.
    let wall = json!([{"type": "segment", "from": [10, -12], "to": [10, 9]}]);
    let doc = mission(
        wall,
        [0.0, 0.0, 0.0],
        [22.0, 0.0],
        json!({"trace_distance": 1.5, "trace_growth": 2}),
    );
    let (m, ex) = run(&doc, &Resolved::default());
    assert_eq!(ex.outcome, Some(Outcome::GoalReached), "{:?}", ex.message);
    let all = infos(&ex);
    let retraces: Vec<(&PartialPlanInfo, usize)> = all
        .iter()
        .filter(|i| i.mode == Some(PlanMode::Retrace))
        .filter_map(|i| Some((i, i.retraces?)))
        .collect();
    assert!(!retraces.is_empty(), "some partial plans were retraced");
    for (r, q) in retraces {
        let (start, end) = (all[q].start, r.end);
        let dpos = (start[0] - end[0]).hypot(start[1] - end[1]);
        let dth = mdle_server::engine::angle::wrap(start[2] - end[2]).abs();
        assert!(
            dpos < 1e-6 && dth < 1e-6,
            "retrace of {q}: start {start:?}, end {end:?}"
        );
    }
    assert!(report(&ex).retrace_error < 1e-6);
    assert_report_validates(&m, &ex);
}

#[test]
fn a_second_mission_in_the_same_world_is_cheaper_in_theta() {
    let doc = shared_example();
    let (_, first) = run(&doc, &Resolved::default());
    assert_eq!(first.outcome, Some(Outcome::GoalReached));
    let memory = report(&first)
        .world_memory
        .as_ref()
        .expect("a world memory");
    assert!(!memory.disks.is_empty());
    assert_eq!(memory.plans.len(), 1, "the successful plan is kept");
    let resolved = remembered(&first);
    let (m, second) = run(&doc, &resolved);
    assert_eq!(
        second.outcome,
        Some(Outcome::GoalReached),
        "{:?}",
        second.message
    );
    let reused = &report(&second).reused;
    assert!(reused.used, "{reused:?}");
    assert!(count_mode(&second, PlanMode::Shortcut) > 0);
    let (t1, t2) = (first.performance.theta, second.performance.theta);
    assert!(t2 < 0.75 * t1, "Θ second {t2} vs first {t1}");
    assert_report_validates(&m, &second);
    // With learning off the memory is ignored.
    let mut off = doc.clone();
    off.planner = Some(
        serde_json::from_value(
            json!({"kind": "pnmr", "sensor": "sonar", "v_max": 2, "learn": false}),
        )
        .unwrap(),
    );
    let (_, third) = run(&off, &resolved);
    assert_eq!(count_mode(&third, PlanMode::Shortcut), 0);
}

#[test]
fn a_bank_entry_with_a_lower_theta_is_used() {
    // A promoted partial plan that covers the first disk faster than g allows
    // here (its α came from elsewhere): the planner picks it by Θ.
    let doc = mission(json!([]), [0.0, 0.0, 0.0], [40.0, 0.0], json!({"v_max": 1}));
    let body: mdle_wire::doc::BankBody = serde_json::from_value(json!({
        "atoms": [{"name": "go", "u": [1, 0], "t": 1}],
        "partial_plan": {"name": "dash", "behaviors": [{"atom": "go", "alpha": [3, 1], "beta": 2.4}]}
    }))
    .unwrap();
    let mut pool = vec![PoolEntry {
        id: 7,
        kind: EntryKind::PartialPlan,
        body,
        effect: Effect {
            dx: 7.2,
            dy: 0.0,
            dtheta: 0.0,
        },
        performance: Performance {
            duration: 2.4,
            length: 1,
            tau: 1.0,
            theta: 3.4,
            ..Default::default()
        },
    }];
    // An entry from another world whose atoms read a sensor this robot lacks:
    // even cheaper on paper, it does not compile here and is set aside.
    let foreign: mdle_wire::doc::BankBody = serde_json::from_value(json!({
        "atoms": [{"name": "forward", "u": [1, 0], "xi": "range > 10", "t": 1}],
        "behavior": {"name": "b", "atoms": [{"atom": "forward", "alpha": [5, 0], "beta": 1}]}
    }))
    .unwrap();
    pool.insert(
        0,
        PoolEntry {
            id: 3,
            kind: EntryKind::Behavior,
            body: foreign,
            effect: Effect {
                dx: 5.0,
                dy: 0.0,
                dtheta: 0.0,
            },
            performance: Performance {
                duration: 1.0,
                length: 1,
                tau: 1.0,
                theta: 2.0,
                ..Default::default()
            },
        },
    );
    let resolved = Resolved {
        bank_pool: pool,
        ..Default::default()
    };
    let (m, ex) = run(&doc, &resolved);
    assert_eq!(ex.outcome, Some(Outcome::GoalReached), "{:?}", ex.message);
    let rep = report(&ex);
    assert_eq!(rep.bank_used, [7]);
    assert!(count_mode(&ex, PlanMode::Bank) > 0);
    // Its atom entered the alphabet under its own name, guarded at level 2 by ξ_nc.
    let pps = &rep.partial_plans;
    let b = infos(&ex)
        .iter()
        .position(|i| i.mode == Some(PlanMode::Bank))
        .unwrap();
    assert!(xi_text(&pps[b].xi).contains("sonar >"), "{:?}", pps[b]);
    assert_report_validates(&m, &ex);
    // Without the bank the same mission does not use it.
    let mut off = doc.clone();
    off.planner = Some(
        serde_json::from_value(json!({"kind": "pnmr", "v_max": 1, "use_bank": false})).unwrap(),
    );
    let (_, ex2) = run(&off, &resolved);
    assert!(report(&ex2).bank_used.is_empty());
    assert!(ex2.performance.theta > ex.performance.theta);
}

#[test]
fn a_field_with_no_path_ends_bounded_with_a_clear_outcome() {
    // The goal sits inside a closed box.
    let walls = json!([
        {"type": "segment", "from": [20, -6], "to": [32, -6]},
        {"type": "segment", "from": [32, -6], "to": [32, 6]},
        {"type": "segment", "from": [32, 6], "to": [20, 6]},
        {"type": "segment", "from": [20, 6], "to": [20, -6]}
    ]);
    let doc = mission(
        walls,
        [0.0, 0.0, 0.0],
        [26.0, 0.0],
        json!({"v_max": 2, "max_partial_plans": 400}),
    );
    let (m, ex) = run(&doc, &Resolved::default());
    // A bounded give-up: the planner's plan ran out, the goal not reached.
    assert_eq!(ex.outcome, Some(Outcome::Completed), "{:?}", ex.message);
    let msg = ex.message.clone().unwrap_or_default();
    // Bug1's sense: the closed trace holds the box and the goal, also when
    // traced again at the tight offset.
    assert!(
        msg.starts_with("goal unreachable") && msg.contains("separates the robot from the goal"),
        "a clear message: {msg}"
    );
    assert!(msg.contains("tight offset 1.00"), "{msg}");
    assert_eq!(report(&ex).message.as_deref(), Some(msg.as_str()));
    assert!(ex.final_time < 3000.0, "ended before max_time");
    assert!(report(&ex).partial_plans.len() <= 400);
    assert_report_validates(&m, &ex);
}

#[test]
fn a_robot_without_a_ring_sensor_is_a_validation_error() {
    let mut doc = mission(json!([]), [0.0, 0.0, 0.0], [10.0, 0.0], json!({}));
    doc.robot.as_mut().expect("a robot").sensors =
        vec![
            serde_json::from_value(json!({"name": "front", "type": "range", "max_range": 5}))
                .unwrap(),
        ];
    let e = mdle_server::engine::document::prepare(&doc, &Resolved::default()).unwrap_err();
    assert_eq!(e.0[0].path, "planner.sensor", "{e:?}");
    assert!(e.0[0].message.contains("ring sensor"), "{e:?}");
}

#[test]
fn a_thin_wall_between_two_rays_is_caught_by_the_proximity_floor_of_xi_nc() {
    // A wall met edge-on, 0.05 beside the line the robot first drives along:
    // ray 0 runs parallel to it and the rays at ±22.5° cross its line before
    // it begins, so the ring never sees it. With a proximity sensor ξ_nc
    // (eq. 11) stops the move in time, the unseen point enters the world map
    // and the robot backs off and goes round.
    let wall = json!([{"type": "segment", "from": [5, 0.05], "to": [14, 0.05]}]);
    let mut doc = mission(wall, [0.0, 0.0, 0.0], [20.0, 0.0], json!({"v_max": 2}));
    doc.robot.as_mut().expect("a robot").sensors.push(
        serde_json::from_value(json!({"name": "near", "type": "proximity", "max_range": 2}))
            .unwrap(),
    );
    // The sweep before each move (a_thin_wall_edge_on_between_two_rays_is_
    // found_by_the_sweep_with_rays_alone) now finds the wall first: either
    // the sweep or the proximity floor stops the robot short of it.
    let (m, ex) = run(&doc, &Resolved::default());
    assert_eq!(ex.outcome, Some(Outcome::GoalReached), "{:?}", ex.message);
    let rep = report(&ex);
    assert_eq!(rep.proximity.as_deref(), Some("near"));
    assert!(
        rep.backoffs >= 1 || interrupted_sweeps(&ex) >= 1,
        "the proximity floor or a sweep stopped short of the wall"
    );
    let mv = rep.atoms.iter().find(|a| a.name == "move").unwrap();
    assert!(xi_text(&mv.xi).contains("near > "));
    for r in &ex.trajectory {
        let c = mdle_server::engine::geometry::Point::new(r[1], r[2]);
        assert!(!m.world.disk_collides(c, m.radius), "collision at {r:?}");
    }
    assert_report_validates(&m, &ex);
}

/// A field of `server/tests/data/` (from `pnmr_bench --dump`), run with the
/// paper's rule (`"guide": "potential"`): the tests below pin what §6.5's
/// tracing does on them. [`map_guided_field`] runs them with the map guide.
fn bench_field(name: &str) -> MissionDoc {
    let mut doc = map_guided_field(name);
    if let Some(mdle_wire::doc::PlannerDoc::Pnmr(p)) = &mut doc.planner {
        p.guide = Some(mdle_wire::doc::Guide::Potential);
    }
    doc
}

/// A field of `server/tests/data/` as dumped (the default guide, the map).
fn map_guided_field(name: &str) -> MissionDoc {
    let path = format!("{}/tests/data/{name}", env!("CARGO_MANIFEST_DIR"));
    let text = std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{path}: {e}"));
    serde_json::from_str(&text).unwrap_or_else(|e| panic!("{path}: {e}"))
}

/// Every regression field of `server/tests/data/` (each once lost, or
/// collided, with the paper's rule) reaches its goal with the map guide too,
/// without touching anything, with a report that rebuilds and a known map.
#[test]
fn the_regression_fields_reach_their_goal_with_the_map_guide() {
    let dir = format!("{}/tests/data", env!("CARGO_MANIFEST_DIR"));
    let mut names: Vec<String> = std::fs::read_dir(&dir)
        .expect("the data folder")
        .filter_map(|e| e.ok()?.file_name().into_string().ok())
        .filter(|n| n.starts_with("pnmr-") && n.ends_with(".json"))
        .collect();
    names.sort();
    assert!(names.len() >= 10, "{names:?}");
    for name in names {
        let (_, ex) = reaches(&map_guided_field(&name), &name);
        let rep = ex.planner.as_ref().expect("a report");
        assert!(
            rep.known_map.as_ref().is_some_and(|k| k.points > 0),
            "{name}"
        );
    }
}

fn assert_no_collision(m: &Mission, ex: &Execution) {
    for r in &ex.trajectory {
        let c = mdle_server::engine::geometry::Point::new(r[1], r[2]);
        assert!(!m.world.disk_collides(c, m.radius), "collision at {r:?}");
    }
}

/// Runs `name` of `server/tests/data/` (the paper's rule) and checks that it
/// reaches its goal without collision with a report that rebuilds.
fn reaches_its_goal(name: &str) -> (Mission, Execution) {
    reaches(&bench_field(name), name)
}

/// Runs `doc` (field `name`) and checks that it reaches its goal without
/// collision with a report that rebuilds.
fn reaches(doc: &MissionDoc, name: &str) -> (Mission, Execution) {
    let (m, ex) = run(doc, &Resolved::default());
    assert_eq!(
        ex.outcome,
        Some(Outcome::GoalReached),
        "{name}: {:?}",
        ex.message
    );
    assert_no_collision(&m, &ex);
    assert_report_validates(&m, &ex);
    (m, ex)
}

/// What a second mission in the same world is given: the first one's world
/// memory (§6.5.3).
fn remembered(first: &Execution) -> Resolved {
    Resolved {
        world_memory: Some(
            first
                .planner
                .as_ref()
                .and_then(|p| p.world_memory.clone())
                .expect("a world memory"),
        ),
        ..Default::default()
    }
}

/// Three benchmark fields (60 x 30 m in a fence, 16-ray sonar of range 6) in
/// which a passage at least 2 m wide leads to the goal (the benchmark's
/// oracle), and which ended `completed` with a false "goal unreachable"
/// before the Bug1 test of a closed trace: a small loop in a pocket, or round
/// an obstacle beside the way, proves nothing. Each now reaches its goal.
#[test]
fn fields_once_given_up_as_unreachable_reach_their_goal() {
    for name in [
        "pnmr-u-open-toward-start.json",
        "pnmr-nested-u.json",
        "pnmr-baffles.json",
    ] {
        reaches_its_goal(name);
    }
}

/// The U of `pnmr-u-open-toward-start.json` opens toward the start (its
/// bottom at x = 37.2, its arms from x = 27.6 at y = 3.85 and y = 15.4) and
/// the straight line to the goal runs into it: the robot goes in, and leaves
/// by the mouth it came in by, before it gets round.
#[test]
fn a_robot_that_entered_a_u_leaves_the_way_it_came() {
    let (m, ex) = run(
        &bench_field("pnmr-u-open-toward-start.json"),
        &Resolved::default(),
    );
    assert_eq!(ex.outcome, Some(Outcome::GoalReached), "{:?}", ex.message);
    let inside = |r: &[f64]| r[1] > 29.0 && r[1] < 37.2 && r[2] > 3.85 && r[2] < 15.4;
    let entered = ex
        .trajectory
        .iter()
        .position(|r| inside(&r[..]))
        .expect("the robot entered the U");
    let left = ex.trajectory[entered..]
        .iter()
        .position(|r| !inside(&r[..]))
        .map(|k| &ex.trajectory[entered + k])
        .expect("the robot left the U");
    // It left across the mouth side (x back below the arms' inner end), not
    // through a wall.
    assert!(left[1] <= 29.0 + 0.5, "left the U at {left:?}");
    assert_no_collision(&m, &ex);
}

/// Partial plans that ended by their ξ^p (level 2) before the robot moved:
/// a sweep that found a point in the corridor of its move.
fn interrupted_sweeps(ex: &Execution) -> usize {
    infos(ex)
        .iter()
        .filter(|i| i.reason == Some(Reason::Interrupt) && i.level == Some(2))
        .filter(|i| {
            let (a, b) = (i.start, i.end);
            (a[0] - b[0]).hypot(a[1] - b[1]) < 1e-9
        })
        .count()
}

#[test]
fn a_thin_wall_edge_on_between_two_rays_is_found_by_the_sweep_with_rays_alone() {
    // The wall of the proximity test, 0.05 beside the line y = 0 the robot
    // drives along, and no proximity sensor. From any point (x, 0) with x < 5
    // the ring never reads it: ray 0 runs parallel to it, and every other ray
    // of the forward half (±22.5°, ±45°, ±67.5°) crosses y = ±0.05 less than
    // 0.05 / tan 22.5° = 0.12 ahead, before the wall begins. A straight move
    // to the goal would touch the wall's end at x = 5 - 0.5. The sweep before
    // each move turns ray 0 across ±11.25°; from (1, 0) the wall lies between
    // 0.3° (its far end, atan(0.05 / 13)) and 0.7° (its near end,
    // atan(0.05 / 4)) off the heading, inside that sweep, so ξ^p falls.
    let wall = json!([{"type": "segment", "from": [5, 0.05], "to": [14, 0.05]}]);
    let doc = mission(wall, [0.0, 0.0, 0.0], [20.0, 0.0], json!({"v_max": 2}));
    let (m, ex) = run(&doc, &Resolved::default());
    assert_eq!(ex.outcome, Some(Outcome::GoalReached), "{:?}", ex.message);
    assert_no_collision(&m, &ex);
    assert!(interrupted_sweeps(&ex) >= 1, "a sweep found the wall");
    // A partial plan with a move has ξ^p, the move's corridor test on every ray.
    let rep = report(&ex);
    let with_move = rep
        .partial_plans
        .iter()
        .find(|p| {
            serde_json::to_string(&p.behaviors)
                .unwrap()
                .contains("\"move\"")
        })
        .expect("a partial plan with a move");
    let xi = xi_text(&with_move.xi);
    // The rays that can look ahead while the heading sweeps ±11.25°: within
    // 90° + 11.25° of it (k = 0..4 and 12..15), not the rear ones.
    for k in [0, 1, 2, 3, 4, 12, 13, 14, 15] {
        assert!(xi.contains(&format!("(sonar_{k}>=")), "ray {k}: {xi}");
    }
    for k in 5..12 {
        assert!(!xi.contains(&format!("(sonar_{k}>=")), "ray {k}: {xi}");
    }
    // Within the contract's 4096 characters of an expression (the bank
    // stores these partial plans).
    assert!(xi.len() <= 4096, "{} characters", xi.len());
    assert_report_validates(&m, &ex);
}

/// Three benchmark fields (seed 1 of `pnmr_bench`, class thin-walls) where
/// the ring-only robot touched a thin wall it never saw, each met nearly
/// edge-on at the end of a straight move: in `end-in-wedge` ray 0 reads the
/// wall 2.6 m ahead while its end, 8.9° off the move, lies 17° off the
/// heading between ray 0 and ray 1; in `after-leave` a move after leaving a
/// trace heads 2.7° off the end of a wall 5.6° off the move; in `parallel`
/// the whole 10 m wall lies within 4.2° of the heading, between ray 0 and
/// ray 15, from every point the robot scanned from. Each now reaches its
/// goal, in both missions without collision.
#[test]
fn thin_walls_met_edge_on_are_not_touched() {
    for name in [
        "pnmr-thin-wall-end-in-wedge.json",
        "pnmr-thin-wall-after-leave.json",
        "pnmr-thin-wall-parallel.json",
    ] {
        let (_, ex) = reaches_its_goal(name);
        let (m2, ex2) = run(&bench_field(name), &remembered(&ex));
        assert_ne!(
            ex2.outcome,
            Some(Outcome::Collision),
            "{name}: second mission"
        );
        assert_no_collision(&m2, &ex2);
    }
}

/// A benchmark field (seed 1 of `pnmr_bench`, thin-walls, field 67 of 120)
/// where a step along a traced boundary ran into a second thin wall met
/// nearly edge-on: the trace followed the wall from (14.4, 8.8) to
/// (24.0, 12.5) on its right, and the wall from (18.2, 12.2), converging on
/// it, lay within 7° of the step's heading, between ray 0 and ray 15 of the
/// ring. Trace steps are swept now: the step's partial plan carries the
/// corridor ξ^p, and the robot reaches its goal without touching it.
#[test]
fn a_thin_wall_met_edge_on_during_a_trace_is_found_by_the_sweep() {
    let walls = json!([
        {"type": "segment", "from": [0.0, 0.0], "to": [60.0, 0.0]},
        {"type": "segment", "from": [60.0, 0.0], "to": [60.0, 30.0]},
        {"type": "segment", "from": [60.0, 30.0], "to": [0.0, 30.0]},
        {"type": "segment", "from": [0.0, 30.0], "to": [0.0, 0.0]},
        {"type": "segment", "from": [32.77834374837717, 10.989470409871632], "to": [44.800850149059784, 10.606139746658915]},
        {"type": "segment", "from": [18.23966877445089, 12.219584282327649], "to": [29.24405090876821, 15.761884319089578]},
        {"type": "segment", "from": [38.70514202534807, 10.975283295561914], "to": [46.15185834948879, 10.718983966646258]},
        {"type": "segment", "from": [14.35930652161171, 8.812109040529496], "to": [24.004627587404226, 12.470671382011204]},
        {"type": "polygon", "points": [[31.726713667467354, 21.53284833485619], [33.937778163319145, 21.94027581124775], [33.73121364740772, 23.061278919039154], [31.520149151555938, 22.653851442647593]]},
        {"type": "circle", "center": [20.82991785010193, 18.154721263827575], "radius": 1.5791714281488596},
        {"type": "circle", "center": [20.352207932014007, 2.869789421206006], "radius": 1.623326881179947}
    ]);
    let mut doc = mission(
        walls,
        [2.418950852620184, 8.383165829035018, 0.0],
        [56.541658972102105, 15.39611351300212],
        json!({"sensor": "sonar", "v_max": 2}),
    );
    doc.robot.as_mut().expect("a robot").sensors = vec![serde_json::from_value(
        json!({"name": "sonar", "type": "ring", "count": 16, "max_range": 6}),
    )
    .unwrap()];
    doc.dt = 0.02;
    doc.max_time = 6000.0;
    let (m, ex) = run(&doc, &Resolved::default());
    assert_eq!(ex.outcome, Some(Outcome::GoalReached), "{:?}", ex.message);
    assert_no_collision(&m, &ex);
    let plans = &report(&ex).partial_plans;
    let swept_traces = infos(&ex)
        .iter()
        .filter(|i| i.mode == Some(PlanMode::Trace) && i.chosen.as_deref() != Some("leave"))
        .filter(|i| is_text(&plans[i.p].xi))
        .count();
    assert!(swept_traces > 0, "trace steps carry the sweep's ξ^p");
    assert_report_validates(&m, &ex);
}

/// Benchmark fields (`pnmr_bench --seed 1`, thin walls) the trace used to
/// lose. Each reaches its goal without collision now:
/// - `pnmr-wedge-pocket.json` (field 11): a leave step took the robot into
///   a wedge between two walls too narrow to trace either way, and every
///   f_s after repeated the same two blocked traces until "no path found".
///   A step that finds no room along the wall now turns away from it, up to
///   turning back, and the trace comes out of the wedge along its other side.
/// - `pnmr-gap-across-a-barrier.json` (field 2): the only way on is a 2.1 m
///   gap between a barrier's end and a thin wall across it, which the trace
///   at its usual offset (2 m) turned away from until the bound of partial
///   plans. It takes the gap at the tight offset.
/// - `pnmr-barrier-gap-far-side.json` (field 33): the gap is at the far end
///   of the barrier; the tight trace round the enclosure crept into a corner
///   of the fence, each step cut by ξ_nc where it began, until the bound.
///   It turns along the wall ahead.
#[test]
fn fields_the_trace_used_to_lose_reach_their_goal() {
    for name in [
        "pnmr-wedge-pocket.json",
        "pnmr-gap-across-a-barrier.json",
        "pnmr-barrier-gap-far-side.json",
    ] {
        let (_, ex) = reaches_its_goal(name);
        if name != "pnmr-gap-across-a-barrier.json" {
            continue;
        }
        // Through the gap: the barrier's lower part ends at (24.39, 18.99),
        // the thin wall crosses its line at y = 21.14.
        let crossed = ex.trajectory.windows(2).any(|w| {
            let line = |y: f64| 22.038 + 0.1239 * y;
            let (a, b) = (&w[0], &w[1]);
            a[1] < line(a[2]) && b[1] >= line(b[2]) && b[2] > 18.99 && b[2] < 21.14
        });
        assert!(crossed, "the robot crossed the barrier through its gap");
    }
}

/// `pnmr_bench --seed 3`, thin walls, field 26: a trace step turned back at
/// a dead end, moving away from a wall 1 m behind it; the retrace of that
/// trace (σ_move⁻, guarded on the rear rays) stopped short of where that
/// move began, within the margin ξ_nc keeps ahead, and the rest of its chunk
/// of reversals ran from the wrong place into a wall. σ_move⁻ keeps a
/// narrower corridor and no margin ahead now, so the retraces end where they
/// began, and a retrace that still ends off its path stops there. (With the
/// old guard the field no longer collides, the trace having changed since,
/// but its retraces end 5 cm off: the second assertion fails.)
#[test]
fn a_retrace_after_a_turn_back_at_a_dead_end_does_not_touch_a_wall() {
    let (m, ex) = run(
        &bench_field("pnmr-retrace-after-turning-back.json"),
        &Resolved::default(),
    );
    assert_ne!(ex.outcome, Some(Outcome::Collision), "{:?}", ex.message);
    assert_no_collision(&m, &ex);
    let err = ex.planner.as_ref().expect("a planner report").retrace_error;
    assert!(err < 1e-3, "retraces end where they began: {err}");
}

/// `pnmr_bench --seed 2`, dense clutter, field 17: in the second mission a
/// leg of the remembered plan ended where ξ_nc's margin ahead (2ε beyond the
/// corridor) met a boundary just outside the remembered disks. No disk held
/// what the rays saw, so none was dropped and every replan was cut at the
/// same place; the reactive trace from there ran 12.5 times the first
/// mission's path (Θ 268 → 5207). Now the disks within that margin are
/// dropped and the replan goes round.
#[test]
fn a_remembered_leg_cut_by_the_margin_of_xi_nc_is_replanned() {
    let doc = bench_field("pnmr-remembered-leg-cut.json");
    let (_, first) = run(&doc, &Resolved::default());
    assert_eq!(
        first.outcome,
        Some(Outcome::GoalReached),
        "{:?}",
        first.message
    );
    let (m2, ex2) = run(&doc, &remembered(&first));
    assert_eq!(ex2.outcome, Some(Outcome::GoalReached), "{:?}", ex2.message);
    assert_no_collision(&m2, &ex2);
    let (d1, d2) = (first.performance.distance, ex2.performance.distance);
    assert!(d2 < 2.0 * d1, "second mission {d2:.1} m against {d1:.1} m");
}
