"""rl.numpy_backend.LeanDummyVecEnv against SB3's DummyVecEnv (the reference), step for step."""

from __future__ import annotations

import numpy as np
import pytest
from box_env import box_vec

from rl.numpy_backend import LeanDummyVecEnv


def _vecs(twin_fmu, n_envs):
    from stable_baselines3.common.env_util import make_vec_env
    from stable_baselines3.common.vec_env import DummyVecEnv

    from twin.env import Aero2PitchEnv
    from twin.env_config import EnvConfig

    cfg = EnvConfig(
        alpha=0.4, fmu=str(twin_fmu), episode_seconds=3.0
    )  # 30 steps: several episode ends
    return [
        make_vec_env(lambda: Aero2PitchEnv(cfg), n_envs=n_envs, seed=3, vec_env_cls=cls)
        for cls in (DummyVecEnv, LeanDummyVecEnv)
    ]


def _assert_same_steps(ref, lean, actions):
    """Step both with ``actions`` (steps, envs, n_act); returns (truncations, terminations)."""
    np.testing.assert_array_equal(lean.reset(), ref.reset())
    truncations = terminations = 0
    for a in actions:
        o1, r1, d1, i1 = ref.step(a)
        o2, r2, d2, i2 = lean.step(a)
        np.testing.assert_array_equal(o2, o1)
        np.testing.assert_array_equal(r2, r1)
        np.testing.assert_array_equal(d2, d1)
        assert o2.dtype == o1.dtype and r2.dtype == r1.dtype and d2.dtype == d1.dtype
        for x, y in zip(i1, i2, strict=True):
            assert set(x) == set(y)
            for k, v in x.items():
                if k == "terminal_observation":
                    np.testing.assert_array_equal(y[k], v)
                elif k == "episode":
                    assert (y[k]["r"], y[k]["l"]) == (v["r"], v["l"])
                else:
                    assert y[k] == v, k
        for e in np.flatnonzero(d1):
            if i1[e]["TimeLimit.truncated"]:
                truncations += 1
            else:
                terminations += 1
    assert lean.reset_infos[0].keys() == ref.reset_infos[0].keys()
    return truncations, terminations


def test_steps_return_what_dummy_vec_env_returns(twin_fmu):
    ref, lean = _vecs(twin_fmu, 3)
    actions = np.random.default_rng(0).uniform(-1.2, 1.2, (75, 3, 1)).astype(np.float32)
    # episodes of 30 steps end at steps 30 and 60 in each env
    assert _assert_same_steps(ref, lean, actions) == (2 * 3, 0)


def test_steps_return_what_dummy_vec_env_returns_on_a_box_env():
    """3-d actions; episodes end by truncation and by termination."""
    from stable_baselines3.common.vec_env import DummyVecEnv

    ref, lean = (box_vec(3, 3, seed=4, vec_env_cls=cls) for cls in (DummyVecEnv, LeanDummyVecEnv))
    actions = np.random.default_rng(1).uniform(-0.6, 0.6, (100, 3, 3)).astype(np.float32)
    truncations, terminations = _assert_same_steps(ref, lean, actions)
    assert truncations > 0 and terminations > 0


def test_returned_arrays_are_not_the_reused_buffers(twin_fmu):
    _, lean = _vecs(twin_fmu, 2)
    lean.reset()
    o1, r1, d1, _ = lean.step(np.zeros((2, 1), np.float32))
    kept = o1.copy(), r1.copy(), d1.copy()
    lean.step(np.ones((2, 1), np.float32))
    for a, b in zip((o1, r1, d1), kept, strict=True):
        np.testing.assert_array_equal(a, b)


def test_dict_observations_are_refused():
    import gymnasium as gym

    class DictEnv(gym.Env):
        observation_space = gym.spaces.Dict({"x": gym.spaces.Box(-1, 1, (1,))})
        action_space = gym.spaces.Box(-1, 1, (1,))

    with pytest.raises(ValueError, match="Box observation"):
        LeanDummyVecEnv([DictEnv])
