//! Pictures of executions: the world, the path, the interrupt points and (for
//! planner missions) the obstacle-free disks, as SVG (cf. Fig. 6.1, 6.2, 6.8).

use mdle_wire::doc::{Execution, GoalDoc, NodeKind, ObstacleDoc, Reason, WorldDoc};
use std::fmt::Write;

/// Draws `execution` in `world`: obstacles in grey, the path in blue, level-0
/// interrupt points in orange, level-1 in red, level-2 in purple, the start as
/// a green dot, the end as a black one, obstacle-free disks dashed, the
/// mission's goal disk (when given) in green.
pub fn render(world: &WorldDoc, execution: &Execution, goal: Option<&GoalDoc>) -> String {
    let mut pts: Vec<(f64, f64)> = execution.trajectory.iter().map(|r| (r[1], r[2])).collect();
    if let Some(g) = goal {
        pts.push((g.x - g.radius, g.y - g.radius));
        pts.push((g.x + g.radius, g.y + g.radius));
    }
    let disks = disks(execution);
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
    for (x, y, r) in &disks {
        pts.push((x - r, y - r));
        pts.push((x + r, y + r));
    }
    let finite = pts.iter().filter(|(x, y)| x.is_finite() && y.is_finite());
    let (mut x0, mut y0, mut x1, mut y1) = (
        f64::INFINITY,
        f64::INFINITY,
        f64::NEG_INFINITY,
        f64::NEG_INFINITY,
    );
    for (x, y) in finite {
        x0 = x0.min(*x);
        y0 = y0.min(*y);
        x1 = x1.max(*x);
        y1 = y1.max(*y);
    }
    if !x0.is_finite() {
        (x0, y0, x1, y1) = (-1.0, -1.0, 1.0, 1.0);
    }
    let span = (x1 - x0).max(y1 - y0).max(1e-6);
    let pad = 0.05 * span;
    let (vx, vy, vw, vh) = (
        x0 - pad,
        -(y1 + pad),
        (x1 - x0) + 2.0 * pad,
        (y1 - y0) + 2.0 * pad,
    );
    let stroke = span / 400.0;
    let mut s = String::new();
    let _ = write!(
        s,
        r#"<svg xmlns="http://www.w3.org/2000/svg" viewBox="{vx} {vy} {vw} {vh}" width="800" height="{}">"#,
        (800.0 * vh / vw).round().clamp(100.0, 4000.0)
    );
    let _ = write!(
        s,
        r#"<g transform="scale(1,-1)" fill="none" stroke-width="{stroke}">"#
    );
    for o in &world.obstacles {
        match o {
            ObstacleDoc::Segment { from, to } => {
                let _ = write!(
                    s,
                    r##"<line x1="{}" y1="{}" x2="{}" y2="{}" stroke="#555" stroke-width="{}"/>"##,
                    from[0],
                    from[1],
                    to[0],
                    to[1],
                    2.0 * stroke
                );
            }
            ObstacleDoc::Circle { center, radius } => {
                let _ = write!(
                    s,
                    r##"<circle cx="{}" cy="{}" r="{}" fill="#bbb" stroke="#555"/>"##,
                    center[0], center[1], radius
                );
            }
            ObstacleDoc::Polygon { points } => {
                let p: Vec<String> = points
                    .iter()
                    .map(|p| format!("{},{}", p[0], p[1]))
                    .collect();
                let _ = write!(
                    s,
                    r##"<polygon points="{}" fill="#bbb" stroke="#555"/>"##,
                    p.join(" ")
                );
            }
        }
    }
    for (x, y, r) in &disks {
        let _ = write!(
            s,
            r##"<circle cx="{x}" cy="{y}" r="{r}" stroke="#2a9d8f" stroke-dasharray="{} {}"/>"##,
            4.0 * stroke,
            3.0 * stroke
        );
    }
    if let Some(g) = goal {
        let _ = write!(
            s,
            r##"<circle cx="{}" cy="{}" r="{}" fill="#2a9d8f" fill-opacity="0.25" stroke="#2a9d8f"/>"##,
            g.x, g.y, g.radius
        );
    }
    if !execution.trajectory.is_empty() {
        let p: Vec<String> = execution
            .trajectory
            .iter()
            .filter(|r| r[1].is_finite() && r[2].is_finite())
            .map(|r| format!("{:.6},{:.6}", r[1], r[2]))
            .collect();
        let _ = write!(
            s,
            r##"<polyline points="{}" stroke="#1f6feb"/>"##,
            p.join(" ")
        );
    }
    // Interrupt points: where an atom, behavior or partial plan was interrupted.
    for e in &execution.events {
        if !matches!(e.reason, Reason::Interrupt | Reason::Inhibited)
            || e.kind == NodeKind::PartialPlan && e.level != Some(2)
        {
            continue;
        }
        if let Some((x, y)) = position_at(execution, e.end) {
            let color = match e.level {
                Some(0) => "#f4a261",
                Some(1) => "#e63946",
                _ => "#7b2cbf",
            };
            let _ = write!(
                s,
                r##"<circle cx="{x}" cy="{y}" r="{}" fill="{color}" stroke="none"/>"##,
                3.0 * stroke
            );
        }
    }
    if let (Some(a), Some(b)) = (execution.trajectory.first(), execution.trajectory.last()) {
        let _ = write!(
            s,
            r##"<circle cx="{}" cy="{}" r="{}" fill="#2a9d8f" stroke="none"/>"##,
            a[1],
            a[2],
            5.0 * stroke
        );
        let _ = write!(
            s,
            r##"<circle cx="{}" cy="{}" r="{}" fill="#000" stroke="none"/>"##,
            b[1],
            b[2],
            4.0 * stroke
        );
    }
    s.push_str("</g></svg>\n");
    s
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
