"""``TrainConfig.algorithm = "sac"``: stock ``stable_baselines3.SAC`` on SB3's ``DummyVecEnv``.

The off-policy algorithm of the trial: a squashed Gaussian actor and two Q-networks, each of
``net_arch`` (ReLU, SB3's default), a replay buffer of ``buffer_size`` transitions, an update of
``gradient_steps`` gradient steps every ``train_freq`` steps per env after ``learning_starts``
random steps, the entropy coefficient tuned automatically towards SB3's target entropy
(``-dim(action)``). Conditioning, normalization, checkpoints, the learning curve and the
progress and guard callbacks are :func:`rl.train.train_policy`'s, as for PPO; the saved policy
is described in :mod:`rl.policy_meta` (``algorithm "SAC"``).
"""

from __future__ import annotations

from typing import Any

from stable_baselines3 import SAC
from stable_baselines3.common.vec_env import DummyVecEnv

from .config import TrainConfig

__all__ = ["BACKEND", "SACBackend", "sac_kwargs"]


def sac_kwargs(cfg: TrainConfig, seed: int | None) -> dict[str, Any]:
    """The ``SAC(...)`` keyword arguments of ``cfg``."""
    return {
        "learning_rate": cfg.learning_rate,
        "buffer_size": cfg.buffer_size,
        "learning_starts": cfg.learning_starts,
        "batch_size": cfg.batch_size,
        "tau": cfg.tau,
        "gamma": cfg.gamma,
        "train_freq": cfg.train_freq,
        "gradient_steps": cfg.gradient_steps,
        "policy_kwargs": {"net_arch": list(cfg.net_arch)},
        "seed": seed,
        "device": "cpu",
        "verbose": 0,
    }


class SACBackend:
    """``algorithm = "sac"``: ``SAC("MlpPolicy", env)`` on ``DummyVecEnv``."""

    name = "sac"

    def vec_env_class(self) -> type[DummyVecEnv]:
        """SB3's ``DummyVecEnv``."""
        return DummyVecEnv

    def build(self, cfg: TrainConfig, env: Any, seed: int) -> SAC:
        """``SAC("MlpPolicy", env)`` with ``cfg``'s hyperparameters."""
        return SAC("MlpPolicy", env, **sac_kwargs(cfg, seed))


BACKEND = SACBackend()
