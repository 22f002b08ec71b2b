//! `landing-lab serve`: opens the database, recovers interrupted jobs, and
//! serves the application until SIGINT/SIGTERM.

use std::io::IsTerminal;
use std::io::Write;
use std::net::SocketAddr;
use std::path::{Path, PathBuf};
use std::time::Duration;

use anyhow::{bail, Context};
use landing_db::{DatabaseUrl, Db, StudyStatus};

use crate::app::{self, AppState};
use crate::cli::ServeArgs;
use crate::jobs::Jobs;
use crate::listen;
use crate::studies::plan::{plan, CreateStudy};
use crate::studies::report::study_report;
use crate::studies::{wait_until_ended, Studies};
use crate::token::AccessToken;

/// What `landing-lab study` asks of the server beside serving: a study to launch (none:
/// follow the ones a stopped server left running), where to write the report when it
/// ends, and whether to stop then.
pub struct StudyTask {
    pub create: Option<CreateStudy>,
    pub report_md: Option<PathBuf>,
    pub report_html: Option<PathBuf>,
    pub keep_serving: bool,
}

pub fn run(args: ServeArgs) -> anyhow::Result<()> {
    run_with(args, None)
}

pub fn run_with(mut args: ServeArgs, study: Option<StudyTask>) -> anyhow::Result<()> {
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
    if args.max_jobs == 0 && args.store().engine() == landing_db::Engine::Sqlite {
        bail!(
            "--max-jobs 0 leaves every job to workers (landing-lab worker), which share a \
             PostgreSQL store: give --database postgres://..., or at least one job"
        );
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
    init_logging();
    let rt = tokio::runtime::Builder::new_multi_thread().enable_all().build()?;
    rt.block_on(serve(args, token, study))
}

async fn serve(
    args: ServeArgs,
    token: Option<AccessToken>,
    study: Option<StudyTask>,
) -> anyhow::Result<()> {
    let store = args.store();
    let db =
        Db::connect(&store).await.with_context(|| format!("cannot open the database {store}"))?;
    let jobs = Jobs::new(db.clone(), args.max_jobs, args.checkpoint_every);
    // Following the job runner before it recovers, so that no job's end is missed.
    let studies = Studies::start(db.clone(), jobs.clone());
    jobs.recover().await.context("cannot recover the jobs of the last session")?;
    studies.advance_all().await;
    let listener = tokio::net::TcpListener::bind(SocketAddr::new(args.host, args.port))
        .await
        .with_context(|| format!("cannot bind {}:{}", args.host, args.port))?;
    let addr = listener.local_addr()?;
    let followed = match &study {
        None => Vec::new(),
        Some(task) => launch_study(&db, &store, &studies, task).await?,
    };
    let state = AppState {
        db: db.clone(),
        jobs,
        studies,
        web_dir: args.web_dir.clone(),
        token,
        listen_addr: addr,
    };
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
    std::io::stdout().flush().ok();
    tracing::info!("database {store}");
    for id in &followed {
        println!("study {id}: watch it at http://{addr}/#/studies/{id}");
    }
    std::io::stdout().flush().ok();
    match study {
        Some(task) if !task.keep_serving => {
            let ended = wait_until_ended(&db, &followed, Duration::from_secs(2));
            let stop = async {
                tokio::select! { _ = shutdown_signal() => {}, _ = ended => {} }
            };
            listen::serve(listener, app, limits, stop).await;
            finish_studies(&db, &followed, &task).await
        }
        Some(task) => {
            // The reports are written as each study ends; serving goes on until a signal.
            let d = db.clone();
            let ids = followed.clone();
            tokio::spawn(async move {
                wait_until_ended(&d, &ids, Duration::from_secs(2)).await;
                if let Err(e) = finish_studies(&d, &ids, &task).await {
                    tracing::error!("{e:#}");
                }
            });
            listen::serve(listener, app, limits, shutdown_signal()).await;
            Ok(())
        }
        None => {
            listen::serve(listener, app, limits, shutdown_signal()).await;
            Ok(())
        }
    }
}

/// Launches the task's study (or, with none, finds the running ones); the ids to follow.
async fn launch_study(
    db: &Db,
    store: &DatabaseUrl,
    studies: &Studies,
    task: &StudyTask,
) -> anyhow::Result<Vec<i64>> {
    match &task.create {
        Some(req) => {
            let planned = plan(req.clone()).map_err(|e| anyhow::anyhow!("the study: {e}"))?;
            let n = planned.cells.len();
            let id = studies.create(planned).await?;
            println!("study {id}: {n} runs queued");
            Ok(vec![id])
        }
        None => {
            let ids = db.studies_with_status(StudyStatus::Running).await?;
            if ids.is_empty() {
                bail!("no study was left running in {store}");
            }
            println!(
                "resuming {} running stud{}",
                ids.len(),
                if ids.len() == 1 { "y" } else { "ies" }
            );
            Ok(ids)
        }
    }
}

/// Prints how each followed study stands and writes the reports it was asked for.
async fn finish_studies(db: &Db, ids: &[i64], task: &StudyTask) -> anyhow::Result<()> {
    for &id in ids {
        let Some(study) = db.get_study(id).await? else { continue };
        println!(
            "study {id} {}: {} of {} runs tested, {} failed",
            study.status.as_str(),
            study.cells_tested,
            study.cells_total,
            study.cells_failed
        );
        if task.report_md.is_none() && task.report_html.is_none() {
            continue;
        }
        let report = study_report(db, &study).await?;
        let target = |p: &PathBuf| {
            if ids.len() == 1 {
                p.clone()
            } else {
                let stem =
                    p.file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_default();
                let ext =
                    p.extension().map(|e| format!(".{}", e.to_string_lossy())).unwrap_or_default();
                p.with_file_name(format!("{stem}-{id}{ext}"))
            }
        };
        if let Some(p) = &task.report_md {
            let p = target(p);
            std::fs::write(&p, landing_study::markdown::to_markdown(&report))
                .with_context(|| format!("cannot write {}", p.display()))?;
            println!("report: {}", p.display());
        }
        if let Some(p) = &task.report_html {
            let p = target(p);
            std::fs::write(&p, landing_study::html::to_html(&report))
                .with_context(|| format!("cannot write {}", p.display()))?;
            println!("report: {}", p.display());
        }
    }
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

/// Logs to stderr, at `RUST_LOG` (default info).
pub fn init_logging() {
    tracing_subscriber::fmt()
        .with_env_filter(
            tracing_subscriber::EnvFilter::try_from_default_env().unwrap_or_else(|_| "info".into()),
        )
        .with_writer(std::io::stderr)
        // Colour codes only for a terminal: a log file or a pipe gets plain text.
        .with_ansi(std::io::stderr().is_terminal())
        .init();
}

/// Ctrl-C or SIGTERM.
pub async fn shutdown_signal() {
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
