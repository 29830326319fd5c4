//! The report writer on small synthetic records. THESE ARE TEST DATA, made up by `synthetic_tasks`
//! below to exercise the writer; they are not simulation results.

// Test helpers may unwrap: a failure is the test failing.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::collections::BTreeMap;
use std::path::Path;

use microassist::report::{
    BenchData, Figures, GmmFigure, Metric, Provenance, Rollout, SensitivityRun, TaskRecord, Timing,
    Trajectory, read_tasks_csv, summarise, write_report,
};
use microassist::scenario::Condition;
use microassist_envs::TaskMetrics;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde_json::Value;

const OPERATORS: [&str; 3] = ["A", "B", "E"];

/// Made-up records: (c) faster and with fewer collisions than (a) and (b) by construction, so
/// the tests can check that the writer reports orderings and significance the right way round.
fn synthetic_tasks(seed: u64, c_time_s: f64) -> Vec<TaskRecord> {
    synthetic_runs(
        seed,
        &[
            (Condition::A, 40.0, 0.20, None),
            (Condition::B, 50.0, 0.15, None),
            (Condition::C, c_time_s, 0.03, None),
        ],
    )
}

/// Made-up records of several model sets: (a) once without a training seed; (b) and (c) once per
/// entry of `c_time_by_seed` (training seed, (c)'s base time), the same planned tasks each time.
fn seeded_tasks(seed: u64, c_time_by_seed: &[(u64, f64)]) -> Vec<TaskRecord> {
    let mut arms = vec![(Condition::A, 40.0, 0.20, None)];
    for &(ts, c_time) in c_time_by_seed {
        arms.push((Condition::B, 50.0, 0.15, Some(ts)));
        arms.push((Condition::C, c_time, 0.03, Some(ts)));
    }
    synthetic_runs(seed, &arms)
}

/// Six tasks per operator for each arm (condition, base time s, collision rate, training seed).
fn synthetic_runs(seed: u64, arms: &[(Condition, f64, f64, Option<u64>)]) -> Vec<TaskRecord> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut out = Vec::new();
    for &(condition, base_time, pc, training_seed) in arms {
        for (o, operator) in OPERATORS.iter().enumerate() {
            for r in 0..6u64 {
                let attempts = rng.random_range(4..10u32);
                let collisions = ((pc * attempts as f64) + rng.random_range(-0.6..0.6))
                    .round()
                    .clamp(0.0, attempts as f64) as u32;
                let successes = rng.random_range(0..=(attempts - collisions));
                let misses = attempts - collisions - successes;
                let time = base_time * (1.0 + 0.15 * o as f64) + rng.random_range(-5.0..5.0);
                out.push(TaskRecord {
                    condition,
                    operator: operator.to_string(),
                    initial_height_um: [0.0, 150.0, -150.0, 300.0, -300.0][(r % 5) as usize],
                    seed: 1000 + r,
                    cell_diameter_um: 134.59,
                    training_seed,
                    metrics: TaskMetrics {
                        completion_time_s: time.min(120.0),
                        completed: time < 120.0,
                        attempts,
                        successes,
                        collisions,
                        misses,
                        contact_attempts: attempts - misses,
                        collision_rate: collisions as f64 / attempts as f64,
                        success_rate: successes as f64 / attempts as f64,
                        path_length_um: rng.random_range(500.0..2000.0),
                        peak_indentation_um: rng.random_range(0.0..8.0),
                        mean_force_n: if condition == Condition::A { 0.0 } else { 0.2 },
                        peak_force_n: if condition == Condition::A { 0.0 } else { 0.8 },
                        workload_proxy: rng.random_range(0.0..1.0),
                        ..TaskMetrics::default()
                    },
                });
            }
        }
    }
    out
}

fn synthetic_figures() -> Figures {
    // A made-up stroke: approach the cell top from 150 µm above, then stroke along y.
    let stroke = |dz: f64| -> Vec<[f64; 3]> {
        (0..100)
            .map(|i| {
                let s = i as f64 / 99.0;
                [
                    20.0 * (1.0 - s),
                    -40.0 + 80.0 * s,
                    150.0 * (1.0 - s).powi(2) + dz,
                ]
            })
            .collect()
    };
    Figures {
        trajectories: vec![
            Trajectory {
                label: "expert (a) [test data]".into(),
                condition: None,
                cell_diameter_um: 134.59,
                points_um: stroke(0.0),
            },
            Trajectory {
                label: "novice A (c) [test data]".into(),
                condition: Some(Condition::C),
                cell_diameter_um: 130.0,
                points_um: stroke(5.0),
            },
        ],
        gmm: Some(GmmFigure {
            samples_um: stroke(0.0),
            means_um: stroke(0.0).into_iter().step_by(10).collect(),
            standardisation_mean: [10.0, 0.0, 50.0],
            standardisation_std: [6.0, 23.0, 45.0],
        }),
        lstm_rollout: Some(Rollout {
            t_s: (0..250).map(|i| i as f64 * 0.04).collect(),
            tip_um: (0..250).map(|i| [0.0, i as f64 * 0.3, -2.0]).collect(),
            roll_x_deg: (0..250).map(|i| i as f64 * 0.1).collect(),
            tip_contacts: 0,
            belly_contacts: 240,
        }),
    }
}

fn bench(tasks: Vec<TaskRecord>, figures: Figures) -> BenchData {
    BenchData {
        conditions: vec![Condition::A, Condition::B, Condition::C],
        operators: OPERATORS.iter().map(|s| s.to_string()).collect(),
        tasks,
        timing: Timing {
            episodes: 54,
            wall_s: 1.5,
            simulated_s: 2400.0,
        },
        provenance: Provenance {
            seed: 42,
            scenario: "test-data".into(),
            scenario_file: "scenarios/none.toml".into(),
            scenario_sha256: "00".repeat(32),
            assistance_sha256: "11".repeat(32),
            oocyte_model: Default::default(),
            version: "0.1.0-test".into(),
            models_sha256: BTreeMap::from([("gmm.json".to_string(), "ab".repeat(32))]),
            model_sets: Vec::new(),
            protocol: Default::default(),
        },
        figures,
        sensitivity: Vec::new(),
        controller_alone: None,
        precision: None,
    }
}

fn read(path: &Path) -> String {
    std::fs::read_to_string(path).unwrap()
}

#[test]
fn writes_every_file_with_the_issue_structure() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("R");
    let data = bench(synthetic_tasks(1, 25.0), synthetic_figures());
    let written = write_report(&out, &data).unwrap();
    let names: Vec<String> = written
        .iter()
        .map(|w| w.path.file_name().unwrap().to_string_lossy().to_string())
        .collect();
    for f in [
        "tasks.csv",
        "report.json",
        "report.md",
        "fig11_completion_time.svg",
        "fig11_collision_rate.svg",
        "fig11_success_rate.svg",
        "fig10_trajectories.svg",
        "fig6_gmm.svg",
        "fig8_lstm_rollout.svg",
    ] {
        assert!(names.iter().any(|n| n == f), "{f} not written: {names:?}");
        assert!(out.join(f).is_file());
    }

    let j: Value = serde_json::from_str(&read(&out.join("report.json"))).unwrap();
    for c in ["a", "b", "c"] {
        let cond = &j["conditions"][c];
        assert_eq!(cond["tasks"], 18, "{c}");
        assert!(cond["completed"].as_u64().unwrap() <= 18);
        for m in ["completion_time_s", "collision_rate", "success_rate"] {
            assert!(cond[m]["mean"].is_f64(), "{c}.{m}.mean");
            assert!(cond[m]["median"].is_f64(), "{c}.{m}.median");
            let per = cond[m]["per_operator"].as_object().unwrap();
            assert_eq!(per.len(), 3);
            // mean = mean of the operator means
            let mean: f64 = per.values().map(|v| v.as_f64().unwrap()).sum::<f64>() / 3.0;
            assert!((mean - cond[m]["mean"].as_f64().unwrap()).abs() < 1e-12);
        }
    }
    for m in ["completion_time_s", "collision_rate", "success_rate"] {
        for pair in ["a-b", "a-c", "b-c"] {
            let p = j["steel_dwass"][m][pair].as_f64().unwrap();
            assert!((0.0..=1.0).contains(&p), "{m} {pair}");
        }
    }
    // By construction (c) is much faster than (a) and (b): the test must say so.
    assert!(
        j["steel_dwass"]["completion_time_s"]["a-c"]
            .as_f64()
            .unwrap()
            < 0.01
    );
    assert_eq!(j["timing"]["episodes"], 54);
    assert_eq!(j["timing"]["wall_s"], 1.5);
    assert_eq!(j["timing"]["simulated_s"], 2400.0);
    assert_eq!(j["provenance"]["seed"], 42);
    assert_eq!(j["provenance"]["scenario"], "test-data");
    assert_eq!(j["provenance"]["version"], "0.1.0-test");
    assert_eq!(
        j["provenance"]["models_sha256"]["gmm.json"],
        "ab".repeat(32)
    );
    // To look at the test report: MICROASSIST_SAMPLE_REPORT=/tmp/sample cargo test --release
    // -p microassist --test report_writer (the folder must not exist or be empty).
    if let Ok(sample) = std::env::var("MICROASSIST_SAMPLE_REPORT") {
        write_report(Path::new(&sample), &data).unwrap();
    }
}

#[test]
fn tasks_csv_lets_anyone_redo_the_analysis() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("R");
    let data = bench(synthetic_tasks(2, 25.0), Figures::default());
    write_report(&out, &data).unwrap();
    let csv_path = out.join("tasks.csv");
    let mut rdr = csv::Reader::from_path(&csv_path).unwrap();
    let header: Vec<String> = rdr.headers().unwrap().iter().map(str::to_string).collect();
    // The columns tasks.csv has always had, in their order; columns may only be added (envs'
    // new TaskMetrics fields, the model set's training seed).
    let kept = [
        "condition",
        "operator",
        "initial_height_um",
        "seed",
        "cell_diameter_um",
        "completion_time_s",
        "completed",
        "attempts",
        "successes",
        "collisions",
        "misses",
        "collision_rate",
        "success_rate",
        "path_length_um",
        "peak_indentation_um",
        "mean_force_n",
        "peak_force_n",
        "workload_proxy",
    ];
    let mut rest = header.iter();
    for column in kept {
        assert!(
            rest.any(|h| h == column),
            "{column} missing or out of order: {header:?}"
        );
    }
    assert_eq!(
        &header[..4],
        &kept[..4],
        "the first columns stay where they were"
    );
    assert!(header.iter().any(|h| h == "training_seed"));
    let back = read_tasks_csv(std::fs::File::open(&csv_path).unwrap(), &csv_path).unwrap();
    // Bit-identical round trip of every record (floats are written shortest-round-trip).
    assert_eq!(back, data.tasks);
    // Redo the analysis from the CSV alone: the same report.json contents.
    let again = microassist::report::summarise(&bench(back, Figures::default())).unwrap();
    let first = microassist::report::summarise(&data).unwrap();
    assert_eq!(again, first);
}

#[test]
fn markdown_has_the_tables_the_paper_values_and_the_findings() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("R");
    // (c) slower than (b) here: the completion-time ordering then differs from the paper's.
    let data = bench(synthetic_tasks(3, 70.0), synthetic_figures());
    write_report(&out, &data).unwrap();
    let md = read(&out.join("report.md"));
    for needle in [
        "## Table I: task completion time",
        "## Table II: pipette–cell collision rate P_c",
        "## Table III: success rate of cell rotation P_s",
        "## Table IV: WWL in NASA-TLX — not simulated",
        "| participant | (a) sim | (a) paper | (b) sim | (b) paper | (c) sim | (c) paper |",
        "71.5 s",     // paper, participant A, (a)
        "2.28 %",     // paper, participant A, (c), Table II
        "**40.5 s**", // paper average (a)
        "## Steel–Dwass tests",
        "| completion_time_s | a-c |",
        "![Fig. 11 (i): task completion time](fig11_completion_time.svg)",
        "![Fig. 10: pipette trajectories](fig10_trajectories.svg)",
        "![Fig. 6: GMM means over the training data](fig6_gmm.svg)",
        "![Fig. 8: the LSTM alone driving the pipette](fig8_lstm_rollout.svg)",
        "Over 10.0 s of driving the cell rolled +24.9° at most (10.0 s after the handover) and \
         ended at +24.9°, with 0 tip-contact and 240 belly-contact steps; the training tests' \
         Fig. 8 criterion (at least 20° of roll, no tip contact) is met.",
        "differs from the paper's (c < a < b)",
    ] {
        assert!(md.contains(needle), "report.md lacks `{needle}`:\n{md}");
    }
    // Participant C is not among OPERATORS → no row; E is, with the paper's 27 s under (a).
    assert!(md.contains("| E |") && md.contains("27.0 s") && !md.contains("| C |"));

    // With (c) fastest the ordering of time matches the paper's.
    let out2 = dir.path().join("R2");
    write_report(&out2, &bench(synthetic_tasks(3, 25.0), Figures::default())).unwrap();
    let md2 = read(&out2.join("report.md"));
    assert!(
        md2.contains(
            "task completion time: the simulated ordering of the averages (c < a < b) matches"
        ),
        "{md2}"
    );
    assert!(md2.contains("Fig. 10 (trajectories) is not drawn"));
}

#[test]
fn figures_are_svg_with_text_and_marks() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("R");
    write_report(&out, &bench(synthetic_tasks(4, 25.0), synthetic_figures())).unwrap();
    for (f, marks) in [
        ("fig11_completion_time.svg", "<rect"),
        ("fig10_trajectories.svg", "<polyline"),
        ("fig6_gmm.svg", "<circle"),
        ("fig8_lstm_rollout.svg", "<polyline"),
    ] {
        let svg = read(&out.join(f));
        assert!(svg.starts_with("<svg"), "{f}");
        assert!(svg.trim_end().ends_with("</svg>"), "{f}");
        assert!(svg.contains("<text"), "{f} has no text");
        assert!(svg.contains(marks), "{f} has no {marks}");
    }
    let svg = read(&out.join("fig11_completion_time.svg"));
    for label in ["(a)", "(b)", "(c)"] {
        assert!(svg.contains(label), "box plot lacks the label {label}");
    }
}

#[test]
fn never_overwrites() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("R");
    std::fs::create_dir(&out).unwrap();
    std::fs::write(out.join("report.md"), "precious").unwrap();
    let e = write_report(&out, &bench(synthetic_tasks(5, 25.0), Figures::default())).unwrap_err();
    assert!(e.to_string().contains("not empty"), "{e}");
    assert_eq!(read(&out.join("report.md")), "precious");
    assert_eq!(std::fs::read_dir(&out).unwrap().count(), 1);
    // An existing empty folder is fine; running twice into it is not.
    let empty = dir.path().join("E");
    std::fs::create_dir(&empty).unwrap();
    write_report(&empty, &bench(synthetic_tasks(5, 25.0), Figures::default())).unwrap();
    assert!(write_report(&empty, &bench(synthetic_tasks(5, 25.0), Figures::default())).is_err());
}

/// Fig. 8's caption says when the rollout misses the criterion: a tip contact, or too little roll.
#[test]
fn fig8_caption_reports_a_missed_criterion() {
    let caption = |tip: usize, scale: f64| {
        let dir = tempfile::tempdir().unwrap();
        let out = dir.path().join("R");
        let mut figures = synthetic_figures();
        if let Some(r) = figures.lstm_rollout.as_mut() {
            r.tip_contacts = tip;
            r.roll_x_deg.iter_mut().for_each(|v| *v *= scale);
        }
        write_report(&out, &bench(synthetic_tasks(3, 25.0), figures)).unwrap();
        let md = std::fs::read_to_string(out.join("report.md")).unwrap();
        md.lines()
            .find(|l| l.starts_with("Fig. 8:"))
            .unwrap()
            .to_owned()
    };
    assert!(caption(0, 1.0).ends_with("is met."));
    let tip = caption(3, 1.0);
    assert!(
        tip.contains("with 3 tip-contact") && tip.ends_with("is **not met**."),
        "{tip}"
    );
    // −0.7 × 24.9° = −17.4°: the sign is kept, the size misses 20°.
    let small = caption(0, -0.7);
    assert!(
        small.contains("rolled -17.4° at most") && small.ends_with("is **not met**."),
        "{small}"
    );
}

#[test]
fn bad_figure_data_is_refused_before_anything_is_written() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("R");
    let mut figures = synthetic_figures();
    if let Some(r) = figures.lstm_rollout.as_mut() {
        r.roll_x_deg.pop();
    }
    let e = write_report(&out, &bench(synthetic_tasks(6, 25.0), figures)).unwrap_err();
    assert!(e.to_string().contains("fig8_lstm_rollout.svg"), "{e}");
    assert!(!out.exists());
}

/// tasks.csv's metric columns are exactly envs' `TaskMetrics` fields (as `episode --json` prints
/// them, whatever fields it has), and `TaskRecord::new` carries each one.
#[test]
fn record_columns_are_envs_task_metrics_names() {
    let m = TaskMetrics {
        completion_time_s: 31.5,
        completed: true,
        attempts: 7,
        successes: 4,
        collisions: 2,
        misses: 1,
        collision_rate: 2.0 / 7.0,
        success_rate: 4.0 / 7.0,
        path_length_um: 812.0,
        peak_indentation_um: 3.5,
        mean_force_n: 1e-6,
        peak_force_n: 4e-6,
        workload_proxy: 12.0,
        ..TaskMetrics::default()
    };
    let scenario = microassist::scenario::Scenario::from_toml_str(
        include_str!("../scenarios/ci-regression.toml"),
        "ci-regression.toml",
    )
    .unwrap();
    let planned = &scenario.tasks()[3];
    let r = TaskRecord::new(planned, &m);
    let metrics = serde_json::to_value(&m).unwrap();
    let record = serde_json::to_value(&r).unwrap();
    for (k, v) in metrics.as_object().unwrap() {
        assert_eq!(&record[k.as_str()], v, "{k}");
    }
    assert_eq!(record["seed"], planned.seed);
    assert_eq!(record["operator"], planned.operator.as_str());
    assert_eq!(record["condition"], planned.condition.name());
    assert_eq!(record["initial_height_um"], planned.initial_height_um);
    assert_eq!(record["training_seed"], Value::Null);

    // In tasks.csv: the setup columns, then every TaskMetrics field in its order.
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("R");
    let mut data = bench(synthetic_tasks(7, 25.0), Figures::default());
    data.tasks[0].metrics = m.clone();
    write_report(&out, &data).unwrap();
    let mut rdr = csv::Reader::from_path(out.join("tasks.csv")).unwrap();
    let header: Vec<String> = rdr.headers().unwrap().iter().map(str::to_string).collect();
    let metric_columns: Vec<&str> = header[6..].iter().map(String::as_str).collect();
    let mut field_order = Vec::new();
    // serde_json's Map sorts keys, so the field order comes from the serialised text.
    let text = serde_json::to_string(&m).unwrap();
    for (k, _) in metrics.as_object().unwrap() {
        field_order.push((text.find(&format!("\"{k}\":")).unwrap(), k.as_str()));
    }
    field_order.sort();
    let fields: Vec<&str> = field_order.into_iter().map(|(_, k)| k).collect();
    assert_eq!(metric_columns, fields);
    let row = rdr.records().next().unwrap().unwrap();
    assert_eq!(
        &row[header.iter().position(|h| h == "peak_force_n").unwrap()],
        "4e-6"
    );
}

/// With K model sets report.json has, for every condition and metric, the mean, its interval and
/// one result per training seed; the model-free (a) has the same values under every seed; the
/// tests run per seed; report.md shows the intervals and the per-seed table.
#[test]
fn report_json_has_per_seed_results_and_intervals_for_every_metric() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("R");
    let data = bench(
        seeded_tasks(11, &[(7, 25.0), (8, 27.0), (9, 24.0)]),
        Figures::default(),
    );
    write_report(&out, &data).unwrap();
    let j: Value = serde_json::from_str(&read(&out.join("report.json"))).unwrap();
    assert_eq!(j["schema_version"], 2);
    assert_eq!(j["training_seeds"], serde_json::json!([7, 8, 9]));
    for c in ["a", "b", "c"] {
        let cond = &j["conditions"][c];
        assert_eq!(cond["tasks"], 18, "{c}: planned tasks");
        assert_eq!(cond["runs"], if c == "a" { 18 } else { 54 }, "{c}: runs");
        for m in Metric::ALL {
            let s = &cond[m.key()];
            let (mean, low, high) = (
                s["mean"].as_f64().unwrap(),
                s["ci95"]["low"].as_f64().unwrap(),
                s["ci95"]["high"].as_f64().unwrap(),
            );
            assert!(low <= mean && mean <= high, "{c}.{m}: {low} {mean} {high}");
            let per_seed = s["per_seed"].as_object().unwrap();
            assert_eq!(per_seed.len(), 3, "{c}.{m}");
            let seed_means: Vec<f64> = per_seed
                .values()
                .map(|v| v["mean"].as_f64().unwrap())
                .collect();
            if c == "a" {
                assert!(seed_means.iter().all(|v| *v == seed_means[0]), "{c}.{m}");
            }
            // The mean over seeds of the per-seed means is the condition mean (balanced cells).
            let avg = seed_means.iter().sum::<f64>() / 3.0;
            assert!((avg - mean).abs() < 1e-9, "{c}.{m}: {avg} vs {mean}");
        }
    }
    // (c)'s time varies by model set, so its interval is wider than a point.
    let t = &j["conditions"]["c"]["completion_time_s"]["ci95"];
    assert!(t["high"].as_f64().unwrap() > t["low"].as_f64().unwrap());
    for seed in ["7", "8", "9"] {
        let p = j["steel_dwass_per_seed"][seed]["completion_time_s"]["a-c"]["p"]
            .as_f64()
            .unwrap();
        assert!(p < 0.01, "seed {seed}: {p}");
    }
    assert!(
        j["interval_method"]
            .as_str()
            .unwrap()
            .contains("3 training seeds")
    );

    let md = read(&out.join("report.md"));
    let c_time = &j["conditions"]["c"]["completion_time_s"];
    let shown = format!(
        "{:.1} s [{:.1}, {:.1}]",
        c_time["mean"].as_f64().unwrap(),
        c_time["ci95"]["low"].as_f64().unwrap(),
        c_time["ci95"]["high"].as_f64().unwrap()
    );
    for needle in [
        "## Results: means and 95 % intervals",
        "crossed (pigeonhole) bootstrap",
        "the 3 training seeds",
        shown.as_str(),
        "## Results per training seed",
        "| 8 | time |",
        "### Pooled (answers the paper's claims)",
        "### Per training seed",
        "| 9 | completion_time_s | a-c |",
        "strict majority of the 3 training seeds",
    ] {
        assert!(md.contains(needle), "report.md lacks `{needle}`:\n{md}");
    }
    // tasks.csv names the model set of every run.
    let back = read_tasks_csv(
        std::fs::File::open(out.join("tasks.csv")).unwrap(),
        &out.join("tasks.csv"),
    )
    .unwrap();
    assert_eq!(back, data.tasks);
}

/// One model set: the intervals are over operators only, and the report says so.
#[test]
fn one_training_seed_gives_intervals_over_operators_only() {
    let data = bench(seeded_tasks(12, &[(3, 25.0)]), Figures::default());
    let j = summarise(&data).unwrap();
    assert!(
        j.interval_method.contains("operators only"),
        "{}",
        j.interval_method
    );
    let dir = tempfile::tempdir().unwrap();
    write_report(&dir.path().join("R"), &data).unwrap();
    let md = read(&dir.path().join("R/report.md"));
    assert!(md.contains("over operators only (one model set"), "{md}");
}

/// The same data give the same intervals, bit for bit, and the same report.json text.
#[test]
fn intervals_are_deterministic() {
    let data = bench(
        seeded_tasks(13, &[(1, 25.0), (2, 30.0)]),
        Figures::default(),
    );
    let (x, y) = (summarise(&data).unwrap(), summarise(&data).unwrap());
    assert_eq!(x, y);
    let dir = tempfile::tempdir().unwrap();
    write_report(&dir.path().join("R1"), &data).unwrap();
    write_report(&dir.path().join("R2"), &data).unwrap();
    assert_eq!(
        read(&dir.path().join("R1/report.json")),
        read(&dir.path().join("R2/report.json"))
    );
    // Another condition's data do not move (c)'s interval: each has its own stream.
    let mut other = data.clone();
    for t in other
        .tasks
        .iter_mut()
        .filter(|t| t.condition == Condition::B)
    {
        t.metrics.completion_time_s += 3.0;
    }
    let z = summarise(&other).unwrap();
    let ci = |j: &microassist::report::ReportJson| {
        j.conditions["c"].metrics[&Metric::CompletionTime].ci95
    };
    assert_eq!(ci(&x), ci(&z));
}

/// report.md's misses table: the counts summed over the runs and the rates over contact attempts.
#[test]
fn markdown_has_the_misses_table() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("R");
    let data = bench(synthetic_tasks(14, 25.0), Figures::default());
    write_report(&out, &data).unwrap();
    let md = read(&out.join("report.md"));
    assert!(md.contains("## Misses and contact rates"), "{md}");
    let j: Value = serde_json::from_str(&read(&out.join("report.json"))).unwrap();
    for c in [Condition::A, Condition::B, Condition::C] {
        let runs: Vec<&TaskRecord> = data.tasks.iter().filter(|t| t.condition == c).collect();
        let sum =
            |f: fn(&TaskMetrics) -> u32| runs.iter().map(|t| u64::from(f(&t.metrics))).sum::<u64>();
        let (attempts, contacts, misses) = (
            sum(|m| m.attempts),
            sum(|m| m.contact_attempts),
            sum(|m| m.misses),
        );
        assert_eq!(attempts, contacts + misses);
        let counts = &j["conditions"][c.name()]["counts"];
        assert_eq!(counts["attempts"], attempts);
        assert_eq!(counts["contact_attempts"], contacts);
        assert_eq!(counts["misses"], misses);
        let row = format!("| ({c}) | {attempts} | {contacts} | {misses} | ");
        assert!(md.contains(&row), "no row `{row}`:\n{md}");
        // P_c over contact attempts is at least P_c over all attempts, task by task and so in mean.
        let s = &j["conditions"][c.name()];
        assert!(
            s["contact_collision_rate"]["mean"].as_f64().unwrap()
                >= s["collision_rate"]["mean"].as_f64().unwrap()
        );
    }
}

fn sensitivity_runs() -> Vec<SensitivityRun> {
    let mut runs = Vec::new();
    for (i, (value, c_time)) in [(0.5, 45.0), (1.0, 25.0), (2.0, 20.0)]
        .into_iter()
        .enumerate()
    {
        runs.push(SensitivityRun {
            parameter: "force_following_gain".into(),
            unit: String::new(),
            source: "test data".into(),
            value,
            is_default: value == 1.0,
            tasks: synthetic_tasks(20 + i as u64, c_time),
        });
    }
    for (i, value) in [100.0, 250.0].into_iter().enumerate() {
        runs.push(SensitivityRun {
            parameter: "haptic_hand_speed".into(),
            unit: "mm/s".into(),
            source: "test data".into(),
            value,
            is_default: value == 250.0,
            tasks: synthetic_tasks(30 + i as u64, 25.0),
        });
    }
    runs
}

/// The sensitivity section: a table per parameter with the paper's ordering marked, the figure,
/// the points in report.json; without runs report.md says the section was not run.
#[test]
fn sensitivity_section_has_its_table_and_figure() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("R");
    let mut data = bench(synthetic_tasks(15, 25.0), Figures::default());
    data.sensitivity = sensitivity_runs();
    let written = write_report(&out, &data).unwrap();
    assert!(
        written
            .iter()
            .any(|w| w.path.ends_with("fig_sensitivity.svg"))
    );
    let svg = read(&out.join("fig_sensitivity.svg"));
    assert!(svg.starts_with("<svg") && svg.contains("<polyline") && svg.contains("<text"));
    assert!(svg.contains("force_following_gain") && svg.contains("haptic_hand_speed (mm/s)"));
    let md = read(&out.join("report.md"));
    for needle in [
        "## Sensitivity to the parameters that act only under assistance",
        "### force_following_gain",
        "### haptic_hand_speed (mm/s)",
        "| **1** |",
        "![Sensitivity of time, P_c and P_s to each parameter](fig_sensitivity.svg)",
    ] {
        assert!(md.contains(needle), "report.md lacks `{needle}`:\n{md}");
    }
    let j: Value = serde_json::from_str(&read(&out.join("report.json"))).unwrap();
    let points = j["sensitivity"].as_array().unwrap();
    assert_eq!(points.len(), 5);
    // (c) at 45 s is slower than (a) at 40 s: the paper's time ordering (c < a < b) fails there and
    // holds at 20 s.
    let time_order = |v: f64| {
        points
            .iter()
            .find(|p| p["parameter"] == "force_following_gain" && p["value"] == v)
            .unwrap()["paper_ordering"]["completion_time_s"]
            .as_bool()
            .unwrap()
    };
    assert!(!time_order(0.5));
    assert!(time_order(2.0));
    let row = md
        .lines()
        .find(|l| l.starts_with("| 0.5 |"))
        .unwrap_or_else(|| panic!("no 0.5 row:\n{md}"));
    assert!(row.contains("✗"), "{row}");

    let none = dir.path().join("N");
    write_report(&none, &bench(synthetic_tasks(15, 25.0), Figures::default())).unwrap();
    let md = read(&none.join("report.md"));
    assert!(
        md.contains("The sensitivity runs were not run for this report"),
        "{md}"
    );
    assert!(!none.join("fig_sensitivity.svg").exists());
}

/// A claim that holds with one model set but not with the other is not reproduced, whatever the
/// pooled test says; holding with both (and pooled) it is.
#[test]
fn a_claim_holding_on_one_seed_only_is_not_reproduced() {
    let claim = |j: &Value| -> Value {
        j["claims"]
            .as_array()
            .unwrap()
            .iter()
            .find(|c| c["metric"] == "completion_time_s" && c["than"] == "a")
            .unwrap()
            .clone()
    };
    let dir = tempfile::tempdir().unwrap();
    // Seed 1: (c) at 20 s, far faster than (a)'s 40 s; seed 2: (c) at 40 s, no faster.
    let split = dir.path().join("S");
    write_report(
        &split,
        &bench(
            seeded_tasks(16, &[(1, 20.0), (2, 40.0)]),
            Figures::default(),
        ),
    )
    .unwrap();
    let j: Value = serde_json::from_str(&read(&split.join("report.json"))).unwrap();
    let c = claim(&j);
    assert_eq!(c["per_seed"]["1"]["holds"], true, "{c}");
    assert_eq!(c["per_seed"]["2"]["holds"], false, "{c}");
    assert_eq!(c["seeds_holding"], 1);
    assert_eq!(c["reproduced"], false, "{c}");
    let md = read(&split.join("report.md"));
    let row = md
        .lines()
        .find(|l| {
            l.starts_with("| (c) significantly reduced the task completion time compared to (a)")
        })
        .unwrap();
    assert!(
        row.contains("1/2 (1: yes, 2: no)") && row.ends_with("| **no** |"),
        "{row}"
    );

    // Both model sets fast: reproduced.
    let both = dir.path().join("B");
    write_report(
        &both,
        &bench(
            seeded_tasks(16, &[(1, 20.0), (2, 21.0)]),
            Figures::default(),
        ),
    )
    .unwrap();
    let j: Value = serde_json::from_str(&read(&both.join("report.json"))).unwrap();
    let c = claim(&j);
    assert_eq!(c["seeds_holding"], 2, "{c}");
    assert_eq!(c["pooled"]["holds"], true, "{c}");
    assert_eq!(c["reproduced"], true, "{c}");
}

/// Records that do not name their model sets consistently are refused.
#[test]
fn inconsistent_model_sets_are_refused() {
    let mut tasks = seeded_tasks(17, &[(1, 25.0), (2, 25.0)]);
    // (c) loses its seed-2 runs of operator B.
    tasks.retain(|t| {
        !(t.condition == Condition::C && t.training_seed == Some(2) && t.operator == "B")
    });
    let e = summarise(&bench(tasks, Figures::default())).unwrap_err();
    assert!(
        e.to_string()
            .contains("operator `B` has no task against the model set of training seed 2"),
        "{e}"
    );
    let mut tasks = seeded_tasks(17, &[(1, 25.0)]);
    tasks[40].training_seed = None;
    let e = summarise(&bench(tasks, Figures::default())).unwrap_err();
    assert!(
        e.to_string()
            .contains("mixes records with and without a training seed"),
        "{e}"
    );
}
