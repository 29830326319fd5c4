//! The benchmark report: from plain task records to `tasks.csv`, `report.json`, `report.md` and the
//! SVG figures (paper Figs. 6, 8, 10, 11) in a fresh output folder.
//!
//! Aggregation (docs/DESIGN.md, "Evaluation"; the paper's tables): per condition and metric, the
//! per-operator value is the mean over that operator's tasks (then over the model sets of the K
//! training seeds), and the condition's `mean` is the mean of the operator means (the paper's
//! "Average" row), with a 95 % interval over operators and training seeds (`report::interval`). The
//! Steel–Dwass tests take the tasks as samples, all pairs of the scenario's conditions, per
//! metric ([`stats`]), pooled over the model sets and per seed; a paper claim counts as
//! reproduced by the rule in `report::summary`. The sensitivity runs, when given, get their own table
//! and figure (`report::sensitivity`).
//!
//! Nothing is ever overwritten: [`write_report`] refuses an output folder that exists and is not
//! empty, and opens every file with `create_new`.

#[cfg(feature = "figures")]
mod draw;
mod figures;
mod interval;
mod markdown;
mod metric;
pub mod paired;
pub mod paper;
mod records;
mod reference;
mod sensitivity;
pub mod stats;
mod summary;
mod table;
mod task;
mod text;
pub mod variance;

use std::collections::BTreeMap;
use std::fs::{File, OpenOptions};
use std::io::Write;
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use microassist_envs::TaskMetrics;
use microassist_sim::OocyteModel;

use microassist_envs::Condition;

pub use figures::{GmmFigure, Rollout, Trajectory};
pub use interval::{CONFIDENCE, Interval, RESAMPLES};
pub use metric::{BoxFigure, Metric};
pub use paired::{PairedJson, PrecisionReport, PrecisionTargets};
pub use records::training_seeds;
pub use reference::{
    CONTROLLER_ALONE_METHOD, ControllerAlone, ControllerAloneJson, ReferenceRecord, StartSummary,
    height_key,
};
pub use sensitivity::{SensitivityPoint, SensitivityRun};
pub use summary::{
    ALPHA, AttemptCounts, ClaimResult, ClaimTest, ConditionSummary, MetricSummary, PairStatistic,
    PairTest, PairTests, ReportJson, SeedSummary, pair_name, steel_dwass_all, summarise,
};
pub use table::{read_tasks_csv, write_tasks_csv};
pub use task::PlannedTask;

#[cfg(feature = "figures")]
use summary::samples;

/// Version of the `report.json` layout; bumped when a key changes meaning or moves. Version 2:
/// results per training seed, intervals, attempt counts, per-seed tests, claims, sensitivity;
/// `tasks` counts planned tasks and `runs` the records; the pooled test's samples are per-task
/// means over model sets.
pub const REPORT_SCHEMA_VERSION: u32 = 2;

/// One task's result: what the runner ran (the planned task's setup and the model set) and the
/// metrics envs measured, `TaskMetrics` itself flattened in, so a row of `tasks.csv` is the setup
/// followed by an `episode --json` line's fields under the same names, and a field envs adds to
/// `TaskMetrics` appears in `tasks.csv` and the records without a change here.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct TaskRecord {
    /// Condition name (`a`, `b`, `c`, `gmm_only`).
    pub condition: Condition,
    /// Operator profile name.
    pub operator: String,
    /// Tip start height relative to the cell top, µm.
    pub initial_height_um: f64,
    /// Episode seed.
    pub seed: u64,
    /// Cell diameter of this task, µm.
    pub cell_diameter_um: f64,
    /// The training seed of the model set the task ran against; `None` for a condition that uses
    /// no model (condition (a)), whose tasks are run once and count alike for every model set.
    pub training_seed: Option<u64>,
    /// What envs measured.
    #[serde(flatten)]
    pub metrics: TaskMetrics,
}

impl TaskRecord {
    /// The record of a planned task and the metrics envs measured for it, with no model set
    /// named (`training_seed: None`; set it for a condition that uses models).
    pub fn new(task: &PlannedTask, metrics: &TaskMetrics) -> Self {
        Self {
            condition: task.condition,
            operator: task.operator.clone(),
            initial_height_um: task.initial_height_um,
            seed: task.seed,
            cell_diameter_um: task.cell_diameter_um,
            training_seed: None,
            metrics: metrics.clone(),
        }
    }

    /// The value of `metric` for this task.
    pub fn metric(&self, metric: Metric) -> f64 {
        metric.of(&self.metrics)
    }

    /// Every float finite (whatever fields `TaskMetrics` has), rates within [0, 1].
    fn check(&self, index: usize) -> Result<(), ReportError> {
        let leaves = table::leaves(self).map_err(|e| ReportError::BadRecord {
            index,
            field: String::new(),
            message: e.to_string(),
        })?;
        for (field, leaf) in leaves {
            if let table::Leaf::F64(value) = leaf
                && !value.is_finite()
            {
                return Err(ReportError::BadRecord {
                    index,
                    field,
                    message: format!("is {value}, must be finite"),
                });
            }
        }
        for metric in Metric::ALL.into_iter().filter(|m| m.is_rate()) {
            let value = self.metric(metric);
            if !(0.0..=1.0).contains(&value) {
                return Err(ReportError::BadRecord {
                    index,
                    field: metric.key().to_string(),
                    message: format!("is {value}, must be within [0, 1]"),
                });
            }
        }
        Ok(())
    }
}

/// `timing` in `report.json`.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Timing {
    /// Episodes run.
    pub episodes: usize,
    /// Wall-clock time of the benchmark, s.
    pub wall_s: f64,
    /// Simulated time over all episodes, s.
    pub simulated_s: f64,
}

/// `provenance` in `report.json`: what produced the report.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Provenance {
    /// The scenario's master seed.
    pub seed: u64,
    /// The scenario's name.
    pub scenario: String,
    /// The scenario file as given.
    pub scenario_file: String,
    /// SHA-256 of the scenario file, hex.
    pub scenario_sha256: String,
    /// SHA-256 of the assistance parameters the assisted conditions ran with
    /// (`AssistParams::sha256` of the scenario's `[assistance]` table): the hash a sweep's
    /// assistance file and `microassist run --assistance` print for the same parameters.
    #[serde(default)]
    pub assistance_sha256: String,
    /// The sim's oocyte model every task ran on (`rigid` or `soft`); reports written before the
    /// field existed were all rigid.
    #[serde(default)]
    pub oocyte_model: OocyteModel,
    /// microassist version (`CARGO_PKG_VERSION`, plus a git description where known).
    pub version: String,
    /// Model file name → SHA-256, hex: the hash each model file records in its `sha256` field
    /// (the first model set's; every set's is in `model_sets`).
    pub models_sha256: BTreeMap<String, String>,
    /// Every model set the assisted conditions ran against, in the runner's order (the first is
    /// `models_sha256`'s).
    #[serde(default)]
    pub model_sets: Vec<ModelSetProvenance>,
    /// The protocol choices the run made: how start heights were read, where the expert's
    /// demonstrations started and their data lengths.
    #[serde(default)]
    pub protocol: Protocol,
}

/// `provenance.protocol` in `report.json` (docs/DESIGN.md, "Start heights", "Demonstrations").
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Protocol {
    /// Which z of the cell the start heights are read from: `cell_top` or `cell_centre` (x and
    /// y at the cell centre either way); reports written before the key existed read the top.
    #[serde(default = "default_reading")]
    pub start_reading: String,
    /// The demonstrations the models were trained on here; `None`: the models came from a
    /// directory or were synthetic.
    #[serde(default)]
    pub demonstrations: Option<DemoProtocolRecord>,
}

fn default_reading() -> String {
    "cell_top".into()
}

impl Default for Protocol {
    /// Heights from the cell top, no demonstrations recorded here.
    fn default() -> Self {
        Self {
            start_reading: default_reading(),
            demonstrations: None,
        }
    }
}

/// The demonstrations' protocol in [`Protocol`].
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct DemoProtocolRecord {
    /// Where the expert started: `beside_cell`, `paper_starts` or `mix`.
    pub start: String,
    /// The fixed number of demonstrations a set recorded; `None`: recorded until the data
    /// lengths were reached.
    pub count: Option<u32>,
    /// Samples the GMM was fitted on (at most).
    pub gmm_samples: u32,
    /// The LSTMs' training samples asked for.
    pub lstm_train_samples: u32,
    /// The LSTMs' validation samples asked for (whole demonstrations: the split comes closest).
    pub lstm_validation_samples: u32,
}

impl Provenance {
    /// [`Provenance::models_sha256`] for `model_sets`: the first set's hashes (none without a
    /// set).
    pub fn first_set_hashes(model_sets: &[ModelSetProvenance]) -> BTreeMap<String, String> {
        model_sets
            .first()
            .map(|m| m.models_sha256.clone())
            .unwrap_or_default()
    }
}

/// One model set in [`Provenance::model_sets`].
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct ModelSetProvenance {
    /// The training seed it was trained (or drawn) with; `None` for a models directory.
    pub training_seed: Option<u64>,
    /// Model file name → SHA-256, hex.
    pub models_sha256: BTreeMap<String, String>,
    /// The set's offline criteria from its training report, when it was trained in this run
    /// (`report.md`, "Model sets judged offline").
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub offline: Option<variance::OfflineCriteria>,
}

/// Data for the figures; every part is optional (a figure without data is left out and the report
/// says so).
#[derive(Clone, Debug, Default)]
pub struct Figures {
    /// Fig. 10: pipette trajectories (e.g. the expert, and one novice under (a), (b), (c)).
    pub trajectories: Vec<Trajectory>,
    /// Fig. 6: the GMM's training data and means.
    pub gmm: Option<GmmFigure>,
    /// Fig. 8: the LSTM alone driving the pipette.
    pub lstm_rollout: Option<Rollout>,
}

/// Everything a report is made from.
#[derive(Clone, Debug, Default)]
pub struct BenchData {
    /// Conditions in report order (the scenario's).
    pub conditions: Vec<Condition>,
    /// Operators in report order (the scenario's).
    pub operators: Vec<String>,
    /// One record per run: every planned task of a model condition once per model set (each
    /// record naming its `training_seed`), a task of a condition without models once. The
    /// training seeds are those the records name; every model condition must have run every
    /// operator's tasks against each of them.
    pub tasks: Vec<TaskRecord>,
    /// The one-at-a-time sensitivity runs; empty when they were not run (report.md says so).
    pub sensitivity: Vec<SensitivityRun>,
    /// How long it took.
    pub timing: Timing,
    /// What produced it.
    pub provenance: Provenance,
    /// Figure data.
    pub figures: Figures,
    /// The reference operators' runs ("The controller alone"); `None`: not run.
    pub controller_alone: Option<ControllerAlone>,
    /// How a sequential run (a scenario's `[precision]`) ended; `None`: a fixed-size run.
    pub precision: Option<paired::PrecisionReport>,
}

/// Errors of the report writer.
#[derive(Debug, thiserror::Error)]
pub enum ReportError {
    /// The output folder exists and has files in it.
    #[error("{path}: output folder exists and is not empty; choose a new one (nothing is overwritten)", path = path.display())]
    OutputExists {
        /// The folder.
        path: PathBuf,
    },
    /// A file could not be created or written.
    #[error("{path}: {source}", path = path.display())]
    Io {
        /// The file or folder.
        path: PathBuf,
        /// The I/O error.
        source: std::io::Error,
    },
    /// A task record has a bad value.
    #[error("task record {index}: `{field}` {message}")]
    BadRecord {
        /// Index of the record in `BenchData::tasks`.
        index: usize,
        /// The field (its `tasks.csv` column name).
        field: String,
        /// What is wrong.
        message: String,
    },
    /// A condition or operator is inconsistent between the records and the lists.
    #[error("{0}")]
    Inconsistent(String),
    /// The CSV writer failed.
    #[error("{path}: {source}", path = path.display())]
    Csv {
        /// The file.
        path: PathBuf,
        /// The CSV error.
        source: csv::Error,
    },
    /// A statistics input was degenerate.
    #[error("statistics: {0}")]
    Stats(#[from] stats::StatsError),
    /// Drawing a figure failed.
    #[error("figure {name}: {message}")]
    Plot {
        /// The figure's file name.
        name: String,
        /// The plotting error.
        message: String,
    },
}

/// A file the report wrote.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct WrittenFile {
    /// Its path.
    pub path: PathBuf,
    /// What it is.
    pub what: String,
}

/// Writes the report into `out` (created if absent; refused if it exists and is not empty):
/// `tasks.csv`, `report.json`, `report.md` and the figures that have data. Returns the files
/// written, in order.
pub fn write_report(out: &Path, data: &BenchData) -> Result<Vec<WrittenFile>, ReportError> {
    // Everything is computed and drawn before the folder is touched, so bad data leaves no trace.
    let json = summarise(data)?;
    #[cfg(feature = "figures")]
    let figures = draw::draw_all(data)?;
    #[cfg(not(feature = "figures"))]
    let figures: Vec<figures::DrawnFigure> = Vec::new();
    let md = markdown::render(data, &json, &figures)?;
    let json_path = out.join("report.json");
    let json_text = serde_json::to_string_pretty(&json).map_err(|e| ReportError::Io {
        path: json_path.clone(),
        source: e.into(),
    })?;

    prepare_output(out)?;
    let mut written = Vec::new();
    let csv_path = out.join("tasks.csv");
    table::write_tasks_csv(create_new(&csv_path)?, &csv_path, &data.tasks)?;
    written.push(WrittenFile {
        path: csv_path,
        what: "one row per task".into(),
    });
    write_new(&json_path, format!("{json_text}\n").as_bytes())?;
    written.push(WrittenFile {
        path: json_path,
        what: "summary, tests, timing, provenance".into(),
    });
    for f in &figures {
        let path = out.join(f.file);
        write_new(&path, f.svg.as_bytes())?;
        written.push(WrittenFile {
            path,
            what: f.title.into(),
        });
    }
    let md_path = out.join("report.md");
    write_new(&md_path, md.as_bytes())?;
    written.push(WrittenFile {
        path: md_path,
        what: "tables, tests and figures".into(),
    });
    Ok(written)
}

fn prepare_output(out: &Path) -> Result<(), ReportError> {
    let io = |source| ReportError::Io {
        path: out.to_path_buf(),
        source,
    };
    if microassist_core::output::is_occupied(out).map_err(io)? {
        return Err(ReportError::OutputExists {
            path: out.to_path_buf(),
        });
    }
    std::fs::create_dir_all(out).map_err(io)
}

fn create_new(path: &Path) -> Result<File, ReportError> {
    OpenOptions::new()
        .write(true)
        .create_new(true)
        .open(path)
        .map_err(|source| ReportError::Io {
            path: path.to_path_buf(),
            source,
        })
}

fn write_new(path: &Path, bytes: &[u8]) -> Result<(), ReportError> {
    let mut f = create_new(path)?;
    f.write_all(bytes).map_err(|source| ReportError::Io {
        path: path.to_path_buf(),
        source,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn record(condition: Condition, operator: &str, time: f64, pc: f64) -> TaskRecord {
        TaskRecord {
            condition,
            operator: operator.into(),
            initial_height_um: 0.0,
            seed: 1,
            cell_diameter_um: 134.59,
            training_seed: None,
            metrics: TaskMetrics {
                completion_time_s: time,
                completed: time < 120.0,
                attempts: 4,
                successes: 2,
                collisions: 1,
                misses: 1,
                collision_rate: pc,
                success_rate: 0.5,
                path_length_um: 100.0,
                peak_indentation_um: 1.0,
                mean_force_n: 0.1,
                peak_force_n: 0.2,
                workload_proxy: 1.0,
                ..TaskMetrics::default()
            },
        }
    }

    fn data(tasks: Vec<TaskRecord>) -> BenchData {
        BenchData {
            conditions: vec![Condition::A, Condition::C],
            operators: vec!["A".into(), "B".into()],
            tasks,
            ..BenchData::default()
        }
    }

    /// The condition mean is the mean of operator means, not the mean over tasks: operator A has
    /// three tasks, B one, and the two differ.
    #[test]
    fn condition_mean_is_mean_of_operator_means() {
        let d = data(vec![
            record(Condition::A, "A", 10.0, 0.0),
            record(Condition::A, "A", 20.0, 0.0),
            record(Condition::A, "A", 30.0, 0.0),
            record(Condition::A, "B", 60.0, 0.5),
            record(Condition::C, "A", 5.0, 0.0),
            record(Condition::C, "B", 7.0, 0.25),
        ]);
        let j = summarise(&d).unwrap();
        let a = &j.conditions["a"];
        let time = &a.metrics[&Metric::CompletionTime];
        assert_eq!(time.per_operator["A"], 20.0);
        assert_eq!(time.per_operator["B"], 60.0);
        assert_eq!(time.mean, 40.0); // not 30.0, the mean over the four tasks
        assert_eq!(time.median, 25.0);
        assert_eq!(a.metrics[&Metric::CollisionRate].mean, 0.25);
        assert_eq!((a.tasks, a.completed), (4, 4));
        assert!(j.steel_dwass[&Metric::CollisionRate].contains_key("a-c"));
    }

    #[test]
    fn refuses_bad_records() {
        let mut r = record(Condition::A, "A", 10.0, 0.0);
        r.metrics.collision_rate = f64::NAN;
        let e = summarise(&data(vec![r, record(Condition::C, "A", 1.0, 0.0)])).unwrap_err();
        assert!(e.to_string().contains("collision_rate"), "{e}");
        let e = summarise(&data(vec![record(Condition::A, "A", 1.0, 0.0)])).unwrap_err();
        assert!(
            e.to_string().contains("condition `c` has no task records"),
            "{e}"
        );
        let e = summarise(&data(vec![
            record(Condition::A, "Z", 1.0, 0.0),
            record(Condition::C, "A", 1.0, 0.0),
        ]))
        .unwrap_err();
        assert!(e.to_string().contains("operator `Z`"), "{e}");
        let e = summarise(&data(vec![
            record(Condition::A, "A", 1.0, 1.5),
            record(Condition::C, "A", 1.0, 0.0),
        ]))
        .unwrap_err();
        assert!(e.to_string().contains("within [0, 1]"), "{e}");
    }
}
