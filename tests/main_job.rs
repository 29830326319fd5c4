//! The main job end to end: `microassist` with no arguments (what `cargo run --release` runs) in
//! a folder that already holds an earlier output. It must record demonstrations, train, bench the
//! embedded `scenarios/paper.toml` and write the whole report into the next fresh
//! `microassist-out-N` (tables, figures 6/8/10/11, the rerun recording, the demonstrations and
//! the trained models with their training report), printing that folder, and leave the earlier
//! output untouched. Its report carries every metric per training seed and with its interval, the
//! misses and the sensitivity section.
#![allow(clippy::unwrap_used, clippy::expect_used)] // test code

use std::process::Command;

#[test]
fn the_main_job_writes_a_full_report_into_a_fresh_folder_and_overwrites_nothing() {
    let dir = tempfile::tempdir().unwrap();
    let earlier = dir.path().join("microassist-out-1");
    std::fs::create_dir(&earlier).unwrap();
    std::fs::write(earlier.join("report.md"), "an earlier run\n").unwrap();

    let o = Command::new(env!("CARGO_BIN_EXE_microassist"))
        .current_dir(dir.path())
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "main job failed:\n{stderr}");
    let stdout = String::from_utf8(o.stdout).unwrap();
    assert_eq!(
        stdout.lines().last(),
        Some("microassist-out-2"),
        "prints the fresh folder last"
    );
    assert_eq!(
        std::fs::read_to_string(earlier.join("report.md")).unwrap(),
        "an earlier run\n",
        "the earlier output is untouched"
    );

    let out = dir.path().join("microassist-out-2");
    for f in [
        "report.md",
        "report.json",
        "tasks.csv",
        "fig11_completion_time.svg",
        "fig11_collision_rate.svg",
        "fig11_success_rate.svg",
        "fig10_trajectories.svg",
        "fig6_gmm.svg",
        "fig8_lstm_rollout.svg",
        "recording.rrd",
        "models/gmm.json",
        "models/lstm.json",
        "models/lstm_absolute.json",
        "models/training-report.json",
        "models-5/gmm.json",
        "demos/demo_000.csv",
        "demos/demo_000.json",
        "fig_sensitivity.svg",
    ] {
        assert!(out.join(f).is_file(), "{f} missing from {}", out.display());
    }
    // the demonstrations the models were trained on load back as a dataset; paper.toml records
    // until the paper's data lengths (2000 GMM samples, 1470 + 630 LSTM samples) and fits the
    // GMM on the first 2000
    let demos = microassist_training::dataset::load_dir(&out.join("demos")).unwrap();
    let samples: usize = demos.iter().map(|d| d.len()).sum();
    assert!(
        demos.len() >= 6 && samples >= 2100,
        "{} demos, {samples} samples",
        demos.len()
    );
    let last = demos.last().map_or(0, |d| d.len());
    assert!(
        samples - last < 2100,
        "recording stopped once the lengths were reached"
    );
    let training: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(out.join("models/training-report.json")).unwrap(),
    )
    .unwrap();
    assert_eq!(training["gmm"]["samples"], 2000);
    // the paper's protocol: six novices × three conditions × five tasks, then rounds of five more
    // paired tasks until the precision targets are met or the cap (20) is reached; the (b) and
    // (c) tasks run once against each of the scenario's five model sets, the (a) tasks once
    let report: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("report.json")).unwrap()).unwrap();
    let precision = &report["precision"];
    let per = precision["tasks_per_operator"].as_u64().unwrap();
    let rounds = precision["rounds"].as_u64().unwrap();
    assert_eq!(per, (5 + 5 * (rounds - 1)).min(20), "{precision}");
    let met = precision["met"].as_bool().unwrap();
    assert!(
        met || per == 20,
        "stops at the target or the cap: {precision}"
    );
    assert_eq!(
        precision["unmet"].as_array().unwrap().is_empty(),
        met,
        "{precision}"
    );
    let per = per as usize;
    let rows = std::fs::read_to_string(out.join("tasks.csv"))
        .unwrap()
        .lines()
        .count();
    assert_eq!(
        rows,
        1 + 6 * per + 2 * 6 * per * 5,
        "header + one row per run"
    );
    assert_eq!(report["provenance"]["scenario"], "paper");
    let protocol = &report["provenance"]["protocol"];
    assert_eq!(protocol["start_reading"], "cell_top");
    assert_eq!(protocol["demonstrations"]["start"], "beside_cell");
    assert_eq!(protocol["demonstrations"]["gmm_samples"], 2000);
    assert_eq!(protocol["demonstrations"]["count"], serde_json::Value::Null);
    // the paired differences and the variance split
    for d in ["b-a", "c-a", "c-b"] {
        for m in ["collision_rate", "success_rate", "completion_time_s"] {
            let v = &report["paired"]["differences"][d][m];
            assert_eq!(v["tasks"], 6 * per, "{d} {m}");
            assert_eq!(v["model_sets"], 5, "{d} {m}");
            let (low, high) = (
                v["ci95"]["low"].as_f64().unwrap(),
                v["ci95"]["high"].as_f64().unwrap(),
            );
            let mean = v["mean"].as_f64().unwrap();
            assert!(low <= mean && mean <= high, "{d} {m}: {v}");
            assert!(report["variance"]["differences"][d][m]["components"].is_array());
        }
    }
    for c in ["a", "b", "c"] {
        assert_eq!(report["conditions"][c]["tasks"], 6 * per, "condition {c}");
        let rate = report["conditions"][c]["collision_rate"]["mean"]
            .as_f64()
            .unwrap();
        assert!((0.0..=1.0).contains(&rate), "condition {c}: {rate}");
    }
    let hashes = report["provenance"]["models_sha256"].as_object().unwrap();
    assert_eq!(hashes.len(), 3);
    // the report's hashes are the ones the kept model files record (and are checked against
    // when they load)
    for (file, hash) in hashes {
        let stored: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(out.join("models").join(file)).unwrap())
                .unwrap();
        assert_eq!(&stored["sha256"], hash, "{file}");
    }
    per_seed_results_and_intervals(
        &report,
        &std::fs::read_to_string(out.join("report.md")).unwrap(),
    );
}

/// Five model sets, each metric of each condition as mean, 95 % interval and per-seed means in
/// `report.json`, and the same in `report.md`.
fn per_seed_results_and_intervals(report: &serde_json::Value, md: &str) {
    let seeds: Vec<String> = report["training_seeds"]
        .as_array()
        .unwrap()
        .iter()
        .map(|s| s.as_u64().unwrap().to_string())
        .collect();
    assert_eq!(seeds.len(), 5, "paper.toml trains five model sets");
    let sets = report["provenance"]["model_sets"].as_array().unwrap();
    assert_eq!(sets.len(), 5);
    let gmm_hashes: std::collections::BTreeSet<&str> = sets
        .iter()
        .map(|s| s["models_sha256"]["gmm.json"].as_str().unwrap())
        .collect();
    assert_eq!(gmm_hashes.len(), 5, "five different GMMs");
    for c in ["a", "b", "c"] {
        for m in microassist::report::Metric::ALL {
            let s = &report["conditions"][c][m.key()];
            let mean = s["mean"].as_f64().unwrap();
            let (low, high) = (
                s["ci95"]["low"].as_f64().unwrap(),
                s["ci95"]["high"].as_f64().unwrap(),
            );
            assert!(
                low <= mean && mean <= high,
                "{c}.{}: {low} {mean} {high}",
                m.key()
            );
            let per_seed = s["per_seed"].as_object().unwrap();
            let keys: Vec<&String> = per_seed.keys().collect();
            assert_eq!(keys.len(), 5, "{c}.{}", m.key());
            for seed in &seeds {
                assert!(
                    per_seed[seed]["mean"].is_f64(),
                    "{c}.{} seed {seed}",
                    m.key()
                );
            }
        }
    }
    for section in [
        "## Results: means and 95 % intervals",
        "## Results per training seed",
        "## Misses and contact rates",
        "## Sensitivity to the parameters that act only under assistance",
        "(fig_sensitivity.svg)",
        "## The controller alone",
        "## Results per start height (novices)",
        "Protocol: start heights read from the cell top",
        "## Paired differences between conditions",
        "### Precision targets",
        "## Where the variance comes from",
        "| paper's claim | paired difference [95 % CI] | sign-flip p | holds (paired) |",
    ] {
        assert!(md.contains(section), "report.md lacks {section:?}");
    }
    for seed in &seeds {
        assert!(
            md.contains(&format!("| {seed} | time |")),
            "report.md: seed {seed}"
        );
    }
    // per start height, the novices' and the reference operators' means carry their intervals;
    // the controller alone has the cell-aware c_safe beside the paper's (c)
    for c in ["a", "b", "c"] {
        for h in ["0", "150", "-150", "300", "-300"] {
            let cell = &report["per_start"][c][h];
            let i = &cell["intervals"]["collision_rate"];
            let (low, high) = (i["low"].as_f64().unwrap(), i["high"].as_f64().unwrap());
            let mean = cell["collision_rate"].as_f64().unwrap();
            assert!(low <= mean && mean <= high, "per_start {c} {h}: {cell}");
        }
    }
    for c in ["b", "c", "c_safe"] {
        let cell = &report["controller_alone"]["results"]["ideal_follower"][c]["-150"];
        assert_eq!(cell["runs"], 5, "{c}: one run per model set");
        assert!(
            cell["intervals"]["collision_rate"]["low"].is_f64(),
            "{c}: {cell}"
        );
    }
    // the results table: every cell of a simulated condition has its interval
    let time_row = md
        .lines()
        .find(|l| l.starts_with("| task completion time |"))
        .unwrap();
    assert_eq!(time_row.matches(" s [").count(), 3, "{time_row}");
}
