//! Evaluation jobs and their reports.

use serde::Serialize;

use crate::runs::RunStatus;
use crate::{now_text, Db, DbError, DbResult};

#[derive(Clone, Debug, Serialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
pub struct EvaluationRow {
    pub id: i64,
    pub run_id: Option<i64>,
    pub checkpoint_id: Option<i64>,
    pub status: RunStatus,
    #[cfg_attr(feature = "openapi", schema(value_type = Object))]
    pub settings: serde_json::Value,
    #[cfg_attr(feature = "openapi", schema(value_type = Option<Object>))]
    pub report: Option<serde_json::Value>,
    pub error: Option<String>,
    pub created_at: String,
    pub finished_at: Option<String>,
}

type EvalTuple = (
    i64,
    Option<i64>,
    Option<i64>,
    RunStatus,
    String,
    Option<String>,
    Option<String>,
    String,
    Option<String>,
);

fn row(
    (id, run_id, checkpoint_id, status, settings, report, error, created_at, finished_at): EvalTuple,
) -> DbResult<EvaluationRow> {
    let json = |s: &str, what: &str| {
        serde_json::from_str(s).map_err(|e| DbError::Corrupt(format!("evaluations.{what}: {e}")))
    };
    Ok(EvaluationRow {
        id,
        run_id,
        checkpoint_id,
        status,
        settings: json(&settings, "settings_json")?,
        report: report.as_deref().map(|r| json(r, "report_json")).transpose()?,
        error,
        created_at,
        finished_at,
    })
}

macro_rules! columns {
    () => {
        "id, run_id, checkpoint_id, status, settings_json, report_json, error, created_at, finished_at"
    };
}

impl Db {
    pub async fn insert_evaluation(
        &self,
        run_id: Option<i64>,
        checkpoint_id: Option<i64>,
        settings_json: &str,
    ) -> DbResult<i64> {
        let id = sqlx::query_scalar("INSERT INTO evaluations (run_id, checkpoint_id, status, settings_json) VALUES ($1, $2, 'queued', $3) RETURNING id")
            .bind(run_id)
            .bind(checkpoint_id)
            .bind(settings_json)
            .fetch_one(&self.pool)
            .await?;
        Ok(id)
    }

    pub async fn set_evaluation_status(
        &self,
        id: i64,
        status: RunStatus,
        report_json: Option<&str>,
        error: Option<&str>,
    ) -> DbResult<()> {
        sqlx::query(
            "UPDATE evaluations SET status = $2, report_json = coalesce($3, report_json), error = $4, \
             started_at = CASE WHEN $2 = 'running' THEN $5 ELSE started_at END, \
             finished_at = CASE WHEN $2 IN ('completed', 'failed', 'cancelled', 'interrupted') THEN $5 ELSE NULL END \
             WHERE id = $1",
        )
        .bind(id)
        .bind(status)
        .bind(report_json)
        .bind(error)
        .bind(now_text())
        .execute(&self.pool)
        .await?;
        Ok(())
    }

    pub async fn get_evaluation(&self, id: i64) -> DbResult<Option<EvaluationRow>> {
        let r: Option<EvalTuple> =
            sqlx::query_as(concat!("SELECT ", columns!(), " FROM evaluations WHERE id = $1"))
                .bind(id)
                .fetch_optional(&self.pool)
                .await?;
        r.map(row).transpose()
    }

    pub async fn list_evaluations(&self, run_id: i64) -> DbResult<Vec<EvaluationRow>> {
        let rs: Vec<EvalTuple> = sqlx::query_as(concat!(
            "SELECT ",
            columns!(),
            " FROM evaluations WHERE run_id = $1 ORDER BY id"
        ))
        .bind(run_id)
        .fetch_all(&self.pool)
        .await?;
        rs.into_iter().map(row).collect()
    }

    /// Evaluations left unfinished by a crash: marked interrupted at start-up.
    pub async fn interrupt_unfinished_evaluations(&self) -> DbResult<u64> {
        let r = sqlx::query(
            "UPDATE evaluations SET status = 'interrupted', error = 'server stopped during the evaluation; start it again', \
             finished_at = $1 WHERE status IN ('queued', 'running')",
        )
        .bind(now_text())
        .execute(&self.pool)
        .await?;
        Ok(r.rows_affected())
    }
}
