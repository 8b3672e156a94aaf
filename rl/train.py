"""Training: one PPO policy for one alpha on the twin (stable-baselines3).

:func:`train_policy` builds the training envs from a
:class:`twin.env.EnvConfig`, configures SB3's logger into the trial folder
(``logs/progress.csv``, plus TensorBoard event files when tensorboard is
installed, so no empty ``SB3-<time>`` folder is left in the temp directory),
and trains with the callbacks of :mod:`rl.callbacks`. :func:`save_policy`
and :func:`load_policy` save and load the policy, its Adam state and the
``VecNormalize`` statistics as data only (:mod:`rl.policy_io`:
``policy.json`` and ``policy.safetensors``; nothing is unpickled).

A conditioned trial (``conditioning``) trains on the vector env of
:func:`rl.conditioned.make_conditioned_vec_env` (alpha drawn per episode and
observed) and saves checkpoints into ``checkpoints/<timesteps>/``; a
warm-started trial (``parent``) starts from the parent's weights, Adam state
and normalization statistics (:mod:`rl.warmstart`).
"""

from __future__ import annotations

import functools
import importlib.util
import os
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from .callbacks import (
    CheckpointCallback,
    GuardCallback,
    ProgressCallback,
    ValidationCurveCallback,
)
from .config import TrainConfig
from .policy_io import POLICY_FILE, save_policy_files

__all__ = [
    "CHECKPOINT_DIR",
    "CURVE_FILE",
    "LOG_DIR",
    "POLICY_FILE",
    "TrainOutcome",
    "checkpoint_dir",
    "load_policy",
    "make_validation_evaluator",
    "save_policy",
    "train_policy",
]

LOG_DIR = "logs"
CURVE_FILE = "validation_curve.csv"
CHECKPOINT_DIR = "checkpoints"


def checkpoint_dir(trial_dir: str | os.PathLike[str], timesteps: int) -> Path:
    """``<trial_dir>/checkpoints/<timesteps, 10 digits>``: one checkpoint's policy and statistics."""
    return Path(trial_dir) / CHECKPOINT_DIR / f"{timesteps:010d}"


@dataclass
class TrainOutcome:
    """A trained policy and how it was trained."""

    model: Any
    vecnormalize: Any | None
    timesteps: int
    train_seconds: float
    curve: list[dict[str, float]] = field(default_factory=list)
    curve_eval_seconds: float = 0.0
    checkpoints: list[int] = field(default_factory=list)
    """Step counts of the checkpoints saved (:func:`checkpoint_dir`), ascending."""

    def normalize_obs(self) -> Callable[[np.ndarray], np.ndarray] | None:
        """The observation normalizer the policy expects, or ``None``."""
        return _frozen_normalizer(self.vecnormalize)


def _frozen_normalizer(vecnorm: Any | None) -> Callable[[np.ndarray], np.ndarray] | None:
    if vecnorm is None:
        return None
    vecnorm.training = False
    return vecnorm.normalize_obs


def make_validation_evaluator(
    val_env: Any,
    normalizer: Callable[[], Callable[[np.ndarray], np.ndarray] | None],
    should_stop: Callable[[], str | None] | None = None,
) -> Callable[[Any], dict[str, float]]:
    """``evaluate(model) -> objectives`` on ``val_env`` (used for the learning curve)."""
    from .evaluate import rollout

    def evaluate(model: Any) -> dict[str, float]:
        return rollout(model, val_env, normalizer(), should_stop).objectives()

    return evaluate


def _logger_formats() -> list[str]:
    formats = ["csv"]
    if importlib.util.find_spec("tensorboard") is not None:
        formats.append("tensorboard")
    return formats


def train_policy(
    cfg: TrainConfig,
    env_cfg: Any,
    seed: int,
    out_dir: str | os.PathLike[str],
    should_stop: Callable[[], str | None],
    show_bar: bool = False,
    *,
    conditioning: Any | None = None,
    parent: Any | None = None,
    extra_callbacks: Sequence[Any] = (),
) -> TrainOutcome:
    """Train PPO on ``env_cfg`` for ``cfg.total_timesteps`` steps.

    Args:
        cfg: training configuration.
        env_cfg: the training config of a described plant (:mod:`twin.plants`): a
            :class:`twin.env.EnvConfig` (alpha, FMU, references) for the 1-DoF pitch twin.
        seed: seeds PPO (torch, numpy) and the envs (env ``i`` gets ``seed + i``).
        out_dir: the trial folder (logs and the validation curve go here).
        should_stop: returns a signal name once training must stop; training
            then returns early with the steps done so far.
        show_bar: progress bar (else log lines), when ``cfg.progress`` allows.
        conditioning: a :class:`records.ConditioningConfig`: alpha drawn per episode
            (``env_cfg`` must observe alpha), checkpoints every ``checkpoint_every`` steps.
        parent: a :class:`rl.warmstart.ParentPolicy` to start from.
        extra_callbacks: more SB3 callbacks, run after the trial's own.

    Raises:
        NonFiniteError, TrainingTimeoutError: see :class:`rl.callbacks.GuardCallback`.
        twin.errors.TwinError: the FMU fails.
    """
    import torch
    from stable_baselines3.common.callbacks import CallbackList
    from stable_baselines3.common.env_util import make_vec_env
    from stable_baselines3.common.logger import configure
    from stable_baselines3.common.vec_env import VecNormalize

    from twin.plants import plant_of_config

    from .backends import backend_for
    from .evaluate import validation_env_config

    out = Path(out_dir)
    make_env = plant_of_config(env_cfg).make_env  # the 1-DoF: twin.env.Aero2PitchEnv
    torch.set_num_threads(cfg.torch_threads)
    backend = backend_for(cfg)  # rl/backends.py: builds the model, names its VecEnv class
    vec_cls = backend.vec_env_class()
    constrained = cfg.saturation_share_limit is not None
    # each training env's wrapper: the Lagrangian penalty (per weight cell when conditioned)
    penalty = None
    if constrained:
        from .constrained import SaturationPenalty

        penalty = functools.partial(SaturationPenalty, conditioning=conditioning)
    if conditioning is not None:
        from .conditioned import make_conditioned_vec_env

        vec = make_conditioned_vec_env(
            lambda: make_env(env_cfg),
            conditioning,
            cfg.n_envs,
            seed,
            vec_cls,
            cfg.gamma,
            wrapper=penalty,
        )
    else:
        vec = make_vec_env(
            lambda: make_env(env_cfg),
            n_envs=cfg.n_envs,
            seed=seed,
            vec_env_cls=vec_cls,
            wrapper_class=penalty,
        )
    vecnorm = None
    val_env = None
    try:
        if cfg.normalize:
            vec = vecnorm = VecNormalize(vec, norm_obs=True, norm_reward=True, gamma=cfg.gamma)
            if parent is not None:
                parent.load_normalization(vecnorm)
        model = backend.build(cfg, vec, seed)
        if parent is not None:
            parent.load_into(model)
        model.set_logger(configure(str(out / LOG_DIR), _logger_formats()))
        progress = cfg.progress
        bar = progress == "bar" or (progress == "auto" and show_bar)
        callbacks: list[Any] = [GuardCallback(should_stop, cfg.max_train_seconds)]
        curve_cb = None
        if cfg.eval_every > 0:
            val_env = make_env(validation_env_config(env_cfg))
            evaluator = make_validation_evaluator(
                val_env, lambda: vecnorm.normalize_obs if vecnorm is not None else None, should_stop
            )
            curve_cb = ValidationCurveCallback(cfg.eval_every, evaluator, out / CURVE_FILE)
            callbacks.append(curve_cb)
        if progress != "none":
            callbacks.append(ProgressCallback(cfg.trained_timesteps, bar))
        ckpt_cb = None
        if conditioning is not None and conditioning.checkpoint_every > 0:
            ckpt_cb = CheckpointCallback(
                conditioning.checkpoint_every,
                lambda m, n: _save_model(m, vecnorm, checkpoint_dir(out, n)),
            )
            callbacks.append(ckpt_cb)
        if constrained:
            from .conditioned import n_weight_cells
            from .constrained import LagrangeMultiplierCallback

            n_cells = 1 if conditioning is None else n_weight_cells(conditioning)
            callbacks.append(
                LagrangeMultiplierCallback(cfg.saturation_share_limit, cfg.lagrange_lr, n_cells)
            )
        callbacks.extend(extra_callbacks)
        t0 = time.perf_counter()
        try:
            model.learn(total_timesteps=cfg.total_timesteps, callback=CallbackList(callbacks))
        except BaseException as exc:
            exc.rl_timesteps = int(model.num_timesteps)  # type: ignore[attr-defined] # for the failed record
            raise
        seconds = time.perf_counter() - t0
        curve_eval = curve_cb.eval_seconds if curve_cb is not None else 0.0
        return TrainOutcome(
            model=model,
            vecnormalize=vecnorm,
            timesteps=int(model.num_timesteps),
            train_seconds=seconds - curve_eval,
            curve=list(curve_cb.rows) if curve_cb is not None else [],
            curve_eval_seconds=curve_eval,
            checkpoints=list(ckpt_cb.saved) if ckpt_cb is not None else [],
        )
    finally:
        if val_env is not None:
            val_env.close()
        vec.close()


def _save_model(model: Any, vecnormalize: Any | None, d: Path) -> dict[str, str]:
    d.mkdir(parents=True, exist_ok=True)
    return save_policy_files(model, vecnormalize, d)


def save_policy(outcome: TrainOutcome, trial_dir: str | os.PathLike[str]) -> dict[str, str]:
    """Save the policy, its Adam state and the normalization statistics (:mod:`rl.policy_io`);
    returns artifact name -> file (``policy``: ``policy.safetensors``, ``policy_meta``:
    ``policy.json``)."""
    return _save_model(outcome.model, outcome.vecnormalize, Path(trial_dir))


def load_policy(
    trial_dir: str | os.PathLike[str], env: Any
) -> tuple[Any, Callable[[np.ndarray], np.ndarray] | None]:
    """Load a trial's policy (an SB3 ``PPO``) and its observation normalizer; nothing is unpickled.

    Args:
        trial_dir: the trial folder, or a checkpoint's folder.
        env: a gymnasium env of the policy's spaces (the normalizer wraps it).

    Raises:
        PolicyNotFoundError: no saved policy in ``trial_dir``.
        PickledPolicyError: only the old, pickled files (``policy.zip``) are there.
        PolicyFileError: a policy file is damaged or does not fit ``env``.
    """
    from .policy_io import load_policy as load

    model, normalizer, _ = load(trial_dir, env)
    return model, normalizer
