//! An in-process kinematic rig: a scripted stylus, two speed-limited manipulators and a tracker
//! that sees a still cell with one frame of latency. No physics: it exists to exercise the loop
//! (soak, unit tests, dry runs) on any clock without hardware or a network. The simulated world
//! behind the same traits lives in the root crate (`src/sim_backend.rs`).

use std::time::Duration;

use nalgebra::{UnitQuaternion, Vector3};

use crate::device::{
    CellTracker, HapticCapabilities, HapticDevice, Manipulator, ManipulatorCapabilities,
    ManipulatorCommand, ManipulatorSample, PHANTOM_PREMIUM_1_5_HALF_WORKSPACE_MM, Rig, Stamp,
    StylusSample, TrackerSample,
};
use crate::error::DeviceError;

/// How the scripted hand moves the stylus.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum StylusScript {
    /// Held still at a point, mm.
    Still(Vector3<f64>),
    /// Back-and-forth strokes along y (sinusoid), plus a slow z sweep, about `centre_mm`.
    Strokes {
        /// Centre of the motion, mm.
        centre_mm: Vector3<f64>,
        /// Stroke amplitude along y, mm.
        amplitude_mm: f64,
        /// Stroke period, s.
        period_s: f64,
    },
}

impl StylusScript {
    fn at(&self, t_s: f64) -> Vector3<f64> {
        match *self {
            Self::Still(p) => p,
            Self::Strokes {
                centre_mm,
                amplitude_mm,
                period_s,
            } => {
                let w = std::f64::consts::TAU / period_s;
                centre_mm
                    + Vector3::new(
                        0.0,
                        amplitude_mm * (w * t_s).sin(),
                        0.5 * amplitude_mm * (0.1 * w * t_s).sin(),
                    )
            }
        }
    }
}

/// The scripted haptic device.
#[derive(Debug)]
pub struct KinematicHaptic {
    /// The hand's script.
    pub script: StylusScript,
    /// Stylus rate, Hz (a fresh sample per `pump` at most this often).
    pub rate_hz: f64,
    /// Largest force, N.
    pub max_force_n: f64,
    /// Fault injection: report this instead of the scripted position.
    pub override_position_mm: Option<Vector3<f64>>,
    /// Fault injection: the device's e-stop.
    pub estop: bool,
    /// Fault injection: stop producing fresh samples.
    pub frozen: bool,
    /// Button bits reported.
    pub buttons: u32,
    sample: Option<StylusSample>,
    seq: u64,
    next_ns: u64,
    /// Last force received, N.
    pub last_force_n: Vector3<f64>,
    /// Whether the last force command had `enable` set.
    pub last_enable: bool,
    /// Largest force norm ever received, N.
    pub max_force_seen_n: f64,
}

/// A speed-limited manipulator (moves straight to its target at the commanded speed).
#[derive(Debug)]
pub struct KinematicManipulator {
    /// Position, µm.
    pub position_um: Vector3<f64>,
    /// Rate of position samples, Hz.
    pub rate_hz: f64,
    /// Fastest speed, µm/s.
    pub max_speed_um_s: f64,
    target_um: Vector3<f64>,
    speed_um_s: f64,
    velocity_um_s: Option<Vector3<f64>>,
    sample: Option<ManipulatorSample>,
    seq: u64,
    next_ns: u64,
    last_ns: Option<u64>,
    /// Stop commands received.
    pub stops: u64,
    /// Fault injection: stop producing fresh samples.
    pub frozen: bool,
}

impl KinematicManipulator {
    fn new(position_um: Vector3<f64>, rate_hz: f64) -> Self {
        Self {
            position_um,
            rate_hz,
            // 1 mm/s: a typical micromanipulator's fine-motion top speed (e.g. Eppendorf
            // TransferMan 4r offers up to 10 mm/s coarse; 1 mm/s is ample for the loop's 500 µm/s).
            max_speed_um_s: 1000.0,
            target_um: position_um,
            speed_um_s: 0.0,
            velocity_um_s: None,
            sample: None,
            seq: 0,
            next_ns: 0,
            last_ns: None,
            stops: 0,
            frozen: false,
        }
    }

    fn advance(&mut self, now_ns: u64) {
        let dt = self
            .last_ns
            .map_or(0.0, |l| now_ns.saturating_sub(l) as f64 * 1e-9);
        self.last_ns = Some(now_ns);
        if let Some(v) = self.velocity_um_s {
            self.position_um += v * dt;
        } else {
            let d = self.target_um - self.position_um;
            let max = self.speed_um_s.min(self.max_speed_um_s) * dt;
            let n = d.norm();
            self.position_um += if n > max && n > 0.0 { d * (max / n) } else { d };
        }
        if !self.frozen && now_ns >= self.next_ns {
            self.seq += 1;
            let t = Duration::from_nanos(now_ns);
            self.sample = Some(ManipulatorSample {
                stamp: Stamp {
                    seq: self.seq,
                    captured_at: t,
                    arrival: t,
                },
                position_um: self.position_um,
                moving: (self.target_um - self.position_um).norm() > 0.0,
                fault: false,
            });
            self.next_ns = now_ns + (1e9 / self.rate_hz) as u64;
        }
    }
}

impl Manipulator for KinematicManipulator {
    fn capabilities(&self) -> ManipulatorCapabilities {
        ManipulatorCapabilities {
            axes: 3,
            max_speed_um_s: self.max_speed_um_s,
            travel_min_um: Vector3::repeat(-5000.0),
            travel_max_um: Vector3::repeat(5000.0),
            rate_hz: self.rate_hz,
        }
    }
    fn position(&mut self, _now: Duration) -> Result<Option<ManipulatorSample>, DeviceError> {
        Ok(self.sample)
    }
    fn command(&mut self, cmd: &ManipulatorCommand, _now: Duration) -> Result<(), DeviceError> {
        match *cmd {
            ManipulatorCommand::Stop => {
                self.stops += 1;
                self.target_um = self.position_um;
                self.velocity_um_s = None;
            }
            ManipulatorCommand::MoveTo {
                target_um,
                speed_um_s,
            } => {
                self.target_um = target_um;
                self.speed_um_s = speed_um_s;
                self.velocity_um_s = None;
            }
            ManipulatorCommand::Velocity { velocity_um_s } => {
                self.velocity_um_s = Some(velocity_um_s);
            }
        }
        Ok(())
    }
}

impl HapticDevice for KinematicHaptic {
    fn capabilities(&self) -> HapticCapabilities {
        HapticCapabilities {
            max_force_n: self.max_force_n,
            workspace_min_mm: -Vector3::from(PHANTOM_PREMIUM_1_5_HALF_WORKSPACE_MM),
            workspace_max_mm: Vector3::from(PHANTOM_PREMIUM_1_5_HALF_WORKSPACE_MM),
            rate_hz: self.rate_hz,
        }
    }
    fn stylus(&mut self, _now: Duration) -> Result<Option<StylusSample>, DeviceError> {
        Ok(self.sample)
    }
    fn command_force(
        &mut self,
        force_n: &Vector3<f64>,
        enable: bool,
        _now: Duration,
    ) -> Result<(), DeviceError> {
        self.last_force_n = if enable { *force_n } else { Vector3::zeros() };
        self.last_enable = enable;
        self.max_force_seen_n = self.max_force_seen_n.max(self.last_force_n.norm());
        Ok(())
    }
}

impl KinematicHaptic {
    fn advance(&mut self, now_ns: u64) {
        if self.frozen || now_ns < self.next_ns {
            return;
        }
        self.seq += 1;
        let t = Duration::from_nanos(now_ns);
        let position_mm = self
            .override_position_mm
            .unwrap_or_else(|| self.script.at(now_ns as f64 * 1e-9));
        self.sample = Some(StylusSample {
            stamp: Stamp {
                seq: self.seq,
                captured_at: t,
                arrival: t,
            },
            position_mm,
            orientation: UnitQuaternion::identity(),
            buttons: self.buttons,
            estop: self.estop,
            device_fault: false,
        });
        // Half a period early at most, so a loop running at exactly the device rate always
        // finds a fresh sample despite rounding.
        self.next_ns = now_ns + (0.5e9 / self.rate_hz) as u64;
    }
}

/// The tracker: a still cell (or one drifting at a constant velocity), one frame of latency.
#[derive(Debug)]
pub struct KinematicTracker {
    /// Cell top at t = 0, µm.
    pub cell_top_um: Vector3<f64>,
    /// Drift, µm/s.
    pub drift_um_s: Vector3<f64>,
    /// Camera rate, Hz.
    pub rate_hz: f64,
    /// Fault injection: stop producing fresh samples.
    pub frozen: bool,
    /// Fault injection: extra age of each sample, s (a lagging camera pipeline).
    pub extra_latency_s: f64,
    sample: Option<TrackerSample>,
    seq: u64,
    next_ns: u64,
}

impl KinematicTracker {
    fn advance(&mut self, now_ns: u64) {
        if self.frozen || now_ns < self.next_ns {
            return;
        }
        let period_s = 1.0 / self.rate_hz;
        // One frame of latency (docs/DESIGN.md, "Camera tracker"): what arrives now was exposed a
        // frame ago.
        let captured_s = (now_ns as f64 * 1e-9 - period_s - self.extra_latency_s).max(0.0);
        self.seq += 1;
        self.sample = Some(TrackerSample {
            stamp: Stamp {
                seq: self.seq,
                captured_at: Duration::from_secs_f64(captured_s),
                arrival: Duration::from_nanos(now_ns),
            },
            cell_top_um: self.cell_top_um + self.drift_um_s * captured_s,
        });
        self.next_ns = now_ns + (period_s * 1e9) as u64;
    }
}

impl CellTracker for KinematicTracker {
    fn rate_hz(&self) -> f64 {
        self.rate_hz
    }
    fn latest(&mut self, _now: Duration) -> Result<Option<TrackerSample>, DeviceError> {
        Ok(self.sample)
    }
}

/// The whole kinematic rig.
#[derive(Debug)]
pub struct KinematicRig {
    /// The stylus.
    pub haptic: KinematicHaptic,
    /// The injection pipette, starting 150 µm above the cell top (one of the paper's starts).
    pub injection: KinematicManipulator,
    /// The holding pipette, at 9 o'clock.
    pub holding: KinematicManipulator,
    /// The camera.
    pub tracker: KinematicTracker,
}

impl KinematicRig {
    /// A rig with the stylus at `device_hz`, the camera at 25 Hz, manipulators at 50 Hz
    /// (a typical USB micromanipulator position report rate), and the cell of docs/DESIGN.md,
    /// "Frames and units".
    pub fn new(script: StylusScript, device_hz: f64) -> Self {
        // Mean porcine oocyte diameter 134.59 µm (docs/DESIGN.md, "Frames and units"): the top is
        // R = 67.3 µm above the centre at the origin.
        let cell_top = Vector3::new(0.0, 0.0, 67.295);
        Self {
            haptic: KinematicHaptic {
                script,
                rate_hz: device_hz,
                // Phantom Premium 1.5: 1.4 N continuous.
                max_force_n: 1.4,
                override_position_mm: None,
                estop: false,
                frozen: false,
                buttons: 0,
                sample: None,
                seq: 0,
                next_ns: 0,
                last_force_n: Vector3::zeros(),
                last_enable: false,
                max_force_seen_n: 0.0,
            },
            injection: KinematicManipulator::new(cell_top + Vector3::new(40.0, 0.0, 150.0), 50.0),
            holding: KinematicManipulator::new(Vector3::new(-140.0, 0.0, 0.0), 50.0),
            tracker: KinematicTracker {
                cell_top_um: cell_top,
                drift_um_s: Vector3::zeros(),
                rate_hz: 25.0,
                frozen: false,
                extra_latency_s: 0.0,
                sample: None,
                seq: 0,
                next_ns: 0,
            },
        }
    }
}

impl Rig for KinematicRig {
    fn pump(&mut self, now: Duration) -> Result<(), DeviceError> {
        let n = u64::try_from(now.as_nanos()).unwrap_or(u64::MAX);
        self.haptic.advance(n);
        self.injection.advance(n);
        self.holding.advance(n);
        self.tracker.advance(n);
        Ok(())
    }
    fn haptic(&mut self) -> &mut dyn HapticDevice {
        &mut self.haptic
    }
    fn injection(&mut self) -> &mut dyn Manipulator {
        &mut self.injection
    }
    fn holding(&mut self) -> &mut dyn Manipulator {
        &mut self.holding
    }
    fn tracker(&mut self) -> &mut dyn CellTracker {
        &mut self.tracker
    }
}
