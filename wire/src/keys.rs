//! API keys (docs/http.md, "Keys and scopes"): what `POST /v1/keys` takes and
//! answers, what `GET /v1/keys` lists, the scopes a key holds and who
//! submitted a mission (`submitted_by`).

use serde::{Deserialize, Serialize};

/// Longest key name, in characters.
pub const MAX_KEY_NAME: usize = 100;

/// What a key may do. `admin` includes `submit`, which includes `read`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Scope {
    /// Every GET (and, on a `--private` server, the streams, pictures and pages).
    Read,
    /// `read`, plus POST of missions, worlds, alphabets, replays and analyses,
    /// and cancel and CIV of its own missions.
    Submit,
    /// Everything: the bank import, others' missions, keys.
    Admin,
}

impl Scope {
    /// Every scope, weakest first.
    pub const ALL: [Scope; 3] = [Scope::Read, Scope::Submit, Scope::Admin];

    /// Its name on the wire (`read`, `submit`, `admin`).
    pub fn as_str(self) -> &'static str {
        match self {
            Scope::Read => "read",
            Scope::Submit => "submit",
            Scope::Admin => "admin",
        }
    }

    /// Parses [`Scope::as_str`].
    pub fn parse(s: &str) -> Option<Scope> {
        Scope::ALL.into_iter().find(|v| v.as_str() == s)
    }

    /// Whether a key holding `held` may do what `self` guards.
    pub fn granted_by(self, held: &[Scope]) -> bool {
        held.iter().any(|h| *h >= self)
    }
}

/// `POST /v1/keys`: a new key's name (1 to [`MAX_KEY_NAME`] characters of
/// text) and scopes (at least one).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct NewKey {
    /// A name for people (`ci`, `alice`); not unique.
    pub name: String,
    /// What it may do.
    pub scopes: Vec<Scope>,
}

/// A key as listed by `GET /v1/keys` (never its secret).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ApiKey {
    /// Id, as in `DELETE /v1/keys/{id}` and `submitted_by.id`.
    pub id: i64,
    /// Its name.
    pub name: String,
    /// What it may do.
    pub scopes: Vec<Scope>,
    /// When it was made (RFC 3339).
    pub created_at: String,
    /// When a request last used it (to the minute), if ever.
    pub last_used_at: Option<String>,
}

/// The 201 of `POST /v1/keys`: the key with its secret, shown this once.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct CreatedKey {
    /// Id.
    pub id: i64,
    /// Its name.
    pub name: String,
    /// What it may do.
    pub scopes: Vec<Scope>,
    /// When it was made (RFC 3339).
    pub created_at: String,
    /// The bearer secret (`mdle_<id>_<64 hex digits>`); the server keeps only its hash.
    pub secret: String,
}

/// The key that submitted a mission.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct Submitter {
    /// The key's id.
    pub id: i64,
    /// The key's name when it submitted.
    pub name: String,
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn admin_includes_submit_which_includes_read() {
        assert!(Scope::Read.granted_by(&[Scope::Submit]));
        assert!(Scope::Submit.granted_by(&[Scope::Admin]));
        assert!(Scope::Read.granted_by(&[Scope::Admin]));
        assert!(!Scope::Submit.granted_by(&[Scope::Read]));
        assert!(!Scope::Admin.granted_by(&[Scope::Read, Scope::Submit]));
        assert!(!Scope::Read.granted_by(&[]));
        for s in Scope::ALL {
            let name = serde_json::to_value(s).unwrap();
            assert_eq!(name, s.as_str());
            assert_eq!(serde_json::from_value::<Scope>(name).unwrap(), s);
            assert_eq!(Scope::parse(s.as_str()), Some(s));
        }
    }
}
