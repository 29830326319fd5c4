//! The task records' layer, below the summary and the sensitivity section (both aggregate with
//! it): which model sets the records name, their checks, and a condition's mean over operators.

use super::{Metric, ReportError, TaskRecord, interval, stats};
use microassist_envs::Condition;

/// The training seeds named by `tasks`, ascending.
pub fn training_seeds(tasks: &[TaskRecord]) -> Vec<u64> {
    let mut seeds: Vec<u64> = tasks.iter().filter_map(|t| t.training_seed).collect();
    seeds.sort_unstable();
    seeds.dedup();
    seeds
}

pub(super) fn condition_seeds(tasks: &[TaskRecord], c: Condition) -> Vec<u64> {
    let mut seeds: Vec<u64> = tasks
        .iter()
        .filter(|t| t.condition == c)
        .filter_map(|t| t.training_seed)
        .collect();
    seeds.sort_unstable();
    seeds.dedup();
    seeds
}

/// The runs of `c` that count for model set `seed` (`None`: all of them). A condition that uses
/// no model counts all its runs for every seed.
pub(super) fn runs(
    tasks: &[TaskRecord],
    c: Condition,
    seed: Option<u64>,
) -> impl Iterator<Item = &TaskRecord> {
    tasks.iter().filter(move |t| {
        t.condition == c && (seed.is_none() || t.training_seed.is_none() || t.training_seed == seed)
    })
}

/// Checks the records and how they name their model sets; `what` names the list in errors.
pub(super) fn check_records(
    tasks: &[TaskRecord],
    conditions: &[Condition],
    operators: &[String],
    what: &str,
) -> Result<(), ReportError> {
    for (i, t) in tasks.iter().enumerate() {
        t.check(i)?;
        if !conditions.contains(&t.condition) {
            return Err(ReportError::Inconsistent(format!(
                "{what}task record {i} has condition `{}`, which is not in the report's conditions",
                t.condition
            )));
        }
        if !operators.contains(&t.operator) {
            return Err(ReportError::Inconsistent(format!(
                "{what}task record {i} has operator `{}`, which is not in the report's operators",
                t.operator
            )));
        }
    }
    let all_seeds = training_seeds(tasks);
    for &c in conditions {
        let of_c: Vec<&TaskRecord> = runs(tasks, c, None).collect();
        if of_c.is_empty() {
            return Err(ReportError::Inconsistent(format!(
                "{what}condition `{c}` has no task records"
            )));
        }
        let seeded = of_c.iter().filter(|t| t.training_seed.is_some()).count();
        if seeded == 0 {
            continue;
        }
        if seeded != of_c.len() {
            return Err(ReportError::Inconsistent(format!(
                "{what}condition `{c}` mixes records with and without a training seed"
            )));
        }
        let seeds = condition_seeds(tasks, c);
        if seeds != all_seeds {
            return Err(ReportError::Inconsistent(format!(
                "{what}condition `{c}` ran against the model sets {seeds:?}, the run has {all_seeds:?}: \
                 every model condition runs against every model set"
            )));
        }
        for o in operators {
            let has = |s: u64| {
                of_c.iter()
                    .any(|t| &t.operator == o && t.training_seed == Some(s))
            };
            if of_c.iter().any(|t| &t.operator == o)
                && let Some(s) = seeds.iter().find(|s| !has(**s))
            {
                return Err(ReportError::Inconsistent(format!(
                    "{what}condition `{c}`, operator `{o}` has no task against the model set of \
                     training seed {s}"
                )));
            }
        }
    }
    Ok(())
}

/// Cells `[operator][seed]` of `metric` under `c`: operators in `operators` order that ran `c`,
/// seeds ascending (one column for a condition without models).
pub(super) fn cells(
    tasks: &[TaskRecord],
    operators: &[String],
    c: Condition,
    metric: Metric,
) -> Vec<(String, Vec<f64>)> {
    let seeds = condition_seeds(tasks, c);
    let columns: Vec<Option<u64>> = if seeds.is_empty() {
        vec![None]
    } else {
        seeds.into_iter().map(Some).collect()
    };
    operators
        .iter()
        .filter_map(|o| {
            let row: Option<Vec<f64>> = columns
                .iter()
                .map(|&s| {
                    let v: Vec<f64> = runs(tasks, c, s)
                        .filter(|t| &t.operator == o)
                        .map(|t| t.metric(metric))
                        .collect();
                    stats::mean(&v)
                })
                .collect();
            Some((o.clone(), row?))
        })
        .collect()
}

/// The condition's mean of `metric` (mean over operators of the mean over seeds); `None` when it
/// has no runs.
pub(super) fn condition_mean(
    tasks: &[TaskRecord],
    operators: &[String],
    c: Condition,
    metric: Metric,
) -> Option<f64> {
    let rows: Vec<Vec<f64>> = cells(tasks, operators, c, metric)
        .into_iter()
        .map(|(_, r)| r)
        .collect();
    interval::grand_mean(&rows)
}
