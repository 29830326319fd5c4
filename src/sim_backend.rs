//! The `sim` backend of `microassist run`: the envs world with a scripted operator on a simulated
//! haptic device, behind `microassist-hardware`'s device traits, so the real-time loop runs end
//! to end without hardware (on a real or an accelerated clock).
//!
//! What is simulated where:
//! - `microassist_envs::AssistEnv` holds the world (rapier), the camera tracker (noise, one frame
//!   of latency), the motor encoders and the scripted operator with the haptic device's hand
//!   model. It runs on its own thread, like hardware outside the loop's process: whenever the
//!   loop's clock passes a tick boundary, [`Rig::pump`] hands it the mean of the forces the loop
//!   commanded over that tick (acting on the operator's hand) and it steps one control tick
//!   (1/`control_hz`); its result arrives at a later pump, stamped on arrival. A physics step
//!   (~1 ms) therefore never blocks a 1 ms device period; the price is one tick of latency between
//!   world and loop, as a real camera has.
//! - The stylus the loop reads is the operator's hand as the envs device model moves it, mapped
//!   back through the loop's `mapping.um_per_mm` (`stylus = (P_i − P_i(0)) / um_per_mm`), so the
//!   loop's stylus → pipette mapping reproduces where the world put the pipette.
//! - In the envs world the operator's device drives the pipette itself; the loop's MoveTo
//!   commands to the simulated injection manipulator are recorded (largest gap between command
//!   and world pipette: [`SimRig::max_command_gap_um`]) but do not move it. The loop's speed and
//!   workspace limits therefore act on the commands only in this backend; on a bridge they act
//!   on the real manipulator.
//! - When a task ends (completed or time limit) the next seed starts a new task and the operator
//!   "presses the arm button" (`BUTTON_ARM`), so the loop re-arms and the controller restarts at
//!   t = 0, as the paper's assistance does per task.

use std::sync::mpsc::{Receiver, SyncSender, TryRecvError, TrySendError, sync_channel};
use std::thread::JoinHandle;
use std::time::Duration;

use anyhow::Context;
use microassist_envs::AssistAction;
use microassist_envs::{AssistEnv, DeviceKind, Env, OperatorProfile, TaskSpec};
use microassist_hardware::protocol::BUTTON_ARM;
use microassist_hardware::{
    CellTracker, DeviceError, HapticCapabilities, HapticDevice, LatestSampleTracker, Manipulator,
    ManipulatorCapabilities, ManipulatorCommand, ManipulatorSample,
    PHANTOM_PREMIUM_1_5_HALF_WORKSPACE_MM, Rig, Stamp, StylusSample, TrackerSample,
};
use nalgebra::{UnitQuaternion, Vector3};

/// Largest force the simulated device displays, N (Phantom Premium 1.5: 1.4 N continuous).
const SIM_MAX_FORCE_N: f64 = 1.4;
/// Ticks the operator holds the arm button after a task starts (one is enough for the edge).
const ARM_PRESS_TICKS: u32 = 2;

/// The simulated haptic device as the loop sees it.
pub struct SimHaptic {
    rate_hz: f64,
    sample: Option<StylusSample>,
    seq: u64,
    force_sum: Vector3<f64>,
    force_count: u32,
}

impl HapticDevice for SimHaptic {
    fn capabilities(&self) -> HapticCapabilities {
        HapticCapabilities {
            max_force_n: SIM_MAX_FORCE_N,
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
        if enable {
            self.force_sum += force_n;
        }
        self.force_count += 1;
        Ok(())
    }
}

/// A simulated manipulator (position from the world's encoders).
pub struct SimManipulator {
    rate_hz: f64,
    sample: Option<ManipulatorSample>,
    last_command_um: Option<Vector3<f64>>,
    stops: u64,
}

impl Manipulator for SimManipulator {
    fn capabilities(&self) -> ManipulatorCapabilities {
        ManipulatorCapabilities {
            axes: 3,
            max_speed_um_s: 1000.0,
            travel_min_um: Vector3::repeat(-5000.0),
            travel_max_um: Vector3::repeat(5000.0),
            rate_hz: self.rate_hz,
        }
    }
    fn position(&mut self, _now: Duration) -> Result<Option<ManipulatorSample>, DeviceError> {
        Ok(self.sample)
    }
    fn command(&mut self, cmd: &ManipulatorCommand, _now: Duration) -> Result<(), DeviceError> {
        match cmd {
            ManipulatorCommand::MoveTo { target_um, .. } => self.last_command_um = Some(*target_um),
            ManipulatorCommand::Stop => self.stops += 1,
            ManipulatorCommand::Velocity { .. } => {}
        }
        Ok(())
    }
}

/// What the world thread sends back after a tick: the observation
/// `[t, P_c^top (tracked), P_i, P_h]` and whether this tick started a new task.
#[derive(Clone, Copy, Debug)]
struct WorldResult {
    obs: [f64; 10],
    new_task: bool,
    completed: bool,
    failed: bool,
}

fn to_array(obs: &[f64]) -> [f64; 10] {
    let mut a = [f64::NAN; 10];
    for (d, s) in a.iter_mut().zip(obs) {
        *d = *s;
    }
    a
}

/// The world thread: steps the env for every force it receives; starts the next task (next
/// seed) when one ends. Ends when the rig drops its sender.
fn world_thread(
    mut env: AssistEnv,
    first_seed: u64,
    rx: Receiver<Vector3<f64>>,
    tx: SyncSender<WorldResult>,
) {
    let mut next_seed = first_seed.wrapping_add(1);
    while let Ok(force_n) = rx.recv() {
        let action = AssistAction {
            force_n,
            assistance_position_um: None,
            colour: None,
        };
        let r = match env.step(&action) {
            Ok(step) if step.terminated || step.truncated => match env.reset(Some(next_seed), None)
            {
                Ok((obs, _)) => {
                    next_seed = next_seed.wrapping_add(1);
                    WorldResult {
                        obs: to_array(&obs),
                        new_task: true,
                        completed: step.terminated,
                        failed: false,
                    }
                }
                Err(_) => WorldResult {
                    obs: to_array(&step.obs),
                    new_task: false,
                    completed: step.terminated,
                    failed: true,
                },
            },
            Ok(step) => WorldResult {
                obs: to_array(&step.obs),
                new_task: false,
                completed: false,
                failed: false,
            },
            Err(_) => WorldResult {
                obs: [f64::NAN; 10],
                new_task: false,
                completed: false,
                failed: true,
            },
        };
        if tx.send(r).is_err() {
            return;
        }
    }
}

/// The envs world and scripted operator behind the hardware traits.
pub struct SimRig {
    to_world: Option<SyncSender<Vector3<f64>>>,
    from_world: Receiver<WorldResult>,
    world: Option<JoinHandle<()>>,
    tick_ns: u64,
    next_tick_ns: u64,
    tick_seq: u64,
    um_per_mm: f64,
    pipette0_um: Vector3<f64>,
    arm_press: u32,
    tasks_started: u64,
    tasks_completed: u64,
    max_command_gap_um: f64,
    haptic: SimHaptic,
    injection: SimManipulator,
    holding: SimManipulator,
    tracker: LatestSampleTracker,
}

fn obs_vec(obs: &[f64], at: usize) -> Vector3<f64> {
    Vector3::new(
        obs.get(at).copied().unwrap_or(f64::NAN),
        obs.get(at + 1).copied().unwrap_or(f64::NAN),
        obs.get(at + 2).copied().unwrap_or(f64::NAN),
    )
}

impl SimRig {
    /// A rig whose first task is `operator` on the haptic device from `initial_height_um`
    /// above the cell top, named by `seed`; the world ticks at `control_hz`, the stylus is
    /// sampled at `device_hz`.
    pub fn new(
        operator: OperatorProfile,
        initial_height_um: f64,
        seed: u64,
        control_hz: f64,
        device_hz: f64,
        um_per_mm: f64,
    ) -> anyhow::Result<Self> {
        let mut spec = TaskSpec::new(operator, DeviceKind::Haptic, initial_height_um, seed);
        spec.sim.control_hz = control_hz;
        let mut env = AssistEnv::new(spec).context("sim backend: building the envs world")?;
        let (obs, _) = env
            .reset(Some(seed), None)
            .context("sim backend: first task")?;
        let (to_world, world_rx) = sync_channel(1);
        let (world_tx, from_world) = sync_channel(1);
        let world = std::thread::Builder::new()
            .name("sim-world".into())
            .spawn(move || world_thread(env, seed, world_rx, world_tx))
            .context("sim backend: starting the world thread")?;
        let tick_ns = (1e9 / control_hz).round() as u64;
        let mut rig = Self {
            to_world: Some(to_world),
            from_world,
            world: Some(world),
            tick_ns,
            next_tick_ns: 0,
            tick_seq: 0,
            um_per_mm,
            pipette0_um: Vector3::zeros(),
            arm_press: 0,
            tasks_started: 0,
            tasks_completed: 0,
            max_command_gap_um: 0.0,
            haptic: SimHaptic {
                rate_hz: device_hz,
                sample: None,
                seq: 0,
                force_sum: Vector3::zeros(),
                force_count: 0,
            },
            injection: SimManipulator {
                rate_hz: control_hz,
                sample: None,
                last_command_um: None,
                stops: 0,
            },
            holding: SimManipulator {
                rate_hz: control_hz,
                sample: None,
                last_command_um: None,
                stops: 0,
            },
            tracker: LatestSampleTracker::new(control_hz),
        };
        rig.tasks_started = 1;
        rig.pipette0_um = obs_vec(&obs, 4);
        rig.arm_press = ARM_PRESS_TICKS;
        rig.publish(&obs, Duration::ZERO);
        Ok(rig)
    }

    /// Tasks started and completed so far.
    pub fn tasks(&self) -> (u64, u64) {
        (self.tasks_started, self.tasks_completed)
    }

    /// Largest distance between the loop's pipette command and the world's pipette, µm.
    pub fn max_command_gap_um(&self) -> f64 {
        self.max_command_gap_um
    }

    fn publish(&mut self, obs: &[f64], now: Duration) {
        self.tick_seq += 1;
        let frame = Duration::from_nanos(self.tick_ns);
        self.tracker.set(TrackerSample {
            stamp: Stamp {
                seq: self.tick_seq,
                // The envs tracker reports the cell with one frame of latency.
                captured_at: now.saturating_sub(frame),
                arrival: now,
            },
            cell_top_um: obs_vec(obs, 1),
        });
        let stamp = Stamp {
            seq: self.tick_seq,
            captured_at: now,
            arrival: now,
        };
        let p_i = obs_vec(obs, 4);
        if let Some(c) = self.injection.last_command_um {
            self.max_command_gap_um = self.max_command_gap_um.max((c - p_i).norm());
        }
        self.injection.sample = Some(ManipulatorSample {
            stamp,
            position_um: p_i,
            moving: false,
            fault: false,
        });
        self.holding.sample = Some(ManipulatorSample {
            stamp,
            position_um: obs_vec(obs, 7),
            moving: false,
            fault: false,
        });
    }

    /// Hands the world the mean force of the tick that just ended.
    fn send_force(&mut self) -> Result<(), DeviceError> {
        let n = self.haptic.force_count.max(1);
        let force_n = self.haptic.force_sum / f64::from(n);
        self.haptic.force_sum = Vector3::zeros();
        self.haptic.force_count = 0;
        let Some(tx) = &self.to_world else {
            return Err(DeviceError::Disconnected {
                why: "sim world thread ended",
            });
        };
        match tx.try_send(force_n) {
            Ok(()) => Ok(()),
            // Still computing the last tick: this tick's force is dropped (the world runs
            // late, and the loop's watchdog sees the tracker go quiet if that persists).
            Err(TrySendError::Full(_)) => Ok(()),
            Err(TrySendError::Disconnected(_)) => Err(DeviceError::Disconnected {
                why: "sim world thread ended",
            }),
        }
    }

    fn receive(&mut self, now: Duration) -> Result<(), DeviceError> {
        match self.from_world.try_recv() {
            Ok(r) => {
                if r.failed {
                    return Err(DeviceError::Device {
                        what: "sim world step",
                    });
                }
                if r.completed {
                    self.tasks_completed += 1;
                }
                if r.new_task {
                    self.tasks_started += 1;
                    self.pipette0_um = obs_vec(&r.obs, 4);
                    self.arm_press = ARM_PRESS_TICKS;
                } else {
                    self.arm_press = self.arm_press.saturating_sub(1);
                }
                self.publish(&r.obs, now);
                Ok(())
            }
            Err(TryRecvError::Empty) => Ok(()),
            Err(TryRecvError::Disconnected) => Err(DeviceError::Disconnected {
                why: "sim world thread ended",
            }),
        }
    }
}

impl Drop for SimRig {
    fn drop(&mut self) {
        self.to_world = None; // ends the world thread's recv loop
        if let Some(w) = self.world.take() {
            let _ = w.join();
        }
    }
}

impl Rig for SimRig {
    fn pump(&mut self, now: Duration) -> Result<(), DeviceError> {
        let now_ns = u64::try_from(now.as_nanos()).unwrap_or(u64::MAX);
        self.receive(now)?;
        if now_ns >= self.next_tick_ns {
            // One world tick per boundary, never a burst: after a stall the world simply runs
            // late, as a real rig's tracker would deliver its next frame.
            if self.next_tick_ns > 0 {
                self.send_force()?;
            }
            self.next_tick_ns = now_ns + self.tick_ns;
        }
        // A fresh stylus sample every device period: the hand as the world last moved it.
        self.haptic.seq += 1;
        let p_i = self
            .injection
            .sample
            .map_or(self.pipette0_um, |s| s.position_um);
        self.haptic.sample = Some(StylusSample {
            stamp: Stamp {
                seq: self.haptic.seq,
                captured_at: now,
                arrival: now,
            },
            position_mm: (p_i - self.pipette0_um) / self.um_per_mm,
            orientation: UnitQuaternion::identity(),
            buttons: if self.arm_press > 0 { BUTTON_ARM } else { 0 },
            estop: false,
            device_fault: false,
        });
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

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use microassist_envs::{default_operators, find_operator};
    use microassist_hardware::{Fault, HardwareConfig, RealClock, RtLoop};
    use microassist_policies::{AssistParams, GmmLstm, synthetic_models};

    /// The loop config of the sim-backend tests: a 250 Hz device and watchdog bounds relaxed for
    /// a shared CI machine (the default bounds are tested in microassist-hardware), a 0.2 s
    /// enable ramp.
    pub(crate) fn relaxed_config() -> HardwareConfig {
        let mut cfg = HardwareConfig::default();
        cfg.timing.device_hz = 250.0;
        cfg.watchdog.device_periods = 50.0;
        cfg.watchdog.tracker_periods = 5.0;
        cfg.watchdog.manipulator_periods = 5.0;
        cfg.watchdog.max_loop_stall_ms = 200.0;
        cfg.limits.enable_ramp_s = 0.2;
        cfg
    }

    /// The envs world drives the loop end to end on a real clock: tracker and encoders arrive
    /// at 25 Hz, the loop arms, the controller's force reaches the world, nothing times out.
    /// (The bounds are relaxed: a shared CI machine descheduling this thread or the world's is
    /// not what this test is about; the default bounds are tested in microassist-hardware.)
    #[test]
    fn sim_world_feeds_the_loop_and_receives_its_force() {
        let cfg = relaxed_config();
        let ops = default_operators();
        let op = find_operator(&ops, "A").unwrap();
        let rig = SimRig::new(
            op,
            150.0,
            3,
            25.0,
            cfg.timing.device_hz,
            cfg.mapping.um_per_mm,
        )
        .unwrap();
        let m = synthetic_models(0);
        let c = GmmLstm::new(m.gmm, m.lstm, AssistParams::default()).unwrap();
        let mut l = RtLoop::new(&cfg, RealClock::new(), rig, Box::new(c), None).unwrap();
        l.run_for(Duration::from_millis(1200));
        let s = l.stats();
        for f in [
            Fault::TrackerTimeout,
            Fault::ManipulatorTimeout,
            Fault::StaleSample,
        ] {
            assert!(!s.seen.contains(f), "{f}: {s:?}");
        }
        assert!(s.ticks >= 25, "{s:?}");
        assert!(s.arms >= 1);
        assert!(
            s.max_force_n > 0.0,
            "the controller's force reached the device: {s:?}"
        );
        let (started, _) = l.rig().tasks();
        assert!(started >= 1);
        assert!(l.rig().max_command_gap_um().is_finite());
        let stats = l.shutdown().unwrap();
        assert!(stats.ticks >= s.ticks);
    }
}
