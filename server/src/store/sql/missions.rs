//! Missions, their events, their results and their recovery after a restart.

use super::decisions::apply_decisions_tx;
use super::Backend;
use super::{dialect, Db};
use crate::store::codec::{from_json, id_cursor, parse_id_cursor, to_json};
use crate::store::compact::{compact, expand, Compacted};
use crate::store::error::{Result, StoreError};
use crate::store::rows::{FullRow, MissionRow, NewMission, COLUMNS};
use crate::store::{AppliedDecision, Finish};
use dialect::{NOW, NOW_MS, SKIP_LOCKED};
use mdle_wire::api::{MissionRecord, MissionResult, MissionStatus, Page};
use mdle_wire::doc::{Event, Execution, MissionDoc, Outcome};
use sqlx::{QueryBuilder, Row};

impl Backend {
    /// Stores a new queued mission. With an idempotency key already used, stores
    /// nothing and returns the first mission with `false`.
    ///
    /// Submissions without a key go through the insert batcher: the ones that
    /// arrive while the writer is busy are stored together, by one multi-row
    /// `INSERT` (one statement, so one transaction and one commit), when the
    /// writer is free again. Each is answered only once its row is committed.
    pub async fn insert_mission(
        &self,
        doc: &MissionDoc,
        idempotency_key: Option<&str>,
    ) -> Result<(MissionRow, bool)> {
        self.insert_mission_by(doc, idempotency_key, None).await
    }

    /// [`Backend::insert_mission`], recording the key that submitted it.
    pub async fn insert_mission_by(
        &self,
        doc: &MissionDoc,
        idempotency_key: Option<&str>,
        by: Option<&mdle_wire::keys::Submitter>,
    ) -> Result<(MissionRow, bool)> {
        let (by_id, by_name) = (by.map(|b| b.id), by.map(|b| b.name.clone()));
        if idempotency_key.is_none() {
            let (reply, answer) = tokio::sync::oneshot::channel();
            let req = NewMission {
                name: doc.name.clone(),
                document: to_json(doc),
                world_id: doc.world_id,
                alphabet_id: doc.alphabet_id,
                submitted_by: by.cloned(),
                reply,
            };
            if self.inserts.send(req).await.is_ok() {
                if let Ok(row) = answer.await {
                    return row.map(|r| (r, true));
                }
            }
            return Err(StoreError::Database(sqlx::Error::PoolClosed));
        }
        let sql = format!(
            "INSERT INTO missions (name, document, status, world_id, alphabet_id, idempotency_key, \
             submitted_key_id, submitted_key_name) \
             VALUES ($1, $2, 'queued', $3, $4, $5, $6, $7) ON CONFLICT (idempotency_key) DO NOTHING RETURNING {COLUMNS}"
        );
        let row: Option<MissionRow> = sqlx::query_as(&sql)
            .bind(&doc.name)
            .bind(to_json(doc))
            .bind(doc.world_id)
            .bind(doc.alphabet_id)
            .bind(idempotency_key)
            .bind(by_id)
            .bind(by_name)
            .fetch_optional(&self.writer)
            .await
            .map_err(foreign_key_conflict)?;
        match row {
            Some(r) => Ok((r, true)),
            None => {
                let key = idempotency_key.unwrap_or_default();
                let existing = self
                    .mission_by_key(key)
                    .await?
                    .ok_or_else(|| StoreError::Conflict("idempotency key race".into()))?;
                Ok((existing, false))
            }
        }
    }

    /// The mission first submitted with an idempotency key.
    pub async fn mission_by_key(&self, key: &str) -> Result<Option<MissionRow>> {
        let sql = format!("SELECT {COLUMNS} FROM missions WHERE idempotency_key = $1");
        Ok(sqlx::query_as(&sql)
            .bind(key)
            .fetch_optional(&self.writer)
            .await?)
    }

    /// One mission row.
    pub async fn mission(&self, id: i64) -> Result<MissionRow> {
        let sql = format!("SELECT {COLUMNS} FROM missions WHERE id = $1");
        let row: Option<MissionRow> = sqlx::query_as(&sql)
            .bind(id)
            .fetch_optional(&self.reader)
            .await?;
        row.ok_or(StoreError::NotFound("mission"))
    }

    /// Missions, newest first, optionally of one status.
    pub async fn missions(
        &self,
        status: Option<MissionStatus>,
        limit: u32,
        cursor: Option<&str>,
    ) -> Result<Page<MissionRecord>> {
        let before = cursor.map(parse_id_cursor).transpose()?.unwrap_or(i64::MAX);
        let sql = format!(
            "SELECT {COLUMNS} FROM missions WHERE id < $1 AND ($2 IS NULL OR status = $3) \
             AND deleted_at IS NULL ORDER BY id DESC LIMIT $4"
        );
        let mut rows: Vec<MissionRow> = sqlx::query_as(&sql)
            .bind(before)
            .bind(status.map(|s| s.as_str()))
            .bind(status.map(|s| s.as_str()))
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
            items: rows.iter().map(MissionRow::record).collect::<Result<_>>()?,
            next,
        })
    }

    /// The stored events of a mission, in order (read from its compressed
    /// parts, or for a result stored before them from `mission_events`).
    pub async fn mission_events(&self, id: i64) -> Result<Vec<Event>> {
        let parts: Option<Option<Vec<u8>>> =
            sqlx::query_scalar("SELECT parts FROM missions WHERE id = $1")
                .bind(id)
                .fetch_optional(&self.reader)
                .await?;
        match parts.flatten() {
            Some(blob) => Ok(heavy(id, &blob)?.events),
            None => self.legacy_events(id).await,
        }
    }

    /// The events of a result stored before compact results, from their table.
    async fn legacy_events(&self, id: i64) -> Result<Vec<Event>> {
        let rows =
            sqlx::query("SELECT event FROM mission_events WHERE mission_id = $1 ORDER BY seq")
                .bind(id)
                .fetch_all(&self.reader)
                .await?;
        rows.iter()
            .map(|r| from_json("mission event", r.get::<&str, _>(0)))
            .collect()
    }

    /// A mission row with its heavy parts.
    async fn mission_full(&self, id: i64) -> Result<FullRow> {
        let sql = format!("SELECT {COLUMNS}, parts FROM missions WHERE id = $1");
        let row: Option<FullRow> = sqlx::query_as(&sql)
            .bind(id)
            .fetch_optional(&self.reader)
            .await?;
        row.ok_or(StoreError::NotFound("mission"))
    }

    /// The stored execution of a row with its events, whichever form it was
    /// stored in: the light JSON and the compressed parts, or (before compact
    /// results) the whole JSON and the `mission_events` table.
    async fn stored_execution(&self, full: &FullRow) -> Result<Option<Execution>> {
        let Some(mut e) = full.row.execution()? else {
            return Ok(None);
        };
        match &full.parts {
            Some(blob) => {
                let h = heavy(full.row.id, blob)?;
                e.events = h.events;
                e.trajectory = h.trajectory;
                e.planner = h.planner;
                e.machines = h.machines;
            }
            None => e.events = self.legacy_events(full.row.id).await?,
        }
        Ok(Some(e))
    }

    /// A mission with everything it produced: the stored execution (at most
    /// `MAX_RESULT_BYTES`), its events, the first `BANK_LOG_IN_RESULT`
    /// decisions of the bank log with the entries they name, and the count of
    /// decisions by reason. At most `CONCURRENT_RESULT_READS` are assembled at
    /// once (the others wait), so reading missions back holds a bounded amount
    /// of memory.
    pub async fn mission_result(&self, id: i64) -> Result<MissionResult> {
        let _permit = self.reads.acquire().await;
        let full = self.mission_full(id).await?;
        if full.row.deleted_at.is_some() {
            return Err(StoreError::Gone("mission"));
        }
        let execution = self.stored_execution(&full).await?;
        let row = full.row;
        let page = self
            .bank_log_page(id, mdle_wire::limits::BANK_LOG_IN_RESULT, None)
            .await?;
        let bank_summary = if page.next.is_none() {
            let mut counts = std::collections::BTreeMap::new();
            for r in &page.items {
                *counts.entry(r.reason.as_str().to_string()).or_insert(0) += 1;
            }
            counts
        } else {
            self.bank_log_summary(id).await?
        };
        let mut promoted_ids: Vec<i64> = page.items.iter().filter_map(|r| r.entry_id).collect();
        promoted_ids.sort_unstable();
        promoted_ids.dedup();
        let promoted = self.bank_entries_by_ids(&promoted_ids).await?;
        let record = row.record()?;
        let e = execution.unwrap_or_default();
        Ok(MissionResult {
            id: record.id,
            name: record.name,
            status: record.status,
            outcome: record.outcome,
            message: record.message,
            performance: record.performance,
            final_state: e.final_state,
            final_time: e.final_time,
            events: e.events,
            trajectory: e.trajectory,
            planner: e.planner,
            promoted,
            bank_log: page.items,
            bank_log_next: page.next,
            bank_summary,
            world_id: record.world_id,
            alphabet_id: record.alphabet_id,
            document: row.doc()?,
            created_at: record.created_at,
            started_at: record.started_at,
            finished_at: record.finished_at,
            submitted_by: record.submitted_by,
            machines: e.machines,
        })
    }

    /// The stored execution of a mission with its events, if it ran (bounded
    /// as [`Store::mission_result`]); `None` for a deleted mission too.
    pub async fn mission_execution(&self, id: i64) -> Result<Option<Execution>> {
        let _permit = self.reads.acquire().await;
        let full = self.mission_full(id).await?;
        self.stored_execution(&full).await
    }

    /// Claims a queued mission for `owner` with a lease of `lease_ms`:
    /// marks it running (one more attempt); `None` if it is no longer queued
    /// (cancelled meanwhile, or claimed by another replica).
    pub async fn start_mission(
        &self,
        id: i64,
        owner: &str,
        lease_ms: i64,
    ) -> Result<Option<MissionRow>> {
        let sql = format!(
            "UPDATE missions SET status = 'running', attempts = attempts + 1, \
             started_at = {NOW}, lease_owner = $2, lease_until = {NOW_MS} + $3 \
             WHERE id = $1 AND status = 'queued' RETURNING {COLUMNS}"
        );
        Ok(sqlx::query_as(&sql)
            .bind(id)
            .bind(owner)
            .bind(lease_ms)
            .fetch_optional(&self.writer)
            .await?)
    }

    /// Claims the oldest mission that waits for any replica: one queued, or
    /// one whose replica's lease expired (it was killed), for `owner` with a
    /// lease of `lease_ms`. Before, missions whose lease expired are ended
    /// if a cancel was asked for them (`cancelled`) or they were started
    /// `max_attempts` times (`failed`); their ids are returned too.
    /// With PostgreSQL the row is taken `FOR UPDATE SKIP LOCKED`, so
    /// replicas claiming at once never wait for nor take the same mission.
    pub async fn claim_next(
        &self,
        owner: &str,
        lease_ms: i64,
        max_attempts: i64,
    ) -> Result<(Option<MissionRow>, Vec<i64>)> {
        let mut abandoned: Vec<i64> = sqlx::query_scalar(&format!(
            "UPDATE missions SET status = 'cancelled', outcome = 'cancelled', \
             message = 'cancelled; the replica running it stopped', \
             finished_at = {NOW} \
             WHERE status = 'running' AND lease_until < {NOW_MS} AND cancel_requested = 1 RETURNING id"
        ))
        .fetch_all(&self.writer)
        .await?;
        let failed: Vec<i64> = sqlx::query_scalar(&format!(
            "UPDATE missions SET status = 'failed', outcome = 'error', \
             message = 'abandoned: the replica running it stopped, ' || attempts || ' times', \
             finished_at = {NOW}, lease_owner = NULL \
             WHERE status = 'running' AND lease_until < {NOW_MS} AND attempts >= $1 RETURNING id"
        ))
        .bind(max_attempts)
        .fetch_all(&self.writer)
        .await?;
        abandoned.extend(failed);
        let sql = format!(
            "UPDATE missions SET status = 'running', attempts = attempts + 1, \
             started_at = {NOW}, lease_owner = $1, lease_until = {NOW_MS} + $2 \
             WHERE id = (SELECT id FROM missions WHERE status = 'queued' \
                 OR (status = 'running' AND lease_until < {NOW_MS} AND attempts < $3) \
                 ORDER BY id LIMIT 1{SKIP_LOCKED}) \
             AND (status = 'queued' OR (status = 'running' AND lease_until < {NOW_MS})) \
             RETURNING {COLUMNS}"
        );
        let row = sqlx::query_as(&sql)
            .bind(owner)
            .bind(lease_ms)
            .bind(max_attempts)
            .fetch_optional(&self.writer)
            .await?;
        Ok((row, abandoned))
    }

    /// Renews the leases of every mission `owner` runs, by `lease_ms` from
    /// now; returns those it still holds with whether a cancel was asked for
    /// each (from any replica).
    pub async fn renew_leases(&self, owner: &str, lease_ms: i64) -> Result<Vec<(i64, bool)>> {
        let rows = sqlx::query(&format!(
            "UPDATE missions SET lease_until = {NOW_MS} + $2 \
             WHERE lease_owner = $1 AND status = 'running' RETURNING id, cancel_requested"
        ))
        .bind(owner)
        .bind(lease_ms)
        .fetch_all(&self.writer)
        .await?;
        Ok(rows
            .iter()
            .map(|r| (r.get::<i64, _>(0), r.get::<i64, _>(1) != 0))
            .collect())
    }

    /// Records a cancel for a running mission, for the replica running it
    /// (which reads it when it renews its lease); `false` if it is not running.
    pub async fn request_cancel(&self, id: i64) -> Result<bool> {
        let r = sqlx::query(
            "UPDATE missions SET cancel_requested = 1 WHERE id = $1 AND status = 'running'",
        )
        .bind(id)
        .execute(&self.writer)
        .await?;
        Ok(r.rows_affected() == 1)
    }

    /// Cancels a mission that is still queued; `false` if it is not queued.
    pub async fn cancel_queued(&self, id: i64) -> Result<bool> {
        let r = sqlx::query(&format!(
            "UPDATE missions SET status = 'cancelled', outcome = 'cancelled', \
             message = 'cancelled before it started', \
             finished_at = {NOW} \
             WHERE id = $1 AND status = 'queued'"
        ))
        .bind(id)
        .execute(&self.writer)
        .await?;
        Ok(r.rows_affected() == 1)
    }

    /// Writes the end of a mission in one transaction: status, result, events,
    /// the bank decisions (deduplicated), the world memory and `times_used`.
    ///
    /// Nothing is written when it fails (the transaction rolls back), so the
    /// caller may retry with the same `f` (its events are put back).
    pub async fn finish_mission(&self, f: &mut Finish) -> Result<Vec<AppliedDecision>> {
        let events = f
            .execution
            .as_mut()
            .map(|e| std::mem::take(&mut e.events))
            .unwrap_or_default();
        let compacted = f
            .execution
            .as_ref()
            .map(|e| compact(e, &events))
            .transpose()?;
        let r = self.finish_tx(f, compacted.as_ref()).await;
        if let Some(e) = f.execution.as_mut() {
            e.events = events;
        }
        r
    }

    /// One try of [`Store::finish_mission`]. When any statement or the commit
    /// fails, the writer connection is closed (the pool opens a fresh one):
    /// after `SQLITE_FULL` SQLite may have rolled the transaction back on its
    /// own, and a connection whose driver still counts it open would nest
    /// the next transaction in a savepoint that is never committed.
    async fn finish_tx(
        &self,
        f: &Finish,
        compacted: Option<&Compacted>,
    ) -> Result<Vec<AppliedDecision>> {
        let mut conn = self.writer.acquire().await?;
        let r = Self::finish_on(&mut conn, f, compacted).await;
        if matches!(
            r,
            Err(StoreError::Database(_) | StoreError::Full | StoreError::Unavailable(_))
        ) {
            let _ = conn.close().await;
        }
        r
    }

    async fn finish_on(
        conn: &mut sqlx::pool::PoolConnection<Db>,
        f: &Finish,
        compacted: Option<&Compacted>,
    ) -> Result<Vec<AppliedDecision>> {
        use sqlx::Connection;
        // Every statement is a round trip to the writer's thread, and the writer
        // serves every submission too: the result and its compressed parts
        // (events included) take one.
        let mut tx = conn.begin_with(dialect::BEGIN).await?;
        let row = sqlx::query(&format!(
            "UPDATE missions SET status = $1, outcome = $2, message = $3, result = $4, \
             parts = $5, finished_at = {NOW}, lease_until = NULL \
             WHERE id = $6 AND (lease_owner IS NULL OR lease_owner = $7) \
             RETURNING world_id, alphabet_id"
        ))
        .bind(f.status.as_str())
        .bind(f.outcome.map(Outcome::as_str))
        .bind(&f.message)
        .bind(compacted.map(|c| c.light.as_str()))
        .bind(compacted.map(|c| c.parts.as_slice()))
        .bind(f.id)
        .bind(&f.owner)
        .fetch_optional(&mut *tx)
        .await?
        .ok_or(StoreError::NotFound("mission"))?;
        let world_id: Option<i64> = row.get(0);
        let alphabet_id: Option<i64> = row.get(1);
        let applied =
            apply_decisions_tx(&mut tx, f.id, alphabet_id, world_id, &f.decisions).await?;
        super::skills::record_skills_tx(
            &mut tx,
            f.id,
            f.execution.as_ref(),
            &f.decisions,
            &applied,
        )
        .await?;
        if let Some((world, memory)) = &f.world_memory {
            sqlx::query(&format!(
                "INSERT INTO world_memory (world_id, memory, mission_id) VALUES ($1, $2, $3) \
                 ON CONFLICT (world_id) DO UPDATE SET memory = excluded.memory, \
                 mission_id = excluded.mission_id, updated_at = {NOW}"
            ))
            .bind(world)
            .bind(to_json(memory))
            .bind(f.id)
            .execute(&mut *tx)
            .await?;
        }
        for id in &f.bank_used {
            sqlx::query("UPDATE bank_entries SET times_used = times_used + 1 WHERE id = $1")
                .bind(id)
                .execute(&mut *tx)
                .await?;
        }
        tx.commit().await?;
        Ok(applied)
    }

    /// After a restart: missions left `queued` or `running` are queued again,
    /// except those already started `max_attempts` times, which are marked
    /// failed (each logged as a warning). Returns the ids to run, oldest first.
    pub async fn recover(&self, max_attempts: i64) -> Result<Vec<i64>> {
        let mut tx = self.writer.begin_with(dialect::BEGIN).await?;
        let abandoned = sqlx::query(&format!(
            "UPDATE missions SET status = 'failed', outcome = 'error', \
             message = 'abandoned: the server stopped while it ran, ' || attempts || ' times', \
             finished_at = {NOW} \
             WHERE status = 'running' AND attempts >= $1 RETURNING id, attempts"
        ))
        .bind(max_attempts)
        .fetch_all(&mut *tx)
        .await?;
        let rows = sqlx::query(
            "UPDATE missions SET status = 'queued', started_at = NULL, lease_owner = NULL \
             WHERE status IN ('queued', 'running') RETURNING id",
        )
        .fetch_all(&mut *tx)
        .await?;
        tx.commit().await?;
        for r in &abandoned {
            let (id, attempts): (i64, i64) = (r.get(0), r.get(1));
            tracing::warn!(
                mission = id,
                attempts,
                "mission marked failed: the server stopped while it ran, {attempts} times"
            );
        }
        let mut ids: Vec<i64> = rows.iter().map(|r| r.get(0)).collect();
        ids.sort_unstable();
        Ok(ids)
    }

    /// Number of missions of a status.
    pub async fn count_missions(&self, status: MissionStatus) -> Result<i64> {
        Ok(
            sqlx::query_scalar("SELECT COUNT(*) FROM missions WHERE status = $1")
                .bind(status.as_str())
                .fetch_one(&self.reader)
                .await?,
        )
    }
}

/// The heavy parts of mission `id` from its blob; a corrupt blob is logged
/// with the mission's id (and answered 500 by the service).
fn heavy(id: i64, blob: &[u8]) -> Result<crate::store::compact::Heavy> {
    expand(id, blob).inspect_err(|e| {
        tracing::error!(mission = id, error = %e, "a stored result does not read back");
    })
}

/// A mission naming a world or alphabet that vanished between validation and insert.
fn foreign_key_conflict(e: sqlx::Error) -> StoreError {
    match &e {
        sqlx::Error::Database(d) if d.message().contains("FOREIGN KEY") => {
            StoreError::Conflict("a referenced world or alphabet does not exist".into())
        }
        _ => StoreError::from(e),
    }
}

/// Largest number of missions stored by one statement (5 parameters each).
const INSERTS_PER_STATEMENT: usize = 64;

/// The insert batcher: takes what is waiting (up to [`INSERTS_PER_STATEMENT`]),
/// stores it with one statement, answers each; never waits to fill a batch.
/// Ends when every [`Store`] handle is dropped.
pub(super) async fn insert_batcher(
    writer: sqlx::Pool<Db>,
    mut rx: tokio::sync::mpsc::Receiver<NewMission>,
) {
    let mut batch = Vec::with_capacity(INSERTS_PER_STATEMENT);
    while rx.recv_many(&mut batch, INSERTS_PER_STATEMENT).await > 0 {
        match insert_many(&writer, &batch).await {
            Ok(rows) => {
                for (req, row) in batch.drain(..).zip(rows) {
                    let _ = req.reply.send(Ok(row));
                }
            }
            Err(e) if batch.len() == 1 => {
                if let Some(req) = batch.pop() {
                    let _ = req.reply.send(Err(e));
                }
            }
            Err(_) => {
                // One bad row fails the statement: store them one by one, so
                // that each gets its own answer.
                for req in batch.drain(..) {
                    let one = insert_many(&writer, std::slice::from_ref(&req))
                        .await
                        .and_then(|mut rows| {
                            rows.pop()
                                .ok_or_else(|| StoreError::Conflict("mission not stored".into()))
                        });
                    let _ = req.reply.send(one);
                }
            }
        }
    }
}

async fn insert_many(writer: &sqlx::Pool<Db>, batch: &[NewMission]) -> Result<Vec<MissionRow>> {
    let mut q = QueryBuilder::<Db>::new(
        "INSERT INTO missions (name, document, status, world_id, alphabet_id, \
         submitted_key_id, submitted_key_name) ",
    );
    q.push_values(batch, |mut b, m| {
        b.push_bind(&m.name)
            .push_bind(&m.document)
            .push_bind("queued")
            .push_bind(m.world_id)
            .push_bind(m.alphabet_id)
            .push_bind(m.submitted_by.as_ref().map(|s| s.id))
            .push_bind(m.submitted_by.as_ref().map(|s| s.name.clone()));
    });
    // The new rows are the batch's documents as given: ask only for what the
    // database chose (not the documents back).
    q.push(" RETURNING id, created_at");
    let mut stored: Vec<(i64, String)> = q
        .build()
        .fetch_all(writer)
        .await
        .map_err(foreign_key_conflict)?
        .iter()
        .map(|r| (r.get(0), r.get(1)))
        .collect();
    if stored.len() != batch.len() {
        return Err(StoreError::Conflict(format!(
            "stored {} of {} missions",
            stored.len(),
            batch.len()
        )));
    }
    // RETURNING gives no order; the ids follow the VALUES rows.
    stored.sort_unstable_by_key(|(id, _)| *id);
    let rows = stored
        .into_iter()
        .zip(batch)
        .map(|((id, created_at), m)| MissionRow {
            id,
            name: m.name.clone(),
            document: m.document.clone(),
            status: "queued".into(),
            outcome: None,
            message: None,
            result: None,
            world_id: m.world_id,
            alphabet_id: m.alphabet_id,
            attempts: 0,
            created_at,
            started_at: None,
            finished_at: None,
            submitted_key_id: m.submitted_by.as_ref().map(|s| s.id),
            submitted_key_name: m.submitted_by.as_ref().map(|s| s.name.clone()),
            deleted_at: None,
        })
        .collect();
    Ok(rows)
}
