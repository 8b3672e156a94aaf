"""Warm starts: a trial that starts from another trial's saved policy.

A request's ``parent`` (:class:`records.ParentRef`) names the parent's trial
folder, its policy file (``policy.safetensors`` or a checkpoint's) and that
file's sha256. :func:`resolve_parent` checks, before anything is trained,
that the file exists and has that sha256, reads the policy from the bytes it
hashed (:mod:`rl.policy_io`: data only, nothing is unpickled; a parent saved
as pickle is refused with the ``python -m rl convert`` line), that the
parent's record is a completed trial, and that the parent's network and
normalization fit this trial's ``TrainConfig``; :meth:`ParentPolicy.load_into` then checks the observation
layout against the model built for this trial (a conditioned parent observes
alpha: 4 entries; a one-alpha parent 3) and loads the parent's weights, its
exploration ``log_std`` and its Adam state into it, so training continues
from exactly the parent's policy (``tests/rl/test_warmstart.py`` compares the
parameters before the first update). With ``normalize`` the parent's
``VecNormalize`` statistics are loaded too. The result keeps the lineage
(:class:`records.Lineage`), back to a cold start.

A request written before policies were data only names ``policy.zip`` and
its sha256; once the parent is converted (:mod:`rl.convert`) it resolves to
the converted slot, whose ``policy.json`` records that sha256.
"""

from __future__ import annotations

import hashlib
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from records import Lineage, ParentRef, RecordError, read_result

from .errors import ParentPolicyError, PolicyFileError, PolicyNotFoundError
from .policy_io import PICKLE_FILES, POLICY_FILE, SavedPolicy, read_policy

__all__ = ["ParentPolicy", "resolve_parent"]


@dataclass(frozen=True)
class ParentPolicy:
    """A checked parent policy, ready to load into this trial's model."""

    policy_file: Path
    saved: SavedPolicy
    lineage: Lineage
    observe_alpha: bool

    def load_into(self, model: Any) -> None:
        """Load the parent's parameters (weights, ``log_std``) and Adam state into ``model``.

        Raises:
            ParentPolicyError: the observation layouts or the networks differ.
        """
        theirs = tuple(self.saved.meta.observation_space.shape)
        ours = tuple(model.observation_space.shape)
        if theirs != ours:
            seen = "observes" if self.observe_alpha else "does not observe"
            raise ParentPolicyError(
                self.policy_file,
                "observation",
                f"its observation has shape {theirs} (it {seen} alpha), this trial's {ours}; "
                "a warm start needs the same layout (env.observe_alpha, env.observe_wear, env.observe_extra, "
                "env.pitch_observation)",
                expected=ours,
                actual=theirs,
            )
        try:
            model.set_parameters(self.saved.parameters(), exact_match=True, device="cpu")
        except (KeyError, RuntimeError, ValueError) as exc:
            raise ParentPolicyError(
                self.policy_file, "network", f"its parameters do not fit this trial's: {exc}"
            ) from None

    def load_normalization(self, vecnorm: Any) -> None:
        """Start ``vecnorm`` from the parent's ``VecNormalize`` statistics."""
        self.saved.load_normalization(vecnorm)


def _timesteps_of(result: Any, policy: str) -> int:
    slot = os.path.dirname(os.path.normpath(policy))
    if not slot:  # the final policy, in the trial folder
        return result.training_steps
    for f in result.checkpoint_fronts:
        if os.path.dirname(os.path.normpath(f.policy)) == slot:
            return f.timesteps
    stem = os.path.basename(slot)
    return int(stem) if stem.isdigit() else 0


def _read_parent(policy: Path, expected_sha: str) -> tuple[SavedPolicy | None, str]:
    """The parent's policy and the sha256 to compare with the request's: ``policy.safetensors``'s
    (the policy is then read from the bytes hashed, and not at all if they differ), or for a
    request naming ``policy.zip``, the one its conversion recorded."""
    slot = policy.parent
    try:
        if policy.name == POLICY_FILE:
            if not policy.is_file():
                read_policy(slot)  # the old format gives the convert line, else "missing"
            raw = policy.read_bytes()
            actual = hashlib.sha256(raw).hexdigest()
            if actual != expected_sha:
                return None, actual
            return read_policy(slot, tensors=raw), actual
        if policy.name != PICKLE_FILES[0]:
            raise ParentPolicyError(
                policy, "format", f"not a policy file (a slot's policy is its {POLICY_FILE})"
            )
        saved = read_policy(slot)  # a request older than data-only policies: policy.zip
    except (PolicyNotFoundError, FileNotFoundError):
        raise ParentPolicyError(policy, "missing", "no such file") from None
    except PolicyFileError as exc:
        raise ParentPolicyError(policy, "format", str(exc)) from None
    source = saved.meta.converted_from
    if source is None:
        raise ParentPolicyError(
            policy,
            "format",
            f"this policy was saved as {POLICY_FILE}, not converted from {policy.name}: "
            f"name {POLICY_FILE} and its sha256 ({saved.sha256})",
        )
    return saved, source.policy_zip


def resolve_parent(
    ref: ParentRef,
    trial_dir: str | os.PathLike[str],
    cfg: Any,
    *,
    pitch_observation: str = "clipped",
    observe_extra: tuple[str, ...] = (),
    action_mode: str = "direct",
) -> ParentPolicy:
    """Check the parent a request names (before training) and build its lineage.

    Args:
        ref: the request's ``parent``.
        trial_dir: this trial's folder (a relative ``ref.trial`` resolves against it).
        cfg: this trial's :class:`records.TrainConfig`.
        pitch_observation: this trial's ``env.pitch_observation``.
        observe_extra: this trial's ``env.observe_extra`` (the extra observation entries).
        action_mode: this trial's ``env.action_mode`` (what the action means).

    Raises:
        ParentPolicyError: the policy file is missing (``problem="missing"``), its sha256
            differs (``"sha256"``), it is damaged or saved as pickle (``"format"``), the parent's record is missing or not completed
            (``"record"``), it observes the pitch otherwise (``"observation"``), its
            network widths (``"network"``) or its use of ``normalize`` (``"normalize"``)
            differ from this trial's; its ``env.observe_extra`` (``"observation"``) or its
            ``env.action_mode`` (``"action"``) differ from this trial's.
    """
    trial = Path(ref.trial)
    if not trial.is_absolute():
        trial = Path(trial_dir) / trial
    trial = trial.resolve()
    policy = (trial / ref.policy).resolve()
    saved, actual = _read_parent(policy, ref.policy_sha256)
    if actual != ref.policy_sha256:
        raise ParentPolicyError(
            policy,
            "sha256",
            f"sha256 is {actual}, the request expects {ref.policy_sha256}",
            expected=ref.policy_sha256,
            actual=actual,
        )
    assert saved is not None
    if saved.meta.algorithm != "PPO":
        raise ParentPolicyError(
            policy,
            "network",
            f"a {saved.meta.algorithm} policy: warm starts continue PPO policies only",
            expected="PPO",
            actual=saved.meta.algorithm,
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
    # Older records have neither: no extra entries, direct actions.
    theirs_extra = tuple(result.env_config.get("observe_extra", ()))
    if theirs_extra != tuple(observe_extra):
        raise ParentPolicyError(
            policy,
            "observation",
            f"the parent observed the extra entries {list(theirs_extra)}, this trial's "
            f"env.observe_extra is {list(observe_extra)}; a warm start needs the same "
            "observation layout",
            expected=list(observe_extra),
            actual=list(theirs_extra),
        )
    theirs_mode = result.env_config.get("action_mode", "direct")
    if theirs_mode != action_mode:
        raise ParentPolicyError(
            policy,
            "action",
            f"the parent's actions were {theirs_mode!r}, this trial's env.action_mode is "
            f"{action_mode!r}; a warm start needs actions of the same meaning",
            expected=action_mode,
            actual=theirs_mode,
        )
    arch = saved.meta.policy.net_arch
    arch = arch if isinstance(arch, list) else arch.pi
    if tuple(arch) != tuple(cfg.net_arch):
        raise ParentPolicyError(
            policy,
            "network",
            f"its hidden layers are {list(arch)}, this trial's train.net_arch "
            f"{list(cfg.net_arch)}; a warm start keeps the parent's network",
            expected=list(cfg.net_arch),
            actual=list(arch),
        )
    has_norm = saved.meta.normalization is not None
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
        saved=saved,
        lineage=lineage,
        observe_alpha=bool(result.env_config.get("observe_alpha", False)),
    )
