//! `hardware.toml`: loop timing, watchdog, safety limits, stylus mapping, bridge address and
//! session labels. Every section and key is optional (defaults below, each with its reason);
//! unknown keys are refused, and [`HardwareConfig::validate`] names the first bad field.

use std::path::Path;

use serde::{Deserialize, Serialize};

use crate::error::ConfigError;

/// How the force moves between two control ticks.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum ForceInterpolation {
    /// Hold each tick's force until the next tick (a step every control period).
    Hold,
    /// Ramp linearly from the previous tick's force to this tick's over one control period, so
    /// the hand feels no 25 Hz steps (costs one control period of force latency).
    Ramp,
}

/// Loop rates.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct TimingConfig {
    /// Control tick rate, Hz. 25: the paper samples and infers every 40 ms (IV-A).
    pub control_hz: f64,
    /// Device (force update) rate, Hz; an integer multiple of `control_hz`. 1000: the servo rate
    /// of OpenHaptics devices (Phantom Premium), the usual rate for stable haptic rendering.
    pub device_hz: f64,
    /// Force between ticks. Default `ramp` (no 25 Hz steps felt on the hand).
    pub force_interpolation: ForceInterpolation,
    /// Arm once every stream has delivered its first sample. Default true (the sim and the CLI);
    /// a lab may prefer false and arm with the stylus button.
    pub auto_arm: bool,
    /// Under SCHED_FIFO (when granted, see [`RealtimeConfig`]) the loop sleeps until this long
    /// before each period's start and spins (busy-waits) the rest, µs; 0 = sleep only. A sleep
    /// wakes late by the scheduler's wake-up latency; the spin absorbs it, at the cost of this
    /// much CPU per period. At default priority the loop never spins (spinning there makes
    /// wake-ups later, see [`crate::RtLoop::enter_realtime`]). Default [`DEFAULT_SPIN_US`].
    /// Ignored on the virtual clock.
    pub spin_us: f64,
}

/// Default `timing.spin_us`, µs. 200: a SCHED_FIFO sleep on a 2-core VM woke 40 µs late at the
/// median and ~100 µs at the 99th percentile; with a 200 µs spin the median is 0 and the 99th
/// percentile ~1–50 µs (README's figures table). 20 % of one core at 1 kHz.
pub const DEFAULT_SPIN_US: f64 = 200.0;

impl Default for TimingConfig {
    fn default() -> Self {
        Self {
            control_hz: 25.0,
            device_hz: 1000.0,
            force_interpolation: ForceInterpolation::Ramp,
            auto_arm: true,
            spin_us: DEFAULT_SPIN_US,
        }
    }
}

/// Watchdog bounds. A stream is silent when, at a device period the loop ran, its newest fresh
/// sample arrived longer ago than its bound; silence is only judged at periods the loop ran, so
/// the loop's own lateness (a late wake-up, a stall) is not blamed on a device: it is measured
/// by the deadline monitor and bounded by `max_loop_stall_ms`.
///
/// The defaults hold at default scheduling priority on a loaded 2-core machine; the measured
/// margins are in README's figures table (`microassist run --json` reports the largest silence
/// of each stream). `hardware/hardware-tight.toml` has the tight bounds for a SCHED_FIFO loop on
/// an otherwise idle machine.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct WatchdogConfig {
    /// Trip if no fresh tracker sample arrived for more than this many tracker periods. 2: one
    /// late camera frame is tolerated, two are not (80 ms at 25 Hz, far above the scheduling
    /// delays measured on a loaded machine).
    pub tracker_periods: f64,
    /// Trip if no fresh stylus sample arrived for more than this many device periods.
    /// [`DEFAULT_DEVICE_PERIODS`].
    pub device_periods: f64,
    /// Trip if no fresh manipulator sample arrived for more than this many of its periods. 3
    /// (60 ms at the mock bridge's 50 Hz): its stream went silent for up to 35 ms at the loop's
    /// polls at default priority on a loaded 2-core VM (2 periods, 40 ms, left no margin);
    /// the loop reads the pipettes only at its 40 ms ticks. Tight setting: 2.
    pub manipulator_periods: f64,
    /// Trip if a sample is older than this when used (capture to use), ms. 100: the camera
    /// tracker has one frame (40 ms) of latency plus processing; 100 ms leaves room for that and
    /// catches a frozen camera pipeline.
    pub max_sample_age_ms: f64,
    /// Time allowed after start for every stream's first sample, ms. 1000: a bridge streams as
    /// soon as the handshake ends; a second covers a slow camera start.
    pub startup_timeout_ms: f64,
    /// Trip if dropped + duplicated + reordered packets exceed this count within one second.
    /// 20 (2 % of a 1 kHz stream): a loopback or dedicated LAN link loses essentially nothing, so
    /// sustained loss means a broken link or an overloaded bridge.
    pub max_link_errors_per_s: u32,
    /// Trip (`loop_stall`) if two consecutive device periods of the loop start further apart
    /// than this, ms. [`DEFAULT_MAX_LOOP_STALL_MS`].
    pub max_loop_stall_ms: f64,
}

/// Default `watchdog.device_periods`. 20 (20 ms at 1 kHz): the stylus stream of the mock bridge
/// (a thread at default priority, like a bridge process nobody tuned) went silent for up to
/// 7–8 ms at the loop's polls on a loaded 2-core VM, whether the loop ran SCHED_FIFO or not
/// (README's figures table); 20 ms is 2.5 times that and half a control tick, and the loop
/// uses the stylus only at its ticks (the e-stop bit also comes with it). Tight setting: 2.
pub const DEFAULT_DEVICE_PERIODS: f64 = 20.0;

/// Default `watchdog.max_loop_stall_ms`. 40 ms: the bound must stay below the bridge's own
/// 50 ms force watchdog (PROTOCOL.md), so that after any stall long enough for the bridge to
/// have zeroed the force on its own, the loop has latched a fault too and does not resume
/// pushing the force it held before (the rate limit allows a full step after a gap). Largest
/// gaps measured in 60 s runs on a loaded 2-core VM (README's figures table): 5–18 ms with
/// SCHED_FIFO granted (the hypervisor descheduling the virtual CPU), 22–38 ms at default
/// priority while other processes compiled: at default priority on a machine that busy the
/// margin is thin, which is why the loop asks for SCHED_FIFO. Tight setting: 2.
pub const DEFAULT_MAX_LOOP_STALL_MS: f64 = 40.0;

impl Default for WatchdogConfig {
    fn default() -> Self {
        Self {
            tracker_periods: 2.0,
            device_periods: DEFAULT_DEVICE_PERIODS,
            manipulator_periods: 3.0,
            max_sample_age_ms: 100.0,
            startup_timeout_ms: 1000.0,
            max_link_errors_per_s: 20,
            max_loop_stall_ms: DEFAULT_MAX_LOOP_STALL_MS,
        }
    }
}

/// The scheduling policy the loop's thread asks for.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Scheduling {
    /// SCHED_FIFO at `realtime.priority`: no ordinary process preempts the loop.
    Fifo,
    /// The default time-sharing policy (SCHED_OTHER), timer slack lowered to 1 ns.
    Default,
}

/// Real-time requests of the loop's thread ([`crate::realtime`]). Both are requests: when the
/// operating system refuses (no CAP_SYS_NICE / RLIMIT_RTPRIO, no CAP_IPC_LOCK / RLIMIT_MEMLOCK),
/// the loop runs anyway and `microassist run` says what was refused.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct RealtimeConfig {
    /// Policy asked for. Default `fifo`.
    pub scheduling: Scheduling,
    /// SCHED_FIFO priority, 1–99. 20: above every ordinary process, below the kernel's threaded
    /// interrupt handlers (priority 50), which the loop's own timer and network interrupts need.
    pub priority: u8,
    /// Lock the process's memory (`mlockall(MCL_CURRENT)`) once the loop is built, so no page
    /// the loop touches is paged out and faulted back in during a period. Default true.
    /// (Current pages only: the loop allocates nothing after it is built.)
    pub lock_memory: bool,
}

impl Default for RealtimeConfig {
    fn default() -> Self {
        Self {
            scheduling: Scheduling::Fifo,
            priority: 20,
            lock_memory: true,
        }
    }
}

/// Safety limits, applied after the controller and independent of it.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct LimitsConfig {
    /// Largest force ever sent to the hand, N: the rig's ceiling. The loop refuses to start with
    /// a controller whose f_max is above it (`HardwareError::ForceAboveCeiling`), and clamps
    /// every tick's force to it as the last guard. 1.0: above the paper's f_max = 0.8 N so a
    /// healthy controller is never shaped by it, below the Phantom Premium's 1.4 N continuous
    /// force.
    pub force_clamp_n: f64,
    /// Largest force change per second, N/s. 25: the controller may legitimately go from 0 to
    /// f_max = 0.8 N within one 40 ms tick (20 N/s); faster changes are kicks.
    pub force_rate_n_per_s: f64,
    /// After arming, the force gain ramps from 0 to 1 over this time, s. 1.0: arming never kicks
    /// the hand, and a second is short against a 10–60 s task.
    pub enable_ramp_s: f64,
    /// Largest injection pipette speed the loop commands, µm/s. 500: an expert stroke covers
    /// ~100 µm in about a second; 500 µm/s still crosses the ±300 µm start offsets in < 1 s.
    pub max_pipette_speed_um_s: f64,
    /// Half-extent of the box (camera axes, µm) around `P_c^top` at arming that the injection
    /// pipette may not leave. 400: covers the paper's ±300 µm starts with margin.
    pub workspace_half_extent_um: [f64; 3],
}

impl Default for LimitsConfig {
    fn default() -> Self {
        Self {
            force_clamp_n: 1.0,
            force_rate_n_per_s: 25.0,
            enable_ramp_s: 1.0,
            max_pipette_speed_um_s: 500.0,
            workspace_half_extent_um: [400.0; 3],
        }
    }
}

/// Stylus → pipette mapping.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct MappingConfig {
    /// Pipette travel per stylus travel, µm/mm. 5: the Phantom Premium 1.5's 191 mm of z travel
    /// maps to ~1 mm of pipette travel, enough for the ±300 µm starts, while a 1 mm hand tremor
    /// becomes 5 µm at the tip (below the d2 = 30 µm guidance radius).
    pub um_per_mm: f64,
}

impl Default for MappingConfig {
    fn default() -> Self {
        Self { um_per_mm: 5.0 }
    }
}

/// Where the bridge is.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct BridgeConfig {
    /// `host:port` of the bridge process. Default loopback, port 47800 (PROTOCOL.md).
    pub address: String,
    /// How long to wait for the Welcome, ms. 1000: a loopback or LAN bridge answers in < 1 ms;
    /// the Hello is resent every 100 ms meanwhile.
    pub handshake_timeout_ms: u64,
}

impl Default for BridgeConfig {
    fn default() -> Self {
        Self {
            address: format!("127.0.0.1:{}", crate::protocol::DEFAULT_PORT),
            handshake_timeout_ms: 1000,
        }
    }
}

/// Labels written into the session log's sidecar.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SessionConfig {
    /// Who operates (`expert` makes the log a demonstration).
    pub operator: String,
    /// Input device label.
    pub device: String,
    /// Diameter of the cell, µm. 134.59: mean of mature porcine oocytes (paper; docs/DESIGN.md,
    /// "Frames and units").
    pub cell_diameter_um: f64,
}

impl Default for SessionConfig {
    fn default() -> Self {
        Self {
            operator: "unknown".to_owned(),
            device: "haptic".to_owned(),
            cell_diameter_um: 134.59,
        }
    }
}

/// The whole `hardware.toml`.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct HardwareConfig {
    /// `[timing]`.
    pub timing: TimingConfig,
    /// `[watchdog]`.
    pub watchdog: WatchdogConfig,
    /// `[limits]`.
    pub limits: LimitsConfig,
    /// `[mapping]`.
    pub mapping: MappingConfig,
    /// `[bridge]`.
    pub bridge: BridgeConfig,
    /// `[session]`.
    pub session: SessionConfig,
    /// `[realtime]`.
    pub realtime: RealtimeConfig,
}

/// [`microassist_core::check::positive`], as this crate's error.
fn positive(field: &'static str, v: f64) -> Result<(), ConfigError> {
    microassist_core::check::positive(field, v)
        .map(drop)
        .map_err(|e| ConfigError::Invalid {
            field,
            why: e.reason,
        })
}

impl HardwareConfig {
    /// Reads and validates a `hardware.toml`.
    pub fn load(path: &Path) -> Result<Self, ConfigError> {
        let text = std::fs::read_to_string(path).map_err(|source| ConfigError::Io {
            path: path.to_owned(),
            source,
        })?;
        let cfg: Self = toml::from_str(&text).map_err(|source| ConfigError::Parse {
            path: path.to_owned(),
            source: Box::new(source),
        })?;
        cfg.validate().map_err(|e| match e {
            ConfigError::Invalid { field, why } => ConfigError::InvalidInFile {
                path: path.to_owned(),
                field,
                why,
            },
            other => other,
        })?;
        Ok(cfg)
    }

    /// Refuses zero, negative or non-finite limits and inconsistent rates, naming the field.
    pub fn validate(&self) -> Result<(), ConfigError> {
        let t = &self.timing;
        positive("timing.control_hz", t.control_hz)?;
        positive("timing.device_hz", t.device_hz)?;
        let ratio = t.device_hz / t.control_hz;
        if (ratio - ratio.round()).abs() > 1e-9 || ratio.round() < 1.0 {
            return Err(ConfigError::Invalid {
                field: "timing.device_hz",
                why: format!(
                    "must be an integer multiple of timing.control_hz ({}), got {}",
                    t.control_hz, t.device_hz
                ),
            });
        }
        if t.device_hz > 20_000.0 {
            return Err(ConfigError::Invalid {
                field: "timing.device_hz",
                why: format!("at most 20000 Hz (50 µs periods), got {}", t.device_hz),
            });
        }
        let w = &self.watchdog;
        for (field, v) in [
            ("watchdog.tracker_periods", w.tracker_periods),
            ("watchdog.device_periods", w.device_periods),
            ("watchdog.manipulator_periods", w.manipulator_periods),
        ] {
            positive(field, v)?;
            if v < 1.0 {
                return Err(ConfigError::Invalid {
                    field,
                    why: format!("must be ≥ 1 period (less trips on every sample), got {v}"),
                });
            }
        }
        positive("watchdog.max_sample_age_ms", w.max_sample_age_ms)?;
        positive("watchdog.startup_timeout_ms", w.startup_timeout_ms)?;
        positive("watchdog.max_loop_stall_ms", w.max_loop_stall_ms)?;
        let period_ms = 1e3 / t.device_hz;
        if w.max_loop_stall_ms <= period_ms {
            return Err(ConfigError::Invalid {
                field: "watchdog.max_loop_stall_ms",
                why: format!(
                    "must exceed one device period ({period_ms} ms: every period would trip), \
                     got {}",
                    w.max_loop_stall_ms
                ),
            });
        }
        if !(t.spin_us.is_finite() && t.spin_us >= 0.0 && t.spin_us * 1e-3 < period_ms) {
            return Err(ConfigError::Invalid {
                field: "timing.spin_us",
                why: format!(
                    "must be ≥ 0 and shorter than one device period ({} µs), got {}",
                    period_ms * 1e3,
                    t.spin_us
                ),
            });
        }
        if !(1..=99).contains(&self.realtime.priority) {
            return Err(ConfigError::Invalid {
                field: "realtime.priority",
                why: format!(
                    "SCHED_FIFO priorities are 1-99, got {}",
                    self.realtime.priority
                ),
            });
        }
        let l = &self.limits;
        positive("limits.force_clamp_n", l.force_clamp_n)?;
        positive("limits.force_rate_n_per_s", l.force_rate_n_per_s)?;
        positive("limits.enable_ramp_s", l.enable_ramp_s)?;
        positive("limits.max_pipette_speed_um_s", l.max_pipette_speed_um_s)?;
        for v in l.workspace_half_extent_um {
            positive("limits.workspace_half_extent_um", v)?;
        }
        positive("mapping.um_per_mm", self.mapping.um_per_mm)?;
        if self.bridge.address.trim().is_empty() {
            return Err(ConfigError::Invalid {
                field: "bridge.address",
                why: "must be host:port, got an empty string".to_owned(),
            });
        }
        if self.bridge.handshake_timeout_ms == 0 {
            return Err(ConfigError::Invalid {
                field: "bridge.handshake_timeout_ms",
                why: "must be > 0".to_owned(),
            });
        }
        positive("session.cell_diameter_um", self.session.cell_diameter_um)?;
        Ok(())
    }

    /// Device periods per control tick (`device_hz / control_hz`, validated to be an integer).
    pub fn periods_per_tick(&self) -> u64 {
        (self.timing.device_hz / self.timing.control_hz)
            .round()
            .max(1.0) as u64
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn default_is_valid_and_round_trips() {
        let c = HardwareConfig::default();
        c.validate().unwrap();
        let s = toml::to_string(&c).unwrap();
        let back: HardwareConfig = toml::from_str(&s).unwrap();
        assert_eq!(back, c);
        assert_eq!(c.periods_per_tick(), 40);
    }

    #[test]
    fn defaults_are_the_documented_values() {
        let c = HardwareConfig::default();
        assert_eq!(c.timing.control_hz, 25.0);
        assert_eq!(c.watchdog.max_sample_age_ms, 100.0);
        assert_eq!(c.watchdog.tracker_periods, 2.0);
        assert_eq!(c.watchdog.device_periods, DEFAULT_DEVICE_PERIODS);
        // The loop-stall bound sits below the bridge's own 50 ms force watchdog (PROTOCOL.md).
        assert!(c.watchdog.max_loop_stall_ms < 50.0);
        // The spin tail leaves most of a period to other threads.
        assert!(c.timing.spin_us * 1e-6 * c.timing.device_hz <= 0.25);
        // The clamp must sit above the paper's f_max (the controller's default, 0.8 N) so it
        // never shapes a healthy controller (and the loop accepts the default), and below the
        // Phantom Premium's 1.4 N continuous force.
        let f_max = microassist_policies::AssistParams::default().f_max_n;
        assert!(c.limits.force_clamp_n > f_max && c.limits.force_clamp_n < 1.4);
        // The rate limit must allow 0 → f_max within one 40 ms tick.
        assert!(c.limits.force_rate_n_per_s >= f_max / 0.04);
    }

    #[test]
    fn unknown_key_and_bad_values_are_named() {
        let e = toml::from_str::<HardwareConfig>("[limits]\nforce_clamp = 1.0\n").unwrap_err();
        assert!(e.to_string().contains("force_clamp"), "{e}");
        let c: HardwareConfig = toml::from_str("[limits]\nforce_clamp_n = 0.0\n").unwrap();
        let e = c.validate().unwrap_err();
        assert!(e.to_string().contains("limits.force_clamp_n"), "{e}");
        let c: HardwareConfig = toml::from_str("[timing]\ndevice_hz = 1010.0\n").unwrap();
        let e = c.validate().unwrap_err();
        assert!(e.to_string().contains("timing.device_hz"), "{e}");
        let c: HardwareConfig = toml::from_str("[watchdog]\nmax_sample_age_ms = nan\n").unwrap();
        assert!(
            c.validate()
                .unwrap_err()
                .to_string()
                .contains("max_sample_age_ms")
        );
    }

    #[test]
    fn example_file_is_the_default() {
        let p = Path::new(env!("CARGO_MANIFEST_DIR")).join("hardware.toml");
        assert_eq!(HardwareConfig::load(&p).unwrap(), HardwareConfig::default());
    }

    #[test]
    fn tight_file_differs_from_the_default_only_in_its_tight_bounds() {
        let p = Path::new(env!("CARGO_MANIFEST_DIR")).join("hardware-tight.toml");
        let tight = HardwareConfig::load(&p).unwrap();
        let mut expected = HardwareConfig::default();
        expected.watchdog.device_periods = 2.0;
        expected.watchdog.manipulator_periods = 2.0;
        expected.watchdog.max_loop_stall_ms = 2.0;
        assert_eq!(tight, expected);
    }

    #[test]
    fn loop_stall_bound_and_spin_must_fit_the_period() {
        let c: HardwareConfig = toml::from_str("[watchdog]\nmax_loop_stall_ms = 1.0\n").unwrap();
        let e = c.validate().unwrap_err().to_string();
        assert!(e.contains("watchdog.max_loop_stall_ms"), "{e}");
        let c: HardwareConfig = toml::from_str("[timing]\nspin_us = 1000.0\n").unwrap();
        let e = c.validate().unwrap_err().to_string();
        assert!(e.contains("timing.spin_us"), "{e}");
        let c: HardwareConfig = toml::from_str("[realtime]\npriority = 0\n").unwrap();
        let e = c.validate().unwrap_err().to_string();
        assert!(e.contains("realtime.priority"), "{e}");
    }

    #[test]
    fn load_names_the_file() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("hardware.toml");
        std::fs::write(&p, "[timing]\ncontrol_hz = -1.0\n").unwrap();
        let e = HardwareConfig::load(&p).unwrap_err().to_string();
        assert!(
            e.contains("hardware.toml") && e.contains("timing.control_hz"),
            "{e}"
        );
    }
}
