"""``grid`` (the paper's) and ``grid-coarse``: a uniform lattice of the weight simplex.

Two objectives: ``budget`` equally spaced alpha in [0, 1] (``grid_points``
of them when the config sets it). ``grid`` runs them in ascending order
(trial ``k`` gets ``k / (budget - 1)``). ``grid-coarse`` runs the same values
coarse to fine: 0, 1, then repeatedly the grid index midway across the widest
stretch of untried indices (the leftmost of equal stretches; the lower index
when the middle falls between two), so a sweep cut short still spans the
whole range. For 11 values: 0, 1, 0.5, 0.2, 0.7, 0.3, 0.8, 0.1, 0.4, 0.6, 0.9.

``k > 2`` objectives: the lattice ``{i / n : i_1 + ... + i_k = n}`` with
``n + 1 = grid_points`` points per edge (default: the lattice whose size is
the budget; 11 per edge and 3 objectives give 66 points), exact rational
points (each weight the float nearest to ``i / n``). ``grid`` runs it in the
lattice's order (:func:`mobo.objectives.lattice`: ascending in the last
weight, then the one before; with the paper's objectives first, its first
``grid_points`` trials are the paper's grid). ``grid-coarse`` runs the
vertices (objective order), then repeatedly the lattice point farthest from
every point so far (:func:`mobo.objectives.simplex_distance`, exact; ties:
the first in the lattice's order). A ``budget`` below the lattice's size runs
its first ``budget`` points in that order.
"""

from __future__ import annotations

from collections.abc import Sequence
from fractions import Fraction

from ..objectives import lattice, lattice_size
from ..study import TrialRecord
from .base import Strategy, Suggestion

__all__ = ["GRID_ORDERS", "GridStrategy", "coarse_to_fine", "farthest_first"]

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


def farthest_first(points: Sequence[tuple[Fraction, ...]]) -> list[int]:
    """Indices of lattice points: the vertices, then each time the point farthest from the chosen.

    Distances are exact (twice the total-variation distance, in the lattice's
    rationals); ties go to the lowest index.
    """
    k = len(points[0])

    def dist(a: tuple[Fraction, ...], b: tuple[Fraction, ...]) -> Fraction:
        return sum((abs(x - y) for x, y in zip(a, b, strict=True)), Fraction(0))

    order = [i for j in range(k) for i, p in enumerate(points) if p[j] == 1]
    near = [min(dist(p, points[i]) for i in order) for p in points]
    while len(order) < len(points):
        best = max(range(len(points)), key=lambda i: (near[i], -i))
        order.append(best)
        near = [min(d, dist(p, points[best])) for d, p in zip(near, points, strict=True)]
    return order


class GridStrategy(Strategy):
    """The grid; trial ``k`` gets its ``k``-th point in ``order`` (see the module docstring).

    Args:
        budget: trials of the sweep.
        order: ``"ascending"`` or ``"coarse-to-fine"``.
        k: the number of objectives.
        points_per_edge: lattice points per edge; ``None``: ``budget`` for two
            objectives, else the lattice of ``budget`` points.
    """

    name = "grid"

    def __init__(
        self, budget: int, order: str = "ascending", k: int = 2, points_per_edge: int | None = None
    ):
        if order not in GRID_ORDERS:
            raise ValueError(f"order must be one of {GRID_ORDERS}, got {order!r}")
        self.budget = budget
        self.order = order
        self.k = k
        if order == "coarse-to-fine":
            self.name = "grid-coarse"
        if k == 2:
            n = points_per_edge or budget
            values = [0.5] if n == 1 else [j / (n - 1) for j in range(n)]
            idx = coarse_to_fine(n) if order == "coarse-to-fine" else range(n)
            self.indices = list(idx)[:budget]
            self.alphas = [values[i] for i in self.indices]
            self.points: list[tuple[Fraction, ...]] = []
            return
        n = points_per_edge or next(m for m in range(2, budget + 2) if lattice_size(k, m) >= budget)
        self.points = lattice(k, n - 1)
        idx = farthest_first(self.points) if order == "coarse-to-fine" else range(len(self.points))
        self.indices = list(idx)[:budget]
        self.alphas = [float(self.points[i][1]) for i in self.indices]

    def suggest(self, records: Sequence[TrialRecord], n: int) -> list[Suggestion]:
        start = len(records)
        if self.k == 2:
            return [
                Suggestion(a, "grid", {"grid_index": self.indices[start + i]})
                for i, a in enumerate(self.alphas[start : start + n])
            ]
        out = []
        for i in self.indices[start : start + n]:
            p = self.points[i]  # int / int: the float nearest to each rational weight
            extra = {"grid_index": i, "lattice": [str(x) for x in p]}
            out.append(Suggestion.at([x.numerator / x.denominator for x in p], "grid", extra))
        return out
