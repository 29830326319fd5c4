//! `microassist._native`: the Rust side of the `microassist` Python package. It holds no
//! physics, operator or assistance logic of its own: every env steps `microassist-envs`' episode
//! (the one `microassist episode` and the benchmark run), the benchmark is the library's runner
//! and report writer, and a Python assistance policy enters as envs' external controller under
//! the paper's force and display rules. The Gymnasium classes are in `microassist/` (Python).

mod bench;
mod convert;
mod env_classes;
mod vector;

use pyo3::prelude::*;

/// The extension module.
#[pymodule]
fn _native(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<env_classes::AssistEnv>()?;
    m.add_class::<env_classes::OperateEnv>()?;
    m.add_class::<vector::VecAssistEnv>()?;
    m.add_class::<vector::VecOperateEnv>()?;
    m.add_function(wrap_pyfunction!(bench::bench, m)?)?;
    m.add_function(wrap_pyfunction!(convert::write_synthetic_models, m)?)?;
    m.add_function(wrap_pyfunction!(convert::train_models, m)?)?;
    m.add_function(wrap_pyfunction!(convert::operator_names, m)?)?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    // Whether this build has the rerun recordings (`render_mode="rerun"`; the `rerun` feature).
    m.add("HAS_RERUN", cfg!(feature = "rerun"))?;
    // the side of Operate-v0's square microscope frame (`observe_image=True`), pixels
    m.add(
        "MICROSCOPE_FRAME_PX",
        microassist_envs::brightfield::FRAME_PX,
    )?;
    // The Rust side's bounds, so that the Python spaces cannot drift from them.
    {
        use microassist_envs::devices::phantom_premium_15hf as device;
        use microassist_envs::gym_envs::{POSITION_BOUND_UM, WORKSPACE_HALF_UM};
        m.add("WORKSPACE_HALF_UM", WORKSPACE_HALF_UM)?;
        m.add("POSITION_BOUND_UM", POSITION_BOUND_UM)?;
        m.add("HAPTIC_WORKSPACE_MM", device::WORKSPACE_MM)?;
        m.add("DEVICE_CONTINUOUS_FORCE_N", device::CONTINUOUS_FORCE_N)?;
        // the envs' control rate, Hz (one step per control tick; the simulator's default)
        m.add(
            "CONTROL_HZ",
            microassist_sim::SimConfig::default().control_hz,
        )?;
        m.add("SYNTHETIC_MODELS_SEED", convert::SYNTHETIC_MODELS_SEED)?;
    }
    Ok(())
}
