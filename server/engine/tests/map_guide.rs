//! The map-guided PNMR step (`"guide": "map"`, docs/planners.md) on fields
//! where the paper's potential field goes the long way: a slalom of walls, a
//! wall longer than the sensor's range, a pocket that is a dead end. Each path
//! is checked against the peer a navigation-stack user would run instead
//! (grid A* replanning with the same ring, `mdle_engine::fields::peer`: at
//! most 1.1 times its path), against a length derived by hand (never shorter
//! than the shortest way round what the field holds), and against the
//! paper's rule on the same field (shorter).

use mdle_engine::document::{self, Resolved};
use mdle_engine::fields::classes::{fence, seg};
use mdle_engine::fields::{peer, Field};
use mdle_engine::mission::{self, RunOptions};
use mdle_wire::doc::{Execution, Guide, MissionDoc, ObstacleDoc, Outcome, PlannerDoc};
use serde_json::json;

fn mission(
    obstacles: Vec<ObstacleDoc>,
    start: [f64; 3],
    goal: [f64; 2],
    guide: Guide,
) -> MissionDoc {
    serde_json::from_value(json!({
        "name": "map-guide",
        "world": {"name": "w", "obstacles": obstacles},
        "robot": {"model": "unicycle", "radius": 0.5,
                  "sensors": [{"name": "sonar", "type": "ring", "count": 16, "max_range": 6}]},
        "start": start,
        "goal": {"x": goal[0], "y": goal[1], "radius": 1},
        "planner": {"kind": "pnmr", "v_max": 2, "guide": guide.as_str()},
        "dt": 0.02,
        "max_time": 6000
    }))
    .expect("a mission document")
}

fn run(doc: &MissionDoc) -> Execution {
    let m = document::prepare(doc, &Resolved::default()).expect("a valid mission");
    mission::simulate(&m, RunOptions::default())
}

/// The peer's path on the field (w x h, fenced by the caller's obstacles).
fn peer_path(obstacles: &[ObstacleDoc], w: f64, h: f64, start: [f64; 3], goal: [f64; 2]) -> f64 {
    let field = Field {
        w,
        h,
        obstacles: obstacles.to_vec(),
        start,
        goal,
    };
    let run = peer::run(&field);
    println!("peer {:.1} m", run.distance);
    assert!(run.reached && !run.collided, "the peer: {:?}", run.stop);
    run.distance
}

/// Runs the field with both guides; returns (map path, potential path) after
/// checking that the map guide reached the goal without a collision.
fn both(obstacles: Vec<ObstacleDoc>, start: [f64; 3], goal: [f64; 2]) -> (f64, f64, Execution) {
    let map = run(&mission(obstacles.clone(), start, goal, Guide::Map));
    assert_eq!(
        map.outcome,
        Some(Outcome::GoalReached),
        "map guide: {:?}",
        map.message
    );
    let rep = map.planner.as_ref().expect("a report");
    assert_eq!(rep.params.as_ref().map(|p| p.guide), Some(Guide::Map));
    let known = rep.known_map.as_ref().expect("the known map is reported");
    assert!(known.points > 0 && known.searches >= 1, "{known:?}");
    let pot = run(&mission(obstacles, start, goal, Guide::Potential));
    println!(
        "map {:.1} m, potential {:.1} m",
        map.performance.distance, pot.performance.distance
    );
    assert_ne!(pot.outcome, Some(Outcome::Collision));
    let prep = pot.planner.as_ref().expect("a report");
    assert!(
        prep.known_map.is_none(),
        "the paper's rule keeps no known map"
    );
    assert_eq!(
        prep.params.as_ref().map(|p| p.guide),
        Some(Guide::Potential)
    );
    (map.performance.distance, pot.performance.distance, map)
}

#[test]
fn a_slalom_of_walls_is_threaded_as_short_as_the_peer_does() {
    // 40 x 20 m, walls across at x = 10, 20, 30 leaving a 3 m gap at the top,
    // the bottom, the top. Start (3, 10), goal (37, 10).
    let mut obs = fence(40.0, 20.0);
    obs.push(seg([10.0, 0.0], [10.0, 17.0]));
    obs.push(seg([20.0, 3.0], [20.0, 20.0]));
    obs.push(seg([30.0, 0.0], [30.0, 17.0]));
    let peer = peer_path(&obs, 40.0, 20.0, [3.0, 10.0, 0.0], [37.0, 10.0]);
    let (map, pot, _) = both(obs, [3.0, 10.0, 0.0], [37.0, 10.0]);
    // By hand: the shortest way for the centre keeping 0.75 from the wall
    // ends passes (10, 17.75), (20, 2.25), (30, 17.75), and stops at the goal
    // disk (radius 1): legs 10.44 + 18.45 + 18.45 + 10.44 - 1 = 56.8.
    let shortest = 2.0 * (7.0f64).hypot(7.75) + 2.0 * (10.0f64).hypot(15.5) - 1.0;
    assert!(
        map >= shortest - 0.5,
        "{map} shorter than the shortest {shortest}"
    );
    // A robot that sees 6 m finds each gap only near its wall and may try
    // the wrong end first, as the peer may.
    assert!(
        map <= 1.1 * peer,
        "map guide {map} against the peer's {peer}"
    );
    assert!(
        map < pot,
        "map guide {map} not shorter than the potential field's {pot}"
    );
}

#[test]
fn a_wall_longer_than_the_sensor_range_is_gone_round_once() {
    // A wall x = 15 from y = 2 to y = 26 in a 30 x 40 m field: the way round
    // its top end is open, the bottom end is 2 m from the fence (a gap the
    // robot passes too). Start (5, 12), goal (25, 12).
    let mut obs = fence(30.0, 40.0);
    obs.push(seg([15.0, 2.0], [15.0, 26.0]));
    let peer = peer_path(&obs, 30.0, 40.0, [5.0, 12.0, 0.0], [25.0, 12.0]);
    let (map, pot, _) = both(obs, [5.0, 12.0, 0.0], [25.0, 12.0]);
    // By hand: round the bottom end, through (15, 1.25): 2 hypot(10, 10.75)
    // - 1 = 28.4; round the top end: 2 hypot(10, 14.75) - 1 = 34.6. Both
    // ends lie beyond the rays' reach when the robot meets the wall, so it
    // may pick either side, as the peer may: on the way round the top, it
    // drives to the wall (to x = 14.1, 9.1 m), along it to its end (14.75 m)
    // and round it to the goal (hypot(10.9, 14.75) - 1 = 17.3): 41.2 m.
    let shortest = 2.0 * (10.0f64).hypot(10.75) - 1.0;
    let top = 9.1 + 14.75 + (10.9f64).hypot(14.75) - 1.0;
    assert!(map >= shortest - 0.5, "{map} < {shortest}");
    assert!(
        map <= top + 1.0,
        "map guide {map} against {top} round the top"
    );
    assert!(peer <= top + 1.0, "the peer {peer} against {top}");
    assert!(
        map < pot,
        "map guide {map} not shorter than the potential field's {pot}"
    );
}

#[test]
fn a_dead_end_pocket_is_left_the_way_in_and_not_entered_again() {
    // A pocket open toward the start: walls y = 6 and y = 14 from x = 10 to
    // x = 22, closed at x = 22; the goal lies behind it at (32, 10). The
    // robot drives in (it cannot see the back wall until 6 m from it),
    // turns back at the closed end and goes round the pocket.
    let mut obs = fence(40.0, 20.0);
    obs.push(seg([10.0, 6.0], [22.0, 6.0]));
    obs.push(seg([10.0, 14.0], [22.0, 14.0]));
    obs.push(seg([22.0, 6.0], [22.0, 14.0]));
    let peer = peer_path(&obs, 40.0, 20.0, [3.0, 10.0, 0.0], [32.0, 10.0]);
    let (map, pot, ex) = both(obs, [3.0, 10.0, 0.0], [32.0, 10.0]);
    assert!(
        map <= 1.1 * peer,
        "map guide {map} against the peer's {peer}"
    );
    // By hand: in to within sight of the back wall (x = 16, 13 m), out to
    // the mouth (x = 10, 6 m) and round a corner of the pocket, through
    // (10, 14.75) and (22, 14.75) (wall ends kept 0.75 off): from (10, 10)
    // 4.75 + 12 + hypot(10, 4.75) - 1 = 26.8: about 45.8 m, against 30.6
    // for the shortest way that knew the pocket.
    let explored = 13.0 + 6.0 + 4.75 + 12.0 + (10.0f64).hypot(4.75) - 1.0;
    assert!(map <= explored + 6.0, "map guide {map} against {explored}");
    // The pocket is entered once: after leaving it, the robot never comes
    // back between its walls beyond its mouth.
    let traj = &ex.trajectory;
    let inside = |r: &[f64; 4]| r[1] > 11.0 && r[1] < 21.0 && r[2] > 6.5 && r[2] < 13.5;
    let first_out = traj
        .iter()
        .position(|r| r[1] < 10.5 && traj.iter().any(|q| q[0] < r[0] && inside(q)))
        .expect("it left the pocket");
    assert!(
        !traj[first_out..].iter().any(inside),
        "the robot entered the pocket again"
    );
    assert!(
        map < pot,
        "map guide {map} not shorter than the potential field's {pot}"
    );
}

#[test]
fn the_map_guide_is_the_default_and_the_paper_rule_stays_selectable() {
    let mut doc = mission(fence(20.0, 10.0), [2.0, 5.0, 0.0], [17.0, 5.0], Guide::Map);
    if let Some(PlannerDoc::Pnmr(p)) = &mut doc.planner {
        p.guide = None;
    }
    let ex = run(&doc);
    assert_eq!(ex.outcome, Some(Outcome::GoalReached));
    let rep = ex.planner.expect("a report");
    assert_eq!(rep.params.map(|p| p.guide), Some(Guide::Map));
    // In free space the way is one straight partial plan per certified
    // stretch: 15 m less 1 m of goal disk, at most 0.55 x 6 = 3.3 m a step,
    // 5 partial plans, each one sweep-turn word and one move.
    assert!(rep.partial_plans.len() <= 5, "{}", rep.partial_plans.len());
}
