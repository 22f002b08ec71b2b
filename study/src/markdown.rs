//! The study report as GitHub-flavoured Markdown: progress, Tables III to V with
//! the paper's rows beside ours, the comparisons in words, sweep rankings and the method.

use std::fmt::Write;

use crate::report::StudyReport;
use crate::tables::{self, Table};
use crate::text::*;

/// A table cell: `|` and line breaks would break the table.
fn cell(s: &str) -> String {
    s.replace('\\', "\\\\").replace('|', "\\|").replace(['\n', '\r'], " ")
}

/// Renders a table with its title as a `##` heading.
fn table(out: &mut String, t: &Table, level: &str) {
    let _ = writeln!(out, "{level} {}\n", cell(&t.title));
    let header: Vec<String> = t.header.iter().map(|h| cell(h)).collect();
    let _ = writeln!(out, "| {} |", header.join(" | "));
    let _ = writeln!(out, "|{}", "---|".repeat(header.len()));
    for r in &t.rows {
        let cells: Vec<String> = r.cells.iter().map(|c| cell(c)).collect();
        let _ = writeln!(out, "| {} |", cells.join(" | "));
    }
    let _ = writeln!(out);
}

fn comparisons(out: &mut String, r: &StudyReport) {
    let _ = writeln!(out, "## Comparisons: the paper's ordering LCS > TD3+ACOACH > TD3\n");
    if r.comparisons.is_empty() {
        let _ =
            writeln!(out, "No pair of the paper's algorithms shares a scenario and variant yet.\n");
        return;
    }
    for c in &r.comparisons {
        let _ = writeln!(
            out,
            "- Scenario {}, {}: {} (tested seeds {} and {}).",
            cell(&c.scenario),
            cell(variant_name(&c.variant)),
            comparison_sentence(c),
            c.first_tested,
            c.second_tested
        );
        if !c.per_condition.is_empty() {
            let per: Vec<String> = c
                .per_condition
                .iter()
                .map(|d| {
                    let at =
                        d.speed_mps.map_or_else(|| d.condition.clone(), |v| format!("{v} m/s"));
                    format!(
                        "{} {} {}",
                        cell(&at),
                        pp(d.success_difference),
                        ci_pp(d.difference_ci95)
                    )
                })
                .collect();
            let _ = writeln!(out, "  - per test speed: {}", per.join("; "));
        }
    }
    let _ = writeln!(out);
}

/// The whole report as Markdown.
pub fn to_markdown(r: &StudyReport) -> String {
    let mut out = String::new();
    let p = &r.progress;
    let _ = writeln!(out, "# {}\n", cell(&r.title));
    let _ = writeln!(
        out,
        "Progress: {} cells, {} trained, {} tested, {} failed, {} pending.\n",
        p.cells_total, p.trained, p.tested, p.failed, p.pending
    );
    table(&mut out, &tables::table_iii(r), "##");
    table(&mut out, &tables::table_iv(r), "##");
    table(&mut out, &tables::table_v(r), "##");
    comparisons(&mut out, r);
    let sweeps = tables::sweep_tables(r);
    if !sweeps.is_empty() {
        let _ = writeln!(out, "## Sweep ranking\n");
    }
    for t in &sweeps {
        table(&mut out, t, "###");
    }
    table(&mut out, &tables::curve_table(r), "##");
    let notes: Vec<String> = r
        .groups
        .iter()
        .flat_map(|g| {
            g.notes.iter().map(move |n| {
                format!(
                    "- {} / {} / {}: {}",
                    algo_name(&g.algo),
                    g.scenario,
                    variant_name(&g.variant),
                    n
                )
            })
        })
        .collect();
    if !notes.is_empty() {
        let _ = writeln!(out, "## Notes\n\n{}\n", cell_lines(&notes));
    }
    let m = &r.method;
    let _ = writeln!(
        out,
        "## Method\n\n{}",
        method_paragraph(m.bootstrap_resamples, m.bootstrap_seed, m.smoothing_window)
    );
    out
}

fn cell_lines(lines: &[String]) -> String {
    lines.iter().map(|l| l.replace(['\n', '\r'], " ")).collect::<Vec<_>>().join("\n")
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::fixtures::{cell as fixture_cell, study};
    use crate::{build_report, ReportOptions};

    #[test]
    fn markdown_has_the_paper_and_our_numbers() {
        let md = to_markdown(&build_report(&study(), &ReportOptions::default()));
        assert!(md.contains("83.75 %"), "{md}");
        // LCS seeds 95, 96, 95, 96 at 0 m/s: mean success (95.5 + 90.5 + 80.5 + 65.5) / 4 = 83.0 %.
        assert!(md.contains("| LCS | b | default | 4 (4) | 83.0 % |"), "{md}");
        assert!(md.contains("supports LCS > TD3+ACOACH: +24.5 pp, 95 % CI ["), "{md}");
        assert!(md.contains("inconclusive on TD3+ACOACH > TD3"));
        assert!(md.contains("too few tested seeds for LCS > MCTD3"));
        assert!(md.contains("Progress: 14 cells, 13 trained, 13 tested, 0 failed, 1 pending."));
        assert!(md.contains("## Method"));
        assert!(md.contains("| LCS (paper) | b | paper | 100 trials | 6.5 ± 12.1 | 8.2 ± 14.1 |"));
        assert!(md.contains("27.3 ± 19.2"));
    }

    #[test]
    fn pipes_in_labels_do_not_break_tables() {
        let mut c = fixture_cell("td3", "a|b", 0, Some(50));
        c.variant = "x|y".into();
        let md = to_markdown(&build_report(&[c], &ReportOptions::default()));
        assert!(md.contains("x\\|y"));
    }
}
