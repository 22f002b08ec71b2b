//! `landing-lab bench study`: a study driven by the server's job runner and study
//! supervisor (no HTTP) on a throwaway database, timed from launch to its last test.
//! The split comes from the stored timestamps: each run's training (started to
//! finished), each test (started to finished), and the job slots' time left idle (the
//! supervisor's and the store's own time, and slots waiting for the last runs).
//!
//! With `--workers N --database postgres://...` the study is drained instead by N
//! `landing-lab worker` processes of one job each (optionally pinned one per core), the
//! way a lab's machines would, and this process only creates the study and follows it.

use std::time::{Duration, Instant};

use anyhow::{bail, Context};
use landing_db::{DatabaseUrl, Db};

use crate::jobs::Jobs;
use crate::studies::plan::{plan, CreateStudy};
use crate::studies::report::study_report;
use crate::studies::{wait_until_ended, Studies};

/// Who runs the study's jobs.
pub enum Runner {
    /// This process's job runner, `max_jobs` at once, on a throwaway SQLite file.
    InProcess { max_jobs: usize },
    /// `n` worker processes on the shared store `url`, each pinned to core k with `pin`.
    Workers { n: usize, pin: bool, url: DatabaseUrl },
}

pub fn run(req: serde_json::Value, runner: Runner) -> anyhow::Result<()> {
    if cfg!(debug_assertions) {
        eprintln!("warning: debug assertions on; `cargo run --release --bin landing-lab -- bench study` gives the figures to report");
    }
    let req: CreateStudy = serde_json::from_value(req).context("the study's options")?;
    let planned = plan(req).map_err(|e| anyhow::anyhow!("{e}"))?;
    let dir = std::env::temp_dir().join(format!("landing-lab-bench-study-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let rt = tokio::runtime::Builder::new_multi_thread().enable_all().build()?;
    let result = rt.block_on(bench(planned, &dir, runner));
    let _ = std::fs::remove_dir_all(&dir);
    result
}

async fn bench(
    planned: crate::studies::plan::StudyPlan,
    dir: &std::path::Path,
    runner: Runner,
) -> anyhow::Result<()> {
    let (db, max_jobs) = match &runner {
        Runner::InProcess { max_jobs } => {
            (Db::open(&dir.join("bench.db")).await?, (*max_jobs).max(1))
        }
        Runner::Workers { n, url, .. } => {
            if url.engine() != landing_db::Engine::Postgres {
                bail!("--workers needs a PostgreSQL store (--database postgres://...)");
            }
            (Db::connect(url).await.with_context(|| format!("cannot open {url}"))?, *n)
        }
    };
    let local_jobs = match runner {
        Runner::InProcess { .. } => max_jobs,
        Runner::Workers { .. } => 0,
    };
    let jobs = Jobs::new(db.clone(), local_jobs, 10);
    let studies = Studies::start(db.clone(), jobs.clone());
    let n_runs = planned.cells.len();
    let episodes: u64 = planned.cells.iter().map(|c| c.run.episodes_total as u64).sum();
    let who = match &runner {
        Runner::InProcess { .. } => format!("{max_jobs} job(s) at once in this process"),
        Runner::Workers { n, pin, url } => format!(
            "{n} worker process(es) of one job each{} on {url}",
            if *pin { ", worker k pinned to core k" } else { "" }
        ),
    };
    println!("landing-lab bench study: {n_runs} runs ({episodes} training episodes), {who}");
    let t0 = Instant::now();
    let id = studies.create(planned).await?;
    let mut workers = match &runner {
        Runner::InProcess { .. } => Vec::new(),
        Runner::Workers { n, pin, url } => spawn_workers(*n, *pin, url)?,
    };
    wait_until_ended(&db, &[id], Duration::from_millis(200)).await;
    let wall_s = t0.elapsed().as_secs_f64();
    for w in &mut workers {
        let _ = std::process::Command::new("kill").args(["-TERM", &w.id().to_string()]).status();
    }
    for w in &mut workers {
        let _ = w.wait();
    }
    let (train_s, test_s) = db.study_job_seconds(id).await?;
    let t_report = Instant::now();
    let study = db.get_study(id).await?.context("the study vanished")?;
    let report = study_report(&db, &study).await?;
    let report_s = t_report.elapsed().as_secs_f64();
    let slots_s = wall_s * max_jobs as f64;
    println!(
        "wall time            {wall_s:>9.1} s  ({:.1} runs per minute)",
        60.0 * n_runs as f64 / wall_s
    );
    println!(
        "training (sum)       {train_s:>9.1} job-s  ({:.2} s per run, {:.1} ms per episode)",
        train_s / n_runs.max(1) as f64,
        1e3 * train_s / episodes.max(1) as f64
    );
    println!("testing (sum)        {test_s:>9.1} job-s");
    println!(
        "job slots idle       {:>9.1} job-s  ({:.0} % of {slots_s:.1})",
        (slots_s - train_s - test_s).max(0.0),
        100.0 * (slots_s - train_s - test_s).max(0.0) / slots_s
    );
    println!("report               {:>9.3} s  ({} groups)", report_s, report.groups.len());
    println!(
        "cells                {} tested, {} failed of {}",
        study.cells_tested, study.cells_failed, study.cells_total
    );
    if let Runner::Workers { .. } = runner {
        db.delete_study(id, true).await?;
    }
    db.close().await;
    Ok(())
}

/// `n` workers of one job each on `url`, worker k on core k with `pin`.
fn spawn_workers(
    n: usize,
    pin: bool,
    url: &DatabaseUrl,
) -> anyhow::Result<Vec<std::process::Child>> {
    let exe = std::env::current_exe()?;
    (0..n)
        .map(|k| {
            let mut cmd = if pin {
                let mut c = std::process::Command::new("taskset");
                c.args(["-c", &k.to_string()]).arg(&exe);
                c
            } else {
                std::process::Command::new(&exe)
            };
            cmd.args(["worker", "--max-jobs", "1", "--poll-s", "0.2", "--name"])
                .arg(format!("bench-w{k}"))
                .env("LANDING_LAB_DATABASE", url.connect_url())
                .env("RUST_LOG", "warn")
                .stdout(std::process::Stdio::null())
                .spawn()
                .with_context(|| format!("cannot start worker {k}"))
        })
        .collect()
}
