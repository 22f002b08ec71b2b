//! `landing-lab serve`: opens the database, recovers interrupted jobs, and
//! serves the application until SIGINT/SIGTERM.

use std::io::IsTerminal;
use std::net::SocketAddr;
use std::path::Path;
use std::time::Duration;

use anyhow::{bail, Context};
use landing_db::Db;

use crate::app::{self, AppState};
use crate::cli::ServeArgs;
use crate::jobs::Jobs;
use crate::listen;
use crate::token::AccessToken;

pub fn run(mut args: ServeArgs) -> anyhow::Result<()> {
    let index = args.web_dir.join("index.html");
    if !index.is_file() {
        bail!(
            "--web-dir {}: no index.html there (run from the repository root, or pass --web-dir)",
            args.web_dir.display()
        );
    }
    if !args.web_dir.join("pkg").is_dir() {
        eprintln!("warning: {}/pkg is missing: build the wasm first (scripts/build-wasm.sh); the page cannot run without it", args.web_dir.display());
    }
    if args.max_jobs == 0 {
        bail!("--max-jobs must be at least 1");
    }
    if !(1..=3600).contains(&args.header_timeout_s) {
        bail!("--header-timeout-s must be within [1, 3600]");
    }
    // Above the live streams' 15 s keep-alive, so that a quiet stream is not cut.
    if !(20..=3600).contains(&args.idle_timeout_s) {
        bail!("--idle-timeout-s must be within [20, 3600]");
    }
    if args.max_connections == 0 {
        bail!("--max-connections must be at least 1");
    }
    let token = access_token(&mut args)?;
    tracing_subscriber::fmt()
        .with_env_filter(
            tracing_subscriber::EnvFilter::try_from_default_env().unwrap_or_else(|_| "info".into()),
        )
        .with_writer(std::io::stderr)
        // Colour codes only for a terminal: a log file or a pipe gets plain text.
        .with_ansi(std::io::stderr().is_terminal())
        .init();
    let rt = tokio::runtime::Builder::new_multi_thread().enable_all().build()?;
    rt.block_on(serve(args, token))
}

async fn serve(args: ServeArgs, token: Option<AccessToken>) -> anyhow::Result<()> {
    let db = Db::open(&args.db)
        .await
        .with_context(|| format!("cannot open the database {}", args.db.display()))?;
    let jobs = Jobs::new(db.clone(), args.max_jobs, args.checkpoint_every);
    jobs.recover().await.context("cannot recover the jobs of the last session")?;
    let listener = tokio::net::TcpListener::bind(SocketAddr::new(args.host, args.port))
        .await
        .with_context(|| format!("cannot bind {}:{}", args.host, args.port))?;
    let addr = listener.local_addr()?;
    let state = AppState { db, jobs, web_dir: args.web_dir.clone(), token, listen_addr: addr };
    let app = app::build(state);
    let max_connections = listen::connection_limit(args.max_connections);
    if max_connections < args.max_connections {
        tracing::warn!(
            "at most {max_connections} connections (the open-file limit allows no more than that)"
        );
    }
    let limits = listen::Limits {
        max_connections,
        header_timeout: Duration::from_secs(args.header_timeout_s),
        idle_timeout: Duration::from_secs(args.idle_timeout_s),
    };
    // Tests and scripts read this line to find the port.
    println!("listening on http://{addr}");
    use std::io::Write;
    std::io::stdout().flush().ok();
    tracing::info!("database {}", args.db.display());
    listen::serve(listener, app, limits, shutdown_signal()).await;
    Ok(())
}

/// The token of `--token-file`, else of `--token` or `LANDING_LAB_TOKEN`, checked; the text
/// is taken out of `args`, so that only the [`AccessToken`] (which never shows) remains.
fn access_token(args: &mut ServeArgs) -> anyhow::Result<Option<AccessToken>> {
    let given = args.token.take();
    let text = match &args.token_file {
        Some(path) => Some(read_token_file(path)?),
        None => {
            if given.is_some() && std::env::var_os("LANDING_LAB_TOKEN").is_none() {
                eprintln!("warning: a token on the command line shows in `ps`; prefer LANDING_LAB_TOKEN or --token-file");
            }
            given
        }
    };
    Ok(text.as_deref().map(AccessToken::parse).transpose()?)
}

/// The token's file: its first line, without surrounding whitespace.
fn read_token_file(path: &Path) -> anyhow::Result<String> {
    let text = std::fs::read_to_string(path)
        .with_context(|| format!("cannot read --token-file {}", path.display()))?;
    let token = text.lines().next().unwrap_or("").trim();
    if token.is_empty() {
        bail!("--token-file {}: the first line is empty", path.display());
    }
    #[cfg(unix)]
    {
        use std::os::unix::fs::PermissionsExt;
        if std::fs::metadata(path).is_ok_and(|m| m.permissions().mode() & 0o077 != 0) {
            eprintln!(
                "warning: --token-file {} can be read by other users (chmod 600 it)",
                path.display()
            );
        }
    }
    Ok(token.to_string())
}

async fn shutdown_signal() {
    let ctrl_c = async {
        let _ = tokio::signal::ctrl_c().await;
    };
    #[cfg(unix)]
    let term = async {
        if let Ok(mut s) = tokio::signal::unix::signal(tokio::signal::unix::SignalKind::terminate())
        {
            s.recv().await;
        }
    };
    #[cfg(not(unix))]
    let term = std::future::pending::<()>();
    tokio::select! { _ = ctrl_c => {}, _ = term => {} }
}
