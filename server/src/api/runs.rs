//! Runs: create, list, get, episodes, checkpoints, cancel, resume, delete, live events.

use std::convert::Infallible;

use axum::extract::State;
use axum::http::{header, StatusCode};
use axum::response::sse::{Event, KeepAlive, Sse};
use axum::response::IntoResponse;
use axum::Json;
use landing_db::{
    CheckpointKind, CheckpointMeta, CheckpointSource, EpisodeRow, NewRun, RunErrorKind, RunFilter,
    RunRow, RunStatus, RunUpdate,
};
use landing_learn::{Algo, Scenario, TrainConfig};
use serde::{Deserialize, Serialize};
use tokio_stream::wrappers::ReceiverStream;
use tokio_stream::{Stream, StreamExt};
use utoipa::{IntoParams, ToSchema};

use super::error::{invalid, ApiError, ApiResult, ErrorBody};
use super::extract::{ApiJson, ApiPath, ApiQuery};
use crate::app::AppState;
use crate::jobs::RunEvent;

use super::schemas::{MAX_NAME_LEN, MAX_NOTES_LEN, MAX_SEARCH_LEN, MAX_TAGS, MAX_TAG_LEN};

/// A new training run.
#[derive(Debug, Deserialize, ToSchema)]
#[serde(deny_unknown_fields)]
pub struct CreateRun {
    /// Display name, 1 to 200 characters, not all blank; defaults to
    /// "<algo> scenario <s> seed <n>".
    #[schema(min_length = 1, max_length = 200, pattern = "\\S")]
    pub name: Option<String>,
    /// Up to 20 tags of 1 to 64 printable characters.
    #[serde(default)]
    #[schema(schema_with = super::schemas::tags)]
    pub tags: Vec<String>,
    /// Whether advised episodes from web users may be fed to this run.
    #[serde(default)]
    pub accepts_web_advice: bool,
    /// The training configuration (landing-learn's TrainConfig): `algo` (td3,
    /// td3-acoach, mctd3, lcs), `scenario` (a, b), `episodes`, `seed`, and optional
    /// `observation`, `action_frame` (world, platform), `sim`, `td3`, `mctd3`, `acoach`,
    /// `validation` sections. Missing fields take their defaults.
    #[schema(schema_with = super::schemas::user_config)]
    #[serde(default)]
    pub config: serde_json::Value,
}

/// A config error as the API names it: the field inside the request's `config`.
fn config_error(e: landing_learn::ConfigError) -> ApiError {
    let field = if e.field.is_empty() { "config".into() } else { format!("config.{}", e.field) };
    invalid(field, e.message)
}

/// A run's name: 1 to [`MAX_NAME_LEN`] characters, not all blank.
fn check_name(name: &str) -> ApiResult<()> {
    if name.trim().is_empty() || name.chars().count() > MAX_NAME_LEN {
        return Err(invalid(
            "name",
            format!("must be 1 to {MAX_NAME_LEN} characters, not all blank"),
        ));
    }
    Ok(())
}

/// A run's tags: at most [`MAX_TAGS`], each 1 to [`MAX_TAG_LEN`] printable characters.
fn check_tags(tags: &[String]) -> ApiResult<()> {
    if tags.len() > MAX_TAGS {
        return Err(invalid("tags", format!("at most {MAX_TAGS} tags")));
    }
    for (i, t) in tags.iter().enumerate() {
        if t.is_empty() || t.chars().count() > MAX_TAG_LEN || t.chars().any(|c| c.is_control()) {
            return Err(invalid(
                format!("tags[{i}]"),
                format!("must be 1 to {MAX_TAG_LEN} printable characters"),
            ));
        }
    }
    Ok(())
}

/// Parses and validates a run request into what is stored.
pub fn validate_create(req: CreateRun) -> ApiResult<(NewRun, TrainConfig)> {
    let cfg = crate::user_config::parse(req.config, None).map_err(config_error)?;
    cfg.validate().map_err(config_error)?;
    // Stored in full: the browser flies the run's own simulator, and later defaults leave it be.
    let cfg = cfg.with_resolved_sim();
    if let Some(name) = &req.name {
        check_name(name)?;
    }
    check_tags(&req.tags)?;
    let algo = cfg.algo.as_str().to_string();
    let scenario = cfg.scenario.as_str().to_string();
    let run = NewRun {
        name: req.name.unwrap_or_else(|| format!("{algo} scenario {scenario} seed {}", cfg.seed)),
        algo,
        scenario,
        seed: cfg.seed,
        config_json: cfg.to_stored().to_string(),
        episodes_total: cfg.episodes as u32,
        accepts_web_advice: req.accepts_web_advice,
        tags: req.tags,
    };
    Ok((run, cfg))
}

#[utoipa::path(post, path = "/api/runs", request_body = CreateRun, tag = "runs",
    responses((status = 201, body = RunRow), (status = 400, body = ErrorBody), (status = 422, body = ErrorBody), (status = 401, body = ErrorBody)))]
pub async fn create_run(
    State(s): State<AppState>,
    ApiJson(req): ApiJson<CreateRun>,
) -> ApiResult<impl IntoResponse> {
    let (new_run, cfg) = validate_create(req)?;
    let run = s.db.insert_run(&new_run).await?;
    s.jobs.submit_training(run.id, cfg, None);
    Ok((StatusCode::CREATED, Json(run)))
}

#[derive(Debug, Deserialize, IntoParams)]
#[into_params(parameter_in = Query)]
#[serde(deny_unknown_fields)]
pub struct ListRunsQuery {
    /// queued, running, completed, failed, cancelled or interrupted.
    pub status: Option<RunStatus>,
    pub algo: Option<Algo>,
    pub scenario: Option<Scenario>,
    /// Runs carrying this tag.
    #[param(min_length = 1, max_length = 64)]
    pub tag: Option<String>,
    /// Runs whose name or notes contain this text (ASCII letters in any case).
    #[param(min_length = 1, max_length = 200)]
    pub q: Option<String>,
    /// Page size, 1 to 500 (default 50).
    #[param(minimum = 1, maximum = 500)]
    pub limit: Option<u32>,
    /// Runs to skip (default 0).
    #[param(minimum = 0, maximum = 2147483647)]
    pub offset: Option<u32>,
}

#[derive(Serialize, ToSchema)]
pub struct RunPage {
    pub runs: Vec<RunRow>,
    pub total: u64,
    pub limit: u32,
    pub offset: u32,
}

fn page_limit(limit: Option<u32>, default: u32, max: u32) -> ApiResult<u32> {
    match limit {
        None => Ok(default),
        Some(l) if (1..=max).contains(&l) => Ok(l),
        Some(l) => Err(ApiError::BadRequest(format!("limit must be within [1, {max}], got {l}"))),
    }
}

/// Largest `offset` of a page, as documented (a 31-bit count, what every client reads).
const MAX_OFFSET: u32 = i32::MAX as u32;

fn page_offset(offset: Option<u32>) -> ApiResult<u32> {
    match offset.unwrap_or(0) {
        o if o <= MAX_OFFSET => Ok(o),
        o => Err(ApiError::BadRequest(format!("offset must be within [0, {MAX_OFFSET}], got {o}"))),
    }
}

#[utoipa::path(get, path = "/api/runs", params(ListRunsQuery), tag = "runs",
    responses((status = 200, body = RunPage), (status = 400, body = ErrorBody)))]
pub async fn list_runs(
    State(s): State<AppState>,
    ApiQuery(q): ApiQuery<ListRunsQuery>,
) -> ApiResult<Json<RunPage>> {
    let limit = page_limit(q.limit, 50, 500)?;
    let offset = page_offset(q.offset)?;
    if q.tag.as_ref().is_some_and(|t| t.is_empty() || t.chars().count() > MAX_TAG_LEN) {
        return Err(ApiError::BadRequest(format!("tag must be 1 to {MAX_TAG_LEN} characters")));
    }
    if q.q.as_ref().is_some_and(|t| t.is_empty() || t.chars().count() > MAX_SEARCH_LEN) {
        return Err(ApiError::BadRequest(format!("q must be 1 to {MAX_SEARCH_LEN} characters")));
    }
    let filter = RunFilter {
        status: q.status,
        algo: q.algo.map(|a| a.as_str().to_string()),
        scenario: q.scenario.map(|s| s.as_str().to_string()),
        tag: q.tag,
        text: q.q,
        limit,
        offset,
    };
    let (runs, total) = s.db.list_runs(&filter).await?;
    Ok(Json(RunPage { runs, total, limit, offset }))
}

pub async fn find_run(s: &AppState, id: i64) -> ApiResult<RunRow> {
    s.db.get_run(id).await?.ok_or_else(|| ApiError::NotFound(format!("run {id}")))
}

#[utoipa::path(get, path = "/api/runs/{id}", params(("id" = i64, Path, minimum = 1, maximum = 9223372036854775807_i64)), tag = "runs",
    responses((status = 200, body = RunRow), (status = 404, body = ErrorBody)))]
pub async fn get_run(
    State(s): State<AppState>,
    ApiPath(id): ApiPath<i64>,
) -> ApiResult<Json<RunRow>> {
    Ok(Json(find_run(&s, id).await?))
}

/// An edit of a run: the fields given change, the others stay; `null` or absent leaves a
/// field as it is.
#[derive(Debug, Deserialize, ToSchema)]
#[serde(deny_unknown_fields)]
pub struct UpdateRun {
    /// 1 to 200 characters, not all blank.
    #[schema(min_length = 1, max_length = 200, pattern = "\\S")]
    pub name: Option<String>,
    /// The run's whole new set of tags: up to 20 of 1 to 64 printable characters.
    #[schema(schema_with = super::schemas::nullable_tags)]
    pub tags: Option<Vec<String>>,
    /// Free text, up to 10,000 characters ('' clears it).
    #[schema(max_length = 10000)]
    pub notes: Option<String>,
}

/// Validates an edit into what is stored.
pub fn validate_update(req: UpdateRun) -> ApiResult<RunUpdate> {
    if let Some(name) = &req.name {
        check_name(name)?;
    }
    if let Some(tags) = &req.tags {
        check_tags(tags)?;
    }
    if let Some(notes) = &req.notes {
        let n = notes.chars().count();
        if n > MAX_NOTES_LEN {
            return Err(invalid(
                "notes",
                format!("must be at most {MAX_NOTES_LEN} characters (it has {n})"),
            ));
        }
    }
    Ok(RunUpdate { name: req.name, notes: req.notes, tags: req.tags })
}

/// Edits a run's name, tags or notes, at any time of its life.
#[utoipa::path(patch, path = "/api/runs/{id}", params(("id" = i64, Path, minimum = 1, maximum = 9223372036854775807_i64)), request_body = UpdateRun, tag = "runs",
    responses((status = 200, body = RunRow), (status = 404, body = ErrorBody), (status = 422, body = ErrorBody)))]
pub async fn update_run(
    State(s): State<AppState>,
    ApiPath(id): ApiPath<i64>,
    ApiJson(req): ApiJson<UpdateRun>,
) -> ApiResult<Json<RunRow>> {
    let update = validate_update(req)?;
    s.db.update_run(id, &update)
        .await?
        .map(Json)
        .ok_or_else(|| ApiError::NotFound(format!("run {id}")))
}

#[derive(Debug, Deserialize, IntoParams)]
#[into_params(parameter_in = Query)]
#[serde(deny_unknown_fields)]
pub struct EpisodesQuery {
    /// First episode index (default 0).
    #[param(minimum = 0, maximum = 2147483647)]
    pub offset: Option<u32>,
    /// Page size, 1 to 5000 (default 1000).
    #[param(minimum = 1, maximum = 5000)]
    pub limit: Option<u32>,
}

#[utoipa::path(get, path = "/api/runs/{id}/episodes", params(("id" = i64, Path, minimum = 1, maximum = 9223372036854775807_i64), EpisodesQuery), tag = "runs",
    responses((status = 200, body = Vec<EpisodeRow>), (status = 404, body = ErrorBody)))]
pub async fn list_episodes(
    State(s): State<AppState>,
    ApiPath(id): ApiPath<i64>,
    ApiQuery(q): ApiQuery<EpisodesQuery>,
) -> ApiResult<Json<Vec<EpisodeRow>>> {
    find_run(&s, id).await?;
    let limit = page_limit(q.limit, 1000, 5000)?;
    Ok(Json(s.db.list_episodes(id, page_offset(q.offset)?, limit).await?))
}

#[utoipa::path(get, path = "/api/runs/{id}/checkpoints", params(("id" = i64, Path, minimum = 1, maximum = 9223372036854775807_i64)), tag = "runs",
    responses((status = 200, body = Vec<CheckpointMeta>), (status = 404, body = ErrorBody)))]
pub async fn list_checkpoints(
    State(s): State<AppState>,
    ApiPath(id): ApiPath<i64>,
) -> ApiResult<Json<Vec<CheckpointMeta>>> {
    find_run(&s, id).await?;
    Ok(Json(s.db.list_checkpoints(id, Some(CheckpointKind::Policy)).await?))
}

/// The policy checkpoint's bytes (what the browser's live view loads, and what
/// `evaluate --policy` reads as a .llp file), as an attachment.
#[utoipa::path(get, path = "/api/checkpoints/{id}", params(("id" = i64, Path, minimum = 1, maximum = 9223372036854775807_i64)), tag = "runs",
    responses((status = 200, content_type = "application/octet-stream", body = Vec<u8>), (status = 404, body = ErrorBody)))]
pub async fn get_checkpoint(
    State(s): State<AppState>,
    ApiPath(id): ApiPath<i64>,
) -> ApiResult<impl IntoResponse> {
    match s.db.get_checkpoint(id).await? {
        Some((meta, bytes)) if meta.kind == CheckpointKind::Policy => {
            let file = format!(
                "attachment; filename=\"run-{}-policy-{}-episode-{}.llp\"",
                meta.run_id, meta.id, meta.episode_idx
            );
            Ok((
                [
                    (header::CONTENT_TYPE, "application/octet-stream".to_string()),
                    (header::CONTENT_DISPOSITION, file),
                ],
                bytes,
            ))
        }
        _ => Err(ApiError::NotFound(format!("policy checkpoint {id}"))),
    }
}

#[utoipa::path(post, path = "/api/runs/{id}/cancel", params(("id" = i64, Path, minimum = 1, maximum = 9223372036854775807_i64)), tag = "runs",
    responses((status = 202, body = RunRow), (status = 404, body = ErrorBody), (status = 409, body = ErrorBody)))]
pub async fn cancel_run(
    State(s): State<AppState>,
    ApiPath(id): ApiPath<i64>,
) -> ApiResult<impl IntoResponse> {
    let run = find_run(&s, id).await?;
    if run.status.is_final() {
        return Err(ApiError::Conflict(format!("run {id} is already {}", run.status.as_str())));
    }
    s.jobs.cancel_run(id, run.status).await?;
    Ok((StatusCode::ACCEPTED, Json(find_run(&s, id).await?)))
}

/// Resumes a run that failed for a storage fault (`error_kind` `storage`: the disk was
/// full or failing) from its last trainer state; the episodes after it are recomputed,
/// identical to the stored ones.
#[utoipa::path(post, path = "/api/runs/{id}/resume", params(("id" = i64, Path, minimum = 1, maximum = 9223372036854775807_i64)), tag = "runs",
    responses((status = 202, body = RunRow), (status = 404, body = ErrorBody), (status = 409, body = ErrorBody), (status = 503, body = ErrorBody)))]
pub async fn resume_run(
    State(s): State<AppState>,
    ApiPath(id): ApiPath<i64>,
) -> ApiResult<impl IntoResponse> {
    let run = find_run(&s, id).await?;
    let not_resumable = || {
        ApiError::Conflict(format!(
            "run {id} is {}; only a run that failed for a storage fault can be resumed",
            run.status.as_str()
        ))
    };
    if run.status != RunStatus::Failed || run.error_kind != Some(RunErrorKind::Storage) {
        return Err(not_resumable());
    }
    let cfg = TrainConfig::from_stored(run.config.clone())
        .map_err(|e| ApiError::Internal(anyhow::anyhow!("run {id}'s stored config: {e}")))?;
    if !s.jobs.resume_after_storage_fault(id, cfg).await? {
        return Err(not_resumable()); // another request resumed it first
    }
    Ok((StatusCode::ACCEPTED, Json(find_run(&s, id).await?)))
}

#[utoipa::path(delete, path = "/api/runs/{id}", params(("id" = i64, Path, minimum = 1, maximum = 9223372036854775807_i64)), tag = "runs",
    responses((status = 204), (status = 404, body = ErrorBody)))]
pub async fn delete_run(
    State(s): State<AppState>,
    ApiPath(id): ApiPath<i64>,
) -> ApiResult<StatusCode> {
    find_run(&s, id).await?;
    s.jobs.cancel(id);
    s.db.delete_run(id).await?;
    Ok(StatusCode::NO_CONTENT)
}

/// Server-sent events: `snapshot` (the run now), then `episode`, `checkpoint` and `status` as they happen.
/// The stream ends after the snapshot when the run is already final, and after the `status`
/// event that makes it final otherwise (a client must not reconnect then: EventSource would).
#[utoipa::path(get, path = "/api/runs/{id}/events", params(("id" = i64, Path, minimum = 1, maximum = 9223372036854775807_i64)), tag = "runs",
    responses((status = 200, content_type = "text/event-stream", body = inline(super::schemas::RunEvent)), (status = 404, body = ErrorBody)))]
pub async fn run_events(
    State(s): State<AppState>,
    ApiPath(id): ApiPath<i64>,
) -> ApiResult<Sse<impl Stream<Item = Result<Event, Infallible>>>> {
    let rx = s.jobs.subscribe(id); // before the snapshot, so nothing falls between
    let run = find_run(&s, id).await?;
    let snapshot = Event::default()
        .event("snapshot")
        .json_data(&run)
        .map_err(|e| ApiError::Internal(e.into()))?;
    let (tx, events) = tokio::sync::mpsc::channel(64);
    tx.try_send(snapshot).expect("a fresh channel has room");
    if run.status.is_final() {
        // `tx` is dropped here and the stream ends after the snapshot
    } else if s.jobs.runs_here() {
        tokio::spawn(forward_until_final(rx, tx));
    } else {
        tokio::spawn(poll_until_final(s.db.clone(), run, tx));
    }
    Ok(Sse::new(ReceiverStream::new(events).map(Ok)).keep_alive(KeepAlive::default()))
}

/// How often a server whose jobs run on workers looks at a followed run in the store.
const STORE_POLL: std::time::Duration = std::time::Duration::from_secs(1);

/// A run's live events for one client when workers elsewhere run it: its new episodes, policy
/// checkpoints (periodic and validation's best) and status changes as the store shows them,
/// polled, until the run is final or the client goes.
async fn poll_until_final(
    db: landing_db::Db,
    mut run: RunRow,
    tx: tokio::sync::mpsc::Sender<Event>,
) {
    let mut tick = tokio::time::interval(STORE_POLL);
    // The policies stored before the stream began are the snapshot's, not news.
    let mut last_checkpoint = match db.list_checkpoints(run.id, Some(CheckpointKind::Policy)).await
    {
        Ok(c) => c.last().map_or(0, |c| c.id),
        Err(_) => 0,
    };
    loop {
        tokio::select! {
            _ = tx.closed() => return,
            _ = tick.tick() => {}
        }
        let now = match db.get_run(run.id).await {
            Ok(Some(now)) => now,
            Ok(None) => return, // deleted
            Err(e) => {
                tracing::warn!("run {}: cannot follow it in the store: {e}", run.id);
                continue;
            }
        };
        let mut events = Vec::new();
        if now.episodes_done > run.episodes_done {
            let new = now.episodes_done - run.episodes_done;
            match db.list_episodes(run.id, run.episodes_done, new).await {
                Ok(episodes) => {
                    for e in episodes {
                        let Ok(metrics) = serde_json::value::to_raw_value(&e.metrics) else {
                            continue;
                        };
                        events.push(RunEvent::Episode { metrics, recording_id: e.recording_id });
                    }
                }
                Err(e) => {
                    tracing::warn!("run {}: cannot read its new episodes: {e}", run.id);
                    continue;
                }
            }
        }
        match db.list_checkpoints(run.id, Some(CheckpointKind::Policy)).await {
            Ok(checkpoints) => {
                let seen = last_checkpoint;
                for c in checkpoints.into_iter().filter(|c| c.id > seen) {
                    last_checkpoint = last_checkpoint.max(c.id);
                    events.push(match c.source {
                        CheckpointSource::Periodic => {
                            RunEvent::Checkpoint { checkpoint_id: c.id, episode_idx: c.episode_idx }
                        }
                        CheckpointSource::Validation => RunEvent::BestPolicy {
                            checkpoint_id: c.id,
                            episode_idx: c.episode_idx,
                            validation_success_rate: c.validation_success_rate.unwrap_or(0.0),
                        },
                    });
                }
            }
            Err(e) => tracing::warn!("run {}: cannot read its checkpoints: {e}", run.id),
        }
        if now.status != run.status {
            events.push(RunEvent::Status { status: now.status, error: now.error.clone() });
        }
        for ev in events {
            let last = matches!(&ev, RunEvent::Status { status, .. } if status.is_final());
            let Ok(event) = Event::default().event(ev.name()).json_data(&ev) else { continue };
            if tx.send(event).await.is_err() || last {
                return;
            }
        }
        run = now;
    }
}

/// Forwards a run's live events to one client until the event that makes the run final
/// (sent, then the stream ends), the run's channel closes, or the client goes away.
async fn forward_until_final(
    mut rx: tokio::sync::broadcast::Receiver<RunEvent>,
    tx: tokio::sync::mpsc::Sender<Event>,
) {
    use tokio::sync::broadcast::error::RecvError;
    loop {
        let ev = tokio::select! {
            _ = tx.closed() => return,
            ev = rx.recv() => ev,
        };
        let ev = match ev {
            Ok(ev) => ev,
            // A client too slow for 1024 events misses some; its next snapshot resyncs it.
            Err(RecvError::Lagged(_)) => continue,
            Err(RecvError::Closed) => return,
        };
        let last = matches!(&ev, RunEvent::Status { status, .. } if status.is_final());
        let Ok(event) = Event::default().event(ev.name()).json_data(&ev) else { continue };
        if tx.send(event).await.is_err() || last {
            return;
        }
    }
}
