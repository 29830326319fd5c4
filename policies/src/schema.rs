//! The demonstration / session-log schema (docs/DESIGN.md, "Files").
//!
//! One row per 40 ms sample, absolute camera-frame positions in µm. The same schema is written by
//! the expert-demonstration recorder (`envs` + `training`), by the hardware session log
//! (`hardware`) and read back by `training`'s validating loader. It lives here, in the crate that
//! every one of them already depends on, so the three cannot drift apart.

use nalgebra::Vector3;
use serde::{Deserialize, Serialize};

/// Version of the CSV columns and the JSON sidecar. Bump on any incompatible change.
pub const SCHEMA_VERSION: u32 = 1;

/// Nominal sample rate of demonstrations and session logs (paper IV-A: "every 40 ms").
pub const SAMPLE_RATE_HZ: f64 = 25.0;

/// The required CSV columns, in order.
pub const REQUIRED_COLUMNS: [&str; 10] = [
    "t_s",
    "cell_top_x_um",
    "cell_top_y_um",
    "cell_top_z_um",
    "pipette_x_um",
    "pipette_y_um",
    "pipette_z_um",
    "holding_x_um",
    "holding_y_um",
    "holding_z_um",
];

/// Optional CSV columns; when present they follow the required ones in this order.
pub const OPTIONAL_COLUMNS: [&str; 3] = ["phase", "contact", "polar_body_angle_rad"];

/// What touched the cell in a sample (the optional `contact` column).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum ContactLabel {
    /// No pipette–cell contact.
    None,
    /// Contact behind the tip zone (the pipette's belly).
    Belly,
    /// Contact within the tip zone.
    Tip,
}

impl ContactLabel {
    /// The CSV spelling.
    pub fn as_str(self) -> &'static str {
        match self {
            Self::None => "none",
            Self::Belly => "belly",
            Self::Tip => "tip",
        }
    }

    /// Parses the CSV spelling; `None` for anything else.
    pub fn parse(s: &str) -> Option<Self> {
        match s {
            "none" => Some(Self::None),
            "belly" => Some(Self::Belly),
            "tip" => Some(Self::Tip),
            _ => None,
        }
    }
}

/// One 40 ms sample: absolute camera-frame positions in µm.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct DemoSample {
    /// Time since the start of the recording, s.
    pub t_s: f64,
    /// Cell top `P_c^top(t)`, µm.
    pub cell_top_um: Vector3<f64>,
    /// Injection pipette tip `P_i(t)`, µm.
    pub pipette_um: Vector3<f64>,
    /// Holding pipette reference point `P_h(t)`, µm.
    pub holding_um: Vector3<f64>,
    /// Operator phase label (free text, e.g. `approach`, `stroke`), if the recorder knows it.
    pub phase: Option<String>,
    /// Contact class in this sample, if the recorder knows it.
    pub contact: Option<ContactLabel>,
    /// Polar-body angle θ ∈ [0, 2π) as the camera tracker read it (docs/DESIGN.md, "Frames and
    /// units"), rad, if the recorder knows it. Nothing trains on it; it lets an exporter render
    /// the microscope frame of the sample.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub polar_body_angle_rad: Option<f64>,
}

/// Units block of the sidecar; fixed values, checked on load.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Units {
    /// Always `"um"`.
    pub length: String,
    /// Always `"s"`.
    pub time: String,
}

impl Default for Units {
    fn default() -> Self {
        Self {
            length: "um".to_owned(),
            time: "s".to_owned(),
        }
    }
}

/// The JSON sidecar written next to every demonstration CSV (`<name>.csv` + `<name>.json`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DemoSidecar {
    /// [`SCHEMA_VERSION`] of the writer.
    pub schema_version: u32,
    /// Sample rate, Hz (25 for the paper's setup).
    pub rate_hz: f64,
    /// Units of the CSV columns.
    pub units: Units,
    /// Diameter of the cell in this recording, µm.
    pub cell_diameter_um: f64,
    /// Who operated: `expert`, a novice profile name, or a lab's own label.
    pub operator: String,
    /// Input device: `joystick`, `haptic`, or a lab's own label.
    pub device: String,
    /// Seed of a simulated recording; absent for a real one.
    pub seed: Option<u64>,
    /// Free text: program and version that wrote the file, scenario, date.
    pub provenance: String,
}
