//! Where the variance comes from (`report.json` key `variance`): per metric, the variance of a
//! condition's runs, and of a paired difference's task differences, split into operators, model
//! sets, start heights, tasks and what is left.
//!
//! # Model and estimator
//!
//! y = μ + a(operator) + b(model set) + h(start height) + t(task) + e, every term an independent
//! zero-mean random effect with its own variance; operators, model sets and heights crossed,
//! tasks nested in operator and height (a task is one planned task; its runs against the model
//! sets share its draws — cell, polar body, noise seeds). The variances are estimated by
//! Henderson's Method I (Searle, Casella & McCulloch 1992, "Variance Components", §5.3), the
//! method of moments of the ANOVA sums of squares for unbalanced data: with N observations,
//! T_0 = Σ y², T_μ = (Σ y)² / N and, per factor F, T_F = Σ_levels (level sum)² / n_level, the
//! expectations are
//!
//! ```text
//! E[T_F − T_μ] = Σ_G σ²_G (k(F, G) − k_G) + σ²_e (L_F − 1)
//! E[T_0 − T_μ] = Σ_G σ²_G (N − k_G)        + σ²_e (N − 1)
//! k(F, G) = Σ_{l ∈ F} Σ_{m ∈ G} n_lm² / n_l,   k_G = Σ_{m ∈ G} n_m² / N
//! ```
//!
//! (L_F levels of F, n_lm observations in level l of F and m of G); equating the observed
//! quadratic forms to their expectations gives one linear equation per factor and one for the
//! residual. For a balanced one-way layout this is the ANOVA estimator (MS_A − MS_E) / n. The
//! estimates are unbiased under the model; a component whose estimate is negative (its true
//! value is small next to its sampling error) is printed as estimated and counts as 0 in the
//! shares. A factor with one level (no model set under (a), one start height) or one level per
//! observation (tasks run once: then they are the residual) is left out. Interactions (an
//! operator who does better with one model set) are in the residual.
//!
//! `of_mean` is the component's contribution to the variance of the reported mean (a mean over
//! operators and model sets of per-operator means): σ²/L for operators and model sets, σ²/T for
//! start heights (each task's height drawn) and tasks (T tasks), σ²/N for the residual. Adding
//! tasks shrinks only the last three; the first two need more operators or model sets.

use std::collections::BTreeMap;

use serde::{Deserialize, Serialize};

use super::paired::{self, difference_name, difference_pairs};
use super::records;
use super::{BenchData, Metric};
use microassist_envs::Condition;

/// One variance component.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Component {
    /// `operators`, `model_sets`, `start_heights`, `tasks` or `residual`.
    pub name: String,
    /// Levels of the factor (observations for the residual).
    pub levels: usize,
    /// The estimate, in squared stored units (s², or squared fractions for rates); may be
    /// negative (module docs).
    pub variance: f64,
    /// Share of the sum of the non-negative estimates (0 for a negative one).
    pub share: f64,
    /// Contribution to the variance of the reported mean (module docs), squared stored units;
    /// 0 for a negative estimate.
    pub of_mean: f64,
}

/// The split of one metric's variance.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct VarianceSplit {
    /// Observations (runs, or paired task differences per model set).
    pub observations: usize,
    /// The components, in the order operators, model sets, start heights, tasks, residual (those
    /// that apply).
    pub components: Vec<Component>,
}

/// `variance` in `report.json`.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct VarianceJson {
    /// The model and estimator, in words.
    pub method: String,
    /// Condition name → metric → split of its runs' variance.
    pub conditions: BTreeMap<String, BTreeMap<Metric, VarianceSplit>>,
    /// Difference `"x-y"` (as in `paired`) → metric → split of its task differences' variance.
    pub differences: BTreeMap<String, BTreeMap<Metric, VarianceSplit>>,
}

/// A factor: its name and each observation's level.
pub struct Factor {
    /// Component name.
    pub name: &'static str,
    /// Level index per observation.
    pub levels: Vec<usize>,
}

fn level_count(levels: &[usize]) -> usize {
    let mut l = levels.to_vec();
    l.sort_unstable();
    l.dedup();
    l.len()
}

/// Solves `a x = b` by Gaussian elimination with partial pivoting; `None` if singular.
fn solve(mut a: Vec<Vec<f64>>, mut b: Vec<f64>) -> Option<Vec<f64>> {
    let n = b.len();
    let scale = a
        .iter()
        .flatten()
        .fold(0.0f64, |m, v| m.max(v.abs()))
        .max(f64::MIN_POSITIVE);
    for col in 0..n {
        let pivot = (col..n).max_by(|&i, &j| a[i][col].abs().total_cmp(&a[j][col].abs()))?;
        if a[pivot][col].abs() <= 1e-10 * scale {
            return None;
        }
        a.swap(col, pivot);
        b.swap(col, pivot);
        let (pivot_row, pivot_b) = (a[col].clone(), b[col]);
        for (row, rhs) in a.iter_mut().zip(b.iter_mut()).skip(col + 1) {
            let f = row[col] / pivot_row[col];
            for (v, p) in row.iter_mut().zip(&pivot_row).skip(col) {
                *v -= f * p;
            }
            *rhs -= f * pivot_b;
        }
    }
    let mut x = vec![0.0; n];
    for row in (0..n).rev() {
        let s: f64 = (row + 1..n).map(|k| a[row][k] * x[k]).sum();
        x[row] = (b[row] - s) / a[row][row];
    }
    Some(x)
}

/// Henderson's Method I (module docs): the variance of each factor of `factors`, then the
/// residual's. Factors with one level, or one level per observation, must be left out by the
/// caller; `None` with fewer than two observations or when the equations are singular (a factor
/// confounded with another).
pub fn henderson_i(y: &[f64], factors: &[Factor]) -> Option<Vec<f64>> {
    let n = y.len();
    if n < 2 || factors.iter().any(|f| f.levels.len() != n) {
        return None;
    }
    let nf = n as f64;
    let total: f64 = y.iter().sum();
    let t_mu = total * total / nf;
    let t_0: f64 = y.iter().map(|v| v * v).sum();
    // Per factor: level → (count, sum).
    let groups: Vec<BTreeMap<usize, (f64, f64)>> = factors
        .iter()
        .map(|f| {
            let mut g: BTreeMap<usize, (f64, f64)> = BTreeMap::new();
            for (l, v) in f.levels.iter().zip(y) {
                let e = g.entry(*l).or_insert((0.0, 0.0));
                e.0 += 1.0;
                e.1 += v;
            }
            g
        })
        .collect();
    let k_g: Vec<f64> = groups
        .iter()
        .map(|g| g.values().map(|(c, _)| c * c).sum::<f64>() / nf)
        .collect();
    let m = factors.len();
    let mut a = vec![vec![0.0; m + 1]; m + 1];
    let mut b = vec![0.0; m + 1];
    for (fi, f) in factors.iter().enumerate() {
        let t_f: f64 = groups[fi].values().map(|(c, s)| s * s / c).sum();
        b[fi] = t_f - t_mu;
        for (gi, g) in factors.iter().enumerate() {
            // k(F, G) = Σ_l Σ_m n_lm² / n_l.
            let mut n_lm: BTreeMap<(usize, usize), f64> = BTreeMap::new();
            for (l, mm) in f.levels.iter().zip(&g.levels) {
                *n_lm.entry((*l, *mm)).or_insert(0.0) += 1.0;
            }
            let k: f64 = n_lm.iter().map(|((l, _), c)| c * c / groups[fi][l].0).sum();
            a[fi][gi] = k - k_g[gi];
        }
        a[fi][m] = groups[fi].len() as f64 - 1.0;
    }
    b[m] = t_0 - t_mu;
    for gi in 0..m {
        a[m][gi] = nf - k_g[gi];
    }
    a[m][m] = nf - 1.0;
    solve(a, b)
}

/// The split of `y` with the candidate factors (those with one level, or one per observation,
/// left out); `tasks` is the number of planned tasks behind the observations.
fn split(y: &[f64], candidates: Vec<Factor>, tasks: usize) -> Option<VarianceSplit> {
    let n = y.len();
    let factors: Vec<Factor> = candidates
        .into_iter()
        .filter(|f| {
            let l = level_count(&f.levels);
            l >= 2 && l < n
        })
        .collect();
    let est = henderson_i(y, &factors)?;
    let mut components: Vec<Component> = factors
        .iter()
        .zip(&est)
        .map(|(f, v)| {
            let levels = level_count(&f.levels);
            let per = match f.name {
                "operators" | "model_sets" => levels,
                _ => tasks.max(1),
            };
            Component {
                name: f.name.to_string(),
                levels,
                variance: *v,
                share: 0.0,
                of_mean: v.max(0.0) / per as f64,
            }
        })
        .collect();
    let residual = est[factors.len()];
    components.push(Component {
        name: "residual".into(),
        levels: n,
        variance: residual,
        share: 0.0,
        of_mean: residual.max(0.0) / n as f64,
    });
    let sum: f64 = components.iter().map(|c| c.variance.max(0.0)).sum();
    for c in &mut components {
        c.share = if sum > 0.0 {
            c.variance.max(0.0) / sum
        } else {
            0.0
        };
    }
    Some(VarianceSplit {
        observations: n,
        components,
    })
}

/// Level indices of `keys` in first-seen order.
fn index<K: PartialEq + Clone>(keys: &[K]) -> Vec<usize> {
    let mut seen: Vec<K> = Vec::new();
    keys.iter()
        .map(|k| {
            seen.iter().position(|s| s == k).unwrap_or_else(|| {
                seen.push(k.clone());
                seen.len() - 1
            })
        })
        .collect()
}

/// The split of condition `c`'s runs of `metric`.
pub fn of_condition(data: &BenchData, c: Condition, metric: Metric) -> Option<VarianceSplit> {
    let runs: Vec<_> = records::runs(&data.tasks, c, None).collect();
    let y: Vec<f64> = runs.iter().map(|t| t.metric(metric)).collect();
    let ops: Vec<&str> = runs.iter().map(|t| t.operator.as_str()).collect();
    let sets: Vec<Option<u64>> = runs.iter().map(|t| t.training_seed).collect();
    let heights: Vec<u64> = runs.iter().map(|t| t.initial_height_um.to_bits()).collect();
    let task_keys: Vec<(&str, u64, u64, u64)> = runs
        .iter()
        .map(|t| {
            (
                t.operator.as_str(),
                t.seed,
                t.initial_height_um.to_bits(),
                t.cell_diameter_um.to_bits(),
            )
        })
        .collect();
    let task_levels = index(&task_keys);
    let tasks = level_count(&task_levels);
    split(
        &y,
        vec![
            Factor {
                name: "operators",
                levels: index(&ops),
            },
            Factor {
                name: "model_sets",
                levels: index(&sets),
            },
            Factor {
                name: "start_heights",
                levels: index(&heights),
            },
            Factor {
                name: "tasks",
                levels: task_levels,
            },
        ],
        tasks,
    )
}

/// The split of the task differences x − y of `metric` (one observation per paired task and
/// model set).
pub fn of_difference(
    data: &BenchData,
    x: Condition,
    y: Condition,
    metric: Metric,
) -> Option<VarianceSplit> {
    let p = paired::paired_tasks(&data.tasks, &data.operators, x, y, metric);
    let (mut v, mut ops, mut sets, mut heights, mut tasks) =
        (Vec::new(), Vec::new(), Vec::new(), Vec::new(), Vec::new());
    for (t, (o, h, d)) in p.rows.iter().enumerate() {
        for (s, value) in d.iter().enumerate() {
            v.push(*value);
            ops.push(*o);
            sets.push(s);
            heights.push(h.to_bits());
            tasks.push(t);
        }
    }
    split(
        &v,
        vec![
            Factor {
                name: "operators",
                levels: ops,
            },
            Factor {
                name: "model_sets",
                levels: sets,
            },
            Factor {
                name: "start_heights",
                levels: index(&heights),
            },
            Factor {
                name: "tasks",
                levels: tasks,
            },
        ],
        p.rows.len(),
    )
}

/// The method as `report.json` states it.
pub const METHOD: &str = "random-effects model y = mu + operator + model set + start height + \
     task + residual (operators, model sets and heights crossed, tasks nested), variances by \
     Henderson's Method I (method of moments of the ANOVA sums of squares, unbalanced data; \
     Searle, Casella & McCulloch 1992, sec. 5.3); a negative estimate is kept as estimated and \
     counts 0 in `share` and `of_mean`; factors with one level, or one per observation, left \
     out; of_mean: the component's part of the variance of the reported mean (sigma^2/levels for \
     operators and model sets, sigma^2/tasks for heights and tasks, sigma^2/observations for \
     the residual)";

/// `report.json`'s `variance`: every condition and every paired difference, the paper's metrics.
pub fn summarise(data: &BenchData) -> VarianceJson {
    let mut conditions = BTreeMap::new();
    for &c in &data.conditions {
        let m: BTreeMap<Metric, VarianceSplit> = Metric::PAPER
            .into_iter()
            .filter_map(|m| Some((m, of_condition(data, c, m)?)))
            .collect();
        if !m.is_empty() {
            conditions.insert(c.name().to_string(), m);
        }
    }
    let mut differences = BTreeMap::new();
    for (x, y) in difference_pairs(&data.conditions) {
        let m: BTreeMap<Metric, VarianceSplit> = Metric::PAPER
            .into_iter()
            .filter_map(|m| Some((m, of_difference(data, x, y, m)?)))
            .collect();
        if !m.is_empty() {
            differences.insert(difference_name(x, y), m);
        }
    }
    VarianceJson {
        method: METHOD.to_string(),
        conditions,
        differences,
    }
}

/// A model set's offline criteria, from its training report (`models*/training-report.json`):
/// computed on the expert demonstrations, never on bench outcomes.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct OfflineCriteria {
    /// (c)'s delta LSTM: validation MAE of the next step on the held-out demonstrations, µm
    /// (mean over x, y, z).
    pub lstm_val_mae_um: f64,
    /// (c)'s delta LSTM: per-step MAE of the exported model run by the deploy kernel over each
    /// held-out demonstration from zero state, µm (training's `deploy_rollout_mae_um`, mean over
    /// the axes; the inputs are the demonstration's, so it is not a free-running multi-step
    /// rollout).
    pub lstm_deploy_mae_um: f64,
    /// (b)'s absolute LSTM: validation MAE, µm.
    pub absolute_lstm_val_mae_um: f64,
    /// (b)'s absolute LSTM: the same deploy-kernel MAE, µm.
    pub absolute_lstm_deploy_mae_um: f64,
    /// The GMM's mean log-likelihood per sample (standardised space, nats) on the samples it was
    /// fitted to (all demonstrations: the GMM has no held-out split).
    pub gmm_mean_log_likelihood: f64,
    /// The epoch early stopping kept, (c)'s LSTM.
    pub lstm_best_epoch: usize,
    /// The same for (b)'s.
    pub absolute_lstm_best_epoch: usize,
}

/// report.md's "Model sets judged offline": each set's offline criteria beside its closed-loop
/// P_c under (b) and (c), with the spread (min–max) of each column.
pub(crate) fn render_model_sets(md: &mut String, data: &BenchData, json: &crate::ReportJson) {
    use std::fmt::Write as _;
    let sets: Vec<(u64, OfflineCriteria)> = data
        .provenance
        .model_sets
        .iter()
        .filter_map(|s| Some((s.training_seed?, s.offline?)))
        .collect();
    if sets.len() < 2 {
        return;
    }
    let _ = writeln!(md, "## Model sets judged offline\n");
    let _ = writeln!(
        md,
        "Each model set's criteria on the expert demonstrations (its `training-report.json`), \
         never on bench outcomes, beside its closed-loop P_c: validation MAE of the next step and \
         the per-step MAE of the exported model in the deploy kernel (\"deploy MAE\"; the \
         demonstration's inputs, not a free-running rollout) on the held-out demonstrations \
         (µm), the epoch \
         early stopping kept, and the GMM's mean log-likelihood per sample (nats, standardised \
         space; on the samples it was fitted to, as the GMM has no held-out split). The last \
         row is each column's spread (max − min). Whether the offline criteria predict the \
         closed-loop spread is what a stable training would have to show; this report only \
         lays them side by side.\n"
    );
    let _ = writeln!(
        md,
        "| training seed | (c) LSTM val MAE | (c) deploy MAE | (c) best epoch | (b) LSTM val MAE | \
         (b) deploy MAE | (b) best epoch | GMM log-lik. | P_c (b) | P_c (c) |\n\
         |---|---:|---:|---:|---:|---:|---:|---:|---:|---:|"
    );
    let pc = |c: &str, seed: u64| {
        json.conditions
            .get(c)
            .and_then(|s| s.metric(Metric::CollisionRate))
            .and_then(|m| m.per_seed.get(&seed))
            .map(|s| s.mean)
    };
    let mut columns: Vec<Vec<f64>> = vec![Vec::new(); 9];
    for (seed, o) in &sets {
        let row = [
            Some(o.lstm_val_mae_um),
            Some(o.lstm_deploy_mae_um),
            Some(o.lstm_best_epoch as f64),
            Some(o.absolute_lstm_val_mae_um),
            Some(o.absolute_lstm_deploy_mae_um),
            Some(o.absolute_lstm_best_epoch as f64),
            Some(o.gmm_mean_log_likelihood),
            pc("b", *seed).map(|v| 100.0 * v),
            pc("c", *seed).map(|v| 100.0 * v),
        ];
        let cells: Vec<String> = row
            .iter()
            .enumerate()
            .map(|(i, v)| match v {
                Some(v) => {
                    columns[i].push(*v);
                    fmt_column(i, *v)
                }
                None => "—".into(),
            })
            .collect();
        let _ = writeln!(md, "| {seed} | {} |", cells.join(" | "));
    }
    let spread: Vec<String> = columns
        .iter()
        .enumerate()
        .map(|(i, c)| {
            let (lo, hi) = c
                .iter()
                .fold((f64::INFINITY, f64::NEG_INFINITY), |(l, h), v| {
                    (l.min(*v), h.max(*v))
                });
            if c.is_empty() {
                "—".into()
            } else {
                fmt_column(i, hi - lo)
            }
        })
        .collect();
    let _ = writeln!(md, "| spread | {} |\n", spread.join(" | "));
}

/// A cell of the model-set table: µm to 3 decimals, epochs whole, log-likelihood to 3, P_c in %.
fn fmt_column(i: usize, v: f64) -> String {
    match i {
        2 | 5 => format!("{v:.0}"),
        7 | 8 => format!("{v:.1} %"),
        _ => format!("{v:.3}"),
    }
}

/// report.md's "Where the variance comes from" section.
pub(crate) fn render(md: &mut String, json: &VarianceJson) {
    use std::fmt::Write as _;
    if json.conditions.is_empty() && json.differences.is_empty() {
        return;
    }
    let _ = writeln!(md, "## Where the variance comes from\n");
    let _ = writeln!(
        md,
        "Per metric, the variance of each condition's runs and of each paired difference's task \
         differences, split by a random-effects model (operators, model sets, start heights, \
         tasks, residual) with Henderson's Method I, the method-of-moments (ANOVA) estimator for \
         unbalanced data (`report.json` key `variance`, with the method). Each cell: the \
         component's share of the variance, and its standard deviation in the metric's unit \
         (rates in pp); \"—\": the factor does not vary there (no model set under (a); tasks \
         run once are the residual); a negative estimate (a component too small to see) prints \
         as 0 %. \"limits the mean\": the component with the largest part of the variance of the \
         reported mean (σ²/levels; more tasks shrink only heights, tasks and residual, more \
         operators or model sets the rest).\n"
    );
    const NAMES: [&str; 5] = [
        "operators",
        "model_sets",
        "start_heights",
        "tasks",
        "residual",
    ];
    for metric in Metric::PAPER {
        let rows: Vec<(String, &VarianceSplit)> = json
            .conditions
            .iter()
            .map(|(c, m)| (format!("({c})"), m.get(&metric)))
            .chain(
                json.differences
                    .iter()
                    .map(|(d, m)| (format!("({})", d.replace('-', ") − (")), m.get(&metric))),
            )
            .filter_map(|(n, s)| Some((n, s?)))
            .collect();
        if rows.is_empty() {
            continue;
        }
        let _ = writeln!(
            md,
            "### {}\n\n| | operators | model sets | start heights | tasks | residual | limits the \
             mean |\n|---|---|---|---|---|---|---|",
            metric.name()
        );
        let (sc, unit) = (
            metric.scale(),
            if metric.unit() == "%" {
                "pp"
            } else {
                metric.unit()
            },
        );
        for (name, s) in rows {
            let cells: Vec<String> = NAMES
                .iter()
                .map(|n| match s.components.iter().find(|c| c.name == *n) {
                    Some(c) => format!(
                        "{:.0} % ({:.1} {unit})",
                        100.0 * c.share,
                        c.variance.max(0.0).sqrt() * sc
                    ),
                    None => "—".to_string(),
                })
                .collect();
            let limit = s
                .components
                .iter()
                .max_by(|a, b| a.of_mean.total_cmp(&b.of_mean))
                .map_or("—", |c| c.name.as_str())
                .replace('_', " ");
            let _ = writeln!(md, "| {name} | {} | {limit} |", cells.join(" | "));
        }
        md.push('\n');
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::TaskRecord;
    use crate::paired::tests::normal;
    use microassist_envs::TaskMetrics;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    /// Balanced one-way layout: Method I is the ANOVA estimator (MS_A − MS_E) / n.
    #[test]
    fn one_way_balanced_is_the_anova_estimator() {
        let y = [1.0, 2.0, 3.0, 5.0, 6.0, 10.0, 2.0, 2.5, 3.5];
        let levels = vec![0, 0, 0, 1, 1, 1, 2, 2, 2];
        let est = henderson_i(
            &y,
            &[Factor {
                name: "operators",
                levels: levels.clone(),
            }],
        )
        .unwrap();
        let means = [2.0, 7.0, 8.0 / 3.0];
        let grand = y.iter().sum::<f64>() / 9.0;
        let ss_a: f64 = means.iter().map(|m| 3.0 * (m - grand) * (m - grand)).sum();
        let ss_e: f64 = y
            .iter()
            .zip(&levels)
            .map(|(v, l)| (v - means[*l]) * (v - means[*l]))
            .sum();
        let (ms_a, ms_e) = (ss_a / 2.0, ss_e / 6.0);
        assert!((est[1] - ms_e).abs() < 1e-9, "{est:?}");
        assert!((est[0] - (ms_a - ms_e) / 3.0).abs() < 1e-9, "{est:?}");
    }

    /// Synthetic runs with known components (operators 4, model sets 9, start heights 2.25, tasks
    /// 1, residual 0.25; 12 operators × 8 model sets × 10 tasks at one of 6 random heights): the
    /// estimates averaged over 200 data sets are within 12 % of the truth (the estimator is
    /// unbiased; the tolerance is about three standard errors of the average).
    #[test]
    fn recovers_known_components() {
        let truth = [4.0, 9.0, 2.25, 1.0, 0.25];
        let mut rng = ChaCha8Rng::seed_from_u64(11);
        let mut sums = [0.0; 5];
        let reps = 200;
        for _ in 0..reps {
            let data = synthetic(&truth, &mut rng);
            let s = of_condition(&data, Condition::C, Metric::CompletionTime).unwrap();
            let names: Vec<&str> = s.components.iter().map(|c| c.name.as_str()).collect();
            assert_eq!(
                names,
                [
                    "operators",
                    "model_sets",
                    "start_heights",
                    "tasks",
                    "residual"
                ]
            );
            for (sum, c) in sums.iter_mut().zip(&s.components) {
                *sum += c.variance;
            }
        }
        for (i, (sum, t)) in sums.iter().zip(truth).enumerate() {
            let mean = sum / reps as f64;
            assert!(
                (mean - t).abs() < 0.12 * t,
                "component {i}: mean estimate {mean}, truth {t}"
            );
        }
        // Condition (a) of the same data runs once per task: no model sets, tasks are the
        // residual.
        let data = synthetic(&truth, &mut rng);
        let a = of_condition(&data, Condition::A, Metric::CompletionTime).unwrap();
        let names: Vec<&str> = a.components.iter().map(|c| c.name.as_str()).collect();
        assert_eq!(names, ["operators", "start_heights", "residual"]);
        let share: f64 = a.components.iter().map(|c| c.share).sum();
        assert!((share - 1.0).abs() < 1e-9);
    }

    fn synthetic(sd2: &[f64; 5], rng: &mut ChaCha8Rng) -> BenchData {
        let sd: Vec<f64> = sd2.iter().map(|v| v.sqrt()).collect();
        let heights = [0.0, 150.0, -150.0, 300.0, -300.0, 450.0];
        let h_eff: Vec<f64> = heights.iter().map(|_| sd[2] * normal(rng)).collect();
        let set_eff: Vec<f64> = (0..8).map(|_| sd[1] * normal(rng)).collect();
        let operators: Vec<String> = (0..12).map(|i| format!("O{i}")).collect();
        let mut tasks = Vec::new();
        for (oi, o) in operators.iter().enumerate() {
            let op = sd[0] * normal(rng);
            for k in 0..10u64 {
                let h = rng.random_range(0..heights.len());
                let task = sd[3] * normal(rng);
                let rec = |c, set: Option<u64>, v: f64| TaskRecord {
                    condition: c,
                    operator: o.clone(),
                    initial_height_um: heights[h],
                    seed: 100 * oi as u64 + k,
                    cell_diameter_um: 134.59,
                    training_seed: set,
                    metrics: TaskMetrics {
                        completion_time_s: v,
                        ..TaskMetrics::default()
                    },
                };
                let base = 50.0 + op + h_eff[h] + task;
                tasks.push(rec(Condition::A, None, base + sd[4] * normal(rng)));
                for (s, b) in set_eff.iter().enumerate() {
                    tasks.push(rec(
                        Condition::C,
                        Some(s as u64),
                        base + b + sd[4] * normal(rng),
                    ));
                }
            }
        }
        BenchData {
            conditions: vec![Condition::A, Condition::C],
            operators,
            tasks,
            ..BenchData::default()
        }
    }
}
