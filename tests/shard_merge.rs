//! `bench --shard i/N` and `merge` end to end on small seeded scenarios: the merged report equals
//! the unsharded one except its timing, and a shard set that is not one whole run is refused with
//! the reason, nothing written.

#![allow(clippy::unwrap_used, clippy::expect_used)] // test code: a failure is the test failing

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use serde_json::Value;

/// A scenario: `head` (name, seed, conditions, operators, …), two start heights once each,
/// 15 s, the paper's assistance, then `models` (the `[models]` table).
fn scenario(head: &str, models: &str) -> String {
    format!(
        "{head}\n[tasks]\ninitial_heights_um = [0.0, -150.0]\nheight_selection = \"each\"\n\
         repetitions = 1\ntime_limit_s = 15.0\n\n[cell]\ndiameter_mean_um = 134.59\n\
         diameter_sd_um = 0.0\n\n[assistance]\nd1_um = 60.0\nd2_um = 30.0\nbeta = 0.5\n\
         f_max_n = 0.8\nd3_um = 10.0\n\n[models]\n{models}\n"
    )
}

/// Two novices, (a)/(b)/(c); two synthetic model sets; sensitivity on: every part kind a merge
/// must put back (runs against K sets, sensitivity points, Fig. 8 and 10 data). The reference
/// operators ("The controller alone") are made by whole runs only, so they are off here: with
/// them the unsharded report has a section the merged one says was not run.
fn synthetic() -> String {
    scenario(
        "name = \"shard-synthetic\"\nseed = 11\nconditions = [\"a\", \"b\", \"c\"]\n\
         operators = [\"A\", \"E\"]\ncontroller_alone = false",
        "source = \"synthetic\"\ntraining_seeds = 2",
    )
}

/// Trained models (two demonstrations): each shard trains them itself, and the merge's model
/// check holds only if that training is deterministic.
fn trained() -> String {
    scenario(
        "name = \"shard-trained\"\nseed = 5\nconditions = [\"a\", \"c\"]\n\
         operators = [\"B\", \"F\"]\nsensitivity = false\ncontroller_alone = false",
        "source = \"train\"\ndemonstrations = 2\nsearch_trials = 0",
    )
}

fn microassist(args: &[&str], paths: &[&Path]) -> Output {
    let mut c = Command::new(env!("CARGO_BIN_EXE_microassist"));
    c.args(args);
    c.args(paths);
    c.output().unwrap()
}

fn ok(out: Output) -> Output {
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    out
}

fn bench(scenario: &Path, out: &Path, shard: Option<&str>, models: Option<&str>) -> Output {
    let mut args = vec!["bench", "--quiet"];
    if let Some(s) = shard {
        args.extend(["--shard", s]);
    }
    if let Some(m) = models {
        args.extend(["--models", m]);
    }
    let mut c = Command::new(env!("CARGO_BIN_EXE_microassist"));
    c.args(&args)
        .arg("--scenario")
        .arg(scenario)
        .arg("--out")
        .arg(out);
    c.output().unwrap()
}

fn merge(parts: &[PathBuf], out: &Path) -> Output {
    let mut c = Command::new(env!("CARGO_BIN_EXE_microassist"));
    c.arg("merge").args(parts).arg("--out").arg(out);
    c.output().unwrap()
}

fn report_without_timing(dir: &Path) -> Value {
    let mut v: Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("report.json")).unwrap()).unwrap();
    v.as_object_mut().unwrap().remove("timing").unwrap();
    v
}

/// Runs the scenario whole and in `n` shards; returns (whole, parts).
fn whole_and_shards(dir: &Path, name: &str, text: &str, n: u32) -> (PathBuf, Vec<PathBuf>) {
    let scenario = dir.join(format!("{name}.toml"));
    std::fs::write(&scenario, text).unwrap();
    let whole = dir.join(format!("{name}-whole"));
    ok(bench(&scenario, &whole, None, None));
    let parts: Vec<PathBuf> = (0..n)
        .map(|i| {
            let p = dir.join(format!("{name}-part{i}"));
            ok(bench(&scenario, &p, Some(&format!("{i}/{n}")), None));
            assert!(p.join("part.json").is_file() && p.join("tasks.csv").is_file());
            p
        })
        .collect();
    (whole, parts)
}

fn assert_same_report(whole: &Path, merged: &Path) {
    assert_eq!(
        report_without_timing(whole),
        report_without_timing(merged),
        "merged report.json differs from the unsharded one"
    );
    assert_eq!(
        std::fs::read_to_string(whole.join("tasks.csv")).unwrap(),
        std::fs::read_to_string(merged.join("tasks.csv")).unwrap(),
        "tasks.csv differs"
    );
    // report.md: the same but for the line with the timing.
    let md = |d: &Path| -> Vec<String> {
        std::fs::read_to_string(d.join("report.md"))
            .unwrap()
            .lines()
            .filter(|l| !l.contains(" s wall time"))
            .map(String::from)
            .collect()
    };
    assert_eq!(md(whole), md(merged), "report.md differs");
    for entry in std::fs::read_dir(whole).unwrap() {
        let name = entry.unwrap().file_name();
        if name.to_string_lossy().ends_with(".svg") {
            assert_eq!(
                std::fs::read(whole.join(&name)).unwrap(),
                std::fs::read(merged.join(&name)).unwrap(),
                "{name:?} differs"
            );
        }
    }
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

fn refused(parts: &[PathBuf], out: &Path, reason: &str) {
    let o = merge(parts, out);
    assert!(!o.status.success(), "merge should refuse ({reason})");
    let e = stderr(&o);
    assert!(e.contains(reason), "expected `{reason}` in: {e}");
    assert!(!out.exists(), "a refused merge wrote {}", out.display());
}

fn edit_part(from: &Path, to: &Path, edit: impl FnOnce(&mut Value)) {
    std::fs::create_dir(to).unwrap();
    let mut v: Value =
        serde_json::from_str(&std::fs::read_to_string(from.join("part.json")).unwrap()).unwrap();
    edit(&mut v);
    std::fs::write(to.join("part.json"), serde_json::to_string(&v).unwrap()).unwrap();
}

#[test]
fn merged_three_shards_equal_the_unsharded_run_and_bad_sets_are_refused() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let (whole, parts) = whole_and_shards(d, "synthetic", &synthetic(), 3);
    let merged = d.join("merged");
    // Any order of the parts.
    let shuffled = vec![parts[2].clone(), parts[0].clone(), parts[1].clone()];
    ok(merge(&shuffled, &merged));
    assert_same_report(&whole, &merged);

    // Never overwrite: the merged folder exists now.
    let o = merge(&parts, &merged);
    assert!(!o.status.success() && stderr(&o).contains("exists and is not empty"));

    let out = d.join("refused");
    // A shard missing, a shard twice.
    refused(&parts[..2], &out, "shard 2/3 is missing");
    refused(
        &[parts[0].clone(), parts[1].clone(), parts[1].clone()],
        &out,
        "shard 1/3 is given twice",
    );
    // A task's record missing, a record twice: named by their keys.
    let first_key = |v: &Value| {
        v["body"]["bench"]["planned"][0]
            .as_str()
            .unwrap()
            .to_string()
    };
    let p0: Value =
        serde_json::from_str(&std::fs::read_to_string(parts[0].join("part.json")).unwrap())
            .unwrap();
    let key = first_key(&p0);
    let lost = d.join("lost");
    edit_part(&parts[0], &lost, |v| {
        v["body"]["bench"]["tasks"]
            .as_array_mut()
            .unwrap()
            .remove(0);
    });
    refused(
        &[lost, parts[1].clone(), parts[2].clone()],
        &out,
        &format!("({key}) missing"),
    );
    let twice = d.join("twice");
    edit_part(&parts[0], &twice, |v| {
        let tasks = v["body"]["bench"]["tasks"].as_array_mut().unwrap();
        let r = tasks[0].clone();
        tasks.push(r);
    });
    refused(
        &[twice, parts[1].clone(), parts[2].clone()],
        &out,
        &format!("({key}) twice"),
    );
    // Another build, another version, another part format.
    let build = d.join("build");
    edit_part(&parts[0], &build, |v| {
        v["provenance"]["build_sha256"] = "0".repeat(64).into();
    });
    refused(
        &[build, parts[1].clone(), parts[2].clone()],
        &out,
        "from another build",
    );
    let version = d.join("version");
    edit_part(&parts[1], &version, |v| {
        v["provenance"]["microassist_version"] = "0.0.1".into();
    });
    refused(
        &[parts[0].clone(), version, parts[2].clone()],
        &out,
        "was made by microassist 0.0.1",
    );
    let format = d.join("format");
    edit_part(&parts[2], &format, |v| v["format_version"] = 999.into());
    refused(
        &[parts[0].clone(), parts[1].clone(), format],
        &out,
        "a part from another version",
    );
    // Another oocyte model (`bench --model soft` on one shard).
    let soft = d.join("soft");
    edit_part(&parts[1], &soft, |v| {
        v["provenance"]["oocyte_model"] = "soft".into()
    });
    refused(
        &[parts[0].clone(), soft, parts[2].clone()],
        &out,
        "ran the soft oocyte model",
    );
    // Another scenario: the same file with another seed.
    let other = d.join("other.toml");
    std::fs::write(&other, synthetic().replace("seed = 11", "seed = 12")).unwrap();
    let foreign = d.join("foreign");
    ok(bench(&other, &foreign, Some("2/3"), None));
    refused(
        &[parts[0].clone(), parts[1].clone(), foreign],
        &out,
        "is of another scenario",
    );
    // Another shard count.
    let scenario = d.join("synthetic.toml");
    let half = d.join("half");
    ok(bench(&scenario, &half, Some("1/2"), None));
    refused(
        &[parts[0].clone(), parts[1].clone(), half],
        &out,
        "one run has one shard count",
    );
}

#[test]
fn shards_train_the_same_models_and_merge_with_them() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let (whole, parts) = whole_and_shards(d, "trained", &trained(), 2);
    let merged = d.join("merged");
    ok(merge(&parts, &merged));
    assert_same_report(&whole, &merged);
    // The figures' shard's trained models come along (bench --models R/models works).
    for f in ["gmm.json", "lstm.json", "lstm_absolute.json"] {
        assert_eq!(
            std::fs::read(whole.join("models").join(f)).unwrap(),
            std::fs::read(merged.join("models").join(f)).unwrap(),
            "{f}"
        );
    }
    // A shard run with other models than the rest is refused.
    let synthetic = d.join("synthetic-models");
    let owner_free = parts
        .iter()
        .position(|p| !p.join("models").exists())
        .unwrap();
    ok(bench(
        &d.join("trained.toml"),
        &synthetic,
        Some(&format!("{owner_free}/2")),
        Some("synthetic"),
    ));
    let mut mixed = parts.clone();
    mixed[owner_free] = synthetic;
    refused(&mixed, &d.join("refused"), "ran other models than");
    let help = ok(microassist(&["merge", "--help"], &[]));
    assert!(String::from_utf8_lossy(&help.stdout).contains("--out"));
}
