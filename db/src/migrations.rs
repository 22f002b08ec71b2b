//! The schema's migrations, embedded in the binary: every file of `migrations/`, in
//! version order, read the way sqlx reads a migrations directory (`<version>_<what>.sql`,
//! `-- no-transaction` to opt out of the transaction), so their checksums are the ones
//! sqlx's `migrate!` stored in existing databases.
//!
//! Not `sqlx::migrate!`: that macro is sqlx's only use of its proc-macro crate, which
//! compiles a second sqlx and a second bundled SQLite for the host, about three CPU-minutes
//! of every cold build on this project's machines.

use std::borrow::Cow;

use sqlx::migrate::{Migration, MigrationType, Migrator};
use sqlx::{AssertSqlSafe, SqlSafeStr};

/// (file name, contents), one entry per file of `migrations/` (a test checks the list
/// against the directory).
const FILES: &[(&str, &str)] = &[
    ("0001_runs.sql", include_str!("../../migrations/0001_runs.sql")),
    ("0002_episode_recordings.sql", include_str!("../../migrations/0002_episode_recordings.sql")),
    (
        "0003_validation_checkpoints.sql",
        include_str!("../../migrations/0003_validation_checkpoints.sql"),
    ),
    ("0004_advice_replay.sql", include_str!("../../migrations/0004_advice_replay.sql")),
    ("0005_run_error_kind.sql", include_str!("../../migrations/0005_run_error_kind.sql")),
    ("0006_run_notes.sql", include_str!("../../migrations/0006_run_notes.sql")),
    ("0007_studies.sql", include_str!("../../migrations/0007_studies.sql")),
];

/// The migrator over [`FILES`].
pub fn migrator() -> Migrator {
    Migrator::with_migrations(FILES.iter().map(|&(name, sql)| migration(name, sql)).collect())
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

    #[test]
    fn every_file_of_the_migrations_directory_is_embedded_in_order() {
        let dir = concat!(env!("CARGO_MANIFEST_DIR"), "/../migrations");
        let mut on_disk: Vec<(String, String)> = std::fs::read_dir(dir)
            .unwrap()
            .map(|e| e.unwrap().path())
            .filter(|p| p.extension().is_some_and(|x| x == "sql"))
            .map(|p| {
                let name = p.file_name().unwrap().to_string_lossy().into_owned();
                (name, std::fs::read_to_string(&p).unwrap())
            })
            .collect();
        on_disk.sort();
        let embedded: Vec<(String, String)> =
            FILES.iter().map(|&(n, s)| (n.to_string(), s.to_string())).collect();
        assert_eq!(embedded, on_disk, "add the new migration file to FILES");
        let versions: Vec<i64> = migrator().iter().map(|m| m.version).collect();
        assert_eq!(versions, (1..=FILES.len() as i64).collect::<Vec<_>>());
        assert_eq!(migrator().iter().next().unwrap().description, "runs");
    }
}
