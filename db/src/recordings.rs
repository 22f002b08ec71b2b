//! Recorded episodes (for replay links) and advice received for runs.

use serde::Serialize;

use crate::{Db, DbError, DbResult};

#[derive(Clone, Debug)]
pub struct NewRecording {
    pub id: String,
    pub run_id: Option<i64>,
    pub kind: String,
    pub seed: u64,
    pub sim_config_json: String,
    pub policy_checkpoint_id: Option<i64>,
    pub actions_json: String,
    pub final_state_hash: String,
    pub outcome: Option<String>,
}

#[derive(Clone, Debug, Serialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
pub struct RecordingRow {
    pub id: String,
    pub run_id: Option<i64>,
    pub kind: String,
    pub seed: u64,
    #[cfg_attr(feature = "openapi", schema(value_type = Object))]
    pub sim_config: serde_json::Value,
    pub policy_checkpoint_id: Option<i64>,
    #[cfg_attr(feature = "openapi", schema(value_type = Object))]
    pub actions: serde_json::Value,
    pub final_state_hash: String,
    pub outcome: Option<String>,
    pub created_at: String,
}

#[derive(Clone, Debug, Serialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
pub struct AdviceRow {
    pub id: i64,
    pub run_id: i64,
    pub recording_id: Option<String>,
    pub advised_steps: u32,
    pub accepted: bool,
    pub reason: Option<String>,
    pub created_at: String,
}

type RecTuple = (String, Option<i64>, String, i64, String, Option<i64>, String, String, Option<String>, String);

impl Db {
    pub async fn insert_recording(&self, r: &NewRecording) -> DbResult<()> {
        sqlx::query(
            "INSERT INTO recordings (id, run_id, kind, seed, sim_config_json, policy_checkpoint_id, actions_json, final_state_hash, outcome) \
             VALUES (?, ?, ?, ?, ?, ?, ?, ?, ?)",
        )
        .bind(&r.id)
        .bind(r.run_id)
        .bind(&r.kind)
        .bind(r.seed as i64)
        .bind(&r.sim_config_json)
        .bind(r.policy_checkpoint_id)
        .bind(&r.actions_json)
        .bind(&r.final_state_hash)
        .bind(&r.outcome)
        .execute(&self.pool)
        .await?;
        Ok(())
    }

    pub async fn get_recording(&self, id: &str) -> DbResult<Option<RecordingRow>> {
        let r: Option<RecTuple> = sqlx::query_as(
            "SELECT id, run_id, kind, seed, sim_config_json, policy_checkpoint_id, actions_json, final_state_hash, outcome, created_at \
             FROM recordings WHERE id = ?",
        )
        .bind(id)
        .fetch_optional(&self.pool)
        .await?;
        let json = |s: &str, what: &str| serde_json::from_str(s).map_err(|e| DbError::Corrupt(format!("recordings.{what}: {e}")));
        r.map(|(id, run_id, kind, seed, cfg, ck, actions, hash, outcome, created_at)| {
            Ok(RecordingRow {
                id,
                run_id,
                kind,
                seed: seed as u64,
                sim_config: json(&cfg, "sim_config_json")?,
                policy_checkpoint_id: ck,
                actions: json(&actions, "actions_json")?,
                final_state_hash: hash,
                outcome,
                created_at,
            })
        })
        .transpose()
    }

    pub async fn insert_advice(&self, run_id: i64, recording_id: Option<&str>, advised_steps: u32, accepted: bool, reason: Option<&str>) -> DbResult<i64> {
        let id = sqlx::query_scalar("INSERT INTO advice (run_id, recording_id, advised_steps, accepted, reason) VALUES (?, ?, ?, ?, ?) RETURNING id")
            .bind(run_id)
            .bind(recording_id)
            .bind(advised_steps as i64)
            .bind(accepted as i64)
            .bind(reason)
            .fetch_one(&self.pool)
            .await?;
        Ok(id)
    }

    /// (accepted advised episodes, rejected ones) for a run.
    pub async fn advice_counts(&self, run_id: i64) -> DbResult<(u64, u64)> {
        let (a, r): (i64, i64) = sqlx::query_as(
            "SELECT coalesce(sum(accepted), 0), coalesce(sum(1 - accepted), 0) FROM advice WHERE run_id = ?",
        )
        .bind(run_id)
        .fetch_one(&self.pool)
        .await?;
        Ok((a as u64, r as u64))
    }
}
