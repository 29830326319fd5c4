//! Demonstrations (the demo schema: `<name>.csv` + `<name>.json`, policies' `schema`) as a
//! LeRobot dataset in its v3.0 layout, and back. Checked against LeRobot 0.4.4 (the last release
//! for Python 3.11; it reads and writes codebase v3.0) and lerobot-doctor 0.2.0.
//!
//! Layout (LeRobot's `datasets/utils.py` of the v3.0 codebase: `DEFAULT_DATA_PATH`,
//! `DEFAULT_EPISODES_PATH`, `DEFAULT_TASKS_PATH`, `INFO_PATH`, `STATS_PATH`):
//!
//! ```text
//! DS/data/chunk-000/file-000.parquet        one row per sample, every episode
//! DS/meta/info.json                         codebase_version "v3.0", fps, features, paths
//! DS/meta/stats.json                        per feature: min, max, mean, std, count, q01…q99
//! DS/meta/tasks.parquet                     the task string (pandas index "task"), task_index
//! DS/meta/episodes/chunk-000/file-000.parquet   one row per episode: length, tasks, where its
//!                                           rows are, and the demo's sidecar (`microassist.*`)
//! DS/meta/microassist/info.json             writer, demo schema version, the frames' optics
//! DS/meta/microassist/samples.parquet       the demo samples exactly (float64, phase text):
//!                                           what `import` reads; LeRobot does not read it
//! ```
//!
//! Frame features (`meta/info.json`, each with dtype, shape, names and `units`), float32 as
//! LeRobot loads every float: `observation.state` (6) = P_c^top, P_i in µm; `action` (3) = the
//! next sample's P_i in µm (the pipette target the operator moved to; the last sample repeats its
//! own); `observation.contact` int64 (−1 unknown, 0 none, 1 belly, 2 tip); `observation.phase`
//! int64, the index of the sample's phase label in the feature's `labels` (−1 unknown); with
//! [`ExportOptions::images`], `observation.images.microscope` (dtype `image`, 96 × 96 × 3, PNG
//! bytes as LeRobot stores an image: envs' [`brightfield`] frame, grey in R = G = B); and
//! LeRobot's `timestamp` (float32 `frame_index / fps`, s), `frame_index`, `episode_index`,
//! `index`, `task_index`. The holding pipette's P_h is not a feature: it does not move in a
//! demonstration (zero variance would break LeRobot's normalisation); it is in the exact samples.
//! `stats.json` has every feature but `task_index` (one task: constant 0).

use std::collections::{BTreeMap, BTreeSet};
use std::fs::{self, File};
use std::path::{Path, PathBuf};
use std::sync::Arc;

use arrow_array::builder::{ListBuilder, StringBuilder};
use arrow_array::{
    Array, ArrayRef, BinaryArray, FixedSizeListArray, Float32Array, Float64Array, Int64Array,
    RecordBatch, StringArray, StructArray, UInt64Array,
};
use arrow_schema::{ArrowError, DataType, Field, Schema};
use microassist_envs::brightfield::{self, FRAME_PX, Scene};
use microassist_envs::sensors::Microscope;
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
/// The exact demo samples (what [`import`] reads).
pub const SAMPLES_FILE: &str = "meta/microassist/samples.parquet";
/// microassist's own metadata (writer, schema version, optics of the frames).
pub const MICROASSIST_INFO_FILE: &str = "meta/microassist/info.json";
/// The microscope image feature.
pub const IMAGE_KEY: &str = "observation.images.microscope";
/// Names of `observation.state`'s six dimensions.
pub const STATE_NAMES: [&str; 6] = [
    "cell_top_x_um",
    "cell_top_y_um",
    "cell_top_z_um",
    "pipette_x_um",
    "pipette_y_um",
    "pipette_z_um",
];
/// The quantiles LeRobot's `compute_stats` writes (`DEFAULT_QUANTILES`), and their keys.
const QUANTILES: [(f64, &str); 5] = [
    (0.01, "q01"),
    (0.10, "q10"),
    (0.50, "q50"),
    (0.90, "q90"),
    (0.99, "q99"),
];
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

/// What [`export`] writes besides the demonstrations' own data.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct ExportOptions {
    /// Render every sample's microscope frame (envs' [`brightfield`]) as the image feature
    /// `observation.images.microscope`. Needs every sample's `polar_body_angle_rad`.
    pub images: bool,
}

/// `meta/info.json`'s features.
fn features(phase_labels: &[String], images: bool) -> Value {
    let mut f = json!({
        "observation.state": feature("float32", &STATE_NAMES, &["um"; 6]),
        "action": feature(
            "float32",
            &["pipette_next_x_um", "pipette_next_y_um", "pipette_next_z_um"],
            &["um"; 3],
        ),
        "observation.contact": feature("int64", &["contact"], &["-1 unknown, 0 none, 1 belly, 2 tip"]),
        "observation.phase": {
            "dtype": "int64", "shape": [1], "names": ["phase"],
            "units": ["index into labels, -1 unknown"], "labels": phase_labels,
        },
        "timestamp": {"dtype": "float32", "shape": [1], "names": null, "units": ["s"]},
        "frame_index": {"dtype": "int64", "shape": [1], "names": null},
        "episode_index": {"dtype": "int64", "shape": [1], "names": null},
        "index": {"dtype": "int64", "shape": [1], "names": null},
        "task_index": {"dtype": "int64", "shape": [1], "names": null},
    });
    if images {
        f[IMAGE_KEY] = json!({
            "dtype": "image",
            "shape": [FRAME_PX, FRAME_PX, 3],
            "names": ["height", "width", "channels"],
            "info": optics(),
        });
    }
    f
}

/// The frames' optics and geometry, with units (envs' `brightfield` constants).
fn optics() -> Value {
    json!({
        "renderer": "microassist-envs brightfield (synthetic, deterministic)",
        "view": "top view along the optical axis; +x right, +y up (image row 0 at +y)",
        "field_of_view_um": brightfield::FIELD_UM,
        "um_per_px": brightfield::FIELD_UM / FRAME_PX as f64,
        "numerical_aperture": brightfield::NA,
        "wavelength_um": brightfield::WAVELENGTH_UM,
        "depth_of_field_um": brightfield::depth_of_field_um(),
        "focal_plane": "the cell's equator at the episode's first sample (P_c^top.z - R)",
        "channels": "grey, R = G = B",
    })
}

fn fixed_list(values: Vec<f32>, width: i32) -> Result<ArrayRef, ArrowError> {
    let item = Arc::new(Field::new("item", DataType::Float32, true));
    FixedSizeListArray::try_new(item, width, Arc::new(Float32Array::from(values)), None)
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
    if let Some(dir) = path.parent() {
        fs::create_dir_all(dir).map_err(io(dir))?;
    }
    let text = serde_json::to_string_pretty(v).map_err(|e| format(path)(e.to_string()))?;
    fs::write(path, text + "\n").map_err(io(path))
}

/// The `q`-quantile of sorted `v` by linear interpolation between order statistics (numpy's
/// default).
fn quantile(v: &[f64], q: f64) -> f64 {
    let pos = q * (v.len() - 1) as f64;
    let lo = pos.floor() as usize;
    let hi = (lo + 1).min(v.len() - 1);
    v[lo] + (v[hi] - v[lo]) * (pos - lo as f64)
}

/// Per-dimension min, max, mean, std (population), count and LeRobot's quantiles of `rows`
/// (each `width` long).
fn stats(rows: &[f64], width: usize) -> Value {
    let n = rows.len() / width.max(1);
    let mut out: BTreeMap<&str, Vec<f64>> = BTreeMap::new();
    for k in 0..width {
        let mut v: Vec<f64> = rows.iter().skip(k).step_by(width).copied().collect();
        v.sort_by(f64::total_cmp);
        let mean = v.iter().sum::<f64>() / n.max(1) as f64;
        let var = v.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / n.max(1) as f64;
        let (min, max) = (v.first().copied(), v.last().copied());
        out.entry("min").or_default().push(min.unwrap_or(f64::NAN));
        out.entry("max").or_default().push(max.unwrap_or(f64::NAN));
        out.entry("mean").or_default().push(mean);
        out.entry("std").or_default().push(var.sqrt());
        for (q, key) in QUANTILES {
            let value = if v.is_empty() {
                f64::NAN
            } else {
                quantile(&v, q)
            };
            out.entry(key).or_default().push(value);
        }
    }
    let mut j = json!(out);
    j["count"] = json!([n]);
    j
}

/// An image feature's stats as LeRobot writes them: per channel, shape (3, 1, 1), of the pixels
/// scaled to [0, 1], count = frames. The three channels are the same grey.
fn image_stats(frames: &[Vec<u8>]) -> Value {
    let mut hist = [0u64; 256];
    for f in frames {
        for &p in f {
            hist[p as usize] += 1;
        }
    }
    let total: u64 = hist.iter().sum();
    let level = |i: usize| i as f64 / 255.0;
    let mean = hist
        .iter()
        .enumerate()
        .map(|(i, &c)| level(i) * c as f64)
        .sum::<f64>()
        / total.max(1) as f64;
    let var = hist
        .iter()
        .enumerate()
        .map(|(i, &c)| (level(i) - mean).powi(2) * c as f64)
        .sum::<f64>()
        / total.max(1) as f64;
    // the value at sorted position `pos` (0-based) of all pixels
    let at = |pos: u64| {
        let mut seen = 0;
        for (i, &c) in hist.iter().enumerate() {
            seen += c;
            if seen > pos {
                return level(i);
            }
        }
        1.0
    };
    let channel = |v: f64| json!([[[v]], [[v]], [[v]]]);
    let min = hist.iter().position(|&c| c > 0).map_or(0.0, level);
    let max = hist.iter().rposition(|&c| c > 0).map_or(0.0, level);
    let mut j = json!({
        "min": channel(min), "max": channel(max), "mean": channel(mean),
        "std": channel(var.sqrt()), "count": [frames.len()],
    });
    for (q, key) in QUANTILES {
        let pos = q * (total.max(1) - 1) as f64;
        let (lo, hi) = (at(pos.floor() as u64), at(pos.ceil() as u64));
        j[key] = channel(lo + (hi - lo) * (pos - pos.floor()));
    }
    j
}

/// A microscope `frame` (grey, FRAME_PX², envs' [`brightfield::render`]) as the PNG the
/// dataset stores: 8-bit RGB with R = G = B (LeRobot's image policies take three channels).
pub fn frame_png(frame: &[u8]) -> Result<Vec<u8>, png::EncodingError> {
    let mut out = Vec::new();
    let mut enc = png::Encoder::new(&mut out, FRAME_PX as u32, FRAME_PX as u32);
    enc.set_color(png::ColorType::Rgb);
    enc.set_depth(png::BitDepth::Eight);
    let rgb: Vec<u8> = frame.iter().flat_map(|&g| [g, g, g]).collect();
    enc.write_header()?.write_image_data(&rgb)?;
    Ok(out)
}

fn png_rgb(frame: &[u8], path: &Path) -> Result<Vec<u8>, LeRobotError> {
    frame_png(frame).map_err(|e| format(path)(format!("PNG: {e}")))
}

/// Every sample's microscope frame, demonstration by demonstration (refused, naming the
/// demonstration and the sample, when a sample has no polar-body angle).
fn render_frames(demos: &[Demonstration]) -> Result<Vec<Vec<u8>>, LeRobotError> {
    let mut frames = Vec::new();
    for d in demos {
        let r = 0.5 * d.sidecar.cell_diameter_um;
        let centre = |s: &DemoSample| s.cell_top_um - Vec3::new(0.0, 0.0, r);
        let Some(first) = d.samples.first() else {
            continue;
        };
        let microscope = Microscope::focused_on(&centre(first));
        for (k, s) in d.samples.iter().enumerate() {
            let theta = s.polar_body_angle_rad.ok_or_else(|| {
                invalid(
                    Path::new(&format!("{}.csv", d.name)),
                    "polar_body_angle_rad",
                    format!(
                        "sample {k} has none; the microscope frames need it (record the \
                         demonstrations again with `microassist demo`)"
                    ),
                )
            })?;
            let scene = Scene {
                cell_centre_um: centre(s),
                cell_radius_um: r,
                polar_body_angle_rad: theta,
                tip_um: s.pipette_um,
                holding_um: s.holding_um,
            };
            frames.push(brightfield::render(&scene, &microscope));
        }
    }
    Ok(frames)
}

/// An image column as LeRobot (Hugging Face `datasets.Image`) stores it: struct {bytes, path}.
fn image_column(pngs: Vec<Vec<u8>>) -> ArrayRef {
    let n = pngs.len();
    let bytes = BinaryArray::from_iter_values(pngs.iter().map(|b| b.as_slice()));
    let path = StringArray::from(vec![None::<&str>; n]);
    Arc::new(StructArray::from(vec![
        (
            Arc::new(Field::new("bytes", DataType::Binary, true)),
            Arc::new(bytes) as ArrayRef,
        ),
        (
            Arc::new(Field::new("path", DataType::Utf8, true)),
            Arc::new(path) as ArrayRef,
        ),
    ]))
}

/// What [`export`] wrote.
#[derive(Clone, Debug, PartialEq)]
pub struct ExportSummary {
    /// Episodes (demonstrations).
    pub episodes: usize,
    /// Frames (samples) over all episodes.
    pub frames: usize,
    /// Whether the microscope frames were rendered.
    pub images: bool,
}

/// Writes `demos` into `out` (created; refused when it exists and is not empty) as a LeRobot
/// v3.0 dataset (module docs). Every demonstration must have the same sample rate (the dataset's
/// fps).
pub fn export(
    demos: &[Demonstration],
    out: &Path,
    opts: ExportOptions,
) -> Result<ExportSummary, LeRobotError> {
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
    let data_path = out.join(DATA_FILE);
    let frames_png = if opts.images {
        let frames = render_frames(demos)?;
        let stats = image_stats(&frames);
        let pngs = frames
            .iter()
            .map(|f| png_rgb(f, &data_path))
            .collect::<Result<Vec<_>, _>>()?;
        Some((pngs, stats))
    } else {
        None
    };
    let labels: Vec<String> = demos
        .iter()
        .flat_map(|d| d.samples.iter().filter_map(|s| s.phase.clone()))
        .collect::<BTreeSet<_>>()
        .into_iter()
        .collect();
    let frames: usize = demos.iter().map(Demonstration::len).sum();
    let mut state = Vec::with_capacity(frames * 6);
    let mut action = Vec::with_capacity(frames * 3);
    let mut contact = Vec::with_capacity(frames);
    let mut phase = Vec::with_capacity(frames);
    let mut timestamp = Vec::with_capacity(frames);
    let (mut frame_index, mut episode_index, mut index) = (Vec::new(), Vec::new(), Vec::new());
    for (e, d) in demos.iter().enumerate() {
        for (k, s) in d.samples.iter().enumerate() {
            for v in [&s.cell_top_um, &s.pipette_um] {
                state.extend(v.iter().map(|&x| x as f32));
            }
            let next = d.samples.get(k + 1).unwrap_or(s);
            action.extend(next.pipette_um.iter().map(|&x| x as f32));
            contact.push(contact_code(s.contact));
            phase.push(
                s.phase
                    .as_ref()
                    .and_then(|p| labels.iter().position(|l| l == p))
                    .map_or(-1, |i| i as i64),
            );
            timestamp.push((k as f64 / fps) as f32);
            frame_index.push(k as i64);
            episode_index.push(e as i64);
            index.push(index.len() as i64);
        }
    }
    let wide = |v: &[f32]| v.iter().map(|&x| f64::from(x)).collect::<Vec<f64>>();
    let ints = |v: &[i64]| v.iter().map(|&x| x as f64).collect::<Vec<f64>>();
    let mut stats_json = json!({
        "observation.state": stats(&wide(&state), 6),
        "action": stats(&wide(&action), 3),
        "observation.contact": stats(&ints(&contact), 1),
        "observation.phase": stats(&ints(&phase), 1),
        "timestamp": stats(&wide(&timestamp), 1),
        "frame_index": stats(&ints(&frame_index), 1),
        "episode_index": stats(&ints(&episode_index), 1),
        "index": stats(&ints(&index), 1),
    });
    let fmt = |e: ArrowError| format(&data_path)(e.to_string());
    let mut columns: Vec<(&str, ArrayRef)> = vec![
        ("observation.state", fixed_list(state, 6).map_err(fmt)?),
        ("action", fixed_list(action, 3).map_err(fmt)?),
        ("observation.contact", Arc::new(Int64Array::from(contact))),
        ("observation.phase", Arc::new(Int64Array::from(phase))),
    ];
    if let Some((pngs, image_stats)) = frames_png {
        columns.push((IMAGE_KEY, image_column(pngs)));
        stats_json[IMAGE_KEY] = image_stats;
    }
    columns.extend([
        (
            "timestamp",
            Arc::new(Float32Array::from(timestamp)) as ArrayRef,
        ),
        ("frame_index", Arc::new(Int64Array::from(frame_index))),
        ("episode_index", Arc::new(Int64Array::from(episode_index))),
        ("index", Arc::new(Int64Array::from(index))),
        ("task_index", Arc::new(Int64Array::from(vec![0i64; frames]))),
    ]);
    let batch = RecordBatch::try_from_iter(columns).map_err(fmt)?;
    write_parquet(&data_path, &batch)?;
    write_episodes(out, demos)?;
    write_tasks(out)?;
    write_samples(out, demos)?;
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
            "features": features(&labels, opts.images),
        }),
    )?;
    write_json(
        &out.join(MICROASSIST_INFO_FILE),
        &json!({
            "writer": format!("microassist {}", env!("CARGO_PKG_VERSION")),
            "demo_schema_version": SCHEMA_VERSION,
            "samples": SAMPLES_FILE,
            "checked_with": "lerobot 0.4.4, lerobot-doctor 0.2.0",
            "microscope_frames": if opts.images { optics() } else { Value::Null },
        }),
    )?;
    Ok(ExportSummary {
        episodes: demos.len(),
        frames,
        images: opts.images,
    })
}

/// `meta/microassist/samples.parquet`: every sample of every demonstration exactly, in the demo
/// schema's columns, with its episode and frame index.
fn write_samples(out: &Path, demos: &[Demonstration]) -> Result<(), LeRobotError> {
    let path = out.join(SAMPLES_FILE);
    let all = || {
        demos
            .iter()
            .enumerate()
            .flat_map(|(e, d)| d.samples.iter().enumerate().map(move |(k, s)| (e, k, s)))
    };
    let f64s = |f: &dyn Fn(&DemoSample) -> f64| {
        Arc::new(Float64Array::from(
            all().map(|(_, _, s)| f(s)).collect::<Vec<_>>(),
        )) as ArrayRef
    };
    let mut columns: Vec<(&str, ArrayRef)> = vec![
        (
            "episode_index",
            Arc::new(Int64Array::from(
                all().map(|(e, _, _)| e as i64).collect::<Vec<_>>(),
            )),
        ),
        (
            "frame_index",
            Arc::new(Int64Array::from(
                all().map(|(_, k, _)| k as i64).collect::<Vec<_>>(),
            )),
        ),
        (REQUIRED_COLUMNS[0], f64s(&|s| s.t_s)),
    ];
    for (i, name) in REQUIRED_COLUMNS[1..].iter().enumerate() {
        let v = all()
            .map(|(_, _, s)| [&s.cell_top_um, &s.pipette_um, &s.holding_um][i / 3][i % 3])
            .collect::<Vec<_>>();
        columns.push((name, Arc::new(Float64Array::from(v))));
    }
    columns.push((
        "phase",
        Arc::new(StringArray::from(
            all().map(|(_, _, s)| s.phase.clone()).collect::<Vec<_>>(),
        )),
    ));
    columns.push((
        "contact",
        Arc::new(Int64Array::from(
            all()
                .map(|(_, _, s)| contact_code(s.contact))
                .collect::<Vec<_>>(),
        )),
    ));
    columns.push((
        "polar_body_angle_rad",
        Arc::new(Float64Array::from(
            all()
                .map(|(_, _, s)| s.polar_body_angle_rad)
                .collect::<Vec<_>>(),
        )),
    ));
    let batch = RecordBatch::try_from_iter(columns).map_err(|e| format(&path)(e.to_string()))?;
    write_parquet(&path, &batch)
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

fn vectors(path: &Path, b: &RecordBatch, name: &str, width: i32) -> Result<Vec<f32>, LeRobotError> {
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
        .downcast_ref::<Float32Array>()
        .ok_or_else(|| invalid(path, name, "items are not float32"))?;
    if values.null_count() > 0 {
        return Err(invalid(path, name, "null values"));
    }
    Ok(values.values().to_vec())
}

/// Reads a LeRobot v3.0 dataset written by [`export`] back into demonstrations: one per episode,
/// in episode order, from the exact samples (`meta/microassist/samples.parquet`), checked
/// against the frame data LeRobot reads (same rows, the same state to float32).
pub fn import(ds: &Path) -> Result<Vec<Demonstration>, LeRobotError> {
    let fps = read_info(ds)?;
    let episodes = read_episodes(&ds.join(EPISODES_FILE), fps)?;
    let samples_path = ds.join(SAMPLES_FILE);
    let mut rows = read_rows(&samples_path)?;
    rows.sort_by_key(|r| (r.0, r.1));
    check_data(&ds.join(DATA_FILE), &rows)?;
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
                &samples_path,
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

/// The frame data agrees with the exact samples: as many rows, and each row's state is the
/// sample's P_c^top and P_i in float32 (a dataset edited on one side only is refused).
fn check_data(data_path: &Path, rows: &[(i64, i64, DemoSample)]) -> Result<(), LeRobotError> {
    let mut data: Vec<(i64, i64, Vec<f32>)> = Vec::new();
    for b in read_parquet(data_path)? {
        let state = vectors(data_path, &b, "observation.state", 6)?;
        let ep: &Int64Array = column(data_path, &b, "episode_index")?;
        let frame: &Int64Array = column(data_path, &b, "frame_index")?;
        for i in 0..b.num_rows() {
            data.push((
                ep.value(i),
                frame.value(i),
                state[6 * i..6 * i + 6].to_vec(),
            ));
        }
    }
    data.sort_by_key(|r| (r.0, r.1));
    if data.len() != rows.len() {
        return Err(invalid(
            data_path,
            "index",
            format!(
                "{} rows, the exact samples ({SAMPLES_FILE}) have {}",
                data.len(),
                rows.len()
            ),
        ));
    }
    for ((e, k, state), (se, sk, s)) in data.iter().zip(rows) {
        let want: Vec<f32> = [&s.cell_top_um, &s.pipette_um]
            .iter()
            .flat_map(|v| v.iter().map(|&x| x as f32))
            .collect();
        if (e, k) != (se, sk) || *state != want {
            return Err(invalid(
                data_path,
                "observation.state",
                format!(
                    "episode {e} frame {k}: {state:?} is not the exact sample's {want:?} \
                     ({SAMPLES_FILE}, episode {se} frame {sk})"
                ),
            ));
        }
    }
    Ok(())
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
    let want: Vec<Value> = STATE_NAMES.iter().map(|s| json!(s)).collect();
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

/// The exact samples: every row as (episode, frame, sample).
fn read_rows(path: &Path) -> Result<Vec<(i64, i64, DemoSample)>, LeRobotError> {
    let mut rows: Vec<(i64, i64, DemoSample)> = Vec::new();
    for b in read_parquet(path)? {
        let ep: &Int64Array = column(path, &b, "episode_index")?;
        let frame: &Int64Array = column(path, &b, "frame_index")?;
        let mut values: Vec<&Float64Array> = Vec::with_capacity(REQUIRED_COLUMNS.len());
        for name in REQUIRED_COLUMNS {
            let c: &Float64Array = column(path, &b, name)?;
            if c.null_count() > 0 {
                return Err(invalid(path, name, "null values"));
            }
            values.push(c);
        }
        let contact: &Int64Array = column(path, &b, "contact")?;
        let phase: &StringArray = column(path, &b, "phase")?;
        let angle: &Float64Array = column(path, &b, "polar_body_angle_rad")?;
        for i in 0..b.num_rows() {
            let v = |k: usize| {
                Vec3::new(
                    values[k].value(i),
                    values[k + 1].value(i),
                    values[k + 2].value(i),
                )
            };
            let c = contact_of(contact.value(i)).ok_or_else(|| {
                invalid(
                    path,
                    "contact",
                    format!("row {i}: {} is not -1, 0, 1 or 2", contact.value(i)),
                )
            })?;
            rows.push((
                ep.value(i),
                frame.value(i),
                DemoSample {
                    t_s: values[0].value(i),
                    cell_top_um: v(1),
                    pipette_um: v(4),
                    holding_um: v(7),
                    phase: phase.is_valid(i).then(|| phase.value(i).to_owned()),
                    contact: c,
                    polar_body_angle_rad: angle.is_valid(i).then(|| angle.value(i)),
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
                // 1e-9 µm: below float32's resolution, so only the exact samples keep it
                cell_top_um: Vec3::new(
                    0.1 * k as f64,
                    -0.2 + 0.03 * k as f64,
                    67.3 + 0.01 * k as f64 + 1e-9,
                ),
                pipette_um: Vec3::new(
                    40.0 - k as f64,
                    0.5 + 0.2 * k as f64,
                    217.3 - 2.0 * k as f64,
                ),
                holding_um: Vec3::new(-140.0, 0.0, 0.0),
                phase: (k % 3 != 0).then(|| format!("phase{}", k % 2)),
                contact: match k % 4 {
                    0 => None,
                    1 => Some(ContactLabel::None),
                    2 => Some(ContactLabel::Belly),
                    _ => Some(ContactLabel::Tip),
                },
                polar_body_angle_rad: Some(0.3 * k as f64 + 1e-3 / 3.0),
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

    fn read_json(path: &Path) -> Value {
        serde_json::from_str(&fs::read_to_string(path).unwrap()).unwrap()
    }

    #[test]
    fn export_then_import_gives_the_same_demonstrations_and_files() {
        let dir = tempfile::tempdir().unwrap();
        let mut demos = vec![
            demo("demo_000", 7, Some(u64::MAX)),
            demo("demo_001", 4, None),
        ];
        demos[1].samples[2].polar_body_angle_rad = None;
        let ds = dir.path().join("ds");
        let s = export(&demos, &ds, ExportOptions::default()).unwrap();
        assert_eq!((s.episodes, s.frames, s.images), (2, 11, false));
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
        export(&loaded, &ds2, ExportOptions::default()).unwrap();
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
        let info = read_json(&ds.join("meta/info.json"));
        assert_eq!(info["fps"], json!(25.0));
        assert_eq!(info["total_frames"], json!(11));
    }

    /// What lerobot-doctor and LeRobot's normalisation look at: only LeRobot's own top-level keys
    /// in info.json, float32 vectors, stats (with LeRobot's quantiles) for every feature but
    /// `task_index`, no zero-variance dimension, phase as an index into its labels.
    #[test]
    fn the_dataset_is_what_lerobot_expects() {
        let dir = tempfile::tempdir().unwrap();
        let demos = vec![demo("d0", 9, Some(1)), demo("d1", 6, Some(2))];
        let ds = dir.path().join("ds");
        export(&demos, &ds, ExportOptions { images: true }).unwrap();
        let info = read_json(&ds.join("meta/info.json"));
        let lerobot_keys = [
            "codebase_version",
            "robot_type",
            "total_episodes",
            "total_frames",
            "total_tasks",
            "chunks_size",
            "data_files_size_in_mb",
            "video_files_size_in_mb",
            "fps",
            "splits",
            "data_path",
            "video_path",
            "features",
        ];
        for k in info.as_object().unwrap().keys() {
            assert!(
                lerobot_keys.contains(&k.as_str()),
                "unknown top-level key {k}"
            );
        }
        let features = info["features"].as_object().unwrap();
        assert_eq!(features["observation.state"]["dtype"], "float32");
        assert_eq!(features["action"]["dtype"], "float32");
        assert_eq!(
            features["observation.phase"]["labels"],
            json!(["phase0", "phase1"])
        );
        let stats = read_json(&ds.join("meta/stats.json"));
        for (name, f) in features {
            if name == "task_index" {
                assert!(stats.get(name).is_none());
                continue;
            }
            let s = &stats[name];
            for key in [
                "min", "max", "mean", "std", "q01", "q10", "q50", "q90", "q99",
            ] {
                assert!(s.get(key).is_some(), "{name}: no {key}");
            }
            let std: Vec<f64> = serde_json::from_value::<Vec<Value>>(s["std"].clone())
                .unwrap()
                .iter()
                .map(|v| {
                    let mut v = v;
                    while let Some(a) = v.as_array() {
                        v = &a[0];
                    }
                    v.as_f64().unwrap()
                })
                .collect();
            assert!(
                std.iter().all(|&x| x > 1e-8),
                "{name} ({}): std {std:?}",
                f["dtype"]
            );
        }
        // the data file: float32 state, phase indices, the frames as RGB PNGs of the render
        let b = &read_parquet(&ds.join(DATA_FILE)).unwrap()[0];
        let p = ds.join(DATA_FILE);
        let state = vectors(&p, b, "observation.state", 6).unwrap();
        assert_eq!(state[3], 40.0f32);
        let phase: &Int64Array = column(&p, b, "observation.phase").unwrap();
        assert_eq!(&phase.values()[..4], &[-1, 1, 0, -1]);
        let images: &StructArray = column(&p, b, IMAGE_KEY).unwrap();
        let bytes = images
            .column_by_name("bytes")
            .unwrap()
            .as_any()
            .downcast_ref::<BinaryArray>()
            .unwrap();
        assert_eq!(bytes.len(), 15);
        let mut reader = png::Decoder::new(std::io::Cursor::new(bytes.value(10)))
            .read_info()
            .unwrap();
        let mut rgb = vec![0; reader.output_buffer_size().unwrap()];
        let frame = reader.next_frame(&mut rgb).unwrap();
        assert_eq!(
            (frame.width, frame.height),
            (FRAME_PX as u32, FRAME_PX as u32)
        );
        assert_eq!(frame.color_type, png::ColorType::Rgb);
        let grey = &render_frames(&demos).unwrap()[10];
        let back: Vec<u8> = rgb.chunks(3).map(|p| p[0]).collect();
        assert_eq!(&back, grey);
        assert!(rgb.chunks(3).all(|p| p[0] == p[1] && p[1] == p[2]));
        let own = read_json(&ds.join(MICROASSIST_INFO_FILE));
        assert_eq!(own["demo_schema_version"], json!(SCHEMA_VERSION));
        assert_eq!(own["microscope_frames"]["numerical_aperture"], json!(0.25));
    }

    #[test]
    fn export_refuses_a_non_empty_folder_and_import_names_what_is_wrong() {
        let dir = tempfile::tempdir().unwrap();
        fs::write(dir.path().join("x"), "keep").unwrap();
        let e = export(&[demo("d", 3, None)], dir.path(), ExportOptions::default()).unwrap_err();
        assert!(matches!(e, LeRobotError::NotEmpty(_)));
        assert_eq!(fs::read_to_string(dir.path().join("x")).unwrap(), "keep");
        // frames need every sample's polar-body angle
        let mut no_angle = demo("lab_7", 3, None);
        no_angle.samples[1].polar_body_angle_rad = None;
        let e = export(
            &[no_angle],
            &dir.path().join("img"),
            ExportOptions { images: true },
        )
        .unwrap_err()
        .to_string();
        assert!(
            e.contains("lab_7.csv") && e.contains("polar_body_angle_rad") && e.contains("sample 1"),
            "{e}"
        );
        let ds = dir.path().join("ds");
        export(&[demo("d", 3, None)], &ds, ExportOptions::default()).unwrap();
        let info = ds.join("meta/info.json");
        let text = fs::read_to_string(&info).unwrap();
        fs::write(&info, text.replace("\"v3.0\"", "\"v2.1\"")).unwrap();
        let e = import(&ds).unwrap_err().to_string();
        assert!(
            e.contains("info.json") && e.contains("codebase_version"),
            "{e}"
        );
        // a frame file that no longer matches the exact samples
        fs::write(&info, text).unwrap();
        let data = ds.join(DATA_FILE);
        let mut b = read_parquet(&data).unwrap().remove(0);
        let idx = b.schema().index_of("observation.state").unwrap();
        let mut state = vectors(&data, &b, "observation.state", 6).unwrap();
        state[7] += 1.0;
        let mut cols = b.columns().to_vec();
        cols[idx] = fixed_list(state, 6).unwrap();
        b = RecordBatch::try_new(b.schema(), cols).unwrap();
        fs::remove_file(&data).unwrap();
        write_parquet(&data, &b).unwrap();
        let e = import(&ds).unwrap_err().to_string();
        assert!(
            e.contains("file-000.parquet")
                && e.contains("observation.state")
                && e.contains("episode 0 frame 1"),
            "{e}"
        );
    }
}
