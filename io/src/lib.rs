//! microassist's exchange formats, each a file format another tool reads:
//!
//! - [`recording`]: rerun recordings (`.rrd`) of tasks — the 3D scene, the assistance display,
//!   timelines of α, ‖d‖, ‖F‖ and contact events (`--rrd FILE` on `episode` and `bench`).
//! - [`lerobot`]: demonstrations as a LeRobot v3.0 dataset and back (`export`/`import`).

pub mod lerobot;
pub mod recording;
