//! Who may see and use the pages (docs/http.md, "Keys and scopes"). On a
//! `--private` server every page needs a key with the `read` scope: the
//! sign-in form takes it the way the write forms take the token (a `token`
//! field), checks it, and keeps it in an HttpOnly, SameSite=Strict cookie,
//! which the pages, their pictures and their event streams (`/v1`, GET only)
//! then present. Writes still carry the key in their form's field (and are
//! checked to come from this origin); a submit key cancels only its own missions.

use super::{layout, page, PageError, PageResult, Section};
use crate::service::auth::{self, Caller, KEY_COOKIE};
use crate::service::error::ApiError;
use crate::service::AppState;
use axum::extract::{Form, Query, Request, State};
use axum::http::{header, HeaderMap, HeaderValue, Method, StatusCode};
use axum::middleware::Next;
use axum::response::{IntoResponse, Redirect, Response};
use maud::html;
use mdle_wire::keys::Scope;
use serde::Deserialize;

/// The pages' layer: on a private server, a GET of any page but the sign-in
/// form and the assets needs a `read` key (the cookie, or the header);
/// without one, the sign-in form with 401.
pub async fn guard(State(s): State<AppState>, req: Request, next: Next) -> Response {
    let path = req.uri().path();
    let open = !s.config.private
        || path.starts_with("/assets/")
        || path == "/signin"
        || !matches!(*req.method(), Method::GET | Method::HEAD);
    if open {
        return next.run(req).await;
    }
    let presented = auth::bearer_of(req.headers()).or_else(|| auth::cookie_of(req.headers()));
    let next_path = req
        .uri()
        .path_and_query()
        .map(|p| p.as_str().to_string())
        .unwrap_or_else(|| "/".into());
    let checked = match auth::identify(&s, presented).await {
        Ok(caller) => caller.check(Scope::Read, &s.config),
        Err(e) => Err(e),
    };
    match checked {
        Ok(()) => next.run(req).await,
        Err(ApiError::Forbidden(m)) => PageError::new(StatusCode::FORBIDDEN, m).into_response(),
        Err(e @ (ApiError::Unauthorized | ApiError::Unauthenticated(_))) => signin_page(
            &s,
            StatusCode::UNAUTHORIZED,
            &next_path,
            Some(&e.to_string()),
        ),
        Err(e) => PageError::from(e).into_response(),
    }
}

/// `?next=`: where to go once signed in.
#[derive(Debug, Default, Deserialize)]
pub struct NextQuery {
    next: Option<String>,
}

/// A local path to go back to (`/…`, never `//host` nor a scheme).
fn local(next: Option<&str>) -> String {
    next.filter(|n| n.starts_with('/') && !n.starts_with("//") && !n.contains('\\'))
        .unwrap_or("/")
        .to_string()
}

fn signin_page(s: &AppState, status: StatusCode, next: &str, problem: Option<&str>) -> Response {
    let _ = s;
    page(
        status,
        layout(
            Section::Bank,
            "Sign in",
            html! {
                h1 { "Sign in" }
                @if let Some(p) = problem { p.errors role="alert" { (p) } }
                p { "This server is private: its pages need an API key with the "
                    code { "read" } " scope (" code { "mdle keys create NAME --scope read" } ")." }
                form method="post" action="/signin" {
                    input type="hidden" name="next" value=(next);
                    div.field {
                        label for="signin-token" {
                            "API key "
                            span.muted { "(kept for this tab, and in a cookie for the pages)" }
                        }
                        input type="password" id="signin-token" name="token" autocomplete="off" required;
                    }
                    div.actions { button #signin type="submit" { "Sign in" } }
                }
            },
        ),
    )
}

/// `GET /signin`: the sign-in form.
pub async fn signin_form(State(s): State<AppState>, Query(q): Query<NextQuery>) -> Response {
    signin_page(&s, StatusCode::OK, &local(q.next.as_deref()), None)
}

/// The sign-in form's fields.
#[derive(Debug, Deserialize)]
pub struct SigninForm {
    #[serde(default)]
    token: String,
    #[serde(default)]
    next: Option<String>,
}

/// `POST /signin` (form): checks the key (from this origin, with the `read`
/// scope), keeps it in the cookie and goes back to the page asked for.
pub async fn signin(
    State(s): State<AppState>,
    headers: HeaderMap,
    Form(f): Form<SigninForm>,
) -> PageResult {
    super::check_origin(&headers)?;
    let next = local(f.next.as_deref());
    let key = f.token.trim();
    let checked = match auth::identify(&s, Some(key).filter(|k| !k.is_empty())).await {
        Ok(Caller::Anonymous) => Err(ApiError::Unauthenticated("enter an API key".into())),
        Ok(caller) => caller.check(Scope::Read, &s.config),
        Err(e) => Err(e),
    };
    if let Err(e) = checked {
        return Ok(signin_page(&s, e.status(), &next, Some(&e.to_string())));
    }
    let secure = headers
        .get("x-forwarded-proto")
        .and_then(|v| v.to_str().ok())
        .is_some_and(|v| v.eq_ignore_ascii_case("https"));
    let cookie = format!(
        "{KEY_COOKIE}={key}; Path=/; HttpOnly; SameSite=Strict{}",
        if secure { "; Secure" } else { "" }
    );
    let mut r = Redirect::to(&next).into_response();
    if let Ok(v) = HeaderValue::from_str(&cookie) {
        r.headers_mut().insert(header::SET_COOKIE, v);
    }
    Ok(r)
}

/// `POST /signout` (form): forgets the cookie.
pub async fn signout(headers: HeaderMap) -> PageResult {
    super::check_origin(&headers)?;
    let mut r = Redirect::to("/signin").into_response();
    r.headers_mut().insert(
        header::SET_COOKIE,
        HeaderValue::from_static("mdle_key=; Path=/; HttpOnly; SameSite=Strict; Max-Age=0"),
    );
    Ok(r)
}

/// A write from a page: from this origin, by a caller with the `submit`
/// scope (the form's `token` field, else the `Authorization` header; never
/// the cookie alone). The caller, for its own missions and `submitted_by`.
pub(crate) async fn check_write(
    state: &AppState,
    headers: &HeaderMap,
    token: Option<&str>,
) -> Result<Caller, PageError> {
    super::check_origin(headers)?;
    let given = token
        .filter(|t| !t.is_empty())
        .or_else(|| auth::bearer_of(headers));
    let checked = match auth::identify(state, given).await {
        Ok(caller) => caller.check(Scope::Submit, &state.config).map(|()| caller),
        Err(e) => Err(e),
    };
    checked.map_err(|e| match e {
        ApiError::Unauthorized | ApiError::Unauthenticated(_) => PageError::new(
            StatusCode::UNAUTHORIZED,
            "this server needs its API token for writes: enter it in the form's token field",
        ),
        other => other.into(),
    })
}
