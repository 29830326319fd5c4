//! The one-at-a-time sensitivity runs: every parameter that acts only under assistance (envs'
//! [`assistance_sensitivity`]: how the hand yields to the force and feels it, the stylus scale)
//! pinned at the low end, the centre and the high end of its literature range, the plan's
//! assisted tasks run against the first model set at each point. Condition (a) does not depend on
//! any of them, so its tasks from the main run stand beside every point.

use microassist_envs::operator::{SensitivityParameter, assistance_sensitivity};
use microassist_envs::{Detail, TaskSetup, TaskSpec, run_batch};

use super::plan::Plan;
use super::{LoadedModels, Progress, RunError};
use microassist_report::{SensitivityRun, TaskRecord};

/// One point: a parameter and the value it is pinned at.
struct Point {
    parameter: SensitivityParameter,
    value: f64,
    is_default: bool,
}

fn points() -> Vec<Point> {
    assistance_sensitivity()
        .into_iter()
        .flat_map(|p| {
            [(p.low, false), (p.default, true), (p.high, false)].map(|(value, is_default)| Point {
                parameter: p,
                value,
                is_default,
            })
        })
        .collect()
}

/// Runs every point over the plan's assisted tasks with the first model set; `unassisted` are
/// the main run's records of the conditions without models, added to every point. Empty when the
/// scenario turns the section off or has no assisted condition.
pub fn run_sensitivity(
    plan: &Plan,
    models: &[LoadedModels],
    unassisted: &[TaskRecord],
    progress: &dyn Progress,
) -> Result<Vec<SensitivityRun>, RunError> {
    let Some(first) = models.first() else {
        return Ok(Vec::new());
    };
    if !plan.scenario.spec.sensitivity {
        return Ok(Vec::new());
    }
    let assisted: Vec<usize> = (0..plan.tasks.len())
        .filter(|&i| plan.tasks[i].condition.needs_models())
        .collect();
    let points = points();
    let mut specs: Vec<TaskSpec> = Vec::with_capacity(points.len() * assisted.len());
    let mut owner: Vec<(usize, usize)> = Vec::with_capacity(specs.capacity());
    for (p, point) in points.iter().enumerate() {
        for &i in &assisted {
            let mut spec = plan.specs[i].clone();
            (point.parameter.apply)(&mut spec, point.value);
            specs.push(spec);
            owner.push((p, i));
        }
    }
    let params = &plan.scenario.spec.assistance;
    progress.begin("sensitivity tasks", specs.len() as u64);
    let results = run_batch(
        &specs,
        |k, _| {
            let task = &plan.tasks[owner[k].1];
            Ok::<_, RunError>(TaskSetup {
                controller: task
                    .condition
                    .controller(Some(&first.set), params)
                    .map_err(|e| RunError::env(format!("sensitivity task {}", task.index), e))?,
                detail: Detail::Samples,
            })
        },
        |k, result| {
            let (p, i) = owner[k];
            let task = &plan.tasks[i];
            let point = &points[p];
            let outcome = result.map_err(|e| {
                RunError::env(
                    format!(
                        "sensitivity task {} with {} = {}",
                        task.index, point.parameter.key, point.value
                    ),
                    e,
                )
            })?;
            progress.advance();
            let mut record = TaskRecord::new(task, &outcome.metrics);
            record.training_seed = first.training_seed;
            Ok(record)
        },
    );
    progress.end();
    let mut runs: Vec<SensitivityRun> = points
        .iter()
        .map(|point| SensitivityRun {
            parameter: point.parameter.key.to_string(),
            unit: point.parameter.unit.to_string(),
            source: point.parameter.source.to_string(),
            value: point.value,
            is_default: point.is_default,
            tasks: unassisted.to_vec(),
        })
        .collect();
    for (k, result) in results.into_iter().enumerate() {
        runs[owner[k].0].tasks.push(result?);
    }
    Ok(runs)
}
