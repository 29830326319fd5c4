"""The native vector env against Gymnasium's SyncVectorEnv of the single env: same seeds and
actions give the same observations, rewards and ends, autoresets included."""

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.vector import AutoresetMode, SyncVectorEnv

import microassist


def _single(models, limit):
    return lambda: gym.make(
        "microassist/Assist-v0", operator="D", models=models, time_limit_s=limit
    ).unwrapped


@pytest.mark.parametrize("with_models", [False, True])
def test_native_vector_env_equals_sync_vector_env(with_models, models_dir):
    n, limit = 4, 1.0
    models = models_dir if with_models else None
    native = microassist.AssistVectorEnv(n, operator="D", models=models, time_limit_s=limit)
    sync = SyncVectorEnv([_single(models, limit) for _ in range(n)], autoreset_mode=AutoresetMode.NEXT_STEP)
    assert native.metadata["autoreset_mode"] == AutoresetMode.NEXT_STEP
    assert native.single_observation_space == sync.single_observation_space
    assert native.observation_space == sync.observation_space
    o1, _ = native.reset(seed=100)
    o2, _ = sync.reset(seed=100)
    for k in o2:
        np.testing.assert_array_equal(o1[k], o2[k])
    rng = np.random.default_rng(1)
    ends = 0
    for _ in range(60):  # 1 s episodes: every env ends and autoresets twice
        a = rng.uniform(-30, 30, size=(n, 3))
        r1 = native.step(a)
        r2 = sync.step(a)
        for k in r2[0]:
            np.testing.assert_array_equal(r1[0][k], r2[0][k], err_msg=k)
        np.testing.assert_array_equal(r1[1], r2[1])
        np.testing.assert_array_equal(r1[2], r2[2])
        np.testing.assert_array_equal(r1[3], r2[3])
        np.testing.assert_array_equal(r1[4]["attempts"], r2[4]["attempts"])
        ends += int(np.sum(r1[3]))
        assert native.observation_space.contains(r1[0])
    assert ends == 2 * n


def test_vector_env_refuses_wrong_shapes():
    v = microassist.AssistVectorEnv(2, time_limit_s=1.0)
    v.reset(seed=0)
    with pytest.raises(ValueError):
        v.step(np.zeros((3, 3)))


def test_native_operate_vector_env_equals_sync_vector_env():
    n, limit = 3, 1.0
    native = microassist.OperateVectorEnv(n, device="haptic", time_limit_s=limit, normalize_actions=True)
    sync = SyncVectorEnv(
        [
            lambda: gym.make(
                "microassist/Operate-v0", device="haptic", time_limit_s=limit, normalize_actions=True
            ).unwrapped
            for _ in range(n)
        ],
        autoreset_mode=AutoresetMode.NEXT_STEP,
    )
    assert native.single_observation_space == sync.single_observation_space
    assert native.single_action_space == sync.single_action_space
    o1, _ = native.reset(seed=5)
    o2, _ = sync.reset(seed=5)
    for k in o2:
        np.testing.assert_array_equal(o1[k], o2[k], err_msg=k)
    rng = np.random.default_rng(2)
    ends = 0
    for _ in range(55):
        a = rng.uniform(-1, 1, size=(n, 3)).astype(np.float32)
        r1, r2 = native.step(a), sync.step(a)
        for k in r2[0]:
            np.testing.assert_array_equal(r1[0][k], r2[0][k], err_msg=k)
        for i in (1, 2, 3):
            np.testing.assert_array_equal(r1[i], r2[i])
        ends += int(np.sum(r1[3]))
    assert ends == 2 * n
