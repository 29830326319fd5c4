//! Expert demonstrations: the embedded expert, started beside the cell in the working region (the
//! default) or from a task's start over the cell centre (`DemoSite`).

use microassist_sim::SimConfig;

use crate::EnvError;
use crate::devices::DeviceKind;
use crate::episode::{Detail, TaskOutcome, run_task};
use crate::error::invalid;
use crate::operator::default_operators;
use crate::spec::{EnvConfig, TaskSpec};

/// Where a demonstration's tip starts (docs/DESIGN.md, "Demonstrations").
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum DemoSite {
    /// In the working region beside the cell: [`DEMO_START_CLEARANCE_UM`] beyond its outline in
    /// +x, y at the centre, the height within ±[`WORKING_REGION_UM`] of the cell top's.
    #[default]
    BesideCell,
    /// Like a task's start: x and y at the cell centre, any height (relative to the cell top; the
    /// episode moves a start inside the cell out along z until the needle is clear, as for
    /// tasks, docs/DESIGN.md, "Start heights").
    OverCentre,
}

/// Options of [`record_expert_demo`].
#[derive(Clone, Debug, PartialEq)]
pub struct DemoOptions {
    /// Start height of the tip relative to the cell top, µm: within the working region ±30 µm
    /// beside the cell ([`DemoSite::BesideCell`]), any finite height over the centre.
    pub initial_height_um: f64,
    /// Where the tip starts in x–y.
    pub site: DemoSite,
    /// Device the expert uses (the paper's demonstrations: the joystick).
    pub device: DeviceKind,
    /// Time limit, s.
    pub time_limit_s: f64,
    /// The simulated world.
    pub sim: SimConfig,
    /// Sensors and devices.
    pub env: EnvConfig,
}

impl Default for DemoOptions {
    fn default() -> Self {
        Self {
            initial_height_um: 0.0,
            site: DemoSite::BesideCell,
            device: DeviceKind::Joystick,
            time_limit_s: 120.0,
            sim: SimConfig::default(),
            env: EnvConfig::default(),
        }
    }
}

/// Half-height of the working region, µm: demonstrations start with the tip within ±30 µm of the
/// cell top's height.
pub const WORKING_REGION_UM: f64 = 30.0;

/// Where a demonstration's tip starts in x: this far beyond the cell's outline on the +x side
/// the pipette comes from, µm (y at the cell centre). At the working region's heights a tip over
/// the cell centre would start inside the cell (up to 30 µm below its top); an expert brings the
/// pipette into the working region beside the cell, clear of it by about the clearance the
/// scripted strategy keeps while it settles the height (25 µm, `operator::script`).
pub const DEMO_START_CLEARANCE_UM: f64 = 25.0;

/// Records one expert demonstration: the embedded expert profile, without assistance, until the
/// polar body is at 12/6 o'clock, starting at `opts.site`: beside the cell in the working region
/// (tip within ±[`WORKING_REGION_UM`] of the cell top's height, [`DEMO_START_CLEARANCE_UM`]
/// beyond its outline in +x, y at the centre) or over the cell centre at any height.
pub fn record_expert_demo(seed: u64, opts: &DemoOptions) -> Result<TaskOutcome, EnvError> {
    if !opts.initial_height_um.is_finite() {
        return Err(invalid(
            "<demo options>",
            "initial_height_um",
            format!("must be finite, got {}", opts.initial_height_um),
        ));
    }
    if opts.site == DemoSite::BesideCell && opts.initial_height_um.abs() > WORKING_REGION_UM {
        return Err(invalid(
            "<demo options>",
            "initial_height_um",
            format!(
                "must be within ±{WORKING_REGION_UM} µm of the cell top beside the cell, got {}",
                opts.initial_height_um
            ),
        ));
    }
    let ops = default_operators();
    let expert = crate::operator::find_operator(&ops, "expert")?;
    let spec = TaskSpec {
        operator: expert,
        device: opts.device,
        initial_height_um: opts.initial_height_um,
        initial_offset_xy_um: match opts.site {
            DemoSite::BesideCell => [opts.sim.radius_um() + DEMO_START_CLEARANCE_UM, 0.0],
            DemoSite::OverCentre => [0.0, 0.0],
        },
        time_limit_s: opts.time_limit_s,
        sim: opts.sim.clone(),
        seed,
        env: opts.env.clone(),
    };
    run_task(&spec, None, Detail::Samples)
}
