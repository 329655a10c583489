//! The error of the store.

/// What can go wrong in the store.
#[derive(Debug, thiserror::Error)]
pub enum StoreError {
    /// No row with that id.
    #[error("{0} not found")]
    NotFound(&'static str),
    /// The row was deleted (its result is gone): answered 410.
    #[error("{0} deleted")]
    Gone(&'static str),
    /// A uniqueness or state conflict.
    #[error("conflict: {0}")]
    Conflict(String),
    /// A cursor that this store did not hand out.
    #[error("invalid cursor")]
    InvalidCursor,
    /// A stored JSON value that no longer decodes (a bug or a manual edit).
    #[error("corrupt stored value: {0}")]
    Corrupt(String),
    /// The disk (or the database's size limit) is full: nothing was written.
    #[error("database or disk is full")]
    Full,
    /// The database cannot be reached (connection refused or lost, no
    /// connection free in time): worth retrying, answered 503.
    #[error("the database does not answer: {0}")]
    Unavailable(sqlx::Error),
    /// The database failed (I/O, lock timeout, closed pool...).
    #[error("database error: {0}")]
    Database(sqlx::Error),
    /// Applying the migrations failed.
    #[error("migration error: {0}")]
    Migrate(#[from] sqlx::migrate::MigrateError),
}

impl From<sqlx::Error> for StoreError {
    /// `SQLITE_FULL` (13) becomes [`StoreError::Full`], so that callers can
    /// answer 507 and retry instead of treating it as a bug; a database that
    /// cannot be reached (a PostgreSQL server down) becomes
    /// [`StoreError::Unavailable`], answered 503.
    fn from(e: sqlx::Error) -> Self {
        if is_full(&e) {
            StoreError::Full
        } else if matches!(e, sqlx::Error::Io(_) | sqlx::Error::PoolTimedOut) {
            StoreError::Unavailable(e)
        } else {
            StoreError::Database(e)
        }
    }
}

/// Whether SQLite reported `SQLITE_FULL` (its primary result code 13).
fn is_full(e: &sqlx::Error) -> bool {
    match e {
        sqlx::Error::Database(d) => {
            d.code()
                .and_then(|c| c.parse::<i64>().ok())
                .is_some_and(|c| c & 0xff == 13)
                || d.message().contains("database or disk is full")
        }
        _ => false,
    }
}

/// Result of the store.
pub type Result<T, E = StoreError> = std::result::Result<T, E>;
