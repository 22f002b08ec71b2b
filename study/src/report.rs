//! The study report: cells grouped by (algo, scenario, variant), aggregated over
//! seeds into the paper's Tables III to V and learning curves, with comparisons
//! of the paper's claimed ordering and rankings of config sweeps.

use landing_sim::evaluate::{EvalReport, ExampleTrajectory, MeanStd, SpeedReport};
use serde::{Deserialize, Serialize};

use crate::paper::{self, PaperRow};
use crate::stats::{self, Interval};

/// One training run of the study matrix, as the server hands it over.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct CellResult {
    /// "td3", "td3-acoach", "mctd3", "lcs"; any other name is kept as it is.
    pub algo: String,
    /// "a" or "b".
    pub scenario: String,
    /// "" for the default config; else a label like "td3.actor_lr=0.001".
    pub variant: String,
    pub seed: u64,
    pub run_id: i64,
    /// "queued", "running", "completed", "failed", ...
    pub run_status: String,
    /// Per stored training episode, in order: (episode_return, success).
    pub episodes: Vec<(f64, bool)>,
    /// The test of the cell's policy; None until tested.
    pub evaluation: Option<EvalReport>,
}

/// How to build the report. Missing JSON fields take their defaults.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct ReportOptions {
    /// Bootstrap resamples of every CI (default 2000).
    pub bootstrap_resamples: u32,
    /// Seed of the bootstrap streams (default 0): the report is deterministic.
    pub bootstrap_seed: u64,
    /// Trailing moving-average window of the learning curves, in episodes (default 20).
    pub smoothing_window: usize,
    pub title: String,
}

impl Default for ReportOptions {
    fn default() -> Self {
        Self {
            bootstrap_resamples: 2000,
            bootstrap_seed: 0,
            smoothing_window: 20,
            title: "Study report".into(),
        }
    }
}

/// The UGV speed of Tables IV and V and of the landing-point figure.
pub const TABLE_IV_SPEED_MPS: f32 = 0.5;
/// Most pooled landing points kept per group for the figure.
pub const MAX_POOLED_POINTS: usize = 2000;
/// Most example trajectories kept per group.
pub const MAX_EXAMPLE_TRAJECTORIES: usize = 3;
/// Most points per learning curve; longer curves are thinned evenly.
pub const MAX_CURVE_POINTS: usize = 400;
/// The ordered pairs whose first is claimed better (LCS > TD3+ACOACH > TD3, and MCTD3 between).
pub const CLAIMED_ORDER: [(&str, &str); 5] = [
    ("lcs", "td3-acoach"),
    ("td3-acoach", "td3"),
    ("lcs", "td3"),
    ("lcs", "mctd3"),
    ("mctd3", "td3"),
];

/// The whole report, JSON-serialisable for the server.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct StudyReport {
    pub title: String,
    pub progress: Progress,
    pub method: Method,
    /// Sorted by scenario, algo, variant.
    pub groups: Vec<GroupReport>,
    pub comparisons: Vec<Comparison>,
    pub sweeps: Vec<SweepRanking>,
    /// The paper's figures (Tables III to V) for td3, td3-acoach and lcs.
    pub paper: Vec<PaperRow>,
}

/// How far the study is.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Progress {
    pub cells_total: usize,
    /// Runs completed (or tested, which implies trained).
    pub trained: usize,
    /// Cells with an evaluation.
    pub tested: usize,
    pub failed: usize,
    /// Runs neither completed nor failed ("queued", "running", ...).
    pub pending: usize,
}

/// The statistical method, stated in the report itself.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Method {
    pub bootstrap_resamples: u32,
    pub bootstrap_seed: u64,
    pub smoothing_window: usize,
    pub table_iv_speed_mps: f32,
}

/// Cells sharing (algo, scenario, variant).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct GroupReport {
    pub algo: String,
    pub scenario: String,
    pub variant: String,
    /// Cells (seeds) in the group.
    pub seeds: usize,
    /// Cells with an evaluation; only these enter Tables III to V.
    pub tested: usize,
    pub run_ids: Vec<i64>,
    /// Table III.
    pub success: SuccessSummary,
    /// Table IV; None when no tested seed has a 0.5 m/s condition.
    pub landing: Option<LandingSummary>,
    /// Table V; None when no tested seed has trajectory errors at 0.5 m/s.
    pub trajectory: Option<TrajectorySummary>,
    /// UAV and UGV paths at 0.5 m/s (Fig. 14), from the first tested seeds.
    pub example_trajectories: Vec<ExampleTrajectory>,
    /// Figs. 10 and 11.
    pub curves: LearningCurves,
    /// Plain-language remarks, e.g. a missing 0.5 m/s condition.
    pub notes: Vec<String>,
}

/// Table III for one group: success over seeds, overall and per test condition.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct SuccessSummary {
    /// Per tested seed (in the group's seed order): success rate averaged over its conditions.
    pub per_seed_success_rate: Vec<f64>,
    pub mean_success_rate: Option<f64>,
    /// Percentile bootstrap over seeds.
    pub success_ci95: Option<Interval>,
    pub iqm_success_rate: Option<f64>,
    /// Mean time of successful landings, averaged over seeds that have one; a seed's time
    /// is the mean over its conditions weighted by their successes (the mean over all its
    /// successful test landings, as the paper averages "over all testing trials").
    pub mean_time_s: Option<f64>,
    pub per_condition: Vec<ConditionSuccess>,
}

/// One test condition (a UGV speed or trajectory) over seeds.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ConditionSuccess {
    pub speed_mps: Option<f32>,
    pub condition: String,
    /// Tested seeds with this condition.
    pub seeds: usize,
    pub per_seed_success_rate: Vec<f64>,
    pub mean_success_rate: f64,
    pub success_ci95: Option<Interval>,
    /// Mean over seeds that had a successful landing.
    pub mean_time_s: Option<f64>,
    /// Student-t over those seeds.
    pub time_ci95: Option<Interval>,
}

/// Table IV for one group at 0.5 m/s.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct LandingSummary {
    /// Tested seeds with a 0.5 m/s condition.
    pub seeds: usize,
    /// Of these, seeds with at least one landing point.
    pub seeds_with_points: usize,
    /// |x| of the landing points: per-seed mean and std, averaged over seeds.
    pub abs_x_m: Option<MeanStd>,
    pub abs_y_m: Option<MeanStd>,
    /// Mean Euclidean distance from the LP centre, averaged over seeds.
    pub mean_distance_m: Option<f64>,
    /// The paper's total: sqrt(mean |x|² + mean |y|²).
    pub paper_style_total_m: Option<f64>,
    /// Radial sigma sqrt(var x + var y), averaged over seeds.
    pub sigma_m: Option<f64>,
    /// Safe landings per trial (0..1), averaged over seeds; x 100 is the paper's count.
    pub safe_landing_rate: f64,
    /// Landing points of all seeds (LP frame), at most [`MAX_POOLED_POINTS`].
    pub points_m: Vec<[f32; 2]>,
    /// Per point of `points_m`, whether it landed; empty when a report did not say.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub landed: Vec<bool>,
    /// Points before the cap.
    pub points_total: usize,
    /// Radial sigma of the pooled points (the figure's 2-sigma circle).
    pub pooled_sigma_m: Option<f64>,
}

/// Table V for one group at 0.5 m/s: errors along successful trajectories.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct TrajectorySummary {
    /// Tested seeds that have trajectory errors.
    pub seeds: usize,
    /// Trajectories over those seeds.
    pub episodes: u32,
    pub abs_dx_m: MeanStd,
    pub abs_dy_m: MeanStd,
    pub distance_m: MeanStd,
    pub abs_dvx_mps: MeanStd,
    pub abs_dvy_mps: MeanStd,
    pub speed_mps: MeanStd,
    /// The paper's totals: sqrt(mean_x² + mean_y²) ± sqrt(std_x² + std_y²).
    pub paper_style_distance_m: MeanStd,
    pub paper_style_velocity_mps: MeanStd,
}

/// Learning curves of one group (Figs. 10 and 11).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct LearningCurves {
    /// Cells with at least one training episode.
    pub seeds: usize,
    /// Moving average of the episode return, averaged over seeds.
    pub episode_return: Vec<CurvePoint>,
    /// Moving average of success (0..1), averaged over seeds.
    pub success_rate: Vec<CurvePoint>,
}

/// One point of a curve, averaged over the seeds that reached that episode.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct CurvePoint {
    /// 0-based training episode index.
    pub episode: usize,
    pub seeds: usize,
    pub mean: f64,
    /// Student-t over seeds; None below two seeds.
    pub ci95: Option<Interval>,
}

/// Whether the seeds back a claimed "first > second".
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Verdict {
    /// The CI of the difference lies above 0.
    Supports,
    /// The CI lies below 0.
    Refutes,
    /// The CI contains 0.
    Inconclusive,
    /// A group has fewer than two tested seeds.
    TooFewSeeds,
}

/// A claimed ordering "first > second" within one (scenario, variant).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Comparison {
    pub scenario: String,
    pub variant: String,
    pub first: String,
    pub second: String,
    pub first_tested: usize,
    pub second_tested: usize,
    /// mean(first) - mean(second) of the per-seed mean success rate.
    pub success_difference: Option<f64>,
    /// Bootstrap, the seeds of each group resampled independently.
    pub difference_ci95: Option<Interval>,
    /// P(first's seed > second's seed), ties one half.
    pub probability_of_improvement: Option<f64>,
    pub iqm_difference: Option<f64>,
    pub verdict: Verdict,
    pub per_condition: Vec<ConditionDifference>,
}

/// The success difference at one test condition both groups have.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ConditionDifference {
    pub speed_mps: Option<f32>,
    pub condition: String,
    pub success_difference: f64,
    pub difference_ci95: Option<Interval>,
}

/// Variants of one (algo, scenario), best mean success first.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SweepRanking {
    pub algo: String,
    pub scenario: String,
    pub entries: Vec<SweepEntry>,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SweepEntry {
    /// 1 = best; untested variants come last.
    pub rank: usize,
    pub variant: String,
    pub tested: usize,
    pub mean_success_rate: Option<f64>,
    pub success_ci95: Option<Interval>,
    pub iqm_success_rate: Option<f64>,
}

/// Builds the report. Deterministic: the same cells and options give the same report
/// whatever the cells' order.
pub fn build_report(cells: &[CellResult], opts: &ReportOptions) -> StudyReport {
    let mut sorted: Vec<&CellResult> = cells.iter().collect();
    sorted.sort_by(|a, b| {
        (&a.scenario, &a.algo, &a.variant, a.seed, a.run_id).cmp(&(
            &b.scenario,
            &b.algo,
            &b.variant,
            b.seed,
            b.run_id,
        ))
    });
    let mut groups: Vec<GroupReport> = Vec::new();
    let mut start = 0;
    while start < sorted.len() {
        let key = |c: &CellResult| (c.scenario.clone(), c.algo.clone(), c.variant.clone());
        let k = key(sorted[start]);
        let end = start + sorted[start..].iter().take_while(|c| key(c) == k).count();
        groups.push(group_report(&sorted[start..end], opts));
        start = end;
    }
    StudyReport {
        title: opts.title.clone(),
        progress: progress(cells),
        method: Method {
            bootstrap_resamples: opts.bootstrap_resamples,
            bootstrap_seed: opts.bootstrap_seed,
            smoothing_window: opts.smoothing_window,
            table_iv_speed_mps: TABLE_IV_SPEED_MPS,
        },
        comparisons: comparisons(&groups, opts),
        sweeps: sweeps(&groups, opts),
        groups,
        paper: paper::rows(),
    }
}

fn progress(cells: &[CellResult]) -> Progress {
    let mut p = Progress { cells_total: cells.len(), ..Progress::default() };
    for c in cells {
        let tested = c.evaluation.is_some();
        if tested {
            p.tested += 1;
        }
        if tested || c.run_status == "completed" {
            p.trained += 1;
        } else if c.run_status == "failed" {
            p.failed += 1;
        } else {
            p.pending += 1;
        }
    }
    p
}

/// Whether a test condition is the constant speed `v`.
pub fn is_speed(r: &SpeedReport, v: f32) -> bool {
    r.speed_mps.is_some_and(|s| (s - v).abs() < 1e-3)
}

/// The label the streams of one group's bootstraps are seeded with.
fn group_label(g: &GroupReport) -> String {
    format!("{}\u{1f}{}\u{1f}{}", g.scenario, g.algo, g.variant)
}

fn mean_of<T>(items: &[T], f: impl Fn(&T) -> Option<f64>) -> Option<f64> {
    stats::mean(&items.iter().filter_map(f).collect::<Vec<_>>())
}

fn group_report(cells: &[&CellResult], opts: &ReportOptions) -> GroupReport {
    let first = cells[0];
    let evals: Vec<&EvalReport> = cells.iter().filter_map(|c| c.evaluation.as_ref()).collect();
    let mut g = GroupReport {
        algo: first.algo.clone(),
        scenario: first.scenario.clone(),
        variant: first.variant.clone(),
        seeds: cells.len(),
        tested: evals.len(),
        run_ids: cells.iter().map(|c| c.run_id).collect(),
        success: SuccessSummary::default(),
        landing: None,
        trajectory: None,
        example_trajectories: Vec::new(),
        curves: learning_curves(cells, opts.smoothing_window),
        notes: Vec::new(),
    };
    let label = group_label(&g);
    g.success = success_summary(&evals, opts, &label);
    let at_05: Vec<&SpeedReport> = evals
        .iter()
        .filter_map(|e| e.speeds.iter().find(|s| is_speed(s, TABLE_IV_SPEED_MPS)))
        .collect();
    if !evals.is_empty() && at_05.is_empty() {
        g.notes.push(format!(
            "no tested seed has a {TABLE_IV_SPEED_MPS} m/s condition: no Tables IV and V"
        ));
    } else if at_05.len() < evals.len() {
        g.notes.push(format!(
            "{} of {} tested seeds have a {TABLE_IV_SPEED_MPS} m/s condition",
            at_05.len(),
            evals.len()
        ));
    }
    g.landing = landing_summary(&at_05);
    g.trajectory = trajectory_summary(&at_05);
    g.example_trajectories = at_05
        .iter()
        .flat_map(|s| s.example_trajectories.iter().cloned())
        .take(MAX_EXAMPLE_TRAJECTORIES)
        .collect();
    g
}

/// A seed's success over its conditions (the report's own mean when it has none).
fn seed_success(e: &EvalReport) -> f64 {
    stats::mean(&e.speeds.iter().map(|s| s.success_rate).collect::<Vec<_>>())
        .unwrap_or(e.mean_success_rate)
}

fn success_summary(evals: &[&EvalReport], opts: &ReportOptions, label: &str) -> SuccessSummary {
    let per_seed: Vec<f64> = evals.iter().map(|e| seed_success(e)).collect();
    let mut rng = stats::bootstrap_rng(opts.bootstrap_seed, label);
    // Per seed, the mean time over its conditions' successful landings, weighted by successes.
    let seed_time = |e: &&EvalReport| {
        let (mut t, mut n) = (0.0, 0.0);
        for s in &e.speeds {
            if let Some(m) = s.mean_time_s {
                t += m * s.successes as f64;
                n += s.successes as f64;
            }
        }
        (n > 0.0).then(|| t / n)
    };
    // Conditions in order of first appearance, then sorted by speed (trajectories last).
    let mut keys: Vec<(Option<f32>, String)> = Vec::new();
    for e in evals {
        for s in &e.speeds {
            if !keys.iter().any(|(v, c)| *v == s.speed_mps && *c == s.condition) {
                keys.push((s.speed_mps, s.condition.clone()));
            }
        }
    }
    keys.sort_by(|a, b| match (a.0, b.0) {
        (Some(x), Some(y)) => x.total_cmp(&y),
        (Some(_), None) => std::cmp::Ordering::Less,
        (None, Some(_)) => std::cmp::Ordering::Greater,
        (None, None) => std::cmp::Ordering::Equal,
    });
    let per_condition = keys
        .into_iter()
        .map(|(speed_mps, condition)| {
            let reports: Vec<&SpeedReport> = evals
                .iter()
                .filter_map(|e| {
                    e.speeds.iter().find(|s| s.speed_mps == speed_mps && s.condition == condition)
                })
                .collect();
            let rates: Vec<f64> = reports.iter().map(|s| s.success_rate).collect();
            let times: Vec<f64> = reports.iter().filter_map(|s| s.mean_time_s).collect();
            let mut crng =
                stats::bootstrap_rng(opts.bootstrap_seed, &format!("{label}@{condition}"));
            ConditionSuccess {
                speed_mps,
                seeds: rates.len(),
                mean_success_rate: stats::mean(&rates).unwrap_or(0.0),
                success_ci95: stats::bootstrap_mean_ci(&rates, opts.bootstrap_resamples, &mut crng),
                mean_time_s: stats::mean(&times),
                time_ci95: stats::t_ci95(&times),
                per_seed_success_rate: rates,
                condition,
            }
        })
        .collect();
    SuccessSummary {
        mean_success_rate: stats::mean(&per_seed),
        success_ci95: stats::bootstrap_mean_ci(&per_seed, opts.bootstrap_resamples, &mut rng),
        iqm_success_rate: stats::iqm(&per_seed),
        mean_time_s: mean_of(evals, seed_time),
        per_seed_success_rate: per_seed,
        per_condition,
    }
}

/// Averages of MeanStd over seeds: the mean of the means and the mean of the stds.
fn mean_std_over(items: &[MeanStd]) -> Option<MeanStd> {
    Some(MeanStd {
        mean: stats::mean(&items.iter().map(|m| m.mean).collect::<Vec<_>>())?,
        std: stats::mean(&items.iter().map(|m| m.std).collect::<Vec<_>>())?,
    })
}

fn hypot(a: f64, b: f64) -> f64 {
    (a * a + b * b).sqrt()
}

fn landing_summary(at_05: &[&SpeedReport]) -> Option<LandingSummary> {
    if at_05.is_empty() {
        return None;
    }
    let lps: Vec<_> = at_05.iter().map(|s| &s.landing_points).collect();
    let xs: Vec<MeanStd> = lps.iter().filter_map(|l| l.abs_x_m).collect();
    let ys: Vec<MeanStd> = lps.iter().filter_map(|l| l.abs_y_m).collect();
    let abs_x_m = mean_std_over(&xs);
    let abs_y_m = mean_std_over(&ys);
    let all: Vec<[f32; 2]> = lps.iter().flat_map(|l| l.points_m.iter().copied()).collect();
    let landed: Vec<bool> = if lps.iter().all(|l| l.landed.len() == l.points_m.len()) {
        lps.iter().flat_map(|l| l.landed.iter().copied()).collect()
    } else {
        Vec::new()
    };
    let pooled_sigma_m = {
        let col = |i: usize| all.iter().map(|p| p[i] as f64).collect::<Vec<_>>();
        match (MeanStd::of(&col(0)), MeanStd::of(&col(1))) {
            (Some(a), Some(b)) => Some(hypot(a.std, b.std)),
            _ => None,
        }
    };
    // Thin evenly rather than keep the first seeds' points only.
    let stride = all.len().div_ceil(MAX_POOLED_POINTS).max(1);
    Some(LandingSummary {
        seeds: at_05.len(),
        seeds_with_points: lps.iter().filter(|l| l.count > 0).count(),
        paper_style_total_m: match (abs_x_m, abs_y_m) {
            (Some(x), Some(y)) => Some(hypot(x.mean, y.mean)),
            _ => None,
        },
        abs_x_m,
        abs_y_m,
        mean_distance_m: mean_of(&lps, |l| l.mean_distance_m),
        sigma_m: mean_of(&lps, |l| l.sigma_m),
        safe_landing_rate: stats::mean(
            &at_05
                .iter()
                .map(|s| if s.trials == 0 { 0.0 } else { s.safe_landings as f64 / s.trials as f64 })
                .collect::<Vec<_>>(),
        )
        .unwrap_or(0.0),
        points_total: all.len(),
        points_m: all.iter().step_by(stride).take(MAX_POOLED_POINTS).copied().collect(),
        landed: landed.iter().step_by(stride).take(MAX_POOLED_POINTS).copied().collect(),
        pooled_sigma_m,
    })
}

fn trajectory_summary(at_05: &[&SpeedReport]) -> Option<TrajectorySummary> {
    let te: Vec<_> = at_05.iter().filter_map(|s| s.trajectory_errors.as_ref()).collect();
    let avg = |f: &dyn Fn(&landing_sim::evaluate::TrajectoryErrorStats) -> MeanStd| {
        mean_std_over(&te.iter().map(|t| f(t)).collect::<Vec<_>>())
    };
    let abs_dx_m = avg(&|t| t.abs_dx_m)?;
    let abs_dy_m = avg(&|t| t.abs_dy_m)?;
    let abs_dvx_mps = avg(&|t| t.abs_dvx_mps)?;
    let abs_dvy_mps = avg(&|t| t.abs_dvy_mps)?;
    let paper_style =
        |x: MeanStd, y: MeanStd| MeanStd { mean: hypot(x.mean, y.mean), std: hypot(x.std, y.std) };
    Some(TrajectorySummary {
        seeds: te.len(),
        episodes: te.iter().map(|t| t.episodes).sum(),
        distance_m: avg(&|t| t.distance_m)?,
        speed_mps: avg(&|t| t.speed_mps)?,
        paper_style_distance_m: paper_style(abs_dx_m, abs_dy_m),
        paper_style_velocity_mps: paper_style(abs_dvx_mps, abs_dvy_mps),
        abs_dx_m,
        abs_dy_m,
        abs_dvx_mps,
        abs_dvy_mps,
    })
}

/// Per episode index, the mean over seeds of each seed's moving average, thinned
/// to at most [`MAX_CURVE_POINTS`] points (the last episode always kept).
/// `rate` clamps the band to [0, 1] (a t-interval of rates can overshoot).
fn curve(series: &[Vec<f64>], rate: bool) -> Vec<CurvePoint> {
    let len = series.iter().map(Vec::len).max().unwrap_or(0);
    let stride = len.div_ceil(MAX_CURVE_POINTS).max(1);
    (0..len)
        .filter(|i| i % stride == 0 || *i + 1 == len)
        .map(|i| {
            let xs: Vec<f64> = series.iter().filter_map(|s| s.get(i).copied()).collect();
            CurvePoint {
                episode: i,
                seeds: xs.len(),
                mean: stats::mean(&xs).unwrap_or(0.0),
                ci95: stats::t_ci95(&xs).map(|c| {
                    if rate {
                        Interval { lo: c.lo.max(0.0), hi: c.hi.min(1.0) }
                    } else {
                        c
                    }
                }),
            }
        })
        .collect()
}

/// Both curves are smoothed per seed before averaging (the paper's figures show
/// smoothed returns too); a window of 1 gives the raw values.
fn learning_curves(cells: &[&CellResult], window: usize) -> LearningCurves {
    let with: Vec<&&CellResult> = cells.iter().filter(|c| !c.episodes.is_empty()).collect();
    let returns: Vec<Vec<f64>> = with
        .iter()
        .map(|c| stats::moving_average(&c.episodes.iter().map(|e| e.0).collect::<Vec<_>>(), window))
        .collect();
    let success: Vec<Vec<f64>> = with
        .iter()
        .map(|c| {
            let s: Vec<f64> = c.episodes.iter().map(|e| if e.1 { 1.0 } else { 0.0 }).collect();
            stats::moving_average(&s, window)
        })
        .collect();
    LearningCurves {
        seeds: with.len(),
        episode_return: curve(&returns, false),
        success_rate: curve(&success, true),
    }
}

fn comparisons(groups: &[GroupReport], opts: &ReportOptions) -> Vec<Comparison> {
    let mut out = Vec::new();
    let mut contexts: Vec<(&str, &str)> =
        groups.iter().map(|g| (g.scenario.as_str(), g.variant.as_str())).collect();
    contexts.dedup();
    contexts.sort();
    contexts.dedup();
    for (scenario, variant) in contexts {
        let find = |algo: &str| {
            groups.iter().find(|g| g.scenario == scenario && g.variant == variant && g.algo == algo)
        };
        for (a, b) in CLAIMED_ORDER {
            if let (Some(x), Some(y)) = (find(a), find(b)) {
                out.push(compare(x, y, opts));
            }
        }
    }
    out
}

/// Tested seeds each group needs for a verdict: with two, a percentile bootstrap has only
/// three distinct means per group to draw from, and its interval claims far more than
/// two runs can show.
pub const MIN_SEEDS_FOR_VERDICT: usize = 3;

/// The verdict of a difference's CI, given each group's tested seeds.
pub fn verdict(first_tested: usize, second_tested: usize, ci: Option<Interval>) -> Verdict {
    if first_tested < MIN_SEEDS_FOR_VERDICT || second_tested < MIN_SEEDS_FOR_VERDICT {
        return Verdict::TooFewSeeds;
    }
    match ci {
        Some(ci) if ci.lo > 0.0 => Verdict::Supports,
        Some(ci) if ci.hi < 0.0 => Verdict::Refutes,
        _ => Verdict::Inconclusive,
    }
}

fn compare(x: &GroupReport, y: &GroupReport, opts: &ReportOptions) -> Comparison {
    let label = format!("{} vs {}", group_label(x), group_label(y));
    let (xs, ys) = (&x.success.per_seed_success_rate, &y.success.per_seed_success_rate);
    let mut rng = stats::bootstrap_rng(opts.bootstrap_seed, &label);
    let ci = stats::bootstrap_diff_ci(xs, ys, opts.bootstrap_resamples, &mut rng);
    let per_condition = x
        .success
        .per_condition
        .iter()
        .filter_map(|cx| {
            let cy = y
                .success
                .per_condition
                .iter()
                .find(|cy| cy.speed_mps == cx.speed_mps && cy.condition == cx.condition)?;
            let mut crng =
                stats::bootstrap_rng(opts.bootstrap_seed, &format!("{label}@{}", cx.condition));
            Some(ConditionDifference {
                speed_mps: cx.speed_mps,
                condition: cx.condition.clone(),
                success_difference: cx.mean_success_rate - cy.mean_success_rate,
                difference_ci95: stats::bootstrap_diff_ci(
                    &cx.per_seed_success_rate,
                    &cy.per_seed_success_rate,
                    opts.bootstrap_resamples,
                    &mut crng,
                ),
            })
        })
        .collect();
    Comparison {
        scenario: x.scenario.clone(),
        variant: x.variant.clone(),
        first: x.algo.clone(),
        second: y.algo.clone(),
        first_tested: x.tested,
        second_tested: y.tested,
        success_difference: match (x.success.mean_success_rate, y.success.mean_success_rate) {
            (Some(a), Some(b)) => Some(a - b),
            _ => None,
        },
        difference_ci95: ci,
        probability_of_improvement: stats::probability_of_improvement(xs, ys),
        iqm_difference: match (x.success.iqm_success_rate, y.success.iqm_success_rate) {
            (Some(a), Some(b)) => Some(a - b),
            _ => None,
        },
        verdict: verdict(x.tested, y.tested, ci),
        per_condition,
    }
}

fn sweeps(groups: &[GroupReport], _opts: &ReportOptions) -> Vec<SweepRanking> {
    let mut out: Vec<SweepRanking> = Vec::new();
    for g in groups {
        if out.iter().any(|s| s.algo == g.algo && s.scenario == g.scenario) {
            continue;
        }
        let members: Vec<&GroupReport> =
            groups.iter().filter(|h| h.algo == g.algo && h.scenario == g.scenario).collect();
        if members.len() < 2 {
            continue;
        }
        let mut entries: Vec<SweepEntry> = members
            .iter()
            .map(|h| SweepEntry {
                rank: 0,
                variant: h.variant.clone(),
                tested: h.tested,
                mean_success_rate: h.success.mean_success_rate,
                success_ci95: h.success.success_ci95,
                iqm_success_rate: h.success.iqm_success_rate,
            })
            .collect();
        entries.sort_by(|a, b| match (a.mean_success_rate, b.mean_success_rate) {
            (Some(x), Some(y)) => y.total_cmp(&x).then_with(|| a.variant.cmp(&b.variant)),
            (Some(_), None) => std::cmp::Ordering::Less,
            (None, Some(_)) => std::cmp::Ordering::Greater,
            (None, None) => a.variant.cmp(&b.variant),
        });
        for (i, e) in entries.iter_mut().enumerate() {
            e.rank = i + 1;
        }
        out.push(SweepRanking { algo: g.algo.clone(), scenario: g.scenario.clone(), entries });
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::fixtures::{cell, study};

    fn report() -> StudyReport {
        build_report(&study(), &ReportOptions::default())
    }

    fn group<'a>(r: &'a StudyReport, algo: &str) -> &'a GroupReport {
        r.groups.iter().find(|g| g.algo == algo && g.variant.is_empty()).expect("group")
    }

    fn comparison<'a>(r: &'a StudyReport, a: &str, b: &str) -> &'a Comparison {
        r.comparisons.iter().find(|c| c.first == a && c.second == b).expect("comparison")
    }

    #[test]
    fn groups_are_formed_by_algo_scenario_variant() {
        let r = report();
        let names: Vec<&str> = r.groups.iter().map(|g| g.algo.as_str()).collect();
        assert_eq!(names, ["lcs", "mctd3", "td3", "td3-acoach"]);
        let td3 = group(&r, "td3");
        assert_eq!((td3.seeds, td3.tested), (5, 4));
        assert_eq!(td3.run_ids, vec![100, 101, 102, 103, 109]);
        assert_eq!(
            r.progress,
            Progress { cells_total: 14, trained: 13, tested: 13, failed: 0, pending: 1 }
        );
    }

    #[test]
    fn untested_cells_are_counted_but_not_averaged() {
        let r = report();
        let td3 = group(&r, "td3");
        assert_eq!(td3.success.per_seed_success_rate.len(), 4);
        // (72 + 67 + 57 + 42) / 4 and (70 + 65 + 55 + 40) / 4 alternate: mean 0.585.
        let m = td3.success.mean_success_rate.unwrap();
        assert!((m - 0.585).abs() < 1e-9, "{m}");
        // The untested cell's training curve still counts.
        assert_eq!(td3.curves.seeds, 5);
        let c05 = td3.success.per_condition.iter().find(|c| c.speed_mps == Some(0.5)).unwrap();
        assert_eq!(c05.seeds, 4);
        assert!((c05.mean_success_rate - 0.56).abs() < 1e-9);
    }

    #[test]
    fn verdicts_follow_the_seeds() {
        let r = report();
        let better = comparison(&r, "lcs", "td3-acoach");
        assert_eq!(better.verdict, Verdict::Supports);
        assert!((better.success_difference.unwrap() - 0.245).abs() < 1e-9);
        assert_eq!(better.probability_of_improvement, Some(1.0));
        assert!(better.difference_ci95.unwrap().contains(0.245));
        assert_eq!(better.per_condition.len(), 4);
        assert_eq!(comparison(&r, "td3-acoach", "td3").verdict, Verdict::Inconclusive);
        assert_eq!(comparison(&r, "lcs", "mctd3").verdict, Verdict::TooFewSeeds);
        let below = Some(Interval { lo: -0.3, hi: -0.1 });
        assert_eq!(verdict(3, 3, below), Verdict::Refutes);
        assert_eq!(verdict(3, 2, below), Verdict::TooFewSeeds);
    }

    #[test]
    fn tables_iv_and_v_at_half_a_metre_per_second() {
        let r = report();
        let lcs = group(&r, "lcs");
        let l = lcs.landing.as_ref().unwrap();
        assert_eq!(l.seeds, 4);
        // spread 0.1 + 0.01 seed, |x| mean 0.6 spread: mean over seeds 0.6 * 0.115.
        assert!((l.abs_x_m.unwrap().mean - 0.069).abs() < 1e-9);
        assert!(l.points_total > 0 && l.points_m.len() == l.points_total);
        assert_eq!(l.landed.len(), l.points_m.len(), "a flag per pooled point");
        assert!(l.landed.contains(&false) && l.landed.contains(&true));
        let t = lcs.trajectory.as_ref().unwrap();
        assert_eq!((t.seeds, t.episodes), (4, 40));
        assert!((t.paper_style_distance_m.mean - 0.25).abs() < 1e-9);
        assert_eq!(lcs.example_trajectories.len(), 3);
    }

    #[test]
    fn a_missing_half_speed_is_noted() {
        let mut c = cell("td3", "", 0, Some(50));
        if let Some(e) = c.evaluation.as_mut() {
            e.speeds.retain(|s| !is_speed(s, 0.5));
        }
        let r = build_report(&[c], &ReportOptions::default());
        assert!(r.groups[0].landing.is_none() && r.groups[0].trajectory.is_none());
        assert!(r.groups[0].notes[0].contains("0.5 m/s"));
    }

    #[test]
    fn sweep_ranking_orders_variants() {
        let mut cells = Vec::new();
        for seed in 0..3 {
            cells.push(cell("td3", "td3.actor_lr=0.001", seed, Some(60)));
            cells.push(cell("td3", "", seed, Some(80)));
            cells.push(cell("td3", "td3.tau=0.01", seed, Some(90)));
        }
        cells.push(cell("td3", "td3.gamma=0.9", 0, None));
        let r = build_report(&cells, &ReportOptions::default());
        assert_eq!(r.sweeps.len(), 1);
        let order: Vec<&str> = r.sweeps[0].entries.iter().map(|e| e.variant.as_str()).collect();
        assert_eq!(order, ["td3.tau=0.01", "", "td3.actor_lr=0.001", "td3.gamma=0.9"]);
        assert_eq!(r.sweeps[0].entries[3].rank, 4);
    }

    #[test]
    fn options_default_from_partial_json() {
        let o: ReportOptions = serde_json::from_str(r#"{"title": "t"}"#).unwrap();
        assert_eq!((o.bootstrap_resamples, o.smoothing_window, o.title.as_str()), (2000, 20, "t"));
    }

    #[test]
    fn report_is_deterministic_and_order_free() {
        let mut cells = study();
        let a = report();
        cells.reverse();
        let b = build_report(&cells, &ReportOptions::default());
        assert_eq!(a, b);
        let json = serde_json::to_string(&a).unwrap();
        let back: StudyReport = serde_json::from_str(&json).unwrap();
        assert_eq!(back.groups.len(), a.groups.len());
    }

    #[test]
    fn learning_curves_are_thinned_and_banded() {
        let mut c = cell("lcs", "", 0, None);
        c.episodes = (0..1000).map(|i| (i as f64, i % 2 == 0)).collect();
        let mut d = c.clone();
        d.seed = 1;
        d.episodes = (0..1000).map(|i| (i as f64 + 2.0, i % 4 == 0)).collect();
        let r = build_report(
            &[c.clone(), d],
            &ReportOptions { smoothing_window: 4, ..Default::default() },
        );
        let curves = &r.groups[0].curves;
        assert!(curves.success_rate.len() <= MAX_CURVE_POINTS + 1);
        assert_eq!(curves.success_rate.last().map(|p| p.episode), Some(999));
        let p = &curves.success_rate[100];
        assert!((p.mean - 0.375).abs() < 1e-9, "{p:?}");
        assert!(p.ci95.is_some());
        let one = build_report(&[c], &ReportOptions::default());
        assert!(one.groups[0].curves.episode_return.iter().all(|p| p.ci95.is_none()));
    }
}
