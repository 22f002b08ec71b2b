//! Run storage for Landing Lab: SQLite in WAL mode through sqlx, with the
//! migrations of `migrations/` applied at open. **Only this crate knows SQL**;
//! callers see typed functions and rows.
//!
//! Durability: `synchronous = FULL` and one transaction per acknowledged write,
//! so a `kill -9` at any point loses nothing that a caller was told is stored.
#![forbid(unsafe_code)]

mod checkpoints;
mod evaluations;
mod migrations;
mod recordings;
mod runs;
mod studies;
mod text_column;

use std::path::Path;
use std::str::FromStr;
use std::time::Duration;

use sqlx::sqlite::{
    SqliteConnectOptions, SqliteJournalMode, SqlitePool, SqlitePoolOptions, SqliteSynchronous,
};

pub use checkpoints::{CheckpointKind, CheckpointMeta, CheckpointSource, ValidationFigures};
pub use evaluations::EvaluationRow;
pub use recordings::{
    NewRecording, RecordingId, RecordingIdError, RecordingKind, RecordingRow, RecordingSummary,
    StoredAdvice,
};
pub use runs::{EpisodeRow, NewRun, RunErrorKind, RunFilter, RunRow, RunStatus, RunUpdate};
pub use studies::{NewStudyCell, StudyCellRow, StudyRow, StudyStatus};

#[derive(Debug, thiserror::Error)]
pub enum DbError {
    #[error("database error: {0}")]
    Sqlx(#[from] sqlx::Error),
    #[error("migration error: {0}")]
    Migrate(#[from] sqlx::migrate::MigrateError),
    #[error("cannot create the database directory {path}: {source}")]
    Dir { path: String, source: std::io::Error },
    #[error("stored value is corrupt: {0}")]
    Corrupt(String),
}

impl DbError {
    /// Whether the database could not be read or written for a reason of the
    /// storage under it (disk full, an I/O error, a file that cannot be opened),
    /// not of the data: the same write can succeed once the storage is back.
    pub fn is_storage_fault(&self) -> bool {
        // SQLite's primary result codes (the low byte of an extended code).
        const SQLITE_IOERR: i64 = 10;
        const SQLITE_FULL: i64 = 13;
        const SQLITE_CANTOPEN: i64 = 14;
        match self {
            DbError::Sqlx(sqlx::Error::Io(_)) => true,
            DbError::Sqlx(sqlx::Error::Database(e)) => e
                .code()
                .and_then(|c| c.parse::<i64>().ok())
                .is_some_and(|c| matches!(c & 0xff, SQLITE_IOERR | SQLITE_FULL | SQLITE_CANTOPEN)),
            _ => false,
        }
    }
}

pub type DbResult<T> = Result<T, DbError>;

/// A handle to the database (cheap to clone).
#[derive(Clone, Debug)]
pub struct Db {
    pool: SqlitePool,
}

/// The oldest bundled SQLite we accept (3.51.3 fixed a WAL corruption bug).
pub const MIN_SQLITE_VERSION: (u32, u32, u32) = (3, 51, 3);

impl Db {
    /// Opens (creating if missing) the database file and applies migrations.
    pub async fn open(path: &Path) -> DbResult<Db> {
        if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
            std::fs::create_dir_all(dir)
                .map_err(|source| DbError::Dir { path: dir.display().to_string(), source })?;
        }
        let options = SqliteConnectOptions::new()
            .filename(path)
            .create_if_missing(true)
            .journal_mode(SqliteJournalMode::Wal)
            .synchronous(SqliteSynchronous::Full)
            .foreign_keys(true)
            .busy_timeout(Duration::from_secs(10));
        let pool = SqlitePoolOptions::new().max_connections(4).connect_with(options).await?;
        migrations::migrator().run(&pool).await?;
        Ok(Db { pool })
    }

    /// `PRAGMA integrity_check`: "ok" when the file is sound.
    pub async fn integrity_check(&self) -> DbResult<String> {
        let rows: Vec<(String,)> =
            sqlx::query_as("PRAGMA integrity_check").fetch_all(&self.pool).await?;
        Ok(rows.into_iter().map(|r| r.0).collect::<Vec<_>>().join("; "))
    }

    pub async fn sqlite_version(&self) -> DbResult<String> {
        let (v,): (String,) =
            sqlx::query_as("SELECT sqlite_version()").fetch_one(&self.pool).await?;
        Ok(v)
    }

    pub async fn journal_mode(&self) -> DbResult<String> {
        let (v,): (String,) = sqlx::query_as("PRAGMA journal_mode").fetch_one(&self.pool).await?;
        Ok(v)
    }

    pub async fn close(&self) {
        self.pool.close().await;
    }
}

/// Parses "3.54.1" into a comparable triple.
pub fn parse_version(v: &str) -> Option<(u32, u32, u32)> {
    let mut it = v.split('.').map(|p| u32::from_str(p).ok());
    Some((it.next()??, it.next()??, it.next().flatten().unwrap_or(0)))
}
