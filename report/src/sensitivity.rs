//! The sensitivity section: how the verdicts move when a parameter that acts only under
//! assistance (how far a person follows the force and the display, grip stiffness, the haptic
//! hand speed, ...) is varied one at a time over its literature range, all else at the defaults.
//!
//! The runner supplies one [`SensitivityRun`] per (parameter, value): the tasks run with that
//! value, against fixed models. The report gives, per point, the mean time, P_c and P_s of every
//! condition (aggregated as in the main tables: mean over operators of the mean over model sets)
//! and whether the paper's ordering of (a), (b), (c) holds for each metric; `report.md` has a
//! table per parameter and `fig_sensitivity.svg` plots the metrics against the values.

use std::collections::BTreeMap;
use std::fmt::Write as _;

use serde::{Deserialize, Serialize};

use super::summary::{check_records, condition_mean};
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
    Some(super::markdown::ordering(&sim) == super::markdown::ordering(&ours))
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
            SensitivityPoint {
                parameter: r.parameter.clone(),
                unit: r.unit.clone(),
                source: r.source.clone(),
                value: r.value,
                is_default: r.is_default,
                runs: r.tasks.len(),
                conditions,
                paper_ordering,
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

fn paper_order_text(metric: Metric) -> String {
    let Some(table) = metric.paper_table() else {
        return String::new();
    };
    let avg: Vec<(Condition, f64)> = [Condition::A, Condition::B, Condition::C]
        .into_iter()
        .filter_map(|c| Some((c, table.average(c)?)))
        .collect();
    super::markdown::ordering(&avg)
}

/// The section of `report.md`.
pub(super) fn render(md: &mut String, points: &[SensitivityPoint], has_figure: bool) {
    let _ = writeln!(
        md,
        "## Sensitivity to the parameters that act only under assistance\n"
    );
    if points.is_empty() {
        let _ = writeln!(
            md,
            "The sensitivity runs were not run for this report: the verdicts above rest on the \
             default value of each parameter that acts only under assistance.\n"
        );
        return;
    }
    let orders: Vec<String> = Metric::PAPER
        .iter()
        .map(|m| format!("{} {}", m.short(), paper_order_text(*m)))
        .collect();
    let _ = writeln!(
        md,
        "One parameter at a time over its literature range, every other at its default, with \
         fixed models. Each value is the condition's mean (over operators, then model sets). ✓ marks \
         a metric whose simulated ordering of (a), (b), (c) is the paper's ({}); ✗ one where it is \
         not. **bold**: the centre of the range. For the stylus scale (`env.` keys) that is the \
         scenario's value, the one the tables above ran with; for a trait drawn per operator \
         (`haptic.` keys) every operator is pinned at it, while the tables above ran with each \
         operator's own draw. The centre rows of the drawn traits differ only in which one trait \
         is pinned, so their spread bounds what this section resolves: a difference smaller than \
         it is within the runs' own noise.\n",
        orders.join(", ")
    );
    for (name, list) in by_parameter(points) {
        let first = list[0];
        let unit = if first.unit.is_empty() {
            String::new()
        } else {
            format!(" ({})", first.unit)
        };
        let _ = writeln!(md, "### {name}{unit}\n\nRange from: {}.\n", first.source);
        let conds: Vec<Condition> = Condition::ALL
            .into_iter()
            .filter(|c| list.iter().any(|p| p.conditions.contains_key(c.name())))
            .collect();
        let mut header = String::from("| value |");
        let mut rule = String::from("|---:|");
        for m in Metric::PAPER {
            for c in &conds {
                let _ = write!(header, " {} ({c}) |", m.short());
                rule.push_str("---:|");
            }
            let _ = write!(header, " {} order |", m.short());
            rule.push_str(":---:|");
        }
        let _ = writeln!(md, "{header}\n{rule}");
        for p in list {
            let value = if p.is_default {
                format!("**{}**", significant(p.value))
            } else {
                significant(p.value)
            };
            let mut row = format!("| {value} |");
            for m in Metric::PAPER {
                for c in &conds {
                    let v = p
                        .conditions
                        .get(c.name())
                        .and_then(|ms| ms.get(&m))
                        .map_or("—".into(), |v| {
                            super::markdown::fmt_value(v * m.scale(), m.unit())
                        });
                    let _ = write!(row, " {v} |");
                }
                let mark = match p.paper_ordering.get(&m) {
                    Some(true) => "✓",
                    Some(false) => "✗",
                    None => "—",
                };
                let _ = write!(row, " {mark} |");
            }
            let _ = writeln!(md, "{row}");
        }
        md.push('\n');
    }
    if has_figure {
        let _ = writeln!(
            md,
            "![Sensitivity of time, P_c and P_s to each parameter]({FIGURE_FILE})\n\n\
             Sensitivity: per parameter (rows) the mean task completion time, P_c and P_s \
             (columns) of each condition against the parameter's value; grey line: the default; \
             ▲ at the top of a panel: the paper's ordering of (a), (b), (c) holds at that value.\n"
        );
    }
}

/// `v` with four significant digits and no trailing zeros (273.8612… → 273.9, 0.0550 → 0.055).
fn significant(v: f64) -> String {
    if v == 0.0 || !v.is_finite() {
        return format!("{v}");
    }
    let decimals = super::markdown::decimals_for(v, 4);
    let s = format!("{v:.decimals$}");
    if s.contains('.') {
        s.trim_end_matches('0').trim_end_matches('.').to_string()
    } else {
        s
    }
}

#[cfg(test)]
mod tests {
    use super::significant;

    #[test]
    fn values_print_with_four_significant_digits() {
        assert_eq!(significant(273.861_278_752_583_1), "273.9");
        assert_eq!(significant(0.055), "0.055");
        assert_eq!(significant(0.175), "0.175");
        assert_eq!(significant(3.5), "3.5");
        assert_eq!(significant(150.0), "150");
        assert_eq!(significant(0.123_456), "0.1235");
        assert_eq!(significant(0.0), "0");
    }
}
