//! Tracing boundaries (§6.5.2): when the obstacle-free disk is below the
//! critical radius, the robot follows the boundary of the obstacle it met,
//! keeping it on one side at the trace distance, one sensed step at a time
//! (each step a turn-move partial plan aimed by the current readings: the
//! loop is closed through the sensors). The heuristic f = D(X_robot, X_init)
//! against f_s decides when to give the direction up.

use super::super::geometry::Point;
use super::local::Scan;

/// How much nearer than the rays' nearest hit a world-map point must be to
/// be traced instead (the map keeps one point per 0.25 m cell).
const MAP_NEARER: f64 = 0.1;

/// How much farther than the nearest hit a hit on the traced side may be
/// and still be the boundary traced.
const SIDE_NEARER: f64 = 0.5;

/// The side the traced boundary is kept on.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Side {
    /// Boundary on the robot's left (it goes round an obstacle
    /// counter-clockwise).
    Left,
    /// Boundary on the robot's right (clockwise).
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

/// The side to trace first (the heuristic of a tangent-following bug): walking
/// the rays outward from the goal bearing on each side, the boundary in sight
/// ends at its last hit before a free ray or a gap wider than `gap`; the side
/// whose end point E minimises D(X, E) + D(E, goal) wins.
pub fn first_side(scan: &Scan, goal: Point, gap: f64) -> Side {
    let x = scan.at();
    let n = scan.d.len();
    let gb = (goal.y - x.y).atan2(goal.x - x.x);
    let k0 = (0..n)
        .min_by(|&a, &b| {
            let oa = crate::angle::wrap(scan.angle[a] - gb).abs();
            let ob = crate::angle::wrap(scan.angle[b] - gb).abs();
            oa.total_cmp(&ob)
        })
        .unwrap_or(0);
    let hit = |k: usize| scan.d[k] < scan.max_range;
    let point = |k: usize| x + scan.d[k] * Point::new(scan.angle[k].cos(), scan.angle[k].sin());
    let cost = |dir: isize| -> f64 {
        let mut last = k0;
        for i in 1..=n / 2 {
            let k = (k0 as isize + dir * i as isize).rem_euclid(n as isize) as usize;
            if !hit(k) || (scan.d[k] - scan.d[last]).abs() > gap {
                let e = point(last);
                return (e - x).norm() + (goal - e).norm();
            }
            last = k;
        }
        f64::INFINITY
    };
    // Rays counter-clockwise of the goal bearing (left of it): going that way
    // keeps the boundary on the robot's right.
    if cost(1) <= cost(-1) {
        Side::Right
    } else {
        Side::Left
    }
}

/// Whether the straight move a-b keeps `clearance` from every point and
/// boundary edge (or, for one already nearer, does not get closer to it).
pub fn path_clear(
    a: Point,
    b: Point,
    pts: &[Point],
    edges: &[(Point, Point)],
    clearance: f64,
) -> bool {
    pts.iter()
        .all(|q| segment_distance(a, b, *q) >= clearance.min((a - q).norm() - 1e-9))
        && edges.iter().all(|e| {
            let now = segment_distance(e.0, e.1, a);
            segments_distance(a, b, e.0, e.1) >= clearance.min(now - 1e-9)
        })
}

/// Whether a trace along `path` (the robot's centres, one per step of about
/// `step`, the last one where it is now) with the boundary on `side` is back
/// within 0.75 `step` of an earlier point (not the first, X_init, which the
/// caller tests apart) after going more than 2 `step` away from it, round a
/// loop that encloses more than 2 `step`² the way `side` implies (boundary
/// on the left: counter-clockwise): it has gone round a boundary. A way into
/// a dead end and out again, or a chatter, encloses next to nothing. Then
/// the number of steps from that earlier point to the loop's point nearest
/// `goal` (the same number of steps ahead of the robot, which goes round the
/// same way again). The latest such point: the smallest loop.
pub fn circled(path: &[Point], goal: Point, side: Side, step: f64) -> Option<usize> {
    let n = path.len();
    let x = *path.last()?;
    // Twice the signed area of the loop j..n (positive counter-clockwise).
    let area2 = |j: usize| -> f64 {
        (j..n)
            .map(|i| {
                let (a, b) = (path[i], path[if i + 1 < n { i + 1 } else { j }]);
                a.x * b.y - b.x * a.y
            })
            .sum()
    };
    let j = (1..n.saturating_sub(4)).rev().find(|&j| {
        (path[j] - x).norm() < 0.75 * step
            && path[j + 1..n - 1]
                .iter()
                .any(|p| (p - path[j]).norm() > 2.0 * step)
            && side.sign() * area2(j) > 4.0 * step * step
    })?;
    let best =
        (j..n - 1).min_by(|&a, &b| (goal - path[a]).norm().total_cmp(&(goal - path[b]).norm()))?;
    Some(best - j)
}

/// Winding number of the closed polygon `poly` around `q` (0: outside).
pub fn winding(poly: &[Point], q: Point) -> i32 {
    let n = poly.len();
    let mut w = 0;
    for i in 0..n {
        let (a, b) = (poly[i], poly[(i + 1) % n]);
        let cross = (b.x - a.x) * (q.y - a.y) - (q.x - a.x) * (b.y - a.y);
        if a.y <= q.y {
            if b.y > q.y && cross > 0.0 {
                w += 1;
            }
        } else if b.y <= q.y && cross < 0.0 {
            w -= 1;
        }
    }
    w
}

/// Distance between the segments a-b and c-d.
pub fn segments_distance(a: Point, b: Point, c: Point, d: Point) -> f64 {
    let cross = |o: Point, p: Point, q: Point| (p - o).x * (q - o).y - (p - o).y * (q - o).x;
    let (d1, d2) = (cross(a, b, c), cross(a, b, d));
    let (d3, d4) = (cross(c, d, a), cross(c, d, b));
    if d1 * d2 < 0.0 && d3 * d4 < 0.0 {
        return 0.0;
    }
    segment_distance(a, b, c)
        .min(segment_distance(a, b, d))
        .min(segment_distance(c, d, a))
        .min(segment_distance(c, d, b))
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

/// The next control point of the trace, keeping the boundary on `side` at
/// the trace distance `d_w`. Along a straight stretch (the nearest ray hit and
/// its two neighbours nearly collinear) the robot moves `step` along the
/// boundary's tangent, correcting its distance; round a corner (a neighbour
/// misses) it rotates about the nearest hit P by `step / d_w` (at most 0.6 rad)
/// at radius d_w. The step is halved until the straight move keeps `clearance`
/// from every detected point (or does not get closer to one already nearer).
/// A step fits when its move keeps `clearance`, and so does the first
/// `brake` + 0.1 of its way (`brake` the distance ahead that ξ_nc also keeps
/// clear): a step that ξ_nc would cut where it begins is no step. `None` when no boundary is in sight or no
/// step fits.
pub fn next_point(
    scan: &Scan,
    side: Side,
    d_w: f64,
    step: f64,
    (clearance, brake): (f64, f64),
    extra: &[Point],
) -> Option<Point> {
    let x = scan.at();
    let hits: Vec<(usize, Point)> = scan.hits().collect();
    // The nearest boundary point, from the rays or from the world map (a thin
    // wall's end seen edge-on slips between the rays). A map point only a
    // little nearer than the rays' nearest hit is the same boundary: the hit,
    // with its neighbours, gives the boundary's tangent.
    let from_map = extra
        .iter()
        .map(|q| (usize::MAX, *q))
        .min_by(|a, b| (a.1 - x).norm().total_cmp(&(b.1 - x).norm()));
    let nearest = |h: &[(usize, Point)]| {
        h.iter()
            .copied()
            .min_by(|a, b| (a.1 - x).norm().total_cmp(&(b.1 - x).norm()))
    };
    // In a passage narrower than twice d_w both walls are near: the one on
    // `side` of the heading (the robot faces the way it traced) is the one
    // traced, unless it is much farther; otherwise the nearest boundary
    // flips from wall to wall and the trace goes back and forth.
    let (sh, ch) = scan.pose.2.sin_cos();
    let beside: Vec<(usize, Point)> = hits
        .iter()
        .copied()
        .filter(|h| {
            let q = h.1 - x;
            side.sign() * (ch * q.y - sh * q.x) > 0.0
        })
        .collect();
    let from_scan = match (nearest(&hits), nearest(&beside)) {
        (Some(a), Some(b)) if (b.1 - x).norm() <= (a.1 - x).norm() + SIDE_NEARER => Some(b),
        (a, _) => a,
    };
    let (k, p) = match (from_scan, from_map) {
        (Some(a), Some(b)) if (b.1 - x).norm() < (a.1 - x).norm() - MAP_NEARER => b,
        (Some(a), _) => a,
        (None, Some(b)) => b,
        (None, None) => return None,
    };
    let n = x - p;
    let dist = n.norm();
    if dist <= 1e-9 {
        return None;
    }
    let count = scan.d.len();
    let hit_of = |j: usize| hits.iter().find(|h| h.0 == j).map(|h| h.1);
    let (prev, next) = if k == usize::MAX {
        (None, None)
    } else {
        (hit_of((k + count - 1) % count), hit_of((k + 1) % count))
    };
    let tangent = match (prev, next) {
        (Some(a), Some(b)) => {
            let (u, v) = (p - a, b - p);
            let straight = u.norm() > 1e-9
                && v.norm() > 1e-9
                && u.dot(&v) / (u.norm() * v.norm()) > 20f64.to_radians().cos();
            straight.then(|| (b - a).normalize())
        }
        _ => None,
    };
    let pts: Vec<Point> = hits
        .iter()
        .map(|h| h.1)
        .chain(extra.iter().copied())
        .collect();
    let edges = scan.edges(2.0 * clearance + 0.5);
    let ok = |t: Point| {
        let u = t - x;
        if u.norm() <= 1e-12 {
            return false;
        }
        path_clear(x, t + brake * u / u.norm(), &pts, &edges, clearance)
    };
    // Normal toward the robot and tangent oriented to keep the wall on `side`.
    let frame = tangent.map(|tg| {
        let mut nrm = Point::new(-tg.y, tg.x);
        if nrm.dot(&n) < 0.0 {
            nrm = -nrm;
        }
        (Point::new(nrm.y, -nrm.x) * -side.sign(), nrm)
    });
    let base = |len: f64| match frame {
        Some((dir, nrm)) => {
            let h = n.dot(&nrm);
            let corr = (d_w - h).clamp(-0.5 * len, 0.5 * len);
            x + len * dir + corr * nrm
        }
        None => {
            let a0 = n.y.atan2(n.x);
            let delta = (len / d_w).min(0.6);
            let a = a0 + side.sign() * delta;
            p + d_w * Point::new(a.cos(), a.sin())
        }
    };
    let mut len = step;
    for attempt in 0..6 {
        let t = base(len);
        if attempt == 2 {
            // Only short steps fit the way along the boundary: another
            // boundary lies ahead (a concave corner, nearer than the traced
            // one at the tight offset; a dead end). Turn away from the
            // traced wall, by 15° at a time, up to turning back, a whole
            // step (shorter ones would only creep).
            // From the tangent (the way along the wall), else the step's way.
            let u = frame.map_or(t - x, |(dir, _)| dir);
            if u.norm() > 1e-9 {
                let a0 = u.y.atan2(u.x);
                for k in 1..=12 {
                    let a = a0 - side.sign() * (15.0 * k as f64).to_radians();
                    let r = x + step * Point::new(a.cos(), a.sin());
                    if ok(r) {
                        return Some(r);
                    }
                }
            }
        }
        if ok(t) {
            return Some(t);
        }
        len *= 0.5;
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

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::TAU;

    fn scan_of(walls: &[(Point, Point)], pose: (f64, f64, f64), n: usize) -> Scan {
        use super::super::super::geometry::{Obstacles, Shape};
        let w = Obstacles::new(
            walls
                .iter()
                .map(|&(a, b)| Shape::Segment { a, b })
                .collect(),
        );
        let o = Point::new(pose.0, pose.1);
        let angle: Vec<f64> = (0..n).map(|k| pose.2 + TAU * k as f64 / n as f64).collect();
        let d = angle
            .iter()
            .map(|a| {
                w.ray_cast(o, Point::new(a.cos(), a.sin()), 8.0)
                    .unwrap_or(8.0)
            })
            .collect();
        Scan {
            pose,
            d,
            angle,
            max_range: 8.0,
        }
    }

    #[test]
    fn along_a_straight_wall_the_trace_keeps_its_distance() {
        // Wall y = 0 below the robot at 1.5; boundary on the right: go +x.
        let wall = [(Point::new(-50.0, 0.0), Point::new(50.0, 0.0))];
        let s = scan_of(&wall, (0.0, 1.5, 0.0), 16);
        let t = next_point(&s, Side::Right, 2.0, 1.5, (0.75, 0.0), &[]).unwrap();
        assert!(t.x > 1.0, "advances along the wall: {t:?}");
        assert!((t.y - 2.0).abs() < 0.3, "toward the trace distance: {t:?}");
        let t = next_point(&s, Side::Left, 2.0, 1.5, (0.75, 0.0), &[]).unwrap();
        assert!(t.x < -1.0, "the other way: {t:?}");
    }

    #[test]
    fn in_a_concave_corner_at_the_tight_offset_the_trace_turns_along_the_wall_ahead() {
        // The corner of a fence: top wall y = 30, left wall x = 0. The robot
        // traces the top wall westward (on its right) at the tight offset 1,
        // 1.25 from the left wall: within the 0.75 + 0.5 that ξ_nc keeps
        // clear ahead, so any step westward would be cut where it begins.
        let walls = [
            (Point::new(0.0, 30.0), Point::new(40.0, 30.0)),
            (Point::new(0.0, 0.0), Point::new(0.0, 30.0)),
        ];
        let s = scan_of(&walls, (1.25, 29.0, std::f64::consts::PI), 16);
        let t = next_point(&s, Side::Right, 1.0, 1.0, (0.75, 0.5), &[]).expect("a step");
        let x = Point::new(1.25, 29.0);
        assert!(t.y < 28.8, "turns down along the left wall: {t:?}");
        assert!((t - x).norm() > 0.2, "a step, not a creep: {t:?}");
        // The step with the brake ahead keeps the clearance from both walls.
        let ahead = t + 0.5 * (t - x) / (t - x).norm();
        assert!(ahead.x >= 0.75 && ahead.y <= 29.25, "{ahead:?}");
    }

    #[test]
    fn at_a_dead_end_the_trace_turns_back_along_its_other_side() {
        // A corridor 2.2 wide (walls y = ±1.1) closed at x = 1.5; the robot
        // at its end traces the lower wall eastward (on its right).
        let walls = [
            (Point::new(-20.0, -1.1), Point::new(1.5, -1.1)),
            (Point::new(-20.0, 1.1), Point::new(1.5, 1.1)),
            (Point::new(1.5, -1.1), Point::new(1.5, 1.1)),
        ];
        let s = scan_of(&walls, (0.0, 0.0, 0.0), 16);
        let t = next_point(&s, Side::Right, 1.0, 1.0, (0.75, 0.5), &[]).expect("a step");
        assert!(t.x < -0.2, "back out of the dead end: {t:?}");
    }

    #[test]
    fn the_side_whose_boundary_ends_sooner_is_traced_first() {
        // A wall across the way to the goal, ending 2 above and 9 below.
        let wall = [(Point::new(3.0, -9.0), Point::new(3.0, 2.0))];
        let s = scan_of(&wall, (0.0, 0.0, 0.0), 16);
        // Going up (counter-clockwise of the goal bearing) keeps the wall on the right.
        assert_eq!(first_side(&s, Point::new(10.0, 0.0), 2.0), Side::Right);
        let wall = [(Point::new(3.0, -2.0), Point::new(3.0, 9.0))];
        let s = scan_of(&wall, (0.0, 0.0, 0.0), 16);
        assert_eq!(first_side(&s, Point::new(10.0, 0.0), 2.0), Side::Left);
    }

    #[test]
    fn a_trace_round_a_small_obstacle_beside_the_way_has_circled() {
        let goal = Point::new(20.0, 10.0);
        // Two steps along a wall from X_init, then once round a point at
        // (4, 0) at radius 2 from (2, 0), counter-clockwise (boundary on the
        // left), in twelve steps of about 1.
        let mut path = vec![
            Point::new(0.0, 0.0),
            Point::new(1.0, 0.0),
            Point::new(2.0, 0.0),
        ];
        for k in 1..=12 {
            let a = std::f64::consts::PI + TAU * k as f64 / 12.0;
            path.push(Point::new(4.0 + 2.0 * a.cos(), 2.0 * a.sin()));
        }
        // Back at (2, 0): the loop's point nearest the goal is the one at
        // 30° about (4, 0), 7 steps on from (2, 0).
        let n = circled(&path, goal, Side::Left, 1.0).expect("circled");
        assert_eq!(n, 7);
        // Going round the same loop the other way, with the boundary on the
        // left, is not a circumnavigation.
        assert_eq!(circled(&path, goal, Side::Right, 1.0), None);
        // Half way round, not yet.
        assert_eq!(circled(&path[..9], goal, Side::Left, 1.0), None);
        // Into a dead end and out the same way: back near an earlier point,
        // having gone far, but enclosing nothing.
        let mut dead: Vec<Point> = (-3..=7).map(|k| Point::new(k as f64, 0.0)).collect();
        dead.extend((-1..=6).rev().map(|k| Point::new(k as f64, 0.2)));
        assert_eq!(circled(&dead, goal, Side::Left, 1.0), None);
        assert_eq!(circled(&dead, goal, Side::Right, 1.0), None);
    }

    #[test]
    fn winding_numbers_of_a_loop() {
        // A counter-clockwise square, then the same square clockwise.
        let sq = [
            Point::new(0.0, 0.0),
            Point::new(4.0, 0.0),
            Point::new(4.0, 4.0),
            Point::new(0.0, 4.0),
        ];
        assert_eq!(winding(&sq, Point::new(2.0, 2.0)), 1);
        assert_eq!(winding(&sq, Point::new(5.0, 2.0)), 0);
        let cw: Vec<Point> = sq.iter().rev().copied().collect();
        assert_eq!(winding(&cw, Point::new(2.0, 2.0)), -1);
        assert_eq!(winding(&cw, Point::new(-1.0, -1.0)), 0);
    }

    #[test]
    fn a_move_through_a_sampled_wall_is_not_clear() {
        let e = [(Point::new(1.0, -1.0), Point::new(1.0, 1.0))];
        assert!(!path_clear(
            Point::new(0.0, 0.0),
            Point::new(2.0, 0.0),
            &[],
            &e,
            0.5
        ));
        assert!(path_clear(
            Point::new(0.0, 0.0),
            Point::new(0.0, 2.0),
            &[],
            &e,
            0.5
        ));
        assert!(
            (segments_distance(Point::new(0.0, 0.0), Point::new(0.0, 2.0), e[0].0, e[0].1) - 1.0)
                .abs()
                < 1e-12
        );
    }
}
