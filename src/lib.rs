//! microassist: the experiment side of the simulator — scenario files, the experiment runner, the
//! statistics of the paper's analysis and the report writer. The `microassist` binary
//! (`src/main.rs`) parses arguments and calls these.
//!
//! - [`scenario`]: TOML experiment definitions (`scenarios/*.toml`, schema in
//!   `scenarios/README.md`), validated with file:line and key, expanded into seeded tasks.
//! - [`runner`]: a scenario in, a report folder out — plan, models, tasks on all cores, figures,
//!   collect, write (`microassist bench` and the main job).
//! - [`stats`]: the Steel–Dwass all-pairs test and the studentized range distribution.
//! - [`report`]: `tasks.csv`, `report.json`, `report.md` and the SVG figures of a benchmark.
//! - [`lerobot`]: demonstrations as a LeRobot v3.0 dataset and back (`export`/`import`).
//! - [`recording`]: rerun recordings (`.rrd`) of tasks — the 3D scene, the assistance display,
//!   timelines of α, ‖d‖, ‖F‖ and contact events (`--rrd FILE` on `episode` and `bench`).
//! - [`output`]: the rule every output folder follows (refused when it exists and is not empty).
//! - [`scale`]: a benchmark in shards (`bench --shard i/N`) that merge (`merge`) into exactly
//!   the whole run's report, for Slurm arrays and Ray (`scale/`).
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

pub mod lerobot;
pub mod output;
pub mod recording;
pub mod report;
pub mod runner;
pub mod scale;
pub mod scenario;
pub mod stats;
