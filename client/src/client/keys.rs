//! Client methods of `/v1/keys` (docs/http.md, "Keys and scopes"); each needs
//! an admin bearer (the server's token or an `admin` key).

use super::{Client, Result};
use mdle_wire::api::Page;
use mdle_wire::keys::{ApiKey, CreatedKey, NewKey, Scope};
use reqwest::Method;

impl Client {
    /// `POST /v1/keys`: a new key; its `secret` is in this answer only.
    pub async fn create_key(&self, name: &str, scopes: &[Scope]) -> Result<CreatedKey> {
        let body = NewKey {
            name: name.to_string(),
            scopes: scopes.to_vec(),
        };
        self.json(self.request(Method::POST, "/v1/keys").json(&body))
            .await
    }

    /// `GET /v1/keys`: one page of the keys not revoked (no secrets).
    pub async fn keys(&self, limit: Option<u32>, cursor: Option<&str>) -> Result<Page<ApiKey>> {
        let mut q: Vec<(&str, String)> = Vec::new();
        if let Some(l) = limit {
            q.push(("limit", l.to_string()));
        }
        if let Some(c) = cursor {
            q.push(("cursor", c.to_string()));
        }
        self.json(self.request(Method::GET, "/v1/keys").query(&q))
            .await
    }

    /// `DELETE /v1/keys/{id}`: revokes a key at once.
    pub async fn revoke_key(&self, id: i64) -> Result<()> {
        self.send(self.request(Method::DELETE, &format!("/v1/keys/{id}")))
            .await?;
        Ok(())
    }
}
