//! Checkpoints: policy records (for the browser and evaluation) and trainer
//! states (for resuming after a restart). A policy is either periodic (every
//! `checkpoint_every` episodes) or the one validation kept (`source = "validation"`).

use serde::Serialize;

use crate::text_column::text_enum;
use crate::{Db, DbResult};

/// What a checkpoint holds; stored as the same snake_case text as in JSON.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
#[serde(rename_all = "snake_case")]
pub enum CheckpointKind {
    /// The actor's record (what the browser and evaluations load).
    Policy,
    /// Everything needed to resume training.
    TrainerState,
}

/// Why a policy checkpoint was stored (migration 0003); a trainer state is always periodic.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
#[serde(rename_all = "snake_case")]
pub enum CheckpointSource {
    /// Every `checkpoint_every` episodes; "the latest policy" is the latest of these.
    Periodic,
    /// The best policy by validation so far.
    Validation,
}
text_enum!(CheckpointKind { Policy => "policy", TrainerState => "trainer_state" });
text_enum!(CheckpointSource { Periodic => "periodic", Validation => "validation" });

#[derive(Clone, Debug, Serialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
pub struct CheckpointMeta {
    pub id: i64,
    pub run_id: i64,
    pub episode_idx: u32,
    pub kind: CheckpointKind,
    pub source: CheckpointSource,
    /// The validation figures that chose a `validation` policy.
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

type MetaTuple =
    (i64, i64, i64, CheckpointKind, CheckpointSource, Option<f64>, Option<f64>, i64, String);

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
type MetaBytesTuple = (
    i64,
    i64,
    i64,
    CheckpointKind,
    CheckpointSource,
    Option<f64>,
    Option<f64>,
    i64,
    String,
    Vec<u8>,
);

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
        let id: i64 = sqlx::query_scalar("INSERT INTO checkpoints (run_id, episode_idx, kind, bytes) VALUES ($1, $2, $3, $4) RETURNING id")
            .bind(run_id)
            .bind(episode_idx as i64)
            .bind(kind)
            .bind(bytes)
            .fetch_one(&mut *tx)
            .await?;
        if kind == CheckpointKind::TrainerState {
            sqlx::query(
                "DELETE FROM checkpoints WHERE run_id = $1 AND kind = 'trainer_state' AND id <> $2",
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
             VALUES ($1, $2, 'policy', 'validation', $3, $4, $5) RETURNING id",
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
        let row: Option<MetaTuple> = sqlx::query_as(concat!("SELECT ", meta_columns!(), " FROM checkpoints WHERE run_id = $1 AND kind = 'policy' AND source = 'validation' ORDER BY id DESC LIMIT 1"))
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
            " FROM checkpoints WHERE run_id = $1 AND ($2 IS NULL OR kind = $2) ORDER BY id"
        ))
        .bind(run_id)
        .bind(kind)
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
        let row: Option<MetaBytesTuple> = sqlx::query_as(concat!("SELECT ", meta_columns!(), ", bytes FROM checkpoints WHERE run_id = $1 AND kind = $2 AND source = 'periodic' ORDER BY id DESC LIMIT 1"))
        .bind(run_id)
        .bind(kind)
        .fetch_optional(&self.pool)
        .await?;
        Ok(row.map(meta_bytes))
    }

    pub async fn get_checkpoint(&self, id: i64) -> DbResult<Option<(CheckpointMeta, Vec<u8>)>> {
        let row: Option<MetaBytesTuple> = sqlx::query_as(concat!(
            "SELECT ",
            meta_columns!(),
            ", bytes FROM checkpoints WHERE id = $1"
        ))
        .bind(id)
        .fetch_optional(&self.pool)
        .await?;
        Ok(row.map(meta_bytes))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{DbError, NewRun};

    #[tokio::test]
    async fn kinds_and_sources_are_stored_as_their_json_text_and_unknown_text_is_an_error() {
        let dir = std::env::temp_dir()
            .join(format!("landing-db-checkpoint-enums-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        let db = Db::open(&dir.join("runs.db")).await.unwrap();
        let run = db
            .insert_run(&NewRun {
                name: "r".into(),
                algo: "td3".into(),
                scenario: "b".into(),
                seed: 1,
                config_json: "{}".into(),
                episodes_total: 1,
                accepts_web_advice: false,
                tags: vec![],
            })
            .await
            .unwrap();
        db.insert_checkpoint(run.id, 1, CheckpointKind::TrainerState, b"s").await.unwrap();
        let figures =
            ValidationFigures { episodes: 1, success_rate: 1.0, landing_distance_m: None };
        db.insert_validation_policy(run.id, figures, b"p").await.unwrap();

        let stored: Vec<(String, String)> =
            sqlx::query_as("SELECT kind, source FROM checkpoints ORDER BY id")
                .fetch_all(&db.pool)
                .await
                .unwrap();
        let want = [("trainer_state", "periodic"), ("policy", "validation")];
        assert_eq!(stored.iter().map(|(k, s)| (k.as_str(), s.as_str())).collect::<Vec<_>>(), want);
        let listed = db.list_checkpoints(run.id, None).await.unwrap();
        for (meta, (kind, source)) in listed.iter().zip(want) {
            let json = serde_json::to_value(meta).unwrap();
            assert_eq!(
                (json["kind"].as_str(), json["source"].as_str()),
                (Some(kind), Some(source))
            );
        }

        // `source` has no CHECK constraint: text no variant spells is a decode error.
        sqlx::query("UPDATE checkpoints SET source = 'manual'").execute(&db.pool).await.unwrap();
        let err = db.list_checkpoints(run.id, None).await.unwrap_err();
        assert!(matches!(err, DbError::Sqlx(sqlx::Error::ColumnDecode { .. })), "{err:?}");
        assert!(err.to_string().contains("manual"), "{err}");
        db.close().await;
        let _ = std::fs::remove_dir_all(&dir);
    }
}
