//! The figures' data (always compiled): the Fig. 10 trajectories, the Fig. 6 GMM data, the Fig. 8
//! rollout, and a drawn figure. The drawing itself is the `figures` feature's (`draw.rs`).

use serde::{Deserialize, Serialize};

use microassist_envs::Condition;

/// Fig. 10 data: one pipette tip trajectory.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Trajectory {
    /// Panel title, e.g. "expert (a)" or "novice A (c)".
    pub label: String,
    /// The condition, for the colour (`None`: the expert, drawn in black).
    pub condition: Option<Condition>,
    /// Diameter of the cell in this task, µm (the cell's outline at t = 0 is drawn).
    pub cell_diameter_um: f64,
    /// Tip positions `P_i(t) − P_c^top(0)`, µm, one per 40 ms sample.
    pub points_um: Vec<[f64; 3]>,
}

/// Fig. 6 data: the GMM's training samples and its means, both relative to the cell top at the
/// start (`P_i(t) − P_c^top(0)`, µm), and the standardisation the GMM was fitted in; the figure
/// plots standardised values, as the paper's axes do.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct GmmFigure {
    /// Training samples, µm.
    pub samples_um: Vec<[f64; 3]>,
    /// Component means `P_k^mean`, µm.
    pub means_um: Vec<[f64; 3]>,
    /// Per-axis mean of the standardisation, µm.
    pub standardisation_mean: [f64; 3],
    /// Per-axis standard deviation of the standardisation, µm (> 0).
    pub standardisation_std: [f64; 3],
}

/// Fig. 8 data: the LSTM alone driving the pipette from an expert start.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Rollout {
    /// Time of each sample, s.
    pub t_s: Vec<f64>,
    /// Tip position relative to the cell top at the start, µm.
    pub tip_um: Vec<[f64; 3]>,
    /// The cell's roll about x since the start, degrees.
    pub roll_x_deg: Vec<f64>,
    /// Driven steps with a tip contact.
    pub tip_contacts: usize,
    /// Driven steps with a belly contact.
    pub belly_contacts: usize,
}

/// A drawn figure.
#[derive(Clone, Debug)]
pub(crate) struct DrawnFigure {
    /// File name in the report folder.
    pub file: &'static str,
    /// Short title.
    pub title: &'static str,
    /// Caption for report.md.
    pub caption: String,
    /// The SVG document.
    pub svg: String,
}
