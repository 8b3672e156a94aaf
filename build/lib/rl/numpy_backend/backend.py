"""The numpy backend's entry in :mod:`rl.backends`: ``NumpyPPO`` on ``LeanDummyVecEnv``."""

from __future__ import annotations

from typing import Any

from ..backends import ppo_kwargs
from ..config import TrainConfig
from .ppo import NumpyPPO
from .vec_env import LeanDummyVecEnv

__all__ = ["BACKEND", "NumpyBackend"]


class NumpyBackend:
    """``TrainConfig.backend = "numpy"``: :class:`NumpyPPO` (``fast_update`` has no effect).

    The training envs run in :class:`LeanDummyVecEnv` (``DummyVecEnv``'s values
    without its per-step deep copies); nothing process-wide is changed.
    """

    name = "numpy"

    def vec_env_class(self) -> type[LeanDummyVecEnv]:
        """``LeanDummyVecEnv``."""
        return LeanDummyVecEnv

    def build(self, cfg: TrainConfig, env: Any, seed: int) -> NumpyPPO:
        """``NumpyPPO("MlpPolicy", env)`` with ``cfg``'s hyperparameters, seeded with ``seed``."""
        return NumpyPPO("MlpPolicy", env, **ppo_kwargs(cfg, seed))


BACKEND = NumpyBackend()
