//! Scripted operators: models of people at the microscope (docs/DESIGN.md, "Scripted operators").

pub mod human;
pub mod profile;
pub mod script;
pub mod sensitivity;

pub use human::{HapticOverrides, HumanTraits};
pub use profile::{
    OperatorProfile, Skill, default_operators, find_operator, load_operators, parse_operators,
};
pub use script::{FeltForce, HandFeel, Percept, Phase, ScriptedOperator};
pub use sensitivity::{SensitivityParameter, assistance_sensitivity};
