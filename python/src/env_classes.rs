//! The two single envs as Python classes: thin wrappers over envs' [`AssistanceEnv`] and
//! [`OperatorEnv`] that turn their typed observations into dicts of NumPy arrays (the keys of
//! the Gymnasium `Dict` spaces in `microassist/envs.py`).

use std::path::PathBuf;
use std::sync::Mutex;

use microassist_envs::{
    AssistActionKind, AssistanceEnv, AssistanceObs, EnvError, Info, OperatorEnv, OperatorObs,
    ResetOptions, TaskMetrics, TaskSpec, Transition,
};
use microassist_policies::{AssistParams, Vec3};
use microassist_sim::TickReport;

use pyo3::prelude::*;
use pyo3::types::{PyDict, PyTuple};

use microassist_bench::scenario::load_assistance;
use microassist_envs::TaskOutcome;
#[cfg(feature = "rerun")]
use microassist_io::recording::{Recording, refuse_existing, task_prefix};

#[cfg(feature = "rerun")]
use crate::convert::runtime_err;
use crate::convert::{
    action3, condition, device, info_dict, load_models, metrics_dict, points, reset_options,
    task_spec, value_err, vec3,
};
#[cfg(feature = "rerun")]
use std::path::Path;

/// The assistance env's observation as a dict.
pub fn assist_obs<'py>(
    py: Python<'py>,
    o: &AssistanceObs,
    with_ideal: bool,
) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("t_s", numpy::PyArray1::from_slice(py, &[o.t_s]))?;
    d.set_item("cell_top_um", vec3(py, &o.cell_top_um))?;
    d.set_item("pipette_um", vec3(py, &o.pipette_um))?;
    d.set_item("holding_um", vec3(py, &o.holding_um))?;
    d.set_item("nearest_ideal_um", vec3(py, &o.nearest_ideal_um))?;
    d.set_item(
        "reference_assistance_um",
        vec3(py, &o.reference_assistance_um),
    )?;
    if with_ideal {
        d.set_item("ideal_points_um", points(py, &o.ideal_points_um))?;
    }
    Ok(d)
}

/// The operator env's observation as a dict.
fn operate_obs<'py>(py: Python<'py>, o: &OperatorObs) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("t_s", numpy::PyArray1::from_slice(py, &[o.t_s]))?;
    d.set_item("cell_top_um", vec3(py, &o.cell_top_um))?;
    d.set_item(
        "polar_body_angle_rad",
        numpy::PyArray1::from_slice(py, &[o.polar_body_angle_rad]),
    )?;
    d.set_item("pipette_um", vec3(py, &o.pipette_um))?;
    d.set_item("holding_um", vec3(py, &o.holding_um))?;
    d.set_item(
        "assistance_xy_um",
        numpy::PyArray1::from_slice(py, &o.assistance_xy_um),
    )?;
    d.set_item(
        "nearest_ideal_xy_um",
        numpy::PyArray1::from_slice(py, &o.nearest_ideal_xy_um),
    )?;
    d.set_item("colour", i64::from(o.colour))?;
    d.set_item("force_n", vec3(py, &o.force_n))?;
    Ok(d)
}

/// What the two env classes share: typed reset and step, metrics, the scene, and the
/// observation as a dict.
trait TypedEnv {
    type Obs;
    fn reset(
        &mut self,
        seed: Option<u64>,
        options: Option<&ResetOptions>,
    ) -> Result<(Self::Obs, Info), EnvError>;
    fn step(&mut self, action: &Vec3) -> Result<(Self::Obs, Transition), EnvError>;
    fn metrics(&self) -> Result<TaskMetrics, EnvError>;
    fn scene(&self) -> Option<&TickReport>;
    fn spec(&self) -> &TaskSpec;
    fn params(&self) -> &AssistParams;
    fn obs<'py>(&self, py: Python<'py>, o: &Self::Obs) -> PyResult<Bound<'py, PyDict>>;
    // only a recording (the `rerun` feature) keeps the scenes
    #[cfg(feature = "rerun")]
    fn keep_scenes(&mut self, keep: bool);
    fn take_outcome(&mut self) -> Option<(TaskSpec, TaskOutcome)>;
}

impl TypedEnv for AssistanceEnv {
    type Obs = AssistanceObs;
    fn reset(
        &mut self,
        seed: Option<u64>,
        options: Option<&ResetOptions>,
    ) -> Result<(AssistanceObs, Info), EnvError> {
        AssistanceEnv::reset(self, seed, options)
    }
    fn step(&mut self, action: &Vec3) -> Result<(AssistanceObs, Transition), EnvError> {
        AssistanceEnv::step(self, action)
    }
    fn metrics(&self) -> Result<TaskMetrics, EnvError> {
        AssistanceEnv::metrics(self)
    }
    fn scene(&self) -> Option<&TickReport> {
        AssistanceEnv::scene(self)
    }
    fn spec(&self) -> &TaskSpec {
        AssistanceEnv::spec(self)
    }
    fn params(&self) -> &AssistParams {
        AssistanceEnv::params(self)
    }
    fn obs<'py>(&self, py: Python<'py>, o: &AssistanceObs) -> PyResult<Bound<'py, PyDict>> {
        assist_obs(py, o, self.ideal_point_count() > 0)
    }
    #[cfg(feature = "rerun")]
    fn keep_scenes(&mut self, keep: bool) {
        AssistanceEnv::keep_scenes(self, keep);
    }
    fn take_outcome(&mut self) -> Option<(TaskSpec, TaskOutcome)> {
        AssistanceEnv::take_outcome(self)
    }
}

impl TypedEnv for OperatorEnv {
    type Obs = OperatorObs;
    fn reset(
        &mut self,
        seed: Option<u64>,
        options: Option<&ResetOptions>,
    ) -> Result<(OperatorObs, Info), EnvError> {
        OperatorEnv::reset(self, seed, options)
    }
    fn step(&mut self, action: &Vec3) -> Result<(OperatorObs, Transition), EnvError> {
        OperatorEnv::step(self, action)
    }
    fn metrics(&self) -> Result<TaskMetrics, EnvError> {
        OperatorEnv::metrics(self)
    }
    fn scene(&self) -> Option<&TickReport> {
        OperatorEnv::scene(self)
    }
    fn spec(&self) -> &TaskSpec {
        OperatorEnv::spec(self)
    }
    fn params(&self) -> &AssistParams {
        OperatorEnv::params(self)
    }
    fn obs<'py>(&self, py: Python<'py>, o: &OperatorObs) -> PyResult<Bound<'py, PyDict>> {
        operate_obs(py, o)
    }
    #[cfg(feature = "rerun")]
    fn keep_scenes(&mut self, keep: bool) {
        OperatorEnv::keep_scenes(self, keep);
    }
    fn take_outcome(&mut self) -> Option<(TaskSpec, TaskOutcome)> {
        OperatorEnv::take_outcome(self)
    }
}

/// `(obs, info)` of a reset with Gymnasium's `options`.
fn reset_py<'py, E: TypedEnv>(
    env: &mut E,
    py: Python<'py>,
    seed: Option<u64>,
    options: Option<&Bound<'py, PyDict>>,
) -> PyResult<Bound<'py, PyTuple>> {
    let opts = reset_options(options)?;
    let (obs, info) = env.reset(seed, opts.as_ref()).map_err(value_err)?;
    (env.obs(py, &obs)?, info_dict(py, &info)?).into_pyobject(py)
}

/// `(obs, reward, terminated, truncated, info)`, the metrics in `info` once the episode ended
/// (and the episode logged into `rec`, when recording).
fn step_py<'py, E: TypedEnv>(
    env: &mut E,
    rec: &mut Option<Rrd>,
    py: Python<'py>,
    action: &Bound<'py, PyAny>,
) -> PyResult<Bound<'py, PyTuple>> {
    let a = action3(action)?;
    let (obs, t) = env.step(&a).map_err(value_err)?;
    let info = info_dict(py, &t.info)?;
    if t.terminated || t.truncated {
        info.set_item(
            "metrics",
            metrics_dict(py, &env.metrics().map_err(value_err)?)?,
        )?;
        // only a recording env gives its episode up (else a step after the end says so)
        if let Some(r) = rec.as_mut()
            && let Some((spec, outcome)) = env.take_outcome()
        {
            r.record(&spec, &outcome, env.params())?;
        }
    }
    (
        env.obs(py, &obs)?,
        t.reward,
        t.terminated,
        t.truncated,
        info,
    )
        .into_pyobject(py)
}

/// A rerun recording of every episode an env runs (`render_mode="rerun"`), saved by `close`.
#[cfg(feature = "rerun")]
pub struct Rrd {
    /// Where `close` writes it (`None`: only [`Rrd::save`] does).
    path: Option<PathBuf>,
    label: &'static str,
    recording: Recording,
}

#[cfg(feature = "rerun")]
impl Rrd {
    /// Refuses an existing `path` now, before any episode runs.
    fn new(path: Option<PathBuf>, label: &'static str) -> PyResult<Self> {
        if let Some(p) = &path {
            refuse_existing(p).map_err(value_err)?;
        }
        let recording = Recording::new(&format!("microassist {label} env")).map_err(value_err)?;
        Ok(Self {
            path,
            label,
            recording,
        })
    }

    /// Logs one finished episode (the prefix gets the episode number if a seed repeats).
    fn record(
        &mut self,
        spec: &TaskSpec,
        outcome: &TaskOutcome,
        params: &AssistParams,
    ) -> PyResult<()> {
        let mut prefix = task_prefix(
            self.label,
            &spec.operator.name,
            spec.initial_height_um,
            spec.seed,
        );
        if self.recording.tasks().any(|t| t == prefix) {
            prefix = format!("{prefix}_episode{}", self.recording.tasks().len());
        }
        self.recording
            .record_task(&prefix, spec, outcome, params)
            .map(|_| ())
            .map_err(runtime_err)
    }

    /// Writes the recording to `path` (must not exist); returns its size, bytes.
    fn save(self, path: &Path) -> PyResult<u64> {
        refuse_existing(path).map_err(value_err)?;
        self.recording.save(path).map_err(runtime_err)
    }
}

/// Without the `rerun` feature there is no recording: [`start_recording`] refuses to start one,
/// so no value of this type exists.
#[cfg(not(feature = "rerun"))]
pub enum Rrd {}

#[cfg(not(feature = "rerun"))]
impl Rrd {
    fn record(
        &mut self,
        _spec: &TaskSpec,
        _outcome: &TaskOutcome,
        _params: &AssistParams,
    ) -> PyResult<()> {
        match *self {}
    }
}

/// What asking for a recording says in a build without the `rerun` feature.
#[cfg(not(feature = "rerun"))]
const NO_RERUN: &str = "render_mode=\"rerun\" needs the rerun recordings, which this build of \
    microassist leaves out: build the package with the `rerun` feature \
    (MATURIN_PEP517_ARGS=\"--features rerun\" pip install ./python, or maturin build --release \
    --features rerun)";

/// Starts recording (`record`) the episodes, for `close` to write into `rrd` (if given).
#[cfg(not(feature = "rerun"))]
fn start_recording<E: TypedEnv>(
    _env: &mut E,
    record: bool,
    _rrd: Option<PathBuf>,
    _label: &'static str,
) -> PyResult<Option<Rrd>> {
    if record {
        return Err(pyo3::exceptions::PyValueError::new_err(NO_RERUN));
    }
    Ok(None)
}

/// Starts recording (`record`) the episodes, for `close` to write into `rrd` (if given).
#[cfg(feature = "rerun")]
fn start_recording<E: TypedEnv>(
    env: &mut E,
    record: bool,
    rrd: Option<PathBuf>,
    label: &'static str,
) -> PyResult<Option<Rrd>> {
    if !record {
        return Ok(None);
    }
    env.keep_scenes(true);
    Rrd::new(rrd, label).map(Some)
}

/// Writes the recording into `path`, or its `rrd` when `path` is `None`; the bytes written
/// (`None`: no recording, or nowhere to write it). The recording ends here either way.
#[cfg(not(feature = "rerun"))]
fn save_recording(rec: &mut Option<Rrd>, _path: Option<PathBuf>) -> PyResult<Option<u64>> {
    match rec.take() {
        Some(r) => match r {},
        None => Ok(None),
    }
}

/// Writes the recording into `path`, or its `rrd` when `path` is `None`; the bytes written
/// (`None`: no recording, or nowhere to write it). The recording ends here either way.
#[cfg(feature = "rerun")]
fn save_recording(rec: &mut Option<Rrd>, path: Option<PathBuf>) -> PyResult<Option<u64>> {
    let Some(r) = rec.take() else {
        return Ok(None);
    };
    match path.or_else(|| r.path.clone()) {
        Some(p) => r.save(&p).map(Some),
        None => Ok(None),
    }
}

/// The ground truth of the last tick, or `None` before the first reset.
fn scene_py<'py, E: TypedEnv>(env: &E, py: Python<'py>) -> PyResult<Option<Bound<'py, PyDict>>> {
    let radius = env.spec().sim.radius_um();
    env.scene().map(|r| scene_dict(py, r, radius)).transpose()
}

/// The ground truth of a tick for the top-view render: cell centre and radius, polar body, tip,
/// holding pipette (µm).
pub fn scene_dict<'py>(
    py: Python<'py>,
    r: &TickReport,
    radius_um: f64,
) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("cell_centre_um", vec3(py, &r.cell_centre_um))?;
    d.set_item("cell_radius_um", radius_um)?;
    d.set_item("polar_body_um", vec3(py, &r.polar_body_um))?;
    d.set_item("tip_um", vec3(py, &r.tip_um))?;
    d.set_item("holding_um", vec3(py, &r.holding_um))?;
    d.set_item("polar_body_angle_rad", r.polar_body_angle_rad)?;
    Ok(d)
}

fn action_kind(name: &str) -> PyResult<AssistActionKind> {
    match name {
        "vector" => Ok(AssistActionKind::Vector),
        "force" => Ok(AssistActionKind::Force),
        _ => Err(pyo3::exceptions::PyValueError::new_err(format!(
            "action `{name}`: expected `vector` (A(t), µm) or `force` (N)"
        ))),
    }
}

/// The assistance env's constructor arguments: one dict with these keys, as
/// `microassist.envs.assist_arguments` builds it from the Python keywords (shared with the
/// vector env).
#[derive(FromPyObject)]
#[pyo3(from_item_all)]
pub struct AssistArgs {
    /// `operator`: the operator profile's name.
    pub operator: String,
    /// `condition`: the reference condition, if any.
    pub condition: Option<String>,
    /// `models`: the models directory (synthetic models without one).
    pub models: Option<PathBuf>,
    /// `operators`: an operator profiles file (the embedded profiles without one).
    pub operators: Option<PathBuf>,
    /// `device`: `joystick` or `haptic` (haptic without one).
    pub device: Option<String>,
    /// `initial_height_um`.
    pub initial_height_um: f64,
    /// `time_limit_s`.
    pub time_limit_s: f64,
    /// `seed` (0 without one; `reset(seed=…)` sets each episode's).
    #[pyo3(default)]
    pub seed: u64,
    /// `action`: `vector` or `force`.
    pub action: String,
    /// `assistance=` as a file ([`assistance`]).
    #[pyo3(default)]
    pub assistance_file: Option<PathBuf>,
    /// `assistance=` as the five values ([`assistance`]).
    #[pyo3(default)]
    pub assistance_params: Option<ParamsArg>,
}

/// The five assistance parameters as a dict.
#[derive(FromPyObject)]
#[pyo3(from_item_all)]
pub struct ParamsArg {
    d1_um: f64,
    d2_um: f64,
    beta: f64,
    f_max_n: f64,
    d3_um: f64,
}

/// `assistance=` of the envs: an assistance file (`assistance_file`: what `microassist sweep`
/// writes, or a scenario file) or the five values (`assistance_params`: a dict with `d1_um`,
/// `d2_um`, `beta`, `f_max_n`, `d3_um`); neither: the paper's values. Validated: the error
/// names the file, line and key, or the field.
pub fn assistance(file: &Option<PathBuf>, params: &Option<ParamsArg>) -> PyResult<AssistParams> {
    match (file, params) {
        (Some(_), Some(_)) => Err(value_err("assistance: a file or the parameters, not both")),
        (Some(f), None) => load_assistance(f).map_err(value_err),
        (None, Some(p)) => {
            let params = AssistParams {
                d1_um: p.d1_um,
                d2_um: p.d2_um,
                beta: p.beta,
                f_max_n: p.f_max_n,
                d3_um: p.d3_um,
            };
            params
                .validate()
                .map_err(|e| value_err(format!("assistance: {e}")))?;
            Ok(params)
        }
        (None, None) => Ok(AssistParams::default()),
    }
}

/// Builds the typed assistance env from the Python arguments (shared with the vector env).
pub fn build_assistance(args: &AssistArgs) -> PyResult<AssistanceEnv> {
    let AssistArgs {
        operator,
        condition: condition_name,
        models,
        operators,
        device: device_name,
        initial_height_um,
        time_limit_s,
        seed,
        action,
        assistance_file,
        assistance_params,
    } = args;
    let (initial_height_um, time_limit_s, seed) = (*initial_height_um, *time_limit_s, *seed);
    let (models, operators) = (models.clone(), operators.clone());
    let params = assistance(assistance_file, assistance_params)?;
    let reference = condition_name.as_deref().map(condition).transpose()?;
    let dev = match device_name {
        Some(d) => device(d)?,
        None => microassist_envs::DeviceKind::Haptic,
    };
    let spec = task_spec(
        operator,
        operators,
        dev,
        initial_height_um,
        time_limit_s,
        seed,
    )?;
    AssistanceEnv::new(
        spec,
        load_models(models)?,
        reference,
        params,
        action_kind(action)?,
    )
    .map_err(value_err)
}

/// The assistance env (`microassist/Assist-v0`'s core): a scripted operator operates, the
/// caller is the assistance.
#[pyclass(module = "microassist._native")]
pub struct AssistEnv {
    /// In a mutex only to make the class `Sync` (Python holds it; every method has `&mut`).
    env: Mutex<AssistanceEnv>,
    /// The recording of `render_mode="rerun"` (`rrd=`).
    rec: Mutex<Option<Rrd>>,
}

#[pymethods]
impl AssistEnv {
    /// Built from `args`, the dict `microassist.envs.assist_arguments` makes of the Python
    /// keywords ([`AssistArgs`]); `record`/`rrd`: `render_mode="rerun"`.
    #[new]
    #[pyo3(signature = (args, record=false, rrd=None))]
    fn new(args: AssistArgs, record: bool, rrd: Option<PathBuf>) -> PyResult<Self> {
        let mut env = build_assistance(&args)?;
        let rec = start_recording(&mut env, record, rrd, "assist")?;
        Ok(Self {
            env: Mutex::new(env),
            rec: Mutex::new(rec),
        })
    }

    /// Writes the recording of the episodes that ended (`record=True`) into `path`, or into
    /// `rrd` when `path` is `None`; returns the bytes written (`None`: nothing recorded or no
    /// file named). The recording ends.
    #[pyo3(signature = (path=None))]
    fn save_recording(&mut self, path: Option<PathBuf>) -> PyResult<Option<u64>> {
        save_recording(inner(&mut self.rec), path)
    }

    /// Number of ideal points in the observation (0: no `ideal_points_um` key).
    #[getter]
    fn ideal_point_count(&mut self) -> usize {
        inner(&mut self.env).ideal_point_count()
    }

    /// The time limit, s.
    #[getter]
    fn time_limit_s(&mut self) -> f64 {
        inner(&mut self.env).spec().time_limit_s
    }

    /// The assistance parameters' f_max, N (the force action's bound).
    #[getter]
    fn f_max_n(&mut self) -> f64 {
        inner(&mut self.env).params().f_max_n
    }

    /// `(obs, info)`.
    #[pyo3(signature = (seed=None, options=None))]
    fn reset<'py>(
        &mut self,
        py: Python<'py>,
        seed: Option<u64>,
        options: Option<&Bound<'py, PyDict>>,
    ) -> PyResult<Bound<'py, PyTuple>> {
        reset_py(inner(&mut self.env), py, seed, options)
    }

    /// `(obs, reward, terminated, truncated, info)`.
    fn step<'py>(
        &mut self,
        py: Python<'py>,
        action: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyTuple>> {
        step_py(inner(&mut self.env), inner(&mut self.rec), py, action)
    }

    /// The episode's metrics now (the keys of `microassist episode --json`).
    fn metrics<'py>(&mut self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        metrics_dict(
            py,
            &TypedEnv::metrics(inner(&mut self.env)).map_err(value_err)?,
        )
    }

    /// The last step's force (N) and displayed `P_A` (µm), or `None` before the first step.
    fn last_output<'py>(&mut self, py: Python<'py>) -> PyResult<Option<Bound<'py, PyDict>>> {
        let Some(o) = inner(&mut self.env).last_output() else {
            return Ok(None);
        };
        let d = PyDict::new(py);
        d.set_item("force_n", vec3(py, &o.force_n))?;
        d.set_item(
            "assistance_position_um",
            vec3(py, &o.assistance_position_um),
        )?;
        d.set_item(
            "colour",
            i64::from(microassist_envs::agent_envs::colour_index(o.colour)),
        )?;
        Ok(Some(d))
    }

    /// The ground truth of the last tick (for rendering), or `None` before the first reset.
    fn scene<'py>(&mut self, py: Python<'py>) -> PyResult<Option<Bound<'py, PyDict>>> {
        scene_py(inner(&mut self.env), py)
    }
}

/// The operator env's constructor arguments: one dict with these keys, as
/// `microassist.envs.OperateEnv` builds it from its keywords.
#[derive(FromPyObject)]
#[pyo3(from_item_all)]
pub struct OperateArgs {
    /// `condition`: `a`, `b`, `c`, `gmm_only`.
    pub condition: String,
    /// `device`: `joystick` or `haptic` (the condition's device without one).
    pub device: Option<String>,
    /// `models`: the models directory (synthetic models without one).
    pub models: Option<PathBuf>,
    /// `operator`: the profile whose hand and perception the env models (`expert` by default).
    pub operator: String,
    /// `operators`: an operator profiles file.
    pub operators: Option<PathBuf>,
    /// `initial_height_um`.
    pub initial_height_um: f64,
    /// `time_limit_s`.
    pub time_limit_s: f64,
    /// `seed` (0 without one).
    #[pyo3(default)]
    pub seed: u64,
    /// `assistance=` as a file ([`assistance`]).
    #[pyo3(default)]
    pub assistance_file: Option<PathBuf>,
    /// `assistance=` as the five values ([`assistance`]).
    #[pyo3(default)]
    pub assistance_params: Option<ParamsArg>,
    /// `observe_image`: add the microscope frame to every observation as `"microscope"`, a
    /// uint8 array (96, 96, 1), 0 black … 255 white, row 0 at +y (envs' `brightfield`). Off
    /// by default.
    #[pyo3(default)]
    pub observe_image: bool,
}

/// The operator env's task, condition, models and assistance parameters from the Python
/// arguments (shared with the vector env, which builds one env per seed from them).
pub struct OperatorParts {
    /// The task (its seed: `args`' seed).
    pub spec: TaskSpec,
    /// The condition whose controller runs on the agent's pipette.
    pub condition: microassist_envs::Condition,
    /// The models, if any.
    pub models: Option<microassist_policies::ModelSet>,
    /// The assistance parameters.
    pub params: AssistParams,
}

impl OperatorParts {
    /// The operator env of these parts with its seed sequence starting at `seed`.
    pub fn env(&self, seed: u64) -> PyResult<OperatorEnv> {
        let mut spec = self.spec.clone();
        spec.seed = seed;
        OperatorEnv::new(
            spec,
            self.condition,
            self.models.clone(),
            self.params.clone(),
        )
        .map_err(value_err)
    }
}

/// Checks and loads the operator env's arguments ([`OperatorParts`]).
pub fn operator_parts(args: OperateArgs) -> PyResult<OperatorParts> {
    let OperateArgs {
        condition,
        device,
        models,
        operator,
        operators,
        initial_height_um,
        time_limit_s,
        seed,
        assistance_file,
        assistance_params,
        // the image is the Python class's, not the env's: `OperateEnv::new` keeps it
        observe_image: _,
    } = args;
    let params = assistance(&assistance_file, &assistance_params)?;
    let c = crate::convert::condition(condition.as_str())?;
    let dev = match device.as_deref() {
        Some(d) => crate::convert::device(d)?,
        None => c.device(),
    };
    let spec = task_spec(
        &operator,
        operators,
        dev,
        initial_height_um,
        time_limit_s,
        seed,
    )?;
    Ok(OperatorParts {
        spec,
        condition: c,
        models: load_models(models)?,
        params,
    })
}

/// Builds the typed operator env from the Python arguments.
pub fn build_operator(args: OperateArgs) -> PyResult<OperatorEnv> {
    let seed = args.seed;
    operator_parts(args)?.env(seed)
}

/// The operator env (`microassist/Operate-v0`'s core): the caller operates the device.
#[pyclass(module = "microassist._native")]
pub struct OperateEnv {
    /// In a mutex only to make the class `Sync`.
    env: Mutex<OperatorEnv>,
    /// The recording of `render_mode="rerun"` (`rrd=`).
    rec: Mutex<Option<Rrd>>,
    /// `observe_image` ([`OperateArgs`]).
    observe_image: bool,
}

/// The microscope frame of the last tick as a uint8 array (FRAME_PX, FRAME_PX, 1), or `None`
/// before the first reset.
fn microscope_py<'py>(env: &OperatorEnv, py: Python<'py>) -> Option<Bound<'py, PyAny>> {
    let n = microassist_envs::brightfield::FRAME_PX;
    let frame = env.microscope_frame()?;
    let flat = numpy::PyArray1::from_vec(py, frame);
    numpy::PyArrayMethods::reshape(&flat, [n, n, 1])
        .ok()
        .map(Bound::into_any)
}

/// Adds `"microscope"` to the obs dict of a `(obs, ...)` tuple when `observe_image` is on.
fn with_image<'py>(
    env: &OperatorEnv,
    py: Python<'py>,
    observe_image: bool,
    out: Bound<'py, PyTuple>,
) -> PyResult<Bound<'py, PyTuple>> {
    if observe_image {
        let obs = out.get_item(0)?;
        obs.cast::<PyDict>()?
            .set_item("microscope", microscope_py(env, py))?;
    }
    Ok(out)
}

#[pymethods]
impl OperateEnv {
    /// Built from `args`, the dict `microassist.envs.OperateEnv` makes of its keywords
    /// ([`OperateArgs`]); `record`/`rrd`: `render_mode="rerun"`.
    #[new]
    #[pyo3(signature = (args, record=false, rrd=None))]
    fn new(args: OperateArgs, record: bool, rrd: Option<PathBuf>) -> PyResult<Self> {
        let observe_image = args.observe_image;
        let mut env = build_operator(args)?;
        let rec = start_recording(&mut env, record, rrd, "operate")?;
        Ok(Self {
            env: Mutex::new(env),
            rec: Mutex::new(rec),
            observe_image,
        })
    }

    /// Writes the recording of the episodes that ended (`record=True`) into `path`, or into
    /// `rrd` when `path` is `None`; returns the bytes written (`None`: nothing recorded or no
    /// file named). The recording ends.
    #[pyo3(signature = (path=None))]
    fn save_recording(&mut self, path: Option<PathBuf>) -> PyResult<Option<u64>> {
        save_recording(inner(&mut self.rec), path)
    }

    /// Whether every observation carries `"microscope"` ([`OperateArgs`]'s `observe_image`).
    #[getter]
    fn observe_image(&self) -> bool {
        self.observe_image
    }

    /// The microscope frame of the last tick: uint8 (96, 96, 1), or `None` before the first
    /// reset (envs' `brightfield`).
    fn microscope<'py>(&mut self, py: Python<'py>) -> Option<Bound<'py, PyAny>> {
        microscope_py(inner(&mut self.env), py)
    }

    /// `joystick` or `haptic`.
    #[getter]
    fn device(&mut self) -> &'static str {
        inner(&mut self.env).device().as_str()
    }

    /// The time limit, s.
    #[getter]
    fn time_limit_s(&mut self) -> f64 {
        inner(&mut self.env).spec().time_limit_s
    }

    /// `(obs, info)`.
    #[pyo3(signature = (seed=None, options=None))]
    fn reset<'py>(
        &mut self,
        py: Python<'py>,
        seed: Option<u64>,
        options: Option<&Bound<'py, PyDict>>,
    ) -> PyResult<Bound<'py, PyTuple>> {
        let out = reset_py(inner(&mut self.env), py, seed, options)?;
        with_image(inner(&mut self.env), py, self.observe_image, out)
    }

    /// `(obs, reward, terminated, truncated, info)`.
    fn step<'py>(
        &mut self,
        py: Python<'py>,
        action: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyTuple>> {
        let out = step_py(inner(&mut self.env), inner(&mut self.rec), py, action)?;
        with_image(inner(&mut self.env), py, self.observe_image, out)
    }

    /// The episode's metrics now.
    fn metrics<'py>(&mut self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        metrics_dict(
            py,
            &TypedEnv::metrics(inner(&mut self.env)).map_err(value_err)?,
        )
    }

    /// The ground truth of the last tick (for rendering).
    fn scene<'py>(&mut self, py: Python<'py>) -> PyResult<Option<Bound<'py, PyDict>>> {
        scene_py(inner(&mut self.env), py)
    }
}

/// The value in a mutex that only makes a class `Sync` (a poisoned lock still holds a whole env:
/// every method leaves it consistent or returns an error).
pub fn inner<T>(m: &mut Mutex<T>) -> &mut T {
    m.get_mut()
        .unwrap_or_else(std::sync::PoisonError::into_inner)
}
