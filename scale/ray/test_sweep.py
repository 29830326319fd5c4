#!/usr/bin/env python3
"""The Ray driver against a local Ray (2 CPUs): a sharded bench merged by the driver equals the
unsharded run's report (except timing), a rerun resumes (complete shards skipped), and a
two-round TPE sweep through the driver equals the same sweep run in one process.

    python scale/ray/test_sweep.py path/to/microassist

Ends with the line `N passed, M failed`; exits non-zero on a failure.
"""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
import tempfile
import traceback
from pathlib import Path

import ray

sys.path.insert(0, str(Path(__file__).resolve().parent))
import sweep as driver  # noqa: E402

SCENARIO = """
name = "ray-test"
seed = 21
conditions = ["a", "b", "c"]
operators = ["B", "E"]
# whole runs only make the controller-alone section; a merge says it was not run
controller_alone = false

[tasks]
initial_heights_um = [0.0, -300.0]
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
training_seeds = 2
"""

SWEEP = """
name = "ray-tpe"
scenario = "s.toml"
seed = 2

[search]
method = "tpe"
budget = 4
rounds = 2

[parameters]
beta = { low = 0.2, high = 1.0 }
d2_um = { low = 10.0, high = 50.0 }
"""


def args(binary: str, kind: str, input_: Path, run_dir: Path, shards: int) -> object:
    """The driver's own options, parsed from its command line (so every default is the driver's)."""
    return driver.parse_args([
        "--binary", binary, "--kind", kind, "--input", str(input_), "--shards", str(shards),
        "--run-dir", str(run_dir), "--num-cpus", "2",
    ])


def report(d: Path) -> dict:
    r = json.loads((d / "report.json").read_text())
    r.pop("timing")
    return r


def check_bench(binary: str, tmp: Path) -> None:
    scenario = tmp / "s.toml"
    whole = tmp / "whole"
    subprocess.run([binary, "bench", "--quiet", "--scenario", str(scenario), "--out", str(whole)],
                   check=True, capture_output=True)
    run_dir = tmp / "ray-bench"
    a = args(binary, "bench", scenario, run_dir, 3)
    s = driver.run(a)
    assert s["rounds"][0]["run"] == 3, s
    merged = Path(s["merged"])
    assert report(merged) == report(whole), "merged report.json differs from the unsharded one"
    assert (merged / "tasks.csv").read_text() == (whole / "tasks.csv").read_text()
    # Resume: lose the merged folder and one shard; only that shard runs again.
    shutil.rmtree(merged)
    shutil.rmtree(run_dir / "parts" / "shard-1")
    s = driver.run(a)
    assert (s["rounds"][0]["run"], s["rounds"][0]["skipped"]) == (1, 2), s
    assert report(merged) == report(whole)


def check_tpe_sweep(binary: str, tmp: Path) -> None:
    spec = tmp / "sweep.toml"
    spec.write_text(SWEEP)
    whole = tmp / "sweep-whole"
    subprocess.run([binary, "sweep", "--quiet", "--spec", str(spec), "--out", str(whole)],
                   check=True, capture_output=True)
    s = driver.run(args(binary, "sweep", spec, tmp / "ray-sweep", 2))
    assert len(s["rounds"]) == 2, s
    merged = Path(s["merged"])
    for f in ["sweep.json", "sweep.csv", "pareto.json", "sweep.md"]:
        assert (merged / f).read_bytes() == (whole / f).read_bytes(), f"{f} differs"


def main() -> int:
    binary = str(Path(sys.argv[1]).resolve())
    ray.init(num_cpus=2, include_dashboard=False)
    passed = failed = 0
    try:
        for check in [check_bench, check_tpe_sweep]:
            with tempfile.TemporaryDirectory() as t:
                tmp = Path(t)
                (tmp / "s.toml").write_text(SCENARIO)
                try:
                    check(binary, tmp)
                    passed += 1
                    print(f"ok {check.__name__}")
                except Exception:  # a failed check is reported, the others still run
                    failed += 1
                    print(f"FAILED {check.__name__}")
                    traceback.print_exc()
    finally:
        ray.shutdown()
    print(f"{passed} passed, {failed} failed")
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
