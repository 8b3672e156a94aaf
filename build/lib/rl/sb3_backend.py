"""The ``sb3`` backend: stock ``stable_baselines3.PPO`` on SB3's ``DummyVecEnv`` (the reference).

With ``TrainConfig.fast_update`` the same PPO update is computed faster:
torch's fused Adam kernel (with SB3's ``eps = 1e-5``, which SB3 sets only when
it is given no optimizer arguments) and no argument validation in
``torch.distributions`` while learning (SB3 builds a ``Normal`` per forward
pass). The validation switch is process-wide in torch, so
:class:`FastUpdatePPO` sets it for the duration of ``learn`` only and
restores it afterwards, also on errors. Without ``fast_update`` the model is
plain ``PPO``.
"""

from __future__ import annotations

from typing import Any

import torch
from stable_baselines3 import PPO
from stable_baselines3.common.vec_env import DummyVecEnv

from .backends import ppo_kwargs
from .config import TrainConfig

__all__ = ["BACKEND", "FastUpdatePPO", "SB3Backend"]


class FastUpdatePPO(PPO):
    """``PPO`` whose ``learn`` runs with ``torch.distributions`` argument validation off."""

    def learn(self, *args: Any, **kwargs: Any) -> FastUpdatePPO:
        """``PPO.learn``; the process-wide validation default is restored when it returns or raises."""
        before = torch.distributions.Distribution._validate_args
        torch.distributions.Distribution.set_default_validate_args(False)
        try:
            return super().learn(*args, **kwargs)
        finally:
            torch.distributions.Distribution.set_default_validate_args(before)


class SB3Backend:
    """``TrainConfig.backend = "sb3"``: ``PPO`` (or :class:`FastUpdatePPO`) on ``DummyVecEnv``."""

    name = "sb3"

    def vec_env_class(self) -> type[DummyVecEnv]:
        """SB3's ``DummyVecEnv``."""
        return DummyVecEnv

    def build(self, cfg: TrainConfig, env: Any, seed: int) -> PPO:
        """``PPO("MlpPolicy", env)`` with ``cfg``'s hyperparameters (module docstring: ``fast_update``)."""
        kwargs = ppo_kwargs(cfg, seed)
        if not cfg.fast_update:
            return PPO("MlpPolicy", env, **kwargs)
        kwargs["policy_kwargs"]["optimizer_kwargs"] = {"eps": 1e-5, "fused": True}
        return FastUpdatePPO("MlpPolicy", env, **kwargs)


BACKEND = SB3Backend()
