//! Tracing boundaries (§6.5.2): when the obstacle-free disk is below the
//! critical radius, the robot follows the boundary of the obstacle it met,
//! keeping it on one side at the trace distance, one sensed step at a time
//! (each step a turn-move partial plan aimed by the current readings: the
//! loop is closed through the sensors). The heuristic f = D(X_robot, X_init)
//! against f_s decides when to give the direction up.

use super::super::geometry::Point;
use super::local::Scan;

/// The side the traced boundary is kept on.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Side {
    /// Boundary on the robot's left (it goes round the obstacle clockwise).
    Left,
    /// Boundary on the robot's right (counter-clockwise).
    Right,
}

impl Side {
    /// The other side.
    pub fn other(self) -> Side {
        match self {
            Side::Left => Side::Right,
            Side::Right => Side::Left,
        }
    }
    /// Sign of the rotation about the boundary point that advances along it.
    fn sign(self) -> f64 {
        match self {
            Side::Left => 1.0,
            Side::Right => -1.0,
        }
    }
    /// As written in the report.
    pub fn name(self) -> &'static str {
        match self {
            Side::Left => "left",
            Side::Right => "right",
        }
    }
}

/// The side to trace first: the one whose nearest free ray is closer to the
/// goal bearing (turning that way deviates least from the goal).
pub fn first_side(scan: &Scan, goal: Point, free: f64) -> Side {
    let x = scan.at();
    let gb = (goal.y - x.y).atan2(goal.x - x.x);
    let mut best_left = f64::INFINITY;
    let mut best_right = f64::INFINITY;
    for (d, a) in scan.d.iter().zip(&scan.angle) {
        if *d < free {
            continue;
        }
        let off = super::super::waypoints::wrap(a - gb);
        if off >= 0.0 {
            best_left = best_left.min(off);
        } else {
            best_right = best_right.min(-off);
        }
    }
    // Free space to the left of the goal direction: go left, boundary on the right.
    if best_left <= best_right {
        Side::Right
    } else {
        Side::Left
    }
}

/// Distance from point `p` to the segment a-b.
pub fn segment_distance(a: Point, b: Point, p: Point) -> f64 {
    let ab = b - a;
    let l2 = ab.norm_squared();
    let s = if l2 > 0.0 {
        ((p - a).dot(&ab) / l2).clamp(0.0, 1.0)
    } else {
        0.0
    };
    (a + s * ab - p).norm()
}

/// The next control point of the trace: the robot rotated about the nearest
/// detected boundary point P by `step / distance` at the trace distance
/// `d_w`, the way that keeps the boundary on `side`; the step is halved until
/// the straight move to it keeps `clearance` from every detected point.
/// `None` when no boundary is in sight or no step fits.
pub fn next_point(
    scan: &Scan,
    side: Side,
    d_w: f64,
    step: f64,
    clearance: f64,
    extra: &[Point],
) -> Option<Point> {
    let x = scan.at();
    let (_, p) = scan
        .hits()
        .min_by(|a, b| (a.1 - x).norm().total_cmp(&(b.1 - x).norm()))?;
    let n = x - p;
    let dist = n.norm();
    if dist <= 1e-9 {
        return None;
    }
    let a0 = n.y.atan2(n.x);
    let pts: Vec<Point> = scan.hits().map(|h| h.1).chain(extra.iter().copied()).collect();
    let ok = |t: Point| {
        pts.iter()
            .all(|q| segment_distance(x, t, *q) >= clearance.min((x - q).norm() - 1e-9))
    };
    let mut delta = step / d_w;
    for _ in 0..6 {
        let a = a0 + side.sign() * delta;
        let t = p + d_w * Point::new(a.cos(), a.sin());
        if ok(t) {
            return Some(t);
        }
        delta *= 0.5;
    }
    // Too close: back off straight away from the boundary to the trace distance.
    if dist < d_w {
        let t = p + d_w * n / dist;
        if ok(t) {
            return Some(t);
        }
    }
    None
}
