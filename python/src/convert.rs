//! What the envs and the benchmark share: building a task from Python's arguments, loading
//! models, errors as Python exceptions, vectors as NumPy arrays, metrics as dicts.

use std::path::PathBuf;

use microassist_envs::{
    Condition, DeviceKind, Info, ResetOptions, TaskMetrics, TaskSpec, default_operators,
    find_operator, load_operators,
};
use microassist_policies::{ModelSet, Vec3, synthetic_models};
use numpy::{PyArray1, PyArray2, PyArrayMethods};
use pyo3::exceptions::{PyRuntimeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::PyDict;

/// Any Rust error as a Python `ValueError` with its message (they name file and field).
pub fn value_err(e: impl std::fmt::Display) -> PyErr {
    PyValueError::new_err(e.to_string())
}

/// A failure while running as a Python `RuntimeError`.
pub fn runtime_err(e: impl std::fmt::Display) -> PyErr {
    PyRuntimeError::new_err(e.to_string())
}

/// Parses a condition name (`a`, `b`, `c`, `gmm_only`).
pub fn condition(name: &str) -> PyResult<Condition> {
    name.parse::<Condition>().map_err(value_err)
}

/// Parses a device name (`joystick`, `haptic`).
pub fn device(name: &str) -> PyResult<DeviceKind> {
    match name {
        "joystick" => Ok(DeviceKind::Joystick),
        "haptic" => Ok(DeviceKind::Haptic),
        _ => Err(PyValueError::new_err(format!(
            "device `{name}`: expected `joystick` or `haptic`"
        ))),
    }
}

/// The seed of the untrained models `models="synthetic"` names: one fixed set, so that every
/// env, vector env and user gets the same plumbing models (0: no reason to prefer another).
pub const SYNTHETIC_MODELS_SEED: u64 = 0;

/// Loads a models directory (gmm.json, lstm.json, lstm_absolute.json); `"synthetic"`: the
/// seeded untrained models of [`SYNTHETIC_MODELS_SEED`] (plumbing, never results; a directory
/// of that name is `./synthetic`).
pub fn load_models(dir: Option<PathBuf>) -> PyResult<Option<ModelSet>> {
    match dir {
        Some(d) if d.as_os_str() == "synthetic" => {
            Ok(Some(synthetic_models(SYNTHETIC_MODELS_SEED)))
        }
        Some(d) => ModelSet::load(&d)
            .map(Some)
            .map_err(|e| value_err(format!("models {}: {e}", d.display()))),
        None => Ok(None),
    }
}

/// The task as `microassist episode` builds it: `operator` from the embedded profiles (or
/// `operators`), on `device`, from `initial_height_um`, with the time limit and seed.
pub fn task_spec(
    operator: &str,
    operators: Option<PathBuf>,
    device: DeviceKind,
    initial_height_um: f64,
    time_limit_s: f64,
    seed: u64,
) -> PyResult<TaskSpec> {
    let profiles = match operators {
        Some(p) => load_operators(&p).map_err(value_err)?,
        None => default_operators(),
    };
    let op = find_operator(&profiles, operator).map_err(value_err)?;
    let spec = TaskSpec {
        time_limit_s,
        ..TaskSpec::new(op, device, initial_height_um, seed)
    };
    spec.validate("<arguments>").map_err(value_err)?;
    Ok(spec)
}

/// Gymnasium's `options` of a reset: `initial_height_um`, `initial_offset_xy_um`.
pub fn reset_options(options: Option<&Bound<'_, PyDict>>) -> PyResult<Option<ResetOptions>> {
    let Some(o) = options else {
        return Ok(None);
    };
    let mut r = ResetOptions::default();
    for (k, v) in o.iter() {
        let key: String = k.extract()?;
        match key.as_str() {
            "initial_height_um" => r.initial_height_um = Some(v.extract()?),
            "initial_offset_xy_um" => r.initial_offset_xy_um = Some(v.extract()?),
            _ => {
                return Err(PyValueError::new_err(format!(
                    "reset option `{key}`: expected initial_height_um or initial_offset_xy_um"
                )));
            }
        }
    }
    Ok(Some(r))
}

/// A vector as a float64 array of shape (3,).
pub fn vec3<'py>(py: Python<'py>, v: &Vec3) -> Bound<'py, PyArray1<f64>> {
    PyArray1::from_slice(py, v.as_slice())
}

/// Points as a float64 array of shape (n, 3).
pub fn points<'py>(py: Python<'py>, p: &[Vec3]) -> Bound<'py, PyArray2<f64>> {
    let flat: Vec<f64> = p.iter().flat_map(|v| [v.x, v.y, v.z]).collect();
    PyArray1::from_vec(py, flat)
        .reshape([p.len(), 3])
        .unwrap_or_else(|_| PyArray2::zeros(py, [0, 3], false))
}

/// A Python action as a vector of three finite-or-not floats (the envs refuse or zero the
/// non-finite).
pub fn action3(a: &Bound<'_, PyAny>) -> PyResult<Vec3> {
    let v: Vec<f64> = a.extract().or_else(|_| {
        a.call_method0("tolist")
            .and_then(|l| l.extract::<Vec<f64>>())
    })?;
    match v.as_slice() {
        [x, y, z] => Ok(Vec3::new(*x, *y, *z)),
        _ => Err(PyValueError::new_err(format!(
            "an action has 3 components, got {}",
            v.len()
        ))),
    }
}

/// The episode's attempts so far as Gymnasium's `info` dict.
pub fn info_dict<'py>(py: Python<'py>, info: &Info) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("polar_body_angle_rad", info.polar_body_angle_rad)?;
    d.set_item("attempts", info.attempts)?;
    d.set_item("successes", info.successes)?;
    d.set_item("collisions", info.collisions)?;
    d.set_item("misses", info.misses)?;
    d.set_item("completed", info.completed)?;
    Ok(d)
}

/// The metrics as a dict with exactly the keys of `microassist episode --json`.
pub fn metrics_dict<'py>(py: Python<'py>, m: &TaskMetrics) -> PyResult<Bound<'py, PyAny>> {
    let json = serde_json::to_string(m).map_err(runtime_err)?;
    py.import("json")?.call_method1("loads", (json,))
}

/// Writes seeded untrained models of the paper's shapes into `dir` (gmm.json, lstm.json,
/// lstm_absolute.json): for tests and plumbing, never for the assistance itself.
#[pyfunction]
pub fn write_synthetic_models(dir: PathBuf, seed: u64) -> PyResult<()> {
    std::fs::create_dir_all(&dir).map_err(|e| value_err(format!("{}: {e}", dir.display())))?;
    synthetic_models(seed).save(&dir).map_err(value_err)
}

/// The names of the embedded operator profiles (`expert`, `A`–`F`).
#[pyfunction]
pub fn operator_names() -> Vec<String> {
    default_operators().into_iter().map(|o| o.name).collect()
}

/// Records the scripted expert's demonstrations (seed `seed`: the paper's 1470 + 630 samples,
/// as `microassist demo --seed SEED`) and trains the GMM and both LSTMs on them with the
/// default config (the paper's 2 × 32, as `microassist train --seed SEED`) into `dir` (created;
/// gmm.json, lstm.json, lstm_absolute.json, training-report.json). Returns the training's wall
/// time, s. About 15 s on a 2-core machine; the GIL is released meanwhile.
#[pyfunction]
pub fn train_models(py: Python<'_>, dir: PathBuf, seed: u64) -> PyResult<f64> {
    use microassist_training::pipeline::{TrainConfig, train_models};
    use microassist_training::record::{RecordOptions, record_expert_set};
    let (models, report) = py
        .detach(|| {
            let opts = RecordOptions {
                seed,
                ..RecordOptions::default()
            };
            let rec = record_expert_set(&opts, &mut |_, _| {})
                .map_err(|e| format!("recording expert demonstrations: {e}"))?;
            let config = TrainConfig {
                seed,
                ..TrainConfig::default()
            };
            train_models(&rec.demos, &config, &mut |_| {}).map_err(|e| format!("training: {e}"))
        })
        .map_err(runtime_err)?;
    std::fs::create_dir_all(&dir).map_err(|e| value_err(format!("{}: {e}", dir.display())))?;
    models.save(&dir).map_err(value_err)?;
    let json = serde_json::to_string_pretty(&report).map_err(runtime_err)?;
    let path = dir.join("training-report.json");
    std::fs::write(&path, json + "\n")
        .map_err(|e| value_err(format!("{}: {e}", path.display())))?;
    Ok(report.wall_s)
}
