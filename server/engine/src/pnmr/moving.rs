//! Boundaries that move: beside other machines (§6.3) the ring also reads
//! the other robots' disks, which the world map and the known map would
//! otherwise keep as boundary points where the robots once were (a gap
//! another robot passed through would stay closed). When a ray reads
//! farther than a remembered point lying on it, the point is gone and is
//! erased — unless another remembered point lies on the ray next to it: a
//! boundary along the ray, a thin wall met edge-on (the paper's footnote 7),
//! which a ray may pass beside without touching, is kept. Only for a
//! machine that shares its world ([`crate::ksm::Driven::shares_world`]); a
//! robot alone keeps every point, as before.

use super::map::Squares;
use super::Planner;
use crate::geometry::Point;

/// A ray erases points within this of its line, m.
pub const ERASE_TOL: f64 = 0.03;
/// The same for the world map, whose points are one per 0.25 m square.
pub const ERASE_TOL_WORLD: f64 = 0.05;
/// A point with another on the ray within this of it is kept, m.
pub const ALONG_KEPT: f64 = 0.3;
/// The ray erases up to this short of what it read, m.
pub const ERASE_SHORT: f64 = 0.2;

/// The keys of the points of `points` (squares of side `key`) the ray from
/// `o` along the unit `dir` shows gone up to `len`, within `tol` of it.
pub fn gone_along(
    points: &Squares,
    key: f64,
    o: Point,
    dir: Point,
    len: f64,
    tol: f64,
) -> Vec<(i64, i64)> {
    if len <= 0.0 {
        return Vec::new();
    }
    let steps = (len / key).ceil() as i64;
    let mut on_ray: Vec<((i64, i64), f64)> = Vec::new();
    for s in 0..=steps {
        let c = o + dir * (s as f64 * key).min(len);
        let (i, j) = ((c.x / key).floor() as i64, (c.y / key).floor() as i64);
        for k in [-1, 0, 1]
            .into_iter()
            .flat_map(|a| [-1, 0, 1].map(|b| (i + a, j + b)))
        {
            let Some(p) = points.get(&k) else {
                continue;
            };
            let q = p - o;
            let t = q.dot(&dir);
            let lateral = (q.x * dir.y - q.y * dir.x).abs();
            if (0.0..=len).contains(&t) && lateral <= tol && !on_ray.iter().any(|(o, _)| *o == k) {
                on_ray.push((k, t));
            }
        }
    }
    on_ray
        .iter()
        .filter(|(_, t)| {
            on_ray
                .iter()
                .filter(|(_, u)| (u - t).abs() <= ALONG_KEPT)
                .count()
                == 1
        })
        .map(|(k, _)| *k)
        .collect()
}

impl Planner<'_> {
    /// Erases the remembered points the reading `d` at `pose` shows gone
    /// (a machine sharing its world only).
    pub(super) fn erase_seen(&mut self, pose: (f64, f64, f64), d: &[f64]) {
        if !self.prm.moving {
            return;
        }
        let reach = self.ring.max_range;
        let o = Point::new(pose.0, pose.1);
        for (k, &dk) in d.iter().enumerate().take(self.ring.count) {
            let a = pose.2 + self.ring.angle(k);
            let dir = Point::new(a.cos(), a.sin());
            let len = dk.min(reach) - ERASE_SHORT;
            // The known map holds every point the ring read: no point of it
            // near the ray, none of the world map's either (most rays).
            let tol = ERASE_TOL_WORLD.max(ERASE_TOL);
            if self
                .known
                .as_ref()
                .is_some_and(|m| !m.near_ray(o, dir, len, tol))
            {
                continue;
            }
            for key in gone_along(&self.map, 0.25, o, dir, len, ERASE_TOL_WORLD) {
                self.map.remove(&key);
            }
            if let Some(known) = self.known.as_mut() {
                known.erase_along(o, dir, len, ERASE_TOL);
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::pnmr::map::{KnownMap, POINT_KEY};

    fn squares(points: &[Point], key: f64) -> Squares {
        let mut s = Squares::default();
        for p in points {
            s.insert(((p.x / key).floor() as i64, (p.y / key).floor() as i64), *p);
        }
        s
    }

    /// A point on the ray before what it read is gone; one beside it, or
    /// beyond the reading, stays.
    #[test]
    fn a_ray_that_read_farther_erases_the_point_on_it() {
        let (o, dir) = (Point::new(0.0, 0.0), Point::new(1.0, 0.0));
        let on = Point::new(2.0, 0.01);
        let beside = Point::new(3.0, 0.1);
        let beyond = Point::new(5.0, 0.0);
        let s = squares(&[on, beside, beyond], POINT_KEY);
        let gone = gone_along(&s, POINT_KEY, o, dir, 4.0, ERASE_TOL);
        assert_eq!(gone, vec![(20, 0)]);
    }

    /// A thin wall along the ray (met edge-on, footnote 7), which the ray
    /// may pass beside, is kept: its points are many on the ray.
    #[test]
    fn a_wall_along_the_ray_is_kept() {
        let wall: Vec<Point> = (0..11)
            .map(|k| Point::new(1.0 + 0.1 * k as f64 + 0.05, 0.01))
            .collect();
        let s = squares(&wall, POINT_KEY);
        let gone = gone_along(
            &s,
            POINT_KEY,
            Point::new(0.0, 0.0),
            Point::new(1.0, 0.0),
            4.0,
            ERASE_TOL,
        );
        assert!(gone.is_empty(), "{gone:?}");
    }

    /// A wall across the way sends the known map's path round its end; rays
    /// through a stretch of it (a robot that stood there and left) open a
    /// gap, and the next search's path, through it, is that of a map that
    /// never held the erased points.
    #[test]
    fn erased_points_reopen_the_way_as_if_never_seen() {
        let (start, goal) = (Point::new(0.0, 0.0), Point::new(10.0, 0.0));
        let wall: Vec<Point> = (-200..=200)
            .map(|k| Point::new(5.0, 0.1 * k as f64 + 0.05))
            .collect();
        let mut map = KnownMap::new(start, goal, 1.0, 0.75);
        for p in &wall {
            map.add(*p);
        }
        // Round the wall's end, 20 m off the line.
        let round = map.path(start).expect("a way round the wall");
        assert!(round.iter().any(|p| p.y.abs() > 19.0));
        let mut erased = 0;
        for p in wall.iter().filter(|p| p.y.abs() < 2.5) {
            erased += map.erase_along(Point::new(0.0, p.y), Point::new(1.0, 0.0), 8.0, ERASE_TOL);
        }
        assert_eq!(erased, 50);
        let mut fresh = KnownMap::new(start, goal, 1.0, 0.75);
        for p in wall.iter().filter(|p| p.y.abs() >= 2.5) {
            fresh.add(*p);
        }
        // The cached way round is kept until a new point blocks it.
        let block = round[round.len() / 2];
        assert!(map.add(block) && fresh.add(block));
        let (a, b) = (map.path(start), fresh.path(start));
        let len = |p: &[Point]| p.windows(2).map(|w| (w[1] - w[0]).norm()).sum::<f64>();
        let (a, b) = (a.expect("a way through the gap"), b.expect("a way"));
        assert!(
            (len(&a) - len(&b)).abs() < 1e-9,
            "{} vs {}",
            len(&a),
            len(&b)
        );
        assert!(a.iter().all(|p| (p.x - 5.0).abs() > 0.5 || p.y.abs() < 2.5));
    }
}
