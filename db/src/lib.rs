//! Run storage for Landing Lab: an embedded SQLite file (WAL mode) by default, or a
//! PostgreSQL server that several machines share, through sqlx's `Any` driver, so that one
//! query text serves both (written in the SQL both engines speak; the few functions they
//! spell differently are chosen by [`Engine`]). The migrations of `migrations/sqlite/` or
//! `migrations/postgres/` are applied at open. **Only this crate knows SQL**; callers see
//! typed functions and rows.
//!
//! Durability: `synchronous = FULL` on SQLite, PostgreSQL's default synchronous commit, and
//! one transaction per acknowledged write, so a `kill -9` at any point loses nothing that a
//! caller was told is stored.
#![forbid(unsafe_code)]

mod checkpoints;
mod claims;
mod evaluations;
mod migrations;
mod recordings;
mod runs;
pub mod scratch;
mod studies;
mod text_column;
mod url;

use std::path::Path;
use std::str::FromStr;
use std::time::Duration;

use sqlx::any::AnyPoolOptions;
use sqlx::error::DatabaseError as _;
use sqlx::AnyPool;
use sqlx::{Connection, Executor};

pub use crate::url::{DatabaseUrl, DatabaseUrlError};
pub use checkpoints::{CheckpointKind, CheckpointMeta, CheckpointSource, ValidationFigures};
pub use claims::{JobTable, Renewal};
pub use evaluations::EvaluationRow;
pub use recordings::{
    NewRecording, RecordingId, RecordingIdError, RecordingKind, RecordingRow, RecordingSummary,
    StoredAdvice,
};
pub use runs::{EpisodeRow, NewRun, RunErrorKind, RunFilter, RunRow, RunStatus, RunUpdate};
pub use studies::{NewStudyCell, StudyCellRow, StudyRow, StudyStatus};

/// The database engine behind a [`Db`].
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Engine {
    Sqlite,
    Postgres,
}

impl Engine {
    pub fn as_str(&self) -> &'static str {
        match self {
            Engine::Sqlite => "sqlite",
            Engine::Postgres => "postgres",
        }
    }
}

#[derive(Debug, thiserror::Error)]
pub enum DbError {
    #[error("database error: {0}")]
    Sqlx(sqlx::Error),
    #[error("migration error: {0}")]
    Migrate(sqlx::migrate::MigrateError),
    #[error("cannot create the database directory {path}: {source}")]
    Dir { path: String, source: std::io::Error },
    #[error("stored value is corrupt: {0}")]
    Corrupt(String),
    #[error("{0}")]
    Url(#[from] DatabaseUrlError),
    #[error("no answer from {url} within {seconds} s")]
    Unreachable { url: String, seconds: u64 },
    #[error(
        "the database is at migration {version}, newer than this build knows ({known}): \
         use the landing-lab that migrated it, or a newer one"
    )]
    NewerSchema { version: i64, known: i64 },
    #[error("{what} is SQLite's; this database is {engine}")]
    NotSqlite { what: &'static str, engine: &'static str },
}

// By hand, not `#[from]`: the message already holds sqlx's, which as the error's source
// too would print twice in a chain (`{:#}`).
impl From<sqlx::Error> for DbError {
    fn from(e: sqlx::Error) -> Self {
        DbError::Sqlx(e)
    }
}

impl From<sqlx::migrate::MigrateError> for DbError {
    fn from(e: sqlx::migrate::MigrateError) -> Self {
        DbError::Migrate(e)
    }
}

impl DbError {
    /// Whether the database could not be read or written for a reason of the
    /// storage under it (disk full, an I/O error, a file that cannot be opened, a lost
    /// connection to the server), not of the data: the same write can succeed once the
    /// storage is back.
    pub fn is_storage_fault(&self) -> bool {
        // SQLite's primary result codes (the low byte of an extended code).
        const SQLITE_IOERR: i64 = 10;
        const SQLITE_FULL: i64 = 13;
        const SQLITE_CANTOPEN: i64 = 14;
        match self {
            DbError::Sqlx(sqlx::Error::Io(_) | sqlx::Error::PoolTimedOut)
            | DbError::Unreachable { .. } => true,
            DbError::Sqlx(sqlx::Error::Database(e)) => {
                if let Some(e) = e.try_downcast_ref::<sqlx::sqlite::SqliteError>() {
                    let code = e.code().and_then(|c| c.parse::<i64>().ok());
                    code.is_some_and(|c| {
                        matches!(c & 0xff, SQLITE_IOERR | SQLITE_FULL | SQLITE_CANTOPEN)
                    })
                } else if let Some(e) = e.try_downcast_ref::<sqlx::postgres::PgDatabaseError>() {
                    // SQLSTATE classes: 08 connection exception, 53 insufficient resources
                    // (disk full), 58 system error (I/O); 57P01-03 the server shutting down.
                    let code = e.code();
                    ["08", "53", "58", "57P0"].iter().any(|class| code.starts_with(class))
                } else {
                    false
                }
            }
            _ => false,
        }
    }
}

pub type DbResult<T> = Result<T, DbError>;

/// A handle to the database (cheap to clone).
#[derive(Clone, Debug)]
pub struct Db {
    pool: AnyPool,
    engine: Engine,
}

/// The oldest bundled SQLite we accept (3.51.3 fixed a WAL corruption bug).
pub const MIN_SQLITE_VERSION: (u32, u32, u32) = (3, 51, 3);

/// How long opening a PostgreSQL store waits for its first connection.
const POSTGRES_CONNECT_TIMEOUT: Duration = Duration::from_secs(10);

/// How long a writer waits for another's lock (SQLite) before it gives up.
const SQLITE_BUSY_TIMEOUT_MS: u32 = 10_000;

impl Db {
    /// Opens (creating if missing) the SQLite file at `path` and applies migrations.
    pub async fn open(path: &Path) -> DbResult<Db> {
        Db::connect(&DatabaseUrl::Sqlite(path.to_path_buf())).await
    }

    /// Opens the database `url` names (creating a SQLite file if missing) and applies the
    /// migrations it lacks. A database at a later migration than this build knows is an
    /// error ([`sqlx::migrate::MigrateError::VersionMissing`]): an older build does not
    /// write to a newer schema.
    pub async fn connect(url: &DatabaseUrl) -> DbResult<Db> {
        sqlx::any::install_default_drivers();
        let engine = url.engine();
        if let DatabaseUrl::Sqlite(path) = url {
            if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
                std::fs::create_dir_all(dir)
                    .map_err(|source| DbError::Dir { path: dir.display().to_string(), source })?;
            }
        }
        let options = AnyPoolOptions::new().acquire_timeout(Duration::from_secs(30));
        let pool = match engine {
            Engine::Sqlite => {
                options
                    .max_connections(4)
                    .after_connect(|conn, _meta| {
                        Box::pin(async move {
                            // Per connection; foreign keys are on by sqlx's default.
                            conn.execute(sqlx::AssertSqlSafe(format!(
                                "PRAGMA synchronous = FULL; PRAGMA busy_timeout = {SQLITE_BUSY_TIMEOUT_MS}"
                            )))
                            .await?;
                            Ok(())
                        })
                    })
                    .connect(&url.connect_url())
                    .await?
            }
            Engine::Postgres => {
                // One connection first, with a deadline: the pool would retry until its
                // acquire timeout and then report only that it timed out.
                let first = tokio::time::timeout(
                    POSTGRES_CONNECT_TIMEOUT,
                    sqlx::AnyConnection::connect(&url.connect_url()),
                )
                .await
                .map_err(|_| DbError::Unreachable {
                    url: url.to_string(),
                    seconds: POSTGRES_CONNECT_TIMEOUT.as_secs(),
                })??;
                first.close().await?;
                options.max_connections(8).connect(&url.connect_url()).await?
            }
        };
        if engine == Engine::Sqlite {
            // Persistent in the file: set once, kept by every later connection.
            let _: String =
                sqlx::query_scalar("PRAGMA journal_mode = WAL").fetch_one(&pool).await?;
        }
        let migrator = migrations::migrator(engine);
        match migrator.run(&pool).await {
            Ok(()) => {}
            Err(sqlx::migrate::MigrateError::VersionMissing(version)) => {
                let known = migrator.iter().map(|m| m.version).max().unwrap_or(0);
                pool.close().await;
                return Err(DbError::NewerSchema { version, known });
            }
            Err(e) => return Err(e.into()),
        }
        Ok(Db { pool, engine })
    }

    pub fn engine(&self) -> Engine {
        self.engine
    }

    fn require_sqlite(&self, what: &'static str) -> DbResult<()> {
        match self.engine {
            Engine::Sqlite => Ok(()),
            engine => Err(DbError::NotSqlite { what, engine: engine.as_str() }),
        }
    }

    /// `PRAGMA integrity_check`: "ok" when the file is sound (SQLite only).
    pub async fn integrity_check(&self) -> DbResult<String> {
        self.require_sqlite("PRAGMA integrity_check")?;
        let rows: Vec<(String,)> =
            sqlx::query_as("PRAGMA integrity_check").fetch_all(&self.pool).await?;
        Ok(rows.into_iter().map(|r| r.0).collect::<Vec<_>>().join("; "))
    }

    /// The bundled SQLite's version (SQLite only).
    pub async fn sqlite_version(&self) -> DbResult<String> {
        self.require_sqlite("sqlite_version()")?;
        let (v,): (String,) =
            sqlx::query_as("SELECT sqlite_version()").fetch_one(&self.pool).await?;
        Ok(v)
    }

    /// The file's journal mode, "wal" (SQLite only).
    pub async fn journal_mode(&self) -> DbResult<String> {
        self.require_sqlite("PRAGMA journal_mode")?;
        let (v,): (String,) = sqlx::query_as("PRAGMA journal_mode").fetch_one(&self.pool).await?;
        Ok(v)
    }

    /// The connection's `synchronous` setting, 2 (FULL) on every connection (SQLite only).
    pub async fn synchronous(&self) -> DbResult<i64> {
        self.require_sqlite("PRAGMA synchronous")?;
        Ok(sqlx::query_scalar("PRAGMA synchronous").fetch_one(&self.pool).await?)
    }

    pub async fn close(&self) {
        self.pool.close().await;
    }
}

/// Now, as the UTC ISO-8601 text the timestamp columns hold (`2026-12-17T23:31:33.123Z`,
/// the format of SQLite's `strftime('%Y-%m-%dT%H:%M:%fZ')` and of the PostgreSQL
/// migrations' defaults), so that one query text stamps rows on both engines.
pub(crate) fn now_text() -> String {
    timestamp_text(time::OffsetDateTime::now_utc())
}

/// A UTC time as the stored text (see [`now_text`]).
pub(crate) fn timestamp_text(t: time::OffsetDateTime) -> String {
    let t = t.to_offset(time::UtcOffset::UTC);
    format!(
        "{:04}-{:02}-{:02}T{:02}:{:02}:{:02}.{:03}Z",
        t.year(),
        u8::from(t.month()),
        t.day(),
        t.hour(),
        t.minute(),
        t.second(),
        t.millisecond()
    )
}

/// Seconds from one stored timestamp to another (None if either is not one).
pub(crate) fn seconds_between(from: &str, to: &str) -> Option<f64> {
    use time::format_description::well_known::Rfc3339;
    let from = time::OffsetDateTime::parse(from, &Rfc3339).ok()?;
    let to = time::OffsetDateTime::parse(to, &Rfc3339).ok()?;
    Some((to - from).as_seconds_f64())
}

/// Parses "3.54.1" into a comparable triple.
pub fn parse_version(v: &str) -> Option<(u32, u32, u32)> {
    let mut it = v.split('.').map(|p| u32::from_str(p).ok());
    Some((it.next()??, it.next()??, it.next().flatten().unwrap_or(0)))
}
