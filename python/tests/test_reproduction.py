"""Conditions (b) and (c) run through Assist-v0 — the agent returning the reference's own A(t)
each tick — reproduce `microassist episode ... --json` bit for bit for the same seed."""

import json
import subprocess

import gymnasium as gym
import numpy as np
import pytest

import microassist  # noqa: F401


def _cli_metrics(cli, models, condition, operator, height, seed, limit):
    out = subprocess.run(
        [
            cli, "episode", "--operator", operator, "--condition", condition,
            "--models", str(models), "--initial-height-um", str(height),
            "--seed", str(seed), "--time-limit-s", str(limit), "--json",
        ],
        check=True, capture_output=True, text=True,
    ).stdout
    m = json.loads(out)
    for k in ("operator", "condition", "device", "initial_height_um", "seed", "polar_body_start_deg"):
        m.pop(k)
    return m


@pytest.mark.parametrize(
    "condition,operator,height,seed",
    [("c", "B", 150.0, 7), ("b", "E", -150.0, 3), ("c", "A", 0.0, 21)],
)
def test_reference_condition_through_the_env_equals_the_cli(
    cli, models_dir, condition, operator, height, seed
):
    limit = 20.0
    want = _cli_metrics(cli, models_dir, condition, operator, height, seed, limit)
    env = gym.make(
        "microassist/Assist-v0", operator=operator, condition=condition, models=models_dir,
        initial_height_um=height, time_limit_s=limit,
    )
    obs, info = env.reset(seed=seed)
    while True:
        # the float64 A(t) (the observation's is float32)
        np.testing.assert_allclose(obs["reference_assistance_um"], info["reference_assistance_um"], rtol=1e-6, atol=1e-3)
        obs, _, term, trunc, info = env.step(info["reference_assistance_um"])
        if term or trunc:
            break
    assert info["metrics"] == want
    # and a different agent is a different episode
    obs, info = env.reset(seed=seed)
    while True:
        obs, _, term, trunc, info = env.step(-info["reference_assistance_um"])
        if term or trunc:
            break
    assert info["metrics"] != want
