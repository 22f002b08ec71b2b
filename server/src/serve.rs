//! `landing-lab serve`: opens the database, recovers interrupted jobs, and
//! serves the application until SIGINT/SIGTERM.

use std::net::SocketAddr;
use std::sync::Arc;

use anyhow::{bail, Context};
use landing_db::Db;

use crate::app::{self, AppState};
use crate::cli::ServeArgs;
use crate::jobs::Jobs;

pub fn run(args: ServeArgs) -> anyhow::Result<()> {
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
    if args.token.as_deref().is_some_and(|t| t.len() < 8) {
        bail!("--token must be at least 8 characters");
    }
    tracing_subscriber::fmt()
        .with_env_filter(
            tracing_subscriber::EnvFilter::try_from_default_env().unwrap_or_else(|_| "info".into()),
        )
        .with_writer(std::io::stderr)
        .init();
    let rt = tokio::runtime::Builder::new_multi_thread().enable_all().build()?;
    rt.block_on(serve(args))
}

async fn serve(args: ServeArgs) -> anyhow::Result<()> {
    let db = Db::open(&args.db)
        .await
        .with_context(|| format!("cannot open the database {}", args.db.display()))?;
    let jobs = Jobs::new(db.clone(), args.max_jobs, args.checkpoint_every);
    jobs.recover().await.context("cannot recover the jobs of the last session")?;
    let state =
        AppState { db, jobs, web_dir: args.web_dir.clone(), token: args.token.map(Arc::from) };
    let app = app::build(state);
    let listener = tokio::net::TcpListener::bind(SocketAddr::new(args.host, args.port))
        .await
        .with_context(|| format!("cannot bind {}:{}", args.host, args.port))?;
    let addr = listener.local_addr()?;
    // Tests and scripts read this line to find the port.
    println!("listening on http://{addr}");
    use std::io::Write;
    std::io::stdout().flush().ok();
    tracing::info!("database {}", args.db.display());
    axum::serve(listener, app).with_graceful_shutdown(shutdown_signal()).await?;
    Ok(())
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
