//! Statistics over seeds: means, Student-t and percentile-bootstrap confidence
//! intervals, the interquartile mean and the probability of improvement (the
//! aggregate metrics of rliable, Agarwal et al. 2021), and moving averages.
//!
//! Every estimate here treats one *seed* (one training run) as one sample: the
//! trials of a test are already averaged into the seed's success rate.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

/// A closed interval, e.g. a 95 % confidence interval.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Interval {
    pub lo: f64,
    pub hi: f64,
}

impl Interval {
    pub fn contains(&self, x: f64) -> bool {
        self.lo <= x && x <= self.hi
    }
    pub fn width(&self) -> f64 {
        self.hi - self.lo
    }
}

/// Two-sided 97.5 % quantiles of Student's t for 1..=30 degrees of freedom (the
/// table of `server/src/api/compare.rs`); beyond 30 the normal 1.96.
const T_975: [f64; 30] = [
    12.706, 4.303, 3.182, 2.776, 2.571, 2.447, 2.365, 2.306, 2.262, 2.228, 2.201, 2.179, 2.160,
    2.145, 2.131, 2.120, 2.110, 2.101, 2.093, 2.086, 2.080, 2.074, 2.069, 2.064, 2.060, 2.056,
    2.052, 2.048, 2.045, 2.042,
];

/// The 97.5 % quantile of Student's t with `df` degrees of freedom (`df` >= 1).
pub fn t975(df: usize) -> f64 {
    T_975.get(df.wrapping_sub(1)).copied().unwrap_or(1.96)
}

/// Arithmetic mean; `None` for an empty sample.
pub fn mean(xs: &[f64]) -> Option<f64> {
    if xs.is_empty() {
        None
    } else {
        Some(xs.iter().sum::<f64>() / xs.len() as f64)
    }
}

/// Sample standard deviation (n - 1 in the denominator); `None` below two samples.
pub fn sample_std(xs: &[f64]) -> Option<f64> {
    let m = mean(xs)?;
    if xs.len() < 2 {
        return None;
    }
    let var = xs.iter().map(|x| (x - m) * (x - m)).sum::<f64>() / (xs.len() - 1) as f64;
    Some(var.sqrt())
}

/// 95 % Student-t confidence interval of the mean: mean ± t(n-1) · s / sqrt(n).
/// `None` below two samples (there is no spread to estimate).
pub fn t_ci95(xs: &[f64]) -> Option<Interval> {
    let m = mean(xs)?;
    let s = sample_std(xs)?;
    let half = t975(xs.len() - 1) * s / (xs.len() as f64).sqrt();
    Some(Interval { lo: m - half, hi: m + half })
}

/// Interquartile mean: the mean of the middle 50 % of the sample's empirical
/// distribution, with *fractional weighting at the edges*. Sorted, each sample
/// covers 1/n of the probability mass; the IQM averages the mass between the
/// 25 % and 75 % quantiles, so a sample straddling a quartile counts with the
/// part of it inside. For n divisible by 4 this equals rliable's trimmed mean
/// (`scipy.stats.trim_mean(x, 0.25)`); otherwise it is the smooth version of it.
/// n = 1 gives the sample itself, n = 2 the mean, n = 3 `(x0 + 4 x1 + x2) / 6`.
pub fn iqm(xs: &[f64]) -> Option<f64> {
    if xs.is_empty() {
        return None;
    }
    let mut v = xs.to_vec();
    v.sort_by(f64::total_cmp);
    let n = v.len() as f64;
    let (lo, hi) = (0.25 * n, 0.75 * n);
    let mut sum = 0.0;
    for (i, x) in v.iter().enumerate() {
        let (a, b) = (i as f64, i as f64 + 1.0);
        let w = (b.min(hi) - a.max(lo)).max(0.0);
        sum += w * x;
    }
    Some(sum / (hi - lo))
}

/// rliable's probability of improvement P(X > Y): over all pairs of one seed of X
/// and one of Y, the share where X's score is higher, ties counting one half.
pub fn probability_of_improvement(xs: &[f64], ys: &[f64]) -> Option<f64> {
    if xs.is_empty() || ys.is_empty() {
        return None;
    }
    let mut wins = 0.0;
    for x in xs {
        for y in ys {
            if x > y {
                wins += 1.0;
            } else if x == y {
                wins += 0.5;
            }
        }
    }
    Some(wins / (xs.len() * ys.len()) as f64)
}

/// A deterministic random stream for one bootstrap, from the report's seed and a
/// label (the group or comparison it belongs to): a group's interval does not
/// depend on which other groups the study has, or their order.
pub fn bootstrap_rng(seed: u64, label: &str) -> ChaCha8Rng {
    // FNV-1a of the label, mixed with the seed.
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for b in label.bytes() {
        h ^= b as u64;
        h = h.wrapping_mul(0x0000_0100_0000_01b3);
    }
    ChaCha8Rng::seed_from_u64(h ^ seed.wrapping_mul(0x9e37_79b9_7f4a_7c15))
}

/// The 2.5 % and 97.5 % percentiles of `stats` (sorted in place), linearly interpolated.
fn percentile_interval(stats: &mut [f64]) -> Option<Interval> {
    if stats.is_empty() {
        return None;
    }
    stats.sort_by(f64::total_cmp);
    let q = |p: f64| {
        let pos = p * (stats.len() - 1) as f64;
        let (i, f) = (pos.floor() as usize, pos - pos.floor());
        let j = (i + 1).min(stats.len() - 1);
        stats[i] * (1.0 - f) + stats[j] * f
    };
    Some(Interval { lo: q(0.025), hi: q(0.975) })
}

/// Mean of a resample (with replacement, same size) of `xs`.
fn resampled_mean(xs: &[f64], rng: &mut ChaCha8Rng) -> f64 {
    let n = xs.len();
    (0..n).map(|_| xs[rng.random_range(0..n)]).sum::<f64>() / n as f64
}

/// 95 % percentile-bootstrap CI of the mean over seeds: `resamples` resamples of
/// the seeds with replacement. `None` for an empty sample or zero resamples; one
/// seed gives the degenerate interval [x, x].
pub fn bootstrap_mean_ci(xs: &[f64], resamples: u32, rng: &mut ChaCha8Rng) -> Option<Interval> {
    // One seed says nothing of the spread between seeds: no interval, rather than a
    // zero-width one that reads as certainty.
    if xs.len() < 2 || resamples == 0 {
        return None;
    }
    let mut stats: Vec<f64> = (0..resamples).map(|_| resampled_mean(xs, rng)).collect();
    percentile_interval(&mut stats)
}

/// 95 % percentile-bootstrap CI of mean(xs) - mean(ys), the seeds of each group
/// resampled independently (the groups are independent training runs).
pub fn bootstrap_diff_ci(
    xs: &[f64],
    ys: &[f64],
    resamples: u32,
    rng: &mut ChaCha8Rng,
) -> Option<Interval> {
    if xs.len() < 2 || ys.len() < 2 || resamples == 0 {
        return None;
    }
    let mut stats: Vec<f64> =
        (0..resamples).map(|_| resampled_mean(xs, rng) - resampled_mean(ys, rng)).collect();
    percentile_interval(&mut stats)
}

/// Trailing moving average: element i is the mean of `xs[i+1-w ..= i]` (fewer at
/// the start). A window of 0 or 1 returns the input.
pub fn moving_average(xs: &[f64], window: usize) -> Vec<f64> {
    let w = window.max(1);
    let mut out = Vec::with_capacity(xs.len());
    let mut sum = 0.0;
    for i in 0..xs.len() {
        sum += xs[i];
        if i >= w {
            sum -= xs[i - w];
        }
        out.push(sum / (i + 1).min(w) as f64);
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bootstrap_ci_contains_the_mean_and_shrinks_with_more_seeds() {
        let small = [0.2, 0.5, 0.9, 0.4, 0.6];
        let large: Vec<f64> = (0..40).map(|i| small[i % 5]).collect();
        let a = bootstrap_mean_ci(&small, 2000, &mut bootstrap_rng(0, "x")).unwrap();
        let b = bootstrap_mean_ci(&large, 2000, &mut bootstrap_rng(0, "x")).unwrap();
        let m = mean(&small).unwrap();
        assert!(a.contains(m) && b.contains(m), "{a:?} {b:?} {m}");
        assert!(b.width() < 0.6 * a.width(), "{a:?} {b:?}");
        assert!(a.lo >= 0.2 && a.hi <= 0.9);
    }

    #[test]
    fn bootstrap_is_deterministic_for_a_seed() {
        let xs = [0.1, 0.7, 0.3, 0.8];
        assert_eq!(bootstrap_mean_ci(&[0.5], 500, &mut bootstrap_rng(7, "g")), None, "one seed");
        let a = bootstrap_mean_ci(&xs, 500, &mut bootstrap_rng(7, "g")).unwrap();
        let b = bootstrap_mean_ci(&xs, 500, &mut bootstrap_rng(7, "g")).unwrap();
        let c = bootstrap_mean_ci(&xs, 500, &mut bootstrap_rng(8, "g")).unwrap();
        assert_eq!(a, b);
        assert_ne!(a, c);
    }

    #[test]
    fn bootstrap_diff_of_separated_groups_excludes_zero() {
        let x = [0.8, 0.85, 0.9, 0.82];
        let y = [0.5, 0.55, 0.45, 0.6];
        let ci = bootstrap_diff_ci(&x, &y, 2000, &mut bootstrap_rng(0, "d")).unwrap();
        assert!(ci.lo > 0.2 && ci.hi < 0.45, "{ci:?}");
        assert!(bootstrap_diff_ci(&x, &[], 10, &mut bootstrap_rng(0, "d")).is_none());
    }

    #[test]
    fn iqm_of_known_vectors() {
        // n = 8: the middle four, 3..6 sorted.
        let xs = [8.0, 1.0, 7.0, 2.0, 6.0, 3.0, 5.0, 4.0];
        assert_eq!(iqm(&xs), Some(4.5));
        // An outlier does not move it.
        assert_eq!(iqm(&[1.0, 2.0, 3.0, 1000.0]), Some(2.5));
        // n = 5: weights 0, 0.75, 1, 0.75, 0 over 2.5.
        let v = iqm(&[0.0, 10.0, 20.0, 30.0, 100.0]).unwrap();
        assert!((v - (0.75 * 10.0 + 20.0 + 0.75 * 30.0) / 2.5).abs() < 1e-12);
        assert_eq!(iqm(&[3.0]), Some(3.0));
        assert_eq!(iqm(&[]), None);
    }

    #[test]
    fn t_ci_matches_a_hand_computation() {
        // mean 2.5, s = sqrt(5/3) = 1.29099, t(3) = 3.182, half = 3.182 * 1.29099 / 2.
        let ci = t_ci95(&[1.0, 2.0, 3.0, 4.0]).unwrap();
        let half = 3.182 * (5.0f64 / 3.0).sqrt() / 2.0;
        assert!((ci.lo - (2.5 - half)).abs() < 1e-12 && (ci.hi - (2.5 + half)).abs() < 1e-12);
        assert!((half - 2.054).abs() < 1e-3);
        assert!(t_ci95(&[1.0]).is_none());
        assert_eq!(t975(1), 12.706);
        assert_eq!(t975(100), 1.96);
    }

    #[test]
    fn probability_of_improvement_counts_ties_half() {
        assert_eq!(probability_of_improvement(&[1.0, 2.0], &[1.0, 0.0]), Some(0.875));
        assert_eq!(probability_of_improvement(&[1.0], &[1.0]), Some(0.5));
    }

    #[test]
    fn moving_average_is_trailing() {
        assert_eq!(moving_average(&[1.0, 3.0, 5.0, 7.0], 2), vec![1.0, 2.0, 4.0, 6.0]);
        assert_eq!(moving_average(&[1.0, 3.0], 0), vec![1.0, 3.0]);
    }
}
