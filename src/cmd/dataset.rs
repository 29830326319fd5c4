//! `microassist export` and `microassist import`: demonstrations (the demo schema's CSV + JSON)
//! to and from other dataset formats; the work is the library's [`microassist::lerobot`].

use std::path::PathBuf;

use anyhow::Context;
use clap::{Args, ValueEnum};
use microassist_training::dataset::{load_dir, write_demo};

/// A dataset format besides the demo schema.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum Format {
    /// LeRobot's v3.0 dataset layout (Parquet data, meta/info.json, stats, tasks, episodes).
    Lerobot,
}

/// Arguments of `microassist export`.
#[derive(Args, Debug)]
pub struct ExportArgs {
    /// Output format.
    #[arg(long, value_enum)]
    pub format: Format,
    /// Demonstrations directory (`<name>.csv` + `<name>.json` pairs, e.g. `microassist demo`'s).
    #[arg(long)]
    pub demos: PathBuf,
    /// Dataset folder to write; must not exist or be empty. Nothing is overwritten.
    #[arg(long)]
    pub out: PathBuf,
    /// Also render each sample's synthetic brightfield microscope frame (96 × 96, PNG) as the
    /// image feature `observation.images.microscope` (LeRobot's image policies need one).
    #[arg(long)]
    pub images: bool,
}

/// Arguments of `microassist import`.
#[derive(Args, Debug)]
pub struct ImportArgs {
    /// Input format.
    #[arg(long, value_enum)]
    pub format: Format,
    /// The dataset folder to read.
    #[arg(long)]
    pub dataset: PathBuf,
    /// Demonstrations directory to write (`<name>.csv` + `<name>.json`); must not exist or be
    /// empty.
    #[arg(long)]
    pub out: PathBuf,
}

/// Runs `microassist export`.
pub fn export(args: ExportArgs) -> anyhow::Result<()> {
    let demos = load_dir(&args.demos)
        .with_context(|| format!("loading demonstrations from {}", args.demos.display()))?;
    let Format::Lerobot = args.format;
    let opts = microassist::lerobot::ExportOptions {
        images: args.images,
    };
    let s = microassist::lerobot::export(&demos, &args.out, opts)?;
    eprintln!(
        "{} episodes, {} frames{} -> {} (LeRobot {})",
        s.episodes,
        s.frames,
        if s.images {
            " with microscope frames"
        } else {
            ""
        },
        args.out.display(),
        microassist::lerobot::CODEBASE_VERSION
    );
    Ok(())
}

/// Runs `microassist import`.
pub fn import(args: ImportArgs) -> anyhow::Result<()> {
    microassist::runner::plan::refuse_non_empty(&args.out)?;
    let Format::Lerobot = args.format;
    let demos = microassist::lerobot::import(&args.dataset)?;
    for d in &demos {
        write_demo(&args.out, d)
            .with_context(|| format!("writing {} into {}", d.name, args.out.display()))?;
    }
    eprintln!("{} demonstrations -> {}", demos.len(), args.out.display());
    Ok(())
}
