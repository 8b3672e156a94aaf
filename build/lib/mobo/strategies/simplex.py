"""The per-weight strategies over the simplex of ``k > 2`` objectives: vertices, gaps, corners, fill.

With two objectives a trial's weights are one number (alpha) and
:mod:`~mobo.strategies.extremes` and :mod:`~mobo.strategies.ols` work on
the line; with ``k`` objectives they are a point ``w`` of the simplex and
these steps take their place, with the same rules for ``min_spacing``
(measured by :func:`mobo.objectives.simplex_distance`):

* **vertices** (generator ``extremes``): each objective alone, ``w = e_j``,
  in objective order;
* **gap**: the front of the completed (feasible) trials, each objective
  scaled by the front's own range; two front points are neighbours when
  their weights share an edge of the Delaunay triangulation of the front's
  weights (``scipy.spatial.Delaunay``; every pair while the weights do not
  span the simplex); the neighbours farthest apart in objective space get the
  midpoint of their weights, unless it lies within ``min_spacing`` of a
  tried weight (then the next pair). A pending trial counts as tried, so
  ``n`` workers split ``n`` different pairs;
* **corner** (``ols``): the corner weights of the convex coverage set, the
  vertices of the upper surface of ``{(w, v): v <= w . z_i}`` over the simplex
  (``scipy.spatial.HalfspaceIntersection``), each with the optimistic
  improvement bound of Roijers et al.: ``f(c)`` minus the largest value a
  concave function through the known values can take at ``c``, i.e. the best
  convex combination of the evaluated weights' values (and 0 at a vertex not
  evaluated, costs being never negative), a linear program
  (``scipy.optimize.linprog``);
* **fill**: the point of a fine lattice of the simplex (resolution
  ``ceil(2 / min_spacing)``) farthest from every tried weight, at least
  ``min_spacing`` from every pending one; none: wait for a pending trial.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, replace

import numpy as np

from ..metrics import pareto_mask
from ..objectives import lattice, simplex_distance
from ..study import TrialRecord
from .base import EPS, Suggestion, one_at_a_time

__all__ = [
    "Points",
    "SimplexCorner",
    "corner_weights_simplex",
    "select_corner",
    "select_fill",
    "select_gap",
    "select_vertex",
    "suggest_points",
]

Weights = tuple[float, ...]
#: A corner whose improvement bound is below this (in reward units) has nothing to gain.
MIN_IMPROVEMENT = 1e-12


def _distances(u: np.ndarray, v: np.ndarray) -> np.ndarray:
    """``len(u) x len(v)`` total-variation distances (as :func:`simplex_distance`)."""
    d = u[:, None, 1:] - v[None, :, 1:]
    return 0.5 * (np.abs(d).sum(axis=2) + np.abs(d.sum(axis=2)))


@dataclass(frozen=True)
class Points:
    """The trial records by weights: completed feasible ``(w, z)``, failed (or infeasible), pending."""

    done: tuple[tuple[Weights, tuple[float, ...]], ...] = ()
    failed: tuple[Weights, ...] = ()
    pending: tuple[Weights, ...] = ()
    seeded: int = 0
    """The first ``seeded`` of ``done`` are points of the front that no trial of this
    strategy tried (a conditioned policy's): on the front, but not tried weights."""

    @classmethod
    def of(cls, records: Sequence[TrialRecord]) -> Points:
        done, failed, pending = [], [], []
        for r in records:
            w = tuple(map(float, r.weights))
            if r.objectives is not None and r.feasible:
                done.append((w, tuple(map(float, r.objectives))))
            elif r.final:
                failed.append(w)
            else:
                pending.append(w)
        return cls(tuple(done), tuple(failed), tuple(pending))

    def plus_pending(self, w: Sequence[float]) -> Points:
        return replace(self, pending=(*self.pending, tuple(map(float, w))))

    @property
    def tried(self) -> tuple[Weights, ...]:
        return tuple(w for w, _ in self.done[self.seeded :]) + self.failed + self.pending

    def clearance(self, w: Sequence[float], pending_only: bool = False) -> float:
        """Distance from ``w`` to the nearest tried (or pending) weight; ``inf`` if none."""
        pool = self.pending if pending_only else self.tried
        return min((simplex_distance(w, t) for t in pool), default=math.inf)


def _vertex(k: int, j: int) -> Weights:
    return tuple(1.0 if i == j else 0.0 for i in range(k))


def select_vertex(obs: Points, k: int, min_spacing: float) -> Suggestion | None:
    """The first vertex of the simplex not tried yet (and clear of pending trials)."""
    for j in range(k):
        v = _vertex(k, j)
        if obs.clearance(v) > EPS and obs.clearance(v, pending_only=True) >= min_spacing - EPS:
            return Suggestion.at(v, "extremes")
    return None


def _neighbour_pairs(W: np.ndarray) -> list[tuple[int, int]]:
    """Edges of the Delaunay triangulation of the weights (free coordinates); all pairs if degenerate."""
    n, k = W.shape
    pairs = {(i, j) for i in range(n) for j in range(i + 1, n)}
    if n <= k - 1:
        return sorted(pairs)
    from scipy.spatial import Delaunay, QhullError

    try:
        tri = Delaunay(W[:, 1:])
    except (QhullError, ValueError):  # the weights lie in a lower-dimensional face
        return sorted(pairs)
    edges = set()
    for simplex in tri.simplices:
        for a in range(len(simplex)):
            for b in range(a + 1, len(simplex)):
                i, j = sorted((int(simplex[a]), int(simplex[b])))
                edges.add((i, j))
    return sorted(edges)


def front_pairs(obs: Points) -> list[tuple[float, Weights, Weights]]:
    """Neighbouring front points: ``(normalized distance, w_a, w_b)``, largest first."""
    if len(obs.done) < 2:
        return []
    F = np.array([z for _, z in obs.done], dtype=float)
    W = np.array([w for w, _ in obs.done], dtype=float)
    keep = pareto_mask(F)
    F, W = F[keep], W[keep]
    _, first = np.unique(W.round(12), axis=0, return_index=True)  # one point per weight
    first = np.sort(first)
    F, W = F[first], W[first]
    if len(F) < 2:
        return []
    span = F.max(axis=0) - F.min(axis=0)
    span[span <= 0] = 1.0
    Z = (F - F.min(axis=0)) / span
    out = [
        (float(np.linalg.norm(Z[i] - Z[j])), tuple(map(float, W[i])), tuple(map(float, W[j])))
        for i, j in _neighbour_pairs(W)
    ]
    return sorted(out, key=lambda t: (-t[0], t[1], t[2]))


def select_gap(obs: Points, min_spacing: float) -> Suggestion | None:
    """The midpoint of the farthest neighbouring front points that is clear of every tried weight."""
    for size, wa, wb in front_pairs(obs):
        mid = tuple((a + b) / 2 for a, b in zip(wa, wb, strict=True))
        if obs.clearance(mid) >= min_spacing - EPS:
            return Suggestion.at(mid, "gap", {"gap": size, "between": [list(wa), list(wb)]})
    return None


def select_fill(obs: Points, k: int, min_spacing: float) -> Suggestion | None:
    """The fine-lattice point farthest from every tried weight (see the module docstring)."""
    res = max(2, math.ceil(2.0 / min_spacing - 1e-9))
    grid = np.array([[float(x) for x in p] for p in lattice(k, res)])
    ok = np.ones(len(grid), dtype=bool)
    if obs.pending:
        ok = _distances(grid, np.array(obs.pending)).min(axis=1) >= min_spacing - EPS
    if not ok.any():
        return None
    tried = obs.tried
    clear = _distances(grid, np.array(tried)).min(axis=1) if tried else np.full(len(grid), np.inf)
    clear = np.where(ok, clear, -1.0)
    i = int(np.argmax(clear))  # the first of equal ones
    c = float(clear[i])
    return Suggestion.at(
        tuple(map(float, grid[i])), "fill", {"clearance": c if math.isfinite(c) else None}
    )


@dataclass(frozen=True)
class SimplexCorner:
    """A corner weight of the CCS, its optimistic improvement bound, the weights of the trials meeting there."""

    weights: Weights
    improvement: float
    between: tuple[Weights, ...]


def corner_weights_simplex(
    done: Sequence[tuple[Sequence[float], Sequence[float]]], scale: Sequence[float]
) -> list[SimplexCorner]:
    """The corner weights of the completed trials' CCS, largest improvement bound first.

    Args:
        done: ``(w, z)`` of the completed trials: ``k`` weights, ``k`` raw objectives.
        scale: raw units per reward unit, one per objective (:func:`mobo.strategies.ols.reward_scale`).
    """
    if not done:
        return []
    from scipy.optimize import linprog
    from scipy.spatial import HalfspaceIntersection, QhullError

    W = np.array([w for w, _ in done], dtype=float)
    Z = np.array([z for _, z in done], dtype=float) / np.asarray(scale, dtype=float)
    k = Z.shape[1]

    def f(w: np.ndarray) -> float:
        return float(np.min(Z @ w))

    # x = (w_2 .. w_k, v), w_1 = 1 - sum: halfspaces A x + b <= 0
    rows = [[*(-(z[1:] - z[0])), 1.0, -z[0]] for z in Z]  # v <= w . z_i
    rows += [[-1.0 if j == i else 0.0 for j in range(k - 1)] + [0.0, 0.0] for i in range(k - 1)]
    rows += [[1.0] * (k - 1) + [0.0, -1.0], [0.0] * (k - 1) + [-1.0, -1.0]]  # w_1 >= 0, v >= -1
    centre = np.full(k, 1.0 / k)
    try:
        hs = HalfspaceIntersection(np.array(rows), np.array([*centre[1:], f(centre) - 0.5]))
    except QhullError:
        return []
    known = {tuple(np.round(w, 12)): f(w) for w in W}
    for j in range(k):  # a vertex not evaluated: cost 0 at best
        known.setdefault(_vertex(k, j), 0.0)
    KW = np.array(list(known), dtype=float)
    KF = np.array(list(known.values()), dtype=float)
    corners: dict[tuple[float, ...], SimplexCorner] = {}
    for x in hs.intersections:
        if x[-1] < -0.5:  # the bottom of the box
            continue
        w = np.clip(np.array([1.0 - x[:-1].sum(), *x[:-1]]), 0.0, 1.0)
        w = w / w.sum()
        if w.max() > 1.0 - 1e-9:  # a vertex of the simplex: the vertex step's
            continue
        key = tuple(np.round(w, 9))
        if key in corners:
            continue
        lp = linprog(-KF, A_eq=KW.T, b_eq=w, bounds=(0, None), method="highs")
        if not lp.success:
            continue
        gain = f(w) - float(-lp.fun)
        if gain > MIN_IMPROVEMENT:
            costs = Z @ w
            active = tuple(
                tuple(map(float, W[i])) for i in np.flatnonzero(costs <= costs.min() + 1e-9)
            )
            corners[key] = SimplexCorner(tuple(map(float, w)), float(gain), active)
    return sorted(corners.values(), key=lambda c: (-c.improvement, c.weights))


def select_corner(obs: Points, scale: Sequence[float], min_spacing: float) -> Suggestion | None:
    """The corner with the largest bound that is clear of every tried weight."""
    for c in corner_weights_simplex(obs.done, scale):
        if obs.clearance(c.weights) >= min_spacing - EPS:
            extra = {"improvement_bound": c.improvement, "between": [list(b) for b in c.between]}
            return Suggestion.at(c.weights, "corner", extra)
    return None


def suggest_points(
    obs: Points, n: int, step: Callable[[Points], Suggestion | None]
) -> list[Suggestion]:
    """Up to ``n`` suggestions from ``step(obs)``, each then treated as pending for the next."""
    return one_at_a_time(obs, n, step, lambda s: s.point)
