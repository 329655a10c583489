//! The error of the store.

/// What can go wrong in the store.
#[derive(Debug, thiserror::Error)]
pub enum StoreError {
    /// No row with that id.
    #[error("{0} not found")]
    NotFound(&'static str),
    /// A uniqueness or state conflict.
    #[error("conflict: {0}")]
    Conflict(String),
    /// A cursor that this store did not hand out.
    #[error("invalid cursor")]
    InvalidCursor,
    /// A stored JSON value that no longer decodes (a bug or a manual edit).
    #[error("corrupt stored value: {0}")]
    Corrupt(String),
    /// The database failed (I/O, lock timeout, closed pool...).
    #[error("database error: {0}")]
    Database(#[from] sqlx::Error),
    /// Applying the migrations failed.
    #[error("migration error: {0}")]
    Migrate(#[from] sqlx::migrate::MigrateError),
}

/// Result of the store.
pub type Result<T, E = StoreError> = std::result::Result<T, E>;
