//! # microassist-policies
//!
//! The assistance controllers of the paper ("Real-Time Spatiotemporal Assistance for
//! Micromanipulation Using Imitation Learning", eqs. 1–6), their model files and allocation-free
//! GMM/LSTM inference. It depends on no physics or learning crate, so the same code runs in
//! simulation (`microassist-envs`) and next to the hardware (`microassist-hardware`).
//!
//! - Controllers ([`Controller`]): (a) [`NoAssist`], (b) [`LstmAbsolute`] (the paper's
//!   baseline, `A_b = P̂_i(t+1) − P_i(t)`), (c) [`GmmLstm`] (eqs. 1–6), the ablation
//!   [`GmmOnly`] (`A = β G`) and, beyond the paper, [`GmmLstmSafe`] (condition `c_safe`: (c) with
//!   `P_A` routed around the cell). Lifecycle `new → reset(first) → step …`; `step` allocates
//!   nothing, never panics, and its force is finite with `‖F‖ ≤ f_max` for every input; a
//!   non-finite input or internal value gives zero force and a [`Faults`] flag.
//! - The equations as free functions: [`equations`].
//! - Model files ([`GmmModel`], [`LstmModel`], [`ModelSet`]): versioned, checksummed JSON; see
//!   [`model`]. [`synthetic_models`] builds untrained models of the paper's shapes.
//! - The deploy kernel [`LstmKernel`]: fused-gate f32 LSTM step, any depth and width.
//! - The demonstration schema shared by envs, training and hardware: [`schema`].
//! - The counting allocator with which tests and `microassist latency` check that `step`
//!   allocates nothing: [`alloc_count`].
//!
//! ```
//! use microassist_policies::{
//!     AssistParams, Controller, ControllerInput, GmmLstm, Vec3, synthetic_models,
//! };
//!
//! let models = synthetic_models(7);
//! let mut c = GmmLstm::new(models.gmm, models.lstm, AssistParams::default())?;
//! let first = ControllerInput {
//!     t_s: 0.0,
//!     cell_top_um: Vec3::new(0.0, 0.0, 67.3),
//!     pipette_um: Vec3::new(40.0, 0.0, 217.3), // 150 µm above the cell top
//!     holding_um: Vec3::new(-140.0, 0.0, 0.0),
//! };
//! c.reset(&first);
//! let out = c.step(&first);
//! assert!(out.faults.is_empty());
//! assert!(out.force_n.norm() <= 0.8);
//! assert_eq!(out.alpha, Some(1.0)); // far from every ideal point: pure guidance (eq. 4)
//! # Ok::<(), microassist_policies::PolicyError>(())
//! ```
//!
//! ## Config keys
//!
//! [`AssistParams`] (serde; every key required, unknown keys refused; `Default` is the paper's):
//!
//! | key | unit | default | meaning |
//! |---|---|---|---|
//! | `d1_um` | µm | 60 | α = 1 and red at and beyond this `‖d‖` (eq. 4) |
//! | `d2_um` | µm | 30 | α = 0.2 and green at and inside this `‖d‖`; ideal-point radius |
//! | `beta` | – | 0.5 | scale of the guidance vector (eq. 3) |
//! | `f_max_n` | N | 0.8 | maximum force (eq. 6) |
//! | `d3_um` | µm | 10 | `‖A‖` at which the force saturates (eq. 6) |
//!
//! Colours: red `‖d‖ ≥ d1`, orange down to `(d1 + d2)/2`, sage green down to d2, green `≤ d2`.
//! The paper writes the orange/sage boundary as `(d1 − d2)/2` (15 µm, below d2, which would
//! leave sage green empty); this crate uses the midpoint `(d1 + d2)/2` = 45 µm (docs/DESIGN.md,
//! "Two typos in the paper").
//!
//! A models directory holds [`GMM_FILE`], [`LSTM_FILE`] (kind Delta, condition (c)) and
//! [`LSTM_ABSOLUTE_FILE`] (kind Absolute, condition (b)).

pub mod alloc_count;
mod controller;
pub mod equations;
mod error;
mod kernel;
pub mod model;
mod safe;
pub mod schema;
mod synthetic;

/// The project's 3-D vector, µm (or N for forces), camera frame.
pub use microassist_core::Vec3;

pub use controller::{
    AssistParams, ColourBand, Controller, ControllerInput, ControllerOutput, Faults, GmmLstm,
    GmmOnly, IN_RANGE_SIGMAS, InputRange, LstmAbsolute, NoAssist,
};
pub use error::PolicyError;
/// The kernel's activation functions (a rational tanh, sigmoid through it), public so that training
/// computes its forward pass with the very same approximations as deployment.
pub use kernel::{Isa, LstmKernel, sigmoid, tanh};
pub use model::{
    Dense, GMM_FILE, GmmModel, LSTM_ABSOLUTE_FILE, LSTM_FILE, LSTM_INPUT_SIZE, LSTM_OUTPUT_SIZE,
    LstmKind, LstmLayer, LstmModel, MODEL_FILE_VERSION, ModelSet, Norm, Standardisation,
};
pub use safe::{GmmLstmSafe, SAFE_GUARD_UM};
pub use synthetic::{SYNTHETIC_COMPONENTS, SYNTHETIC_HIDDEN, SYNTHETIC_LAYERS, synthetic_models};
