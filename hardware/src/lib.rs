//! # microassist-hardware
//!
//! The driver layer that lets the very controller benchmarked in simulation (`microassist-policies`)
//! drive a real rig — a Phantom Premium class haptic device, two micromanipulators (injection and
//! holding pipette) and a camera tracker of the cell — and keeps the operator safe when anything
//! goes wrong.
//!
//! - Device traits: [`HapticDevice`], [`Manipulator`], [`CellTracker`], bundled in a [`Rig`].
//! - Backends: [`bridge::BridgeRig`] (UDP client of a bridge process wrapping the vendor SDKs;
//!   protocol in `hardware/PROTOCOL.md` and [`protocol`]), [`mock::MockBridge`] (a loopback bridge
//!   with fault injection, for tests), [`kinematic::KinematicRig`] (in-process, no physics). The
//!   simulated world behind the same traits is in the root crate (`src/sim_backend.rs`), because
//!   this crate must not depend on `sim` or `envs`.
//! - [`RtLoop`]: device periods at `timing.device_hz` with a control tick every
//!   `device_hz / control_hz` periods calling a [`microassist_policies::Controller`]; force held
//!   or ramped between ticks; deadline monitor (overruns and late periods counted apart, missed
//!   periods skipped, histograms of wake-up lateness and work per period); watchdog (freshness
//!   by arrival, sample age, link errors, loop stalls) → zero force and a latched, named
//!   [`Fault`] until re-armed; limits independent of the controller (force clamp, force-rate
//!   limit, enable ramp, pipette speed and workspace box); e-stop ([`EstopHandle`] and the
//!   device's button); an orderly stop ([`StopHandle`], SIGINT/SIGTERM through [`signals`]);
//!   shutdown (and drop) that always zeroes the force.
//! - [`realtime`]: SCHED_FIFO and locked memory for the loop's thread when the operating system
//!   permits, and a report of what it granted.
//! - [`Clock`]s: [`RealClock`], [`AcceleratedClock`] (real time × factor), [`VirtualClock`]
//!   (jumps over sleeps; deterministic).
//! - [`session_log::SessionLog`]: one row per tick in the demonstration schema
//!   (`microassist_policies::schema`), flushed per tick, so an expert's session is training data.
//!
//! The loop allocates nothing per period (`tests/soak.rs` counts: 0 allocations in 10⁵ ticks).
//!
//! ```
//! use microassist_hardware::kinematic::{KinematicRig, StylusScript};
//! use microassist_hardware::{HardwareConfig, RtLoop, VirtualClock};
//! use microassist_policies::{AssistParams, GmmLstm, Vec3, synthetic_models};
//!
//! let cfg = HardwareConfig::default();
//! let m = synthetic_models(7);
//! let controller = Box::new(GmmLstm::new(m.gmm, m.lstm, AssistParams::default())?);
//! let rig = KinematicRig::new(StylusScript::Still(Vec3::zeros()), cfg.timing.device_hz);
//! let mut l = RtLoop::new(&cfg, VirtualClock::new(), rig, controller, None)?;
//! l.run_ticks(50); // 2 s of loop time, as fast as the machine runs
//! assert!(l.is_armed() && l.faults().is_empty());
//! assert!(l.last_force().norm() <= cfg.limits.force_clamp_n);
//! let stats = l.shutdown()?; // zero force, pipettes stopped
//! assert_eq!((stats.ticks, stats.overruns), (50, 0));
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```
//!
//! ## Config keys (`hardware.toml`, every key optional, unknown keys refused)
//!
//! | key | unit | default | meaning |
//! |---|---|---|---|
//! | `timing.control_hz` | Hz | 25 | control tick (paper: 40 ms samples) |
//! | `timing.device_hz` | Hz | 1000 | force updates; integer multiple of `control_hz` |
//! | `timing.force_interpolation` | – | `ramp` | `ramp` or `hold` between ticks |
//! | `timing.auto_arm` | – | true | arm once every stream has delivered |
//! | `timing.spin_us` | µs | 200 | under SCHED_FIFO: busy-wait before each period |
//! | `watchdog.tracker_periods` | – | 2 | tracker silence that trips |
//! | `watchdog.device_periods` | – | 20 | stylus silence that trips |
//! | `watchdog.manipulator_periods` | – | 3 | manipulator silence that trips |
//! | `watchdog.max_sample_age_ms` | ms | 100 | oldest sample a tick may use |
//! | `watchdog.startup_timeout_ms` | ms | 1000 | time for every stream's first sample |
//! | `watchdog.max_link_errors_per_s` | 1/s | 20 | lost + duplicated + reordered packets |
//! | `watchdog.max_loop_stall_ms` | ms | 40 | gap between two loop periods that trips |
//! | `limits.force_clamp_n` | N | 1.0 | largest force sent (also ≤ the device's) |
//! | `limits.force_rate_n_per_s` | N/s | 25 | largest force change rate |
//! | `limits.enable_ramp_s` | s | 1.0 | force gain 0 → 1 after arming |
//! | `limits.max_pipette_speed_um_s` | µm/s | 500 | injection pipette speed bound |
//! | `limits.workspace_half_extent_um` | µm | [400, 400, 400] | box around `P_c^top` at arming |
//! | `mapping.um_per_mm` | µm/mm | 5 | pipette travel per stylus travel |
//! | `bridge.address` | – | `127.0.0.1:47800` | the bridge process |
//! | `bridge.handshake_timeout_ms` | ms | 1000 | wait for the Welcome |
//! | `session.operator`, `session.device` | – | `unknown`, `haptic` | session-log sidecar labels |
//! | `session.cell_diameter_um` | µm | 134.59 | session-log sidecar |
//! | `realtime.scheduling` | – | `fifo` | `fifo` (SCHED_FIFO when permitted) or `default` |
//! | `realtime.priority` | – | 20 | SCHED_FIFO priority |
//! | `realtime.lock_memory` | – | true | lock the process's memory when permitted |
//!
//! The reasons for each default are next to it in [`config`]; `hardware/hardware-tight.toml` has
//! the tight watchdog bounds for a SCHED_FIFO loop on an idle machine.

pub mod bridge;
pub mod clock;
pub mod command;
pub mod config;
pub mod device;
pub mod error;
pub mod fault;
pub mod kinematic;
pub mod mock;
pub mod protocol;
pub mod realtime;
pub mod rt_loop;
pub mod session_log;
pub mod signals;
pub mod stats;

pub use clock::{AcceleratedClock, Clock, RealClock, VirtualClock};
pub use config::HardwareConfig;
pub use device::{
    CellTracker, HapticCapabilities, HapticDevice, LatestSampleTracker, LinkCounters, Manipulator,
    ManipulatorCapabilities, ManipulatorCommand, ManipulatorSample,
    PHANTOM_PREMIUM_1_5_HALF_WORKSPACE_MM, Rig, Stamp, StylusSample, TrackerSample,
};
pub use error::{ConfigError, DeviceError, HardwareError};
pub use fault::{Fault, FaultSet};
pub use rt_loop::{EstopHandle, RtLoop, StopHandle};
pub use stats::LoopStats;
