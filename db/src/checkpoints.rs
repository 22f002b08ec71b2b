//! Checkpoints: policy records (for the browser and evaluation) and trainer
//! states (for resuming after a restart).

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
    pub size_bytes: u64,
    pub created_at: String,
}

type MetaTuple = (i64, i64, i64, String, i64, String);

fn meta((id, run_id, episode_idx, kind, size, created_at): MetaTuple) -> CheckpointMeta {
    CheckpointMeta { id, run_id, episode_idx: episode_idx as u32, kind, size_bytes: size as u64, created_at }
}

impl Db {
    /// Stores a checkpoint. Trainer states older than this one are pruned in the
    /// same transaction (only the latest is needed to resume).
    pub async fn insert_checkpoint(&self, run_id: i64, episode_idx: u32, kind: CheckpointKind, bytes: &[u8]) -> DbResult<i64> {
        let mut tx = self.pool.begin().await?;
        let id: i64 = sqlx::query_scalar("INSERT INTO checkpoints (run_id, episode_idx, kind, bytes) VALUES (?, ?, ?, ?) RETURNING id")
            .bind(run_id)
            .bind(episode_idx as i64)
            .bind(kind.as_str())
            .bind(bytes)
            .fetch_one(&mut *tx)
            .await?;
        if kind == CheckpointKind::TrainerState {
            sqlx::query("DELETE FROM checkpoints WHERE run_id = ? AND kind = 'trainer_state' AND id <> ?")
                .bind(run_id)
                .bind(id)
                .execute(&mut *tx)
                .await?;
        }
        tx.commit().await?;
        Ok(id)
    }

    pub async fn list_checkpoints(&self, run_id: i64, kind: Option<CheckpointKind>) -> DbResult<Vec<CheckpointMeta>> {
        let rows: Vec<MetaTuple> = sqlx::query_as(
            "SELECT id, run_id, episode_idx, kind, length(bytes), created_at FROM checkpoints \
             WHERE run_id = ? AND (? IS NULL OR kind = ?) ORDER BY id",
        )
        .bind(run_id)
        .bind(kind.map(|k| k.as_str()))
        .bind(kind.map(|k| k.as_str()))
        .fetch_all(&self.pool)
        .await?;
        Ok(rows.into_iter().map(meta).collect())
    }

    pub async fn latest_checkpoint(&self, run_id: i64, kind: CheckpointKind) -> DbResult<Option<(CheckpointMeta, Vec<u8>)>> {
        let row: Option<(i64, i64, i64, String, i64, String, Vec<u8>)> = sqlx::query_as(
            "SELECT id, run_id, episode_idx, kind, length(bytes), created_at, bytes FROM checkpoints \
             WHERE run_id = ? AND kind = ? ORDER BY id DESC LIMIT 1",
        )
        .bind(run_id)
        .bind(kind.as_str())
        .fetch_optional(&self.pool)
        .await?;
        Ok(row.map(|(a, b, c, d, e, f, bytes)| (meta((a, b, c, d, e, f)), bytes)))
    }

    pub async fn get_checkpoint(&self, id: i64) -> DbResult<Option<(CheckpointMeta, Vec<u8>)>> {
        let row: Option<(i64, i64, i64, String, i64, String, Vec<u8>)> = sqlx::query_as(
            "SELECT id, run_id, episode_idx, kind, length(bytes), created_at, bytes FROM checkpoints WHERE id = ?",
        )
        .bind(id)
        .fetch_optional(&self.pool)
        .await?;
        Ok(row.map(|(a, b, c, d, e, f, bytes)| (meta((a, b, c, d, e, f)), bytes)))
    }
}
