//! Scenario files: TOML experiment definitions (`scenarios/*.toml`), loaded with every unknown key,
//! missing key and bad value refused as `file:line:column: `key`: message`, and expanded into a
//! deterministic list of seeded tasks.
//!
//! The schema is documented key by key in `scenarios/README.md`; in short:
//!
//! ```toml
//! name = "paper"
//! seed = 2024
//! conditions = ["a", "b", "c"]          # also "gmm_only", "c_safe" (beyond the paper)
//! operators = ["A", "B", "C", "D", "E", "F"]
//!
//! [tasks]
//! initial_heights_um = [0.0, 150.0, -150.0, 300.0, -300.0]  # tip z relative to the cell top
//! height_selection = "random"           # or "each"
//! repetitions = 5
//! time_limit_s = 120.0
//!
//! [cell]
//! diameter_mean_um = 134.59
//! diameter_sd_um = 11.87
//!
//! [assistance]
//! d1_um = 60.0
//! d2_um = 30.0
//! beta = 0.5
//! f_max_n = 0.8
//! d3_um = 10.0
//!
//! [models]
//! source = "train"                      # or "dir" (with path) or "synthetic"
//!
//! [demos]                               # optional, these are the defaults (the paper's)
//! start = "beside_cell"                 # or "paper_starts", "mix"
//! gmm_samples = 2000
//! lstm_train_samples = 1470
//! lstm_validation_samples = 630
//! ```
//!
//! # Heights
//!
//! `initial_heights_um` is the tip's start height **relative to the cell top** `P_c^top`
//! (docs/DESIGN.md, "Start heights"): 0 starts level with the top of the cell, ±150 and ±300 µm
//! above or below it, so every start is outside the cell; x and y start at the cell centre plus the
//! optional `initial_offset_xy_um`. (The issue text said "relative to the cell centre";
//! docs/DESIGN.md, "Start heights" governs.)
//!
//! # Seeds
//!
//! Every task is named by a key `"{seed}/{operator}/{condition}/{slot}"`, where `seed` is the
//! scenario's seed in decimal, `condition` is the condition name or `*` when
//! `paired_conditions = true` (the default: operator O's task number `slot` is the same episode —
//! same seed, start height and cell — in every condition, i.e. common random numbers), and `slot`
//! counts the operator's tasks in one condition from 0 (with `height_selection = "each"`,
//! slot = height index × repetitions + repetition). Then
//!
//! ```text
//! task seed = u64 from the first 8 bytes (little-endian) of SHA-256("microassist/task-seed/v1/" + key)
//! plan seed = u64 from the first 8 bytes (little-endian) of SHA-256("microassist/task-plan/v1/" + key)
//! ```
//!
//! The task seed goes to the episode (polar-body start, sensor noise, tremor). The plan seed
//! seeds a `ChaCha8Rng` that draws, in this order, the start height index (uniform over
//! `initial_heights_um`, only with `height_selection = "random"`) and the cell diameter (normal
//! with the `[cell]` mean and sd, redrawn until within ±3 sd). Operators are keyed by name, so
//! adding an operator or a condition leaves every other task's seed unchanged.

use std::collections::BTreeSet;
use std::ops::Range;
use std::path::{Path, PathBuf};

use microassist_core::{BadValue, check};
use microassist_envs::StartReading;
use microassist_policies::{AssistParams, PolicyError};
use microassist_sim::OocyteModel;
use microassist_training::record::DemoStarts;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};
use serde::{Deserialize, Serialize};
use sha2::{Digest, Sha256};
use toml::de::{DeTable, DeValue};

/// Largest plan a scenario may describe: ten million tasks is days of simulation on this
/// project's 2-core reference machine (paper-full's 450 tasks take seconds), so more is a typo.
pub const MAX_TASKS: u64 = 10_000_000;

/// Truncation of the cell-diameter draw, in standard deviations: ±3 sd keeps 99.7 % of a normal
/// population and excludes draws such as a negative diameter when sd is large.
pub const DIAMETER_TRUNCATION_SD: f64 = 3.0;

/// An experimental condition: envs' one type, spelled `a`, `b`, `c`, `gmm_only` in the file.
pub use microassist_envs::Condition;
pub use microassist_report::PlannedTask;

/// How start heights are assigned to an operator's tasks in one condition.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum HeightSelection {
    /// `repetitions` tasks, each from a height drawn uniformly (seeded) from the list — the
    /// paper's "determined randomly from five initial coordinates".
    Random,
    /// Every height, `repetitions` times each (`repetitions × heights` tasks).
    Each,
}

/// The `[tasks]` table.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TasksSection {
    /// Tip start heights relative to the cell top, µm (docs/DESIGN.md, "Start heights": 0, ±150,
    /// ±300).
    pub initial_heights_um: Vec<f64>,
    /// How heights are assigned to tasks.
    pub height_selection: HeightSelection,
    /// Tasks per operator and condition (`random`) or repetitions of each height (`each`).
    pub repetitions: u32,
    /// Tip start offset in x and y from the cell centre, µm. Optional, default `[0, 0]`.
    #[serde(default)]
    pub initial_offset_xy_um: [f64; 2],
    /// A task not completed by then ends, counted at this time, s (default 120: docs/DESIGN.md,
    /// "Episodes, attempts, metrics").
    pub time_limit_s: f64,
    /// Same episodes in every condition (common random numbers). Optional, default `true`.
    #[serde(default = "default_true")]
    pub paired_conditions: bool,
    /// Which z of the cell `initial_heights_um` is read from: `cell_top` (the default, the
    /// paper's own reference point) or `cell_centre`; x and y start at the cell centre either
    /// way. Optional.
    #[serde(default, skip_serializing_if = "is_cell_top")]
    pub start_reading: StartReading,
}

fn is_cell_top(r: &StartReading) -> bool {
    *r == StartReading::CellTop
}

/// Where the expert's demonstrations start (`[demos] start`; docs/DESIGN.md, "Demonstrations").
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum DemoStartKind {
    /// In the working region beside the cell (the default).
    #[default]
    BesideCell,
    /// From the paper's five task starts over the cell centre, in turn.
    PaperStarts,
    /// Alternately beside the cell and from the paper's starts in turn.
    Mix,
}

/// The paper's GMM data length: 2000 samples (80.0 s at 25 Hz, III-B).
pub const PAPER_GMM_SAMPLES: u32 = 2000;
/// The paper's LSTM training data length: 1470 samples (58.8 s, III-B).
pub const PAPER_LSTM_TRAIN_SAMPLES: u32 = 1470;
/// The paper's LSTM validation data length: 630 samples (25.2 s, III-B).
pub const PAPER_LSTM_VALIDATION_SAMPLES: u32 = 630;
/// Largest data length a `[demos]` key takes: a million samples are 11 h of demonstrations at
/// 25 Hz (the paper's are 80 s), so more is a typo.
pub const MAX_DEMO_SAMPLES: u32 = 1_000_000;

/// The `[demos]` table: the expert demonstrations the models are trained on, as protocol
/// choices (docs/DESIGN.md, "Demonstrations"). Optional; only with `[models] source = "train"`.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DemosSection {
    /// Where the expert starts. Optional, default `beside_cell`.
    #[serde(default)]
    pub start: DemoStartKind,
    /// Samples the GMM is fitted on (the first ones, in recording order). Optional, default
    /// the paper's 2000.
    #[serde(default = "default_gmm_samples")]
    pub gmm_samples: u32,
    /// Samples of the LSTMs' training part. Optional, default the paper's 1470.
    #[serde(default = "default_lstm_train_samples")]
    pub lstm_train_samples: u32,
    /// Samples of the LSTMs' validation part (whole demonstrations held out). Optional, default
    /// the paper's 630.
    #[serde(default = "default_lstm_validation_samples")]
    pub lstm_validation_samples: u32,
}

fn default_gmm_samples() -> u32 {
    PAPER_GMM_SAMPLES
}
fn default_lstm_train_samples() -> u32 {
    PAPER_LSTM_TRAIN_SAMPLES
}
fn default_lstm_validation_samples() -> u32 {
    PAPER_LSTM_VALIDATION_SAMPLES
}

impl Default for DemosSection {
    fn default() -> Self {
        Self {
            start: DemoStartKind::BesideCell,
            gmm_samples: PAPER_GMM_SAMPLES,
            lstm_train_samples: PAPER_LSTM_TRAIN_SAMPLES,
            lstm_validation_samples: PAPER_LSTM_VALIDATION_SAMPLES,
        }
    }
}

impl DemoStartKind {
    /// Its name in scenario files and reports.
    pub fn name(self) -> &'static str {
        match self {
            Self::BesideCell => "beside_cell",
            Self::PaperStarts => "paper_starts",
            Self::Mix => "mix",
        }
    }
}

impl DemosSection {
    /// The training crate's start rule for it, with start heights read as `reading` says.
    pub fn starts(&self, reading: StartReading) -> DemoStarts {
        match self.start {
            DemoStartKind::BesideCell => DemoStarts::BesideCell,
            DemoStartKind::PaperStarts => DemoStarts::PaperStarts { reading },
            DemoStartKind::Mix => DemoStarts::Mix { reading },
        }
    }

    /// Samples to record (when the count of demonstrations is not fixed): enough for the GMM and
    /// for both LSTM parts.
    pub fn min_samples(&self) -> usize {
        let lstm = u64::from(self.lstm_train_samples) + u64::from(self.lstm_validation_samples);
        u64::from(self.gmm_samples).max(lstm) as usize
    }

    /// The held-out share of the LSTMs' samples.
    pub fn val_fraction(&self) -> f64 {
        f64::from(self.lstm_validation_samples)
            / (f64::from(self.lstm_train_samples) + f64::from(self.lstm_validation_samples))
    }
}

fn default_true() -> bool {
    true
}

/// The `[cell]` table: the oocyte population tasks draw from.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CellSection {
    /// Mean diameter, µm (paper: mature porcine oocytes, 134.59).
    pub diameter_mean_um: f64,
    /// Standard deviation of the diameter, µm (paper: 11.87); 0 gives every task the mean.
    pub diameter_sd_um: f64,
    /// The sim's oocyte model, `"rigid"` (the fast default) or `"soft"` (rapier's soft body for
    /// the zona's dent). Optional, default `"rigid"`; `bench --model` overrides it.
    #[serde(default, skip_serializing_if = "is_rigid")]
    pub model: OocyteModel,
}

fn is_rigid(model: &OocyteModel) -> bool {
    *model == OocyteModel::Rigid
}

/// Where a scenario's models come from.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ModelSourceKind {
    /// A models directory (`gmm.json`, `lstm.json`, `lstm_absolute.json`), key `path`.
    Dir,
    /// Record `demonstrations` expert tasks and train on them, seeded from the scenario seed.
    Train,
    /// Seeded untrained weights (`synthetic_models`): for plumbing tests, never for results.
    Synthetic,
}

/// The `[models]` table.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ModelsSection {
    /// `dir`, `train` or `synthetic`.
    pub source: ModelSourceKind,
    /// With `source = "dir"`: the models directory, relative to the scenario file.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub path: Option<PathBuf>,
    /// With `source = "train"`: number of expert demonstration tasks to record.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub demonstrations: Option<u32>,
    /// With `source = "train"`: hyperparameter-search trials (optional, 0 = the paper's 2 × 32).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub search_trials: Option<u32>,
    /// With `source = "train"` or `"synthetic"`: how many model sets, each from its own derived
    /// training seed (module docs, "Seeds"); every assisted task runs against every set.
    /// Optional, default 1.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub training_seeds: Option<u32>,
}

/// Largest `models.training_seeds`: each set is a full training run (seconds to minutes), so
/// more is a typo.
pub const MAX_TRAINING_SEEDS: u32 = 100;

/// Where the models come from, resolved (paths relative to the scenario file made usable).
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum ModelSource {
    /// Load from this directory.
    Dir(PathBuf),
    /// Record expert demonstrations and train, once per training seed.
    Train {
        /// Expert demonstrations to record; `None`: until `demos`' data lengths are reached.
        demonstrations: Option<u32>,
        /// The demonstrations' protocol: where the expert starts, the data lengths.
        demos: DemosSection,
        /// How start heights are read (the scenario's `tasks.start_reading`).
        start_reading: StartReading,
        /// Hyperparameter-search trials (0: none).
        search_trials: u32,
        /// One seed per model set (the demonstrations and the training), derived from the
        /// scenario seed ([`training_seeds`]).
        seeds: Vec<u64>,
    },
    /// Seeded untrained models, one set per seed.
    Synthetic {
        /// Seeds for `synthetic_models`, derived from the scenario seed ([`training_seeds`]).
        seeds: Vec<u64>,
    },
}

/// A scenario file's contents (the TOML document, deserialized).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ScenarioSpec {
    /// Experiment name: letters, digits, `-`, `_`, `.`; names the report.
    pub name: String,
    /// Free text. Optional.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub description: Option<String>,
    /// Master seed: every task seed derives from it (module docs, "Seeds").
    pub seed: u64,
    /// Conditions to run, each once per task.
    pub conditions: Vec<Condition>,
    /// Operator profile names (envs' `envs/operators.toml`: novices `A`–`F`, `expert`).
    pub operators: Vec<String>,
    /// Operator profiles file, relative to the scenario file. Optional: default the embedded ones.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub operators_file: Option<PathBuf>,
    /// The `[tasks]` table.
    pub tasks: TasksSection,
    /// The `[cell]` table.
    pub cell: CellSection,
    /// The `[assistance]` table: the parameters of eqs. 3, 4 and 6 (paper, Sec. V-A: d1 = 60 µm,
    /// d2 = 30 µm, β = 0.5, f_max = 0.8 N, d3 = 10 µm), every key required.
    pub assistance: AssistParams,
    /// The `[models]` table.
    pub models: ModelsSection,
    /// The `[demos]` table (with `source = "train"`). Optional: the paper's data lengths, the
    /// expert starting beside the cell.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub demos: Option<DemosSection>,
    /// Whether the report has the sensitivity section: every parameter that acts only under
    /// assistance at the low end, centre and high end of its literature range, one at a time,
    /// over the assisted tasks with the first model set. Optional, default `true`.
    #[serde(default = "default_true")]
    pub sensitivity: bool,
    /// Whether the report has "The controller alone": the reference operators (the ideal
    /// follower of `P_A(t)` and the expert with the assistance on) in every condition and from
    /// every start height, on tasks of their own. Optional, default `true`.
    #[serde(default = "default_true")]
    pub controller_alone: bool,
    /// Runs of each reference operator per condition, start height and model set. Optional,
    /// default 1; 1–20.
    #[serde(default = "default_reference_repetitions")]
    pub controller_alone_repetitions: u32,
    /// The `[precision]` table: half-width targets of the paired differences, with rounds of
    /// tasks added until they are met or a cap is reached (`crate::precision`). Optional: without
    /// it the run has `tasks.repetitions` tasks per operator and condition.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub precision: Option<crate::precision::PrecisionSection>,
}

fn default_reference_repetitions() -> u32 {
    1
}

/// A scenario that could not be read or is not valid.
#[derive(Debug, thiserror::Error)]
pub enum ScenarioError {
    /// The file could not be read.
    #[error("{path}: cannot read the scenario: {source}", path = path.display())]
    Read {
        /// The file.
        path: PathBuf,
        /// The I/O error.
        source: std::io::Error,
    },
    /// The file is not valid: a syntax error, an unknown or missing key, or a bad value.
    #[error("{origin}:{line}:{column}: `{key}`: {message}")]
    Invalid {
        /// The file (or the name given to an in-memory document).
        origin: String,
        /// 1-based line.
        line: usize,
        /// 1-based column (in characters).
        column: usize,
        /// Dotted key path, e.g. `tasks.initial_heights_um[2]`; empty for the document itself.
        key: String,
        /// What is wrong.
        message: String,
    },
}

impl ScenarioError {
    /// The dotted key the error is about, if it is an `Invalid` error.
    pub fn key(&self) -> Option<&str> {
        match self {
            ScenarioError::Invalid { key, .. } => Some(key),
            ScenarioError::Read { .. } => None,
        }
    }

    /// The 1-based line the error is about, if it is an `Invalid` error.
    pub fn line(&self) -> Option<usize> {
        match self {
            ScenarioError::Invalid { line, .. } => Some(*line),
            ScenarioError::Read { .. } => None,
        }
    }
}

/// A loaded, validated scenario.
#[derive(Clone, Debug)]
pub struct Scenario {
    /// The validated contents.
    pub spec: ScenarioSpec,
    origin: String,
    base_dir: Option<PathBuf>,
    source: String,
}

/// u64 from the first 8 bytes (little-endian) of SHA-256(`domain` + `key`).
pub fn derive_seed(domain: &str, key: &str) -> u64 {
    let digest = Sha256::new()
        .chain_update(domain.as_bytes())
        .chain_update(key.as_bytes())
        .finalize();
    let mut bytes = [0u8; 8];
    bytes.copy_from_slice(&digest[..8]);
    u64::from_le_bytes(bytes)
}

/// Domain of task seeds (module docs, "Seeds").
pub const TASK_SEED_DOMAIN: &str = "microassist/task-seed/v1/";
/// Domain of plan seeds (start height and cell diameter draws).
pub const PLAN_SEED_DOMAIN: &str = "microassist/task-plan/v1/";
/// Domain of the models seeds (`train`, `synthetic`): key is the scenario seed in decimal, then
/// `/k` for the k-th set after the first ([`training_seeds`]).
pub const MODELS_SEED_DOMAIN: &str = "microassist/models/v1/";

/// The `k` training seeds of a scenario seed: set 0 from the key `"{seed}"` (so one set is the
/// same as before sets were counted), set k ≥ 1 from `"{seed}/{k}"`.
pub fn training_seeds(scenario_seed: u64, k: u32) -> Vec<u64> {
    (0..k.max(1))
        .map(|i| {
            let key = if i == 0 {
                scenario_seed.to_string()
            } else {
                format!("{scenario_seed}/{i}")
            };
            derive_seed(MODELS_SEED_DOMAIN, &key)
        })
        .collect()
}

impl Scenario {
    /// Reads and validates a scenario file.
    pub fn load(path: &Path) -> Result<Self, ScenarioError> {
        let source = std::fs::read_to_string(path).map_err(|source| ScenarioError::Read {
            path: path.to_path_buf(),
            source,
        })?;
        let mut scenario = Self::from_toml_str(&source, &path.display().to_string())?;
        scenario.base_dir = Some(
            path.parent()
                .map(Path::to_path_buf)
                .unwrap_or_else(|| PathBuf::from(".")),
        );
        Ok(scenario)
    }

    /// Parses and validates a scenario from a string; `origin` names it in errors. Relative
    /// paths in it resolve against the current directory.
    pub fn from_toml_str(source: &str, origin: &str) -> Result<Self, ScenarioError> {
        let spec = parse_spec(source, origin)?;
        let scenario = Self {
            spec,
            origin: origin.to_string(),
            base_dir: None,
            source: source.to_string(),
        };
        if let Err(e) = scenario.spec.validate() {
            return Err(scenario.error_at(&e.field, e.reason));
        }
        Ok(scenario)
    }

    /// The file (or name) it was loaded from.
    pub fn origin(&self) -> &str {
        &self.origin
    }

    /// The document as read, for provenance.
    pub fn source_text(&self) -> &str {
        &self.source
    }

    /// SHA-256 of the document, hex.
    pub fn sha256(&self) -> String {
        hex::encode(Sha256::digest(self.source.as_bytes()))
    }

    /// An `Invalid` error about `key` (dotted path, e.g. `operators[3]`), located in the file;
    /// for checks the runner makes later (e.g. an operator name the profiles do not have).
    pub fn error_at(&self, key: &str, message: impl Into<String>) -> ScenarioError {
        let offset = span_of_key(&self.source, key).map_or(0, |s| s.start);
        let (line, column) = line_column(&self.source, offset);
        ScenarioError::Invalid {
            origin: self.origin.clone(),
            line,
            column,
            key: key.to_string(),
            message: message.into(),
        }
    }

    /// Checks the operator names against the profiles the runner has (`known`), naming the first
    /// unknown one with its line.
    pub fn check_operators<S: AsRef<str>>(&self, known: &[S]) -> Result<(), ScenarioError> {
        for (i, name) in self.spec.operators.iter().enumerate() {
            if !known.iter().any(|k| k.as_ref() == name) {
                let names: Vec<&str> = known.iter().map(AsRef::as_ref).collect();
                return Err(self.error_at(
                    &format!("operators[{i}]"),
                    format!("unknown operator `{name}`; the profiles are {names:?}"),
                ));
            }
        }
        Ok(())
    }

    /// Resolves a path from the file against the file's directory.
    pub fn resolve(&self, path: &Path) -> PathBuf {
        match &self.base_dir {
            Some(base) if path.is_relative() => base.join(path),
            _ => path.to_path_buf(),
        }
    }

    /// The operator profiles file, resolved, if the scenario names one.
    pub fn operators_file(&self) -> Option<PathBuf> {
        self.spec.operators_file.as_deref().map(|p| self.resolve(p))
    }

    /// Where the models come from, resolved. Validation guarantees the keys each source needs.
    pub fn model_source(&self) -> ModelSource {
        let m = &self.spec.models;
        let seeds = training_seeds(self.spec.seed, m.training_seeds.unwrap_or(1));
        match (m.source, &m.path) {
            (ModelSourceKind::Dir, Some(path)) => ModelSource::Dir(self.resolve(path)),
            (ModelSourceKind::Train, _) => ModelSource::Train {
                demonstrations: m.demonstrations,
                demos: self.spec.demos.clone().unwrap_or_default(),
                start_reading: self.spec.tasks.start_reading,
                search_trials: m.search_trials.unwrap_or(0),
                seeds,
            },
            // `Dir` without a path is refused by validate(); synthetic is the only other case.
            _ => ModelSource::Synthetic { seeds },
        }
    }

    /// The protocol choices a report names (`provenance.protocol`): the start reading, and the
    /// demonstrations when the models are trained here.
    pub fn protocol(&self) -> microassist_report::Protocol {
        let demonstrations = match self.model_source() {
            ModelSource::Train {
                demonstrations,
                demos,
                ..
            } => Some(microassist_report::DemoProtocolRecord {
                start: demos.start.name().to_string(),
                count: demonstrations,
                gmm_samples: demos.gmm_samples,
                lstm_train_samples: demos.lstm_train_samples,
                lstm_validation_samples: demos.lstm_validation_samples,
            }),
            ModelSource::Dir(_) | ModelSource::Synthetic { .. } => None,
        };
        microassist_report::Protocol {
            start_reading: self.spec.tasks.start_reading.name().to_string(),
            demonstrations,
        }
    }

    /// Number of tasks per operator and condition.
    pub fn tasks_per_operator(&self) -> u32 {
        let t = &self.spec.tasks;
        match t.height_selection {
            HeightSelection::Random => t.repetitions,
            HeightSelection::Each => t.repetitions * t.initial_heights_um.len() as u32,
        }
    }

    /// The whole plan: for each condition, each operator, each slot, one task (deterministic; see
    /// the module docs for the seeds).
    pub fn tasks(&self) -> Vec<PlannedTask> {
        self.tasks_in(0..self.tasks_per_operator())
    }

    /// The tasks of slots `slots` (each operator's tasks number `slots` in every condition), in
    /// the order of [`Scenario::tasks`], indexed from 0: the rounds of a sequential run
    /// (`crate::precision`). A slot's task is the same whatever the range it is planned in.
    pub fn tasks_in(&self, slots: Range<u32>) -> Vec<PlannedTask> {
        let s = &self.spec;
        let t = &s.tasks;
        let per = slots.len();
        let mut out = Vec::with_capacity(s.conditions.len() * s.operators.len() * per);
        for &condition in &s.conditions {
            for operator in &s.operators {
                for slot in slots.clone() {
                    let cond_key = if t.paired_conditions {
                        "*"
                    } else {
                        condition.name()
                    };
                    let key = format!("{}/{}/{}/{}", s.seed, operator, cond_key, slot);
                    let seed = derive_seed(TASK_SEED_DOMAIN, &key);
                    let mut plan = ChaCha8Rng::seed_from_u64(derive_seed(PLAN_SEED_DOMAIN, &key));
                    let height_index = match t.height_selection {
                        HeightSelection::Random => plan.random_range(0..t.initial_heights_um.len()),
                        HeightSelection::Each => (slot / t.repetitions) as usize,
                    };
                    let cell_diameter_um = draw_diameter(&mut plan, &s.cell);
                    out.push(PlannedTask {
                        index: out.len(),
                        condition,
                        operator: operator.clone(),
                        slot,
                        initial_height_um: t.initial_heights_um[height_index],
                        initial_offset_xy_um: t.initial_offset_xy_um,
                        cell_diameter_um,
                        time_limit_s: t.time_limit_s,
                        seed,
                        model: s.cell.model,
                    });
                }
            }
        }
        out
    }
}

/// Normal(mean, sd) redrawn until within ±[`DIAMETER_TRUNCATION_SD`] sd.
fn draw_diameter(rng: &mut ChaCha8Rng, cell: &CellSection) -> f64 {
    if cell.diameter_sd_um == 0.0 {
        return cell.diameter_mean_um;
    }
    loop {
        let z: f64 = StandardNormal.sample(rng);
        if z.abs() <= DIAMETER_TRUNCATION_SD {
            return cell.diameter_mean_um + z * cell.diameter_sd_um;
        }
    }
}

/// A refused value of the scenario: the dotted key and what is wrong.
type Invalid = BadValue;

fn bad(key: impl Into<String>, message: impl Into<String>) -> Invalid {
    BadValue::new(key, message)
}

fn finite(key: &str, v: f64) -> Result<(), Invalid> {
    check::finite(key, v).map(drop)
}

fn positive(key: &str, v: f64) -> Result<(), Invalid> {
    check::positive(key, v).map(drop)
}

impl ScenarioSpec {
    /// Checks every value; the error names the dotted key and what is wrong.
    pub fn validate(&self) -> Result<(), BadValue> {
        self.validate_names()?;
        self.validate_tasks()?;
        self.validate_cell()?;
        match self.assistance.validate() {
            Err(PolicyError::InvalidParams(e)) => {
                return Err(bad(format!("assistance.{}", e.field), e.reason));
            }
            Err(e) => return Err(bad("assistance", e.to_string())),
            Ok(()) => {}
        }
        self.validate_models()?;
        if let Some(p) = &self.precision {
            p.validate(&self.tasks)?;
        }
        if !(1..=20).contains(&self.controller_alone_repetitions) {
            return Err(bad(
                "controller_alone_repetitions",
                format!("is {}, must be 1–20", self.controller_alone_repetitions),
            ));
        }
        Ok(())
    }

    /// `name`, `conditions`, `operators`.
    fn validate_names(&self) -> Result<(), Invalid> {
        if self.name.is_empty()
            || !self
                .name
                .chars()
                .all(|c| c.is_ascii_alphanumeric() || matches!(c, '-' | '_' | '.'))
        {
            return Err(bad(
                "name",
                format!(
                    "`{}` must be non-empty and use only letters, digits, `-`, `_`, `.`",
                    self.name
                ),
            ));
        }
        if self.conditions.is_empty() {
            return Err(bad("conditions", "is empty, need at least one condition"));
        }
        let mut seen = BTreeSet::new();
        for (i, c) in self.conditions.iter().enumerate() {
            if !seen.insert(*c) {
                return Err(bad(
                    format!("conditions[{i}]"),
                    format!("`{c}` is listed twice"),
                ));
            }
        }
        if self.operators.is_empty() {
            return Err(bad("operators", "is empty, need at least one operator"));
        }
        let mut seen = BTreeSet::new();
        for (i, o) in self.operators.iter().enumerate() {
            if o.is_empty() || o.contains('/') || o.trim() != o {
                return Err(bad(
                    format!("operators[{i}]"),
                    format!("`{o}` must be a non-empty name without `/` or surrounding spaces"),
                ));
            }
            if !seen.insert(o.as_str()) {
                return Err(bad(
                    format!("operators[{i}]"),
                    format!("`{o}` is listed twice"),
                ));
            }
        }
        Ok(())
    }

    /// The `[tasks]` table, and the size of the plan it makes.
    fn validate_tasks(&self) -> Result<(), Invalid> {
        let t = &self.tasks;
        if t.initial_heights_um.is_empty() {
            return Err(bad(
                "tasks.initial_heights_um",
                "is empty, need at least one height",
            ));
        }
        for (i, h) in t.initial_heights_um.iter().enumerate() {
            let key = format!("tasks.initial_heights_um[{i}]");
            finite(&key, *h)?;
            if t.initial_heights_um[..i].contains(h) {
                return Err(bad(key, format!("{h} is listed twice")));
            }
        }
        if t.repetitions == 0 {
            return Err(bad("tasks.repetitions", "is 0, must be ≥ 1"));
        }
        let per = match t.height_selection {
            HeightSelection::Random => u64::from(t.repetitions),
            HeightSelection::Each => u64::from(t.repetitions) * t.initial_heights_um.len() as u64,
        };
        let total = per * (self.conditions.len() * self.operators.len()) as u64;
        if per > u64::from(u32::MAX) || total > MAX_TASKS {
            return Err(bad(
                "tasks.repetitions",
                format!("plans {total} tasks; more than {MAX_TASKS} is taken for a typo"),
            ));
        }
        for (i, v) in t.initial_offset_xy_um.iter().enumerate() {
            finite(&format!("tasks.initial_offset_xy_um[{i}]"), *v)?;
        }
        positive("tasks.time_limit_s", t.time_limit_s)?;
        Ok(())
    }

    /// The `[cell]` table.
    fn validate_cell(&self) -> Result<(), Invalid> {
        let c = &self.cell;
        positive("cell.diameter_mean_um", c.diameter_mean_um)?;
        finite("cell.diameter_sd_um", c.diameter_sd_um)?;
        if c.diameter_sd_um < 0.0 {
            return Err(bad(
                "cell.diameter_sd_um",
                format!("is {}, must be ≥ 0", c.diameter_sd_um),
            ));
        }
        if c.diameter_mean_um - DIAMETER_TRUNCATION_SD * c.diameter_sd_um <= 0.0 {
            return Err(bad(
                "cell.diameter_sd_um",
                format!(
                    "is {}: mean − {DIAMETER_TRUNCATION_SD} sd must stay > 0 µm",
                    c.diameter_sd_um
                ),
            ));
        }
        Ok(())
    }

    /// The `[models]` table: the keys each source needs, and no key another source owns.
    fn validate_models(&self) -> Result<(), Invalid> {
        let m = &self.models;
        if let Some(k) = m.training_seeds
            && !(1..=MAX_TRAINING_SEEDS).contains(&k)
        {
            return Err(bad(
                "models.training_seeds",
                format!("is {k}, must be within 1–{MAX_TRAINING_SEEDS}"),
            ));
        }
        match m.source {
            ModelSourceKind::Dir => {
                if m.path.is_none() {
                    return Err(bad(
                        "models.path",
                        "is missing: `source = \"dir\"` needs `path`",
                    ));
                }
                if m.demonstrations.is_some() {
                    return Err(bad(
                        "models.demonstrations",
                        "only applies to `source = \"train\"`",
                    ));
                }
                if m.search_trials.is_some() {
                    return Err(bad(
                        "models.search_trials",
                        "only applies to `source = \"train\"`",
                    ));
                }
                if m.training_seeds.is_some() {
                    return Err(bad(
                        "models.training_seeds",
                        "does not apply to `source = \"dir\"` (one model set)",
                    ));
                }
                if self.demos.is_some() {
                    return Err(bad("demos", "only applies to `source = \"train\"`"));
                }
            }
            ModelSourceKind::Train => {
                if m.demonstrations == Some(0) {
                    return Err(bad("models.demonstrations", "is 0, must be ≥ 1"));
                }
                if let Some(d) = &self.demos {
                    for (key, v, least, why) in [
                        (
                            "demos.gmm_samples",
                            d.gmm_samples,
                            20,
                            "2 per Gaussian of the paper's 10",
                        ),
                        ("demos.lstm_train_samples", d.lstm_train_samples, 1, "1"),
                        (
                            "demos.lstm_validation_samples",
                            d.lstm_validation_samples,
                            1,
                            "1",
                        ),
                    ] {
                        if !(least..=MAX_DEMO_SAMPLES).contains(&v) {
                            return Err(bad(
                                key,
                                format!(
                                    "is {v}, must be at least {least} ({why}) and at most \
                                     {MAX_DEMO_SAMPLES} (11 h at 25 Hz, taken for a typo)"
                                ),
                            ));
                        }
                    }
                }
                if m.path.is_some() {
                    return Err(bad("models.path", "only applies to `source = \"dir\"`"));
                }
            }
            ModelSourceKind::Synthetic => {
                for (key, set) in [
                    ("demos", self.demos.is_some()),
                    ("models.path", m.path.is_some()),
                    ("models.demonstrations", m.demonstrations.is_some()),
                    ("models.search_trials", m.search_trials.is_some()),
                ] {
                    if set {
                        return Err(bad(key, "does not apply to `source = \"synthetic\"`"));
                    }
                }
            }
        }
        Ok(())
    }
}

/// 1-based line and column (in characters) of a byte offset.
fn line_column(source: &str, offset: usize) -> (usize, usize) {
    let offset = offset.min(source.len());
    let before = source.get(..offset).unwrap_or(source);
    let line = before.matches('\n').count() + 1;
    let line_start = before.rfind('\n').map_or(0, |i| i + 1);
    let column = before.get(line_start..).map_or(0, |s| s.chars().count()) + 1;
    (line, column)
}

/// Deserializes the document, naming the offending key of any error by serde_path_to_error's
/// path and locating it by toml's span.
fn parse_spec(source: &str, origin: &str) -> Result<ScenarioSpec, ScenarioError> {
    parse_document(source, origin)
}

/// A deployable assistance-parameter file: an `[assistance]` table with every key of
/// [`AssistParams`] (`d1_um`, `d2_um`, `beta`, `f_max_n`, `d3_um`), unknown keys refused. A
/// scenario file is one too (its other tables are not read), and so is what `sweep` writes for
/// its best and Pareto points (`assistance-best.toml`, `assistance/`). `microassist run
/// --assistance`, the Python envs' `assistance=` and a scenario's own table all load through
/// here, so the parameters a sweep tunes are the ones the rig runs.
#[derive(Deserialize)]
struct AssistanceDocument {
    assistance: AssistParams,
}

/// The `[assistance]` table of `source` (named `origin` in errors), validated: an error names
/// the file, line, column and key (`assistance.f_max_n`).
pub fn assistance_from_toml_str(source: &str, origin: &str) -> Result<AssistParams, ScenarioError> {
    let doc: AssistanceDocument = parse_document(source, origin)?;
    if let Err(e) = doc.assistance.validate() {
        let (key, message) = match e {
            PolicyError::InvalidParams(b) => (format!("assistance.{}", b.field), b.reason),
            other => ("assistance".to_string(), other.to_string()),
        };
        let offset = span_of_key(source, &key).map_or(0, |s| s.start);
        let (line, column) = line_column(source, offset);
        return Err(ScenarioError::Invalid {
            origin: origin.to_string(),
            line,
            column,
            key,
            message,
        });
    }
    Ok(doc.assistance)
}

/// [`assistance_from_toml_str`] of the file at `path`.
pub fn load_assistance(path: &Path) -> Result<AssistParams, ScenarioError> {
    let source = std::fs::read_to_string(path).map_err(|source| ScenarioError::Read {
        path: path.to_path_buf(),
        source,
    })?;
    assistance_from_toml_str(&source, &path.display().to_string())
}

/// An assistance file's text for `params`: `header` as `#` comment lines, then the
/// `[assistance]` table and the parameters' hash ([`AssistParams::sha256`]) as a comment.
/// [`assistance_from_toml_str`] reads it back to the same parameters, bit for bit.
pub fn assistance_toml(params: &AssistParams, header: &str) -> String {
    let mut s = String::new();
    for line in header.lines() {
        s.push_str("# ");
        s.push_str(line);
        s.push('\n');
    }
    // `{:?}` of an f64 is its shortest round-trip text, always with a decimal point or exponent.
    s.push_str(&format!(
        "# assistance_sha256 = {}\n[assistance]\nd1_um = {:?}\nd2_um = {:?}\nbeta = {:?}\nf_max_n = {:?}\nd3_um = {:?}\n",
        params.sha256(),
        params.d1_um,
        params.d2_um,
        params.beta,
        params.f_max_n,
        params.d3_um
    ));
    s
}

/// `source` deserialised as `T`; an error names `origin`, the line, column and dotted key.
fn parse_document<T: serde::de::DeserializeOwned>(
    source: &str,
    origin: &str,
) -> Result<T, ScenarioError> {
    let invalid = |key: String, error: &toml::de::Error| {
        let (line, column) = line_column(source, error.span().map_or(0, |s| s.start));
        ScenarioError::Invalid {
            origin: origin.to_string(),
            line,
            column,
            key,
            message: error.message().trim().to_string(),
        }
    };
    let document = toml::Deserializer::parse(source).map_err(|e| invalid(String::new(), &e))?;
    serde_path_to_error::deserialize(document).map_err(|e| {
        let path = e.path().to_string();
        let table = if path == "." { "" } else { path.as_str() };
        let error = e.inner();
        // An unknown or missing field is named only in the message; the path is its table.
        let message = error.message();
        let key = match backticked_after(message, "unknown field ")
            .or_else(|| backticked_after(message, "missing field "))
        {
            Some(field) if table.is_empty() => field.to_string(),
            Some(field) if !table.ends_with(field) => format!("{table}.{field}"),
            _ => table.to_string(),
        };
        invalid(key, error)
    })
}

/// The `x` in `… prefix`x` …`.
fn backticked_after<'a>(message: &'a str, prefix: &str) -> Option<&'a str> {
    let rest = message.split_once(prefix)?.1.strip_prefix('`')?;
    Some(rest.split_once('`')?.0)
}

/// Byte span of a dotted key path (`tasks.initial_heights_um[2]`) in `source`: the value for an
/// array index, else the key. A key that is absent (e.g. a missing `models.path`) gets the span
/// of its deepest present parent (the `[models]` header). `None` if not even the first part is
/// in the document.
fn span_of_key(source: &str, key: &str) -> Option<Range<usize>> {
    let root = DeTable::parse(source).ok()?;
    let mut table: &DeTable<'_> = root.get_ref();
    let mut found: Option<Range<usize>> = None;
    let parts: Vec<&str> = key.split('.').collect();
    for (n, part) in parts.iter().enumerate() {
        let (name, indices) = match part.find('[') {
            Some(i) => (&part[..i], &part[i..]),
            None => (*part, ""),
        };
        let Some((k, v)) = table.iter().find(|(k, _)| k.get_ref() == name) else {
            return found;
        };
        found = Some(k.span());
        let mut value: &DeValue<'_> = v.get_ref();
        for index in indices.split(['[', ']']).filter(|s| !s.is_empty()) {
            let item = index
                .parse::<usize>()
                .ok()
                .and_then(|i| value.as_array()?.get(i));
            let Some(item) = item else {
                return found;
            };
            found = Some(item.span());
            value = item.get_ref();
        }
        if n + 1 < parts.len() {
            let Some(t) = value.as_table() else {
                return found;
            };
            table = t;
        }
    }
    found
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn line_column_counts_from_one() {
        let s = "a = 1\nbb = 2\n";
        assert_eq!(line_column(s, 0), (1, 1));
        assert_eq!(line_column(s, 6), (2, 1));
        assert_eq!(line_column(s, 11), (2, 6));
    }

    #[test]
    fn spans_of_nested_keys_and_indices() {
        let s = "x = 1\n[t]\nh = [1.0, 2.0, 3.0]\n";
        let span = span_of_key(s, "t.h[2]").unwrap();
        assert_eq!(&s[span], "3.0");
        let span = span_of_key(s, "t.h").unwrap();
        assert_eq!(&s[span], "h");
        // An absent key falls back to its deepest present parent.
        assert_eq!(&s[span_of_key(s, "t.nope").unwrap()], "t");
        assert!(span_of_key(s, "nope").is_none());
    }

    #[test]
    fn seeds_are_sha256_derived() {
        // First 8 bytes of SHA-256("abc") = ba 78 16 bf 8f 01 cf ea (FIPS 180-2 example).
        assert_eq!(
            derive_seed("a", "bc"),
            u64::from_le_bytes([0xba, 0x78, 0x16, 0xbf, 0x8f, 0x01, 0xcf, 0xea])
        );
    }

    #[test]
    fn condition_names_round_trip() {
        for c in Condition::ALL {
            assert_eq!(Condition::from_name(c.name()), Some(c));
        }
        assert_eq!(
            Condition::A.device(),
            microassist_envs::DeviceKind::Joystick
        );
        assert_eq!(Condition::C.device(), microassist_envs::DeviceKind::Haptic);
    }
}
