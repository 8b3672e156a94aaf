"""``extremes``: alpha 0 and 1 first, then bisect the largest normalized gap of the front.

After the two extremes, each suggestion goes between the two neighbouring
front points that lie farthest apart in objective space, each objective
scaled by the current front's range (its ideal and nadir): the alpha midway
between theirs. When that alpha is within ``min_spacing`` of a tried alpha
(a dominated or failed trial sits there), the farthest free point between
the two is taken instead; when there is none, the next largest gap. When no
gap can be split, the sweep fills the widest free stretch of [0, 1].

Pending trials are placed on the straight line between their completed
neighbours in alpha (a "believer" guess), so ``k`` suggestions at once split
``k`` different gaps (or one gap into ``k + 1``). A suggestion is never within
``min_spacing`` of a pending trial.

:func:`select_extreme`, :func:`select_gap` and :func:`select_fill` are the
three steps, shared with ``ols`` and ``mobo-extremes``.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from ..metrics import pareto_mask
from ..study import TrialRecord
from . import simplex
from .base import EPS, Observed, Strategy, Suggestion, free_points, one_at_a_time

__all__ = [
    "ExtremesStrategy",
    "Gap",
    "front_gaps",
    "select_extreme",
    "select_fill",
    "select_gap",
    "suggest_sequentially",
]


@dataclass(frozen=True)
class Gap:
    """Two neighbouring front points: their normalized distance and their alphas (ascending)."""

    size: float
    lo: float
    hi: float


def _believed(obs: Observed) -> list[tuple[float, tuple[float, ...]]]:
    """Completed points plus each pending alpha on the line between its completed neighbours."""
    by_alpha: dict[float, list[tuple[float, ...]]] = {}
    for a, z in obs.done:
        by_alpha.setdefault(a, []).append(z)
    alphas = sorted(by_alpha)
    mean = {a: np.mean(by_alpha[a], axis=0) for a in alphas}
    out = list(obs.done)
    for p in obs.pending:
        below = [a for a in alphas if a <= p]
        above = [a for a in alphas if a >= p]
        if not below or not above:
            continue
        lo, hi = below[-1], above[0]
        t = 0.0 if hi - lo <= EPS else (p - lo) / (hi - lo)
        out.append((p, tuple(map(float, mean[lo] + t * (mean[hi] - mean[lo])))))
    return out


def front_gaps(obs: Observed) -> list[Gap]:
    """The gaps between neighbouring front points (pending trials believed), largest first."""
    pts = _believed(obs)
    if len(pts) < 2:
        return []
    F = np.array([z for _, z in pts], dtype=float)
    alphas = np.array([a for a, _ in pts], dtype=float)
    keep = pareto_mask(F)
    F, alphas = F[keep], alphas[keep]
    order = np.lexsort(F.T[::-1])
    F, alphas = F[order], alphas[order]
    span = F.max(axis=0) - F.min(axis=0)
    span[span <= 0] = 1.0
    Z = (F - F.min(axis=0)) / span
    gaps = [
        Gap(float(np.linalg.norm(Z[i + 1] - Z[i])), *sorted((alphas[i], alphas[i + 1])))
        for i in range(len(Z) - 1)
    ]
    return sorted(gaps, key=lambda g: (-g.size, g.lo))


def select_extreme(obs: Observed, min_spacing: float) -> Suggestion | None:
    """Alpha 0, then 1, if not tried yet."""
    for a in (0.0, 1.0):
        if not obs.is_tried(a) and obs.clearance(a, pending_only=True) >= min_spacing - EPS:
            return Suggestion(a, "extremes")
    return None


def select_gap(obs: Observed, min_spacing: float) -> Suggestion | None:
    """The free point of the largest front gap that can be split (see the module docstring)."""
    tried = obs.tried
    for gap in front_gaps(obs):
        ok = [(x, c) for x, c in free_points(tried, gap.lo, gap.hi) if c >= min_spacing - EPS]
        if ok:
            x, c = max(ok, key=lambda t: (t[1], -t[0]))
            extra = {"gap": gap.size, "between": [gap.lo, gap.hi]}
            return Suggestion(x, "gap", extra)
    return None


def select_fill(obs: Observed, min_spacing: float) -> Suggestion | None:
    """The point of [0, 1] farthest from every tried alpha.

    While every free point lies within ``min_spacing`` of a tried alpha, the
    farthest one at least ``min_spacing`` from every pending trial; ``None``
    when there is none (wait for a pending trial to end).
    """
    pts = free_points(obs.tried, 0.0, 1.0)
    ok = [(x, c) for x, c in pts if obs.clearance(x, pending_only=True) >= min_spacing - EPS]
    if not ok:
        return None
    x, c = max(ok, key=lambda t: (t[1], -t[0]))
    return Suggestion(x, "fill", {"clearance": c})


def suggest_sequentially(obs: Observed, n: int, step) -> list[Suggestion]:
    """Up to ``n`` suggestions from ``step(obs)``, each then treated as pending for the next."""
    return one_at_a_time(obs, n, step, lambda s: s.alpha)


class ExtremesStrategy(Strategy):
    """Extremes first, then largest-gap bisection (see the module docstring).

    With ``k > 2`` objectives the same over the weight simplex
    (:mod:`mobo.strategies.simplex`): its vertices, then the midpoint of the
    farthest neighbouring front points, then filling.

    Args:
        min_spacing: no suggestion within this distance of a pending
            trial's weights, nor (while avoidable) of any tried weights.
        k: the number of objectives.
    """

    name = "extremes"

    def __init__(self, min_spacing: float, k: int = 2):
        self.min_spacing = float(min_spacing)
        self.k = int(k)

    def step(self, obs: Observed) -> Suggestion | None:
        d = self.min_spacing
        return select_extreme(obs, d) or select_gap(obs, d) or select_fill(obs, d)

    def step_simplex(self, obs: simplex.Points) -> Suggestion | None:
        d, k = self.min_spacing, self.k
        return (
            simplex.select_vertex(obs, k, d)
            or simplex.select_gap(obs, d)
            or simplex.select_fill(obs, k, d)
        )

    def suggest(self, records: Sequence[TrialRecord], n: int) -> list[Suggestion]:
        if self.k > 2:
            return simplex.suggest_points(simplex.Points.of(records), n, self.step_simplex)
        return suggest_sequentially(Observed.of(records), n, self.step)
