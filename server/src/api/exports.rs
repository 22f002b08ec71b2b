//! Downloads of a run: its stored config, and its per-episode metrics as CSV and as
//! W&B-style JSON lines (`{"_step": episode_idx, "<metric>": value, ...}`), each sent as an
//! attachment with a file name.

use axum::extract::State;
use axum::http::header;
use axum::response::IntoResponse;
use landing_db::EpisodeRow;
use serde_json::{Map, Value};

use super::error::{ApiError, ApiResult, ErrorBody};
use super::extract::ApiPath;
use super::runs::find_run;
use crate::app::AppState;

/// Episodes read from the store at a time.
const PAGE: u32 = 5000;

/// `body` as a download named `file_name`.
pub(super) fn attachment(
    content_type: &'static str,
    file_name: String,
    body: String,
) -> impl IntoResponse {
    (
        [
            (header::CONTENT_TYPE, content_type.to_string()),
            (header::CONTENT_DISPOSITION, format!("attachment; filename=\"{file_name}\"")),
        ],
        body,
    )
}

async fn all_episodes(s: &AppState, run_id: i64) -> ApiResult<Vec<EpisodeRow>> {
    let mut out = Vec::new();
    loop {
        let page = s.db.list_episodes(run_id, out.len() as u32, PAGE).await?;
        let n = page.len();
        out.extend(page);
        if n < PAGE as usize {
            return Ok(out);
        }
    }
}

/// One episode as flat (name, scalar) pairs: the row's own columns, then its metrics (an
/// array of numbers becomes `name_0`, `name_1`, ...; nulls are left out).
fn flat(e: &EpisodeRow) -> Vec<(String, Value)> {
    let mut out = vec![
        ("episode_return".to_string(), Value::from(e.episode_return)),
        ("success".to_string(), Value::Bool(e.success)),
    ];
    if let Value::Object(m) = &e.metrics {
        for (k, v) in m {
            if matches!(k.as_str(), "episode_idx" | "episode_return" | "success") {
                continue;
            }
            match v {
                Value::Null | Value::Object(_) => {}
                Value::Array(items) => {
                    for (i, x) in items.iter().enumerate() {
                        if !(x.is_null() || x.is_object() || x.is_array()) {
                            out.push((format!("{k}_{i}"), x.clone()));
                        }
                    }
                }
                _ => out.push((k.clone(), v.clone())),
            }
        }
    }
    if let Some(id) = &e.recording_id {
        out.push(("recording_id".to_string(), Value::String(id.to_string())));
    }
    out
}

fn csv_cell(v: &Value) -> String {
    let text = match v {
        Value::String(s) => s.clone(),
        other => other.to_string(),
    };
    if text.contains([',', '"', '\n', '\r']) {
        format!("\"{}\"", text.replace('"', "\"\""))
    } else {
        text
    }
}

/// The CSV of a run's episodes: `episode_idx`, then every column any episode has, in the
/// order they first appear; a value an episode lacks is empty.
pub fn metrics_csv(episodes: &[EpisodeRow]) -> String {
    let rows: Vec<Vec<(String, Value)>> = episodes.iter().map(flat).collect();
    let mut columns: Vec<String> = Vec::new();
    for row in &rows {
        for (k, _) in row {
            if !columns.contains(k) {
                columns.push(k.clone());
            }
        }
    }
    let mut out = String::from("episode_idx");
    for c in &columns {
        out.push(',');
        out.push_str(&csv_cell(&Value::String(c.clone())));
    }
    out.push('\n');
    for (e, row) in episodes.iter().zip(&rows) {
        out.push_str(&e.episode_idx.to_string());
        for c in &columns {
            out.push(',');
            if let Some((_, v)) = row.iter().find(|(k, _)| k == c) {
                out.push_str(&csv_cell(v));
            }
        }
        out.push('\n');
    }
    out
}

/// One JSON object per episode and line, as W&B's history rows: `_step` is the episode's
/// index (from 0), the other keys its metrics.
pub fn metrics_jsonl(episodes: &[EpisodeRow]) -> String {
    let mut out = String::new();
    for e in episodes {
        let mut m = Map::new();
        m.insert("_step".into(), Value::from(e.episode_idx));
        m.extend(flat(e));
        out.push_str(&Value::Object(m).to_string());
        out.push('\n');
    }
    out
}

/// The run's training config as stored (with its `version`): what `POST /api/runs` takes
/// back as `config` to train the same run again.
#[utoipa::path(get, path = "/api/runs/{id}/config.json", params(("id" = i64, Path, minimum = 1, maximum = 9223372036854775807_i64)), tag = "runs",
    responses((status = 200, content_type = "application/json", body = Object, description = "The stored TrainConfig, as an attachment"), (status = 404, body = ErrorBody)))]
pub async fn run_config(
    State(s): State<AppState>,
    ApiPath(id): ApiPath<i64>,
) -> ApiResult<impl IntoResponse> {
    let run = find_run(&s, id).await?;
    let text =
        serde_json::to_string_pretty(&run.config).map_err(|e| ApiError::Internal(e.into()))?;
    Ok(attachment("application/json", format!("run-{id}-config.json"), text + "\n"))
}

/// Every episode's metrics as CSV: a header row, then one row per episode.
#[utoipa::path(get, path = "/api/runs/{id}/metrics.csv", params(("id" = i64, Path, minimum = 1, maximum = 9223372036854775807_i64)), tag = "runs",
    responses((status = 200, content_type = "text/csv", body = String, description = "`episode_idx`, then every metric an episode has"), (status = 404, body = ErrorBody)))]
pub async fn run_metrics_csv(
    State(s): State<AppState>,
    ApiPath(id): ApiPath<i64>,
) -> ApiResult<impl IntoResponse> {
    find_run(&s, id).await?;
    let episodes = all_episodes(&s, id).await?;
    Ok(attachment(
        "text/csv; charset=utf-8",
        format!("run-{id}-metrics.csv"),
        metrics_csv(&episodes),
    ))
}

/// Every episode's metrics as JSON lines in W&B's history format (`_step`, then the metrics),
/// for `wandb sync`-style importers and anything that reads JSON lines.
#[utoipa::path(get, path = "/api/runs/{id}/metrics.jsonl", params(("id" = i64, Path, minimum = 1, maximum = 9223372036854775807_i64)), tag = "runs",
    responses((status = 200, content_type = "application/x-ndjson", body = String, description = "One JSON object per episode and line"), (status = 404, body = ErrorBody)))]
pub async fn run_metrics_jsonl(
    State(s): State<AppState>,
    ApiPath(id): ApiPath<i64>,
) -> ApiResult<impl IntoResponse> {
    find_run(&s, id).await?;
    let episodes = all_episodes(&s, id).await?;
    Ok(attachment(
        "application/x-ndjson",
        format!("run-{id}-metrics.jsonl"),
        metrics_jsonl(&episodes),
    ))
}

#[cfg(test)]
mod tests {
    use serde_json::json;

    use super::*;

    fn episode(idx: u32, metrics: Value) -> EpisodeRow {
        EpisodeRow {
            episode_idx: idx,
            episode_return: 1.5,
            success: idx == 1,
            metrics,
            recording_id: None,
        }
    }

    #[test]
    fn csv_has_every_column_and_quotes_what_needs_it() {
        let eps = [
            episode(
                0,
                json!({"episode_idx": 0, "outcome": "crashed, hard", "landing_point_lp_m": null}),
            ),
            episode(
                1,
                json!({"outcome": "landed", "landing_point_lp_m": [0.1, -0.2], "mean_critic_loss": 2.0}),
            ),
        ];
        let csv = metrics_csv(&eps);
        let lines: Vec<&str> = csv.lines().collect();
        assert_eq!(lines[0], "episode_idx,episode_return,success,outcome,landing_point_lp_m_0,landing_point_lp_m_1,mean_critic_loss");
        assert_eq!(lines[1], "0,1.5,false,\"crashed, hard\",,,");
        assert_eq!(lines[2], "1,1.5,true,landed,0.1,-0.2,2.0");
    }

    #[test]
    fn jsonl_is_one_step_per_line() {
        let eps =
            [episode(0, json!({"updates": 3, "mean_critic_loss": null})), episode(1, json!({}))];
        let text = metrics_jsonl(&eps);
        let rows: Vec<Value> = text.lines().map(|l| serde_json::from_str(l).unwrap()).collect();
        assert_eq!(
            rows[0],
            json!({"_step": 0, "episode_return": 1.5, "success": false, "updates": 3})
        );
        assert_eq!(rows[1]["_step"], 1);
    }
}
