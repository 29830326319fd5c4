"""Gymnasium's own env checker on both envs, seeded reproduction, rendering and the refusals."""

import os

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import microassist


def _check(env):
    # check_env resets and steps with sampled actions; it also renders rgb_array
    check_env(env.unwrapped, skip_render_check=False)


@pytest.mark.parametrize("action", ["vector", "force"])
def test_assist_env_passes_the_gymnasium_checker(action, models_dir):
    env = gym.make(
        "microassist/Assist-v0",
        operator="C",
        models=models_dir,
        action=action,
        time_limit_s=4.0,
        render_mode="rgb_array",
    )
    _check(env)
    obs, _ = env.reset(seed=1)
    assert obs["ideal_points_um"].shape[1] == 3


def test_assist_env_without_models_has_no_ideal_points():
    env = gym.make("microassist/Assist-v0", operator="A", time_limit_s=2.0)
    _check(env)
    obs, _ = env.reset(seed=3)
    assert "ideal_points_um" not in obs
    np.testing.assert_array_equal(obs["nearest_ideal_um"], obs["pipette_um"])


@pytest.mark.parametrize("device,condition", [("joystick", "a"), ("haptic", "a"), ("haptic", "c")])
def test_operate_env_passes_the_gymnasium_checker(device, condition, models_dir):
    env = gym.make(
        "microassist/Operate-v0",
        device=device,
        condition=condition,
        models=models_dir if condition != "a" else None,
        time_limit_s=3.0,
        render_mode="rgb_array",
    )
    _check(env)


def _rollout(env, seed, actions):
    obs, _ = env.reset(seed=seed)
    out = [obs]
    for a in actions:
        obs, r, term, trunc, info = env.step(a)
        out.append((obs, r, term, trunc, info))
        if term or trunc:
            break
    return out


def _same(a, b):
    if isinstance(a, dict):
        assert a.keys() == b.keys()
        for k in a:
            _same(a[k], b[k])
    elif isinstance(a, (tuple, list)):
        assert len(a) == len(b)
        for x, y in zip(a, b):
            _same(x, y)
    elif isinstance(a, np.ndarray):
        np.testing.assert_array_equal(a, b)
    else:
        assert a == b


def test_reset_with_a_seed_reproduces_the_episode():
    env = gym.make("microassist/Operate-v0", device="joystick", time_limit_s=3.0)
    rng = np.random.default_rng(0)
    actions = rng.uniform(-1, 1, size=(60, 3))
    first = _rollout(env, 42, actions)
    second = _rollout(env, 42, actions)
    _same(first, second)
    other = _rollout(env, 43, actions)
    assert not np.array_equal(first[0]["cell_top_um"], other[0]["cell_top_um"])


def test_operate_env_moves_the_tip_and_reports_force_only_on_the_haptic_device(models_dir):
    env = gym.make(
        "microassist/Operate-v0", device="haptic", condition="c", models=models_dir, time_limit_s=2.0
    )
    obs0, _ = env.reset(seed=5)
    obs = obs0
    for _ in range(20):
        obs, *_ = env.step(np.array([0.0, 0.0, -10.0]))
    # 10 mm of stylus = 50 µm of pipette (5 µm/mm); the hand lags its reference
    assert obs["pipette_um"][2] < obs0["pipette_um"][2] - 10.0
    assert np.linalg.norm(obs["force_n"]) > 0.0
    assert obs["colour"] in (1, 2, 3, 4)
    joy = gym.make("microassist/Operate-v0", device="joystick", time_limit_s=2.0)
    o, _ = joy.reset(seed=5)
    o, *_ = joy.step(np.array([0.0, 0.0, -1.0]))
    np.testing.assert_array_equal(o["force_n"], np.zeros(3))
    assert o["colour"] == 0


def test_episode_end_carries_the_metrics_and_further_steps_are_refused():
    env = gym.make("microassist/Assist-v0", operator="B", time_limit_s=1.0)
    env.reset(seed=2)
    for n in range(1, 100):
        _, _, term, trunc, info = env.step(np.zeros(3))
        if term or trunc:
            break
    assert n == 25 and trunc
    assert info["metrics"]["completion_time_s"] == 1.0
    assert set(info) >= {"attempts", "collisions", "successes", "misses", "metrics"}
    with pytest.raises(ValueError, match="ended"):
        env.unwrapped.step(np.zeros(3))


def test_render_draws_the_cell():
    env = gym.make("microassist/Assist-v0", operator="B", time_limit_s=1.0, render_mode="rgb_array")
    env.reset(seed=0)
    img = env.render()
    assert img.shape == (256, 256, 3) and img.dtype == np.uint8
    # the cell's fill colour is at the centre, the background at a corner
    assert tuple(img[128, 128]) != tuple(img[2, 2])


def test_bad_arguments_name_what_is_wrong(models_dir):
    with pytest.raises(ValueError, match="operator"):
        gym.make("microassist/Assist-v0", operator="Z")
    with pytest.raises(ValueError, match="models"):
        gym.make("microassist/Assist-v0", condition="c")
    with pytest.raises(ValueError, match="device"):
        gym.make("microassist/Operate-v0", device="mouse")
    env = gym.make("microassist/Assist-v0", operator="B", time_limit_s=1.0)
    with pytest.raises(ValueError, match="before reset"):
        env.unwrapped.step(np.zeros(3))
    env.reset(seed=0)
    with pytest.raises(ValueError, match="3 components"):
        env.step(np.zeros(2))


@pytest.mark.parametrize("env_id", ["microassist/Assist-v0", "microassist/Operate-v0"])
def test_rerun_render_mode_writes_every_ended_episode(env_id, tmp_path, models_dir):
    path = tmp_path / "episodes.rrd"
    kwargs = {"models": models_dir, "condition": "c"} if env_id.endswith("Operate-v0") else {"models": models_dir}
    env = gym.make(env_id, time_limit_s=1.0, render_mode="rerun", rrd=path, **kwargs)
    for seed in (1, 2):
        env.reset(seed=seed)
        done = False
        while not done:
            _, _, term, trunc, _ = env.step(np.zeros(3))
            done = term or trunc
    assert env.render() is None
    assert not path.exists(), "written by close"
    env.close()
    assert path.stat().st_size > 1000
    with pytest.raises(ValueError, match="exists"):
        gym.make(env_id, render_mode="rerun", rrd=path, **kwargs)
    with pytest.raises(ValueError, match="rerun"):
        gym.make(env_id, rrd=tmp_path / "other.rrd")
    # without rrd: save_recording writes where asked
    env = gym.make(env_id, time_limit_s=1.0, render_mode="rerun", **kwargs)
    env.reset(seed=3)
    done = False
    while not done:
        _, _, term, trunc, _ = env.step(np.zeros(3))
        done = term or trunc
    assert env.unwrapped.save_recording(tmp_path / "one.rrd") > 1000


ASSISTANCE = """# a sweep's point
[assistance]
d1_um = 90.0
d2_um = 20.0
beta = 0.9
f_max_n = 0.3
d3_um = 25.0
"""


def test_assistance_file_or_values_set_the_envs_parameters(tmp_path, models_dir):
    path = tmp_path / "assistance.toml"
    path.write_text(ASSISTANCE)
    values = dict(d1_um=90.0, d2_um=20.0, beta=0.9, f_max_n=0.3, d3_um=25.0)
    for assistance in (path, str(path), values):
        env = gym.make(
            "microassist/Assist-v0",
            operator="B",
            condition="c",
            models=models_dir,
            action="force",
            time_limit_s=3.0,
            assistance=assistance,
        )
        assert env.unwrapped._native.f_max_n == 0.3
        np.testing.assert_array_equal(env.action_space.high, np.full(3, 0.3, dtype=np.float32))
        obs, _ = env.reset(seed=2)
        done = False
        while not done:
            obs, _, term, trunc, _ = env.step(np.zeros(3))
            done = term or trunc
    # The vector env and the operator env take it too; the operator feels at most f_max.
    v = microassist.AssistVectorEnv(2, operator="B", action="force", assistance=values)
    np.testing.assert_array_equal(v.single_action_space.high, np.full(3, 0.3, dtype=np.float32))
    op = gym.make(
        "microassist/Operate-v0",
        condition="c",
        models=models_dir,
        time_limit_s=2.0,
        assistance=path,
    )
    obs, _ = op.reset(seed=1)
    for _ in range(30):
        obs, *_ = op.step(np.zeros(3))
        # float32 observations: 0.3 N rounds to 0.30000001
        assert np.linalg.norm(obs["force_n"].astype(np.float64)) <= float(np.float32(0.3)) * (1 + 1e-6)


def test_a_bad_assistance_names_the_file_line_and_key(tmp_path):
    path = tmp_path / "assistance.toml"
    path.write_text(ASSISTANCE.replace("beta = 0.9", "beta = -0.9"))
    with pytest.raises(ValueError, match=r"assistance\.toml:5:.*assistance\.beta"):
        gym.make("microassist/Assist-v0", assistance=path)
    with pytest.raises(ValueError, match="missing"):
        gym.make("microassist/Assist-v0", assistance={"d1_um": 60.0})


def test_default_models_train_once_into_the_cache(tmp_path):
    d = microassist.default_models(cache_dir=tmp_path)
    report = os.path.join(d, "training-report.json")
    assert os.path.isfile(os.path.join(d, "gmm.json")) and os.path.isfile(report)
    mtime = os.path.getmtime(report)
    assert microassist.default_models(cache_dir=tmp_path) == d
    assert os.path.getmtime(report) == mtime  # reused, not trained again
    env = gym.make("microassist/Assist-v0", models=d, condition="c", time_limit_s=1.0)
    obs, _ = env.reset(seed=0)
    assert obs["ideal_points_um"].shape[1] == 3


def test_synthetic_models_by_name():
    env = gym.make("microassist/Assist-v0", models="synthetic", condition="c", time_limit_s=1.0)
    obs, info = env.reset(seed=0)
    assert "ideal_points_um" in obs
    assert info["reference_assistance_um"].dtype == np.float64
