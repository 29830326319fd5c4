//! The sensitivity section: how the verdicts move when a parameter that acts only under
//! assistance (how far a person follows the force and the display, grip stiffness, the haptic
//! hand speed, ...) is varied one at a time over its literature range, all else at the defaults.
//!
//! The runner supplies one [`SensitivityRun`] per (parameter, value): the tasks run with that
//! value, against fixed models. The report gives, per point, the mean time, P_c and P_s of every
//! condition (aggregated as in the main tables: mean over operators of the mean over model sets)
//! and whether the paper's ordering of (a), (b), (c) holds for each metric; `report.md` has a
//! table per parameter (`markdown.rs`) and `fig_sensitivity.svg` plots the metrics against the
//! values (`draw.rs`). This module is the data: the runs, their checks and their points.

use std::collections::BTreeMap;

use serde::{Deserialize, Serialize};

use super::records::{check_records, condition_mean};
use super::text::ordering;
use super::{Metric, ReportError, TaskRecord};
use microassist_envs::Condition;

/// File name of the sensitivity figure.
pub const FIGURE_FILE: &str = "fig_sensitivity.svg";

/// One point of a one-at-a-time variation: the tasks run with `parameter = value`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SensitivityRun {
    /// The parameter's name (as in the operator profiles' ranges).
    pub parameter: String,
    /// Its unit (empty for a dimensionless parameter).
    pub unit: String,
    /// Where its range comes from (reference or reason).
    pub source: String,
    /// The value used in this run.
    pub value: f64,
    /// Whether this is the value the main tables ran with.
    pub is_default: bool,
    /// The runs' records.
    pub tasks: Vec<TaskRecord>,
}

/// One point in `report.json`'s `sensitivity`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SensitivityPoint {
    /// The parameter's name.
    pub parameter: String,
    /// Its unit.
    pub unit: String,
    /// Where its range comes from.
    pub source: String,
    /// The value.
    pub value: f64,
    /// Whether it is the default.
    pub is_default: bool,
    /// Task records at this point.
    pub runs: usize,
    /// Condition name → metric → mean (mean over operators of the mean over model sets).
    pub conditions: BTreeMap<String, BTreeMap<Metric, f64>>,
    /// Metric → whether the simulated ordering of (a), (b), (c) is the paper's (absent with fewer
    /// than two of them).
    pub paper_ordering: BTreeMap<Metric, bool>,
    /// Metric → whether that ordering is resolved: every paired difference between the paper's
    /// conditions at this point (the same tasks) has a 95 % interval excluding 0. An unresolved
    /// ordering is not marked ✓ or ✗ in report.md.
    #[serde(default)]
    pub ordering_resolved: BTreeMap<Metric, bool>,
    /// Condition (those that use models; the others' runs are the same at every point) → metric
    /// → the paired change from the parameter's centre row on the same tasks; empty for the
    /// centre row itself or without one.
    #[serde(default)]
    pub change_from_centre: BTreeMap<String, BTreeMap<Metric, crate::paired::PairedChange>>,
}

/// The conditions of `tasks`, in report order.
fn conditions_of(tasks: &[TaskRecord]) -> Vec<Condition> {
    Condition::ALL
        .into_iter()
        .filter(|c| tasks.iter().any(|t| t.condition == *c))
        .collect()
}

fn operators_of(tasks: &[TaskRecord]) -> Vec<String> {
    let mut out: Vec<String> = Vec::new();
    for t in tasks {
        if !out.contains(&t.operator) {
            out.push(t.operator.clone());
        }
    }
    out
}

/// Checks every run: a named parameter, a finite value, valid records with consistent model sets,
/// one unit per parameter.
pub(super) fn check(runs: &[SensitivityRun]) -> Result<(), ReportError> {
    for (i, r) in runs.iter().enumerate() {
        let what = format!("sensitivity run {i} ({} = {}): ", r.parameter, r.value);
        if r.parameter.trim().is_empty() || !r.value.is_finite() || r.tasks.is_empty() {
            return Err(ReportError::Inconsistent(format!(
                "{what}needs a parameter name, a finite value and task records"
            )));
        }
        if let Some(other) = runs[..i]
            .iter()
            .find(|o| o.parameter == r.parameter && o.unit != r.unit)
        {
            return Err(ReportError::Inconsistent(format!(
                "{what}unit `{}` differs from `{}` of an earlier run of the same parameter",
                r.unit, other.unit
            )));
        }
        check_records(
            &r.tasks,
            &conditions_of(&r.tasks),
            &operators_of(&r.tasks),
            &what,
        )?;
    }
    Ok(())
}

/// The paper's three conditions among `conditions`, with their values of `metric`.
fn paper_ordering_holds(metric: Metric, means: &[(Condition, f64)]) -> Option<bool> {
    let table = metric.paper_table()?;
    let sim: Vec<(Condition, f64)> = means
        .iter()
        .copied()
        .filter(|(c, _)| table.average(*c).is_some())
        .collect();
    if sim.len() < 2 {
        return None;
    }
    let ours: Vec<(Condition, f64)> = sim
        .iter()
        .filter_map(|(c, _)| Some((*c, table.average(*c)?)))
        .collect();
    Some(ordering(&sim) == ordering(&ours))
}

/// The runs of condition `c` in `tasks`.
fn of_condition(tasks: &[TaskRecord], c: Condition) -> Vec<&TaskRecord> {
    tasks.iter().filter(|t| t.condition == c).collect()
}

/// `report.json`'s points, in the runs' order (checked first by the caller).
pub(super) fn summarise(runs: &[SensitivityRun]) -> Vec<SensitivityPoint> {
    runs.iter()
        .map(|r| {
            let conds = conditions_of(&r.tasks);
            let operators = operators_of(&r.tasks);
            let mut conditions = BTreeMap::new();
            let mut paper_ordering = BTreeMap::new();
            for metric in Metric::PAPER {
                let means: Vec<(Condition, f64)> = conds
                    .iter()
                    .filter_map(|c| Some((*c, condition_mean(&r.tasks, &operators, *c, metric)?)))
                    .collect();
                for (c, m) in &means {
                    conditions
                        .entry(c.name().to_string())
                        .or_insert_with(BTreeMap::new)
                        .insert(metric, *m);
                }
                if let Some(holds) = paper_ordering_holds(metric, &means) {
                    paper_ordering.insert(metric, holds);
                }
            }
            let stream = format!("sensitivity/{}/{}", r.parameter, r.value);
            let paper_conds: Vec<Condition> = conds
                .iter()
                .copied()
                .filter(|c| crate::paper::TABLE_I.average(*c).is_some())
                .collect();
            let mut ordering_resolved = BTreeMap::new();
            for metric in Metric::PAPER {
                if !paper_ordering.contains_key(&metric) {
                    continue;
                }
                let resolved = crate::paired::difference_pairs(&paper_conds)
                    .into_iter()
                    .all(|(x, y)| {
                        crate::paired::change(
                            &of_condition(&r.tasks, x),
                            &of_condition(&r.tasks, y),
                            &operators,
                            metric,
                            &format!("{stream}/{x}-{y}/{}", metric.key()),
                        )
                        .is_some_and(|c| c.resolved)
                    });
                ordering_resolved.insert(metric, resolved);
            }
            let mut change_from_centre = BTreeMap::new();
            let centre = runs
                .iter()
                .find(|o| o.parameter == r.parameter && o.is_default);
            if let (Some(centre), false) = (centre, r.is_default) {
                for c in conds.iter().filter(|c| c.needs_models()) {
                    let by_metric: BTreeMap<Metric, crate::paired::PairedChange> = Metric::PAPER
                        .into_iter()
                        .filter_map(|m| {
                            let ch = crate::paired::change(
                                &of_condition(&r.tasks, *c),
                                &of_condition(&centre.tasks, *c),
                                &operators,
                                m,
                                &format!("{stream}/centre/{c}/{}", m.key()),
                            )?;
                            Some((m, ch))
                        })
                        .collect();
                    if !by_metric.is_empty() {
                        change_from_centre.insert(c.name().to_string(), by_metric);
                    }
                }
            }
            SensitivityPoint {
                parameter: r.parameter.clone(),
                unit: r.unit.clone(),
                source: r.source.clone(),
                value: r.value,
                is_default: r.is_default,
                runs: r.tasks.len(),
                conditions,
                paper_ordering,
                ordering_resolved,
                change_from_centre,
            }
        })
        .collect()
}

/// The parameters in first-appearance order, each with its points sorted by value.
pub(super) fn by_parameter(points: &[SensitivityPoint]) -> Vec<(&str, Vec<&SensitivityPoint>)> {
    let mut out: Vec<(&str, Vec<&SensitivityPoint>)> = Vec::new();
    for p in points {
        match out.iter_mut().find(|(name, _)| *name == p.parameter) {
            Some((_, list)) => list.push(p),
            None => out.push((&p.parameter, vec![p])),
        }
    }
    for (_, list) in &mut out {
        list.sort_by(|a, b| a.value.total_cmp(&b.value));
    }
    out
}
