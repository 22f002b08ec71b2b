//! Testing a stored policy with the VI-C protocol: what a test asks for, validated
//! ([`TestPlan`]), and how it is queued as an evaluation job ([`launch`]). Shared by
//! `POST /api/runs/{id}/evaluations` and the studies, which test every run they train.

use landing_db::{CheckpointMeta, CheckpointSource, Db, RunRow};
use landing_learn::TrainConfig;
use landing_sim::evaluate::{EvalSettings, Suite, TestConditions};
use landing_sim::perception::PerceptionMode;
use landing_sim::suites::PAPER_SPEEDS_MPS;
use serde::{Deserialize, Serialize};
use utoipa::ToSchema;

use crate::api::error::{invalid, ApiError, ApiResult};
use crate::jobs::{EvaluationJob, Jobs};

/// A named benchmark suite (`landing_sim::suites::Suite`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Deserialize, Serialize, ToSchema)]
#[serde(rename_all = "snake_case")]
pub enum SuiteName {
    /// VI-C's four constant speeds.
    Paper,
    /// Turning, weaving, stop-and-go, 1.5 m/s, reversing, strong gusts, 150 ms latency.
    Hard,
}

impl From<SuiteName> for Suite {
    fn from(s: SuiteName) -> Self {
        match s {
            SuiteName::Paper => Suite::Paper,
            SuiteName::Hard => Suite::Hard,
        }
    }
}

/// Where the controller's state comes from (`landing_sim::perception::PerceptionMode`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Deserialize, Serialize, ToSchema)]
#[serde(rename_all = "kebab-case")]
pub enum PerceptionName {
    /// The simulator's exact relative state.
    GroundTruth,
    /// The camera and the Landing Vision System (detector, depth, velocity estimator).
    Vision,
}

impl From<PerceptionName> for PerceptionMode {
    fn from(p: PerceptionName) -> Self {
        match p {
            PerceptionName::GroundTruth => PerceptionMode::GroundTruth,
            PerceptionName::Vision => PerceptionMode::Vision,
        }
    }
}

/// A validated test: the conditions, trials per condition, the seed, and the perception
/// (None: the run's own).
#[derive(Clone, Debug, PartialEq)]
pub struct TestPlan {
    pub suite: Option<SuiteName>,
    /// The constant speeds when no suite is named.
    pub speeds_mps: Vec<f32>,
    pub trials: u32,
    pub seed: u64,
    pub perception: Option<PerceptionName>,
}

impl TestPlan {
    /// Checks a test request's fields; `prefix` names them in errors (`tests.` in a study).
    pub fn validate(
        prefix: &str,
        suite: Option<SuiteName>,
        speeds_mps: Option<Vec<f32>>,
        trials: Option<u32>,
        seed: Option<u64>,
        perception: Option<PerceptionName>,
    ) -> ApiResult<TestPlan> {
        if suite.is_some() && speeds_mps.is_some() {
            return Err(invalid(format!("{prefix}suite"), "give a suite or speeds_mps, not both"));
        }
        let speeds = speeds_mps.unwrap_or_else(|| PAPER_SPEEDS_MPS.to_vec());
        if speeds.is_empty() || speeds.len() > 20 {
            return Err(invalid(format!("{prefix}speeds_mps"), "give 1 to 20 speeds"));
        }
        for (i, v) in speeds.iter().enumerate() {
            if !v.is_finite() || !(0.0..=5.0).contains(v) {
                return Err(invalid(
                    format!("{prefix}speeds_mps[{i}]"),
                    format!("must be within [0, 5] m/s, got {v}"),
                ));
            }
        }
        let trials = trials.unwrap_or(100);
        if !(1..=1000).contains(&trials) {
            return Err(invalid(
                format!("{prefix}trials"),
                format!("must be within [1, 1000], got {trials}"),
            ));
        }
        Ok(TestPlan { suite, speeds_mps: speeds, trials, seed: seed.unwrap_or(0), perception })
    }

    fn conditions(&self) -> TestConditions {
        match self.suite {
            Some(suite) => TestConditions::Suite(suite.into()),
            None => TestConditions::Speeds(self.speeds_mps.clone()),
        }
    }
}

/// An evaluation's `settings` as stored. Serialised from the types straight to text: through
/// `serde_json::Value` each f32 would be widened (0.2 stored as 0.20000000298023224).
#[derive(Serialize)]
struct StoredSettings<'a> {
    perception: PerceptionMode,
    trained_perception: PerceptionMode,
    suite: Option<SuiteName>,
    speeds_mps: Option<&'a [f32]>,
    trials: u32,
    seed: u64,
    checkpoint_id: i64,
    checkpoint_episode: u32,
    checkpoint_source: CheckpointSource,
}

/// Stores a queued evaluation of `run`'s policy checkpoint `meta` (its bytes `checkpoint`)
/// and submits its job; the evaluation's id.
pub async fn launch(
    db: &Db,
    jobs: &Jobs,
    run: &RunRow,
    meta: &CheckpointMeta,
    checkpoint: Vec<u8>,
    plan: &TestPlan,
) -> ApiResult<i64> {
    let cfg = TrainConfig::from_stored(run.config.clone())
        .map_err(|e| ApiError::Internal(anyhow::anyhow!("run {}'s stored config: {e}", run.id)))?;
    let perception = plan.perception.map_or(cfg.perception, PerceptionMode::from);
    let settings = StoredSettings {
        perception,
        trained_perception: cfg.perception,
        suite: plan.suite,
        speeds_mps: plan.suite.is_none().then_some(&plan.speeds_mps),
        trials: plan.trials,
        seed: plan.seed,
        checkpoint_id: meta.id,
        checkpoint_episode: meta.episode_idx,
        checkpoint_source: meta.source,
    };
    let settings_json = serde_json::to_string(&settings)
        .map_err(|e| ApiError::Internal(anyhow::anyhow!("evaluation settings: {e}")))?;
    let eval_id = db.insert_evaluation(Some(run.id), Some(meta.id), &settings_json).await?;
    let settings =
        EvalSettings { conditions: plan.conditions(), trials: plan.trials, seed: plan.seed };
    let label = format!("{} (run {}, episode {})", run.algo, run.id, meta.episode_idx);
    jobs.submit_evaluation(evaluation_job(
        eval_id, run.id, &cfg, meta.id, checkpoint, perception, settings, label,
    ));
    Ok(eval_id)
}

#[allow(clippy::too_many_arguments)]
fn evaluation_job(
    evaluation_id: i64,
    run_id: i64,
    cfg: &TrainConfig,
    checkpoint_id: i64,
    checkpoint: Vec<u8>,
    perception: PerceptionMode,
    settings: EvalSettings,
    label: String,
) -> EvaluationJob {
    EvaluationJob {
        evaluation_id,
        run_id,
        checkpoint_id,
        base: cfg.sim_config(),
        perception,
        trained_perception: cfg.perception,
        vision: cfg.vision.clone(),
        checkpoint,
        settings,
        label,
    }
}

/// [`StoredSettings`] read back: what a worker needs to run a queued evaluation.
#[derive(Deserialize)]
struct StoredSettingsRead {
    perception: PerceptionMode,
    suite: Option<SuiteName>,
    speeds_mps: Option<Vec<f32>>,
    trials: u32,
    seed: u64,
    checkpoint_id: i64,
    checkpoint_episode: u32,
}

/// The job of a stored evaluation, rebuilt from its row (as a worker claims it): `None`
/// when its run, or the policy checkpoint it tests, is gone.
pub async fn stored_evaluation_job(
    db: &Db,
    evaluation_id: i64,
) -> anyhow::Result<Option<EvaluationJob>> {
    use anyhow::Context;
    let Some(row) = db.get_evaluation(evaluation_id).await? else { return Ok(None) };
    let Some(run_id) = row.run_id else { return Ok(None) };
    let Some(run) = db.get_run(run_id).await? else { return Ok(None) };
    let stored: StoredSettingsRead = serde_json::from_value(row.settings)
        .with_context(|| format!("evaluation {evaluation_id}'s stored settings"))?;
    let Some((meta, checkpoint)) = db.get_checkpoint(stored.checkpoint_id).await? else {
        return Ok(None);
    };
    let cfg = TrainConfig::from_stored(run.config.clone())
        .map_err(|e| anyhow::anyhow!("run {run_id}'s stored config: {e}"))?;
    let conditions = match stored.suite {
        Some(suite) => TestConditions::Suite(suite.into()),
        None => {
            TestConditions::Speeds(stored.speeds_mps.unwrap_or_else(|| PAPER_SPEEDS_MPS.to_vec()))
        }
    };
    let settings = EvalSettings { conditions, trials: stored.trials, seed: stored.seed };
    let label = format!("{} (run {}, episode {})", run.algo, run.id, stored.checkpoint_episode);
    Ok(Some(evaluation_job(
        evaluation_id,
        run.id,
        &cfg,
        meta.id,
        checkpoint,
        stored.perception,
        settings,
        label,
    )))
}
