//! The page handlers.

use super::{
    check_write, for_people, inline_svg, layout, num, page, parse_id, timeline, token_field,
    vector, PageError, PageResult, Section,
};
use crate::engine::svg;
use crate::service::app;
use crate::service::error::ApiError;
use crate::service::extract::parse_json;
use crate::service::AppState;
use axum::extract::{Form, Path, Query, State};
use axum::http::{HeaderMap, StatusCode};
use axum::response::{IntoResponse, Redirect, Response};
use maud::{html, Markup};
use mdle_wire::api::{BankEntry, BankQuery, BankSort, FieldError, MissionStatus};
use mdle_wire::doc::{EntryKind, Execution, MissionDoc, ModelDoc, ModelName};
use mdle_wire::notation;
use serde::Deserialize;

const PAGE_SIZE: u32 = 20;

fn model_name(m: &ModelDoc) -> String {
    match m {
        ModelDoc::Named(n) => n.clone(),
        ModelDoc::Custom(c) => format!("custom ({})", c.state.join(", ")),
    }
}

fn status_badge(s: MissionStatus) -> Markup {
    html! { span.status.(format!("status-{}", s.as_str())) data-field="status" { (s.as_str()) } }
}

fn some(s: &Option<String>) -> Option<&str> {
    s.as_deref().map(str::trim).filter(|s| !s.is_empty())
}

fn query_string(pairs: &[(&str, Option<String>)]) -> String {
    let parts: Vec<String> = pairs
        .iter()
        .filter_map(|(k, v)| v.as_ref().map(|v| format!("{k}={}", encode(v))))
        .collect();
    parts.join("&")
}

/// Percent-encodes a query value.
fn encode(s: &str) -> String {
    let mut out = String::new();
    for b in s.bytes() {
        match b {
            b'A'..=b'Z' | b'a'..=b'z' | b'0'..=b'9' | b'-' | b'_' | b'.' | b'~' => {
                out.push(b as char)
            }
            _ => out.push_str(&format!("%{b:02X}")),
        }
    }
    out
}

// ---------------------------------------------------------------------------
// The bank
// ---------------------------------------------------------------------------

/// Filters of the bank page, as the form sends them (empty means any).
#[derive(Debug, Default, Deserialize)]
pub struct BankPageQuery {
    kind: Option<String>,
    model: Option<String>,
    alphabet_id: Option<String>,
    world_id: Option<String>,
    sort: Option<String>,
    limit: Option<String>,
    cursor: Option<String>,
    /// `dx,dy,dtheta`: the entries whose effect is nearest, nearest first.
    near: Option<String>,
}

fn bad_filter(what: &str, v: &str) -> PageError {
    PageError::new(StatusCode::BAD_REQUEST, format!("invalid {what}: {v:?}"))
}

impl BankPageQuery {
    fn to_query(&self) -> Result<BankQuery, PageError> {
        let id = |what: &str, v: &Option<String>| -> Result<Option<i64>, PageError> {
            some(v)
                .map(|s| s.parse::<i64>().map_err(|_| bad_filter(what, s)))
                .transpose()
        };
        let kind = match some(&self.kind) {
            None => None,
            Some("behavior") => Some(EntryKind::Behavior),
            Some("partial_plan") => Some(EntryKind::PartialPlan),
            Some(k) => return Err(bad_filter("kind", k)),
        };
        let sort = match some(&self.sort) {
            None | Some("created_at") => None,
            Some("theta") => Some(BankSort::Theta),
            Some(k) => return Err(bad_filter("sort", k)),
        };
        let limit = match some(&self.limit) {
            None => PAGE_SIZE,
            Some(l) => l
                .parse::<u32>()
                .ok()
                .filter(|l| (1..=mdle_wire::limits::MAX_PAGE).contains(l))
                .ok_or_else(|| bad_filter("page size", l))?,
        };
        let near = match some(&self.near) {
            None => None,
            Some(n) => {
                mdle_wire::api::parse_near(n).map_err(|_| bad_filter("effect (dx,dy,dθ)", n))?;
                Some(n.to_string())
            }
        };
        // By effect: one page, nearest first (no sort, no cursor).
        let by_effect = near.is_some();
        Ok(BankQuery {
            kind,
            model: some(&self.model).map(str::to_string),
            alphabet_id: id("alphabet", &self.alphabet_id)?,
            world_id: id("world", &self.world_id)?,
            sort: if by_effect { None } else { sort },
            limit: Some(limit),
            cursor: if by_effect {
                None
            } else {
                some(&self.cursor).map(str::to_string)
            },
            near,
            tolerance: None,
            situation: None,
            layout: None,
        })
    }

    /// The query string of these filters with another cursor.
    fn with_cursor(&self, cursor: Option<&str>) -> String {
        let keep = |v: &Option<String>| some(v).map(str::to_string);
        query_string(&[
            ("kind", keep(&self.kind)),
            ("model", keep(&self.model)),
            ("alphabet_id", keep(&self.alphabet_id)),
            ("world_id", keep(&self.world_id)),
            ("sort", keep(&self.sort)),
            ("limit", keep(&self.limit)),
            ("near", keep(&self.near)),
            ("cursor", cursor.map(str::to_string)),
        ])
    }
}

/// `GET /` and `GET /bank`: the entries, filtered, sorted, a page at a time.
pub async fn bank(State(s): State<AppState>, Query(q): Query<BankPageQuery>) -> PageResult {
    let query = q.to_query()?;
    if query.cursor.as_ref().is_some_and(|c| c.len() > 200) {
        return Err(bad_filter("cursor", "(too long)"));
    }
    let limit = query.limit.unwrap_or(PAGE_SIZE);
    let result = match query.near.as_deref().map(mdle_wire::api::parse_near) {
        // Nearest effects first, one page (the store's `near=` query).
        Some(Ok(at)) => s
            .store
            .bank_near(&query, at, None, limit)
            .await
            .map_err(ApiError::from)?,
        _ => s.store.bank(&query, limit).await.map_err(ApiError::from)?,
    };
    let total = s.store.count_bank().await.map_err(ApiError::from)?;
    let selected = |field: &Option<String>, v: &str| some(field) == Some(v);
    let body = html! {
        h1 { "Behavior bank" }
        p.muted {
            "Programs promoted from missions that needed only low-level interrupts (§6.3). "
            (total) " entries in all."
        }
        form.filters method="get" action="/bank" aria-label="Filter and sort" {
            label { "Kind"
                select name="kind" {
                    option value="" selected[some(&q.kind).is_none()] { "any" }
                    option value="behavior" selected[selected(&q.kind, "behavior")] { "behavior" }
                    option value="partial_plan" selected[selected(&q.kind, "partial_plan")] { "partial plan" }
                }
            }
            label { "Model"
                input type="text" name="model" value=(some(&q.model).unwrap_or("")) size="10" placeholder="any";
            }
            label { "Alphabet id"
                input type="number" name="alphabet_id" min="1" value=(some(&q.alphabet_id).unwrap_or("")) size="5";
            }
            label { "World id"
                input type="number" name="world_id" min="1" value=(some(&q.world_id).unwrap_or("")) size="5";
            }
            label { "Sort by"
                select name="sort" {
                    option value="created_at" selected[!selected(&q.sort, "theta")] { "newest first" }
                    option value="theta" selected[selected(&q.sort, "theta")] { "lowest Θ first" }
                }
            }
            label { "Effect near (dx, dy, dθ)"
                input type="text" name="near" value=(some(&q.near).unwrap_or("")) size="12" placeholder="e.g. 2,0,0.5";
            }
            label { "Per page"
                input type="number" name="limit" min="1" max=(mdle_wire::limits::MAX_PAGE) value=(limit) size="4";
            }
            button type="submit" { "Apply" }
        }
        (super::skills::skill_groups(&result.items))
        @if result.items.is_empty() {
            p #empty { "No entries match." }
        } @else {
            div.scroll {
                table.cards #bank-table {
                    caption.muted { "Bank entries (this page: " (result.items.len()) ")" }
                    thead { tr {
                        th scope="col" { "Picture" }
                        th scope="col" { "Entry" }
                        th scope="col" { "Kind" }
                        th scope="col" { "Model" }
                        th.num scope="col" { "Θ" }
                        th.num scope="col" { "Duration (s)" }
                        th.num scope="col" { "Effect (dx, dy, dθ)" }
                        th.num scope="col" { "Seen" }
                        th.num scope="col" { "Used" }
                        th scope="col" { "Created" }
                    } }
                    tbody {
                        @for e in &result.items {
                            (bank_row(e))
                        }
                    }
                }
            }
        }
        nav.pages aria-label="Pages" {
            @if q.cursor.is_some() {
                a href=(format!("/bank?{}", q.with_cursor(None))) { "⟨ First page" }
            }
            @if let Some(next) = &result.next {
                a #next-page rel="next" href=(format!("/bank?{}", q.with_cursor(Some(next)))) { "Next page ⟩" }
            } @else {
                span #last-page.muted { "Last page" }
            }
        }
    };
    Ok(page(StatusCode::OK, layout(Section::Bank, "Bank", body)))
}

fn bank_row(e: &BankEntry) -> Markup {
    html! {
        tr data-entry=(e.id) {
            td data-label="Picture" { a href=(format!("/bank/{}", e.id)) tabindex="-1" {
                img.thumb src=(format!("/bank/{}/thumbnail.svg", e.id)) alt=(format!("trajectory of entry {}", e.id)) loading="lazy" width="96" height="72";
            } }
            td data-label="Entry" { a href=(format!("/bank/{}", e.id)) { "#" (e.id) " " (e.name) } }
            td data-label="Kind" { (e.kind.as_str()) }
            td data-label="Model" { (e.core.model) }
            td.num data-label="Θ" data-theta=(e.core.performance.theta) { (num(e.core.performance.theta)) }
            td.num data-label="Duration (s)" { (num(e.core.performance.duration)) }
            td.num data-label="Effect" { "(" (num(e.core.effect.dx)) ", " (num(e.core.effect.dy)) ", " (num(e.core.effect.dtheta)) ")" }
            td.num data-label="Seen" { (e.times_seen) }
            td.num data-label="Used" { (e.times_used) }
            td data-label="Created" { (e.created_at) }
        }
    }
}

/// `GET /bank/{id}/thumbnail.svg`: the small picture of the bank list.
pub async fn thumbnail(State(s): State<AppState>, Path(raw): Path<String>) -> PageResult {
    let id = parse_id(&raw)?;
    let svg = app::bank_picture(&s, id, true, Vec::new()).await?;
    Ok((
        [
            (axum::http::header::CONTENT_TYPE, "image/svg+xml"),
            // Entries do not change.
            (axum::http::header::CACHE_CONTROL, "public, max-age=3600"),
        ],
        svg,
    )
        .into_response())
}

/// `?replay=` on an entry page: the replay mission to compare with.
#[derive(Debug, Deserialize)]
pub struct EntryQuery {
    replay: Option<i64>,
}

/// `GET /bank/{id}`.
pub async fn entry(
    State(s): State<AppState>,
    Path(raw): Path<String>,
    Query(q): Query<EntryQuery>,
) -> PageResult {
    let id = parse_id(&raw)?;
    let e = s.store.bank_entry(id).await?;
    let log: Vec<_> = s
        .store
        .bank_log(e.source_mission)
        .await?
        .into_iter()
        .filter(|r| r.entry_id == Some(id))
        .collect();
    let json = serde_json::to_string_pretty(&e.core.body).unwrap_or_default();
    // A replay that does not exist (a stale link) is simply not shown.
    let replay = match q.replay {
        Some(m) if m >= 1 => s.store.mission_result(m).await.ok(),
        _ => None,
    };
    let running_replay = replay.as_ref().is_some_and(|r| !r.status.is_final());
    // The replay's end pose on the picture (unicycle and point2d poses).
    let marks = match (&replay, pose_indices_of(&e.core.model)) {
        (Some(r), Some((ix, iy, it))) if r.status.is_final() => {
            let f = &r.final_state;
            match (f.get(ix), f.get(iy)) {
                (Some(x), Some(y)) => vec![svg::Mark {
                    x: *x,
                    y: *y,
                    heading: it.and_then(|i| f.get(i).copied()),
                    label: "replay end".into(),
                    color: "#e76f00".into(),
                }],
                _ => Vec::new(),
            }
        }
        _ => Vec::new(),
    };
    let picture = app::bank_picture(&s, id, false, marks).await?;
    let title = format!("Bank entry {}: {}", e.id, e.name);
    let body = html! {
        @if let (true, Some(m)) = (running_replay, q.replay) {
            // Without JavaScript: look again in a second (the script follows it over SSE).
            noscript { meta http-equiv="refresh" content=(format!("1; url=/bank/{id}?replay={m}")); }
        }
        h1 { (title) }
        div.two {
            section aria-labelledby="notation-h" {
                h2 #notation-h { "Program (paper notation)" }
                pre.notation #notation { @for line in notation::bank_body_lines(&e.core.body) { (for_people(&line)) "\n" } }
            }
            section aria-labelledby="json-h" {
                h2 #json-h { "JSON" }
                pre #json { (json) }
            }
        }
        div.two {
            section aria-labelledby="picture-h" {
                h2 #picture-h { "Trajectory" }
                figure.picture #picture {
                    (inline_svg(&picture))
                    figcaption {
                        "The source mission between the entry's start (t = " (num(e.core.start_time)) " s) and end."
                        @if replay.as_ref().is_some_and(|r| r.status.is_final()) { " The orange ring is where the replay ended." }
                    }
                }
                @if let Some(sit) = &e.situation { (super::skills::situation_figure(sit)) }
            }
            section aria-labelledby="facts-h" {
                h2 #facts-h { "Effect and measures" }
                dl.facts {
                    dt { "Kind" } dd { (e.kind.as_str()) }
                    dt { "Model" } dd { (e.core.model) }
                    dt { "Θ" } dd { (num(e.core.performance.theta)) }
                    dt { "Duration T" } dd { (num(e.core.performance.duration)) " s" }
                    dt { "|Γ|" } dd { (e.core.performance.length) }
                    dt { "τ" } dd { (num(e.core.performance.tau)) }
                    dt { "Switches" } dd { (e.core.performance.switches) }
                    dt { "Distance" } dd { (num(e.core.performance.distance)) }
                    dt { "Effect (dx, dy, dθ)" } dd { "(" (num(e.core.effect.dx)) ", " (num(e.core.effect.dy)) ", " (num(e.core.effect.dtheta)) ")" }
                    dt { "Interrupts" } dd { "level 0: " (e.core.interrupts.level0) ", level 1: " (e.core.interrupts.level1) }
                    dt { "Seen / used" } dd { (e.times_seen) " / " (e.times_used) }
                    @if e.situation.is_some() {
                        dt { "Skill" } dd { (super::skills::skill_kind(&e.name)) @if e.retired { " (retired)" } }
                        dt { "Mean gain" } dd { @if let Some(g) = e.gain { (num(g)) } @else { "not measured yet" } }
                    }
                    dt { "Start state" } dd { (vector(&e.core.start_state)) " at t = " (num(e.core.start_time)) }
                    dt { "End state" } dd { (vector(&e.core.end_state)) }
                    dt { "Source mission" } dd { a #source href=(format!("/missions/{}", e.source_mission)) { "mission " (e.source_mission) } }
                    dt { "Key" } dd { code { (e.core.key) } }
                    dt { "Created" } dd { (e.created_at) }
                    dt { "JSON" } dd { a href=(format!("/v1/bank/{}", e.id)) { "/v1/bank/" (e.id) } }
                }
                h2 { "Replay" }
                form method="post" action=(format!("/bank/{}/replay", e.id)) {
                    p.muted { "Runs the entry again from its source's start state, in its source world (bank off)." }
                    (token_field(&s, "replay-token"))
                    button #replay type="submit" { "Replay" }
                }
                @if let Some(r) = &replay {
                    div.card #replay-result aria-live="polite" {
                        @if r.status.is_final() {
                            p { "Replay " a href=(format!("/missions/{}", r.id)) { "mission " (r.id) } " " (r.status.as_str()) "." }
                            table {
                                thead { tr { th scope="col" { "" } th scope="col" { "end state" } th.num scope="col" { "end time (s)" } } }
                                tbody {
                                    tr { th scope="row" { "source" } td { (vector(&e.core.end_state)) } td.num { (num(e.core.start_time + e.core.performance.duration)) } }
                                    tr { th scope="row" { "replay" } td #replay-end { (vector(&r.final_state)) } td.num { (num(r.final_time)) } }
                                    tr { th scope="row" { "difference" } td #replay-diff {
                                        (vector(&r.final_state.iter().zip(&e.core.end_state).map(|(a, b)| a - b).collect::<Vec<_>>()))
                                    } td.num { (num(r.final_time - e.core.start_time - e.core.performance.duration)) } }
                                }
                            }
                        } @else {
                            p data-live=(r.id) data-reload { "Replay mission " (r.id) " is " span data-field="status" { (r.status.as_str()) } "…" }
                        }
                    }
                }
            }
        }
        section aria-labelledby="log-h" {
            h2 #log-h { "Bank log of the source mission for this entry" }
            @if log.is_empty() {
                p.muted { "No log lines." }
            } @else {
                div.scroll { table #bank-log {
                    thead { tr { th scope="col" { "Decision" } th scope="col" { "Kind" } th scope="col" { "Name" } th scope="col" { "Path" } th scope="col" { "Message" } th scope="col" { "At" } } }
                    tbody { @for r in &log { tr {
                        td { (r.reason.as_str()) } td { (r.kind.as_str()) } td { (r.name) }
                        td { (format!("{:?}", r.path)) } td { (r.message) } td { (r.created_at) }
                    } } }
                } }
            }
        }
    };
    Ok(page(StatusCode::OK, layout(Section::Bank, &title, body)))
}

/// A write form's fields.
#[derive(Debug, Default, Deserialize)]
pub struct TokenForm {
    #[serde(default)]
    token: Option<String>,
}

/// `POST /bank/{id}/replay` (form): queues the replay, then shows it on the entry page.
pub async fn replay(
    State(s): State<AppState>,
    Path(raw): Path<String>,
    headers: HeaderMap,
    Form(f): Form<TokenForm>,
) -> PageResult {
    let caller = check_write(&s, &headers, f.token.as_deref()).await?;
    let id = parse_id(&raw)?;
    let doc = app::replay_doc(&s, id, None).await?;
    let mission = app::queue_as(&s, doc, None, &caller).await?;
    Ok(Redirect::to(&format!("/bank/{id}?replay={mission}")).into_response())
}

// ---------------------------------------------------------------------------
// Missions
// ---------------------------------------------------------------------------

/// `?status=&cursor=`.
#[derive(Debug, Deserialize)]
pub struct MissionsQuery {
    status: Option<String>,
    cursor: Option<String>,
}

/// `GET /missions`: recent missions; running ones follow their progress live.
pub async fn missions(State(s): State<AppState>, Query(q): Query<MissionsQuery>) -> PageResult {
    let status = match some(&q.status) {
        None => None,
        Some(v) => Some(MissionStatus::parse(v).ok_or_else(|| bad_filter("status", v))?),
    };
    let cursor = some(&q.cursor);
    if cursor.is_some_and(|c| c.len() > 200) {
        return Err(bad_filter("cursor", "(too long)"));
    }
    let list = s.store.missions(status, 50, cursor).await?;
    let statuses = ["queued", "running", "succeeded", "failed", "cancelled"];
    let body = html! {
        h1 { "Missions" }
        form.filters method="get" action="/missions" aria-label="Filter missions" {
            label { "Status"
                select name="status" {
                    option value="" { "any" }
                    @for st in statuses {
                        option value=(st) selected[some(&q.status) == Some(st)] { (st) }
                    }
                }
            }
            button type="submit" { "Apply" }
        }
        @if list.items.is_empty() {
            p { "No missions yet. " a href="/submit" { "Submit one." } }
        } @else {
            div.scroll { table.cards #missions-table {
                caption.muted { "Newest first; running missions update live (with JavaScript)." }
                thead { tr {
                    th scope="col" { "Mission" } th scope="col" { "Status" } th scope="col" { "Outcome" }
                    th scope="col" { "Progress" } th scope="col" { "Atom" }
                    th.num scope="col" { "Θ" } th scope="col" { "Created" }
                    th scope="col" { "Submitted by" }
                } }
                tbody { @for m in &list.items {
                    @let live = !m.status.is_final();
                    tr data-mission=(m.id) data-live=[live.then_some(m.id)] {
                        td data-label="Mission" { a href=(format!("/missions/{}", m.id)) { "#" (m.id) " " (m.name) } }
                        td data-label="Status" { (status_badge(m.status)) }
                        td data-label="Outcome" data-field="outcome" { (m.outcome.map(|o| o.as_str()).unwrap_or_default()) }
                        td data-label="Progress" {
                            @if live {
                                progress data-field="progress" aria-label=(format!("progress of mission {}", m.id)) {}
                                " " span data-field="time" {}
                            } @else {
                                span.muted { "ended" }
                            }
                        }
                        td data-label="Atom" data-field="atom" {}
                        td.num data-label="Θ" { (m.performance.as_ref().map(|p| num(p.theta)).unwrap_or_default()) }
                        td data-label="Created" { (m.created_at) }
                        td data-label="Submitted by" data-field="submitted-by" {
                            @if let Some(by) = &m.submitted_by { "key " (by.id) " (" (by.name) ")" }
                        }
                    }
                } }
            } }
        }
        nav.pages aria-label="Pages" {
            @if cursor.is_some() {
                a href=(format!("/missions?{}", query_string(&[("status", some(&q.status).map(str::to_string))]))) { "⟨ Newest" }
            }
            @if let Some(next) = &list.next {
                a rel="next" href=(format!("/missions?{}", query_string(&[("status", some(&q.status).map(str::to_string)), ("cursor", Some(next.clone()))]))) { "Older ⟩" }
            }
        }
    };
    Ok(page(
        StatusCode::OK,
        layout(Section::Missions, "Missions", body),
    ))
}

/// `GET /missions/{id}`.
pub async fn mission(State(s): State<AppState>, Path(raw): Path<String>) -> PageResult {
    let id = parse_id(&raw)?;
    let r = s.store.mission_result(id).await?;
    let picture = app::mission_picture(&s, id).await?;
    let live = !r.status.is_final();
    let horizon = r.document.max_time;
    let tl = timeline::render(&r.events, if live { horizon } else { r.final_time });
    let plan = r
        .document
        .plan
        .as_deref()
        .map(notation::plan_lines)
        .unwrap_or_default();
    let title = format!("Mission {}: {}", r.id, r.name);
    let doc_json = serde_json::to_string_pretty(&r.document).unwrap_or_default();
    let body = html! {
        @if live {
            // Without JavaScript the page looks again every two seconds.
            noscript { meta http-equiv="refresh" content="2"; }
        }
        h1 { (title) }
        div.card #live data-live=[live.then_some(r.id)] data-reload[live] {
            dl.facts {
                dt { "Status" } dd { (status_badge(r.status)) }
                dt { "Outcome" } dd data-field="outcome" { (r.outcome.map(|o| o.as_str()).unwrap_or_default()) }
                @if let Some(m) = &r.message { dt { "Message" } dd { (m) } }
                dt { "Mission time" } dd {
                    progress data-field="progress" max=(horizon) value=(if live { 0.0 } else { r.final_time.min(horizon) }) aria-label="mission time against its horizon" {}
                    " " span data-field="time" { @if live { "waiting for progress…" } @else { "ended at t = " (num(r.final_time)) " s of " (num(horizon)) } }
                }
                @if live {
                    dt { "Atom" } dd data-field="atom" { "—" }
                }
                @if let Some(p) = &r.performance {
                    dt { "Θ" } dd { (num(p.theta)) }
                    dt { "T, |Γ|, τ, switches" } dd { (num(p.duration)) " s, " (p.length) ", " (num(p.tau)) ", " (p.switches) }
                    dt { "Distance" } dd { (num(p.distance)) }
                }
                @if !live { dt { "Final state" } dd { (vector(&r.final_state)) } }
                dt { "World" } dd { @if let Some(w) = r.world_id { a href=(format!("/worlds/{w}")) { "world " (w) } } @else { "inline" } }
                dt { "Alphabet" } dd { @if let Some(a) = r.alphabet_id { a href=(format!("/alphabets/{a}")) { "alphabet " (a) } } @else { "inline" } }
                dt { "Created" } dd { (r.created_at) }
                dt { "Submitted by" } dd #submitted-by { @if let Some(by) = &r.submitted_by { "key " (by.id) " (" (by.name) ")" } @else { "—" } }
                dt { "JSON" } dd { a href=(format!("/v1/missions/{}", r.id)) { "/v1/missions/" (r.id) } }
            }
            @if live {
                form.actions method="post" action=(format!("/missions/{}/cancel", r.id)) {
                    (token_field(&s, "cancel-token"))
                    button.danger #cancel type="submit" { "Cancel mission" }
                }
                h2 { "Live events (newest first)" }
                ul.live-events data-field="events" aria-live="polite" {}
            }
        }
        div.two {
            section aria-labelledby="picture-h" {
                h2 #picture-h { "Trajectory" }
                figure.picture #picture data-pose=[live.then_some(pose_indices(&r.document)).flatten()] data-machines=[live.then(|| super::machines::live_poses(&r.document)).flatten()] {
                    (inline_svg(&picture))
                    @if live { figcaption { "While it runs, the robot's position is drawn live (with JavaScript); the full picture comes when the mission has ended." } }
                }
            }
            section aria-labelledby="plan-h" {
                h2 #plan-h { "Plan (paper notation)" }
                @if plan.is_empty() {
                    p.muted { "No written plan (a planner generates the partial plans)." }
                } @else {
                    pre.notation #plan { @for line in &plan { (for_people(line)) "\n" } }
                }
                @if !r.promoted.is_empty() {
                    h2 { "Promoted into the bank" }
                    ul.promoted { @for e in &r.promoted { li { a href=(format!("/bank/{}", e.id)) { "#" (e.id) " " (e.name) } " (Θ " (num(e.core.performance.theta)) ")" } } }
                }
            }
        }
        (super::machines::section(&r, if live { horizon } else { r.final_time }))
        section.timeline aria-labelledby="tl-h" {
            h2 #tl-h { "Event timeline" }
            p.muted { "One lane per level of the stop; in each lane atoms on top, behaviors below them, partial plans at the bottom. Hover a bar for its name and reason; the table lists them all." }
            (inline_svg(&tl))
            details {
                summary { "Every event (" (r.events.len()) ")" }
                div.scroll { table #events {
                    thead { tr { th scope="col" { "Node" } th scope="col" { "Name" } th scope="col" { "Path" } th.num scope="col" { "Start" } th.num scope="col" { "End" } th scope="col" { "Reason" } th scope="col" { "Level" } } }
                    tbody { @for e in r.events.iter().take(2000) { tr {
                        td { (e.kind.as_str()) } td { (e.name) } td { (format!("{:?}", e.path)) }
                        td.num { (num(e.start)) } td.num { (num(e.end)) }
                        td { (e.reason.as_str()) } td { (e.level.map(|l| l.to_string()).unwrap_or_default()) }
                    } } }
                } }
            }
        }
        section aria-labelledby="decisions-h" {
            h2 #decisions-h { "Bank decisions" }
            @if r.bank_log.is_empty() {
                p.muted { "None." }
            } @else {
                div.scroll { table #decisions {
                    thead { tr { th scope="col" { "Decision" } th scope="col" { "Kind" } th scope="col" { "Name" } th scope="col" { "Path" } th scope="col" { "Entry" } th scope="col" { "Message" } } }
                    tbody { @for d in &r.bank_log { tr {
                        td { (d.reason.as_str()) } td { (d.kind.as_str()) } td { (d.name) } td { (format!("{:?}", d.path)) }
                        td { @if let Some(e) = d.entry_id { a href=(format!("/bank/{e}")) { "#" (e) } } }
                        td { (d.message) }
                    } } }
                } }
            }
        }
        details {
            summary { "Mission document" }
            pre { (doc_json) }
        }
    };
    Ok(page(
        StatusCode::OK,
        layout(Section::Missions, &title, body),
    ))
}

/// The pose's indices in the state of a built-in model (x, y, θ).
fn pose_indices_of(model: &str) -> Option<(usize, usize, Option<usize>)> {
    ModelName::parse(model).map(ModelName::pose)
}

/// Where the pose sits in the state of the built-in models (`"x y θ"`), for the
/// live drawing of a running mission; none for custom models.
fn pose_indices(doc: &MissionDoc) -> Option<String> {
    let (x, y, theta) = doc.robot.as_ref()?.model.named()?.pose();
    Some(match theta {
        Some(t) => format!("{x} {y} {t}"),
        None => format!("{x} {y}"),
    })
}

/// `POST /missions/{id}/cancel` (form).
pub async fn cancel(
    State(s): State<AppState>,
    Path(raw): Path<String>,
    headers: HeaderMap,
    Form(f): Form<TokenForm>,
) -> PageResult {
    let caller = check_write(&s, &headers, f.token.as_deref()).await?;
    let id = parse_id(&raw)?;
    crate::service::keys::check_owner(&s, &caller, id).await?;
    match app::cancel(&s, id).await {
        Ok(_) | Err(ApiError::Conflict { .. }) => {
            Ok(Redirect::to(&format!("/missions/{id}")).into_response())
        }
        Err(e) => Err(e.into()),
    }
}

// ---------------------------------------------------------------------------
// Worlds and alphabets
// ---------------------------------------------------------------------------

/// `?cursor=`.
#[derive(Debug, Deserialize)]
pub struct CursorQuery {
    cursor: Option<String>,
}

fn next_link(base: &str, next: &Option<String>) -> Markup {
    html! {
        nav.pages aria-label="Pages" {
            @if let Some(n) = next {
                a rel="next" href=(format!("{base}?cursor={}", encode(n))) { "Next page ⟩" }
            }
        }
    }
}

/// `GET /worlds`.
pub async fn worlds(State(s): State<AppState>, Query(q): Query<CursorQuery>) -> PageResult {
    let list = s.store.worlds(50, some(&q.cursor)).await?;
    let body = html! {
        h1 { "Worlds" }
        @if list.items.is_empty() { p { "No stored worlds." } } @else {
            div.scroll { table {
                thead { tr { th scope="col" { "World" } th.num scope="col" { "Obstacles" } th scope="col" { "Description" } th scope="col" { "Created" } } }
                tbody { @for w in &list.items { tr {
                    td { a href=(format!("/worlds/{}", w.id)) { "#" (w.id) " " (w.name) } }
                    td.num { (w.document.obstacles.len()) }
                    td { (w.document.description.clone().unwrap_or_default()) }
                    td { (w.created_at) }
                } } }
            } }
        }
        (next_link("/worlds", &list.next))
    };
    Ok(page(
        StatusCode::OK,
        layout(Section::Worlds, "Worlds", body),
    ))
}

/// `GET /worlds/{id}`: the world drawn.
pub async fn world(State(s): State<AppState>, Path(raw): Path<String>) -> PageResult {
    let id = parse_id(&raw)?;
    let w = s.store.world(id).await?;
    let doc = w.document.clone();
    let picture =
        tokio::task::spawn_blocking(move || svg::render(&doc, &Execution::default(), None))
            .await
            .map_err(|e| ApiError::Internal(format!("rendering failed: {e}")))?;
    let title = format!("World {}: {}", w.id, w.name);
    let json = serde_json::to_string_pretty(&w.document).unwrap_or_default();
    let body = html! {
        h1 { (title) }
        @if let Some(d) = &w.document.description { p { (d) } }
        div.two {
            figure.picture #picture { (inline_svg(&picture)) figcaption { (w.document.obstacles.len()) " obstacles." } }
            section aria-labelledby="json-h" { h2 #json-h { "JSON" } pre { (json) } }
        }
        p { a href=(format!("/bank?world_id={}", w.id)) { "Bank entries learnt in this world" } }
    };
    Ok(page(StatusCode::OK, layout(Section::Worlds, &title, body)))
}

/// `GET /alphabets`.
pub async fn alphabets(State(s): State<AppState>, Query(q): Query<CursorQuery>) -> PageResult {
    let list = s.store.alphabets(50, some(&q.cursor)).await?;
    let body = html! {
        h1 { "Alphabets" }
        @if list.items.is_empty() { p { "No stored alphabets." } } @else {
            div.scroll { table {
                thead { tr { th scope="col" { "Alphabet" } th scope="col" { "Model" } th.num scope="col" { "Atoms" } th scope="col" { "Created" } } }
                tbody { @for a in &list.items { tr {
                    td { a href=(format!("/alphabets/{}", a.id)) { "#" (a.id) " " (a.name) } }
                    td { (model_name(&a.document.model)) }
                    td.num { (a.document.atoms.len()) }
                    td { (a.created_at) }
                } } }
            } }
        }
        (next_link("/alphabets", &list.next))
    };
    Ok(page(
        StatusCode::OK,
        layout(Section::Alphabets, "Alphabets", body),
    ))
}

/// `GET /alphabets/{id}`: the atoms as (U, ξ, T).
pub async fn alphabet(State(s): State<AppState>, Path(raw): Path<String>) -> PageResult {
    let id = parse_id(&raw)?;
    let a = s.store.alphabet(id).await?;
    let title = format!("Alphabet {}: {}", a.id, a.name);
    let json = serde_json::to_string_pretty(&a.document).unwrap_or_default();
    let steering = super::steering::section(&a.document).await;
    let body = html! {
        h1 { (title) }
        @if let Some(d) = &a.document.description { p { (d) } }
        dl.facts {
            dt { "Model" } dd { (model_name(&a.document.model)) }
            @if let Some([lo, hi]) = a.document.alpha_range { dt { "α range" } dd { "[" (num(lo)) ", " (num(hi)) "]" } }
        }
        h2 { "Atoms σ = (U, ξ, T)" }
        pre.notation #notation { @for atom in &a.document.atoms { (for_people(&notation::atom(atom))) "\n" } }
        div.scroll { table {
            thead { tr { th scope="col" { "Atom" } th scope="col" { "U" } th scope="col" { "ξ" } th.num scope="col" { "T" } th scope="col" { "Description" } } }
            tbody { @for atom in &a.document.atoms { tr {
                td { (atom.name) }
                td { code { (atom.u.iter().map(|u| u.to_source()).collect::<Vec<_>>().join(", ")) } }
                td { code { (atom.xi.as_ref().map(|x| x.to_source()).unwrap_or_else(|| "true".into())) } }
                td.num { (num(atom.t)) }
                td { (atom.description.clone().unwrap_or_default()) }
            } } }
        } }
        (steering)
        h2 { "JSON" }
        pre { (json) }
        p { a href=(format!("/bank?alphabet_id={}", a.id)) { "Bank entries over this alphabet" } }
    };
    Ok(page(
        StatusCode::OK,
        layout(Section::Alphabets, &title, body),
    ))
}

// ---------------------------------------------------------------------------
// Submit
// ---------------------------------------------------------------------------

/// The submit form's fields.
#[derive(Debug, Default, Deserialize)]
pub struct SubmitForm {
    #[serde(default)]
    document: String,
    #[serde(default)]
    token: Option<String>,
}

fn submit_page(s: &AppState, text: &str, problem: Option<(&str, &[FieldError])>) -> Markup {
    let body = html! {
        h1 { "Submit a mission" }
        p.muted { "Paste a mission document (see " code { "examples/" } ") or choose a file; it is validated, stored and queued." }
        @if let Some((summary, fields)) = problem {
            div.errors #errors role="alert" aria-labelledby="errors-h" {
                h2 #errors-h { "The document was not accepted" }
                p { (summary) }
                @if !fields.is_empty() {
                    table #field-errors {
                        thead { tr { th scope="col" { "Field" } th scope="col" { "Problem" } } }
                        tbody { @for f in fields { tr {
                            td { code { @if f.path.is_empty() { "(document)" } @else { (f.path) } } }
                            td { (f.message) }
                        } } }
                    }
                }
            }
        }
        form method="post" action="/submit" {
            div.field {
                label for="document" { "Mission document (JSON)" }
                textarea #document name="document" spellcheck="false" required aria-describedby=[problem.map(|_| "errors")] { (text) }
            }
            div.field {
                label for="file" { "…or upload a file (needs JavaScript)" }
                input #file type="file" accept="application/json,.json";
            }
            (token_field(s, "submit-token"))
            div.actions { button #submit type="submit" { "Submit" } }
        }
    };
    layout(Section::Submit, "Submit", body)
}

/// `GET /submit`.
pub async fn submit_form(State(s): State<AppState>) -> Response {
    page(StatusCode::OK, submit_page(&s, "", None))
}

/// `POST /submit` (form): on success to the mission's page, else the form again
/// with every problem next to the field path it names.
pub async fn submit(
    State(s): State<AppState>,
    headers: HeaderMap,
    Form(f): Form<SubmitForm>,
) -> PageResult {
    let caller = check_write(&s, &headers, f.token.as_deref()).await?;
    let limit = s.config.body_limit;
    if f.document.len() > limit {
        return Ok(page(
            StatusCode::PAYLOAD_TOO_LARGE,
            submit_page(
                &s,
                "",
                Some((&format!("the document is larger than {limit} bytes"), &[])),
            ),
        ));
    }
    let result = match parse_json::<MissionDoc>(f.document.as_bytes()) {
        Ok(doc) => app::queue_as(&s, doc, Some(f.document.len()), &caller).await,
        Err(e) => Err(e),
    };
    match result {
        Ok(id) => Ok(Redirect::to(&format!("/missions/{id}")).into_response()),
        Err(ApiError::Invalid { message, details }) => Ok(page(
            StatusCode::UNPROCESSABLE_ENTITY,
            submit_page(&s, &f.document, Some((&message, &details))),
        )),
        Err(e @ ApiError::BadRequest { .. }) => Ok(page(
            StatusCode::BAD_REQUEST,
            submit_page(&s, &f.document, Some((&e.to_string(), &[]))),
        )),
        Err(e) => Err(e.into()),
    }
}
