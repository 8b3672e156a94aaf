"""Warm starts: a trial that starts from another trial's saved policy.

A request's ``parent`` (:class:`records.ParentRef`) names the parent's trial
folder, its policy file (``policy.zip`` or a checkpoint's) and that file's
sha256. :func:`resolve_parent` checks, before anything is trained, that the
file exists and has that sha256, that the parent's record is a completed
trial, and that the parent's network and normalization fit this trial's
``TrainConfig``; :meth:`ParentPolicy.load_into` then checks the observation
layout against the model built for this trial (a conditioned parent observes
alpha: 4 entries; a one-alpha parent 3) and loads the parent's weights, its
exploration ``log_std`` and its Adam state into it, so training continues
from exactly the parent's policy (``tests/rl/test_warmstart.py`` compares the
parameters before the first update). With ``normalize`` the parent's
``VecNormalize`` statistics are loaded too. The result keeps the lineage
(:class:`records.Lineage`), back to a cold start.
"""

from __future__ import annotations

import os
import pickle
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from records import Lineage, ParentRef, RecordError, read_result, sha256_file

from .errors import ParentPolicyError

__all__ = ["ParentPolicy", "resolve_parent"]


@dataclass(frozen=True)
class ParentPolicy:
    """A checked parent policy, ready to load into this trial's model."""

    policy_file: Path
    vecnormalize_file: Path | None
    lineage: Lineage
    observe_alpha: bool

    def load_into(self, model: Any) -> None:
        """Load the parent's parameters (weights, ``log_std``) and Adam state into ``model``.

        Raises:
            ParentPolicyError: the observation layouts or the networks differ.
        """
        from stable_baselines3.common.save_util import load_from_zip_file

        data, params, _ = load_from_zip_file(self.policy_file, device="cpu")
        theirs = tuple(data["observation_space"].shape)
        ours = tuple(model.observation_space.shape)
        if theirs != ours:
            seen = "observes" if self.observe_alpha else "does not observe"
            raise ParentPolicyError(
                self.policy_file,
                "observation",
                f"its observation has shape {theirs} (it {seen} alpha), this trial's {ours}; "
                "a warm start needs the same layout (env.observe_alpha, env.observe_wear, "
                "env.pitch_observation)",
                expected=ours,
                actual=theirs,
            )
        try:
            model.set_parameters(params, exact_match=True, device="cpu")
        except (RuntimeError, ValueError) as exc:
            raise ParentPolicyError(
                self.policy_file, "network", f"its parameters do not fit this trial's: {exc}"
            ) from None

    def load_normalization(self, vecnorm: Any) -> None:
        """Start ``vecnorm`` from the parent's ``VecNormalize`` statistics."""
        if self.vecnormalize_file is None:
            return
        with open(self.vecnormalize_file, "rb") as f:
            saved = pickle.load(f)  # noqa: S301 - the parent's own file, checked by the trial
        vecnorm.obs_rms = saved.obs_rms
        vecnorm.ret_rms = saved.ret_rms


def _timesteps_of(result: Any, policy: str) -> int:
    if policy == "policy.zip":
        return result.training_steps
    for f in result.checkpoint_fronts:
        if os.path.normpath(f.policy) == os.path.normpath(policy):
            return f.timesteps
    stem = Path(policy).parent.name
    return int(stem) if stem.isdigit() else 0


def resolve_parent(
    ref: ParentRef,
    trial_dir: str | os.PathLike[str],
    cfg: Any,
    *,
    pitch_observation: str = "clipped",
) -> ParentPolicy:
    """Check the parent a request names (before training) and build its lineage.

    Args:
        ref: the request's ``parent``.
        trial_dir: this trial's folder (a relative ``ref.trial`` resolves against it).
        cfg: this trial's :class:`records.TrainConfig`.
        pitch_observation: this trial's ``env.pitch_observation``.

    Raises:
        ParentPolicyError: the policy file is missing (``problem="missing"``), its sha256
            differs (``"sha256"``), the parent's record is missing or not completed
            (``"record"``), it observes the pitch otherwise (``"observation"``), its
            network widths (``"network"``) or its use of ``normalize`` (``"normalize"``)
            differ from this trial's.
    """
    from stable_baselines3.common.save_util import load_from_zip_file

    trial = Path(ref.trial)
    if not trial.is_absolute():
        trial = Path(trial_dir) / trial
    trial = trial.resolve()
    policy = (trial / ref.policy).resolve()
    if not policy.is_file():
        raise ParentPolicyError(policy, "missing", "no such file")
    actual = sha256_file(policy)
    if actual != ref.policy_sha256:
        raise ParentPolicyError(
            policy,
            "sha256",
            f"sha256 is {actual}, the request expects {ref.policy_sha256}",
            expected=ref.policy_sha256,
            actual=actual,
        )
    try:
        result = read_result(trial)
    except RecordError as exc:
        raise ParentPolicyError(policy, "record", f"its trial record is unusable: {exc}") from None
    if result.status != "completed":
        raise ParentPolicyError(
            policy, "record", f"its trial {result.trial_id!r} is {result.status}, not completed"
        )
    # Older records have no such field: they observed the clipped pitch.
    theirs = result.env_config.get("pitch_observation", "clipped")
    if theirs != pitch_observation:
        raise ParentPolicyError(
            policy,
            "observation",
            f"the parent observed the pitch as {theirs!r}, this trial's env.pitch_observation "
            f"is {pitch_observation!r}; a warm start needs the same observation layout",
            expected=pitch_observation,
            actual=theirs,
        )
    data, _, _ = load_from_zip_file(policy, load_data=True, device="cpu")
    arch = (data.get("policy_kwargs") or {}).get("net_arch")
    if isinstance(arch, dict):
        arch = arch.get("pi")
    if arch is not None and tuple(arch) != tuple(cfg.net_arch):
        raise ParentPolicyError(
            policy,
            "network",
            f"its hidden layers are {list(arch)}, this trial's train.net_arch "
            f"{list(cfg.net_arch)}; a warm start keeps the parent's network",
            expected=list(cfg.net_arch),
            actual=list(arch),
        )
    vecnorm = policy.parent / "vecnormalize.pkl"
    has_norm = vecnorm.is_file()
    if has_norm != cfg.normalize:
        raise ParentPolicyError(
            policy,
            "normalize",
            f"the parent was trained with normalize={has_norm}, this trial has "
            f"train.normalize={cfg.normalize}; a warm start keeps the parent's normalization",
            expected=cfg.normalize,
            actual=has_norm,
        )
    steps = _timesteps_of(result, os.path.relpath(policy, trial))
    ancestors = result.parent.total_training_steps if result.parent is not None else 0
    lineage = Lineage(
        trial=str(trial),
        trial_id=result.trial_id,
        policy=os.path.relpath(policy, trial),
        policy_sha256=actual,
        alpha=result.alpha,
        seed=result.seed,
        conditioned=result.conditioning is not None,
        training_steps=steps,
        total_training_steps=steps + ancestors,
        parent=result.parent,
    )
    return ParentPolicy(
        policy_file=policy,
        vecnormalize_file=vecnorm if has_norm else None,
        lineage=lineage,
        observe_alpha=bool(result.env_config.get("observe_alpha", False)),
    )
