"""What RL libraries expect (tools venv): stable-baselines3's `check_env` passes with warnings as
errors on both envs in their documented SB3 configuration (``normalize_actions=True``), and
``gymnasium.make_vec(..., vectorization_mode="vector_entry_point")`` builds the native vector
envs with the registered ``max_episode_steps``."""

import warnings

import gymnasium as gym
import numpy as np
import pytest
from stable_baselines3.common.env_checker import check_env

import microassist

pytestmark = pytest.mark.tools

SB3_CONFIGS = [
    ("microassist/Assist-v0", dict(operator="C", models="synthetic", condition="c", flatten_ideal_points=True)),
    ("microassist/Assist-v0", dict(operator="A", flatten_ideal_points=True)),
    ("microassist/Assist-v0", dict(operator="B", models="synthetic", action="force", flatten_ideal_points=True)),
    ("microassist/Operate-v0", dict(device="haptic")),
    ("microassist/Operate-v0", dict(device="joystick")),
    ("microassist/Operate-v0", dict(device="haptic", condition="c", models="synthetic")),
]


@pytest.mark.parametrize("env_id,kwargs", SB3_CONFIGS)
def test_sb3_check_env_passes_without_warnings(env_id, kwargs):
    env = gym.make(env_id, normalize_actions=True, time_limit_s=3.0, **kwargs)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        check_env(env, warn=True)
    assert env.action_space.dtype == np.float32
    assert env.action_space.low.min() == -1.0 and env.action_space.high.max() == 1.0
    for s in env.observation_space.spaces.values():
        if isinstance(s, gym.spaces.Box):
            assert s.dtype == np.float32
    obs, _ = env.reset(seed=0)
    assert env.observation_space.contains(obs)


def test_the_physical_spaces_are_float32_too():
    env = gym.make("microassist/Assist-v0", operator="A", time_limit_s=1.0)
    assert env.action_space.dtype == np.float32
    assert env.action_space.high[0] == microassist.envs.WORKSPACE_HALF_UM
    obs, _ = env.reset(seed=0)
    assert all(v.dtype == np.float32 for v in obs.values())


def test_normalized_actions_are_scaled_to_the_physical_bounds():
    env = gym.make("microassist/Operate-v0", device="haptic", normalize_actions=True).unwrapped
    half = np.array(microassist.envs.HAPTIC_WORKSPACE_MM) / 2
    np.testing.assert_allclose(env.physical_action([1.0, -1.0, 0.5]), [half[0], -half[1], 0.5 * half[2]])
    # out of [-1, 1]: clipped to the bound, never beyond it
    np.testing.assert_allclose(env.physical_action([3.0, 0.0, -7.0]), [half[0], 0.0, -half[2]])
    a = gym.make("microassist/Assist-v0", normalize_actions=True, action_bound_um=20.0).unwrapped
    np.testing.assert_allclose(a.physical_action([0.5, -1.0, 0.0]), [10.0, -20.0, 0.0])


@pytest.mark.parametrize("env_id", ["microassist/Assist-v0", "microassist/Operate-v0"])
def test_registration_has_max_episode_steps_and_a_vector_entry_point(env_id):
    spec = gym.spec(env_id)
    assert spec.max_episode_steps == 3000 == microassist.max_episode_steps(120.0)
    assert spec.vector_entry_point is not None
    env = gym.make(env_id)
    assert env.spec.max_episode_steps == 3000


@pytest.mark.parametrize(
    "env_id,native,kwargs",
    [
        ("microassist/Assist-v0", microassist.AssistVectorEnv, dict(operator="D", models="synthetic", flatten_ideal_points=True)),
        ("microassist/Operate-v0", microassist.OperateVectorEnv, dict(device="joystick")),
    ],
)
def test_make_vec_vector_entry_point_equals_the_single_envs(env_id, native, kwargs):
    n = 3
    vec = gym.make_vec(
        env_id,
        num_envs=n,
        vectorization_mode="vector_entry_point",
        normalize_actions=True,
        max_episode_steps=25,  # 1 s at 25 Hz: every env ends and autoresets
        **kwargs,
    )
    assert isinstance(vec.unwrapped, native)
    sync = gym.make_vec(
        env_id,
        num_envs=n,
        vectorization_mode="sync",
        vector_kwargs={"autoreset_mode": gym.vector.AutoresetMode.NEXT_STEP},
        normalize_actions=True,
        time_limit_s=1.0,
        **kwargs,
    )
    assert vec.single_observation_space == sync.single_observation_space
    assert vec.single_action_space == sync.single_action_space
    o1, _ = vec.reset(seed=10)
    o2, _ = sync.reset(seed=10)
    for k in o2:
        np.testing.assert_array_equal(o1[k], o2[k], err_msg=k)
    rng = np.random.default_rng(3)
    ends = 0
    for _ in range(55):
        a = rng.uniform(-1, 1, size=(n, 3)).astype(np.float32)
        r1, r2 = vec.step(a), sync.step(a)
        for k in r2[0]:
            np.testing.assert_array_equal(r1[0][k], r2[0][k], err_msg=k)
        for i in (1, 2, 3):
            np.testing.assert_array_equal(r1[i], r2[i])
        ends += int(np.sum(r1[2] | r1[3]))
        assert vec.observation_space.contains(r1[0])
    assert ends == 2 * n
