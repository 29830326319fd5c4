//! Statistics for the benchmark: the Steel–Dwass all-pairs rank test (the test the paper uses,
//! Sec. V-B), the studentized range distribution it takes its p-values from, and the summary
//! statistics of the report (means, medians, quartiles).
//!
//! No maintained Rust crate offers the Steel–Dwass test, so it is implemented here and verified in
//! `tests/stats_reference.rs` against values computed with SciPy's `studentized_range` and
//! scikit-posthocs' `posthoc_dscf`, against the published 5 % and 1 % points of the studentized
//! range, and against the closed form for two groups.
//!
//! # The test
//!
//! For every pair (i, j) of the k groups, the n_i + n_j observations of the two groups are ranked
//! jointly (ties get their average rank). With W_j the rank sum of group j and s = n_i + n_j,
//!
//! ```text
//! E[W_j]   = n_j (s + 1) / 2
//! Var[W_j] = n_i n_j / 12 · [ (s + 1) − Σ_t (t³ − t) / (s (s − 1)) ]   (t: sizes of tie groups)
//! z_ij     = (W_j − E[W_j]) / √Var[W_j]
//! p_ij     = P(Q_{k,∞} ≥ √2 |z_ij|)
//! ```
//!
//! where Q_{k,∞} is the studentized range of k means with infinite degrees of freedom (Steel 1960;
//! Dwass 1960; Critchlow & Fligner 1991). The p-values are adjusted for the k(k−1)/2 comparisons by
//! construction. A pair in which every observation is tied has no variance: its z is 0 and p is 1.

use std::f64::consts::{FRAC_1_SQRT_2, SQRT_2};

/// Errors of the statistics functions: inputs that have no meaningful result.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum StatsError {
    /// Fewer than two groups were given (a pairwise test needs at least two).
    #[error("the Steel–Dwass test needs at least 2 groups, got {0}")]
    TooFewGroups(usize),
    /// A group has no observations.
    #[error("group {0} has no observations")]
    EmptyGroup(usize),
    /// An observation is NaN or infinite.
    #[error("group {group}, observation {index}: value {value} is not finite")]
    NonFinite {
        /// Index of the group.
        group: usize,
        /// Index of the observation within its group.
        index: usize,
        /// The offending value.
        value: f64,
    },
    /// The studentized range needs at least two means.
    #[error("the studentized range needs at least 2 means, got {0}")]
    TooFewMeans(usize),
    /// A quantile or range argument is NaN.
    #[error("argument is NaN")]
    NaN,
}

/// Φ(x), the standard normal distribution function, via libm's `erfc` (FreeBSD/musl, < 1 ulp).
pub fn normal_cdf(x: f64) -> f64 {
    0.5 * libm::erfc(-x * FRAC_1_SQRT_2)
}

/// Nodes (positive half) of the 12-point Gauss–Legendre rule on [−1, 1], as in R's `ptukey.c`
/// (Copenhaver & Holland 1988). Checked in the tests: the rule integrates x^22 exactly.
/// The digits are kept as published (beyond f64 precision) so they can be compared with the source.
#[allow(clippy::excessive_precision)]
const GL12_NODES: [f64; 6] = [
    0.981_560_634_246_719_250_690_549_090_149,
    0.904_117_256_370_474_856_678_465_866_119,
    0.769_902_674_194_304_687_036_893_833_213,
    0.587_317_954_286_617_447_296_702_418_941,
    0.367_831_498_998_180_193_752_691_536_644,
    0.125_233_408_511_468_915_472_441_369_464,
];
/// Weights belonging to [`GL12_NODES`] (they sum to 1 over the half, 2 over [−1, 1]).
#[allow(clippy::excessive_precision)]
const GL12_WEIGHTS: [f64; 6] = [
    0.047_175_336_386_511_827_194_615_961_485,
    0.106_939_325_995_318_430_960_254_718_194,
    0.160_078_328_543_346_226_334_652_529_543,
    0.203_167_426_723_065_921_749_064_455_810,
    0.233_492_536_538_354_808_760_849_898_925,
    0.249_147_045_813_402_785_000_562_436_043,
];

/// P(Q ≤ q) for the studentized range Q of `k` independent standard normal means with infinite
/// degrees of freedom: the probability that the range of k draws from N(0, 1) is at most q.
///
/// This is the `wprob` part of Copenhaver & Holland (1988), "Computation of the distribution of
/// the maximum studentized range statistic with application to multiple significance testing of
/// simple effects", J. Statist. Comput. Simul. 30, 1–15 — the algorithm of R's `ptukey`, which
/// for more than 25 000 degrees of freedom returns exactly this integral. Hartley's form
///
/// ```text
/// P(R ≤ w) = [2Φ(w/2) − 1]^k + 2k ∫_{w/2}^{∞} φ(u) [Φ(u) − Φ(u − w)]^{k−1} du
/// ```
///
/// is integrated with 12-point Gauss–Legendre quadrature on two or three equal intervals of
/// [w/2, 8]. Accuracy (tests): within 1e-8 of SciPy 1.17.1 for k = 2…10 (largest difference
/// seen 2.5e-9), and within 1e-9 of the closed form erf(q/2) for k = 2.
pub fn ptukey_inf(q: f64, k: usize) -> Result<f64, StatsError> {
    if q.is_nan() {
        return Err(StatsError::NaN);
    }
    if k < 2 {
        return Err(StatsError::TooFewMeans(k));
    }
    if q <= 0.0 {
        return Ok(0.0);
    }
    // Constants of the published algorithm: exponent cut-offs below which a term is dropped
    // (e^-30 ≈ 9e-14, e^-50 ≈ 2e-22), the upper integration limit 8 (φ(8) ≈ 5e-15), and the
    // interval counts (2 for w > 3, else 3).
    const C1: f64 = -30.0;
    const C2: f64 = -50.0;
    const C3: f64 = 60.0;
    const UPPER: f64 = 8.0;
    const W_LARGE: f64 = 3.0;
    let cc = k as f64;
    let half = 0.5 * q;
    // For w ≥ 16 the lower bound of the integral is already 1 − 5e-14.
    if half >= UPPER {
        return Ok(1.0);
    }
    let first = 2.0 * normal_cdf(half) - 1.0;
    let mut pr_w = if first >= (C2 / cc).exp() {
        first.powf(cc)
    } else {
        0.0
    };
    let intervals: u32 = if q > W_LARGE { 2 } else { 3 };
    let width = (UPPER - half) / f64::from(intervals);
    let cc1 = cc - 1.0;
    let drop_below = (C1 / cc1).exp();
    let mut lower = half;
    let mut integral = 0.0;
    for _ in 0..intervals {
        let upper = lower + width;
        let mid = 0.5 * (upper + lower);
        let radius = 0.5 * (upper - lower);
        let mut sum = 0.0;
        // Nodes from −x_1 … −x_6, then +x_6 … +x_1 (the order of R's loop, which stops at the
        // first node whose φ is negligible).
        let nodes = GL12_NODES
            .iter()
            .zip(GL12_WEIGHTS.iter())
            .map(|(&x, &a)| (-x, a))
            .chain(
                GL12_NODES
                    .iter()
                    .zip(GL12_WEIGHTS.iter())
                    .rev()
                    .map(|(&x, &a)| (x, a)),
            );
        for (x, a) in nodes {
            let u = mid + radius * x;
            let u2 = u * u;
            if u2 > C3 {
                break;
            }
            let inner = normal_cdf(u) - normal_cdf(u - q);
            if inner >= drop_below {
                sum += a * (-0.5 * u2).exp() * inner.powf(cc1);
            }
        }
        // 2k/√(2π) · radius · Σ (the factor 2 because Hartley's integrand is symmetric in u).
        integral += sum * (2.0 * radius * cc) / (2.0 * std::f64::consts::PI).sqrt();
        lower = upper;
    }
    pr_w += integral;
    if pr_w <= C1.exp() {
        return Ok(0.0);
    }
    Ok(pr_w.min(1.0))
}

/// Average ranks (1-based) of `values`, ties sharing the mean of their positions, as R's
/// `rank(ties.method = "average")` and SciPy's `rankdata(method="average")`.
/// Also returns Σ (t³ − t) over the tie groups, the tie correction term.
///
/// Values must be finite (the public entry points check).
fn average_ranks(values: &[f64]) -> (Vec<f64>, f64) {
    let mut order: Vec<usize> = (0..values.len()).collect();
    order.sort_by(|&a, &b| values[a].total_cmp(&values[b]));
    let mut ranks = vec![0.0; values.len()];
    let mut ties = 0.0;
    let mut start = 0;
    while start < order.len() {
        let mut end = start + 1;
        while end < order.len() && values[order[end]] == values[order[start]] {
            end += 1;
        }
        // Positions start+1 ..= end share their mean rank.
        let rank = (start + 1 + end) as f64 / 2.0;
        for &i in &order[start..end] {
            ranks[i] = rank;
        }
        let t = (end - start) as f64;
        ties += t * t * t - t;
        start = end;
    }
    (ranks, ties)
}

/// One pairwise comparison of the Steel–Dwass test.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct PairComparison {
    /// Index of the first group of the pair.
    pub first: usize,
    /// Index of the second group (`second > first`).
    pub second: usize,
    /// z_ij: standardised rank sum of the second group in the joint ranking of the pair;
    /// positive when the second group tends to larger values.
    pub z: f64,
    /// √2 |z|, the statistic referred to the studentized range.
    pub q: f64,
    /// Multiplicity-adjusted p-value P(Q_{k,∞} ≥ q).
    pub p_value: f64,
}

/// The Steel–Dwass test over all pairs of `groups` (see the module docs). Pairs come in the order
/// (0,1), (0,2), …, (0,k−1), (1,2), …
pub fn steel_dwass(groups: &[&[f64]]) -> Result<Vec<PairComparison>, StatsError> {
    let k = groups.len();
    if k < 2 {
        return Err(StatsError::TooFewGroups(k));
    }
    for (g, values) in groups.iter().enumerate() {
        if values.is_empty() {
            return Err(StatsError::EmptyGroup(g));
        }
        if let Some((index, &value)) = values.iter().enumerate().find(|(_, v)| !v.is_finite()) {
            return Err(StatsError::NonFinite {
                group: g,
                index,
                value,
            });
        }
    }
    let mut out = Vec::with_capacity(k * (k - 1) / 2);
    for i in 0..k {
        for j in (i + 1)..k {
            let (a, b) = (groups[i], groups[j]);
            let joint: Vec<f64> = a.iter().chain(b.iter()).copied().collect();
            let (ranks, ties) = average_ranks(&joint);
            let (ni, nj) = (a.len() as f64, b.len() as f64);
            let s = ni + nj;
            let w: f64 = ranks[a.len()..].iter().sum();
            let expected = nj * (s + 1.0) / 2.0;
            let variance = ni * nj / 12.0 * ((s + 1.0) - ties / (s * (s - 1.0)));
            // s = 2 with one tie group gives ties / (s (s − 1)) = 6 / 2 = 3 = s + 1: no variance.
            let z = if variance > 1e-12 * ni * nj {
                (w - expected) / variance.sqrt()
            } else {
                0.0
            };
            let q = SQRT_2 * z.abs();
            let p_value = (1.0 - ptukey_inf(q, k)?).clamp(0.0, 1.0);
            out.push(PairComparison {
                first: i,
                second: j,
                z,
                q,
                p_value,
            });
        }
    }
    Ok(out)
}

/// Arithmetic mean; `None` for an empty slice.
pub fn mean(values: &[f64]) -> Option<f64> {
    if values.is_empty() {
        None
    } else {
        Some(values.iter().sum::<f64>() / values.len() as f64)
    }
}

/// Quantile `p` ∈ [0, 1] by linear interpolation between order statistics (Hyndman & Fan's
/// type 7, the default of R's `quantile` and NumPy's `percentile`); `None` for an empty slice or
/// a `p` outside [0, 1]. NaNs sort last (`total_cmp`); callers pass finite data.
pub fn quantile(values: &[f64], p: f64) -> Option<f64> {
    if values.is_empty() || !(0.0..=1.0).contains(&p) {
        return None;
    }
    let mut sorted = values.to_vec();
    sorted.sort_by(f64::total_cmp);
    let h = (sorted.len() - 1) as f64 * p;
    let lo = h.floor() as usize;
    let hi = h.ceil() as usize;
    Some(sorted[lo] + (h - lo as f64) * (sorted[hi] - sorted[lo]))
}

/// Median (type-7 quantile at 0.5, i.e. the usual median); `None` for an empty slice.
pub fn median(values: &[f64]) -> Option<f64> {
    quantile(values, 0.5)
}

/// The five numbers of a Tukey box plot (as the paper's Fig. 11): quartiles by [`quantile`],
/// whiskers at the most extreme observations within 1.5 IQR of the box, and the points beyond.
#[derive(Debug, Clone, PartialEq)]
pub struct BoxSummary {
    /// Lower whisker: smallest observation ≥ Q1 − 1.5 IQR.
    pub whisker_low: f64,
    /// First quartile.
    pub q1: f64,
    /// Median.
    pub median: f64,
    /// Third quartile.
    pub q3: f64,
    /// Upper whisker: largest observation ≤ Q3 + 1.5 IQR.
    pub whisker_high: f64,
    /// Observations outside the whiskers.
    pub outliers: Vec<f64>,
    /// Mean of all observations (drawn as a marker).
    pub mean: f64,
}

impl BoxSummary {
    /// Summary of `values`; `None` when empty.
    pub fn new(values: &[f64]) -> Option<Self> {
        let q1 = quantile(values, 0.25)?;
        let q3 = quantile(values, 0.75)?;
        let median = quantile(values, 0.5)?;
        let iqr = q3 - q1;
        let (lo_fence, hi_fence) = (q1 - 1.5 * iqr, q3 + 1.5 * iqr);
        let inside = values.iter().filter(|v| (lo_fence..=hi_fence).contains(*v));
        let whisker_low = inside.clone().copied().fold(f64::INFINITY, f64::min);
        let whisker_high = inside.copied().fold(f64::NEG_INFINITY, f64::max);
        let mut outliers: Vec<f64> = values
            .iter()
            .copied()
            .filter(|v| !(lo_fence..=hi_fence).contains(v))
            .collect();
        outliers.sort_by(f64::total_cmp);
        Some(Self {
            whisker_low,
            q1,
            median,
            q3,
            whisker_high,
            outliers,
            mean: mean(values)?,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn gauss_legendre_rule_is_exact_to_degree_23() {
        // ∫_{-1}^{1} x^22 dx = 2/23; a 12-point rule integrates degree ≤ 23 exactly.
        let sum: f64 = GL12_NODES
            .iter()
            .zip(GL12_WEIGHTS)
            .map(|(x, w)| 2.0 * w * x.powi(22))
            .sum();
        assert!((sum - 2.0 / 23.0).abs() < 1e-14, "{sum}");
        let total: f64 = GL12_WEIGHTS.iter().sum();
        assert!((total - 1.0).abs() < 1e-15);
    }

    #[test]
    fn average_ranks_match_r_rank() {
        // scipy.stats.rankdata([3, 1, 4, 1, 5, 9, 2, 6, 5]) = [4, 1.5, 5, 1.5, 6.5, 9, 3, 8, 6.5]
        let (r, ties) = average_ranks(&[3.0, 1.0, 4.0, 1.0, 5.0, 9.0, 2.0, 6.0, 5.0]);
        assert_eq!(r, vec![4.0, 1.5, 5.0, 1.5, 6.5, 9.0, 3.0, 8.0, 6.5]);
        assert_eq!(ties, 12.0); // two pairs: 2 × (8 − 2)
    }

    #[test]
    fn refuses_bad_input() {
        assert_eq!(steel_dwass(&[&[1.0]]), Err(StatsError::TooFewGroups(1)));
        assert_eq!(steel_dwass(&[&[1.0], &[]]), Err(StatsError::EmptyGroup(1)));
        assert!(matches!(
            steel_dwass(&[&[1.0], &[2.0, f64::NAN]]),
            Err(StatsError::NonFinite {
                group: 1,
                index: 1,
                ..
            })
        ));
        assert_eq!(ptukey_inf(1.0, 1), Err(StatsError::TooFewMeans(1)));
        assert_eq!(ptukey_inf(f64::NAN, 3), Err(StatsError::NaN));
    }

    #[test]
    fn all_tied_pair_has_p_one() {
        let r = steel_dwass(&[&[0.0, 0.0, 0.0], &[0.0, 0.0], &[1.0, 2.0]]).unwrap();
        assert_eq!(r[0].z, 0.0);
        assert_eq!(r[0].p_value, 1.0);
        assert!(r[1].p_value < 1.0);
    }

    #[test]
    fn ptukey_is_monotone_and_bounded() {
        let mut last = 0.0;
        for i in 0..200 {
            let q = i as f64 * 0.05;
            let p = ptukey_inf(q, 3).unwrap();
            assert!((0.0..=1.0).contains(&p));
            assert!(p >= last - 1e-15, "not monotone at {q}");
            last = p;
        }
        assert_eq!(ptukey_inf(-1.0, 3).unwrap(), 0.0);
        assert_eq!(ptukey_inf(20.0, 3).unwrap(), 1.0);
    }

    #[test]
    fn quantiles_match_r_type_7() {
        // R: quantile(c(1, 2, 3, 4, 10), c(.25, .5, .75)) = 2 3 4
        let v = [10.0, 1.0, 3.0, 2.0, 4.0];
        assert_eq!(quantile(&v, 0.25), Some(2.0));
        assert_eq!(median(&v), Some(3.0));
        assert_eq!(quantile(&v, 0.75), Some(4.0));
        // R: quantile(c(1, 2, 3, 4), .25) = 1.75
        assert_eq!(quantile(&[4.0, 3.0, 2.0, 1.0], 0.25), Some(1.75));
        assert_eq!(quantile(&[], 0.5), None);
        assert_eq!(quantile(&[1.0], 1.5), None);
        let b = BoxSummary::new(&v).unwrap();
        // IQR 2: fences at −1 and 7, so 10 is an outlier and the upper whisker stops at 4.
        assert_eq!(b.outliers, vec![10.0]);
        assert_eq!((b.whisker_low, b.whisker_high), (1.0, 4.0));
        assert_eq!(b.mean, 4.0);
    }
}
