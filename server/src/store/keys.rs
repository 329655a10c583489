//! The store's view of an API key (docs/http.md, "Keys and scopes"): its row
//! as stored, with the SHA-256 of its secret and never the secret.

use super::codec::from_name;
use super::error::Result;
use mdle_wire::keys::{ApiKey, Scope};

/// An API key's row.
#[derive(Clone, Debug, sqlx::FromRow)]
pub struct KeyRow {
    /// Id.
    pub id: i64,
    /// Name.
    pub name: String,
    /// Scopes, space-separated (`read submit`).
    pub scopes: String,
    /// SHA-256 of the secret, 64 lowercase hex digits.
    pub secret_hash: String,
    /// Made at.
    pub created_at: String,
    /// Last used at (written at most once a minute per replica).
    pub last_used_at: Option<String>,
    /// Revoked at; a revoked key authenticates nothing.
    pub revoked_at: Option<String>,
}

/// The columns of [`KeyRow`].
pub(super) const KEY_COLUMNS: &str =
    "id, name, scopes, secret_hash, created_at, last_used_at, revoked_at";

/// Scopes as stored.
pub fn scopes_text(scopes: &[Scope]) -> String {
    let mut s: Vec<Scope> = scopes.to_vec();
    s.sort_unstable();
    s.dedup();
    s.iter().map(|s| s.as_str()).collect::<Vec<_>>().join(" ")
}

impl KeyRow {
    /// The scopes it holds.
    pub fn scope_list(&self) -> Result<Vec<Scope>> {
        self.scopes
            .split_whitespace()
            .map(|s| from_name("key scope", s, Scope::parse))
            .collect()
    }

    /// The listed view (no hash).
    pub fn key(&self) -> Result<ApiKey> {
        Ok(ApiKey {
            id: self.id,
            name: self.name.clone(),
            scopes: self.scope_list()?,
            created_at: self.created_at.clone(),
            last_used_at: self.last_used_at.clone(),
        })
    }
}
