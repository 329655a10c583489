//! The types of the store's upkeep (docs/limits.md, "Storage"): deleting a
//! mission, the retention policy its sweeper applies, and what the database
//! holds. The SQL is in `sql/retention.rs`.

/// What became of a request to delete a mission.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Deletion {
    /// Deleted now: its result, parts and events are gone, its row stays.
    Deleted,
    /// Deleted before.
    Gone,
    /// Queued or running: nothing deleted (cancel it first).
    NotEnded,
}

/// Which ended missions the retention sweeper deletes (none by default).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Retention {
    /// Missions that ended more than this many seconds ago.
    pub max_age_s: Option<f64>,
    /// All but the newest this many missions (ended ones only are deleted).
    pub max_missions: Option<u64>,
}

impl Retention {
    /// Whether the policy deletes anything at all.
    pub fn is_active(&self) -> bool {
        self.max_age_s.is_some() || self.max_missions.is_some()
    }
}

/// The size of the database and what it holds (`/metrics`, `/healthz`).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct StorageStats {
    /// The database's size, bytes (the SQLite file without its WAL; PostgreSQL's `pg_database_size`).
    pub database_bytes: i64,
    /// Of which free pages, bytes (SQLite; `None` for PostgreSQL).
    pub free_bytes: Option<i64>,
    /// Missions stored (not deleted).
    pub missions: i64,
    /// Missions deleted (their rows stay, for the bank's `source_mission`).
    pub deleted: i64,
}

impl StorageStats {
    /// The database's used bytes per stored mission (bank and all), 0 with none.
    pub fn bytes_per_mission(&self) -> i64 {
        let used = self.database_bytes - self.free_bytes.unwrap_or(0);
        if self.missions > 0 {
            used / self.missions
        } else {
            0
        }
    }
}
