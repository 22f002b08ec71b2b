//! Recorded episodes (for replay links) and advice received for runs.

use serde::Serialize;

use crate::text_column::text_enum;
use crate::{now_text, Db, DbError, DbResult, Engine};

/// What a recorded episode was; stored as the same snake_case text as in JSON.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, serde::Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
#[serde(rename_all = "snake_case")]
pub enum RecordingKind {
    /// A training episode (one per run and episode index).
    Training,
    /// An evaluation trial (one per evaluation and trial index).
    Evaluation,
    /// An episode flown in the browser and shared.
    Live,
    /// An episode flown in the browser with a run's policy while a user gave advice.
    Advised,
}
text_enum!(RecordingKind { Training => "training", Evaluation => "evaluation", Live => "live", Advised => "advised" });

/// A recording's id, the only thing a replay link (`/replay/<id>`) carries: 96 random bits
/// as [`RecordingId::HEX_DIGITS`] lowercase hex digits. Parsing refuses anything else; in
/// JSON and in the database it is that text.
/// Rows are decoded as stored: the table holds only ids made by [`RecordingId::from_bits`]
/// or parsed.
#[derive(Clone, Debug, PartialEq, Eq, Hash, Serialize, serde::Deserialize)]
#[serde(try_from = "String", into = "String")]
pub struct RecordingId(String);

/// Why a string is not a [`RecordingId`].
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
#[error("must be {} lowercase hex digits (0-9, a-f)", RecordingId::HEX_DIGITS)]
pub struct RecordingIdError;

impl RecordingId {
    pub const HEX_DIGITS: usize = 24;

    pub fn parse(s: &str) -> Result<Self, RecordingIdError> {
        let lower_hex = |b: &u8| b.is_ascii_digit() || (b'a'..=b'f').contains(b);
        if s.len() != Self::HEX_DIGITS || !s.as_bytes().iter().all(lower_hex) {
            return Err(RecordingIdError);
        }
        Ok(RecordingId(s.to_string()))
    }

    /// The id of 96 bits (the caller draws them from a cryptographic generator).
    pub fn from_bits(bits: [u8; 12]) -> Self {
        RecordingId(bits.iter().map(|b| format!("{b:02x}")).collect())
    }

    pub fn as_str(&self) -> &str {
        &self.0
    }
}

impl sqlx::Type<sqlx::any::Any> for RecordingId {
    fn type_info() -> sqlx::any::AnyTypeInfo {
        crate::text_column::text_type_info()
    }
    fn compatible(ty: &sqlx::any::AnyTypeInfo) -> bool {
        crate::text_column::text_compatible(ty)
    }
}

impl<'q> sqlx::Encode<'q, sqlx::any::Any> for RecordingId {
    fn encode_by_ref(
        &self,
        buf: &mut <sqlx::any::Any as sqlx::Database>::ArgumentBuffer,
    ) -> Result<sqlx::encode::IsNull, sqlx::error::BoxDynError> {
        crate::text_column::encode_text(&self.0, buf)
    }
}

impl<'r> sqlx::Decode<'r, sqlx::any::Any> for RecordingId {
    fn decode(value: sqlx::any::AnyValueRef<'r>) -> Result<Self, sqlx::error::BoxDynError> {
        Ok(RecordingId(crate::text_column::decode_text(value)?.to_owned()))
    }
}

impl std::fmt::Display for RecordingId {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.0)
    }
}

impl TryFrom<String> for RecordingId {
    type Error = RecordingIdError;
    fn try_from(s: String) -> Result<Self, Self::Error> {
        Self::parse(&s)
    }
}

impl From<RecordingId> for String {
    fn from(id: RecordingId) -> String {
        id.0
    }
}

#[derive(Clone, Debug)]
pub struct NewRecording {
    pub id: RecordingId,
    pub run_id: Option<i64>,
    pub kind: RecordingKind,
    pub seed: u64,
    pub sim_config_json: String,
    pub policy_checkpoint_id: Option<i64>,
    pub actions_json: String,
    pub final_state_hash: String,
    pub outcome: Option<String>,
    /// The training episode, or the evaluation trial (condition * trials + trial).
    pub episode_idx: Option<u32>,
    pub evaluation_id: Option<i64>,
}

#[derive(Clone, Debug, Serialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
pub struct RecordingRow {
    #[cfg_attr(feature = "openapi", schema(value_type = String))]
    pub id: RecordingId,
    pub run_id: Option<i64>,
    pub kind: RecordingKind,
    pub seed: u64,
    #[cfg_attr(feature = "openapi", schema(value_type = Object))]
    pub sim_config: serde_json::Value,
    pub policy_checkpoint_id: Option<i64>,
    #[cfg_attr(feature = "openapi", schema(value_type = Object))]
    pub actions: serde_json::Value,
    pub final_state_hash: String,
    pub outcome: Option<String>,
    pub episode_idx: Option<u32>,
    pub evaluation_id: Option<i64>,
    pub created_at: String,
}

/// A recording in a list: its link and what it was, without the action log.
#[derive(Clone, Debug, Serialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
pub struct RecordingSummary {
    #[cfg_attr(feature = "openapi", schema(value_type = String))]
    pub id: RecordingId,
    pub kind: RecordingKind,
    pub seed: u64,
    pub episode_idx: Option<u32>,
    pub outcome: Option<String>,
    pub steps: u32,
}

/// An accepted advised episode as the trainer needs it again after a restart.
#[derive(Clone, Debug, PartialEq)]
pub struct StoredAdvice {
    pub id: i64,
    /// Episodes trained when the trainer took it in (none: not yet).
    pub fed_before_episode: Option<u32>,
    pub transitions_json: String,
}

type RecTuple = (
    RecordingId,
    Option<i64>,
    RecordingKind,
    i64,
    String,
    Option<i64>,
    String,
    String,
    Option<String>,
    Option<i64>,
    Option<i64>,
    String,
);

/// The insert of one recording, as a macro so that queries stay `&'static str` literals.
macro_rules! insert_recording_sql {
    ($conflict:literal) => {
        concat!(
            "INSERT INTO recordings (id, run_id, kind, seed, sim_config_json, policy_checkpoint_id, actions_json, \
             final_state_hash, outcome, episode_idx, evaluation_id) VALUES ($1, $2, $3, $4, $5, $6, $7, $8, $9, $10, $11) ",
            $conflict
        )
    };
}

/// Binds a [`NewRecording`] to one of the inserts above.
macro_rules! bind_recording {
    ($q:expr, $r:expr) => {
        $q.bind(&$r.id)
            .bind($r.run_id)
            .bind($r.kind)
            .bind($r.seed as i64)
            .bind(&$r.sim_config_json)
            .bind($r.policy_checkpoint_id)
            .bind(&$r.actions_json)
            .bind(&$r.final_state_hash)
            .bind(&$r.outcome)
            .bind($r.episode_idx.map(i64::from))
            .bind($r.evaluation_id)
    };
}

/// A training episode recomputed after a resume keeps its recording's id (and link).
pub(crate) const UPSERT_TRAINING_RECORDING: &str = insert_recording_sql!(
    "ON CONFLICT (run_id, episode_idx) WHERE kind = 'training' DO UPDATE SET seed = excluded.seed, \
     sim_config_json = excluded.sim_config_json, actions_json = excluded.actions_json, \
     final_state_hash = excluded.final_state_hash, outcome = excluded.outcome RETURNING id"
);

pub(crate) fn bind_new_recording<'q>(
    q: sqlx::query::Query<'q, sqlx::any::Any, sqlx::any::AnyArguments>,
    r: &'q NewRecording,
) -> sqlx::query::Query<'q, sqlx::any::Any, sqlx::any::AnyArguments> {
    bind_recording!(q, r)
}

impl Db {
    pub async fn insert_recording(&self, r: &NewRecording) -> DbResult<()> {
        bind_recording!(sqlx::query(insert_recording_sql!("")), r).execute(&self.pool).await?;
        Ok(())
    }

    /// Stores an evaluation's trials and then its report, in one transaction: a
    /// completed evaluation always has all its recordings.
    pub async fn complete_evaluation(
        &self,
        evaluation_id: i64,
        report_json: &str,
        trials: &[NewRecording],
    ) -> DbResult<()> {
        let mut tx = self.pool.begin().await?;
        for r in trials {
            bind_recording!(sqlx::query(insert_recording_sql!("")), r).execute(&mut *tx).await?;
        }
        sqlx::query(
            "UPDATE evaluations SET status = 'completed', report_json = $2, error = NULL, \
             finished_at = $3 WHERE id = $1",
        )
        .bind(evaluation_id)
        .bind(report_json)
        .bind(now_text())
        .execute(&mut *tx)
        .await?;
        tx.commit().await?;
        Ok(())
    }

    /// An evaluation's trial recordings in trial order.
    pub async fn list_evaluation_recordings(
        &self,
        evaluation_id: i64,
    ) -> DbResult<Vec<RecordingSummary>> {
        // id, kind, seed, episode_idx, outcome, number of actions
        type Row = (RecordingId, RecordingKind, i64, Option<i64>, Option<String>, i64);
        let sql = match self.engine {
            Engine::Sqlite => {
                "SELECT id, kind, seed, episode_idx, outcome, json_array_length(actions_json) \
                 FROM recordings WHERE evaluation_id = $1 ORDER BY episode_idx"
            }
            Engine::Postgres => {
                "SELECT id, kind, seed, episode_idx, outcome, json_array_length(actions_json::json) \
                 FROM recordings WHERE evaluation_id = $1 ORDER BY episode_idx"
            }
        };
        let rows: Vec<Row> = sqlx::query_as(sql).bind(evaluation_id).fetch_all(&self.pool).await?;
        Ok(rows
            .into_iter()
            .map(|(id, kind, seed, episode_idx, outcome, steps)| RecordingSummary {
                id,
                kind,
                seed: seed as u64,
                episode_idx: episode_idx.map(|i| i as u32),
                outcome,
                steps: steps as u32,
            })
            .collect())
    }

    pub async fn get_recording(&self, id: &RecordingId) -> DbResult<Option<RecordingRow>> {
        let r: Option<RecTuple> = sqlx::query_as(
            "SELECT id, run_id, kind, seed, sim_config_json, policy_checkpoint_id, actions_json, final_state_hash, outcome, \
             episode_idx, evaluation_id, created_at FROM recordings WHERE id = $1",
        )
        .bind(id)
        .fetch_optional(&self.pool)
        .await?;
        let json = |s: &str, what: &str| {
            serde_json::from_str(s).map_err(|e| DbError::Corrupt(format!("recordings.{what}: {e}")))
        };
        r.map(
            |(
                id,
                run_id,
                kind,
                seed,
                cfg,
                ck,
                actions,
                hash,
                outcome,
                episode_idx,
                evaluation_id,
                created_at,
            )| {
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
                    episode_idx: episode_idx.map(|i| i as u32),
                    evaluation_id,
                    created_at,
                })
            },
        )
        .transpose()
    }

    /// Stores a received advised episode; an accepted one carries its transitions (JSON) for
    /// the trainer, which are kept so that a restart can feed them again.
    pub async fn insert_advice(
        &self,
        run_id: i64,
        recording_id: Option<&RecordingId>,
        advised_steps: u32,
        accepted: bool,
        reason: Option<&str>,
        transitions_json: Option<&str>,
    ) -> DbResult<i64> {
        let id = sqlx::query_scalar(
            "INSERT INTO advice (run_id, recording_id, advised_steps, accepted, reason, transitions_json) VALUES ($1, $2, $3, $4, $5, $6) RETURNING id",
        )
        .bind(run_id)
        .bind(recording_id)
        .bind(advised_steps as i64)
        .bind(accepted as i64)
        .bind(reason)
        .bind(transitions_json)
        .fetch_one(&self.pool)
        .await?;
        Ok(id)
    }

    /// Records that the trainer took in these advised episodes after `episodes_done` episodes.
    pub async fn set_advice_fed(&self, ids: &[i64], episodes_done: u32) -> DbResult<()> {
        let mut tx = self.pool.begin().await?;
        for id in ids {
            sqlx::query("UPDATE advice SET fed_before_episode = $1 WHERE id = $2")
                .bind(episodes_done as i64)
                .bind(id)
                .execute(&mut *tx)
                .await?;
        }
        tx.commit().await?;
        Ok(())
    }

    /// The accepted advised episodes of a run that a trainer resumed after `episodes_done`
    /// episodes has not seen: those fed at or after that point, and those never fed (last),
    /// each in the order it was fed or received.
    pub async fn advice_to_feed(
        &self,
        run_id: i64,
        episodes_done: u32,
    ) -> DbResult<Vec<StoredAdvice>> {
        let rows: Vec<(i64, Option<i64>, String)> = sqlx::query_as(
            "SELECT id, fed_before_episode, transitions_json FROM advice \
             WHERE run_id = $1 AND accepted = 1 AND transitions_json IS NOT NULL \
               AND (fed_before_episode IS NULL OR fed_before_episode >= $2) \
             ORDER BY fed_before_episode IS NULL, fed_before_episode, id",
        )
        .bind(run_id)
        .bind(episodes_done as i64)
        .fetch_all(&self.pool)
        .await?;
        Ok(rows
            .into_iter()
            .map(|(id, fed, transitions_json)| StoredAdvice {
                id,
                fed_before_episode: fed.map(|e| e as u32),
                transitions_json,
            })
            .collect())
    }

    /// Accepted advised episodes of a run that the trainer has not taken in yet.
    /// Accepted advice for a run that no trainer has taken in yet, oldest first: what a
    /// worker on another machine than the server that accepted it feeds its trainer.
    pub async fn advice_unfed(&self, run_id: i64) -> DbResult<Vec<StoredAdvice>> {
        let rows: Vec<(i64, String)> = sqlx::query_as(
            "SELECT id, transitions_json FROM advice WHERE run_id = $1 AND accepted = 1 \
             AND transitions_json IS NOT NULL AND fed_before_episode IS NULL ORDER BY id",
        )
        .bind(run_id)
        .fetch_all(&self.pool)
        .await?;
        Ok(rows
            .into_iter()
            .map(|(id, transitions_json)| StoredAdvice {
                id,
                fed_before_episode: None,
                transitions_json,
            })
            .collect())
    }

    pub async fn advice_pending(&self, run_id: i64) -> DbResult<u64> {
        let n: i64 = sqlx::query_scalar("SELECT count(*) FROM advice WHERE run_id = $1 AND accepted = 1 AND transitions_json IS NOT NULL AND fed_before_episode IS NULL")
            .bind(run_id)
            .fetch_one(&self.pool)
            .await?;
        Ok(n as u64)
    }

    /// (accepted advised episodes, rejected ones) for a run.
    pub async fn advice_counts(&self, run_id: i64) -> DbResult<(u64, u64)> {
        let (a, r): (i64, i64) = sqlx::query_as(
            "SELECT CAST(coalesce(sum(accepted), 0) AS BIGINT), CAST(coalesce(sum(1 - accepted), 0) AS BIGINT) \
             FROM advice WHERE run_id = $1",
        )
        .bind(run_id)
        .fetch_one(&self.pool)
        .await?;
        Ok((a as u64, r as u64))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_recording_id_is_twenty_four_lowercase_hex_digits() {
        let id = RecordingId::from_bits([0xab, 0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 0xff]);
        assert_eq!(id.as_str(), "ab00010203040506070809ff");
        assert_eq!(RecordingId::parse(id.as_str()), Ok(id.clone()));
        for bad in [
            "",
            "nope",
            "ab000102030405060708090",   // 23 digits
            "ab000102030405060708090ff", // 25
            "AB00010203040506070809FF",  // upper case
            "ab00010203040506070809fg",  // not hex
            "../102030405060708090aff",  // a path
        ] {
            assert_eq!(RecordingId::parse(bad), Err(RecordingIdError), "{bad:?}");
        }
        let json = serde_json::to_string(&id).unwrap();
        assert_eq!(json, "\"ab00010203040506070809ff\"");
        assert_eq!(serde_json::from_str::<RecordingId>(&json).unwrap(), id);
        assert!(serde_json::from_str::<RecordingId>("\"nope\"").is_err());
    }
}
