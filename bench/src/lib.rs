//! The experiment side of microassist: a scenario file in, a report folder out.
//!
//! - [`scenario`]: TOML experiment definitions (`scenarios/*.toml`, schema in
//!   `scenarios/README.md`), validated with file:line and key, expanded into seeded tasks.
//! - [`runner`]: a scenario in, a report folder out — plan, models, tasks on all cores, figures,
//!   collect, write (`microassist bench` and the main job).
//! - [`scale`]: a benchmark in shards (`bench --shard i/N`) that merge (`merge`) into exactly
//!   the whole run's report, and sweeps of the assistance parameters, for Slurm arrays and Ray
//!   (`scale/`).
//!
//! The report itself (tables, statistics, figures) is `microassist-report`; recordings and
//! datasets are `microassist-io`.

pub mod precision;
pub mod runner;
pub mod scale;
pub mod scenario;
