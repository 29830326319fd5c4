//! The native vector envs: N assistance envs ([`VecAssistEnv`]) or N operator envs
//! ([`VecOperateEnv`]) stepped in Rust on all cores (rayon) with the GIL released, Gymnasium's
//! next-step autoreset (an env that ended is reset by the following `step`, whose action for it
//! is ignored and whose reward is 0). Env i of a `reset(seed=s)` is seeded `s + i`, so env i runs
//! exactly the episodes the single env runs with those seeds.

use std::sync::Mutex;

use microassist_envs::{
    AssistanceEnv, AssistanceObs, EnvError, Info, OperatorEnv, OperatorObs, Transition,
};
use microassist_policies::Vec3;
use numpy::{PyArray1, PyArrayMethods, PyReadonlyArray2, PyUntypedArrayMethods};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyTuple};
use rayon::prelude::*;

use crate::convert::value_err;
use crate::env_classes::{AssistArgs, OperateArgs, build_assistance, inner, operator_parts};

/// What a vector env's members share: a reset with an optional seed and a step.
trait Member: Send {
    type Obs: Send;
    fn reset_seed(&mut self, seed: Option<u64>) -> Result<(Self::Obs, Info), EnvError>;
    fn step_action(&mut self, a: &Vec3) -> Result<(Self::Obs, Transition), EnvError>;
}

impl Member for AssistanceEnv {
    type Obs = AssistanceObs;
    fn reset_seed(&mut self, seed: Option<u64>) -> Result<(AssistanceObs, Info), EnvError> {
        self.reset(seed, None)
    }
    fn step_action(&mut self, a: &Vec3) -> Result<(AssistanceObs, Transition), EnvError> {
        self.step(a)
    }
}

impl Member for OperatorEnv {
    type Obs = OperatorObs;
    fn reset_seed(&mut self, seed: Option<u64>) -> Result<(OperatorObs, Info), EnvError> {
        self.reset(seed, None)
    }
    fn step_action(&mut self, a: &Vec3) -> Result<(OperatorObs, Transition), EnvError> {
        self.step(a)
    }
}

/// Resets every env (env i with `seed + i`) on all cores, the GIL released.
fn reset_all<E: Member>(
    py: Python<'_>,
    envs: &mut [E],
    ended: &mut [bool],
    seed: Option<u64>,
) -> PyResult<Vec<Slot<E::Obs>>> {
    let results: Vec<Result<Slot<E::Obs>, EnvError>> = py.detach(|| {
        envs.par_iter_mut()
            .enumerate()
            .map(|(i, e)| reset_slot(e, seed.map(|s| s.wrapping_add(i as u64))))
            .collect()
    });
    let slots = results
        .into_iter()
        .collect::<Result<Vec<_>, _>>()
        .map_err(value_err)?;
    ended.iter_mut().for_each(|d| *d = false);
    Ok(slots)
}

/// Steps every env with its row of `actions` (N, 3) on all cores, the GIL released; an env
/// that ended at the last step is reset instead (next-step autoreset).
fn step_all<'py, E: Member>(
    py: Python<'py>,
    envs: &mut [E],
    ended: &mut [bool],
    actions: &PyReadonlyArray2<'py, f64>,
) -> PyResult<Vec<Slot<E::Obs>>> {
    let n = envs.len();
    if actions.shape() != [n, 3] {
        return Err(value_err(format!(
            "actions must have shape ({n}, 3), got {:?}",
            actions.shape()
        )));
    }
    let a: Vec<Vec3> = actions
        .as_array()
        .rows()
        .into_iter()
        .map(|r| Vec3::new(r[0], r[1], r[2]))
        .collect();
    let was_ended: &[bool] = ended;
    let results: Vec<Result<Slot<E::Obs>, EnvError>> = py.detach(|| {
        envs.par_iter_mut()
            .zip(a.par_iter())
            .zip(was_ended.par_iter())
            .map(|((e, a), &done)| {
                if done {
                    reset_slot(e, None)
                } else {
                    e.step_action(a).map(|(obs, t)| Slot { obs, t })
                }
            })
            .collect()
    });
    let slots = results
        .into_iter()
        .collect::<Result<Vec<_>, _>>()
        .map_err(value_err)?;
    for (d, s) in ended.iter_mut().zip(&slots) {
        *d = s.t.terminated || s.t.truncated;
    }
    Ok(slots)
}

/// `(obs, rewards, terminations, truncations, infos)` of a step's slots.
fn step_tuple<'py, O>(
    py: Python<'py>,
    slots: &[Slot<O>],
    obs: Bound<'py, PyDict>,
) -> PyResult<Bound<'py, PyTuple>> {
    let rewards = PyArray1::from_vec(py, slots.iter().map(|s| s.t.reward).collect());
    let term = PyArray1::from_vec(py, slots.iter().map(|s| s.t.terminated).collect());
    let trunc = PyArray1::from_vec(py, slots.iter().map(|s| s.t.truncated).collect());
    let info = info_batched(py, slots)?;
    (obs, rewards, term, trunc, info).into_pyobject(py)
}

/// N assistance envs stepped together (see the module docs).
#[pyclass(module = "microassist._native")]
pub struct VecAssistEnv {
    /// In a mutex only to make the class `Sync`.
    envs: Mutex<Vec<AssistanceEnv>>,
    /// Whether env i ended at the last step (next-step autoreset).
    ended: Vec<bool>,
    ideal: usize,
}

/// One env's result of a step.
struct Slot<O> {
    obs: O,
    t: Transition,
}

fn flat3<O>(n: usize, obs: &[Slot<O>], get: impl Fn(&O) -> Vec3) -> Vec<f64> {
    let mut v = Vec::with_capacity(n * 3);
    for s in obs {
        let p = get(&s.obs);
        v.extend_from_slice(&[p.x, p.y, p.z]);
    }
    v
}

fn flat2<O>(n: usize, obs: &[Slot<O>], get: impl Fn(&O) -> [f64; 2]) -> Vec<f64> {
    let mut v = Vec::with_capacity(n * 2);
    for s in obs {
        v.extend_from_slice(&get(&s.obs));
    }
    v
}

/// The operator envs' observations as one dict of arrays with a leading axis of N.
fn batched_operate<'py>(
    py: Python<'py>,
    slots: &[Slot<OperatorObs>],
) -> PyResult<Bound<'py, PyDict>> {
    let n = slots.len();
    let obs = PyDict::new(py);
    let arr3 = |v: Vec<f64>| PyArray1::from_vec(py, v).reshape([n, 3]);
    let arr2 = |v: Vec<f64>| PyArray1::from_vec(py, v).reshape([n, 2]);
    let col = |f: &dyn Fn(&OperatorObs) -> f64| {
        PyArray1::from_vec(py, slots.iter().map(|s| f(&s.obs)).collect()).reshape([n, 1])
    };
    obs.set_item("t_s", col(&|o| o.t_s)?)?;
    obs.set_item("cell_top_um", arr3(flat3(n, slots, |o| o.cell_top_um))?)?;
    obs.set_item("polar_body_angle_rad", col(&|o| o.polar_body_angle_rad)?)?;
    obs.set_item("pipette_um", arr3(flat3(n, slots, |o| o.pipette_um))?)?;
    obs.set_item("holding_um", arr3(flat3(n, slots, |o| o.holding_um))?)?;
    obs.set_item(
        "assistance_xy_um",
        arr2(flat2(n, slots, |o| o.assistance_xy_um))?,
    )?;
    obs.set_item(
        "nearest_ideal_xy_um",
        arr2(flat2(n, slots, |o| o.nearest_ideal_xy_um))?,
    )?;
    obs.set_item(
        "colour",
        PyArray1::from_vec(
            py,
            slots
                .iter()
                .map(|s| i64::from(s.obs.colour))
                .collect::<Vec<_>>(),
        ),
    )?;
    obs.set_item("force_n", arr3(flat3(n, slots, |o| o.force_n))?)?;
    Ok(obs)
}

/// The infos of N envs in Gymnasium's vector form (each key with its `_key` mask).
fn info_batched<'py, O>(py: Python<'py>, slots: &[Slot<O>]) -> PyResult<Bound<'py, PyDict>> {
    let n = slots.len();
    let info = PyDict::new(py);
    let column = |name: &str, f: &dyn Fn(&Info) -> u32| -> PyResult<()> {
        let v: Vec<i64> = slots.iter().map(|s| i64::from(f(&s.t.info))).collect();
        info.set_item(name, PyArray1::from_vec(py, v))?;
        info.set_item(format!("_{name}"), PyArray1::from_vec(py, vec![true; n]))
    };
    column("attempts", &|i| i.attempts)?;
    column("successes", &|i| i.successes)?;
    column("collisions", &|i| i.collisions)?;
    column("misses", &|i| i.misses)?;
    Ok(info)
}

/// The assistance envs' observations as one dict of arrays with a leading axis of N.
fn batched<'py>(
    py: Python<'py>,
    slots: &[Slot<AssistanceObs>],
    ideal: usize,
) -> PyResult<Bound<'py, PyDict>> {
    let n = slots.len();
    let obs = PyDict::new(py);
    let arr3 = |v: Vec<f64>| PyArray1::from_vec(py, v).reshape([n, 3]);
    obs.set_item(
        "t_s",
        PyArray1::from_vec(py, slots.iter().map(|s| s.obs.t_s).collect()).reshape([n, 1])?,
    )?;
    obs.set_item("cell_top_um", arr3(flat3(n, slots, |o| o.cell_top_um))?)?;
    obs.set_item("pipette_um", arr3(flat3(n, slots, |o| o.pipette_um))?)?;
    obs.set_item("holding_um", arr3(flat3(n, slots, |o| o.holding_um))?)?;
    obs.set_item(
        "nearest_ideal_um",
        arr3(flat3(n, slots, |o| o.nearest_ideal_um))?,
    )?;
    obs.set_item(
        "reference_assistance_um",
        arr3(flat3(n, slots, |o| o.reference_assistance_um))?,
    )?;
    if ideal > 0 {
        let mut v = Vec::with_capacity(n * ideal * 3);
        for s in slots {
            for p in &s.obs.ideal_points_um {
                v.extend_from_slice(&[p.x, p.y, p.z]);
            }
        }
        obs.set_item(
            "ideal_points_um",
            PyArray1::from_vec(py, v).reshape([n, ideal, 3])?,
        )?;
    }
    Ok(obs)
}

#[pymethods]
impl VecAssistEnv {
    /// `num_envs` copies of the assistance env built from `args` (the dict
    /// `microassist.envs.assist_arguments` makes of the Python keywords), seeds `seed`,
    /// `seed + 1`, ….
    #[new]
    #[pyo3(signature = (num_envs, args))]
    fn new(num_envs: usize, args: AssistArgs) -> PyResult<Self> {
        if num_envs == 0 {
            return Err(value_err("num_envs must be at least 1"));
        }
        // One env built (and its models loaded) from the arguments; the others are its copies
        // with their seeds.
        let first = build_assistance(&args)?;
        let seed = args.seed;
        let envs: Vec<AssistanceEnv> = (0..num_envs as u64)
            .map(|i| first.with_seed(seed.wrapping_add(i)))
            .collect();
        let ideal = first.ideal_point_count();
        Ok(Self {
            ended: vec![false; num_envs],
            envs: Mutex::new(envs),
            ideal,
        })
    }

    /// Number of envs.
    #[getter]
    fn num_envs(&mut self) -> usize {
        inner(&mut self.envs).len()
    }

    /// Number of ideal points in each observation (0: no `ideal_points_um` key).
    #[getter]
    fn ideal_point_count(&self) -> usize {
        self.ideal
    }

    /// The time limit, s (the same for every env).
    #[getter]
    fn time_limit_s(&mut self) -> f64 {
        inner(&mut self.envs)
            .first()
            .map_or(0.0, |e| e.spec().time_limit_s)
    }

    /// The assistance parameters' f_max, N (the force action's bound; the same for every env).
    #[getter]
    fn f_max_n(&mut self) -> f64 {
        inner(&mut self.envs)
            .first()
            .map_or(0.0, |e| e.params().f_max_n)
    }

    /// `(obs, infos)`; env i gets seed `seed + i` (`None`: each continues its own sequence).
    #[pyo3(signature = (seed=None))]
    fn reset<'py>(&mut self, py: Python<'py>, seed: Option<u64>) -> PyResult<Bound<'py, PyTuple>> {
        let slots = reset_all(
            py,
            inner(&mut self.envs).as_mut_slice(),
            &mut self.ended,
            seed,
        )?;
        (batched(py, &slots, self.ideal)?, info_batched(py, &slots)?).into_pyobject(py)
    }

    /// `(obs, rewards, terminations, truncations, infos)` for actions of shape (N, 3).
    fn step<'py>(
        &mut self,
        py: Python<'py>,
        actions: PyReadonlyArray2<'py, f64>,
    ) -> PyResult<Bound<'py, PyTuple>> {
        let slots = step_all(
            py,
            inner(&mut self.envs).as_mut_slice(),
            &mut self.ended,
            &actions,
        )?;
        step_tuple(py, &slots, batched(py, &slots, self.ideal)?)
    }
}

/// N operator envs stepped together (see the module docs).
#[pyclass(module = "microassist._native")]
pub struct VecOperateEnv {
    /// In a mutex only to make the class `Sync`.
    envs: Mutex<Vec<OperatorEnv>>,
    /// Whether env i ended at the last step (next-step autoreset).
    ended: Vec<bool>,
}

#[pymethods]
impl VecOperateEnv {
    /// `num_envs` copies of the operator env built from `args` (the dict
    /// `microassist.envs.OperateEnv` makes of its keywords), seeds `seed`, `seed + 1`, ….
    #[new]
    #[pyo3(signature = (num_envs, args))]
    fn new(num_envs: usize, args: OperateArgs) -> PyResult<Self> {
        if num_envs == 0 {
            return Err(value_err("num_envs must be at least 1"));
        }
        let seed = args.seed;
        // The arguments checked and the models loaded once; env i is built from them with its
        // seed.
        let parts = operator_parts(args)?;
        let envs = (0..num_envs as u64)
            .map(|i| parts.env(seed.wrapping_add(i)))
            .collect::<PyResult<Vec<OperatorEnv>>>()?;
        Ok(Self {
            ended: vec![false; num_envs],
            envs: Mutex::new(envs),
        })
    }

    /// Number of envs.
    #[getter]
    fn num_envs(&mut self) -> usize {
        inner(&mut self.envs).len()
    }

    /// `joystick` or `haptic` (the same for every env).
    #[getter]
    fn device(&mut self) -> &'static str {
        inner(&mut self.envs)
            .first()
            .map_or("haptic", |e| e.device().as_str())
    }

    /// The time limit, s (the same for every env).
    #[getter]
    fn time_limit_s(&mut self) -> f64 {
        inner(&mut self.envs)
            .first()
            .map_or(0.0, |e| e.spec().time_limit_s)
    }

    /// `(obs, infos)`; env i gets seed `seed + i` (`None`: each continues its own sequence).
    #[pyo3(signature = (seed=None))]
    fn reset<'py>(&mut self, py: Python<'py>, seed: Option<u64>) -> PyResult<Bound<'py, PyTuple>> {
        let slots = reset_all(
            py,
            inner(&mut self.envs).as_mut_slice(),
            &mut self.ended,
            seed,
        )?;
        (batched_operate(py, &slots)?, info_batched(py, &slots)?).into_pyobject(py)
    }

    /// `(obs, rewards, terminations, truncations, infos)` for device commands of shape (N, 3).
    fn step<'py>(
        &mut self,
        py: Python<'py>,
        actions: PyReadonlyArray2<'py, f64>,
    ) -> PyResult<Bound<'py, PyTuple>> {
        let slots = step_all(
            py,
            inner(&mut self.envs).as_mut_slice(),
            &mut self.ended,
            &actions,
        )?;
        step_tuple(py, &slots, batched_operate(py, &slots)?)
    }
}

/// A reset as a step's result: reward 0, neither terminated nor truncated.
fn reset_slot<E: Member>(e: &mut E, seed: Option<u64>) -> Result<Slot<E::Obs>, EnvError> {
    let (obs, info) = e.reset_seed(seed)?;
    Ok(Slot {
        obs,
        t: Transition {
            reward: 0.0,
            terminated: false,
            truncated: false,
            info,
        },
    })
}
