//! The classes of seeded fields. Each class draws from its own stream,
//! `Rng::new(seed · 1000 + index)`, so adding a class (always after the
//! others) moves no field of the existing ones.

use super::field::{Field, CLEARANCE, ROBOT_RADIUS};
use super::rng::Rng;
use mdle_wire::doc::ObstacleDoc;
use std::f64::consts::PI;

/// A class of benchmark fields. The first six are those the planner was
/// tuned on; `Slalom`, `SidewaysU` and `PerfectMaze` are the classes of
/// issue 17 it never was.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Class {
    /// 12 circles, rotated boxes and segments inside a 60 x 30 m fence.
    ClutterSparse,
    /// 28 of them.
    ClutterDense,
    /// A U or a nested U open toward the start, or a U open sideways, across
    /// the way to the goal, among 5 clutter obstacles.
    Traps,
    /// Walls met at grazing angles (3-15° off the way to the goal), wall ends,
    /// and barriers whose gap is just wider than 2 (radius + clearance).
    ThinWalls,
    /// Baffled corridors, or an 8 x 4 maze of 7.5 m cells with a few loops.
    Mazes,
    /// A 200 x 200 m field of 200 obstacles.
    Large,
    /// 3-5 walls across a 60 x 30 m field, each with exactly one gap of
    /// 2.2-3 m, the gaps alternating top and bottom so the way zig-zags.
    Slalom,
    /// One or two U traps opening sideways (±y, across the way), the second
    /// opening the other way, among 4 clutter obstacles.
    SidewaysU,
    /// The spanning-tree maze of `Mazes` with no extra loops: every dead end
    /// is real.
    PerfectMaze,
}

impl Class {
    /// Every class, in stream order.
    pub const ALL: [Class; 9] = [
        Class::ClutterSparse,
        Class::ClutterDense,
        Class::Traps,
        Class::ThinWalls,
        Class::Mazes,
        Class::Large,
        Class::Slalom,
        Class::SidewaysU,
        Class::PerfectMaze,
    ];

    /// The name used on command lines and in tables.
    pub fn name(self) -> &'static str {
        match self {
            Class::ClutterSparse => "clutter-sparse",
            Class::ClutterDense => "clutter-dense",
            Class::Traps => "traps",
            Class::ThinWalls => "thin-walls",
            Class::Mazes => "mazes",
            Class::Large => "large",
            Class::Slalom => "slalom",
            Class::SidewaysU => "sideways-u",
            Class::PerfectMaze => "perfect-maze",
        }
    }

    /// The class of a name, as [`Class::name`] spells it.
    pub fn parse(name: &str) -> Option<Class> {
        Class::ALL.into_iter().find(|c| c.name() == name)
    }

    /// The class's position in [`Class::ALL`], which picks its stream.
    pub fn index(self) -> usize {
        Class::ALL
            .iter()
            .position(|&c| c == self)
            .expect("every class is in ALL")
    }

    /// The class's stream for `seed`: `Rng::new(seed · 1000 + index)`.
    pub fn stream(self, seed: u64) -> Rng {
        Rng::new(seed.wrapping_mul(1000).wrapping_add(self.index() as u64))
    }

    /// The next field of this class from `rng` (not checked solvable: see
    /// [`solvable_fields`]).
    pub fn generate(self, rng: &mut Rng) -> Field {
        match self {
            Class::ClutterSparse => clutter(rng, 12),
            Class::ClutterDense => clutter(rng, 28),
            Class::Traps => traps(rng),
            Class::ThinWalls => thin_walls(rng),
            Class::Mazes => mazes(rng),
            Class::Large => large(rng),
            Class::Slalom => slalom(rng),
            Class::SidewaysU => sideways_u(rng),
            Class::PerfectMaze => cell_maze(rng, 0.0),
        }
    }
}

impl std::fmt::Display for Class {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.pad(self.name())
    }
}

/// A field the oracle solved: its number `k` in the class's run and the
/// oracle's shortest path length.
#[derive(Clone, Debug)]
pub struct Sample {
    /// Position among the class's solvable fields (0, 1, …).
    pub k: usize,
    /// The field.
    pub field: Field,
    /// The oracle's shortest path length, in metres.
    pub oracle: f64,
}

/// The first `count` fields of `class` for `seed` that the oracle solves,
/// and how many generated fields it rejected on the way (at most
/// 20 · `count` are generated).
pub fn solvable_fields(class: Class, seed: u64, count: usize) -> (Vec<Sample>, usize) {
    let mut rng = class.stream(seed);
    let (mut out, mut rejected) = (Vec::with_capacity(count), 0);
    for _ in 0..20 * count {
        if out.len() == count {
            break;
        }
        let field = class.generate(&mut rng);
        match super::oracle::shortest(&field) {
            Some(oracle) => out.push(Sample {
                k: out.len(),
                field,
                oracle,
            }),
            None => rejected += 1,
        }
    }
    (out, rejected)
}

/// A segment obstacle from `a` to `b`.
pub fn seg(a: [f64; 2], b: [f64; 2]) -> ObstacleDoc {
    ObstacleDoc::Segment { from: a, to: b }
}

/// The fence of a `w` x `h` field: its four sides as segments.
pub fn fence(w: f64, h: f64) -> Vec<ObstacleDoc> {
    vec![
        seg([0.0, 0.0], [w, 0.0]),
        seg([w, 0.0], [w, h]),
        seg([w, h], [0.0, h]),
        seg([0.0, h], [0.0, 0.0]),
    ]
}

/// A rotated box of half-sides (a, b) at c, turned by `rot`.
fn rbox(c: [f64; 2], a: f64, b: f64, rot: f64) -> ObstacleDoc {
    let (s, co) = rot.sin_cos();
    let points = [(-a, -b), (a, -b), (a, b), (-a, b)]
        .iter()
        .map(|&(x, y)| [c[0] + co * x - s * y, c[1] + s * x + co * y])
        .collect();
    ObstacleDoc::Polygon { points }
}

/// One random clutter obstacle (circle, rotated box or segment) centred at c;
/// its bounding radius.
fn clutter_one(rng: &mut Rng, c: [f64; 2], scale: f64) -> (ObstacleDoc, f64) {
    let k = rng.unit();
    if k < 0.35 {
        let r = scale * rng.range(0.6, 2.2);
        (
            ObstacleDoc::Circle {
                center: c,
                radius: r,
            },
            r,
        )
    } else if k < 0.7 {
        let (a, b) = (scale * rng.range(0.4, 2.5), scale * rng.range(0.4, 2.5));
        (rbox(c, a, b, rng.range(0.0, PI)), a.hypot(b))
    } else {
        let l = scale * rng.range(2.0, 8.0);
        let a = rng.range(0.0, PI);
        let (dx, dy) = (0.5 * l * a.cos(), 0.5 * l * a.sin());
        (seg([c[0] - dx, c[1] - dy], [c[0] + dx, c[1] + dy]), 0.5 * l)
    }
}

/// Start on the left, goal on the right, both at least 2 m inside the fence.
fn ends(rng: &mut Rng, w: f64, h: f64) -> ([f64; 3], [f64; 2]) {
    let start = [rng.range(2.0, 4.0), rng.range(3.0, h - 3.0), 0.0];
    let goal = [rng.range(w - 4.0, w - 2.0), rng.range(3.0, h - 3.0)];
    (start, goal)
}

/// A fenced `w` x `h` field with the ends drawn by [`ends`].
fn fenced(rng: &mut Rng, w: f64, h: f64) -> Field {
    let (start, goal) = ends(rng, w, h);
    Field {
        w,
        h,
        obstacles: fence(w, h),
        start,
        goal,
    }
}

/// Whether an obstacle of bounding radius r at c keeps 3 m from start and goal.
fn away(f: &Field, c: [f64; 2], r: f64) -> bool {
    let d = |p: [f64; 2]| (p[0] - c[0]).hypot(p[1] - c[1]);
    d([f.start[0], f.start[1]]) > r + 3.0 && d(f.goal) > r + 3.0
}

fn add_clutter(rng: &mut Rng, f: &mut Field, n: usize, scale: f64) {
    let mut tries = 0;
    let target = f.obstacles.len() + n;
    while f.obstacles.len() < target && tries < 50 * n {
        tries += 1;
        let c = [rng.range(1.0, f.w - 1.0), rng.range(1.0, f.h - 1.0)];
        let (o, r) = clutter_one(rng, c, scale);
        if away(f, c, r) {
            f.obstacles.push(o);
        }
    }
}

fn clutter(rng: &mut Rng, n: usize) -> Field {
    let mut f = fenced(rng, 60.0, 30.0);
    add_clutter(rng, &mut f, n, 1.0);
    f
}

/// A U of width `wd` and depth `dp` whose bottom is at `c`, opening toward
/// the direction `open` (radians).
fn u_shape(c: [f64; 2], wd: f64, dp: f64, open: f64) -> Vec<ObstacleDoc> {
    let (s, co) = open.sin_cos();
    let at = |x: f64, y: f64| [c[0] + co * x - s * y, c[1] + s * x + co * y];
    vec![
        seg(at(0.0, -0.5 * wd), at(0.0, 0.5 * wd)),
        seg(at(0.0, -0.5 * wd), at(dp, -0.5 * wd)),
        seg(at(0.0, 0.5 * wd), at(dp, 0.5 * wd)),
    ]
}

/// The point a fraction `s` of the way from the field's start to its goal.
fn on_the_way(f: &Field, s: f64) -> [f64; 2] {
    [
        f.start[0] + s * (f.goal[0] - f.start[0]),
        f.start[1] + s * (f.goal[1] - f.start[1]),
    ]
}

/// A U of width `wd` and depth `dp` opening toward ±y (`open` = ±π/2),
/// centred on `c` (so the way through `c` meets its arm).
fn sideways(c: [f64; 2], wd: f64, dp: f64, open: f64) -> Vec<ObstacleDoc> {
    let c2 = [c[0] + 0.5 * wd, c[1] - open.sin() * 0.5 * dp];
    u_shape(c2, wd, dp, open)
}

fn traps(rng: &mut Rng) -> Field {
    let mut f = fenced(rng, 60.0, 30.0);
    let h = f.h;
    // On the way from start to goal, about a third or two thirds of the way.
    let along = rng.range(0.35, 0.65);
    let c = on_the_way(&f, along);
    let c = [c[0], c[1].clamp(9.0, h - 9.0)];
    match rng.below(3) {
        0 => {
            // Open toward the start (−x).
            let (wd, dp) = (rng.range(5.0, 12.0), rng.range(4.0, 10.0));
            f.obstacles.extend(u_shape(c, wd, dp, PI));
        }
        1 => {
            // Nested: an inner U inside an outer one, both open toward the start.
            let (wd, dp) = (rng.range(11.0, 15.0), rng.range(9.0, 12.0));
            f.obstacles.extend(u_shape(c, wd, dp, PI));
            let (wi, di) = (rng.range(4.0, wd - 6.0), rng.range(3.0, dp - 4.0));
            f.obstacles.extend(u_shape([c[0] - 2.5, c[1]], wi, di, PI));
        }
        _ => {
            // Open sideways (±y), the goal behind it.
            let (wd, dp) = (rng.range(5.0, 10.0), rng.range(4.0, 9.0));
            let open = if rng.unit() < 0.5 {
                PI / 2.0
            } else {
                -PI / 2.0
            };
            f.obstacles.extend(sideways(c, wd, dp, open));
        }
    }
    add_clutter(rng, &mut f, 5, 1.0);
    f
}

fn thin_walls(rng: &mut Rng) -> Field {
    let mut f = fenced(rng, 60.0, 30.0);
    let (h, start, goal) = (f.h, f.start, f.goal);
    let dir = (goal[1] - start[1]).atan2(goal[0] - start[0]);
    // A barrier across the field with a gap just wider than 2 (r + clearance).
    if rng.unit() < 0.6 {
        let x = rng.range(20.0, 40.0);
        let tilt = rng.range(-0.5, 0.5);
        let gap = 2.0 * (ROBOT_RADIUS + CLEARANCE) + rng.range(0.15, 0.6);
        let yc = rng.range(4.0, h - 4.0);
        let at = |y: f64| [x + (y - yc) * tilt.tan(), y];
        let (lo, hi) = (yc - 0.5 * gap, yc + 0.5 * gap);
        f.obstacles.push(seg(at(0.0), at(lo)));
        if rng.unit() < 0.7 {
            f.obstacles.push(seg(at(hi), at(h)));
        } else {
            // An open end near the top as well.
            f.obstacles.push(seg(at(hi), at(h - rng.range(3.0, 6.0))));
        }
    }
    // Walls met nearly edge-on: within 3-15° of the way to the goal.
    let n = 4 + rng.below(4);
    let mut tries = 0;
    let target = f.obstacles.len() + n;
    while f.obstacles.len() < target && tries < 200 {
        tries += 1;
        let s = rng.range(0.15, 0.85);
        let c = [
            start[0] + s * (goal[0] - start[0]) + rng.range(-3.0, 3.0),
            start[1] + s * (goal[1] - start[1]) + rng.range(-4.0, 4.0),
        ];
        let off = rng.range(3f64.to_radians(), 15f64.to_radians())
            * if rng.unit() < 0.5 { 1.0 } else { -1.0 };
        let a = dir + off;
        let l = rng.range(4.0, 14.0);
        let (dx, dy) = (0.5 * l * a.cos(), 0.5 * l * a.sin());
        if away(&f, c, 0.5 * l) {
            f.obstacles
                .push(seg([c[0] - dx, c[1] - dy], [c[0] + dx, c[1] + dy]));
        }
    }
    add_clutter(rng, &mut f, 3, 0.8);
    f
}

fn mazes(rng: &mut Rng) -> Field {
    if rng.unit() < 0.5 {
        return baffles(rng);
    }
    cell_maze(rng, 0.12)
}

/// Baffles: walls from the fence, alternating top and bottom.
fn baffles(rng: &mut Rng) -> Field {
    let (w, h) = (60.0, 30.0);
    let start = [3.0, rng.range(5.0, h - 5.0), 0.0];
    let goal = [w - 3.0, rng.range(5.0, h - 5.0)];
    let mut f = Field {
        w,
        h,
        obstacles: fence(w, h),
        start,
        goal,
    };
    let k = 2 + rng.below(3);
    let dx = (w - 16.0) / k as f64;
    let mut top = rng.unit() < 0.5;
    for i in 0..k {
        let x = 8.0 + dx * (i as f64 + 0.5) + rng.range(-1.5, 1.5);
        let l = h - rng.range(3.0, 7.0);
        let ob = if top {
            seg([x, h], [x + rng.range(-2.0, 2.0), h - l])
        } else {
            seg([x, 0.0], [x + rng.range(-2.0, 2.0), l])
        };
        f.obstacles.push(ob);
        top = !top;
    }
    add_clutter(rng, &mut f, 3, 0.7);
    f
}

/// A maze of 8 x 4 cells of 7.5 m: a random spanning tree (depth first),
/// then every remaining wall removed with probability `loops` (drawn only
/// when `loops` > 0, so `mazes` keeps its stream).
fn cell_maze(rng: &mut Rng, loops: f64) -> Field {
    let (nx, ny, c) = (8usize, 4usize, 7.5);
    let (w, h) = (nx as f64 * c, ny as f64 * c);
    let mut seen = vec![false; nx * ny];
    // Walls: right[i][j] between (i,j) and (i+1,j); up[i][j] between (i,j) and (i,j+1).
    let mut right = vec![true; nx * ny];
    let mut up = vec![true; nx * ny];
    let mut stack = vec![(0usize, rng.below(ny))];
    seen[stack[0].1 * nx] = true;
    let mut guard = 0;
    while let Some(&(i, j)) = stack.last() {
        guard += 1;
        if guard > 10 * nx * ny {
            break;
        }
        let mut next = Vec::new();
        if i + 1 < nx && !seen[j * nx + i + 1] {
            next.push((i + 1, j));
        }
        if i > 0 && !seen[j * nx + i - 1] {
            next.push((i - 1, j));
        }
        if j + 1 < ny && !seen[(j + 1) * nx + i] {
            next.push((i, j + 1));
        }
        if j > 0 && !seen[(j - 1) * nx + i] {
            next.push((i, j - 1));
        }
        if next.is_empty() {
            stack.pop();
            continue;
        }
        let (a, b) = next[rng.below(next.len())];
        if a > i {
            right[j * nx + i] = false;
        } else if a < i {
            right[j * nx + a] = false;
        } else if b > j {
            up[j * nx + i] = false;
        } else {
            up[b * nx + i] = false;
        }
        seen[b * nx + a] = true;
        stack.push((a, b));
    }
    if loops > 0.0 {
        for k in 0..nx * ny {
            if rng.unit() < loops {
                right[k] = false;
            }
            if rng.unit() < loops {
                up[k] = false;
            }
        }
    }
    let mut obstacles = fence(w, h);
    for j in 0..ny {
        for i in 0..nx {
            let (x, y) = (i as f64 * c, j as f64 * c);
            if i + 1 < nx && right[j * nx + i] {
                obstacles.push(seg([x + c, y], [x + c, y + c]));
            }
            if j + 1 < ny && up[j * nx + i] {
                obstacles.push(seg([x, y + c], [x + c, y + c]));
            }
        }
    }
    let start = [0.5 * c, (rng.below(ny) as f64 + 0.5) * c, 0.0];
    let goal = [w - 0.5 * c, (rng.below(ny) as f64 + 0.5) * c];
    Field {
        w,
        h,
        obstacles,
        start,
        goal,
    }
}

fn large(rng: &mut Rng) -> Field {
    let (w, h) = (200.0, 200.0);
    let start = [rng.range(3.0, 10.0), rng.range(3.0, h - 3.0), 0.0];
    let goal = [rng.range(w - 10.0, w - 3.0), rng.range(3.0, h - 3.0)];
    let mut f = Field {
        w,
        h,
        obstacles: fence(w, h),
        start,
        goal,
    };
    add_clutter(rng, &mut f, 200, 1.2);
    f
}

/// Walls across the field at x spread over [10, 50] m, each from the fence
/// to the fence with one gap of 2.2-3 m, the gaps alternately near the top
/// and near the bottom (their centres 2.5-6 m from the fence).
fn slalom(rng: &mut Rng) -> Field {
    let mut f = fenced(rng, 60.0, 30.0);
    let h = f.h;
    let n = 3 + rng.below(3);
    let mut top = rng.chance(0.5);
    for i in 0..n {
        let x = 10.0 + 40.0 * (i as f64 + 0.5) / n as f64 + rng.range(-1.0, 1.0);
        let gap = rng.range(2.2, 3.0);
        let from_fence = rng.range(2.5, 6.0);
        let yc = if top { h - from_fence } else { from_fence };
        let (lo, hi) = (yc - 0.5 * gap, yc + 0.5 * gap);
        f.obstacles.push(seg([x, 0.0], [x, lo]));
        f.obstacles.push(seg([x, hi], [x, h]));
        top = !top;
    }
    f
}

/// One or two U traps opening sideways across the way to the goal (the
/// second, further along, opening the other way), among 4 clutter obstacles.
fn sideways_u(rng: &mut Rng) -> Field {
    let mut f = fenced(rng, 60.0, 30.0);
    let h = f.h;
    let two = rng.chance(0.5);
    let mut open = if rng.chance(0.5) { PI / 2.0 } else { -PI / 2.0 };
    let alongs: &[(f64, f64)] = if two {
        &[(0.25, 0.4), (0.6, 0.75)]
    } else {
        &[(0.35, 0.65)]
    };
    for &(a, b) in alongs {
        let c = on_the_way(&f, rng.range(a, b));
        let (wd, dp) = (rng.range(5.0, 9.0), rng.range(5.0, 10.0));
        let c = [c[0], c[1].clamp(0.5 * dp + 3.0, h - 0.5 * dp - 3.0)];
        f.obstacles.extend(sideways(c, wd, dp, open));
        open = -open;
    }
    add_clutter(rng, &mut f, 4, 0.8);
    f
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_parse_back_and_indexes_follow_all() {
        for (i, c) in Class::ALL.into_iter().enumerate() {
            assert_eq!(Class::parse(c.name()), Some(c));
            assert_eq!(c.index(), i);
        }
        assert_eq!(Class::parse("nope"), None);
    }

    #[test]
    fn same_seed_same_field() {
        for c in Class::ALL {
            let (mut a, mut b) = (c.stream(5), c.stream(5));
            for _ in 0..3 {
                assert_eq!(c.generate(&mut a), c.generate(&mut b), "{c}");
            }
        }
    }

    #[test]
    fn streams_of_the_tuned_classes_did_not_move() {
        // Pinned from the benchmark's own generator before it moved into the
        // engine (`pnmr_bench --seed 2 --dump traps:0`, `thin-walls:0`).
        let first = |c: Class| c.generate(&mut c.stream(2));
        let f = first(Class::Traps);
        assert_eq!(f.start, [2.1974352958690604, 16.471396116729373, 0.0]);
        assert_eq!(f.goal, [57.03614704232174, 10.990384213782136]);
        let f = first(Class::ThinWalls);
        assert_eq!(f.start, [3.1652138216368644, 11.224643960525336, 0.0]);
        assert_eq!(f.goal, [56.77788429018249, 15.603025846271699]);
    }

    /// Checks the first `n` solvable fields of `class` for each seed.
    fn solvable_with_ends_inside(class: Class, seeds: &[u64], n: usize) {
        for &seed in seeds {
            let (fields, _) = solvable_fields(class, seed, n);
            assert_eq!(fields.len(), n, "{class} seed {seed}");
            for s in &fields {
                let f = &s.field;
                assert!(f.contains([f.start[0], f.start[1]]), "{class}");
                assert!(f.contains(f.goal), "{class}");
                assert!(s.oracle.is_finite() && s.oracle > 0.0);
            }
        }
    }

    #[test]
    fn every_generated_field_has_its_ends_inside_and_clear() {
        for c in Class::ALL {
            for seed in 1..=3 {
                let mut rng = c.stream(seed);
                for _ in 0..10 {
                    let f = c.generate(&mut rng);
                    let world = f.world();
                    let (s, g) = ([f.start[0], f.start[1]], f.goal);
                    assert!(f.contains(s) && f.contains(g), "{c} seed {seed}");
                    for p in [s, g] {
                        let p = crate::geometry::Point::new(p[0], p[1]);
                        assert!(!world.disk_collides(p, ROBOT_RADIUS), "{c} seed {seed}");
                    }
                }
            }
        }
    }

    #[test]
    fn every_small_class_has_its_ends_inside_and_is_solvable() {
        for c in Class::ALL.into_iter().filter(|&c| c != Class::Large) {
            solvable_with_ends_inside(c, &[1, 2, 3], 1);
        }
    }

    #[test]
    fn the_large_class_has_its_ends_inside_and_is_solvable() {
        solvable_with_ends_inside(Class::Large, &[1], 1);
    }

    #[test]
    fn slalom_walls_have_one_gap_of_at_least_2_2_m() {
        let mut rng = Class::Slalom.stream(4);
        for _ in 0..10 {
            let f = Class::Slalom.generate(&mut rng);
            let walls = &f.obstacles[4..];
            assert!((6..=10).contains(&walls.len()) && walls.len().is_multiple_of(2));
            let mut tops = Vec::new();
            for pair in walls.chunks(2) {
                let (
                    ObstacleDoc::Segment { from: a, to: b },
                    ObstacleDoc::Segment { from: c, to: d },
                ) = (&pair[0], &pair[1])
                else {
                    panic!("slalom walls are segments");
                };
                assert_eq!((a[1], d[1]), (0.0, f.h));
                assert!(c[1] - b[1] >= 2.2, "gap {}", c[1] - b[1]);
                tops.push(b[1] > 0.5 * f.h);
            }
            assert!(tops.windows(2).all(|w| w[0] != w[1]), "staggered");
        }
    }
}
