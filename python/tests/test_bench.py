"""The bring-your-own-policy benchmark on a tiny scenario: the Python condition is in the same
report, as a column and in the Steel-Dwass tests, and it is really the policy that ran."""

import csv
import json
import textwrap

import numpy as np
import pytest

import microassist

SCENARIO = """
name = "byo-tiny"
seed = 5
conditions = ["a", "c"]
operators = ["B", "E"]
sensitivity = false

[tasks]
initial_heights_um = [150.0, -150.0]
height_selection = "each"
repetitions = 2
time_limit_s = 30.0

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
"""


def _scenario(tmp_path):
    p = tmp_path / "tiny.toml"
    p.write_text(textwrap.dedent(SCENARIO))
    return p


def _nearest(k):
    def policy(obs):
        return k * (obs["nearest_ideal_um"] - obs["pipette_um"])

    return policy


def test_python_policy_is_a_fourth_column_in_the_same_report(tmp_path):
    calls = []

    def policy(obs):
        calls.append(float(obs["t_s"][0]))
        assert obs["ideal_points_um"].shape[1] == 3
        return 0.5 * (obs["nearest_ideal_um"] - obs["pipette_um"])

    out = tmp_path / "report"
    s = microassist.bench(_scenario(tmp_path), out, policy=policy)
    assert s["episodes"] >= 3 * 2 * 2 * 2
    report = json.loads((out / "report.json").read_text())
    assert set(report["conditions"]) == {"a", "c", "external"}
    assert report["conditions"]["external"]["tasks"] == 8
    pairs = set(report["steel_dwass"]["completion_time_s"])
    assert {"a-external", "c-external"} <= pairs
    md = (out / "report.md").read_text()
    assert "external" in md
    rows = list(csv.DictReader((out / "tasks.csv").open()))
    assert sum(r["condition"] == "external" for r in rows) == 8
    # 8 novice tasks, then the controller-alone runs of the policy: the expert and the ideal
    # follower from each of the 2 start heights (one model set).
    assert len(calls) > 100 and calls.count(0.0) == 8 + 4, "one call per tick, one t = 0 per task"
    alone = report["controller_alone"]["results"]
    assert set(alone["expert"]["external"]) == {"150", "-150"}
    assert set(alone["ideal_follower"]["external"]) == {"150", "-150"}


def test_the_policy_changes_the_outcome_and_the_runs_are_seeded(tmp_path):
    def metrics(out, policy):
        microassist.bench(_scenario(tmp_path), out, policy=policy)
        rows = list(csv.DictReader((out / "tasks.csv").open()))
        return [r for r in rows if r["condition"] == "external"]

    a = metrics(tmp_path / "r1", _nearest(0.5))
    b = metrics(tmp_path / "r2", _nearest(0.5))
    zero = metrics(tmp_path / "r3", lambda obs: np.zeros(3))
    assert a == b
    assert a != zero


def test_a_policy_exception_is_raised_after_the_run(tmp_path):
    def broken(obs):
        raise RuntimeError("policy bug")

    with pytest.raises(RuntimeError, match="policy bug"):
        microassist.bench(_scenario(tmp_path), tmp_path / "r", policy=broken)


def test_make_policy_gives_each_task_its_own_state(tmp_path):
    made = []

    def make():
        state = {"n": 0}
        made.append(state)

        def policy(obs):
            assert (state["n"] == 0) == (obs["t_s"][0] == 0.0)
            state["n"] += 1
            return np.zeros(3)

        return policy

    microassist.bench(_scenario(tmp_path), tmp_path / "r", make_policy=make)
    # one policy per task: 8 novice tasks and 4 controller-alone runs
    assert len(made) == 8 + 4
    with pytest.raises(ValueError, match="exactly one"):
        microassist.bench(_scenario(tmp_path), tmp_path / "r4")
