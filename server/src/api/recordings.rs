//! Recorded episodes (replay links) and advised episodes from web users.
//! The server never trusts a state or reward sent by a browser: it replays the
//! action log with the native simulator, rejects the episode if the replay does
//! not reproduce the reported final-state hash (without saying which hash it
//! got), and derives everything else. Advice is checked by `landing_learn::advice`
//! against the run's own simulator config and policy checkpoint.

use axum::extract::State;
use axum::http::StatusCode;
use axum::response::IntoResponse;
use axum::Json;
use landing_db::{CheckpointKind, NewRecording, RecordingId, RecordingKind, RecordingRow};
use landing_learn::advice::{self, AdviceError, AdviceSubmission};
use landing_learn::TrainConfig;
use landing_sim::replay::Replay;
use landing_sim::{SimConfig, StateHash};
use serde::{Deserialize, Serialize};
use utoipa::ToSchema;

use super::error::{invalid, ApiError, ApiResult, ErrorBody};
use super::extract::{ApiJson, ApiPath};
use super::runs::find_run;
use crate::app::AppState;
use crate::ids::new_recording_id as new_id;

use super::schemas::MAX_ACTIONS;

/// The kinds of recording a client may store (training and advised episodes are
/// recorded by the server itself).
#[derive(Clone, Copy, Debug, Deserialize, ToSchema)]
#[serde(rename_all = "snake_case")]
pub enum ClientRecordingKind {
    /// Flown in the browser.
    Live,
    Evaluation,
}

impl From<ClientRecordingKind> for RecordingKind {
    fn from(kind: ClientRecordingKind) -> Self {
        match kind {
            ClientRecordingKind::Live => RecordingKind::Live,
            ClientRecordingKind::Evaluation => RecordingKind::Evaluation,
        }
    }
}

/// An episode as recorded by a client: enough to re-simulate it exactly.
#[derive(Debug, Deserialize, ToSchema)]
#[serde(deny_unknown_fields)]
pub struct NewRecordingRequest {
    pub kind: ClientRecordingKind,
    /// The simulator config (landing-sim's SimConfig); missing fields take their defaults.
    #[schema(value_type = Object)]
    pub config: SimConfig,
    pub seed: u64,
    /// (vx, vy, vz) per control step in m/s, as given to the simulator.
    #[schema(schema_with = super::schemas::action_log)]
    pub actions: Vec<[f32; 3]>,
    /// The state hash the client saw after the last step: 16 lowercase hex digits.
    #[schema(schema_with = super::schemas::state_hash)]
    pub final_state_hash: StateHash,
    /// The run whose policy flew, if any.
    #[schema(minimum = 1)]
    pub run_id: Option<i64>,
    #[schema(minimum = 1)]
    pub policy_checkpoint_id: Option<i64>,
}

#[derive(Debug, Serialize, ToSchema)]
pub struct RecordingCreated {
    #[schema(value_type = String)]
    pub id: RecordingId,
    pub url: String,
    pub outcome: Option<String>,
    pub steps: usize,
}

/// The action log's length and values (its hash was checked when the body was parsed).
fn check_log(actions: &[[f32; 3]]) -> ApiResult<()> {
    if actions.is_empty() || actions.len() > MAX_ACTIONS {
        return Err(invalid("actions", format!("give 1 to {MAX_ACTIONS} actions")));
    }
    if let Some(i) = actions.iter().position(|a| a.iter().any(|x| !x.is_finite())) {
        return Err(invalid(format!("actions[{i}]"), "must be finite numbers"));
    }
    Ok(())
}

/// Replays on a blocking thread (a long episode is ~10 ms of CPU), bounded in cost
/// and stopped when the request ends.
async fn replay_checked(
    config: SimConfig,
    seed: u64,
    actions: Vec<[f32; 3]>,
    hash: StateHash,
) -> ApiResult<Replay> {
    super::replay::replay_bounded(config, seed, actions, hash).await
}

#[utoipa::path(post, path = "/api/recordings", request_body = NewRecordingRequest, tag = "recordings",
    responses((status = 201, body = RecordingCreated), (status = 404, body = ErrorBody, description = "`run_id` or `policy_checkpoint_id` names nothing stored"), (status = 422, body = ErrorBody)))]
pub async fn create_recording(
    State(s): State<AppState>,
    ApiJson(req): ApiJson<NewRecordingRequest>,
) -> ApiResult<impl IntoResponse> {
    check_log(&req.actions)?;
    if let Some(run_id) = req.run_id {
        find_run(&s, run_id).await?;
    }
    let config_json =
        serde_json::to_string(&req.config).map_err(|e| ApiError::Internal(e.into()))?;
    let actions_json =
        serde_json::to_string(&req.actions).map_err(|e| ApiError::Internal(e.into()))?;
    let r = replay_checked(req.config, req.seed, req.actions, req.final_state_hash).await?;
    let id = new_id();
    let outcome = r.outcome.map(|o| o.as_str().to_string());
    s.db.insert_recording(&NewRecording {
        id: id.clone(),
        run_id: req.run_id,
        kind: req.kind.into(),
        seed: req.seed,
        sim_config_json: config_json,
        policy_checkpoint_id: req.policy_checkpoint_id,
        actions_json,
        final_state_hash: req.final_state_hash.to_string(),
        outcome: outcome.clone(),
        episode_idx: None,
        evaluation_id: None,
    })
    .await?;
    Ok((
        StatusCode::CREATED,
        Json(RecordingCreated { url: format!("/replay/{id}"), id, outcome, steps: r.steps.len() }),
    ))
}

#[utoipa::path(get, path = "/api/recordings/{id}", params(("id" = String, Path, pattern = "^[0-9a-f]{24}$", description = "24 lowercase hex digits")), tag = "recordings",
    responses((status = 200, body = RecordingRow), (status = 404, body = ErrorBody), (status = 422, body = ErrorBody, description = "Not a recording id")))]
pub async fn get_recording(
    State(s): State<AppState>,
    ApiPath(id): ApiPath<String>,
) -> ApiResult<Json<RecordingRow>> {
    let id = RecordingId::parse(&id).map_err(|e| invalid("id", e.to_string()))?;
    s.db.get_recording(&id)
        .await?
        .map(Json)
        .ok_or_else(|| ApiError::NotFound(format!("recording {id}")))
}

/// An episode flown in the browser with a run's policy while a user gave advice.
#[derive(Debug, Deserialize, ToSchema)]
#[serde(deny_unknown_fields)]
pub struct AdvisedEpisode {
    /// The episode's seed (any u64).
    pub seed: u64,
    /// Optional: the simulator config the browser flew. The server always replays under the
    /// run's own stored simulator config; a config sent here must equal it (missing fields
    /// take landing-sim's defaults before the comparison) or the episode is refused.
    #[schema(value_type = Option<Object>)]
    pub config: Option<SimConfig>,
    /// The policy checkpoint of this run the browser flew.
    #[schema(minimum = 1)]
    pub policy_checkpoint_id: i64,
    /// Executed (vx, vy, vz) per step in m/s: the policy's command, or the smoothed advice
    /// where `advised`. On a step not advised it must be the checkpoint's own command (within
    /// `landing_learn::POLICY_ACTION_TOLERANCE_MPS`, 1e-4 m/s per component).
    #[schema(schema_with = super::schemas::action_log)]
    pub actions: Vec<[f32; 3]>,
    /// Per step: whether advice replaced the policy's action (one flag per action).
    #[schema(min_items = 1, max_items = 20000)]
    pub advised: Vec<bool>,
    /// The state hash after the last step (16 lowercase hex digits); the native replay must
    /// end in it.
    #[schema(schema_with = super::schemas::state_hash)]
    pub final_state_hash: StateHash,
}

#[derive(Debug, Serialize, ToSchema)]
pub struct AdviceAccepted {
    #[schema(value_type = String)]
    pub recording_id: RecordingId,
    pub advised_steps: u32,
    pub transitions: usize,
    /// Advised episodes this run has received so far.
    pub accepted_episodes: u64,
}

#[utoipa::path(post, path = "/api/runs/{id}/advice", params(("id" = i64, Path, minimum = 1, maximum = 9223372036854775807_i64)), request_body = AdvisedEpisode, tag = "recordings",
    responses((status = 202, body = AdviceAccepted), (status = 404, body = ErrorBody), (status = 409, body = ErrorBody), (status = 422, body = ErrorBody)))]
pub async fn submit_advice(
    State(s): State<AppState>,
    ApiPath(run_id): ApiPath<i64>,
    ApiJson(req): ApiJson<AdvisedEpisode>,
) -> ApiResult<impl IntoResponse> {
    let run = find_run(&s, run_id).await?;
    if !run.accepts_web_advice {
        return Err(ApiError::Conflict(format!("run {run_id} does not accept web advice")));
    }
    if run.status.is_final() {
        return Err(ApiError::Conflict(format!(
            "run {run_id} is {}; advice can only go to a queued or running run",
            run.status.as_str()
        )));
    }
    check_log(&req.actions)?;
    if req.advised.len() != req.actions.len() {
        return Err(invalid("advised", "needs one flag per action"));
    }
    let cfg = TrainConfig::from_stored(run.config.clone())
        .map_err(|e| ApiError::Internal(anyhow::anyhow!("run {}'s stored config: {e}", run.id)))?;
    let checkpoint = match s.db.get_checkpoint(req.policy_checkpoint_id).await? {
        Some((m, bytes)) if m.run_id == run_id && m.kind == CheckpointKind::Policy => bytes,
        _ => {
            return Err(invalid(
                "policy_checkpoint_id",
                format!("run {run_id} has no policy checkpoint {}", req.policy_checkpoint_id),
            ))
        }
    };
    let sim = cfg.sim_config();
    let (verified, req) = tokio::task::spawn_blocking(move || {
        let submission = AdviceSubmission {
            seed: req.seed,
            config: req.config.as_ref(),
            actions: &req.actions,
            advised: &req.advised,
            final_state_hash: req.final_state_hash,
        };
        (advice::verify(&cfg, &checkpoint, &submission), req)
    })
    .await
    .map_err(|e| ApiError::Internal(e.into()))?;
    let verified = match verified {
        Ok(v) => v,
        Err(AdviceError::RunConfig(e)) => {
            return Err(ApiError::Internal(anyhow::anyhow!("run {run_id}'s stored config: {e}")))
        }
        Err(e) => {
            let e = invalid(e.field(), e.to_string());
            s.db.insert_advice(run_id, None, 0, false, Some(&e.to_string()), None).await?;
            return Err(e);
        }
    };
    tracing::debug!(
        run_id,
        max_policy_deviation_mps = verified.max_policy_deviation_mps,
        "advised episode verified"
    );
    let recording_id = new_id();
    s.db.insert_recording(&NewRecording {
        id: recording_id.clone(),
        run_id: Some(run_id),
        kind: RecordingKind::Advised,
        seed: req.seed,
        sim_config_json: serde_json::to_string(&sim).map_err(|e| ApiError::Internal(e.into()))?,
        policy_checkpoint_id: Some(req.policy_checkpoint_id),
        actions_json: serde_json::to_string(&req.actions)
            .map_err(|e| ApiError::Internal(e.into()))?,
        final_state_hash: req.final_state_hash.to_string(),
        outcome: Some(verified.outcome.as_str().to_string()),
        episode_idx: None,
        evaluation_id: None,
    })
    .await?;
    let ts = verified.transitions;
    let transitions_json = serde_json::to_string(&ts).map_err(|e| ApiError::Internal(e.into()))?;
    let advice_id =
        s.db.insert_advice(
            run_id,
            Some(&recording_id),
            verified.advised_steps,
            true,
            None,
            Some(&transitions_json),
        )
        .await?;
    let n = ts.len();
    s.jobs.push_advice(run_id, advice_id, ts);
    let (accepted_episodes, _) = s.db.advice_counts(run_id).await?;
    Ok((
        StatusCode::ACCEPTED,
        Json(AdviceAccepted {
            recording_id,
            advised_steps: verified.advised_steps,
            transitions: n,
            accepted_episodes,
        }),
    ))
}

#[derive(Debug, Serialize, ToSchema)]
pub struct AdviceCounts {
    pub accepted_episodes: u64,
    pub rejected_episodes: u64,
    /// Accepted episodes the trainer has not taken in yet (it does before its next episode).
    pub pending_episodes: u64,
}

#[utoipa::path(get, path = "/api/runs/{id}/advice", params(("id" = i64, Path, minimum = 1, maximum = 9223372036854775807_i64)), tag = "recordings",
    responses((status = 200, body = AdviceCounts), (status = 404, body = ErrorBody)))]
pub async fn advice_counts(
    State(s): State<AppState>,
    ApiPath(run_id): ApiPath<i64>,
) -> ApiResult<Json<AdviceCounts>> {
    find_run(&s, run_id).await?;
    let (accepted_episodes, rejected_episodes) = s.db.advice_counts(run_id).await?;
    let pending_episodes = s.db.advice_pending(run_id).await?;
    Ok(Json(AdviceCounts { accepted_episodes, rejected_episodes, pending_episodes }))
}
