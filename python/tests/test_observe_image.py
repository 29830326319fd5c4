"""The native operator env's opt-in microscope observation (`observe_image`): a uint8
(96, 96, 1) frame of the tick in every observation, the same as `microscope()`, absent by
default. The Gymnasium wrapper (`microassist.envs.OperateEnv`) passes the keyword through."""

import numpy as np

from microassist import _native


def args(**kw):
    return dict(
        condition="a", device=None, models=None, operator="expert", operators=None,
        initial_height_um=150.0, time_limit_s=2.0, seed=0, **kw,
    )


def test_observe_image_adds_the_microscope_frame_to_every_observation():
    env = _native.OperateEnv(args(observe_image=True))
    assert env.observe_image and env.microscope() is None
    obs, _ = env.reset(3, None)
    img = obs["microscope"]
    assert img.dtype == np.uint8 and img.shape == (96, 96, 1)
    np.testing.assert_array_equal(img, env.microscope())
    assert 0 < img.min() < img.max() < 255
    frames = [img]
    for _ in range(10):
        obs = env.step(np.array([0.0, 0.0, -1.0]))[0]
        frames.append(obs["microscope"])
    assert not np.array_equal(frames[0], frames[-1]), "the tip moved and sharpened"
    # determinism: the same seed gives the same frames
    again = _native.OperateEnv(args(observe_image=True))
    np.testing.assert_array_equal(again.reset(3, None)[0]["microscope"], frames[0])


def test_no_image_by_default():
    env = _native.OperateEnv(args())
    assert not env.observe_image
    assert "microscope" not in env.reset(3, None)[0]


def test_operate_v0_offers_the_frame_as_an_image_observation():
    import gymnasium as gym

    import microassist  # noqa: F401  (registers the envs)

    env = gym.make("microassist/Operate-v0", observe_image=True, time_limit_s=2.0)
    space = env.observation_space["microscope"]
    assert space.dtype == np.uint8 and space.shape == (96, 96, 1)
    obs, _ = env.reset(seed=3)
    assert obs["microscope"].dtype == np.uint8
    assert space.contains(obs["microscope"]) and env.observation_space.contains(obs)
    assert "microscope" not in gym.make("microassist/Operate-v0").observation_space.spaces
