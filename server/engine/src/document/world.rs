//! The world: the obstacles the robot's disk must not touch and its sensors see.

use super::{finish, Errors, Resolved, ValidationErrors, MAX_COORD, MAX_OBSTACLES};
use crate::geometry::{Point, Shape};
use mdle_wire::doc::{MissionDoc, ObstacleDoc, WorldDoc};

/// The mission's world, inline (`world`), stored (`world_id`) or, without
/// either, the empty world, and its obstacles (those that are well formed).
/// The document is `None` when both or an unknown id are given.
pub(super) fn world(
    errs: &mut Errors,
    doc: &MissionDoc,
    resolved: &Resolved,
) -> (Option<WorldDoc>, Vec<Shape>) {
    let world_doc = match (&doc.world, doc.world_id) {
        (Some(_), Some(_)) => {
            errs.push("world", "give either `world` or `world_id`, not both");
            None
        }
        (Some(w), None) => Some(w.clone()),
        (None, Some(id)) => match &resolved.world {
            Some(w) => Some(w.clone()),
            None => {
                errs.push("world_id", format!("unknown world {id}"));
                None
            }
        },
        (None, None) => Some(empty()),
    };
    let shapes = world_doc
        .as_ref()
        .map(|w| world_shapes(errs, "world", w))
        .unwrap_or_default();
    (world_doc, shapes)
}

/// The world without obstacles.
pub(super) fn empty() -> WorldDoc {
    WorldDoc::empty()
}

/// Validates a world document on its own (for `POST /v1/worlds`): every
/// obstacle well formed, every coordinate finite and within ±[`MAX_COORD`].
pub fn validate_world(doc: &WorldDoc) -> Result<(), ValidationErrors> {
    let mut errs = Errors::default();
    world_shapes(&mut errs, "world", doc);
    finish(errs, ())
}

fn world_shapes(errs: &mut Errors, path: &str, doc: &WorldDoc) -> Vec<Shape> {
    let mut shapes = Vec::with_capacity(doc.obstacles.len());
    if doc.obstacles.len() > MAX_OBSTACLES {
        errs.push(
            format!("{path}.obstacles"),
            format!("at most {MAX_OBSTACLES} obstacles"),
        );
        return shapes;
    }
    let pt = |errs: &mut Errors, p: &str, v: [f64; 2]| -> Option<Point> {
        let ok = errs.range(&format!("{p}[0]"), v[0], -MAX_COORD, MAX_COORD, false)
            & errs.range(&format!("{p}[1]"), v[1], -MAX_COORD, MAX_COORD, false);
        ok.then(|| Point::new(v[0], v[1]))
    };
    for (i, o) in doc.obstacles.iter().enumerate() {
        let p = format!("{path}.obstacles[{i}]");
        match o {
            ObstacleDoc::Segment { from, to } => {
                if let (Some(a), Some(b)) = (
                    pt(errs, &format!("{p}.from"), *from),
                    pt(errs, &format!("{p}.to"), *to),
                ) {
                    shapes.push(Shape::Segment { a, b });
                }
            }
            ObstacleDoc::Circle { center, radius } => {
                let c = pt(errs, &format!("{p}.center"), *center);
                let r = errs.range(&format!("{p}.radius"), *radius, 0.0, MAX_COORD, true);
                if let (Some(c), true) = (c, r) {
                    shapes.push(Shape::Circle {
                        center: c,
                        radius: *radius,
                    });
                }
            }
            ObstacleDoc::Polygon { points } => {
                if points.len() < 3 {
                    errs.push(format!("{p}.points"), "a polygon needs at least 3 points");
                    continue;
                }
                let pts: Vec<Option<Point>> = points
                    .iter()
                    .enumerate()
                    .map(|(k, v)| pt(errs, &format!("{p}.points[{k}]"), *v))
                    .collect();
                if pts.iter().all(Option::is_some) {
                    shapes.push(Shape::Polygon {
                        points: pts.into_iter().flatten().collect(),
                    });
                }
            }
        }
    }
    shapes
}
