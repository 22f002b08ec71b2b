//! Where the run store is: a database URL, checked before anything connects.

use std::fmt;
use std::path::PathBuf;
use std::str::FromStr;

use crate::Engine;

/// A run store's location: `sqlite://PATH` (or `sqlite:PATH`), a file created if missing,
/// or `postgres://user[:password]@host[:port]/database` (also `postgresql://`).
#[derive(Clone, PartialEq, Eq)]
pub enum DatabaseUrl {
    Sqlite(PathBuf),
    /// The URL as given (sqlx reads host, port, user, password, database and options).
    Postgres(String),
}

/// Why a text is not a [`DatabaseUrl`].
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
pub enum DatabaseUrlError {
    #[error("the database URL is empty: give sqlite://PATH or postgres://USER@HOST/DATABASE")]
    Empty,
    #[error("{0:?} names no file: give sqlite://PATH (a relative or absolute path)")]
    NoSqlitePath(String),
    #[error("{0:?} names no database: give postgres://USER@HOST/DATABASE")]
    NoPostgresDatabase(String),
    #[error(
        "unsupported database URL scheme {0:?}: give sqlite://PATH or postgres://USER@HOST/DATABASE"
    )]
    Scheme(String),
}

impl DatabaseUrl {
    pub fn engine(&self) -> Engine {
        match self {
            DatabaseUrl::Sqlite(_) => Engine::Sqlite,
            DatabaseUrl::Postgres(_) => Engine::Postgres,
        }
    }

    /// The URL sqlx connects with: for SQLite the path percent-encoded where sqlx would
    /// read it otherwise (`%`, `?`, `#`) and `mode=rwc`, which creates a missing file; for
    /// PostgreSQL the URL as given, password included (hand it on, never log it: the
    /// `Display` form hides the password).
    pub fn connect_url(&self) -> String {
        match self {
            DatabaseUrl::Sqlite(path) => {
                let mut encoded = String::new();
                for c in path.to_string_lossy().chars() {
                    match c {
                        '%' => encoded.push_str("%25"),
                        '?' => encoded.push_str("%3F"),
                        '#' => encoded.push_str("%23"),
                        c => encoded.push(c),
                    }
                }
                format!("sqlite://{encoded}?mode=rwc")
            }
            DatabaseUrl::Postgres(url) => url.clone(),
        }
    }
}

impl FromStr for DatabaseUrl {
    type Err = DatabaseUrlError;

    fn from_str(s: &str) -> Result<Self, Self::Err> {
        let s = s.trim();
        if s.is_empty() {
            return Err(DatabaseUrlError::Empty);
        }
        if let Some(path) = s.strip_prefix("sqlite://").or_else(|| s.strip_prefix("sqlite:")) {
            if path.is_empty() || path.ends_with('/') {
                return Err(DatabaseUrlError::NoSqlitePath(s.to_string()));
            }
            return Ok(DatabaseUrl::Sqlite(PathBuf::from(path)));
        }
        if let Some(rest) =
            s.strip_prefix("postgres://").or_else(|| s.strip_prefix("postgresql://"))
        {
            let database = rest.split_once('/').map(|(_, db)| db.split('?').next().unwrap_or(""));
            if database.is_none_or(str::is_empty) {
                return Err(DatabaseUrlError::NoPostgresDatabase(redact(s)));
            }
            return Ok(DatabaseUrl::Postgres(s.to_string()));
        }
        let scheme = s.split_once(':').map_or(s, |(scheme, _)| scheme);
        Err(DatabaseUrlError::Scheme(scheme.to_string()))
    }
}

/// The URL with any password replaced by `***`, for logs and messages.
fn redact(url: &str) -> String {
    let Some((scheme, rest)) = url.split_once("://") else { return url.to_string() };
    let (authority, path) = rest.split_once('/').map_or((rest, None), |(a, p)| (a, Some(p)));
    let authority = match authority.rsplit_once('@') {
        Some((user_info, host)) => match user_info.split_once(':') {
            Some((user, _password)) => format!("{user}:***@{host}"),
            None => authority.to_string(),
        },
        None => authority.to_string(),
    };
    match path {
        Some(path) => format!("{scheme}://{authority}/{path}"),
        None => format!("{scheme}://{authority}"),
    }
}

/// Shown in logs: a PostgreSQL password is never printed.
impl fmt::Display for DatabaseUrl {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            DatabaseUrl::Sqlite(path) => write!(f, "sqlite://{}", path.display()),
            DatabaseUrl::Postgres(url) => f.write_str(&redact(url)),
        }
    }
}

impl fmt::Debug for DatabaseUrl {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "DatabaseUrl({self})")
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn urls_name_an_engine_and_a_place_or_say_what_is_wrong() {
        let sqlite = |s: &str| s.parse::<DatabaseUrl>();
        assert_eq!(sqlite("sqlite://data/l.db"), Ok(DatabaseUrl::Sqlite("data/l.db".into())));
        assert_eq!(sqlite("sqlite:///tmp/l.db"), Ok(DatabaseUrl::Sqlite("/tmp/l.db".into())));
        assert_eq!(sqlite("sqlite:l.db"), Ok(DatabaseUrl::Sqlite("l.db".into())));
        let pg = "postgres://lab:secret@db.lab:5433/landing?sslmode=disable";
        assert_eq!(sqlite(pg), Ok(DatabaseUrl::Postgres(pg.into())));
        assert_eq!(
            sqlite(pg).unwrap().to_string(),
            "postgres://lab:***@db.lab:5433/landing?sslmode=disable"
        );
        assert_eq!(sqlite("postgresql://lab@h/d").unwrap().engine(), Engine::Postgres);

        assert_eq!(sqlite(""), Err(DatabaseUrlError::Empty));
        assert_eq!(sqlite("sqlite://"), Err(DatabaseUrlError::NoSqlitePath("sqlite://".into())));
        assert_eq!(
            sqlite("sqlite://data/"),
            Err(DatabaseUrlError::NoSqlitePath("sqlite://data/".into()))
        );
        let err = sqlite("postgres://lab:secret@host").unwrap_err();
        assert_eq!(err, DatabaseUrlError::NoPostgresDatabase("postgres://lab:***@host".into()));
        assert!(!err.to_string().contains("secret"));
        assert_eq!(sqlite("mysql://h/d"), Err(DatabaseUrlError::Scheme("mysql".into())));
        assert_eq!(sqlite("data/l.db"), Err(DatabaseUrlError::Scheme("data/l.db".into())));
    }

    #[test]
    fn a_sqlite_path_is_encoded_where_sqlx_would_read_it_as_a_query() {
        let url = DatabaseUrl::Sqlite("/tmp/a?b#c%d.db".into());
        assert_eq!(url.connect_url(), "sqlite:///tmp/a%3Fb%23c%25d.db?mode=rwc");
    }
}
