//! The schema's migrations, embedded in the binary: every file of `migrations/sqlite/` and
//! of `migrations/postgres/` (the same versions, one dialect each), in version order, read the way sqlx reads a migrations directory (`<version>_<what>.sql`,
//! `-- no-transaction` to opt out of the transaction), so their checksums are the ones
//! sqlx's `migrate!` stored in existing databases.
//!
//! Not `sqlx::migrate!`: that macro is sqlx's only use of its proc-macro crate, which
//! compiles a second sqlx and a second bundled SQLite for the host, about three CPU-minutes
//! of every cold build on this project's machines.

use std::borrow::Cow;

use sqlx::migrate::{Migration, MigrationType, Migrator};
use sqlx::{AssertSqlSafe, SqlSafeStr};

use crate::Engine;

/// (file name, contents), one entry per file of `migrations/sqlite/` (a test checks the
/// list against the directory).
const SQLITE_FILES: &[(&str, &str)] = &[
    ("0001_runs.sql", include_str!("../../migrations/sqlite/0001_runs.sql")),
    (
        "0002_episode_recordings.sql",
        include_str!("../../migrations/sqlite/0002_episode_recordings.sql"),
    ),
    (
        "0003_validation_checkpoints.sql",
        include_str!("../../migrations/sqlite/0003_validation_checkpoints.sql"),
    ),
    ("0004_advice_replay.sql", include_str!("../../migrations/sqlite/0004_advice_replay.sql")),
    ("0005_run_error_kind.sql", include_str!("../../migrations/sqlite/0005_run_error_kind.sql")),
    ("0006_run_notes.sql", include_str!("../../migrations/sqlite/0006_run_notes.sql")),
    ("0007_studies.sql", include_str!("../../migrations/sqlite/0007_studies.sql")),
    ("0008_job_claims.sql", include_str!("../../migrations/sqlite/0008_job_claims.sql")),
];

/// The same versions, expressed for PostgreSQL (`migrations/postgres/`).
const POSTGRES_FILES: &[(&str, &str)] = &[
    ("0001_runs.sql", include_str!("../../migrations/postgres/0001_runs.sql")),
    (
        "0002_episode_recordings.sql",
        include_str!("../../migrations/postgres/0002_episode_recordings.sql"),
    ),
    (
        "0003_validation_checkpoints.sql",
        include_str!("../../migrations/postgres/0003_validation_checkpoints.sql"),
    ),
    ("0004_advice_replay.sql", include_str!("../../migrations/postgres/0004_advice_replay.sql")),
    ("0005_run_error_kind.sql", include_str!("../../migrations/postgres/0005_run_error_kind.sql")),
    ("0006_run_notes.sql", include_str!("../../migrations/postgres/0006_run_notes.sql")),
    ("0007_studies.sql", include_str!("../../migrations/postgres/0007_studies.sql")),
    ("0008_job_claims.sql", include_str!("../../migrations/postgres/0008_job_claims.sql")),
];

/// The migrator of an engine's files.
pub fn migrator(engine: Engine) -> Migrator {
    let files = match engine {
        Engine::Sqlite => SQLITE_FILES,
        Engine::Postgres => POSTGRES_FILES,
    };
    Migrator::with_migrations(files.iter().map(|&(name, sql)| migration(name, sql)).collect())
}

fn migration(file_name: &str, sql: &'static str) -> Migration {
    let (version, rest) =
        file_name.split_once('_').expect("a migration file is named <version>_<what>.sql");
    let version: i64 = version.parse().expect("a migration's version is an integer");
    let description = rest.trim_end_matches(".sql").replace('_', " ");
    let no_tx = sql.starts_with("-- no-transaction");
    Migration::new(
        version,
        Cow::Owned(description),
        MigrationType::Simple,
        AssertSqlSafe(sql).into_sql_str(),
        no_tx,
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    fn on_disk(engine: &str) -> Vec<(String, String)> {
        let dir = format!("{}/../migrations/{engine}", env!("CARGO_MANIFEST_DIR"));
        let mut files: Vec<(String, String)> = std::fs::read_dir(dir)
            .unwrap()
            .map(|e| e.unwrap().path())
            .filter(|p| p.extension().is_some_and(|x| x == "sql"))
            .map(|p| {
                let name = p.file_name().unwrap().to_string_lossy().into_owned();
                (name, std::fs::read_to_string(&p).unwrap())
            })
            .collect();
        files.sort();
        files
    }

    #[test]
    fn every_file_of_the_migrations_directories_is_embedded_in_order() {
        for (dir, files, engine) in [
            ("sqlite", SQLITE_FILES, Engine::Sqlite),
            ("postgres", POSTGRES_FILES, Engine::Postgres),
        ] {
            let embedded: Vec<(String, String)> =
                files.iter().map(|&(n, s)| (n.to_string(), s.to_string())).collect();
            assert_eq!(embedded, on_disk(dir), "add the new migration file to {dir}'s list");
            let versions: Vec<i64> = migrator(engine).iter().map(|m| m.version).collect();
            assert_eq!(versions, (1..=files.len() as i64).collect::<Vec<_>>());
            assert_eq!(migrator(engine).iter().next().unwrap().description, "runs");
        }
    }

    #[test]
    fn both_engines_have_the_same_versions_and_descriptions() {
        let names = |e| {
            migrator(e).iter().map(|m| (m.version, m.description.to_string())).collect::<Vec<_>>()
        };
        assert_eq!(names(Engine::Sqlite), names(Engine::Postgres));
    }
}
