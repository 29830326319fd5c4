"""Gymnasium environments over the Rust episode (the one `microassist episode` runs).

`AssistEnv` (``microassist/Assist-v0``): the agent is the assistance system. A scripted novice
(``operator="A"`` .. ``"F"``, or ``"expert"``) operates the haptic device; each step the agent
returns the assistance vector A(t) in µm (``action="vector"``, the default) or the force in N
(``action="force"``). The paper's rules turn A(t) into what the person gets: the force
F = f(A) of eq. 6 (f_max 0.8 N, saturating at ‖A‖ = 10 µm), the displayed P_A = P_i + A (eq. 5)
and, when a GMM is loaded (``models=DIR``), the ideal points of eq. 1 with the nearest one
highlighted and the colour band of ‖d‖.

Observation (``Dict``, float64, µm and s): ``t_s`` (1,), ``cell_top_um`` (3,) tracked cell top
P_c^top, ``pipette_um`` (3,) P_i, ``holding_um`` (3,) P_h, ``nearest_ideal_um`` (3,) the ideal
point nearest P_i (P_i itself without a GMM), ``reference_assistance_um`` (3,) the A(t) of the
reference condition (``condition="b"|"c"|"gmm_only"|"c_safe"``, zero without one), and with a GMM
``ideal_points_um`` (K, 3). Returning ``obs["reference_assistance_um"]`` each step *is* that
condition: the episode and ``info["metrics"]`` equal ``microassist episode --condition c
--models DIR --json`` for the same operator, height, seed and time limit, bit for bit.

Reward: -0.04 per tick (time is the cost), -1 per attempt classified a collision, +10 on
completion. Terminated: the polar body within ±10° of 12 or 6 o'clock. Truncated: the time
limit (``time_limit_s``, default 120 s). ``info``: ``attempts``, ``successes``, ``collisions``,
``misses``, ``completed``, ``polar_body_angle_rad`` (ground truth), and at the end ``metrics``
(the keys of ``microassist episode --json``).

`OperateEnv` (``microassist/Operate-v0``): the agent is the operator. ``device="joystick"``:
action = deflection per axis in [-1, 1] (rate control, the joystick's speed limits);
``device="haptic"``: action = the position the hand holds the stylus toward, mm from its start
(position control, 5 µm of pipette per mm; the assistance force pushes the stylus off it through
the hand's impedance of ``operator``'s profile). ``condition="a"`` shows and pushes nothing;
``"b"``, ``"c"``, ``"gmm_only"``, ``"c_safe"`` (need ``models``) run their controller on the agent's pipette.

Observation (``Dict``): ``t_s``, ``cell_top_um`` (3,) and ``polar_body_angle_rad`` (1,) from the
camera tracker (noisy, one frame late), ``pipette_um`` and ``holding_um`` (3,) from the
encoders, the display's 2-D cues ``assistance_xy_um`` (2,) (A(t) in the image plane) and
``nearest_ideal_xy_um`` (2,), ``colour`` (Discrete 5: 0 nothing shown, 1 red, 2 orange,
3 sage green, 4 green) and ``force_n`` (3,) the force on the hand (N; zero on the joystick).

Reward: the roll progress (decrease of the polar body's angle to the nearest target this tick,
rad), -1 per collision attempt, -1 per damage event of the cell, -0.04 per tick, +10 on
completion; termination and truncation as above. ``info`` as above.

Both: ``reset(seed=)`` names the episode (polar-body start, sensor noise, tremor); ``options``
``initial_height_um`` (start height over the cell top; the paper's 0, ±150, ±300) and
``initial_offset_xy_um``. ``render_mode="rgb_array"`` draws a top view; ``render_mode="rerun"``
logs every episode that ends — the 3-D scene, the display, timelines of ‖F‖ and the contacts, as
``microassist episode --rrd`` does — into a recording that ``env.close()`` writes to ``rrd=FILE``
(must not exist) or ``env.unwrapped.save_recording(FILE)`` writes anywhere (view it with
``pip install rerun-sdk==0.36.3`` and ``rerun FILE``).
"""

from __future__ import annotations

import math
import os

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from . import _native
from .render import top_view

#: Half-width of the Rust envs' workspace, µm: the bound of an `A(t)` action.
WORKSPACE_HALF_UM = float(_native.WORKSPACE_HALF_UM)
#: Positions lie within ± this of the cell's start centre, µm (the workspace plus a 2 mm margin).
POSITION_BOUND_UM = float(_native.POSITION_BOUND_UM)
#: The Phantom Premium 1.5 HF's workspace, mm (half of it each way from the stylus start).
HAPTIC_WORKSPACE_MM = tuple(_native.HAPTIC_WORKSPACE_MM)
#: The device's continuous force, N (what the hand can be pushed with at most).
DEVICE_FORCE_N = float(_native.DEVICE_CONTINUOUS_FORCE_N)


def _box(shape, bound):
    return spaces.Box(-bound, bound, shape=shape, dtype=np.float64)


def _clip(obs, space):
    """Keeps an observation inside its space (a policy can push the pipette far out)."""
    for k, v in obs.items():
        s = space[k]
        if isinstance(s, spaces.Box):
            np.clip(v, s.low, s.high, out=v)
    return obs


def _seed(seed):
    return None if seed is None else int(seed) % (1 << 64)


class _Base(gym.Env):
    metadata = {"render_modes": ["rgb_array", "rerun"], "render_fps": 25}

    def _render_setup(self, render_mode, rrd):
        if render_mode not in (None, "rgb_array", "rerun"):
            raise ValueError(f"render_mode {render_mode!r}: 'rgb_array' or 'rerun'")
        if rrd is not None and render_mode != "rerun":
            raise ValueError("rrd=FILE records with render_mode='rerun' only")
        self.render_mode = render_mode
        return {"record": render_mode == "rerun", "rrd": None if rrd is None else str(rrd)}

    def save_recording(self, path=None):
        """Writes the rerun recording (``render_mode="rerun"``) of the episodes that ended into
        ``path`` (must not exist), or into ``rrd``; returns the bytes written, or None."""
        return self._native.save_recording(None if path is None else str(path))

    def close(self):
        """Writes the rerun recording into ``rrd`` when one was named."""
        self._native.save_recording(None)
        super().close()

    def render(self):
        if self.render_mode != "rgb_array":
            return None
        scene = self._native.scene()
        return top_view(scene)

    def metrics(self):
        """The episode's metrics now (the keys of ``microassist episode --json``)."""
        return self._native.metrics()

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        obs, info = self._native.reset(_seed(seed), options)
        return _clip(obs, self.observation_space), info

    def step(self, action):
        obs, r, term, trunc, info = self._native.step(np.asarray(action, dtype=np.float64))
        return _clip(obs, self.observation_space), float(r), bool(term), bool(trunc), info


class AssistEnv(_Base):
    """The assistance env (see the module docs)."""

    def __init__(
        self,
        operator="B",
        condition=None,
        models=None,
        operators=None,
        device=None,
        initial_height_um=150.0,
        time_limit_s=120.0,
        action="vector",
        render_mode=None,
        rrd=None,
        assistance=None,
    ):
        recording = self._render_setup(render_mode, rrd)
        self._native = _native.AssistEnv(
            assist_arguments(
                operator,
                condition,
                models,
                operators,
                device,
                initial_height_um,
                time_limit_s,
                action,
                assistance,
            ),
            **recording,
        )
        self.observation_space = assist_observation_space(
            self._native.ideal_point_count, self._native.time_limit_s
        )
        if action == "force":
            f = self._native.f_max_n
            self.action_space = _box((3,), f)
        else:
            self.action_space = _box((3,), WORKSPACE_HALF_UM)



def assistance_arguments(assistance):
    """``assistance=`` as the native envs take it: ``None`` (the paper's d1, d2, β, f_max, d3),
    a path to an assistance file (an ``[assistance]`` table: what ``microassist sweep`` writes
    as ``assistance-best.toml``, or a scenario file), or a mapping with the five keys
    ``d1_um``, ``d2_um``, ``beta``, ``f_max_n``, ``d3_um``."""
    if assistance is None:
        return {}
    if isinstance(assistance, (str, os.PathLike)):
        return {"assistance_file": os.fspath(assistance)}
    keys = ("d1_um", "d2_um", "beta", "f_max_n", "d3_um")
    missing = [k for k in keys if k not in assistance]
    extra = [k for k in assistance if k not in keys]
    if missing or extra:
        raise ValueError(
            f"assistance: expected the keys {keys}; missing {missing}, unknown {extra}"
        )
    return {"assistance_params": {k: float(assistance[k]) for k in keys}}


def assist_arguments(
    operator,
    condition,
    models,
    operators,
    device,
    initial_height_um,
    time_limit_s,
    action,
    assistance=None,
):
    """The native assistance env's arguments, one dict (shared with the vector env)."""
    return dict(
        **assistance_arguments(assistance),
        operator=operator,
        condition=condition,
        models=None if models is None else str(models),
        operators=None if operators is None else str(operators),
        device=device,
        initial_height_um=float(initial_height_um),
        time_limit_s=float(time_limit_s),
        action=action,
    )


def assist_observation_space(ideal_points, time_limit_s):
    """The assistance env's observation space (module docs)."""
    b = POSITION_BOUND_UM
    d = {
        "t_s": spaces.Box(0.0, time_limit_s + 1.0, shape=(1,), dtype=np.float64),
        "cell_top_um": _box((3,), b),
        "pipette_um": _box((3,), b),
        "holding_um": _box((3,), b),
        "nearest_ideal_um": _box((3,), b),
        "reference_assistance_um": _box((3,), b),
    }
    if ideal_points:
        d["ideal_points_um"] = _box((ideal_points, 3), b)
    return spaces.Dict(d)


class OperateEnv(_Base):
    """The operator env (see the module docs)."""

    def __init__(
        self,
        condition="a",
        device=None,
        models=None,
        operator="expert",
        operators=None,
        initial_height_um=150.0,
        time_limit_s=120.0,
        render_mode=None,
        rrd=None,
        assistance=None,
    ):
        recording = self._render_setup(render_mode, rrd)
        self._native = _native.OperateEnv(
            dict(
                condition=condition,
                device=device,
                models=None if models is None else str(models),
                operator=operator,
                operators=None if operators is None else str(operators),
                initial_height_um=float(initial_height_um),
                time_limit_s=float(time_limit_s),
                **assistance_arguments(assistance),
            ),
            **recording,
        )
        b = POSITION_BOUND_UM
        self.observation_space = spaces.Dict(
            {
                "t_s": spaces.Box(0.0, time_limit_s + 1.0, shape=(1,), dtype=np.float64),
                "cell_top_um": _box((3,), b),
                "polar_body_angle_rad": spaces.Box(
                    -2 * math.pi, 4 * math.pi, shape=(1,), dtype=np.float64
                ),
                "pipette_um": _box((3,), b),
                "holding_um": _box((3,), b),
                "assistance_xy_um": _box((2,), b),
                "nearest_ideal_xy_um": _box((2,), b),
                "colour": spaces.Discrete(5),
                "force_n": _box((3,), DEVICE_FORCE_N),
            }
        )
        if self._native.device == "joystick":
            self.action_space = _box((3,), 1.0)
        else:
            half = np.array(HAPTIC_WORKSPACE_MM) / 2.0
            self.action_space = spaces.Box(-half, half, dtype=np.float64)

