"""Pareto-front quality metrics of the paper (Sect. 4.4), for minimized objectives.

All functions take an ``n x m`` array of objective vectors (``m = 2`` here:
tracking error [deg], power [W]), both minimized, in raw units (the paper
computes its metrics on raw values; no normalization).

* :func:`pareto_mask`, :func:`pareto_front`: the non-dominated points. Exact
  duplicates count once (the first in input order): a duplicate adds nothing
  to the front and would give a zero nearest-neighbour distance in spacing.
* :func:`hypervolume`: the Lebesgue measure of the region dominated by the
  front and bounded by the reference point ``r`` (exact 2-D sweep). Points
  not strictly better than ``r`` in every objective contribute nothing.
* :func:`spacing`: ``S = sqrt(sum_i (dbar - d_i)^2 / (n - 1))``, ``d_i`` the
  Euclidean distance from front point ``i`` to its nearest neighbour on the
  front; NaN when the front has fewer than 2 points (undefined).
* :func:`maximum_spread`: ``MS = sqrt(sum_k (max_k - min_k)^2)`` over the front.
* :func:`progression`: the three metrics after each trial, in trial order.
* :func:`trials_to_reach`: the first trial after which the hypervolume
  reaches a target (e.g. the grid's final hypervolume).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

__all__ = [
    "FrontMetrics",
    "front_metrics",
    "hypervolume",
    "maximum_spread",
    "pareto_front",
    "pareto_mask",
    "progression",
    "spacing",
    "trials_to_reach",
]


def _points(points: object, name: str = "points") -> np.ndarray:
    F = np.asarray(points, dtype=float)
    if F.size == 0:
        return np.zeros((0, 2))
    if F.ndim != 2:
        raise ValueError(f"{name} must be an n x m array, got shape {F.shape}")
    if not np.all(np.isfinite(F)):
        raise ValueError(f"{name} must be finite (drop failed trials first)")
    return F


def pareto_mask(points: object) -> np.ndarray:
    """Which points are non-dominated (minimization); of exact duplicates only the first.

    Args:
        points: ``n x m`` objective vectors.

    Returns:
        ``n`` boolean array.
    """
    F = _points(points)
    n = len(F)
    mask = np.ones(n, dtype=bool)
    for i in range(n):
        le = np.all(F <= F[i], axis=1)
        lt = np.any(F < F[i], axis=1)
        if np.any(le & lt):  # some point dominates i
            mask[i] = False
            continue
        same = np.all(F == F[i], axis=1)
        if np.any(same[:i]):  # a duplicate came earlier
            mask[i] = False
    return mask


def pareto_front(points: object) -> np.ndarray:
    """The non-dominated points without duplicates, sorted by the first objective.

    Returns:
        ``k x m`` array, ``k <= n``.
    """
    F = _points(points)
    front = F[pareto_mask(F)]
    return front[np.lexsort(front.T[::-1])] if len(front) else front


def hypervolume(points: object, reference: Sequence[float]) -> float:
    """Exact 2-D hypervolume of ``points`` (any set; dominated points are ignored).

    Args:
        points: ``n x 2`` objective vectors, minimized.
        reference: ``(r1, r2)``, worse than every point of interest.

    Returns:
        The dominated area in objective units (deg * W here); 0 for no point inside.
    """
    F = _points(points)
    r = np.asarray(reference, dtype=float)
    if r.shape != (2,) or not np.all(np.isfinite(r)):
        raise ValueError(f"reference must be two finite numbers, got {reference!r}")
    if len(F) and F.shape[1] != 2:
        raise ValueError(f"hypervolume is implemented for 2 objectives, got {F.shape[1]}")
    inside = F[np.all(F < r, axis=1)] if len(F) else F
    if not len(inside):
        return 0.0
    front = pareto_front(inside)  # f1 ascending, hence f2 descending
    xs = np.append(front[1:, 0], r[0])
    return float(np.sum((xs - front[:, 0]) * (r[1] - front[:, 1])))


def spacing(front: object) -> float:
    """The paper's spacing of a front (lower = more even); NaN for fewer than 2 points."""
    F = _points(front, "front")
    n = len(F)
    if n < 2:
        return math.nan
    dist = np.sqrt(((F[:, None, :] - F[None, :, :]) ** 2).sum(axis=2))
    np.fill_diagonal(dist, np.inf)
    d = dist.min(axis=1)
    return float(math.sqrt(np.sum((d.mean() - d) ** 2) / (n - 1)))


def maximum_spread(front: object) -> float:
    """The paper's maximum spread: Euclidean norm of the objective ranges; 0 for < 2 points."""
    F = _points(front, "front")
    if len(F) < 2:
        return 0.0
    return float(np.linalg.norm(F.max(axis=0) - F.min(axis=0)))


@dataclass(frozen=True)
class FrontMetrics:
    """Metrics of one set of trials (its Pareto front)."""

    hypervolume: float
    spacing: float  # NaN when the front has < 2 points
    maximum_spread: float
    n_points: int  # completed trials considered
    n_front: int  # points on the front (duplicates once)


def front_metrics(points: object, reference: Sequence[float]) -> FrontMetrics:
    """Hypervolume, spacing and maximum spread of the Pareto front of ``points``."""
    F = _points(points)
    front = pareto_front(F)
    return FrontMetrics(
        hypervolume(F, reference), spacing(front), maximum_spread(front), len(F), len(front)
    )


def progression(
    objectives: Sequence[Sequence[float] | None], reference: Sequence[float]
) -> list[FrontMetrics]:
    """Metrics after each trial, in the given (trial) order.

    Args:
        objectives: one entry per trial; ``None`` for a trial without
            objectives (failed), which leaves the metrics unchanged.
        reference: hypervolume reference point.

    Returns:
        One :class:`FrontMetrics` per trial: entry ``k`` covers trials ``0..k``.
    """
    seen: list[Sequence[float]] = []
    out = []
    for obj in objectives:
        if obj is not None:
            seen.append(obj)
        out.append(front_metrics(seen, reference))
    return out


def trials_to_reach(
    hypervolumes: Sequence[float], target: float, rel_tol: float = 1e-9
) -> int | None:
    """The number of trials after which the hypervolume first reaches ``target``.

    Args:
        hypervolumes: hypervolume after each trial (e.g. from :func:`progression`).
        target: e.g. the grid's final hypervolume.
        rel_tol: relative tolerance for "reached" (floating-point noise).

    Returns:
        1-based trial count, or ``None`` if never reached.
    """
    for k, hv in enumerate(hypervolumes, start=1):
        if hv >= target - rel_tol * abs(target):
            return k
    return None
