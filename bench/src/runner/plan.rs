//! Step 1: the scenario's tasks as envs task specs, with every check that can fail made before
//! any task runs.

use std::path::{Path, PathBuf};
use std::str::FromStr;

use microassist_envs::{
    DeviceKind, OperatorProfile, StartReading, TaskSpec, default_operators, find_operator,
    load_operators,
};

use super::RunError;
use crate::scenario::{PlannedTask, Scenario};
#[cfg(feature = "recording")]
use microassist_io::recording::refuse_existing;

/// Which tasks of a bench a rerun recording holds (`--rrd-tasks`).
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum RrdTasks {
    /// The Fig. 10 traced tasks (and the expert's trajectory task).
    Traced,
    /// Every task.
    All,
    /// These task indices (rows of tasks.csv).
    Indices(Vec<usize>),
}

impl FromStr for RrdTasks {
    type Err = String;

    /// Parses `traced`, `all` or a comma-separated list of task indices like `0,7,12`.
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s.trim() {
            "traced" => Ok(Self::Traced),
            "all" => Ok(Self::All),
            list => list
                .split(',')
                .map(|item| {
                    item.trim().parse::<usize>().map_err(|_| {
                        format!(
                            "`{}` is not a task index (expected traced, all or a list like \
                             0,7,12)",
                            item.trim()
                        )
                    })
                })
                .collect::<Result<Vec<_>, _>>()
                .map(Self::Indices),
        }
    }
}

/// A rerun recording a run writes (`--rrd`, or the main job's `recording.rrd`).
#[derive(Clone, Debug)]
pub struct RrdRequest {
    /// The file (must not exist).
    pub path: PathBuf,
    /// Which tasks.
    pub tasks: RrdTasks,
}

/// A scenario made runnable: its tasks, their specs, and which of them figures and the recording
/// need in full.
#[derive(Clone, Debug)]
pub struct Plan {
    /// The scenario.
    pub scenario: Scenario,
    /// The operator profiles the tasks draw from (the scenario's file, or the embedded ones).
    pub profiles: Vec<OperatorProfile>,
    /// The scenario's tasks, in plan order.
    pub tasks: Vec<PlannedTask>,
    /// The envs spec of each task, aligned with `tasks`.
    pub specs: Vec<TaskSpec>,
    /// Fig. 10: the first operator's first task in each condition (plan indices).
    pub traced: Vec<usize>,
    /// Whether each task goes into the rerun recording, aligned with `tasks`.
    pub recorded: Vec<bool>,
    /// Whether the recording also holds the expert's trajectory task.
    pub record_expert: bool,
}

impl Plan {
    /// Whether any condition needs trained models.
    pub fn needs_models(&self) -> bool {
        self.scenario
            .spec
            .conditions
            .iter()
            .any(|c| c.needs_models())
    }
}

/// Plans `scenario` for a run into `out`, with a recording if `rrd` asks for one. Refuses a
/// non-empty `out`, an existing recording file or a missing folder for it, task indices the plan
/// does not have, unknown operators and invalid task specs — all before anything runs.
pub fn plan(scenario: &Scenario, out: &Path, rrd: Option<&RrdRequest>) -> Result<Plan, RunError> {
    refuse_non_empty(out)?;
    let tasks = scenario.tasks();
    if let Some(r) = rrd {
        check_recording(r, out, tasks.len(), scenario.origin())?;
    }
    let profiles = match scenario.operators_file() {
        Some(p) => load_operators(&p).map_err(|e| RunError::env(p.display().to_string(), e))?,
        None => default_operators(),
    };
    let names: Vec<&str> = profiles.iter().map(|p| p.name.as_str()).collect();
    scenario.check_operators(&names)?;
    let origin = scenario.origin();
    let mut specs = Vec::with_capacity(tasks.len());
    for task in &tasks {
        let operator = find_operator(&profiles, &task.operator)
            .map_err(|e| RunError::env(origin.to_string(), e))?;
        let reading = scenario.spec.tasks.start_reading;
        let spec = task_spec(task, operator, task.condition.device(), reading);
        spec.validate(origin)
            .map_err(|e| RunError::env(format!("task {} of {origin}", task.index), e))?;
        specs.push(spec);
    }
    let first_operator = scenario.spec.operators.first();
    let traced: Vec<usize> = scenario
        .spec
        .conditions
        .iter()
        .filter_map(|c| {
            tasks
                .iter()
                .position(|t| t.condition == *c && Some(&t.operator) == first_operator)
        })
        .collect();
    let recorded = (0..tasks.len())
        .map(|i| match rrd.map(|r| &r.tasks) {
            None => false,
            Some(RrdTasks::All) => true,
            Some(RrdTasks::Traced) => traced.contains(&i),
            Some(RrdTasks::Indices(list)) => list.contains(&i),
        })
        .collect();
    Ok(Plan {
        scenario: scenario.clone(),
        profiles,
        tasks,
        specs,
        traced,
        recorded,
        record_expert: matches!(rrd.map(|r| &r.tasks), Some(RrdTasks::Traced)),
    })
}

/// The envs task of a planned task: `operator` on `device` from the task's start (its height
/// read as `reading` says), cell and seed.
pub fn task_spec(
    task: &PlannedTask,
    operator: OperatorProfile,
    device: DeviceKind,
    reading: StartReading,
) -> TaskSpec {
    let h = reading.height_above_top_um(task.initial_height_um, task.cell_diameter_um);
    let mut spec = TaskSpec {
        initial_offset_xy_um: task.initial_offset_xy_um,
        time_limit_s: task.time_limit_s,
        ..TaskSpec::new(operator, device, h, task.seed)
    };
    spec.sim.cell_diameter_um = task.cell_diameter_um;
    spec.sim.model = task.model;
    spec
}

/// Refuses an output folder that exists and is not empty (the report writer checks again).
pub fn refuse_non_empty(out: &Path) -> Result<(), RunError> {
    if microassist_core::output::is_occupied(out).map_err(|e| RunError::io(out, e))? {
        return Err(RunError::Refused(microassist_core::output::refusal(out)));
    }
    Ok(())
}

/// The recording's file must not exist and its folder must (or be the output folder, which the
/// report writer makes), so that it cannot fail after the tasks have run; its task indices must
/// be in the plan.
/// Without the `recording` feature, every recording request is refused.
#[cfg(feature = "recording")]
fn check_recording(r: &RrdRequest, out: &Path, n: usize, origin: &str) -> Result<(), RunError> {
    refuse_existing(&r.path)?;
    if let Some(dir) = r.path.parent().filter(|d| !d.as_os_str().is_empty())
        && dir != out
        && !dir.is_dir()
    {
        return Err(RunError::Refused(format!(
            "--rrd {}: folder {} does not exist",
            r.path.display(),
            dir.display()
        )));
    }
    if let RrdTasks::Indices(list) = &r.tasks
        && let Some(i) = list.iter().find(|&&i| i >= n)
    {
        return Err(RunError::Refused(format!(
            "--rrd-tasks: task {i} does not exist ({origin} has tasks 0–{})",
            n.saturating_sub(1)
        )));
    }
    Ok(())
}

#[cfg(not(feature = "recording"))]
fn check_recording(r: &RrdRequest, _out: &Path, _n: usize, _origin: &str) -> Result<(), RunError> {
    Err(no_recording_feature(r))
}

/// The refusal of a recording request by a build without the `recording` feature.
#[cfg(not(feature = "recording"))]
pub(crate) fn no_recording_feature(r: &RrdRequest) -> RunError {
    RunError::Refused(format!(
        "--rrd {}: this build of microassist-bench has no `recording` feature (rerun \
         recordings); rebuild with it turned on to record",
        r.path.display()
    ))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rrd_tasks_parse_names_and_lists_and_refuse_the_rest() {
        assert_eq!("traced".parse(), Ok(RrdTasks::Traced));
        assert_eq!(" all ".parse(), Ok(RrdTasks::All));
        assert_eq!("0, 7,12".parse(), Ok(RrdTasks::Indices(vec![0, 7, 12])));
        let e = "0,x".parse::<RrdTasks>().unwrap_err();
        assert!(e.contains("`x` is not a task index"), "{e}");
    }
}
