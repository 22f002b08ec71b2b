//! Evaluation jobs: the VI-C test protocol on a stored policy checkpoint.

use landing_db::{NewRecording, RecordingKind, RunStatus};
use landing_learn::PolicyController;
use landing_sim::evaluate::{evaluate_with, EvalSettings, TrialRecord};
use landing_sim::perception::PerceptionMode;
use landing_sim::SimConfig;
use landing_vision::VisionConfig;

use super::Jobs;
use crate::ids::new_recording_id;

pub struct EvaluationJob {
    pub evaluation_id: i64,
    pub run_id: i64,
    pub checkpoint_id: i64,
    pub base: SimConfig,
    /// What the policy sees in the tests, and what it was trained with (reports say both).
    pub perception: PerceptionMode,
    pub trained_perception: PerceptionMode,
    pub vision: VisionConfig,
    pub checkpoint: Vec<u8>,
    pub settings: EvalSettings,
    pub label: String,
}

impl Jobs {
    /// Queues an evaluation job: its task, or `None` when this process runs no jobs (the
    /// evaluation waits in the store for a worker).
    pub fn submit_evaluation(&self, job: EvaluationJob) -> Option<tokio::task::JoinHandle<()>> {
        if !self.runs_here() {
            return None;
        }
        let jobs = self.clone();
        Some(tokio::spawn(async move {
            let _slot = jobs.0.slots.acquire(super::slots::JobKind::Evaluation).await;
            let id = job.evaluation_id;
            let run_id = job.run_id;
            let db = jobs.db().clone();
            if let Err(e) = db.set_evaluation_status(id, RunStatus::Running, None, None).await {
                tracing::error!("evaluation {id}: {e}");
                return;
            }
            let result = tokio::task::spawn_blocking(
                move || -> anyhow::Result<(String, Vec<NewRecording>)> {
                    let mut policy = PolicyController::from_checkpoint(&job.checkpoint)?;
                    let trials = job.settings.trials;
                    // Every trial becomes a replay link; configs repeat per condition, so they are serialised once each.
                    let mut recordings = Vec::new();
                    let mut config_json: Vec<String> = Vec::new();
                    let mut failure = None;
                    let perception = landing_vision::pipeline::maker(job.perception, &job.vision);
                    let mut report = evaluate_with(
                        &job.base,
                        &mut policy,
                        &job.label,
                        &job.settings,
                        perception.as_ref(),
                        &mut |t: TrialRecord<'_>| {
                            if config_json.len() <= t.condition_idx {
                                match serde_json::to_string(t.config) {
                                    Ok(j) => config_json.push(j),
                                    Err(e) => failure = Some(e),
                                }
                            }
                            let actions_json = match serde_json::to_string(&t.episode.actions_mps) {
                                Ok(j) => j,
                                Err(e) => return failure = Some(e),
                            };
                            recordings.push(NewRecording {
                                id: new_recording_id(),
                                run_id: Some(job.run_id),
                                kind: RecordingKind::Evaluation,
                                seed: t.episode.seed,
                                sim_config_json: config_json.last().cloned().unwrap_or_default(),
                                policy_checkpoint_id: Some(job.checkpoint_id),
                                actions_json,
                                final_state_hash: t.episode.final_state_hash.to_string(),
                                outcome: Some(t.episode.outcome.as_str().to_string()),
                                episode_idx: Some(t.condition_idx as u32 * trials + t.trial),
                                evaluation_id: Some(job.evaluation_id),
                            });
                        },
                    )?;
                    if let Some(e) = failure {
                        return Err(e.into());
                    }
                    report.trained_perception = Some(job.trained_perception);
                    Ok((serde_json::to_string(&report)?, recordings))
                },
            )
            .await;
            let stored = match result {
                Ok(Ok((report, recordings))) => {
                    db.complete_evaluation(id, &report, &recordings).await
                }
                Ok(Err(e)) => {
                    db.set_evaluation_status(id, RunStatus::Failed, None, Some(&format!("{e:#}")))
                        .await
                }
                Err(join) => {
                    tracing::error!("evaluation {id} panicked: {join}");
                    db.set_evaluation_status(
                        id,
                        RunStatus::Failed,
                        None,
                        Some("evaluation stopped unexpectedly"),
                    )
                    .await
                }
            };
            if let Err(e) = stored {
                tracing::error!("evaluation {id}: cannot store the result: {e}");
            }
            jobs.announce_ended(run_id);
        }))
    }
}
