//! Missions, their events, their results and their recovery after a restart.

use super::codec::{from_json, from_name, id_cursor, parse_id_cursor, to_json};
use super::decisions::{apply_decisions_tx, AppliedDecision};
use super::error::{Result, StoreError};
use super::Store;
use crate::engine::bank::Decision;
use mdle_wire::api::{MissionRecord, MissionResult, MissionStatus, Page};
use mdle_wire::doc::{Event, Execution, MissionDoc, Outcome, Performance};
use sqlx::{QueryBuilder, Row, Sqlite};

/// Events inserted by one statement (3 parameters each, well under SQLite's limit).
const EVENTS_PER_STATEMENT: usize = 1000;

/// A mission row as stored.
#[derive(Clone, Debug, sqlx::FromRow)]
pub struct MissionRow {
    /// Id.
    pub id: i64,
    /// Name.
    pub name: String,
    /// The document (JSON).
    pub document: String,
    /// Status name.
    pub status: String,
    /// Outcome name.
    pub outcome: Option<String>,
    /// Note.
    pub message: Option<String>,
    /// The execution without its events (JSON).
    pub result: Option<String>,
    /// Stored world.
    pub world_id: Option<i64>,
    /// Stored alphabet.
    pub alphabet_id: Option<i64>,
    /// Times a worker started it.
    pub attempts: i64,
    /// Accepted at.
    pub created_at: String,
    /// Started at.
    pub started_at: Option<String>,
    /// Ended at.
    pub finished_at: Option<String>,
}

const COLUMNS: &str =
    "id, name, document, status, outcome, message, result, world_id, alphabet_id, \
                       attempts, created_at, started_at, finished_at";

impl MissionRow {
    /// The mission's status.
    pub fn status(&self) -> Result<MissionStatus> {
        from_name("mission status", &self.status, MissionStatus::parse)
    }

    /// The stored document.
    pub fn doc(&self) -> Result<MissionDoc> {
        from_json("mission document", &self.document)
    }

    fn outcome(&self) -> Result<Option<Outcome>> {
        self.outcome
            .as_deref()
            .map(|o| from_name("outcome", o, Outcome::parse))
            .transpose()
    }

    fn execution(&self) -> Result<Option<Execution>> {
        self.result
            .as_deref()
            .map(|r| from_json("mission result", r))
            .transpose()
    }

    /// The list view of the row.
    pub fn record(&self) -> Result<MissionRecord> {
        let performance: Option<Performance> = self.execution()?.map(|e| e.performance);
        Ok(MissionRecord {
            id: self.id,
            name: self.name.clone(),
            status: self.status()?,
            outcome: self.outcome()?,
            message: self.message.clone(),
            performance,
            world_id: self.world_id,
            alphabet_id: self.alphabet_id,
            created_at: self.created_at.clone(),
            started_at: self.started_at.clone(),
            finished_at: self.finished_at.clone(),
        })
    }
}

/// Everything written when a mission ends, in one transaction.
#[derive(Debug)]
pub struct Finish {
    /// The mission.
    pub id: i64,
    /// Its final status.
    pub status: MissionStatus,
    /// Its outcome.
    pub outcome: Option<Outcome>,
    /// A note on the outcome or the failure.
    pub message: Option<String>,
    /// What the engine reported (events included), when it ran.
    pub execution: Option<Execution>,
    /// Decisions of the bank rule to apply (empty with bank mode `off`).
    pub decisions: Vec<Decision>,
    /// New planner memory of the mission's stored world.
    pub world_memory: Option<(i64, mdle_wire::planner::WorldMemory)>,
    /// Bank entries a planner drew on (their `times_used` goes up).
    pub bank_used: Vec<i64>,
}

impl Store {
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
        if idempotency_key.is_none() {
            let (reply, answer) = tokio::sync::oneshot::channel();
            let req = NewMission {
                name: doc.name.clone(),
                document: to_json(doc),
                world_id: doc.world_id,
                alphabet_id: doc.alphabet_id,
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
            "INSERT INTO missions (name, document, status, world_id, alphabet_id, idempotency_key) \
             VALUES (?, ?, 'queued', ?, ?, ?) ON CONFLICT (idempotency_key) DO NOTHING RETURNING {COLUMNS}"
        );
        let row: Option<MissionRow> = sqlx::query_as(&sql)
            .bind(&doc.name)
            .bind(to_json(doc))
            .bind(doc.world_id)
            .bind(doc.alphabet_id)
            .bind(idempotency_key)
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
        let sql = format!("SELECT {COLUMNS} FROM missions WHERE idempotency_key = ?");
        Ok(sqlx::query_as(&sql)
            .bind(key)
            .fetch_optional(&self.writer)
            .await?)
    }

    /// One mission row.
    pub async fn mission(&self, id: i64) -> Result<MissionRow> {
        let sql = format!("SELECT {COLUMNS} FROM missions WHERE id = ?");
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
            "SELECT {COLUMNS} FROM missions WHERE id < ? AND (? IS NULL OR status = ?) \
             ORDER BY id DESC LIMIT ?"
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

    /// The stored events of a mission, in order.
    pub async fn mission_events(&self, id: i64) -> Result<Vec<Event>> {
        let rows =
            sqlx::query("SELECT event FROM mission_events WHERE mission_id = ? ORDER BY seq")
                .bind(id)
                .fetch_all(&self.reader)
                .await?;
        rows.iter()
            .map(|r| from_json("mission event", r.get::<&str, _>(0)))
            .collect()
    }

    /// A mission with everything it produced: the stored execution (at most
    /// `MAX_RESULT_BYTES`), its events, the first `BANK_LOG_IN_RESULT`
    /// decisions of the bank log with the entries they name, and the count of
    /// decisions by reason. At most `CONCURRENT_RESULT_READS` are assembled at
    /// once (the others wait), so reading missions back holds a bounded amount
    /// of memory.
    pub async fn mission_result(&self, id: i64) -> Result<MissionResult> {
        let _permit = self.reads.acquire().await;
        let row = self.mission(id).await?;
        let execution = row.execution()?;
        let events = self.mission_events(id).await?;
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
            events,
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
        })
    }

    /// The stored execution of a mission with its events, if it ran (bounded
    /// as [`Store::mission_result`]).
    pub async fn mission_execution(&self, id: i64) -> Result<Option<Execution>> {
        let _permit = self.reads.acquire().await;
        let row = self.mission(id).await?;
        match row.execution()? {
            Some(mut e) => {
                e.events = self.mission_events(id).await?;
                Ok(Some(e))
            }
            None => Ok(None),
        }
    }

    /// Marks a queued mission running; `None` if it is no longer queued
    /// (cancelled meanwhile).
    pub async fn start_mission(&self, id: i64) -> Result<Option<MissionRow>> {
        let sql = format!(
            "UPDATE missions SET status = 'running', attempts = attempts + 1, \
             started_at = strftime('%Y-%m-%dT%H:%M:%fZ', 'now') \
             WHERE id = ? AND status = 'queued' RETURNING {COLUMNS}"
        );
        Ok(sqlx::query_as(&sql)
            .bind(id)
            .fetch_optional(&self.writer)
            .await?)
    }

    /// Cancels a mission that is still queued; `false` if it is not queued.
    pub async fn cancel_queued(&self, id: i64) -> Result<bool> {
        let r = sqlx::query(
            "UPDATE missions SET status = 'cancelled', outcome = 'cancelled', \
             message = 'cancelled before it started', \
             finished_at = strftime('%Y-%m-%dT%H:%M:%fZ', 'now') \
             WHERE id = ? AND status = 'queued'",
        )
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
        let r = self.finish_tx(f, &events).await;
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
    async fn finish_tx(&self, f: &Finish, events: &[Event]) -> Result<Vec<AppliedDecision>> {
        let mut conn = self.writer.acquire().await?;
        let r = Self::finish_on(&mut conn, f, events).await;
        if r.is_err() {
            let _ = conn.close().await;
        }
        r
    }

    async fn finish_on(
        conn: &mut sqlx::pool::PoolConnection<Sqlite>,
        f: &Finish,
        events: &[Event],
    ) -> Result<Vec<AppliedDecision>> {
        use sqlx::Connection;
        // Every statement is a round trip to the writer's thread, and the writer
        // serves every submission too: the status and the events take two.
        let mut tx = conn.begin().await?;
        let execution = &f.execution;
        let row = sqlx::query(
            "UPDATE missions SET status = ?, outcome = ?, message = ?, result = ?, \
             finished_at = strftime('%Y-%m-%dT%H:%M:%fZ', 'now') WHERE id = ? \
             RETURNING world_id, alphabet_id",
        )
        .bind(f.status.as_str())
        .bind(f.outcome.map(Outcome::as_str))
        .bind(&f.message)
        .bind(execution.as_ref().map(to_json))
        .bind(f.id)
        .fetch_optional(&mut *tx)
        .await?
        .ok_or(StoreError::NotFound("mission"))?;
        let world_id: Option<i64> = row.get(0);
        let alphabet_id: Option<i64> = row.get(1);
        // A re-run after a restart replaces the events of the first attempt.
        let mut chunks = events.chunks(EVENTS_PER_STATEMENT).enumerate().peekable();
        if chunks.peek().is_none() {
            sqlx::query("DELETE FROM mission_events WHERE mission_id = ?")
                .bind(f.id)
                .execute(&mut *tx)
                .await?;
        }
        for (c, chunk) in chunks {
            let mut q = QueryBuilder::<Sqlite>::new("");
            if c == 0 {
                q.push("DELETE FROM mission_events WHERE mission_id = ")
                    .push_bind(f.id)
                    .push("; ");
            }
            q.push("INSERT INTO mission_events (mission_id, seq, event) ");
            let first = c * EVENTS_PER_STATEMENT;
            q.push_values(chunk.iter().enumerate(), |mut b, (i, e)| {
                b.push_bind(f.id)
                    .push_bind((first + i) as i64)
                    .push_bind(to_json(e));
            });
            q.build().execute(&mut *tx).await?;
        }
        let applied =
            apply_decisions_tx(&mut tx, f.id, alphabet_id, world_id, &f.decisions).await?;
        if let Some((world, memory)) = &f.world_memory {
            sqlx::query(
                "INSERT INTO world_memory (world_id, memory, mission_id) VALUES (?, ?, ?) \
                 ON CONFLICT (world_id) DO UPDATE SET memory = excluded.memory, \
                 mission_id = excluded.mission_id, updated_at = strftime('%Y-%m-%dT%H:%M:%fZ', 'now')",
            )
            .bind(world)
            .bind(to_json(memory))
            .bind(f.id)
            .execute(&mut *tx)
            .await?;
        }
        for id in &f.bank_used {
            sqlx::query("UPDATE bank_entries SET times_used = times_used + 1 WHERE id = ?")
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
        let mut tx = self.writer.begin().await?;
        let abandoned = sqlx::query(
            "UPDATE missions SET status = 'failed', outcome = 'error', \
             message = 'abandoned: the server stopped while it ran, ' || attempts || ' times', \
             finished_at = strftime('%Y-%m-%dT%H:%M:%fZ', 'now') \
             WHERE status = 'running' AND attempts >= ? RETURNING id, attempts",
        )
        .bind(max_attempts)
        .fetch_all(&mut *tx)
        .await?;
        let rows = sqlx::query(
            "UPDATE missions SET status = 'queued', started_at = NULL \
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
            sqlx::query_scalar("SELECT COUNT(*) FROM missions WHERE status = ?")
                .bind(status.as_str())
                .fetch_one(&self.reader)
                .await?,
        )
    }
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

/// A mission to store, waiting in the insert batcher.
#[derive(Debug)]
pub(super) struct NewMission {
    name: String,
    document: String,
    world_id: Option<i64>,
    alphabet_id: Option<i64>,
    reply: tokio::sync::oneshot::Sender<Result<MissionRow>>,
}

/// Largest number of missions stored by one statement (5 parameters each).
const INSERTS_PER_STATEMENT: usize = 64;

/// The insert batcher: takes what is waiting (up to [`INSERTS_PER_STATEMENT`]),
/// stores it with one statement, answers each; never waits to fill a batch.
/// Ends when every [`Store`] handle is dropped.
pub(super) async fn insert_batcher(
    writer: sqlx::SqlitePool,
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

async fn insert_many(writer: &sqlx::SqlitePool, batch: &[NewMission]) -> Result<Vec<MissionRow>> {
    let mut q = QueryBuilder::<Sqlite>::new(
        "INSERT INTO missions (name, document, status, world_id, alphabet_id) ",
    );
    q.push_values(batch, |mut b, m| {
        b.push_bind(&m.name)
            .push_bind(&m.document)
            .push_bind("queued")
            .push_bind(m.world_id)
            .push_bind(m.alphabet_id);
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
        })
        .collect();
    Ok(rows)
}
