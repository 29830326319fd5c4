"""microassist from Python: Gymnasium environments of assisted oocyte micromanipulation and the
benchmark with your own assistance policy, all stepping the Rust crates (no physics or operator
logic in Python).

- ``gymnasium.make("microassist/Assist-v0", operator="B", ...)``: the agent is the assistance
  (`microassist.envs.AssistEnv`).
- ``gymnasium.make("microassist/Operate-v0", device="haptic", ...)``: the agent is the operator
  (`microassist.envs.OperateEnv`).
- ``microassist.AssistVectorEnv(64, ...)``, ``microassist.OperateVectorEnv(64, ...)``: N envs
  stepped in Rust across cores (also ``gymnasium.make_vec(id, n,
  vectorization_mode="vector_entry_point")``).
- ``microassist.default_models()``: the default models directory (trained on first use, cached).
- ``microassist.bench(scenario, out, policy=f, models=...)``: a scenario's conditions plus
  ``external`` (your policy) into the same report.
"""

from __future__ import annotations

import gymnasium as gym

from . import _native
from .envs import (
    CONTROL_HZ,
    TIME_LIMIT_S,
    AssistEnv,
    OperateEnv,
    default_models,
    max_episode_steps,
    models_argument,
)
from .vector import AssistVectorEnv, OperateVectorEnv

__version__ = _native.__version__
write_synthetic_models = _native.write_synthetic_models
operator_names = _native.operator_names


def bench(scenario, out, policy=None, *, make_policy=None, models=None):
    """Runs ``scenario`` (a scenario file) into the report folder ``out`` (must not exist or be
    empty) with the condition ``external``: ``policy(obs) -> A(t)`` (µm, 3 numbers) called every
    control tick with the keys of Assist-v0's observation (``ideal_points_um`` and
    ``nearest_ideal_um`` from the run's GMM), or ``make_policy()`` returning one policy per task.
    ``models``: a models directory, ``"trained"`` (`default_models`) or ``"synthetic"``
    (untrained; default: the scenario's ``[models]``).
    The report (``report.md``, ``report.json``, ``tasks.csv``, figures) is the benchmark's, with
    ``external`` as a column and in the Steel-Dwass tests. Returns ``{"out", "written",
    "episodes", "wall_s"}``."""
    return _native.bench(
        str(scenario),
        str(out),
        policy=policy,
        make_policy=make_policy,
        models=models_argument(models),
    )


def _register():
    """Registers both ids with their single and vector entry points and the protocol's
    ``max_episode_steps`` (120 s at 25 Hz = 3000)."""
    ids = {
        "microassist/Assist-v0": ("envs:AssistEnv", "vector:AssistVectorEnv"),
        "microassist/Operate-v0": ("envs:OperateEnv", "vector:OperateVectorEnv"),
    }
    for env_id, (entry, vector_entry) in ids.items():
        if env_id not in gym.registry:
            gym.register(
                id=env_id,
                entry_point=f"microassist.{entry}",
                vector_entry_point=f"microassist.{vector_entry}",
                max_episode_steps=max_episode_steps(TIME_LIMIT_S),
            )


_register()

__all__ = [
    "CONTROL_HZ",
    "TIME_LIMIT_S",
    "AssistEnv",
    "OperateEnv",
    "AssistVectorEnv",
    "OperateVectorEnv",
    "bench",
    "default_models",
    "max_episode_steps",
    "operator_names",
    "write_synthetic_models",
]
