"""Re-seeding: the last trials of a budget train the front's most valuable weights again.

One PPO training per weight point is one draw from a wide distribution:
trainings at the same weights with other seeds end with other policies,
some of them better. With ``reseed = N`` in the study config the last ``N``
trials of the budget each train, with a training seed that weight point has
not had, the weights of the completed feasible trial whose point adds the
most hypervolume on its own (its exclusive contribution to the front of the
normalized objectives). A weight point is trained at most
:data:`RESEED_VISITS` times in all, and re-seeded once per batch of
suggestions (with several workers the batch's re-seeds go to different
points); when no front point is left, the wrapped strategy chooses instead. Both results stay in the study: the front is
over all trials, so a re-seeded trial can add to it and never takes from it.

The normalization is the study's declared basis (``reference_front``, or
``ideal_point`` and ``nadir_point``, :mod:`mobo.normalization`), else the
ideal and nadir of the feasible trials so far. A re-seeded trial records
``extra["reseed"] = {"of": <trial id>, "contribution": <its exclusive HV>}``
and its generator is ``reseed``.

Trials are counted by the budget in trials, so the config refuses ``reseed``
with ``budget_steps``.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from ..metrics import exclusive_contributions
from ..normalization import metric_basis
from ..objectives import simplex_distance
from ..study import TrialRecord
from .base import EPS, Strategy, Suggestion

__all__ = ["RESEED_VISITS", "ReseedStrategy"]

#: Trainings of one weight point at most, the first included.
RESEED_VISITS = 3


class ReseedStrategy(Strategy):
    """``inner`` chooses the first ``budget - reseed`` trials; the last ``reseed`` re-train the
    front point with the largest exclusive HV contribution with a new training seed.

    Args:
        inner: the strategy that chooses the other trials.
        config: the study config (``budget``, ``reseed``, ``seed``, ``seed_per_trial``, the
            objectives and the declared normalization).
    """

    def __init__(self, inner: Strategy, config: Any):
        self.inner = inner
        self.name = inner.name
        self.joint_batches = inner.joint_batches
        self.config = config
        self.first = int(config.budget) - int(config.reseed)  # trial numbers from here re-seed

    def suggest(self, records: Sequence[TrialRecord], n: int) -> list[Suggestion]:
        if n < 1:
            return []
        number = len(records)
        own = max(0, min(n, self.first - number))
        out = self.inner.suggest(records, own) if own else []
        taken: list[tuple[float, ...]] = []  # weights re-seeded in this batch
        for i in range(len(out), n):
            s = self._reseed(records, number + i, taken)
            if s is None:  # no front point left to re-seed: the strategy chooses
                out += self.inner.suggest(records, n - len(out))
                break
            out.append(s)
        return out[:n]

    # -- choosing ----------------------------------------------------------------------
    def _reseed(
        self,
        records: Sequence[TrialRecord],
        number: int,
        taken: list[tuple[float, ...]],
    ) -> Suggestion | None:
        done = [r for r in records if r.feasible and r.objectives is not None]
        if not done:
            return None
        F = np.array([r.objectives for r in done], dtype=float)
        norm = metric_basis(self.config, F).normalization  # declared, else from these trials
        gain = exclusive_contributions(norm.scale(F), norm.reference)
        for j in sorted(range(len(done)), key=lambda j: (-gain[j], j)):
            if gain[j] <= 0:
                return None
            w = tuple(float(x) for x in done[j].weights)
            same = [r for r in records if simplex_distance(r.weights, w) <= EPS]
            if len(same) >= RESEED_VISITS or any(simplex_distance(t, w) <= EPS for t in taken):
                continue  # trained enough, or re-seeded in this batch already
            used = {int(r.request.seed) for r in same}
            seed = self.config.trial_seed(number)
            while seed in used:
                seed += 1
            taken.append(w)
            extra = {"reseed": {"of": done[j].trial_id, "contribution": float(gain[j])}}
            weights = None if len(w) == 2 else w
            return Suggestion(w[1], "reseed", extra, weights, {"seed": seed})
        return None
