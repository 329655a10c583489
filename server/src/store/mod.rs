//! The store: alphabets, worlds, missions and their events, the behavior
//! bank, the bank log and what planners learned per world. All SQL of the
//! service lives here; callers get wire types and a [`StoreError`], never
//! `sqlx::Error`.
//!
//! # Two databases, one SQL
//! `sqlite://…` (the embedded default) and `postgres://…` (several replicas
//! on one database, docs/limits.md "Many replicas"). The SQL is written once,
//! in `sql/`, with `$1` parameters (both drivers read them) and the few
//! differences as constants of each database's `dialect`; that module is
//! compiled once per database (`sqlite::sql`, `postgres::sql`), so each
//! statement is typed by its own driver with no generic bounds. [`Store`]
//! forwards each call to the database it opened. Each database has its own
//! embedded migrations (`migrations/sqlite`, `migrations/postgres`).
//!
//! # SQLite: connections and durability
//! - One **writer** connection (a pool of size 1): every write, and every
//!   read-then-write transaction, goes through it, so in-process writers queue
//!   instead of failing with "database is locked".
//! - New missions without an idempotency key are stored by an **insert
//!   batcher** on that writer: what waits is stored by one multi-row INSERT
//!   (group commit), each submission answered after its commit.
//! - A small **read pool** of read-only connections; in WAL mode readers never
//!   block the writer nor each other.
//! - `journal_mode=WAL`, `synchronous=NORMAL`: a committed transaction survives a
//!   crash of the process; a power loss or OS crash may lose the last
//!   transactions committed before it, but never corrupts the database. This is
//!   the usual choice for WAL and costs no fsync per commit.
//! - No ping before each acquire (`test_before_acquire(false)`): with sqlx's
//!   SQLite driver every statement is a round trip to the connection's own
//!   thread, and a ping doubles it for one-statement requests; a broken
//!   connection shows up as an error of the statement instead. Readers stay
//!   open (no idle timeout) so that their prepared-statement caches stay warm.
//! - `busy_timeout` of 5 s for another process holding the lock; foreign keys on.
//! - `sqlite::memory:` (tests) uses one connection with no idle timeout and no
//!   lifetime, for both roles, since an in-memory database lives as long as its
//!   connection.
//!
//! # PostgreSQL
//! One pool serves both roles (PostgreSQL's MVCC needs no single writer).
//! Missions are claimed with a lease (`FOR UPDATE SKIP LOCKED`), bank
//! promotions of one structure are serialized by a transaction-scoped
//! advisory lock and exact duplicates meet `ON CONFLICT`, and live messages
//! cross replicas by `LISTEN`/`NOTIFY` ([`Store::listen`]).

mod codec;
mod compact;
mod error;
mod keys;
mod postgres;
mod rows;
mod situations;
mod sqlite;
mod upkeep;

pub use error::{Result, StoreError};
pub use keys::{scopes_text, KeyRow};
pub use rows::{push_error, AppliedDecision, Finish, ImportCache, MissionRow, Stats};
pub use upkeep::{Deletion, Retention, StorageStats};

use crate::engine::bank::Decision;
use crate::engine::document::PoolEntry;
use crate::engine::document::SkillEntry;
use mdle_wire::api::{
    BankEntry, BankLogRow, BankQuery, MissionRecord, MissionResult, MissionStatus, Page,
    StoredAlphabet, StoredWorld,
};
use mdle_wire::doc::{AlphabetDoc, Event, Execution, MissionDoc, WorldDoc};
use mdle_wire::planner::WorldMemory;
use mdle_wire::skill::Situation;
use mdle_wire::transfer::{ExportEntry, ExportQuery, ImportError, ImportReport};
use std::collections::BTreeMap;

/// Handle on the database; cheap to clone.
#[derive(Clone, Debug)]
pub struct Store {
    db: Db,
}

/// The database a [`Store`] opened.
#[derive(Clone, Debug)]
enum Db {
    Sqlite(sqlite::sql::Backend),
    Postgres(postgres::sql::Backend),
}

/// Which database a store uses, for `/healthz` and the logs.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Kind {
    /// The embedded SQLite file (or memory).
    Sqlite,
    /// A PostgreSQL server shared by replicas.
    Postgres,
}

impl Kind {
    /// The name served by `/healthz`.
    pub fn as_str(self) -> &'static str {
        match self {
            Kind::Sqlite => "sqlite",
            Kind::Postgres => "postgres",
        }
    }
}

/// Whether `url` names a PostgreSQL database.
pub fn is_postgres_url(url: &str) -> bool {
    url.starts_with("postgres://") || url.starts_with("postgresql://")
}

impl Store {
    /// Opens the database at `url` (`postgres://…` or `postgresql://…` for
    /// PostgreSQL, else SQLite, created if missing) and applies its migrations.
    pub async fn connect(url: &str) -> Result<Store> {
        let db = if is_postgres_url(url) {
            Db::Postgres(postgres::connect(url).await?)
        } else {
            Db::Sqlite(sqlite::connect(url).await?)
        };
        Ok(Store { db })
    }

    /// Which database this store uses.
    pub fn kind(&self) -> Kind {
        match &self.db {
            Db::Sqlite(_) => Kind::Sqlite,
            Db::Postgres(_) => Kind::Postgres,
        }
    }

    /// The SQLite backend, for the store's own tests.
    #[cfg(test)]
    fn sqlite(&self) -> Option<&sqlite::sql::Backend> {
        match &self.db {
            Db::Sqlite(b) => Some(b),
            Db::Postgres(_) => None,
        }
    }

    /// Whether other processes may share this database (PostgreSQL): work
    /// is then claimed by leases and live messages go through the database.
    pub fn is_shared(&self) -> bool {
        self.kind() == Kind::Postgres
    }
}

/// The channel of live messages between replicas (`LISTEN`/`NOTIFY`).
const LIVE_CHANNEL: &str = "mdle_live";

/// Largest payload of one live message (PostgreSQL's bound is 8000 bytes).
pub const MAX_NOTIFY_BYTES: usize = 7900;

/// The live messages other replicas publish (`LISTEN` on a connection of
/// its own, reconnected by sqlx when it drops; what is sent meanwhile is lost,
/// which the runner's lease renewal covers for cancels).
pub struct Listener(sqlx::postgres::PgListener);

impl Listener {
    /// The next message's payload.
    pub async fn recv(&mut self) -> Result<String> {
        Ok(self.0.recv().await?.payload().to_string())
    }
}

impl Store {
    /// Subscribes to the live messages of every replica; `None` for SQLite
    /// (one process: nothing crosses).
    pub async fn listen(&self) -> Result<Option<Listener>> {
        match &self.db {
            Db::Sqlite(_) => Ok(None),
            Db::Postgres(b) => {
                let mut l = sqlx::postgres::PgListener::connect_with(&b.writer).await?;
                l.listen(LIVE_CHANNEL).await?;
                Ok(Some(Listener(l)))
            }
        }
    }

    /// Publishes a live message to every replica (nothing for SQLite).
    pub async fn notify(&self, payload: &str) -> Result<()> {
        match &self.db {
            Db::Sqlite(_) => Ok(()),
            Db::Postgres(b) => {
                sqlx::query("SELECT pg_notify($1, $2)")
                    .bind(LIVE_CHANNEL)
                    .bind(payload)
                    .execute(&b.writer)
                    .await?;
                Ok(())
            }
        }
    }
}

/// Forwards each listed method to the database's own implementation.
macro_rules! forward {
    ($( $(#[$m:meta])* fn $name:ident(&self $(, $arg:ident: $ty:ty)* $(,)?) -> $ret:ty; )*) => {
        impl Store {
            $(
                $(#[$m])*
                pub async fn $name(&self $(, $arg: $ty)*) -> $ret {
                    match &self.db {
                        Db::Sqlite(b) => b.$name($($arg),*).await,
                        Db::Postgres(b) => b.$name($($arg),*).await,
                    }
                }
            )*
        }
    };
}

forward! {
    /// Closes every connection.
    fn close(&self) -> ();
    /// Checks that the database answers.
    fn ping(&self) -> Result<()>;
    /// One bank entry.
    fn bank_entry(&self, id: i64) -> Result<BankEntry>;
    /// One bank entry as JSON text, ready to serve (same document as
    /// [`Store::bank_entry`], without decoding the stored JSON).
    fn bank_entry_json(&self, id: i64) -> Result<Vec<u8>>;
    /// Bank entries by id, in id order (unknown ids are left out).
    fn bank_entries_by_ids(&self, ids: &[i64]) -> Result<Vec<BankEntry>>;
    /// Browses the bank with filters, a sort and a cursor.
    fn bank(&self, query: &BankQuery, limit: u32) -> Result<Page<BankEntry>>;
    /// [`Store::bank`] as JSON text of the page, ready to serve.
    fn bank_json(&self, query: &BankQuery, limit: u32) -> Result<Vec<u8>>;
    /// `GET /v1/bank?near=`: the entries passing the query's filters whose
    /// effect is nearest `near` ([`mdle_wire::api::effect_distance`]), nearest first (ties by
    /// id), at most `limit`, and with a `tolerance` only those within it;
    /// one page (`next` is null). Served from the R*Tree of effects: a box of
    /// half-width r around `near` is read, r doubling from the first box (0.25)
    /// until it holds `limit` entries within r or covers every effect.
    fn bank_near_json(&self, query: &BankQuery, near: [f64; 3], tolerance: Option<f64>, limit: u32) -> Result<Vec<u8>>;
    /// [`Store::bank_near_json`] as typed entries (for the pages).
    fn bank_near(&self, query: &BankQuery, near: [f64; 3], tolerance: Option<f64>, limit: u32) -> Result<Page<BankEntry>>;
    /// Up to `limit` entries of a model, lowest Θ first, for a planner.
    fn bank_pool(&self, model: &str, limit: u32) -> Result<Vec<PoolEntry>>;
    /// Up to `limit` skills of a model and sensor layout, not retired, best
    /// ranked first (docs/bank.md, "A bounded library"), for a planner.
    fn skill_pool(&self, model: &str, layout: &str, limit: u32) -> Result<Vec<SkillEntry>>;
    /// `GET /v1/bank?situation=`: retrievable skills nearest a situation,
    /// nearest first, one page, as JSON text (docs/bank.md, "Retrieval").
    fn bank_situation_json(&self, query: &BankQuery, situation: &Situation, tolerance: Option<f64>, limit: u32) -> Result<Vec<u8>>;
    /// [`Store::bank_situation_json`] as typed entries.
    fn bank_situation(&self, query: &BankQuery, situation: &Situation, tolerance: Option<f64>, limit: u32) -> Result<Page<BankEntry>>;
    /// The bank log of a mission, in order.
    fn bank_log(&self, mission_id: i64) -> Result<Vec<BankLogRow>>;
    /// Number of bank entries.
    fn count_bank(&self) -> Result<i64>;
    /// Applies decisions of the bank rule for a stored mission in their own
    /// transaction (the service does it inside [`Store::finish_mission`]).
    fn apply_decisions(&self, mission_id: i64, decisions: &[Decision]) -> Result<Vec<AppliedDecision>>;
    /// Stores a new queued mission. With an idempotency key already used, stores
    /// nothing and returns the first mission with `false`.
    fn insert_mission(&self, doc: &MissionDoc, idempotency_key: Option<&str>) -> Result<(MissionRow, bool)>;
    /// The mission first submitted with an idempotency key.
    fn mission_by_key(&self, key: &str) -> Result<Option<MissionRow>>;
    /// One mission row.
    fn mission(&self, id: i64) -> Result<MissionRow>;
    /// Missions, newest first, optionally of one status.
    fn missions(&self, status: Option<MissionStatus>, limit: u32, cursor: Option<&str>) -> Result<Page<MissionRecord>>;
    /// The stored events of a mission, in order.
    fn mission_events(&self, id: i64) -> Result<Vec<Event>>;
    /// A mission with everything it produced: the stored execution (at most
    /// `MAX_RESULT_BYTES`), its events, the first `BANK_LOG_IN_RESULT`
    /// decisions of the bank log with the entries they name, and the count of
    /// decisions by reason. At most `CONCURRENT_RESULT_READS` are assembled at
    /// once (the others wait), so reading missions back holds a bounded amount
    /// of memory.
    fn mission_result(&self, id: i64) -> Result<MissionResult>;
    /// The stored execution of a mission with its events, if it ran (bounded
    /// as [`Store::mission_result`]).
    fn mission_execution(&self, id: i64) -> Result<Option<Execution>>;
    /// Claims a queued mission for `owner` with a lease of `lease_ms`;
    /// `None` if it is no longer queued.
    fn start_mission(&self, id: i64, owner: &str, lease_ms: i64) -> Result<Option<MissionRow>>;
    /// Claims the oldest mission that waits for any replica (see the module docs).
    fn claim_next(&self, owner: &str, lease_ms: i64, max_attempts: i64) -> Result<(Option<MissionRow>, Vec<i64>)>;
    /// Renews the leases of every mission `owner` runs; returns them with their cancel flags.
    fn renew_leases(&self, owner: &str, lease_ms: i64) -> Result<Vec<(i64, bool)>>;
    /// Records a cancel for a running mission, for the replica running it.
    fn request_cancel(&self, id: i64) -> Result<bool>;
    /// Cancels a mission that is still queued; `false` if it is not queued.
    fn cancel_queued(&self, id: i64) -> Result<bool>;
    /// Writes the end of a mission in one transaction: status, result, events,
    /// the bank decisions (deduplicated), the world memory and `times_used`.
    fn finish_mission(&self, f: &mut Finish) -> Result<Vec<AppliedDecision>>;
    /// After a restart: missions left `queued` or `running` are queued again,
    /// except those already started `max_attempts` times, which are marked
    /// failed (each logged as a warning). Returns the ids to run, oldest first.
    fn recover(&self, max_attempts: i64) -> Result<Vec<i64>>;
    /// Number of missions of a status.
    fn count_missions(&self, status: MissionStatus) -> Result<i64>;
    /// Missions by status and outcome, bank entries by kind, decisions by reason.
    fn stats(&self) -> Result<Stats>;
    /// One page of the bank log of a mission, in decision order.
    fn bank_log_page(&self, mission_id: i64, limit: u32, cursor: Option<&str>) -> Result<Page<BankLogRow>>;
    /// How many decisions of each reason the bank rule took on a mission.
    fn bank_log_summary(&self, mission_id: i64) -> Result<BTreeMap<String, i64>>;
    /// Ids of the missions stored as `running` under `owner`'s lease.
    fn running_missions(&self, owner: &str) -> Result<Vec<i64>>;
    /// Ends a mission still `running` that no worker runs any more: `failed`
    /// with `message`, or `cancelled` when a cancel was asked. `false` if it
    /// was not running.
    fn end_orphan(&self, id: i64, cancelled: bool, message: &str) -> Result<bool>;
    /// Stores an alphabet (already validated).
    fn insert_alphabet(&self, doc: &AlphabetDoc) -> Result<StoredAlphabet>;
    /// One stored alphabet.
    fn alphabet(&self, id: i64) -> Result<StoredAlphabet>;
    /// Stored alphabets in id order.
    fn alphabets(&self, limit: u32, cursor: Option<&str>) -> Result<Page<StoredAlphabet>>;
    /// Stores a world (already validated).
    fn insert_world(&self, doc: &WorldDoc) -> Result<StoredWorld>;
    /// One stored world.
    fn world(&self, id: i64) -> Result<StoredWorld>;
    /// Stored worlds in id order.
    fn worlds(&self, limit: u32, cursor: Option<&str>) -> Result<Page<StoredWorld>>;
    /// What planner missions learned in a stored world (§6.5.3), if anything.
    fn world_memory(&self, world_id: i64) -> Result<Option<WorldMemory>>;
    /// This store's identity, the `origin` of its exports.
    fn identity(&self) -> Result<String>;
    /// Up to `limit` entries with id > `after` matching the filters, in id
    /// order, each with its source mission's document.
    fn export_page(&self, q: &ExportQuery, after: i64, limit: u32) -> Result<Vec<(BankEntry, MissionDoc)>>;
    /// Applies validated import lines from `origin`, each in its own savepoint
    /// of one transaction: a line that fails changes nothing and is reported,
    /// the others are kept. Lines refused before (by validation) are reported
    /// as they are.
    fn import_batch(&self, origin: &str, lines: Vec<(usize, std::result::Result<ExportEntry, ImportError>)>, cache: &mut ImportCache, report: &mut ImportReport) -> Result<()>;
}

// API keys (docs/http.md, "Keys and scopes"), `sql/keys.rs`.
forward! {
    /// Stores a mission as [`Store::insert_mission`], recording the key that submitted it.
    fn insert_mission_by(&self, doc: &MissionDoc, idempotency_key: Option<&str>, by: Option<&mdle_wire::keys::Submitter>) -> Result<(MissionRow, bool)>;
    /// Stores a new key by the SHA-256 of its secret (hex).
    fn insert_key(&self, name: &str, scopes: &[mdle_wire::keys::Scope], secret_hash: &str) -> Result<KeyRow>;
    /// A key by id, revoked or not (no cache: read on every request).
    fn key_by_id(&self, id: i64) -> Result<Option<KeyRow>>;
    /// The keys not revoked, in id order.
    fn keys(&self, limit: u32, cursor: Option<&str>) -> Result<Page<mdle_wire::keys::ApiKey>>;
    /// Revokes a key (`NotFound` if none is active with this id).
    fn revoke_key(&self, id: i64) -> Result<()>;
    /// Records that a key was used now.
    fn touch_key(&self, id: i64) -> Result<()>;
    /// Missions of a key waiting or running.
    fn key_queue_count(&self, id: i64) -> Result<i64>;
}

// Storage upkeep (docs/limits.md, "Storage"): deleting missions, retention, space.
forward! {
    /// Deletes an ended mission: its result, compressed parts and events go,
    /// its row stays (the bank's `source_mission` names it); `NotFound` when
    /// there is none.
    fn delete_mission(&self, id: i64) -> Result<Deletion>;
    /// Takes (or renews) the store lease `name` for `owner`; `false` while
    /// another process holds it.
    fn take_lease(&self, name: &str, owner: &str, lease_ms: i64) -> Result<bool>;
    /// One sweep of the retention policy; how many missions it deleted.
    fn sweep(&self, policy: &Retention) -> Result<u64>;
    /// Gives deleted rows' pages back to the file system (SQLite) when
    /// missions were deleted since the last time; whether it ran.
    fn vacuum(&self) -> Result<bool>;
    /// The size of the database and the missions it holds.
    fn storage_stats(&self) -> Result<StorageStats>;
}
