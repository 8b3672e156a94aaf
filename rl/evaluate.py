"""Policy evaluation: the deterministic validation rollout and its objectives.

The objectives come from the raw signals of the validation trace, never from
the reward:

* ``tracking_error_deg`` = mean over the profile's steps of
  ``|theta_deg - theta_ref_deg|``,
* ``power_w`` = mean over the profile's steps of the electrical power.

The validation env is ``EnvConfig(reference="validation",
init_theta_deg=0.0, episode_seconds=80.0, actuator_info=True)`` with the
trial's alpha, FMU, plant, reward weights and safety layer: 800 steps of
0.1 s from rest. Its trace also holds the optional columns
(:data:`records.TRACE_OPTIONAL_COLUMNS`: currents, safety layer) the env
reports, from which :meth:`ValidationTrace.actuator_metrics` computes what the
policy asked of the actuator (:mod:`rl.actuator`).
"""

from __future__ import annotations

import csv
import os
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from records import TRACE_COLUMNS, TRACE_OPTIONAL_COLUMNS, atomic_text_file
from twin.objectives import mean_power_w, tracking_error_deg

from .errors import NonFiniteError, TrialInterrupted

__all__ = [
    "ValidationTrace",
    "deterministic_actor",
    "episode_infos",
    "read_trace",
    "rollout",
    "validation_env_config",
    "write_trace_csv",
]


def validation_env_config(train_env_config: Any) -> Any:
    """The validation twin of a training :class:`twin.env.EnvConfig` (same alpha, FMU, plant):
    :meth:`twin.env_config.EnvConfig.validation_twin`."""
    return train_env_config.validation_twin()


@dataclass(frozen=True)
class ValidationTrace:
    """One validation rollout: ``n`` steps, each column an ``n`` float64 array.

    The :data:`records.TRACE_COLUMNS` always; each of :data:`records.TRACE_OPTIONAL_COLUMNS`
    where the env reported it, else ``None``.
    """

    time_s: np.ndarray
    theta_deg: np.ndarray
    theta_ref_deg: np.ndarray
    u_v: np.ndarray
    power_w: np.ndarray
    i0_a: np.ndarray | None = None
    i1_a: np.ndarray | None = None
    i0_start_a: np.ndarray | None = None
    i1_start_a: np.ndarray | None = None
    u_cmd_v: np.ndarray | None = None
    rate_clip_v: np.ndarray | None = None
    current_clip_v: np.ndarray | None = None

    def __len__(self) -> int:
        return len(self.time_s)

    @property
    def columns(self) -> tuple[str, ...]:
        """The columns this trace holds, in file order."""
        present = tuple(c for c in TRACE_OPTIONAL_COLUMNS if getattr(self, c) is not None)
        return TRACE_COLUMNS + present

    def actuator_metrics(self, u_max_v: float, i_max_a: float) -> dict[str, float | None]:
        """The :class:`records.ActuatorMetrics` fields (:func:`rl.actuator.actuator_metrics`).

        Args:
            u_max_v: the amplifier's voltage limit [V].
            i_max_a: the amplifier's current limit [A].
        """
        from .actuator import actuator_metrics

        return actuator_metrics(self, u_max_v=u_max_v, i_max_a=i_max_a)

    @property
    def tracking_error_deg(self) -> float:
        """Mean ``|theta - theta_ref|`` [deg]."""
        return tracking_error_deg(self.theta_deg, self.theta_ref_deg)

    @property
    def mean_power_w(self) -> float:
        """Mean electrical power [W]."""
        return mean_power_w(self.power_w)

    def objectives(self) -> dict[str, float]:
        """``{"tracking_error_deg": f1, "power_w": f2}``, both minimized.

        Raises:
            NonFiniteError: a signal of the trace is NaN or infinite.
        """
        for col in TRACE_COLUMNS:
            bad = np.flatnonzero(~np.isfinite(getattr(self, col)))
            if bad.size:
                raise NonFiniteError(f"validation {col}", int(bad[0]))
        return {"tracking_error_deg": self.tracking_error_deg, "power_w": self.mean_power_w}

    def to_csv(self, path: str | os.PathLike[str]) -> Path:
        """Write the trace as CSV (header :attr:`columns`) atomically."""
        return write_trace_csv(path, {c: getattr(self, c) for c in self.columns})


def write_trace_csv(path: str | os.PathLike[str], columns: dict[str, np.ndarray]) -> Path:
    """Write equally long columns as CSV (header: their names, in order), each value as
    ``repr(float)``, atomically."""
    path = Path(path)
    with atomic_text_file(path, newline="") as f:
        w = csv.writer(f)
        w.writerow(list(columns))
        for row in zip(*columns.values(), strict=True):
            w.writerow([repr(float(x)) for x in row])
    return path


def read_trace(path: str | os.PathLike[str]) -> ValidationTrace:
    """Read a trace written by :meth:`ValidationTrace.to_csv` (the optional columns it has)."""
    with open(path, newline="", encoding="utf-8") as f:
        reader = csv.DictReader(f)
        rows = list(reader)
        header = reader.fieldnames or []
    columns = TRACE_COLUMNS + tuple(c for c in TRACE_OPTIONAL_COLUMNS if c in header)
    return ValidationTrace(**{c: np.array([float(r[c]) for r in rows]) for c in columns})


def deterministic_actor(model: Any) -> Callable[[np.ndarray], np.ndarray]:
    """``act(obs) -> action``: ``model.predict(obs, deterministic=True)[0]`` for one observation.

    For SB3's ``ActorCriticPolicy`` with a Gaussian action (what every trial
    trains) it runs the same torch operations as ``predict`` (float32 input,
    features, actor MLP, ``action_net``: the distribution's mode is that mean;
    then clipping to the action space) without ``predict``'s per-call
    bookkeeping, so its actions are bit for bit ``predict``'s
    (``tests/rl/test_evaluate.py``). SAC's ``SACPolicy`` runs its ``predict``'s operations too
    (actor MLP, ``mu``, ``tanh``, the action space's unscaling); any other policy falls back to
    ``predict``.
    """
    import torch
    from stable_baselines3.common.distributions import DiagGaussianDistribution
    from stable_baselines3.common.policies import ActorCriticPolicy, BaseModel

    policy = model.policy
    plain = (
        isinstance(policy, ActorCriticPolicy)
        and type(policy)._predict is ActorCriticPolicy._predict
        and type(policy).get_distribution is ActorCriticPolicy.get_distribution
        and isinstance(policy.action_dist, DiagGaussianDistribution)
        and not policy.squash_output
    )
    if not plain:
        return _squashed_actor(model) or (lambda obs: model.predict(obs, deterministic=True)[0])
    low, high = policy.action_space.low, policy.action_space.high
    features = policy.pi_features_extractor
    actor, head = policy.mlp_extractor.forward_actor, policy.action_net
    policy.set_training_mode(False)

    def act(obs: np.ndarray) -> np.ndarray:
        with torch.no_grad():
            x = torch.as_tensor(np.asarray(obs), dtype=torch.float32).reshape(1, -1)
            # BaseModel.extract_features, as get_distribution calls it (preprocess, then features)
            mean = head(actor(BaseModel.extract_features(policy, x, features)))
        return np.clip(mean.numpy().reshape(policy.action_space.shape), low, high)

    return act


def _squashed_actor(model: Any) -> Callable[[np.ndarray], np.ndarray] | None:
    """SAC's deterministic action as its ``predict`` computes it (``tanh`` of the actor's mean,
    unscaled to the action space in float32), for a plain ``SACPolicy`` without gSDE; else None."""
    import torch
    from stable_baselines3.common.policies import BaseModel
    from stable_baselines3.sac.policies import Actor, SACPolicy

    policy = model.policy
    if not (type(policy) is SACPolicy and type(policy.actor) is Actor and not policy.actor.use_sde):
        return None
    actor = policy.actor
    low, high = policy.action_space.low, policy.action_space.high
    policy.set_training_mode(False)

    def act(obs: np.ndarray) -> np.ndarray:
        with torch.no_grad():
            x = torch.as_tensor(np.asarray(obs), dtype=torch.float32).reshape(1, -1)
            features = BaseModel.extract_features(actor, x, actor.features_extractor)
            a = torch.tanh(actor.mu(actor.latent_pi(features)))
        a = a.numpy().reshape(policy.action_space.shape)
        return low + (0.5 * (a + 1.0) * (high - low))  # BasePolicy.unscale_action

    return act


def rollout(
    model: Any,
    env: Any,
    normalize_obs: Callable[[np.ndarray], np.ndarray] | None = None,
    should_stop: Callable[[], str | None] | None = None,
    options: dict[str, Any] | None = None,
) -> ValidationTrace:
    """Run the deterministic policy for one episode of ``env``.

    Args:
        model: a stable-baselines3 model (actions as ``predict(obs, deterministic=True)``,
            computed by :func:`deterministic_actor`).
        env: a gymnasium env (the validation :class:`twin.env.Aero2PitchEnv`);
            reset here (``seed=0``), not closed.
        normalize_obs: ``VecNormalize.normalize_obs`` when training used it.
        should_stop: returns a signal name when the trial must stop.
        options: passed to ``env.reset``, e.g. ``{"alpha": 0.3}`` for a conditioned policy.

    Raises:
        TrialInterrupted: ``should_stop`` said so.
        NonFiniteError: the env returned a non-finite observation.
    """
    rows: dict[str, list[float]] = {c: [] for c in TRACE_COLUMNS}
    for info in episode_infos(model, env, normalize_obs, should_stop, options):
        for c in TRACE_COLUMNS:
            rows[c].append(float(info[c]))
        for c in TRACE_OPTIONAL_COLUMNS:  # those the env reports (actuator_info, safety layer)
            if c in info:
                rows.setdefault(c, []).append(float(info[c]))
    return ValidationTrace(**{c: np.asarray(v, dtype=np.float64) for c, v in rows.items()})


def episode_infos(
    model: Any,
    env: Any,
    normalize_obs: Callable[[np.ndarray], np.ndarray] | None = None,
    should_stop: Callable[[], str | None] | None = None,
    options: dict[str, Any] | None = None,
) -> Iterator[dict[str, Any]]:
    """The ``info`` of every step of one deterministic episode of ``env`` (reset here with
    ``seed=0`` and ``options``, not closed): the loop of :func:`rollout`, for any env.

    Raises:
        TrialInterrupted: ``should_stop`` said so.
        NonFiniteError: the env returned a non-finite observation.
    """
    obs, _ = env.reset(seed=0, options=options)
    act = deterministic_actor(model)
    k = 0
    while True:
        if should_stop is not None and (sig := should_stop()):
            raise TrialInterrupted(sig)
        if not np.all(np.isfinite(obs)):
            raise NonFiniteError("validation observation", k)
        x = normalize_obs(obs) if normalize_obs is not None else obs
        action = act(x)
        obs, _, terminated, truncated, info = env.step(action)
        yield info
        k += 1
        if terminated or truncated:
            return
