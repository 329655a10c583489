//! Worlds of obstacles and the geometric queries the sensors and the executor
//! need (docs/mission.md): ray casts, distances to the nearest boundary, disk
//! collisions and first contact along a motion segment.
//!
//! Obstacles are segments (walls), solid circles and solid simple polygons
//! (vertices in order, closed implicitly, possibly non-convex). Every query
//! is about obstacle *boundaries*; the interior of solids only matters to
//! [`Obstacles::inside_solid`] and [`Obstacles::disk_collides`].
//!
//! Speed: the shapes are broken into boundary primitives (segments and
//! circles) held in a uniform grid. Ray casts walk the grid cells along the
//! ray (Amanatides–Woo DDA) and stop as soon as a hit is closer than the exit
//! of the current cell. Each cell also keeps a lower bound on the distance
//! from any of its points to the nearest boundary and a short list of the
//! primitives that can be nearest to one of its points, so distance and
//! collision queries usually read one cell and a handful of primitives.

use nalgebra::Vector2;

/// A point or a vector of the plane.
pub type Point = Vector2<f64>;

/// Tolerance on the segment parameter (dimensionless) and on ray distances:
/// a ray through a polygon vertex must not slip between its two edges.
const EPS: f64 = 1e-12;

/// Most primitives a ring cast tests every ray against (else it walks the grid per ray).
const BATCH: usize = 32;

/// Most rays of a ring cast handled by angular culling.
const FAN_MAX: usize = 64;

/// Safety margin (radians) on the approximate angular spans, far above the
/// error of [`fast_atan2`].
const ANGLE_MARGIN: f64 = 1e-3;

/// Most cells a ring cast scans to gather its primitives.
const BATCH_CELLS: usize = 64;

/// Most candidates a cell keeps for nearest-boundary queries; a cell that
/// would need more falls back to the general search.
const MAX_CANDIDATES: usize = 48;

/// Cells whose nearest boundary is farther than this many cell sizes keep no
/// candidate list (only their lower bound), which bounds the build cost.
const MAX_CANDIDATE_REACH: f64 = 12.0;

/// One obstacle as described by the world.
#[derive(Clone, Debug, PartialEq)]
pub enum Shape {
    /// A wall from `a` to `b`; `a == b` is allowed (a point obstacle).
    Segment {
        /// One end.
        a: Point,
        /// The other end.
        b: Point,
    },
    /// A solid disk; its boundary is the circle. Radius 0 is a point.
    Circle {
        /// Centre.
        center: Point,
        /// Radius (≥ 0; a negative or non-finite radius makes the shape ignored).
        radius: f64,
    },
    /// A solid simple polygon, vertices in order, closed implicitly; may be
    /// non-convex. Repeated points are allowed (zero-length edges). Fewer
    /// than three points give edges but no interior.
    Polygon {
        /// Vertices in order.
        points: Vec<Point>,
    },
}

/// A boundary primitive: a polygon edge, a wall or a circle.
#[derive(Clone, Debug)]
enum Prim {
    Seg {
        a: Point,
        /// `b - a`.
        e: Point,
        /// `1 / |e|²`, 0 for a zero-length segment.
        inv_len2: f64,
    },
    Circle {
        c: Point,
        r: f64,
    },
}

/// Result of [`Prim::angular_span`].
enum Span {
    /// No ray within reach can hit.
    Empty,
    /// Any ray may hit.
    All,
    /// Rays at angles in [lo, hi] (hi − lo < π + margin) may hit.
    Arc(f64, f64),
}

/// atan2 to within about 2e-6 rad (checked by a test), without a libm call.
#[inline]
fn fast_atan2(y: f64, x: f64) -> f64 {
    use std::f64::consts::{FRAC_PI_2, PI};
    let (ax, ay) = (x.abs(), y.abs());
    let (mn, mx) = if ax < ay { (ax, ay) } else { (ay, ax) };
    if mx == 0.0 {
        return 0.0;
    }
    let a = mn / mx;
    let s = a * a;
    // Odd minimax-style polynomial for atan on [0, 1], max error ≈ 1.7e-6.
    let mut r = a
        * (0.999_977_219_646_521_6
            + s * (-0.332_622_832_352_355_6
                + s * (0.193_540_382_392_759_8
                    + s * (-0.116_426_470_387_833
                        + s * (0.052_647_322_171_940_79 + s * -0.011_719_120_383_577_064)))));
    if ay > ax {
        r = FRAC_PI_2 - r;
    }
    if x < 0.0 {
        r = PI - r;
    }
    if y < 0.0 {
        -r
    } else {
        r
    }
}

/// A solid (interior-bearing) shape.
#[derive(Clone, Debug)]
enum Solid {
    Circle {
        c: Point,
        r: f64,
    },
    /// Index into `Obstacles::shapes` (always a `Shape::Polygon` with ≥ 3 points).
    Polygon {
        shape: u32,
    },
}

/// Flag bit in a cell's solid list: the whole cell lies inside that solid.
const FULL: u32 = 1 << 31;

/// Per-cell data, all ranges into the flat lists of [`Grid`].
#[derive(Clone, Debug)]
struct Cell {
    /// Lower bound of the distance from any point of the cell to the nearest boundary.
    lower: f64,
    /// Primitives whose boundary passes through the cell.
    items: (u32, u32),
    /// Primitives that can be nearest to a point of the cell; `.1 == u32::MAX`
    /// means "no list, use the general search".
    cands: (u32, u32),
    /// Solids overlapping the cell (index, with [`FULL`] when the cell is inside it).
    solids: (u32, u32),
}

/// The uniform grid over the bounds of all primitives.
#[derive(Clone, Debug)]
struct Grid {
    lo: Point,
    hi: Point,
    cs: f64,
    inv: f64,
    nx: usize,
    ny: usize,
    cells: Vec<Cell>,
    items: Vec<u32>,
    cands: Vec<u32>,
    solids: Vec<u32>,
}

/// A world's obstacles with a spatial index. Clone + Debug + Send + Sync.
///
/// Built once with [`Obstacles::new`]; all queries take `&self` and never
/// allocate. Shapes with non-finite coordinates (or a negative radius) are
/// kept in [`Obstacles::shapes`] but ignored by every query.
#[derive(Clone, Debug)]
pub struct Obstacles {
    shapes: Vec<Shape>,
    prims: Vec<Prim>,
    /// For each primitive, the index of the shape it comes from.
    prim_shape: Vec<u32>,
    solid_list: Vec<Solid>,
    grid: Option<Grid>,
    bounds: Option<(Point, Point)>,
}

/// A ray hit: distance along the ray and the shape hit.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RayHit {
    /// Distance from the origin along the (unit) direction.
    pub distance: f64,
    /// Index into [`Obstacles::shapes`] of the obstacle hit.
    pub shape: usize,
}

fn cross(a: Point, b: Point) -> f64 {
    a.x * b.y - a.y * b.x
}

fn finite(p: Point) -> bool {
    p.x.is_finite() && p.y.is_finite()
}

impl Prim {
    fn segment(a: Point, b: Point) -> Prim {
        let e = b - a;
        let l2 = e.norm_squared();
        Prim::Seg {
            a,
            e,
            inv_len2: if l2 > 0.0 { 1.0 / l2 } else { 0.0 },
        }
    }

    fn bbox(&self) -> (Point, Point) {
        match *self {
            Prim::Seg { a, e, .. } => {
                let b = a + e;
                (a.inf(&b), a.sup(&b))
            }
            Prim::Circle { c, r } => (c - Point::new(r, r), c + Point::new(r, r)),
        }
    }

    /// Distance along the ray (`d` unit) to this primitive, if any and < `best`.
    #[inline]
    fn ray(&self, o: Point, d: Point, best: f64) -> Option<f64> {
        let t = match *self {
            Prim::Seg { a, e, .. } => ray_segment(o, d, a, e),
            Prim::Circle { c, r } => ray_circle(o, d, c, r),
        }?;
        (t < best).then_some(t)
    }

    /// The directions (angles in (−π, π] ± a little) in which a ray from
    /// `o` can hit this primitive within `reach`, up to [`fast_atan2`]'s error.
    #[inline]
    fn angular_span(&self, o: Point, reach: f64) -> Span {
        match *self {
            Prim::Seg { a, e, .. } => {
                let (va, vb) = (a - o, a + e - o);
                let alpha = fast_atan2(va.y, va.x);
                let mut delta = fast_atan2(vb.y, vb.x) - alpha;
                if delta > std::f64::consts::PI {
                    delta -= std::f64::consts::TAU;
                } else if delta < -std::f64::consts::PI {
                    delta += std::f64::consts::TAU;
                }
                if delta.abs() > std::f64::consts::PI - 1e-3 {
                    // The origin is (nearly) on the segment's line, between its ends.
                    return Span::All;
                }
                if delta >= 0.0 {
                    Span::Arc(alpha, alpha + delta)
                } else {
                    Span::Arc(alpha + delta, alpha)
                }
            }
            Prim::Circle { c, r } => {
                let v = c - o;
                let d2 = v.norm_squared();
                let rr = r * (1.0 + 1e-9) + 1e-12;
                if d2 <= rr * rr {
                    return Span::All;
                }
                let dd = d2.sqrt();
                if dd - r > reach {
                    return Span::Empty;
                }
                let gamma = fast_atan2(v.y, v.x);
                let half = fast_atan2(r, (d2 - r * r).max(0.0).sqrt());
                Span::Arc(gamma - half, gamma + half)
            }
        }
    }

    /// Distance from `p` to this primitive.
    #[inline]
    fn dist(&self, p: Point) -> f64 {
        match *self {
            Prim::Seg { a, e, inv_len2 } => {
                let u = ((p - a).dot(&e) * inv_len2).clamp(0.0, 1.0);
                (p - (a + e * u)).norm()
            }
            Prim::Circle { c, r } => ((p - c).norm() - r).abs(),
        }
    }

    /// The point of this primitive nearest to `p`.
    fn nearest_point(&self, p: Point) -> Point {
        match *self {
            Prim::Seg { a, e, inv_len2 } => {
                let u = ((p - a).dot(&e) * inv_len2).clamp(0.0, 1.0);
                a + e * u
            }
            Prim::Circle { c, r } => {
                let v = p - c;
                let n = v.norm();
                if n > 0.0 {
                    c + v * (r / n)
                } else {
                    c + Point::new(r, 0.0)
                }
            }
        }
    }
}

/// Ray (origin `o`, unit direction `d`) against the segment `a + u e`, u ∈ [0, 1].
/// Returns the smallest t ≥ 0 of contact. Collinear overlap gives the first
/// point reached (0 when the origin lies on the segment).
#[inline]
fn ray_segment(o: Point, d: Point, a: Point, e: Point) -> Option<f64> {
    let w = a - o;
    let denom = cross(d, e);
    let scale = e.x.abs() + e.y.abs();
    if denom.abs() > EPS * scale {
        // u = un / den and t = tn / den, signs normalised so den > 0.
        let (un, tn) = (cross(w, d), cross(w, e));
        let (un, tn, den) = if denom > 0.0 {
            (un, tn, denom)
        } else {
            (-un, -tn, -denom)
        };
        if un < -EPS * den || un > (1.0 + EPS) * den || tn < -EPS * den {
            return None;
        }
        Some((tn / den).max(0.0))
    } else {
        // Parallel (or a point): a hit only when collinear with the ray.
        if cross(w, d).abs() > EPS * (1.0 + w.x.abs() + w.y.abs()) {
            return None;
        }
        let ta = w.dot(&d);
        let tb = ta + e.dot(&d);
        let (lo, hi) = if ta <= tb { (ta, tb) } else { (tb, ta) };
        if hi < -EPS {
            None
        } else {
            Some(lo.max(0.0))
        }
    }
}

/// Ray (origin `o`, unit direction `d`) against the circle (c, r). From
/// outside: the entry point (tangent rays count); from inside or on the
/// circle: the exit point (0 when on it and leaving).
#[inline]
fn ray_circle(o: Point, d: Point, c: Point, r: f64) -> Option<f64> {
    let m = o - c;
    let b = m.dot(&d);
    let cc = m.norm_squared() - r * r;
    if cc > 0.0 && b > 0.0 {
        return None;
    }
    let disc = b * b - cc;
    if disc < 0.0 {
        return None;
    }
    let q = -b + disc.sqrt();
    if cc > 0.0 {
        // Outside: the smaller root, computed stably as cc / q (q > 0 here).
        Some(cc / q)
    } else {
        Some(q.max(0.0))
    }
}

/// Even-odd point-in-polygon test (half-open crossing rule).
fn point_in_polygon(p: Point, pts: &[Point]) -> bool {
    let n = pts.len();
    if n < 3 {
        return false;
    }
    let mut inside = false;
    let mut j = n - 1;
    for i in 0..n {
        let (a, b) = (pts[i], pts[j]);
        if (a.y > p.y) != (b.y > p.y) {
            let x = a.x + (p.y - a.y) * (b.x - a.x) / (b.y - a.y);
            if p.x < x {
                inside = !inside;
            }
        }
        j = i;
    }
    inside
}

impl Solid {
    fn contains(&self, p: Point, shapes: &[Shape]) -> bool {
        match *self {
            Solid::Circle { c, r } => (p - c).norm_squared() < r * r,
            Solid::Polygon { shape } => match &shapes[shape as usize] {
                Shape::Polygon { points } => point_in_polygon(p, points),
                _ => false,
            },
        }
    }
}

impl Grid {
    /// Cell coordinate of `v` along an axis, clamped into `[0, n)`.
    #[inline]
    fn coord(&self, v: f64, lo: f64, n: usize) -> usize {
        // Truncation is floor for f ≥ 0; `as` saturates (NaN and negatives give 0).
        let f = (v - lo) * self.inv;
        (f as usize).min(n - 1)
    }

    /// The cell containing `p`, if `p` is inside the grid.
    #[inline]
    fn cell_of(&self, p: Point) -> Option<usize> {
        if p.x < self.lo.x || p.y < self.lo.y || p.x > self.hi.x || p.y > self.hi.y {
            return None;
        }
        let i = self.coord(p.x, self.lo.x, self.nx);
        let j = self.coord(p.y, self.lo.y, self.ny);
        Some(j * self.nx + i)
    }

    /// Cell index range (inclusive) covering the box [p - r, p + r].
    fn rect(&self, p: Point, r: f64) -> (usize, usize, usize, usize) {
        (
            self.coord(p.x - r, self.lo.x, self.nx),
            self.coord(p.y - r, self.lo.y, self.ny),
            self.coord(p.x + r, self.lo.x, self.nx),
            self.coord(p.y + r, self.lo.y, self.ny),
        )
    }

    fn cell_center(&self, i: usize, j: usize) -> Point {
        self.lo + Point::new((i as f64 + 0.5) * self.cs, (j as f64 + 0.5) * self.cs)
    }

    fn items(&self, cell: usize) -> &[u32] {
        let (a, b) = self.cells[cell].items;
        &self.items[a as usize..b as usize]
    }

    /// Distance from `p` to the grid's box (0 inside).
    fn box_distance(&self, p: Point) -> f64 {
        let dx = (self.lo.x - p.x).max(p.x - self.hi.x).max(0.0);
        let dy = (self.lo.y - p.y).max(p.y - self.hi.y).max(0.0);
        dx.hypot(dy)
    }
}

impl Obstacles {
    /// Builds the world and its index. Never fails: shapes that cannot take
    /// part (non-finite coordinates, negative radius) are kept but ignored.
    pub fn new(shapes: Vec<Shape>) -> Obstacles {
        Self::build(shapes, None)
    }

    /// Like [`Obstacles::new`] with an explicit grid cell size (for tuning and
    /// tests); a non-positive or non-finite size picks the default.
    pub fn with_cell_size(shapes: Vec<Shape>, cell_size: f64) -> Obstacles {
        Self::build(
            shapes,
            Some(cell_size).filter(|c| c.is_finite() && *c > 0.0),
        )
    }

    /// The shapes as given to [`Obstacles::new`].
    pub fn shapes(&self) -> &[Shape] {
        &self.shapes
    }

    /// Distance along the ray from `origin` in unit direction `dir` to the
    /// first boundary, if ≤ `max_range`.
    ///
    /// A ray starting inside a solid circle or polygon hits that obstacle's
    /// boundary from inside (the distance to where it leaves it); a ray
    /// starting on a boundary reads 0. Tangent rays count as hits.
    /// Non-finite input gives `None`.
    pub fn ray_cast(&self, origin: Point, dir: Point, max_range: f64) -> Option<f64> {
        self.ray_hit(origin, dir, max_range).map(|h| h.distance)
    }

    /// Like [`Obstacles::ray_cast`], also telling which shape was hit.
    pub fn ray_hit(&self, origin: Point, dir: Point, max_range: f64) -> Option<RayHit> {
        let grid = self.grid.as_ref()?;
        if !finite(origin) || !finite(dir) || max_range.is_nan() || max_range < 0.0 {
            return None;
        }
        let (o, d) = (origin, dir);
        let (t0, t1) = match grid.cell_of(o) {
            Some(c) => {
                // Nothing is nearer than the cell's lower bound: start there.
                let lower = grid.cells[c].lower;
                if lower > max_range {
                    return None;
                }
                (lower, max_range)
            }
            None => {
                // Clip [0, max_range] to the grid box (slab method).
                let (mut t0, mut t1) = (0.0f64, max_range);
                for (oa, da, lo, hi) in [
                    (o.x, d.x, grid.lo.x, grid.hi.x),
                    (o.y, d.y, grid.lo.y, grid.hi.y),
                ] {
                    if da == 0.0 {
                        if oa < lo || oa > hi {
                            return None;
                        }
                    } else {
                        let (a, b) = ((lo - oa) / da, (hi - oa) / da);
                        t0 = t0.max(a.min(b));
                        t1 = t1.min(a.max(b));
                    }
                }
                if t0 > t1 {
                    return None;
                }
                (t0, t1)
            }
        };
        let (best, k) = self.walk(grid, o, d, t0, t1);
        (best <= max_range).then(|| RayHit {
            distance: best,
            shape: self.prim_shape[k as usize] as usize,
        })
    }

    /// Casts `out.len()` rays from `origin` evenly spaced around it, ray k at
    /// angle `heading + 2πk/out.len()`, writing each one's distance to the
    /// first boundary (or `max_range` when nothing is within reach) into
    /// `out[k]`; returns their minimum (`max_range` for no rays). This is the
    /// `ring` sensor; it shares the per-origin work between the rays and
    /// rotates the direction incrementally (one `sin_cos` per call, exact to
    /// about 1e-15 per ray). Non-finite input reads `max_range` everywhere.
    pub fn ring_cast(&self, origin: Point, heading: f64, max_range: f64, out: &mut [f64]) -> f64 {
        let count = out.len();
        let fill = |out: &mut [f64]| {
            out.iter_mut().for_each(|v| *v = max_range);
            max_range
        };
        let Some(grid) = self.grid.as_ref() else {
            return fill(out);
        };
        if count == 0
            || !finite(origin)
            || !heading.is_finite()
            || max_range.is_nan()
            || max_range < 0.0
        {
            return fill(out);
        }
        let inside = grid.cell_of(origin);
        if let Some(c) = inside {
            if grid.cells[c].lower > max_range {
                return fill(out);
            }
        }
        let (s0, c0) = heading.sin_cos();
        let (ss, cs) = (std::f64::consts::TAU / count as f64).sin_cos();
        let mut d = Point::new(c0, s0);
        let rotate = |d: Point| Point::new(d.x * cs - d.y * ss, d.x * ss + d.y * cs);
        let mut min = max_range;
        // Few primitives within reach: for each, test only the rays inside
        // the angle it subtends (cheaper than walking the grid once per ray).
        if inside.is_some() && count <= FAN_MAX {
            let mut cand = [0u32; BATCH];
            if let Some(m) = self.gather(grid, origin, max_range, &mut cand) {
                let mut dirs = [Point::zeros(); FAN_MAX];
                for slot in dirs.iter_mut().take(count) {
                    *slot = d;
                    d = rotate(d);
                }
                out.iter_mut().for_each(|v| *v = max_range);
                let step = std::f64::consts::TAU / count as f64;
                let base = fast_atan2(s0, c0);
                // Spans lie within (−2π, 2π) of `base`: shift by 4 turns so
                // truncation is floor (no libm call).
                let shift = 4.0 * count as f64;
                let n = count as i64;
                for &k in &cand[..m] {
                    let prim = &self.prims[k as usize];
                    let (k0, k1) = match prim.angular_span(origin, max_range) {
                        Span::Empty => continue,
                        Span::All => (0, n - 1),
                        Span::Arc(lo, hi) => {
                            let f0 = (lo - ANGLE_MARGIN - base) / step + shift;
                            let f1 = (hi + ANGLE_MARGIN - base) / step + shift;
                            // ceil(f0) − shift and floor(f1) − shift; f0, f1 > 0.
                            let k0 = f0 as i64;
                            let k0 = k0 + i64::from(f0 > k0 as f64) - 4 * n;
                            let k1 = f1 as i64 - 4 * n;
                            if k1 - k0 + 1 >= n {
                                (0, n - 1)
                            } else {
                                (k0, k1)
                            }
                        }
                    };
                    for kk in k0..=k1 {
                        let i = kk.rem_euclid(n) as usize;
                        if let Some(t) = prim.ray(origin, dirs[i], out[i]) {
                            out[i] = t;
                        }
                    }
                }
                return out.iter().fold(max_range, |a, &b| a.min(b));
            }
        }
        for slot in out.iter_mut() {
            let t = match inside {
                Some(c) => self.walk(grid, origin, d, grid.cells[c].lower, max_range).0,
                None => self.ray_cast(origin, d, max_range).unwrap_or(f64::INFINITY),
            };
            let v = if t <= max_range { t } else { max_range };
            *slot = v;
            min = min.min(v);
            d = rotate(d);
        }
        min
    }

    /// The distinct primitives registered in the cells that the box
    /// [p − r, p + r] meets, into `cand`; `None` when there are more than
    /// [`BATCH`] or the box spans more than [`BATCH_CELLS`] cells.
    fn gather(&self, grid: &Grid, p: Point, r: f64, cand: &mut [u32; BATCH]) -> Option<usize> {
        let (i0, j0, i1, j1) = grid.rect(p, r);
        if (i1 - i0 + 1) * (j1 - j0 + 1) > BATCH_CELLS {
            return None;
        }
        let mut m = 0;
        for j in j0..=j1 {
            // The disk's x-extent within this row of cells.
            let ylo = grid.lo.y + j as f64 * grid.cs;
            let dy = (ylo - p.y).max(p.y - (ylo + grid.cs)).max(0.0);
            let half = (r * r - dy * dy).max(0.0).sqrt() * (1.0 + 1e-12) + 1e-12 * grid.cs;
            let a = grid.coord(p.x - half, grid.lo.x, grid.nx).max(i0);
            let b = grid.coord(p.x + half, grid.lo.x, grid.nx).min(i1);
            for i in a..=b {
                for &k in grid.items(j * grid.nx + i) {
                    if !cand[..m].contains(&k) {
                        *cand.get_mut(m)? = k;
                        m += 1;
                    }
                }
            }
        }
        Some(m)
    }

    /// The grid walk (Amanatides–Woo DDA) of the ray o + t d for t from `t0`
    /// (where the ray is inside the grid box, up to rounding) to `t1`.
    /// Returns the nearest hit (∞ if none) and its primitive.
    #[inline]
    fn walk(&self, grid: &Grid, o: Point, d: Point, t0: f64, t1: f64) -> (f64, u32) {
        // Per axis: the step, the t of the next cell boundary, the t between
        // boundaries. One division per axis.
        let setup = |oa: f64, da: f64, lo: f64, n: usize| -> (isize, isize, f64, f64) {
            let i = grid.coord(oa + da * t0, lo, n) as isize;
            if da > 0.0 {
                let inv = 1.0 / da;
                let b = lo + (i + 1) as f64 * grid.cs;
                (i, 1, (b - oa) * inv, grid.cs * inv)
            } else if da < 0.0 {
                let inv = 1.0 / da;
                let b = lo + i as f64 * grid.cs;
                (i, -1, (b - oa) * inv, -grid.cs * inv)
            } else {
                (i, 0, f64::INFINITY, f64::INFINITY)
            }
        };
        let (mut ix, sx, mut tmx, tdx) = setup(o.x, d.x, grid.lo.x, grid.nx);
        let (mut iy, sy, mut tmy, tdy) = setup(o.y, d.y, grid.lo.y, grid.ny);
        let mut best = f64::INFINITY;
        let mut best_prim = u32::MAX;
        let (nx, ny) = (grid.nx as isize, grid.ny as isize);
        loop {
            let cell = iy as usize * grid.nx + ix as usize;
            for &k in grid.items(cell) {
                if let Some(t) = self.prims[k as usize].ray(o, d, best) {
                    best = t;
                    best_prim = k;
                }
            }
            let exit = tmx.min(tmy);
            if best <= exit || exit > t1 {
                break;
            }
            if tmx < tmy {
                ix += sx;
                tmx += tdx;
                if ix < 0 || ix >= nx {
                    break;
                }
            } else {
                iy += sy;
                tmy += tdy;
                if iy < 0 || iy >= ny {
                    break;
                }
            }
        }
        (best, best_prim)
    }

    /// Distance from `p` to the nearest boundary, if < `max_range`.
    /// Inside a solid this is the distance to its boundary (not 0).
    pub fn boundary_distance(&self, p: Point, max_range: f64) -> Option<f64> {
        self.nearest_prim(p, max_range).map(|(_, d)| d)
    }

    /// The nearest boundary point and its distance, if the distance is < `max_range`.
    pub fn nearest_boundary_point(&self, p: Point, max_range: f64) -> Option<(Point, f64)> {
        self.nearest_prim(p, max_range)
            .map(|(k, d)| (self.prims[k as usize].nearest_point(p), d))
    }

    /// Whether `p` is strictly inside a solid circle or polygon (boundary
    /// points are not inside; polygons use the even-odd rule).
    pub fn inside_solid(&self, p: Point) -> bool {
        let Some(grid) = &self.grid else { return false };
        if !finite(p) {
            return false;
        }
        let Some(c) = grid.cell_of(p) else {
            return false;
        };
        let (a, b) = grid.cells[c].solids;
        grid.solids[a as usize..b as usize]
            .iter()
            .any(|&s| s & FULL != 0 || self.solid_list[s as usize].contains(p, &self.shapes))
    }

    /// Whether the disk of centre `c` and radius `r` overlaps an obstacle: its
    /// centre is inside a solid, or the distance from the centre to a boundary
    /// is < r (for r ≤ 0, or NaN, treated as 0: distance ≤ 1e-12).
    pub fn disk_collides(&self, c: Point, r: f64) -> bool {
        if !finite(c) {
            return false;
        }
        let touches = if r > 0.0 {
            self.nearest_prim(c, r).is_some()
        } else {
            self.nearest_prim(c, 2e-12).is_some_and(|(_, d)| d <= 1e-12)
        };
        touches || self.inside_solid(c)
    }

    /// First contact of the segment a→b with any boundary, as the parameter
    /// s ∈ [0, 1] (contact point a + s (b − a)); `None` when there is none.
    /// For `a == b`: `Some(0)` when `a` lies on a boundary (≤ 1e-12).
    pub fn segment_first_contact(&self, a: Point, b: Point) -> Option<f64> {
        if !finite(a) || !finite(b) {
            return None;
        }
        let v = b - a;
        let len = v.norm();
        if len == 0.0 || !len.is_finite() {
            return self
                .nearest_prim(a, 2e-12)
                .filter(|&(_, d)| d <= 1e-12)
                .map(|_| 0.0);
        }
        self.ray_cast(a, v / len, len)
            .map(|t| (t / len).clamp(0.0, 1.0))
    }

    /// Axis-aligned bounds (min, max) of all shapes taking part; `None` for
    /// an empty world.
    pub fn bounds(&self) -> Option<(Point, Point)> {
        self.bounds
    }

    /// The nearest primitive and its distance, if < `limit`.
    #[inline]
    fn nearest_prim(&self, p: Point, limit: f64) -> Option<(u32, f64)> {
        let grid = self.grid.as_ref()?;
        if !finite(p) || limit.is_nan() {
            return None;
        }
        if let Some(c) = grid.cell_of(p) {
            let cell = &grid.cells[c];
            if cell.lower >= limit {
                return None;
            }
            let (a, b) = cell.cands;
            if b != u32::MAX {
                let mut best = (u32::MAX, limit);
                for &k in &grid.cands[a as usize..b as usize] {
                    let d = self.prims[k as usize].dist(p);
                    if d < best.1 {
                        best = (k, d);
                    }
                }
                return (best.0 != u32::MAX).then_some(best);
            }
        }
        self.search_nearest(grid, p, limit)
    }

    /// General nearest search: scans growing boxes of cells around `p`.
    fn search_nearest(&self, grid: &Grid, p: Point, limit: f64) -> Option<(u32, f64)> {
        let mut best = (u32::MAX, limit);
        let gd = grid.box_distance(p);
        if gd >= limit {
            return None;
        }
        let mut rho = gd + grid.cs;
        let mut prev: Option<(usize, usize, usize, usize)> = None;
        loop {
            let r = rho.min(limit);
            let pad = r * 1e-9 + grid.cs * 1e-9;
            let rect = grid.rect(p, r + pad);
            for j in rect.1..=rect.3 {
                for i in rect.0..=rect.2 {
                    if let Some(q) = prev {
                        if i >= q.0 && i <= q.2 && j >= q.1 && j <= q.3 {
                            continue;
                        }
                    }
                    for &k in grid.items(j * grid.nx + i) {
                        let d = self.prims[k as usize].dist(p);
                        if d < best.1 {
                            best = (k, d);
                        }
                    }
                }
            }
            let all = rect == (0, 0, grid.nx - 1, grid.ny - 1);
            if best.1 <= r || r >= limit || all {
                break;
            }
            prev = Some(rect);
            rho *= 2.0;
        }
        (best.0 != u32::MAX).then_some(best)
    }

    fn build(shapes: Vec<Shape>, cell_size: Option<f64>) -> Obstacles {
        let mut prims = Vec::new();
        let mut prim_shape = Vec::new();
        let mut solid_list = Vec::new();
        let mut solid_prims: Vec<(usize, usize)> = Vec::new();
        for (si, s) in shapes.iter().enumerate() {
            let si = si as u32;
            match s {
                Shape::Segment { a, b } => {
                    if finite(*a) && finite(*b) {
                        prims.push(Prim::segment(*a, *b));
                        prim_shape.push(si);
                    }
                }
                Shape::Circle { center, radius } => {
                    if finite(*center) && radius.is_finite() && *radius >= 0.0 {
                        prims.push(Prim::Circle {
                            c: *center,
                            r: *radius,
                        });
                        prim_shape.push(si);
                        if *radius > 0.0 {
                            solid_list.push(Solid::Circle {
                                c: *center,
                                r: *radius,
                            });
                            solid_prims.push((prims.len() - 1, prims.len()));
                        }
                    }
                }
                Shape::Polygon { points } => {
                    if points.is_empty() || !points.iter().all(|p| finite(*p)) {
                        continue;
                    }
                    let n = points.len();
                    let first = prims.len();
                    for i in 0..n {
                        prims.push(Prim::segment(points[i], points[(i + 1) % n]));
                        prim_shape.push(si);
                    }
                    if n >= 3 {
                        solid_list.push(Solid::Polygon { shape: si });
                        solid_prims.push((first, prims.len()));
                    }
                }
            }
        }
        let mut world = Obstacles {
            shapes,
            prims,
            prim_shape,
            solid_list,
            grid: None,
            bounds: None,
        };
        if world.prims.is_empty() {
            return world;
        }
        let (mut lo, mut hi) = world.prims[0].bbox();
        for p in &world.prims[1..] {
            let (a, b) = p.bbox();
            lo = lo.inf(&a);
            hi = hi.sup(&b);
        }
        world.bounds = Some((lo, hi));
        world.grid = Some(build_grid(&world, lo, hi, cell_size, &solid_prims));
        world
    }
}

/// Cells (i, j) whose (padded) box the segment a→a+e passes through.
fn segment_cells(g: &Grid, a: Point, e: Point, pad: f64, out: &mut Vec<usize>) {
    let b = a + e;
    let (j0, j1) = (
        g.coord(a.y.min(b.y) - pad, g.lo.y, g.ny),
        g.coord(a.y.max(b.y) + pad, g.lo.y, g.ny),
    );
    for j in j0..=j1 {
        let ylo = g.lo.y + j as f64 * g.cs - pad;
        let yhi = ylo + g.cs + 2.0 * pad;
        let (u0, u1) = if e.y != 0.0 {
            let (u0, u1) = ((ylo - a.y) / e.y, (yhi - a.y) / e.y);
            let (u0, u1) = if u0 <= u1 { (u0, u1) } else { (u1, u0) };
            (u0.max(0.0), u1.min(1.0))
        } else {
            (0.0, 1.0)
        };
        if u0 > u1 {
            continue;
        }
        let (x0, x1) = (a.x + e.x * u0, a.x + e.x * u1);
        let i0 = g.coord(x0.min(x1) - pad, g.lo.x, g.nx);
        let i1 = g.coord(x0.max(x1) + pad, g.lo.x, g.nx);
        out.extend((i0..=i1).map(|i| j * g.nx + i));
    }
}

/// Cells whose (padded) box meets the circle's boundary.
fn circle_cells(g: &Grid, c: Point, r: f64, pad: f64, out: &mut Vec<usize>) {
    let (i0, j0, i1, j1) = g.rect(c, r + pad);
    for j in j0..=j1 {
        for i in i0..=i1 {
            let bl = g.lo + Point::new(i as f64 * g.cs - pad, j as f64 * g.cs - pad);
            let tr = bl + Point::new(g.cs + 2.0 * pad, g.cs + 2.0 * pad);
            let near = c.sup(&bl).inf(&tr);
            let dmin = (near - c).norm();
            let far = Point::new(
                (c.x - bl.x).abs().max((c.x - tr.x).abs()),
                (c.y - bl.y).abs().max((c.y - tr.y).abs()),
            );
            let dmax = far.norm();
            if dmin <= r && dmax >= r {
                out.push(j * g.nx + i);
            }
        }
    }
}

/// Turns per-cell lists into flat storage with (start, end) ranges.
fn flatten(lists: Vec<Vec<u32>>) -> (Vec<(u32, u32)>, Vec<u32>) {
    let mut flat = Vec::with_capacity(lists.iter().map(Vec::len).sum());
    let mut ranges = Vec::with_capacity(lists.len());
    for l in lists {
        let a = flat.len() as u32;
        flat.extend(l);
        ranges.push((a, flat.len() as u32));
    }
    (ranges, flat)
}

fn build_grid(
    world: &Obstacles,
    lo: Point,
    hi: Point,
    cell_size: Option<f64>,
    solid_prims: &[(usize, usize)],
) -> Grid {
    let (mut g, pad) = empty_grid(world.prims.len(), lo, hi, cell_size);
    grid_items(&mut g, world, pad);
    grid_solids(&mut g, world, pad, solid_prims);
    grid_candidates(&mut g, world, pad);
    g
}

/// The grid's geometry over [lo, hi] for `n` primitives, with no items yet,
/// and the padding its cells are widened by. Default: about two cells per
/// primitive. Whatever the size asked, at most 2048 cells a side and about
/// 64 cells per primitive (+ 4096).
fn empty_grid(n: usize, lo: Point, hi: Point, cell_size: Option<f64>) -> (Grid, f64) {
    let n = n as f64;
    let ext = hi - lo;
    let big = ext.x.max(ext.y);
    let scale = 1.0 + lo.abs().max().max(hi.abs().max());
    let cs = cell_size.unwrap_or_else(|| {
        let w = ext.x.max(big * 1e-3);
        let h = ext.y.max(big * 1e-3);
        (w * h / (2.0 * n)).sqrt()
    });
    let cs = if cs > 0.0 { cs } else { 1.0 };
    let max_cells = 64.0 * n + 4096.0;
    let cs = cs
        .max(big / 2048.0)
        .max((ext.x * ext.y / max_cells).sqrt())
        .max((ext.x + ext.y) / max_cells)
        .max(scale * 1e-9);
    let pad = scale * 1e-9 + cs * 1e-9;
    let glo = lo - Point::new(pad, pad);
    let nx = (((ext.x + 2.0 * pad) / cs).ceil() as usize).max(1);
    let ny = (((ext.y + 2.0 * pad) / cs).ceil() as usize).max(1);
    let ghi = glo + Point::new(nx as f64 * cs, ny as f64 * cs);
    let g = Grid {
        lo: glo,
        hi: ghi,
        cs,
        inv: 1.0 / cs,
        nx,
        ny,
        cells: Vec::new(),
        items: Vec::new(),
        cands: Vec::new(),
        solids: Vec::new(),
    };
    (g, pad)
}

/// The cells a primitive's boundary passes through (sorted, once each).
fn prim_cells(g: &Grid, p: &Prim, pad: f64, buf: &mut Vec<usize>) {
    match *p {
        Prim::Seg { a, e, .. } => segment_cells(g, a, e, pad, buf),
        Prim::Circle { c, r } => circle_cells(g, c, r, pad, buf),
    }
}

/// Boundary items: each cell lists the primitives passing through it.
fn grid_items(g: &mut Grid, world: &Obstacles, pad: f64) {
    let mut lists: Vec<Vec<u32>> = vec![Vec::new(); g.nx * g.ny];
    let mut buf = Vec::new();
    for (k, p) in world.prims.iter().enumerate() {
        buf.clear();
        prim_cells(g, p, pad, &mut buf);
        buf.sort_unstable();
        buf.dedup();
        for &c in &buf {
            lists[c].push(k as u32);
        }
    }
    let (item_ranges, items) = flatten(lists);
    g.items = items;
    g.cells = item_ranges
        .into_iter()
        .map(|items| Cell {
            lower: 0.0,
            items,
            cands: (0, u32::MAX),
            solids: (0, 0),
        })
        .collect();
}

/// Solids: the cells overlapping each solid, flagged when wholly inside.
fn grid_solids(g: &mut Grid, world: &Obstacles, pad: f64, solid_prims: &[(usize, usize)]) {
    let (nx, ny) = (g.nx, g.ny);
    let mut slists: Vec<Vec<u32>> = vec![Vec::new(); nx * ny];
    for (s, solid) in world.solid_list.iter().enumerate() {
        let mut boundary = Vec::new();
        let (k0, k1) = solid_prims[s];
        for prim in &world.prims[k0..k1] {
            prim_cells(g, prim, pad, &mut boundary);
        }
        boundary.sort_unstable();
        boundary.dedup();
        let (blo, bhi) = match solid {
            Solid::Circle { c, r } => (c - Point::new(*r, *r), c + Point::new(*r, *r)),
            Solid::Polygon { shape } => match &world.shapes[*shape as usize] {
                Shape::Polygon { points } => points
                    .iter()
                    .fold((points[0], points[0]), |(a, b), p| (a.inf(p), b.sup(p))),
                _ => continue,
            },
        };
        let (i0, j0, i1, j1) = (
            g.coord(blo.x - pad, g.lo.x, nx),
            g.coord(blo.y - pad, g.lo.y, ny),
            g.coord(bhi.x + pad, g.lo.x, nx),
            g.coord(bhi.y + pad, g.lo.y, ny),
        );
        for j in j0..=j1 {
            for i in i0..=i1 {
                let c = j * nx + i;
                if boundary.binary_search(&c).is_ok() {
                    slists[c].push(s as u32);
                } else if solid.contains(g.cell_center(i, j), &world.shapes) {
                    slists[c].push(s as u32 | FULL);
                }
            }
        }
    }
    let (solid_ranges, solids) = flatten(slists);
    g.solids = solids;
    for (cell, r) in g.cells.iter_mut().zip(solid_ranges) {
        cell.solids = r;
    }
}

/// Nearest-boundary candidates and lower bounds of each cell.
fn grid_candidates(g: &mut Grid, world: &Obstacles, pad: f64) {
    let (nx, ny, cs) = (g.nx, g.ny, g.cs);
    let ncells = nx * ny;
    let half_diag = cs * std::f64::consts::FRAC_1_SQRT_2;
    let mut clists: Vec<Vec<u32>> = Vec::with_capacity(ncells);
    let mut lowers = Vec::with_capacity(ncells);
    let mut ok = Vec::with_capacity(ncells);
    for j in 0..ny {
        for i in 0..nx {
            let q = g.cell_center(i, j);
            let reach = MAX_CANDIDATE_REACH * cs;
            let found = world.search_nearest(g, q, reach);
            let Some((_, dc)) = found else {
                lowers.push((reach - half_diag) * (1.0 - 1e-9) - pad);
                clists.push(Vec::new());
                ok.push(false);
                continue;
            };
            lowers.push(((dc - half_diag) * (1.0 - 1e-9) - pad).max(0.0));
            // Any primitive nearest to some point of the cell is within
            // dc + 2·half_diag of the centre.
            let r = (dc + 2.0 * half_diag) * (1.0 + 1e-9) + 2.0 * pad;
            let (i0, j0, i1, j1) = g.rect(q, r);
            let mut l = Vec::new();
            for jj in j0..=j1 {
                for ii in i0..=i1 {
                    for &k in g.items(jj * nx + ii) {
                        if world.prims[k as usize].dist(q) <= r {
                            l.push(k);
                        }
                    }
                }
            }
            l.sort_unstable();
            l.dedup();
            if l.len() > MAX_CANDIDATES {
                l.clear();
                ok.push(false);
            } else {
                ok.push(true);
            }
            clists.push(l);
        }
    }
    let (cand_ranges, cands) = flatten(clists);
    g.cands = cands;
    for (((cell, r), lower), ok) in g.cells.iter_mut().zip(cand_ranges).zip(lowers).zip(ok) {
        cell.lower = lower.max(0.0);
        cell.cands = if ok { r } else { (0, u32::MAX) };
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn p(x: f64, y: f64) -> Point {
        Point::new(x, y)
    }

    fn seg(a: Point, b: Point) -> Shape {
        Shape::Segment { a, b }
    }

    fn circ(x: f64, y: f64, r: f64) -> Shape {
        Shape::Circle {
            center: p(x, y),
            radius: r,
        }
    }

    fn dir(a: f64) -> Point {
        p(a.cos(), a.sin())
    }

    /// Boundary primitives of the shapes, computed independently of the index.
    fn brute_prims(shapes: &[Shape]) -> Vec<Prim> {
        let mut v = Vec::new();
        for s in shapes {
            match s {
                Shape::Segment { a, b } => v.push(Prim::segment(*a, *b)),
                Shape::Circle { center, radius } => v.push(Prim::Circle {
                    c: *center,
                    r: *radius,
                }),
                Shape::Polygon { points } => {
                    for i in 0..points.len() {
                        v.push(Prim::segment(points[i], points[(i + 1) % points.len()]));
                    }
                }
            }
        }
        v
    }

    fn brute_ray(shapes: &[Shape], o: Point, d: Point, max: f64) -> Option<f64> {
        brute_prims(shapes)
            .iter()
            .filter_map(|q| q.ray(o, d, f64::INFINITY))
            .fold(None, |m: Option<f64>, t| Some(m.map_or(t, |m| m.min(t))))
            .filter(|&t| t <= max)
    }

    fn brute_contact(shapes: &[Shape], a: Point, b: Point) -> Option<f64> {
        let len = (b - a).norm();
        if len == 0.0 {
            return brute_dist(shapes, a, f64::INFINITY)
                .filter(|&d| d <= 1e-12)
                .map(|_| 0.0);
        }
        brute_ray(shapes, a, (b - a) / len, len).map(|t| t / len)
    }

    fn brute_dist(shapes: &[Shape], q: Point, max: f64) -> Option<f64> {
        brute_prims(shapes)
            .iter()
            .map(|x| x.dist(q))
            .fold(None, |m: Option<f64>, t| Some(m.map_or(t, |m| m.min(t))))
            .filter(|&t| t < max)
    }

    fn brute_inside(shapes: &[Shape], q: Point) -> bool {
        shapes.iter().any(|s| match s {
            Shape::Circle { center, radius } => (q - center).norm() < *radius,
            Shape::Polygon { points } => point_in_polygon(q, points),
            Shape::Segment { .. } => false,
        })
    }

    fn brute_collides(shapes: &[Shape], c: Point, r: f64) -> bool {
        let d = brute_dist(shapes, c, f64::INFINITY);
        let touch = if r > 0.0 {
            d.is_some_and(|d| d < r)
        } else {
            d.is_some_and(|d| d <= 1e-12)
        };
        touch || brute_inside(shapes, c)
    }

    fn close(a: Option<f64>, b: Option<f64>) -> bool {
        match (a, b) {
            (None, None) => true,
            (Some(x), Some(y)) => (x - y).abs() <= 1e-9,
            _ => false,
        }
    }

    #[test]
    fn ray_hits_wall_at_known_distance() {
        let w = Obstacles::new(vec![seg(p(5.0, -1.0), p(5.0, 1.0))]);
        assert_eq!(w.ray_cast(p(0.0, 0.0), p(1.0, 0.0), 10.0), Some(5.0));
        assert_eq!(w.ray_cast(p(0.0, 0.0), p(1.0, 0.0), 4.0), None);
        assert_eq!(w.ray_cast(p(0.0, 0.0), p(-1.0, 0.0), 10.0), None);
        let h = w.ray_hit(p(0.0, 0.0), p(1.0, 0.0), 10.0).unwrap();
        assert_eq!(h.shape, 0);
        let t = w.ray_cast(p(0.0, 0.0), dir(0.1), 10.0).unwrap();
        assert!((t - 5.0 / 0.1f64.cos()).abs() < 1e-12);
    }

    #[test]
    fn tangent_ray_on_circle() {
        let w = Obstacles::new(vec![circ(5.0, 1.0, 1.0)]);
        assert_eq!(w.ray_cast(p(0.0, 0.0), p(1.0, 0.0), 10.0), Some(5.0));
        // Just below the tangent: misses.
        assert_eq!(w.ray_cast(p(0.0, -1e-6), p(1.0, 0.0), 10.0), None);
    }

    #[test]
    fn ray_from_inside_circle_hits_boundary_from_inside() {
        let w = Obstacles::new(vec![circ(0.0, 0.0, 2.0)]);
        for k in 0..8 {
            let t = w.ray_cast(p(0.5, 0.0), dir(k as f64), 10.0).unwrap();
            let hit = p(0.5, 0.0) + dir(k as f64) * t;
            assert!((hit.norm() - 2.0).abs() < 1e-12);
        }
        assert_eq!(w.ray_cast(p(0.0, 0.0), p(0.0, 1.0), 10.0), Some(2.0));
        assert!(w.inside_solid(p(0.5, 0.0)));
        assert!(w.disk_collides(p(0.5, 0.0), 0.0));
        assert_eq!(w.boundary_distance(p(0.5, 0.0), 10.0), Some(1.5));
    }

    fn u_shape() -> Shape {
        // A U opening upwards: outer 0..6 × 0..6, slot 2..4 × 2..6.
        Shape::Polygon {
            points: vec![
                p(0.0, 0.0),
                p(6.0, 0.0),
                p(6.0, 6.0),
                p(4.0, 6.0),
                p(4.0, 2.0),
                p(2.0, 2.0),
                p(2.0, 6.0),
                p(0.0, 6.0),
            ],
        }
    }

    #[test]
    fn non_convex_polygon_inner_edge() {
        let w = Obstacles::new(vec![u_shape()]);
        // From inside the slot, downwards: the slot's floor at y = 2.
        assert_eq!(w.ray_cast(p(3.0, 5.0), p(0.0, -1.0), 10.0), Some(3.0));
        // From the slot sideways: the inner edge x = 4.
        assert_eq!(w.ray_cast(p(3.0, 4.0), p(1.0, 0.0), 10.0), Some(1.0));
        // From above through the slot to its floor.
        assert_eq!(w.ray_cast(p(3.0, 10.0), p(0.0, -1.0), 20.0), Some(8.0));
        assert!(!w.inside_solid(p(3.0, 4.0)));
        assert!(w.inside_solid(p(1.0, 4.0)));
        assert!(w.inside_solid(p(3.0, 1.0)));
        assert!(!w.disk_collides(p(3.0, 4.0), 0.9));
        assert!(w.disk_collides(p(3.0, 4.0), 1.1));
        // Through a vertex: must not slip between the two edges.
        let t = w
            .ray_cast(p(-1.0, -1.0), p(1.0, 1.0).normalize(), 10.0)
            .unwrap();
        assert!((t - 2f64.sqrt()).abs() < 1e-12);
    }

    #[test]
    fn misses_and_empty_world() {
        let w = Obstacles::new(vec![circ(5.0, 5.0, 1.0)]);
        assert_eq!(w.ray_cast(p(0.0, 0.0), p(-1.0, 0.0), 100.0), None);
        assert_eq!(w.boundary_distance(p(0.0, 0.0), 1.0), None);
        let e = Obstacles::new(vec![]);
        assert_eq!(e.ray_cast(p(0.0, 0.0), p(1.0, 0.0), 100.0), None);
        assert_eq!(e.boundary_distance(p(0.0, 0.0), 100.0), None);
        assert_eq!(e.nearest_boundary_point(p(0.0, 0.0), 100.0), None);
        assert!(!e.inside_solid(p(0.0, 0.0)));
        assert!(!e.disk_collides(p(0.0, 0.0), 5.0));
        assert_eq!(e.segment_first_contact(p(0.0, 0.0), p(1.0, 0.0)), None);
        assert_eq!(e.bounds(), None);
        assert!(e.shapes().is_empty());
    }

    #[test]
    fn zero_length_segments() {
        let w = Obstacles::new(vec![seg(p(3.0, 0.0), p(3.0, 0.0))]);
        assert_eq!(w.ray_cast(p(0.0, 0.0), p(1.0, 0.0), 10.0), Some(3.0));
        assert_eq!(w.ray_cast(p(0.0, 0.0), p(0.0, 1.0), 10.0), None);
        assert_eq!(w.boundary_distance(p(0.0, 4.0), 10.0), Some(5.0));
        assert!(w.disk_collides(p(3.0, 0.5), 0.6));
        assert!(!w.disk_collides(p(3.0, 0.5), 0.5));
        assert!(w.disk_collides(p(3.0, 0.0), 0.0));
        assert_eq!(w.bounds(), Some((p(3.0, 0.0), p(3.0, 0.0))));
        // Zero-length motion.
        assert_eq!(w.segment_first_contact(p(3.0, 0.0), p(3.0, 0.0)), Some(0.0));
        assert_eq!(w.segment_first_contact(p(2.0, 0.0), p(2.0, 0.0)), None);
        assert_eq!(w.segment_first_contact(p(0.0, 0.0), p(6.0, 0.0)), Some(0.5));
    }

    #[test]
    fn proximity_to_polygon_corner() {
        let sq = Shape::Polygon {
            points: vec![p(0.0, 0.0), p(2.0, 0.0), p(2.0, 2.0), p(0.0, 2.0)],
        };
        let w = Obstacles::new(vec![sq]);
        let (q, d) = w.nearest_boundary_point(p(5.0, 6.0), 100.0).unwrap();
        assert_eq!(q, p(2.0, 2.0));
        assert!((d - 5.0).abs() < 1e-12);
        assert_eq!(w.boundary_distance(p(5.0, 6.0), 5.0), None);
        assert!(w.inside_solid(p(1.0, 1.0)));
        assert!(!w.inside_solid(p(3.0, 1.0)));
        assert_eq!(w.bounds(), Some((p(0.0, 0.0), p(2.0, 2.0))));
    }

    #[test]
    fn segment_contact_and_collisions() {
        let w = Obstacles::new(vec![seg(p(5.0, -1.0), p(5.0, 1.0)), circ(0.0, 10.0, 2.0)]);
        assert_eq!(
            w.segment_first_contact(p(0.0, 0.0), p(10.0, 0.0)),
            Some(0.5)
        );
        assert_eq!(w.segment_first_contact(p(0.0, 0.0), p(4.0, 0.0)), None);
        assert_eq!(
            w.segment_first_contact(p(0.0, 0.0), p(0.0, 10.0)),
            Some(0.8)
        );
        assert!(w.disk_collides(p(4.5, 0.0), 0.6));
        assert!(!w.disk_collides(p(4.5, 0.0), 0.5));
        assert!(w.disk_collides(p(0.0, 10.0), 0.1));
        assert!(!w.disk_collides(p(0.0, 7.0), 0.9));
    }

    #[test]
    fn degenerate_input_does_not_panic() {
        let nan = f64::NAN;
        let inf = f64::INFINITY;
        let w = Obstacles::new(vec![
            Shape::Polygon {
                points: vec![
                    p(0.0, 0.0),
                    p(0.0, 0.0),
                    p(1.0, 0.0),
                    p(1.0, 0.0),
                    p(1.0, 1.0),
                    p(0.0, 0.0),
                ],
            },
            Shape::Polygon { points: vec![] },
            Shape::Polygon {
                points: vec![p(4.0, 4.0)],
            },
            Shape::Polygon {
                points: vec![p(nan, 0.0), p(1.0, 1.0), p(2.0, 0.0)],
            },
            circ(nan, 0.0, 1.0),
            circ(0.0, 0.0, -1.0),
            circ(9.0, 9.0, 0.0),
            seg(p(inf, 0.0), p(0.0, 0.0)),
        ]);
        for o in [
            p(nan, 0.0),
            p(0.0, nan),
            p(inf, 0.0),
            p(0.5, 0.2),
            p(-1e300, 1e300),
        ] {
            for d in [p(1.0, 0.0), p(nan, nan), p(0.0, 0.0), p(inf, 0.0)] {
                for m in [0.0, 1.0, inf, nan, -1.0] {
                    let _ = w.ray_cast(o, d, m);
                    let _ = w.boundary_distance(o, m);
                    let _ = w.nearest_boundary_point(o, m);
                    let _ = w.disk_collides(o, m);
                    let _ = w.segment_first_contact(o, d);
                }
            }
            let _ = w.inside_solid(o);
        }
        assert_eq!(w.ray_cast(p(nan, 0.0), p(1.0, 0.0), 10.0), None);
        assert!(w.inside_solid(p(0.8, 0.2)));
        assert_eq!(w.ray_cast(p(4.0, 0.0), p(0.0, 1.0), 10.0), Some(4.0));
        let far = w.boundary_distance(p(-1e6, 0.0), inf).unwrap();
        assert!((far - 1e6).abs() < 1e-6);
        // Ring-shaped world (many edges around an empty centre) uses the fallback.
        let ring: Vec<Point> = (0..500)
            .map(|k| dir(k as f64 * std::f64::consts::TAU / 500.0) * 100.0)
            .collect();
        let w = Obstacles::new(vec![Shape::Polygon {
            points: ring.clone(),
        }]);
        let d = w.boundary_distance(p(0.0, 0.0), inf).unwrap();
        let shapes = vec![Shape::Polygon { points: ring }];
        assert!(close(Some(d), brute_dist(&shapes, p(0.0, 0.0), inf)));
        assert!(w.inside_solid(p(1.0, 2.0)));
    }

    /// A small xorshift RNG so tests need no extra crate.
    pub(crate) struct XorShift(pub u64);
    impl XorShift {
        pub fn next_f64(&mut self) -> f64 {
            self.0 ^= self.0 << 13;
            self.0 ^= self.0 >> 7;
            self.0 ^= self.0 << 17;
            (self.0 >> 11) as f64 / (1u64 << 53) as f64
        }
        pub fn range(&mut self, a: f64, b: f64) -> f64 {
            a + (b - a) * self.next_f64()
        }
    }

    fn random_world(seed: u64, n: usize, size: f64) -> Vec<Shape> {
        let mut rng = XorShift(seed.wrapping_mul(0x9E37_79B9_7F4A_7C15) | 1);
        let mut v = Vec::new();
        for k in 0..n {
            let c = p(rng.range(0.0, size), rng.range(0.0, size));
            match k % 4 {
                0 => v.push(circ(c.x, c.y, rng.range(0.0, size / 8.0))),
                1 | 2 => {
                    let a = rng.range(0.0, std::f64::consts::TAU);
                    let l = rng.range(0.0, size / 3.0);
                    v.push(seg(c, c + dir(a) * l));
                }
                _ => {
                    // A star-shaped (simple, often non-convex) polygon, with a repeated point.
                    let m = 3 + (rng.next_f64() * 6.0) as usize;
                    let mut pts: Vec<Point> = (0..m)
                        .map(|i| {
                            let a = std::f64::consts::TAU * i as f64 / m as f64;
                            c + dir(a) * rng.range(0.5, size / 6.0)
                        })
                        .collect();
                    pts.insert(1, pts[1]);
                    v.push(Shape::Polygon { points: pts });
                }
            }
        }
        v
    }

    #[test]
    fn obstacles_is_clone_debug_send_sync() {
        fn check<T: Clone + std::fmt::Debug + Send + Sync>() {}
        check::<Obstacles>();
        // A tiny requested cell size over a large world stays bounded.
        let w = Obstacles::with_cell_size(vec![seg(p(0.0, 0.0), p(1e6, 1e6))], 1e-3);
        assert_eq!(w.ray_cast(p(0.0, 1.0), p(1.0, 0.0), 10.0), Some(1.0));
    }

    #[test]
    fn fast_atan2_is_accurate() {
        let mut rng = XorShift(7);
        let mut worst = 0.0f64;
        for k in 0..200_000 {
            let a = -std::f64::consts::PI + std::f64::consts::TAU * k as f64 / 200_000.0;
            let m = rng.range(1e-6, 1e6);
            let (y, x) = (a.sin() * m, a.cos() * m);
            worst = worst.max((fast_atan2(y, x) - y.atan2(x)).abs());
        }
        assert!(worst < 3e-6, "worst error {worst}");
        assert!(ANGLE_MARGIN > 10.0 * worst);
        assert_eq!(fast_atan2(0.0, 0.0), 0.0);
    }

    #[test]
    fn ring_cast_matches_single_rays_on_benchmark_like_world() {
        let mut rng = XorShift(99);
        let mut shapes = Vec::new();
        for _ in 0..100 {
            shapes.push(circ(
                rng.range(0.0, 400.0),
                rng.range(0.0, 400.0),
                rng.range(1.0, 4.0),
            ));
            let a = p(rng.range(0.0, 400.0), rng.range(0.0, 400.0));
            let t = rng.range(0.0, std::f64::consts::TAU);
            shapes.push(seg(a, a + dir(t) * rng.range(5.0, 20.0)));
        }
        let w = Obstacles::new(shapes.clone());
        let mut out = [0.0; 16];
        for _ in 0..500 {
            let o = p(rng.range(-10.0, 410.0), rng.range(-10.0, 410.0));
            let th = rng.range(-10.0, 10.0);
            let min = w.ring_cast(o, th, 30.0, &mut out);
            let mut m = 30.0f64;
            for (k, &v) in out.iter().enumerate() {
                let d = dir(th + std::f64::consts::TAU * k as f64 / 16.0);
                let e = brute_ray(&shapes, o, d, 30.0).unwrap_or(30.0);
                assert!((v - e).abs() <= 1e-9, "{o:?} {th} ray {k}: {v} vs {e}");
                m = m.min(e);
            }
            assert!((min - m).abs() <= 1e-9);
        }
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(64))]

        #[test]
        fn ring_cast_matches_brute_force(
            seed in any::<u64>(),
            n in 0usize..40,
            cell in prop_oneof![Just(0.0), 0.5f64..30.0],
            count in 0usize..80,
            poses in proptest::collection::vec(
                (-20.0f64..120.0, -20.0f64..120.0, -10.0f64..10.0, 0.0f64..150.0),
                8,
            ),
        ) {
            let shapes = random_world(seed, n, 100.0);
            let w = Obstacles::with_cell_size(shapes.clone(), cell);
            let mut out = vec![0.0; count];
            for (x, y, th, range) in poses {
                let o = p(x, y);
                let min = w.ring_cast(o, th, range, &mut out);
                let mut m = range;
                for (k, &v) in out.iter().enumerate() {
                    let d = dir(th + std::f64::consts::TAU * k as f64 / count as f64);
                    let e = brute_ray(&shapes, o, d, range).unwrap_or(range);
                    prop_assert!((v - e).abs() <= 1e-9, "{:?} {} ray {}/{}: {} vs {}", o, th, k, count, v, e);
                    m = m.min(e);
                }
                prop_assert!((min - m).abs() <= 1e-9);
            }
        }

        #[test]
        fn grid_aligned_worlds_match_brute_force(
            segs in proptest::collection::vec((0i32..12, 0i32..12, 0i32..12, 0i32..12), 0..12),
            circles in proptest::collection::vec((0i32..12, 0i32..12, 0i32..3), 0..4),
            cell in prop_oneof![Just(1.0), Just(2.0), Just(0.5)],
            queries in proptest::collection::vec((-2i32..14, -2i32..14, 0usize..8, 0i32..20), 32),
        ) {
            let mut shapes: Vec<Shape> = segs
                .iter()
                .map(|&(a, b, c, d)| seg(p(a as f64, b as f64), p(c as f64, d as f64)))
                .collect();
            shapes.extend(circles.iter().map(|&(x, y, r)| circ(x as f64, y as f64, r as f64)));
            let w = Obstacles::with_cell_size(shapes.clone(), cell);
            for (x, y, k, range) in queries {
                let o = p(x as f64, y as f64);
                let dirs = [p(1.0, 0.0), p(0.0, 1.0), p(-1.0, 0.0), p(0.0, -1.0),
                    p(1.0, 1.0).normalize(), p(-1.0, 1.0).normalize(), p(1.0, -1.0).normalize(), p(-1.0, -1.0).normalize()];
                let d = dirs[k];
                let range = range as f64;
                prop_assert!(close(w.ray_cast(o, d, range), brute_ray(&shapes, o, d, range)), "ray {:?} {:?} {}", o, d, range);
                prop_assert!(close(w.boundary_distance(o, range), brute_dist(&shapes, o, range)));
                prop_assert_eq!(w.disk_collides(o, range / 4.0), brute_collides(&shapes, o, range / 4.0));
                prop_assert_eq!(w.disk_collides(o, 0.0), brute_collides(&shapes, o, 0.0));
                let b = o + d * range;
                let s = w.segment_first_contact(o, b);
                prop_assert!(range == 0.0 || close(s, brute_contact(&shapes, o, b)), "contact {:?}", s);
            }
        }
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(64))]

        #[test]
        fn indexed_queries_match_brute_force(
            seed in any::<u64>(),
            n in 0usize..40,
            cell in prop_oneof![Just(0.0), 0.5f64..30.0],
            queries in proptest::collection::vec(
                (-20.0f64..120.0, -20.0f64..120.0, 0.0f64..std::f64::consts::TAU, 0.0f64..150.0, 0.0f64..5.0),
                32,
            ),
        ) {
            let shapes = random_world(seed, n, 100.0);
            let w = Obstacles::with_cell_size(shapes.clone(), cell);
            for (x, y, a, range, r) in queries {
                let o = p(x, y);
                let d = dir(a);
                prop_assert!(close(w.ray_cast(o, d, range), brute_ray(&shapes, o, d, range)),
                    "ray {:?} {:?} {}", o, d, range);
                prop_assert!(close(w.boundary_distance(o, range), brute_dist(&shapes, o, range)),
                    "dist {:?} {}", o, range);
                if let Some((q, dq)) = w.nearest_boundary_point(o, range) {
                    prop_assert!(((q - o).norm() - dq).abs() <= 1e-9);
                }
                prop_assert_eq!(w.disk_collides(o, r), brute_collides(&shapes, o, r));
                prop_assert_eq!(w.inside_solid(o), brute_inside(&shapes, o));
                let b = o + d * range;
                let brute_s = brute_contact(&shapes, o, b);
                let s = w.segment_first_contact(o, b);
                prop_assert!(close(s, brute_s), "contact {:?} {:?}", s, brute_s);
            }
        }
    }
}
