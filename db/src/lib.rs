//! Run storage for Landing Lab: SQLite in WAL mode through sqlx, with the
//! migrations of `migrations/` applied at open. **Only this crate knows SQL**;
//! callers see typed functions and rows.
//!
//! Durability: `synchronous = FULL` and one transaction per acknowledged write,
//! so a `kill -9` at any point loses nothing that a caller was told is stored.

mod checkpoints;
mod evaluations;
mod recordings;
mod runs;

use std::path::Path;
use std::str::FromStr;
use std::time::Duration;

use sqlx::sqlite::{
    SqliteConnectOptions, SqliteJournalMode, SqlitePool, SqlitePoolOptions, SqliteSynchronous,
};

pub use checkpoints::{CheckpointKind, CheckpointMeta, CheckpointSource, ValidationFigures};
pub use evaluations::EvaluationRow;
pub use recordings::{NewRecording, RecordingKind, RecordingRow, RecordingSummary, StoredAdvice};
pub use runs::{EpisodeRow, NewRun, RunFilter, RunRow, RunStatus};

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
        sqlx::migrate!("../migrations").run(&pool).await?;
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
