//! The sweep's driver: the models once, then round after round of points, each round one batch
//! on all cores; or, with a shard, one round's share of the runs written as a part for `merge`.

use std::path::{Path, PathBuf};
use std::time::Instant;

use super::output::{read_sweep_json, write_sweep};
use super::{Evaluated, Sweep, SweepError, evaluate, points_for_round, run_points};
use crate::runner::{ModelChoice, Progress, RunError, models, plan};
use crate::scale::Shard;
use crate::scale::part::{
    PART_FORMAT, PART_VERSION, Part, PartBody, PartError, SweepPart, write_part_dir,
};
use crate::scale::sha256_hex;
use crate::scale::shard::provenance;
use microassist_report::{Timing, WrittenFile};

/// What a sweep run asks for besides the sweep file.
#[derive(Clone, Debug)]
pub struct SweepOptions {
    /// Output folder (must not exist or be empty).
    pub out: PathBuf,
    /// Models instead of the scenario's `[models]` source.
    pub models: Option<ModelChoice>,
    /// Run only this shard of the next round's runs, as a part.
    pub shard: Option<Shard>,
    /// A finished sweep folder of the same sweep file to continue from (its rounds are kept).
    pub history: Option<PathBuf>,
}

fn refused(message: String) -> SweepError {
    SweepError::Run(RunError::Refused(message))
}

/// The history a sweep continues from: its points and the rounds done.
pub fn load_history(
    sweep: &Sweep,
    dir: Option<&Path>,
) -> Result<(Vec<Evaluated>, u32), SweepError> {
    let Some(dir) = dir else {
        return Ok((Vec::new(), 0));
    };
    let json = read_sweep_json(dir).map_err(|e| refused(e.to_string()))?;
    if json.sweep_sha256 != sha256_hex(&sweep.source) {
        return Err(refused(format!(
            "--history {}: made from another sweep file (sha256 {}) than {}",
            dir.display(),
            json.sweep_sha256,
            sweep.origin
        )));
    }
    if json.rounds_done >= sweep.rounds() {
        return Err(refused(format!(
            "--history {}: all {} rounds of the sweep are done",
            dir.display(),
            sweep.rounds()
        )));
    }
    Ok((json.points, json.rounds_done))
}

/// Runs the sweep (or one shard of its next round) into `options.out`.
pub fn run_sweep(
    start: Instant,
    sweep: &Sweep,
    options: &SweepOptions,
    progress: &dyn Progress,
) -> Result<Vec<WrittenFile>, SweepError> {
    let plan = plan::plan(&sweep.scenario, &options.out, None)?;
    let (mut history, rounds_done) = load_history(sweep, options.history.as_deref())?;
    let models = if plan.needs_models() {
        models::load_models(&sweep.scenario, options.models.as_ref(), progress)?
    } else {
        Vec::new()
    };
    if let Some(shard) = options.shard {
        let points = points_for_round(sweep, rounds_done, &history)?;
        let records = run_points(sweep, &plan, &models, &points, shard, progress)?;
        let runs: usize = records.iter().map(Vec::len).sum();
        let simulated_s = records
            .iter()
            .flatten()
            .map(|r| r.metrics.completion_time_s)
            .sum();
        let part = Part {
            format: PART_FORMAT.to_string(),
            format_version: PART_VERSION,
            shard,
            provenance: provenance(
                &sweep.scenario,
                models
                    .iter()
                    .map(crate::runner::LoadedModels::provenance)
                    .collect::<Result<_, _>>()?,
            ),
            timing: Timing {
                episodes: runs,
                wall_s: start.elapsed().as_secs_f64(),
                simulated_s,
            },
            body: PartBody::Sweep(SweepPart {
                sweep_origin: sweep.origin.clone(),
                sweep_source: sweep.source.clone(),
                round: rounds_done,
                history,
                points,
                records,
            }),
        };
        write_part_dir(&options.out, &part, &[], |_| Ok(())).map_err(|e| match e {
            PartError::Io { path, source } => SweepError::Run(RunError::Io { path, source }),
            PartError::Invalid { path, message } => {
                refused(format!("{}: {message}", path.display()))
            }
        })?;
        return Ok(vec![WrittenFile {
            path: options.out.join(crate::scale::part::PART_FILE),
            what: format!("sweep shard {shard}, round {rounds_done}: {runs} runs for `merge`"),
        }]);
    }
    for round in rounds_done..sweep.rounds() {
        let points = points_for_round(sweep, round, &history)?;
        let records = run_points(sweep, &plan, &models, &points, Shard::WHOLE, progress)?;
        for (point, recs) in points.iter().zip(records) {
            history.push(evaluate(sweep, point, recs)?);
        }
    }
    write_sweep(&options.out, sweep, &history, sweep.rounds()).map_err(|e| {
        refused(format!(
            "writing the sweep into {}: {e}",
            options.out.display()
        ))
    })
}
