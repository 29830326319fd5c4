//! 95 % intervals of a condition's mean over operators and training seeds, by a crossed
//! ("pigeonhole") bootstrap.
//!
//! A condition's value is the mean over operators o and training seeds s of the cell means
//! m(o, s) (an operator's mean over its tasks run against the model set of seed s). Operators and
//! seeds are crossed, not nested: every operator runs against every model set, so a model set
//! that happens to assist badly lowers every operator's cell. Resampling seeds within each
//! operator (a nested bootstrap) would treat that shared seed effect as independent per operator
//! and understate it. The pigeonhole bootstrap (Owen 2007, "The pigeonhole bootstrap", Ann.
//! Appl. Stat. 1(2), 386–411) draws the n operators and the K seeds independently, each with
//! replacement, and takes the mean over all drawn (operator, seed) pairs; its variance estimate
//! carries both factors' variance components. The interval is the 2.5 % and 97.5 % percentiles
//! of [`RESAMPLES`] such means.
//!
//! Tasks within a cell are not resampled: an operator's or a seed's variation already contains
//! its tasks' noise. A condition that uses no model has one column (K = 1), and with K = 1 the
//! interval is over operators only. With few operators a bootstrap interval is too narrow: the
//! bootstrap variance of a mean over n resampled units is (n − 1)/n of the usual unbiased estimate
//! (0.83 for six operators), and a percentile interval from few units covers less than its
//! nominal level; report.md says so.
//!
//! Resampling is deterministic: ChaCha8 seeded from a fixed constant and the names of the
//! condition and metric, so an interval does not change when another metric or condition is
//! added, nor with the thread count.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use crate::stats;

/// Confidence level of every interval in the report.
pub const CONFIDENCE: f64 = 0.95;

/// Bootstrap resamples per interval (the percentiles' Monte Carlo error is then about 1 % of the
/// interval's width).
pub const RESAMPLES: usize = 4000;

/// Base seed of the resampling streams (any fixed value; the digits of 2026-12-16 here).
const BOOTSTRAP_SEED: u64 = 20_261_216;

/// A two-sided interval.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Interval {
    /// Lower end.
    pub low: f64,
    /// Upper end.
    pub high: f64,
}

impl Interval {
    /// Whether `v` lies within the interval, ends included.
    pub fn contains(&self, v: f64) -> bool {
        (self.low..=self.high).contains(&v)
    }
}

/// FNV-1a of `text`: a stable per-(condition, metric) stream id.
fn fnv1a(text: &str) -> u64 {
    text.bytes().fold(0xcbf2_9ce4_8422_2325, |h, b| {
        (h ^ u64::from(b)).wrapping_mul(0x0000_0100_0000_01b3)
    })
}

/// The resampling stream for the interval named `stream` (e.g. `"c/collision_rate"`).
pub fn rng_for(stream: &str) -> ChaCha8Rng {
    ChaCha8Rng::seed_from_u64(BOOTSTRAP_SEED ^ fnv1a(stream))
}

/// The mean over all cells (operators × seeds), `cells[o][s]`; `None` without cells or with rows
/// of different lengths.
pub fn grand_mean(cells: &[Vec<f64>]) -> Option<f64> {
    let k = cells.first()?.len();
    if k == 0 || cells.iter().any(|row| row.len() != k) {
        return None;
    }
    stats::mean(
        &cells
            .iter()
            .map(|row| stats::mean(row).unwrap_or(0.0))
            .collect::<Vec<_>>(),
    )
}

/// The crossed bootstrap's [`CONFIDENCE`] percentile interval of [`grand_mean`] over
/// `cells[o][s]` (operator o, training seed s; every row the same length), resampled from `rng`.
/// `None` under the same conditions as [`grand_mean`].
pub fn crossed_bootstrap(cells: &[Vec<f64>], rng: &mut ChaCha8Rng) -> Option<Interval> {
    grand_mean(cells)?;
    let (n, k) = (cells.len(), cells[0].len());
    let mut operators = vec![0usize; n];
    let mut seeds = vec![0usize; k];
    let mut means = Vec::with_capacity(RESAMPLES);
    for _ in 0..RESAMPLES {
        operators
            .iter_mut()
            .for_each(|o| *o = rng.random_range(0..n));
        seeds.iter_mut().for_each(|s| *s = rng.random_range(0..k));
        let total: f64 = operators
            .iter()
            .map(|&o| seeds.iter().map(|&s| cells[o][s]).sum::<f64>())
            .sum();
        means.push(total / (n * k) as f64);
    }
    let tail = (1.0 - CONFIDENCE) / 2.0;
    Some(Interval {
        low: stats::quantile(&means, tail)?,
        high: stats::quantile(&means, 1.0 - tail)?,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn same_stream_same_interval() {
        let cells = vec![vec![1.0, 2.0], vec![3.0, 5.0], vec![2.0, 2.5]];
        let a = crossed_bootstrap(&cells, &mut rng_for("c/collision_rate"));
        let b = crossed_bootstrap(&cells, &mut rng_for("c/collision_rate"));
        assert_eq!(a, b);
        let i = a.unwrap();
        let m = grand_mean(&cells).unwrap();
        assert!(i.low < m && m < i.high, "{i:?} around {m}");
        // Bounded by the smallest and largest cell.
        assert!(i.low >= 1.0 && i.high <= 5.0);
    }

    /// A seed effect shared by every operator widens the interval (the crossed design sees it);
    /// the same cells with the seed effect removed give a narrower one.
    #[test]
    fn a_shared_seed_effect_widens_the_interval() {
        let base = [10.0, 11.0, 9.5, 10.5, 10.2, 9.8];
        let seed_effect = [-3.0, 0.0, 3.0, -1.5, 1.5];
        let with: Vec<Vec<f64>> = base
            .iter()
            .map(|b| seed_effect.iter().map(|s| b + s).collect())
            .collect();
        let without: Vec<Vec<f64>> = base.iter().map(|b| vec![*b; 5]).collect();
        let w = crossed_bootstrap(&with, &mut rng_for("x")).unwrap();
        let wo = crossed_bootstrap(&without, &mut rng_for("x")).unwrap();
        assert!(w.high - w.low > 2.0 * (wo.high - wo.low), "{w:?} vs {wo:?}");
    }

    /// One column: the interval is over operators only; equal cells: a point.
    #[test]
    fn one_seed_and_constant_cells() {
        let i = crossed_bootstrap(&[vec![2.0], vec![2.0]], &mut rng_for("x")).unwrap();
        assert_eq!((i.low, i.high), (2.0, 2.0));
        assert!(crossed_bootstrap(&[vec![1.0], vec![1.0, 2.0]], &mut rng_for("x")).is_none());
        assert!(crossed_bootstrap(&[], &mut rng_for("x")).is_none());
    }
}
