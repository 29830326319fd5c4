//! `microassist sweep`: the benchmark's objectives over a grid, a random sample or TPE rounds of
//! the assistance parameters (any `[assistance]` key) and the operator parameters that act only
//! under assistance (envs' `assistance_sensitivity`, within their literature ranges).
//!
//! A point is a value for every swept parameter; the rest stay at the scenario's values. The
//! scenario's own parameters are always point 0 (`paper`), so every result stands beside them.
//! A point's runs are the scenario's tasks in the swept conditions against every model set —
//! the models are loaded or trained once, before any point — and its objectives are the
//! benchmark's own: collision rate, task completion time and success rate, each the mean over
//! operators with its 95 % crossed-bootstrap interval, exactly as `report.json` computes them
//! ([`microassist_report::summarise`] on the point's records).
//!
//! Search:
//! - `grid`: every combination of each parameter's `steps` values (linear, or geometric with
//!   `log = true`), combinations that violate the assistance's own rules (d2 < d1) left out;
//! - `random`: `budget` points drawn uniformly (log-uniformly) from a ChaCha8 stream of the
//!   sweep's seed, an invalid draw redrawn;
//! - `tpe`: `rounds` rounds of `budget / rounds` points; each round's points are asked from one
//!   TPE optimiser per parameter (the `tpe` crate, Parzen estimators, seeded per round) after
//!   telling it every point evaluated so far with its weighted objective
//!   `Σ weight × metric` (`[search.weights]`, default collision rate + time / time limit −
//!   success rate). A round is a pure function of the earlier rounds' results, so a cluster runs
//!   one round's points in parallel (`--shard`), merges, and starts the next round from the merged
//!   folder (`--history`).
//!
//! Every point of a round runs in one batch on all cores: no process start-up or model loading
//! per point.

pub mod output;
pub mod run;

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use microassist_envs::operator::{SensitivityParameter, assistance_sensitivity};
use microassist_envs::{Detail, TaskSetup, TaskSpec, run_batch};
use microassist_policies::{AssistParams, PolicyError};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_tpe::SeedableRng as _;
use serde::{Deserialize, Serialize};

use super::{Shard, task_key};
use crate::runner::plan::Plan;
use crate::runner::{LoadedModels, Progress, RunError};
use crate::scenario::{Condition, Scenario, derive_seed};
use microassist_report::{BenchData, Metric, ReportError, TaskRecord, summarise};

/// Domain of the sweep's random streams and shard keys.
pub const SWEEP_DOMAIN: &str = "microassist/sweep/v1/";

/// Most points a sweep may ask for (a typo guard: each point is a whole benchmark).
pub const MAX_POINTS: u32 = 100_000;

/// Draws of a random or TPE point before an invalid region is taken for a spec error.
const MAX_REDRAWS: usize = 1000;

/// Runs per batch: bounds the specs held at once, large enough to keep every core busy.
const CHUNK: usize = 8192;

/// The three objectives, in the order of the output's columns.
pub const OBJECTIVES: [Metric; 3] = [
    Metric::CollisionRate,
    Metric::CompletionTime,
    Metric::SuccessRate,
];

/// How points are chosen.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Method {
    /// Every combination of each parameter's `steps` values.
    Grid,
    /// `budget` uniform draws.
    Random,
    /// Tree-structured Parzen estimators in rounds.
    Tpe,
}

/// `[search]`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SearchSection {
    /// `grid`, `random` or `tpe`.
    pub method: Method,
    /// Points besides the paper's: the number drawn (random, tpe) or the most a grid may have.
    pub budget: u32,
    /// TPE: rounds (each of `budget / rounds` points). Optional, default 1; 1 for grid/random.
    #[serde(default)]
    pub rounds: Option<u32>,
    /// TPE: metric key → weight of the minimised sum. Optional.
    #[serde(default)]
    pub weights: Option<BTreeMap<String, f64>>,
}

/// One swept parameter's range.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RangeSpec {
    /// Lowest value.
    pub low: f64,
    /// Highest value.
    pub high: f64,
    /// Grid: values from low to high (≥ 2). Required for `grid`, refused otherwise.
    #[serde(default)]
    pub steps: Option<u32>,
    /// Spacing or sampling in log space (low > 0). Optional, default false.
    #[serde(default)]
    pub log: bool,
}

/// A sweep file.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SweepSpec {
    /// The sweep's name (letters, digits, `-`, `_`, `.`).
    pub name: String,
    /// The scenario whose tasks every point runs (relative to the sweep file).
    pub scenario: PathBuf,
    /// The condition the objectives are measured in. Optional, default `c` (the one that uses
    /// every assistance parameter), else the scenario's first condition that uses models.
    #[serde(default)]
    pub condition: Option<Condition>,
    /// Seed of the random and TPE streams.
    pub seed: u64,
    /// `[search]`.
    pub search: SearchSection,
    /// Parameter key → range, in key order.
    pub parameters: BTreeMap<String, RangeSpec>,
}

/// Where a swept parameter acts.
#[derive(Clone, Copy, Debug)]
pub enum Target {
    /// An `[assistance]` key.
    Assist(fn(&mut AssistParams, f64)),
    /// An operator or environment parameter of the task.
    Task(SensitivityParameter),
}

/// A swept parameter, resolved.
#[derive(Clone, Debug)]
pub struct Parameter {
    /// Its key.
    pub key: String,
    /// Its range.
    pub range: RangeSpec,
    /// Where it acts.
    pub target: Target,
    /// The value the scenario runs with (the paper point's); for an operator trait, which each
    /// operator draws, the population's centre (the paper point leaves the draws alone).
    pub base: f64,
}

/// Sets an `[assistance]` key.
type Setter = fn(&mut AssistParams, f64);
/// Reads an `[assistance]` key.
type Getter = fn(&AssistParams) -> f64;

/// The `[assistance]` keys a sweep can vary, with their setters and getters.
/// The `[assistance]` keys a sweep can vary ([`assist_key`] has a setter and getter for each).
const ASSIST_KEYS: [&str; 5] = ["d1_um", "d2_um", "beta", "f_max_n", "d3_um"];

fn assist_key(key: &str) -> Option<(Setter, Getter)> {
    Some(match key {
        "d1_um" => (|p, v| p.d1_um = v, |p| p.d1_um),
        "d2_um" => (|p, v| p.d2_um = v, |p| p.d2_um),
        "beta" => (|p, v| p.beta = v, |p| p.beta),
        "f_max_n" => (|p, v| p.f_max_n = v, |p| p.f_max_n),
        "d3_um" => (|p, v| p.d3_um = v, |p| p.d3_um),
        _ => return None,
    })
}

/// A sweep that could not be read or is not valid.
#[derive(Debug, thiserror::Error)]
pub enum SweepError {
    /// The file is not a valid sweep (the message names the key).
    #[error("{origin}: {message}")]
    Invalid {
        /// The file.
        origin: String,
        /// What is wrong.
        message: String,
    },
    /// Running the points failed.
    #[error(transparent)]
    Run(#[from] RunError),
    /// Summarising a point failed.
    #[error("summarising a point: {0}")]
    Report(#[from] ReportError),
}

/// A loaded, validated sweep and its scenario.
#[derive(Clone, Debug)]
pub struct Sweep {
    /// The file's contents.
    pub spec: SweepSpec,
    /// The file as given.
    pub origin: String,
    /// The document, for provenance and merges.
    pub source: String,
    /// The scenario.
    pub scenario: Scenario,
    /// The swept parameters, in key order.
    pub parameters: Vec<Parameter>,
    /// The condition the objectives are measured in (one, as a list for the summary).
    pub conditions: Vec<Condition>,
    /// TPE's weights by metric.
    pub weights: Vec<(Metric, f64)>,
}

impl Sweep {
    /// Reads a sweep file and the scenario it names.
    pub fn load(path: &Path) -> Result<Self, SweepError> {
        let origin = path.display().to_string();
        let source = std::fs::read_to_string(path).map_err(|e| SweepError::Invalid {
            origin: origin.clone(),
            message: format!("cannot read: {e}"),
        })?;
        let base = path.parent().unwrap_or(Path::new("."));
        Self::from_str(&source, &origin, base, None)
    }

    /// Parses a sweep; its scenario path resolves against `base`, or `scenario` is given (a merge
    /// re-reads the scenario from the parts).
    pub fn from_str(
        source: &str,
        origin: &str,
        base: &Path,
        scenario: Option<Scenario>,
    ) -> Result<Self, SweepError> {
        let invalid = |message: String| SweepError::Invalid {
            origin: origin.to_string(),
            message,
        };
        let spec: SweepSpec = toml::from_str(source).map_err(|e| invalid(e.to_string()))?;
        let scenario = match scenario {
            Some(s) => s,
            None => {
                let p = if spec.scenario.is_relative() {
                    base.join(&spec.scenario)
                } else {
                    spec.scenario.clone()
                };
                Scenario::load(&p).map_err(|e| invalid(format!("`scenario`: {e}")))?
            }
        };
        if spec.name.is_empty()
            || !spec
                .name
                .chars()
                .all(|c| c.is_ascii_alphanumeric() || matches!(c, '-' | '_' | '.'))
        {
            return Err(invalid(format!(
                "`name`: `{}` must be non-empty and use only letters, digits, `-`, `_`, `.`",
                spec.name
            )));
        }
        let sc = &scenario.spec.conditions;
        let condition = match spec.condition {
            Some(c) => c,
            None if sc.contains(&Condition::C) => Condition::C,
            None => sc
                .iter()
                .copied()
                .find(|c| c.needs_models())
                .ok_or_else(|| {
                    invalid(format!(
                        "`condition`: scenario {} has no assisted condition to evaluate",
                        scenario.origin()
                    ))
                })?,
        };
        if !sc.contains(&condition) {
            return Err(invalid(format!(
                "`condition`: `{condition}` is not a condition of scenario {}",
                scenario.origin()
            )));
        }
        let conditions = vec![condition];
        let parameters = resolve_parameters(&spec, &scenario.spec.assistance)
            .map_err(|e| invalid(e.to_string()))?;
        let s = &spec.search;
        if s.budget == 0 || s.budget > MAX_POINTS {
            return Err(invalid(format!(
                "`search.budget`: {} must be within 1–{MAX_POINTS}",
                s.budget
            )));
        }
        match (s.method, s.rounds) {
            (Method::Tpe, Some(r)) if r == 0 || r > s.budget => {
                return Err(invalid(format!(
                    "`search.rounds`: {r} must be within 1–budget ({})",
                    s.budget
                )));
            }
            (Method::Grid | Method::Random, Some(_)) => {
                return Err(invalid("`search.rounds` applies only to `tpe`".into()));
            }
            _ => {}
        }
        if s.weights.is_some() && s.method != Method::Tpe {
            return Err(invalid("`search.weights` applies only to `tpe`".into()));
        }
        let time_limit = scenario.spec.tasks.time_limit_s;
        let weights = match &s.weights {
            None => vec![
                (Metric::CollisionRate, 1.0),
                (Metric::CompletionTime, 1.0 / time_limit),
                (Metric::SuccessRate, -1.0),
            ],
            Some(w) => w
                .iter()
                .map(|(k, v)| match Metric::from_key(k) {
                    Some(m) if v.is_finite() => Ok((m, *v)),
                    Some(_) => Err(invalid(format!("`search.weights.{k}`: {v} is not finite"))),
                    None => Err(invalid(format!(
                        "`search.weights.{k}`: not a metric (collision_rate, completion_time_s, \
                         success_rate, …)"
                    ))),
                })
                .collect::<Result<_, _>>()?,
        };
        if spec.search.method == Method::Grid {
            let n = grid_size(&parameters);
            if n > u64::from(s.budget) {
                return Err(invalid(format!(
                    "`search.budget`: the grid has {n} points, more than the budget {}",
                    s.budget
                )));
            }
        }
        Ok(Self {
            spec,
            origin: origin.to_string(),
            source: source.to_string(),
            scenario,
            parameters,
            conditions,
            weights,
        })
    }

    /// Rounds of the search (1 for grid and random).
    pub fn rounds(&self) -> u32 {
        match self.spec.search.method {
            Method::Tpe => self.spec.search.rounds.unwrap_or(1),
            _ => 1,
        }
    }

    /// The paper point: the scenario's own value of each parameter.
    pub fn paper_values(&self) -> Vec<f64> {
        self.parameters.iter().map(|p| p.base).collect()
    }

    /// The assistance parameters of a point, or why the point is not valid.
    pub fn assist_params(&self, values: &[f64]) -> Result<AssistParams, PolicyError> {
        let mut a = self.scenario.spec.assistance.clone();
        for (p, &v) in self.parameters.iter().zip(values) {
            if let Target::Assist(set) = p.target {
                set(&mut a, v);
            }
        }
        a.validate()?;
        Ok(a)
    }

    /// The weighted objective TPE minimises.
    pub fn objective(&self, metrics: &PointMetrics) -> f64 {
        self.weights
            .iter()
            .map(|(m, w)| w * metrics.get(m).map_or(0.0, |s| s.mean))
            .sum()
    }
}

/// Why the `[parameters]` table of a sweep is refused; every variant but [`Self::Empty`] names
/// the parameter's key (shown as `parameters.KEY`).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ParameterError {
    /// No parameter at all.
    #[error("`parameters`: name at least one parameter to vary")]
    Empty,
    /// A key that is neither an assistance parameter nor an operator/task sensitivity parameter.
    #[error("`parameters.{key}`: not a sweepable parameter; these are {known:?}")]
    Unknown {
        /// The key.
        key: String,
        /// The keys that can be swept.
        known: Vec<&'static str>,
    },
    /// A sensitivity parameter's range that leaves its literature range.
    #[error(
        "`parameters.{key}`: [{low}, {high}] leaves the literature range [{lit_low}, {lit_high}] \
         {unit} ({reference})"
    )]
    OutsideLiterature {
        /// The key.
        key: String,
        /// The range asked for.
        low: f64,
        /// The range asked for.
        high: f64,
        /// The literature range.
        lit_low: f64,
        /// The literature range.
        lit_high: f64,
        /// The parameter's unit.
        unit: &'static str,
        /// Where the literature range comes from.
        reference: &'static str,
    },
    /// Bounds that are not finite or not increasing.
    #[error("`parameters.{key}`: low {low} must be finite and below high {high}")]
    BadBounds {
        /// The key.
        key: String,
        /// The lower bound.
        low: f64,
        /// The upper bound.
        high: f64,
    },
    /// A log-scaled range that does not stay above 0.
    #[error("`parameters.{key}`: `log = true` needs low > 0")]
    LogNeedsPositive {
        /// The key.
        key: String,
    },
    /// A grid parameter without `steps`.
    #[error("`parameters.{key}`: a grid needs `steps`")]
    GridNeedsSteps {
        /// The key.
        key: String,
    },
    /// A grid parameter with fewer than 2 steps.
    #[error("`parameters.{key}`: `steps` must be ≥ 2")]
    TooFewSteps {
        /// The key.
        key: String,
    },
    /// `steps` given to a random or TPE search.
    #[error("`parameters.{key}`: `steps` applies only to a grid")]
    StepsNotGrid {
        /// The key.
        key: String,
    },
}

fn resolve_parameters(
    spec: &SweepSpec,
    assist: &AssistParams,
) -> Result<Vec<Parameter>, ParameterError> {
    if spec.parameters.is_empty() {
        return Err(ParameterError::Empty);
    }
    let sensitivity = assistance_sensitivity();
    spec.parameters
        .iter()
        .map(|(key, range)| {
            let key_ = || key.clone();
            let (target, base) = if let Some((set, get)) = assist_key(key) {
                (Target::Assist(set), get(assist))
            } else if let Some(p) = sensitivity.iter().find(|p| p.key == key) {
                if range.low < p.low || range.high > p.high {
                    return Err(ParameterError::OutsideLiterature {
                        key: key_(),
                        low: range.low,
                        high: range.high,
                        lit_low: p.low,
                        lit_high: p.high,
                        unit: p.unit,
                        reference: p.source,
                    });
                }
                (Target::Task(*p), p.default)
            } else {
                let known: Vec<&str> = ASSIST_KEYS
                    .into_iter()
                    .chain(sensitivity.iter().map(|p| p.key))
                    .collect();
                return Err(ParameterError::Unknown { key: key_(), known });
            };
            if !(range.low.is_finite() && range.high.is_finite() && range.low < range.high) {
                return Err(ParameterError::BadBounds {
                    key: key_(),
                    low: range.low,
                    high: range.high,
                });
            }
            if range.log && range.low <= 0.0 {
                return Err(ParameterError::LogNeedsPositive { key: key_() });
            }
            match (spec.search.method, range.steps) {
                (Method::Grid, None) => return Err(ParameterError::GridNeedsSteps { key: key_() }),
                (Method::Grid, Some(s)) if s < 2 => {
                    return Err(ParameterError::TooFewSteps { key: key_() });
                }
                (Method::Random | Method::Tpe, Some(_)) => {
                    return Err(ParameterError::StepsNotGrid { key: key_() });
                }
                _ => {}
            }
            Ok(Parameter {
                key: key.clone(),
                range: range.clone(),
                target,
                base,
            })
        })
        .collect()
}

fn grid_size(parameters: &[Parameter]) -> u64 {
    parameters
        .iter()
        .map(|p| u64::from(p.range.steps.unwrap_or(1)))
        .try_fold(1u64, |a, b| a.checked_mul(b))
        .unwrap_or(u64::MAX)
}

fn from_unit(r: &RangeSpec, u: f64) -> f64 {
    if r.log {
        (r.low.ln() + u * (r.high.ln() - r.low.ln())).exp()
    } else {
        r.low + u * (r.high - r.low)
    }
}

/// An evaluated or planned point.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Point {
    /// Its number: 0 is the paper's parameters, then in the order the search made them.
    pub index: usize,
    /// The round it was asked in (0 for grid, random and the paper point).
    pub round: u32,
    /// One value per swept parameter, in key order.
    pub values: Vec<f64>,
}

/// A point's objectives: metric → summary (mean, 95 % interval) as `report.json` has them.
pub type PointMetrics = BTreeMap<Metric, microassist_report::MetricSummary>;

/// A point and its results.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Evaluated {
    /// The point.
    pub point: Point,
    /// Runs (tasks × model sets in the swept conditions).
    pub runs: usize,
    /// Its objectives (each metric's mean over the swept conditions' operators).
    pub metrics: PointMetrics,
    /// The weighted objective TPE minimises.
    pub objective: f64,
}

/// The points of round `round`, given every point evaluated before (they are numbered on from
/// `history`'s).
pub fn points_for_round(
    sweep: &Sweep,
    round: u32,
    history: &[Evaluated],
) -> Result<Vec<Point>, SweepError> {
    let first_index = history.len();
    let mut values = Vec::new();
    if round == 0 {
        values.push(sweep.paper_values());
    }
    values.extend(match sweep.spec.search.method {
        Method::Grid => grid_values(sweep),
        Method::Random => random_values(sweep)?,
        Method::Tpe => tpe_values(sweep, round, history)?,
    });
    Ok(values
        .into_iter()
        .enumerate()
        .map(|(k, values)| Point {
            index: first_index + k,
            round,
            values,
        })
        .collect())
}

fn invalid(sweep: &Sweep, message: String) -> SweepError {
    SweepError::Invalid {
        origin: sweep.origin.clone(),
        message,
    }
}

/// Every combination of the parameters' steps (the first parameter fastest) that the
/// assistance accepts.
fn grid_values(sweep: &Sweep) -> Vec<Vec<f64>> {
    let steps = |p: &Parameter| p.range.steps.unwrap_or(2);
    let mut out = Vec::new();
    let mut idx = vec![0u32; sweep.parameters.len()];
    'grid: loop {
        let values: Vec<f64> = sweep
            .parameters
            .iter()
            .zip(&idx)
            .map(|(p, &i)| from_unit(&p.range, f64::from(i) / f64::from(steps(p) - 1)))
            .collect();
        if sweep.assist_params(&values).is_ok() {
            out.push(values);
        }
        for (k, p) in sweep.parameters.iter().enumerate() {
            idx[k] += 1;
            if idx[k] < steps(p) {
                continue 'grid;
            }
            idx[k] = 0;
        }
        return out;
    }
}

/// `budget` uniform (log-uniform) draws from the sweep seed's stream, invalid ones redrawn.
fn random_values(sweep: &Sweep) -> Result<Vec<Vec<f64>>, SweepError> {
    let valid = |v: &[f64]| sweep.assist_params(v).is_ok();
    let mut rng = ChaCha8Rng::seed_from_u64(derive_seed(
        SWEEP_DOMAIN,
        &format!("{}/random", sweep.spec.seed),
    ));
    (0..sweep.spec.search.budget)
        .map(|_| {
            redraw(&valid, || {
                sweep
                    .parameters
                    .iter()
                    .map(|p| from_unit(&p.range, rng.random::<f64>()))
                    .collect()
            })
            .ok_or_else(|| invalid(sweep, no_valid_point()))
        })
        .collect()
}

/// Round `round`'s TPE points: one Parzen optimiser per parameter told every earlier point
/// inside the ranges, asked from a stream seeded by the sweep seed and the round.
fn tpe_values(
    sweep: &Sweep,
    round: u32,
    history: &[Evaluated],
) -> Result<Vec<Vec<f64>>, SweepError> {
    let s = &sweep.spec.search;
    let rounds = sweep.rounds();
    let per_round = (s.budget / rounds) as usize + usize::from(round < s.budget % rounds);
    let mut optimisers = sweep
        .parameters
        .iter()
        .map(|p| {
            let (lo, hi) = tpe_space(&p.range);
            tpe::range(lo, hi)
                .map(|r| tpe::TpeOptimizer::new(tpe::parzen_estimator(), r))
                .map_err(|e| invalid(sweep, format!("`parameters.{}`: {e}", p.key)))
        })
        .collect::<Result<Vec<_>, _>>()?;
    for e in history {
        for ((o, p), &v) in optimisers
            .iter_mut()
            .zip(&sweep.parameters)
            .zip(&e.point.values)
        {
            // The paper point may lie outside the swept range: TPE learns only from points
            // inside it.
            let t = to_tpe(&p.range, v);
            if t.is_finite() && e.objective.is_finite() {
                let _ = o.tell(t, e.objective);
            }
        }
    }
    let mut rng = rand_tpe::rngs::StdRng::seed_from_u64(derive_seed(
        SWEEP_DOMAIN,
        &format!("{}/tpe/{round}", sweep.spec.seed),
    ));
    let valid = |v: &[f64]| sweep.assist_params(v).is_ok();
    let mut out = Vec::with_capacity(per_round);
    for _ in 0..per_round {
        let mut failed = None;
        let values = redraw(&valid, || {
            optimisers
                .iter_mut()
                .zip(&sweep.parameters)
                .map(|(o, p)| match o.ask(&mut rng) {
                    Ok(t) => from_tpe(&p.range, t),
                    Err(e) => {
                        failed = Some(e.to_string());
                        f64::NAN
                    }
                })
                .collect()
        });
        if let Some(e) = failed {
            return Err(invalid(sweep, format!("TPE: {e}")));
        }
        out.push(values.ok_or_else(|| invalid(sweep, no_valid_point()))?);
    }
    Ok(out)
}

fn no_valid_point() -> String {
    format!(
        "no valid point in {MAX_REDRAWS} draws: the ranges leave (almost) no d2 < d1; narrow them"
    )
}

fn redraw(valid: &dyn Fn(&[f64]) -> bool, mut draw: impl FnMut() -> Vec<f64>) -> Option<Vec<f64>> {
    (0..MAX_REDRAWS).map(|_| draw()).find(|v| valid(v))
}

/// TPE searches in [lo, hi) of the value or of its log.
fn tpe_space(r: &RangeSpec) -> (f64, f64) {
    if r.log {
        (r.low.ln(), r.high.ln())
    } else {
        (r.low, r.high)
    }
}

fn to_tpe(r: &RangeSpec, v: f64) -> f64 {
    let (lo, hi) = tpe_space(r);
    let t = if r.log { v.ln() } else { v };
    if (lo..hi).contains(&t) { t } else { f64::NAN }
}

fn from_tpe(r: &RangeSpec, t: f64) -> f64 {
    if r.log { t.exp() } else { t }
}

/// One run of a point: the point, the task (plan index) and the model set.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
struct PointRun {
    point: usize,
    task: usize,
    model_set: usize,
}

/// The shard key of a point's task: `"{point}/{task key}"`.
pub fn unit_key(point: usize, task: &str) -> String {
    format!("{point}/{task}")
}

/// Runs every point's tasks (those `shard` owns) in batches on all cores and returns each
/// point's records in run order (plan order, then model set), by point position in `points`.
pub fn run_points(
    sweep: &Sweep,
    plan: &Plan,
    models: &[LoadedModels],
    points: &[Point],
    shard: Shard,
    progress: &dyn Progress,
) -> Result<Vec<Vec<TaskRecord>>, SweepError> {
    let seed = sweep.scenario.spec.seed;
    let tasks: Vec<usize> = (0..plan.tasks.len())
        .filter(|&i| sweep.conditions.contains(&plan.tasks[i].condition))
        .collect();
    let keys: Vec<String> = plan.tasks.iter().map(|t| task_key(seed, t)).collect();
    let sets = models.len().max(1);
    let mut runs = Vec::new();
    for (p, point) in points.iter().enumerate() {
        for &task in &tasks {
            if !shard.owns(&unit_key(point.index, &keys[task])) {
                continue;
            }
            let n = if plan.tasks[task].condition.needs_models() {
                sets
            } else {
                1
            };
            for model_set in 0..n {
                runs.push(PointRun {
                    point: p,
                    task,
                    model_set,
                });
            }
        }
    }
    let params: Vec<AssistParams> = points
        .iter()
        .map(|p| {
            sweep
                .assist_params(&p.values)
                .map_err(|e| invalid(sweep, format!("point {}: {e}", p.index)))
        })
        .collect::<Result<_, _>>()?;
    let mut out: Vec<Vec<TaskRecord>> = vec![Vec::new(); points.len()];
    progress.begin("sweep runs", runs.len() as u64);
    for chunk in runs.chunks(CHUNK) {
        let specs: Vec<TaskSpec> = chunk
            .iter()
            .map(|r| {
                let mut spec = plan.specs[r.task].clone();
                // The paper point runs the scenario as it is: an operator trait stays each
                // operator's own draw there (its listed value is the population's centre).
                let point = &points[r.point];
                if point.index != 0 {
                    for (p, &v) in sweep.parameters.iter().zip(&point.values) {
                        if let Target::Task(s) = p.target {
                            (s.apply)(&mut spec, v);
                        }
                    }
                }
                spec
            })
            .collect();
        let results = run_batch(
            &specs,
            |i, _| {
                let r = chunk[i];
                let task = &plan.tasks[r.task];
                let set = task
                    .condition
                    .needs_models()
                    .then(|| models.get(r.model_set).map(|m| &m.set))
                    .flatten();
                Ok::<_, RunError>(TaskSetup {
                    controller: task
                        .condition
                        .controller(set, &params[r.point])
                        .map_err(|e| RunError::env(format!("sweep task {}", task.index), e))?,
                    detail: Detail::Samples,
                })
            },
            |i, result| {
                let r = chunk[i];
                let task = &plan.tasks[r.task];
                let outcome = result.map_err(|e| {
                    RunError::env(
                        format!("sweep point {} task {}", points[r.point].index, task.index),
                        e,
                    )
                })?;
                progress.advance();
                let mut record = TaskRecord::new(task, &outcome.metrics);
                if task.condition.needs_models() {
                    record.training_seed = models.get(r.model_set).and_then(|m| m.training_seed);
                }
                Ok(record)
            },
        );
        for (r, record) in chunk.iter().zip(results) {
            out[r.point].push(record?);
        }
    }
    progress.end();
    Ok(out)
}

/// A point's objectives from its records (the benchmark's summary over the swept conditions).
pub fn evaluate(
    sweep: &Sweep,
    point: &Point,
    records: Vec<TaskRecord>,
) -> Result<Evaluated, SweepError> {
    let runs = records.len();
    let data = BenchData {
        conditions: sweep.conditions.clone(),
        operators: sweep.scenario.spec.operators.clone(),
        tasks: records,
        ..BenchData::default()
    };
    let json = summarise(&data)?;
    let mut metrics = PointMetrics::new();
    if let Some(c) = json.conditions.values().next() {
        for m in OBJECTIVES {
            if let Some(s) = c.metric(m) {
                let mut s = s.clone();
                // Per seed is in tasks.csv-like detail a sweep does not keep.
                s.per_seed.clear();
                metrics.insert(m, s);
            }
        }
    }
    let mut e = Evaluated {
        point: point.clone(),
        runs,
        metrics,
        objective: 0.0,
    };
    e.objective = sweep.objective(&e.metrics);
    Ok(e)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_listed_assistance_key_is_sweepable() {
        for key in ASSIST_KEYS {
            let (set, get) = assist_key(key).unwrap();
            let mut p = AssistParams::default();
            set(&mut p, 0.123);
            assert_eq!(get(&p), 0.123, "{key}");
        }
        assert!(assist_key("d4_um").is_none());
    }
}
