//! Checkpoints: policy records (for the browser and evaluation) and trainer
//! states (for resuming after a restart). A policy is either periodic (every
//! `checkpoint_every` episodes) or the one validation kept (`source = "validation"`).

use serde::Serialize;

use crate::{Db, DbResult};

#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum CheckpointKind {
    Policy,
    TrainerState,
}

impl CheckpointKind {
    fn as_str(&self) -> &'static str {
        match self {
            CheckpointKind::Policy => "policy",
            CheckpointKind::TrainerState => "trainer_state",
        }
    }
}

#[derive(Clone, Debug, Serialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
pub struct CheckpointMeta {
    pub id: i64,
    pub run_id: i64,
    pub episode_idx: u32,
    pub kind: String,
    /// "periodic", or "validation" for the best policy by validation so far.
    pub source: String,
    /// The validation figures that chose a "validation" policy.
    pub validation_success_rate: Option<f64>,
    pub validation_landing_distance_m: Option<f64>,
    pub size_bytes: u64,
    pub created_at: String,
}

/// The best policy by validation, as the trainer reports it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ValidationFigures {
    /// Episodes trained when the policy was validated.
    pub episodes: u32,
    pub success_rate: f64,
    pub landing_distance_m: Option<f64>,
}

/// The columns of [`CheckpointMeta`], in [`MetaTuple`]'s order (a macro, so that
/// queries stay `&'static str` literals).
macro_rules! meta_columns {
    () => {
        "id, run_id, episode_idx, kind, source, validation_success_rate, validation_landing_distance_m, length(bytes), created_at"
    };
}

type MetaTuple = (i64, i64, i64, String, String, Option<f64>, Option<f64>, i64, String);

fn meta(
    (id, run_id, episode_idx, kind, source, rate, dist, size, created_at): MetaTuple,
) -> CheckpointMeta {
    CheckpointMeta {
        id,
        run_id,
        episode_idx: episode_idx as u32,
        kind,
        source,
        validation_success_rate: rate,
        validation_landing_distance_m: dist,
        size_bytes: size as u64,
        created_at,
    }
}

/// A metadata row followed by the checkpoint's bytes.
type MetaBytesTuple =
    (i64, i64, i64, String, String, Option<f64>, Option<f64>, i64, String, Vec<u8>);

fn meta_bytes((a, b, c, d, e, f, g, h, i, bytes): MetaBytesTuple) -> (CheckpointMeta, Vec<u8>) {
    (meta((a, b, c, d, e, f, g, h, i)), bytes)
}

impl Db {
    /// Stores a checkpoint. Trainer states older than this one are pruned in the
    /// same transaction (only the latest is needed to resume).
    pub async fn insert_checkpoint(
        &self,
        run_id: i64,
        episode_idx: u32,
        kind: CheckpointKind,
        bytes: &[u8],
    ) -> DbResult<i64> {
        let mut tx = self.pool.begin().await?;
        let id: i64 = sqlx::query_scalar("INSERT INTO checkpoints (run_id, episode_idx, kind, bytes) VALUES (?, ?, ?, ?) RETURNING id")
            .bind(run_id)
            .bind(episode_idx as i64)
            .bind(kind.as_str())
            .bind(bytes)
            .fetch_one(&mut *tx)
            .await?;
        if kind == CheckpointKind::TrainerState {
            sqlx::query(
                "DELETE FROM checkpoints WHERE run_id = ? AND kind = 'trainer_state' AND id <> ?",
            )
            .bind(run_id)
            .bind(id)
            .execute(&mut *tx)
            .await?;
        }
        tx.commit().await?;
        Ok(id)
    }

    /// Stores a new best policy by validation (the earlier ones stay, as policies of
    /// the run that evaluations may refer to).
    pub async fn insert_validation_policy(
        &self,
        run_id: i64,
        figures: ValidationFigures,
        bytes: &[u8],
    ) -> DbResult<i64> {
        let id: i64 = sqlx::query_scalar(
            "INSERT INTO checkpoints (run_id, episode_idx, kind, source, validation_success_rate, validation_landing_distance_m, bytes) \
             VALUES (?, ?, 'policy', 'validation', ?, ?, ?) RETURNING id",
        )
        .bind(run_id)
        .bind(figures.episodes as i64)
        .bind(figures.success_rate)
        .bind(figures.landing_distance_m)
        .bind(bytes)
        .fetch_one(&self.pool)
        .await?;
        Ok(id)
    }

    /// The current best policy by validation of a run (the latest stored one).
    pub async fn validation_policy(&self, run_id: i64) -> DbResult<Option<CheckpointMeta>> {
        let row: Option<MetaTuple> = sqlx::query_as(concat!("SELECT ", meta_columns!(), " FROM checkpoints WHERE run_id = ? AND kind = 'policy' AND source = 'validation' ORDER BY id DESC LIMIT 1"))
        .bind(run_id)
        .fetch_optional(&self.pool)
        .await?;
        Ok(row.map(meta))
    }

    pub async fn list_checkpoints(
        &self,
        run_id: i64,
        kind: Option<CheckpointKind>,
    ) -> DbResult<Vec<CheckpointMeta>> {
        let rows: Vec<MetaTuple> = sqlx::query_as(concat!(
            "SELECT ",
            meta_columns!(),
            " FROM checkpoints WHERE run_id = ? AND (? IS NULL OR kind = ?) ORDER BY id"
        ))
        .bind(run_id)
        .bind(kind.map(|k| k.as_str()))
        .bind(kind.map(|k| k.as_str()))
        .fetch_all(&self.pool)
        .await?;
        Ok(rows.into_iter().map(meta).collect())
    }

    /// The latest periodic checkpoint of a kind (a validation policy is never "the latest").
    pub async fn latest_checkpoint(
        &self,
        run_id: i64,
        kind: CheckpointKind,
    ) -> DbResult<Option<(CheckpointMeta, Vec<u8>)>> {
        let row: Option<MetaBytesTuple> = sqlx::query_as(concat!("SELECT ", meta_columns!(), ", bytes FROM checkpoints WHERE run_id = ? AND kind = ? AND source = 'periodic' ORDER BY id DESC LIMIT 1"))
        .bind(run_id)
        .bind(kind.as_str())
        .fetch_optional(&self.pool)
        .await?;
        Ok(row.map(meta_bytes))
    }

    pub async fn get_checkpoint(&self, id: i64) -> DbResult<Option<(CheckpointMeta, Vec<u8>)>> {
        let row: Option<MetaBytesTuple> = sqlx::query_as(concat!(
            "SELECT ",
            meta_columns!(),
            ", bytes FROM checkpoints WHERE id = ?"
        ))
        .bind(id)
        .fetch_optional(&self.pool)
        .await?;
        Ok(row.map(meta_bytes))
    }
}
