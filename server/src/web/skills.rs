//! The bank pages' view of skills (docs/bank.md, "Skills"): the skills of a
//! page grouped by what they do, with their use and gain, and a skill's
//! situation as a polar plot of the ring's readings with the goal's bearing.

use maud::{html, Markup, PreEscaped};
use mdle_wire::api::BankEntry;
use mdle_wire::skill::{parse_layout, Situation};
use std::collections::BTreeMap;
use std::fmt::Write;

/// What a skill's name says it does: its name without the side and size
/// (`escape-pocket`, `follow-wall`, `pass-gap`, `detour`).
pub fn skill_kind(name: &str) -> String {
    name.split('-').take(2).collect::<Vec<_>>().join("-")
}

/// The skills among `items` grouped by what they do: count, retired, uses,
/// mean measured gain. Empty when the page holds no skill.
pub fn skill_groups(items: &[BankEntry]) -> Markup {
    #[derive(Default)]
    struct Group {
        count: usize,
        retired: usize,
        used: i64,
        gains: Vec<f64>,
        ids: Vec<i64>,
    }
    let mut groups: BTreeMap<String, Group> = BTreeMap::new();
    for e in items.iter().filter(|e| e.situation.is_some()) {
        let g = groups.entry(skill_kind(&e.name)).or_default();
        g.count += 1;
        g.retired += usize::from(e.retired);
        g.used += e.times_used;
        g.gains.extend(e.gain);
        g.ids.push(e.id);
    }
    if groups.is_empty() {
        return html! {};
    }
    html! {
        div.scroll {
            table.cards #skill-groups {
                caption.muted { "Skills on this page, by what they do" }
                thead { tr {
                    th scope="col" { "Skill" }
                    th.num scope="col" { "Entries" }
                    th.num scope="col" { "Retired" }
                    th.num scope="col" { "Used" }
                    th.num scope="col" { "Mean gain (Θ)" }
                    th scope="col" { "Entries" }
                } }
                tbody {
                    @for (name, g) in &groups {
                        tr {
                            td data-label="Skill" { (name) }
                            td.num data-label="Entries" { (g.count) }
                            td.num data-label="Retired" { (g.retired) }
                            td.num data-label="Used" { (g.used) }
                            td.num data-label="Mean gain" {
                                @if g.gains.is_empty() { "–" } @else {
                                    (format!("{:.1}", g.gains.iter().sum::<f64>() / g.gains.len() as f64))
                                }
                            }
                            td data-label="Entries" {
                                @for id in &g.ids { a href=(format!("/bank/{id}")) { "#" (id) } " " }
                            }
                        }
                    }
                }
            }
        }
    }
}

/// The situation as an SVG polar plot: the range circle, each ray's
/// reading (a spoke to its hit, the hits joined), the heading (up) and the
/// goal's bearing with its distance.
pub fn situation_svg(s: &Situation) -> String {
    let (n, range) = parse_layout(&s.layout).unwrap_or((s.readings.len().max(1), 1.0));
    let (c, r) = (110.0, 90.0);
    // Heading up, left of the heading to the left of the picture.
    let at = |a: f64, d: f64| {
        let k = r * (d.min(range) / range);
        (c - k * a.sin(), c - k * a.cos())
    };
    let mut out = String::new();
    let _ = write!(
        out,
        "<svg xmlns=\"http://www.w3.org/2000/svg\" viewBox=\"0 0 220 240\" width=\"220\" height=\"240\" role=\"img\" aria-label=\"situation: ring readings and goal bearing\">\
         <circle cx=\"{c}\" cy=\"{c}\" r=\"{r}\" fill=\"none\" stroke=\"#999\" stroke-dasharray=\"3 3\"/>"
    );
    let mut poly = String::new();
    for (k, d) in s.readings.iter().enumerate().take(n) {
        let a = std::f64::consts::TAU * k as f64 / n as f64;
        let (x, y) = at(a, *d);
        let _ = write!(
            out,
            "<line x1=\"{c}\" y1=\"{c}\" x2=\"{x:.1}\" y2=\"{y:.1}\" stroke=\"#7aa\" stroke-width=\"1\"/>"
        );
        let _ = write!(poly, "{x:.1},{y:.1} ");
    }
    let _ = write!(
        out,
        "<polygon points=\"{poly}\" fill=\"#7aa3\" stroke=\"#277\" stroke-width=\"1.5\"/>\
         <line x1=\"{c}\" y1=\"{c}\" x2=\"{c}\" y2=\"{:.1}\" stroke=\"#000\" stroke-width=\"2\"/>",
        c - 30.0
    );
    let (gx, gy) = at(s.goal_bearing, range);
    let _ = write!(
        out,
        "<line x1=\"{c}\" y1=\"{c}\" x2=\"{gx:.1}\" y2=\"{gy:.1}\" stroke=\"#c60\" stroke-width=\"2\" stroke-dasharray=\"6 3\"/>\
         <circle cx=\"{gx:.1}\" cy=\"{gy:.1}\" r=\"4\" fill=\"#c60\"/>\
         <text x=\"110\" y=\"225\" text-anchor=\"middle\" font-size=\"11\">goal {:.0}° {}, {:.1} away; range {range}</text></svg>",
        s.goal_bearing.to_degrees().abs(),
        if s.goal_bearing >= 0.0 { "left" } else { "right" },
        s.goal_distance
    );
    out
}

/// The entry page's figure of a skill's situation.
pub fn situation_figure(s: &Situation) -> Markup {
    html! {
        section aria-labelledby="situation-h" {
            h2 #situation-h { "Situation" }
            figure.picture #situation {
                (PreEscaped(situation_svg(s)))
                figcaption {
                    "What the ring (" (s.layout) ") read where the skill began, heading up: each ray's reading, "
                    "the goal's bearing dashed."
                }
            }
        }
    }
}
