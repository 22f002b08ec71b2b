//! The study report as one self-contained HTML document: inline CSS, no script,
//! the tables of the Markdown report and hand-written inline SVG figures in the
//! style of the paper's Figs. 10 to 14. All user text (titles, variant labels,
//! algorithm names) is escaped.

use std::fmt::Write;

use crate::report::{GroupReport, StudyReport, Verdict};
pub use crate::svg::escape;
use crate::svg::{self, Frame};
use crate::tables::{self, Table};
use crate::text::*;

/// The landing platform (LP) of the paper: 0.8 m x 0.6 m, safe zone 75 % of it.
pub const LP_LENGTH_M: f64 = 0.8;
pub const LP_WIDTH_M: f64 = 0.6;
pub const SAFE_ZONE_FRACTION: f64 = 0.75;

const CSS: &str = "body{font-family:sans-serif;max-width:1100px;margin:1em auto;padding:0 1em;\
color:#222}table{border-collapse:collapse;margin:.5em 0 1.2em;font-size:13px}\
th,td{border:1px solid #ccc;padding:2px 6px;text-align:right}td{white-space:nowrap}th{background:#f2f2f2}\
td:nth-child(-n+3){text-align:left}tr.paper td{color:#666;font-style:italic;background:#fafafa}\
.figs{display:flex;flex-wrap:wrap;gap:8px}.supports{color:#1a7f37}.refutes{color:#b42318}\
.inconclusive,.too-few-seeds{color:#777}figure{margin:0}figcaption{font-size:12px;color:#555}\
h2{border-bottom:1px solid #ddd;padding-bottom:2px}";

/// A group's legend name: algorithm, plus the variant when not the default.
fn series_name(g: &GroupReport) -> String {
    if g.variant.is_empty() {
        algo_name(&g.algo)
    } else {
        format!("{} ({})", algo_name(&g.algo), g.variant)
    }
}

fn panel_name(g: &GroupReport) -> String {
    format!("{} · scenario {} · {}", algo_name(&g.algo), g.scenario, variant_name(&g.variant))
}

fn table(out: &mut String, t: &Table, level: &str) {
    let _ = write!(out, "<{level}>{}</{level}>\n<table><thead><tr>", escape(&t.title));
    for h in &t.header {
        let _ = write!(out, "<th>{}</th>", escape(h));
    }
    out.push_str("</tr></thead><tbody>\n");
    for r in &t.rows {
        out.push_str(if r.paper { "<tr class=\"paper\">" } else { "<tr>" });
        for c in &r.cells {
            let _ = write!(out, "<td>{}</td>", escape(c));
        }
        out.push_str("</tr>\n");
    }
    out.push_str("</tbody></table>\n");
}

fn scenarios(r: &StudyReport) -> Vec<String> {
    let mut s: Vec<String> = r.groups.iter().map(|g| g.scenario.clone()).collect();
    s.sort();
    s.dedup();
    s
}

/// Figs. 10 and 11: return and success against episode, one line per group of
/// the scenario, with translucent 95 % bands.
fn learning_curves(out: &mut String, r: &StudyReport, scenario: &str) {
    let groups: Vec<(usize, &GroupReport)> = r
        .groups
        .iter()
        .enumerate()
        .filter(|(_, g)| g.scenario == scenario && !g.curves.episode_return.is_empty())
        .collect();
    if groups.is_empty() {
        return;
    }
    let (pw, ph, top) = (290.0, 180.0, 28.0);
    let height = top + ph + 50.0 + 14.0 * groups.len() as f64;
    svg::open(out, 800.0, height, &format!("Learning curves, scenario {scenario}"));
    let last = groups
        .iter()
        .flat_map(|(_, g)| g.curves.episode_return.last().map(|p| p.episode))
        .max()
        .unwrap_or(1)
        .max(1) as f64;
    for (panel, (name, scale)) in [("Return", 1.0), ("Success (%)", 100.0)].into_iter().enumerate()
    {
        let pick = |g: &GroupReport| {
            if panel == 0 {
                g.curves.episode_return.clone()
            } else {
                g.curves.success_rate.clone()
            }
        };
        let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
        for (_, g) in &groups {
            for p in pick(g) {
                let (a, b) = p.ci95.map_or((p.mean, p.mean), |c| (c.lo, c.hi));
                lo = lo.min(scale * a);
                hi = hi.max(scale * b);
            }
        }
        if panel == 1 {
            (lo, hi) = (0.0, 100.0);
        } else if !(lo.is_finite() && hi.is_finite() && hi > lo) {
            let base = if lo.is_finite() { lo } else { 0.0 };
            (lo, hi) = (base - 1.0, base + 1.0);
        }
        let f = Frame {
            left: 70.0 + panel as f64 * 400.0,
            top,
            width: pw,
            height: ph,
            x: (0.0, last),
            y: (lo, hi),
        };
        svg::label(out, f.left + 0.5 * pw, 16.0, &format!("{name}, scenario {scenario}"), "middle");
        for &(i, g) in &groups {
            let pts = pick(g);
            let xs: Vec<f64> = pts.iter().map(|p| p.episode as f64).collect();
            let band: Vec<_> = pts.iter().filter(|p| p.ci95.is_some()).collect();
            if band.len() == pts.len() {
                let lo: Vec<f64> =
                    band.iter().filter_map(|p| p.ci95).map(|c| scale * c.lo).collect();
                let hi: Vec<f64> =
                    band.iter().filter_map(|p| p.ci95).map(|c| scale * c.hi).collect();
                f.band(out, &xs, &lo, &hi, svg::colour(i));
            }
            let line: Vec<(f64, f64)> =
                pts.iter().map(|p| (p.episode as f64, scale * p.mean)).collect();
            f.line(out, &line, svg::colour(i), false);
        }
        f.axes(out, "episode", name);
    }
    let items: Vec<(String, &str)> = groups
        .iter()
        .map(|&(i, g)| (format!("{} — {} seeds", series_name(g), g.curves.seeds), svg::colour(i)))
        .collect();
    svg::legend(out, 70.0, top + ph + 56.0, &items);
    svg::close(out);
}

/// Fig. 12: success and mean time per test condition, grouped bars with 95 % CI whiskers.
fn per_speed(out: &mut String, r: &StudyReport, scenario: &str) {
    let groups: Vec<(usize, &GroupReport)> = r
        .groups
        .iter()
        .enumerate()
        .filter(|(_, g)| g.scenario == scenario && g.tested > 0)
        .collect();
    let conds = all_conditions(
        &r.groups.iter().filter(|g| g.scenario == scenario).cloned().collect::<Vec<_>>(),
    );
    if groups.is_empty() || conds.is_empty() {
        return;
    }
    let (pw, ph, top) = (290.0, 180.0, 28.0);
    let height = top + ph + 64.0 + 14.0 * groups.len() as f64;
    svg::open(out, 800.0, height, &format!("Success and time per test speed, scenario {scenario}"));
    let n = conds.len() as f64;
    let bar = 0.8 / groups.len() as f64;
    for panel in 0..2 {
        let value = |g: &GroupReport, k: &(Option<f32>, String)| {
            find_condition(g, k).and_then(|c| {
                if panel == 0 {
                    Some((
                        100.0 * c.mean_success_rate,
                        c.success_ci95.map(|i| (100.0 * i.lo, 100.0 * i.hi)),
                    ))
                } else {
                    c.mean_time_s.map(|t| (t, c.time_ci95.map(|i| (i.lo, i.hi))))
                }
            })
        };
        let mut top_v: f64 = if panel == 0 { 100.0 } else { 1.0 };
        for (_, g) in &groups {
            for k in &conds {
                if let Some((v, ci)) = value(g, k) {
                    top_v = top_v.max(ci.map_or(v, |c| c.1)).max(v);
                }
            }
        }
        let f = Frame {
            left: 70.0 + panel as f64 * 400.0,
            top,
            width: pw,
            height: ph,
            x: (0.0, n),
            y: (0.0, top_v * if panel == 0 { 1.0 } else { 1.1 }),
        };
        let name = if panel == 0 { "Success (%)" } else { "Mean time of landings (s)" };
        svg::label(out, f.left + 0.5 * pw, 16.0, &format!("{name}, scenario {scenario}"), "middle");
        for (ci, k) in conds.iter().enumerate() {
            for (slot, &(gi, g)) in groups.iter().enumerate() {
                let x0 = ci as f64 + 0.1 + slot as f64 * bar;
                if let Some((v, band)) = value(g, k) {
                    f.rect(
                        out,
                        (x0, 0.0),
                        (x0 + bar * 0.9, v),
                        &format!(r#"fill="{}""#, svg::colour(gi)),
                    );
                    if let Some((lo, hi)) = band {
                        f.whisker(out, x0 + bar * 0.45, lo.max(0.0), hi);
                    }
                }
                // The paper's per-speed success, where its text gives one, as a ring.
                let published = k.0.filter(|_| panel == 0).and_then(|v| {
                    let row = r.paper.iter().find(|p| p.algo == g.algo)?;
                    row.success_by_speed.iter().find(|s| (s.speed_mps - v).abs() < 1e-3)
                });
                if let Some(p) = published {
                    let _ = write!(
                        out,
                        r##"<circle cx="{:.1}" cy="{:.1}" r="4" fill="white" stroke="#000" stroke-width="1.5"/>"##,
                        f.px(x0 + bar * 0.45),
                        f.py(100.0 * p.success_rate)
                    );
                }
            }
        }
        let x_ticks =
            conds.iter().enumerate().map(|(i, k)| (i as f64 + 0.5, k.1.clone())).collect();
        f.axes_with(out, x_ticks, "UGV speed", name);
    }
    let mut items: Vec<(String, &str)> = groups
        .iter()
        .map(|&(i, g)| (format!("{} — {} tested seeds", series_name(g), g.tested), svg::colour(i)))
        .collect();
    items.push(("white ring: the paper's value (from its text)".into(), "#fff"));
    svg::legend(out, 70.0, top + ph + 56.0, &items);
    svg::close(out);
}

/// The LP rectangle and its safe zone, centred at (cx, cy).
fn platform(out: &mut String, f: &Frame, cx: f64, cy: f64, fill: &str) {
    let (hx, hy) = (0.5 * LP_LENGTH_M, 0.5 * LP_WIDTH_M);
    f.rect(
        out,
        (cx - hx, cy - hy),
        (cx + hx, cy + hy),
        &format!(r##"fill="{fill}" stroke="#222""##),
    );
    let (sx, sy) = (hx * SAFE_ZONE_FRACTION, hy * SAFE_ZONE_FRACTION);
    f.rect(
        out,
        (cx - sx, cy - sy),
        (cx + sx, cy + sy),
        r##"fill="none" stroke="#222" stroke-dasharray="4 3""##,
    );
}

/// Fig. 13: landing points at 0.5 m/s on the LP, to scale, with the 2-sigma circle.
fn landing_points(out: &mut String, g: &GroupReport, colour: &str) {
    let Some(l) = &g.landing else { return };
    let pts: Vec<(f64, f64)> = l.points_m.iter().map(|p| (p[0] as f64, p[1] as f64)).collect();
    let reach = pts.iter().fold(0.0f64, |m, p| m.max(p.0.abs()).max(p.1.abs())).min(2.0);
    let (hx, hy) = ((0.5f64).max(reach * 1.05), (0.4f64).max(reach * 1.05));
    let f = Frame::to_scale(55.0, 26.0, 250.0, 190.0, (-hx, hx), (-hy, hy));
    svg::open(out, 320.0, 262.0, &format!("Landing points, {}", panel_name(g)));
    svg::label(out, 180.0, 16.0, &panel_name(g), "middle");
    platform(out, &f, 0.0, 0.0, "#eee");
    // Filled: landed; hollow: came down to the LP's height off its centre.
    for (i, &(x, y)) in pts.iter().enumerate() {
        if l.landed.get(i).copied().unwrap_or(true) {
            f.dot(out, x, y, 2.2, colour);
        } else {
            f.ring(out, x, y, 2.2, colour);
        }
    }
    if let (Some(s), false) = (l.pooled_sigma_m, pts.is_empty()) {
        let n = pts.len() as f64;
        let (mx, my) =
            (pts.iter().map(|p| p.0).sum::<f64>() / n, pts.iter().map(|p| p.1).sum::<f64>() / n);
        f.circle(
            out,
            mx,
            my,
            2.0 * s,
            &format!(r#"fill="none" stroke="{colour}" stroke-width="1.5""#),
        );
    }
    f.axes(out, "x on the LP (m)", "y on the LP (m)");
    svg::close(out);
}

/// Fig. 14: UAV and UGV paths at 0.5 m/s, top view, to scale; the LP at its final place.
fn trajectories(out: &mut String, g: &GroupReport) {
    if g.example_trajectories.is_empty() {
        return;
    }
    let all = g.example_trajectories.iter().flat_map(|t| t.points.iter());
    let (mut x0, mut x1, mut y0, mut y1) =
        (f64::INFINITY, f64::NEG_INFINITY, f64::INFINITY, f64::NEG_INFINITY);
    for p in all {
        for q in [p.uav_m, p.ugv_m] {
            x0 = x0.min(q[0] as f64);
            x1 = x1.max(q[0] as f64);
            y0 = y0.min(q[1] as f64);
            y1 = y1.max(q[1] as f64);
        }
    }
    if !(x0.is_finite() && y0.is_finite()) {
        return;
    }
    let pad = 0.6;
    let f = Frame::to_scale(55.0, 26.0, 330.0, 190.0, (x0 - pad, x1 + pad), (y0 - pad, y1 + pad));
    svg::open(out, 400.0, 262.0, &format!("Trajectories, {}", panel_name(g)));
    svg::label(out, 220.0, 16.0, &panel_name(g), "middle");
    for t in &g.example_trajectories {
        let ugv: Vec<(f64, f64)> =
            t.points.iter().map(|p| (p.ugv_m[0] as f64, p.ugv_m[1] as f64)).collect();
        let uav: Vec<(f64, f64)> =
            t.points.iter().map(|p| (p.uav_m[0] as f64, p.uav_m[1] as f64)).collect();
        if let Some(&(cx, cy)) = ugv.last() {
            platform(out, &f, cx, cy, "none");
        }
        f.line(out, &ugv, "#d62728", false);
        f.line(out, &uav, "#1f77b4", false);
        if let Some(&(x, y)) = uav.first() {
            f.dot(out, x, y, 3.0, "#1f77b4");
        }
    }
    svg::legend(out, 62.0, 42.0, &[("UAV".into(), "#1f77b4"), ("UGV".into(), "#d62728")]);
    f.axes(out, "x (m)", "y (m)");
    svg::close(out);
}

fn comparisons(out: &mut String, r: &StudyReport) {
    out.push_str("<h2>Comparisons: the paper's ordering LCS &gt; TD3+ACOACH &gt; TD3</h2>\n");
    if r.comparisons.is_empty() {
        out.push_str(
            "<p>No pair of the paper's algorithms shares a scenario and variant yet.</p>\n",
        );
        return;
    }
    out.push_str("<ul>\n");
    for c in &r.comparisons {
        let class = match c.verdict {
            Verdict::Supports => "supports",
            Verdict::Refutes => "refutes",
            Verdict::Inconclusive => "inconclusive",
            Verdict::TooFewSeeds => "too-few-seeds",
        };
        let per: Vec<String> = c
            .per_condition
            .iter()
            .map(|d| {
                let at = d.speed_mps.map_or_else(|| d.condition.clone(), |v| format!("{v} m/s"));
                format!("{at} {} {}", pp(d.success_difference), ci_pp(d.difference_ci95))
            })
            .collect();
        let _ = writeln!(
            out,
            "<li>Scenario {}, {}: <span class=\"{class}\">{}</span> (tested seeds {} and {}).<br><small>per test speed: {}</small></li>",
            escape(&c.scenario),
            escape(variant_name(&c.variant)),
            escape(&comparison_sentence(c)),
            c.first_tested,
            c.second_tested,
            escape(&per.join("; "))
        );
    }
    out.push_str("</ul>\n");
}

/// The whole report as an HTML document.
pub fn to_html(r: &StudyReport) -> String {
    let mut out = String::new();
    let title = escape(&r.title);
    let _ = write!(
        out,
        "<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\"><title>{title}</title><style>{CSS}</style></head><body>\n<h1>{title}</h1>\n"
    );
    let p = &r.progress;
    let _ = writeln!(
        out,
        "<p>Progress: {} cells, {} trained, {} tested, {} failed, {} pending.</p>",
        p.cells_total, p.trained, p.tested, p.failed, p.pending
    );
    table(&mut out, &tables::table_iii(r), "h2");
    out.push_str("<h3>Fig. 12: success and time per test speed</h3>\n");
    for s in scenarios(r) {
        per_speed(&mut out, r, &s);
    }
    table(&mut out, &tables::table_iv(r), "h2");
    out.push_str("<h3>Fig. 13: landing points at 0.5 m/s on the 0.8 m × 0.6 m LP (dashed: safe zone; circle: 2σ; hollow: not landed)</h3>\n<div class=\"figs\">\n");
    for (i, g) in r.groups.iter().enumerate() {
        landing_points(&mut out, g, svg::colour(i));
    }
    out.push_str("</div>\n");
    table(&mut out, &tables::table_v(r), "h2");
    if r.groups.iter().any(|g| !g.example_trajectories.is_empty()) {
        out.push_str("<h3>Fig. 14: landing trajectories at 0.5 m/s, top view (the LP at its final place)</h3>\n<div class=\"figs\">\n");
        for g in &r.groups {
            trajectories(&mut out, g);
        }
        out.push_str("</div>\n");
    }
    comparisons(&mut out, r);
    let sweeps = tables::sweep_tables(r);
    if !sweeps.is_empty() {
        out.push_str("<h2>Sweep ranking</h2>\n");
    }
    for t in &sweeps {
        table(&mut out, t, "h3");
    }
    out.push_str("<h2>Figs. 10 and 11: learning curves</h2>\n");
    for s in scenarios(r) {
        learning_curves(&mut out, r, &s);
    }
    table(&mut out, &tables::curve_table(r), "h3");
    let notes: Vec<String> = r
        .groups
        .iter()
        .flat_map(|g| g.notes.iter().map(move |n| format!("{}: {n}", panel_name(g))))
        .collect();
    if !notes.is_empty() {
        out.push_str("<h2>Notes</h2>\n<ul>");
        for n in notes {
            let _ = write!(out, "<li>{}</li>", escape(&n));
        }
        out.push_str("</ul>\n");
    }
    let m = &r.method;
    let _ = write!(
        out,
        "<h2>Method</h2>\n<p>{}</p>\n</body></html>\n",
        escape(&method_paragraph(m.bootstrap_resamples, m.bootstrap_seed, m.smoothing_window))
    );
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::fixtures::{cell, study};
    use crate::{build_report, ReportOptions};

    fn count(s: &str, pat: &str) -> usize {
        s.matches(pat).count()
    }

    #[test]
    fn html_has_figures_and_is_balanced() {
        let html = to_html(&build_report(&study(), &ReportOptions::default()));
        assert!(html.starts_with("<!DOCTYPE html>") && html.ends_with("</html>\n"));
        let svgs = count(&html, "<svg");
        // Per scenario: curves and per-speed; per group: landing points and trajectories.
        assert_eq!(svgs, 2 + 4 + 4, "{svgs}");
        assert_eq!(svgs, count(&html, "</svg>"));
        for tag in ["table", "ul", "div", "h2", "h3", "tr", "td", "th"] {
            assert_eq!(
                count(&html, &format!("<{tag}>")) + count(&html, &format!("<{tag} ")),
                count(&html, &format!("</{tag}>")),
                "{tag}"
            );
        }
        assert!(html.contains("83.75 %"));
        assert!(html.contains("<polygon"), "the 95 % bands");
        // Hollow: the landing points that did not land (every fifth in the fixture).
        assert!(count(&html, r#"stroke-width="1.2"/>"#) > 0 && html.contains("hollow: not landed"));
        assert!(!html.contains("NaN") && !html.contains("inf"));
    }

    #[test]
    fn html_escapes_user_text() {
        let mut c = cell("td3", "<script>alert(1)</script>", 0, Some(60));
        c.algo = "<b>x</b>".into();
        let opts = ReportOptions { title: "<script>t</script> & co".into(), ..Default::default() };
        let html = to_html(&build_report(&[c], &opts));
        assert!(!html.contains("<script"), "{html}");
        assert!(!html.contains("<b>"));
        assert!(html.contains("&lt;script&gt;alert(1)&lt;/script&gt;"));
        assert!(html.contains("&lt;script&gt;t&lt;/script&gt; &amp; co"));
        assert_eq!(escape("<script>"), "&lt;script&gt;");
    }

    #[test]
    fn an_empty_study_renders() {
        let html = to_html(&build_report(&[], &ReportOptions::default()));
        assert_eq!(count(&html, "<svg"), 0);
        assert!(html.contains("Progress: 0 cells"));
    }
}
