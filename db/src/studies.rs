//! Studies: a matrix of runs (algorithm x scenario x variant x seed) stored as one object,
//! each cell linking its training run and, once tested, the evaluation of its policy.

use serde::Serialize;

use crate::runs::{insert_run_in, NewRun, RunStatus};
use crate::text_column::text_enum;
use crate::{now_text, seconds_between, Db, DbError, DbResult, Engine};

/// A study is running until every cell has ended (tested, or its run or test failed).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, serde::Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
#[serde(rename_all = "snake_case")]
pub enum StudyStatus {
    Running,
    Completed,
    Cancelled,
}

text_enum!(StudyStatus { Running => "running", Completed => "completed", Cancelled => "cancelled" });

/// One cell of a new study: the run it trains and the sweep values that made its config.
#[derive(Clone, Debug)]
pub struct NewStudyCell {
    /// '' for the base config, else a label such as `td3.actor_lr=0.0003`.
    pub variant: String,
    /// The values the variant set, as a JSON object (`{}` for the base config).
    pub variant_json: String,
    pub run: NewRun,
}

#[derive(Clone, Debug, Serialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
pub struct StudyRow {
    pub id: i64,
    pub name: String,
    /// The validated request the study was made from.
    #[cfg_attr(feature = "openapi", schema(value_type = Object))]
    pub spec: serde_json::Value,
    pub status: StudyStatus,
    pub cells_total: u32,
    /// Cells whose run has completed its training.
    pub cells_trained: u32,
    /// Cells whose policy test has completed.
    pub cells_tested: u32,
    /// Cells that ended without a test: their run or their test failed, was cancelled or
    /// interrupted, or the run was deleted.
    pub cells_failed: u32,
    pub created_at: String,
    pub finished_at: Option<String>,
}

/// A cell with the state of its run and of its test.
#[derive(Clone, Debug, Serialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
pub struct StudyCellRow {
    pub cell_idx: u32,
    pub variant: String,
    #[cfg_attr(feature = "openapi", schema(value_type = Object))]
    pub variant_values: serde_json::Value,
    /// Null once the run was deleted.
    pub run_id: Option<i64>,
    pub algo: Option<String>,
    pub scenario: Option<String>,
    pub seed: Option<u64>,
    pub run_status: Option<RunStatus>,
    pub episodes_done: Option<u32>,
    pub episodes_total: Option<u32>,
    pub evaluation_id: Option<i64>,
    pub evaluation_status: Option<RunStatus>,
    /// The test's mean success over its conditions, once it completed.
    pub mean_success_rate: Option<f64>,
}

impl StudyCellRow {
    /// Whether nothing more will happen to this cell: tested, or ended without a test.
    pub fn has_ended(&self) -> bool {
        match (self.run_status, self.evaluation_status) {
            (None, _) => true,
            (Some(_), Some(e)) => e.is_final(),
            (Some(r), None) => r.is_final() && r != RunStatus::Completed,
        }
    }

    /// Whether the cell ended without a completed test.
    pub fn has_failed(&self) -> bool {
        self.has_ended() && self.evaluation_status != Some(RunStatus::Completed)
    }
}

macro_rules! study_columns {
    () => {
        "s.id, s.name, s.spec_json, s.status, s.created_at, s.finished_at, \
         (SELECT count(*) FROM study_cells c WHERE c.study_id = s.id) AS cells_total, \
         (SELECT count(*) FROM study_cells c JOIN runs r ON r.id = c.run_id \
            WHERE c.study_id = s.id AND r.status = 'completed') AS cells_trained, \
         (SELECT count(*) FROM study_cells c JOIN evaluations e ON e.id = c.evaluation_id \
            WHERE c.study_id = s.id AND e.status = 'completed') AS cells_tested, \
         (SELECT count(*) FROM study_cells c LEFT JOIN runs r ON r.id = c.run_id \
            LEFT JOIN evaluations e ON e.id = c.evaluation_id WHERE c.study_id = s.id AND \
            (r.id IS NULL OR r.status IN ('failed', 'cancelled', 'interrupted') \
             OR e.status IN ('failed', 'cancelled', 'interrupted'))) AS cells_failed"
    };
}

type StudyTuple = (i64, String, String, StudyStatus, String, Option<String>, i64, i64, i64, i64);

fn study_row(
    (id, name, spec, status, created_at, finished_at, total, trained, tested, failed): StudyTuple,
) -> DbResult<StudyRow> {
    Ok(StudyRow {
        id,
        name,
        spec: serde_json::from_str(&spec)
            .map_err(|e| DbError::Corrupt(format!("studies.spec_json: {e}")))?,
        status,
        cells_total: total as u32,
        cells_trained: trained as u32,
        cells_tested: tested as u32,
        cells_failed: failed as u32,
        created_at,
        finished_at,
    })
}

type CellTuple = (
    i64,
    String,
    String,
    Option<i64>,
    Option<String>,
    Option<String>,
    Option<i64>,
    Option<RunStatus>,
    Option<i64>,
    Option<i64>,
    Option<i64>,
    Option<RunStatus>,
    Option<f64>,
);

impl Db {
    /// Stores a study, its runs (queued) and its cells in one transaction; the study's id
    /// and its runs' ids in cell order.
    pub async fn insert_study(
        &self,
        name: &str,
        spec_json: &str,
        cells: &[NewStudyCell],
    ) -> DbResult<(i64, Vec<i64>)> {
        let mut tx = self.pool.begin().await?;
        let study_id: i64 = sqlx::query_scalar(
            "INSERT INTO studies (name, spec_json, status) VALUES ($1, $2, 'running') RETURNING id",
        )
        .bind(name)
        .bind(spec_json)
        .fetch_one(&mut *tx)
        .await?;
        let mut run_ids = Vec::with_capacity(cells.len());
        for (idx, cell) in cells.iter().enumerate() {
            let run_id = insert_run_in(&mut tx, &cell.run).await?;
            sqlx::query(
                "INSERT INTO study_cells (study_id, cell_idx, variant, variant_json, run_id) \
                 VALUES ($1, $2, $3, $4, $5)",
            )
            .bind(study_id)
            .bind(idx as i64)
            .bind(&cell.variant)
            .bind(&cell.variant_json)
            .bind(run_id)
            .execute(&mut *tx)
            .await?;
            run_ids.push(run_id);
        }
        tx.commit().await?;
        Ok((study_id, run_ids))
    }

    pub async fn get_study(&self, id: i64) -> DbResult<Option<StudyRow>> {
        let r: Option<StudyTuple> =
            sqlx::query_as(concat!("SELECT ", study_columns!(), " FROM studies s WHERE s.id = $1"))
                .bind(id)
                .fetch_optional(&self.pool)
                .await?;
        r.map(study_row).transpose()
    }

    /// Every study, newest first.
    pub async fn list_studies(&self) -> DbResult<Vec<StudyRow>> {
        let rs: Vec<StudyTuple> = sqlx::query_as(concat!(
            "SELECT ",
            study_columns!(),
            " FROM studies s ORDER BY s.id DESC"
        ))
        .fetch_all(&self.pool)
        .await?;
        rs.into_iter().map(study_row).collect()
    }

    pub async fn studies_with_status(&self, status: StudyStatus) -> DbResult<Vec<i64>> {
        Ok(sqlx::query_scalar("SELECT id FROM studies WHERE status = $1 ORDER BY id")
            .bind(status)
            .fetch_all(&self.pool)
            .await?)
    }

    /// A study's cells in order, each with its run's and its test's state.
    pub async fn study_cells(&self, study_id: i64) -> DbResult<Vec<StudyCellRow>> {
        let sql = match self.engine {
            Engine::Sqlite => {
                "SELECT c.cell_idx, c.variant, c.variant_json, c.run_id, r.algo, r.scenario, r.seed, \
                 r.status, r.episodes_done, r.episodes_total, c.evaluation_id, e.status, \
                 CASE WHEN e.status = 'completed' \
                   THEN CAST(json_extract(e.report_json, '$.mean_success_rate') AS DOUBLE PRECISION) END \
                 FROM study_cells c LEFT JOIN runs r ON r.id = c.run_id \
                 LEFT JOIN evaluations e ON e.id = c.evaluation_id \
                 WHERE c.study_id = $1 ORDER BY c.cell_idx"
            }
            Engine::Postgres => {
                "SELECT c.cell_idx, c.variant, c.variant_json, c.run_id, r.algo, r.scenario, r.seed, \
                 r.status, r.episodes_done, r.episodes_total, c.evaluation_id, e.status, \
                 CASE WHEN e.status = 'completed' \
                   THEN CAST(e.report_json::json ->> 'mean_success_rate' AS DOUBLE PRECISION) END \
                 FROM study_cells c LEFT JOIN runs r ON r.id = c.run_id \
                 LEFT JOIN evaluations e ON e.id = c.evaluation_id \
                 WHERE c.study_id = $1 ORDER BY c.cell_idx"
            }
        };
        let rs: Vec<CellTuple> = sqlx::query_as(sql).bind(study_id).fetch_all(&self.pool).await?;
        rs.into_iter()
            .map(
                |(
                    idx,
                    variant,
                    values,
                    run_id,
                    algo,
                    scenario,
                    seed,
                    run_status,
                    done,
                    total,
                    eval_id,
                    eval_status,
                    success,
                )| {
                    Ok(StudyCellRow {
                        cell_idx: idx as u32,
                        variant,
                        variant_values: serde_json::from_str(&values).map_err(|e| {
                            DbError::Corrupt(format!("study_cells.variant_json: {e}"))
                        })?,
                        run_id,
                        algo,
                        scenario,
                        seed: seed.map(|s| s as u64),
                        run_status,
                        episodes_done: done.map(|d| d as u32),
                        episodes_total: total.map(|t| t as u32),
                        evaluation_id: eval_id,
                        evaluation_status: eval_status,
                        mean_success_rate: success,
                    })
                },
            )
            .collect()
    }

    /// Seconds its runs spent training and its tests took (each started to finished, summed).
    pub async fn study_job_seconds(&self, study_id: i64) -> DbResult<(f64, f64)> {
        let spans: Vec<(String, Option<String>, Option<String>)> = sqlx::query_as(
            "SELECT 'train', r.started_at, r.finished_at \
               FROM study_cells c JOIN runs r ON r.id = c.run_id WHERE c.study_id = $1 \
             UNION ALL SELECT 'test', e.started_at, e.finished_at \
               FROM study_cells c JOIN evaluations e ON e.id = c.evaluation_id WHERE c.study_id = $1",
        )
        .bind(study_id)
        .fetch_all(&self.pool)
        .await?;
        let (mut train_s, mut test_s) = (0.0, 0.0);
        for (what, started, finished) in spans {
            let (Some(started), Some(finished)) = (started, finished) else { continue };
            let seconds = seconds_between(&started, &finished).ok_or_else(|| {
                DbError::Corrupt(format!("study {study_id}: timestamps {started:?}, {finished:?}"))
            })?;
            if what == "train" {
                train_s += seconds;
            } else {
                test_s += seconds;
            }
        }
        Ok((train_s, test_s))
    }

    /// The study a run belongs to, if any.
    pub async fn study_of_run(&self, run_id: i64) -> DbResult<Option<i64>> {
        Ok(sqlx::query_scalar("SELECT study_id FROM study_cells WHERE run_id = $1 LIMIT 1")
            .bind(run_id)
            .fetch_optional(&self.pool)
            .await?)
    }

    /// Links a cell to the evaluation testing its policy (a new one replaces an interrupted one).
    pub async fn set_cell_evaluation(
        &self,
        study_id: i64,
        cell_idx: u32,
        evaluation_id: i64,
    ) -> DbResult<()> {
        sqlx::query(
            "UPDATE study_cells SET evaluation_id = $1 WHERE study_id = $2 AND cell_idx = $3",
        )
        .bind(evaluation_id)
        .bind(study_id)
        .bind(cell_idx as i64)
        .execute(&self.pool)
        .await?;
        Ok(())
    }

    /// Ends a running study (completed or cancelled); false if it was not running.
    pub async fn finish_study(&self, id: i64, status: StudyStatus) -> DbResult<bool> {
        let r = sqlx::query(
            "UPDATE studies SET status = $1, finished_at = $3 WHERE id = $2 AND status = 'running'",
        )
        .bind(status)
        .bind(id)
        .bind(now_text())
        .execute(&self.pool)
        .await?;
        Ok(r.rows_affected() > 0)
    }

    /// Deletes a study, its cells and, with `with_runs`, its runs (with everything they
    /// stored); false if there was no such study.
    pub async fn delete_study(&self, id: i64, with_runs: bool) -> DbResult<bool> {
        let mut tx = self.pool.begin().await?;
        if with_runs {
            sqlx::query(
                "DELETE FROM runs WHERE id IN (SELECT run_id FROM study_cells WHERE study_id = $1)",
            )
            .bind(id)
            .execute(&mut *tx)
            .await?;
        }
        let r = sqlx::query("DELETE FROM studies WHERE id = $1").bind(id).execute(&mut *tx).await?;
        tx.commit().await?;
        Ok(r.rows_affected() > 0)
    }
}
