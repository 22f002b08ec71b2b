//! Studies: many runs launched, tested and reported as one object.
//!
//! A study's runs are ordinary runs, trained by the job runner like any other (so they
//! are shown live, survive a restart and resume from their last trainer state). What
//! the study adds is [`Studies::advance`]: when a cell's run has completed, it queues
//! the test of its policy; when every cell has ended, it marks the study completed. It
//! runs whenever a job ends ([`Jobs::subscribe_ended`]) and at start-up, and it is
//! idempotent, so nothing is lost when the server stops between two steps: an
//! evaluation the stop interrupted is queued again.

pub mod plan;
pub mod report;

use std::sync::Arc;
use std::time::Duration;

use landing_db::{CheckpointKind, Db, RunStatus, StudyStatus};
use tokio::sync::{broadcast, Mutex};

use crate::jobs::Jobs;
use crate::policy_test;
use plan::{StudyPlan, StudySpec, TestedPolicy};

#[derive(Clone)]
pub struct Studies(Arc<Inner>);

/// How often a server that runs no jobs itself looks for studies that workers moved on.
const WORKER_POLL: std::time::Duration = std::time::Duration::from_secs(2);

struct Inner {
    db: Db,
    jobs: Jobs,
    /// One advance at a time: two would both queue a cell's test.
    advancing: Mutex<()>,
}

impl Studies {
    /// Starts following the job runner: from now on every ended job moves its study on.
    pub fn start(db: Db, jobs: Jobs) -> Studies {
        let studies = Studies(Arc::new(Inner { db, jobs, advancing: Mutex::new(()) }));
        let mut ended = studies.0.jobs.subscribe_ended();
        let s = studies.clone();
        tokio::spawn(async move {
            loop {
                match ended.recv().await {
                    Ok(run_id) => match s.0.db.study_of_run(run_id).await {
                        Ok(Some(study_id)) => s.advance_logged(study_id).await,
                        Ok(None) => {}
                        Err(e) => tracing::error!("run {run_id}: cannot look up its study: {e}"),
                    },
                    Err(broadcast::error::RecvError::Lagged(_)) => s.advance_all().await,
                    Err(broadcast::error::RecvError::Closed) => break,
                }
            }
        });
        if !studies.0.jobs.runs_here() {
            // Workers elsewhere run the jobs: their ends are seen in the store only.
            let s = studies.clone();
            tokio::spawn(async move {
                let mut tick = tokio::time::interval(WORKER_POLL);
                loop {
                    tick.tick().await;
                    s.advance_all().await;
                }
            });
        }
        studies
    }

    /// Stores a planned study with its runs and queues them; the study's id.
    pub async fn create(&self, plan: StudyPlan) -> anyhow::Result<i64> {
        let spec_json = serde_json::to_string(&plan.spec)?;
        let (study_id, run_ids) =
            self.0.db.insert_study(&plan.spec.name, &spec_json, &plan.cells).await?;
        for (cfg, run_id) in plan.configs.into_iter().zip(&run_ids) {
            self.0.jobs.submit_training(*run_id, cfg, None);
        }
        tracing::info!("study {study_id}: {} runs queued", run_ids.len());
        Ok(study_id)
    }

    /// Moves every running study on (at start-up, and when ended jobs were missed).
    pub async fn advance_all(&self) {
        match self.0.db.studies_with_status(StudyStatus::Running).await {
            Ok(ids) => {
                for id in ids {
                    self.advance_logged(id).await;
                }
            }
            Err(e) => tracing::error!("cannot list the running studies: {e}"),
        }
    }

    async fn advance_logged(&self, study_id: i64) {
        if let Err(e) = self.advance(study_id).await {
            tracing::error!("study {study_id}: {e:#}");
        }
    }

    /// Queues the test of every trained, untested cell (again where a stop interrupted
    /// it), and completes the study once every cell has ended.
    pub async fn advance(&self, study_id: i64) -> anyhow::Result<()> {
        let _one_at_a_time = self.0.advancing.lock().await;
        let db = &self.0.db;
        let Some(study) = db.get_study(study_id).await? else { return Ok(()) };
        if study.status != StudyStatus::Running {
            return Ok(());
        }
        let spec: StudySpec = serde_json::from_value(study.spec)?;
        let test = spec.test_plan().map_err(|e| anyhow::anyhow!("stored tests: {e}"))?;
        for cell in db.study_cells(study_id).await? {
            let (Some(run_id), Some(RunStatus::Completed)) = (cell.run_id, cell.run_status) else {
                continue;
            };
            if cell.evaluation_status.is_some_and(|s| s != RunStatus::Interrupted) {
                continue;
            }
            let Some(run) = db.get_run(run_id).await? else { continue };
            let best = match spec.tested_policy() {
                TestedPolicy::Best => match db.validation_policy(run_id).await? {
                    Some(meta) => db.get_checkpoint(meta.id).await?,
                    None => None,
                },
                TestedPolicy::Last => None,
            };
            let checkpoint = match best {
                Some(c) => Some(c),
                None => db.latest_checkpoint(run_id, CheckpointKind::Policy).await?,
            };
            let eval_id = match checkpoint {
                Some((meta, bytes)) => {
                    policy_test::launch(db, &self.0.jobs, &run, &meta, bytes, &test)
                        .await
                        .map_err(|e| anyhow::anyhow!("cell {}: {e}", cell.cell_idx))?
                }
                None => {
                    // Cannot happen for a completed run (its last episode is checkpointed);
                    // a failed test ends the cell rather than leaving the study waiting.
                    let id = db.insert_evaluation(Some(run_id), None, "{}").await?;
                    db.set_evaluation_status(
                        id,
                        RunStatus::Failed,
                        None,
                        Some("the run has no policy checkpoint to test"),
                    )
                    .await?;
                    id
                }
            };
            db.set_cell_evaluation(study_id, cell.cell_idx, eval_id).await?;
        }
        let cells = db.study_cells(study_id).await?;
        if cells.iter().all(|c| c.has_ended())
            && db.finish_study(study_id, StudyStatus::Completed).await?
        {
            tracing::info!("study {study_id} completed");
        }
        Ok(())
    }

    /// Cancels a running study's unfinished runs and ends it; false if it was not running.
    pub async fn cancel(&self, study_id: i64) -> anyhow::Result<bool> {
        let _one_at_a_time = self.0.advancing.lock().await;
        let db = &self.0.db;
        if !db.finish_study(study_id, StudyStatus::Cancelled).await? {
            return Ok(false);
        }
        for cell in db.study_cells(study_id).await? {
            let (Some(run_id), Some(status)) = (cell.run_id, cell.run_status) else { continue };
            if status.is_final() {
                continue;
            }
            self.0.jobs.cancel_run(run_id, status).await?;
        }
        Ok(true)
    }
}

/// Resolves once none of the studies `ids` is running any more (looked at every `poll`).
pub async fn wait_until_ended(db: &Db, ids: &[i64], poll: Duration) {
    loop {
        let mut running = false;
        for &id in ids {
            match db.get_study(id).await {
                Ok(Some(s)) if s.status == StudyStatus::Running => running = true,
                Ok(_) => {}
                Err(e) => {
                    tracing::warn!("study {id}: {e}");
                    running = true;
                }
            }
        }
        if !running {
            return;
        }
        tokio::time::sleep(poll).await;
    }
}
