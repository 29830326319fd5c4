//! A shard's output folder: `tasks.csv` (its records, as the whole run writes them), `part.json`
//! (the same records and everything else a merge needs, with provenance), and, in the shard that
//! owns the figures, the models and demonstrations trained here.
//!
//! The folder is written under a temporary name beside the destination and renamed into place
//! when complete, so a folder with `part.json` is always a whole part: a killed shard leaves only
//! a `.partial-*` folder, and a scheduler resumes by running the shards whose folder is missing.
//! JSON numbers round-trip exactly (serde_json's `float_roundtrip`), so the merge sees the shard's
//! values bit for bit.

use std::path::{Path, PathBuf};

use microassist_sim::OocyteModel;
use serde::{Deserialize, Serialize};

use super::Shard;
use super::sweep::{Evaluated, Point};
use microassist_report::{
    GmmFigure, ModelSetProvenance, Rollout, SensitivityRun, TaskRecord, Timing, Trajectory,
};

/// The part file's name in a shard's folder.
pub const PART_FILE: &str = "part.json";

/// `format` of a part file.
pub const PART_FORMAT: &str = "microassist-part";

/// Version of the part file's layout; a merge refuses parts of another version.
pub const PART_VERSION: u32 = 1;

/// What produced a part: a merge refuses parts whose provenance differs.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct PartProvenance {
    /// `CARGO_PKG_VERSION` of the binary that ran the shard.
    pub microassist_version: String,
    /// SHA-256 of that binary ([`super::build_sha256`]).
    pub build_sha256: String,
    /// The scenario's name.
    pub scenario: String,
    /// The scenario file as given to the shard.
    pub scenario_file: String,
    /// SHA-256 of the scenario document.
    pub scenario_sha256: String,
    /// The scenario document itself: the merge re-plans from it to know every task.
    pub scenario_source: String,
    /// The model sets, in run order: each set's training seed and model hashes.
    pub models: Vec<ModelSetProvenance>,
    /// The oocyte model the tasks ran (the scenario's `cell.model` or `bench --model`).
    pub oocyte_model: OocyteModel,
}

/// A Fig. 10 trajectory and the plan index of its task (`None`: the expert's).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct PartTrajectory {
    /// Plan index of the traced task; `None` for the expert's trajectory.
    pub task: Option<usize>,
    /// The trajectory.
    pub trajectory: Trajectory,
}

/// A benchmark shard's results.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct BenchPart {
    /// The keys of the tasks this shard planned, in plan order.
    pub planned: Vec<String>,
    /// One record per run, in run order (plan order, then model set).
    pub tasks: Vec<TaskRecord>,
    /// Whether this shard ran the figures' extra episodes (the expert's Fig. 10 task, the
    /// Fig. 8 rollout) and holds the Fig. 6 data: the shard of the first traced task.
    pub owns_figures: bool,
    /// Fig. 10 trajectories of this shard's traced tasks (and the expert's, if it owns the
    /// figures).
    pub trajectories: Vec<PartTrajectory>,
    /// Fig. 6 data (owner only, models trained here).
    pub gmm: Option<GmmFigure>,
    /// Fig. 8 data (owner only).
    pub lstm_rollout: Option<Rollout>,
    /// The sensitivity runs of this shard's assisted tasks (plan order, first model set), one
    /// entry per point (empty: not run).
    pub sensitivity: Vec<SensitivityRun>,
}

/// What a part holds.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum PartBody {
    /// A shard of `microassist bench`.
    Bench(BenchPart),
    /// A shard of one round of `microassist sweep`.
    Sweep(SweepPart),
}

/// A sweep shard's results.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SweepPart {
    /// The sweep file as given.
    pub sweep_origin: String,
    /// The sweep document.
    pub sweep_source: String,
    /// The round these points belong to.
    pub round: u32,
    /// The points evaluated in earlier rounds (from `--history`).
    pub history: Vec<Evaluated>,
    /// This round's points.
    pub points: Vec<Point>,
    /// Per point (aligned with `points`): this shard's runs, in run order.
    pub records: Vec<Vec<TaskRecord>>,
}

/// `part.json`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Part {
    /// [`PART_FORMAT`].
    pub format: String,
    /// [`PART_VERSION`].
    pub format_version: u32,
    /// Which shard.
    pub shard: Shard,
    /// What produced it.
    pub provenance: PartProvenance,
    /// Episodes, wall and simulated time of this shard.
    pub timing: Timing,
    /// The results.
    pub body: PartBody,
}

/// Why a part folder could not be read or written.
#[derive(Debug, thiserror::Error)]
pub enum PartError {
    /// A file could not be read or written.
    #[error("{}: {source}", path.display())]
    Io {
        /// The path.
        path: PathBuf,
        /// The OS error.
        source: std::io::Error,
    },
    /// `part.json` is not a part (or not of this version).
    #[error("{}: {message}", path.display())]
    Invalid {
        /// The file.
        path: PathBuf,
        /// What is wrong.
        message: String,
    },
}

fn io(path: &Path) -> impl FnOnce(std::io::Error) -> PartError + '_ {
    move |source| PartError::Io {
        path: path.to_path_buf(),
        source,
    }
}

/// Reads `dir/part.json`, refusing another format or version with the reason.
pub fn read_part(dir: &Path) -> Result<Part, PartError> {
    let path = dir.join(PART_FILE);
    let text = std::fs::read_to_string(&path).map_err(io(&path))?;
    let invalid = |message: String| PartError::Invalid {
        path: path.clone(),
        message,
    };
    let value: serde_json::Value =
        serde_json::from_str(&text).map_err(|e| invalid(format!("not JSON: {e}")))?;
    let format = value.get("format").and_then(|f| f.as_str());
    if format != Some(PART_FORMAT) {
        return Err(invalid(format!(
            "`format` is {format:?}, not \"{PART_FORMAT}\": not a microassist part"
        )));
    }
    let version = value.get("format_version").and_then(|v| v.as_u64());
    if version != Some(u64::from(PART_VERSION)) {
        return Err(invalid(format!(
            "part format version {version:?}, this build reads version {PART_VERSION}: a part \
             from another version of microassist; rerun the shard with this build"
        )));
    }
    serde_json::from_value(value).map_err(|e| invalid(format!("bad part: {e}")))
}

/// Writes a part folder at `out` (must not exist, or be an empty folder): `files` (name →
/// contents, written first), then `part.json`, all in a temporary sibling folder renamed to
/// `out` at the end. `extra` may add more into the temporary folder before `part.json`. On an
/// error the temporary folder is removed (only a killed process leaves one behind).
pub fn write_part_dir(
    out: &Path,
    part: &Part,
    files: &[(&str, Vec<u8>)],
    extra: impl FnOnce(&Path) -> Result<(), PartError>,
) -> Result<(), PartError> {
    let name = out
        .file_name()
        .ok_or_else(|| PartError::Invalid {
            path: out.to_path_buf(),
            message: "is not a folder name".into(),
        })?
        .to_string_lossy()
        .to_string();
    let parent = out
        .parent()
        .filter(|p| !p.as_os_str().is_empty())
        .unwrap_or(Path::new("."));
    std::fs::create_dir_all(parent).map_err(io(parent))?;
    let tmp = parent.join(format!(".{name}.partial-{}", std::process::id()));
    std::fs::create_dir(&tmp).map_err(io(&tmp))?;
    let written = (|| {
        for (file, bytes) in files {
            let p = tmp.join(file);
            std::fs::write(&p, bytes).map_err(io(&p))?;
        }
        extra(&tmp)?;
        let json = serde_json::to_string(part).map_err(|e| PartError::Invalid {
            path: tmp.join(PART_FILE),
            message: e.to_string(),
        })?;
        let p = tmp.join(PART_FILE);
        std::fs::write(&p, json + "\n").map_err(io(&p))?;
        // rename(2) onto an empty folder replaces it; onto a non-empty one it fails, so nothing
        // is overwritten (the caller refused a non-empty `out` before running).
        std::fs::rename(&tmp, out).map_err(io(out))
    })();
    if written.is_err() {
        // Ours: created above by create_dir, which fails on an existing folder.
        let _ = std::fs::remove_dir_all(&tmp);
    }
    written
}

#[cfg(test)]
mod tests {
    use super::*;

    fn part() -> Part {
        Part {
            format: PART_FORMAT.to_string(),
            format_version: PART_VERSION,
            shard: Shard { index: 0, count: 1 },
            provenance: PartProvenance {
                microassist_version: "0".into(),
                build_sha256: String::new(),
                scenario: "s".into(),
                scenario_file: "s.toml".into(),
                scenario_sha256: String::new(),
                scenario_source: String::new(),
                models: Vec::new(),
                oocyte_model: OocyteModel::Rigid,
            },
            timing: Timing::default(),
            body: PartBody::Bench(BenchPart {
                planned: Vec::new(),
                tasks: Vec::new(),
                owns_figures: false,
                trajectories: Vec::new(),
                gmm: None,
                lstm_rollout: None,
                sensitivity: Vec::new(),
            }),
        }
    }

    /// Folders in `dir` (the temporary sibling starts with a dot).
    fn entries(dir: &Path) -> Vec<String> {
        let mut v: Vec<String> = std::fs::read_dir(dir)
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().to_string())
            .collect();
        v.sort();
        v
    }

    #[test]
    fn a_part_is_written_whole_or_leaves_nothing() {
        let d = tempfile::tempdir().unwrap();
        let out = d.path().join("shard-0");
        write_part_dir(&out, &part(), &[("tasks.csv", b"x\n".to_vec())], |_| Ok(())).unwrap();
        assert_eq!(entries(d.path()), ["shard-0"]);
        assert_eq!(entries(&out), [PART_FILE, "tasks.csv"]);
        assert_eq!(read_part(&out).unwrap(), part());

        // A failure after the temporary folder was made removes it; `out` is not made.
        let failed = d.path().join("shard-1");
        let e = write_part_dir(&failed, &part(), &[], |tmp| {
            Err(PartError::Invalid {
                path: tmp.to_path_buf(),
                message: "refused".into(),
            })
        });
        assert!(e.is_err());
        assert_eq!(entries(d.path()), ["shard-0"]);
    }
}
