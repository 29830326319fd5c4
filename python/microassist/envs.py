"""Gymnasium environments over the Rust episode (the one `microassist episode` runs).

`AssistEnv` (``microassist/Assist-v0``): the agent is the assistance system. A scripted novice
(``operator="A"`` .. ``"F"``, or ``"expert"``) operates the haptic device; each step the agent
returns the assistance vector A(t) in µm (``action="vector"``, the default) or the force in N
(``action="force"``). The paper's rules turn A(t) into what the person gets: the force
F = f(A) of eq. 6 (f_max 0.8 N, saturating at ‖A‖ = 10 µm), the displayed P_A = P_i + A (eq. 5)
and, when a GMM is loaded (``models=DIR``), the ideal points of eq. 1 with the nearest one
highlighted and the colour band of ‖d‖.

Observation (``Dict`` of float32 ``Box``; µm and s; the Rust side computes in float64 and the
env rounds to float32 at the boundary): ``t_s`` (1,), ``cell_top_um`` (3,) tracked cell top
P_c^top, ``pipette_um`` (3,) P_i, ``holding_um`` (3,) P_h, ``nearest_ideal_um`` (3,) the ideal
point nearest P_i (P_i itself without a GMM), ``reference_assistance_um`` (3,) the A(t) of the
reference condition (``condition="b"|"c"|"gmm_only"|"c_safe"``, zero without one), and with a GMM
``ideal_points_um`` (K, 3). Returning ``info["reference_assistance_um"]`` (the same A(t) in
float64; the observation's is rounded to float32, within 1e-3 µm of it) each step *is* that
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

Actions (both envs): a float32 ``Box`` in physical units by default; with
``normalize_actions=True`` (the configuration for stable-baselines3 and other RL libraries) the
action space is ``Box(-1, 1, (3,), float32)`` and the env scales each component by its physical
bound (Assist-v0: ±``action_bound_um`` µm, default ±3000 µm, the workspace half-width, or
±f_max N with ``action="force"``; Operate-v0: the joystick's ±1 as is, the haptic stylus
±(workspace/2) mm per axis). Steps per episode: at most ``ceil(time_limit_s × 25 Hz)`` (one step
per control tick); the registered ``max_episode_steps`` is 3000 = 120 s × 25 Hz (pass
``max_episode_steps=`` to ``gymnasium.make`` with a longer ``time_limit_s``).

Models: ``models=DIR`` (a models directory: ``microassist train`` or a benchmark's output),
``models="trained"`` (the package's default: the scripted expert's demonstrations trained with
the paper's 2 × 32 LSTM on first use, about 15 s, cached; `default_models`), or
``models="synthetic"`` (seeded *untrained* models: plumbing and tests only, never results).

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
import shutil
import tempfile

from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from numpy.typing import ArrayLike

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


#: The envs' control rate, Hz: one step per control tick.
CONTROL_HZ = float(_native.CONTROL_HZ)
#: The protocol's time limit, s (docs/DESIGN.md, "Episodes, attempts, metrics").
TIME_LIMIT_S = 120.0


def max_episode_steps(time_limit_s: float = TIME_LIMIT_S) -> int:
    """Steps of an episode that runs into the time limit (one per control tick)."""
    return int(math.ceil(float(time_limit_s) * CONTROL_HZ))


def _f32(shape, value):
    return np.full(shape, value, dtype=np.float32)


def _box(shape, bound):
    return spaces.Box(_f32(shape, -bound), _f32(shape, bound), dtype=np.float32)


def _obs32(obs, space):
    """The observation in its space: its dtype (float32; the microscope frame uint8), clipped
    to the bounds (a policy can push the pipette far out)."""
    for k, v in obs.items():
        s = space[k]
        if isinstance(s, spaces.Box):
            v = v.astype(s.dtype)
            np.clip(v, s.low, s.high, out=v)
            obs[k] = v
    return obs


def _seed(seed):
    return None if seed is None else int(seed) % (1 << 64)


def default_models(seed: int = 0, cache_dir: str | os.PathLike[str] | None = None) -> str:
    """The package's default models directory, trained on first use: the scripted expert's
    demonstrations (seed ``seed``; the paper's 1470 + 630 samples) and the GMM and both LSTMs
    trained on them with the paper's 2 × 32 architecture, as ``microassist demo --seed S`` then
    ``microassist train --seed S`` (about 15 s on 2 cores), into
    ``cache_dir`` (default ``$MICROASSIST_CACHE`` or ``~/.cache/microassist``)
    ``/models-<version>-seed<S>``; later calls return the cached folder. Returns the path."""
    root = cache_dir or os.environ.get("MICROASSIST_CACHE") or os.path.join(
        os.path.expanduser("~"), ".cache", "microassist"
    )
    out = os.path.join(root, f"models-{_native.__version__}-seed{int(seed)}")
    if os.path.isfile(os.path.join(out, "training-report.json")):
        return out
    os.makedirs(root, exist_ok=True)
    tmp = tempfile.mkdtemp(prefix=".models-", dir=root)
    try:
        _native.train_models(tmp, int(seed))
        try:
            os.rename(tmp, out)
        except OSError:
            # another process trained the same set first (same seed, same bytes)
            if not os.path.isfile(os.path.join(out, "training-report.json")):
                raise
    finally:
        if os.path.isdir(tmp):
            shutil.rmtree(tmp)
    return out


def models_argument(models: str | os.PathLike[str] | None) -> str | None:
    """``models=`` as the native side takes it: ``None``, ``"synthetic"``, or a directory
    (``"trained"``: `default_models`, trained on first use)."""
    if models is None:
        return None
    if isinstance(models, str) and models == "trained":
        return default_models()
    return os.fspath(models)


class _Base(gym.Env):
    metadata = {"render_modes": ["rgb_array", "rerun"], "render_fps": 25}

    def _render_setup(self, render_mode, rrd):
        if render_mode not in (None, "rgb_array", "rerun"):
            raise ValueError(f"render_mode {render_mode!r}: 'rgb_array' or 'rerun'")
        if rrd is not None and render_mode != "rerun":
            raise ValueError("rrd=FILE records with render_mode='rerun' only")
        self.render_mode = render_mode
        return {"record": render_mode == "rerun", "rrd": None if rrd is None else str(rrd)}

    def _action_setup(self, low, high, normalize):
        """The action space: ``Box(low, high)`` in physical units, or ``Box(-1, 1)`` scaled to
        it (``normalize``)."""
        low = np.asarray(low, dtype=np.float64)
        high = np.asarray(high, dtype=np.float64)
        self.normalize_actions = bool(normalize)
        self._action_low, self._action_high = low, high
        if normalize:
            self.action_space = spaces.Box(-1.0, 1.0, shape=low.shape, dtype=np.float32)
        else:
            self.action_space = spaces.Box(
                low.astype(np.float32), high.astype(np.float32), dtype=np.float32
            )

    def physical_action(self, action: ArrayLike) -> np.ndarray:
        """The action in physical units (µm, N or mm, float64) as the Rust env gets it: the
        normalised action scaled to the bounds with ``normalize_actions=True`` (values outside
        [-1, 1] are clipped), else the action itself."""
        a = np.asarray(action, dtype=np.float64).reshape(-1)
        if not self.normalize_actions:
            return a
        a = np.clip(a, -1.0, 1.0)
        mid = 0.5 * (self._action_high + self._action_low)
        half = 0.5 * (self._action_high - self._action_low)
        return mid + half * a

    def save_recording(self, path: str | os.PathLike[str] | None = None) -> int | None:
        """Writes the rerun recording (``render_mode="rerun"``) of the episodes that ended into
        ``path`` (must not exist), or into ``rrd``; returns the bytes written, or None."""
        return self._native.save_recording(None if path is None else str(path))

    def close(self):
        """Writes the rerun recording into ``rrd`` when one was named."""
        self._native.save_recording(None)
        super().close()

    def render(self) -> np.ndarray | None:
        """``render_mode="rgb_array"``: the top view of the last tick, uint8 (256, 256, 3)
        (``microassist.render.top_view``); otherwise None (``"rerun"`` logs on its own)."""
        if self.render_mode != "rgb_array":
            return None
        scene = self._native.scene()
        return top_view(scene)

    def metrics(self) -> dict[str, Any]:
        """The episode's metrics now (the keys of ``microassist episode --json``)."""
        return self._native.metrics()

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[dict[str, Any], dict[str, Any]]:
        """Starts an episode: ``seed`` names it (polar-body start, sensor noise, tremor;
        None continues the env's seed sequence); ``options``: ``initial_height_um`` (µm over
        the cell top) and ``initial_offset_xy_um`` (2 numbers, µm). Returns ``(obs, info)``."""
        super().reset(seed=seed)
        obs, info = self._native.reset(_seed(seed), options)
        self._exact(obs, info)
        return _obs32(obs, self.observation_space), info

    def _exact(self, obs, info):
        """Keeps what needs float64 precision in ``info`` before the observation is rounded."""

    def step(self, action: ArrayLike) -> tuple[dict[str, Any], float, bool, bool, dict[str, Any]]:
        """One control tick (40 ms) with ``action`` (see `action_space`). Returns ``(obs,
        reward, terminated, truncated, info)``; ``info["metrics"]`` once the episode ended."""
        obs, r, term, trunc, info = self._native.step(self.physical_action(action))
        self._exact(obs, info)
        return _obs32(obs, self.observation_space), float(r), bool(term), bool(trunc), info


class AssistEnv(_Base):
    """``microassist/Assist-v0``: the agent is the assistance system; a scripted novice
    operates the haptic device.

    Observation space: ``Dict`` of float32 ``Box`` (µm, s): ``t_s`` (1,) in [0, limit + 1] s;
    ``cell_top_um``, ``pipette_um``, ``holding_um``, ``nearest_ideal_um``,
    ``reference_assistance_um`` (3,) each within ±5000 µm of the cell's start centre; with a
    GMM ``ideal_points_um`` (K, 3), or (3K,) with ``flatten_ideal_points=True``.

    Action space (float32, (3,)): the assistance vector A(t), µm, in ±``action_bound_um``
    (default 3000, the workspace half-width) with ``action="vector"``, or the force on the
    hand, N, in ±f_max with ``action="force"``; with ``normalize_actions=True``
    ``Box(-1, 1)`` scaled by the env to those bounds.

    The stable-baselines3 configuration (``check_env`` passes without warnings; use
    ``MultiInputPolicy``): ``normalize_actions=True, flatten_ideal_points=True``.

    Reward per 40 ms tick: −0.04 (time), −1 per attempt classified a collision, +10 on
    completion. Terminated: the polar body within ±10° of 12 or 6 o'clock. Truncated: after
    ``time_limit_s`` (s; 120 s = 3000 steps).

    Arguments: ``operator`` (``"A"``–``"F"`` novices, ``"expert"``), ``condition`` (the
    reference whose A(t) is ``reference_assistance_um``: ``"b"``, ``"c"``, ``"gmm_only"``,
    ``"c_safe"``, or None), ``models`` (a directory, ``"trained"`` or ``"synthetic"``; module
    docs), ``operators`` (a profiles file), ``device`` (``"haptic"`` default, ``"joystick"``),
    ``initial_height_um`` (µm over the cell top), ``time_limit_s``, ``action``,
    ``normalize_actions``, ``action_bound_um``, ``flatten_ideal_points``, ``render_mode`` (``"rgb_array"``,
    ``"rerun"``), ``rrd`` (the recording's file), ``assistance`` (d1, d2, β, f_max, d3: a file
    or a dict; `assistance_arguments`)."""

    def __init__(
        self,
        operator="B",
        condition=None,
        models=None,
        operators=None,
        device=None,
        initial_height_um=150.0,
        time_limit_s=TIME_LIMIT_S,
        action="vector",
        render_mode=None,
        rrd=None,
        assistance=None,
        normalize_actions=False,
        action_bound_um=WORKSPACE_HALF_UM,
        flatten_ideal_points=False,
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
        self.flatten_ideal_points = bool(flatten_ideal_points)
        self.observation_space = assist_observation_space(
            self._native.ideal_point_count, self._native.time_limit_s, self.flatten_ideal_points
        )
        bound = assist_action_bound(action, self._native.f_max_n, action_bound_um)
        self._action_setup(np.full(3, -bound), np.full(3, bound), normalize_actions)

    def _exact(self, obs, info):
        # the reference's A(t) in float64: returning it reproduces the condition bit for bit
        info["reference_assistance_um"] = obs["reference_assistance_um"].copy()
        if self.flatten_ideal_points and "ideal_points_um" in obs:
            obs["ideal_points_um"] = obs["ideal_points_um"].reshape(-1)

    def last_output(self) -> dict[str, Any] | None:
        """What the person got at the last step: ``force_n`` (3,) N and the displayed
        ``assistance_position_um`` (3,) µm, ``colour`` (0–4); None before the first step."""
        return self._native.last_output()


def assist_action_bound(action, f_max_n, action_bound_um):
    """The bound of Assist-v0's action per axis: f_max (N) for ``action="force"``, else
    ``action_bound_um`` (µm; at most the workspace half-width, 3000 µm)."""
    if action == "force":
        return float(f_max_n)
    b = float(action_bound_um)
    if not (0.0 < b <= WORKSPACE_HALF_UM):
        raise ValueError(
            f"action_bound_um {b}: expected a bound in (0, {WORKSPACE_HALF_UM}] µm"
        )
    return b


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
        models=models_argument(models),
        operators=None if operators is None else str(operators),
        device=device,
        initial_height_um=float(initial_height_um),
        time_limit_s=float(time_limit_s),
        action=action,
    )


def assist_observation_space(ideal_points, time_limit_s, flatten_ideal_points=False):
    """The assistance env's observation space (`AssistEnv`); ``flatten_ideal_points``:
    ``ideal_points_um`` of shape (3K,) (x, y, z of each point in turn) instead of (K, 3)."""
    b = POSITION_BOUND_UM
    d = {
        "t_s": spaces.Box(_f32(1, 0.0), _f32(1, time_limit_s + 1.0), dtype=np.float32),
        "cell_top_um": _box((3,), b),
        "pipette_um": _box((3,), b),
        "holding_um": _box((3,), b),
        "nearest_ideal_um": _box((3,), b),
        "reference_assistance_um": _box((3,), b),
    }
    if ideal_points:
        shape = (3 * ideal_points,) if flatten_ideal_points else (ideal_points, 3)
        d["ideal_points_um"] = _box(shape, b)
    return spaces.Dict(d)


def operate_observation_space(time_limit_s, observe_image=False):
    """The operator env's observation space (`OperateEnv`); with ``observe_image`` the
    microscope frame ``"microscope"`` too."""
    b = POSITION_BOUND_UM
    extra = {}
    if observe_image:
        n = _native.MICROSCOPE_FRAME_PX
        extra["microscope"] = spaces.Box(0, 255, (n, n, 1), dtype=np.uint8)
    return spaces.Dict(
        {
            **extra,
            "t_s": spaces.Box(_f32(1, 0.0), _f32(1, time_limit_s + 1.0), dtype=np.float32),
            "cell_top_um": _box((3,), b),
            "polar_body_angle_rad": spaces.Box(
                _f32(1, -2 * math.pi), _f32(1, 4 * math.pi), dtype=np.float32
            ),
            "pipette_um": _box((3,), b),
            "holding_um": _box((3,), b),
            "assistance_xy_um": _box((2,), b),
            "nearest_ideal_xy_um": _box((2,), b),
            "colour": spaces.Discrete(5),
            "force_n": _box((3,), DEVICE_FORCE_N),
        }
    )


def operate_action_bounds(device):
    """Operate-v0's physical action bounds per axis, ``(low, high)``: the joystick's
    deflection ±1 (dimensionless) or the stylus ±(workspace/2), mm."""
    if device == "joystick":
        return np.full(3, -1.0), np.full(3, 1.0)
    half = np.array(HAPTIC_WORKSPACE_MM, dtype=np.float64) / 2.0
    return -half, half


def operate_arguments(
    condition,
    device,
    models,
    operator,
    operators,
    initial_height_um,
    time_limit_s,
    assistance,
    observe_image=False,
):
    """The native operator env's arguments, one dict (shared with the vector env)."""
    return dict(
        observe_image=bool(observe_image),
        condition=condition,
        device=device,
        models=models_argument(models),
        operator=operator,
        operators=None if operators is None else str(operators),
        initial_height_um=float(initial_height_um),
        time_limit_s=float(time_limit_s),
        **assistance_arguments(assistance),
    )


class OperateEnv(_Base):
    """``microassist/Operate-v0``: the agent is the operator; it commands the device under a
    condition's assistance.

    Observation space: ``Dict``: float32 ``Box`` ``t_s`` (1,) s; ``cell_top_um`` (3,) µm and
    ``polar_body_angle_rad`` (1,) rad in [−2π, 4π] from the camera tracker (noisy, one frame
    late); ``pipette_um``, ``holding_um`` (3,) µm from the encoders; the display's
    ``assistance_xy_um`` and ``nearest_ideal_xy_um`` (2,) µm; ``colour`` ``Discrete(5)``
    (0 nothing shown, 1 red, 2 orange, 3 sage green, 4 green); ``force_n`` (3,) N on the hand
    (±the device's continuous force; zero on the joystick).

    Action space (float32, (3,)): ``device="joystick"``: deflection per axis in [−1, 1] (rate
    control); ``device="haptic"``: the stylus position the hand holds, mm from its start,
    within ±(workspace/2) per axis (5 µm of pipette per mm); ``normalize_actions=True``:
    ``Box(-1, 1)`` scaled by the env to those bounds. The stable-baselines3 configuration
    (``check_env`` passes without warnings; ``MultiInputPolicy``): ``normalize_actions=True``.

    Reward per 40 ms tick: roll progress (rad gained toward 12/6 o'clock), −1 per collision
    attempt, −1 per damage event, −0.04 (time), +10 on completion. Termination and truncation
    as `AssistEnv`.

    Arguments: ``condition`` (``"a"`` nothing shown or pushed; ``"b"``, ``"c"``,
    ``"gmm_only"``, ``"c_safe"`` need ``models``), ``device`` (the condition's own without
    one), ``models``, ``operator`` (whose hand and perception: ``"expert"`` default),
    ``operators``, ``initial_height_um``, ``time_limit_s``, ``render_mode``, ``rrd``,
    ``assistance``, ``normalize_actions``, ``observe_image`` (``True``: the observation also has
    ``"microscope"``, the synthetic brightfield frame of the scene from the objective, uint8
    ``Box(0, 255, (96, 96, 1))``, 0 black … 255 white, row 0 at +y; defocus blur grows with
    each object's distance from the focal plane: docs/DESIGN.md)."""

    def __init__(
        self,
        condition="a",
        device=None,
        models=None,
        operator="expert",
        operators=None,
        initial_height_um=150.0,
        time_limit_s=TIME_LIMIT_S,
        render_mode=None,
        rrd=None,
        assistance=None,
        normalize_actions=False,
        observe_image=False,
    ):
        recording = self._render_setup(render_mode, rrd)
        self._native = _native.OperateEnv(
            operate_arguments(
                condition,
                device,
                models,
                operator,
                operators,
                initial_height_um,
                time_limit_s,
                assistance,
                observe_image,
            ),
            **recording,
        )
        self.observation_space = operate_observation_space(
            self._native.time_limit_s, observe_image
        )
        self._action_setup(*operate_action_bounds(self._native.device), normalize_actions)
