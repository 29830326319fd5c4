//! `microassist bench`: run every task of a scenario on all cores and write the report
//! (`tasks.csv`, `report.json`, `report.md`, figures) into a fresh folder.
//!
//! Models come from `--models DIR` (a models directory), `--models synthetic` (seeded untrained
//! weights, for plumbing checks only) or, without `--models`, from the scenario's `[models]`
//! table; `source = "train"` records the expert demonstrations and trains on them first (the
//! `demo` + `train` pipeline, seeded from the scenario), which also gives Fig. 6 its data.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::{Context, bail};
use clap::Args;
use indicatif::{ProgressBar, ProgressStyle};
use microassist::recording::{Recording, refuse_existing, task_prefix};
use microassist::report::{
    BenchData, Figures, GmmFigure, Provenance, Rollout, TaskRecord, Timing, Trajectory,
    write_report,
};
use microassist::scenario::{ModelSource, PlannedTask, Scenario};
use microassist_envs::{
    DemoOptions, DeviceKind, OperatorProfile, TaskOutcome, TaskSpec, default_operators,
    find_operator, load_operators, run_task, run_task_recorded,
};
use microassist_policies::schema::DemoSample;
use microassist_policies::{
    AssistParams, GMM_FILE, LSTM_ABSOLUTE_FILE, LSTM_FILE, ModelSet, synthetic_models,
};
use microassist_training::dataset::{Demonstration, write_demo};
use microassist_training::pipeline::{TrainConfig, TrainingReport, train_models};
use microassist_training::record::{RecordOptions, record_expert_set};
use microassist_training::rollout::lstm_alone_rollout;
use rayon::prelude::*;
use std::sync::Mutex;

/// Arguments of `microassist bench`.
#[derive(Args, Debug)]
pub struct BenchArgs {
    /// Scenario file (`scenarios/*.toml`; schema in scenarios/README.md).
    #[arg(long)]
    pub scenario: PathBuf,
    /// Models directory (gmm.json, lstm.json, lstm_absolute.json), or `synthetic` for seeded
    /// untrained models (plumbing only). Default: the scenario's `[models]` source.
    #[arg(long)]
    pub models: Option<String>,
    /// Output folder; must not exist or be empty. Nothing is overwritten.
    #[arg(long)]
    pub out: PathBuf,
    /// No progress bar.
    #[arg(long)]
    pub quiet: bool,
    /// Also write a rerun recording of chosen tasks to FILE (must not exist; checked before any
    /// task runs): each task's 3D scene, assistance display, timelines of α, ‖d‖, ‖F‖ and contact
    /// events under `tasks/<condition>_<operator>_<height>um_seed<seed>/`. View it with
    /// `pip install rerun-sdk==0.36.3` and `rerun FILE`.
    #[arg(long, value_name = "FILE")]
    pub rrd: Option<PathBuf>,
    /// Which tasks --rrd records: `traced` (the Fig. 10 tasks: the first operator's first task in
    /// each condition, plus the expert on the same start), `all`, or a comma-separated list of
    /// task indices (0-based rows of tasks.csv), e.g. `0,7,12`.
    #[arg(long, value_name = "LIST", default_value = "traced", requires = "rrd")]
    pub rrd_tasks: String,
}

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

impl RrdTasks {
    /// Parses `traced`, `all` or `0,7,12`.
    pub fn parse(s: &str) -> anyhow::Result<Self> {
        match s.trim() {
            "traced" => Ok(Self::Traced),
            "all" => Ok(Self::All),
            list => {
                let mut v = Vec::new();
                for item in list.split(',') {
                    let item = item.trim();
                    v.push(item.parse::<usize>().with_context(|| {
                        format!(
                            "--rrd-tasks: `{item}` is not a task index (expected traced, all or \
                             a list like 0,7,12)"
                        )
                    })?);
                }
                Ok(Self::Indices(v))
            }
        }
    }
}

/// A rerun recording a bench writes (`--rrd`, or the main job's `recording.rrd`).
#[derive(Clone, Debug)]
pub struct RrdRequest {
    /// The file (must not exist).
    pub path: PathBuf,
    /// Which tasks.
    pub tasks: RrdTasks,
}

/// Models and where they came from.
struct LoadedModels {
    set: ModelSet,
    /// When trained here: the expert demonstrations and the training report, kept beside the
    /// report (`demos/`, `models/training-report.json`) so the run can be redone step by step.
    trained: Option<(Vec<Demonstration>, TrainingReport)>,
}

/// What a finished task hands back: its metrics, and the samples only where a figure needs them.
struct Finished {
    metrics: microassist_envs::TaskMetrics,
    simulated_s: f64,
    samples: Option<Vec<DemoSample>>,
}

/// Records `outcome` into `rec` under the task's prefix (the index is added if two tasks would
/// share one), adding the time it took (not the wait for the lock) to `spent_s`.
fn record_into(
    rec: &Mutex<Recording>,
    spent_s: &Mutex<f64>,
    task: &PlannedTask,
    operator: &str,
    spec: &TaskSpec,
    outcome: &TaskOutcome,
    params: &AssistParams,
) -> anyhow::Result<()> {
    let mut rec = rec
        .lock()
        .map_err(|_| anyhow::anyhow!("the recording's lock was poisoned by a failed task"))?;
    let t0 = Instant::now();
    let mut prefix = task_prefix(
        task.condition.name(),
        operator,
        task.initial_height_um,
        spec.seed,
    );
    if rec.tasks().contains(&prefix) {
        prefix = format!("{prefix}_task{}", task.index);
    }
    rec.record_task(&prefix, spec, outcome, params)?;
    if let Ok(mut s) = spent_s.lock() {
        *s += t0.elapsed().as_secs_f64();
    }
    Ok(())
}

/// Runs the command.
pub fn run(args: BenchArgs) -> anyhow::Result<()> {
    let start = Instant::now();
    refuse_non_empty(&args.out)?;
    let rrd = match &args.rrd {
        Some(path) => Some(RrdRequest {
            path: path.clone(),
            tasks: RrdTasks::parse(&args.rrd_tasks)?,
        }),
        None => None,
    };
    let scenario = Scenario::load(&args.scenario)
        .with_context(|| format!("loading scenario {}", args.scenario.display()))?;
    run_scenario(
        start,
        &scenario,
        args.models.as_deref(),
        &args.out,
        args.quiet,
        rrd.as_ref(),
    )
}

/// Runs a loaded scenario into `out` (refused if it exists and is not empty), with a rerun
/// recording of chosen tasks if `rrd` asks for one. The main job calls this with the embedded
/// `scenarios/paper.toml`.
pub fn run_scenario(
    start: Instant,
    scenario: &Scenario,
    models_arg: Option<&str>,
    out: &Path,
    quiet: bool,
    rrd: Option<&RrdRequest>,
) -> anyhow::Result<()> {
    refuse_non_empty(out)?;
    if let Some(r) = rrd {
        refuse_existing(&r.path)?;
        // Its folder must exist (or be the output folder, made by the report writer), so that
        // the recording cannot fail after all the tasks have run.
        if let Some(dir) = r.path.parent().filter(|d| !d.as_os_str().is_empty())
            && dir != out
            && !dir.is_dir()
        {
            bail!(
                "--rrd {}: folder {} does not exist",
                r.path.display(),
                dir.display()
            );
        }
        if let RrdTasks::Indices(list) = &r.tasks {
            let n = scenario.tasks().len();
            if let Some(i) = list.iter().find(|&&i| i >= n) {
                bail!(
                    "--rrd-tasks: task {i} does not exist ({} has tasks 0–{})",
                    scenario.origin(),
                    n.saturating_sub(1)
                );
            }
        }
    }
    let profiles = match scenario.operators_file() {
        Some(p) => load_operators(&p).with_context(|| format!("loading {}", p.display()))?,
        None => default_operators(),
    };
    let names: Vec<&str> = profiles.iter().map(|p| p.name.as_str()).collect();
    scenario.check_operators(&names)?;

    let needs_models = scenario
        .spec
        .conditions
        .iter()
        .any(|c| microassist_envs::Condition::from(*c).needs_models());
    let models = if needs_models {
        Some(load_models(scenario, models_arg)?)
    } else {
        None
    };
    let a = &scenario.spec.assistance;
    let params = AssistParams {
        d1_um: a.d1_um,
        d2_um: a.d2_um,
        beta: a.beta,
        f_max_n: a.f_max_n,
        d3_um: a.d3_um,
    };
    params
        .validate()
        .with_context(|| format!("{}: [assistance]", scenario.origin()))?;

    let plan = scenario.tasks();
    let origin = scenario.origin().to_string();
    let mut specs = Vec::with_capacity(plan.len());
    for task in &plan {
        let operator = find_operator(&profiles, &task.operator)?;
        let spec = task_spec(task, operator);
        spec.validate(&origin)
            .with_context(|| format!("task {} of {origin}", task.index))?;
        specs.push(spec);
    }
    // Fig. 10: the first operator's first task in each condition, plus the expert on the same
    // start (condition (a), joystick) when the profiles have one.
    let traced: Vec<usize> = scenario
        .spec
        .conditions
        .iter()
        .filter_map(|c| {
            plan.iter().position(|t| {
                t.condition == *c && Some(&t.operator) == scenario.spec.operators.first()
            })
        })
        .collect();
    // Tasks the rerun recording holds (checked before anything runs).
    let recorded: Vec<bool> = match rrd.map(|r| &r.tasks) {
        None => vec![false; plan.len()],
        Some(RrdTasks::All) => vec![true; plan.len()],
        Some(RrdTasks::Traced) => (0..plan.len()).map(|i| traced.contains(&i)).collect(),
        // Indices were checked against the plan above.
        Some(RrdTasks::Indices(list)) => (0..plan.len()).map(|i| list.contains(&i)).collect(),
    };
    let recording = match rrd {
        Some(r) => Some(Mutex::new(Recording::new(&format!(
            "bench {} → {}",
            scenario.spec.name,
            r.path.display()
        ))?)),
        None => None,
    };
    // Time spent writing the recording (inside the tasks and after them), to report its cost.
    let record_s = Mutex::new(0.0f64);

    let bar = if quiet {
        ProgressBar::hidden()
    } else {
        let b = ProgressBar::new(plan.len() as u64);
        b.set_style(
            ProgressStyle::with_template(
                "{spinner} [{elapsed_precise}] {bar:40} {pos}/{len} tasks (eta {eta})",
            )
            .unwrap_or_else(|_| ProgressStyle::default_bar()),
        );
        b
    };
    // The same work as envs' `run_batch` (one independent, seeded task per spec, so the results
    // do not depend on the thread count), inlined to tick the bar as each task ends.
    let results: Vec<anyhow::Result<Finished>> = specs
        .par_iter()
        .enumerate()
        .map(|(i, spec)| {
            let condition = microassist_envs::Condition::from(plan[i].condition);
            let mut controller = condition.controller(models.as_ref().map(|m| &m.set), &params)?;
            let out = match (controller.as_mut(), recorded[i]) {
                (Some(c), true) => run_task_recorded(spec, Some(c.as_mut()))?,
                (None, true) => run_task_recorded(spec, None)?,
                (Some(c), false) => run_task(spec, Some(c.as_mut()))?,
                (None, false) => run_task(spec, None)?,
            };
            if let (Some(rec), true) = (recording.as_ref(), recorded[i]) {
                let task = &plan[i];
                record_into(rec, &record_s, task, &task.operator, spec, &out, &params)?;
            }
            bar.inc(1);
            Ok(finish(out, traced.contains(&i)))
        })
        .collect();
    bar.finish_and_clear();

    let mut records = Vec::with_capacity(plan.len());
    let mut simulated_s = 0.0;
    let mut trajectories = Vec::new();
    for (task, result) in plan.iter().zip(results) {
        let done = result.with_context(|| {
            format!(
                "task {} ({} condition {}, from {:+} µm, seed {})",
                task.index,
                task.operator,
                task.condition.name(),
                task.initial_height_um,
                task.seed
            )
        })?;
        simulated_s += done.simulated_s;
        records.push(TaskRecord::new(task, &done.metrics));
        if let Some(samples) = done.samples {
            trajectories.push(Trajectory {
                label: format!("novice {} ({})", task.operator, task.condition.name()),
                condition: Some(task.condition),
                cell_diameter_um: task.cell_diameter_um,
                points_um: relative_tip(&samples),
            });
        }
    }
    let mut episodes = plan.len();
    if let (Some(&first), Ok(expert)) = (traced.first(), find_operator(&profiles, "expert")) {
        let task = &plan[first];
        let spec = TaskSpec {
            device: DeviceKind::Joystick,
            ..task_spec(task, expert)
        };
        let record_expert = matches!(rrd.map(|r| &r.tasks), Some(RrdTasks::Traced));
        let out = if record_expert {
            run_task_recorded(&spec, None)
        } else {
            run_task(&spec, None)
        }
        .context("the expert's trajectory task (Fig. 10)")?;
        if let (Some(rec), true) = (recording.as_ref(), record_expert) {
            let expert_task = PlannedTask {
                condition: microassist::scenario::Condition::A,
                ..task.clone()
            };
            record_into(rec, &record_s, &expert_task, "expert", &spec, &out, &params)?;
        }
        episodes += 1;
        simulated_s += out.samples.last().map_or(0.0, |s| s.t_s);
        trajectories.insert(
            0,
            Trajectory {
                label: "expert (a)".into(),
                condition: None,
                cell_diameter_um: task.cell_diameter_um,
                points_um: relative_tip(&out.samples),
            },
        );
    }

    // Fig. 8: the (c) LSTM alone driving the pipette in the direct env after the expert's
    // approach (training's behaviour-3 rollout, the same function its test checks).
    let lstm_rollout = match models.as_ref() {
        Some(m) => match lstm_alone_rollout(&m.set, microassist_training::rollout::FIG8_SEED) {
            Ok(r) => {
                episodes += 1;
                simulated_s += r.steps.last().map_or(0.0, |s| s.t_s);
                Some(fig8_data(&r))
            }
            Err(e) => {
                eprintln!("warning: no Fig. 8 (the LSTM-alone rollout failed: {e})");
                None
            }
        },
        None => None,
    };

    let data = BenchData {
        conditions: scenario.spec.conditions.clone(),
        operators: scenario.spec.operators.clone(),
        tasks: records,
        timing: Timing {
            episodes,
            wall_s: start.elapsed().as_secs_f64(),
            simulated_s,
        },
        provenance: Provenance {
            seed: scenario.spec.seed,
            scenario: scenario.spec.name.clone(),
            scenario_file: scenario.origin().to_string(),
            scenario_sha256: scenario.sha256(),
            version: env!("CARGO_PKG_VERSION").to_string(),
            models_sha256: match models.as_ref() {
                Some(m) => value_hashes(&m.set)?,
                None => BTreeMap::new(),
            },
        },
        // Fig. 6 needs the training data (only when the models are trained here); report.md
        // states what is not drawn.
        figures: Figures {
            trajectories,
            gmm: models.as_ref().and_then(LoadedModels::gmm_figure),
            lstm_rollout,
        },
    };
    let written = write_report(out, &data)
        .with_context(|| format!("writing the report into {}", out.display()))?;
    for f in &written {
        eprintln!("  {} ({})", f.path.display(), f.what);
    }
    if let (Some(r), Some(rec)) = (rrd, recording) {
        let t0 = Instant::now();
        let rec = rec
            .into_inner()
            .map_err(|_| anyhow::anyhow!("the recording's lock was poisoned by a failed task"))?;
        let n = rec.tasks().len();
        let bytes = rec.save(&r.path)?;
        let secs = t0.elapsed().as_secs_f64() + record_s.lock().map_or(0.0, |s| *s);
        eprintln!(
            "  {} (rerun recording of {n} tasks, {:.1} MB, {:.2} s to record; view with `rerun {}`)",
            r.path.display(),
            bytes as f64 / 1e6,
            secs,
            r.path.display()
        );
    }
    // Models trained here are kept next to the report with their training report and the
    // demonstrations they were trained on, so the run can be redone step by step (`train
    // --demos R/demos`, `bench --models R/models`).
    if let Some((m, (demos, report))) = models
        .as_ref()
        .and_then(|m| m.trained.as_ref().map(|t| (m, t)))
    {
        let dir = out.join("models");
        m.set
            .save(&dir)
            .with_context(|| format!("writing the trained models to {}", dir.display()))?;
        let report_path = dir.join("training-report.json");
        let json =
            serde_json::to_string_pretty(report).context("serialising the training report")?;
        std::fs::write(&report_path, json + "\n")
            .with_context(|| format!("writing {}", report_path.display()))?;
        eprintln!(
            "  {} (the trained models and training-report.json)",
            dir.display()
        );
        let demo_dir = out.join("demos");
        std::fs::create_dir(&demo_dir)
            .with_context(|| format!("creating {}", demo_dir.display()))?;
        for d in demos {
            write_demo(&demo_dir, d).with_context(|| format!("writing {}", d.name))?;
        }
        eprintln!(
            "  {} ({} expert demonstrations the models were trained on)",
            demo_dir.display(),
            demos.len()
        );
    }
    eprintln!(
        "{} episodes ({:.0} s simulated) in {:.1} s wall",
        data.timing.episodes, data.timing.simulated_s, data.timing.wall_s
    );
    println!("{}", out.display());
    Ok(())
}

/// Refuses an output folder that exists and is not empty (checked before any work is done;
/// the report writer checks again).
fn refuse_non_empty(out: &Path) -> anyhow::Result<()> {
    if out.exists() {
        let mut entries =
            std::fs::read_dir(out).with_context(|| format!("reading {}", out.display()))?;
        if entries.next().is_some() {
            bail!(
                "output folder {} exists and is not empty; nothing is overwritten, choose another",
                out.display()
            );
        }
    }
    Ok(())
}

/// The envs task of a planned task.
fn task_spec(task: &PlannedTask, operator: OperatorProfile) -> TaskSpec {
    let device = if task.condition.uses_haptic_device() {
        DeviceKind::Haptic
    } else {
        DeviceKind::Joystick
    };
    let mut spec = TaskSpec {
        initial_offset_xy_um: task.initial_offset_xy_um,
        time_limit_s: task.time_limit_s,
        ..TaskSpec::new(operator, device, task.initial_height_um, task.seed)
    };
    spec.sim.cell_diameter_um = task.cell_diameter_um;
    spec
}

fn finish(out: TaskOutcome, keep_samples: bool) -> Finished {
    Finished {
        simulated_s: out.samples.last().map_or(0.0, |s| s.t_s),
        metrics: out.metrics,
        samples: keep_samples.then_some(out.samples),
    }
}

/// `P_i(t) − P_c^top(0)` of each sample, µm.
fn relative_tip(samples: &[DemoSample]) -> Vec<[f64; 3]> {
    let Some(first) = samples.first() else {
        return Vec::new();
    };
    let top0 = first.cell_top_um;
    samples
        .iter()
        .map(|s| {
            let d = s.pipette_um - top0;
            [d.x, d.y, d.z]
        })
        .collect()
}

/// The models `--models` names, or the scenario's source.
fn load_models(scenario: &Scenario, flag: Option<&str>) -> anyhow::Result<LoadedModels> {
    let source = match flag {
        Some("synthetic") => match scenario.model_source() {
            ModelSource::Synthetic { seed } | ModelSource::Train { seed, .. } => {
                ModelSource::Synthetic { seed }
            }
            ModelSource::Dir(_) => ModelSource::Synthetic {
                seed: synthetic_seed(scenario),
            },
        },
        Some(dir) => ModelSource::Dir(PathBuf::from(dir)),
        None => scenario.model_source(),
    };
    match source {
        ModelSource::Dir(dir) => {
            let set = ModelSet::load(&dir)
                .with_context(|| format!("loading models from {}", dir.display()))?;
            Ok(LoadedModels { set, trained: None })
        }
        ModelSource::Synthetic { seed } => {
            eprintln!(
                "warning: synthetic (untrained) models, seed {seed}: the (b)/(c) results test the \
                 plumbing, not the assistance"
            );
            let set = synthetic_models(seed);
            Ok(LoadedModels { set, trained: None })
        }
        ModelSource::Train {
            demonstrations,
            search_trials,
            seed,
        } => train(demonstrations, search_trials, seed),
    }
}

/// Records `demonstrations` expert demonstrations and trains the paper's models on them (the
/// pipeline of `microassist demo` + `microassist train`), seeded from the scenario.
fn train(demonstrations: u32, search_trials: u32, seed: u64) -> anyhow::Result<LoadedModels> {
    let start = Instant::now();
    let opts = RecordOptions {
        tasks: Some(demonstrations as usize),
        seed,
        demo: DemoOptions::default(),
    };
    let bar = ProgressBar::new(u64::from(demonstrations));
    bar.set_message("expert demonstrations");
    let recorded = record_expert_set(&opts, &mut |done, _| bar.set_position(done as u64))
        .context("recording the expert demonstrations")?;
    bar.finish_and_clear();
    let config = TrainConfig {
        seed,
        search_trials: search_trials as usize,
        measure_reference_epoch: false,
        ..TrainConfig::default()
    };
    eprintln!(
        "training on {} demonstrations ({} skipped)…",
        recorded.demos.len(),
        recorded.skipped
    );
    let (set, report) =
        train_models(&recorded.demos, &config, &mut |_| {}).context("training the models")?;
    eprintln!("trained in {:.1} s", start.elapsed().as_secs_f64());
    Ok(LoadedModels {
        set,
        trained: Some((recorded.demos, report)),
    })
}

impl LoadedModels {
    /// Fig. 6 data (the GMM means over its training samples): only for models trained here.
    fn gmm_figure(&self) -> Option<GmmFigure> {
        let (demos, _) = self.trained.as_ref()?;
        let g = &self.set.gmm;
        Some(GmmFigure {
            samples_um: demos
                .iter()
                .flat_map(|d| relative_tip(&d.samples))
                .collect(),
            means_um: g.means_um.clone(),
            standardisation_mean: g.standardisation.mean,
            standardisation_std: g.standardisation.std,
        })
    }
}

/// Each model's SHA-256 by file name, one definition for every source: the hash of the model
/// value that a model file stores and records in its `sha256` field (checked when the file
/// loads), so a report's hashes can be compared with `R/models/*.json` or the `--models DIR`
/// files, and synthetic models (no file) have one too.
fn value_hashes(set: &ModelSet) -> anyhow::Result<BTreeMap<String, String>> {
    Ok(BTreeMap::from([
        (GMM_FILE.to_string(), set.gmm.sha256()?),
        (LSTM_FILE.to_string(), set.lstm.sha256()?),
        (LSTM_ABSOLUTE_FILE.to_string(), set.lstm_absolute.sha256()?),
    ]))
}

/// The report's Fig. 8 data: the steps the LSTM drove, time from the handover.
fn fig8_data(r: &microassist_training::rollout::Rollout) -> Rollout {
    let driven = r.driven();
    let t0 = driven.first().map_or(0.0, |s| s.t_s);
    Rollout {
        t_s: driven.iter().map(|s| s.t_s - t0).collect(),
        tip_um: driven.iter().map(|s| s.pipette_rel_um).collect(),
        roll_x_deg: driven.iter().map(|s| s.roll_deg).collect(),
        tip_contacts: r.tip_contacts,
        belly_contacts: r.belly_contacts,
    }
}

/// Seed of synthetic models for a scenario whose source is a directory (the same derivation as
/// the scenario's own synthetic/train sources).
fn synthetic_seed(scenario: &Scenario) -> u64 {
    microassist::scenario::derive_seed(
        microassist::scenario::MODELS_SEED_DOMAIN,
        &scenario.spec.seed.to_string(),
    )
}
