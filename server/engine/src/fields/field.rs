//! A benchmark field, its obstacles as the engine's geometry, and the PNMR
//! mission every benchmark runs on it.

use crate::geometry::{Obstacles, Point, Shape};
use mdle_wire::doc::{
    GoalDoc, MissionDoc, ModelDoc, ObstacleDoc, PlannerDoc, PnmrDoc, RobotDoc, SensorDoc, WorldDoc,
};

/// Robot radius in metres (the robot is 1 m across).
pub const ROBOT_RADIUS: f64 = 0.5;
/// The clearance the oracle and the peer keep beyond the robot's radius, in
/// metres: every passage the oracle uses is at least 2 (0.5 + 0.5) = 2 m wide.
pub const CLEARANCE: f64 = 0.5;
/// Radius of the goal disk, in metres.
pub const GOAL_RADIUS: f64 = 1.0;
/// Reach of the sonar ring, in metres.
pub const SONAR_RANGE: f64 = 6.0;
/// Rays of the sonar ring (ray k at k · 22.5° from the heading).
pub const SONAR_RAYS: usize = 16;
/// The planner's speed bound v_max, in m/s.
pub const V_MAX: f64 = 2.0;
/// The mission's integration step, in seconds.
pub const DT: f64 = 0.02;
/// The mission's time limit, in seconds.
pub const MAX_TIME: f64 = 6000.0;

/// One generated field: a `w` x `h` m rectangle (its fence is among the
/// obstacles), a start pose `[x, y, θ]` and a goal point `[x, y]` (the centre
/// of a disk of radius [`GOAL_RADIUS`]).
#[derive(Clone, Debug, PartialEq)]
pub struct Field {
    /// Width in metres (x from 0 to `w`).
    pub w: f64,
    /// Height in metres (y from 0 to `h`).
    pub h: f64,
    /// The obstacles, fence included, as a world document holds them.
    pub obstacles: Vec<ObstacleDoc>,
    /// Start pose `[x, y, θ]`.
    pub start: [f64; 3],
    /// Goal centre `[x, y]`.
    pub goal: [f64; 2],
}

impl Field {
    /// The obstacles as the engine's indexed geometry (see [`shapes`]).
    pub fn world(&self) -> Obstacles {
        shapes(&self.obstacles)
    }

    /// Whether `p` lies inside the fence.
    pub fn contains(&self, p: [f64; 2]) -> bool {
        (0.0..=self.w).contains(&p[0]) && (0.0..=self.h).contains(&p[1])
    }
}

/// The engine's geometry of obstacle documents, in the same order (so that a
/// ray hit's shape index is the document's).
pub fn shapes(obstacles: &[ObstacleDoc]) -> Obstacles {
    let s = obstacles
        .iter()
        .map(|o| match o {
            ObstacleDoc::Segment { from, to } => Shape::Segment {
                a: Point::new(from[0], from[1]),
                b: Point::new(to[0], to[1]),
            },
            ObstacleDoc::Circle { center, radius } => Shape::Circle {
                center: Point::new(center[0], center[1]),
                radius: *radius,
            },
            ObstacleDoc::Polygon { points } => Shape::Polygon {
                points: points.iter().map(|p| Point::new(p[0], p[1])).collect(),
            },
        })
        .collect();
    Obstacles::new(s)
}

/// What a benchmark varies in the PNMR mission of a field.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct MissionOptions {
    /// The planner's parameters; `sensor` and `v_max` left `None` are set to
    /// the sonar and [`V_MAX`], every other `None` keeps the engine's default.
    pub planner: PnmrDoc,
    /// Give the robot a proximity sensor `near` of range 2 as well (then ξ_nc
    /// reads it too, eq. 11 literally).
    pub proximity: bool,
}

/// The PNMR mission on `field`: a unicycle of radius [`ROBOT_RADIUS`] with a
/// [`SONAR_RAYS`]-ray ring `sonar` of range [`SONAR_RANGE`], the goal disk of
/// radius [`GOAL_RADIUS`], dt [`DT`], max_time [`MAX_TIME`], the field's
/// obstacles as its inline world.
pub fn mission_doc(field: &Field, name: &str, options: &MissionOptions) -> MissionDoc {
    let mut sensors = vec![SensorDoc::Ring {
        name: "sonar".into(),
        count: SONAR_RAYS,
        max_range: SONAR_RANGE,
        rate: None,
    }];
    if options.proximity {
        sensors.push(SensorDoc::Proximity {
            name: "near".into(),
            max_range: 2.0,
            rate: None,
        });
    }
    let mut planner = options.planner.clone();
    planner.sensor.get_or_insert_with(|| "sonar".into());
    planner.v_max.get_or_insert(V_MAX);
    let base = serde_json::json!({
        "name": name,
        "robot": {"model": "unicycle"},
        "start": field.start,
        "dt": DT,
        "max_time": MAX_TIME
    });
    let mut m: MissionDoc = serde_json::from_value(base).expect("the benchmark mission is valid");
    m.robot = Some(RobotDoc {
        model: ModelDoc::Named("unicycle".into()),
        radius: ROBOT_RADIUS,
        sensors,
    });
    m.goal = Some(GoalDoc {
        x: field.goal[0],
        y: field.goal[1],
        radius: GOAL_RADIUS,
    });
    m.planner = Some(PlannerDoc::Pnmr(planner));
    m.world = Some(WorldDoc {
        name: "bench-field".into(),
        description: None,
        obstacles: field.obstacles.clone(),
    });
    m
}
