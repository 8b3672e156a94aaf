"""``conditioned``: one alpha-conditioned training for the whole front, then fine-tuning trials.

Trial 1 is one conditioned trial (rl's ``conditioning`` request: one policy
trained over a range of alpha, evaluated at every ``eval_alphas`` value and
at every checkpoint). Its request asks ``alpha = 0``, so the record's
top-level point is the low-error end; its ``union_front`` seeds the study's
front (:mod:`mobo.cost`): every point is a real rollout of a saved policy.

The remaining trials of the budget are **fine-tuning trials**: one-alpha
trials, each warm-started from the union point nearest its alpha
(:func:`mobo.parents.parent_at`: that point's policy file and sha256,
``env.observe_alpha = true``) and trained ``finetune_timesteps`` steps. The
first fine-tunes alpha 0, the low-error end, where a conditioned policy falls
short of a one-alpha trial; the next alphas come from the per-alpha strategy
``finetune_strategy`` (``extremes``: alpha 1, then the largest normalized gap
of the front; ``ols``: corner weights), which sees the union points as the
front and only the fine-tuning trials as tried alphas (:class:`Observed`
``seeded``), with the same ``min_spacing`` rules as on its own.

The strategy waits while the conditioned trial runs, and raises
:class:`~mobo.errors.ConditionedTrialError` when it failed: its front and
policies are what every later trial builds on.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

from ..errors import ConditionedTrialError
from ..parents import parent_at
from ..study import TrialRecord
from .base import EPS, Observed, Strategy, Suggestion
from .extremes import ExtremesStrategy
from .ols import OLSStrategy

__all__ = ["ConditionedStrategy"]


class ConditionedStrategy(Strategy):
    """One conditioned trial, then warm-started fine-tuning trials (see the module docstring).

    Args:
        conditioning: the conditioned trial's ``conditioning`` object (``None``: rl's defaults).
        finetune_strategy: ``"extremes"`` or ``"ols"``: who picks the fine-tuning
            alphas after alpha 0.
        finetune_timesteps: training steps of each fine-tuning trial.
        min_spacing: the per-alpha strategies' spacing rule, among fine-tuning trials.
        dt: the env's step [s] (``ols``'s reward scale).
    """

    name = "conditioned"

    def __init__(
        self,
        conditioning: dict[str, Any] | None,
        finetune_strategy: str = "extremes",
        finetune_timesteps: int = 102_400,
        min_spacing: float = 0.05,
        dt: float = 0.1,
    ):
        self.conditioning = dict(conditioning or {})
        self.finetune_timesteps = int(finetune_timesteps)
        self.min_spacing = float(min_spacing)
        if finetune_strategy == "ols":
            self.inner: ExtremesStrategy | OLSStrategy = OLSStrategy(min_spacing, dt=dt)
        else:
            self.inner = ExtremesStrategy(min_spacing)

    def observed(self, records: Sequence[TrialRecord]) -> Observed:
        """The union front of trial 1 as seeded points, the fine-tuning trials as tried alphas."""
        first = records[0]
        res = first.result
        assert res is not None and first.objectives is not None
        seeds = (
            [(float(p.alpha), p.objectives.as_tuple()) for p in res.union_front]
            if res.union_front
            else [(float(first.alpha), tuple(first.objectives))]
        )
        own = Observed.of(records[1:])
        return Observed(tuple(seeds) + own.done, own.failed, own.pending, seeded=len(seeds))

    def _step(self, obs: Observed) -> Suggestion | None:
        if not obs.is_tried(0.0) and obs.clearance(0.0, pending_only=True) > EPS:
            return Suggestion(0.0, "low-end")
        return self.inner.step(obs)

    def suggest(self, records: Sequence[TrialRecord], n: int) -> list[Suggestion]:
        if n <= 0:
            return []
        if not records:
            extra = {"conditioning": self.conditioning}
            return [
                Suggestion(0.0, "conditioned", extra, request={"conditioning": self.conditioning})
            ]
        first = records[0]
        if not first.final:
            return []  # the fine-tuning trials need its front and policies
        if not first.completed or first.objectives is None:
            err = first.result.error if first.result is not None else None
            raise ConditionedTrialError(
                first.path,
                first.trial_id,
                err.type if err else "no objectives",
                (err.message.splitlines() or [""])[0] if err else "the result has no objectives",
            )
        obs = self.observed(records)
        out: list[Suggestion] = []
        for _ in range(n):
            s = self._step(obs)
            if s is None:
                break
            parent = parent_at(first, s.alpha)
            extra = {**s.extra, "finetune": True, **parent.describe()}
            out.append(
                Suggestion(
                    s.alpha,
                    s.generator,
                    extra,
                    request=parent.request_fields(self.finetune_timesteps),
                )
            )
            obs = obs.plus_pending(s.alpha)
        return out
