//! `microassist sweep` end to end on a small seeded scenario with synthetic models: a TPE sweep
//! in two rounds run in one process equals the same sweep run as sharded rounds merged round by
//! round (`--shard`, `merge`, `--history`); a grid leaves out the points the assistance refuses
//! (d2 ≥ d1); bad sweep files are refused with the key.

#![allow(clippy::unwrap_used, clippy::expect_used)] // test code: a failure is the test failing

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

/// Two novices, (a) and (c), one height, 15 s, synthetic models, no sensitivity runs.
const SCENARIO: &str = r#"
name = "sweep-tiny"
seed = 9
conditions = ["a", "c"]
operators = ["A", "D"]
sensitivity = false

[tasks]
initial_heights_um = [0.0, 150.0]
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

const TPE: &str = r#"
name = "tpe-tiny"
scenario = "s.toml"
seed = 4

[search]
method = "tpe"
budget = 6
rounds = 2

[parameters]
d1_um = { low = 40.0, high = 100.0 }
f_max_n = { low = 0.3, high = 1.5, log = true }
"haptic.hand_damping_ns_per_m" = { low = 2.0, high = 8.0 }
"#;

const GRID: &str = r#"
name = "grid-tiny"
scenario = "s.toml"
seed = 4

[search]
method = "grid"
budget = 9

[parameters]
d1_um = { low = 20.0, high = 60.0, steps = 3 }
d2_um = { low = 10.0, high = 50.0, steps = 3 }
"#;

fn run(args: &[&str], paths: &[(&str, &Path)]) -> Output {
    let mut c = Command::new(env!("CARGO_BIN_EXE_microassist"));
    c.args(args);
    for (flag, p) in paths {
        c.arg(flag).arg(p);
    }
    c.output().unwrap()
}

fn ok(o: Output) -> Output {
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    o
}

fn sweep(spec: &Path, out: &Path, extra: &[&str], history: Option<&Path>) -> Output {
    let mut args = vec!["sweep", "--quiet"];
    args.extend(extra);
    let mut paths = vec![("--spec", spec), ("--out", out)];
    if let Some(h) = history {
        paths.push(("--history", h));
    }
    run(&args, &paths)
}

fn setup(spec: &str) -> (tempfile::TempDir, PathBuf) {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("s.toml"), SCENARIO).unwrap();
    let p = dir.path().join("sweep.toml");
    std::fs::write(&p, spec).unwrap();
    (dir, p)
}

#[test]
fn sharded_tpe_rounds_merge_to_the_one_process_sweep() {
    let (dir, spec) = setup(TPE);
    let d = dir.path();
    let whole = d.join("whole");
    ok(sweep(&spec, &whole, &[], None));
    for f in [
        "sweep.json",
        "sweep.csv",
        "pareto.json",
        "fig_pareto.svg",
        "sweep.md",
    ] {
        assert!(whole.join(f).is_file(), "{f}");
    }
    assistance_files_deploy(&whole);
    let csv = std::fs::read_to_string(whole.join("sweep.csv")).unwrap();
    // The paper point and 6 more, over two rounds.
    assert_eq!(csv.lines().count(), 1 + 7, "{csv}");
    assert!(csv.lines().nth(1).unwrap().starts_with("0,0,60,"), "{csv}");

    let mut history: Option<PathBuf> = None;
    for round in 0..2 {
        let parts: Vec<PathBuf> = (0..3)
            .map(|i| {
                let p = d.join(format!("r{round}-part{i}"));
                let shard = format!("{i}/3");
                ok(sweep(&spec, &p, &["--shard", &shard], history.as_deref()));
                p
            })
            .collect();
        let merged = d.join(format!("r{round}"));
        let mut c = Command::new(env!("CARGO_BIN_EXE_microassist"));
        ok(c.arg("merge")
            .args(&parts)
            .arg("--out")
            .arg(&merged)
            .output()
            .unwrap());
        // A round with a part missing is refused.
        let mut c = Command::new(env!("CARGO_BIN_EXE_microassist"));
        let o = c
            .arg("merge")
            .args(&parts[..2])
            .arg("--out")
            .arg(d.join("refused"))
            .output()
            .unwrap();
        assert!(!o.status.success());
        assert!(String::from_utf8_lossy(&o.stderr).contains("shard 2/3 is missing"));
        history = Some(merged);
    }
    let merged = history.unwrap();
    for f in [
        "sweep.json",
        "sweep.csv",
        "pareto.json",
        "sweep.md",
        "fig_pareto.svg",
    ] {
        assert_eq!(
            std::fs::read(whole.join(f)).unwrap(),
            std::fs::read(merged.join(f)).unwrap(),
            "{f} differs"
        );
    }
    // Every round is done: another is refused.
    let o = sweep(&spec, &d.join("more"), &[], Some(&merged));
    assert!(String::from_utf8_lossy(&o.stderr).contains("all 2 rounds"));
}

#[test]
fn a_grid_leaves_out_invalid_points_and_bad_files_are_refused() {
    let (dir, spec) = setup(GRID);
    let d = dir.path();
    let out = d.join("grid");
    ok(sweep(&spec, &out, &[], None));
    let csv = std::fs::read_to_string(out.join("sweep.csv")).unwrap();
    // d1 ∈ {20, 40, 60} × d2 ∈ {10, 30, 50}: d2 < d1 in (20,10), (40,10), (60,10), (40,30),
    // (60,30), (60,50): six grid points and the paper's.
    assert_eq!(csv.lines().count(), 1 + 7, "{csv}");
    // The grid point (60, 30) is the paper's parameters: the same runs, the same results.
    let rows: Vec<&str> = csv.lines().collect();
    let tail = |r: &str| r.split_once(",60,30,").unwrap().1.to_string();
    assert!(rows[1].starts_with("0,0,60,30,") && rows[6].starts_with("5,0,60,30,"));
    assert_eq!(
        tail(rows[1])
            .rsplit_once(",false,")
            .map(|x| x.0.to_string()),
        tail(rows[6])
            .rsplit_once(",false,")
            .map(|x| x.0.to_string())
    );
    let md = std::fs::read_to_string(out.join("sweep.md")).unwrap();
    assert!(md.contains("Pareto front"), "{md}");

    for (bad, reason) in [
        (
            GRID.replace("d2_um = {", "d9_um = {"),
            "not a sweepable parameter",
        ),
        (
            GRID.replace("budget = 9", "budget = 4"),
            "the grid has 9 points",
        ),
        (
            TPE.replace("low = 2.0, high = 8.0", "low = 0.5, high = 8.0"),
            "leaves the literature range",
        ),
        (
            TPE.replace("rounds = 2", "rounds = 2\nsteps = 3"),
            "unknown field",
        ),
        (
            TPE.replace("d1_um = { low = 40.0", "d1_um = { steps = 2, low = 40.0"),
            "`steps` applies only to a grid",
        ),
    ] {
        let p = d.join("bad.toml");
        std::fs::write(&p, bad).unwrap();
        let o = sweep(&p, &d.join("bad"), &[], None);
        assert!(!o.status.success());
        let e = String::from_utf8_lossy(&o.stderr);
        assert!(e.contains(reason), "expected `{reason}` in {e}");
        assert!(!d.join("bad").exists());
    }
}

/// The shipped tuning sweep (scale/sweeps/paper-tune.toml, README's result) stays loadable:
/// TPE over d1, d2, β, f_max on scenarios/paper.toml's condition (c), six rounds.
#[test]
fn the_shipped_paper_tuning_sweep_loads() {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("scale/sweeps/paper-tune.toml");
    let sweep = microassist::scale::sweep::Sweep::load(&path).unwrap();
    let keys: Vec<&str> = sweep.parameters.iter().map(|p| p.key.as_str()).collect();
    assert_eq!(keys, ["beta", "d1_um", "d2_um", "f_max_n"]);
    assert_eq!(sweep.rounds(), 6);
    assert_eq!(sweep.scenario.spec.name, "paper");
    assert_eq!(sweep.paper_values(), [0.5, 60.0, 30.0, 0.8]);
}

/// The sweep's `assistance-best.toml` is its lowest-objective point's parameters, each Pareto
/// point has its file, and `microassist run --assistance` on the best file runs the hardware
/// loop (sim backend) with exactly those parameters (the same hash).
fn assistance_files_deploy(out: &Path) {
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("sweep.json")).unwrap()).unwrap();
    let points = json["points"].as_array().unwrap();
    let best = points
        .iter()
        .min_by(|a, b| {
            let o = |p: &serde_json::Value| p["objective"].as_f64().unwrap();
            o(a).total_cmp(&o(b))
        })
        .unwrap();
    let file = out.join("assistance-best.toml");
    let params = microassist::scenario::load_assistance(&file).unwrap();
    let names: Vec<String> = json["parameters"]
        .as_array()
        .unwrap()
        .iter()
        .map(|k| k.as_str().unwrap().to_string())
        .collect();
    let values = best["point"]["values"].as_array().unwrap();
    for (k, v) in names.iter().zip(values) {
        let v = v.as_f64().unwrap();
        match k.as_str() {
            "d1_um" => assert_eq!(params.d1_um, v),
            "f_max_n" => assert_eq!(params.f_max_n, v),
            _ => {}
        }
    }
    let pareto: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("pareto.json")).unwrap()).unwrap();
    for f in pareto["front"].as_array().unwrap() {
        let n = f["point"].as_u64().unwrap();
        let p =
            microassist::scenario::load_assistance(&out.join(format!("assistance/point-{n}.toml")))
                .unwrap();
        assert_eq!(p.d1_um, f["parameters"]["d1_um"].as_f64().unwrap());
    }
    // The rig's ceiling is 1.0 N: a best point above it is refused before any motion, else
    // the loop runs with the file's parameters.
    let o = run(
        &[
            "run",
            "--duration",
            "0.5",
            "--speed",
            "5",
            "--json",
            "--no-realtime",
        ],
        &[("--assistance", &file)],
    );
    if params.f_max_n > 1.0 {
        assert!(!o.status.success());
        assert!(
            String::from_utf8_lossy(&o.stderr).contains("exceeds what this rig allows"),
            "{}",
            String::from_utf8_lossy(&o.stderr)
        );
    } else {
        let o = ok(o);
        let r: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
        assert_eq!(r["assistance"]["sha256"], params.sha256().as_str());
        assert_eq!(r["assistance"]["params"]["f_max_n"], params.f_max_n);
        assert!(r["max_force_n"].as_f64().unwrap() <= params.f_max_n);
    }
}
