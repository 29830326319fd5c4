//! Demonstrations (the demo schema: `<name>.csv` + `<name>.json`, policies' `schema`) as a
//! LeRobot dataset in its v3.0 layout, and back.
//!
//! Layout (LeRobot's `datasets/utils.py` of the v3.0 codebase: `DEFAULT_DATA_PATH`,
//! `DEFAULT_EPISODES_PATH`, `DEFAULT_TASKS_PATH`, `INFO_PATH`, `STATS_PATH`):
//!
//! ```text
//! DS/data/chunk-000/file-000.parquet        one row per sample, every episode
//! DS/meta/info.json                         codebase_version "v3.0", fps, features, paths
//! DS/meta/stats.json                        per feature: min, max, mean, std, count
//! DS/meta/tasks.parquet                     the task string (pandas index "task"), task_index
//! DS/meta/episodes/chunk-000/file-000.parquet   one row per episode: length, tasks, where its
//!                                           rows are, and the demo's sidecar (`microassist.*`)
//! ```
//!
//! Frame columns (features of `meta/info.json`, each with dtype, shape, names and `units`):
//! `observation.state` float64 (9) = P_c^top, P_i, P_h in µm (the demo CSV's columns);
//! `action` float64 (3) = the next sample's P_i in µm (the pipette target the operator moved
//! to; the last sample repeats its own); `observation.contact` int64 (−1 unknown, 0 none,
//! 1 belly, 2 tip); `observation.phase` string (null: unknown); `observation.t_s` float64, the
//! sample's exact time (s; LeRobot's own `timestamp` is float32); and LeRobot's `timestamp`,
//! `frame_index`, `episode_index`, `index`, `task_index`. Importing reads these back into the
//! demo schema unchanged: a round trip gives the same CSV and JSON.

use std::collections::BTreeMap;
use std::fs::{self, File};
use std::path::{Path, PathBuf};
use std::sync::Arc;

use arrow_array::builder::{ListBuilder, StringBuilder};
use arrow_array::{
    Array, ArrayRef, FixedSizeListArray, Float32Array, Float64Array, Int64Array, RecordBatch,
    StringArray, UInt64Array,
};
use arrow_schema::{ArrowError, DataType, Field, Schema};
use microassist_policies::Vec3;
use microassist_policies::schema::{
    ContactLabel, DemoSample, DemoSidecar, REQUIRED_COLUMNS, SCHEMA_VERSION, Units,
};
use microassist_training::dataset::Demonstration;
use parquet::arrow::ArrowWriter;
use parquet::arrow::arrow_reader::ParquetRecordBatchReaderBuilder;
use serde_json::{Value, json};

/// The LeRobot dataset format version written and read.
pub const CODEBASE_VERSION: &str = "v3.0";
/// The one task of every demonstration (LeRobot's language task).
pub const TASK: &str = "rotate the oocyte until its polar body is at 12 or 6 o'clock";
/// The frame data file (chunk 0, file 0).
pub const DATA_FILE: &str = "data/chunk-000/file-000.parquet";
/// The episodes metadata file.
pub const EPISODES_FILE: &str = "meta/episodes/chunk-000/file-000.parquet";
/// The tasks file.
pub const TASKS_FILE: &str = "meta/tasks.parquet";

/// What went wrong, with the file (and the column or key) named.
#[derive(Debug, thiserror::Error)]
pub enum LeRobotError {
    /// A file could not be read or written.
    #[error("{}: {source}", path.display())]
    Io {
        /// The file.
        path: PathBuf,
        /// The OS error.
        source: std::io::Error,
    },
    /// A Parquet or Arrow operation failed.
    #[error("{}: {message}", path.display())]
    Format {
        /// The file.
        path: PathBuf,
        /// What failed.
        message: String,
    },
    /// The dataset is not what this reader accepts.
    #[error("{}: `{field}`: {message}", path.display())]
    Invalid {
        /// The file.
        path: PathBuf,
        /// The column or key.
        field: String,
        /// What is wrong.
        message: String,
    },
    /// The output folder exists and is not empty; nothing is overwritten.
    #[error("{}: exists and is not empty (nothing is overwritten)", .0.display())]
    NotEmpty(PathBuf),
}

fn io(path: &Path) -> impl FnOnce(std::io::Error) -> LeRobotError + '_ {
    move |source| LeRobotError::Io {
        path: path.to_owned(),
        source,
    }
}

fn format(path: &Path) -> impl FnOnce(String) -> LeRobotError + '_ {
    move |message| LeRobotError::Format {
        path: path.to_owned(),
        message,
    }
}

fn invalid(path: &Path, field: &str, message: impl Into<String>) -> LeRobotError {
    LeRobotError::Invalid {
        path: path.to_owned(),
        field: field.to_owned(),
        message: message.into(),
    }
}

fn contact_code(c: Option<ContactLabel>) -> i64 {
    match c {
        None => -1,
        Some(ContactLabel::None) => 0,
        Some(ContactLabel::Belly) => 1,
        Some(ContactLabel::Tip) => 2,
    }
}

fn contact_of(code: i64) -> Option<Option<ContactLabel>> {
    match code {
        -1 => Some(None),
        0 => Some(Some(ContactLabel::None)),
        1 => Some(Some(ContactLabel::Belly)),
        2 => Some(Some(ContactLabel::Tip)),
        _ => None,
    }
}

fn feature(dtype: &str, names: &[&str], units: &[&str]) -> Value {
    json!({"dtype": dtype, "shape": [names.len()], "names": names, "units": units})
}

/// `meta/info.json`'s features.
fn features() -> Value {
    let state: Vec<&str> = REQUIRED_COLUMNS[1..].to_vec();
    json!({
        "observation.state": feature("float64", &state, &["um"; 9]),
        "action": feature(
            "float64",
            &["pipette_next_x_um", "pipette_next_y_um", "pipette_next_z_um"],
            &["um"; 3],
        ),
        "observation.contact": feature("int64", &["contact"], &["-1 unknown, 0 none, 1 belly, 2 tip"]),
        "observation.phase": feature("string", &["phase"], &[""]),
        "observation.t_s": feature("float64", &["t_s"], &["s"]),
        "timestamp": {"dtype": "float32", "shape": [1], "names": null, "units": ["s"]},
        "frame_index": {"dtype": "int64", "shape": [1], "names": null},
        "episode_index": {"dtype": "int64", "shape": [1], "names": null},
        "index": {"dtype": "int64", "shape": [1], "names": null},
        "task_index": {"dtype": "int64", "shape": [1], "names": null},
    })
}

fn fixed_list(values: Vec<f64>, width: i32) -> Result<ArrayRef, ArrowError> {
    let item = Arc::new(Field::new("item", DataType::Float64, true));
    FixedSizeListArray::try_new(item, width, Arc::new(Float64Array::from(values)), None)
        .map(|a| Arc::new(a) as ArrayRef)
}

fn write_parquet(path: &Path, batch: &RecordBatch) -> Result<(), LeRobotError> {
    if let Some(dir) = path.parent() {
        fs::create_dir_all(dir).map_err(io(dir))?;
    }
    let file = File::create_new(path).map_err(io(path))?;
    let mut w = ArrowWriter::try_new(file, batch.schema(), None)
        .map_err(|e| format(path)(e.to_string()))?;
    w.write(batch).map_err(|e| format(path)(e.to_string()))?;
    w.close().map_err(|e| format(path)(e.to_string()))?;
    Ok(())
}

fn write_json(path: &Path, v: &Value) -> Result<(), LeRobotError> {
    let text = serde_json::to_string_pretty(v).map_err(|e| format(path)(e.to_string()))?;
    fs::write(path, text + "\n").map_err(io(path))
}

/// Per-dimension min, max, mean, std (population), count of `rows` (each `width` long).
fn stats(rows: &[f64], width: usize) -> Value {
    let n = rows.len() / width.max(1);
    let mut min = vec![f64::INFINITY; width];
    let mut max = vec![f64::NEG_INFINITY; width];
    let mut sum = vec![0.0; width];
    for r in rows.chunks(width) {
        for (k, v) in r.iter().enumerate() {
            min[k] = min[k].min(*v);
            max[k] = max[k].max(*v);
            sum[k] += v;
        }
    }
    let mean: Vec<f64> = sum.iter().map(|s| s / n.max(1) as f64).collect();
    let mut var = vec![0.0; width];
    for r in rows.chunks(width) {
        for (k, v) in r.iter().enumerate() {
            var[k] += (v - mean[k]).powi(2);
        }
    }
    let std: Vec<f64> = var.iter().map(|s| (s / n.max(1) as f64).sqrt()).collect();
    json!({"min": min, "max": max, "mean": mean, "std": std, "count": [n]})
}

/// What [`export`] wrote.
#[derive(Clone, Debug, PartialEq)]
pub struct ExportSummary {
    /// Episodes (demonstrations).
    pub episodes: usize,
    /// Frames (samples) over all episodes.
    pub frames: usize,
}

/// Writes `demos` into `out` (created; refused when it exists and is not empty) as a LeRobot
/// v3.0 dataset (module docs). Every demonstration must have the same sample rate (the dataset's
/// fps).
pub fn export(demos: &[Demonstration], out: &Path) -> Result<ExportSummary, LeRobotError> {
    if microassist_core::output::is_occupied(out).map_err(io(out))? {
        return Err(LeRobotError::NotEmpty(out.to_owned()));
    }
    let Some(first) = demos.first() else {
        return Err(invalid(out, "demos", "no demonstrations to export"));
    };
    let fps = first.sidecar.rate_hz;
    if let Some(d) = demos.iter().find(|d| d.sidecar.rate_hz != fps) {
        return Err(invalid(
            Path::new(&d.name),
            "rate_hz",
            format!(
                "{} Hz, but the first demonstration has {fps} Hz",
                d.sidecar.rate_hz
            ),
        ));
    }
    let frames: usize = demos.iter().map(Demonstration::len).sum();
    let mut state = Vec::with_capacity(frames * 9);
    let mut action = Vec::with_capacity(frames * 3);
    let mut contact = Vec::with_capacity(frames);
    let mut phase: Vec<Option<String>> = Vec::with_capacity(frames);
    let mut t_s = Vec::with_capacity(frames);
    let mut timestamp = Vec::with_capacity(frames);
    let (mut frame_index, mut episode_index, mut index) = (Vec::new(), Vec::new(), Vec::new());
    for (e, d) in demos.iter().enumerate() {
        for (k, s) in d.samples.iter().enumerate() {
            for v in [&s.cell_top_um, &s.pipette_um, &s.holding_um] {
                state.extend_from_slice(v.as_slice());
            }
            let next = d.samples.get(k + 1).unwrap_or(s);
            action.extend_from_slice(next.pipette_um.as_slice());
            contact.push(contact_code(s.contact));
            phase.push(s.phase.clone());
            t_s.push(s.t_s);
            timestamp.push((k as f64 / fps) as f32);
            frame_index.push(k as i64);
            episode_index.push(e as i64);
            index.push(index.len() as i64);
        }
    }
    let contacts: Vec<f64> = contact.iter().map(|&c| c as f64).collect();
    let stats_json = json!({
        "observation.state": stats(&state, 9),
        "action": stats(&action, 3),
        "observation.contact": stats(&contacts, 1),
        "observation.t_s": stats(&t_s, 1),
    });
    let data_path = out.join(DATA_FILE);
    let fmt = |e: ArrowError| format(&data_path)(e.to_string());
    let columns: Vec<(&str, ArrayRef)> = vec![
        ("observation.state", fixed_list(state, 9).map_err(fmt)?),
        ("action", fixed_list(action, 3).map_err(fmt)?),
        ("observation.contact", Arc::new(Int64Array::from(contact))),
        ("observation.phase", Arc::new(StringArray::from(phase))),
        ("observation.t_s", Arc::new(Float64Array::from(t_s))),
        ("timestamp", Arc::new(Float32Array::from(timestamp))),
        ("frame_index", Arc::new(Int64Array::from(frame_index))),
        ("episode_index", Arc::new(Int64Array::from(episode_index))),
        ("index", Arc::new(Int64Array::from(index))),
        ("task_index", Arc::new(Int64Array::from(vec![0i64; frames]))),
    ];
    let batch = RecordBatch::try_from_iter(columns).map_err(fmt)?;
    write_parquet(&data_path, &batch)?;
    write_episodes(out, demos)?;
    write_tasks(out)?;
    let meta = out.join("meta");
    write_json(&meta.join("stats.json"), &stats_json)?;
    write_json(
        &meta.join("info.json"),
        &json!({
            "codebase_version": CODEBASE_VERSION,
            "robot_type": "microassist_oocyte_rotation",
            "total_episodes": demos.len(),
            "total_frames": frames,
            "total_tasks": 1,
            "chunks_size": 1000,
            "data_files_size_in_mb": 100,
            "video_files_size_in_mb": 200,
            "fps": fps,
            "splits": {"train": format!("0:{}", demos.len())},
            "data_path": "data/chunk-{chunk_index:03d}/file-{file_index:03d}.parquet",
            "video_path": null,
            "features": features(),
            "microassist": {
                "demo_schema_version": SCHEMA_VERSION,
                "writer": format!("microassist {}", env!("CARGO_PKG_VERSION")),
            },
        }),
    )?;
    Ok(ExportSummary {
        episodes: demos.len(),
        frames,
    })
}

fn write_episodes(out: &Path, demos: &[Demonstration]) -> Result<(), LeRobotError> {
    let path = out.join(EPISODES_FILE);
    let fmt = |e: String| format(&path)(e);
    let n = demos.len();
    let mut tasks = ListBuilder::new(StringBuilder::new());
    let mut from = Vec::with_capacity(n);
    let mut to = Vec::with_capacity(n);
    let mut at = 0i64;
    for d in demos {
        tasks.values().append_value(TASK);
        tasks.append(true);
        from.push(at);
        at += d.len() as i64;
        to.push(at);
    }
    let zeros = || Arc::new(Int64Array::from(vec![0i64; n])) as ArrayRef;
    let text = |f: &dyn Fn(&Demonstration) -> String| {
        Arc::new(StringArray::from(demos.iter().map(f).collect::<Vec<_>>())) as ArrayRef
    };
    let columns: Vec<(&str, ArrayRef)> = vec![
        (
            "episode_index",
            Arc::new(Int64Array::from((0..n as i64).collect::<Vec<_>>())),
        ),
        ("tasks", Arc::new(tasks.finish())),
        (
            "length",
            Arc::new(Int64Array::from(
                demos.iter().map(|d| d.len() as i64).collect::<Vec<_>>(),
            )),
        ),
        ("data/chunk_index", zeros()),
        ("data/file_index", zeros()),
        ("dataset_from_index", Arc::new(Int64Array::from(from))),
        ("dataset_to_index", Arc::new(Int64Array::from(to))),
        ("meta/episodes/chunk_index", zeros()),
        ("meta/episodes/file_index", zeros()),
        ("microassist.name", text(&|d| d.name.clone())),
        (
            "microassist.operator",
            text(&|d| d.sidecar.operator.clone()),
        ),
        ("microassist.device", text(&|d| d.sidecar.device.clone())),
        (
            "microassist.provenance",
            text(&|d| d.sidecar.provenance.clone()),
        ),
        (
            "microassist.seed",
            Arc::new(UInt64Array::from(
                demos.iter().map(|d| d.sidecar.seed).collect::<Vec<_>>(),
            )),
        ),
        (
            "microassist.cell_diameter_um",
            Arc::new(Float64Array::from(
                demos
                    .iter()
                    .map(|d| d.sidecar.cell_diameter_um)
                    .collect::<Vec<_>>(),
            )),
        ),
        (
            "microassist.rate_hz",
            Arc::new(Float64Array::from(
                demos.iter().map(|d| d.sidecar.rate_hz).collect::<Vec<_>>(),
            )),
        ),
    ];
    let batch = RecordBatch::try_from_iter(columns).map_err(|e| fmt(e.to_string()))?;
    write_parquet(&path, &batch)
}

/// `meta/tasks.parquet` as LeRobot writes it with pandas: the task strings are the frame's index
/// (named `task`), `task_index` its one column.
fn write_tasks(out: &Path) -> Result<(), LeRobotError> {
    let path = out.join(TASKS_FILE);
    let pandas = json!({
        "index_columns": ["task"],
        "column_indexes": [],
        "columns": [
            {"name": "task_index", "field_name": "task_index", "pandas_type": "int64",
             "numpy_type": "int64", "metadata": null},
            {"name": "task", "field_name": "task", "pandas_type": "unicode",
             "numpy_type": "object", "metadata": null},
        ],
        "creator": {"library": "microassist", "version": env!("CARGO_PKG_VERSION")},
        "pandas_version": "2.2.0",
    });
    let schema = Schema::new(vec![
        Field::new("task_index", DataType::Int64, false),
        Field::new("task", DataType::Utf8, false),
    ])
    .with_metadata([("pandas".to_owned(), pandas.to_string())].into());
    let batch = RecordBatch::try_new(
        Arc::new(schema),
        vec![
            Arc::new(Int64Array::from(vec![0i64])),
            Arc::new(StringArray::from(vec![TASK])),
        ],
    )
    .map_err(|e| format(&path)(e.to_string()))?;
    write_parquet(&path, &batch)
}

/// All record batches of a Parquet file.
fn read_parquet(path: &Path) -> Result<Vec<RecordBatch>, LeRobotError> {
    let file = File::open(path).map_err(io(path))?;
    let reader = ParquetRecordBatchReaderBuilder::try_new(file)
        .and_then(|b| b.build())
        .map_err(|e| format(path)(e.to_string()))?;
    reader
        .map(|b| b.map_err(|e| format(path)(e.to_string())))
        .collect()
}

fn column<'a, T: 'static>(
    path: &Path,
    b: &'a RecordBatch,
    name: &str,
) -> Result<&'a T, LeRobotError> {
    b.column_by_name(name)
        .ok_or_else(|| invalid(path, name, "missing column"))?
        .as_any()
        .downcast_ref::<T>()
        .ok_or_else(|| invalid(path, name, "unexpected column type"))
}

fn vectors(path: &Path, b: &RecordBatch, name: &str, width: i32) -> Result<Vec<f64>, LeRobotError> {
    let list: &FixedSizeListArray = column(path, b, name)?;
    if list.value_length() != width {
        return Err(invalid(
            path,
            name,
            format!("width {} (expected {width})", list.value_length()),
        ));
    }
    let values = list
        .values()
        .as_any()
        .downcast_ref::<Float64Array>()
        .ok_or_else(|| invalid(path, name, "items are not float64"))?;
    if values.null_count() > 0 {
        return Err(invalid(path, name, "null values"));
    }
    Ok(values.values().to_vec())
}

/// Reads a LeRobot v3.0 dataset written by [`export`] (or by anything with its features) back
/// into demonstrations: one per episode, in episode order.
pub fn import(ds: &Path) -> Result<Vec<Demonstration>, LeRobotError> {
    let fps = read_info(ds)?;
    let episodes = read_episodes(&ds.join(EPISODES_FILE), fps)?;
    let data_path = ds.join(DATA_FILE);
    let mut rows = read_rows(&data_path)?;
    rows.sort_by_key(|r| (r.0, r.1));
    // Every episode's samples in frame order, moved out of the rows in one pass.
    let mut by_episode: BTreeMap<i64, Vec<DemoSample>> = BTreeMap::new();
    for (e, _, sample) in rows {
        by_episode.entry(e).or_default().push(sample);
    }
    let mut demos = Vec::with_capacity(episodes.len());
    for (e, (name, sidecar, from, to)) in episodes {
        let samples = by_episode.remove(&e).unwrap_or_default();
        if samples.len() as i64 != to - from {
            return Err(invalid(
                &data_path,
                "episode_index",
                format!(
                    "episode {e} has {} rows, its metadata says {}",
                    samples.len(),
                    to - from
                ),
            ));
        }
        demos.push(Demonstration {
            name,
            sidecar,
            samples,
        });
    }
    Ok(demos)
}

/// An episode's metadata: its name, sidecar and `[from, to)` row range.
type EpisodeMeta = (String, DemoSidecar, i64, i64);

/// `meta/info.json`: checks the codebase version and the state's names; returns the fps.
fn read_info(ds: &Path) -> Result<f64, LeRobotError> {
    let info_path = ds.join("meta/info.json");
    let text = fs::read_to_string(&info_path).map_err(io(&info_path))?;
    let info: Value = serde_json::from_str(&text).map_err(|e| {
        invalid(
            &info_path,
            "<json>",
            format!("line {} column {}: {e}", e.line(), e.column()),
        )
    })?;
    let version = info["codebase_version"].as_str().unwrap_or("");
    if version != CODEBASE_VERSION {
        return Err(invalid(
            &info_path,
            "codebase_version",
            format!("`{version}`; this reader takes {CODEBASE_VERSION}"),
        ));
    }
    let names = &info["features"]["observation.state"]["names"];
    let want: Vec<Value> = REQUIRED_COLUMNS[1..].iter().map(|s| json!(s)).collect();
    if names.as_array() != Some(&want) {
        return Err(invalid(
            &info_path,
            "features.observation.state.names",
            format!("expected {want:?}"),
        ));
    }
    info["fps"]
        .as_f64()
        .filter(|f| f.is_finite() && *f > 0.0)
        .ok_or_else(|| invalid(&info_path, "fps", "missing or not a positive number"))
}

/// The episodes file: every episode's metadata by index, its rate checked against `fps`.
fn read_episodes(ep_path: &Path, fps: f64) -> Result<BTreeMap<i64, EpisodeMeta>, LeRobotError> {
    let mut episodes = BTreeMap::new();
    for b in read_parquet(ep_path)? {
        let idx: &Int64Array = column(ep_path, &b, "episode_index")?;
        let from: &Int64Array = column(ep_path, &b, "dataset_from_index")?;
        let to: &Int64Array = column(ep_path, &b, "dataset_to_index")?;
        let name: &StringArray = column(ep_path, &b, "microassist.name")?;
        let operator: &StringArray = column(ep_path, &b, "microassist.operator")?;
        let device: &StringArray = column(ep_path, &b, "microassist.device")?;
        let provenance: &StringArray = column(ep_path, &b, "microassist.provenance")?;
        let seed: &UInt64Array = column(ep_path, &b, "microassist.seed")?;
        let diameter: &Float64Array = column(ep_path, &b, "microassist.cell_diameter_um")?;
        let rate: &Float64Array = column(ep_path, &b, "microassist.rate_hz")?;
        for i in 0..b.num_rows() {
            let sidecar = DemoSidecar {
                schema_version: SCHEMA_VERSION,
                rate_hz: rate.value(i),
                units: Units::default(),
                cell_diameter_um: diameter.value(i),
                operator: operator.value(i).to_owned(),
                device: device.value(i).to_owned(),
                seed: seed.is_valid(i).then(|| seed.value(i)),
                provenance: provenance.value(i).to_owned(),
            };
            if (sidecar.rate_hz - fps).abs() > 1e-9 {
                return Err(invalid(
                    ep_path,
                    "microassist.rate_hz",
                    format!(
                        "episode {} at {} Hz, info.json says {fps}",
                        idx.value(i),
                        sidecar.rate_hz
                    ),
                ));
            }
            episodes.insert(
                idx.value(i),
                (
                    name.value(i).to_owned(),
                    sidecar,
                    from.value(i),
                    to.value(i),
                ),
            );
        }
    }
    Ok(episodes)
}

/// The data file: every row as (episode, frame, sample).
fn read_rows(data_path: &Path) -> Result<Vec<(i64, i64, DemoSample)>, LeRobotError> {
    let mut rows: Vec<(i64, i64, DemoSample)> = Vec::new();
    for b in read_parquet(data_path)? {
        let state = vectors(data_path, &b, "observation.state", 9)?;
        let ep: &Int64Array = column(data_path, &b, "episode_index")?;
        let frame: &Int64Array = column(data_path, &b, "frame_index")?;
        let t: &Float64Array = column(data_path, &b, "observation.t_s")?;
        let contact: &Int64Array = column(data_path, &b, "observation.contact")?;
        let phase: &StringArray = column(data_path, &b, "observation.phase")?;
        for i in 0..b.num_rows() {
            let s = &state[9 * i..9 * i + 9];
            let v = |k: usize| Vec3::new(s[k], s[k + 1], s[k + 2]);
            let c = contact_of(contact.value(i)).ok_or_else(|| {
                invalid(
                    data_path,
                    "observation.contact",
                    format!("row {i}: {} is not -1, 0, 1 or 2", contact.value(i)),
                )
            })?;
            rows.push((
                ep.value(i),
                frame.value(i),
                DemoSample {
                    t_s: t.value(i),
                    cell_top_um: v(0),
                    pipette_um: v(3),
                    holding_um: v(6),
                    phase: phase.is_valid(i).then(|| phase.value(i).to_owned()),
                    contact: c,
                },
            ));
        }
    }
    Ok(rows)
}

#[cfg(test)]
mod tests {
    use super::*;
    use microassist_training::dataset::{load_dir, write_demo};

    fn demo(name: &str, n: usize, seed: Option<u64>) -> Demonstration {
        let samples = (0..n)
            .map(|k| DemoSample {
                t_s: k as f64 * 0.04,
                cell_top_um: Vec3::new(0.1 * k as f64, -0.2, 67.3 + 1e-9 * k as f64),
                pipette_um: Vec3::new(40.0 - k as f64, 0.5, 217.3 - 2.0 * k as f64),
                holding_um: Vec3::new(-140.0, 0.0, 0.0),
                phase: (k % 3 != 0).then(|| format!("phase{k}")),
                contact: match k % 4 {
                    0 => None,
                    1 => Some(ContactLabel::None),
                    2 => Some(ContactLabel::Belly),
                    _ => Some(ContactLabel::Tip),
                },
            })
            .collect();
        Demonstration {
            name: name.to_owned(),
            sidecar: DemoSidecar {
                schema_version: SCHEMA_VERSION,
                rate_hz: 25.0,
                units: Units::default(),
                cell_diameter_um: 134.59,
                operator: "expert".into(),
                device: "joystick".into(),
                seed,
                provenance: "test".into(),
            },
            samples,
        }
    }

    #[test]
    fn export_then_import_gives_the_same_demonstrations_and_files() {
        let dir = tempfile::tempdir().unwrap();
        let demos = vec![
            demo("demo_000", 7, Some(u64::MAX)),
            demo("demo_001", 4, None),
        ];
        let ds = dir.path().join("ds");
        let s = export(&demos, &ds).unwrap();
        assert_eq!((s.episodes, s.frames), (2, 11));
        let back = import(&ds).unwrap();
        assert_eq!(back, demos);
        // and through the demo files: written, read, exported, imported, written again
        let a = dir.path().join("a");
        let b = dir.path().join("b");
        for d in &demos {
            write_demo(&a, d).unwrap();
        }
        let loaded = load_dir(&a).unwrap();
        let ds2 = dir.path().join("ds2");
        export(&loaded, &ds2).unwrap();
        for d in import(&ds2).unwrap() {
            write_demo(&b, &d).unwrap();
        }
        for f in [
            "demo_000.csv",
            "demo_000.json",
            "demo_001.csv",
            "demo_001.json",
        ] {
            assert_eq!(
                fs::read(a.join(f)).unwrap(),
                fs::read(b.join(f)).unwrap(),
                "{f}"
            );
        }
        let info: Value =
            serde_json::from_str(&fs::read_to_string(ds.join("meta/info.json")).unwrap()).unwrap();
        assert_eq!(info["fps"], json!(25.0));
        assert_eq!(info["total_frames"], json!(11));
    }

    #[test]
    fn export_refuses_a_non_empty_folder_and_import_names_what_is_wrong() {
        let dir = tempfile::tempdir().unwrap();
        fs::write(dir.path().join("x"), "keep").unwrap();
        let e = export(&[demo("d", 3, None)], dir.path()).unwrap_err();
        assert!(matches!(e, LeRobotError::NotEmpty(_)));
        assert_eq!(fs::read_to_string(dir.path().join("x")).unwrap(), "keep");
        let ds = dir.path().join("ds");
        export(&[demo("d", 3, None)], &ds).unwrap();
        let info = ds.join("meta/info.json");
        let text = fs::read_to_string(&info)
            .unwrap()
            .replace("\"v3.0\"", "\"v2.1\"");
        fs::write(&info, text).unwrap();
        let e = import(&ds).unwrap_err().to_string();
        assert!(
            e.contains("info.json") && e.contains("codebase_version"),
            "{e}"
        );
    }
}
