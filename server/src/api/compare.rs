//! Comparing runs or groups of seeds: per-episode mean with a 95 % confidence
//! interval (Student's t over the runs of a group).

use axum::extract::State;
use axum::Json;
use serde::{Deserialize, Serialize};
use utoipa::{IntoParams, ToSchema};

use super::error::{ApiError, ApiResult, ErrorBody};
use super::extract::ApiQuery;
use crate::app::AppState;

#[derive(Debug, Deserialize, IntoParams)]
#[into_params(parameter_in = Query)]
#[serde(deny_unknown_fields)]
pub struct CompareQuery {
    /// Groups of run ids: commas inside a group, semicolons between groups, e.g.
    /// `1,2,3;4,5,6` (each group is typically one algorithm over seeds); 1 to 10 groups
    /// of 1 to 50 runs. The pattern is [`parse_groups`]'s rule.
    #[param(pattern = "^[0-9]{1,18}(,[0-9]{1,18}){0,49}(;[0-9]{1,18}(,[0-9]{1,18}){0,49}){0,9}$")]
    pub groups: String,
}

#[derive(Debug, Serialize, ToSchema)]
pub struct EpisodeStat {
    pub episode_idx: u32,
    /// Runs of the group that have reached this episode.
    pub n: u32,
    pub return_mean: f64,
    /// Half-width of the 95 % confidence interval (null for n < 2).
    pub return_ci95: Option<f64>,
    pub success_mean: f64,
    pub success_ci95: Option<f64>,
}

#[derive(Debug, Serialize, ToSchema)]
pub struct GroupStats {
    pub label: String,
    pub run_ids: Vec<i64>,
    pub episodes: Vec<EpisodeStat>,
}

#[derive(Debug, Serialize, ToSchema)]
pub struct Comparison {
    pub groups: Vec<GroupStats>,
}

/// Two-sided 97.5 % quantiles of Student's t for 1..=30 degrees of freedom.
const T_975: [f64; 30] = [
    12.706, 4.303, 3.182, 2.776, 2.571, 2.447, 2.365, 2.306, 2.262, 2.228, 2.201, 2.179, 2.160,
    2.145, 2.131, 2.120, 2.110, 2.101, 2.093, 2.086, 2.080, 2.074, 2.069, 2.064, 2.060, 2.056,
    2.052, 2.048, 2.045, 2.042,
];

/// Mean and 95 % CI half-width of a sample.
pub fn mean_ci95(xs: &[f64]) -> (f64, Option<f64>) {
    let n = xs.len();
    if n == 0 {
        return (f64::NAN, None);
    }
    let mean = xs.iter().sum::<f64>() / n as f64;
    if n < 2 {
        return (mean, None);
    }
    let var = xs.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (n - 1) as f64;
    let t = T_975.get(n - 2).copied().unwrap_or(1.96);
    (mean, Some(t * (var / n as f64).sqrt()))
}

/// Most groups in a comparison, and runs in a group.
const MAX_GROUPS: usize = 10;
const MAX_GROUP_RUNS: usize = 50;

/// `1,2;3` into `[[1, 2], [3]]`: ids of 1 to 18 digits, no spaces, no empty item or group.
fn parse_groups(text: &str) -> ApiResult<Vec<Vec<i64>>> {
    let bad = |what: String| ApiError::BadRequest(format!("groups: {what}"));
    let mut groups = Vec::new();
    for g in text.split(';') {
        let mut ids = Vec::new();
        for item in g.split(',') {
            if item.is_empty() || item.len() > 18 || !item.bytes().all(|b| b.is_ascii_digit()) {
                return Err(bad(format!("`{item}` is not a run id (1 to 18 digits)")));
            }
            ids.push(item.parse::<i64>().map_err(|_| bad(format!("`{item}` is not a run id")))?);
        }
        if ids.len() > MAX_GROUP_RUNS {
            return Err(bad(format!("a group has at most {MAX_GROUP_RUNS} runs")));
        }
        groups.push(ids);
    }
    if groups.len() > MAX_GROUPS {
        return Err(bad(format!("give at most {MAX_GROUPS} groups")));
    }
    Ok(groups)
}

#[utoipa::path(get, path = "/api/compare", params(CompareQuery), tag = "runs",
    responses((status = 200, body = Comparison), (status = 400, body = ErrorBody), (status = 404, body = ErrorBody)))]
pub async fn compare(
    State(s): State<AppState>,
    ApiQuery(q): ApiQuery<CompareQuery>,
) -> ApiResult<Json<Comparison>> {
    let mut out = Vec::new();
    for ids in parse_groups(&q.groups)? {
        let mut per_run = Vec::new();
        let mut algos = Vec::new();
        for &id in &ids {
            let run =
                s.db.get_run(id).await?.ok_or_else(|| ApiError::NotFound(format!("run {id}")))?;
            if !algos.contains(&run.algo) {
                algos.push(run.algo.clone());
            }
            per_run.push(s.db.list_episodes(id, 0, u32::MAX).await?);
        }
        let max_len = per_run.iter().map(|e| e.len()).max().unwrap_or(0);
        let mut episodes = Vec::with_capacity(max_len);
        for idx in 0..max_len as u32 {
            let rows: Vec<_> = per_run
                .iter()
                .filter_map(|eps| eps.iter().find(|e| e.episode_idx == idx))
                .collect();
            if rows.is_empty() {
                continue;
            }
            let returns: Vec<f64> = rows.iter().map(|e| e.episode_return).collect();
            let successes: Vec<f64> =
                rows.iter().map(|e| if e.success { 1.0 } else { 0.0 }).collect();
            let (return_mean, return_ci95) = mean_ci95(&returns);
            let (success_mean, success_ci95) = mean_ci95(&successes);
            episodes.push(EpisodeStat {
                episode_idx: idx,
                n: rows.len() as u32,
                return_mean,
                return_ci95,
                success_mean,
                success_ci95,
            });
        }
        out.push(GroupStats {
            label: format!(
                "{} ({} run{})",
                algos.join("+"),
                ids.len(),
                if ids.len() == 1 { "" } else { "s" }
            ),
            run_ids: ids,
            episodes,
        });
    }
    Ok(Json(Comparison { groups: out }))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ci_of_known_samples() {
        let (m, ci) = mean_ci95(&[1.0, 2.0, 3.0]);
        assert!((m - 2.0).abs() < 1e-12);
        // sd = 1, n = 3, t(2) = 4.303 -> 4.303 / sqrt(3)
        assert!((ci.unwrap() - 4.303 / 3f64.sqrt()).abs() < 1e-9);
        assert_eq!(mean_ci95(&[5.0]), (5.0, None));
    }

    #[test]
    fn groups_parse_and_reject() {
        assert_eq!(parse_groups("1,2;3").unwrap(), vec![vec![1, 2], vec![3]]);
        for bad in ["1,x", "", "1,2; 3", "1;;2", "1,", ";1", "-1", "1234567890123456789"] {
            assert!(parse_groups(bad).is_err(), "{bad}");
        }
        let runs = |n: usize| vec!["7"; n].join(",");
        assert!(parse_groups(&runs(50)).is_ok() && parse_groups(&runs(51)).is_err());
        let groups = |n: usize| vec!["7"; n].join(";");
        assert!(parse_groups(&groups(10)).is_ok() && parse_groups(&groups(11)).is_err());
    }
}
