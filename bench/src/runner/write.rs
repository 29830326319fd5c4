//! Step 5: everything a run leaves in its folder — the report, the rerun recording, and the
//! models and demonstrations it trained (so the run can be redone step by step: `train --demos
//! R/demos`, `bench --models R/models`).

use std::path::Path;
#[cfg(feature = "recording")]
use std::time::Instant;

use microassist_training::dataset::write_demo;

use super::run::SharedRecording;
use super::{LoadedModels, RrdRequest, RunError, RunOptions};
use crate::scenario::Scenario;
#[cfg(feature = "recording")]
use microassist_io::recording::Recording;
use microassist_report::{BenchData, WrittenFile, write_report};

/// A new recording for the run, if `rrd` asks for one.
#[cfg(feature = "recording")]
pub fn open_recording(
    scenario: &Scenario,
    rrd: Option<&RrdRequest>,
) -> Result<Option<SharedRecording>, RunError> {
    rrd.map(|r| {
        let name = format!("bench {} → {}", scenario.spec.name, r.path.display());
        Ok(SharedRecording::new(Recording::new(&name)?))
    })
    .transpose()
}

/// No recording without the `recording` feature: [`super::plan::plan`] has refused a run that
/// asks for one, so this refuses it again rather than run without it.
#[cfg(not(feature = "recording"))]
pub fn open_recording(
    _scenario: &Scenario,
    rrd: Option<&RrdRequest>,
) -> Result<Option<SharedRecording>, RunError> {
    match rrd {
        Some(r) => Err(super::plan::no_recording_feature(r)),
        None => Ok(None),
    }
}

/// Writes the report into `out`, then the recording, then the models and demonstrations trained
/// here: the first model set (the one Figs. 6 and 8 and the recording show) in `models/` and
/// `demos/`, set k ≥ 2 in `models-k/` and `demos-k/`. Returns what was written, in order.
pub fn write_outputs(
    out: &Path,
    data: &BenchData,
    models: &[LoadedModels],
    recording: Option<SharedRecording>,
    options: &RunOptions,
) -> Result<Vec<WrittenFile>, RunError> {
    let mut written = write_report(out, data)?;
    #[cfg(not(feature = "recording"))]
    let _ = (options, recording);
    #[cfg(feature = "recording")]
    if let (Some(r), Some(rec)) = (&options.rrd, recording) {
        let t0 = Instant::now();
        let (rec, spent_s) = rec.into_inner()?;
        let n = rec.tasks().len();
        let bytes = rec.save(&r.path)?;
        written.push(WrittenFile {
            path: r.path.clone(),
            what: format!(
                "rerun recording of {n} tasks, {:.1} MB, {:.2} s to record; view with `rerun {}`",
                bytes as f64 / 1e6,
                t0.elapsed().as_secs_f64() + spent_s,
                r.path.display()
            ),
        });
    }
    written.extend(write_all_trained(out, models)?);
    Ok(written)
}

/// Writes every model set trained here ([`write_trained`]): set 1 in `models/` and `demos/`,
/// set k ≥ 2 in `models-k/` and `demos-k/`.
pub fn write_all_trained(
    out: &Path,
    models: &[LoadedModels],
) -> Result<Vec<WrittenFile>, RunError> {
    let mut written = Vec::new();
    for (k, m) in models.iter().enumerate() {
        let suffix = if k == 0 {
            String::new()
        } else {
            format!("-{}", k + 1)
        };
        written.extend(write_trained(out, &suffix, m)?);
    }
    Ok(written)
}

/// Writes a model set trained here, its training report and its demonstrations into
/// `models{suffix}/` and `demos{suffix}/`; nothing for a set that was not trained here.
pub fn write_trained(
    out: &Path,
    suffix: &str,
    m: &LoadedModels,
) -> Result<Vec<WrittenFile>, RunError> {
    let Some((demos, report)) = m.trained.as_ref() else {
        return Ok(Vec::new());
    };
    let seed = m
        .training_seed
        .map_or_else(String::new, |s| format!(" (training seed {s})"));
    let dir = out.join(format!("models{suffix}"));
    m.set.save(&dir).map_err(|e| {
        RunError::policy(
            format!("writing the trained models to {}", dir.display()),
            e,
        )
    })?;
    let report_path = dir.join("training-report.json");
    let json = serde_json::to_string_pretty(report)
        .map_err(|e| RunError::io(&report_path, std::io::Error::other(e.to_string())))?;
    std::fs::write(&report_path, json + "\n").map_err(|e| RunError::io(&report_path, e))?;
    let demo_dir = out.join(format!("demos{suffix}"));
    std::fs::create_dir(&demo_dir).map_err(|e| RunError::io(&demo_dir, e))?;
    for d in demos {
        write_demo(&demo_dir, d)
            .map_err(|e| RunError::training(format!("writing {}", d.name), e))?;
    }
    Ok(vec![
        WrittenFile {
            path: dir,
            what: format!("the trained models and training-report.json{seed}"),
        },
        WrittenFile {
            path: demo_dir,
            what: format!(
                "{} expert demonstrations the models were trained on{seed}",
                demos.len()
            ),
        },
    ])
}
