"""The RL example's smoke run (tools venv): PPO trains a few hundred steps, the three policies
are evaluated, the learning curve and the tables are written, and the trained policy runs
through `microassist.bench` as ``external``. The full run is the documented command in
python/README.md."""

import json
import subprocess
import sys
from pathlib import Path

import pytest

pytestmark = pytest.mark.tools

EXAMPLE = Path(__file__).resolve().parents[1] / "examples" / "train_sb3_assist.py"


def test_the_rl_example_smoke_run(tmp_path):
    out = tmp_path / "rl"
    subprocess.run([sys.executable, str(EXAMPLE), "--smoke", "--out", str(out)], check=True, timeout=900)
    res = json.loads((out / "results.json").read_text())
    for k in ("zero", "c", "ppo"):
        assert set(res[k]) >= {"reward", "p_c"}
        assert 0.0 <= res[k]["p_c"] <= 1.0
    assert res["budget"]["timesteps_per_seed"] == 1024
    assert (out / "policy_seed0.zip").is_file()
    rows = (out / "learning_curve.csv").read_text().splitlines()
    assert rows[0] == "seed,env,timesteps,episode_reward"
    report = (out / "bench" / "report.md").read_text()
    assert "external" in report
    assert "| PPO (1 seeds)" in (out / "results.md").read_text()
