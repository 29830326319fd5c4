//! The experiment runner: a scenario in, a report folder out. `microassist bench` and the main job
//! are thin callers of [`run_scenario`]; each step is its own function so a test (or another
//! driver) can call it without the binary:
//!
//! 1. [`plan::plan`] — the scenario's tasks as envs task specs (seeds derived per task), the
//!    operator profiles checked, the traced (Fig. 10) and recorded tasks chosen; refuses a bad
//!    output folder or recording request before anything runs.
//! 2. [`models::load_models`] — the model sets: a directory, seeded synthetic weights, or expert
//!    demonstrations recorded with envs and trained with training.
//! 3. [`run::run_tasks`] — every task on all cores through envs' one batch runner, each
//!    recorded task logged into the rerun recording as it ends; then the expert's Fig. 10 task
//!    and training's Fig. 8 rollout ([`run::run_figures`]), and the reference operators of "The
//!    controller alone" ([`reference::run_reference`]: the ideal follower and the expert with the
//!    assistance on, on tasks of their own).
//! 4. [`collect::collect`] — the report's data: task records, figures, timing, provenance;
//!    then [`sensitivity::run_sensitivity`] — the parameters that act only under assistance, one
//!    at a time over their literature ranges.
//! 5. [`write::write_outputs`] — `report.md`/`report.json`/`tasks.csv`/figures, the recording,
//!    and the models and demonstrations trained here.
//!
//! Results depend only on the scenario (and the models): the thread count changes nothing.

pub mod collect;
pub mod models;
pub mod plan;
pub mod reference;
pub mod run;
pub mod sensitivity;
pub mod sequential;
pub mod write;

use std::path::{Path, PathBuf};
use std::time::Instant;

use crate::scenario::{Scenario, ScenarioError};
#[cfg(feature = "recording")]
use microassist_io::recording::RecordingError;
use microassist_report::{ReportError, WrittenFile};

pub use models::{LoadedModels, ModelChoice};
pub use plan::{Plan, RrdRequest, RrdTasks};

/// Anything that stops a run.
#[derive(Debug, thiserror::Error)]
pub enum RunError {
    /// The scenario is not valid, or names an operator the profiles do not have.
    #[error(transparent)]
    Scenario(#[from] ScenarioError),
    /// A request the runner refuses before doing any work (output folder, recording, task list).
    #[error("{0}")]
    Refused(String),
    /// The gym layer refused a task or failed while running it.
    #[error("{context}: {source}")]
    Env {
        /// Which task or step.
        context: String,
        /// The error.
        source: microassist_envs::EnvError,
    },
    /// Loading, building or hashing models failed.
    #[error("{context}: {source}")]
    Policy {
        /// Which models.
        context: String,
        /// The error.
        source: microassist_policies::PolicyError,
    },
    /// Recording demonstrations or training failed.
    #[error("{context}: {source}")]
    Training {
        /// Which step.
        context: String,
        /// The error.
        source: microassist_training::TrainingError,
    },
    /// The report could not be written.
    #[error("writing the report: {0}")]
    Report(#[from] ReportError),
    /// The rerun recording could not be made or written.
    #[cfg(feature = "recording")]
    #[error("rerun recording: {0}")]
    Recording(#[from] RecordingError),
    /// A file or folder could not be read or written.
    #[error("{}: {source}", path.display())]
    Io {
        /// The path.
        path: PathBuf,
        /// The OS error.
        source: std::io::Error,
    },
}

impl RunError {
    pub(crate) fn env(context: impl Into<String>, source: microassist_envs::EnvError) -> Self {
        Self::Env {
            context: context.into(),
            source,
        }
    }

    pub(crate) fn policy(
        context: impl Into<String>,
        source: microassist_policies::PolicyError,
    ) -> Self {
        Self::Policy {
            context: context.into(),
            source,
        }
    }

    pub(crate) fn training(
        context: impl Into<String>,
        source: microassist_training::TrainingError,
    ) -> Self {
        Self::Training {
            context: context.into(),
            source,
        }
    }

    pub(crate) fn io(path: &Path, source: std::io::Error) -> Self {
        Self::Io {
            path: path.to_path_buf(),
            source,
        }
    }
}

/// Progress of the long steps, for a bar or a log; every method has a silent default.
pub trait Progress: Sync {
    /// A step with `total` units of work begins (`"expert demonstrations"`, `"tasks"`).
    fn begin(&self, _step: &str, _total: u64) {}
    /// One unit of the current step is done (called from worker threads).
    fn advance(&self) {}
    /// The current step is over.
    fn end(&self) {}
    /// Something the user should know that does not stop the run.
    fn warn(&self, _message: &str) {}
}

/// Progress that shows nothing.
pub struct Silent;

impl Progress for Silent {}

/// What a run asks for besides the scenario.
#[derive(Clone, Debug)]
pub struct RunOptions {
    /// The report folder: must not exist or be empty; nothing is overwritten.
    pub out: PathBuf,
    /// Models instead of the scenario's `[models]` source.
    pub models: Option<ModelChoice>,
    /// A rerun recording of chosen tasks.
    pub rrd: Option<RrdRequest>,
}

/// What a finished run wrote and how long it took.
#[derive(Clone, Debug)]
pub struct RunSummary {
    /// Every file or folder written, in order.
    pub written: Vec<WrittenFile>,
    /// Episodes run (tasks, the expert's trajectory task, the Fig. 8 rollout).
    pub episodes: usize,
    /// Simulated time of all of them, s.
    pub simulated_s: f64,
    /// Wall time from the start of the run, s.
    pub wall_s: f64,
}

/// Runs `scenario` into `options.out`: plan → models → tasks → figures → collect → write.
/// `start` is when the run began (the wall time in the report counts from it).
pub fn run_scenario(
    start: Instant,
    scenario: &Scenario,
    options: &RunOptions,
    progress: &dyn Progress,
) -> Result<RunSummary, RunError> {
    let mut plan = plan::plan(scenario, &options.out, options.rrd.as_ref())?;
    let models = if plan.needs_models() {
        models::load_models(scenario, options.models.as_ref(), progress)?
    } else {
        Vec::new()
    };
    let recording = write::open_recording(scenario, options.rrd.as_ref())?;
    // The sensitivity section runs over the first round's tasks (a sequential run's later rounds
    // would multiply its cost without changing what it compares).
    let first_plan = plan.clone();
    let (tasks, precision) =
        sequential::run_sequential(&mut plan, &models, recording.as_ref(), progress)?;
    let in_first: Vec<bool> = tasks
        .iter()
        .map(|d| d.task < first_plan.tasks.len())
        .collect();
    let figures = run::run_figures(&plan, models.first(), recording.as_ref(), progress)?;
    let reference = reference::run_reference(&plan, &models, progress)?;
    let mut data = collect::collect(&plan, &models, tasks, figures, start)?;
    if let Some(r) = &reference {
        data.timing.episodes += r.records.len();
        data.timing.simulated_s += r
            .records
            .iter()
            .map(|t| t.metrics.completion_time_s)
            .sum::<f64>();
    }
    data.controller_alone = reference;
    data.precision = precision;
    let unassisted: Vec<_> = data
        .tasks
        .iter()
        .zip(&in_first)
        .filter(|(t, first)| **first && !t.condition.needs_models())
        .map(|(t, _)| t.clone())
        .collect();
    data.sensitivity = sensitivity::run_sensitivity(&first_plan, &models, &unassisted, progress)?;
    // Each point's own runs (its unassisted records are the main run's, counted already).
    data.timing.episodes += data
        .sensitivity
        .iter()
        .map(|r| r.tasks.len() - unassisted.len())
        .sum::<usize>();
    // A task's simulated time is its completion time (the time limit when not completed).
    data.timing.simulated_s += data
        .sensitivity
        .iter()
        .flat_map(|r| &r.tasks[unassisted.len()..])
        .map(|t| t.metrics.completion_time_s)
        .sum::<f64>();
    data.timing.wall_s = start.elapsed().as_secs_f64();
    let written = write::write_outputs(&options.out, &data, &models, recording, options)?;
    Ok(RunSummary {
        written,
        episodes: data.timing.episodes,
        simulated_s: data.timing.simulated_s,
        wall_s: start.elapsed().as_secs_f64(),
    })
}
