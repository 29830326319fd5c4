//! CI's gate on the collision rate: `scenarios/ci-regression.toml` end to end —
//! seeded expert demonstrations, seeded training, 180 tasks of (a)/(b)/(c) — through the real
//! `microassist bench` binary, then each condition's collision rate (the paper's aggregate: mean
//! over operators of each operator's mean per-task `P_c`) against the committed baseline
//! `tests/data/ci-regression-baseline.toml`. A rate above its baseline by more than the stated
//! margin fails the test. It prints the three rates, and whether (c) is below (a) and (b), as a
//! finding (the paper: 17.3 % / 16.3 % / 3.13 %), not a pass condition.
//!
//! The gate also compares the **paired** collision-rate differences (c) − (a) and (b) − (a)
//! (`report.json` `paired`: the same tasks in both conditions) with their recorded values: a
//! difference above its recorded 95 % interval's upper end fails. The recorded interval is the
//! margin — the difference's own uncertainty over operators and model sets — so a controller
//! change that costs the assistance its advantage shows, while one of the size chance gives does
//! not.
//!
//! Updating the baseline is deliberate: run
//! `UPDATE_CI_BASELINE=1 cargo test --release --test ci_regression`, which rewrites the rates in
//! the baseline file (keeping its margin), and commit it with the reason in the message.
#![allow(clippy::unwrap_used, clippy::expect_used)] // test code

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::Command;

use serde::{Deserialize, Serialize};

/// The committed baseline file.
#[derive(Debug, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
struct Baseline {
    /// Largest allowed rise of a condition's collision rate above its baseline, as a fraction
    /// of attempts (0.03 = 3 percentage points).
    margin: f64,
    /// Baseline collision rate per condition.
    collision_rate: BTreeMap<String, f64>,
    /// Baseline paired collision-rate differences (`"c-a"`, `"b-a"`), with their intervals.
    #[serde(default)]
    paired_collision_rate: BTreeMap<String, PairedBaseline>,
    /// What produced the baseline (for the reader; not compared).
    provenance: BaselineProvenance,
}

/// A recorded paired difference: its mean and 95 % interval, fractions of attempts.
#[derive(Clone, Debug, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
struct PairedBaseline {
    mean: f64,
    ci95_low: f64,
    ci95_high: f64,
}

/// The paired differences the gate compares.
const GATED_DIFFERENCES: [&str; 2] = ["c-a", "b-a"];

#[derive(Debug, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
struct BaselineProvenance {
    scenario_sha256: String,
    version: String,
    models_sha256: BTreeMap<String, String>,
    success_rate: BTreeMap<String, f64>,
    completion_time_s: BTreeMap<String, f64>,
}

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

fn baseline_path() -> PathBuf {
    root().join("tests/data/ci-regression-baseline.toml")
}

/// The comment block kept at the top of the baseline file when it is rewritten.
const HEADER: &str = "\
# Baseline of CI's collision-rate gate (tests/ci_regression.rs on scenarios/ci-regression.toml).
# The gate fails when a condition's collision rate (mean over operators of their mean per-task P_c)
# rises above its value here by more than `margin`.
#
# margin = 0.03 (3 percentage points): the run is deterministic for a given build, so the margin
# is not for chance within one run; it lets through shifts of the size that chance alone gives
# across scenario seeds (standard deviation of the collision rate over 6 scenario seeds with the
# same models: 2.1 pp for (a), 0.9 pp for (b), 1.3 pp for (c); measured with
# `microassist bench --scenario <ci-regression with seed 101..106> --models M`), so a float-level
# change in the controllers or the world (a kernel rewrite) passes and a real regression does
# not. A change to training's numerics is another matter — including another CPU, where
# matrixmultiply may pick another sgemm kernel: the gate trains its models, and other training
# arithmetic trains other models, whose rates move by about the spread
# across training runs (standard deviation 2.2 pp for (a), 1.8 pp for (b), 2.9 pp for (c) over
# scenario seeds 101..106, models trained per seed: `microassist bench --scenario <ci-regression
# with seed 101..106>`), which can exceed the margin. Then re-record the baseline and give the
# reason and the old and new rates in the commit message.
#
# The paired differences (c) - (a) and (b) - (a) of the collision rate (report.json `paired`:
# the same tasks in both conditions, mean over operators of the mean task difference) fail the
# gate when they rise above the upper end of their recorded 95 % interval (crossed bootstrap over
# operators and model sets): the recorded interval is their margin, the difference's own
# uncertainty, so an assistance that loses its advantage over (a) fails and chance does not.
#
# Update deliberately: UPDATE_CI_BASELINE=1 cargo test --release --test ci_regression
# rewrites the rates below (the margin is kept); commit with the reason in the message.
";

/// The paired collision-rate differences of the report, `"c-a"` → (mean, low, high).
fn paired_differences(report: &serde_json::Value) -> BTreeMap<String, PairedBaseline> {
    GATED_DIFFERENCES
        .iter()
        .filter_map(|d| {
            let v = &report["paired"]["differences"][*d]["collision_rate"];
            Some((
                d.to_string(),
                PairedBaseline {
                    mean: v["mean"].as_f64()?,
                    ci95_low: v["ci95"]["low"].as_f64()?,
                    ci95_high: v["ci95"]["high"].as_f64()?,
                },
            ))
        })
        .collect()
}

/// Every gated difference whose mean rose above its recorded interval, or is missing.
fn paired_regressions(now: &BTreeMap<String, PairedBaseline>, baseline: &Baseline) -> Vec<String> {
    let mut failures = Vec::new();
    for d in GATED_DIFFERENCES {
        let Some(base) = baseline.paired_collision_rate.get(d) else {
            failures.push(format!("paired difference {d} has no baseline"));
            continue;
        };
        match now.get(d) {
            None => failures.push(format!("paired difference {d} is not in the report")),
            Some(n) if n.mean.is_nan() || n.mean > base.ci95_high => failures.push(format!(
                "paired collision-rate difference ({}) {:+.2} pp exceeds its baseline {:+.2} pp \
                 [{:+.2}, {:+.2}] beyond the recorded interval",
                d.replace('-', ") − ("),
                100.0 * n.mean,
                100.0 * base.mean,
                100.0 * base.ci95_low,
                100.0 * base.ci95_high
            )),
            Some(_) => {}
        }
    }
    failures
}

fn run_bench(out: &Path) -> serde_json::Value {
    let o = Command::new(env!("CARGO_BIN_EXE_microassist"))
        .args(["bench", "--quiet", "--scenario"])
        .arg(root().join("scenarios/ci-regression.toml"))
        .arg("--out")
        .arg(out)
        .output()
        .unwrap();
    assert!(
        o.status.success(),
        "bench failed: {}",
        String::from_utf8_lossy(&o.stderr)
    );
    let text = std::fs::read_to_string(out.join("report.json")).unwrap();
    serde_json::from_str(&text).unwrap()
}

fn per_condition(report: &serde_json::Value, metric: &str) -> BTreeMap<String, f64> {
    report["conditions"]
        .as_object()
        .unwrap()
        .iter()
        .map(|(c, v)| (c.clone(), v[metric]["mean"].as_f64().unwrap()))
        .collect()
}

#[test]
fn collision_rates_stay_within_the_margin_of_the_committed_baseline() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("report");
    let report = run_bench(&out);
    let rates = per_condition(&report, "collision_rate");
    for c in ["a", "b", "c"] {
        assert!(
            rates.contains_key(c),
            "condition {c} missing from the report"
        );
    }
    let pct = |c: &str| 100.0 * rates[c];
    eprintln!(
        "ci-regression collision rate: (a) {:.2} %, (b) {:.2} %, (c) {:.2} %",
        pct("a"),
        pct("b"),
        pct("c")
    );
    eprintln!(
        "finding: (c) below (a): {}; (c) below (b): {} (the paper: (c) 3.13 % below (a) 17.3 % and (b) 16.3 %)",
        rates["c"] < rates["a"],
        rates["c"] < rates["b"]
    );

    let path = baseline_path();
    let text = std::fs::read_to_string(&path).unwrap();
    let baseline: Baseline =
        toml::from_str(&text).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    assert!(
        baseline.margin > 0.0 && baseline.margin <= 0.1,
        "{}: margin {} outside (0, 0.1]",
        path.display(),
        baseline.margin
    );

    if std::env::var_os("UPDATE_CI_BASELINE").is_some() {
        let p = &report["provenance"];
        let new = Baseline {
            margin: baseline.margin,
            collision_rate: rates.clone(),
            paired_collision_rate: paired_differences(&report),
            provenance: BaselineProvenance {
                scenario_sha256: p["scenario_sha256"].as_str().unwrap_or_default().into(),
                version: p["version"].as_str().unwrap_or_default().into(),
                models_sha256: serde_json::from_value(p["models_sha256"].clone()).unwrap(),
                success_rate: per_condition(&report, "success_rate"),
                completion_time_s: per_condition(&report, "completion_time_s"),
            },
        };
        let body = toml::to_string(&new).unwrap();
        std::fs::write(&path, format!("{HEADER}\n{body}")).unwrap();
        eprintln!("rewrote {} (commit it with the reason)", path.display());
        return;
    }

    for (c, base) in &baseline.collision_rate {
        if let Some(now) = rates.get(c) {
            eprintln!(
                "  ({c}) {:.2} % vs baseline {:.2} % (limit {:.2} %)",
                100.0 * now,
                100.0 * base,
                100.0 * (base + baseline.margin)
            );
        }
    }
    let paired = paired_differences(&report);
    for (d, now) in &paired {
        if let Some(base) = baseline.paired_collision_rate.get(d) {
            eprintln!(
                "  paired ({d}) {:+.2} pp vs baseline {:+.2} pp [{:+.2}, {:+.2}]",
                100.0 * now.mean,
                100.0 * base.mean,
                100.0 * base.ci95_low,
                100.0 * base.ci95_high
            );
        }
    }
    let mut failures = regressions(&rates, &baseline);
    failures.extend(paired_regressions(&paired, &baseline));
    assert!(
        failures.is_empty(),
        "collision-rate regression:\n{}",
        failures.join("\n")
    );
    the_assisted_expert_completes_from_every_start(&report);
}

/// The controller alone, on the same run: the expert, who does the task unassisted, does not
/// lose it because a force pulls — under every condition and from every start height of the
/// controller-alone section, at least 95 % of its tasks are completed (the section's runs are
/// one per start and model set here, so every one of them).
fn the_assisted_expert_completes_from_every_start(report: &serde_json::Value) {
    let expert = report["controller_alone"]["results"]["expert"]
        .as_object()
        .expect("the report has the controller-alone section with the expert");
    let mut cells = 0;
    let mut short = Vec::new();
    for (condition, starts) in expert {
        for (start, r) in starts.as_object().unwrap() {
            cells += 1;
            let share = r["completed_share"].as_f64().unwrap();
            if share < 0.95 {
                short.push(format!(
                    "({condition}) from {start} µm: {:.0} % of {} runs completed",
                    100.0 * share,
                    r["runs"]
                ));
            }
        }
    }
    // Three conditions and, beside (c), the cell-aware c_safe, from the paper's five starts.
    assert_eq!(cells, 20, "{expert:?}");
    assert!(
        short.is_empty(),
        "the expert with the assistance on leaves tasks unfinished:\n{}",
        short.join("\n")
    );
}

/// Every condition of the baseline whose rate rose by more than the margin, or was not run.
fn regressions(rates: &BTreeMap<String, f64>, baseline: &Baseline) -> Vec<String> {
    let mut failures = Vec::new();
    for (c, base) in &baseline.collision_rate {
        match rates.get(c) {
            None => failures.push(format!("condition {c} is in the baseline but was not run")),
            Some(now) if now.is_nan() || *now > base + baseline.margin => failures.push(format!(
                "({c}) collision rate {:.2} % exceeds its baseline {:.2} % by more than the margin {:.1} pp",
                100.0 * now,
                100.0 * base,
                100.0 * baseline.margin
            )),
            Some(_) => {}
        }
    }
    failures
}

/// The gate itself can fail: rates just above baseline + margin, a NaN rate or a missing
/// condition are each refused; rates at or under the limit pass.
#[test]
fn the_gate_refuses_a_rise_above_the_margin() {
    let baseline: Baseline =
        toml::from_str(&std::fs::read_to_string(baseline_path()).unwrap()).unwrap();
    assert!(
        baseline.collision_rate.len() >= 3,
        "a, b and c have baselines"
    );
    let at_limit: BTreeMap<String, f64> = baseline
        .collision_rate
        .iter()
        .map(|(c, b)| (c.clone(), b + baseline.margin))
        .collect();
    assert!(regressions(&at_limit, &baseline).is_empty());
    for c in baseline.collision_rate.keys() {
        let mut raised = at_limit.clone();
        *raised.get_mut(c).unwrap() += 1e-6;
        let f = regressions(&raised, &baseline);
        assert_eq!(f.len(), 1, "({c}) raised: {f:?}");
        assert!(f[0].contains(&format!("({c})")));
        let mut nan = at_limit.clone();
        *nan.get_mut(c).unwrap() = f64::NAN;
        assert_eq!(regressions(&nan, &baseline).len(), 1, "({c}) NaN");
        let mut missing = at_limit.clone();
        missing.remove(c);
        assert_eq!(regressions(&missing, &baseline).len(), 1, "({c}) missing");
    }
    // The paired gate: at the recorded upper end passes, just above fails, NaN or missing fails.
    let at_high: BTreeMap<String, PairedBaseline> = GATED_DIFFERENCES
        .iter()
        .map(|d| {
            let b = baseline
                .paired_collision_rate
                .get(*d)
                .unwrap_or_else(|| panic!("{d} has a paired baseline"))
                .clone();
            (
                d.to_string(),
                PairedBaseline {
                    mean: b.ci95_high,
                    ..b
                },
            )
        })
        .collect();
    assert!(paired_regressions(&at_high, &baseline).is_empty());
    for d in GATED_DIFFERENCES {
        let b = &baseline.paired_collision_rate[d];
        assert!(b.ci95_low <= b.mean && b.mean <= b.ci95_high, "{d}: {b:?}");
        let mut raised = at_high.clone();
        raised.get_mut(d).unwrap().mean += 1e-6;
        let f = paired_regressions(&raised, &baseline);
        assert_eq!(f.len(), 1, "({d}) raised: {f:?}");
        let mut nan = at_high.clone();
        nan.get_mut(d).unwrap().mean = f64::NAN;
        assert_eq!(paired_regressions(&nan, &baseline).len(), 1, "({d}) NaN");
        let mut missing = at_high.clone();
        missing.remove(d);
        assert_eq!(
            paired_regressions(&missing, &baseline).len(),
            1,
            "({d}) missing"
        );
    }
}
