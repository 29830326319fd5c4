"""`AssistVectorEnv`: N assistance envs stepped in Rust across cores (the GIL released), with
Gymnasium's next-step autoreset. Env i of ``reset(seed=s)`` runs the episode the single
`AssistEnv` runs with ``reset(seed=s + i)``."""

from __future__ import annotations

import numpy as np
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from . import _native
from .envs import (
    WORKSPACE_HALF_UM,
    _box,
    _seed,
    assist_arguments,
    assist_observation_space,
)


class AssistVectorEnv(VectorEnv):
    """N copies of ``microassist/Assist-v0`` with the same arguments (see `AssistEnv`)."""

    metadata = {"autoreset_mode": AutoresetMode.NEXT_STEP, "render_modes": []}

    def __init__(
        self,
        num_envs,
        operator="B",
        condition=None,
        models=None,
        operators=None,
        device=None,
        initial_height_um=150.0,
        time_limit_s=120.0,
        action="vector",
        assistance=None,
    ):
        args = assist_arguments(
            operator,
            condition,
            models,
            operators,
            device,
            initial_height_um,
            time_limit_s,
            action,
            assistance,
        )
        self._native = _native.VecAssistEnv(int(num_envs), args)
        self.num_envs = int(num_envs)
        self.single_observation_space = assist_observation_space(
            self._native.ideal_point_count, self._native.time_limit_s
        )
        bound = self._native.f_max_n if action == "force" else WORKSPACE_HALF_UM
        self.single_action_space = _box((3,), bound)
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        self.action_space = batch_space(self.single_action_space, self.num_envs)

    def _clip(self, obs):
        for k, v in obs.items():
            s = self.single_observation_space[k]
            np.clip(v, s.low, s.high, out=v)
        return obs

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        if options:
            raise ValueError("the vector env takes no reset options (set them in the constructor)")
        if isinstance(seed, (list, tuple)):
            raise ValueError("give one seed: env i gets seed + i")
        obs, info = self._native.reset(_seed(seed))
        return self._clip(obs), info

    def step(self, actions):
        a = np.ascontiguousarray(actions, dtype=np.float64).reshape(self.num_envs, 3)
        obs, r, term, trunc, info = self._native.step(a)
        return self._clip(obs), r, term, trunc, info
