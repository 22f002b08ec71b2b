//! Throwaway databases for tests, on either engine: a SQLite file in a fresh temporary
//! directory, or a fresh database on the PostgreSQL server that
//! `LANDING_LAB_TEST_POSTGRES` names (`scripts/test.sh` starts one and sets it).

use std::path::PathBuf;

use sqlx::any::AnyPoolOptions;
use sqlx::AssertSqlSafe;

use crate::{DatabaseUrl, DbError, DbResult};

/// The variable naming a PostgreSQL server for tests: a URL of a database on it that a
/// role allowed to create databases can connect to (`postgres://lab@127.0.0.1/postgres`).
pub const TEST_POSTGRES_ENV: &str = "LANDING_LAB_TEST_POSTGRES";

/// A fresh SQLite file's URL, in a directory of its own (made empty) under the system's
/// temporary directory, named after `name` and this process.
pub fn sqlite(name: &str) -> DatabaseUrl {
    let dir: PathBuf =
        std::env::temp_dir().join(format!("landing-db-test-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    DatabaseUrl::Sqlite(dir.join("nested").join("runs.db"))
}

/// Removes what [`sqlite`] or [`postgres`] made for a test that passed: the SQLite file's
/// directory, or the PostgreSQL database (its connections closed by force).
pub async fn discard(url: &DatabaseUrl) -> DbResult<()> {
    match url {
        DatabaseUrl::Sqlite(path) => {
            // sqlite(): <temp>/landing-db-test-<pid>-<name>/nested/runs.db
            if let Some(dir) = path.parent().and_then(|nested| nested.parent()) {
                let _ = std::fs::remove_dir_all(dir);
            }
            Ok(())
        }
        DatabaseUrl::Postgres(_) => {
            let Some(server) = postgres_server() else { return Ok(()) };
            let connect = url.connect_url();
            let database = connect
                .split('?')
                .next()
                .and_then(|base| base.rsplit('/').next())
                .filter(|d| d.starts_with("landing_test_"))
                .ok_or_else(|| DbError::Corrupt(format!("not a scratch database: {url}")))?
                .to_string();
            sqlx::any::install_default_drivers();
            let admin = AnyPoolOptions::new().max_connections(1).connect(&server).await?;
            sqlx::query(AssertSqlSafe(format!("DROP DATABASE IF EXISTS {database} WITH (FORCE)")))
                .execute(&admin)
                .await?;
            admin.close().await;
            Ok(())
        }
    }
}

/// The PostgreSQL server for tests, if `LANDING_LAB_TEST_POSTGRES` names one.
pub fn postgres_server() -> Option<String> {
    std::env::var(TEST_POSTGRES_ENV).ok().filter(|u| !u.trim().is_empty())
}

/// A fresh, empty database on the test server (dropped first if a previous run left it),
/// named after `name` and this process; `None` when no server is configured.
pub async fn postgres(name: &str) -> DbResult<Option<DatabaseUrl>> {
    let Some(server) = postgres_server() else { return Ok(None) };
    // A clear word when the variable holds something else (a tool's message caught with
    // the URL, say) rather than sqlx's "relative URL without a base".
    if !matches!(server.parse::<DatabaseUrl>(), Ok(DatabaseUrl::Postgres(_))) {
        let shown: String = server.chars().take(120).collect();
        return Err(DbError::Corrupt(format!(
            "{TEST_POSTGRES_ENV} is not one postgres://USER:PASSWORD@HOST/DATABASE URL: {shown:?}"
        )));
    }
    sqlx::any::install_default_drivers();
    let database: String = format!("landing_test_{}_{name}", std::process::id())
        .chars()
        .map(|c| if c.is_ascii_alphanumeric() { c.to_ascii_lowercase() } else { '_' })
        .take(63)
        .collect();
    let admin = AnyPoolOptions::new().max_connections(1).connect(&server).await?;
    sqlx::query(AssertSqlSafe(format!("DROP DATABASE IF EXISTS {database} WITH (FORCE)")))
        .execute(&admin)
        .await?;
    sqlx::query(AssertSqlSafe(format!("CREATE DATABASE {database}"))).execute(&admin).await?;
    admin.close().await;
    let (base, query) =
        server.split_once('?').map_or((server.as_str(), None), |(b, q)| (b, Some(q)));
    let (prefix, _) = base.rsplit_once('/').ok_or_else(|| {
        DbError::Corrupt(format!("{TEST_POSTGRES_ENV} names no database: {server}"))
    })?;
    let url = match query {
        Some(q) => format!("{prefix}/{database}?{q}"),
        None => format!("{prefix}/{database}"),
    };
    Ok(Some(url.parse()?))
}

/// Marks the database at `url` as migrated to `version` by a later build (a row in sqlx's
/// `_sqlx_migrations`), for the test that an older build refuses it.
pub async fn stamp_future_migration(url: &DatabaseUrl, version: i64) -> DbResult<()> {
    sqlx::any::install_default_drivers();
    let pool = AnyPoolOptions::new().max_connections(1).connect(&url.connect_url()).await?;
    sqlx::query(
        "INSERT INTO _sqlx_migrations (version, description, success, checksum, execution_time) \
         VALUES ($1, 'from a later build', $2, $3, 0)",
    )
    .bind(version)
    .bind(true)
    .bind(vec![0u8; 48])
    .execute(&pool)
    .await?;
    pool.close().await;
    Ok(())
}
