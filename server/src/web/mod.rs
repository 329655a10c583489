//! The web pages (issue 10): the bank, its entries, missions (live over SSE),
//! worlds, alphabets and a submit form, served by the same binary next to the
//! JSON API. HTML is rendered here from compile-time-checked `maud` templates;
//! the stylesheet and the small script are embedded in the binary.
//!
//! Reads go through the same store and service functions as the `/v1` routes.
//! Writes are HTML forms posted to these pages (`/submit`, `/missions/{id}/cancel`,
//! `/bank/{id}/replay`): each is checked to come from this origin (`Origin`,
//! else `Sec-Fetch-Site`) and, when a token is configured, to carry it in its
//! `token` field (the script keeps it in the tab's sessionStorage); an API
//! key in that field is that key (its scopes, its own missions). On a
//! `--private` server every page needs a `read` key ([`access`]: a sign-in
//! form and a cookie).

mod access;
mod live;
mod machines;
mod pages;
mod skills;
mod steering;
mod timeline;

use crate::service::error::ApiError;
use crate::service::AppState;
pub(crate) use access::check_write;
pub use access::guard;
use axum::extract::DefaultBodyLimit;
use axum::http::{header, HeaderMap, StatusCode};
use axum::response::{IntoResponse, Response};
use axum::routing::{get, post};
use axum::Router;
use maud::{html, Markup, PreEscaped, DOCTYPE};

/// The stylesheet, embedded.
const STYLE: &str = include_str!("assets/style.css");
/// The script, embedded.
const SCRIPT: &str = include_str!("assets/app.js");

/// Every page route, as `(method, path)`; not part of the JSON API (`openapi.yaml`).
pub const PAGES: &[(&str, &str)] = &[
    ("GET", "/"),
    ("GET", "/bank"),
    ("GET", "/bank/{id}"),
    ("GET", "/bank/{id}/thumbnail.svg"),
    ("POST", "/bank/{id}/replay"),
    ("GET", "/missions"),
    ("GET", "/missions/live"),
    ("GET", "/missions/{id}"),
    ("POST", "/missions/{id}/cancel"),
    ("GET", "/worlds"),
    ("GET", "/worlds/{id}"),
    ("GET", "/alphabets"),
    ("GET", "/alphabets/{id}"),
    ("GET", "/submit"),
    ("POST", "/submit"),
    ("GET", "/assets/style.css"),
    ("GET", "/assets/app.js"),
    ("GET", "/signin"),
    ("POST", "/signin"),
    ("POST", "/signout"),
];

/// The page routes (merged into the service's router, outside the bearer-token layer
/// of `/v1`: page forms carry the token in a field and are checked here).
pub fn router() -> Router<AppState> {
    Router::new()
        .route("/", get(pages::bank))
        .route("/bank", get(pages::bank))
        .route("/bank/{id}", get(pages::entry))
        .route("/bank/{id}/thumbnail.svg", get(pages::thumbnail))
        .route("/bank/{id}/replay", post(pages::replay))
        .route("/missions", get(pages::missions))
        .route("/missions/live", get(live::missions))
        .route("/missions/{id}", get(pages::mission))
        .route("/missions/{id}/cancel", post(pages::cancel))
        .route("/worlds", get(pages::worlds))
        .route("/worlds/{id}", get(pages::world))
        .route("/alphabets", get(pages::alphabets))
        .route("/alphabets/{id}", get(pages::alphabet))
        .route("/submit", get(pages::submit_form).post(pages::submit))
        .route("/assets/style.css", get(style))
        .route("/assets/app.js", get(script))
        .route("/signin", get(access::signin_form).post(access::signin))
        .route("/signout", post(access::signout))
        // A pasted document is form-encoded: leave room for the API's body limit.
        .layer(DefaultBodyLimit::max(4 * mdle_wire::limits::BODY_LIMIT))
}

async fn style() -> Response {
    asset("text/css; charset=utf-8", STYLE)
}

async fn script() -> Response {
    asset("text/javascript; charset=utf-8", SCRIPT)
}

fn asset(content_type: &'static str, body: &'static str) -> Response {
    (
        [
            (header::CONTENT_TYPE, content_type),
            (header::CACHE_CONTROL, "public, max-age=300"),
        ],
        body,
    )
        .into_response()
}

/// Which section of the navigation a page belongs to.
#[derive(Clone, Copy, PartialEq, Eq)]
pub(crate) enum Section {
    Bank,
    Missions,
    Worlds,
    Alphabets,
    Submit,
}

/// The frame of every page: head, skip link, navigation, main.
pub(crate) fn layout(section: Section, title: &str, body: Markup) -> Markup {
    let nav = [
        (Section::Bank, "/bank", "Bank"),
        (Section::Missions, "/missions", "Missions"),
        (Section::Worlds, "/worlds", "Worlds"),
        (Section::Alphabets, "/alphabets", "Alphabets"),
        (Section::Submit, "/submit", "Submit"),
    ];
    html! {
        (DOCTYPE)
        html lang="en" {
            head {
                meta charset="utf-8";
                meta name="viewport" content="width=device-width, initial-scale=1";
                title { (title) " · MDLe bank" }
                link rel="stylesheet" href="/assets/style.css";
                script src="/assets/app.js" defer {}
            }
            body {
                a.skip href="#main" { "Skip to content" }
                header.site {
                    a.brand href="/" { "MDLe behavior bank" }
                    nav aria-label="Sections" {
                        ul {
                            @for (s, href, label) in nav {
                                li {
                                    @if s == section {
                                        a href=(href) aria-current="page" { (label) }
                                    } @else {
                                        a href=(href) { (label) }
                                    }
                                }
                            }
                        }
                    }
                }
                main #main {
                    (body)
                }
            }
        }
    }
}

/// An HTML page as a response.
pub(crate) fn page(status: StatusCode, markup: Markup) -> Response {
    (
        status,
        [(header::CONTENT_TYPE, "text/html; charset=utf-8")],
        markup.into_string(),
    )
        .into_response()
}

/// An error shown as a page.
#[derive(Debug)]
pub(crate) struct PageError {
    status: StatusCode,
    message: String,
}

impl PageError {
    pub(crate) fn new(status: StatusCode, message: impl Into<String>) -> PageError {
        PageError {
            status,
            message: message.into(),
        }
    }

    pub(crate) fn not_found(message: impl Into<String>) -> PageError {
        PageError::new(StatusCode::NOT_FOUND, message)
    }
}

impl From<ApiError> for PageError {
    fn from(e: ApiError) -> Self {
        let message = match &e {
            ApiError::Internal(_) => "internal error (logged)".to_string(),
            other => other.to_string(),
        };
        if let ApiError::Internal(m) = &e {
            tracing::error!(error = %m, "page failed");
        }
        PageError::new(e.status(), message)
    }
}

impl From<crate::store::StoreError> for PageError {
    fn from(e: crate::store::StoreError) -> Self {
        ApiError::from(e).into()
    }
}

impl IntoResponse for PageError {
    fn into_response(self) -> Response {
        let title = self
            .status
            .canonical_reason()
            .unwrap_or("Error")
            .to_string();
        page(
            self.status,
            layout(
                Section::Bank,
                &title,
                html! {
                    h1 { (self.status.as_u16()) " " (title) }
                    p.errors role="alert" { (self.message) }
                    p { a href="/" { "Back to the bank" } }
                },
            ),
        )
    }
}

/// The 404 page of a path outside `/v1` asked for by a browser.
pub fn not_found_page(path: &str) -> Response {
    PageError::not_found(format!("no page at {path}")).into_response()
}

pub(crate) type PageResult = Result<Response, PageError>;

/// A resource id from a path segment (a 404 page unless a positive integer).
pub(crate) fn parse_id(raw: &str) -> Result<i64, PageError> {
    raw.parse::<i64>()
        .ok()
        .filter(|id| *id >= 1)
        .ok_or_else(|| PageError::not_found(format!("no resource with id {raw:?}")))
}

/// Checks that a write from a page comes from this origin (`Origin`, else
/// `Sec-Fetch-Site`); who may write is [`access::check_write`]'s.
pub(crate) fn check_origin(headers: &HeaderMap) -> Result<(), PageError> {
    let text = |h: header::HeaderName| headers.get(h).and_then(|v| v.to_str().ok());
    let host = text(header::HOST).unwrap_or("");
    if let Some(origin) = text(header::ORIGIN) {
        let ours = origin
            .strip_prefix("http://")
            .or_else(|| origin.strip_prefix("https://"))
            .is_some_and(|rest| rest == host);
        if !ours {
            return Err(PageError::new(
                StatusCode::FORBIDDEN,
                format!("cross-site request refused (origin {origin}, host {host})"),
            ));
        }
    } else if let Some(site) = headers.get("sec-fetch-site").and_then(|v| v.to_str().ok()) {
        if !matches!(site, "same-origin" | "none") {
            return Err(PageError::new(
                StatusCode::FORBIDDEN,
                format!("cross-site request refused (Sec-Fetch-Site: {site})"),
            ));
        }
    }
    Ok(())
}

/// The token field of a write form (only when the server has a token).
pub(crate) fn token_field(state: &AppState, id: &str) -> Markup {
    html! {
        @if state.config.token.is_some() {
            div.field {
                label for=(id) {
                    "API token "
                    span.muted { "(kept for this tab only)" }
                }
                input type="password" id=(id) name="token" autocomplete="off" required;
            }
        }
    }
}

/// A number for a person: up to 3 decimals, trailing zeros dropped.
pub(crate) fn num(v: f64) -> String {
    if !v.is_finite() {
        return mdle_wire::notation::number(v);
    }
    let s = format!("{v:.3}");
    let s = s.trim_end_matches('0').trim_end_matches('.');
    if s == "-0" {
        "0".into()
    } else {
        s.into()
    }
}

/// A line of printed notation for people: every number longer than six
/// significant digits rounded, its exact literal on hover (`title`); the
/// JSON beside it and the API keep the exact values.
pub(crate) fn for_people(line: &str) -> Markup {
    html! {
        @for piece in mdle_wire::notation::for_people(line) {
            @match piece {
                mdle_wire::notation::Piece::Text(t) => (t),
                mdle_wire::notation::Piece::Number { shown, exact } => {
                    span.exact title=(exact) { (shown) }
                }
            }
        }
    }
}

/// A state vector for a person.
pub(crate) fn vector(v: &[f64]) -> String {
    let parts: Vec<String> = v.iter().map(|x| num(*x)).collect();
    format!("({})", parts.join(", "))
}

/// An SVG drawn by the service, placed inline.
pub(crate) fn inline_svg(svg: &str) -> Markup {
    let svg = svg.trim_start();
    let svg = svg
        .strip_prefix("<?xml")
        .and_then(|rest| rest.split_once("?>").map(|(_, r)| r))
        .unwrap_or(svg);
    PreEscaped(svg.to_string())
}
