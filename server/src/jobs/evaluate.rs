//! Evaluation jobs: the VI-C test protocol on a stored policy checkpoint.

use landing_db::RunStatus;
use landing_learn::PolicyController;
use landing_sim::evaluate::{evaluate, EvalSettings};
use landing_sim::SimConfig;

use super::Jobs;

pub struct EvaluationJob {
    pub evaluation_id: i64,
    pub base: SimConfig,
    pub checkpoint: Vec<u8>,
    pub settings: EvalSettings,
    pub label: String,
}

impl Jobs {
    pub fn submit_evaluation(&self, job: EvaluationJob) {
        let jobs = self.clone();
        tokio::spawn(async move {
            let _permit = match jobs.0.permits.clone().acquire_owned().await {
                Ok(p) => p,
                Err(_) => return,
            };
            let id = job.evaluation_id;
            let db = jobs.db().clone();
            if let Err(e) = db.set_evaluation_status(id, RunStatus::Running, None, None).await {
                tracing::error!("evaluation {id}: {e}");
                return;
            }
            let result = tokio::task::spawn_blocking(move || -> anyhow::Result<String> {
                let mut policy = PolicyController::from_checkpoint(&job.checkpoint)?;
                let report = evaluate(&job.base, &mut policy, &job.label, &job.settings)?;
                Ok(serde_json::to_string(&report)?)
            })
            .await;
            let stored = match result {
                Ok(Ok(report)) => db.set_evaluation_status(id, RunStatus::Completed, Some(&report), None).await,
                Ok(Err(e)) => db.set_evaluation_status(id, RunStatus::Failed, None, Some(&format!("{e:#}"))).await,
                Err(join) => {
                    tracing::error!("evaluation {id} panicked: {join}");
                    db.set_evaluation_status(id, RunStatus::Failed, None, Some("evaluation stopped unexpectedly")).await
                }
            };
            if let Err(e) = stored {
                tracing::error!("evaluation {id}: cannot store the result: {e}");
            }
        });
    }
}
