//! Demonstration datasets: one CSV (one row per 40 ms sample) plus a JSON sidecar per
//! demonstration, in the schema of [`microassist_policies::schema`] (docs/DESIGN.md, "Files").
//!
//! Loading validates everything and refuses the first problem with `file:line:column`:
//! missing, duplicated or unknown columns; non-numeric or non-finite values; an unknown `contact`
//! label; time that does not increase; a sample interval that does not match the sidecar's rate;
//! a sidecar with another schema version, other units or a non-positive rate or diameter.
//! A lab's own recording (or a hardware session log) in the same schema loads the same way.
//!
//! Columns may come in any order (a lab's exporter need not follow ours); the writer uses
//! [`REQUIRED_COLUMNS`] then [`OPTIONAL_COLUMNS`]. Floats are written in Rust's shortest
//! round-trip form, so a written file reloads bit-identically.

use std::fs;
use std::io::Write;
use std::path::{Path, PathBuf};

use microassist_policies::schema::{
    ContactLabel, DemoSample, DemoSidecar, OPTIONAL_COLUMNS, REQUIRED_COLUMNS, SCHEMA_VERSION,
};
use nalgebra::Vector3;

use crate::error::{Result, TrainingError};

/// Largest accepted deviation of a sample interval from `1 / rate_hz`, as a fraction of the
/// period. 10 % of 40 ms = 4 ms: a soft-real-time 25 Hz logger jitters by a few hundred µs,
/// while a dropped frame (80 ms) or another rate (30 Hz = 33 ms) is well outside.
pub const RATE_TOLERANCE: f64 = 0.10;

/// One demonstration: its sidecar and its samples, and where it came from.
#[derive(Clone, Debug, PartialEq)]
pub struct Demonstration {
    /// File stem (`demo_000` for `demo_000.csv` + `demo_000.json`).
    pub name: String,
    /// The sidecar.
    pub sidecar: DemoSidecar,
    /// The samples, in time order, at `sidecar.rate_hz`.
    pub samples: Vec<DemoSample>,
}

impl Demonstration {
    /// Number of samples.
    pub fn len(&self) -> usize {
        self.samples.len()
    }

    /// Whether there are no samples.
    pub fn is_empty(&self) -> bool {
        self.samples.is_empty()
    }
}

fn io_err(path: &Path) -> impl FnOnce(std::io::Error) -> TrainingError + '_ {
    move |source| TrainingError::Io {
        path: path.to_owned(),
        source,
    }
}

fn at(path: &Path, line: u64, column: u64, message: impl Into<String>) -> TrainingError {
    TrainingError::At {
        path: path.to_owned(),
        line,
        column,
        message: message.into(),
    }
}

/// Writes `dir/<name>.csv` and `dir/<name>.json`. The optional columns are written when any
/// sample carries them. Creates `dir` if needed.
pub fn write_demo(dir: &Path, demo: &Demonstration) -> Result<()> {
    fs::create_dir_all(dir).map_err(io_err(dir))?;
    let csv_path = dir.join(format!("{}.csv", demo.name));
    let json_path = dir.join(format!("{}.json", demo.name));
    let with_phase = demo.samples.iter().any(|s| s.phase.is_some());
    let with_contact = demo.samples.iter().any(|s| s.contact.is_some());
    let with_angle = demo
        .samples
        .iter()
        .any(|s| s.polar_body_angle_rad.is_some());

    let mut header: Vec<&str> = REQUIRED_COLUMNS.to_vec();
    if with_phase {
        header.push(OPTIONAL_COLUMNS[0]);
    }
    if with_contact {
        header.push(OPTIONAL_COLUMNS[1]);
    }
    if with_angle {
        header.push(OPTIONAL_COLUMNS[2]);
    }
    let file = fs::File::create(&csv_path).map_err(io_err(&csv_path))?;
    let mut w = csv::Writer::from_writer(std::io::BufWriter::new(file));
    let csv_err = |e: csv::Error| TrainingError::File {
        path: csv_path.clone(),
        message: format!("writing: {e}"),
    };
    w.write_record(&header).map_err(csv_err)?;
    let mut row: Vec<String> = Vec::with_capacity(header.len());
    for s in &demo.samples {
        row.clear();
        row.push(format!("{}", s.t_s));
        for v in [&s.cell_top_um, &s.pipette_um, &s.holding_um] {
            row.extend(v.iter().map(|x| format!("{x}")));
        }
        if with_phase {
            row.push(s.phase.clone().unwrap_or_default());
        }
        if with_contact {
            row.push(s.contact.map(|c| c.as_str().to_owned()).unwrap_or_default());
        }
        if with_angle {
            row.push(
                s.polar_body_angle_rad
                    .map(|a| format!("{a}"))
                    .unwrap_or_default(),
            );
        }
        w.write_record(&row).map_err(csv_err)?;
    }
    w.flush().map_err(io_err(&csv_path))?;

    let json = serde_json::to_string_pretty(&demo.sidecar).map_err(|e| TrainingError::File {
        path: json_path.clone(),
        message: format!("serialising the sidecar: {e}"),
    })?;
    let mut f = fs::File::create(&json_path).map_err(io_err(&json_path))?;
    f.write_all(json.as_bytes())
        .and_then(|()| f.write_all(b"\n"))
        .map_err(io_err(&json_path))?;
    Ok(())
}

/// Loads and validates the sidecar at `path`.
pub fn load_sidecar(path: &Path) -> Result<DemoSidecar> {
    let text = fs::read_to_string(path).map_err(io_err(path))?;
    let sidecar: DemoSidecar = serde_json::from_str(&text)
        .map_err(|e| at(path, e.line() as u64, e.column() as u64, e.to_string()))?;
    // Locate a field for the semantic checks: the line of its key, column of the key.
    let locate = |key: &str| -> (u64, u64) {
        let needle = format!("\"{key}\"");
        for (i, line) in text.lines().enumerate() {
            if let Some(c) = line.find(&needle) {
                return (i as u64 + 1, c as u64 + 1);
            }
        }
        (1, 1)
    };
    let refuse = |key: &str, msg: String| {
        let (l, c) = locate(key);
        at(path, l, c, format!("`{key}`: {msg}"))
    };
    if sidecar.schema_version != SCHEMA_VERSION {
        return Err(refuse(
            "schema_version",
            format!(
                "schema version {} is not this program's {SCHEMA_VERSION}",
                sidecar.schema_version
            ),
        ));
    }
    if !(sidecar.rate_hz.is_finite() && sidecar.rate_hz > 0.0) {
        return Err(refuse(
            "rate_hz",
            format!(
                "must be a positive finite rate in Hz, got {}",
                sidecar.rate_hz
            ),
        ));
    }
    if sidecar.units.length != "um" {
        return Err(refuse(
            "length",
            format!("length unit must be \"um\", got {:?}", sidecar.units.length),
        ));
    }
    if sidecar.units.time != "s" {
        return Err(refuse(
            "time",
            format!("time unit must be \"s\", got {:?}", sidecar.units.time),
        ));
    }
    if !(sidecar.cell_diameter_um.is_finite() && sidecar.cell_diameter_um > 0.0) {
        return Err(refuse(
            "cell_diameter_um",
            format!(
                "must be a positive finite diameter in µm, got {}",
                sidecar.cell_diameter_um
            ),
        ));
    }
    Ok(sidecar)
}

/// The sidecar path of a CSV path (`x.csv` → `x.json`).
pub fn sidecar_path(csv_path: &Path) -> PathBuf {
    csv_path.with_extension("json")
}

/// Loads and validates one demonstration from its CSV path (the sidecar sits beside it).
pub fn load_demo(csv_path: &Path) -> Result<Demonstration> {
    let sidecar = load_sidecar(&sidecar_path(csv_path))?;
    let samples = load_samples(csv_path, sidecar.rate_hz)?;
    let name = csv_path
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_default();
    Ok(Demonstration {
        name,
        sidecar,
        samples,
    })
}

/// Loads every `*.csv` in `dir` (sorted by file name, so the order is reproducible).
pub fn load_dir(dir: &Path) -> Result<Vec<Demonstration>> {
    let mut paths: Vec<PathBuf> = fs::read_dir(dir)
        .map_err(io_err(dir))?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|e| e == "csv"))
        .collect();
    paths.sort();
    if paths.is_empty() {
        return Err(TrainingError::File {
            path: dir.to_owned(),
            message: "no demonstration files (*.csv with a .json sidecar)".into(),
        });
    }
    paths.iter().map(|p| load_demo(p)).collect()
}

/// Column slots of the schema: 0..10 the required ones, 10 `phase`, 11 `contact`, 12
/// `polar_body_angle_rad`.
const N_SLOTS: usize = REQUIRED_COLUMNS.len() + OPTIONAL_COLUMNS.len();

fn load_samples(path: &Path, rate_hz: f64) -> Result<Vec<DemoSample>> {
    let file = fs::File::open(path).map_err(io_err(path))?;
    let mut rdr = csv::ReaderBuilder::new()
        .has_headers(true)
        .flexible(false)
        .trim(csv::Trim::All)
        .from_reader(std::io::BufReader::new(file));
    let csv_err = |e| csv_error(path, e);
    let columns = Columns::of_header(path, rdr.headers().map_err(csv_err)?)?;
    let mut samples: Vec<DemoSample> = Vec::new();
    let mut record = csv::StringRecord::new();
    while rdr.read_record(&mut record).map_err(csv_err)? {
        let line = record.position().map_or(0, |p| p.line());
        let sample = columns.sample(path, line, &record)?;
        if let Some(prev) = samples.last() {
            let at_t = |e: IntervalError| at(path, line, columns.time_column(), e.to_string());
            check_interval(prev.t_s, sample.t_s, rate_hz).map_err(at_t)?;
        }
        samples.push(sample);
    }
    if samples.is_empty() {
        return Err(TrainingError::File {
            path: path.to_owned(),
            message: "no samples (only a header)".into(),
        });
    }
    Ok(samples)
}

/// A csv error at `path`, with the line it reports. csv reports no column for these (unequal
/// field counts, bad UTF-8, I/O): the whole record is at fault, so the column is 1.
fn csv_error(path: &Path, e: csv::Error) -> TrainingError {
    let (line, msg) = match e.kind() {
        csv::ErrorKind::UnequalLengths {
            pos,
            expected_len,
            len,
        } => (
            pos.as_ref().map_or(0, |p| p.line()),
            format!("{len} fields where the header has {expected_len}"),
        ),
        csv::ErrorKind::Utf8 { pos, err } => (
            pos.as_ref().map_or(0, |p| p.line()),
            format!("not UTF-8: {err}"),
        ),
        _ => (e.position().map_or(0, |p| p.line()), e.to_string()),
    };
    at(path, line, 1, msg)
}

/// Where a file's columns sit in the schema: read from its header, which may order them freely.
struct Columns {
    /// Schema slot of each CSV column, in file order.
    slot_of_col: Vec<usize>,
    /// CSV column (0-based) of each schema slot, `None` for an absent optional column.
    col_of_slot: [Option<usize>; N_SLOTS],
}

impl Columns {
    /// Maps the header's columns to schema slots, refusing an unknown, a duplicated or a
    /// missing required column (line 1, the column at fault).
    fn of_header(path: &Path, header: &csv::StringRecord) -> Result<Self> {
        let mut slot_of_col: Vec<usize> = Vec::with_capacity(header.len());
        let mut col_of_slot: [Option<usize>; N_SLOTS] = [None; N_SLOTS];
        for (c, name) in header.iter().enumerate() {
            let slot = REQUIRED_COLUMNS
                .iter()
                .chain(OPTIONAL_COLUMNS.iter())
                .position(|&k| k == name)
                .ok_or_else(|| {
                    at(
                        path,
                        1,
                        c as u64 + 1,
                        format!(
                            "unknown column {name:?} (expected {} and optionally {})",
                            REQUIRED_COLUMNS.join(", "),
                            OPTIONAL_COLUMNS.join(", ")
                        ),
                    )
                })?;
            if let Some(prev) = col_of_slot[slot] {
                return Err(at(
                    path,
                    1,
                    c as u64 + 1,
                    format!(
                        "column {name:?} appears twice (first as column {})",
                        prev + 1
                    ),
                ));
            }
            col_of_slot[slot] = Some(c);
            slot_of_col.push(slot);
        }
        if let Some(missing) = (0..REQUIRED_COLUMNS.len()).find(|&s| col_of_slot[s].is_none()) {
            return Err(at(
                path,
                1,
                header.len() as u64 + 1,
                format!("missing column {:?}", REQUIRED_COLUMNS[missing]),
            ));
        }
        Ok(Self {
            slot_of_col,
            col_of_slot,
        })
    }

    /// The 1-based column of `t_s`.
    fn time_column(&self) -> u64 {
        self.col_of_slot[0].map_or(1, |c| c as u64 + 1)
    }

    /// One record as a sample, refusing a non-numeric or non-finite value and an unknown
    /// contact label at its line and column.
    fn sample(&self, path: &Path, line: u64, record: &csv::StringRecord) -> Result<DemoSample> {
        let mut values = [0.0f64; REQUIRED_COLUMNS.len()];
        let mut phase = None;
        let mut contact = None;
        let mut angle = None;
        for (c, field) in record.iter().enumerate() {
            let slot = self.slot_of_col[c];
            let col = c as u64 + 1;
            if slot < REQUIRED_COLUMNS.len() {
                let name = REQUIRED_COLUMNS[slot];
                let v: f64 = field
                    .parse()
                    .map_err(|_| at(path, line, col, format!("{name}: not a number: {field:?}")))?;
                if !v.is_finite() {
                    return Err(at(
                        path,
                        line,
                        col,
                        format!("{name}: not finite: {field:?}"),
                    ));
                }
                values[slot] = v;
            } else if slot == REQUIRED_COLUMNS.len() {
                phase = (!field.is_empty()).then(|| field.to_owned());
            } else if slot == REQUIRED_COLUMNS.len() + 2 {
                if !field.is_empty() {
                    let v: f64 = field.parse().map_err(|_| {
                        at(
                            path,
                            line,
                            col,
                            format!("polar_body_angle_rad: not a number: {field:?}"),
                        )
                    })?;
                    if !v.is_finite() {
                        return Err(at(
                            path,
                            line,
                            col,
                            format!("polar_body_angle_rad: not finite: {field:?}"),
                        ));
                    }
                    angle = Some(v);
                }
            } else if !field.is_empty() {
                contact = Some(ContactLabel::parse(field).ok_or_else(|| {
                    at(
                        path,
                        line,
                        col,
                        format!("contact: {field:?} is not one of none, belly, tip"),
                    )
                })?);
            }
        }
        Ok(DemoSample {
            t_s: values[0],
            cell_top_um: Vector3::new(values[1], values[2], values[3]),
            pipette_um: Vector3::new(values[4], values[5], values[6]),
            holding_um: Vector3::new(values[7], values[8], values[9]),
            phase,
            contact,
            polar_body_angle_rad: angle,
        })
    }
}

/// Why a sample time does not follow the previous one; both messages name the `t_s` column.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
enum IntervalError {
    /// `t_s` is not after `prev_t_s`.
    #[error("t_s: time does not increase ({t_s} s after {prev_t_s} s)")]
    NotIncreasing {
        /// The previous sample's time.
        prev_t_s: f64,
        /// This sample's time.
        t_s: f64,
    },
    /// The interval is off the sidecar's period by more than [`RATE_TOLERANCE`].
    #[error(
        "t_s: interval {dt:.4} s does not match the sidecar's rate {rate_hz} Hz \
         ({period:.4} s ± {tolerance_pct:.0} %)"
    )]
    OffRate {
        /// The interval found.
        dt: f64,
        /// The sidecar's rate.
        rate_hz: f64,
        /// `1 / rate_hz`.
        period: f64,
        /// [`RATE_TOLERANCE`] in percent.
        tolerance_pct: f64,
    },
}

/// Refuses a sample time `t_s` that does not follow `prev_t_s` by one period of `rate_hz`
/// (± [`RATE_TOLERANCE`]); the message names `t_s`.
fn check_interval(prev_t_s: f64, t_s: f64, rate_hz: f64) -> std::result::Result<(), IntervalError> {
    let period = 1.0 / rate_hz;
    let dt = t_s - prev_t_s;
    if dt <= 0.0 {
        return Err(IntervalError::NotIncreasing { prev_t_s, t_s });
    }
    if (dt - period).abs() > RATE_TOLERANCE * period {
        return Err(IntervalError::OffRate {
            dt,
            rate_hz,
            period,
            tolerance_pct: RATE_TOLERANCE * 100.0,
        });
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use microassist_policies::schema::{SAMPLE_RATE_HZ, Units};

    /// Test fixture, not an expert: a short straight-line recording.
    fn fixture(n: usize) -> Demonstration {
        let samples = (0..n)
            .map(|k| DemoSample {
                t_s: k as f64 / SAMPLE_RATE_HZ,
                cell_top_um: Vector3::new(0.0, 0.1 * k as f64, 67.295),
                pipette_um: Vector3::new(80.0, -3.0 + 0.37 * k as f64, 67.0 + 1e-3 / 3.0),
                holding_um: Vector3::new(-120.0, 0.0, 0.0),
                phase: (k % 2 == 0).then(|| "stroke".to_owned()),
                contact: Some(if k == 3 {
                    ContactLabel::Belly
                } else {
                    ContactLabel::None
                }),
                polar_body_angle_rad: None,
            })
            .collect();
        Demonstration {
            name: "fixture".into(),
            sidecar: DemoSidecar {
                schema_version: SCHEMA_VERSION,
                rate_hz: SAMPLE_RATE_HZ,
                units: Units::default(),
                cell_diameter_um: 134.59,
                operator: "expert".into(),
                device: "haptic".into(),
                seed: Some(7),
                provenance: "test fixture".into(),
            },
            samples,
        }
    }

    #[test]
    fn round_trip_is_bit_identical() {
        let tmp = tempfile::tempdir().unwrap();
        let d = tmp.path();
        let demo = fixture(20);
        write_demo(d, &demo).unwrap();
        let back = load_dir(d).unwrap();
        assert_eq!(back, vec![demo]);
    }

    #[test]
    fn polar_body_angle_round_trips_and_a_bad_one_is_refused_at_its_column() {
        let tmp = tempfile::tempdir().unwrap();
        let d = tmp.path();
        let mut demo = fixture(6);
        for (k, s) in demo.samples.iter_mut().enumerate() {
            s.polar_body_angle_rad = (k > 0).then(|| 0.1 + 1e-3 / 3.0 * k as f64);
        }
        write_demo(d, &demo).unwrap();
        let p = d.join("fixture.csv");
        let text = fs::read_to_string(&p).unwrap();
        assert!(
            text.lines()
                .next()
                .unwrap()
                .ends_with(",polar_body_angle_rad")
        );
        assert_eq!(load_dir(d).unwrap(), vec![demo]);
        fs::write(&p, text.replacen(",0.10066666666666667", ",inf", 1)).unwrap();
        let e = load_demo(&p).unwrap_err().to_string();
        assert!(
            e.contains("fixture.csv:4:13:") && e.contains("polar_body_angle_rad: not finite"),
            "{e}"
        );
    }

    /// Writes the fixture, replaces line `line` (1-based) of the CSV with `text`, loads.
    fn load_with_line(line: usize, text: &str) -> String {
        let tmp = tempfile::tempdir().unwrap();
        let d = tmp.path();
        write_demo(d, &fixture(10)).unwrap();
        let p = d.join("fixture.csv");
        let mut lines: Vec<String> = fs::read_to_string(&p)
            .unwrap()
            .lines()
            .map(str::to_owned)
            .collect();
        lines[line - 1] = text.to_owned();
        fs::write(&p, lines.join("\n") + "\n").unwrap();
        load_demo(&p).unwrap_err().to_string()
    }

    #[test]
    fn malformed_csv_is_refused_with_its_location() {
        let hdr = "t_s,cell_top_x_um,cell_top_y_um,cell_top_z_um,pipette_x_um,pipette_y_um,pipette_z_um,holding_x_um,holding_y_um,holding_z_um,phase,contact";
        // Missing column (pipette_z_um dropped from header and row widths kept equal by
        // dropping a field on every line is not needed: the header check runs first).
        let e = load_with_line(1, &hdr.replace("pipette_z_um,", "extra_um,"));
        assert!(
            e.contains("fixture.csv:1:7:") && e.contains("unknown column \"extra_um\""),
            "{e}"
        );
        let e = load_with_line(1, &hdr.replace("pipette_z_um", "pipette_y_um"));
        assert!(e.contains("fixture.csv:1:7:") && e.contains("twice"), "{e}");
        let e = load_with_line(4, "0.08,0,0.2,67.295,80,-2.26,NaN,-120,0,0,stroke,none");
        assert!(
            e.contains("fixture.csv:4:7:") && e.contains("not finite"),
            "{e}"
        );
        let e = load_with_line(4, "0.08,0,0.2,67.295,80,abc,67,-120,0,0,stroke,none");
        assert!(
            e.contains("fixture.csv:4:6:") && e.contains("not a number"),
            "{e}"
        );
        let e = load_with_line(4, "0.04,0,0.2,67.295,80,-2.26,67,-120,0,0,stroke,none");
        assert!(
            e.contains("fixture.csv:4:1:") && e.contains("does not increase"),
            "{e}"
        );
        let e = load_with_line(4, "0.0733,0,0.2,67.295,80,-2.26,67,-120,0,0,,none");
        assert!(
            e.contains("fixture.csv:4:1:") && e.contains("rate 25 Hz"),
            "{e}"
        );
        let e = load_with_line(3, "0.04,0,0.1,67.295,80,-2.63,67,-120,0,0,,side");
        assert!(
            e.contains("fixture.csv:3:12:") && e.contains("contact"),
            "{e}"
        );
        let e = load_with_line(3, "0.04,0,0.1,67.295,80");
        assert!(
            e.contains("fixture.csv:3:1:") && e.contains("fields"),
            "{e}"
        );
    }

    #[test]
    fn missing_column_is_refused() {
        let tmp = tempfile::tempdir().unwrap();
        let d = tmp.path();
        let p = d.join("lab.csv");
        let mut demo = fixture(3);
        demo.name = "lab".into();
        write_demo(d, &demo).unwrap();
        // A lab file without the holding pipette's z.
        let text = fs::read_to_string(&p).unwrap();
        let cut: String = text
            .lines()
            .map(|l| {
                let mut f: Vec<&str> = l.split(',').collect();
                f.remove(9);
                f.join(",") + "\n"
            })
            .collect();
        fs::write(&p, cut).unwrap();
        let e = load_demo(&p).unwrap_err().to_string();
        assert!(
            e.contains("lab.csv:1:") && e.contains("missing column \"holding_z_um\""),
            "{e}"
        );
    }

    #[test]
    fn lab_recording_with_reordered_columns_and_no_optionals_loads() {
        let tmp = tempfile::tempdir().unwrap();
        let d = tmp.path();
        let p = d.join("session.csv");
        fs::write(
            &p,
            "pipette_x_um,pipette_y_um,pipette_z_um,t_s,cell_top_x_um,cell_top_y_um,cell_top_z_um,holding_x_um,holding_y_um,holding_z_um\n\
             1,2,3,10.00,0,0,67,-120,0,0\n\
             1,2.5,3,10.0401,0,0,67,-120,0,0\n",
        )
        .unwrap();
        let mut side = fixture(1).sidecar;
        side.seed = None;
        side.operator = "lab-a".into();
        fs::write(
            sidecar_path(&p),
            serde_json::to_string_pretty(&side).unwrap(),
        )
        .unwrap();
        let demo = load_demo(&p).unwrap();
        assert_eq!(demo.samples.len(), 2);
        assert_eq!(demo.samples[1].pipette_um, Vector3::new(1.0, 2.5, 3.0));
        assert_eq!(demo.samples[1].t_s, 10.0401);
        assert_eq!(demo.samples[0].contact, None);
    }

    #[test]
    fn bad_sidecar_is_refused_with_its_location() {
        let tmp = tempfile::tempdir().unwrap();
        let d = tmp.path();
        write_demo(d, &fixture(3)).unwrap();
        let j = d.join("fixture.json");
        let text = fs::read_to_string(&j).unwrap();
        fs::write(&j, text.replace("\"rate_hz\": 25.0", "\"rate_hz\": 0.0")).unwrap();
        let e = load_demo(&d.join("fixture.csv")).unwrap_err().to_string();
        assert!(
            e.contains("fixture.json:3:3:") && e.contains("rate_hz"),
            "{e}"
        );
        fs::write(
            &j,
            text.replace("\"schema_version\": 1", "\"schema_version\": 99"),
        )
        .unwrap();
        let e = load_demo(&d.join("fixture.csv")).unwrap_err().to_string();
        assert!(
            e.contains("fixture.json:2:3:") && e.contains("schema version 99"),
            "{e}"
        );
        fs::write(&j, text.replace("\"operator\"", "\"operater\"")).unwrap();
        let e = load_demo(&d.join("fixture.csv")).unwrap_err().to_string();
        assert!(e.contains("fixture.json:") && e.contains("operater"), "{e}");
        fs::remove_file(&j).unwrap();
        let e = load_demo(&d.join("fixture.csv")).unwrap_err().to_string();
        assert!(e.contains("fixture.json"), "{e}");
    }
}
