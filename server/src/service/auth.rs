//! Who is asking and what they may do (docs/http.md, "Keys and scopes"),
//! checked in one place: by the `/v1` layer on every request and by the web
//! pages (`crate::web`), which may carry the bearer in a form field or a cookie.
//!
//! A bearer is the server's `--token` (the bootstrap **admin** key) or an API
//! key `mdle_<id>_<64 hex digits>`: the key's row is read by its id on every
//! request (no cache, so a revocation holds on the next request on every
//! replica) and the SHA-256 of the presented secret compared with the stored
//! one in constant time. Without a `--token` the server is open as before:
//! a request with no bearer may do everything (`--private` needs a token).

use super::error::ApiError;
use super::AppState;
use axum::extract::{FromRequestParts, Request, State};
use axum::http::request::Parts;
use axum::http::{header, HeaderMap, Method};
use axum::middleware::Next;
use axum::response::{IntoResponse, Response};
use mdle_wire::keys::{Scope, Submitter};
use sha2::{Digest, Sha256};

/// The prefix of every API key's secret.
pub const KEY_PREFIX: &str = "mdle_";

/// The cookie the web pages keep a key in (HttpOnly, SameSite=Strict), read
/// for GET requests only.
pub const KEY_COOKIE: &str = "mdle_key";

/// Who made a request.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum Caller {
    /// No bearer.
    Anonymous,
    /// The server's `--token`: the bootstrap admin key.
    Bootstrap,
    /// An API key.
    Key {
        /// Its id.
        id: i64,
        /// Its name.
        name: String,
        /// What it may do.
        scopes: Vec<Scope>,
    },
}

impl Caller {
    /// The key id, for the access log and the metrics (never a secret).
    pub fn key_id(&self) -> Option<i64> {
        match self {
            Caller::Key { id, .. } => Some(*id),
            _ => None,
        }
    }

    /// What a mission it submits records as `submitted_by`.
    pub fn submitter(&self) -> Option<Submitter> {
        match self {
            Caller::Key { id, name, .. } => Some(Submitter {
                id: *id,
                name: name.clone(),
            }),
            _ => None,
        }
    }

    /// Whether it may do what `scope` guards on a server with `config`.
    /// `Err` is the answer: 401 for an anonymous caller that needs a key,
    /// 403 for a key without the scope.
    pub fn check(&self, scope: Scope, config: &super::Config) -> Result<(), ApiError> {
        match self {
            Caller::Bootstrap => Ok(()),
            Caller::Key { scopes, name, id } => {
                if scope.granted_by(scopes) {
                    Ok(())
                } else {
                    Err(ApiError::Forbidden(format!(
                        "key {id} ({name}) lacks the `{}` scope",
                        scope.as_str()
                    )))
                }
            }
            Caller::Anonymous => {
                let open = config.token.is_none() && !config.private;
                let public_read = scope == Scope::Read && !config.private;
                if open || public_read {
                    Ok(())
                } else if config.private && scope == Scope::Read {
                    Err(ApiError::Unauthenticated(
                        "this server is private: reads need an API key with the `read` scope"
                            .into(),
                    ))
                } else {
                    Err(ApiError::Unauthorized)
                }
            }
        }
    }

    /// Whether it may act on (cancel, steer) a mission submitted by `owner`:
    /// a key without `admin` only on its own. Call after [`Caller::check`].
    pub fn check_owner(&self, mission: i64, owner: Option<i64>) -> Result<(), ApiError> {
        match self {
            Caller::Key { id, scopes, .. }
                if !Scope::Admin.granted_by(scopes) && owner != Some(*id) =>
            {
                Err(ApiError::Forbidden(format!(
                    "mission {mission} was not submitted by key {id}"
                )))
            }
            _ => Ok(()),
        }
    }
}

impl<S: Send + Sync> FromRequestParts<S> for Caller {
    type Rejection = std::convert::Infallible;

    /// The caller the `/v1` layer identified (anonymous outside it).
    async fn from_request_parts(parts: &mut Parts, _: &S) -> Result<Self, Self::Rejection> {
        Ok(parts
            .extensions
            .get::<Caller>()
            .cloned()
            .unwrap_or(Caller::Anonymous))
    }
}

/// The key id of an answer, put in its extensions for the access log.
#[derive(Clone, Copy, Debug)]
pub struct AnsweredFor(pub i64);

/// The scope a `/v1` request needs; `None` for the public routes.
pub fn scope_of(method: &Method, path: &str) -> Option<Scope> {
    if matches!(path, "/healthz" | "/readyz" | "/openapi.yaml") {
        return None;
    }
    if path == "/v1/keys" || path.starts_with("/v1/keys/") || path == "/v1/bank/import" {
        return Some(Scope::Admin);
    }
    // Deleting a mission (docs/limits.md, "Storage") is an admin's act.
    if *method == Method::DELETE && path.starts_with("/v1/missions/") {
        return Some(Scope::Admin);
    }
    if matches!(*method, Method::GET | Method::HEAD | Method::OPTIONS) {
        Some(Scope::Read)
    } else {
        Some(Scope::Submit)
    }
}

/// The `/v1` layer: identifies the caller (the `Authorization` header, or the
/// pages' cookie on a GET), checks the scope the route needs, and hands the
/// [`Caller`] to the handler.
pub(crate) async fn auth(State(state): State<AppState>, mut req: Request, next: Next) -> Response {
    let Some(scope) = scope_of(req.method(), req.uri().path()) else {
        return next.run(req).await;
    };
    let read = matches!(*req.method(), Method::GET | Method::HEAD);
    let presented = bearer_of(req.headers())
        .or_else(|| read.then(|| cookie_of(req.headers())).flatten())
        .map(str::to_string);
    let caller = match identify(&state, presented.as_deref()).await {
        Ok(c) => c,
        Err(e) => return e.into_response(),
    };
    if let Err(e) = caller.check(scope, &state.config) {
        if let Some(id) = caller.key_id() {
            state.keys.refused(id, "forbidden");
        }
        return tagged(e.into_response(), &caller);
    }
    req.extensions_mut().insert(caller.clone());
    tagged(next.run(req).await, &caller)
}

/// An answer with the caller's key id for the access log.
fn tagged(mut r: Response, caller: &Caller) -> Response {
    if let Some(id) = caller.key_id() {
        r.extensions_mut().insert(AnsweredFor(id));
    }
    r
}

/// The caller presenting `bearer` (`None`: anonymous). 401 when it is neither
/// the server's token nor a live key; the message never repeats the bearer.
pub async fn identify(state: &AppState, bearer: Option<&str>) -> Result<Caller, ApiError> {
    let Some(given) = bearer.filter(|b| !b.is_empty()) else {
        return Ok(Caller::Anonymous);
    };
    if let Some(token) = &state.config.token {
        if accepts(token, Some(given)) {
            return Ok(Caller::Bootstrap);
        }
    }
    if !given.starts_with(KEY_PREFIX) {
        // A token-less server ignores a bearer that is no key, as it always has.
        return match state.config.token {
            None => Ok(Caller::Anonymous),
            Some(_) => Err(ApiError::Unauthenticated(
                "the bearer is neither this server's token nor an API key".into(),
            )),
        };
    }
    let Some((id, secret)) = parse_key(given) else {
        return Err(ApiError::Unauthenticated(
            "malformed API key (expected mdle_<id>_<64 lowercase hex digits>)".into(),
        ));
    };
    let row = state.store.key_by_id(id).await?;
    let Some(row) = row.filter(|r| hash_matches(&r.secret_hash, secret)) else {
        return Err(ApiError::Unauthenticated("unknown API key".into()));
    };
    if row.revoked_at.is_some() {
        return Err(ApiError::Unauthenticated(format!(
            "API key {id} was revoked"
        )));
    }
    state.keys.used(&state.store, id);
    Ok(Caller::Key {
        id,
        name: row.name.clone(),
        scopes: row.scope_list()?,
    })
}

/// The id and secret of a key `mdle_<id>_<64 lowercase hex digits>`; `None`
/// for anything else (other cases, lengths or characters).
pub fn parse_key(key: &str) -> Option<(i64, &str)> {
    let rest = key.strip_prefix(KEY_PREFIX)?;
    let (id, secret) = rest.split_once('_')?;
    let id_ok = !id.is_empty() && id.len() <= 18 && id.bytes().all(|b| b.is_ascii_digit());
    let secret_ok = secret.len() == 64
        && secret
            .bytes()
            .all(|b| matches!(b, b'0'..=b'9' | b'a'..=b'f'));
    if !(id_ok && secret_ok) {
        return None;
    }
    Some((id.parse().ok().filter(|i| *i >= 1)?, secret))
}

/// SHA-256 of a secret, 64 lowercase hex digits: what the store keeps.
pub fn hash_secret(secret: &str) -> String {
    let digest = Sha256::digest(secret.as_bytes());
    digest.iter().map(|b| format!("{b:02x}")).collect()
}

/// Whether `secret` hashes to `stored` (compared in constant time).
pub fn hash_matches(stored: &str, secret: &str) -> bool {
    constant_time_eq(stored.as_bytes(), hash_secret(secret).as_bytes())
}

/// A new secret: 32 bytes of the operating system's randomness, in hex.
pub fn new_secret() -> Result<String, ApiError> {
    let mut bytes = [0u8; 32];
    getrandom::getrandom(&mut bytes)
        .map_err(|e| ApiError::Internal(format!("no randomness for a key: {e}")))?;
    Ok(bytes.iter().map(|b| format!("{b:02x}")).collect())
}

/// The key the web pages keep in their cookie.
pub fn cookie_of(headers: &HeaderMap) -> Option<&str> {
    headers
        .get_all(header::COOKIE)
        .iter()
        .filter_map(|v| v.to_str().ok())
        .flat_map(|v| v.split(';'))
        .filter_map(|c| c.trim().split_once('='))
        .find(|(name, _)| *name == KEY_COOKIE)
        .map(|(_, value)| value.trim())
        .filter(|v| !v.is_empty())
}

/// The token of a request's `Authorization: Bearer <token>` header.
pub fn bearer_of(headers: &HeaderMap) -> Option<&str> {
    headers
        .get(header::AUTHORIZATION)
        .and_then(|v| v.to_str().ok())
        .and_then(bearer)
}

/// The token of an `Authorization: Bearer <token>` header value; the scheme
/// name is case-insensitive (RFC 9110 §11.1), spaces around the token are ignored.
pub fn bearer(v: &str) -> Option<&str> {
    let (scheme, token) = v.trim_start().split_once(' ')?;
    scheme.eq_ignore_ascii_case("bearer").then(|| token.trim())
}

/// Whether `given` is the `expected` token (compared in constant time).
pub fn accepts(expected: &str, given: Option<&str>) -> bool {
    given.is_some_and(|g| constant_time_eq(g.as_bytes(), expected.as_bytes()))
}

/// Whether `a == b`, in a time that depends on their lengths only, never on
/// where they first differ: every byte pair is looked at, the differences
/// OR-ed together, and the one branch taken at the end.
pub fn constant_time_eq(a: &[u8], b: &[u8]) -> bool {
    a.len() == b.len() && a.iter().zip(b).fold(0u8, |acc, (x, y)| acc | (x ^ y)) == 0
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_scheme_is_case_insensitive_and_the_token_trimmed() {
        assert_eq!(bearer("Bearer abc"), Some("abc"));
        assert_eq!(bearer("bearer abc"), Some("abc"));
        assert_eq!(bearer("BEARER  abc "), Some("abc"));
        assert_eq!(bearer("Basic abc"), None);
        assert_eq!(bearer("Bearer"), None);
        assert!(accepts("abc", Some("abc")));
        assert!(!accepts("abc", Some("abd")));
        assert!(!accepts("abc", Some("ab")));
        assert!(!accepts("abc", None));
    }

    #[test]
    fn constant_time_eq_is_equality_whatever_the_first_difference() {
        let a = [7u8; 64];
        assert!(constant_time_eq(&a, &a));
        assert!(constant_time_eq(b"", b""));
        // A difference at every position, and in every bit, is seen.
        for i in 0..64 {
            for bit in 0..8 {
                let mut b = a;
                b[i] ^= 1 << bit;
                assert!(!constant_time_eq(&a, &b), "byte {i} bit {bit}");
            }
        }
        assert!(!constant_time_eq(&a, &a[..63]));
        assert!(!constant_time_eq(b"", b"x"));
    }

    #[test]
    fn keys_parse_only_in_their_exact_form() {
        let secret = "0123456789abcdef".repeat(4);
        let key = format!("mdle_12_{secret}");
        assert_eq!(parse_key(&key), Some((12, secret.as_str())));
        for bad in [
            format!("MDLE_12_{secret}"),
            format!("mdle_12_{}", secret.to_uppercase()),
            format!("mdle_12_{}", &secret[1..]),
            format!("mdle_12_{secret}0"),
            format!("mdle__{secret}"),
            format!("mdle_0_{secret}"),
            format!("mdle_-1_{secret}"),
            format!("mdle_x_{secret}"),
            format!("mdle_12{secret}"),
            format!("mdle_12_{}g", &secret[1..]),
            format!("mdle_99999999999999999999_{secret}"),
            "mdle_".into(),
            String::new(),
        ] {
            assert_eq!(parse_key(&bad), None, "{bad}");
        }
    }

    #[test]
    fn a_secret_is_stored_as_its_sha256() {
        // FIPS 180-2's test vector.
        assert_eq!(
            hash_secret("abc"),
            "ba7816bf8f01cfea414140de5dae2223b00361a396177a9cb410ff61f20015ad"
        );
        assert!(hash_matches(&hash_secret("s1"), "s1"));
        assert!(!hash_matches(&hash_secret("s1"), "s2"));
        let a = new_secret().unwrap();
        let b = new_secret().unwrap();
        assert_eq!(a.len(), 64);
        assert_ne!(a, b);
        assert!(parse_key(&format!("mdle_1_{a}")).is_some());
    }

    #[test]
    fn routes_need_their_scope() {
        assert_eq!(scope_of(&Method::GET, "/healthz"), None);
        assert_eq!(scope_of(&Method::GET, "/readyz"), None);
        assert_eq!(scope_of(&Method::GET, "/openapi.yaml"), None);
        assert_eq!(scope_of(&Method::GET, "/v1/bank"), Some(Scope::Read));
        assert_eq!(scope_of(&Method::GET, "/metrics"), Some(Scope::Read));
        assert_eq!(scope_of(&Method::POST, "/v1/missions"), Some(Scope::Submit));
        assert_eq!(
            scope_of(&Method::POST, "/v1/bank/import"),
            Some(Scope::Admin)
        );
        assert_eq!(scope_of(&Method::GET, "/v1/keys"), Some(Scope::Admin));
        assert_eq!(scope_of(&Method::DELETE, "/v1/keys/3"), Some(Scope::Admin));
        assert_eq!(
            scope_of(&Method::DELETE, "/v1/missions/3"),
            Some(Scope::Admin)
        );
    }

    #[test]
    fn the_cookie_is_found_among_others() {
        let mut h = HeaderMap::new();
        h.insert(header::COOKIE, "a=1; mdle_key=k; b=2".parse().unwrap());
        assert_eq!(cookie_of(&h), Some("k"));
        h.insert(header::COOKIE, "mdle_keyx=1".parse().unwrap());
        assert_eq!(cookie_of(&h), None);
    }
}
