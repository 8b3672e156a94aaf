"""Fronts of alpha-conditioned policies: one saved policy, one validation rollout per alpha.

:func:`evaluate_policy_front` loads a saved policy (the trial's
``policy.zip`` or a checkpoint's) and runs the validation profile once per
alpha, the alpha passed at reset (``reset(options={"alpha": a})``) and seen
in the observation; each rollout's trace goes to
``fronts/<label>/a<alpha>.csv`` and its objectives into a
:class:`records.PolicyFront`. The rollout is :func:`rl.evaluate.rollout`,
the one a one-alpha trial is scored with, so each point is what that trial's
evaluation would report for the policy at that alpha.

:func:`evaluate_front` is ``python -m rl evaluate-front``: the same for a
trained trial, without training, into ``front.<label>.json``.
"""

from __future__ import annotations

import logging
import os
import re
import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

from records import (
    FRONTS_DIR,
    FrontPoint,
    FrontRecord,
    PolicyFront,
    parse_alphas,
    read_request,
    read_result,
    sha256_file,
    utc_now,
    write_front,
)

from .errors import NotConditionedError, TrialConfigError

__all__ = ["evaluate_front", "evaluate_policy_front", "trace_file"]

log = logging.getLogger("rl")
_LABEL = re.compile(r"^[A-Za-z0-9_.-]{1,64}$")


def trace_file(label: str, alpha: float) -> str:
    """``fronts/<label>/a<alpha>.csv`` (alpha without trailing zeros: ``a0.35``, ``a0``, ``a1``)."""
    a = f"{alpha:.6f}".rstrip("0").rstrip(".")
    return f"{FRONTS_DIR}/{label}/a{a}.csv"


def evaluate_policy_front(
    trial_dir: str | os.PathLike[str],
    policy_dir: str | os.PathLike[str],
    label: str,
    val_env_cfg: Any,
    alphas: Sequence[float],
    timesteps: int,
    should_stop: Callable[[], str | None] | None = None,
) -> PolicyFront:
    """The front of the policy saved in ``policy_dir`` at ``alphas``.

    Args:
        trial_dir: the trial folder (trace and policy paths are relative to it).
        policy_dir: the folder holding ``policy.zip`` (and ``vecnormalize.pkl``).
        label: names the trace folder ``fronts/<label>/``.
        val_env_cfg: the validation :class:`twin.env.EnvConfig`, with ``observe_alpha``.
        alphas: the alphas, each in [0, 1].
        timesteps: training steps of this policy (recorded).
        should_stop: returns a signal name when the trial must stop.

    Raises:
        NotConditionedError: ``val_env_cfg`` does not observe alpha.
        PolicyNotFoundError: no policy in ``policy_dir``.
        NonFiniteError, TrialInterrupted: from the rollouts.
    """
    from twin.env import Aero2PitchEnv

    from .evaluate import rollout
    from .train import POLICY_FILE, load_policy

    if not val_env_cfg.observe_alpha:
        raise NotConditionedError(
            Path(policy_dir),
            "its env does not observe alpha: the front of a one-alpha policy "
            "is one point (its objectives)",
        )
    d, pdir = Path(trial_dir), Path(policy_dir)
    env = Aero2PitchEnv(val_env_cfg)
    points = []
    try:
        model, normalizer = load_policy(pdir, env)
        for a in alphas:
            trace = rollout(model, env, normalizer, should_stop, options={"alpha": float(a)})
            name = trace_file(label, a)
            (d / name).parent.mkdir(parents=True, exist_ok=True)
            trace.to_csv(d / name)
            points.append(FrontPoint(alpha=float(a), objectives=trace.objectives(), trace=name))
    finally:
        env.close()
    policy = pdir / POLICY_FILE
    return PolicyFront(
        label=label,
        policy=os.path.relpath(policy, d),
        policy_sha256=sha256_file(policy),
        timesteps=timesteps,
        points=points,
    )


def evaluate_front(
    trial_dir: str | os.PathLike[str],
    alphas: Any,
    label: str = "front",
    policy: str | None = None,
    fmu: str | os.PathLike[str] | None = None,
    variable_map: str | os.PathLike[str] | None = None,
) -> FrontRecord:
    """Evaluate a trained conditioned trial's policy at ``alphas``; write ``front.<label>.json``.

    Args:
        trial_dir: a trial folder with ``request.json``, ``result.json`` and the policy.
        alphas: ``"start:stop:step"`` (ends included) or a list of alphas.
        label: names the record and its trace folder (file-name safe; not one of the
            trial's own front labels, whose traces the result record names).
        policy: the policy file relative to the trial folder (a checkpoint's, e.g.
            ``checkpoints/0000491520/policy.zip``); default ``policy.zip``.
        fmu, variable_map: evaluate on another FMU; default: the trial's own.

    Returns:
        The record written.

    Raises:
        RecordError: request or result missing or invalid.
        TrialConfigError: a bad label, alpha set or policy path.
        NotConditionedError: the trial's policy does not observe alpha.
        PolicyNotFoundError: no saved policy there.
    """
    from .evaluate import validation_env_config
    from .trial import _fmu_file, build_env_config, package_versions
    from .trial_plan import training_env_config

    d = Path(trial_dir)
    request = read_request(d)
    result = read_result(d)
    if not _LABEL.match(label):
        raise TrialConfigError(
            "label", f"must match {_LABEL.pattern} (it names files), got {label!r}"
        )
    own = {f.label for f in ([result.front] if result.front else []) + result.checkpoint_fronts}
    if label in own:
        raise TrialConfigError(
            "label", f"{label!r} is one of the trial's own fronts ({', '.join(sorted(own))})"
        )
    try:
        alpha_set = parse_alphas(alphas, "alphas")
    except ValueError as exc:
        raise TrialConfigError("alphas", getattr(exc, "reason", str(exc))) from None
    policy_rel = Path(policy) if policy is not None else Path("policy.zip")
    policy_path = (d / policy_rel).resolve()
    if policy_path.name != "policy.zip" or not policy_path.is_relative_to(d.resolve()):
        raise TrialConfigError(
            "policy", f"must be a policy.zip inside the trial folder, got {policy!r}"
        )
    fmu_s = str(Path(fmu).resolve()) if fmu is not None else None
    map_s = str(Path(variable_map).resolve()) if variable_map is not None else None
    train_env = training_env_config(
        request, build_env_config(request, fmu=fmu_s, variable_map=map_s)
    )
    val_cfg = validation_env_config(train_env)
    timesteps = result.training_steps
    if policy_path.parent != d.resolve():
        stem = policy_path.parent.name
        timesteps = int(stem) if stem.isdigit() else 0
    import torch

    threads = torch.get_num_threads()
    torch.set_num_threads(1)  # one observation per forward pass: threads only contend
    t0 = time.perf_counter()
    try:
        front = evaluate_policy_front(d, policy_path.parent, label, val_cfg, alpha_set, timesteps)
    finally:
        torch.set_num_threads(threads)
    fmu_file = _fmu_file(val_cfg)
    record = FrontRecord(
        trial_id=request.trial_id,
        label=label,
        front=front,
        fmu_sha256=sha256_file(fmu_file) if fmu_file is not None else None,
        env_config={k: v for k, v in val_cfg.to_dict().items() if k != "alpha"},
        evaluated_at=utc_now(),
        eval_seconds=round(time.perf_counter() - t0, 3),
        versions=package_versions(),
    )
    path = write_front(d, record)
    log.info(
        "%s: front '%s' at %d alphas in %.1f s -> %s",
        d,
        label,
        len(alpha_set),
        record.eval_seconds,
        path.name,
    )
    return record
