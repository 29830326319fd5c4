//! The task: who operates with which device from where, in which world, under which seed
//! (a task file's contents, [`TaskSpec`]), the sensors' and devices' settings ([`EnvConfig`]),
//! the paper's start heights and the polar body's seeded start.

use std::f64::consts::PI;

use microassist_sim::SimConfig;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use crate::EnvError;
use crate::attempts::AttemptThresholds;
use crate::devices::{DeviceKind, HapticConfig, JoystickConfig};
use crate::error::{in_range, invalid, positive};
use crate::operator::{OperatorProfile, default_operators};
use crate::sensors::TrackerConfig;

/// The paper's five start heights relative to the cell top, µm (V-A, Fig. 10(i)).
pub const START_HEIGHTS_UM: [f64; 5] = [0.0, 150.0, -150.0, 300.0, -300.0];

/// Which z of the cell a start height is read from (docs/DESIGN.md, "Start heights"). x and y
/// start at the cell centre either way, as the paper says (V-A).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum StartReading {
    /// From the cell top `P_c^top` (the default): the paper's own coordinates are relative to
    /// the cell top (III-A: "the cell top coordinates of the maximum z coordinates of the cell",
    /// the models' inputs `P_i(t) − P_c^top(0)`), and read so, every one of its five starts is
    /// outside the cell.
    #[default]
    CellTop,
    /// From the cell centre: the 0 µm start then lies inside the cell and is moved out along z
    /// until the needle is clear (docs/DESIGN.md, "Start heights").
    CellCentre,
}

impl StartReading {
    /// Its name in scenario files and reports: `cell_top`, `cell_centre`.
    pub fn name(self) -> &'static str {
        match self {
            Self::CellTop => "cell_top",
            Self::CellCentre => "cell_centre",
        }
    }

    /// A start height read this way, as the height relative to the cell top the episode takes
    /// (`TaskSpec::initial_height_um`), for a cell of `cell_diameter_um`.
    pub fn height_above_top_um(self, height_um: f64, cell_diameter_um: f64) -> f64 {
        match self {
            Self::CellTop => height_um,
            Self::CellCentre => height_um - 0.5 * cell_diameter_um,
        }
    }
}

/// Polar-body start: at least this far from both targets, degrees (docs/DESIGN.md, "Episodes,
/// attempts, metrics").
pub const START_MARGIN_DEG: f64 = 30.0;

/// RNG streams derived from a task seed, so each random element has its own sequence.
pub(crate) mod stream {
    pub const SCENE: u64 = 1;
    pub const TRACKER: u64 = 2;
    pub const OPERATOR: u64 = 3;
}

pub(crate) fn rng_for(seed: u64, stream: u64) -> ChaCha8Rng {
    let mut r = ChaCha8Rng::seed_from_u64(seed);
    r.set_stream(stream);
    r
}

/// Everything of a task besides the operator, device and start (the `env` table of a task file).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct EnvConfig {
    /// Camera tracker.
    pub tracker: TrackerConfig,
    /// Joystick.
    pub joystick: JoystickConfig,
    /// Haptic device.
    pub haptic: HapticConfig,
    /// Attempt classification thresholds.
    pub attempts: AttemptThresholds,
    /// The task is done when θ is within this of 0° or 180°, degrees (±10°: docs/DESIGN.md,
    /// "Episodes, attempts, metrics").
    pub target_tolerance_deg: f64,
}

impl Default for EnvConfig {
    fn default() -> Self {
        Self {
            tracker: TrackerConfig::default(),
            joystick: JoystickConfig::default(),
            haptic: HapticConfig::default(),
            attempts: AttemptThresholds::default(),
            target_tolerance_deg: 10.0,
        }
    }
}

impl EnvConfig {
    /// Validates every part, naming `file` and the field.
    pub fn validate(&self, file: &str) -> Result<(), EnvError> {
        self.tracker.validate(file)?;
        self.joystick.validate(file)?;
        self.haptic.validate(file)?;
        self.attempts.validate(file)?;
        in_range(
            file,
            "target_tolerance_deg",
            self.target_tolerance_deg,
            0.1,
            START_MARGIN_DEG - 0.1,
        )
    }
}

/// One task.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TaskSpec {
    /// Who operates.
    pub operator: OperatorProfile,
    /// With which device.
    pub device: DeviceKind,
    /// Initial tip height relative to the cell top, µm: 0, ±150, ±300 in the paper.
    pub initial_height_um: f64,
    /// Initial tip offset in x, y from the cell centre, µm (default 0).
    #[serde(default)]
    pub initial_offset_xy_um: [f64; 2],
    /// Time limit, s (default 120); a task hitting it is not completed.
    #[serde(default = "default_time_limit")]
    pub time_limit_s: f64,
    /// The simulated world.
    #[serde(default)]
    pub sim: SimConfig,
    /// Names the episode: polar-body start, tracker noise, the operator's noise and tremor.
    pub seed: u64,
    /// Sensors, devices, thresholds.
    #[serde(default)]
    pub env: EnvConfig,
}

fn default_time_limit() -> f64 {
    120.0
}

impl Default for TaskSpec {
    /// The expert on the joystick from the cell top's height, seed 0.
    fn default() -> Self {
        let operator = default_operators()
            .into_iter()
            .next()
            .unwrap_or_else(fallback_profile);
        Self {
            operator,
            device: DeviceKind::Joystick,
            initial_height_um: 0.0,
            initial_offset_xy_um: [0.0, 0.0],
            time_limit_s: default_time_limit(),
            sim: SimConfig::default(),
            seed: 0,
            env: EnvConfig::default(),
        }
    }
}

/// The embedded expert; the embedded file is guarded by a unit test, so this cannot fail in a
/// released build.
fn fallback_profile() -> OperatorProfile {
    panic!("the embedded envs/operators.toml does not parse; its unit test says why")
}

impl TaskSpec {
    /// A task of the paper's protocol: `operator` on `device` from `initial_height_um`.
    pub fn new(
        operator: OperatorProfile,
        device: DeviceKind,
        initial_height_um: f64,
        seed: u64,
    ) -> Self {
        Self {
            operator,
            device,
            initial_height_um,
            seed,
            ..Self::default()
        }
    }

    /// Validates the task; `file` names its source in errors.
    pub fn validate(&self, file: &str) -> Result<(), EnvError> {
        self.operator.validate(file)?;
        in_range(
            file,
            "initial_height_um",
            self.initial_height_um,
            -2000.0,
            2000.0,
        )?;
        in_range(
            file,
            "initial_offset_xy_um[0]",
            self.initial_offset_xy_um[0],
            -2000.0,
            2000.0,
        )?;
        in_range(
            file,
            "initial_offset_xy_um[1]",
            self.initial_offset_xy_um[1],
            -2000.0,
            2000.0,
        )?;
        positive(file, "time_limit_s", self.time_limit_s)?;
        if self.time_limit_s > 3600.0 {
            return Err(invalid(file, "time_limit_s", "at most 3600 s"));
        }
        self.sim
            .validate()
            .map_err(|e| invalid(file, "sim", e.to_string()))?;
        self.env.validate(file)
    }

    /// Parses a task file (TOML, unknown keys refused) and validates it.
    pub fn from_toml(text: &str, file: &str) -> Result<Self, EnvError> {
        let t: Self = toml::from_str(text).map_err(|e| EnvError::Parse {
            file: file.to_owned(),
            message: e.to_string(),
        })?;
        t.validate(file)?;
        Ok(t)
    }

    /// Loads a task file.
    pub fn load(path: &std::path::Path) -> Result<Self, EnvError> {
        let text = std::fs::read_to_string(path).map_err(|source| EnvError::Io {
            path: path.to_owned(),
            source,
        })?;
        Self::from_toml(&text, &path.display().to_string())
    }
}

/// The polar body's start angle for `seed`, degrees: uniform over the angles at least
/// [`START_MARGIN_DEG`] from both 0° and 180°.
pub fn polar_body_start_deg(seed: u64) -> f64 {
    let mut rng = rng_for(seed, stream::SCENE);
    let span = 180.0 - 2.0 * START_MARGIN_DEG; // 120° per half
    let u: f64 = rng.random_range(0.0..2.0 * span);
    if u < span {
        START_MARGIN_DEG + u
    } else {
        180.0 + START_MARGIN_DEG + (u - span)
    }
}

/// Angle of θ from the nearest target (0° or 180°), rad.
pub fn angle_to_target_rad(theta: f64) -> f64 {
    let t = theta.rem_euclid(PI);
    t.min(PI - t)
}

/// The paper's protocol for one condition: every profile × the five start heights × `reps`
/// repetitions, seeds `base_seed + k` in that order.
pub fn protocol_specs(
    operators: &[OperatorProfile],
    device: DeviceKind,
    reps: u32,
    base_seed: u64,
) -> Vec<TaskSpec> {
    let mut out = Vec::new();
    let mut k = 0u64;
    for op in operators {
        for &h in &START_HEIGHTS_UM {
            for _ in 0..reps {
                out.push(TaskSpec::new(
                    op.clone(),
                    device,
                    h,
                    base_seed.wrapping_add(k),
                ));
                k += 1;
            }
        }
    }
    out
}
