//! One shard of `microassist bench`: the runner's steps on the shard's tasks only.
//!
//! Every shard loads (or trains, deterministically from the scenario's training seeds) the same
//! model sets, so a shard needs nothing but the scenario and the binary; the part records every
//! set's hashes and the merge refuses parts whose sets differ. The figures' extra episodes (the
//! expert's Fig. 10 task, the Fig. 8 rollout) and the Fig. 6 data belong to the shard of the first
//! traced task, so exactly one shard makes them, as the whole run would.

use std::path::Path;
use std::time::Instant;

use super::part::{
    BenchPart, PART_FORMAT, PART_VERSION, Part, PartBody, PartError, PartProvenance,
    PartTrajectory, write_part_dir,
};
use super::{Shard, build_sha256, task_key};
use crate::runner::plan::{self, Plan};
use crate::runner::run::{self, FigureRuns};
use crate::runner::{
    LoadedModels, Progress, RunError, RunOptions, RunSummary, collect, models, sensitivity, write,
};
use crate::scenario::Scenario;
use microassist_report::{ModelSetProvenance, Timing, write_tasks_csv};

/// The plan cut to the tasks in `shard` (plan order kept), with the plan indices it kept.
pub fn shard_plan(full: &Plan, shard: Shard) -> (Plan, Vec<usize>) {
    let seed = full.scenario.spec.seed;
    let mine: Vec<usize> = (0..full.tasks.len())
        .filter(|&i| shard.owns(&task_key(seed, &full.tasks[i])))
        .collect();
    // Traced tasks in the full plan's order (so the first traced task stays first if kept).
    let traced = full
        .traced
        .iter()
        .filter_map(|t| mine.iter().position(|i| i == t))
        .collect();
    let plan = Plan {
        scenario: full.scenario.clone(),
        profiles: full.profiles.clone(),
        tasks: mine.iter().map(|&i| full.tasks[i].clone()).collect(),
        specs: mine.iter().map(|&i| full.specs[i].clone()).collect(),
        traced,
        recorded: vec![false; mine.len()],
        record_expert: false,
    };
    (plan, mine)
}

/// Whether `shard` makes the figures' extra episodes: it has the first traced task (shard 0 when
/// nothing is traced).
pub fn owns_figures(full: &Plan, shard: Shard) -> bool {
    match full.traced.first() {
        Some(&t) => shard.owns(&task_key(full.scenario.spec.seed, &full.tasks[t])),
        None => shard.index == 0,
    }
}

/// The provenance of a part run against the model sets `models`.
pub fn provenance(scenario: &Scenario, models: Vec<ModelSetProvenance>) -> PartProvenance {
    PartProvenance {
        microassist_version: env!("CARGO_PKG_VERSION").to_string(),
        build_sha256: build_sha256().to_string(),
        scenario: scenario.spec.name.clone(),
        scenario_file: scenario.origin().to_string(),
        scenario_sha256: scenario.sha256(),
        scenario_source: scenario.source_text().to_string(),
        models,
        oocyte_model: scenario.spec.cell.model,
    }
}

fn part_error(e: PartError) -> RunError {
    match e {
        PartError::Io { path, source } => RunError::Io { path, source },
        PartError::Invalid { path, message } => {
            RunError::Refused(format!("{}: {message}", path.display()))
        }
    }
}

/// The Fig. 10 trajectories of a shard, each tagged with its task's plan index: `collect()`
/// puts the expert's first (in the figures' shard), then the traced tasks' in plan order.
fn tag_trajectories(
    trajectories: Vec<microassist_report::Trajectory>,
    sub: &Plan,
    mine: &[usize],
    owner: bool,
) -> Vec<PartTrajectory> {
    let mut traced_tasks: Vec<usize> = sub.traced.iter().map(|&p| mine[p]).collect();
    traced_tasks.sort_unstable();
    let expert = usize::from(owner && trajectories.len() > traced_tasks.len());
    trajectories
        .into_iter()
        .enumerate()
        .map(|(k, trajectory)| PartTrajectory {
            task: k.checked_sub(expert).map(|j| traced_tasks[j]),
            trajectory,
        })
        .collect()
}

/// Writes the shard's folder (`tasks.csv`, `part.json`, and in the figures' shard the models
/// trained here); returns the model folders written, under their final names.
fn write_shard(
    out: &Path,
    part: &Part,
    csv: Vec<u8>,
    owner: bool,
    models: &[LoadedModels],
) -> Result<Vec<microassist_report::WrittenFile>, RunError> {
    let mut written = Vec::new();
    write_part_dir(out, part, &[("tasks.csv", csv)], |tmp| {
        if owner {
            written = write::write_all_trained(tmp, models).map_err(|e| PartError::Invalid {
                path: tmp.to_path_buf(),
                message: e.to_string(),
            })?;
        }
        Ok(())
    })
    .map_err(part_error)?;
    // The trained models were written into the temporary folder, now renamed to `out`.
    Ok(written
        .into_iter()
        .map(|mut f| {
            if let Some(name) = f.path.file_name() {
                f.path = out.join(name);
            }
            f
        })
        .collect())
}

/// Runs shard `shard` of `scenario` into `options.out`: `tasks.csv`, `part.json` and, in the
/// figures' shard, the models and demonstrations trained here. A recording is refused (record
/// tasks with an unsharded run).
pub fn run_shard(
    start: Instant,
    scenario: &Scenario,
    options: &RunOptions,
    shard: Shard,
    progress: &dyn Progress,
) -> Result<RunSummary, RunError> {
    if options.rrd.is_some() {
        return Err(RunError::Refused(
            "--rrd is not available with --shard: record tasks in an unsharded run".into(),
        ));
    }
    if scenario.spec.precision.is_some() {
        // A sequential run decides its next round from all the tasks so far, which no shard has.
        return Err(RunError::Refused(format!(
            "{}: `[precision]` (a sequential run) is not available with --shard: run it \
             unsharded, or remove the table to shard a fixed-size run",
            scenario.origin()
        )));
    }
    let full = plan::plan(scenario, &options.out, None)?;
    let (sub, mine) = shard_plan(&full, shard);
    let owner = owns_figures(&full, shard);
    let models = if full.needs_models() {
        models::load_models(scenario, options.models.as_ref(), progress)?
    } else {
        Vec::new()
    };
    let tasks = run::run_tasks(&sub, &models, None, progress)?;
    let figures = if owner {
        run::run_figures(&sub, models.first(), None, progress)?
    } else {
        FigureRuns::default()
    };
    let figure_episodes = figures.episodes;
    let mut data = collect::collect(&sub, &models, tasks, figures, start)?;
    let trajectories = tag_trajectories(
        std::mem::take(&mut data.figures.trajectories),
        &sub,
        &mine,
        owner,
    );
    let runs = sensitivity::run_sensitivity(&sub, &models, &[], progress)?;
    let sensitivity_episodes: usize = runs.iter().map(|r| r.tasks.len()).sum();
    let sensitivity_s: f64 = runs
        .iter()
        .flat_map(|r| &r.tasks)
        .map(|t| t.metrics.completion_time_s)
        .sum();
    let body = BenchPart {
        planned: sub
            .tasks
            .iter()
            .map(|t| task_key(scenario.spec.seed, t))
            .collect(),
        owns_figures: owner,
        trajectories,
        gmm: if owner { data.figures.gmm.take() } else { None },
        lstm_rollout: data.figures.lstm_rollout.take(),
        sensitivity: runs,
        tasks: std::mem::take(&mut data.tasks),
    };
    let timing = Timing {
        episodes: body.tasks.len() + figure_episodes + sensitivity_episodes,
        wall_s: start.elapsed().as_secs_f64(),
        simulated_s: data.timing.simulated_s + sensitivity_s,
    };
    let csv_path = options.out.join("tasks.csv");
    let mut csv = Vec::new();
    write_tasks_csv(&mut csv, &csv_path, &body.tasks)?;
    let part = Part {
        format: PART_FORMAT.to_string(),
        format_version: PART_VERSION,
        shard,
        // The sets as collect hashed them (hashing every model file once).
        provenance: provenance(scenario, data.provenance.model_sets.clone()),
        timing: timing.clone(),
        body: PartBody::Bench(body),
    };
    let mut files = vec![
        microassist_report::WrittenFile {
            path: csv_path,
            what: format!("shard {shard}: one row per run"),
        },
        microassist_report::WrittenFile {
            path: options.out.join(super::part::PART_FILE),
            what: format!(
                "shard {shard}: {} of {} planned tasks, records and provenance for `merge`",
                mine.len(),
                full.tasks.len()
            ),
        },
    ];
    files.extend(write_shard(&options.out, &part, csv, owner, &models)?);
    Ok(RunSummary {
        written: files,
        episodes: timing.episodes,
        simulated_s: timing.simulated_s,
        wall_s: start.elapsed().as_secs_f64(),
    })
}
