//! microassist: the crates of the simulator under one name, for the `microassist` binary
//! (`src/main.rs`, one module per subcommand in `src/cmd/`) and the repository's integration
//! tests (`tests/`). Each module is its crate's, re-exported:
//!
//! - [`scenario`], [`runner`], [`scale`]: `microassist-bench` — scenario files, the experiment
//!   runner, shards, merge and sweeps.
//! - [`report`], [`stats`]: `microassist-report` — task records, `tasks.csv`, `report.json`,
//!   `report.md`, the SVG figures, and the Steel–Dwass statistics.
//! - [`recording`], [`lerobot`]: `microassist-io` — rerun recordings and LeRobot datasets.
//! - [`output`]: `microassist-core`'s rule for output folders.
//!
//! ```
//! let scenario = microassist::scenario::Scenario::from_toml_str(
//!     include_str!("../scenarios/ci-regression.toml"),
//!     "scenarios/ci-regression.toml",
//! )?;
//! let tasks = scenario.tasks();
//! assert!(!tasks.is_empty());
//! // Same scenario, same seeds: the plan is a pure function of the file.
//! assert_eq!(tasks[0].seed, scenario.tasks()[0].seed);
//! # Ok::<(), microassist::scenario::ScenarioError>(())
//! ```

pub use microassist_bench::{runner, scale, scenario};
pub use microassist_core::output;
pub use microassist_io::{lerobot, recording};
pub use microassist_report::{self as report, stats};
