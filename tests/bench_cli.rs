//! `microassist bench` end to end on a tiny scenario: the report's files, `report.json`'s keys,
//! one `tasks.csv` row per planned task, determinism, and the refusal to overwrite.

#![allow(clippy::unwrap_used, clippy::expect_used)] // test code: a failure is the test failing

use std::path::Path;
use std::process::{Command, Output};

use microassist::scenario::{PlannedTask, Scenario};

/// Two operators, conditions (a) and (c) with synthetic models, one start height once, 15 s.
const TINY: &str = r#"
name = "tiny"
seed = 11
conditions = ["a", "c"]
operators = ["A", "E"]

[tasks]
initial_heights_um = [0.0]
height_selection = "each"
repetitions = 1
time_limit_s = 15.0

[cell]
diameter_mean_um = 134.59
diameter_sd_um = 0.0

[assistance]
d1_um = 60.0
d2_um = 30.0
beta = 0.5
f_max_n = 0.8
d3_um = 10.0

[models]
source = "synthetic"
"#;

fn bench(scenario: &Path, out: &Path) -> std::io::Result<Output> {
    bench_with(&[], scenario, out)
}

/// `microassist bench --quiet` with `extra` arguments before `--scenario`.
fn bench_with(extra: &[&str], scenario: &Path, out: &Path) -> std::io::Result<Output> {
    Command::new(env!("CARGO_BIN_EXE_microassist"))
        .args(["bench", "--quiet"])
        .args(extra)
        .arg("--scenario")
        .arg(scenario)
        .arg("--out")
        .arg(out)
        .output()
}

#[test]
fn bench_writes_the_report_and_refuses_to_overwrite() {
    let dir = tempfile::tempdir().unwrap();
    let scenario = dir.path().join("tiny.toml");
    std::fs::write(&scenario, TINY).unwrap();
    let plan = Scenario::load(&scenario).unwrap().tasks();
    assert_eq!(plan.len(), 4);

    let out = dir.path().join("report");
    let run = bench(&scenario, &out).unwrap();
    assert!(
        run.status.success(),
        "{}",
        String::from_utf8_lossy(&run.stderr)
    );
    // The output folder is the last line printed.
    let stdout = String::from_utf8_lossy(&run.stdout);
    assert_eq!(
        stdout.trim_end().lines().last(),
        Some(out.to_str().unwrap())
    );
    for file in [
        "report.json",
        "tasks.csv",
        "report.md",
        "fig10_trajectories.svg",
        "fig8_lstm_rollout.svg",
    ] {
        assert!(out.join(file).is_file(), "{file} missing");
    }
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("report.json")).unwrap()).unwrap();
    check_report_json(&json);
    let csv_text = std::fs::read_to_string(out.join("tasks.csv")).unwrap();
    check_tasks_csv(&csv_text, &plan);

    // Same scenario, same results.
    let again = dir.path().join("again");
    assert!(bench(&scenario, &again).unwrap().status.success());
    assert_eq!(
        std::fs::read_to_string(again.join("tasks.csv")).unwrap(),
        csv_text
    );

    // A non-empty output folder is refused and left as it was.
    let refused = bench(&scenario, &out).unwrap();
    assert!(!refused.status.success());
    assert!(String::from_utf8_lossy(&refused.stderr).contains("not empty"));
    assert_eq!(
        std::fs::read_to_string(out.join("tasks.csv")).unwrap(),
        csv_text
    );
}

/// `report.json` of [`TINY`]: per-condition summaries of the three metrics (overall and per
/// operator), Steel–Dwass p-values, the timing block and the provenance.
fn check_report_json(json: &serde_json::Value) {
    for cond in ["a", "c"] {
        let c = &json["conditions"][cond];
        assert_eq!(c["tasks"], 2, "{cond}");
        assert!(c["completed"].as_u64().unwrap() <= 2);
        for metric in ["completion_time_s", "collision_rate", "success_rate"] {
            assert!(c[metric]["mean"].is_f64(), "{cond}.{metric}.mean");
            assert!(c[metric]["median"].is_f64(), "{cond}.{metric}.median");
            for op in ["A", "E"] {
                assert!(
                    c[metric]["per_operator"][op].is_f64(),
                    "{cond}.{metric}.{op}"
                );
            }
        }
    }
    for metric in ["completion_time_s", "collision_rate", "success_rate"] {
        let p = json["steel_dwass"][metric]["a-c"].as_f64().unwrap();
        assert!((0.0..=1.0).contains(&p), "{metric}: p = {p}");
    }
    // Four planned tasks, the expert's Fig. 10 trajectory, the Fig. 8 LSTM-alone rollout, and
    // the sensitivity points' own runs (each point also holds the main run's unassisted tasks).
    // The scenario's (a) tasks: one per operator.
    let unassisted = 2;
    let points = json["sensitivity"].as_array().unwrap();
    assert!(!points.is_empty(), "the sensitivity section ran");
    let sensitivity: u64 = points
        .iter()
        .map(|p| p["runs"].as_u64().unwrap() - unassisted)
        .sum();
    // The reference operators' runs ("The controller alone"), on by default.
    let reference: u64 = json["controller_alone"]["results"]
        .as_object()
        .unwrap()
        .values()
        .flat_map(|by_c| by_c.as_object().unwrap().values())
        .flat_map(|by_h| by_h.as_object().unwrap().values())
        .filter_map(|cell| cell["runs"].as_u64())
        .sum();
    assert!(reference > 0, "the controller-alone runs ran");
    assert_eq!(json["timing"]["episodes"], 6 + sensitivity + reference);
    assert!(json["timing"]["simulated_s"].as_f64().unwrap() > 0.0);
    assert!(json["timing"]["wall_s"].as_f64().unwrap() > 0.0);
    let prov = &json["provenance"];
    assert_eq!(prov["seed"], 11);
    assert_eq!(prov["scenario"], "tiny");
    assert_eq!(prov["version"], env!("CARGO_PKG_VERSION"));
    assert_eq!(prov["scenario_sha256"].as_str().unwrap().len(), 64);
    assert_eq!(prov["oocyte_model"], "rigid");
    for file in ["gmm.json", "lstm.json", "lstm_absolute.json"] {
        assert_eq!(
            prov["models_sha256"][file].as_str().unwrap().len(),
            64,
            "{file}"
        );
    }
}

/// `tasks.csv`: the documented columns, and one row per planned task, in plan order, with the
/// task's condition, operator and seed and a completion time within the 15 s limit.
fn check_tasks_csv(csv_text: &str, plan: &[PlannedTask]) {
    let mut rows = csv::Reader::from_reader(csv_text.as_bytes());
    let header = rows.headers().unwrap().clone();
    for col in [
        "condition",
        "operator",
        "initial_height_um",
        "seed",
        "completion_time_s",
        "completed",
        "collision_rate",
        "success_rate",
        "path_length_um",
        "peak_indentation_um",
        "workload_proxy",
    ] {
        assert!(header.iter().any(|h| h == col), "column {col} missing");
    }
    let records: Vec<csv::StringRecord> = rows.records().map(Result::unwrap).collect();
    assert_eq!(records.len(), plan.len());
    for (row, task) in records.iter().zip(plan) {
        assert_eq!(&row[0], task.condition.name());
        assert_eq!(&row[1], task.operator);
        assert_eq!(row[3].parse::<u64>().unwrap(), task.seed);
        let t: f64 = row[header
            .iter()
            .position(|h| h == "completion_time_s")
            .unwrap()]
        .parse()
        .unwrap();
        assert!(t > 0.0 && t <= 15.0, "completion time {t}");
    }
}

#[test]
fn bench_names_a_missing_models_directory_and_writes_nothing() {
    let dir = tempfile::tempdir().unwrap();
    let scenario = dir.path().join("tiny.toml");
    std::fs::write(&scenario, TINY).unwrap();
    let out = dir.path().join("report");
    let run = Command::new(env!("CARGO_BIN_EXE_microassist"))
        .args([
            "bench",
            "--quiet",
            "--models",
            "no-such-models",
            "--scenario",
        ])
        .arg(&scenario)
        .arg("--out")
        .arg(&out)
        .output()
        .unwrap();
    assert!(!run.status.success());
    let err = String::from_utf8_lossy(&run.stderr);
    assert!(err.contains("no-such-models"), "{err}");
    assert!(!out.exists());
}

/// `bench --model soft` runs every task on the soft oocyte model and the report says so (in
/// report.json's provenance and report.md), whatever the scenario's `cell.model`.
#[test]
fn bench_model_flag_runs_the_soft_model_and_the_report_names_it() {
    let dir = tempfile::tempdir().unwrap();
    let scenario = dir.path().join("tiny-soft.toml");
    let text = TINY
        .replace(r#"conditions = ["a", "c"]"#, r#"conditions = ["a"]"#)
        .replace(r#"operators = ["A", "E"]"#, r#"operators = ["A"]"#)
        .replace("time_limit_s = 15.0", "time_limit_s = 3.0")
        .replace("seed = 11", "seed = 11\nsensitivity = false");
    std::fs::write(&scenario, text).unwrap();
    let out = dir.path().join("report");
    let run = bench_with(&["--model", "soft"], &scenario, &out).unwrap();
    assert!(
        run.status.success(),
        "{}",
        String::from_utf8_lossy(&run.stderr)
    );
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("report.json")).unwrap()).unwrap();
    assert_eq!(json["provenance"]["oocyte_model"], "soft");
    let md = std::fs::read_to_string(out.join("report.md")).unwrap();
    assert!(md.contains("oocyte model `soft`"), "{md}");
}
