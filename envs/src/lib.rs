//! # microassist-envs
//!
//! The gym layer of microassist (docs/DESIGN.md, "Sensors, devices and operators" and "Episodes,
//! attempts, metrics"): the lab's sensors (camera tracker with noise and one frame of latency,
//! motor encoders, the microscope image a person sees, the assistance display), the input devices
//! (joystick for condition (a), Phantom Premium 1.5 HF–class haptic device for (b)/(c)), scripted
//! operators (an expert and novices A–F, models of people rather than oracles), attempt
//! segmentation and classification, per-task metrics and their aggregation, a Gymnasium-style
//! [`Env`] contract with [`check_env`], and a deterministic parallel batch runner.
//!
//! ```no_run
//! use microassist_envs::{Detail, DeviceKind, TaskSpec, default_operators, find_operator, run_task};
//! let b = find_operator(&default_operators(), "B")?;
//! let spec = TaskSpec::new(b, DeviceKind::Joystick, 150.0, 3);
//! let out = run_task(&spec, None, Detail::Samples)?; // condition (a): no assistance
//! println!("{} s, P_c = {}", out.metrics.completion_time_s, out.metrics.collision_rate);
//! # Ok::<(), microassist_envs::EnvError>(())
//! ```
//!
//! ## What a modelled person perceives
//! A novice perceives only what a person at the microscope perceives: the [`Image`] — x, y of the
//! tip and the cell sharply, z only as the *unsigned* defocus of the tip against the focal plane
//! (the cell's equator) — the polar body's image position, the 2-D assistance [`Display`] when one
//! is shown (A(t) and P_A(t) projected on the image plane, the colour band, the ideal points and
//! their spread; no depth), and the force on the hand through the stylus. The simulator's state
//! and the condition's name are never handed to an operator: one strategy runs on whatever cues
//! exist. See [`operator::script`] for the strategy and the human-motor models (minimum-jerk
//! sub-movements, Fitts' law, signal-dependent noise, 8–12 Hz tremor) and [`operator::human`] for
//! the haptic channel (hand mechanics on the stylus, force perception, tracking loop), whose
//! values are drawn per operator from the literature's ranges, seeded by the operator's name.
//!
//! ## Calibration (condition (a) only)
//! Perception, motor and timing parameters of the novices A–F in `envs/operators.toml` are
//! tuned by hand against the paper's condition-(a) averages only — task time 40.5 s, collision
//! rate 17.3 %, success rate 54.4 % — with the per-participant rows of Tables I–III as a guide to
//! how the six differ (A slow and collision-prone, E fast and accurate). Procedure:
//! 1. fix the literature-sourced values (reaction times, tremor band and amplitude, Fitts' slope
//!    range, the haptic traits of [`operator::human`]) and the strategy shared with the expert;
//! 2. run the 150 condition-(a) tasks (six novices × five heights × five repetitions, seeds
//!    `1000 + k`, [`protocol_specs`]):
//!    `cargo run --release -p microassist-envs --example calibrate [reps] [seed] [operators.toml]`
//!    (a file given there is read at run time, so a trial profile needs no rebuild);
//! 3. adjust, per novice, the defocus noise and Weber fraction (drives misses and grazing
//!    collisions), the belly placement (tip contacts), decision time and speed (task time), and
//!    repeat until each of the three averages over the six novices is within ±25 % of the paper's;
//! 4. freeze the file. The test `expert_succeeds_and_novices_match_the_paper_on_condition_a`
//!    (tests/behaviour.rs) re-runs step 2 and fails if any average leaves the band, or if
//!    ±300 µm starts stop taking longer than starts at the cell top's height.
//!
//! The haptic traits and the display tracking act only when a force or a display exists, so
//! condition (a) cannot see them and they are not calibrated: their values come from the
//! literature alone. Conditions (b) and (c) are outcomes and are never used to tune anything.
//! The figures the current file reaches are printed by step 2's command and listed in
//! `envs/operators.toml`'s header.

//! ## Config keys
//! A task file ([`TaskSpec::load`], TOML, unknown keys refused, errors name file and field):
//! `operator` (a profile table), `device` (`"joystick"`/`"haptic"`), `initial_height_um`,
//! `initial_offset_xy_um`, `time_limit_s`, `seed`, `sim` (microassist-sim's `SimConfig` keys),
//! `env.tracker` (`noise_xy_um`, `noise_z_um`, `noise_angle_deg`, `latency_frames`),
//! `env.joystick` (`max_speed_xy_um_s`, `max_speed_z_um_s`, `dead_band`, `half_travel_mm`),
//! `env.haptic` (`um_per_mm`, `force_limit_n`, `device_mass_kg`, `servo_substeps`),
//! `env.attempts` (`min_roll_deg`, `max_off_axis_fraction`, `gap_s`), `env.target_tolerance_deg`.
//! Operator profiles: every field of [`OperatorProfile`] is required except the `haptic` table,
//! which pins haptic traits instead of the population draw (see `envs/operators.toml`).

pub mod agent_envs;
pub mod assistance;
pub mod attempts;
pub mod batch;
pub mod brightfield;
pub mod condition;
pub mod contract;
pub mod demo;
pub mod devices;
pub mod episode;
mod error;
pub mod gym_envs;
pub mod metrics;
pub mod motor;
pub mod operator;
pub mod reference;
pub mod sensors;
pub mod spec;

pub use agent_envs::{
    AssistActionKind, AssistanceEnv, AssistanceObs, OperatorEnv, OperatorObs, Transition,
};
pub use assistance::{AssistRules, ExternalController, PolicyInput};
pub use attempts::{Attempt, AttemptClass, AttemptThresholds, AttemptTracker};
pub use batch::{TaskSetup, run_batch, run_batch_unassisted};
pub use condition::{Condition, ExternalFactory, with_external};
pub use contract::{BoxSpace, CheckError, Env, Info, ResetOptions, Step, check_env};
pub use demo::{
    DEMO_START_CLEARANCE_UM, DemoOptions, DemoSite, WORKING_REGION_UM, record_expert_demo,
};
pub use devices::{DeviceKind, HapticConfig, HapticStylus, Joystick, JoystickConfig};
pub use episode::{AssistAction, Detail, TaskOutcome, run_task};
pub use error::EnvError;
pub use gym_envs::{AssistEnv, DirectEnv};
pub use metrics::{CollisionPhase, MetricsSummary, TaskMetrics};
pub use operator::{
    OperatorProfile, Skill, default_operators, find_operator, load_operators, parse_operators,
};
pub use reference::{
    FOLLOWER_LAG_S, FOLLOWER_TOP_SPEED_UM_S, Reference, follower_step, run_follower,
};
pub use sensors::{CameraTracker, Display, Image, TrackerConfig};
pub use spec::{EnvConfig, START_HEIGHTS_UM, StartReading, TaskSpec, protocol_specs};

/// The project's 3-D vector, µm (N for forces), camera frame.
pub use microassist_core::Vec3;
