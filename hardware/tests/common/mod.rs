//! Helpers shared by the integration tests.
#![allow(dead_code)]

use microassist_hardware::HardwareConfig;
use microassist_policies::{
    AssistParams, Controller, ControllerInput, ControllerOutput, Faults, GmmLstm, Vec3,
    synthetic_models,
};

/// A controller that returns a fixed force (or NaN from tick `nan_from` on).
pub struct FixedForce {
    pub force_n: Vec3,
    pub nan_from: Option<u64>,
    pub fault_from: Option<u64>,
    pub ticks: u64,
}

impl FixedForce {
    pub fn new(force_n: Vec3) -> Self {
        Self {
            force_n,
            nan_from: None,
            fault_from: None,
            ticks: 0,
        }
    }
}

impl Controller for FixedForce {
    fn name(&self) -> &'static str {
        "fixed"
    }
    fn reset(&mut self, _first: &ControllerInput) {
        self.ticks = 0;
    }
    fn step(&mut self, input: &ControllerInput) -> ControllerOutput {
        self.ticks += 1;
        let mut out = ControllerOutput::idle(input.pipette_um, Faults::NONE);
        out.force_n = self.force_n;
        if self.nan_from.is_some_and(|t| self.ticks >= t) {
            out.force_n = Vec3::new(f64::NAN, 0.0, 0.0);
        }
        if self.fault_from.is_some_and(|t| self.ticks >= t) {
            out.faults = Faults::NON_FINITE_INTERNAL;
        }
        out
    }
}

/// Condition (c) with the synthetic models (deterministic, seed 7).
pub fn controller_c() -> Box<dyn Controller> {
    controller_c_with(AssistParams::default())
}

/// Controller (c) over the same synthetic models with `params`.
pub fn controller_c_with(params: AssistParams) -> Box<dyn Controller> {
    let m = synthetic_models(7);
    Box::new(GmmLstm::new(m.gmm, m.lstm, params).unwrap())
}

/// A config for fast tests: enable ramp 0.1 s.
pub fn fast_config() -> HardwareConfig {
    let mut c = HardwareConfig::default();
    c.limits.enable_ramp_s = 0.1;
    c
}

/// A kinematic rig whose devices' last commands stay readable after the loop is gone.
pub mod probe {
    use std::sync::{Arc, Mutex};
    use std::time::Duration;

    use microassist_hardware::DeviceError;
    use microassist_hardware::device::*;
    use microassist_hardware::kinematic::KinematicRig;
    use microassist_policies::Vec3;

    /// What the devices saw last, readable after the loop (and the rig) are gone.
    #[derive(Default, Debug)]
    pub struct Seen {
        pub force_n: Vec3,
        pub enable: bool,
        pub injection_stops: u64,
        pub holding_stops: u64,
        pub closed: bool,
    }

    /// A kinematic rig that mirrors its devices' last commands into shared memory.
    pub struct Probe {
        pub inner: KinematicRig,
        pub seen: Arc<Mutex<Seen>>,
    }

    impl Probe {
        fn mirror(&self) {
            let mut s = self.seen.lock().unwrap();
            s.force_n = self.inner.haptic.last_force_n;
            s.enable = self.inner.haptic.last_enable;
            s.injection_stops = self.inner.injection.stops;
            s.holding_stops = self.inner.holding.stops;
        }
    }

    impl Rig for Probe {
        fn pump(&mut self, now: Duration) -> Result<(), DeviceError> {
            self.mirror();
            self.inner.pump(now)
        }
        fn haptic(&mut self) -> &mut dyn HapticDevice {
            &mut self.inner.haptic
        }
        fn injection(&mut self) -> &mut dyn Manipulator {
            &mut self.inner.injection
        }
        fn holding(&mut self) -> &mut dyn Manipulator {
            &mut self.inner.holding
        }
        fn tracker(&mut self) -> &mut dyn CellTracker {
            &mut self.inner.tracker
        }
        fn close(&mut self, _now: Duration) -> Result<(), DeviceError> {
            // close() runs after the loop zeroed the force and stopped the pipettes.
            self.mirror();
            self.seen.lock().unwrap().closed = true;
            Ok(())
        }
    }
}
