//! `landing-lab bench study`: a study driven by the server's job runner and study
//! supervisor (no HTTP) on a throwaway database, timed from launch to its last test.
//! The split comes from the stored timestamps: each run's training (started to
//! finished), each test (started to finished), and the job slots' time left idle (the
//! supervisor's and the store's own time, and slots waiting for the last runs).

use std::time::{Duration, Instant};

use anyhow::Context;
use landing_db::Db;

use crate::jobs::Jobs;
use crate::studies::plan::{plan, CreateStudy};
use crate::studies::report::study_report;
use crate::studies::{wait_until_ended, Studies};

pub fn run(req: serde_json::Value, max_jobs: usize) -> anyhow::Result<()> {
    if cfg!(debug_assertions) {
        eprintln!("warning: debug assertions on; `cargo run --release --bin landing-lab -- bench study` gives the figures to report");
    }
    let req: CreateStudy = serde_json::from_value(req).context("the study's options")?;
    let planned = plan(req).map_err(|e| anyhow::anyhow!("{e}"))?;
    let dir = std::env::temp_dir().join(format!("landing-lab-bench-study-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let rt = tokio::runtime::Builder::new_multi_thread().enable_all().build()?;
    let result = rt.block_on(bench(planned, &dir, max_jobs.max(1)));
    let _ = std::fs::remove_dir_all(&dir);
    result
}

async fn bench(
    planned: crate::studies::plan::StudyPlan,
    dir: &std::path::Path,
    max_jobs: usize,
) -> anyhow::Result<()> {
    let db = Db::open(&dir.join("bench.db")).await?;
    let jobs = Jobs::new(db.clone(), max_jobs, 10);
    let studies = Studies::start(db.clone(), jobs.clone());
    let n_runs = planned.cells.len();
    let episodes: u64 = planned.cells.iter().map(|c| c.run.episodes_total as u64).sum();
    println!(
        "landing-lab bench study: {n_runs} runs ({episodes} training episodes), {max_jobs} job(s) at once"
    );
    let t0 = Instant::now();
    let id = studies.create(planned).await?;
    wait_until_ended(&db, &[id], Duration::from_millis(200)).await;
    let wall_s = t0.elapsed().as_secs_f64();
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
    db.close().await;
    Ok(())
}
