//! `report.json`'s contents: per condition and metric the mean, its 95 % interval, the median, the
//! per-operator and per-training-seed values; the Steel–Dwass tests, pooled and per seed; the
//! paper's claims judged by the rule below; the sensitivity points.
//!
//! # Training seeds
//!
//! A record names the model set it ran against by its training seed; a condition that uses no
//! model ((a)) has none, runs once, and its tasks count alike for every seed. A condition's cell
//! (operator o, seed s) is the mean over o's tasks against s's models; o's value is the mean over
//! seeds of o's cells; the condition's `mean` is the mean over operators (the paper's "Average"
//! row). With one model set this is the paper's aggregation exactly. `per_seed` gives the same
//! summary from one model set's tasks alone (for (a), its only tasks).
//!
//! # Tests and claims
//!
//! The Steel–Dwass test compares what the paper compared: tasks, per condition, all pairs. It runs
//! once per training seed (that seed's tasks, and (a)'s) and once pooled: each planned task's
//! value averaged over the model sets it ran against, so every condition has one sample per
//! planned task, as in the paper. (Concatenating the K runs of a task instead would count one
//! task K times, as if it were K independent ones, and give the model conditions K times (a)'s
//! sample size.) `median` and the Fig. 11 boxes use the same per-task values.
//!
//! A paper claim "(x) is significantly better than (y)" holds on a test if p < [`ALPHA`] and the
//! means are in the paper's direction; "(x) is not significantly different" holds if p ≥ α. A
//! claim counts as **reproduced** when it holds on the pooled test *and* on a strict majority of
//! the training seeds' tests. The pooled test answers the claim with all the data; the majority
//! guards against one unusual model set carrying the pooled result (with two seeds, both must
//! hold). Demanding every seed would make the verdict depend mostly on K (with five seeds and 80 %
//! power per seed, all five hold a true effect only a third of the time). Without training seeds
//! (no model set named) the pooled test alone decides.

use std::collections::BTreeMap;

use serde::{Deserialize, Serialize};

use super::interval::{self, Interval};
use super::records::{cells, check_records, condition_seeds, runs, training_seeds};
use super::sensitivity::{self, SensitivityPoint};
use super::{BenchData, Metric, REPORT_SCHEMA_VERSION, ReportError, TaskRecord, paper};
use super::{Provenance, Timing};
use crate::stats::{self, PairComparison};
use microassist_envs::Condition;

/// Significance level of the tests and claims (the paper's tests are read at 5 %).
pub const ALPHA: f64 = 0.05;

/// A one-model-set summary of a metric: `conditions.<c>.<metric>.per_seed.<seed>`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SeedSummary {
    /// Mean of the per-operator means.
    pub mean: f64,
    /// Median over the tasks.
    pub median: f64,
    /// Operator → mean over that operator's tasks.
    pub per_operator: BTreeMap<String, f64>,
}

/// `conditions.<name>.<metric>` in `report.json`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct MetricSummary {
    /// Mean over operators of the operator's mean over training seeds (the paper's "Average").
    pub mean: f64,
    /// 95 % crossed-bootstrap interval of `mean` over operators and training seeds
    /// (`report::interval`).
    pub ci95: Interval,
    /// Median over the condition's planned tasks (each averaged over its model sets).
    pub median: f64,
    /// Operator → mean over training seeds of the operator's mean over tasks.
    pub per_operator: BTreeMap<String, f64>,
    /// Training seed → the summary from that model set's tasks alone (for a condition that uses
    /// no model the same tasks under every seed).
    pub per_seed: BTreeMap<u64, SeedSummary>,
}

/// Attempt counts summed over a condition's runs: `conditions.<name>.counts`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct AttemptCounts {
    /// N_t.
    pub attempts: u64,
    /// Attempts that touched the cell (N_t − misses).
    pub contact_attempts: u64,
    /// Attempts that touched nothing.
    pub misses: u64,
    /// N_c.
    pub collisions: u64,
    /// N_s.
    pub successes: u64,
}

/// `conditions.<name>` in `report.json`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ConditionSummary {
    /// Planned tasks (each run once per model set, or once for a condition without models).
    pub tasks: usize,
    /// Runs: task records (tasks × model sets).
    pub runs: usize,
    /// Runs completed within the time limit.
    pub completed: usize,
    /// Training seeds of the model sets the condition ran against (empty: it uses no model).
    pub training_seeds: Vec<u64>,
    /// Attempt counts over all runs.
    pub counts: AttemptCounts,
    /// One summary per metric, each under its key (`completion_time_s`, ...).
    #[serde(flatten)]
    pub metrics: BTreeMap<Metric, MetricSummary>,
}

impl ConditionSummary {
    /// The summary of `metric`.
    pub fn metric(&self, metric: Metric) -> Option<&MetricSummary> {
        self.metrics.get(&metric)
    }
}

/// z and q of one Steel–Dwass comparison.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct PairStatistic {
    /// Standardised rank sum of the second condition of the pair.
    pub z: f64,
    /// √2 |z|.
    pub q: f64,
}

/// One Steel–Dwass comparison: z, q and p.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct PairTest {
    /// Standardised rank sum of the second condition of the pair.
    pub z: f64,
    /// √2 |z|.
    pub q: f64,
    /// Multiplicity-adjusted p-value.
    pub p: f64,
}

/// Metric → pair (`"a-b"`) → test.
pub type PairTests = BTreeMap<Metric, BTreeMap<String, PairTest>>;

/// A claim judged on one test.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct ClaimTest {
    /// Mean of the claim's "better" condition.
    pub better_mean: f64,
    /// Mean of the condition it is compared with.
    pub than_mean: f64,
    /// The pair's p-value.
    pub p: f64,
    /// Whether the claim holds on this test (module docs).
    pub holds: bool,
}

/// One of the paper's claims against the simulation: `claims[]` in `report.json`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ClaimResult {
    /// The claim, condensed from the paper.
    pub claim: String,
    /// Its metric.
    pub metric: Metric,
    /// The condition said to be better (or not different).
    pub better: Condition,
    /// The condition it is compared with.
    pub than: Condition,
    /// Whether the paper reports the difference as significant.
    pub paper_significant: bool,
    /// On the pooled test (the one that answers the claim).
    pub pooled: ClaimTest,
    /// On each training seed's test.
    pub per_seed: BTreeMap<u64, ClaimTest>,
    /// Seeds on which the claim holds.
    pub seeds_holding: usize,
    /// Holds pooled and on a strict majority of seeds (module docs).
    pub reproduced: bool,
}

/// `report.json`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ReportJson {
    /// [`REPORT_SCHEMA_VERSION`].
    pub schema_version: u32,
    /// The training seeds of the run's model sets, ascending (empty: none named).
    pub training_seeds: Vec<u64>,
    /// How `ci95` is computed, in words.
    pub interval_method: String,
    /// Condition name → summary.
    pub conditions: BTreeMap<String, ConditionSummary>,
    /// Metric → pair (`"a-b"`) → p-value of the pooled Steel–Dwass test, which answers the
    /// paper's claims. Empty with fewer than two conditions.
    pub steel_dwass: BTreeMap<Metric, BTreeMap<String, f64>>,
    /// Metric → pair → z and q of the pooled test.
    pub steel_dwass_statistics: BTreeMap<Metric, BTreeMap<String, PairStatistic>>,
    /// Training seed → the tests on that model set's tasks (and (a)'s).
    pub steel_dwass_per_seed: BTreeMap<u64, PairTests>,
    /// The paper's claims (Sec. V-B) with the verdicts.
    pub claims: Vec<ClaimResult>,
    /// Paired differences between conditions, with intervals and a paired test
    /// (`report::paired`).
    #[serde(default)]
    pub paired: crate::paired::PairedJson,
    /// Where the variance comes from: operators, model sets, start heights, tasks
    /// (`report::variance`).
    #[serde(default)]
    pub variance: crate::variance::VarianceJson,
    /// How a sequential run ended (`null`: a fixed-size run); `unmet` recomputed from `paired`.
    #[serde(default)]
    pub precision: Option<crate::paired::PrecisionReport>,
    /// The one-at-a-time sensitivity runs (empty: not run).
    pub sensitivity: Vec<SensitivityPoint>,
    /// The reference operators (ideal follower, expert) per condition and start height
    /// (`null`: not run).
    #[serde(default)]
    pub controller_alone: Option<crate::ControllerAloneJson>,
    /// The novices' runs per condition and start height (µm, as written), with the collisions
    /// by phase.
    #[serde(default)]
    pub per_start: BTreeMap<String, BTreeMap<String, crate::StartSummary>>,
    /// Run time.
    pub timing: Timing,
    /// What produced it.
    pub provenance: Provenance,
}

/// The name of a pair in `report.json`: `"a-b"`.
pub fn pair_name(first: Condition, second: Condition) -> String {
    format!("{}-{}", first.name(), second.name())
}

fn check(data: &BenchData) -> Result<(), ReportError> {
    check_records(&data.tasks, &data.conditions, &data.operators, "")?;
    sensitivity::check(&data.sensitivity)
}

/// Per planned task, the mean of `metric` over the model sets it ran against, in first-run
/// order. A planned task is identified by its operator, episode seed, start height and cell, and,
/// should two tasks share all four, by their order among the runs of one model set.
fn pooled(tasks: &[TaskRecord], c: Condition, metric: Metric) -> Vec<f64> {
    type Key<'a> = (&'a str, u64, u64, u64, usize);
    let mut keys: Vec<Key<'_>> = Vec::new();
    let mut sums: Vec<(f64, usize)> = Vec::new();
    let mut seen: Vec<(&str, u64, u64, u64, Option<u64>)> = Vec::new();
    for t in runs(tasks, c, None) {
        let base = (
            t.operator.as_str(),
            t.seed,
            t.initial_height_um.to_bits(),
            t.cell_diameter_um.to_bits(),
        );
        let with_set = (base.0, base.1, base.2, base.3, t.training_seed);
        let occurrence = seen.iter().filter(|s| **s == with_set).count();
        seen.push(with_set);
        let key = (base.0, base.1, base.2, base.3, occurrence);
        let i = keys.iter().position(|k| *k == key).unwrap_or_else(|| {
            keys.push(key);
            sums.push((0.0, 0));
            keys.len() - 1
        });
        sums[i].0 += t.metric(metric);
        sums[i].1 += 1;
    }
    sums.into_iter().map(|(s, n)| s / n as f64).collect()
}

/// Values of `metric` per condition in `data.conditions` order, one per planned task (averaged
/// over its model sets): the samples of the pooled test and of the Fig. 11 boxes.
pub(super) fn samples(data: &BenchData, metric: Metric) -> Vec<Vec<f64>> {
    data.conditions
        .iter()
        .map(|c| pooled(&data.tasks, *c, metric))
        .collect()
}

fn seed_summary(
    tasks: &[TaskRecord],
    operators: &[String],
    c: Condition,
    seed: u64,
    metric: Metric,
) -> SeedSummary {
    let mut per_operator = BTreeMap::new();
    for o in operators {
        let v: Vec<f64> = runs(tasks, c, Some(seed))
            .filter(|t| &t.operator == o)
            .map(|t| t.metric(metric))
            .collect();
        if let Some(m) = stats::mean(&v) {
            per_operator.insert(o.clone(), m);
        }
    }
    let all: Vec<f64> = runs(tasks, c, Some(seed))
        .map(|t| t.metric(metric))
        .collect();
    SeedSummary {
        mean: stats::mean(&per_operator.values().copied().collect::<Vec<_>>()).unwrap_or(f64::NAN),
        median: stats::median(&all).unwrap_or(f64::NAN),
        per_operator,
    }
}

fn summarise_metric(data: &BenchData, c: Condition, metric: Metric) -> MetricSummary {
    let rows = cells(&data.tasks, &data.operators, c, metric);
    let matrix: Vec<Vec<f64>> = rows.iter().map(|(_, r)| r.clone()).collect();
    // check() guarantees runs for every condition and complete cells, so these are Some.
    let mean = interval::grand_mean(&matrix).unwrap_or(f64::NAN);
    let ci95 = interval::crossed_bootstrap(
        &matrix,
        &mut interval::rng_for(&format!("{}/{}", c.name(), metric.key())),
    )
    .unwrap_or(Interval {
        low: f64::NAN,
        high: f64::NAN,
    });
    MetricSummary {
        mean,
        ci95,
        median: stats::median(&pooled(&data.tasks, c, metric)).unwrap_or(f64::NAN),
        per_operator: rows
            .into_iter()
            .filter_map(|(o, r)| Some((o, stats::mean(&r)?)))
            .collect(),
        per_seed: training_seeds(&data.tasks)
            .into_iter()
            .map(|s| (s, seed_summary(&data.tasks, &data.operators, c, s, metric)))
            .collect(),
    }
}

fn steel_dwass_of(groups: Vec<Vec<f64>>) -> Result<Vec<PairComparison>, ReportError> {
    let refs: Vec<&[f64]> = groups.iter().map(Vec::as_slice).collect();
    Ok(stats::steel_dwass(&refs)?)
}

/// The pooled Steel–Dwass comparisons of the paper's metrics: metric → pairs (empty with one
/// condition).
pub fn steel_dwass_all(
    data: &BenchData,
) -> Result<BTreeMap<Metric, Vec<PairComparison>>, ReportError> {
    let mut out = BTreeMap::new();
    for metric in Metric::PAPER {
        if data.conditions.len() < 2 {
            out.insert(metric, Vec::new());
            continue;
        }
        out.insert(metric, steel_dwass_of(samples(data, metric))?);
    }
    Ok(out)
}

fn pair_tests(data: &BenchData, comparisons: &BTreeMap<Metric, Vec<PairComparison>>) -> PairTests {
    comparisons
        .iter()
        .map(|(m, pairs)| {
            let tests = pairs
                .iter()
                .map(|p| {
                    (
                        pair_name(data.conditions[p.first], data.conditions[p.second]),
                        PairTest {
                            z: p.z,
                            q: p.q,
                            p: p.p_value,
                        },
                    )
                })
                .collect();
            (*m, tests)
        })
        .collect()
}

/// The per-seed tests: for each training seed, that model set's runs and the model-free
/// conditions' runs.
fn steel_dwass_per_seed(data: &BenchData) -> Result<BTreeMap<u64, PairTests>, ReportError> {
    let mut out = BTreeMap::new();
    if data.conditions.len() < 2 {
        return Ok(out);
    }
    for seed in training_seeds(&data.tasks) {
        let mut comparisons = BTreeMap::new();
        for metric in Metric::PAPER {
            let groups = data
                .conditions
                .iter()
                .map(|c| {
                    runs(&data.tasks, *c, Some(seed))
                        .map(|t| t.metric(metric))
                        .collect()
                })
                .collect();
            comparisons.insert(metric, steel_dwass_of(groups)?);
        }
        out.insert(seed, pair_tests(data, &comparisons));
    }
    Ok(out)
}

/// The test of the pair (x, y), whichever order the scenario lists it in.
fn lookup(tests: &PairTests, metric: Metric, x: Condition, y: Condition) -> Option<PairTest> {
    let m = tests.get(&metric)?;
    m.get(&pair_name(x, y))
        .or_else(|| m.get(&pair_name(y, x)))
        .copied()
}

fn judge(metric: Metric, significant: bool, better: f64, than: f64, p: f64) -> bool {
    let direction = if metric.lower_is_better() {
        better < than
    } else {
        better > than
    };
    if significant {
        direction && p < ALPHA
    } else {
        p >= ALPHA
    }
}

fn claims(
    conditions: &BTreeMap<String, ConditionSummary>,
    pooled: &PairTests,
    per_seed: &BTreeMap<u64, PairTests>,
) -> Vec<ClaimResult> {
    let mut out = Vec::new();
    for claim in paper::CLAIMS {
        let metric = claim.metric;
        let (Some(better), Some(than)) = (
            conditions
                .get(claim.better.name())
                .and_then(|s| s.metric(metric)),
            conditions
                .get(claim.than.name())
                .and_then(|s| s.metric(metric)),
        ) else {
            continue;
        };
        let Some(test) = lookup(pooled, metric, claim.better, claim.than) else {
            continue;
        };
        let on = |b: f64, t: f64, p: f64| ClaimTest {
            better_mean: b,
            than_mean: t,
            p,
            holds: judge(metric, claim.significant, b, t, p),
        };
        let pooled = on(better.mean, than.mean, test.p);
        let per_seed: BTreeMap<u64, ClaimTest> = per_seed
            .iter()
            .filter_map(|(seed, tests)| {
                let t = lookup(tests, metric, claim.better, claim.than)?;
                let (b, th) = (better.per_seed.get(seed)?, than.per_seed.get(seed)?);
                Some((*seed, on(b.mean, th.mean, t.p)))
            })
            .collect();
        let seeds_holding = per_seed.values().filter(|t| t.holds).count();
        let majority = per_seed.is_empty() || 2 * seeds_holding > per_seed.len();
        out.push(ClaimResult {
            claim: claim.text.to_string(),
            metric,
            better: claim.better,
            than: claim.than,
            paper_significant: claim.significant,
            pooled,
            per_seed,
            seeds_holding,
            reproduced: pooled.holds && majority,
        });
    }
    out
}

/// The interval method as `report.json` states it.
fn interval_method(seeds: usize) -> String {
    let over = if seeds > 1 {
        format!(
            "operators and the {seeds} training seeds, each resampled with replacement independently"
        )
    } else {
        "operators only (one model set)".to_string()
    };
    format!(
        "{:.0} % percentile interval of a crossed (pigeonhole) bootstrap over {over}: {} resamples, \
         ChaCha8 with a fixed seed per condition and metric",
        100.0 * interval::CONFIDENCE,
        interval::RESAMPLES
    )
}

/// Builds `report.json`'s contents (checks the records first).
pub fn summarise(data: &BenchData) -> Result<ReportJson, ReportError> {
    check(data)?;
    let mut conditions = BTreeMap::new();
    for &c in &data.conditions {
        let of_c: Vec<&TaskRecord> = runs(&data.tasks, c, None).collect();
        let mut counts = AttemptCounts::default();
        for t in &of_c {
            let m = &t.metrics;
            counts.attempts += u64::from(m.attempts);
            counts.contact_attempts += u64::from(m.contact_attempts);
            counts.misses += u64::from(m.misses);
            counts.collisions += u64::from(m.collisions);
            counts.successes += u64::from(m.successes);
        }
        conditions.insert(
            c.name().to_string(),
            ConditionSummary {
                tasks: pooled(&data.tasks, c, Metric::CompletionTime).len(),
                runs: of_c.len(),
                completed: of_c.iter().filter(|t| t.metrics.completed).count(),
                training_seeds: condition_seeds(&data.tasks, c),
                counts,
                metrics: Metric::ALL
                    .into_iter()
                    .map(|m| (m, summarise_metric(data, c, m)))
                    .collect(),
            },
        );
    }
    let comparisons = steel_dwass_all(data)?;
    let pooled_tests = pair_tests(data, &comparisons);
    let per_seed = steel_dwass_per_seed(data)?;
    let steel_dwass = pooled_tests
        .iter()
        .map(|(m, t)| (*m, t.iter().map(|(k, v)| (k.clone(), v.p)).collect()))
        .collect();
    let steel_dwass_statistics = pooled_tests
        .iter()
        .map(|(m, t)| {
            let s = t
                .iter()
                .map(|(k, v)| (k.clone(), PairStatistic { z: v.z, q: v.q }))
                .collect();
            (*m, s)
        })
        .collect();
    let seeds = training_seeds(&data.tasks);
    let paired = crate::paired::summarise(data);
    Ok(ReportJson {
        schema_version: REPORT_SCHEMA_VERSION,
        interval_method: interval_method(seeds.len()),
        training_seeds: seeds,
        claims: claims(&conditions, &pooled_tests, &per_seed),
        precision: data.precision.clone().map(|mut p| {
            p.unmet = crate::paired::unmet(&paired, &p.targets);
            p.met = p.unmet.is_empty();
            p
        }),
        paired,
        variance: crate::variance::summarise(data),
        conditions,
        steel_dwass,
        steel_dwass_statistics,
        steel_dwass_per_seed: per_seed,
        sensitivity: sensitivity::summarise(&data.sensitivity),
        controller_alone: crate::reference::summarise_controller_alone(data),
        per_start: crate::reference::summarise_per_start(data),
        timing: data.timing.clone(),
        provenance: data.provenance.clone(),
    })
}
