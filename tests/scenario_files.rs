//! Scenario files: every committed scenario loads and plans as documented; every refusal names the
//! file, the line and the key.

// Test helpers may unwrap: a failure is the test failing.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

use microassist::scenario::{
    Condition, HeightSelection, ModelSource, Scenario, ScenarioError, TASK_SEED_DOMAIN, derive_seed,
};

fn scenarios_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("scenarios")
}

fn load(name: &str) -> Scenario {
    Scenario::load(&scenarios_dir().join(name)).unwrap()
}

/// Every `scenarios/*.toml` is a scenario and loads (the operator profiles are envs' own file).
#[test]
fn every_committed_scenario_loads() {
    let mut loaded = Vec::new();
    for entry in std::fs::read_dir(scenarios_dir()).unwrap() {
        let path = entry.unwrap().path();
        let name = path.file_name().unwrap().to_string_lossy().to_string();
        if path.extension().is_some_and(|e| e == "toml") {
            let s = Scenario::load(&path).unwrap_or_else(|e| panic!("{e}"));
            assert!(!s.tasks().is_empty(), "{name} plans no task");
            loaded.push(name);
        }
    }
    loaded.sort();
    for required in ["ci-regression.toml", "paper-full.toml", "paper.toml"] {
        assert!(
            loaded.iter().any(|n| n == required),
            "{required} missing: {loaded:?}"
        );
    }
}

#[test]
fn paper_scenario_is_the_papers_protocol() {
    let s = load("paper.toml");
    assert_eq!(
        s.spec.conditions,
        [Condition::A, Condition::B, Condition::C]
    );
    assert_eq!(s.spec.operators, ["A", "B", "C", "D", "E", "F"]);
    assert_eq!(
        s.spec.tasks.initial_heights_um,
        [0.0, 150.0, -150.0, 300.0, -300.0]
    );
    assert_eq!(s.spec.tasks.height_selection, HeightSelection::Random);
    let a = &s.spec.assistance;
    assert_eq!(
        (a.d1_um, a.d2_um, a.beta, a.f_max_n, a.d3_um),
        (60.0, 30.0, 0.5, 0.8, 10.0)
    );
    assert_eq!(
        (s.spec.cell.diameter_mean_um, s.spec.cell.diameter_sd_um),
        (134.59, 11.87)
    );
    let tasks = s.tasks();
    assert_eq!(tasks.len(), 90);
    let mut per: BTreeMap<(Condition, String), usize> = BTreeMap::new();
    for t in &tasks {
        *per.entry((t.condition, t.operator.clone())).or_default() += 1;
        assert!(
            s.spec
                .tasks
                .initial_heights_um
                .contains(&t.initial_height_um)
        );
        let (m, sd) = (134.59, 11.87);
        assert!((t.cell_diameter_um - m).abs() <= 3.0 * sd + 1e-9);
        assert_eq!(t.time_limit_s, 120.0);
    }
    assert_eq!(per.len(), 18);
    assert!(per.values().all(|&n| n == 5));
    assert!(matches!(
        s.model_source(),
        ModelSource::Train {
            search_trials: 0,
            ..
        }
    ));
}

#[test]
fn paper_full_runs_every_height_five_times() {
    let s = load("paper-full.toml");
    let tasks = s.tasks();
    assert_eq!(tasks.len(), 450);
    let mut per: BTreeMap<(Condition, String, i64), usize> = BTreeMap::new();
    for t in &tasks {
        *per.entry((t.condition, t.operator.clone(), t.initial_height_um as i64))
            .or_default() += 1;
    }
    assert_eq!(per.len(), 3 * 6 * 5);
    assert!(per.values().all(|&n| n == 5));
}

#[test]
fn ci_regression_is_small_with_fixed_seeds() {
    let s = load("ci-regression.toml");
    let tasks = s.tasks();
    assert_eq!(tasks.len(), 180);
    assert!(tasks.iter().all(|t| t.cell_diameter_um == 134.59));
    // Fixed seeds: the documented derivation, recomputed in Python (hashlib.sha256 of
    // "microassist/task-seed/v1/7/A/*/0", first 8 bytes little-endian).
    assert_eq!(tasks[0].operator, "A");
    assert_eq!(tasks[0].seed, 9_887_384_752_337_918_716);
}

#[test]
fn seeds_follow_the_documented_derivation() {
    let s = load("paper.toml");
    let tasks = s.tasks();
    // Python: hashlib.sha256(b"microassist/task-seed/v1/20240611/A/*/0").digest()[:8], little-endian.
    assert_eq!(tasks[0].seed, 13_185_044_819_407_361_998);
    let f4 = tasks
        .iter()
        .find(|t| t.operator == "F" && t.slot == 4)
        .unwrap();
    assert_eq!(f4.seed, 8_823_094_108_335_715_033);
    for t in &tasks {
        let key = format!("20240611/{}/*/{}", t.operator, t.slot);
        assert_eq!(t.seed, derive_seed(TASK_SEED_DOMAIN, &key));
    }
}

#[test]
fn paired_conditions_share_episodes_and_unpaired_do_not() {
    let s = load("paper.toml");
    let tasks = s.tasks();
    let key = |t: &microassist::scenario::PlannedTask| {
        (
            t.operator.clone(),
            t.slot,
            t.seed,
            t.initial_height_um.to_bits(),
            t.cell_diameter_um.to_bits(),
        )
    };
    let by_cond =
        |c| -> BTreeSet<_> { tasks.iter().filter(|t| t.condition == c).map(key).collect() };
    assert_eq!(by_cond(Condition::A), by_cond(Condition::B));
    assert_eq!(by_cond(Condition::A), by_cond(Condition::C));
    // Seeds are distinct within a condition.
    let seeds: BTreeSet<u64> = tasks
        .iter()
        .filter(|t| t.condition == Condition::A)
        .map(|t| t.seed)
        .collect();
    assert_eq!(seeds.len(), 30);

    // Without paper.toml's `[precision]` table, which needs paired conditions.
    let text =
        without_precision(&std::fs::read_to_string(scenarios_dir().join("paper.toml")).unwrap());
    let unpaired = text.replace(
        "height_selection = \"random\"",
        "height_selection = \"random\"\npaired_conditions = false",
    );
    let u = Scenario::from_toml_str(&unpaired, "unpaired").unwrap();
    let ut = u.tasks();
    let a: BTreeSet<u64> = ut
        .iter()
        .filter(|t| t.condition == Condition::A)
        .map(|t| t.seed)
        .collect();
    let b: BTreeSet<u64> = ut
        .iter()
        .filter(|t| t.condition == Condition::B)
        .map(|t| t.seed)
        .collect();
    assert!(a.is_disjoint(&b));
}

/// `text` without its `[precision]` table (a fixed-size scenario).
fn without_precision(text: &str) -> String {
    let start = text
        .find("[precision]")
        .expect("paper.toml has [precision]");
    let end = start + text[start..].find("\n[").expect("a table follows") + 1;
    format!("{}{}", &text[..start], &text[end..])
}

#[test]
fn plan_is_deterministic_and_draws_follow_their_distributions() {
    let text =
        without_precision(&std::fs::read_to_string(scenarios_dir().join("paper.toml")).unwrap())
            .replace("repetitions = 5", "repetitions = 3000")
            .replace(
                "operators = [\"A\", \"B\", \"C\", \"D\", \"E\", \"F\"]",
                "operators = [\"A\"]",
            )
            .replace("conditions = [\"a\", \"b\", \"c\"]", "conditions = [\"a\"]");
    let s = Scenario::from_toml_str(&text, "big").unwrap();
    let tasks = s.tasks();
    assert_eq!(tasks, s.tasks());
    assert_eq!(tasks.len(), 3000);
    // Heights: uniform over five, 600 expected each, sd √(3000·0.2·0.8) ≈ 22; allow 5 sd.
    for h in [0.0, 150.0, -150.0, 300.0, -300.0] {
        let n = tasks.iter().filter(|t| t.initial_height_um == h).count();
        assert!((n as i64 - 600).abs() < 110, "height {h}: {n}");
    }
    // Diameter: normal(134.59, 11.87) truncated at ±3 sd (the truncation changes sd by < 1.5 %).
    let d: Vec<f64> = tasks.iter().map(|t| t.cell_diameter_um).collect();
    let mean = d.iter().sum::<f64>() / d.len() as f64;
    let sd = (d.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (d.len() - 1) as f64).sqrt();
    assert!(
        (mean - 134.59).abs() < 5.0 * 11.87 / (3000f64).sqrt(),
        "mean {mean}"
    );
    assert!((sd / 11.87 - 1.0).abs() < 0.08, "sd {sd}");
    assert!(d.iter().all(|x| (x - 134.59).abs() <= 3.0 * 11.87));
}

// ---- refusals: file, line and key ----

const VALID: &str = r#"name = "t"
seed = 1
conditions = ["a", "c"]
operators = ["A"]

[tasks]
initial_heights_um = [0.0, 150.0]
height_selection = "each"
repetitions = 1
time_limit_s = 120.0

[cell]
diameter_mean_um = 134.59
diameter_sd_um = 11.87

[assistance]
d1_um = 60.0
d2_um = 30.0
beta = 0.5
f_max_n = 0.8
d3_um = 10.0

[models]
source = "synthetic"
"#;

/// Writes `text` to a temporary file and loads it; returns (error, file path).
fn refuse(text: &str) -> (ScenarioError, PathBuf) {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("scenario-under-test.toml");
    std::fs::write(&path, text).unwrap();
    let e = Scenario::load(&path).expect_err("must be refused");
    (e, path)
}

fn assert_refused(text: &str, line: usize, key: &str, message_part: &str) {
    let (e, path) = refuse(text);
    let shown = e.to_string();
    assert!(
        shown.starts_with(&format!("{}:{line}:", path.display())),
        "expected {}:{line}: in `{shown}`",
        path.display()
    );
    assert_eq!(e.line(), Some(line), "{shown}");
    assert_eq!(e.key(), Some(key), "{shown}");
    assert!(shown.contains(&format!("`{key}`")), "{shown}");
    assert!(
        shown.contains(message_part),
        "`{message_part}` not in `{shown}`"
    );
}

#[test]
fn the_valid_base_loads() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("ok.toml");
    std::fs::write(&path, VALID).unwrap();
    let s = Scenario::load(&path).unwrap();
    assert_eq!(s.tasks().len(), 4);
    assert_eq!(s.spec.tasks.initial_offset_xy_um, [0.0, 0.0]);
    assert!(s.spec.tasks.paired_conditions);
}

#[test]
fn unknown_keys_are_refused() {
    assert_refused(
        &VALID.replace("seed = 1", "seed = 1\nsede = 2"),
        3,
        "sede",
        "unknown field",
    );
    assert_refused(
        &VALID.replace("repetitions = 1", "repetitions = 1\nrepetition = 2"),
        10,
        "tasks.repetition",
        "unknown field",
    );
    assert_refused(
        &VALID.replace("d3_um = 10.0", "d3_um = 10.0\nd4_um = 1.0"),
        22,
        "assistance.d4_um",
        "unknown field",
    );
    assert_refused(
        &format!("{VALID}\n[extra]\nx = 1\n"),
        26,
        "extra",
        "unknown field",
    );
}

#[test]
fn missing_keys_are_refused() {
    assert_refused(&VALID.replace("seed = 1\n", ""), 1, "seed", "missing field");
    assert_refused(
        &VALID.replace("diameter_sd_um = 11.87\n", ""),
        12,
        "cell.diameter_sd_um",
        "missing field",
    );
    assert_refused(
        &VALID.replace("beta = 0.5\n", ""),
        16,
        "assistance.beta",
        "missing field",
    );
    assert_refused(
        &VALID.replace("source = \"synthetic\"", "source = \"dir\""),
        23,
        "models.path",
        "needs `path`",
    );
}

/// The `[demos]` table and `tasks.start_reading`: the protocol's defaults (the paper's data
/// lengths, the expert beside the cell, heights from the cell top), their validation with the
/// file's line and key, and what the runner gets from them.
#[test]
fn demos_and_start_reading_are_protocol_keys_with_the_papers_defaults() {
    use microassist::scenario::{DemoStartKind, DemosSection};
    use microassist_envs::StartReading;
    let train = VALID.replace("source = \"synthetic\"", "source = \"train\"");
    let s = Scenario::from_toml_str(&train, "t.toml").unwrap();
    assert_eq!(s.spec.tasks.start_reading, StartReading::CellTop);
    let ModelSource::Train {
        demonstrations,
        demos,
        start_reading,
        ..
    } = s.model_source()
    else {
        panic!("train")
    };
    assert_eq!(demonstrations, None, "by default the data lengths decide");
    assert_eq!(demos, DemosSection::default());
    assert_eq!(
        (
            demos.gmm_samples,
            demos.lstm_train_samples,
            demos.lstm_validation_samples
        ),
        (2000, 1470, 630)
    );
    assert_eq!(demos.min_samples(), 2100);
    assert!((demos.val_fraction() - 0.3).abs() < 1e-12);
    assert_eq!(start_reading, StartReading::CellTop);

    let chosen = train.replace("[tasks]\n", "[tasks]\nstart_reading = \"cell_centre\"\n")
        + "\n[demos]\nstart = \"mix\"\ngmm_samples = 500\n";
    let s = Scenario::from_toml_str(&chosen, "t.toml").unwrap();
    let ModelSource::Train {
        demos,
        start_reading,
        ..
    } = s.model_source()
    else {
        panic!("train")
    };
    assert_eq!(demos.start, DemoStartKind::Mix);
    assert_eq!(demos.gmm_samples, 500);
    assert_eq!(
        demos.lstm_train_samples, 1470,
        "unset keys keep the paper's"
    );
    assert_eq!(start_reading, StartReading::CellCentre);

    assert_refused(
        &(train.clone() + "\n[demos]\nstart = \"anywhere\"\n"),
        27,
        "demos.start",
        "unknown variant",
    );
    assert_refused(
        &(train.clone() + "\n[demos]\ngmm_samples = 10\n"),
        27,
        "demos.gmm_samples",
        "at least 20",
    );
    assert_refused(
        &(train.clone() + "\n[demos]\nlstm_validation_samples = 0\n"),
        27,
        "demos.lstm_validation_samples",
        "at least 1",
    );
    assert_refused(
        &(train + "\n[demos]\nstarts = \"mix\"\n"),
        27,
        "demos.starts",
        "unknown field",
    );
    assert_refused(
        &(VALID.to_string() + "\n[demos]\nstart = \"mix\"\n"),
        26,
        "demos",
        "does not apply to `source = \"synthetic\"`",
    );
    assert_refused(
        &VALID.replace("[tasks]\n", "[tasks]\nstart_reading = \"cell_bottom\"\n"),
        7,
        "tasks.start_reading",
        "unknown variant",
    );
}

#[test]
fn bad_values_are_refused() {
    assert_refused(&VALID.replace("seed = 1", "seed = -1"), 2, "seed", "u64");
    assert_refused(
        &VALID.replace("[\"a\", \"c\"]", "[\"a\", \"x\"]"),
        3,
        "conditions[1]",
        "unknown variant",
    );
    assert_refused(
        &VALID.replace("[\"a\", \"c\"]", "[\"a\", \"a\"]"),
        3,
        "conditions[1]",
        "twice",
    );
    assert_refused(&VALID.replace("[\"A\"]", "[]"), 4, "operators", "empty");
    assert_refused(
        &VALID.replace("[0.0, 150.0]", "[0.0, nan]"),
        7,
        "tasks.initial_heights_um[1]",
        "finite",
    );
    assert_refused(
        &VALID.replace("[0.0, 150.0]", "[0.0, \"high\"]"),
        7,
        "tasks.initial_heights_um[1]",
        "invalid type",
    );
    assert_refused(
        &VALID.replace(
            "height_selection = \"each\"",
            "height_selection = \"sometimes\"",
        ),
        8,
        "tasks.height_selection",
        "unknown variant",
    );
    assert_refused(
        &VALID.replace("repetitions = 1", "repetitions = 0"),
        9,
        "tasks.repetitions",
        "≥ 1",
    );
    assert_refused(
        &VALID.replace("repetitions = 1", "repetitions = 4294967295"),
        9,
        "tasks.repetitions",
        "typo",
    );
    assert_refused(
        &VALID.replace("time_limit_s = 120.0", "time_limit_s = -5.0"),
        10,
        "tasks.time_limit_s",
        "> 0",
    );
    assert_refused(
        &VALID.replace("time_limit_s = 120.0", "time_limit_s = inf"),
        10,
        "tasks.time_limit_s",
        "finite",
    );
    assert_refused(
        &VALID.replace("diameter_sd_um = 11.87", "diameter_sd_um = -1.0"),
        14,
        "cell.diameter_sd_um",
        "≥ 0",
    );
    assert_refused(
        &VALID.replace("diameter_sd_um = 11.87", "diameter_sd_um = 50.0"),
        14,
        "cell.diameter_sd_um",
        "3 sd",
    );
    assert_refused(
        &VALID.replace("d2_um = 30.0", "d2_um = 70.0"),
        18,
        "assistance.d2_um",
        "< d1_um",
    );
    assert_refused(
        &VALID.replace("f_max_n = 0.8", "f_max_n = 0.0"),
        20,
        "assistance.f_max_n",
        "> 0",
    );
    assert_refused(
        &VALID.replace("name = \"t\"", "name = \"a b\""),
        1,
        "name",
        "letters",
    );
    assert_refused(
        &VALID.replace(
            "time_limit_s = 120.0",
            "time_limit_s = 120.0\ninitial_offset_xy_um = [1.0]",
        ),
        11,
        "tasks.initial_offset_xy_um",
        "",
    );
    assert_refused(
        &VALID.replace(
            "source = \"synthetic\"",
            "source = \"synthetic\"\ndemonstrations = 3",
        ),
        25,
        "models.demonstrations",
        "does not apply",
    );
}

#[test]
fn syntax_errors_name_the_line() {
    let (e, path) = refuse(&VALID.replace("beta = 0.5", "beta = = 0.5"));
    let shown = e.to_string();
    assert!(
        shown.starts_with(&format!("{}:19:", path.display())),
        "{shown}"
    );
}

#[test]
fn unknown_operator_is_refused_by_the_runner_check_with_its_line() {
    let text = VALID.replace("operators = [\"A\"]", "operators = [\"A\",\n  \"Q\"]");
    let s = Scenario::from_toml_str(&text, "mem.toml").unwrap();
    let e = s.check_operators(&["A", "B", "expert"]).unwrap_err();
    assert_eq!((e.line(), e.key()), (Some(5), Some("operators[1]")), "{e}");
    assert!(e.to_string().starts_with("mem.toml:5:"), "{e}");
    s.check_operators(&["A", "Q"]).unwrap();
}

#[test]
fn unreadable_file_names_the_path() {
    let e = Scenario::load(Path::new("/nonexistent/dir/s.toml")).unwrap_err();
    assert!(
        e.to_string()
            .starts_with("/nonexistent/dir/s.toml: cannot read"),
        "{e}"
    );
}

#[test]
fn model_dir_resolves_against_the_scenario_file() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("s.toml");
    std::fs::write(
        &path,
        VALID.replace(
            "source = \"synthetic\"",
            "source = \"dir\"\npath = \"../models/m\"",
        ),
    )
    .unwrap();
    let s = Scenario::load(&path).unwrap();
    assert_eq!(
        s.model_source(),
        ModelSource::Dir(dir.path().join("../models/m"))
    );
}

#[test]
fn missing_top_level_key_in_a_document_that_starts_with_a_table() {
    // Without its top-level keys the document starts with `[tasks]`; the missing `name` belongs
    // to the document, not to that table.
    let body = &VALID[VALID.find("[tasks]").unwrap()..];
    let (e, _) = refuse(body);
    assert_eq!((e.key(), e.line()), (Some("name"), Some(1)), "{e}");
}

/// `cell.model` selects the sim's oocyte model for every task: optional (rigid), `"soft"`
/// accepted, anything else refused with its line and key.
#[test]
fn the_cell_model_key_selects_the_oocyte_model() {
    use microassist_sim::OocyteModel;
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("soft.toml");
    let soft = VALID.replace(
        "diameter_sd_um = 11.87",
        "diameter_sd_um = 11.87\nmodel = \"soft\"",
    );
    std::fs::write(&path, &soft).unwrap();
    let s = Scenario::load(&path).unwrap();
    assert_eq!(s.spec.cell.model, OocyteModel::Soft);
    assert!(s.tasks().iter().all(|t| t.model == OocyteModel::Soft));
    let rigid = Scenario::from_toml_str(VALID, "valid").unwrap();
    assert!(rigid.tasks().iter().all(|t| t.model == OocyteModel::Rigid));
    assert_refused(
        &VALID.replace(
            "diameter_sd_um = 11.87",
            "diameter_sd_um = 11.87\nmodel = \"elastic\"",
        ),
        15,
        "cell.model",
        "unknown variant",
    );
}

#[test]
fn controller_alone_keys_default_on_and_are_validated_with_their_line() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("ok.toml");
    std::fs::write(&path, VALID).unwrap();
    let s = Scenario::load(&path).unwrap();
    assert!(s.spec.controller_alone);
    assert_eq!(s.spec.controller_alone_repetitions, 1);
    let off = VALID.replace("seed = 1", "seed = 1\ncontroller_alone = false");
    std::fs::write(&path, off).unwrap();
    assert!(!Scenario::load(&path).unwrap().spec.controller_alone);
    assert_refused(
        &VALID.replace("seed = 1", "seed = 1\ncontroller_alone_repetitions = 0"),
        3,
        "controller_alone_repetitions",
        "must be 1–20",
    );
    assert_refused(
        &VALID.replace("seed = 1", "seed = 1\ncontroller_alone = 3"),
        3,
        "controller_alone",
        "invalid type",
    );
}

/// The `[precision]` table (a sequential run): absent by default; every key validated with its
/// line; it needs random heights and paired conditions.
#[test]
fn precision_table_is_validated_with_its_line() {
    let random = VALID.replace(
        "height_selection = \"each\"",
        "height_selection = \"random\"",
    );
    let table = "\n[precision]\ncollision_rate_pp = 3.0\nsuccess_rate_pp = 3.0\n\
                 completion_time_s = 2.0\nround_tasks = 5\nmax_tasks = 20\n";
    let with = format!("{random}{table}");
    // The table's header is the line after the blank one that follows VALID's last line.
    let header = random.lines().count() + 2;
    let s = Scenario::from_toml_str(&with, "t").unwrap();
    let p = s.spec.precision.as_ref().unwrap();
    assert_eq!((p.round_tasks, p.max_tasks), (5, 20));
    assert!(
        Scenario::from_toml_str(&random, "t")
            .unwrap()
            .spec
            .precision
            .is_none()
    );
    assert_refused(
        &with.replace("success_rate_pp = 3.0", "success_rate_pp = -1.0"),
        header + 2,
        "precision.success_rate_pp",
        "must be finite and > 0, got -1",
    );
    assert_refused(
        &with.replace("round_tasks = 5", "round_tasks = 0"),
        header + 4,
        "precision.round_tasks",
        "must be ≥ 1",
    );
    assert_refused(
        &with.replace("max_tasks = 20", "max_tasks = 0"),
        header + 5,
        "precision.max_tasks",
        "tasks.repetitions",
    );
    assert_refused(
        &with.replace("max_tasks = 20", "max_tasks = 20\nrounds = 3"),
        header + 6,
        "precision.rounds",
        "unknown field",
    );
    assert_refused(
        &format!("{VALID}{table}"),
        header,
        "precision",
        "height_selection = \"random\"",
    );
    assert_refused(
        &with.replace(
            "height_selection = \"random\"",
            "height_selection = \"random\"\npaired_conditions = false",
        ),
        header + 1,
        "precision",
        "paired_conditions = true",
    );
}

/// A sequential run's later rounds are the tasks a longer fixed-size run has in those slots:
/// `tasks_in(5..10)` of `paper.toml` equals slots 5–9 of the same scenario with 10 repetitions.
#[test]
fn rounds_plan_the_slots_a_longer_fixed_run_has() {
    let s = load("paper.toml");
    let text = std::fs::read_to_string(scenarios_dir().join("paper.toml")).unwrap();
    let longer = Scenario::from_toml_str(
        &text.replace("repetitions = 5", "repetitions = 10"),
        "longer",
    )
    .unwrap();
    let round = s.tasks_in(5..10);
    let fixed: Vec<_> = longer.tasks().into_iter().filter(|t| t.slot >= 5).collect();
    assert_eq!(round.len(), fixed.len());
    for (r, f) in round.iter().zip(&fixed) {
        assert_eq!(
            (
                &r.operator,
                r.condition,
                r.slot,
                r.seed,
                r.initial_height_um
            ),
            (
                &f.operator,
                f.condition,
                f.slot,
                f.seed,
                f.initial_height_um
            )
        );
        assert_eq!(r.cell_diameter_um, f.cell_diameter_um);
    }
    // and the first round is the fixed-size plan of five
    assert_eq!(s.tasks_in(0..5), s.tasks());
}
