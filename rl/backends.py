"""The training backends: who computes PPO, chosen by name (``TrainConfig.backend``) from one table.

A backend is the small interface :class:`Backend`: the ``VecEnv`` class the
training envs run in, and the PPO model for a config on those envs.
:func:`rl.train.train_policy` does everything else (logger, callbacks,
``learn``, saving) the same way for every backend. The table
(:data:`BACKENDS`) names the module of each backend, imported on first use,
so ``import rl.backends`` does not import torch.

======== ======================================= ===========================================
name     module                                  model
======== ======================================= ===========================================
``sb3``  :mod:`rl.sb3_backend`                   stock ``stable_baselines3.PPO`` (torch)
``numpy`` :mod:`rl.numpy_backend.backend`        :class:`rl.numpy_backend.NumpyPPO`
======== ======================================= ===========================================

``TrainConfig.algorithm = "sac"`` (backend ``sb3`` only) is built by :mod:`rl.sac_backend`
instead (:func:`backend_for`): stock ``stable_baselines3.SAC`` on ``DummyVecEnv``.
"""

from __future__ import annotations

import importlib
from typing import Any, Protocol

from .config import TrainConfig
from .errors import TrialConfigError

__all__ = ["BACKENDS", "Backend", "backend_for", "get_backend", "ppo_kwargs"]


class Backend(Protocol):
    """What :func:`rl.train.train_policy` needs from a backend."""

    name: str
    """The ``TrainConfig.backend`` value that selects it."""

    def vec_env_class(self) -> type:
        """The ``VecEnv`` class the training envs are built in (``make_vec_env``'s ``vec_env_cls``)."""
        ...

    def build(self, cfg: TrainConfig, env: Any, seed: int) -> Any:
        """An SB3 on-policy algorithm for ``cfg`` on the vectorized ``env``, seeded, ready for ``learn``."""
        ...


BACKENDS: dict[str, str] = {
    "numpy": "rl.numpy_backend.backend",
    "sb3": "rl.sb3_backend",
}
"""Backend name -> the module whose ``BACKEND`` implements it."""


def get_backend(name: str) -> Backend:
    """The backend called ``name``.

    Raises:
        TrialConfigError: no such backend (``field`` is ``"train.backend"``).
    """
    if name not in BACKENDS:
        raise TrialConfigError(
            "train.backend", f"must be one of {', '.join(BACKENDS)}, got {name!r}"
        )
    return importlib.import_module(BACKENDS[name]).BACKEND


def backend_for(cfg: TrainConfig) -> Backend:
    """The backend that trains ``cfg``: :mod:`rl.sac_backend` for ``algorithm = "sac"``, else the
    PPO backend ``cfg.backend`` names."""
    if cfg.algorithm == "sac":
        return importlib.import_module("rl.sac_backend").BACKEND
    return get_backend(cfg.backend)


def ppo_kwargs(cfg: TrainConfig, seed: int) -> dict[str, Any]:
    """The ``PPO(...)`` keyword arguments of ``cfg`` (every backend builds from these).

    Args:
        cfg: the training configuration.
        seed: PPO's seed (torch, numpy and the backend's own generators).

    Returns:
        A fresh dict (callers may add to it): the hyperparameters, gSDE, the
        policy's ``net_arch`` (separate actor and critic of ``cfg.net_arch``) and
        ``log_std_init``, CPU, silent.
    """
    return {
        "learning_rate": cfg.learning_rate,
        "n_steps": cfg.n_steps,
        "batch_size": cfg.batch_size,
        "n_epochs": cfg.n_epochs,
        "gamma": cfg.gamma,
        "gae_lambda": cfg.gae_lambda,
        "clip_range": cfg.clip_range,
        "ent_coef": cfg.ent_coef,
        "vf_coef": cfg.vf_coef,
        "max_grad_norm": cfg.max_grad_norm,
        "use_sde": cfg.use_sde,
        "sde_sample_freq": cfg.sde_sample_freq,
        "policy_kwargs": {
            "net_arch": {"pi": list(cfg.net_arch), "vf": list(cfg.net_arch)},
            "log_std_init": cfg.log_std_init,
        },
        "seed": seed,
        "device": "cpu",
        "verbose": 0,
    }
