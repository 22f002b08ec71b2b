//! Evaluations of a run's policy checkpoints with the VI-C test protocol.

use axum::extract::State;
use axum::http::StatusCode;
use axum::response::IntoResponse;
use axum::Json;
use landing_db::{CheckpointKind, CheckpointSource, EvaluationRow, RecordingSummary};
use landing_learn::TrainConfig;
use landing_sim::evaluate::{EvalSettings, Suite, TestConditions};
use landing_sim::perception::PerceptionMode;
use landing_sim::suites::PAPER_SPEEDS_MPS;
use serde::{Deserialize, Serialize};
use utoipa::ToSchema;

use super::error::{invalid, ApiError, ApiResult, ErrorBody};
use super::extract::{ApiJson, ApiPath};
use super::runs::find_run;
use crate::app::AppState;
use crate::jobs::EvaluationJob;

/// A named benchmark suite (`landing_sim::suites::Suite`).
#[derive(Clone, Copy, Debug, Deserialize, Serialize, ToSchema)]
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
#[derive(Clone, Copy, Debug, Deserialize, Serialize, ToSchema)]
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

/// What to evaluate and how.
#[derive(Debug, Deserialize, Serialize, ToSchema)]
#[serde(deny_unknown_fields)]
pub struct StartEvaluation {
    /// A named benchmark suite instead of `speeds_mps`.
    pub suite: Option<SuiteName>,
    /// Where the policy's state comes from in the tests (default: the run's own
    /// perception; another one is allowed and labelled in the report).
    pub perception: Option<PerceptionName>,
    /// Constant UGV test speeds in m/s, 1 to 20 of them within [0, 5] (default 0, 0.2,
    /// 0.5, 1.0).
    #[schema(schema_with = super::schemas::test_speeds)]
    pub speeds_mps: Option<Vec<f32>>,
    /// Episodes per speed, 1 to 1000 (default 100).
    #[schema(minimum = 1, maximum = 1000)]
    pub trials: Option<u32>,
    /// Base seed of the test episodes (default 0).
    pub seed: Option<u64>,
    /// A policy checkpoint of this run (default: the latest).
    #[schema(minimum = 1)]
    pub checkpoint_id: Option<i64>,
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

#[utoipa::path(post, path = "/api/runs/{id}/evaluations", params(("id" = i64, Path, minimum = 1, maximum = 9223372036854775807_i64)), request_body = StartEvaluation, tag = "evaluations",
    responses((status = 202, body = EvaluationRow), (status = 404, body = ErrorBody), (status = 409, body = ErrorBody), (status = 422, body = ErrorBody)))]
pub async fn start_evaluation(
    State(s): State<AppState>,
    ApiPath(id): ApiPath<i64>,
    ApiJson(req): ApiJson<StartEvaluation>,
) -> ApiResult<impl IntoResponse> {
    let run = find_run(&s, id).await?;
    if req.suite.is_some() && req.speeds_mps.is_some() {
        return Err(invalid("suite", "give a suite or speeds_mps, not both"));
    }
    let speeds = req.speeds_mps.clone().unwrap_or_else(|| PAPER_SPEEDS_MPS.to_vec());
    if speeds.is_empty() || speeds.len() > 20 {
        return Err(invalid("speeds_mps", "give 1 to 20 speeds"));
    }
    for (i, v) in speeds.iter().enumerate() {
        if !v.is_finite() || !(0.0..=5.0).contains(v) {
            return Err(invalid(
                format!("speeds_mps[{i}]"),
                format!("must be within [0, 5] m/s, got {v}"),
            ));
        }
    }
    let trials = req.trials.unwrap_or(100);
    if !(1..=1000).contains(&trials) {
        return Err(invalid("trials", format!("must be within [1, 1000], got {trials}")));
    }
    let (meta, bytes) =
        match req.checkpoint_id {
            Some(cid) => match s.db.get_checkpoint(cid).await? {
                Some((m, b)) if m.run_id == id && m.kind == CheckpointKind::Policy => (m, b),
                _ => {
                    return Err(invalid(
                        "checkpoint_id",
                        format!("run {id} has no policy checkpoint {cid}"),
                    ))
                }
            },
            None => s.db.latest_checkpoint(id, CheckpointKind::Policy).await?.ok_or_else(|| {
                ApiError::Conflict(format!("run {id} has no policy checkpoint yet"))
            })?,
        };
    let cfg = TrainConfig::from_stored(run.config.clone())
        .map_err(|e| ApiError::Internal(anyhow::anyhow!("run {}'s stored config: {e}", run.id)))?;
    let conditions = match req.suite {
        Some(suite) => TestConditions::Suite(suite.into()),
        None => TestConditions::Speeds(speeds.clone()),
    };
    let perception = req.perception.map_or(cfg.perception, PerceptionMode::from);
    let settings = StoredSettings {
        perception,
        trained_perception: cfg.perception,
        suite: req.suite,
        speeds_mps: req.suite.is_none().then_some(&speeds),
        trials,
        seed: req.seed.unwrap_or(0),
        checkpoint_id: meta.id,
        checkpoint_episode: meta.episode_idx,
        checkpoint_source: meta.source,
    };
    let settings_json = serde_json::to_string(&settings)
        .map_err(|e| ApiError::Internal(anyhow::anyhow!("evaluation settings: {e}")))?;
    let eval_id = s.db.insert_evaluation(Some(id), Some(meta.id), &settings_json).await?;
    s.jobs.submit_evaluation(EvaluationJob {
        evaluation_id: eval_id,
        run_id: id,
        checkpoint_id: meta.id,
        base: cfg.sim_config(),
        perception,
        trained_perception: cfg.perception,
        vision: cfg.vision.clone(),
        checkpoint: bytes,
        settings: EvalSettings { conditions, trials, seed: req.seed.unwrap_or(0) },
        label: format!("{} (run {id}, episode {})", run.algo, meta.episode_idx),
    });
    let row =
        s.db.get_evaluation(eval_id)
            .await?
            .ok_or_else(|| ApiError::NotFound(format!("evaluation {eval_id}")))?;
    Ok((StatusCode::ACCEPTED, Json(row)))
}

#[utoipa::path(get, path = "/api/evaluations/{id}", params(("id" = i64, Path, minimum = 1, maximum = 9223372036854775807_i64)), tag = "evaluations",
    responses((status = 200, body = EvaluationRow), (status = 404, body = ErrorBody)))]
pub async fn get_evaluation(
    State(s): State<AppState>,
    ApiPath(id): ApiPath<i64>,
) -> ApiResult<Json<EvaluationRow>> {
    s.db.get_evaluation(id)
        .await?
        .map(Json)
        .ok_or_else(|| ApiError::NotFound(format!("evaluation {id}")))
}

#[utoipa::path(get, path = "/api/runs/{id}/evaluations", params(("id" = i64, Path, minimum = 1, maximum = 9223372036854775807_i64)), tag = "evaluations",
    responses((status = 200, body = Vec<EvaluationRow>), (status = 404, body = ErrorBody)))]
pub async fn list_run_evaluations(
    State(s): State<AppState>,
    ApiPath(id): ApiPath<i64>,
) -> ApiResult<Json<Vec<EvaluationRow>>> {
    find_run(&s, id).await?;
    Ok(Json(s.db.list_evaluations(id).await?))
}

#[utoipa::path(get, path = "/api/evaluations/{id}/recordings", params(("id" = i64, Path, minimum = 1, maximum = 9223372036854775807_i64)), tag = "evaluations",
    responses((status = 200, body = Vec<RecordingSummary>), (status = 404, body = ErrorBody)))]
/// Every trial of a completed evaluation as a replay link, in trial order
/// (`episode_idx` = condition index * trials + trial).
pub async fn list_evaluation_recordings(
    State(s): State<AppState>,
    ApiPath(id): ApiPath<i64>,
) -> ApiResult<Json<Vec<RecordingSummary>>> {
    s.db.get_evaluation(id).await?.ok_or_else(|| ApiError::NotFound(format!("evaluation {id}")))?;
    Ok(Json(s.db.list_evaluation_recordings(id).await?))
}
