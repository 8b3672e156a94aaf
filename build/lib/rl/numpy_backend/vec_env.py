"""A ``DummyVecEnv`` without its per-step deep copies, for the twin's envs.

SB3's ``DummyVecEnv.step_wait`` deep-copies the list of info dicts and the
observation buffer on every step. That protects against envs that reuse one
info dict across steps; :class:`twin.env.Aero2PitchEnv` builds a fresh dict
(and a fresh observation array) every step, so the copies only cost time,
a noticeable share of a step once the policy and the twin are cheap (the
numpy backend on the C FMU). :class:`LeanDummyVecEnv` returns the same
values (``tests/rl/test_vec_env.py`` compares it with ``DummyVecEnv`` step for
step, episode ends included) and copies only the arrays it reuses. Its
``step_wait`` mirrors SB3 2.9's (:mod:`rl.numpy_backend.sb3_internals`).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any

import gymnasium as gym
import numpy as np

from .sb3_internals import DummyVecEnv

__all__ = ["LeanDummyVecEnv"]


class LeanDummyVecEnv(DummyVecEnv):
    """``DummyVecEnv`` for envs with a ``Box`` observation that return a fresh info dict every step."""

    def __init__(self, env_fns: Sequence[Callable[[], gym.Env]]):
        super().__init__(list(env_fns))
        if self.keys != [None]:
            raise ValueError(
                f"LeanDummyVecEnv needs a Box observation space, got {self.observation_space}"
            )

    def step_wait(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, list[dict[str, Any]]]:
        """``DummyVecEnv.step_wait``: (observations, rewards, dones, infos) of all envs, reset at episode ends."""
        obs_buf = self.buf_obs[None]
        infos: list[dict[str, Any]] = []
        for i, env in enumerate(self.envs):
            obs, reward, terminated, truncated, info = env.step(self.actions[i])
            self.buf_rews[i] = reward
            done = terminated or truncated
            self.buf_dones[i] = done
            info["TimeLimit.truncated"] = truncated and not terminated
            if done:
                info["terminal_observation"] = obs
                obs, self.reset_infos[i] = env.reset()
            obs_buf[i] = obs
            infos.append(info)
        self.buf_infos = infos
        return obs_buf.copy(), self.buf_rews.copy(), self.buf_dones.copy(), infos
