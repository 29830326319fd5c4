//! Step 3 for a scenario with `[precision]`: the plan's tasks, then rounds of more paired tasks
//! by the rule of [`crate::precision`], each round planned, run and appended to the plan.

use microassist_envs::find_operator;
use microassist_report::{PrecisionReport, TaskRecord};

use super::plan::{Plan, task_spec};
use super::run::{FinishedTask, SharedRecording, run_tasks};
use super::{LoadedModels, Progress, RunError};
use crate::precision::run_rounds;

/// The record of a finished task (as `collect` makes it).
fn record(plan: &Plan, models: &[LoadedModels], done: &FinishedTask) -> TaskRecord {
    let mut r = TaskRecord::new(&plan.tasks[done.task], &done.metrics);
    r.training_seed = done
        .model_set
        .and_then(|s| models.get(s))
        .and_then(|m| m.training_seed);
    r
}

/// Runs the plan's tasks and, with a `[precision]` table, the rounds after them; `plan` grows by
/// each round's tasks (not traced, not recorded). Returns every finished task (indices into the
/// grown plan) and, for a sequential run, how it ended.
pub fn run_sequential(
    plan: &mut Plan,
    models: &[LoadedModels],
    recording: Option<&SharedRecording>,
    progress: &dyn Progress,
) -> Result<(Vec<FinishedTask>, Option<PrecisionReport>), RunError> {
    let Some(section) = plan.scenario.spec.precision.clone() else {
        return Ok((run_tasks(plan, models, recording, progress)?, None));
    };
    let scenario = plan.scenario.clone();
    let initial = scenario.tasks_per_operator();
    let mut finished: Vec<FinishedTask> = Vec::new();
    let (_, report) = run_rounds(
        &section,
        initial,
        &scenario.spec.conditions,
        &scenario.spec.operators,
        |slots| -> Result<Vec<TaskRecord>, RunError> {
            let done = if slots.start == 0 {
                run_tasks(plan, models, recording, progress)?
            } else {
                let offset = plan.tasks.len();
                let mut round = plan.clone();
                round.tasks = scenario.tasks_in(slots);
                round.specs = Vec::with_capacity(round.tasks.len());
                for t in &round.tasks {
                    let operator = find_operator(&plan.profiles, &t.operator)
                        .map_err(|e| RunError::env(scenario.origin().to_string(), e))?;
                    let reading = scenario.spec.tasks.start_reading;
                    round
                        .specs
                        .push(task_spec(t, operator, t.condition.device(), reading));
                }
                round.traced = Vec::new();
                round.recorded = vec![false; round.tasks.len()];
                let done = run_tasks(&round, models, None, progress)?;
                for (i, mut t) in round.tasks.into_iter().enumerate() {
                    t.index = offset + i;
                    plan.tasks.push(t);
                    plan.specs.push(round.specs[i].clone());
                    plan.recorded.push(false);
                }
                done.into_iter()
                    .map(|mut d| {
                        d.task += offset;
                        d
                    })
                    .collect()
            };
            let records = done.iter().map(|d| record(plan, models, d)).collect();
            finished.extend(done);
            Ok(records)
        },
    )?;
    Ok((finished, Some(report)))
}
