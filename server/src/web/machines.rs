//! A mission with `machines` on its page (§6.3): one row per machine in its
//! picture's colour (the legend of the SVG names the same colours), its
//! outcome, measures and final state, and one event timeline per machine;
//! and the attribute by which the live picture moves every machine.

use super::{inline_svg, num, timeline, vector};
use crate::engine::svg::machine_color;
use maud::{html, Markup};
use mdle_wire::api::MissionResult;
use mdle_wire::doc::MissionDoc;

/// The machines' section of a mission page (nothing for a single robot).
pub fn section(r: &MissionResult, horizon: f64) -> Markup {
    let Some(docs) = r.document.machines.as_deref() else {
        return html! {};
    };
    html! {
        section.machines aria-labelledby="machines-h" {
            h2 #machines-h { "Machines" }
            div.scroll { table #machines {
                thead { tr {
                    th scope="col" { "Machine" } th scope="col" { "Outcome" } th.num scope="col" { "Θ" }
                    th.num scope="col" { "T" } th.num scope="col" { "|Γ|" } th.num scope="col" { "Switches" }
                    th.num scope="col" { "Plan ended" } th scope="col" { "Final state" }
                } }
                tbody { @for (k, d) in docs.iter().enumerate() {
                    @let m = r.machines.iter().find(|m| m.name == d.name);
                    tr data-machine=(d.name) {
                        td { span.swatch style=(format!("display:inline-block;width:1em;height:1em;vertical-align:middle;background:{}", machine_color(k))) {} " " (d.name) }
                        @if let Some(m) = m {
                            td { (m.outcome.map(|o| o.as_str()).unwrap_or_default()) }
                            td.num { (num(m.performance.theta)) } td.num { (num(m.performance.duration)) }
                            td.num { (m.performance.length) } td.num { (m.performance.switches) }
                            td.num { (num(m.final_time)) } td { (vector(&m.final_state)) }
                        } @else {
                            td colspan="7" { "running…" }
                        }
                    }
                } }
            } }
            @for m in &r.machines {
                h3 { "Timeline of " (m.name) }
                (inline_svg(&timeline::render(&m.events, horizon)))
            }
        }
    }
}

/// `data-machines` of the live picture: `name color x y θ` per machine
/// (θ's index -1 without a heading), `;`-separated; none when a machine's
/// model is custom (its pose indices are not known to the page).
pub fn live_poses(doc: &MissionDoc) -> Option<String> {
    let machines = doc.machines.as_deref()?;
    let mut out = Vec::new();
    for (k, m) in machines.iter().enumerate() {
        let (x, y, th) = m.robot.model.named()?.pose();
        let th = th.map_or(-1, |t| t as i64);
        out.push(format!("{} {} {x} {y} {th}", m.name, machine_color(k)));
    }
    Some(out.join(";"))
}
