"""Warm starts: which saved policy a new trial starts from, as request fields.

A warm-started trial's request names its parent (``records.ParentRef``): the
parent's trial folder, a policy file in it and that file's sha256; rl checks
all three before training. The parent is a completed trial of the same study:

* a one-alpha trial: its policy file (``artifacts["policy"]``) and
  ``result.policy_sha256``; the child observes what the parent observed (no
  ``env.observe_alpha``);
* a conditioned trial: the union-front point nearest the child's alpha, its
  policy file (the final policy or a checkpoint) and that policy's sha256 from
  the matching ``front`` / ``checkpoint_fronts`` entry; the child sets
  ``env.observe_alpha = true`` (the parent's observation layout) and is
  fine-tuned at its own alpha; a parent conditioned on the weight simplex
  gives the union point nearest the child's weights, and the child also sets
  ``env.observe_wear = true``.

``parent.trial`` is ``"../<parent id>"``, which rl resolves against the
child's trial folder, so a study folder may be moved. Trials therefore need
the parent's folder beside them: the Ray executor, which runs each trial in a
scratch folder of a worker, refuses warm starts (:attr:`mobo.executors.Executor.refuses_lineage`).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

from .errors import WarmStartError
from .study import TrialRecord

__all__ = ["Parent", "nearest_parent", "parent_at"]


@dataclass(frozen=True)
class Parent:
    """A warm start's parent, ready for a request.

    Attributes:
        trial_id: the parent trial.
        policy: the policy file inside the parent's folder.
        policy_sha256: its sha256.
        alpha: the parent's alpha (a union point's alpha for a conditioned parent).
        conditioned: the parent observes alpha (the child must too).
        label: ``"trial"``, or the union point's label (``"final"``, a checkpoint's).
        wear_weight: the union point's wear weight (a parent conditioned on the simplex).
        observes_wear: the parent observes the wear weight too (the child must too).
    """

    trial_id: str
    policy: str
    policy_sha256: str
    alpha: float
    conditioned: bool
    label: str = "trial"
    wear_weight: float = 0.0
    observes_wear: bool = False

    def request_fields(self, timesteps: int) -> dict[str, Any]:
        """The request fields of a child trial training ``timesteps`` steps from this parent."""
        out: dict[str, Any] = {
            "parent": {
                "trial": f"../{self.trial_id}",
                "policy": self.policy,
                "policy_sha256": self.policy_sha256,
            },
            "train": {"total_timesteps": int(timesteps)},
        }
        if self.conditioned:
            out["env"] = {"observe_alpha": True}
            if self.observes_wear:
                out["env"]["observe_wear"] = True
        return out

    def describe(self) -> dict[str, Any]:
        """What ``suggestion.json`` records of the parent."""
        return {
            "warm_start_from": self.trial_id,
            "parent_policy": self.policy,
            "parent_alpha": self.alpha,
            "parent_label": self.label,
            **({"parent_wear_weight": self.wear_weight} if self.observes_wear else {}),
        }


def _policy_sha(rec: TrialRecord, policy: str, label: str) -> str:
    res = rec.result
    assert res is not None
    fronts = ([res.front] if res.front is not None else []) + list(res.checkpoint_fronts)
    for f in fronts:
        if f.label == label and f.policy == policy:
            return f.policy_sha256
    if policy == res.artifacts.get("policy", "policy.zip") and res.policy_sha256:
        return res.policy_sha256
    raise WarmStartError(rec.path, f"no sha256 recorded for its policy {policy!r} ({label})")


def parent_at(rec: TrialRecord, alpha: float, wear_weight: float = 0.0) -> Parent:
    """The parent a child at ``alpha`` (and ``wear_weight``) gets from the completed trial ``rec``.

    A parent conditioned on the weight simplex gives the union point nearest in
    the weights (:func:`mobo.objectives.simplex_distance` over tracking, energy
    and wear weight); one conditioned on alpha the nearest alpha.

    Raises:
        WarmStartError: ``rec`` is not completed, or its record names no policy sha256
            (a v1 record, or a trial command that saves no policy).
    """
    res = rec.result
    if res is None or not rec.completed:
        raise WarmStartError(rec.path, "the trial is not completed")
    if res.conditioning is not None:
        if not res.union_front:
            raise WarmStartError(rec.path, "its conditioned result has no union front")
        wear = bool(res.env_config.get("observe_wear", False))
        if wear:
            from records import term_weights

            from .objectives import simplex_distance

            there = tuple(term_weights(alpha, wear_weight).values())

            def key(u: Any) -> tuple[float, ...]:
                here = tuple(term_weights(u.alpha, u.wear_weight).values())
                return (round(simplex_distance(here, there), 12), u.alpha, u.wear_weight)

        else:

            def key(u: Any) -> tuple[float, ...]:
                return (abs(u.alpha - alpha), u.alpha)

        # nearest; of equally near points the lower alpha (the lower-error side)
        p = min(res.union_front, key=key)
        return Parent(
            rec.trial_id,
            p.policy,
            _policy_sha(rec, p.policy, p.label),
            p.alpha,
            True,
            p.label,
            wear_weight=p.wear_weight,
            observes_wear=wear,
        )
    if not res.policy_sha256:
        raise WarmStartError(rec.path, "its result records no policy_sha256 (a v1 record?)")
    policy = res.artifacts.get("policy", "policy.zip")
    return Parent(rec.trial_id, policy, res.policy_sha256, float(rec.alpha), False)


def nearest_parent(records: Sequence[TrialRecord], alpha: float) -> Parent | None:
    """The parent of a new trial at ``alpha`` under ``warm_start = "nearest"``.

    The completed trial whose alpha is nearest (a conditioned trial counts at
    each of its union points' alphas); of equally near ones the earliest.
    ``None`` when no trial is completed yet (the trial starts from scratch).
    """
    best: tuple[float, int, TrialRecord] | None = None
    for rec in records:
        if not rec.completed or rec.result is None:
            continue
        res = rec.result
        alphas = (
            [u.alpha for u in res.union_front]
            if res.conditioning is not None and res.union_front
            else [rec.alpha]
        )
        d = min(abs(a - alpha) for a in alphas)
        if best is None or (d, rec.number) < best[:2]:
            best = (d, rec.number, rec)
    return parent_at(best[2], alpha) if best is not None else None
