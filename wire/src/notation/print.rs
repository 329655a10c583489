//! The printer: a document in the paper's notation (docs/notation.md).
//!
//! Stable and exact: numbers print in their shortest form that reads back as
//! the same `f64`, expressions print as written (quoted only when the bare
//! form would read back differently), absent optional fields print as `_`.
//! Whatever it prints, [`super::parse`] reads back into the same document.

use crate::doc::{
    AlphabetDoc, AtomDoc, BankBody, BankMode, BehaviorDoc, BehaviorItem, CivDoc, ExprSrc, GoalDoc,
    MissionDoc, ModelDoc, ObstacleDoc, PartialPlanDoc, PartialPlanItem, PlannerDoc, RobotDoc,
    ScaledAtomDoc, SensorDoc, WorldDoc,
};

/// A number, exactly: the shortest decimal that reads back as the same `f64`
/// (`100`, `0.5`, `-0.017453292519943295`, `1e-9`); `inf`, `-inf`, `NaN` for
/// the values JSON cannot hold.
pub fn number(v: f64) -> String {
    if v.is_nan() {
        "NaN".into()
    } else if v.is_infinite() {
        if v > 0.0 { "inf" } else { "-inf" }.into()
    } else if v == v.trunc() && v.abs() < 1e15 {
        // Integral: no `.0`; `-0` keeps its sign so that it reads back bit for bit.
        if v == 0.0 && v.is_sign_negative() {
            "-0".into()
        } else {
            format!("{}", v as i64)
        }
    } else {
        // Debug is the shortest round-trip form, with an exponent when large or small.
        format!("{v:?}")
    }
}

/// Whether `s` reads back as a number literal (then a text expression must be quoted).
pub(super) fn looks_numeric(s: &str) -> bool {
    super::parse::number_literal(s).is_some()
}

/// A JSON string literal (the notation's quoted strings use JSON's escapes).
pub(super) fn quoted(s: &str) -> String {
    serde_json::to_string(s).unwrap_or_else(|_| "\"\"".into())
}

/// A name: bare when it is a plain name (`[A-Za-z_][A-Za-z0-9_.-]*`, not `_`), else quoted.
pub fn name(s: &str) -> String {
    if super::parse::is_bare_name(s) {
        s.to_string()
    } else {
        quoted(s)
    }
}

/// Whether the text of an expression reads back unchanged when printed bare:
/// no quotes, comments or line breaks, balanced brackets with no comma at
/// depth 0, no surrounding space, and not a literal of another kind.
fn bare_expr_ok(s: &str) -> bool {
    if s.is_empty() || s.trim() != s || s == "_" || looks_numeric(s) {
        return false;
    }
    if s.starts_with('@') || s.starts_with('"') || s.starts_with("_ ") || s.starts_with("_\t") {
        return false;
    }
    let mut depth: i64 = 0;
    for c in s.chars() {
        match c {
            '"' | '#' | ':' => return false,
            c if c.is_control() => return false,
            '(' | '[' => depth += 1,
            ')' | ']' => {
                depth -= 1;
                if depth < 0 {
                    return false;
                }
            }
            ',' if depth == 0 => return false,
            _ => {}
        }
    }
    depth == 0
}

/// An expression: a number literal for a JSON number, `@true`/`@false` for a
/// JSON boolean, the text as written for an expression string (quoted when the
/// bare text would read back as something else).
pub fn expr(e: &ExprSrc) -> String {
    match e {
        ExprSrc::Number(v) => number(*v),
        ExprSrc::Bool(b) => format!("@{b}"),
        ExprSrc::Text(s) if bare_expr_ok(s) => s.clone(),
        ExprSrc::Text(s) => quoted(s),
    }
}

fn opt_expr(x: &Option<ExprSrc>) -> String {
    x.as_ref().map_or_else(|| "_".into(), expr)
}

fn opt_number(x: Option<f64>) -> String {
    x.map_or_else(|| "_".into(), number)
}

/// A tuple `(a, b, …)`: always parenthesized, even with one entry.
fn tuple<T>(items: &[T], f: impl Fn(&T) -> String) -> String {
    let parts: Vec<String> = items.iter().map(f).collect();
    format!("({})", parts.join(", "))
}

fn described(mut s: String, d: &Option<String>) -> String {
    if let Some(d) = d {
        s.push(' ');
        s.push_str(&quoted(d));
    }
    s
}

/// σ = (U, ξ, T): `forward = ((1, 0), range > 10, 1)`.
pub fn atom(a: &AtomDoc) -> String {
    atom_padded(a, 0)
}

fn atom_padded(a: &AtomDoc, width: usize) -> String {
    let s = format!(
        "{:<width$} = ({}, {}, {})",
        name(&a.name),
        tuple(&a.u, expr),
        opt_expr(&a.xi),
        number(a.t)
    );
    described(s, &a.description)
}

/// (σ, α, β): `(forward, (5, 0), 100)`, `_` for an absent α or β.
pub fn scaled_atom(s: &ScaledAtomDoc) -> String {
    let alpha = match &s.alpha {
        Some(a) => tuple(a, |v| number(*v)),
        None => "_".into(),
    };
    format!("({}, {}, {})", name(&s.atom), alpha, opt_number(s.beta))
}

fn starred(word: String, repeat: bool) -> String {
    if repeat {
        format!("({word})*")
    } else {
        word
    }
}

/// π = (word, ξ^b, T^b), the word starred when it repeats:
/// `pi = (((approach, (0.5, 0.5), _) (retreat, (0.5, 0.5), _))*, true, 60)`.
pub fn behavior(b: &BehaviorDoc) -> String {
    let word: Vec<String> = b.atoms.iter().map(scaled_atom).collect();
    let s = format!(
        "{} = ({}, {}, {})",
        name(&b.name),
        starred(word.join(" "), b.repeat),
        opt_expr(&b.xi),
        opt_number(b.t)
    );
    described(s, &b.description)
}

/// A behavior in a partial plan's word: `bank#12`, a scaled atom (an atomic
/// behavior) or a behavior's name (written out under the partial plan by
/// [`partial_plan_lines`]).
pub fn behavior_item(item: &BehaviorItem) -> String {
    match item {
        BehaviorItem::Bank(r) => format!("bank#{}", r.bank),
        BehaviorItem::Atomic(s) => scaled_atom(s),
        BehaviorItem::Behavior(b) => name(&b.name),
    }
}

fn goal(g: &GoalDoc) -> String {
    format!(
        "goal ({}, {}) radius {}",
        number(g.x),
        number(g.y),
        number(g.radius)
    )
}

/// Γ^p = (π1 π2 …, ξ^p, T^p), starred when it repeats, then its goal disk:
/// `dock = ((forward, (2, 0), 10) settle, range > 2, 30) goal (18, 0) radius 1`.
pub fn partial_plan(p: &PartialPlanDoc) -> String {
    let word: Vec<String> = p.behaviors.iter().map(behavior_item).collect();
    let mut s = format!(
        "{} = ({}, {}, {})",
        name(&p.name),
        starred(word.join(" "), p.repeat),
        opt_expr(&p.xi),
        opt_number(p.t)
    );
    if let Some(g) = &p.goal {
        s.push(' ');
        s.push_str(&goal(g));
    }
    described(s, &p.description)
}

/// A partial plan and, indented under it, each behavior its word names, in order.
pub fn partial_plan_lines(p: &PartialPlanDoc) -> Vec<String> {
    let mut out = vec![partial_plan(p)];
    for b in &p.behaviors {
        if let BehaviorItem::Behavior(b) = b {
            out.push(format!("  {}", behavior(b)));
        }
    }
    out
}

/// A plan Γ: its partial plans in order (`bank#N` for a bank reference), each
/// with its behaviors.
pub fn plan_lines(plan: &[PartialPlanItem]) -> Vec<String> {
    let mut out = Vec::new();
    for item in plan {
        match item {
            PartialPlanItem::Bank(r) => out.push(format!("bank#{}", r.bank)),
            PartialPlanItem::PartialPlan(p) => out.extend(partial_plan_lines(p)),
        }
    }
    out
}

fn atoms_lines(atoms: &[AtomDoc], indent: &str) -> Vec<String> {
    let width = atoms
        .iter()
        .map(|a| name(&a.name).chars().count())
        .max()
        .unwrap_or(0);
    atoms
        .iter()
        .map(|a| format!("{indent}{}", atom_padded(a, width)))
        .collect()
}

/// A bank entry's body (docs/notation.md, "Bank entries"): its atoms, then its
/// behavior or partial plan, then the held readings it starts from.
pub fn bank_body_lines(body: &BankBody) -> Vec<String> {
    let mut out = vec!["atoms".to_string()];
    out.extend(atoms_lines(&body.atoms, "  "));
    if let Some(b) = &body.behavior {
        out.push("behavior".into());
        out.push(format!("  {}", behavior(b)));
    }
    if let Some(p) = &body.partial_plan {
        out.push("partial_plan".into());
        out.extend(partial_plan_lines(p).into_iter().map(|l| format!("  {l}")));
    }
    if let Some(r) = &body.start_readings {
        out.push(format!("start_readings {}", tuple(r, |v| number(*v))));
    }
    out
}

fn model(m: &ModelDoc, indent: &str) -> Vec<String> {
    match m {
        ModelDoc::Named(n) if n != "custom" => vec![name(n)],
        ModelDoc::Named(n) => vec![quoted(n)],
        ModelDoc::Custom(c) => {
            let mut out = vec![format!(
                "custom state {} inputs {}",
                tuple(&c.state, |s| name(s)),
                tuple(&c.inputs, |s| name(s))
            )];
            if let Some(f) = &c.f {
                out.push(format!("{indent}  f = {}", tuple(f, expr)));
            }
            let g: Vec<String> = c.g.iter().map(|v| tuple(v, expr)).collect();
            out.push(format!("{indent}  g = ({})", g.join(", ")));
            out
        }
    }
}

/// Joins a head and continuation lines of a model after `prefix`.
fn with_model(prefix: String, m: &ModelDoc, suffix: String, indent: &str) -> Vec<String> {
    let mut lines = model(m, indent);
    lines[0] = format!("{prefix}{}", lines[0]);
    if let Some(last) = lines.last_mut() {
        last.push_str(&suffix);
    }
    lines
}

/// The lines of a world: its name, then one obstacle a line.
pub fn world_lines(w: &WorldDoc) -> Vec<String> {
    let mut out = vec![described(
        format!("world {}", name(&w.name)),
        &w.description,
    )];
    for o in &w.obstacles {
        out.push(match o {
            ObstacleDoc::Segment { from, to } => format!(
                "  segment ({}, {}) ({}, {})",
                number(from[0]),
                number(from[1]),
                number(to[0]),
                number(to[1])
            ),
            ObstacleDoc::Circle { center, radius } => format!(
                "  circle ({}, {}) radius {}",
                number(center[0]),
                number(center[1]),
                number(*radius)
            ),
            ObstacleDoc::Polygon { points } => {
                let pts: Vec<String> = points
                    .iter()
                    .map(|p| format!("({}, {})", number(p[0]), number(p[1])))
                    .collect();
                format!("  polygon {}", pts.join(" "))
            }
        });
    }
    out
}

fn robot_lines(r: &RobotDoc) -> Vec<String> {
    let mut out = with_model(
        "robot ".into(),
        &r.model,
        format!(" radius {}", number(r.radius)),
        "",
    );
    for s in &r.sensors {
        let (head, rate) = match s {
            SensorDoc::Range {
                name: n,
                angle,
                max_range,
                rate,
            } => (
                format!(
                    "  sensor {} = range angle {} max_range {}",
                    name(n),
                    number(*angle),
                    number(*max_range)
                ),
                rate,
            ),
            SensorDoc::Ring {
                name: n,
                count,
                max_range,
                rate,
            } => (
                format!(
                    "  sensor {} = ring count {count} max_range {}",
                    name(n),
                    number(*max_range)
                ),
                rate,
            ),
            SensorDoc::Proximity {
                name: n,
                max_range,
                rate,
            } => (
                format!(
                    "  sensor {} = proximity max_range {}",
                    name(n),
                    number(*max_range)
                ),
                rate,
            ),
        };
        out.push(match rate {
            Some(r) => format!("{head} rate {}", number(*r)),
            None => head,
        });
    }
    out
}

/// The lines of an alphabet Σ: its name and model, then one atom a line, aligned.
pub fn alphabet_lines(a: &AlphabetDoc) -> Vec<String> {
    let range = a
        .alpha_range
        .map(|[lo, hi]| format!(" alpha_range [{}, {}]", number(lo), number(hi)))
        .unwrap_or_default();
    let head = described(format!("alphabet {}", name(&a.name)), &a.description);
    let mut out = with_model(format!("{head} over "), &a.model, range, "");
    out.extend(atoms_lines(&a.atoms, "  "));
    out
}

fn planner_lines(p: &PlannerDoc) -> Vec<String> {
    match p {
        PlannerDoc::Waypoints {
            waypoints,
            speed,
            move_atom,
            turn_atom,
        } => {
            let mut out = vec![format!(
                "planner waypoints speed {} move {} turn {}",
                number(*speed),
                name(move_atom),
                name(turn_atom)
            )];
            for w in waypoints {
                out.push(format!("  {}", tuple(w, |v| number(*v))));
            }
            out
        }
        PlannerDoc::Pnmr(d) => {
            let mut s = "planner pnmr".to_string();
            if let Some(v) = &d.sensor {
                s.push_str(&format!(" sensor {}", name(v)));
            }
            let nums = [
                ("v_max", d.v_max),
                ("k", d.k),
                ("critical_radius", d.critical_radius),
                ("epsilon", d.epsilon),
                ("trace_distance", d.trace_distance),
                ("trace_growth", d.trace_growth),
            ];
            for (k, v) in nums {
                if let Some(v) = v {
                    s.push_str(&format!(" {k} {}", number(v)));
                }
            }
            if let Some(v) = d.max_partial_plans {
                s.push_str(&format!(" max_partial_plans {v}"));
            }
            for (k, v) in [("learn", d.learn), ("use_bank", d.use_bank)] {
                if let Some(v) = v {
                    s.push_str(&format!(" {k} {v}"));
                }
            }
            if let Some(g) = d.guide {
                s.push_str(&format!(" guide {}", g.as_str()));
            }
            vec![s]
        }
    }
}

fn civ_line(c: &CivDoc) -> String {
    let mut s = format!("civ {} {}", name(&c.behavior), c.value);
    if let Some(at) = c.at {
        s.push_str(&format!(" at {}", number(at)));
    }
    s
}

/// The sections a robot of the mission gives (robot, start, signals,
/// alphabet, plan, goal, planner, civ), in order: the mission's own or a machine's.
fn own_sections(m: &MissionDoc) -> Vec<Vec<String>> {
    let mut out: Vec<Vec<String>> = Vec::new();
    if let Some(r) = &m.robot {
        out.push(robot_lines(r));
    }
    let mut start: Vec<String> = m
        .start
        .iter()
        .map(|s| format!("start {}", tuple(s, |v| number(*v))))
        .collect();
    if let Some(t) = m.start_time {
        start.push(format!("start_time {}", number(t)));
    }
    if let Some(r) = &m.start_readings {
        start.push(format!("start_readings {}", tuple(r, |v| number(*v))));
    }
    if !start.is_empty() {
        out.push(start);
    }
    if let Some(s) = &m.signals {
        let width =
            s.0.iter()
                .map(|(n, _)| name(n).chars().count())
                .max()
                .unwrap_or(0);
        let mut lines = vec!["signals".to_string()];
        for (n, e) in &s.0 {
            lines.push(format!("  {:<width$} = {}", name(n), expr(e)));
        }
        out.push(lines);
    }
    if let Some(a) = &m.alphabet {
        out.push(alphabet_lines(a));
    }
    if let Some(id) = m.alphabet_id {
        out.push(vec![format!("alphabet_id {id}")]);
    }
    if let Some(plan) = &m.plan {
        let mut lines = vec!["plan".to_string()];
        lines.extend(plan_lines(plan).into_iter().map(|l| format!("  {l}")));
        out.push(lines);
    }
    if let Some(g) = &m.goal {
        out.push(vec![goal(g)]);
    }
    if let Some(p) = &m.planner {
        out.push(planner_lines(p));
    }
    if !m.civ.is_empty() {
        out.push(m.civ.iter().map(civ_line).collect());
    }
    out
}

/// A whole mission document, one section after the other (docs/notation.md).
pub fn mission(m: &MissionDoc) -> String {
    let mut out = vec![described(
        format!("mission {}", name(&m.name)),
        &m.description,
    )];
    let mut section = |lines: Vec<String>| {
        out.push(String::new());
        out.extend(lines);
    };
    if let Some(w) = &m.world {
        section(world_lines(w));
    }
    if let Some(id) = m.world_id {
        section(vec![format!("world_id {id}")]);
    }
    for lines in own_sections(m) {
        section(lines);
    }
    // Several machines (§6.3): each opens with `machine NAME` and gives its own sections.
    for mc in m.machines.iter().flatten() {
        section(vec![described(
            format!("machine {}", name(&mc.name)),
            &mc.description,
        )]);
        let own = MissionDoc {
            robot: Some(mc.robot.clone()),
            start: Some(mc.start.clone()),
            start_time: None,
            start_readings: None,
            alphabet: mc.alphabet.clone(),
            alphabet_id: mc.alphabet_id,
            signals: mc.signals.clone(),
            plan: mc.plan.clone(),
            goal: mc.goal.clone(),
            planner: mc.planner.clone(),
            civ: mc.civ.clone(),
            machines: None,
            ..m.clone()
        };
        for lines in own_sections(&own) {
            section(lines);
        }
    }
    let mut timing = vec![
        format!("tau {}", number(m.tau)),
        format!("dt {}", number(m.dt)),
        format!("max_time {}", number(m.max_time)),
    ];
    if let Some(s) = m.sample_interval {
        timing.push(format!("sample_interval {}", number(s)));
    }
    let b = &m.bank;
    let mut bank = format!(
        "bank {}",
        match b.mode {
            BankMode::Append => "append",
            BankMode::Off => "off",
        }
    );
    for (key, v) in [
        ("min_duration", b.min_duration),
        ("min_displacement", b.min_displacement),
        ("min_turn", b.min_turn),
        ("group_displacement", b.group_displacement),
        ("group_turn", b.group_turn),
    ] {
        if let Some(v) = v {
            bank.push_str(&format!(" {key} {}", number(v)));
        }
    }
    timing.push(bank);
    section(timing);
    let mut s = out.join("\n");
    s.push('\n');
    s
}

/// An alphabet document on its own (`POST /v1/alphabets`).
pub fn alphabet(a: &AlphabetDoc) -> String {
    let mut s = alphabet_lines(a).join("\n");
    s.push('\n');
    s
}

/// A world document on its own (`POST /v1/worlds`).
pub fn world(w: &WorldDoc) -> String {
    let mut s = world_lines(w).join("\n");
    s.push('\n');
    s
}

/// A bank body on its own, as [`super::parse_bank_body`] reads it.
pub fn bank_body(b: &BankBody) -> String {
    let mut s = bank_body_lines(b).join("\n");
    s.push('\n');
    s
}
