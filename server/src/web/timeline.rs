//! A mission's event timeline as SVG: one lane per interrupt level (0, 1, 2)
//! and one for stops without a level, each node a bar from its start to its
//! end, coloured by its reason, with its name and reason as a tooltip.

use mdle_wire::doc::{Event, Reason};
use std::fmt::Write;

const W: f64 = 900.0;
const LEFT: f64 = 90.0;
const RIGHT: f64 = 20.0;
const LANE: f64 = 34.0;
const TOP: f64 = 10.0;
/// At most this many bars (the page stays small for missions of 50 000 events).
const MAX_BARS: usize = 3000;

/// The colour of a reason (interrupts by level as in the trajectory pictures).
pub fn color(reason: Reason, level: Option<u8>) -> &'static str {
    match (reason, level) {
        (Reason::Interrupt | Reason::Inhibited, Some(0)) => "#e76f00",
        (Reason::Interrupt | Reason::Inhibited, Some(1)) => "#d62828",
        (Reason::Interrupt | Reason::Inhibited, _) => "#7b2cbf",
        (Reason::Timer, _) => "#1f6feb",
        (Reason::Goal, _) => "#2a9d8f",
        (Reason::Collision, _) => "#000000",
        _ => "#8c959f",
    }
}

fn esc(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
        .replace('"', "&quot;")
}

/// The timeline of `events` over `[0, horizon]`.
pub fn render(events: &[Event], horizon: f64) -> String {
    // Replays of bank entries start late: the axis still begins at 0 (or earlier).
    let first = events.iter().map(|e| e.start).fold(f64::INFINITY, f64::min);
    let t0 = if first.is_finite() {
        first.min(0.0)
    } else {
        0.0
    };
    let t1 = events
        .iter()
        .map(|e| e.end)
        .fold(horizon, f64::max)
        .max(t0 + 1e-9);
    let lanes = ["level 0", "level 1", "level 2", "no level"];
    let h = TOP + LANE * lanes.len() as f64 + 70.0;
    let x = |t: f64| LEFT + (t - t0) / (t1 - t0) * (W - LEFT - RIGHT);
    let mut s = String::new();
    let _ = write!(
        s,
        r##"<svg xmlns="http://www.w3.org/2000/svg" viewBox="0 0 {W} {h}" role="img" aria-labelledby="tl-title"><title id="tl-title">Event timeline: one lane per interrupt level</title><style>text{{font:12px system-ui,sans-serif;fill:#1b1f24}}</style>"##
    );
    for (i, name) in lanes.iter().enumerate() {
        let y = TOP + LANE * i as f64;
        let _ = write!(
            s,
            r##"<rect x="{LEFT}" y="{y}" width="{}" height="{}" fill="{}"/><text x="6" y="{}">{name}</text>"##,
            W - LEFT - RIGHT,
            LANE - 4.0,
            if i % 2 == 0 { "#f6f8fa" } else { "#ffffff" },
            y + LANE / 2.0 + 2.0
        );
    }
    // Time axis.
    let axis_y = TOP + LANE * lanes.len() as f64;
    let step = nice_step((t1 - t0) / 8.0);
    let _ = write!(
        s,
        r##"<line x1="{LEFT}" y1="{axis_y}" x2="{}" y2="{axis_y}" stroke="#57606a"/>"##,
        W - RIGHT
    );
    let mut t = (t0 / step).ceil() * step;
    while t <= t1 + 1e-9 * step {
        let xt = x(t);
        let _ = write!(
            s,
            r##"<line x1="{xt:.1}" y1="{axis_y}" x2="{xt:.1}" y2="{}" stroke="#57606a"/><text x="{xt:.1}" y="{}" text-anchor="middle">{}</text>"##,
            axis_y + 5.0,
            axis_y + 18.0,
            super::num(t)
        );
        t += step;
    }
    let _ = write!(
        s,
        r##"<text x="{}" y="{}" text-anchor="end">t (s)</text>"##,
        LEFT - 12.0,
        axis_y + 18.0
    );
    // Nodes: atoms thin on top, behaviors and partial plans thicker below them.
    // A very long mission: its behaviors and partial plans, and the first atoms.
    let mut atoms_left = MAX_BARS.saturating_sub(
        events
            .iter()
            .filter(|e| e.kind != mdle_wire::doc::NodeKind::Atom)
            .count(),
    );
    let mut cut = 0;
    for e in events {
        if e.kind == mdle_wire::doc::NodeKind::Atom {
            if atoms_left == 0 {
                cut += 1;
                continue;
            }
            atoms_left -= 1;
        }
        let lane = match e.level {
            Some(l @ 0..=2) => l as usize,
            _ => 3,
        };
        let (dy, hh) = match e.kind {
            mdle_wire::doc::NodeKind::Atom => (4.0, 8.0),
            mdle_wire::doc::NodeKind::Behavior => (13.0, 7.0),
            mdle_wire::doc::NodeKind::PartialPlan => (21.0, 6.0),
        };
        let y = TOP + LANE * lane as f64 + dy;
        let (xa, xb) = (x(e.start), x(e.end));
        let kind = e.kind.as_str();
        let _ = write!(
            s,
            r##"<rect x="{xa:.1}" y="{y}" width="{:.1}" height="{hh}" fill="{}"><title>{} {}: {} at t = {}{}</title></rect>"##,
            (xb - xa).max(1.5),
            color(e.reason, e.level),
            kind,
            esc(&e.name),
            e.reason.as_str(),
            super::num(e.end),
            e.level.map(|l| format!(", level {l}")).unwrap_or_default()
        );
    }
    // Legend: colours by reason; in each lane atoms on top, then behaviors, then partial plans.
    let items = [
        ("#e76f00", "level-0 interrupt"),
        ("#d62828", "level-1 interrupt"),
        ("#7b2cbf", "level-2 interrupt"),
        ("#1f6feb", "timer"),
        ("#2a9d8f", "goal"),
        ("#000000", "collision"),
        ("#8c959f", "other (completed, parent, …)"),
    ];
    let ly = axis_y + 40.0;
    let mut lx = LEFT;
    s.push_str(r#"<g class="legend">"#);
    for (c, t) in items {
        let _ = write!(
            s,
            r##"<rect x="{lx:.1}" y="{}" width="12" height="10" fill="{c}"/><text x="{:.1}" y="{}">{t}</text>"##,
            ly - 9.0,
            lx + 16.0,
            ly
        );
        lx += 26.0 + 6.6 * t.chars().count() as f64;
    }
    s.push_str("</g>");
    if cut > 0 {
        let _ = write!(
            s,
            r##"<text x="{LEFT}" y="{}">{cut} later atoms not drawn (see the table)</text>"##,
            h - 4.0
        );
    }
    s.push_str("</svg>");
    s
}

/// 1, 2 or 5 times a power of ten, at least `raw`.
pub fn nice_step(raw: f64) -> f64 {
    if !(raw.is_finite() && raw > 0.0) {
        return 1.0;
    }
    let p = 10f64.powf(raw.log10().floor());
    for m in [1.0, 2.0, 5.0, 10.0] {
        if m * p >= raw {
            return m * p;
        }
    }
    10.0 * p
}
