//! Stored alphabets and worlds, and the per-world planner memory.

use super::Backend;
use crate::store::codec::{from_json, id_cursor, parse_id_cursor, to_json};
use crate::store::error::{Result, StoreError};
use mdle_wire::api::{Page, StoredAlphabet, StoredWorld};
use mdle_wire::doc::{AlphabetDoc, WorldDoc};
use mdle_wire::planner::WorldMemory;
use sqlx::Row;

#[derive(sqlx::FromRow)]
struct DocRow {
    id: i64,
    name: String,
    document: String,
    created_at: String,
}

impl Backend {
    /// Stores an alphabet (already validated).
    pub async fn insert_alphabet(&self, doc: &AlphabetDoc) -> Result<StoredAlphabet> {
        let row: DocRow = sqlx::query_as(
            "INSERT INTO alphabets (name, document) VALUES ($1, $2) RETURNING id, name, document, created_at",
        )
        .bind(&doc.name)
        .bind(to_json(doc))
        .fetch_one(&self.writer)
        .await?;
        alphabet(row)
    }

    /// One stored alphabet.
    pub async fn alphabet(&self, id: i64) -> Result<StoredAlphabet> {
        let row: Option<DocRow> =
            sqlx::query_as("SELECT id, name, document, created_at FROM alphabets WHERE id = $1")
                .bind(id)
                .fetch_optional(&self.reader)
                .await?;
        alphabet(row.ok_or(StoreError::NotFound("alphabet"))?)
    }

    /// Stored alphabets in id order.
    pub async fn alphabets(
        &self,
        limit: u32,
        cursor: Option<&str>,
    ) -> Result<Page<StoredAlphabet>> {
        let rows = self.doc_page("alphabets", limit, cursor).await?;
        page(rows, limit, alphabet)
    }

    /// Stores a world (already validated).
    pub async fn insert_world(&self, doc: &WorldDoc) -> Result<StoredWorld> {
        let row: DocRow = sqlx::query_as(
            "INSERT INTO worlds (name, document) VALUES ($1, $2) RETURNING id, name, document, created_at",
        )
        .bind(&doc.name)
        .bind(to_json(doc))
        .fetch_one(&self.writer)
        .await?;
        world(row)
    }

    /// One stored world.
    pub async fn world(&self, id: i64) -> Result<StoredWorld> {
        let row: Option<DocRow> =
            sqlx::query_as("SELECT id, name, document, created_at FROM worlds WHERE id = $1")
                .bind(id)
                .fetch_optional(&self.reader)
                .await?;
        world(row.ok_or(StoreError::NotFound("world"))?)
    }

    /// Stored worlds in id order.
    pub async fn worlds(&self, limit: u32, cursor: Option<&str>) -> Result<Page<StoredWorld>> {
        let rows = self.doc_page("worlds", limit, cursor).await?;
        page(rows, limit, world)
    }

    /// What planner missions learned in a stored world (§6.5.3), if anything.
    pub async fn world_memory(&self, world_id: i64) -> Result<Option<WorldMemory>> {
        let row = sqlx::query("SELECT memory FROM world_memory WHERE world_id = $1")
            .bind(world_id)
            .fetch_optional(&self.reader)
            .await?;
        match row {
            Some(r) => Ok(Some(from_json("world memory", r.get::<&str, _>(0))?)),
            None => Ok(None),
        }
    }

    async fn doc_page(&self, table: &str, limit: u32, cursor: Option<&str>) -> Result<Vec<DocRow>> {
        let after = cursor.map(parse_id_cursor).transpose()?.unwrap_or(0);
        // `table` is one of two literals of this module, never user input.
        let sql = format!(
            "SELECT id, name, document, created_at FROM {table} WHERE id > $1 ORDER BY id LIMIT $2"
        );
        Ok(sqlx::query_as(&sql)
            .bind(after)
            .bind(i64::from(limit) + 1)
            .fetch_all(&self.reader)
            .await?)
    }
}

fn page<T>(mut rows: Vec<DocRow>, limit: u32, f: fn(DocRow) -> Result<T>) -> Result<Page<T>> {
    let next = if rows.len() > limit as usize {
        rows.truncate(limit as usize);
        rows.last().map(|r| id_cursor(r.id))
    } else {
        None
    };
    Ok(Page {
        items: rows.into_iter().map(f).collect::<Result<_>>()?,
        next,
    })
}

fn alphabet(r: DocRow) -> Result<StoredAlphabet> {
    Ok(StoredAlphabet {
        id: r.id,
        name: r.name,
        document: from_json("alphabet", &r.document)?,
        created_at: r.created_at,
        warning: None,
    })
}

fn world(r: DocRow) -> Result<StoredWorld> {
    Ok(StoredWorld {
        id: r.id,
        name: r.name,
        document: from_json("world", &r.document)?,
        created_at: r.created_at,
    })
}
