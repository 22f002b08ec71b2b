//! The report's tables as plain text cells, so that the Markdown and the HTML
//! renderings show the same numbers; each renderer escapes the cells its own way.

use crate::paper::PaperRow;
use crate::report::{GroupReport, StudyReport};
use crate::text::*;

/// One table: a title, column headers and rows of unescaped text.
pub struct Table {
    pub title: String,
    pub header: Vec<String>,
    pub rows: Vec<Row>,
}

pub struct Row {
    pub cells: Vec<String>,
    /// A row of the paper's published figures.
    pub paper: bool,
}

fn strings(xs: &[&str]) -> Vec<String> {
    xs.iter().map(|s| s.to_string()).collect()
}

/// The group's label cells: algorithm, scenario, variant.
fn who(g: &GroupReport) -> Vec<String> {
    vec![algo_name(&g.algo), g.scenario.clone(), variant_name(&g.variant).to_string()]
}

fn paper_who(p: &PaperRow) -> Vec<String> {
    vec![format!("{} (paper)", p.name), p.scenario.clone(), "paper".into()]
}

/// The paper rows for the algorithms the study has.
fn paper_rows(r: &StudyReport) -> Vec<&PaperRow> {
    r.paper.iter().filter(|p| r.groups.iter().any(|g| g.algo == p.algo)).collect()
}

fn ours(mut cells: Vec<String>, rest: Vec<String>) -> Row {
    cells.extend(rest);
    Row { cells, paper: false }
}

fn theirs(mut cells: Vec<String>, rest: Vec<String>) -> Row {
    cells.extend(rest);
    Row { cells, paper: true }
}

/// Table III: success rate (mean, CI, IQM, per speed) and time cost.
pub fn table_iii(r: &StudyReport) -> Table {
    let conds = all_conditions(&r.groups);
    let mut header = strings(&[
        "Algorithm",
        "Scenario",
        "Variant",
        "Seeds (tested)",
        "Mean success",
        "95 % CI",
        "IQM",
    ]);
    header.extend(conds.iter().map(|c| c.1.clone()));
    header.push("Mean time (s)".into());
    let mut rows = Vec::new();
    for g in &r.groups {
        let s = &g.success;
        let mut rest = vec![
            format!("{} ({})", g.seeds, g.tested),
            opt_pct(s.mean_success_rate),
            ci_pct(s.success_ci95),
            opt_pct(s.iqm_success_rate),
        ];
        rest.extend(
            conds.iter().map(|k| opt_pct(find_condition(g, k).map(|c| c.mean_success_rate))),
        );
        rest.push(seconds(s.mean_time_s));
        rows.push(ours(who(g), rest));
    }
    for p in paper_rows(r) {
        let mut rest = vec![
            format!("{} trials/speed", p.trials_per_speed),
            // As published, with its two decimals.
            format!("{:.2} %", 100.0 * p.mean_success_rate),
            "–".into(),
            "–".into(),
        ];
        rest.extend(conds.iter().map(|k| {
            k.0.and_then(|v| p.success_by_speed.iter().find(|s| (s.speed_mps - v).abs() < 1e-3))
                .map_or_else(
                    || "–".to_string(),
                    |s| format!("{}{}", if s.approximate { "~" } else { "" }, pct(s.success_rate)),
                )
        }));
        rest.push(format!("{:.3}", p.mean_time_s));
        rows.push(theirs(paper_who(p), rest));
    }
    Table { title: "Table III: success rate and time cost".into(), header, rows }
}

/// Table IV: landing points at 0.5 m/s.
pub fn table_iv(r: &StudyReport) -> Table {
    let header = strings(&[
        "Algorithm",
        "Scenario",
        "Variant",
        "Seeds (with points)",
        "x-axis distance (cm)",
        "y-axis distance (cm)",
        "Mean distance (cm)",
        "Paper-style total (cm)",
        "σ (cm)",
        "Safe landings per 100",
    ]);
    let mut rows = Vec::new();
    for g in &r.groups {
        let rest = match &g.landing {
            Some(l) => vec![
                format!("{} ({})", l.seeds, l.seeds_with_points),
                cm_pm(l.abs_x_m),
                cm_pm(l.abs_y_m),
                cm(l.mean_distance_m),
                cm(l.paper_style_total_m),
                cm(l.sigma_m),
                format!("{:.1}", 100.0 * l.safe_landing_rate),
            ],
            None => {
                let mut v = vec![format!("{} tested", g.tested), "no 0.5 m/s test".into()];
                v.extend(std::iter::repeat_n(String::new(), 5));
                v
            }
        };
        rows.push(ours(who(g), rest));
    }
    for p in paper_rows(r) {
        let l = &p.landing;
        rows.push(theirs(
            paper_who(p),
            vec![
                "100 trials".into(),
                cm_pm(Some(l.abs_x_m)),
                cm_pm(Some(l.abs_y_m)),
                "–".into(),
                cm(Some(l.total_m)),
                cm(Some(l.sigma_m)),
                l.safe_landings.map_or_else(|| "not given".into(), |n| n.to_string()),
            ],
        ));
    }
    Table {
        title: "Table IV: landing points at 0.5 m/s (x, y: mean ± std of |x|, |y|)".into(),
        header,
        rows,
    }
}

/// Table V: trajectory errors at 0.5 m/s.
pub fn table_v(r: &StudyReport) -> Table {
    let header = strings(&[
        "Algorithm",
        "Scenario",
        "Variant",
        "Seeds (trajectories)",
        "x distance (cm)",
        "y distance (cm)",
        "Distance (cm)",
        "Paper-style distance (cm)",
        "x velocity (cm/s)",
        "y velocity (cm/s)",
        "Speed (cm/s)",
        "Paper-style velocity (cm/s)",
    ]);
    let mut rows = Vec::new();
    for g in &r.groups {
        let rest = match &g.trajectory {
            Some(t) => vec![
                format!("{} ({})", t.seeds, t.episodes),
                cm_pm(Some(t.abs_dx_m)),
                cm_pm(Some(t.abs_dy_m)),
                cm_pm(Some(t.distance_m)),
                cm_pm(Some(t.paper_style_distance_m)),
                cm_pm(Some(t.abs_dvx_mps)),
                cm_pm(Some(t.abs_dvy_mps)),
                cm_pm(Some(t.speed_mps)),
                cm_pm(Some(t.paper_style_velocity_mps)),
            ],
            None => {
                let mut v = vec![format!("{} tested", g.tested), "no trajectories".into()];
                v.extend(std::iter::repeat_n(String::new(), 7));
                v
            }
        };
        rows.push(ours(who(g), rest));
    }
    for p in paper_rows(r) {
        let t = &p.trajectory;
        rows.push(theirs(
            paper_who(p),
            vec![
                "10 trajectories".into(),
                cm_pm(Some(t.abs_dx_m)),
                cm_pm(Some(t.abs_dy_m)),
                "–".into(),
                cm_pm(Some(t.distance_m)),
                cm_pm(Some(t.abs_dvx_mps)),
                cm_pm(Some(t.abs_dvy_mps)),
                "–".into(),
                cm_pm(Some(t.velocity_mps)),
            ],
        ));
    }
    Table {
        title: "Table V: landing trajectories at 0.5 m/s (errors of the UAV relative to the LP)"
            .into(),
        header,
        rows,
    }
}

/// One ranking table per swept (algo, scenario).
pub fn sweep_tables(r: &StudyReport) -> Vec<Table> {
    r.sweeps
        .iter()
        .map(|s| Table {
            title: format!("Sweep: {}, scenario {}", algo_name(&s.algo), s.scenario),
            header: strings(&["Rank", "Variant", "Tested seeds", "Mean success", "95 % CI", "IQM"]),
            rows: s
                .entries
                .iter()
                .map(|e| Row {
                    cells: vec![
                        e.rank.to_string(),
                        variant_name(&e.variant).to_string(),
                        e.tested.to_string(),
                        opt_pct(e.mean_success_rate),
                        ci_pct(e.success_ci95),
                        opt_pct(e.iqm_success_rate),
                    ],
                    paper: false,
                })
                .collect(),
        })
        .collect()
}

/// The learning curves' last point per group (Markdown cannot plot).
pub fn curve_table(r: &StudyReport) -> Table {
    let band = |p: &crate::report::CurvePoint, scale: f64| match p.ci95 {
        Some(ci) => {
            format!("{:.1} [{:.1}, {:.1}]", scale * p.mean, scale * ci.lo, scale * ci.hi)
        }
        None => format!("{:.1}", scale * p.mean),
    };
    let rows = r
        .groups
        .iter()
        .map(|g| {
            let (ret, suc) = (g.curves.episode_return.last(), g.curves.success_rate.last());
            ours(
                who(g),
                vec![
                    g.curves.seeds.to_string(),
                    ret.map_or(0, |p| p.episode + 1).to_string(),
                    ret.map_or_else(|| "–".into(), |p| band(p, 1.0)),
                    suc.map_or_else(|| "–".into(), |p| band(p, 100.0)),
                ],
            )
        })
        .collect();
    Table {
        title: "Learning curves: last episode (smoothed), mean [95 % CI] over seeds".into(),
        header: strings(&[
            "Algorithm",
            "Scenario",
            "Variant",
            "Seeds",
            "Episodes",
            "Return",
            "Success (%)",
        ]),
        rows,
    }
}
