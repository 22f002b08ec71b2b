//! A study's report: its cells read from the store (each run's learning curve and its
//! policy's test) and handed to `landing-study`, which aggregates and renders them.

use landing_db::{Db, RunStatus, StudyRow};
use landing_sim::evaluate::EvalReport;
use landing_study::{build_report, CellResult, ReportOptions, StudyReport};

/// The report of study `study` as it stands (cells not yet tested are counted, not averaged).
pub async fn study_report(db: &Db, study: &StudyRow) -> anyhow::Result<StudyReport> {
    let mut cells = Vec::new();
    for cell in db.study_cells(study.id).await? {
        let Some(run_id) = cell.run_id else { continue };
        let evaluation = match (cell.evaluation_id, cell.evaluation_status) {
            (Some(id), Some(RunStatus::Completed)) => db
                .get_evaluation(id)
                .await?
                .and_then(|e| e.report)
                .map(serde_json::from_value::<EvalReport>)
                .transpose()
                .map_err(|e| anyhow::anyhow!("evaluation of cell {}: {e}", cell.cell_idx))?,
            _ => None,
        };
        cells.push(CellResult {
            algo: cell.algo.unwrap_or_default(),
            scenario: cell.scenario.unwrap_or_default(),
            variant: cell.variant,
            seed: cell.seed.unwrap_or_default(),
            run_id,
            run_status: cell.run_status.map(|s| s.as_str()).unwrap_or("deleted").to_string(),
            episodes: db.episode_outcomes(run_id).await?,
            evaluation,
        });
    }
    let opts = ReportOptions {
        title: format!("Study {}: {}", study.id, study.name),
        ..Default::default()
    };
    Ok(build_report(&cells, &opts))
}
