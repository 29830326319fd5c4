//! The device traits the loop drives, and the [`Rig`] that bundles one of each.
//!
//! Every sample carries a [`Stamp`]: a sequence number (fresh = higher than the last one seen),
//! when it was captured and when it arrived, both on the loop's [`Clock`](crate::Clock). The loop
//! hands `now` to every call so that in-process backends (simulation, kinematic test rigs) need no
//! clock of their own; network backends use it to stamp arrivals.

use std::time::Duration;

use nalgebra::{UnitQuaternion, Vector3};

pub use crate::command::ManipulatorCommand;
use crate::error::DeviceError;

/// Where a sample comes from in time.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Stamp {
    /// Strictly increasing per stream; a sample with the same `seq` as the last one is not fresh.
    pub seq: u64,
    /// When the quantity was measured (camera exposure, encoder read), loop clock.
    pub captured_at: Duration,
    /// When this process received it, loop clock. The watchdog measures freshness by arrival.
    pub arrival: Duration,
}

/// The stylus of a haptic device.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct StylusSample {
    /// Time stamp.
    pub stamp: Stamp,
    /// Stylus tip, mm, in camera-frame axes (the backend applies the device→camera rotation).
    pub position_mm: Vector3<f64>,
    /// Stylus orientation, camera-frame axes.
    pub orientation: UnitQuaternion<f64>,
    /// Button bits ([`crate::protocol::BUTTON_ARM`], others free).
    pub buttons: u32,
    /// The device's own emergency stop is pressed.
    pub estop: bool,
    /// The device reports a fault of its own.
    pub device_fault: bool,
}

/// What a haptic device can do.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct HapticCapabilities {
    /// Largest continuous force, N (Phantom Premium 1.5: 1.4 N continuous, 8.5 N peak).
    pub max_force_n: f64,
    /// Stylus workspace, mm, camera-frame axes (lower corner).
    pub workspace_min_mm: Vector3<f64>,
    /// Stylus workspace, mm, camera-frame axes (upper corner).
    pub workspace_max_mm: Vector3<f64>,
    /// Rate at which fresh stylus samples arrive, Hz.
    pub rate_hz: f64,
}

/// A haptic device (Phantom Premium class): the operator's hand moves the stylus, the loop
/// pushes a force on it.
pub trait HapticDevice: Send {
    /// The device's limits.
    fn capabilities(&self) -> HapticCapabilities;
    /// The latest stylus sample, `None` before the first one.
    fn stylus(&mut self, now: Duration) -> Result<Option<StylusSample>, DeviceError>;
    /// Display `force_n` (N, camera-frame axes) until the next command. The loop has already
    /// limited it; `enable = false` asks the device to output zero whatever the vector says.
    fn command_force(
        &mut self,
        force_n: &Vector3<f64>,
        enable: bool,
        now: Duration,
    ) -> Result<(), DeviceError>;
}

/// A motorised pipette's position.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ManipulatorSample {
    /// Time stamp.
    pub stamp: Stamp,
    /// Tip position, µm, camera frame.
    pub position_um: Vector3<f64>,
    /// The axes are moving.
    pub moving: bool,
    /// The controller reports a fault of its own.
    pub fault: bool,
}

/// What a manipulator can do.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ManipulatorCapabilities {
    /// Motorised axes (3: x, y, z).
    pub axes: u8,
    /// Highest speed, µm/s.
    pub max_speed_um_s: f64,
    /// Travel, camera frame, µm (lower corner).
    pub travel_min_um: Vector3<f64>,
    /// Travel, camera frame, µm (upper corner).
    pub travel_max_um: Vector3<f64>,
    /// Rate at which fresh position samples arrive, Hz.
    pub rate_hz: f64,
}

/// A micromanipulator carrying one pipette (one for the injection, one for the holding pipette).
pub trait Manipulator: Send {
    /// The manipulator's limits.
    fn capabilities(&self) -> ManipulatorCapabilities;
    /// The latest position sample, `None` before the first one.
    fn position(&mut self, now: Duration) -> Result<Option<ManipulatorSample>, DeviceError>;
    /// Send a move, velocity or stop command.
    fn command(&mut self, cmd: &ManipulatorCommand, now: Duration) -> Result<(), DeviceError>;
    /// Stop all axes now.
    fn stop(&mut self, now: Duration) -> Result<(), DeviceError> {
        self.command(&ManipulatorCommand::Stop, now)
    }
}

/// The cell top `P_c^top` as the camera tracker last saw it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TrackerSample {
    /// Time stamp (`captured_at` = exposure time; the tracker's latency is `arrival − captured_at`).
    pub stamp: Stamp,
    /// `P_c^top`, µm, camera frame.
    pub cell_top_um: Vector3<f64>,
}

/// The camera tracker of the cell.
pub trait CellTracker: Send {
    /// Rate at which fresh samples arrive, Hz (25 for the paper's camera).
    fn rate_hz(&self) -> f64;
    /// The latest sample, `None` before the first one.
    fn latest(&mut self, now: Duration) -> Result<Option<TrackerSample>, DeviceError>;
}

/// Half the workspace of a Phantom Premium 1.5 (High Force), mm per axis: the device's
/// 381 × 267 × 191 mm workspace (SensAble/3D Systems data sheet), centred on the stylus home.
pub const PHANTOM_PREMIUM_1_5_HALF_WORKSPACE_MM: [f64; 3] = [190.5, 133.5, 95.5];

/// A tracker that reports whatever sample its backend last received (the bridge's packets, the
/// sim backend's world thread): no generation of its own, so the watchdog sees real arrival.
#[derive(Clone, Copy, Debug)]
pub struct LatestSampleTracker {
    rate_hz: f64,
    sample: Option<TrackerSample>,
}

impl LatestSampleTracker {
    /// A tracker at `rate_hz` with no sample yet.
    pub fn new(rate_hz: f64) -> Self {
        Self {
            rate_hz,
            sample: None,
        }
    }

    /// Stores the newest sample.
    pub fn set(&mut self, sample: TrackerSample) {
        self.sample = Some(sample);
    }
}

impl CellTracker for LatestSampleTracker {
    fn rate_hz(&self) -> f64 {
        self.rate_hz
    }
    fn latest(&mut self, _now: Duration) -> Result<Option<TrackerSample>, DeviceError> {
        Ok(self.sample)
    }
}

/// Counters of a network link's sequence checks (zero for in-process rigs).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct LinkCounters {
    /// Sequence numbers skipped (packets lost).
    pub dropped: u64,
    /// Packets with the sequence number of the last accepted one (discarded).
    pub duplicated: u64,
    /// Packets older than the last accepted one (discarded: state never goes backwards).
    pub reordered: u64,
}

impl LinkCounters {
    /// Sum of all link errors.
    pub fn total(&self) -> u64 {
        self.dropped + self.duplicated + self.reordered
    }
}

/// One haptic device, two manipulators and a tracker: what the loop drives.
pub trait Rig: Send {
    /// Receive whatever arrived since the last call (network backends) or advance the world to
    /// `now` (simulation backends). Called once per device period, before the devices are read.
    fn pump(&mut self, now: Duration) -> Result<(), DeviceError>;
    /// The haptic device.
    fn haptic(&mut self) -> &mut dyn HapticDevice;
    /// The injection pipette's manipulator (`P_i`).
    fn injection(&mut self) -> &mut dyn Manipulator;
    /// The holding pipette's manipulator (`P_h`).
    fn holding(&mut self) -> &mut dyn Manipulator;
    /// The camera tracker (`P_c^top`).
    fn tracker(&mut self) -> &mut dyn CellTracker;
    /// Link counters (dropped, duplicated, reordered packets); zero for in-process rigs.
    fn link(&self) -> LinkCounters {
        LinkCounters::default()
    }
    /// Orderly end: the backend zeroes the force and stops the pipettes on its side too.
    fn close(&mut self, _now: Duration) -> Result<(), DeviceError> {
        Ok(())
    }
}
