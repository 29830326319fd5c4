//! `microassist.bench`: a scenario through the library's runner with a Python assistance policy
//! as the condition `external`, beside the scenario's own conditions, into the same report.
//!
//! The policy is called as `policy(obs)` once per control tick of every external task, with the
//! assistance env's observation keys (`t_s`, `cell_top_um`, `pipette_um`, `holding_um`,
//! `nearest_ideal_um`, and `ideal_points_um` when the run has models), and returns `A(t)` in µm
//! (three numbers), which the paper's force and display rules turn into what the operator gets.
//! `make_policy()` instead is called once per task and returns that task's policy (for a policy
//! with state). Tasks run on all cores; calls into Python take the GIL, so Python's own work is
//! serialised. An exception stops using the policy: the task gets no assistance from then on
//! and `bench` raises the first exception once the run is over.

use std::path::PathBuf;
use std::sync::{Arc, Mutex};
use std::time::Instant;

use microassist_bench::runner::{self, ModelChoice, RunOptions, Silent};
use microassist_bench::scenario::Scenario;
use microassist_envs::{
    AssistRules, Condition, ExternalController, ExternalFactory, PolicyInput, with_external,
};
use microassist_policies::{Controller, Vec3};
use pyo3::prelude::*;
use pyo3::types::PyDict;

use crate::convert::{points, runtime_err, value_err, vec3};

/// The first exception a policy raised.
type FirstError = Arc<Mutex<Option<PyErr>>>;

fn policy_obs<'py>(py: Python<'py>, p: &PolicyInput<'_>) -> PyResult<Bound<'py, PyDict>> {
    let i = p.input;
    let d = PyDict::new(py);
    d.set_item("t_s", numpy::PyArray1::from_slice(py, &[i.t_s]))?;
    d.set_item("cell_top_um", vec3(py, &i.cell_top_um))?;
    d.set_item("pipette_um", vec3(py, &i.pipette_um))?;
    d.set_item("holding_um", vec3(py, &i.holding_um))?;
    let nearest = p
        .nearest
        .and_then(|k| p.ideal_points_um.get(k).copied())
        .unwrap_or(i.pipette_um);
    d.set_item("nearest_ideal_um", vec3(py, &nearest))?;
    if !p.ideal_points_um.is_empty() {
        d.set_item("ideal_points_um", points(py, p.ideal_points_um))?;
    }
    Ok(d)
}

/// Calls `policy` for one tick; an exception is kept in `first` and gives no assistance.
fn ask(policy: &Py<PyAny>, p: &PolicyInput<'_>, first: &FirstError) -> Vec3 {
    if first.lock().map(|e| e.is_some()).unwrap_or(true) {
        return Vec3::repeat(f64::NAN);
    }
    Python::attach(|py| {
        let r = policy_obs(py, p)
            .and_then(|obs| policy.bind(py).call1((obs,)))
            .and_then(|a| crate::convert::action3(&a));
        r.unwrap_or_else(|e| {
            if let Ok(mut slot) = first.lock() {
                slot.get_or_insert(e);
            }
            Vec3::repeat(f64::NAN)
        })
    })
}

/// Runs `scenario` with the Python policy as condition `external` into the report folder `out`
/// (which must not exist or be empty). `models`: a models directory or `"synthetic"` (default:
/// the scenario's `[models]` source). Returns `{"out", "written", "episodes", "wall_s"}`.
#[pyfunction]
#[pyo3(signature = (scenario, out, policy=None, make_policy=None, models=None))]
pub fn bench<'py>(
    py: Python<'py>,
    scenario: PathBuf,
    out: PathBuf,
    policy: Option<Py<PyAny>>,
    make_policy: Option<Py<PyAny>>,
    models: Option<String>,
) -> PyResult<Bound<'py, PyDict>> {
    let start = Instant::now();
    let source = match (policy, make_policy) {
        (Some(p), None) => Source::Shared(p),
        (None, Some(f)) => Source::PerTask(f),
        _ => {
            return Err(value_err(
                "give exactly one of policy= (a function of obs) or make_policy= \
                 (a function returning one per task)",
            ));
        }
    };
    runner::plan::refuse_non_empty(&out).map_err(value_err)?;
    let mut sc = Scenario::load(&scenario).map_err(value_err)?;
    if !sc.spec.conditions.contains(&Condition::External) {
        sc.spec.conditions.push(Condition::External);
    }
    let options = RunOptions {
        out: out.clone(),
        models: models.map(|m| match m.as_str() {
            "synthetic" => ModelChoice::Synthetic,
            dir => ModelChoice::Dir(PathBuf::from(dir)),
        }),
        rrd: None,
    };
    let first: FirstError = Arc::new(Mutex::new(None));
    let source = Arc::new(source);
    let factory: Arc<ExternalFactory> = {
        let first = first.clone();
        Arc::new(move |set, params| {
            let rules = AssistRules::new(params.clone(), set.map(|m| m.gmm.clone()))?;
            let policy = source.policy(&first);
            let first = first.clone();
            let c: Box<dyn Controller> = Box::new(ExternalController::new(
                rules,
                move |p: &PolicyInput<'_>| match &policy {
                    Some(pol) => ask(pol, p, &first),
                    None => Vec3::repeat(f64::NAN),
                },
            ));
            Ok(c)
        })
    };
    let summary = py.detach(|| {
        with_external(factory, || {
            runner::run_scenario(start, &sc, &options, &Silent)
        })
    });
    if let Some(e) = first.lock().ok().and_then(|mut s| s.take()) {
        return Err(e);
    }
    let summary = summary.map_err(runtime_err)?;
    let d = PyDict::new(py);
    d.set_item("out", out)?;
    let written: Vec<String> = summary
        .written
        .iter()
        .map(|f| f.path.display().to_string())
        .collect();
    d.set_item("written", written)?;
    d.set_item("episodes", summary.episodes)?;
    d.set_item("wall_s", summary.wall_s)?;
    Ok(d)
}

/// Where a task's policy comes from.
enum Source {
    /// One stateless function for every task.
    Shared(Py<PyAny>),
    /// A factory called once per task.
    PerTask(Py<PyAny>),
}

impl Source {
    /// The policy of a new task; `None` (no assistance) after a factory's exception, kept in
    /// `first`.
    fn policy(&self, first: &FirstError) -> Option<Py<PyAny>> {
        Python::attach(|py| match self {
            Self::Shared(p) => Some(p.clone_ref(py)),
            Self::PerTask(f) => match f.bind(py).call0() {
                Ok(p) => Some(p.unbind()),
                Err(e) => {
                    if let Ok(mut slot) = first.lock() {
                        slot.get_or_insert(e);
                    }
                    None
                }
            },
        })
    }
}
