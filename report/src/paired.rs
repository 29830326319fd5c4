//! Paired differences between conditions (`report.json` key `paired`): the same planned task run
//! in two conditions, compared task by task.
//!
//! # Which tasks pair
//!
//! With `paired_conditions = true` (the scenario default: common random numbers, docs/DESIGN.md,
//! "Evaluation") operator O's k-th task has the same episode seed, start height and cell in
//! every condition, so a task is identified across conditions by its operator, episode seed,
//! start height and cell diameter (and, should two tasks share all four, by their order among one
//! model set's runs, as `summary::pooled` counts them). A task found in both conditions pairs;
//! one found in only one (an unpaired design, or a merged report missing a shard) is left out
//! and `tasks` counts the pairs. A condition that uses no model ((a)) has one run per task, which
//! counts alike for every model set; a model condition has one run per model set.
//!
//! # The difference and its interval
//!
//! For the pair "x − y" (the later condition in the scenario's order minus the earlier one) and
//! task t of operator o, d(t, s) = y_x(t, s) − y_y(t, s) for each model set s. The cell
//! D(o, s) is the mean of d over o's paired tasks, and the difference is the mean over operators
//! and model sets of the cells — the difference of the two conditions' means (`conditions.<c>
//! .<metric>.mean`) when every task pairs. Its interval is the crossed (pigeonhole) bootstrap of
//! `report::interval` on the cells D(o, s): operators and model sets are the design's random
//! factors, crossed (every operator ran against every set), each resampled with replacement;
//! tasks are nested in operators and not resampled, because a cell's mean already carries its
//! tasks' noise (Davison & Hinkley 1997, "Bootstrap Methods and their Application", §3.8:
//! resample the top stage). Resampling the cells of differences, not each condition's cells on
//! its own, keeps a task's, an operator's and a model set's shared part out of the difference:
//! that is what pairing buys. `unpaired_ci95` is the same bootstrap with the two conditions'
//! cells resampled independently — the interval an unpaired design of the same size would give —
//! so a reader sees the gain.
//!
//! # The test
//!
//! A sign-flip permutation test on the task differences d̄(t) (each task's d averaged over its
//! model sets): under the null that the condition does not change a task's outcome, a task's
//! two outcomes are exchangeable, so its difference is as likely +d̄(t) as −d̄(t). The statistic
//! is the mean of the d̄(t); p is two-sided, exact (all 2^n sign patterns) for n ≤
//! [`EXACT_FLIPS_MAX`] tasks, else from [`FLIPS`] random sign patterns (p = (1 + hits) / (1 +
//! FLIPS), ChaCha8 seeded per pair and metric). Unlike the Wilcoxon signed-rank test it needs no
//! tie correction (rates of a few attempts tie often) and tests the same mean the interval is
//! about. It asks whether the difference is real on these operators and model sets; the interval
//! generalises over both, so the two can disagree when the operators or model sets disagree.

use std::collections::BTreeMap;

use rand::Rng;
use serde::{Deserialize, Serialize};

use super::interval::{self, Interval};
use super::records::{self, cells};
use super::{BenchData, Metric, TaskRecord};
use microassist_envs::Condition;

/// Largest number of tasks whose 2^n sign patterns are enumerated (2^16 = 65 536 patterns).
pub const EXACT_FLIPS_MAX: usize = 16;

/// Random sign patterns of the Monte Carlo test: the p-value's Monte Carlo standard error is
/// then at most 0.0035 (√(0.25 / 20 000)), 0.0015 at p = 0.05.
pub const FLIPS: usize = 20_000;

/// One paired difference of one metric: `paired.differences.<x-y>.<metric>`.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct PairedDifference {
    /// Mean over operators and model sets of the mean task difference x − y (in stored units:
    /// s, or a fraction for rates).
    pub mean: f64,
    /// 95 % crossed-bootstrap interval of `mean` over operators and model sets (module docs).
    pub ci95: Interval,
    /// Half the interval's width, in stored units: what a precision target bounds.
    pub half_width: f64,
    /// The same bootstrap with the two conditions resampled independently (what an unpaired
    /// comparison of the same tasks would give).
    pub unpaired_ci95: Interval,
    /// Mean of the task differences (each averaged over its model sets): the test's statistic.
    pub statistic: f64,
    /// Two-sided p of the sign-flip permutation test.
    pub p: f64,
    /// Whether `p` is exact (every sign pattern) or from [`FLIPS`] random ones.
    pub exact: bool,
    /// Paired tasks.
    pub tasks: usize,
    /// Operators with a paired task.
    pub operators: usize,
    /// Model sets (1 when neither condition uses a model).
    pub model_sets: usize,
}

/// `paired` in `report.json`.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct PairedJson {
    /// How the difference, its interval and the test are computed, in words.
    pub method: String,
    /// `"x-y"` (x − y: the later condition of the scenario's order minus the earlier) → metric →
    /// difference. A pair without a paired task is left out.
    pub differences: BTreeMap<String, BTreeMap<Metric, PairedDifference>>,
    /// The paper's pairwise claims judged on the paired differences ([`PairedClaim`]).
    #[serde(default)]
    pub claims: Vec<PairedClaim>,
}

/// One of the paper's claims judged on a paired difference: `paired.claims[]`.
///
/// The difference is "better − than" (e.g. (c) − (a)). A claim of a significant difference holds
/// when the interval excludes 0 on the paper's side (below 0 for time and P_c, above for P_s); a
/// claim of no significant difference holds when the interval contains 0. The interval decides,
/// not the sign-flip p, because it generalises over operators and model sets (module docs);
/// `p` is given beside it.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct PairedClaim {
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
    /// Mean of better − than, stored units.
    pub mean: f64,
    /// Its 95 % interval.
    pub ci95: Interval,
    /// Sign-flip p of better − than.
    pub p: f64,
    /// Whether the claim holds on the paired difference (rule above).
    pub holds: bool,
}

impl PairedJson {
    /// The difference `x − y` of `metric`, if it was computed.
    pub fn get(&self, x: Condition, y: Condition, metric: Metric) -> Option<&PairedDifference> {
        self.differences.get(&difference_name(x, y))?.get(&metric)
    }
}

/// The key of the difference x − y in `report.json`: `"c-a"`.
pub fn difference_name(x: Condition, y: Condition) -> String {
    format!("{}-{}", x.name(), y.name())
}

/// The ordered pairs (x, y) of the scenario's conditions whose x − y the report gives: every
/// pair, the later condition minus the earlier.
pub fn difference_pairs(conditions: &[Condition]) -> Vec<(Condition, Condition)> {
    let mut out = Vec::new();
    for (j, &x) in conditions.iter().enumerate() {
        for &y in &conditions[..j] {
            out.push((x, y));
        }
    }
    out
}

/// A planned task's identity across conditions (module docs, "Which tasks pair").
type TaskKey = (String, u64, u64, u64, usize);

/// A planned task's runs: its operator's index, its start height (µm) and its value per model
/// set (`None`: a condition without models).
type TaskRuns = (usize, f64, BTreeMap<Option<u64>, f64>);

/// Per planned task of `runs`: its operator's index, its start height, and its value per model
/// set (`None`: a condition without models, one run).
fn by_task<'a>(
    runs: impl Iterator<Item = &'a TaskRecord>,
    operators: &[String],
    metric: Metric,
) -> BTreeMap<TaskKey, TaskRuns> {
    let mut out: BTreeMap<TaskKey, TaskRuns> = BTreeMap::new();
    let mut seen: BTreeMap<(String, u64, u64, u64, Option<u64>), usize> = BTreeMap::new();
    for t in runs {
        let Some(o) = operators.iter().position(|o| o == &t.operator) else {
            continue;
        };
        let base = (
            t.operator.clone(),
            t.seed,
            t.initial_height_um.to_bits(),
            t.cell_diameter_um.to_bits(),
        );
        let occurrence = seen
            .entry((base.0.clone(), base.1, base.2, base.3, t.training_seed))
            .or_insert(0);
        let key = (base.0, base.1, base.2, base.3, *occurrence);
        *occurrence += 1;
        out.entry(key)
            .or_insert_with(|| (o, t.initial_height_um, BTreeMap::new()))
            .2
            .insert(t.training_seed, t.metric(metric));
    }
    out
}

/// The paired tasks of x − y: per task, its operator's index, start height and the differences
/// per model set (`columns` order).
#[derive(Clone, Debug, PartialEq)]
pub(crate) struct PairedTasks {
    /// Model-set columns, ascending (`[None]` when neither condition uses a model).
    pub columns: Vec<Option<u64>>,
    /// `(operator index, start height µm, d per column)` per paired task.
    pub rows: Vec<(usize, f64, Vec<f64>)>,
}

impl PairedTasks {
    /// Cells D(o, s): per operator with a paired task (in `operators` order), the mean over its
    /// tasks of d per column.
    pub fn cells(&self, n_operators: usize) -> Vec<Vec<f64>> {
        let k = self.columns.len();
        let mut sums = vec![(vec![0.0; k], 0usize); n_operators];
        for (o, _, d) in &self.rows {
            for (s, v) in d.iter().enumerate() {
                sums[*o].0[s] += v;
            }
            sums[*o].1 += 1;
        }
        sums.into_iter()
            .filter(|(_, n)| *n > 0)
            .map(|(s, n)| s.into_iter().map(|v| v / n as f64).collect())
            .collect()
    }

    /// The task differences d̄(t): each task's d averaged over its model sets.
    pub fn task_means(&self) -> Vec<f64> {
        self.rows
            .iter()
            .map(|(_, _, d)| d.iter().sum::<f64>() / d.len() as f64)
            .collect()
    }
}

/// The tasks of `x` and `y` that pair, with their differences x − y.
pub(crate) fn paired_tasks(
    tasks: &[TaskRecord],
    operators: &[String],
    x: Condition,
    y: Condition,
    metric: Metric,
) -> PairedTasks {
    pair_runs(
        &records::runs(tasks, x, None).collect::<Vec<_>>(),
        &records::runs(tasks, y, None).collect::<Vec<_>>(),
        operators,
        metric,
    )
}

/// The tasks of `xs` and `ys` (runs of one condition each, or of one condition under two
/// settings) that pair, with their differences x − y.
pub(crate) fn pair_runs(
    xs: &[&TaskRecord],
    ys: &[&TaskRecord],
    operators: &[String],
    metric: Metric,
) -> PairedTasks {
    let mut seeds: Vec<u64> = xs
        .iter()
        .chain(ys)
        .filter_map(|t| t.training_seed)
        .collect();
    seeds.sort_unstable();
    seeds.dedup();
    let columns: Vec<Option<u64>> = if seeds.is_empty() {
        vec![None]
    } else {
        seeds.into_iter().map(Some).collect()
    };
    let of_x = by_task(xs.iter().copied(), operators, metric);
    let of_y = by_task(ys.iter().copied(), operators, metric);
    let value = |runs: &BTreeMap<Option<u64>, f64>, s: Option<u64>| {
        runs.get(&s).or_else(|| runs.get(&None)).copied()
    };
    let mut rows = Vec::new();
    for (key, (o, h, rx)) in &of_x {
        let Some((_, _, ry)) = of_y.get(key) else {
            continue;
        };
        let d: Option<Vec<f64>> = columns
            .iter()
            .map(|&s| Some(value(rx, s)? - value(ry, s)?))
            .collect();
        if let Some(d) = d {
            rows.push((*o, *h, d));
        }
    }
    PairedTasks { columns, rows }
}

/// Two-sided sign-flip permutation test of the mean of `d` (module docs): `(statistic, p,
/// exact)`; `None` without differences.
pub fn sign_flip_test(d: &[f64], rng: &mut impl Rng) -> Option<(f64, f64, bool)> {
    let n = d.len();
    if n == 0 {
        return None;
    }
    let observed = d.iter().sum::<f64>();
    // Sums equal up to rounding count as "as extreme": a relative tolerance of 1e-9 of the
    // largest possible |sum|.
    let tol = 1e-9
        * d.iter()
            .map(|v| v.abs())
            .sum::<f64>()
            .max(f64::MIN_POSITIVE);
    let extreme = |sum: f64| sum.abs() >= observed.abs() - tol;
    let statistic = observed / n as f64;
    if n <= EXACT_FLIPS_MAX {
        let patterns = 1u64 << n;
        let hits = (0..patterns)
            .filter(|bits| {
                let sum: f64 = d
                    .iter()
                    .enumerate()
                    .map(|(i, v)| if (bits >> i) & 1 == 1 { -v } else { *v })
                    .sum();
                extreme(sum)
            })
            .count();
        return Some((statistic, hits as f64 / patterns as f64, true));
    }
    let mut hits = 0usize;
    for _ in 0..FLIPS {
        let sum: f64 = d
            .iter()
            .map(|v| if rng.random::<bool>() { -v } else { *v })
            .sum();
        if extreme(sum) {
            hits += 1;
        }
    }
    Some((statistic, (1 + hits) as f64 / (1 + FLIPS) as f64, false))
}

/// The grand mean of `cells[o][s]` over one crossed resample: operators and columns each drawn
/// with replacement, independently.
fn resampled_mean(cells: &[Vec<f64>], rng: &mut impl Rng) -> f64 {
    let (n, k) = (cells.len(), cells[0].len());
    let ops: Vec<usize> = (0..n).map(|_| rng.random_range(0..n)).collect();
    let seeds: Vec<usize> = (0..k).map(|_| rng.random_range(0..k)).collect();
    let total: f64 = ops
        .iter()
        .map(|&o| seeds.iter().map(|&s| cells[o][s]).sum::<f64>())
        .sum();
    total / (n * k) as f64
}

/// The [`interval::CONFIDENCE`] interval of mean(x cells) − mean(y cells) with x and y resampled
/// independently, each by the crossed bootstrap's scheme; `None` if either has no cells.
pub fn unpaired_bootstrap(x: &[Vec<f64>], y: &[Vec<f64>], rng: &mut impl Rng) -> Option<Interval> {
    interval::grand_mean(x)?;
    interval::grand_mean(y)?;
    let diffs: Vec<f64> = (0..interval::RESAMPLES)
        .map(|_| resampled_mean(x, rng) - resampled_mean(y, rng))
        .collect();
    let tail = (1.0 - interval::CONFIDENCE) / 2.0;
    Some(Interval {
        low: crate::stats::quantile(&diffs, tail)?,
        high: crate::stats::quantile(&diffs, 1.0 - tail)?,
    })
}

/// The difference x − y of `metric` (module docs); `None` without a paired task.
pub fn difference(
    tasks: &[TaskRecord],
    operators: &[String],
    x: Condition,
    y: Condition,
    metric: Metric,
) -> Option<PairedDifference> {
    let paired = paired_tasks(tasks, operators, x, y, metric);
    if paired.rows.is_empty() {
        return None;
    }
    let d_cells = paired.cells(operators.len());
    let stream = format!("paired/{}/{}", difference_name(x, y), metric.key());
    let mean = interval::grand_mean(&d_cells)?;
    let ci95 = interval::crossed_bootstrap(&d_cells, &mut interval::rng_for(&stream))?;
    let of = |c: Condition| -> Vec<Vec<f64>> {
        cells(tasks, operators, c, metric)
            .into_iter()
            .map(|(_, r)| r)
            .collect()
    };
    let unpaired_ci95 = unpaired_bootstrap(
        &of(x),
        &of(y),
        &mut interval::rng_for(&format!("{stream}/unpaired")),
    )?;
    let (statistic, p, exact) = sign_flip_test(
        &paired.task_means(),
        &mut interval::rng_for(&format!("{stream}/sign-flip")),
    )?;
    Some(PairedDifference {
        mean,
        half_width: (ci95.high - ci95.low) / 2.0,
        ci95,
        unpaired_ci95,
        statistic,
        p,
        exact,
        tasks: paired.rows.len(),
        operators: d_cells.len(),
        model_sets: paired.columns.len(),
    })
}

/// Half-width targets of the paired differences' 95 % intervals (a scenario's `[precision]`).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct PrecisionTargets {
    /// P_c, percentage points.
    pub collision_rate_pp: f64,
    /// P_s, percentage points.
    pub success_rate_pp: f64,
    /// Task completion time, s.
    pub completion_time_s: f64,
}

impl PrecisionTargets {
    /// The target of `metric` in stored units (a fraction for rates); `None` for a metric
    /// without a target.
    pub fn of(&self, metric: Metric) -> Option<f64> {
        match metric {
            Metric::CollisionRate => Some(self.collision_rate_pp / 100.0),
            Metric::SuccessRate => Some(self.success_rate_pp / 100.0),
            Metric::CompletionTime => Some(self.completion_time_s),
            _ => None,
        }
    }
}

/// A paired difference whose half-width is above its target.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct UnmetTarget {
    /// The difference (`"c-a"`).
    pub difference: String,
    /// The metric.
    pub metric: Metric,
    /// Its half-width, stored units.
    pub half_width: f64,
    /// The target, stored units.
    pub target: f64,
}

/// The differences of `json` whose half-width exceeds its target, in key order.
pub fn unmet(json: &PairedJson, targets: &PrecisionTargets) -> Vec<UnmetTarget> {
    let mut out = Vec::new();
    for (name, by_metric) in &json.differences {
        for (m, d) in by_metric {
            if let Some(target) = targets.of(*m)
                && (d.half_width > target || d.half_width.is_nan())
            {
                out.push(UnmetTarget {
                    difference: name.clone(),
                    metric: *m,
                    half_width: d.half_width,
                    target,
                });
            }
        }
    }
    out
}

/// How a sequential run ended (`report.json` key `precision`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct PrecisionReport {
    /// The targets.
    pub targets: PrecisionTargets,
    /// Tasks per operator and condition the run started with.
    pub initial_tasks: u32,
    /// Tasks per operator and condition added each round.
    pub round_tasks: u32,
    /// The cap: tasks per operator and condition.
    pub max_tasks: u32,
    /// Rounds run (the first included).
    pub rounds: u32,
    /// Tasks per operator and condition at the end.
    pub tasks_per_operator: u32,
    /// Every paired difference within its target.
    pub met: bool,
    /// `"target met"` or `"cap reached"`.
    pub stopped: String,
    /// The differences above their target at the end (empty when met).
    pub unmet: Vec<UnmetTarget>,
}

/// report.md's account of a sequential run.
pub(crate) fn render_precision(md: &mut String, p: Option<&PrecisionReport>) {
    use std::fmt::Write as _;
    let Some(p) = p else {
        return;
    };
    let t = &p.targets;
    let _ = writeln!(
        md,
        "### Precision targets\n\nThe scenario asked for half-widths of every paired \
         difference's 95 % interval ≤ {} pp for P_c, ≤ {} pp for P_s and ≤ {} s for time, \
         starting with {} tasks per operator and condition and adding {} a round up to a cap of \
         {}. The run stopped after {} round{} at {} tasks per operator and condition: **{}**.\n",
        t.collision_rate_pp,
        t.success_rate_pp,
        t.completion_time_s,
        p.initial_tasks,
        p.round_tasks,
        p.max_tasks,
        p.rounds,
        if p.rounds == 1 { "" } else { "s" },
        p.tasks_per_operator,
        if p.met {
            "every target met"
        } else {
            "the cap was reached with targets unmet"
        }
    );
    if !p.unmet.is_empty() {
        let _ = writeln!(
            md,
            "| difference | metric | half-width | target |\n|---|---|---|---|"
        );
        for u in &p.unmet {
            let unit = if u.metric.unit() == "%" {
                "pp"
            } else {
                u.metric.unit()
            };
            let sc = u.metric.scale();
            let _ = writeln!(
                md,
                "| ({}) | {} | {:.1} {unit} | {:.1} {unit} |",
                u.difference.replace('-', ") − ("),
                u.metric.short(),
                u.half_width * sc,
                u.target * sc
            );
        }
        let _ = writeln!(
            md,
            "\nMore tasks shrink only the task-level part of an interval; see \"Where the \
             variance comes from\" for the operators' and model sets' parts, which need more \
             operators or model sets.\n"
        );
    }
}

/// A paired change and whether it is resolved: `sensitivity[].change_from_centre`.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct PairedChange {
    /// Mean paired difference, stored units.
    pub mean: f64,
    /// Its 95 % crossed-bootstrap interval (operators and model sets).
    pub ci95: Interval,
    /// The interval excludes 0.
    pub resolved: bool,
}

/// The paired change x − y over the tasks `xs` and `ys` share (module docs' interval, no test);
/// `None` without a paired task. `stream` names the resampling stream.
pub(crate) fn change(
    xs: &[&TaskRecord],
    ys: &[&TaskRecord],
    operators: &[String],
    metric: Metric,
    stream: &str,
) -> Option<PairedChange> {
    let p = pair_runs(xs, ys, operators, metric);
    if p.rows.is_empty() {
        return None;
    }
    let cells = p.cells(operators.len());
    let mean = interval::grand_mean(&cells)?;
    let ci95 = interval::crossed_bootstrap(&cells, &mut interval::rng_for(stream))?;
    Some(PairedChange {
        mean,
        ci95,
        resolved: !ci95.contains(0.0),
    })
}

/// The method as `report.json` states it.
pub fn method() -> String {
    format!(
        "x - y per paired task (same operator, episode seed, start height and cell in both \
         conditions) and model set; mean over operators and model sets of the operators' mean \
         task difference; {:.0} % percentile interval of a crossed (pigeonhole) bootstrap of the \
         per-(operator, model set) mean differences, operators and model sets resampled \
         independently with replacement, tasks not resampled ({} resamples); unpaired_ci95: the \
         two conditions' cells resampled independently; test: two-sided sign-flip permutation \
         test of the mean task difference (exact up to {} tasks, else {} random sign patterns)",
        100.0 * interval::CONFIDENCE,
        interval::RESAMPLES,
        EXACT_FLIPS_MAX,
        FLIPS
    )
}

/// `report.json`'s `paired`: every pair of [`difference_pairs`], the paper's metrics.
pub fn summarise(data: &BenchData) -> PairedJson {
    let mut differences = BTreeMap::new();
    for (x, y) in difference_pairs(&data.conditions) {
        let by_metric: BTreeMap<Metric, PairedDifference> = Metric::PAPER
            .into_iter()
            .filter_map(|m| Some((m, difference(&data.tasks, &data.operators, x, y, m)?)))
            .collect();
        if !by_metric.is_empty() {
            differences.insert(difference_name(x, y), by_metric);
        }
    }
    let mut json = PairedJson {
        method: method(),
        differences,
        claims: Vec::new(),
    };
    json.claims = paired_claims(data, &json);
    json
}

/// The paper's claims on the paired differences (rule of [`PairedClaim`]). The stored difference
/// is later − earlier; a claim about the other order takes its negation.
fn paired_claims(data: &BenchData, json: &PairedJson) -> Vec<PairedClaim> {
    let mut out = Vec::new();
    for claim in crate::paper::CLAIMS {
        let (b, t, m) = (claim.better, claim.than, claim.metric);
        let (mean, ci95, p) = if let Some(d) = json.get(b, t, m) {
            (d.mean, d.ci95, d.p)
        } else if let Some(d) = json.get(t, b, m) {
            let ci = Interval {
                low: -d.ci95.high,
                high: -d.ci95.low,
            };
            (-d.mean, ci, d.p)
        } else {
            continue;
        };
        if !data.conditions.contains(&b) || !data.conditions.contains(&t) {
            continue;
        }
        let holds = if claim.significant {
            if m.lower_is_better() {
                ci95.high < 0.0
            } else {
                ci95.low > 0.0
            }
        } else {
            ci95.contains(0.0)
        };
        out.push(PairedClaim {
            claim: claim.text.to_string(),
            metric: m,
            better: b,
            than: t,
            paper_significant: claim.significant,
            mean,
            ci95,
            p,
            holds,
        });
    }
    out
}

/// "−8.9 pp [−12.3, −5.2]": a difference in printed units (percentage points for rates).
fn fmt_difference(v: f64, i: Interval, metric: Metric) -> String {
    let unit = if metric.unit() == "%" {
        "pp"
    } else {
        metric.unit()
    };
    let sc = metric.scale();
    format!(
        "{:+.1} {unit} [{:+.1}, {:+.1}]",
        v * sc,
        i.low * sc,
        i.high * sc
    )
}

fn fmt_p(p: f64) -> String {
    if p < 1e-4 {
        "< 0.0001".into()
    } else {
        format!("{p:.4}")
    }
}

/// report.md's "Paired differences" section.
pub(crate) fn render(md: &mut String, json: &PairedJson) {
    use std::fmt::Write as _;
    let _ = writeln!(md, "## Paired differences between conditions\n");
    if json.differences.is_empty() {
        let _ = writeln!(
            md,
            "No task ran in two conditions (an unpaired design, `paired_conditions = false`, or \
             one condition): no paired difference.\n"
        );
        return;
    }
    let _ = writeln!(
        md,
        "Every planned task ran in every condition with the same draws (common random numbers: \
         episode seed, start height, cell; docs/DESIGN.md, \"Evaluation\"), so conditions are \
         compared task by task. Each row is x − y: the mean over operators and model sets of the \
         operators' mean task difference, with its {:.0} % interval from a crossed bootstrap \
         that resamples operators and model sets (tasks are nested in operators and not \
         resampled). \"unpaired\" is the interval the same tasks give when the two conditions \
         are resampled independently, as an unpaired design would: the gain of pairing. p: \
         two-sided sign-flip permutation test of the mean task difference (the task differences \
         of these operators and model sets; the interval generalises over both). Rates in \
         percentage points (pp).\n",
        100.0 * interval::CONFIDENCE
    );
    let _ = writeln!(
        md,
        "| difference | metric | paired mean [95 % CI] | half-width | unpaired 95 % CI | p | \
         tasks × model sets |\n|---|---|---|---|---|---|---|"
    );
    for (name, by_metric) in &json.differences {
        for (m, d) in by_metric {
            let unit = if m.unit() == "%" { "pp" } else { m.unit() };
            let sc = m.scale();
            let _ = writeln!(
                md,
                "| ({}) | {} | {} | {:.1} {unit} | [{:+.1}, {:+.1}] | {}{} | {} × {} |",
                name.replace('-', ") − ("),
                m.short(),
                fmt_difference(d.mean, d.ci95, *m),
                d.half_width * sc,
                d.unpaired_ci95.low * sc,
                d.unpaired_ci95.high * sc,
                fmt_p(d.p),
                if d.exact { " (exact)" } else { "" },
                d.tasks,
                d.model_sets
            );
        }
    }
    md.push('\n');
}

/// The paired verdicts on the paper's claims, for "Findings against the paper".
pub(crate) fn render_claims(md: &mut String, json: &PairedJson) {
    use std::fmt::Write as _;
    if json.claims.is_empty() {
        return;
    }
    let _ = writeln!(
        md,
        "On the paired differences (the same tasks in both conditions; section \"Paired \
         differences between conditions\"), which answer a comparison more directly than two \
         independent samples: a claim of a significant difference holds when the {:.0} % \
         interval of better − than excludes 0 on the paper's side, a claim of no significant \
         difference when it contains 0. The interval covers operators and model sets; the \
         sign-flip p is given beside it. The Steel–Dwass verdicts above stay the paper's test.\n",
        100.0 * interval::CONFIDENCE
    );
    let _ = writeln!(
        md,
        "| paper's claim | paired difference [95 % CI] | sign-flip p | holds (paired) |\n\
         |---|---|---|---|"
    );
    for c in &json.claims {
        let _ = writeln!(
            md,
            "| {} | ({}) − ({}) {} | {} | {} |",
            c.claim,
            c.better.name(),
            c.than.name(),
            fmt_difference(c.mean, c.ci95, c.metric),
            fmt_p(c.p),
            if c.holds { "yes" } else { "**no**" }
        );
    }
    md.push('\n');
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use microassist_envs::TaskMetrics;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    /// A standard normal draw (Box–Muller).
    pub(crate) fn normal(rng: &mut ChaCha8Rng) -> f64 {
        let u1: f64 = 1.0 - rng.random::<f64>();
        let u2: f64 = rng.random::<f64>();
        (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
    }

    fn record(c: Condition, operator: &str, seed: u64, set: Option<u64>, time: f64) -> TaskRecord {
        TaskRecord {
            condition: c,
            operator: operator.into(),
            initial_height_um: 0.0,
            seed,
            cell_diameter_um: 134.59,
            training_seed: set,
            metrics: TaskMetrics {
                completion_time_s: time,
                ..TaskMetrics::default()
            },
        }
    }

    /// Synthetic outcomes: 6 operators × 20 tasks, (a) once per task, (c) against 3 model sets;
    /// a task's shared part (operator effect + task effect) enters both conditions when
    /// `shared`, only (a) otherwise (then (c) draws its own of the same size).
    fn synthetic(shared: bool, rng: &mut ChaCha8Rng) -> (Vec<TaskRecord>, Vec<String>) {
        let operators: Vec<String> = ["A", "B", "C", "D", "E", "F"].map(String::from).to_vec();
        let mut out = Vec::new();
        let mut z = || normal(rng);
        for (oi, o) in operators.iter().enumerate() {
            let op_effect = 10.0 * z();
            let op_effect_c = if shared { op_effect } else { 10.0 * z() };
            for k in 0..20u64 {
                let seed = 1000 * oi as u64 + k;
                let task = 8.0 * z();
                let task_c = if shared { task } else { 8.0 * z() };
                out.push(record(
                    Condition::A,
                    o,
                    seed,
                    None,
                    50.0 + op_effect + task + z(),
                ));
                for s in 0..3u64 {
                    out.push(record(
                        Condition::C,
                        o,
                        seed,
                        Some(s),
                        45.0 + op_effect_c + task_c + z(),
                    ));
                }
            }
        }
        (out, operators)
    }

    fn width(i: Interval) -> f64 {
        i.high - i.low
    }

    /// Correlated tasks (an operator's and a task's effect shared by both conditions): the
    /// paired interval is far narrower than the unpaired one. Independent conditions: the two
    /// are about equal (averaged over 20 synthetic data sets, within 15 %).
    #[test]
    fn paired_interval_is_narrower_when_tasks_correlate_and_equal_when_not() {
        let mut rng = ChaCha8Rng::seed_from_u64(7);
        let (tasks, ops) = synthetic(true, &mut rng);
        let d = difference(
            &tasks,
            &ops,
            Condition::C,
            Condition::A,
            Metric::CompletionTime,
        )
        .unwrap();
        assert_eq!((d.tasks, d.operators, d.model_sets), (120, 6, 3));
        assert!(
            width(d.ci95) < 0.25 * width(d.unpaired_ci95),
            "paired {:?} vs unpaired {:?}",
            d.ci95,
            d.unpaired_ci95
        );
        assert!(d.ci95.contains(-5.0), "{:?}", d.ci95);
        assert!(d.p < 0.001, "p {}", d.p);
        let (mut paired, mut unpaired) = (0.0, 0.0);
        for _ in 0..20 {
            let (tasks, ops) = synthetic(false, &mut rng);
            let d = difference(
                &tasks,
                &ops,
                Condition::C,
                Condition::A,
                Metric::CompletionTime,
            )
            .unwrap();
            paired += width(d.ci95);
            unpaired += width(d.unpaired_ci95);
        }
        let ratio = paired / unpaired;
        assert!(
            (0.85..1.15).contains(&ratio),
            "paired/unpaired width {ratio}"
        );
    }

    /// The mean of the differences equals the difference of the condition means when every task
    /// pairs; an unpaired design (no shared task) gives no difference.
    #[test]
    fn mean_is_difference_of_condition_means_and_unpaired_tasks_do_not_pair() {
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let (tasks, ops) = synthetic(true, &mut rng);
        let d = difference(
            &tasks,
            &ops,
            Condition::C,
            Condition::A,
            Metric::CompletionTime,
        )
        .unwrap();
        let m = |c| records::condition_mean(&tasks, &ops, c, Metric::CompletionTime).unwrap();
        assert!((d.mean - (m(Condition::C) - m(Condition::A))).abs() < 1e-9);
        let shifted: Vec<TaskRecord> = tasks
            .iter()
            .cloned()
            .map(|mut t| {
                if t.condition == Condition::C {
                    t.seed += 1_000_000;
                }
                t
            })
            .collect();
        assert!(
            difference(
                &shifted,
                &ops,
                Condition::C,
                Condition::A,
                Metric::CompletionTime
            )
            .is_none()
        );
    }

    /// The exact test on a small sample: 5 positive differences of distinct size: only the
    /// all-plus and all-minus patterns are as extreme, p = 2/32; zeros and a symmetric sample
    /// give p = 1.
    #[test]
    fn sign_flip_exact_values() {
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        let (s, p, exact) = sign_flip_test(&[1.0, 2.0, 3.0, 4.0, 5.0], &mut rng).unwrap();
        assert_eq!((s, p, exact), (3.0, 2.0 / 32.0, true));
        let (_, p, _) = sign_flip_test(&[0.0, 0.0, 0.0], &mut rng).unwrap();
        assert_eq!(p, 1.0);
        let (_, p, _) = sign_flip_test(&[1.0, -1.0], &mut rng).unwrap();
        assert_eq!(p, 1.0);
        assert!(sign_flip_test(&[], &mut rng).is_none());
        // Monte Carlo branch: 40 differences of +1: p at its floor 1/(1 + FLIPS) up to the two
        // extreme patterns' chance; 40 alternating ±1: p = 1.
        let (_, p, exact) = sign_flip_test(&[1.0; 40], &mut rng).unwrap();
        assert!(!exact && p < 1e-3, "{p}");
        let alt: Vec<f64> = (0..40)
            .map(|i| if i % 2 == 0 { 1.0 } else { -1.0 })
            .collect();
        let (_, p, _) = sign_flip_test(&alt, &mut rng).unwrap();
        assert_eq!(p, 1.0);
    }

    #[test]
    fn pairs_are_later_minus_earlier() {
        let pairs = difference_pairs(&[Condition::A, Condition::B, Condition::C]);
        assert_eq!(
            pairs,
            vec![
                (Condition::B, Condition::A),
                (Condition::C, Condition::A),
                (Condition::C, Condition::B)
            ]
        );
    }
}
