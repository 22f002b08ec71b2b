//! Number and label formatting shared by the Markdown and HTML renderings.

use landing_sim::evaluate::MeanStd;

use crate::report::{Comparison, ConditionSuccess, GroupReport, Verdict};
use crate::stats::Interval;

/// The paper's name of an algorithm key; unknown keys are shown as they are.
pub fn algo_name(algo: &str) -> String {
    match algo {
        "td3" => "TD3".into(),
        "td3-acoach" => "TD3+ACOACH".into(),
        "mctd3" => "MCTD3".into(),
        "lcs" => "LCS".into(),
        other => other.into(),
    }
}

/// "default" for the default config's empty label.
pub fn variant_name(variant: &str) -> &str {
    if variant.is_empty() {
        "default"
    } else {
        variant
    }
}

/// A rate in [0, 1] as a percentage with one decimal: "83.8 %".
pub fn pct(rate: f64) -> String {
    format!("{:.1} %", 100.0 * rate)
}

pub fn opt_pct(rate: Option<f64>) -> String {
    rate.map_or_else(|| "–".into(), pct)
}

/// A difference of rates in percentage points, signed: "+12.3 pp".
pub fn pp(diff: f64) -> String {
    format!("{:+.1} pp", 100.0 * diff)
}

/// A CI of rates in percent: "[77.0, 90.5]".
pub fn ci_pct(ci: Option<Interval>) -> String {
    ci.map_or_else(|| "–".into(), |c| format!("[{:.1}, {:.1}]", 100.0 * c.lo, 100.0 * c.hi))
}

/// A CI of a difference in percentage points, signed: "[+4.1, +20.2]".
pub fn ci_pp(ci: Option<Interval>) -> String {
    ci.map_or_else(|| "–".into(), |c| format!("[{:+.1}, {:+.1}]", 100.0 * c.lo, 100.0 * c.hi))
}

/// Metres as cm with one decimal.
pub fn cm(m: Option<f64>) -> String {
    m.map_or_else(|| "–".into(), |m| format!("{:.1}", 100.0 * m))
}

/// A MeanStd in metres (or m/s) as "mean ± std" in cm (or cm/s).
pub fn cm_pm(m: Option<MeanStd>) -> String {
    m.map_or_else(|| "–".into(), |m| format!("{:.1} ± {:.1}", 100.0 * m.mean, 100.0 * m.std))
}

pub fn seconds(s: Option<f64>) -> String {
    s.map_or_else(|| "–".into(), |s| format!("{s:.3}"))
}

/// The column label of a test condition: its speed, or its own label.
pub fn condition_label(c: &ConditionSuccess) -> String {
    match c.speed_mps {
        Some(v) => format!("{v} m/s"),
        None => c.condition.clone(),
    }
}

/// Test conditions over all groups, in order of speed (trajectories last).
pub fn all_conditions(groups: &[GroupReport]) -> Vec<(Option<f32>, String)> {
    let mut keys: Vec<(Option<f32>, String)> = Vec::new();
    for g in groups {
        for c in &g.success.per_condition {
            let k = (c.speed_mps, condition_label(c));
            if !keys.contains(&k) {
                keys.push(k);
            }
        }
    }
    keys.sort_by(|a, b| match (a.0, b.0) {
        (Some(x), Some(y)) => x.total_cmp(&y),
        (Some(_), None) => std::cmp::Ordering::Less,
        (None, Some(_)) => std::cmp::Ordering::Greater,
        (None, None) => a.1.cmp(&b.1),
    });
    keys
}

/// The group's condition matching a key of [`all_conditions`].
pub fn find_condition<'a>(
    g: &'a GroupReport,
    key: &(Option<f32>, String),
) -> Option<&'a ConditionSuccess> {
    g.success.per_condition.iter().find(|c| c.speed_mps == key.0 && condition_label(c) == key.1)
}

/// The claim in words: "LCS > TD3+ACOACH".
pub fn claim(c: &Comparison) -> String {
    format!("{} > {}", algo_name(&c.first), algo_name(&c.second))
}

/// One comparison as a sentence:
/// "supports LCS > TD3+ACOACH: +12.3 pp, 95 % CI [+4.1, +20.2], P(improvement) 0.83, IQM +11.0 pp".
pub fn comparison_sentence(c: &Comparison) -> String {
    let numbers = match c.success_difference {
        Some(d) => format!(
            ": {}, 95 % CI {}, P(improvement) {}, IQM difference {}",
            pp(d),
            ci_pp(c.difference_ci95),
            c.probability_of_improvement.map_or_else(|| "–".into(), |p| format!("{p:.2}")),
            c.iqm_difference.map_or_else(|| "–".into(), pp),
        ),
        None => String::new(),
    };
    let head = match c.verdict {
        Verdict::Supports => format!("supports {}", claim(c)),
        Verdict::Refutes => format!("refutes {}", claim(c)),
        Verdict::Inconclusive => format!("inconclusive on {}", claim(c)),
        Verdict::TooFewSeeds => format!(
            "too few tested seeds for {} ({} and {}; at least 3 each)",
            claim(c),
            c.first_tested,
            c.second_tested
        ),
    };
    format!("{head}{numbers}")
}

/// The method paragraph of both renderings.
pub fn method_paragraph(resamples: u32, seed: u64, window: usize) -> String {
    format!(
        "Each training run (seed) is one sample: a seed's success rate is the mean over its test \
         conditions of its trials' success. Means are over tested seeds; untested cells are counted \
         in the progress but not averaged. 95 % CIs of success and of differences are percentile \
         bootstraps over seeds ({resamples} resamples, seed {seed}; in comparisons the seeds of \
         each group are resampled independently). The IQM is the mean of the middle 50 % of the \
         seeds' scores with fractional weighting of the seeds straddling the quartiles (equal to \
         rliable's 25 % trimmed mean when the seed count is a multiple of 4). P(improvement) is the \
         share of seed pairs where the first algorithm scores higher, ties counting one half. A \
         comparison supports a claim when its CI lies above 0, refutes it when below, and needs at \
         least 3 tested seeds per group; CIs need 2. Learning curves are trailing moving averages over \
         {window} episodes per seed, averaged over seeds, with Student-t 95 % bands (none for one \
         seed). Tables IV and V are at 0.5 m/s: per-seed statistics averaged over seeds; the \
         paper-style total is sqrt(x² + y²) of the mean |x| and |y| (and of the stds), the way the \
         paper's totals are computed. Paper rows are the published figures (scenario B policies, \
         100 trials per speed)."
    )
}
