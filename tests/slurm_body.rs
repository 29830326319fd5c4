//! `scale/slurm/sweep.sbatch` on one machine: its body run once per array index (with the
//! variables Slurm sets), then in merge mode, gives the unsharded report; a rerun skips complete
//! shards and redoes a lost one; `submit` asks sbatch for the throttled array and a merge job
//! that depends on it (sbatch replaced by a stub that logs its arguments).

#![allow(clippy::unwrap_used, clippy::expect_used)] // test code: a failure is the test failing

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use serde_json::Value;

const SCRIPT: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/scale/slurm/sweep.sbatch");

/// Two novices, (a) and (c), two heights, synthetic models, no sensitivity runs: 8 tasks.
const SCENARIO: &str = r#"
name = "slurm-body"
seed = 3
conditions = ["a", "c"]
operators = ["C", "D"]
sensitivity = false
# whole runs only make the reference operators; off so the merged report equals the unsharded one
controller_alone = false

[tasks]
initial_heights_um = [0.0, 300.0]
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

const SHARDS: u32 = 3;

fn script(dir: &Path, mode: &str, env: &[(&str, String)]) -> Output {
    let mut c = Command::new("bash");
    c.arg(SCRIPT)
        .arg(mode)
        .env("MICROASSIST_BIN", env!("CARGO_BIN_EXE_microassist"))
        .env("MICROASSIST_INPUT", dir.join("s.toml"))
        .env("MICROASSIST_RUN_DIR", dir.join("run"))
        .env("MICROASSIST_SHARDS", SHARDS.to_string())
        .env_remove("SLURM_ARRAY_TASK_ID")
        .env_remove("SLURM_ARRAY_TASK_COUNT")
        .env_remove("MICROASSIST_MODE");
    for (k, v) in env {
        c.env(k, v);
    }
    c.output().unwrap()
}

fn ok(o: Output) -> String {
    assert!(
        o.status.success(),
        "{}{}",
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    );
    String::from_utf8_lossy(&o.stdout).into_owned()
}

fn array_task(dir: &Path, i: u32) -> String {
    ok(script(
        dir,
        "shard",
        &[
            ("SLURM_ARRAY_TASK_ID", i.to_string()),
            ("SLURM_ARRAY_TASK_COUNT", SHARDS.to_string()),
            ("SLURM_ARRAY_JOB_ID", "4242".into()),
            ("SLURM_CPUS_PER_TASK", "2".into()),
        ],
    ))
}

fn report(dir: &Path) -> Value {
    let mut v: Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("report.json")).unwrap()).unwrap();
    v.as_object_mut().unwrap().remove("timing");
    v
}

#[test]
fn the_array_body_per_index_then_merge_equals_the_unsharded_run() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path();
    std::fs::write(dir.join("s.toml"), SCENARIO).unwrap();
    let whole = dir.join("whole");
    let o = Command::new(env!("CARGO_BIN_EXE_microassist"))
        .args(["bench", "--quiet", "--scenario"])
        .arg(dir.join("s.toml"))
        .arg("--out")
        .arg(&whole)
        .output()
        .unwrap();
    ok(o);

    for i in 0..SHARDS {
        array_task(dir, i);
    }
    let parts = dir.join("run/parts");
    // Resume: a complete shard is skipped; a lost one is run again.
    let before = std::fs::read(parts.join("shard-1/part.json")).unwrap();
    assert!(array_task(dir, 1).contains("is complete, skipped"));
    assert_eq!(
        std::fs::read(parts.join("shard-1/part.json")).unwrap(),
        before
    );
    std::fs::remove_dir_all(parts.join("shard-2")).unwrap();
    // A killed run leaves a temporary folder; the rerun clears it.
    std::fs::create_dir(parts.join(".shard-2.partial-99999")).unwrap();
    array_task(dir, 2);
    assert!(!parts.join(".shard-2.partial-99999").exists());

    ok(script(dir, "merge", &[]));
    let merged = dir.join("run/merged");
    assert_eq!(report(&whole), report(&merged));
    assert_eq!(
        std::fs::read_to_string(whole.join("tasks.csv")).unwrap(),
        std::fs::read_to_string(merged.join("tasks.csv")).unwrap()
    );
    // The merge job is idempotent too.
    assert!(ok(script(dir, "merge", &[])).contains("is complete, skipped"));
    // Outside an array task the shard mode refuses.
    assert!(!script(dir, "shard", &[]).status.success());
}

#[test]
fn submit_asks_for_a_throttled_array_and_a_dependent_merge() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path();
    std::fs::write(dir.join("s.toml"), SCENARIO).unwrap();
    let bin: PathBuf = dir.join("bin");
    std::fs::create_dir(&bin).unwrap();
    let log = dir.join("sbatch.log");
    let stub = format!(
        "#!/usr/bin/env bash\necho \"$*\" >> {}\nn=$(wc -l < {})\necho \"$((1000 + n));cluster\"\n",
        log.display(),
        log.display()
    );
    std::fs::write(bin.join("sbatch"), stub).unwrap();
    Command::new("chmod")
        .arg("+x")
        .arg(bin.join("sbatch"))
        .status()
        .unwrap();
    let path = format!("{}:{}", bin.display(), std::env::var("PATH").unwrap());
    let out = ok(script(
        dir,
        "submit",
        &[("PATH", path), ("MICROASSIST_THROTTLE", "2".into())],
    ));
    let calls = std::fs::read_to_string(&log).unwrap();
    let calls: Vec<&str> = calls.lines().collect();
    assert_eq!(calls.len(), 2, "{calls:?}");
    assert!(calls[0].contains("--array=0-2%2"), "{}", calls[0]);
    assert!(calls[0].contains("MICROASSIST_MODE=shard"), "{}", calls[0]);
    assert!(
        calls[1].contains("--dependency=afterok:1001"),
        "{}",
        calls[1]
    );
    assert!(calls[1].contains("MICROASSIST_MODE=merge"), "{}", calls[1]);
    assert!(out.contains("shards: job 1001"), "{out}");
}
