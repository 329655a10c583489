//! The picture of a mission with `machines` (§6.3): every machine's path in
//! its own colour, its start and end labelled with its name, its interrupt
//! points, and a legend naming each machine.

use super::{draw_obstacles, esc, finish, frame, open_plane, polyline, Legend};
use mdle_wire::doc::{Execution, Reason, WorldDoc};
use std::fmt::Write;

/// One colour per machine (the colour-blind-safe Okabe–Ito order, repeated
/// beyond eight machines).
pub const MACHINE_COLORS: [&str; 8] = [
    "#0072b2", "#d55e00", "#009e73", "#cc79a7", "#e69f00", "#56b4e9", "#000000", "#f0e442",
];

/// The colour of machine `k` (its index in `machines`).
pub fn machine_color(k: usize) -> &'static str {
    MACHINE_COLORS[k % MACHINE_COLORS.len()]
}

/// The plane picture of every machine's trajectory.
pub(super) fn plane(world: &WorldDoc, execution: &Execution) -> String {
    // Framed on every machine's samples together.
    let all = Execution {
        trajectory: execution
            .machines
            .iter()
            .flat_map(|m| m.trajectory.iter().copied())
            .collect(),
        ..Default::default()
    };
    let f = frame(world, &all, None, &[], false);
    let mut body = open_plane(&f);
    let mut legend = Legend::new();
    draw_obstacles(&mut body, &f, world, &mut legend);
    for (k, m) in execution.machines.iter().enumerate() {
        let color = machine_color(k);
        let tr: Vec<&[f64; 4]> = m
            .trajectory
            .iter()
            .filter(|r| r[1].is_finite() && r[2].is_finite())
            .collect();
        let pixels: Vec<(f64, f64)> = tr.iter().map(|r| (f.px(r[1]), f.py(r[2]))).collect();
        let name = esc(&m.name);
        let _ = write!(
            body,
            r#"<g class="machine" data-machine="{name}" data-color="{color}"><polyline class="path" points="{}" fill="none" stroke="{color}" stroke-width="1.8" stroke-linejoin="round"/>"#,
            polyline(&pixels, true)
        );
        // Interrupt points: where its nodes ended by an interrupt (the sample
        // kept at that instant: event instants are always sampled).
        for e in m.events.iter().filter(|e| e.reason == Reason::Interrupt) {
            let nearest = tr
                .iter()
                .min_by(|a, b| (a[0] - e.end).abs().total_cmp(&(b[0] - e.end).abs()));
            if let Some(r) = nearest {
                let _ = write!(
                    body,
                    r#"<circle class="interrupt" cx="{:.1}" cy="{:.1}" r="3.5" fill="none" stroke="{color}" stroke-width="1.5"/>"#,
                    f.px(r[1]),
                    f.py(r[2])
                );
            }
        }
        if let (Some(a), Some(b)) = (pixels.first(), pixels.last()) {
            let _ = write!(
                body,
                r#"<circle cx="{:.1}" cy="{:.1}" r="5" fill="{color}"/><text x="{:.1}" y="{:.1}" fill="{color}" font-weight="600">{name} start</text><rect x="{:.1}" y="{:.1}" width="8" height="8" fill="{color}"/><text x="{:.1}" y="{:.1}" fill="{color}" font-weight="600">{name} end</text>"#,
                a.0,
                a.1,
                a.0 + 8.0,
                a.1 - 8.0,
                b.0 - 4.0,
                b.1 - 4.0,
                b.0 + 8.0,
                b.1 + 16.0
            );
        }
        body.push_str("</g>");
        legend.add(
            format!(r#"<line x1="-7" y1="0" x2="7" y2="0" stroke="{color}" stroke-width="3"/>"#),
            &format!("machine {}", m.name),
        );
    }
    legend.add(
        r##"<circle r="3.5" fill="none" stroke="#555" stroke-width="1.5"/>"##.to_string(),
        "interrupt",
    );
    body.push_str("</svg>");
    finish(
        "Trajectories of the machines in the plane",
        &body,
        &legend,
        f.size.1,
    )
}
