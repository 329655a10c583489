//! The known map of the map-guided step (`"guide": "map"`): every boundary
//! point the ring has read (between partial plans and, through the kinetic
//! state machine's sensor log, along the way), on a grid whose cells are
//! blocked within the robot's clearance of a point; unknown space is taken as
//! free. The shortest path through it to the goal (8-connected A*, octile
//! costs, no corner cutting) is cached and searched again only when a newly
//! blocked cell lies on it or the robot left it, so the cost of a step does
//! not grow with the path (the incremental repair of D* Lite, kept simple:
//! new points block their cells in place, nothing else is recomputed).
//!
//! The map only chooses where to go. What the robot may do is still decided
//! by the rays: the step that follows the path is a partial plan guarded by
//! ξ_nc and certified by its sweep (Prop. 6.4.2), and its length is cut to
//! what the known points leave clear ([`super::trace::path_clear`]).

use crate::geometry::Point;
use std::cmp::Reverse;
use std::collections::{BinaryHeap, HashMap};
use std::hash::{BuildHasherDefault, Hasher};

/// A fast hasher for the integer keys of the point squares (the standard
/// SipHash guards against crafted keys, which these are not; it was a tenth
/// of a map-guided mission's time).
#[derive(Default, Clone, Copy, Debug)]
pub struct KeyHasher(u64);

impl Hasher for KeyHasher {
    fn write(&mut self, bytes: &[u8]) {
        for b in bytes {
            self.write_u64(u64::from(*b));
        }
    }
    fn write_u64(&mut self, v: u64) {
        self.0 = (self.0.rotate_left(5) ^ v).wrapping_mul(0x51_7c_c1_b7_27_22_0a_95);
    }
    fn write_i64(&mut self, v: i64) {
        self.write_u64(v as u64);
    }
    fn finish(&self) -> u64 {
        self.0
    }
}

/// The point squares, keyed by their integer coordinates.
pub type Squares = HashMap<(i64, i64), Point, BuildHasherDefault<KeyHasher>>;

/// Side of a grid cell, m.
pub const CELL: f64 = 0.2;
/// Cells are blocked within the clearance plus this of a point, m: between
/// two unblocked cell centres a path keeps the clearance (the chord of a
/// diagonal step of 0.2 m passes at most 0.04 m nearer than its ends), and
/// the boundary between two known points may bulge toward it.
pub const SLACK: f64 = 0.15;
/// The tight blocking radius exceeds the clearance by this, m, for a search
/// where the usual radius leaves no path.
pub const TIGHT_SLACK: f64 = 0.02;
/// The grid extends this far beyond everything known (start, goal, robot,
/// points), m: room to plan round what was seen.
pub const MARGIN: f64 = 12.0;
/// Most cells of the grid (a 400 x 400 m region); points beyond it do not
/// block, and the robot plans inside it.
pub const MAX_CELLS: usize = 4_000_000;
/// Boundary points are kept one per square of this side, m.
pub const POINT_KEY: f64 = 0.1;

/// The known map and its cached path.
#[derive(Clone, Debug)]
pub struct KnownMap {
    /// Blocking radius of a point (clearance + [`SLACK`]).
    inflate: f64,
    goal: Point,
    goal_r: f64,
    /// World coordinates of the grid's lower-left corner, and its size.
    x0: f64,
    y0: f64,
    nx: usize,
    ny: usize,
    /// Distance from each cell's centre to the nearest known point (capped:
    /// infinite beyond the blocking radius).
    near: Vec<f32>,
    /// The blocking radius the cached path was found with (the usual one,
    /// or the tight one when the usual left no path).
    radius: f64,
    /// Boundary points, one per [`POINT_KEY`] square.
    points: Squares,
    /// The cached path (cell indices from near the robot to a goal cell) and
    /// whether each cell lies on it.
    path: Vec<usize>,
    on_path: Vec<bool>,
    /// A newly blocked cell lies on the cached path.
    dirty: bool,
    /// The search's scratch, reused: g, parent, and the search that last
    /// set each cell's g (`opened`) or closed it (`closed`).
    g: Vec<f64>,
    parent: Vec<u32>,
    opened: Vec<u32>,
    closed: Vec<u32>,
    stamp: u32,
    /// Searches run and cells expanded (the report).
    pub searches: usize,
    pub expansions: usize,
}

impl KnownMap {
    /// An empty map round `start` and `goal`, blocking cells within
    /// `clearance` + [`SLACK`] of a point.
    pub fn new(start: Point, goal: Point, goal_r: f64, clearance: f64) -> KnownMap {
        let mut m = KnownMap {
            inflate: clearance + SLACK,
            goal,
            goal_r,
            x0: 0.0,
            y0: 0.0,
            nx: 0,
            ny: 0,
            near: Vec::new(),
            radius: clearance + SLACK,
            points: Squares::default(),
            path: Vec::new(),
            on_path: Vec::new(),
            dirty: true,
            g: Vec::new(),
            parent: Vec::new(),
            opened: Vec::new(),
            closed: Vec::new(),
            stamp: 0,
            searches: 0,
            expansions: 0,
        };
        let lo = Point::new(start.x.min(goal.x), start.y.min(goal.y));
        let hi = Point::new(start.x.max(goal.x), start.y.max(goal.y));
        m.resize(lo, hi);
        m
    }

    /// The blocking radius of a point.
    pub fn inflate(&self) -> f64 {
        self.inflate
    }

    /// What the map holds and what its searches cost, for the report.
    pub fn report(&self) -> mdle_wire::planner::KnownMapReport {
        mdle_wire::planner::KnownMapReport {
            points: self.points.len(),
            cells: self.nx * self.ny,
            searches: self.searches,
            expansions: self.expansions,
        }
    }

    /// Number of boundary points known.
    pub fn len(&self) -> usize {
        self.points.len()
    }

    /// Whether no boundary point is known.
    pub fn is_empty(&self) -> bool {
        self.points.is_empty()
    }

    fn centre(&self, k: usize) -> Point {
        Point::new(
            self.x0 + ((k % self.nx) as f64 + 0.5) * CELL,
            self.y0 + ((k / self.nx) as f64 + 0.5) * CELL,
        )
    }

    fn cell_of(&self, p: Point) -> Option<usize> {
        let i = ((p.x - self.x0) / CELL).floor();
        let j = ((p.y - self.y0) / CELL).floor();
        (i >= 0.0 && j >= 0.0 && (i as usize) < self.nx && (j as usize) < self.ny)
            .then(|| j as usize * self.nx + i as usize)
    }

    /// Makes the grid cover [lo, hi] widened by [`MARGIN`] (and what it
    /// covered), within [`MAX_CELLS`]; the blocked cells are rebuilt from the
    /// points and the cached path dropped.
    fn resize(&mut self, lo: Point, hi: Point) {
        let (mut lo, mut hi) = (
            Point::new(lo.x - MARGIN, lo.y - MARGIN),
            Point::new(hi.x + MARGIN, hi.y + MARGIN),
        );
        if self.nx > 0 {
            lo = Point::new(lo.x.min(self.x0), lo.y.min(self.y0));
            hi = Point::new(
                hi.x.max(self.x0 + self.nx as f64 * CELL),
                hi.y.max(self.y0 + self.ny as f64 * CELL),
            );
        }
        let mut nx = ((hi.x - lo.x) / CELL).ceil().max(1.0) as usize;
        let mut ny = ((hi.y - lo.y) / CELL).ceil().max(1.0) as usize;
        // Too large: keep the side round the middle (what lies beyond is
        // farther than any path worth planning).
        while nx * ny > MAX_CELLS {
            if nx >= ny {
                let cut = nx - MAX_CELLS / ny.max(1);
                lo.x += 0.5 * cut as f64 * CELL;
                nx -= cut.max(1);
            } else {
                let cut = ny - MAX_CELLS / nx.max(1);
                lo.y += 0.5 * cut as f64 * CELL;
                ny -= cut.max(1);
            }
        }
        self.x0 = lo.x;
        self.y0 = lo.y;
        self.nx = nx;
        self.ny = ny;
        self.near = vec![f32::INFINITY; nx * ny];
        self.on_path = vec![false; nx * ny];
        self.g = vec![f64::INFINITY; nx * ny];
        self.parent = vec![u32::MAX; nx * ny];
        self.opened = vec![0; nx * ny];
        self.closed = vec![0; nx * ny];
        self.stamp = 0;
        self.path.clear();
        self.dirty = true;
        let pts: Vec<Point> = self.points.values().copied().collect();
        for p in pts {
            self.block_round(p);
        }
    }

    /// Grows the grid when `p` lies within half the margin of its edge.
    fn cover(&mut self, p: Point) {
        let m = 0.5 * MARGIN;
        let inside = p.x - m >= self.x0
            && p.y - m >= self.y0
            && p.x + m <= self.x0 + self.nx as f64 * CELL
            && p.y + m <= self.y0 + self.ny as f64 * CELL;
        if !inside && self.nx * self.ny < MAX_CELLS {
            // Room for the next stretch too: each growth rebuilds the grid.
            let room = Point::new(MARGIN, MARGIN);
            self.resize(p - room, p + room);
        }
    }

    /// Blocks the cells within the inflation radius of `p`; marks the path
    /// dirty when one of them lies on it.
    fn block_round(&mut self, p: Point) {
        let r = self.inflate;
        let i0 = ((p.x - r - self.x0) / CELL).floor().max(0.0) as usize;
        let j0 = ((p.y - r - self.y0) / CELL).floor().max(0.0) as usize;
        let i1 = (((p.x + r - self.x0) / CELL).ceil().max(0.0) as usize).min(self.nx);
        let j1 = (((p.y + r - self.y0) / CELL).ceil().max(0.0) as usize).min(self.ny);
        for j in j0..j1 {
            for i in i0..i1 {
                let k = j * self.nx + i;
                let d = (self.centre(k) - p).norm();
                if d <= r && (d as f32) < self.near[k] {
                    self.near[k] = d as f32;
                    if self.on_path[k] && d <= self.radius {
                        self.dirty = true;
                    }
                }
            }
        }
    }

    /// Adds a boundary point; false when one is already known in its square.
    pub fn add(&mut self, p: Point) -> bool {
        if !(p.x.is_finite() && p.y.is_finite()) {
            return false;
        }
        let key = (
            (p.x / POINT_KEY).floor() as i64,
            (p.y / POINT_KEY).floor() as i64,
        );
        if self.points.contains_key(&key) {
            return false;
        }
        self.points.insert(key, p);
        self.cover(p);
        self.block_round(p);
        true
    }

    /// Erases the points the ray from `o` along the unit `dir` shows gone
    /// up to `len` (within `tol` of it, see [`super::moving`]), and
    /// recomputes the cells they blocked.
    pub fn erase_along(&mut self, o: Point, dir: Point, len: f64, tol: f64) -> usize {
        if !self.near_ray(o, dir, len, tol) {
            return 0;
        }
        let gone = super::moving::gone_along(&self.points, POINT_KEY, o, dir, len, tol);
        for key in &gone {
            if let Some(p) = self.points.remove(key) {
                self.unblock_round(p);
            }
        }
        // Erasing only frees cells: the cached path stays valid and is kept
        // until a new point blocks it (a map without a path is searched
        // again anyway); searching again at every erasure did worse on the
        // tuning fields of the crossing benchmark.
        gone.len()
    }

    /// Whether a known point may lie within `tol` of the ray from `o` along
    /// the unit `dir` up to `len`: it would leave a cell under the ray
    /// within a cell of it (most rays pass none, a quick test on the grid).
    pub fn near_ray(&self, o: Point, dir: Point, len: f64, tol: f64) -> bool {
        if len <= 0.0 {
            return false;
        }
        let n = (len / (0.5 * CELL)).ceil() as usize;
        (0..=n).any(|s| {
            let c = o + dir * (s as f64 * 0.5 * CELL).min(len);
            self.cell_of(c)
                .is_none_or(|k| f64::from(self.near[k]) <= 1.5 * CELL + tol)
        })
    }

    /// Recomputes the cells an erased point `p` was the nearest point of
    /// (within the inflation radius) from the points left near them.
    fn unblock_round(&mut self, p: Point) {
        let r = self.inflate;
        let i0 = ((p.x - r - self.x0) / CELL).floor().max(0.0) as usize;
        let j0 = ((p.y - r - self.y0) / CELL).floor().max(0.0) as usize;
        let i1 = (((p.x + r - self.x0) / CELL).ceil().max(0.0) as usize).min(self.nx);
        let j1 = (((p.y + r - self.y0) / CELL).ceil().max(0.0) as usize).min(self.ny);
        for j in j0..j1 {
            for i in i0..i1 {
                let k = j * self.nx + i;
                let c = self.centre(k);
                let own = ((c - p).norm() as f32 - self.near[k]).abs() <= 1e-5;
                if !own {
                    continue;
                }
                self.near[k] = self
                    .points_near(c, c, r)
                    .iter()
                    .map(|q| (c - q).norm())
                    .filter(|d| *d <= r)
                    .fold(f32::INFINITY, |m, d| m.min(d as f32));
            }
        }
    }

    /// The known points within `reach` of the segment a-b.
    pub fn points_near(&self, a: Point, b: Point, reach: f64) -> Vec<Point> {
        let k = |v: f64| (v / POINT_KEY).floor() as i64;
        let (xl, xh) = (a.x.min(b.x) - reach, a.x.max(b.x) + reach);
        let (yl, yh) = (a.y.min(b.y) - reach, a.y.max(b.y) + reach);
        let mut out = Vec::new();
        for i in k(xl)..=k(xh) {
            for j in k(yl)..=k(yh) {
                if let Some(p) = self.points.get(&(i, j)) {
                    if super::trace::segment_distance(a, b, *p) <= reach {
                        out.push(*p);
                    }
                }
            }
        }
        out
    }

    /// Whether the grid holds no blocked cell along a-b (sampled every half
    /// cell), a quick test before the exact one. Blocked cells within the
    /// blocking radius of `a` do not count: a robot stopped near a wall may
    /// leave it (the exact test keeps it from getting nearer).
    pub fn line_free(&self, a: Point, b: Point) -> bool {
        let d = (b - a).norm();
        let n = (d / (0.5 * CELL)).ceil().max(1.0) as usize;
        (0..=n).all(|s| {
            let f = s as f64 / n as f64;
            let p = a + (b - a) * f;
            f * d <= self.inflate
                || self
                    .cell_of(p)
                    .is_none_or(|k| !self.blocked(k, self.radius))
        })
    }

    /// Whether cell `k` lies within `radius` of a known point.
    fn blocked(&self, k: usize, radius: f64) -> bool {
        f64::from(self.near[k]) <= radius
    }

    /// Whether cell `k` lies in the goal disk.
    fn is_goal(&self, k: usize) -> bool {
        (self.centre(k) - self.goal).norm() <= self.goal_r
    }

    /// The shortest known path from `from` to the goal: its points (from
    /// itself, then cell centres, the last in the goal disk), or `None` when
    /// the known map separates them. The cached path is kept while no new
    /// point blocks it and `from` is within two cells of it.
    pub fn path(&mut self, from: Point) -> Option<Vec<Point>> {
        self.cover(from);
        let start = self.cell_of(from)?;
        if !self.dirty && !self.path.is_empty() {
            let near = self
                .path
                .iter()
                .enumerate()
                .map(|(i, &k)| (i, (self.centre(k) - from).norm()))
                .min_by(|a, b| a.1.total_cmp(&b.1));
            if let Some((i, _)) = near.filter(|n| n.1 <= 2.0 * CELL) {
                let cells = self.path[i..].to_vec();
                return Some(self.points_of(from, &cells));
            }
        }
        // The usual blocking radius; where it leaves no path, the tight one
        // (the clearance alone), which passes gaps down to twice the
        // clearance, as the tight trace offset does.
        let usual = self.inflate;
        let tight = self.inflate - SLACK + TIGHT_SLACK;
        let (cells, radius) = match self.search(start, from, usual) {
            Some(c) => (c, usual),
            None => (self.search(start, from, tight)?, tight),
        };
        self.radius = radius;
        for &k in &self.path {
            self.on_path[k] = false;
        }
        for &k in &cells {
            self.on_path[k] = true;
        }
        self.path = cells.clone();
        self.dirty = false;
        Some(self.points_of(from, &cells))
    }

    fn points_of(&self, from: Point, cells: &[usize]) -> Vec<Point> {
        std::iter::once(from)
            .chain(cells.iter().skip(1).map(|&k| self.centre(k)))
            .collect()
    }

    /// A* from `start` (the robot's cell) to any goal cell. Blocked cells are
    /// impassable except within one clearance of the robot when its own cell
    /// is blocked (it stopped near a wall and must leave it; the exact test
    /// of the step keeps it from getting nearer).
    fn search(&mut self, start: usize, from: Point, radius: f64) -> Option<Vec<usize>> {
        self.searches += 1;
        let n = self.nx * self.ny;
        self.stamp = self.stamp.wrapping_add(1);
        if self.stamp == 0 {
            self.opened.iter_mut().for_each(|v| *v = 0);
            self.closed.iter_mut().for_each(|v| *v = 0);
            self.stamp = 1;
        }
        let stamp = self.stamp;
        let escape = self.blocked(start, radius);
        let passable = |m: &KnownMap, k: usize| {
            !m.blocked(k, radius) || (escape && (m.centre(k) - from).norm() <= m.inflate)
        };
        let (gi, gj) = (
            (self.goal.x - self.x0) / CELL - 0.5,
            (self.goal.y - self.y0) / CELL - 0.5,
        );
        let slack = 1.09 * self.goal_r / CELL;
        let h = |k: usize, nx: usize| {
            let dx = ((k % nx) as f64 - gi).abs();
            let dy = ((k / nx) as f64 - gj).abs();
            let oct = dx.max(dy) + (std::f64::consts::SQRT_2 - 1.0) * dx.min(dy);
            (oct - slack).max(0.0) * CELL
        };
        // Least f first; among equal f the deepest (largest g), which in open
        // space follows one line instead of opening the octile plateau.
        let key = |f: f64, g: f64| Reverse(((f * 1e6) as u64, Reverse((g * 1e6) as u64)));
        let mut heap = BinaryHeap::new();
        self.g[start] = 0.0;
        self.parent[start] = u32::MAX;
        self.opened[start] = stamp;
        heap.push((key(h(start, self.nx), 0.0), start));
        let (nx, ny) = (self.nx as i64, self.ny as i64);
        const D: f64 = std::f64::consts::SQRT_2 * CELL;
        let moves: [(i64, i64, f64); 8] = [
            (1, 0, CELL),
            (-1, 0, CELL),
            (0, 1, CELL),
            (0, -1, CELL),
            (1, 1, D),
            (1, -1, D),
            (-1, 1, D),
            (-1, -1, D),
        ];
        let mut expanded = 0usize;
        while let Some((_, k)) = heap.pop() {
            if self.closed[k] == stamp {
                continue;
            }
            self.closed[k] = stamp;
            expanded += 1;
            if self.is_goal(k) {
                self.expansions += expanded;
                let mut cells = vec![k];
                let mut c = k;
                while self.parent[c] != u32::MAX && cells.len() <= n {
                    c = self.parent[c] as usize;
                    cells.push(c);
                }
                cells.reverse();
                return Some(cells);
            }
            let (i, j) = ((k % self.nx) as i64, (k / self.nx) as i64);
            for &(di, dj, cost) in &moves {
                let (a, b) = (i + di, j + dj);
                if a < 0 || b < 0 || a >= nx || b >= ny {
                    continue;
                }
                let q = (b * nx + a) as usize;
                if self.closed[q] == stamp || !passable(self, q) {
                    continue;
                }
                if di != 0 && dj != 0 {
                    let s1 = (j * nx + a) as usize;
                    let s2 = (b * nx + i) as usize;
                    if !passable(self, s1) || !passable(self, s2) {
                        continue;
                    }
                }
                let nd = self.g[k] + cost;
                if self.opened[q] != stamp || nd < self.g[q] {
                    self.opened[q] = stamp;
                    self.g[q] = nd;
                    self.parent[q] = k as u32;
                    heap.push((key(nd + h(q, self.nx), nd), q));
                }
            }
        }
        self.expansions += expanded;
        None
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn length(p: &[Point]) -> f64 {
        p.windows(2).map(|w| (w[1] - w[0]).norm()).sum()
    }

    #[test]
    fn in_an_empty_map_the_path_is_the_octile_line_to_the_goal() {
        let (s, g) = (Point::new(0.1, 0.1), Point::new(10.1, 4.1));
        let mut m = KnownMap::new(s, g, 0.5, 0.75);
        let p = m.path(s).expect("a path");
        // Octile distance of (10, 4) less the goal disk: 6 + 4√2 - ~0.5.
        let oct = 6.0 + 4.0 * std::f64::consts::SQRT_2;
        assert!((length(&p) - oct).abs() < 0.7, "{}", length(&p));
        assert!((*p.last().unwrap() - g).norm() <= 0.5);
        assert_eq!(m.searches, 1);
        // Asked again from a point on it: the cached path, no new search.
        let q = m.path(p[5]).expect("a path");
        assert_eq!(m.searches, 1);
        assert!((q[0] - p[5]).norm() < 1e-12);
    }

    #[test]
    fn a_wall_of_points_across_the_way_is_gone_round_and_keeps_the_clearance() {
        let (s, g) = (Point::new(0.0, 0.0), Point::new(10.0, 0.0));
        let mut m = KnownMap::new(s, g, 0.5, 0.75);
        m.path(s).expect("a path");
        // A wall x = 5, y in [-3, 3], sampled every 0.1 m.
        let wall: Vec<Point> = (0..=60)
            .map(|k| Point::new(5.0, -3.0 + 0.1 * k as f64))
            .collect();
        for p in &wall {
            m.add(*p);
        }
        let p = m.path(s).expect("a path round the wall");
        assert_eq!(m.searches, 2, "the new points blocked the cached path");
        // Round an end of the wall: at least the two legs to (5, ±3.8).
        let round = 2.0 * 5.0f64.hypot(3.8);
        assert!(length(&p) >= round - 0.6, "{} < {round}", length(&p));
        assert!(length(&p) <= round * 1.12, "{} > {round}", length(&p));
        for q in &p {
            let d = wall
                .iter()
                .map(|w| (*w - *q).norm())
                .fold(f64::MAX, f64::min);
            assert!(d >= 0.75, "a path point {q:?} is {d} from the wall");
        }
    }

    #[test]
    fn a_goal_enclosed_by_known_points_has_no_path() {
        let (s, g) = (Point::new(0.0, 0.0), Point::new(10.0, 0.0));
        let mut m = KnownMap::new(s, g, 0.5, 0.75);
        for k in 0..360 {
            let a = (k as f64).to_radians();
            m.add(g + 2.0 * Point::new(a.cos(), a.sin()));
        }
        assert!(m.path(s).is_none());
    }

    #[test]
    fn points_are_kept_once_per_square_and_found_near_a_segment() {
        let mut m = KnownMap::new(Point::new(0.0, 0.0), Point::new(5.0, 0.0), 0.5, 0.75);
        assert!(m.add(Point::new(2.01, 1.01)));
        assert!(!m.add(Point::new(2.02, 1.02)));
        assert!(m.add(Point::new(2.5, 3.0)));
        assert_eq!(m.len(), 2);
        let near = m.points_near(Point::new(0.0, 0.0), Point::new(5.0, 0.0), 1.5);
        assert_eq!(near, vec![Point::new(2.01, 1.01)]);
        assert!(!m.line_free(Point::new(0.0, 1.0), Point::new(5.0, 1.0)));
        assert!(m.line_free(Point::new(0.0, -1.0), Point::new(5.0, -1.0)));
    }

    #[test]
    fn a_robot_stopped_near_a_wall_plans_its_way_out() {
        let (s, g) = (Point::new(0.0, 0.0), Point::new(0.0, 10.0));
        let mut m = KnownMap::new(s, g, 0.5, 0.75);
        // A wall just below the robot: its own cell is blocked.
        for k in 0..=40 {
            m.add(Point::new(-2.0 + 0.1 * k as f64, -0.6));
        }
        let p = m.path(s).expect("a way out");
        assert!((*p.last().unwrap() - g).norm() <= 0.5);
        assert!(length(&p) < 10.5);
    }
}
