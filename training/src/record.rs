//! Expert demonstrations recorded in the env (`microassist-envs`' scripted expert) at 25 Hz.
//!
//! Where the expert starts is a protocol choice ([`DemoStarts`], docs/DESIGN.md,
//! "Demonstrations"): by default in the working region beside the cell — the tip within
//! ±[`WORKING_REGION_UM`] of the cell top's height (seeded heights spread over that band),
//! [`microassist_envs::DEMO_START_CLEARANCE_UM`] beyond the outline in +x, y at the centre — or
//! from the paper's five task starts over the cell centre, or alternating between the two. No
//! assistance, until the polar body is at 12 or 6 o'clock. A demonstration the expert did not
//! complete within the time limit is skipped (and counted), not recorded: it would teach the
//! models a failure.

use microassist_envs::{
    DemoOptions, DemoSite, START_HEIGHTS_UM, StartReading, WORKING_REGION_UM, record_expert_demo,
};
use microassist_policies::schema::{DemoSidecar, SAMPLE_RATE_HZ, SCHEMA_VERSION, Units};
use rand::{Rng as _, SeedableRng as _};
use rand_chacha::ChaCha8Rng;

use crate::dataset::Demonstration;
use crate::error::{Result, TrainingError};

/// Samples the default set must reach: the paper's 1470 training + 630 validation samples.
pub const DEFAULT_MIN_SAMPLES: usize = 1470 + 630;
/// Demonstrations the default set has at least (so ~30 % can be held out whole).
pub const DEFAULT_MIN_DEMOS: usize = 6;
/// Give up after this many skipped (not completed) demonstrations in a row.
pub const MAX_CONSECUTIVE_SKIPS: usize = 20;

/// Where the expert's demonstrations start (docs/DESIGN.md, "Demonstrations").
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum DemoStarts {
    /// Every demonstration in the working region beside the cell (the default).
    #[default]
    BesideCell,
    /// Demonstration `i` (counting skipped episodes) from the paper's start `i mod 5`
    /// ([`START_HEIGHTS_UM`]) over the cell centre, its height read as `reading` says.
    PaperStarts {
        /// How the five heights are read.
        reading: StartReading,
    },
    /// Even episodes beside the cell, odd episode `2j + 1` from the paper's start `j mod 5`.
    Mix {
        /// How the five heights are read.
        reading: StartReading,
    },
}

impl DemoStarts {
    /// Its name in scenario files and reports: `beside_cell`, `paper_starts`, `mix`.
    pub fn name(self) -> &'static str {
        match self {
            Self::BesideCell => "beside_cell",
            Self::PaperStarts { .. } => "paper_starts",
            Self::Mix { .. } => "mix",
        }
    }

    /// Site and height (relative to the cell top) of episode `episode`, for a cell of
    /// `cell_diameter_um`; `beside_um` is the height drawn for a start beside the cell.
    fn start(self, episode: u64, beside_um: f64, cell_diameter_um: f64) -> (DemoSite, f64) {
        let paper = |j: u64, reading: StartReading| {
            let h = START_HEIGHTS_UM[(j % START_HEIGHTS_UM.len() as u64) as usize];
            (
                DemoSite::OverCentre,
                reading.height_above_top_um(h, cell_diameter_um),
            )
        };
        match self {
            Self::BesideCell => (DemoSite::BesideCell, beside_um),
            Self::PaperStarts { reading } => paper(episode, reading),
            Self::Mix { reading } if episode % 2 == 1 => paper(episode / 2, reading),
            Self::Mix { .. } => (DemoSite::BesideCell, beside_um),
        }
    }
}

/// What to record.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct RecordOptions {
    /// Exactly this many demonstrations; `None` = until `min_samples` samples (or
    /// [`DEFAULT_MIN_SAMPLES`] when that is 0) and [`DEFAULT_MIN_DEMOS`] demonstrations.
    pub tasks: Option<usize>,
    /// With `tasks = None`: record until this many samples (0: [`DEFAULT_MIN_SAMPLES`]).
    pub min_samples: usize,
    /// Where the demonstrations start.
    pub starts: DemoStarts,
    /// Names the set: demonstration i uses episode seed `seed + i` (skips included).
    pub seed: u64,
    /// World, device and time limit of each demonstration (its height is drawn per demo).
    pub demo: DemoOptions,
}

/// The recorded set and how many attempts were skipped.
#[derive(Clone, Debug)]
pub struct Recorded {
    /// Completed demonstrations, `demo_000`, `demo_001`, …
    pub demos: Vec<Demonstration>,
    /// Episodes the expert did not complete (skipped).
    pub skipped: usize,
}

/// Records expert demonstrations. `progress(done, samples)` after each one.
pub fn record_expert_set(
    opts: &RecordOptions,
    progress: &mut dyn FnMut(usize, usize),
) -> Result<Recorded> {
    if opts.tasks == Some(0) {
        return Err(TrainingError::Config {
            field: "tasks",
            message: "must be at least 1".into(),
        });
    }
    let mut heights = ChaCha8Rng::seed_from_u64(opts.seed ^ 0x4845_4947_4854);
    let mut demos: Vec<Demonstration> = Vec::new();
    let mut samples = 0usize;
    let mut skipped = 0usize;
    let mut in_a_row = 0usize;
    let mut episode = 0u64;
    let min_samples = if opts.min_samples == 0 {
        DEFAULT_MIN_SAMPLES
    } else {
        opts.min_samples
    };
    let done = |demos: &Vec<Demonstration>, samples: usize| match opts.tasks {
        Some(n) => demos.len() >= n,
        None => samples >= min_samples && demos.len() >= DEFAULT_MIN_DEMOS,
    };
    while !done(&demos, samples) {
        let seed = opts.seed.wrapping_add(episode);
        // drawn for every episode, whatever its site, so a start beside the cell has the same
        // height in every protocol
        let beside = heights.random_range(-WORKING_REGION_UM..=WORKING_REGION_UM);
        let (site, h) = opts
            .starts
            .start(episode, beside, opts.demo.sim.cell_diameter_um);
        episode += 1;
        let demo_opts = DemoOptions {
            initial_height_um: h,
            site,
            ..opts.demo.clone()
        };
        let outcome = record_expert_demo(seed, &demo_opts)
            .map_err(|e| TrainingError::Env(format!("episode seed {seed}: {e}")))?;
        if !outcome.metrics.completed || outcome.samples.len() < 3 {
            skipped += 1;
            in_a_row += 1;
            if in_a_row >= MAX_CONSECUTIVE_SKIPS {
                return Err(TrainingError::Env(format!(
                    "the expert did not complete {in_a_row} demonstrations in a row (last seed {seed})"
                )));
            }
            continue;
        }
        in_a_row = 0;
        samples += outcome.samples.len();
        let name = format!("demo_{:03}", demos.len());
        demos.push(Demonstration {
            name,
            sidecar: DemoSidecar {
                schema_version: SCHEMA_VERSION,
                rate_hz: SAMPLE_RATE_HZ,
                units: Units::default(),
                cell_diameter_um: demo_opts.sim.cell_diameter_um,
                operator: "expert".into(),
                device: match demo_opts.device {
                    microassist_envs::DeviceKind::Joystick => "joystick".into(),
                    microassist_envs::DeviceKind::Haptic => "haptic".into(),
                },
                seed: Some(seed),
                provenance: format!(
                    "microassist-training {} record_expert_set: envs expert, start height {h:.3} µm \
                     from the cell top{}, completed in {:.2} s",
                    env!("CARGO_PKG_VERSION"),
                    match site {
                        DemoSite::BesideCell => "",
                        DemoSite::OverCentre => " over the cell centre",
                    },
                    outcome.metrics.completion_time_s
                ),
            },
            samples: outcome.samples,
        });
        progress(demos.len(), samples);
    }
    Ok(Recorded { demos, skipped })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Where each protocol starts episode i: beside the cell at the drawn height, the paper's
    /// starts in turn over the centre (read from the top or the centre), or alternately.
    #[test]
    fn demo_starts_follow_their_protocol() {
        let d = 134.0;
        assert_eq!(
            DemoStarts::BesideCell.start(7, 12.5, d),
            (DemoSite::BesideCell, 12.5)
        );
        let top = DemoStarts::PaperStarts {
            reading: StartReading::CellTop,
        };
        let heights: Vec<f64> = (0..6).map(|i| top.start(i, 12.5, d).1).collect();
        assert_eq!(heights, [0.0, 150.0, -150.0, 300.0, -300.0, 0.0]);
        assert_eq!(top.start(3, 12.5, d).0, DemoSite::OverCentre);
        let centre = DemoStarts::PaperStarts {
            reading: StartReading::CellCentre,
        };
        assert_eq!(centre.start(1, 12.5, d).1, 150.0 - 67.0);
        let mix = DemoStarts::Mix {
            reading: StartReading::CellTop,
        };
        let seq: Vec<(DemoSite, f64)> = (0..5).map(|i| mix.start(i, 12.5, d)).collect();
        assert_eq!(
            seq,
            [
                (DemoSite::BesideCell, 12.5),
                (DemoSite::OverCentre, 0.0),
                (DemoSite::BesideCell, 12.5),
                (DemoSite::OverCentre, 150.0),
                (DemoSite::BesideCell, 12.5),
            ]
        );
        assert_eq!(
            (top.name(), mix.name(), DemoStarts::BesideCell.name()),
            ("paper_starts", "mix", "beside_cell")
        );
    }
}
