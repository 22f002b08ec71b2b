//! Studies: create (a matrix of runs and the test of every policy), list, get, cells,
//! cancel, delete, and the report as JSON, Markdown and self-contained HTML.

use axum::extract::State;
use axum::http::{header, StatusCode};
use axum::response::IntoResponse;
use axum::Json;
use landing_db::{StudyCellRow, StudyRow, StudyStatus};
use serde::Deserialize;
use utoipa::IntoParams;

use super::error::{ApiError, ApiResult, ErrorBody};
use super::extract::{ApiJson, ApiPath, ApiQuery};
use crate::app::AppState;
use crate::studies::plan::{plan, CreateStudy};
use crate::studies::report::study_report;

async fn find_study(s: &AppState, id: i64) -> ApiResult<StudyRow> {
    s.db.get_study(id).await?.ok_or_else(|| ApiError::NotFound(format!("study {id}")))
}

/// Launches a study: every run of its matrix is queued at once and trained by the job
/// runner (`--max-jobs` at a time); each completed run's policy is then tested.
#[utoipa::path(post, path = "/api/studies", request_body = CreateStudy, tag = "studies",
    responses((status = 201, body = StudyRow), (status = 422, body = ErrorBody)))]
pub async fn create_study(
    State(s): State<AppState>,
    ApiJson(req): ApiJson<CreateStudy>,
) -> ApiResult<impl IntoResponse> {
    let planned = plan(req)?;
    let id = s.studies.create(planned).await?;
    Ok((StatusCode::CREATED, Json(find_study(&s, id).await?)))
}

#[utoipa::path(get, path = "/api/studies", tag = "studies",
    responses((status = 200, body = Vec<StudyRow>)))]
pub async fn list_studies(State(s): State<AppState>) -> ApiResult<Json<Vec<StudyRow>>> {
    Ok(Json(s.db.list_studies().await?))
}

#[utoipa::path(get, path = "/api/studies/{id}", params(("id" = i64, Path, minimum = 1, maximum = 9223372036854775807_i64)), tag = "studies",
    responses((status = 200, body = StudyRow), (status = 404, body = ErrorBody)))]
pub async fn get_study(
    State(s): State<AppState>,
    ApiPath(id): ApiPath<i64>,
) -> ApiResult<Json<StudyRow>> {
    Ok(Json(find_study(&s, id).await?))
}

/// The study's cells in matrix order, each with its run's and its test's state.
#[utoipa::path(get, path = "/api/studies/{id}/cells", params(("id" = i64, Path, minimum = 1, maximum = 9223372036854775807_i64)), tag = "studies",
    responses((status = 200, body = Vec<StudyCellRow>), (status = 404, body = ErrorBody)))]
pub async fn list_cells(
    State(s): State<AppState>,
    ApiPath(id): ApiPath<i64>,
) -> ApiResult<Json<Vec<StudyCellRow>>> {
    find_study(&s, id).await?;
    Ok(Json(s.db.study_cells(id).await?))
}

/// Cancels the study's unfinished runs and ends it (tests already queued still run).
#[utoipa::path(post, path = "/api/studies/{id}/cancel", params(("id" = i64, Path, minimum = 1, maximum = 9223372036854775807_i64)), tag = "studies",
    responses((status = 202, body = StudyRow), (status = 404, body = ErrorBody), (status = 409, body = ErrorBody)))]
pub async fn cancel_study(
    State(s): State<AppState>,
    ApiPath(id): ApiPath<i64>,
) -> ApiResult<impl IntoResponse> {
    let study = find_study(&s, id).await?;
    if !s.studies.cancel(id).await? {
        return Err(ApiError::Conflict(format!("study {id} is already {}", study.status.as_str())));
    }
    Ok((StatusCode::ACCEPTED, Json(find_study(&s, id).await?)))
}

#[derive(Debug, Deserialize, IntoParams)]
#[into_params(parameter_in = Query)]
#[serde(deny_unknown_fields)]
pub struct DeleteStudyQuery {
    /// Keep the study's runs as ordinary runs (default: they are deleted with it).
    pub keep_runs: Option<bool>,
}

/// Deletes an ended study and, unless `keep_runs`, its runs; a running one must be cancelled first.
#[utoipa::path(delete, path = "/api/studies/{id}", params(("id" = i64, Path, minimum = 1, maximum = 9223372036854775807_i64), DeleteStudyQuery), tag = "studies",
    responses((status = 204), (status = 404, body = ErrorBody), (status = 409, body = ErrorBody)))]
pub async fn delete_study(
    State(s): State<AppState>,
    ApiPath(id): ApiPath<i64>,
    ApiQuery(q): ApiQuery<DeleteStudyQuery>,
) -> ApiResult<StatusCode> {
    let study = find_study(&s, id).await?;
    if study.status == StudyStatus::Running {
        return Err(ApiError::Conflict(format!("study {id} is running: cancel it first")));
    }
    s.db.delete_study(id, !q.keep_runs.unwrap_or(false)).await?;
    Ok(StatusCode::NO_CONTENT)
}

/// The report as it stands: Tables III-V and the learning curves per group (algorithm,
/// scenario, variant) over seeds, the paper's figures beside them, and the comparisons
/// of the paper's ordering (bootstrap CIs over seeds, IQM, probability of improvement).
#[utoipa::path(get, path = "/api/studies/{id}/report", params(("id" = i64, Path, minimum = 1, maximum = 9223372036854775807_i64)), tag = "studies",
    responses((status = 200, body = Object), (status = 404, body = ErrorBody)))]
pub async fn report_json(
    State(s): State<AppState>,
    ApiPath(id): ApiPath<i64>,
) -> ApiResult<impl IntoResponse> {
    let study = find_study(&s, id).await?;
    Ok(Json(study_report(&s.db, &study).await?))
}

fn file_name(study: &StudyRow, ext: &str) -> String {
    let slug: String = study
        .name
        .chars()
        .map(|c| if c.is_ascii_alphanumeric() || c == '-' { c } else { '_' })
        .take(60)
        .collect();
    format!("study-{}-{slug}.{ext}", study.id)
}

/// The report as Markdown (GitHub tables), as a download.
#[utoipa::path(get, path = "/api/studies/{id}/report.md", params(("id" = i64, Path, minimum = 1, maximum = 9223372036854775807_i64)), tag = "studies",
    responses((status = 200, content_type = "text/markdown", body = String), (status = 404, body = ErrorBody)))]
pub async fn report_markdown(
    State(s): State<AppState>,
    ApiPath(id): ApiPath<i64>,
) -> ApiResult<impl IntoResponse> {
    let study = find_study(&s, id).await?;
    let report = study_report(&s.db, &study).await?;
    Ok(super::exports::attachment(
        "text/markdown; charset=utf-8",
        file_name(&study, "md"),
        landing_study::markdown::to_markdown(&report),
    ))
}

#[derive(Debug, Deserialize, IntoParams)]
#[into_params(parameter_in = Query)]
#[serde(deny_unknown_fields)]
pub struct HtmlReportQuery {
    /// Send it as a file to save (default: shown inline, as the dashboard does).
    pub download: Option<bool>,
}

/// The report as one self-contained HTML file with SVG figures (Figs. 10-14).
#[utoipa::path(get, path = "/api/studies/{id}/report.html", params(("id" = i64, Path, minimum = 1, maximum = 9223372036854775807_i64), HtmlReportQuery), tag = "studies",
    responses((status = 200, content_type = "text/html", body = String), (status = 404, body = ErrorBody)))]
pub async fn report_html(
    State(s): State<AppState>,
    ApiPath(id): ApiPath<i64>,
    ApiQuery(q): ApiQuery<HtmlReportQuery>,
) -> ApiResult<impl IntoResponse> {
    let study = find_study(&s, id).await?;
    let report = study_report(&s.db, &study).await?;
    let disposition = if q.download.unwrap_or(false) {
        format!("attachment; filename=\"{}\"", file_name(&study, "html"))
    } else {
        "inline".to_string()
    };
    Ok((
        [
            (header::CONTENT_TYPE, "text/html; charset=utf-8".to_string()),
            (header::CONTENT_DISPOSITION, disposition),
            // The document is data, not a page of the app: no script runs in it.
            (
                header::CONTENT_SECURITY_POLICY,
                "default-src 'none'; style-src 'unsafe-inline'; img-src data:".to_string(),
            ),
        ],
        landing_study::html::to_html(&report),
    ))
}
