//! API keys (docs/http.md, "Keys and scopes"): made, read by id for every
//! authenticated request (no cache: a revocation holds on the next request, on
//! every replica), listed, revoked, and how many missions a key holds in the queue.

use super::dialect::NOW;
use super::Backend;
use crate::store::codec::{id_cursor, parse_id_cursor};
use crate::store::error::{Result, StoreError};
use crate::store::keys::{scopes_text, KeyRow, KEY_COLUMNS};
use mdle_wire::api::Page;
use mdle_wire::keys::{ApiKey, Scope};

impl Backend {
    /// Stores a new key by the SHA-256 of its secret (hex); its row.
    pub async fn insert_key(
        &self,
        name: &str,
        scopes: &[Scope],
        secret_hash: &str,
    ) -> Result<KeyRow> {
        let sql = format!(
            "INSERT INTO api_keys (name, scopes, secret_hash) VALUES ($1, $2, $3) \
             RETURNING {KEY_COLUMNS}"
        );
        Ok(sqlx::query_as(&sql)
            .bind(name)
            .bind(scopes_text(scopes))
            .bind(secret_hash)
            .fetch_one(&self.writer)
            .await?)
    }

    /// A key by id, revoked or not (`None` if there never was one). Each read
    /// is its own transaction, so a revocation committed before it is seen.
    pub async fn key_by_id(&self, id: i64) -> Result<Option<KeyRow>> {
        let sql = format!("SELECT {KEY_COLUMNS} FROM api_keys WHERE id = $1");
        Ok(sqlx::query_as(&sql)
            .bind(id)
            .fetch_optional(&self.reader)
            .await?)
    }

    /// The keys not revoked, in id order.
    pub async fn keys(&self, limit: u32, cursor: Option<&str>) -> Result<Page<ApiKey>> {
        let after = cursor.map(parse_id_cursor).transpose()?.unwrap_or(0);
        let sql = format!(
            "SELECT {KEY_COLUMNS} FROM api_keys WHERE id > $1 AND revoked_at IS NULL \
             ORDER BY id LIMIT $2"
        );
        let mut rows: Vec<KeyRow> = sqlx::query_as(&sql)
            .bind(after)
            .bind(i64::from(limit) + 1)
            .fetch_all(&self.reader)
            .await?;
        let next = if rows.len() > limit as usize {
            rows.truncate(limit as usize);
            rows.last().map(|r| id_cursor(r.id))
        } else {
            None
        };
        Ok(Page {
            items: rows.iter().map(KeyRow::key).collect::<Result<_>>()?,
            next,
        })
    }

    /// Revokes a key; `NotFound` if there is no such key not yet revoked.
    pub async fn revoke_key(&self, id: i64) -> Result<()> {
        let sql =
            format!("UPDATE api_keys SET revoked_at = {NOW} WHERE id = $1 AND revoked_at IS NULL");
        let done = sqlx::query(&sql).bind(id).execute(&self.writer).await?;
        if done.rows_affected() == 0 {
            return Err(StoreError::NotFound("key"));
        }
        Ok(())
    }

    /// Records that a key was used now.
    pub async fn touch_key(&self, id: i64) -> Result<()> {
        let sql = format!("UPDATE api_keys SET last_used_at = {NOW} WHERE id = $1");
        sqlx::query(&sql).bind(id).execute(&self.writer).await?;
        Ok(())
    }

    /// Missions of a key still in the queue: waiting or running.
    pub async fn key_queue_count(&self, id: i64) -> Result<i64> {
        let n: i64 = sqlx::query_scalar(
            "SELECT COUNT(*) FROM missions WHERE submitted_key_id = $1 \
             AND status IN ('queued', 'running')",
        )
        .bind(id)
        .fetch_one(&self.reader)
        .await?;
        Ok(n)
    }
}
