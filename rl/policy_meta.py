"""``policy.json``: the data half of a saved policy, and its strict schema.

:class:`PolicyMeta` is what ``policy.json`` may hold (format ``rl-policy``,
version 1): the ``ActorCriticPolicy``'s constructor arguments (SB3's names;
the activation from :data:`ACTIVATIONS`, the feature extractor and the
optimizer allow-listed to SB3's defaults), the observation and action
spaces, PPO's hyperparameters and ``num_timesteps``, the ``VecNormalize``
settings and statistics (float64, exact through JSON's shortest round-trip
decimals) or ``null``, Adam's parameter groups, and for a converted slot
the sha256 of the pickled files it came from. :class:`SACPolicyMeta` is the same for a
SAC policy (``algorithm "SAC"``: the ``SACPolicy``'s arguments and SAC's hyperparameters under
``sac``, no Adam state). :func:`describe` writes either from a model, :func:`parse_meta` reads
it: unknown keys, unknown names,
duplicate keys, wrong types and non-finite numbers are refused with one
line naming the field. Nothing here imports torch.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Annotated, Any, Literal

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, ValidationError, model_validator

from .errors import PolicyFileError

__all__ = [
    "ACTIVATIONS",
    "DAMAGED",
    "FORMAT",
    "BoxSpec",
    "NormSpec",
    "PolicyMeta",
    "PolicySpec",
    "RMSSpec",
    "SACPolicyMeta",
    "describe",
    "first_error",
    "meta_model",
    "parse_meta",
]

FORMAT = "rl-policy"
ACTIVATIONS = ("Tanh", "ReLU", "ELU", "LeakyReLU", "GELU", "SiLU")
"""Activation names a policy may name (classes of ``torch.nn``)."""
DAMAGED = "re-train the trial (python -m rl train --force) or restore the file from a copy"
"""What to do about a damaged policy file (the end of its error line)."""

Count = Annotated[int, Field(ge=0)]
Width = Annotated[int, Field(ge=1)]
Bound = float | Literal["inf", "-inf"]
GroupValue = bool | int | float | str | None | list[int] | list[float]


class _Data(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True, strict=True, allow_inf_nan=False)


class BoxSpec(_Data):
    """A ``gymnasium.spaces.Box``: shape, dtype, bounds flattened (``"inf"``/``"-inf"`` unbounded)."""

    shape: list[Count]
    dtype: Literal["float32", "float64"]
    low: list[Bound]
    high: list[Bound]

    @model_validator(mode="after")
    def _sizes(self) -> BoxSpec:
        n = int(np.prod(self.shape))
        if len(self.low) != n or len(self.high) != n:
            raise ValueError(f"low and high need {n} entries for shape {self.shape}")
        return self

    def to_box(self) -> Any:
        """The ``gymnasium.spaces.Box``."""
        from gymnasium.spaces import Box

        def arr(v: list[Any]) -> np.ndarray:
            return np.array([float(x) for x in v], self.dtype).reshape(self.shape)

        return Box(arr(self.low), arr(self.high), tuple(self.shape), np.dtype(self.dtype))


class NetArch(_Data):
    pi: list[Width]
    vf: list[Width]


class _PolicyArgs(_Data):
    """The arguments every saved policy class has (SB3's names)."""

    activation_fn: Literal[ACTIVATIONS]  # type: ignore[valid-type]
    log_std_init: float
    use_expln: bool
    share_features_extractor: bool
    normalize_images: bool
    features_extractor: Literal["FlattenExtractor"]
    optimizer: Literal["Adam"]
    optimizer_kwargs: dict[str, bool | float | None | list[float]]


class PolicySpec(_PolicyArgs):
    """The ``ActorCriticPolicy`` arguments besides the spaces (SB3's names)."""

    net_arch: list[Width] | NetArch
    ortho_init: bool
    use_sde: bool
    squash_output: bool
    full_std: bool


class QNetArch(_Data):
    pi: list[Width]
    qf: list[Width]


class SACPolicySpec(_PolicyArgs):
    """The ``SACPolicy`` arguments besides the spaces (SB3's names)."""

    net_arch: list[Width] | QNetArch
    use_sde: Literal[False]
    clip_mean: float
    n_critics: Width


class SACSpec(_Data):
    """SAC's hyperparameters, its entropy coefficient when saved, and ``num_timesteps``."""

    n_envs: Width
    buffer_size: Width
    learning_starts: Count
    batch_size: Width
    tau: float
    gamma: float
    train_freq: Width
    gradient_steps: int
    target_update_interval: Width
    target_entropy: float
    ent_coef: Annotated[float, Field(gt=0.0)]
    learning_rate: float | None
    num_timesteps: Count


class PPOSpec(_Data):
    """PPO's hyperparameters (a schedule that is not a constant is ``null``)."""

    n_envs: Width
    n_steps: Width
    batch_size: Width
    n_epochs: Width
    gamma: float
    gae_lambda: float
    ent_coef: float
    vf_coef: float
    max_grad_norm: float
    normalize_advantage: bool
    sde_sample_freq: int
    target_kl: float | None
    learning_rate: float | None
    clip_range: float | None
    clip_range_vf: float | None
    num_timesteps: Count


class RMSSpec(_Data):
    """A ``RunningMeanStd``: mean and variance flattened, float64."""

    shape: list[Count]
    mean: list[float]
    var: list[Annotated[float, Field(ge=0.0)]]
    count: Annotated[float, Field(gt=0.0)]

    @model_validator(mode="after")
    def _sizes(self) -> RMSSpec:
        if len(self.mean) != int(np.prod(self.shape)) or len(self.var) != len(self.mean):
            raise ValueError(f"mean and var need {int(np.prod(self.shape))} entries")
        return self

    def build(self) -> Any:
        from stable_baselines3.common.running_mean_std import RunningMeanStd

        rms = RunningMeanStd(shape=tuple(self.shape))
        rms.mean = np.asarray(self.mean, np.float64).reshape(self.shape)
        rms.var = np.asarray(self.var, np.float64).reshape(self.shape)
        rms.count = self.count
        return rms


class NormSpec(_Data):
    """``VecNormalize``'s settings and statistics."""

    norm_obs: bool
    norm_reward: bool
    clip_obs: float
    clip_reward: float
    gamma: float
    epsilon: float
    obs_rms: RMSSpec | None
    ret_rms: RMSSpec


class OptimizerSpec(_Data):
    name: Literal["Adam"]
    param_groups: list[dict[str, GroupValue]]


class ConvertedFrom(_Data):
    """The sha256 of the pickled files a converted slot was made from."""

    policy_zip: str
    vecnormalize_pkl: str | None


class PolicyMeta(_Data):
    """``policy.json``."""

    format: Literal["rl-policy"]
    version: Literal[1]
    algorithm: Literal["PPO"]
    policy_class: Literal["ActorCriticPolicy"]
    policy: PolicySpec
    observation_space: BoxSpec
    action_space: BoxSpec
    ppo: PPOSpec
    normalization: NormSpec | None
    optimizer: OptimizerSpec
    converted_from: ConvertedFrom | None = None


class SACPolicyMeta(_Data):
    """``policy.json`` of a SAC policy (``algorithm "SAC"``): its actor and Q-networks, SAC's
    hyperparameters; no Adam state (``optimizer.param_groups`` is empty: an off-policy policy is
    saved to be evaluated, not trained further)."""

    format: Literal["rl-policy"]
    version: Literal[1]
    algorithm: Literal["SAC"]
    policy_class: Literal["SACPolicy"]
    policy: SACPolicySpec
    observation_space: BoxSpec
    action_space: BoxSpec
    sac: SACSpec
    normalization: NormSpec | None
    optimizer: OptimizerSpec
    converted_from: None = None


def meta_model(data: Any) -> type[PolicyMeta] | type[SACPolicyMeta]:
    """The schema of a ``policy.json`` mapping: by its ``algorithm`` (PPO's unless ``"SAC"``)."""
    return (
        SACPolicyMeta if isinstance(data, dict) and data.get("algorithm") == "SAC" else PolicyMeta
    )


def _no_duplicates(pairs: list[tuple[str, Any]]) -> dict[str, Any]:
    out = dict(pairs)
    if len(out) != len(pairs):
        raise ValueError("a key appears twice")
    return out


def _no_constant(name: str) -> Any:
    raise ValueError(f"{name} is not a JSON number")


def first_error(exc: ValidationError) -> str:
    """``field <dotted.location>: <message> (and N more)``: a validation error on one line."""
    e = exc.errors()[0]
    more = f" (and {exc.error_count() - 1} more)" if exc.error_count() > 1 else ""
    where = ".".join(str(p) for p in e["loc"]) or "(top level)"
    return f"field {where}: {e['msg']}{more}"


def parse_meta(path: Path, raw: bytes) -> PolicyMeta | SACPolicyMeta:
    """The ``policy.json`` in ``raw`` (read from ``path``), checked.

    Raises:
        PolicyFileError: not UTF-8 JSON, or not this schema (naming the first bad field).
    """
    try:
        data = json.loads(
            raw.decode("utf-8"), object_pairs_hook=_no_duplicates, parse_constant=_no_constant
        )
        return meta_model(data).model_validate(data)
    except ValidationError as exc:
        reason = first_error(exc)
    except (UnicodeDecodeError, ValueError) as exc:  # JSONDecodeError is a ValueError
        reason = f"not valid JSON ({exc})"
    raise PolicyFileError(path, f"{reason}; {DAMAGED}")


def _constant(schedule: Any) -> float | None:
    if schedule is None or isinstance(schedule, int | float):
        return None if schedule is None else float(schedule)
    from stable_baselines3.common.utils import ConstantSchedule

    inner = getattr(schedule, "value_schedule", schedule)
    return float(inner.val) if isinstance(inner, ConstantSchedule) else None


def _box_spec(box: Any) -> dict[str, Any]:
    def bounds(a: np.ndarray) -> list[Any]:
        return [x if np.isfinite(x) else ("inf" if x > 0 else "-inf") for x in a.ravel().tolist()]

    return {
        "shape": list(box.shape),
        "dtype": str(box.dtype),
        "low": bounds(box.low),
        "high": bounds(box.high),
    }


def _rms_spec(rms: Any) -> dict[str, Any]:
    mean = np.asarray(rms.mean, np.float64)
    var = np.asarray(rms.var, np.float64)
    return {
        "shape": list(mean.shape),
        "mean": mean.ravel().tolist(),
        "var": var.ravel().tolist(),
        "count": float(rms.count),
    }


def _norm_spec(vecnorm: Any | None) -> dict[str, Any] | None:
    if vecnorm is None:
        return None
    obs_rms = getattr(vecnorm, "obs_rms", None) if vecnorm.norm_obs else None
    return {
        "norm_obs": bool(vecnorm.norm_obs),
        "norm_reward": bool(vecnorm.norm_reward),
        "clip_obs": float(vecnorm.clip_obs),
        "clip_reward": float(vecnorm.clip_reward),
        "gamma": float(vecnorm.gamma),
        "epsilon": float(vecnorm.epsilon),
        "obs_rms": _rms_spec(obs_rms) if obs_rms is not None else None,
        "ret_rms": _rms_spec(vecnorm.ret_rms),
    }


def _optimizer_kwargs(p: Any) -> dict[str, Any]:
    return {
        k: list(v) if isinstance(v, tuple) else v for k, v in (p.optimizer_kwargs or {}).items()
    }


def describe_sac(model: Any, vecnorm: Any | None) -> dict:
    """The ``policy.json`` data of an SB3 ``SAC`` ``model`` (no Adam state: an off-policy policy
    is saved to be evaluated, not trained further)."""
    p = model.policy
    if model.ent_coef_optimizer is not None:  # tuned: exp(log_ent_coef)
        ent = model.log_ent_coef.detach().exp().item()
    else:
        ent = model.ent_coef_tensor.item()
    return {
        "format": FORMAT,
        "version": 1,
        "algorithm": "SAC",
        "policy_class": type(p).__name__,
        "policy": {
            "net_arch": p.net_arch,
            "activation_fn": p.activation_fn.__name__,
            "use_sde": bool(p.actor.use_sde),
            "log_std_init": float(p.actor.log_std_init),
            "use_expln": bool(p.actor.use_expln),
            "clip_mean": float(p.actor.clip_mean),
            "n_critics": int(p.critic_kwargs["n_critics"]),
            "share_features_extractor": bool(p.share_features_extractor),
            "normalize_images": bool(p.normalize_images),
            "features_extractor": type(p.actor.features_extractor).__name__,
            "optimizer": p.optimizer_class.__name__,
            "optimizer_kwargs": _optimizer_kwargs(p),
        },
        "observation_space": _box_spec(model.observation_space),
        "action_space": _box_spec(model.action_space),
        "sac": {
            "n_envs": int(model.n_envs),
            **{
                k: int(getattr(model, k))
                for k in ("buffer_size", "learning_starts", "batch_size", "gradient_steps")
            },
            "tau": float(model.tau),
            "gamma": float(model.gamma),
            "train_freq": int(model.train_freq.frequency),
            "target_update_interval": int(model.target_update_interval),
            "target_entropy": float(model.target_entropy),
            "ent_coef": float(ent),
            "learning_rate": _constant(model.learning_rate),
            "num_timesteps": int(model.num_timesteps),
        },
        "normalization": _norm_spec(vecnorm),
        "optimizer": {"name": "Adam", "param_groups": []},
        "converted_from": None,
    }


def describe(model: Any, vecnorm: Any | None, converted_from: dict[str, Any] | None) -> dict:
    """The ``policy.json`` data of an SB3 PPO or SAC ``model`` and its ``VecNormalize`` (or
    ``None``); check it with ``PolicyMeta.model_validate``."""
    from stable_baselines3 import SAC
    from stable_baselines3.common.policies import ActorCriticPolicy

    if isinstance(model, SAC):
        return describe_sac(model, vecnorm)
    p = model.policy
    dist = p.dist_kwargs or {}
    norm = _norm_spec(vecnorm)
    groups = p.optimizer.state_dict()["param_groups"]
    return {
        "format": FORMAT,
        "version": 1,
        "algorithm": "PPO",
        "policy_class": "ActorCriticPolicy"
        if isinstance(p, ActorCriticPolicy)
        else type(p).__name__,
        "policy": {
            "net_arch": p.net_arch,
            "activation_fn": p.activation_fn.__name__,
            "ortho_init": bool(p.ortho_init),
            "use_sde": bool(p.use_sde),
            "log_std_init": float(p.log_std_init),
            "squash_output": bool(p.squash_output),
            "full_std": bool(dist.get("full_std", True)),
            "use_expln": bool(dist.get("use_expln", False)),
            "share_features_extractor": bool(p.share_features_extractor),
            "normalize_images": bool(p.normalize_images),
            "features_extractor": type(p.features_extractor).__name__,
            "optimizer": p.optimizer_class.__name__,
            "optimizer_kwargs": _optimizer_kwargs(p),
        },
        "observation_space": _box_spec(model.observation_space),
        "action_space": _box_spec(model.action_space),
        "ppo": {
            "n_envs": int(model.n_envs),
            **{k: getattr(model, k) for k in ("n_steps", "batch_size", "n_epochs")},
            **{
                k: float(getattr(model, k))
                for k in ("gamma", "gae_lambda", "ent_coef", "vf_coef", "max_grad_norm")
            },
            "normalize_advantage": bool(model.normalize_advantage),
            "sde_sample_freq": int(model.sde_sample_freq),
            "target_kl": None if model.target_kl is None else float(model.target_kl),
            "learning_rate": _constant(model.learning_rate),
            "clip_range": _constant(model.clip_range),
            "clip_range_vf": _constant(model.clip_range_vf),
            "num_timesteps": int(model.num_timesteps),
        },
        "normalization": norm,
        "optimizer": {
            "name": type(p.optimizer).__name__,
            "param_groups": [
                {k: list(v) if isinstance(v, tuple) else v for k, v in g.items()} for g in groups
            ],
        },
        "converted_from": converted_from,
    }
