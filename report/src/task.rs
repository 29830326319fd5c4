//! The key of a report's row: one task of a scenario's plan (`microassist_bench::scenario`
//! expands a scenario into these; the report, `tasks.csv` and the shards' parts carry them).

use microassist_envs::Condition;
use microassist_sim::OocyteModel;
use serde::Serialize;

/// One task of the plan: everything the runner needs to build an envs `TaskSpec`.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct PlannedTask {
    /// Position in the plan (0-based); the plan's order is conditions, then operators, then slots.
    pub index: usize,
    /// The condition.
    pub condition: Condition,
    /// Operator profile name.
    pub operator: String,
    /// The operator's task number in this condition (module docs, "Seeds").
    pub slot: u32,
    /// Tip start height relative to the cell top, µm.
    pub initial_height_um: f64,
    /// Tip start x/y offset from the cell centre, µm.
    pub initial_offset_xy_um: [f64; 2],
    /// This task's cell diameter, µm.
    pub cell_diameter_um: f64,
    /// Time limit, s.
    pub time_limit_s: f64,
    /// The episode seed.
    pub seed: u64,
    /// The sim's oocyte model (the scenario's `cell.model`; the same for every task, so
    /// `tasks.csv` leaves it out and the report's provenance names it).
    #[serde(skip)]
    pub model: OocyteModel,
}
