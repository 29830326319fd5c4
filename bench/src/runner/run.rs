//! Step 3: every task of the plan on all cores (envs' batch runner), then the episodes the
//! figures need beyond the tasks: the expert's Fig. 10 trajectory and the LSTM-alone Fig. 8
//! rollout.

#[cfg(feature = "recording")]
use std::sync::Mutex;
#[cfg(feature = "recording")]
use std::time::Instant;

use microassist_envs::{
    Condition, Detail, DeviceKind, TaskMetrics, TaskOutcome, TaskSetup, TaskSpec, find_operator,
    run_batch, run_task,
};
use microassist_policies::AssistParams;
use microassist_policies::schema::DemoSample;
use microassist_training::rollout::{FIG8_SEED, Rollout, lstm_alone_rollout};

use super::plan::{Plan, task_spec};
use super::{LoadedModels, Progress, RunError};
use crate::scenario::PlannedTask;
#[cfg(feature = "recording")]
use microassist_io::recording::{Recording, task_prefix};

/// A rerun recording that tasks are logged into from worker threads as they end, with the time
/// spent recording (not waiting for the lock), to report its cost.
#[cfg(feature = "recording")]
pub struct SharedRecording {
    recording: Mutex<Recording>,
    spent_s: Mutex<f64>,
}

#[cfg(feature = "recording")]
impl SharedRecording {
    /// Wraps a new recording.
    pub fn new(recording: Recording) -> Self {
        Self {
            recording: Mutex::new(recording),
            spent_s: Mutex::new(0.0),
        }
    }

    /// Records `outcome` under the task's prefix (the plan index is added if two tasks would
    /// share one).
    pub fn record(
        &self,
        task: &PlannedTask,
        operator: &str,
        spec: &TaskSpec,
        outcome: &TaskOutcome,
        params: &AssistParams,
    ) -> Result<(), RunError> {
        let mut rec = self
            .recording
            .lock()
            .map_err(|_| RunError::Refused("the recording's lock was poisoned".into()))?;
        let t0 = Instant::now();
        let mut prefix = task_prefix(
            task.condition.name(),
            operator,
            task.initial_height_um,
            spec.seed,
        );
        if rec.tasks().any(|t| t == prefix) {
            prefix = format!("{prefix}_task{}", task.index);
        }
        rec.record_task(&prefix, spec, outcome, params)?;
        if let Ok(mut s) = self.spent_s.lock() {
            *s += t0.elapsed().as_secs_f64();
        }
        Ok(())
    }

    /// The recording, and the seconds spent recording into it so far.
    pub fn into_inner(self) -> Result<(Recording, f64), RunError> {
        let spent = self.spent_s.into_inner().unwrap_or(0.0);
        let rec = self
            .recording
            .into_inner()
            .map_err(|_| RunError::Refused("the recording's lock was poisoned".into()))?;
        Ok((rec, spent))
    }
}

/// Without the `recording` feature there is no recording: a run that asks for one is refused
/// before anything runs ([`super::plan::plan`]), so no value of this type exists.
#[cfg(not(feature = "recording"))]
pub enum SharedRecording {}

#[cfg(not(feature = "recording"))]
impl SharedRecording {
    /// Never called: no value exists.
    pub fn record(
        &self,
        _task: &PlannedTask,
        _operator: &str,
        _spec: &TaskSpec,
        _outcome: &TaskOutcome,
        _params: &AssistParams,
    ) -> Result<(), RunError> {
        match *self {}
    }
}

/// What a finished run of a task hands back: which task against which model set, its metrics,
/// and the samples only where a figure needs them.
#[derive(Clone, Debug)]
pub struct FinishedTask {
    /// The task (index into the plan).
    pub task: usize,
    /// The model set it ran against (index into the model sets); `None` without models.
    pub model_set: Option<usize>,
    /// The task's metrics.
    pub metrics: TaskMetrics,
    /// Its simulated duration, s.
    pub simulated_s: f64,
    /// Its samples, kept only for the traced (Fig. 10) tasks.
    pub samples: Option<Vec<DemoSample>>,
}

/// One run of a task: a task that uses models runs once against each model set, one that does
/// not (condition (a)) runs once.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
struct TaskRun {
    task: usize,
    model_set: Option<usize>,
}

/// The runs of the plan, in plan order, then model-set order.
fn task_runs(plan: &Plan, model_sets: usize) -> Vec<TaskRun> {
    plan.tasks
        .iter()
        .enumerate()
        .flat_map(|(task, t)| {
            let sets: Vec<Option<usize>> = if t.condition.needs_models() {
                (0..model_sets).map(Some).collect()
            } else {
                vec![None]
            };
            sets.into_iter()
                .map(move |model_set| TaskRun { task, model_set })
        })
        .collect()
}

/// Runs every task of the plan on all cores, each assisted task against every model set. The
/// recording and the traced (Fig. 10) samples take the first model set's run. A task that fails
/// stops the run with its setup named.
pub fn run_tasks(
    plan: &Plan,
    models: &[LoadedModels],
    recording: Option<&SharedRecording>,
    progress: &dyn Progress,
) -> Result<Vec<FinishedTask>, RunError> {
    let params = &plan.scenario.spec.assistance;
    let runs = task_runs(plan, models.len());
    let specs: Vec<TaskSpec> = runs.iter().map(|r| plan.specs[r.task].clone()).collect();
    // The run a figure or the recording shows of each task: its first.
    let first = |r: &TaskRun| r.model_set.unwrap_or(0) == 0;
    progress.begin("tasks", runs.len() as u64);
    let results = run_batch(
        &specs,
        |i, _| {
            let run = runs[i];
            let task = &plan.tasks[run.task];
            let set = run.model_set.and_then(|s| models.get(s)).map(|m| &m.set);
            Ok(TaskSetup {
                controller: task
                    .condition
                    .controller(set, params)
                    .map_err(|e| RunError::env(describe(task), e))?,
                detail: if plan.recorded[run.task] && first(&run) {
                    Detail::Scene
                } else {
                    Detail::Samples
                },
            })
        },
        |i, result| {
            let run = runs[i];
            let task = &plan.tasks[run.task];
            let outcome = result.map_err(|e| RunError::env(describe(task), e))?;
            if let (Some(rec), true) = (recording, plan.recorded[run.task] && first(&run)) {
                rec.record(task, &task.operator, &specs[i], &outcome, params)?;
            }
            progress.advance();
            let keep = plan.traced.contains(&run.task) && first(&run);
            Ok(FinishedTask {
                task: run.task,
                model_set: run.model_set,
                simulated_s: outcome.samples.last().map_or(0.0, |s| s.t_s),
                metrics: outcome.metrics,
                samples: keep.then_some(outcome.samples),
            })
        },
    );
    progress.end();
    results.into_iter().collect()
}

/// The episodes the figures need beyond the tasks.
#[derive(Clone, Debug, Default)]
pub struct FigureRuns {
    /// Fig. 10: the expert on the first traced task's start (condition (a), joystick).
    pub expert: Option<(PlannedTask, Vec<DemoSample>)>,
    /// Fig. 8: the (c) LSTM alone driving the pipette after the expert's approach.
    pub rollout: Option<Rollout>,
    /// Episodes run here.
    pub episodes: usize,
    /// Their simulated time, s.
    pub simulated_s: f64,
}

/// Runs the expert's Fig. 10 task (when the profiles have an expert) and training's Fig. 8
/// rollout (of the first model set, when there are models; a failed rollout is a warning, the report says it is
/// missing).
pub fn run_figures(
    plan: &Plan,
    models: Option<&LoadedModels>,
    recording: Option<&SharedRecording>,
    progress: &dyn Progress,
) -> Result<FigureRuns, RunError> {
    let mut runs = FigureRuns::default();
    if let (Some(&first), Ok(expert)) =
        (plan.traced.first(), find_operator(&plan.profiles, "expert"))
    {
        let task = &plan.tasks[first];
        let reading = plan.scenario.spec.tasks.start_reading;
        let spec = task_spec(task, expert, DeviceKind::Joystick, reading);
        let record = recording.is_some() && plan.record_expert;
        let detail = if record {
            Detail::Scene
        } else {
            Detail::Samples
        };
        let out = run_task(&spec, None, detail)
            .map_err(|e| RunError::env("the expert's trajectory task (Fig. 10)", e))?;
        if let (Some(rec), true) = (recording, record) {
            let expert_task = PlannedTask {
                condition: Condition::A,
                ..task.clone()
            };
            rec.record(
                &expert_task,
                "expert",
                &spec,
                &out,
                &plan.scenario.spec.assistance,
            )?;
        }
        runs.episodes += 1;
        runs.simulated_s += out.samples.last().map_or(0.0, |s| s.t_s);
        runs.expert = Some((task.clone(), out.samples));
    }
    if let Some(m) = models {
        match lstm_alone_rollout(&m.set, FIG8_SEED) {
            Ok(r) => {
                runs.episodes += 1;
                runs.simulated_s += r.steps.last().map_or(0.0, |s| s.t_s);
                runs.rollout = Some(r);
            }
            Err(e) => progress.warn(&format!("no Fig. 8 (the LSTM-alone rollout failed: {e})")),
        }
    }
    Ok(runs)
}

/// A task's setup in words, for errors.
fn describe(task: &PlannedTask) -> String {
    format!(
        "task {} ({} condition {}, from {:+} µm, seed {})",
        task.index, task.operator, task.condition, task.initial_height_um, task.seed
    )
}
