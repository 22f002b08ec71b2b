//! Runs, their tags and their per-episode metrics.

use serde::Serialize;
use sqlx::Row;

use crate::recordings::{NewRecording, RecordingId};
use crate::text_column::text_enum;
use crate::{now_text, Db, DbError, DbResult};

/// The state of a run or an evaluation; stored as the same snake_case text as in JSON.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, serde::Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
#[serde(rename_all = "snake_case")]
pub enum RunStatus {
    Queued,
    Running,
    Completed,
    Failed,
    Cancelled,
    Interrupted,
}

text_enum!(RunStatus {
    Queued => "queued",
    Running => "running",
    Completed => "completed",
    Failed => "failed",
    Cancelled => "cancelled",
    Interrupted => "interrupted",
});

impl RunStatus {
    pub fn is_final(&self) -> bool {
        matches!(
            self,
            RunStatus::Completed
                | RunStatus::Failed
                | RunStatus::Cancelled
                | RunStatus::Interrupted
        )
    }
}

/// Why a failed run failed, where that decides what can be done with it.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, serde::Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
#[serde(rename_all = "snake_case")]
pub enum RunErrorKind {
    /// The database could not be written (disk full, an I/O error): nothing stored was
    /// lost, and the run can be resumed from its last trainer state once the storage is back.
    Storage,
}

impl RunErrorKind {
    pub fn as_str(&self) -> &'static str {
        match self {
            RunErrorKind::Storage => "storage",
        }
    }
    pub fn parse(s: &str) -> Option<RunErrorKind> {
        match s {
            "storage" => Some(RunErrorKind::Storage),
            _ => None,
        }
    }
}

#[derive(Clone, Debug)]
pub struct NewRun {
    pub name: String,
    pub algo: String,
    pub scenario: String,
    pub seed: u64,
    pub config_json: String,
    pub episodes_total: u32,
    pub accepts_web_advice: bool,
    pub tags: Vec<String>,
}

#[derive(Clone, Debug, Serialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
pub struct RunRow {
    pub id: i64,
    pub name: String,
    pub algo: String,
    pub scenario: String,
    pub seed: u64,
    #[cfg_attr(feature = "openapi", schema(value_type = Object))]
    pub config: serde_json::Value,
    pub status: RunStatus,
    pub episodes_total: u32,
    pub episodes_done: u32,
    pub accepts_web_advice: bool,
    pub error: Option<String>,
    /// Set on a failed run whose failure says what can be done (`storage`: resumable).
    pub error_kind: Option<RunErrorKind>,
    pub tags: Vec<String>,
    /// Free text about the run ('' when none), editable after creation.
    pub notes: String,
    /// Success rate over the last 20 stored episodes (null before the first).
    pub recent_success_rate: Option<f64>,
    pub created_at: String,
    pub started_at: Option<String>,
    pub finished_at: Option<String>,
    pub updated_at: String,
    /// The worker (`landing-lab worker --name`) that holds the run's claim while it trains
    /// the run; null when no worker holds it (queued, ended, or run by the server itself).
    pub worker: Option<String>,
    /// When that claim lapses unless the worker renews it (UTC); null without a claim.
    pub lease_expires_at: Option<String>,
}

#[derive(Clone, Debug, Default)]
pub struct RunFilter {
    pub status: Option<RunStatus>,
    pub algo: Option<String>,
    pub scenario: Option<String>,
    pub tag: Option<String>,
    /// Runs whose name or notes contain this text (ASCII letters in any case).
    pub text: Option<String>,
    pub limit: u32,
    pub offset: u32,
}

#[derive(Clone, Debug, Serialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
pub struct EpisodeRow {
    pub episode_idx: u32,
    pub episode_return: f64,
    pub success: bool,
    #[cfg_attr(feature = "openapi", schema(value_type = Object))]
    pub metrics: serde_json::Value,
    /// The episode's replay link id (`/replay/<id>`).
    #[cfg_attr(feature = "openapi", schema(value_type = Option<String>))]
    pub recording_id: Option<RecordingId>,
}

/// What a run's edit changes; `None` leaves a field as it is.
#[derive(Clone, Debug, Default)]
pub struct RunUpdate {
    pub name: Option<String>,
    pub notes: Option<String>,
    /// The run's whole new set of tags.
    pub tags: Option<Vec<String>>,
}

/// The run columns, as a macro so that queries stay `&'static str` literals.
macro_rules! run_columns {
    () => {
        "id, name, algo, scenario, seed, config_json, status, episodes_total, episodes_done, \
     accepts_web_advice, error, error_kind, notes, created_at, started_at, finished_at, updated_at, \
     claimed_by, lease_expires_at, \
     (SELECT string_agg(tag, '\u{1f}') FROM run_tags t WHERE t.run_id = runs.id) AS tags, \
     (SELECT avg(CAST(success AS DOUBLE PRECISION)) FROM episodes e \
        WHERE e.run_id = runs.id AND e.episode_idx >= runs.episodes_done - 20) AS recent_success_rate"
    };
}
/// `$5` is a LIKE pattern (see [`like_pattern`]), over the lower-cased name and notes.
macro_rules! run_filter {
    () => {
        "($1 IS NULL OR status = $1) AND ($2 IS NULL OR algo = $2) AND ($3 IS NULL OR scenario = $3) \
         AND ($4 IS NULL OR EXISTS (SELECT 1 FROM run_tags t WHERE t.run_id = runs.id AND t.tag = $4)) \
         AND ($5 IS NULL OR lower(name) LIKE $5 ESCAPE '\\' OR lower(notes) LIKE $5 ESCAPE '\\')"
    };
}

/// A LIKE pattern matching any text that contains `text`, case-insensitively (the column is
/// lower-cased too): `%`, `_` and the escape character match themselves.
fn like_pattern(text: &str) -> String {
    let mut pattern = String::from("%");
    for c in text.to_lowercase().chars() {
        if matches!(c, '%' | '_' | '\\') {
            pattern.push('\\');
        }
        pattern.push(c);
    }
    pattern.push('%');
    pattern
}

/// Adds `tags` to run `id` (a tag it has already is kept once).
async fn insert_tags(
    tx: &mut sqlx::Transaction<'_, sqlx::any::Any>,
    id: i64,
    tags: &[String],
) -> DbResult<()> {
    for tag in tags {
        sqlx::query("INSERT INTO run_tags (run_id, tag) VALUES ($1, $2) ON CONFLICT DO NOTHING")
            .bind(id)
            .bind(tag)
            .execute(&mut **tx)
            .await?;
    }
    Ok(())
}

/// Inserts a queued run and its tags inside `tx`; its id.
pub(crate) async fn insert_run_in(
    tx: &mut sqlx::Transaction<'_, sqlx::any::Any>,
    run: &NewRun,
) -> DbResult<i64> {
    let id: i64 = sqlx::query_scalar(
        "INSERT INTO runs (name, algo, scenario, seed, config_json, status, episodes_total, accepts_web_advice) \
         VALUES ($1, $2, $3, $4, $5, 'queued', $6, $7) RETURNING id",
    )
    .bind(&run.name)
    .bind(&run.algo)
    .bind(&run.scenario)
    .bind(run.seed as i64)
    .bind(&run.config_json)
    .bind(run.episodes_total as i64)
    .bind(run.accepts_web_advice as i64)
    .fetch_one(&mut **tx)
    .await?;
    insert_tags(tx, id, &run.tags).await?;
    Ok(id)
}

fn run_from_row(row: &sqlx::any::AnyRow) -> DbResult<RunRow> {
    let config: String = row.try_get("config_json")?;
    let tags: Option<String> = row.try_get("tags")?;
    let error_kind: Option<String> = row.try_get("error_kind")?;
    let mut tags: Vec<String> =
        tags.map(|t| t.split('\u{1f}').map(str::to_string).collect()).unwrap_or_default();
    tags.sort();
    Ok(RunRow {
        id: row.try_get("id")?,
        name: row.try_get("name")?,
        algo: row.try_get("algo")?,
        scenario: row.try_get("scenario")?,
        seed: row.try_get::<i64, _>("seed")? as u64,
        config: serde_json::from_str(&config)
            .map_err(|e| DbError::Corrupt(format!("runs.config_json: {e}")))?,
        status: row.try_get("status")?,
        episodes_total: row.try_get::<i64, _>("episodes_total")? as u32,
        episodes_done: row.try_get::<i64, _>("episodes_done")? as u32,
        accepts_web_advice: row.try_get::<i64, _>("accepts_web_advice")? != 0,
        error: row.try_get("error")?,
        error_kind: error_kind
            .map(|k| {
                RunErrorKind::parse(&k)
                    .ok_or_else(|| DbError::Corrupt(format!("runs.error_kind {k}")))
            })
            .transpose()?,
        tags,
        notes: row.try_get("notes")?,
        recent_success_rate: row.try_get("recent_success_rate")?,
        created_at: row.try_get("created_at")?,
        started_at: row.try_get("started_at")?,
        finished_at: row.try_get("finished_at")?,
        updated_at: row.try_get("updated_at")?,
        worker: row.try_get("claimed_by")?,
        lease_expires_at: row.try_get("lease_expires_at")?,
    })
}

impl Db {
    pub async fn insert_run(&self, run: &NewRun) -> DbResult<RunRow> {
        let mut tx = self.pool.begin().await?;
        let id = insert_run_in(&mut tx, run).await?;
        tx.commit().await?;
        self.get_run(id)
            .await?
            .ok_or_else(|| DbError::Corrupt(format!("run {id} vanished after insert")))
    }

    pub async fn get_run(&self, id: i64) -> DbResult<Option<RunRow>> {
        let row = sqlx::query(concat!("SELECT ", run_columns!(), " FROM runs WHERE id = $1"))
            .bind(id)
            .fetch_optional(&self.pool)
            .await?;
        row.as_ref().map(run_from_row).transpose()
    }

    /// Runs matching the filter, newest first, and the total count before paging.
    pub async fn list_runs(&self, f: &RunFilter) -> DbResult<(Vec<RunRow>, u64)> {
        // PostgreSQL's text holds no NUL character, so no stored run matches one (and the
        // server would refuse the parameter with an error rather than match nothing).
        let has_nul = |t: &Option<String>| t.as_deref().is_some_and(|t| t.contains('\0'));
        if self.engine() == crate::Engine::Postgres && (has_nul(&f.text) || has_nul(&f.tag)) {
            return Ok((Vec::new(), 0));
        }
        let status = f.status;
        let text = f.text.as_deref().map(like_pattern);
        let total: i64 =
            sqlx::query_scalar(concat!("SELECT count(*) FROM runs WHERE ", run_filter!()))
                .bind(status)
                .bind(&f.algo)
                .bind(&f.scenario)
                .bind(&f.tag)
                .bind(&text)
                .fetch_one(&self.pool)
                .await?;
        let rows = sqlx::query(concat!(
            "SELECT ",
            run_columns!(),
            " FROM runs WHERE ",
            run_filter!(),
            " ORDER BY id DESC LIMIT $6 OFFSET $7"
        ))
        .bind(status)
        .bind(&f.algo)
        .bind(&f.scenario)
        .bind(&f.tag)
        .bind(&text)
        .bind(f.limit as i64)
        .bind(f.offset as i64)
        .fetch_all(&self.pool)
        .await?;
        let runs = rows.iter().map(run_from_row).collect::<DbResult<Vec<_>>>()?;
        Ok((runs, total as u64))
    }

    /// Changes a run's name, notes and tags in one transaction: the run after the edit,
    /// or `None` when there is no such run.
    pub async fn update_run(&self, id: i64, update: &RunUpdate) -> DbResult<Option<RunRow>> {
        let mut tx = self.pool.begin().await?;
        let found = sqlx::query(
            "UPDATE runs SET name = coalesce($2, name), notes = coalesce($3, notes), \
               updated_at = $4 WHERE id = $1",
        )
        .bind(id)
        .bind(&update.name)
        .bind(&update.notes)
        .bind(now_text())
        .execute(&mut *tx)
        .await?
        .rows_affected()
            == 1;
        if !found {
            return Ok(None);
        }
        if let Some(tags) = &update.tags {
            sqlx::query("DELETE FROM run_tags WHERE run_id = $1")
                .bind(id)
                .execute(&mut *tx)
                .await?;
            insert_tags(&mut tx, id, tags).await?;
        }
        tx.commit().await?;
        self.get_run(id).await
    }

    pub async fn runs_with_status(&self, status: RunStatus) -> DbResult<Vec<RunRow>> {
        let rows = sqlx::query(concat!(
            "SELECT ",
            run_columns!(),
            " FROM runs WHERE status = $1 ORDER BY id"
        ))
        .bind(status)
        .fetch_all(&self.pool)
        .await?;
        rows.iter().map(run_from_row).collect()
    }

    /// Moves a run to `status` (clearing any error kind); stamps started_at / finished_at as fitting.
    pub async fn set_run_status(
        &self,
        id: i64,
        status: RunStatus,
        error: Option<&str>,
    ) -> DbResult<()> {
        self.set_run_status_kind(id, status, error, None).await
    }

    /// Moves a queued (or, resumed, running) run to running as its job begins; `false`, and
    /// nothing changed, when it ended meanwhile: cancelled after a worker claimed it and
    /// before its job began, which must not bring it back.
    pub async fn set_run_running(&self, id: i64) -> DbResult<bool> {
        let now = now_text();
        let started = sqlx::query(
            "UPDATE runs SET status = 'running', error = NULL, error_kind = NULL, \
               started_at = coalesce(started_at, $2), finished_at = NULL, updated_at = $2 \
             WHERE id = $1 AND status IN ('queued', 'running')",
        )
        .bind(id)
        .bind(now)
        .execute(&self.pool)
        .await?
        .rows_affected();
        Ok(started == 1)
    }

    /// Marks a run failed with `error`, of `kind` (a storage fault: resumable).
    pub async fn set_run_failed(
        &self,
        id: i64,
        error: &str,
        kind: Option<RunErrorKind>,
    ) -> DbResult<()> {
        self.set_run_status_kind(id, RunStatus::Failed, Some(error), kind).await
    }

    async fn set_run_status_kind(
        &self,
        id: i64,
        status: RunStatus,
        error: Option<&str>,
        kind: Option<RunErrorKind>,
    ) -> DbResult<()> {
        sqlx::query(
            "UPDATE runs SET status = $2, error = $3, error_kind = $4, \
               started_at = CASE WHEN $2 = 'running' AND started_at IS NULL THEN $5 ELSE started_at END, \
               finished_at = CASE WHEN $2 IN ('completed', 'failed', 'cancelled', 'interrupted') THEN $5 ELSE NULL END, \
               updated_at = $5 WHERE id = $1",
        )
        .bind(id)
        .bind(status)
        .bind(error)
        .bind(kind.map(|k| k.as_str()))
        .bind(now_text())
        .execute(&self.pool)
        .await?;
        Ok(())
    }

    /// Moves a run that failed for a storage fault back to `queued`, atomically: true
    /// if it was such a run (so that of two requests to resume it, one wins).
    pub async fn requeue_after_storage_fault(&self, id: i64) -> DbResult<bool> {
        let r = sqlx::query(
            "UPDATE runs SET status = 'queued', error = NULL, error_kind = NULL, finished_at = NULL, \
               updated_at = $2 \
             WHERE id = $1 AND status = 'failed' AND error_kind = 'storage'",
        )
        .bind(id)
        .bind(now_text())
        .execute(&self.pool)
        .await?;
        Ok(r.rows_affected() == 1)
    }

    pub async fn delete_run(&self, id: i64) -> DbResult<bool> {
        let r = sqlx::query("DELETE FROM runs WHERE id = $1").bind(id).execute(&self.pool).await?;
        Ok(r.rows_affected() > 0)
    }

    /// Stores one episode's metrics and advances the run's counter, atomically.
    /// Re-storing an episode (after a resume recomputed it) replaces it.
    /// Stores a training episode (and its replayable recording, when given) in
    /// one transaction, then counts it in `runs.episodes_done`. Returns the
    /// recording's id (an existing one when the episode was stored before).
    pub async fn insert_episode(
        &self,
        run_id: i64,
        episode_idx: u32,
        episode_return: f64,
        success: bool,
        metrics_json: &str,
        recording: Option<&NewRecording>,
    ) -> DbResult<Option<RecordingId>> {
        let mut tx = self.pool.begin().await?;
        let mut recording_id = None;
        if let Some(r) = recording {
            let (id,): (RecordingId,) = crate::recordings::bind_new_recording(
                sqlx::query(crate::recordings::UPSERT_TRAINING_RECORDING),
                r,
            )
            .fetch_one(&mut *tx)
            .await
            .map(|row: sqlx::any::AnyRow| (row.get::<RecordingId, _>(0),))?;
            recording_id = Some(id);
        }
        sqlx::query(
            "INSERT INTO episodes (run_id, episode_idx, episode_return, success, metrics_json) \
             VALUES ($1, $2, $3, $4, $5) ON CONFLICT (run_id, episode_idx) DO UPDATE SET \
             episode_return = excluded.episode_return, success = excluded.success, \
             metrics_json = excluded.metrics_json",
        )
        .bind(run_id)
        .bind(episode_idx as i64)
        .bind(episode_return)
        .bind(success as i64)
        .bind(metrics_json)
        .execute(&mut *tx)
        .await?;
        sqlx::query(
            "UPDATE runs SET episodes_done = CASE WHEN episodes_done > $2 THEN episodes_done ELSE $2 END, \
             updated_at = $3 WHERE id = $1",
        )
        .bind(run_id)
        .bind(episode_idx as i64 + 1)
        .bind(now_text())
        .execute(&mut *tx)
        .await?;
        tx.commit().await?;
        Ok(recording_id)
    }

    pub async fn list_episodes(
        &self,
        run_id: i64,
        offset: u32,
        limit: u32,
    ) -> DbResult<Vec<EpisodeRow>> {
        let rows: Vec<(i64, f64, i64, String, Option<RecordingId>)> = sqlx::query_as(
            "SELECT e.episode_idx, e.episode_return, e.success, e.metrics_json, r.id FROM episodes e \
             LEFT JOIN recordings r ON r.run_id = e.run_id AND r.kind = 'training' AND r.episode_idx = e.episode_idx \
             WHERE e.run_id = $1 AND e.episode_idx >= $2 ORDER BY e.episode_idx LIMIT $3",
        )
        .bind(run_id)
        .bind(offset as i64)
        .bind(limit as i64)
        .fetch_all(&self.pool)
        .await?;
        rows.into_iter()
            .map(|(idx, ret, success, m, recording_id)| {
                Ok(EpisodeRow {
                    recording_id,
                    episode_idx: idx as u32,
                    episode_return: ret,
                    success: success != 0,
                    metrics: serde_json::from_str(&m)
                        .map_err(|e| DbError::Corrupt(format!("episodes.metrics_json: {e}")))?,
                })
            })
            .collect()
    }

    /// A run's stored episodes as (return, success), in order: its learning curve.
    pub async fn episode_outcomes(&self, run_id: i64) -> DbResult<Vec<(f64, bool)>> {
        let rows: Vec<(f64, i64)> = sqlx::query_as(
            "SELECT episode_return, success FROM episodes WHERE run_id = $1 ORDER BY episode_idx",
        )
        .bind(run_id)
        .fetch_all(&self.pool)
        .await?;
        Ok(rows.into_iter().map(|(r, s)| (r, s != 0)).collect())
    }

    pub async fn count_episodes(&self, run_id: i64) -> DbResult<u64> {
        let n: i64 = sqlx::query_scalar("SELECT count(*) FROM episodes WHERE run_id = $1")
            .bind(run_id)
            .fetch_one(&self.pool)
            .await?;
        Ok(n as u64)
    }
}
