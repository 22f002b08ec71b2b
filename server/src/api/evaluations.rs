//! Evaluations of a run's policy checkpoints with the VI-C test protocol.

use axum::extract::State;
use axum::http::StatusCode;
use axum::response::IntoResponse;
use axum::Json;
use landing_db::{CheckpointKind, EvaluationRow, RecordingSummary};
use serde::{Deserialize, Serialize};
use utoipa::ToSchema;

use super::error::{invalid, ApiError, ApiResult, ErrorBody};
use super::extract::{ApiJson, ApiPath};
use super::runs::find_run;
use crate::app::AppState;
use crate::policy_test::{self, PerceptionName, SuiteName, TestPlan};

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
    #[schema(schema_with = super::schemas::optional_seed)]
    pub seed: Option<u64>,
    /// A policy checkpoint of this run (default: the latest).
    #[schema(minimum = 1)]
    pub checkpoint_id: Option<i64>,
}

#[utoipa::path(post, path = "/api/runs/{id}/evaluations", params(("id" = i64, Path, minimum = 1, maximum = 9223372036854775807_i64)), request_body = StartEvaluation, tag = "evaluations",
    responses((status = 202, body = EvaluationRow), (status = 404, body = ErrorBody), (status = 409, body = ErrorBody), (status = 422, body = ErrorBody)))]
pub async fn start_evaluation(
    State(s): State<AppState>,
    ApiPath(id): ApiPath<i64>,
    ApiJson(req): ApiJson<StartEvaluation>,
) -> ApiResult<impl IntoResponse> {
    let run = find_run(&s, id).await?;
    let plan =
        TestPlan::validate("", req.suite, req.speeds_mps, req.trials, req.seed, req.perception)?;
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
    let eval_id = policy_test::launch(&s.db, &s.jobs, &run, &meta, bytes, &plan).await?;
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
