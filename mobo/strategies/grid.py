"""``grid`` (the paper's) and ``grid-coarse``: ``budget`` equally spaced alpha in [0, 1].

``grid`` runs them in ascending order (trial ``k`` gets ``k / (budget - 1)``).
``grid-coarse`` runs the same values coarse to fine: 0, 1, then repeatedly
the grid index midway across the widest stretch of untried indices (the
leftmost of equal stretches; the lower index when the middle falls between
two), so a sweep cut short still spans the whole range. For 11 values:
0, 1, 0.5, 0.2, 0.7, 0.3, 0.8, 0.1, 0.4, 0.6, 0.9.
"""

from __future__ import annotations

from collections.abc import Sequence

from ..study import TrialRecord
from .base import Strategy, Suggestion

__all__ = ["GRID_ORDERS", "GridStrategy", "coarse_to_fine"]

GRID_ORDERS = ("ascending", "coarse-to-fine")


def coarse_to_fine(n: int) -> list[int]:
    """The indices ``0 .. n-1`` in coarse-to-fine order (see the module docstring)."""
    if n <= 2:
        return list(range(n))
    order = [0, n - 1]
    while len(order) < n:
        chosen = sorted(order)
        widest = max(
            zip(chosen[:-1], chosen[1:], strict=True), key=lambda ab: (ab[1] - ab[0], -ab[0])
        )
        order.append((widest[0] + widest[1]) // 2)
    return order


class GridStrategy(Strategy):
    """``budget`` equally spaced alpha in [0, 1]; trial ``k`` gets the ``k``-th in ``order``."""

    name = "grid"

    def __init__(self, budget: int, order: str = "ascending"):
        if order not in GRID_ORDERS:
            raise ValueError(f"order must be one of {GRID_ORDERS}, got {order!r}")
        self.budget = budget
        self.order = order
        values = [0.5] if budget == 1 else [k / (budget - 1) for k in range(budget)]
        idx = coarse_to_fine(budget) if order == "coarse-to-fine" else range(budget)
        self.alphas = [values[i] for i in idx]
        self.indices = list(idx)
        if order == "coarse-to-fine":
            self.name = "grid-coarse"

    def suggest(self, records: Sequence[TrialRecord], n: int) -> list[Suggestion]:
        start = len(records)
        return [
            Suggestion(a, "grid", {"grid_index": self.indices[start + i]})
            for i, a in enumerate(self.alphas[start : start + n])
        ]
