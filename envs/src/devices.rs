//! Input devices: the conventional joystick (rate control, no force) and the haptic stylus
//! (position control with force output) with the hand that holds it.

use serde::{Deserialize, Serialize};

use crate::error::{in_range, positive};
use crate::{EnvError, Vec3};

/// Which input device the operator holds.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
#[cfg_attr(feature = "clap", derive(clap::ValueEnum))]
pub enum DeviceKind {
    /// Conventional micromanipulator joystick (condition (a)).
    Joystick,
    /// Phantom Premium class haptic device (conditions (b), (c)).
    Haptic,
}

impl DeviceKind {
    /// The spelling used in files and sidecars.
    pub fn as_str(self) -> &'static str {
        match self {
            Self::Joystick => "joystick",
            Self::Haptic => "haptic",
        }
    }
}

/// Top speed of the rig's motorised micromanipulator that carries the injection pipette, µm/s:
/// the pipette moves no faster than this whatever device commands it (the paper's haptic device
/// replaces the joystick, not the manipulator: "this manipulation of the haptic device is reflected
/// in the actual injection pipette manipulation", III). 250 µm/s: the order of the "fine" speed
/// range of hydraulic/motorised ICSI manipulators (e.g. Narishige MMO-202ND, Eppendorf
/// TransferMan 4r in its proportional mode), the speed the joystick reaches at full stick
/// deflection ([`JoystickConfig::max_speed_xy_um_s`]); fast enough to cross the 300 µm start
/// offset in about 2 s, slow enough for micrometre positioning. The speed values above are not
/// checked against the manufacturers' datasheets.
pub const MANIPULATOR_TOP_SPEED_UM_S: f64 = 250.0;

/// Joystick configuration: a 2-D stick for x, y and a rotating knob on top for z, all rate
/// (velocity) control, no force output (paper III-A, Fig. 3).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct JoystickConfig {
    /// Pipette speed at full stick deflection, µm/s; default the manipulator's top speed,
    /// [`MANIPULATOR_TOP_SPEED_UM_S`].
    pub max_speed_xy_um_s: f64,
    /// Pipette z speed at full knob rotation rate, µm/s (same reasoning; knobs are slower).
    pub max_speed_z_um_s: f64,
    /// Dead band of the stick as a fraction of full deflection (mechanical centring, ~2 %).
    pub dead_band: f64,
    /// Half travel of the stick at the hand, mm: converts hand tremor (mm) to deflection.
    /// 20 mm: a typical micromanipulator joystick handle throw.
    pub half_travel_mm: f64,
}

impl Default for JoystickConfig {
    fn default() -> Self {
        Self {
            max_speed_xy_um_s: MANIPULATOR_TOP_SPEED_UM_S,
            max_speed_z_um_s: 200.0,
            dead_band: 0.02,
            half_travel_mm: 20.0,
        }
    }
}

impl JoystickConfig {
    /// Refuses non-positive speeds and a dead band outside [0, 0.5).
    pub fn validate(&self, file: &str) -> Result<(), EnvError> {
        positive(file, "joystick.max_speed_xy_um_s", self.max_speed_xy_um_s)?;
        positive(file, "joystick.max_speed_z_um_s", self.max_speed_z_um_s)?;
        in_range(file, "joystick.dead_band", self.dead_band, 0.0, 0.49)?;
        positive(file, "joystick.half_travel_mm", self.half_travel_mm)
    }

    /// Max speed per axis, µm/s.
    pub fn max_speed(&self) -> Vec3 {
        Vec3::new(
            self.max_speed_xy_um_s,
            self.max_speed_xy_um_s,
            self.max_speed_z_um_s,
        )
    }
}

/// The joystick: integrates the deflection (x, y stick, z knob; each in [−1, 1]) into the pipette
/// target, with the dead band removed and the remaining travel rescaled.
#[derive(Clone, Debug)]
pub struct Joystick {
    cfg: JoystickConfig,
    target_um: Vec3,
}

impl Joystick {
    /// A joystick whose pipette target starts at `start_um`.
    pub fn new(cfg: JoystickConfig, start_um: Vec3) -> Self {
        Self {
            cfg,
            target_um: start_um,
        }
    }

    /// Applies the mean deflection over one tick of `dt_s`; returns the new pipette target.
    /// Non-finite deflections are treated as released (zero).
    pub fn update(&mut self, deflection: Vec3, dt_s: f64) -> Vec3 {
        let db = self.cfg.dead_band;
        let shape = |d: f64| {
            if !d.is_finite() {
                return 0.0;
            }
            let d = d.clamp(-1.0, 1.0);
            if d.abs() <= db {
                0.0
            } else {
                d.signum() * (d.abs() - db) / (1.0 - db)
            }
        };
        let v = self.cfg.max_speed();
        self.target_um += Vec3::new(
            v.x * shape(deflection.x),
            v.y * shape(deflection.y),
            v.z * shape(deflection.z),
        ) * dt_s;
        self.target_um
    }

    /// Deflection that yields velocity `v_um_s` (inverse of the dead-band shaping), clipped.
    pub fn deflection_for(&self, v_um_s: &Vec3) -> Vec3 {
        let db = self.cfg.dead_band;
        let inv = |v: f64, vmax: f64| {
            let d = (v / vmax).clamp(-1.0, 1.0);
            if d == 0.0 {
                0.0
            } else {
                d.signum() * (db + d.abs() * (1.0 - db))
            }
        };
        let m = self.cfg.max_speed();
        Vec3::new(inv(v_um_s.x, m.x), inv(v_um_s.y, m.y), inv(v_um_s.z, m.z))
    }

    /// Configuration.
    pub fn config(&self) -> &JoystickConfig {
        &self.cfg
    }

    /// Current pipette target, µm.
    pub fn target(&self) -> Vec3 {
        self.target_um
    }
}

/// Specifications of the 3D Systems (formerly SensAble) PHANTOM Premium 1.5 High Force, the
/// device of the paper (III-A), from the manufacturer's datasheet.
pub mod phantom_premium_15hf {
    /// Force-feedback workspace, mm (W × H × D): 381 × 267 × 191.
    pub const WORKSPACE_MM: [f64; 3] = [381.0, 267.0, 191.0];
    /// Maximum exertable force at the nominal position, N.
    pub const PEAK_FORCE_N: f64 = 37.5;
    /// Continuous exertable force (24 h), N: the limit a controller should respect.
    pub const CONTINUOUS_FORCE_N: f64 = 6.2;
    /// Nominal position resolution, mm (~860 dpi).
    pub const POSITION_RESOLUTION_MM: f64 = 0.03;
    /// Apparent mass at the tip, kg (< 150 g on the datasheet; 136 g used here).
    pub const APPARENT_MASS_KG: f64 = 0.136;
    /// Back-drive friction, N (datasheet order: 0.04 N).
    pub const BACKDRIVE_FRICTION_N: f64 = 0.04;
    /// Servo rate of the device loop, Hz (OpenHaptics runs the force loop at 1 kHz).
    pub const SERVO_HZ: f64 = 1000.0;
}

/// Haptic configuration: device, workspace scale and the hand that holds the stylus.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct HapticConfig {
    /// Pipette µm per stylus mm. 5 µm/mm maps the 381 mm workspace width onto 1.9 mm of pipette
    /// travel, which covers a 10× field of view (~1.3 mm) and the ±300 µm starts with margin,
    /// while a 0.03 mm encoder step becomes 0.15 µm at the pipette.
    pub um_per_mm: f64,
    /// Force the device may apply, N (clamped to the datasheet's continuous force).
    pub force_limit_n: f64,
    /// Apparent device mass, kg.
    pub device_mass_kg: f64,
    /// Servo substeps per control tick (1 kHz servo at 25 Hz control = 40).
    pub servo_substeps: usize,
}

impl Default for HapticConfig {
    fn default() -> Self {
        Self {
            um_per_mm: 5.0,
            force_limit_n: phantom_premium_15hf::CONTINUOUS_FORCE_N,
            device_mass_kg: phantom_premium_15hf::APPARENT_MASS_KG,
            servo_substeps: 40,
        }
    }
}

impl HapticConfig {
    /// Refuses non-positive values and a force limit above the device's continuous force.
    pub fn validate(&self, file: &str) -> Result<(), EnvError> {
        positive(file, "haptic.um_per_mm", self.um_per_mm)?;
        in_range(
            file,
            "haptic.force_limit_n",
            self.force_limit_n,
            0.0,
            phantom_premium_15hf::CONTINUOUS_FORCE_N,
        )?;
        positive(file, "haptic.device_mass_kg", self.device_mass_kg)?;
        if self.servo_substeps == 0 || self.servo_substeps > 1000 {
            return Err(crate::error::invalid(
                file,
                "haptic.servo_substeps",
                format!("must be in 1..=1000, got {}", self.servo_substeps),
            ));
        }
        Ok(())
    }
}

/// The manipulator under a position-control device: it drives the pipette toward the position
/// the device commands at no more than [`MANIPULATOR_TOP_SPEED_UM_S`] (the vector speed), so a
/// stylus moved faster than that leaves the pipette lagging until it catches up.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Manipulator {
    at_um: Vec3,
}

impl Manipulator {
    /// A manipulator holding the pipette at `start_um`.
    pub fn new(start_um: Vec3) -> Self {
        Self { at_um: start_um }
    }

    /// Moves the pipette toward `target_um` for one tick of `dt_s`; returns where it is, µm.
    /// A non-finite target holds the pipette.
    pub fn follow(&mut self, target_um: &Vec3, dt_s: f64) -> Vec3 {
        if target_um.iter().all(|v| v.is_finite()) {
            let step = target_um - self.at_um;
            let cap = MANIPULATOR_TOP_SPEED_UM_S * dt_s.max(0.0);
            let n = step.norm();
            self.at_um += if n > cap { step * (cap / n) } else { step };
        }
        self.at_um
    }

    /// The pipette position, µm.
    pub fn position(&self) -> Vec3 {
        self.at_um
    }
}

/// Mechanical impedance of the operator's hand on the stylus (a spring–damper toward the
/// person's reference — the hand position they intend — plus the hand's mass), the standard
/// model of arm/hand impedance (Hogan, ASME J. Dyn. Syst. Meas. Control 107, 1985;
/// Mussa-Ivaldi, Hogan & Bizzi, J. Neurosci. 5(10), 1985; Dolan, Friedman & Ebner, IEEE TBME
/// 40(3), 1993). Each person's values come from `operator::human`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct HandImpedance {
    /// Stiffness toward the intended position, N/m.
    pub stiffness_n_per_m: f64,
    /// Damping, N·s/m.
    pub damping_ns_per_m: f64,
    /// Effective mass of the hand and fingers moving with the stylus, kg.
    pub mass_kg: f64,
}

/// The haptic stylus with a hand on it: the device's force acts on the stylus, the hand is a
/// spring–damper–mass between the person's reference and the stylus, and the stylus position
/// (encoder-quantised, scaled) is the pipette target. Integrated at the device's servo rate.
#[derive(Clone, Debug)]
pub struct HapticStylus {
    cfg: HapticConfig,
    hand: HandImpedance,
    /// Stylus position, mm (device frame = camera frame axes, origin at the episode start).
    x_mm: Vec3,
    v_mm_s: Vec3,
    /// Pipette position when the stylus is at its origin, µm.
    pipette_origin_um: Vec3,
    /// Largest force magnitude sent to the hand so far, N.
    peak_force_n: f64,
}

impl HapticStylus {
    /// A device whose stylus origin maps to `pipette_start_um`.
    pub fn new(cfg: HapticConfig, hand: HandImpedance, pipette_start_um: Vec3) -> Self {
        Self {
            cfg,
            hand,
            x_mm: Vec3::zeros(),
            v_mm_s: Vec3::zeros(),
            pipette_origin_um: pipette_start_um,
            peak_force_n: 0.0,
        }
    }

    /// Stylus position (mm) that puts the pipette at `p_um`.
    pub fn stylus_for(&self, p_um: &Vec3) -> Vec3 {
        (p_um - self.pipette_origin_um) / self.cfg.um_per_mm
    }

    /// The force the device actually applies for a commanded `force_n`: clamped to its limit,
    /// zero if not finite.
    pub fn applied_force_n(&self, force_n: &Vec3) -> Vec3 {
        if force_n.iter().all(|v| v.is_finite()) {
            microassist_policies::equations::clamp_norm(*force_n, self.cfg.force_limit_n)
        } else {
            Vec3::zeros()
        }
    }

    /// Where the stylus is relative to the hand's reference `reference_mm`, expressed at the
    /// pipette, µm (what the person feels the hand pushed off its intent by).
    pub fn deflection_um(&self, reference_mm: &Vec3) -> Vec3 {
        (self.x_mm - reference_mm) * self.cfg.um_per_mm
    }

    /// Integrates the stylus over one tick of `dt_s`: the hand pulls toward the person's
    /// reference `intent_mm(t)` (sampled at every servo substep), the device pushes with
    /// `force_n` ([`Self::applied_force_n`]). Returns the pipette target, µm
    /// (encoder-quantised).
    pub fn update(
        &mut self,
        t0_s: f64,
        dt_s: f64,
        force_n: &Vec3,
        intent_mm: impl Fn(f64) -> Vec3,
    ) -> Vec3 {
        let f_dev = self.applied_force_n(force_n);
        self.peak_force_n = self.peak_force_n.max(f_dev.norm());
        let m = self.hand.mass_kg + self.cfg.device_mass_kg;
        let k = self.hand.stiffness_n_per_m / 1000.0; // N per mm
        let b = self.hand.damping_ns_per_m / 1000.0; // N·s per mm
        let n = self.cfg.servo_substeps;
        let h = dt_s / n as f64;
        for i in 0..n {
            let t = t0_s + (i as f64 + 1.0) * h;
            let f_hand = (intent_mm(t) - self.x_mm) * k - self.v_mm_s * b;
            let mut f = f_hand + f_dev;
            // back-drive friction opposes motion (Coulomb), never reverses it within a substep
            let sp = self.v_mm_s.norm();
            if sp > 1e-9 {
                f -= self.v_mm_s * (phantom_premium_15hf::BACKDRIVE_FRICTION_N / sp);
            }
            // a (mm/s²) = F (N) / m (kg) · 1000 mm/m; semi-implicit Euler
            self.v_mm_s += f / m * 1000.0 * h;
            self.x_mm += self.v_mm_s * h;
        }
        let q = phantom_premium_15hf::POSITION_RESOLUTION_MM;
        let xq = self.x_mm.map(|v| (v / q).round() * q);
        self.pipette_origin_um + xq * self.cfg.um_per_mm
    }

    /// Stylus position, mm.
    pub fn stylus_mm(&self) -> Vec3 {
        self.x_mm
    }

    /// Largest force sent to the hand so far, N.
    pub fn peak_force_n(&self) -> f64 {
        self.peak_force_n
    }

    /// Configuration.
    pub fn config(&self) -> &HapticConfig {
        &self.cfg
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn joystick_is_velocity_control_with_dead_band() {
        let mut j = Joystick::new(JoystickConfig::default(), Vec3::zeros());
        let p = j.update(Vec3::new(1.0, 0.01, -0.5), 0.04);
        assert!((p.x - 250.0 * 0.04).abs() < 1e-9);
        assert_eq!(p.y, 0.0, "inside the dead band");
        assert!(p.z < 0.0);
        // holding still keeps the position
        assert_eq!(j.update(Vec3::zeros(), 0.04), p);
        // deflection_for inverts the shaping
        let d = j.deflection_for(&Vec3::new(100.0, -50.0, 0.0));
        let mut k = Joystick::new(JoystickConfig::default(), Vec3::zeros());
        let q = k.update(d, 1.0);
        assert!((q - Vec3::new(100.0, -50.0, 0.0)).norm() < 1e-9);
        // NaN releases the stick
        assert_eq!(k.update(Vec3::new(f64::NAN, 0.0, 0.0), 1.0), q);
    }

    #[test]
    fn the_manipulator_never_exceeds_its_top_speed_and_catches_up() {
        assert_eq!(MANIPULATOR_TOP_SPEED_UM_S, 250.0);
        assert_eq!(
            JoystickConfig::default().max_speed_xy_um_s,
            MANIPULATOR_TOP_SPEED_UM_S
        );
        let mut m = Manipulator::new(Vec3::zeros());
        // a jump of 300 µm on every axis: the pipette moves 10 µm per 40 ms tick along it
        let goal = Vec3::new(300.0, -300.0, 300.0);
        let mut last = m.position();
        for _ in 0..60 {
            let p = m.follow(&goal, 0.04);
            assert!((p - last).norm() <= MANIPULATOR_TOP_SPEED_UM_S * 0.04 + 1e-9);
            last = p;
        }
        let d = goal.norm();
        let ticks = (d / (MANIPULATOR_TOP_SPEED_UM_S * 0.04)).ceil() as usize;
        let mut n = Manipulator::new(Vec3::zeros());
        for _ in 0..ticks - 1 {
            n.follow(&goal, 0.04);
        }
        assert!(
            (n.position() - goal).norm() > 1.0,
            "not there one tick early"
        );
        assert_eq!(n.follow(&goal, 0.04), goal, "there on time");
        assert_eq!(n.follow(&Vec3::new(f64::NAN, 0.0, 0.0), 0.04), goal);
    }

    fn hand() -> HandImpedance {
        HandImpedance {
            stiffness_n_per_m: 400.0,
            damping_ns_per_m: 8.0,
            mass_kg: 0.15,
        }
    }

    #[test]
    fn haptic_hand_yields_to_force_by_its_stiffness() {
        let mut d = HapticStylus::new(HapticConfig::default(), hand(), Vec3::zeros());
        let f = Vec3::new(0.8, 0.0, 0.0);
        let mut p = Vec3::zeros();
        for i in 0..100 {
            p = d.update(i as f64 * 0.04, 0.04, &f, |_| Vec3::zeros());
        }
        // static deflection F/K = 0.8 N / 400 N/m = 2 mm → 10 µm at 5 µm/mm; Coulomb friction
        // may hold the stylus anywhere within ±f/K of it, plus one encoder step
        let fr = phantom_premium_15hf::BACKDRIVE_FRICTION_N;
        let q = phantom_premium_15hf::POSITION_RESOLUTION_MM * 5.0;
        let (lo, hi) = ((0.8 - fr) / 0.4 * 5.0 - q, (0.8 + fr) / 0.4 * 5.0 + q);
        assert!(
            p.x >= lo && p.x <= hi && p.y == 0.0,
            "{p:?} not in [{lo}, {hi}]"
        );
        assert!(d.peak_force_n() <= HapticConfig::default().force_limit_n);
    }

    #[test]
    fn haptic_force_is_limited_and_nan_is_zero() {
        let mut d = HapticStylus::new(HapticConfig::default(), hand(), Vec3::zeros());
        d.update(0.0, 0.04, &Vec3::new(100.0, 0.0, 0.0), |_| Vec3::zeros());
        assert!((d.peak_force_n() - phantom_premium_15hf::CONTINUOUS_FORCE_N).abs() < 1e-12);
        let mut e = HapticStylus::new(HapticConfig::default(), hand(), Vec3::zeros());
        let p = e.update(0.0, 0.04, &Vec3::new(f64::NAN, 0.0, 0.0), |_| Vec3::zeros());
        assert_eq!(p, Vec3::zeros());
    }

    #[test]
    fn haptic_follows_the_hand_intent() {
        let mut d = HapticStylus::new(HapticConfig::default(), hand(), Vec3::new(10.0, 0.0, 0.0));
        let goal = Vec3::new(20.0, 0.0, 0.0);
        let mut p = Vec3::zeros();
        for i in 0..50 {
            p = d.update(i as f64 * 0.04, 0.04, &Vec3::zeros(), |_| goal);
        }
        assert!(
            (p - Vec3::new(10.0 + 100.0, 0.0, 0.0)).norm() < 1.5,
            "{p:?}"
        );
    }
}
