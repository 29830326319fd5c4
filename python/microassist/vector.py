"""Native vector envs: N envs stepped in Rust across cores (the GIL released), with Gymnasium's
next-step autoreset. `AssistVectorEnv` is N ``microassist/Assist-v0``, `OperateVectorEnv` N
``microassist/Operate-v0``; env i of ``reset(seed=s)`` runs the episode the single env runs with
``reset(seed=s + i)``. They are the registered ``vector_entry_point`` of both ids::

    gymnasium.make_vec("microassist/Assist-v0", num_envs=8, vectorization_mode="vector_entry_point")
"""

from __future__ import annotations

from typing import Any

import numpy as np
from gymnasium import spaces
from numpy.typing import ArrayLike
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from . import _native
from .envs import (
    CONTROL_HZ,
    TIME_LIMIT_S,
    WORKSPACE_HALF_UM,
    _seed,
    assist_action_bound,
    assist_arguments,
    assist_observation_space,
    operate_action_bounds,
    operate_arguments,
    operate_observation_space,
)


def _time_limit(time_limit_s, max_episode_steps):
    """The time limit a vector env runs with: ``time_limit_s``, or shorter when
    ``max_episode_steps`` (one step per 40 ms control tick) ends episodes first."""
    t = float(time_limit_s)
    if max_episode_steps is not None:
        steps = int(max_episode_steps)
        if steps < 1:
            raise ValueError(f"max_episode_steps {steps}: expected at least 1")
        t = min(t, steps / CONTROL_HZ)
    return t


class _NativeVector(VectorEnv):
    metadata = {"autoreset_mode": AutoresetMode.NEXT_STEP, "render_modes": []}

    def _spaces(self, obs_space, low, high, normalize):
        self.num_envs = int(self._native.num_envs)
        self.single_observation_space = obs_space
        low = np.asarray(low, dtype=np.float64)
        high = np.asarray(high, dtype=np.float64)
        self.normalize_actions = bool(normalize)
        self._mid = 0.5 * (high + low)
        self._half = 0.5 * (high - low)
        if normalize:
            self.single_action_space = spaces.Box(-1.0, 1.0, shape=(3,), dtype=np.float32)
        else:
            self.single_action_space = spaces.Box(
                low.astype(np.float32), high.astype(np.float32), dtype=np.float32
            )
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        self.action_space = batch_space(self.single_action_space, self.num_envs)

    def _obs32(self, obs):
        if getattr(self, "_flat", False) and "ideal_points_um" in obs:
            obs["ideal_points_um"] = obs["ideal_points_um"].reshape(self.num_envs, -1)
        for k, v in obs.items():
            s = self.single_observation_space[k]
            if isinstance(s, spaces.Box):
                v = v.astype(np.float32)
                np.clip(v, s.low, s.high, out=v)
                obs[k] = v
        return obs

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[dict[str, Any], dict[str, Any]]:
        """Resets every env: env i with ``seed + i`` (one int; None: each continues its own
        sequence). Takes no ``options`` (set them in the constructor). Returns ``(obs,
        infos)``, each observation key with a leading axis of N."""
        super().reset(seed=seed)
        if options:
            raise ValueError("the vector env takes no reset options (set them in the constructor)")
        if isinstance(seed, (list, tuple)):
            raise ValueError("give one seed: env i gets seed + i")
        obs, info = self._native.reset(_seed(seed))
        return self._obs32(obs), info

    def physical_actions(self, actions: ArrayLike) -> np.ndarray:
        """The actions (N, 3) in physical units, float64, as the Rust envs get them."""
        a = np.asarray(actions, dtype=np.float64).reshape(self.num_envs, 3)
        if self.normalize_actions:
            a = self._mid + self._half * np.clip(a, -1.0, 1.0)
        return np.ascontiguousarray(a)

    def step(
        self, actions: ArrayLike
    ) -> tuple[dict[str, Any], np.ndarray, np.ndarray, np.ndarray, dict[str, Any]]:
        """Steps every env with its row of ``actions`` (N, 3) (an env that ended at the last
        step is reset instead, reward 0). Returns ``(obs, rewards, terminations, truncations,
        infos)``; ``infos`` has ``attempts``, ``successes``, ``collisions``, ``misses``."""
        obs, r, term, trunc, info = self._native.step(self.physical_actions(actions))
        return self._obs32(obs), r, term, trunc, info


class AssistVectorEnv(_NativeVector):
    """N copies of ``microassist/Assist-v0`` with the same arguments (`AssistEnv`: the same
    spaces, units, reward and ``normalize_actions``), stepped in Rust. ``max_episode_steps``
    (what ``gymnasium.make_vec`` passes from the registration) shortens ``time_limit_s`` to
    ``steps / 25 Hz`` when it is the shorter."""

    def __init__(
        self,
        num_envs,
        operator="B",
        condition=None,
        models=None,
        operators=None,
        device=None,
        initial_height_um=150.0,
        time_limit_s=TIME_LIMIT_S,
        action="vector",
        assistance=None,
        normalize_actions=False,
        action_bound_um=WORKSPACE_HALF_UM,
        flatten_ideal_points=False,
        max_episode_steps=None,
    ):
        args = assist_arguments(
            operator,
            condition,
            models,
            operators,
            device,
            initial_height_um,
            _time_limit(time_limit_s, max_episode_steps),
            action,
            assistance,
        )
        self._native = _native.VecAssistEnv(int(num_envs), args)
        self._flat = bool(flatten_ideal_points)
        bound = assist_action_bound(action, self._native.f_max_n, action_bound_um)
        self._spaces(
            assist_observation_space(
                self._native.ideal_point_count, self._native.time_limit_s, self._flat
            ),
            np.full(3, -bound),
            np.full(3, bound),
            normalize_actions,
        )


class OperateVectorEnv(_NativeVector):
    """N copies of ``microassist/Operate-v0`` with the same arguments (`OperateEnv`: the same
    spaces, units, reward and ``normalize_actions``), stepped in Rust; ``max_episode_steps`` as
    in `AssistVectorEnv`."""

    def __init__(
        self,
        num_envs,
        condition="a",
        device=None,
        models=None,
        operator="expert",
        operators=None,
        initial_height_um=150.0,
        time_limit_s=TIME_LIMIT_S,
        assistance=None,
        normalize_actions=False,
        max_episode_steps=None,
    ):
        args = operate_arguments(
            condition,
            device,
            models,
            operator,
            operators,
            initial_height_um,
            _time_limit(time_limit_s, max_episode_steps),
            assistance,
        )
        self._native = _native.VecOperateEnv(int(num_envs), args)
        self._spaces(
            operate_observation_space(self._native.time_limit_s),
            *operate_action_bounds(self._native.device),
            normalize_actions,
        )
