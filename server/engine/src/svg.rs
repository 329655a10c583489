//! Pictures of executions, as SVG (cf. Fig. 6.1, 6.2, 6.8), meant to be read
//! by a person: axes with ticks in world units, a legend, the start, end and
//! goal labelled, heading ticks along the path (so that turns in place show as
//! fans), interrupt points coloured by level, the obstacles and (for planner
//! missions) the obstacle-free disks.
//!
//! Coordinates are in pixels with one decimal, and path points closer than
//! 0.75 px to the previous kept one are dropped, so a long mission stays a
//! small file. When the path has no extent in the plane (a model whose pose
//! does not move in x or in y, such as the frog of Ex. 6.2.1, in an empty
//! world), the picture plots the pose's coordinates against time instead.

use mdle_wire::doc::{Execution, GoalDoc, NodeKind, ObstacleDoc, Reason, WorldDoc};
use std::f64::consts::PI;
use std::fmt::Write;

/// Width of every picture, px.
pub const WIDTH: f64 = 800.0;
mod machines;
pub use machines::{machine_color, MACHINE_COLORS};

const LEFT: f64 = 70.0;
const RIGHT: f64 = 16.0;
const TOP: f64 = 16.0;
const BOTTOM: f64 = 44.0;
const LEGEND_ROW: f64 = 22.0;
const TOLERANCE_PX: f64 = 0.75;

const PATH: &str = "#1f6feb";
const START: &str = "#2a9d8f";
const END: &str = "#000";
const GOAL: &str = "#2a9d8f";
const OBSTACLE: &str = "#bbb";
const LEVEL_COLORS: [&str; 3] = ["#e76f00", "#d62828", "#7b2cbf"];

/// Draws `execution` in `world`, with the mission's goal disk when given.
pub fn render(world: &WorldDoc, execution: &Execution, goal: Option<&GoalDoc>) -> String {
    if !execution.machines.is_empty() {
        return machines::plane(world, execution);
    }
    let disks = disks(execution);
    if degenerate(world, execution, goal, &disks) {
        return time_plot(execution);
    }
    plane(world, execution, goal, &disks, false, &[])
}

/// Like [`render`], framed on the path (a bank entry's piece of its source
/// mission): the world around it is clipped, with a margin of a quarter of the
/// path's extent (at least 5 % of the world's); `marks` are drawn on the plot
/// (not on a picture against time).
pub fn render_focused(
    world: &WorldDoc,
    execution: &Execution,
    goal: Option<&GoalDoc>,
    marks: &[Mark],
) -> String {
    let disks = disks(execution);
    if degenerate(world, execution, goal, &disks) {
        return time_plot(execution);
    }
    plane(world, execution, goal, &disks, true, marks)
}

/// A small picture for lists (160 × 120): the path framed on itself, the
/// obstacles around it, start and end; no axes, legend or labels. A path
/// without extent in the plane (in an empty world) is drawn as x against time.
pub fn thumbnail(world: &WorldDoc, execution: &Execution) -> String {
    const TW: f64 = 160.0;
    const TH: f64 = 120.0;
    const M: f64 = 8.0;
    let time = degenerate(world, execution, None, &disks(execution));
    let pts: Vec<(f64, f64)> = execution
        .trajectory
        .iter()
        .filter(|r| r.iter().all(|v| v.is_finite()))
        .map(|r| if time { (r[0], r[1]) } else { (r[1], r[2]) })
        .collect();
    let mut s = format!(
        r##"<svg xmlns="http://www.w3.org/2000/svg" viewBox="0 0 {TW} {TH}" width="{TW}" height="{TH}"><rect width="100%" height="100%" fill="#fff"/>"##
    );
    if pts.is_empty() {
        s.push_str("</svg>\n");
        return s;
    }
    let (mut x0, mut y0, mut x1, mut y1) = (
        f64::INFINITY,
        f64::INFINITY,
        f64::NEG_INFINITY,
        f64::NEG_INFINITY,
    );
    for (x, y) in &pts {
        x0 = x0.min(*x);
        y0 = y0.min(*y);
        x1 = x1.max(*x);
        y1 = y1.max(*y);
    }
    let span = (x1 - x0).max(y1 - y0).max(1e-6);
    let m = if time {
        0.05 * span
    } else {
        0.25 * span.max(1.0)
    };
    let (x0, y0, x1, y1) = (x0 - m, y0 - m, x1 + m, y1 + m);
    let (kx, ky) = ((TW - 2.0 * M) / (x1 - x0), (TH - 2.0 * M) / (y1 - y0));
    let (kx, ky) = if time {
        (kx, ky)
    } else {
        (kx.min(ky), kx.min(ky))
    };
    let (cx, cy) = ((x0 + x1) / 2.0, (y0 + y1) / 2.0);
    let px = |x: f64| TW / 2.0 + (x - cx) * kx;
    let py = |y: f64| TH / 2.0 - (y - cy) * ky;
    if !time {
        for o in &world.obstacles {
            match o {
                ObstacleDoc::Segment { from, to } => {
                    let _ = write!(
                        s,
                        r##"<line x1="{:.1}" y1="{:.1}" x2="{:.1}" y2="{:.1}" stroke="#555" stroke-width="2"/>"##,
                        px(from[0]),
                        py(from[1]),
                        px(to[0]),
                        py(to[1])
                    );
                }
                ObstacleDoc::Circle { center, radius } => {
                    let _ = write!(
                        s,
                        r##"<circle cx="{:.1}" cy="{:.1}" r="{:.1}" fill="#bbb"/>"##,
                        px(center[0]),
                        py(center[1]),
                        radius * kx
                    );
                }
                ObstacleDoc::Polygon { points } => {
                    let p: Vec<String> = points
                        .iter()
                        .map(|p| format!("{:.1},{:.1}", px(p[0]), py(p[1])))
                        .collect();
                    let _ = write!(s, r##"<polygon points="{}" fill="#bbb"/>"##, p.join(" "));
                }
            }
        }
    }
    let mut d = String::new();
    let mut last = (f64::NAN, f64::NAN);
    for (i, (x, y)) in pts.iter().enumerate() {
        let p = (px(*x), py(*y));
        if i == 0 || (p.0 - last.0).hypot(p.1 - last.1) >= 1.0 {
            let _ = write!(
                d,
                "{}{:.1},{:.1}",
                if d.is_empty() { "" } else { " " },
                p.0,
                p.1
            );
            last = p;
        }
    }
    // Heading ticks where the heading turned by 30° (a turn in place is a fan).
    if !time {
        let mut ticks = String::new();
        let mut last: Option<f64> = None;
        for r in execution
            .trajectory
            .iter()
            .filter(|r| r.iter().all(|v| v.is_finite()))
        {
            if r[3] != 0.0
                && last.is_none_or(|t| crate::angle::diff(r[3], t) >= PI / 6.0)
                && ticks.len() < 4000
            {
                let (sn, c) = r[3].sin_cos();
                let _ = write!(
                    ticks,
                    "M{:.1} {:.1}l{:.1} {:.1}",
                    px(r[1]),
                    py(r[2]),
                    14.0 * c,
                    -14.0 * sn
                );
                last = Some(r[3]);
            }
        }
        if !ticks.is_empty() {
            let _ = write!(
                s,
                r##"<path d="{ticks}" stroke="#0b3d91" stroke-width="1.5" fill="none"/>"##
            );
        }
    }
    let (a, b) = (pts[0], pts[pts.len() - 1]);
    let _ = writeln!(
        s,
        r##"<polyline points="{d}" fill="none" stroke="{PATH}" stroke-width="2"/><circle cx="{:.1}" cy="{:.1}" r="4" fill="{START}"/><circle cx="{:.1}" cy="{:.1}" r="3.5" fill="{END}"/></svg>"##,
        px(a.0),
        py(a.1),
        px(b.0),
        py(b.1)
    );
    s
}

/// Whether the path has no extent in x or in y and nothing else is drawn in the plane.
fn degenerate(
    world: &WorldDoc,
    execution: &Execution,
    goal: Option<&GoalDoc>,
    disks: &[(f64, f64, f64)],
) -> bool {
    if execution.trajectory.len() < 2 || !world.obstacles.is_empty() || goal.is_some() {
        return false;
    }
    if !disks.is_empty() {
        return false;
    }
    let (mut x0, mut x1, mut y0, mut y1) = (
        f64::INFINITY,
        f64::NEG_INFINITY,
        f64::INFINITY,
        f64::NEG_INFINITY,
    );
    for r in &execution.trajectory {
        if r[1].is_finite() && r[2].is_finite() {
            x0 = x0.min(r[1]);
            x1 = x1.max(r[1]);
            y0 = y0.min(r[2]);
            y1 = y1.max(r[2]);
        }
    }
    let (sx, sy) = (x1 - x0, y1 - y0);
    if !(sx.is_finite() && sy.is_finite()) {
        return false;
    }
    let span = sx.max(sy);
    span > 0.0 && sx.min(sy) <= 1e-9 * span
}

/// 1, 2 or 5 times a power of ten, at least `raw`.
fn nice_step(raw: f64) -> f64 {
    if !(raw.is_finite() && raw > 0.0) {
        return 1.0;
    }
    let p = 10f64.powf(raw.log10().floor());
    for m in [1.0, 2.0, 5.0, 10.0] {
        if m * p >= raw * (1.0 - 1e-12) {
            return m * p;
        }
    }
    10.0 * p
}

/// A tick label: no float noise (`0.30000000000000004` → `0.3`).
fn label(v: f64, step: f64) -> String {
    let decimals = if step >= 1.0 {
        0
    } else {
        (-step.log10().floor()) as usize
    };
    let s = format!("{v:.decimals$}");
    if s.starts_with('-') && s[1..].chars().all(|c| c == '0' || c == '.') {
        s[1..].to_string()
    } else {
        s
    }
}

fn esc(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
}

/// Ticks from `lo` to `hi` with about `n` intervals.
fn ticks(lo: f64, hi: f64, n: f64) -> (f64, Vec<f64>) {
    let step = nice_step((hi - lo) / n);
    let mut out = Vec::new();
    let mut t = (lo / step).ceil() * step;
    while t <= hi + 1e-9 * step && out.len() < 100 {
        out.push(t);
        t += step;
    }
    (step, out)
}

/// A linear map from a data interval onto a pixel interval.
#[derive(Clone, Copy)]
struct Axis {
    d0: f64,
    p0: f64,
    k: f64,
}

impl Axis {
    fn px(&self, v: f64) -> f64 {
        self.p0 + (v - self.d0) * self.k
    }
}

/// The frame, ticks with labels and axis titles.
#[allow(clippy::too_many_arguments)]
fn axes(
    s: &mut String,
    ax: Axis,
    ay: Axis,
    (x0, x1): (f64, f64),
    (y0, y1): (f64, f64),
    (pw, ph): (f64, f64),
    (xt, yt): (&str, &str),
) {
    s.push_str(r##"<g class="axes" stroke="#57606a" fill="#1b1f24">"##);
    let _ = write!(
        s,
        r#"<rect x="{LEFT}" y="{TOP}" width="{pw:.1}" height="{ph:.1}" fill="none"/>"#
    );
    let (sx, xs) = ticks(x0, x1, (pw / 90.0).max(2.0));
    for t in xs {
        let p = ax.px(t);
        let _ = write!(
            s,
            r##"<line x1="{p:.1}" y1="{:.1}" x2="{p:.1}" y2="{:.1}"/><line x1="{p:.1}" y1="{TOP}" x2="{p:.1}" y2="{:.1}" stroke="#eaeef2"/><text x="{p:.1}" y="{:.1}" text-anchor="middle" stroke="none">{}</text>"##,
            TOP + ph,
            TOP + ph + 5.0,
            TOP + ph,
            TOP + ph + 18.0,
            label(t, sx)
        );
    }
    let (sy, ys) = ticks(y0, y1, (ph / 70.0).max(2.0));
    for t in ys {
        let p = ay.px(t);
        let _ = write!(
            s,
            r##"<line x1="{:.1}" y1="{p:.1}" x2="{LEFT}" y2="{p:.1}"/><line x1="{LEFT}" y1="{p:.1}" x2="{:.1}" y2="{p:.1}" stroke="#eaeef2"/><text x="{:.1}" y="{:.1}" text-anchor="end" stroke="none">{}</text>"##,
            LEFT - 5.0,
            LEFT + pw,
            LEFT - 8.0,
            p + 4.0,
            label(t, sy)
        );
    }
    let _ = write!(
        s,
        r#"<text x="{:.1}" y="{:.1}" text-anchor="middle" stroke="none">{}</text><text x="14" y="{:.1}" text-anchor="middle" stroke="none" transform="rotate(-90 14 {:.1})">{}</text></g>"#,
        LEFT + pw / 2.0,
        TOP + ph + 36.0,
        esc(xt),
        TOP + ph / 2.0,
        TOP + ph / 2.0,
        esc(yt)
    );
}

/// One legend entry: a swatch drawn by `mark` at (x, y) and its text.
struct Legend {
    items: Vec<(String, String)>,
}

impl Legend {
    fn new() -> Legend {
        Legend { items: Vec::new() }
    }

    /// `mark` is SVG drawn around (0, 0).
    /// One legend line per interrupt level that occurs, `suffix` after its name.
    fn interrupt_levels(&mut self, levels: &[bool; 3], suffix: &str) {
        for (i, used) in levels.iter().enumerate() {
            if *used {
                self.add(
                    format!(r#"<circle r="4.5" fill="{}"/>"#, LEVEL_COLORS[i]),
                    &format!("level-{i} interrupt{suffix}"),
                );
            }
        }
    }

    fn add(&mut self, mark: String, text: &str) {
        self.items.push((mark, text.to_string()));
    }

    /// Rows of entries under the plot, from `y`; returns the height used.
    fn draw(&self, s: &mut String, y: f64) -> f64 {
        let mut x = LEFT;
        let mut row = 0.0;
        s.push_str(r#"<g class="legend">"#);
        for (mark, text) in &self.items {
            let w = 30.0 + 8.0 * text.chars().count() as f64;
            if x + w > WIDTH - RIGHT && x > LEFT {
                x = LEFT;
                row += LEGEND_ROW;
            }
            let cy = y + row + LEGEND_ROW / 2.0;
            let _ = write!(
                s,
                r#"<g transform="translate({:.1} {cy:.1})">{mark}</g><text x="{:.1}" y="{:.1}">{}</text>"#,
                x + 8.0,
                x + 20.0,
                cy + 4.0,
                esc(text)
            );
            x += w + 10.0;
        }
        s.push_str("</g>");
        row + LEGEND_ROW
    }
}

fn header(s: &mut String, height: f64, title: &str) {
    let _ = write!(
        s,
        r##"<svg xmlns="http://www.w3.org/2000/svg" viewBox="0 0 {WIDTH} {height:.0}" width="{WIDTH}" height="{height:.0}" font-family="system-ui, sans-serif" font-size="14" role="img"><title>{}</title><rect width="100%" height="100%" fill="#fff"/>"##,
        esc(title)
    );
}

fn level_color(level: Option<u8>) -> &'static str {
    match level {
        Some(0) => LEVEL_COLORS[0],
        Some(1) => LEVEL_COLORS[1],
        _ => LEVEL_COLORS[2],
    }
}

/// The interrupt instants: where an atom, behavior or partial plan was interrupted.
fn interrupts(execution: &Execution) -> Vec<(f64, Option<u8>)> {
    execution
        .events
        .iter()
        .filter(|e| {
            matches!(e.reason, Reason::Interrupt | Reason::Inhibited)
                && !(e.kind == NodeKind::PartialPlan && e.level != Some(2))
        })
        .map(|e| (e.end, e.level))
        .collect()
}

/// A pose marked on a picture in the plane ([`render_focused`]): a ring, a
/// heading line when the pose has one, and a label.
#[derive(Clone, Debug, PartialEq)]
pub struct Mark {
    /// Where, in world units.
    pub x: f64,
    /// Where, in world units.
    pub y: f64,
    /// The heading, radians, if the pose has one.
    pub heading: Option<f64>,
    /// The label beside it.
    pub label: String,
    /// Its colour (CSS).
    pub color: String,
}

/// Where the picture in the plane sits: the world-to-pixel axes of its plot,
/// the plot's size, and the world range it shows.
struct Frame {
    ax: Axis,
    ay: Axis,
    /// Pixels per world unit (both axes).
    k: f64,
    /// The plot's width and height, px.
    size: (f64, f64),
    /// The world ranges shown along x and y.
    view: ((f64, f64), (f64, f64)),
}

impl Frame {
    fn px(&self, x: f64) -> f64 {
        self.ax.px(x)
    }

    fn py(&self, y: f64) -> f64 {
        self.ay.px(y)
    }
}

/// The smallest box holding the finite points of `pts`, if any.
fn bounds<'a>(pts: impl Iterator<Item = &'a (f64, f64)>) -> Option<(f64, f64, f64, f64)> {
    let (mut x0, mut y0, mut x1, mut y1) = (
        f64::INFINITY,
        f64::INFINITY,
        f64::NEG_INFINITY,
        f64::NEG_INFINITY,
    );
    for (x, y) in pts.filter(|(x, y)| x.is_finite() && y.is_finite()) {
        x0 = x0.min(*x);
        y0 = y0.min(*y);
        x1 = x1.max(*x);
        y1 = y1.max(*y);
    }
    x0.is_finite().then_some((x0, y0, x1, y1))
}

/// The frame of a picture in the plane: everything drawn in view (or, when
/// `focused`, the path with a margin), at one scale on both axes.
fn frame(
    world: &WorldDoc,
    execution: &Execution,
    goal: Option<&GoalDoc>,
    disks: &[(f64, f64, f64)],
    focused: bool,
) -> Frame {
    let mut pts: Vec<(f64, f64)> = execution.trajectory.iter().map(|r| (r[1], r[2])).collect();
    let path_len = pts.len();
    if let Some(g) = goal {
        pts.push((g.x - g.radius, g.y - g.radius));
        pts.push((g.x + g.radius, g.y + g.radius));
    }
    for o in &world.obstacles {
        match o {
            ObstacleDoc::Segment { from, to } => {
                pts.push((from[0], from[1]));
                pts.push((to[0], to[1]));
            }
            ObstacleDoc::Circle { center, radius } => {
                pts.push((center[0] - radius, center[1] - radius));
                pts.push((center[0] + radius, center[1] + radius));
            }
            ObstacleDoc::Polygon { points } => pts.extend(points.iter().map(|p| (p[0], p[1]))),
        }
    }
    for (x, y, r) in disks {
        pts.push((x - r, y - r));
        pts.push((x + r, y + r));
    }
    let (mut x0, mut y0, mut x1, mut y1) = bounds(pts.iter()).unwrap_or((-1.0, -1.0, 1.0, 1.0));
    if focused && path_len > 0 {
        let world_span = (x1 - x0).max(y1 - y0);
        if let Some((a0, b0, a1, b1)) = bounds(pts[..path_len].iter()) {
            let m = (0.25 * (a1 - a0).max(b1 - b0))
                .max(0.05 * world_span)
                .max(1e-3);
            (x0, y0, x1, y1) = (a0 - m, b0 - m, a1 + m, b1 + m);
        }
    }
    // At least a unit square, then 5 % of padding around.
    let span = (x1 - x0).max(y1 - y0).max(1e-6);
    let (cx, cy) = ((x0 + x1) / 2.0, (y0 + y1) / 2.0);
    let (hx, hy) = (
        ((x1 - x0).max(span * 0.05) / 2.0) * 1.05,
        ((y1 - y0).max(span * 0.05) / 2.0) * 1.05,
    );
    let (x0, x1, y0, y1) = (cx - hx, cx + hx, cy - hy, cy + hy);
    let pw = WIDTH - LEFT - RIGHT;
    let k = pw / (x1 - x0);
    let ph = ((y1 - y0) * k).clamp(160.0, 1200.0);
    let k = k.min(ph / (y1 - y0));
    // Centre the world in the plot area (equal scale on both axes).
    let ax = Axis {
        d0: (x0 + x1) / 2.0,
        p0: LEFT + pw / 2.0,
        k,
    };
    let ay = Axis {
        d0: (y0 + y1) / 2.0,
        p0: TOP + ph / 2.0,
        k: -k,
    };
    let view = (
        (ax.d0 - pw / 2.0 / k, ax.d0 + pw / 2.0 / k),
        (ay.d0 - ph / 2.0 / k, ay.d0 + ph / 2.0 / k),
    );
    Frame {
        ax,
        ay,
        k,
        size: (pw, ph),
        view,
    }
}

/// The obstacles of the world.
fn draw_obstacles(body: &mut String, f: &Frame, world: &WorldDoc, legend: &mut Legend) {
    if world.obstacles.is_empty() {
        return;
    }
    body.push_str(r##"<g class="obstacles" fill="#bbb" stroke="#555" stroke-width="1.5">"##);
    for o in &world.obstacles {
        match o {
            ObstacleDoc::Segment { from, to } => {
                let _ = write!(
                    body,
                    r#"<line x1="{:.1}" y1="{:.1}" x2="{:.1}" y2="{:.1}" stroke-width="3"/>"#,
                    f.px(from[0]),
                    f.py(from[1]),
                    f.px(to[0]),
                    f.py(to[1])
                );
            }
            ObstacleDoc::Circle { center, radius } => {
                let _ = write!(
                    body,
                    r#"<circle cx="{:.1}" cy="{:.1}" r="{:.1}"/>"#,
                    f.px(center[0]),
                    f.py(center[1]),
                    radius * f.k
                );
            }
            ObstacleDoc::Polygon { points } => {
                let p: Vec<String> = points
                    .iter()
                    .map(|p| format!("{:.1},{:.1}", f.px(p[0]), f.py(p[1])))
                    .collect();
                let _ = write!(body, r#"<polygon points="{}"/>"#, p.join(" "));
            }
        }
    }
    body.push_str("</g>");
    legend.add(
        format!(
            r##"<rect x="-6" y="-5" width="12" height="10" fill="{OBSTACLE}" stroke="#555"/>"##
        ),
        "obstacle",
    );
}

/// The obstacle-free disks a planner reported.
fn draw_disks(body: &mut String, f: &Frame, disks: &[(f64, f64, f64)], legend: &mut Legend) {
    if disks.is_empty() {
        return;
    }
    body.push_str(r##"<g class="disks" fill="none" stroke="#2a9d8f" stroke-dasharray="5 4">"##);
    for (x, y, r) in disks {
        let _ = write!(
            body,
            r#"<circle cx="{:.1}" cy="{:.1}" r="{:.1}"/>"#,
            f.px(*x),
            f.py(*y),
            r * f.k
        );
    }
    body.push_str("</g>");
    legend.add(
        r##"<circle r="5" fill="none" stroke="#2a9d8f" stroke-dasharray="3 2"/>"##.into(),
        "obstacle-free disk (PNMR)",
    );
}

/// The goal disk.
fn draw_goal(body: &mut String, f: &Frame, goal: Option<&GoalDoc>, legend: &mut Legend) {
    let Some(g) = goal else { return };
    let r = (g.radius * f.k).max(3.0);
    let _ = write!(
        body,
        r##"<g class="goal"><circle cx="{:.1}" cy="{:.1}" r="{:.1}" fill="{GOAL}" fill-opacity="0.25" stroke="{GOAL}"/><text x="{:.1}" y="{:.1}" text-anchor="middle" fill="#1b1f24" font-weight="600">goal</text></g>"##,
        f.px(g.x),
        f.py(g.y),
        r,
        f.px(g.x),
        f.py(g.y) - r - 4.0
    );
    legend.add(
        format!(r#"<circle r="5" fill="{GOAL}" fill-opacity="0.25" stroke="{GOAL}"/>"#),
        "goal",
    );
}

/// The path, without points closer than the tolerance to the last one kept;
/// returns the heading ticks, drawn last (over the start and end dots).
fn draw_path(body: &mut String, f: &Frame, tr: &[&[f64; 4]], legend: &mut Legend) -> String {
    if tr.is_empty() {
        return String::new();
    }
    let pixels: Vec<(f64, f64)> = tr.iter().map(|r| (f.px(r[1]), f.py(r[2]))).collect();
    let d = polyline(&pixels, true);
    let _ = write!(
        body,
        r#"<polyline class="path" points="{d}" fill="none" stroke="{PATH}" stroke-width="1.6" stroke-linejoin="round"/>"#
    );
    legend.add(
        format!(r#"<line x1="-7" y1="0" x2="7" y2="0" stroke="{PATH}" stroke-width="2"/>"#),
        "path",
    );
    heading_ticks(f, tr, legend)
}

/// The `points` of a polyline through `pixels`, without the points closer
/// than the tolerance to the last one kept (the first and last always kept;
/// with `no_repeat`, not the last when it equals the one kept before).
fn polyline(pixels: &[(f64, f64)], no_repeat: bool) -> String {
    let mut d = String::new();
    let mut last = (f64::NAN, f64::NAN);
    let n = pixels.len();
    for (i, p) in pixels.iter().copied().enumerate() {
        let keep = i == 0 || i + 1 == n || (p.0 - last.0).hypot(p.1 - last.1) >= TOLERANCE_PX;
        if keep && !(no_repeat && i + 1 == n && p == last) {
            let _ = write!(
                d,
                "{}{:.1},{:.1}",
                if d.is_empty() { "" } else { " " },
                p.0,
                p.1
            );
            last = p;
        }
    }
    d
}

/// Heading ticks: every 40 px along the path, and every 30° of turn (none
/// when the path has no heading).
fn heading_ticks(f: &Frame, tr: &[&[f64; 4]], legend: &mut Legend) -> String {
    if !tr.iter().any(|r| r[3] != 0.0) {
        return String::new();
    }
    let mut ticks = String::new();
    let mut n = 0;
    let mut last: Option<((f64, f64), f64)> = None;
    for r in tr {
        let p = (f.px(r[1]), f.py(r[2]));
        let th = r[3];
        let due = match last {
            None => true,
            Some((q, t)) => {
                (p.0 - q.0).hypot(p.1 - q.1) >= 40.0 || crate::angle::diff(th, t) >= PI / 6.0
            }
        };
        if due && th.is_finite() && n < 600 {
            let (s, c) = th.sin_cos();
            let _ = write!(
                ticks,
                "M{:.1} {:.1}l{:.1} {:.1}",
                p.0,
                p.1,
                18.0 * c,
                -18.0 * s
            );
            last = Some((p, th));
            n += 1;
        }
    }
    legend.add(
        r##"<path d="M-6 4l10 -8" stroke="#0b3d91" stroke-width="1.2"/>"##.into(),
        "heading (every 40 px or 30°)",
    );
    format!(
        r##"<path class="heading" d="{ticks}" stroke="#0b3d91" stroke-width="1.4" fill="none" stroke-linecap="round"/>"##
    )
}

/// The interrupt points, coloured by level, of both pictures: each at the
/// pixel `at(t, (x, y))` gives for the instant `t` and the position there;
/// `on` is appended to the legend's labels.
fn draw_interrupts(
    body: &mut String,
    execution: &Execution,
    at: impl Fn(f64, (f64, f64)) -> (f64, f64),
    legend: &mut Legend,
    on: &str,
) {
    let mut levels = [false; 3];
    body.push_str(r##"<g class="interrupts" stroke="#fff" stroke-width="1">"##);
    for (t, level) in interrupts(execution) {
        if let Some(pos) = position_at(execution, t) {
            let i = match level {
                Some(0) => 0,
                Some(1) => 1,
                _ => 2,
            };
            levels[i] = true;
            let (x, y) = at(t, pos);
            let _ = write!(
                body,
                r#"<circle cx="{x:.1}" cy="{y:.1}" r="4.5" fill="{}"/>"#,
                level_color(level)
            );
        }
    }
    body.push_str("</g>");
    legend.interrupt_levels(&levels, on);
}

/// The start and end of the path in the plane.
fn draw_endpoints(body: &mut String, f: &Frame, tr: &[&[f64; 4]], legend: &mut Legend) {
    let (Some(a), Some(b)) = (tr.first(), tr.last()) else {
        return;
    };
    let (sx, sy) = (f.px(a[1]), f.py(a[2]));
    let (ex, ey) = (f.px(b[1]), f.py(b[2]));
    let _ = write!(
        body,
        r##"<g class="endpoints" font-weight="600"><circle cx="{sx:.1}" cy="{sy:.1}" r="6" fill="{START}"/><text x="{:.1}" y="{:.1}" fill="{START}">start</text><circle cx="{ex:.1}" cy="{ey:.1}" r="5" fill="{END}"/><text x="{:.1}" y="{:.1}" fill="{END}">end</text></g>"##,
        sx + 8.0,
        sy - 8.0,
        ex + 8.0,
        ey + 16.0
    );
    legend.add(format!(r#"<circle r="5" fill="{START}"/>"#), "start");
    legend.add(format!(r#"<circle r="5" fill="{END}"/>"#), "end");
}

/// Poses marked on the plot: a ring, a heading line and a label each.
fn draw_marks(body: &mut String, f: &Frame, marks: &[Mark]) {
    for m in marks.iter().filter(|m| m.x.is_finite() && m.y.is_finite()) {
        let (x, y, color) = (f.px(m.x), f.py(m.y), &m.color);
        let _ = write!(
            body,
            r#"<g class="marked"><circle cx="{x:.1}" cy="{y:.1}" r="9" fill="none" stroke="{color}" stroke-width="2.5"/>"#
        );
        if let Some(th) = m.heading.filter(|t| t.is_finite()) {
            let _ = write!(
                body,
                r#"<line x1="{x:.1}" y1="{y:.1}" x2="{:.1}" y2="{:.1}" stroke="{color}" stroke-width="2.5"/>"#,
                x + 20.0 * th.cos(),
                y - 20.0 * th.sin()
            );
        }
        let _ = write!(
            body,
            r#"<text x="{:.1}" y="{:.1}" fill="{color}" font-weight="600" text-anchor="end">{}</text></g>"#,
            x - 12.0,
            y - 12.0,
            m.label.replace('&', "&amp;").replace('<', "&lt;")
        );
    }
}

/// The whole picture: its header, the plot's `body`, the legend below a
/// plot `ph` px high.
fn finish(title: &str, body: &str, legend: &Legend, ph: f64) -> String {
    let mut legend_svg = String::new();
    let lh = legend.draw(&mut legend_svg, TOP + ph + BOTTOM);
    let height = TOP + ph + BOTTOM + lh + 6.0;
    let mut s = String::new();
    header(&mut s, height, title);
    s.push_str(body);
    s.push_str(&legend_svg);
    s.push_str("</svg>\n");
    s
}

/// The axes of a picture in the plane and the opening of its plot, whose
/// `data-map` maps world to pixels (x0 px0 kx y0 py0 ky) for live drawing
/// by the pages.
fn open_plane(f: &Frame) -> String {
    let (pw, ph) = f.size;
    let mut body = String::new();
    axes(
        &mut body,
        f.ax,
        f.ay,
        f.view.0,
        f.view.1,
        (pw, ph),
        ("x (world units)", "y (world units)"),
    );
    let _ = write!(
        body,
        r#"<svg class="plot" x="{LEFT}" y="{TOP}" width="{pw:.1}" height="{ph:.1}" viewBox="{LEFT} {TOP} {pw:.1} {ph:.1}" overflow="hidden" data-map="{} {} {} {} {} {}">"#,
        f.ax.d0, f.ax.p0, f.ax.k, f.ay.d0, f.ay.p0, f.ay.k
    );
    body
}

/// The picture in the plane, one layer after another.
fn plane(
    world: &WorldDoc,
    execution: &Execution,
    goal: Option<&GoalDoc>,
    disks: &[(f64, f64, f64)],
    focused: bool,
    marks: &[Mark],
) -> String {
    let f = frame(world, execution, goal, disks, focused);
    let ph = f.size.1;
    let mut body = open_plane(&f);
    let mut legend = Legend::new();
    draw_obstacles(&mut body, &f, world, &mut legend);
    draw_disks(&mut body, &f, disks, &mut legend);
    draw_goal(&mut body, &f, goal, &mut legend);
    let tr: Vec<&[f64; 4]> = execution
        .trajectory
        .iter()
        .filter(|r| r[1].is_finite() && r[2].is_finite())
        .collect();
    let heading = draw_path(&mut body, &f, &tr, &mut legend);
    draw_interrupts(
        &mut body,
        execution,
        |_, (x, y)| (f.px(x), f.py(y)),
        &mut legend,
        "",
    );
    draw_endpoints(&mut body, &f, &tr, &mut legend);
    body.push_str(&heading);
    draw_marks(&mut body, &f, marks);
    body.push_str("</svg>");
    finish("Trajectory in the plane", &body, &legend, ph)
}

/// The pose's coordinates against time (for a path with no extent in the plane).
fn time_plot(execution: &Execution) -> String {
    let tr: Vec<&[f64; 4]> = execution
        .trajectory
        .iter()
        .filter(|r| r.iter().all(|v| v.is_finite()))
        .collect();
    let (t0, t1) = (
        tr.first().map_or(0.0, |r| r[0]),
        tr.last().map_or(1.0, |r| r[0]),
    );
    let t1 = t1.max(t0 + 1e-9);
    let series: Vec<(usize, &str, &str)> = [
        (1, "x", "#1f6feb"),
        (2, "y", "#e76f00"),
        (3, "θ", "#6a994e"),
    ]
    .into_iter()
    .filter(|(i, _, _)| {
        let first = tr.first().map_or(0.0, |r| r[*i]);
        *i == 1 || tr.iter().any(|r| r[*i] != first)
    })
    .collect();
    let (mut v0, mut v1) = (f64::INFINITY, f64::NEG_INFINITY);
    for r in &tr {
        for (i, _, _) in &series {
            v0 = v0.min(r[*i]);
            v1 = v1.max(r[*i]);
        }
    }
    if !v0.is_finite() {
        (v0, v1) = (-1.0, 1.0);
    }
    let pad = ((v1 - v0) * 0.05).max(1e-6);
    let (v0, v1) = (v0 - pad, v1 + pad);
    let pw = WIDTH - LEFT - RIGHT;
    let ph = 320.0;
    let ax = Axis {
        d0: t0,
        p0: LEFT,
        k: pw / (t1 - t0),
    };
    let ay = Axis {
        d0: v0,
        p0: TOP + ph,
        k: -ph / (v1 - v0),
    };
    let mut body = String::new();
    axes(
        &mut body,
        ax,
        ay,
        (t0, t1),
        (v0, v1),
        (pw, ph),
        ("t (s)", "state (world units, rad)"),
    );
    let mut legend = Legend::new();
    for (i, name, color) in &series {
        let pixels: Vec<(f64, f64)> = tr.iter().map(|r| (ax.px(r[0]), ay.px(r[*i]))).collect();
        let d = polyline(&pixels, false);
        let _ = write!(
            body,
            r#"<polyline class="path" points="{d}" fill="none" stroke="{color}" stroke-width="1.6"/>"#
        );
        legend.add(
            format!(r#"<line x1="-7" y1="0" x2="7" y2="0" stroke="{color}" stroke-width="2"/>"#),
            &format!("{name}(t)"),
        );
    }
    draw_interrupts(
        &mut body,
        execution,
        |t, (x, _)| (ax.px(t), ay.px(x)),
        &mut legend,
        " (on x)",
    );
    if let (Some(a), Some(b)) = (tr.first(), tr.last()) {
        let _ = write!(
            body,
            r##"<g class="endpoints" font-weight="600"><circle cx="{:.1}" cy="{:.1}" r="5" fill="{START}"/><text x="{:.1}" y="{:.1}" fill="{START}">start</text><circle cx="{:.1}" cy="{:.1}" r="5" fill="{END}"/><text x="{:.1}" y="{:.1}" fill="{END}" text-anchor="end">end</text></g>"##,
            ax.px(a[0]),
            ay.px(a[1]),
            ax.px(a[0]) + 8.0,
            ay.px(a[1]) - 8.0,
            ax.px(b[0]),
            ay.px(b[1]),
            ax.px(b[0]) - 8.0,
            ay.px(b[1]) - 8.0
        );
        legend.add(format!(r#"<circle r="5" fill="{START}"/>"#), "start");
        legend.add(format!(r#"<circle r="5" fill="{END}"/>"#), "end");
    }
    finish(
        "State against time (the path has no extent in the plane)",
        &body,
        &legend,
        ph,
    )
}

/// The pose sample at (or just before) time `t`.
fn position_at(execution: &Execution, t: f64) -> Option<(f64, f64)> {
    let tr = &execution.trajectory;
    let i = tr.partition_point(|r| r[0] <= t);
    let r = tr.get(i.checked_sub(1)?)?;
    Some((r[1], r[2]))
}

/// Obstacle-free disks `[x, y, r]` reported by a planner.
fn disks(execution: &Execution) -> Vec<(f64, f64, f64)> {
    execution
        .planner
        .iter()
        .flat_map(|p| p.disks.iter().map(|d| (d[0], d[1], d[2])))
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn execution(tr: Vec<[f64; 4]>) -> Execution {
        Execution {
            trajectory: tr,
            ..Execution::default()
        }
    }

    fn empty() -> WorldDoc {
        WorldDoc {
            name: "empty".into(),
            description: None,
            obstacles: vec![],
        }
    }

    #[test]
    fn axes_legend_labels_and_no_repeated_points() {
        // A turn in place (the same position 1000 times), then a straight line.
        let mut tr: Vec<[f64; 4]> = (0..1000)
            .map(|i| [i as f64 * 0.01, 0.0, 0.0, i as f64 * 0.0016])
            .collect();
        tr.extend((0..10_000).map(|i| [10.0 + i as f64 * 0.01, i as f64 * 0.01, 5.0, 1.6]));
        let world = WorldDoc {
            obstacles: vec![ObstacleDoc::Circle {
                center: [50.0, 20.0],
                radius: 5.0,
            }],
            ..empty()
        };
        let goal = GoalDoc {
            x: 100.0,
            y: 5.0,
            radius: 2.0,
        };
        let s = render(&world, &execution(tr), Some(&goal));
        for needle in [
            r#"class="axes""#,
            r#"class="legend""#,
            ">start<",
            ">end<",
            ">goal<",
            "x (world units)",
            r#"class="heading""#,
        ] {
            assert!(s.contains(needle), "missing {needle}");
        }
        // The turn in place shows as a fan of heading ticks at the same point.
        let heading = s.split(r#"class="heading" d=""#).nth(1).unwrap();
        assert!(heading.matches("M64.").count() + heading.matches('M').count() > 5);
        // 11 000 samples, but a few hundred points in the polyline.
        let path = s
            .split(r#"points=""#)
            .nth(1)
            .unwrap()
            .split('"')
            .next()
            .unwrap();
        let n = path.split(' ').count();
        assert!(n < 1000, "{n} points");
        let mut pts: Vec<&str> = path.split(' ').collect();
        let before = pts.len();
        pts.dedup();
        assert_eq!(pts.len(), before, "no repeated consecutive points");
        assert!(s.len() < 40_000, "{} bytes", s.len());
    }

    #[test]
    fn a_path_without_extent_in_the_plane_is_plotted_against_time() {
        let tr: Vec<[f64; 4]> = (0..100)
            .map(|i| [i as f64, (i as f64).min(30.0), 0.0, 0.0])
            .collect();
        let s = render(&empty(), &execution(tr), None);
        assert!(s.contains("t (s)") && s.contains("x(t)"), "{s}");
        assert!(!s.contains("y(t)"), "y is constant: not drawn");
    }

    #[test]
    fn tick_labels_have_no_float_noise() {
        assert_eq!(nice_step(0.27), 0.5);
        assert_eq!(nice_step(130.0), 200.0);
        assert_eq!(label(0.30000000000000004, 0.1), "0.3");
        assert_eq!(label(-0.0, 1.0), "0");
    }
}
