"""A tiny pure-numpy gymnasium env with ``Box`` spaces of any action dimension, for backend tests.

A noisy linear system ``x' = 0.9 x + B a + 0.05 w`` (``x`` in R^4, ``a`` in
R^n_act, fixed random ``B``), reward ``-|x|^2 - 0.1 |a|^2``. An episode ends
by truncation after ``horizon`` steps, or by termination when ``|x|_inf``
exceeds 2 (so both of SB3's episode-end paths occur). The action bounds differ
per dimension, so clipping is exercised dimension by dimension. It returns a
fresh observation array and info dict every step, as ``LeanDummyVecEnv`` requires.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import gymnasium as gym
import numpy as np

N_OBS = 4


class BoxEnv(gym.Env):
    """The linear system of the module docstring with ``n_act`` action dimensions."""

    def __init__(self, n_act: int = 2, horizon: int = 20):
        self.n_act = n_act
        self.horizon = horizon
        self.observation_space = gym.spaces.Box(-np.inf, np.inf, (N_OBS,), np.float32)
        low = np.array([-1.0, -2.0, -0.5, -1.5][:n_act], np.float32)
        high = np.array([1.0, 0.5, 2.0, 1.5][:n_act], np.float32)
        self.action_space = gym.spaces.Box(low, high, dtype=np.float32)
        self._B = np.random.default_rng(123).normal(0.0, 0.5, (N_OBS, n_act))
        self._x = np.zeros(N_OBS)
        self._t = 0

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        super().reset(seed=seed)
        self._x = self.np_random.uniform(-1.0, 1.0, N_OBS)
        self._t = 0
        return self._x.astype(np.float32), {}

    def step(self, action: np.ndarray) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        a = np.asarray(action, np.float64)
        self._x = 0.9 * self._x + self._B @ a + 0.05 * self.np_random.standard_normal(N_OBS)
        self._t += 1
        reward = -float(self._x @ self._x) - 0.1 * float(a @ a)
        terminated = bool(np.abs(self._x).max() > 2.0)
        truncated = self._t >= self.horizon
        return self._x.astype(np.float32), reward, terminated, truncated, {}


def box_vec(
    n_envs: int, n_act: int = 2, seed: int = 0, vec_env_cls: type | None = None, horizon: int = 20
) -> Any:
    """``make_vec_env`` of ``n_envs`` :class:`BoxEnv` (SB3's ``DummyVecEnv`` unless given)."""
    from stable_baselines3.common.env_util import make_vec_env
    from stable_baselines3.common.vec_env import DummyVecEnv

    make: Callable[[], gym.Env] = lambda: BoxEnv(n_act, horizon)  # noqa: E731
    return make_vec_env(make, n_envs=n_envs, seed=seed, vec_env_cls=vec_env_cls or DummyVecEnv)
