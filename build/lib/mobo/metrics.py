"""Pareto-front quality metrics for minimized objectives, for any number ``m >= 2`` of them.

All functions take an ``n x m`` array of objective vectors (here ``m = 2``:
tracking error [deg], power [W]; the functions do not assume it), every
objective minimized.

* :func:`pareto_mask`, :func:`pareto_front`: the non-dominated points. Exact
  duplicates count once (the first in input order): a duplicate adds nothing
  to the front and would give a zero nearest-neighbour distance in spacing.
* :func:`hypervolume`: the Lebesgue measure of the region dominated by the
  front and bounded by the reference point ``r``, exact (a sweep in 2-D,
  slicing along the last objective above). Points not strictly better than
  ``r`` in every objective contribute nothing. This is the paper's metric,
  on raw values with a fixed reference point.
* :class:`Normalization` and :func:`hypervolume_normalized`: objectives
  scaled by an ideal and a nadir point, ``z = (f - ideal) / (nadir - ideal)``,
  the reference point at nadir + 10 % of the range (1.1 in every normalized
  objective). The ideal and nadir are declared before results are seen (the
  study config, or a reference front such as a replay table's non-dominated
  set); :attr:`Normalization.source` says where they came from.
* :func:`igd_plus`: IGD+ (Ishibuchi et al. 2015) of a point set against a
  reference front: the mean over the reference points ``z`` of the distance
  ``sqrt(sum_k max(a_k - z_k, 0)^2)`` to the nearest point ``a`` of the set
  (lower is better, 0 when the set dominates the whole reference front).
* :func:`best_point_share`: the share of the hypervolume that the front point
  with the lowest first objective (the lowest tracking error) dominates alone,
  i.e. its own box up to ``r``. With a far reference point this box is most
  of the paper's hypervolume.
* :func:`spacing`: ``S = sqrt(sum_i (dbar - d_i)^2 / (n - 1))``, ``d_i`` the
  Euclidean distance from front point ``i`` to its nearest neighbour on the
  front; NaN when the front has fewer than 2 points (undefined).
* :func:`maximum_spread`: ``MS = sqrt(sum_k (max_k - min_k)^2)`` over the front.
* :func:`progression`: the metrics after each trial, in trial order.
* :func:`trials_to_reach`: the first trial after which a metric reaches a
  target (e.g. the grid's final hypervolume).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

__all__ = [
    "HV_MARGIN",
    "FrontMetrics",
    "Normalization",
    "best_point_share",
    "exclusive_contributions",
    "front_metrics",
    "hypervolume",
    "hypervolume_normalized",
    "igd_plus",
    "maximum_spread",
    "pareto_front",
    "pareto_mask",
    "progression",
    "spacing",
    "trials_to_reach",
]

#: Reference point of the normalized hypervolume: nadir + this share of the range.
HV_MARGIN = 0.1


def _points(points: object, name: str = "points") -> np.ndarray:
    F = np.asarray(points, dtype=float)
    if F.size == 0:
        return np.zeros((0, F.shape[1] if F.ndim == 2 else 2))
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
    """The non-dominated points without duplicates, sorted by the first objective (then the next).

    Returns:
        ``k x m`` array, ``k <= n``.
    """
    F = _points(points)
    front = F[pareto_mask(F)]
    return front[np.lexsort(front.T[::-1])] if len(front) else front


def _reference(reference: Sequence[float], m: int | None) -> np.ndarray:
    r = np.asarray(reference, dtype=float)
    if r.ndim != 1 or len(r) < 2 or not np.all(np.isfinite(r)) or (m is not None and len(r) != m):
        want = f"{m} finite numbers" if m else "finite numbers, one per objective"
        raise ValueError(f"reference must be {want}, got {reference!r}")
    return r


def _hv_sorted(front: np.ndarray, r: np.ndarray) -> float:
    """Exact hypervolume of a non-dominated set strictly inside ``r`` (any ``m >= 2``)."""
    if front.shape[1] == 2:  # sweep: f1 ascending, hence f2 descending
        front = front[np.argsort(front[:, 0], kind="stable")]
        xs = np.append(front[1:, 0], r[0])
        return float(np.sum((xs - front[:, 0]) * (r[1] - front[:, 1])))
    # Slicing along the last objective: between consecutive values of f_m the
    # dominated region is the (m-1)-D hypervolume of the points below the slice.
    order = np.argsort(front[:, -1], kind="stable")
    front = front[order]
    tops = np.append(front[1:, -1], r[-1])
    total = 0.0
    for i in range(len(front)):
        height = tops[i] - front[i, -1]
        if height > 0:
            below = pareto_front(front[: i + 1, :-1])
            total += height * _hv_sorted(below, r[:-1])
    return total


def hypervolume(points: object, reference: Sequence[float]) -> float:
    """Exact hypervolume of ``points`` (any set; dominated points are ignored).

    Written here rather than taken from BoTorch (``botorch...Hypervolume``),
    which would import torch into reports and ``python -m mobo status``; the
    tests check it against pymoo in 2 and 3 objectives.

    Args:
        points: ``n x m`` objective vectors, minimized.
        reference: ``m`` values, worse than every point of interest.

    Returns:
        The dominated volume in objective units (deg * W here); 0 for no point inside.
    """
    F = _points(points)
    r = _reference(reference, F.shape[1] if len(F) else None)
    inside = F[np.all(F < r, axis=1)] if len(F) else F
    if not len(inside):
        return 0.0
    return _hv_sorted(pareto_front(inside), r)


def exclusive_contributions(points: object, reference: Sequence[float]) -> np.ndarray:
    """Per point: the :func:`hypervolume` lost without it (0 for a dominated point or one
    outside the reference box)."""
    F = _points(points)
    total = hypervolume(F, reference)
    return np.array(
        [total - hypervolume(np.delete(F, i, axis=0), reference) for i in range(len(F))]
    )


@dataclass(frozen=True)
class Normalization:
    """Objective scaling ``z = (f - ideal) / (nadir - ideal)``, declared before results are seen.

    Attributes:
        ideal: ``m`` raw values (best of each objective), e.g. ``(deg, W)``.
        nadir: ``m`` raw values (worst of each objective on the front), each > ``ideal``.
        source: where they came from: ``"config"``, ``"reference front"``, or
            ``"results"`` (nothing was declared; computed from the results themselves).
        detail: a human-readable origin (file, table sha256, how it was derived).
        margin: the reference point sits at ``nadir + margin * (nadir - ideal)``.
    """

    ideal: tuple[float, ...]
    nadir: tuple[float, ...]
    source: str
    detail: str = ""
    margin: float = HV_MARGIN
    notes: tuple[str, ...] = field(default=())

    def __post_init__(self) -> None:
        lo, hi = np.asarray(self.ideal, float), np.asarray(self.nadir, float)
        if lo.ndim != 1 or lo.shape != hi.shape or len(lo) < 2:
            raise ValueError(
                f"ideal and nadir must be two points of the same length >= 2, got {self.ideal!r}, {self.nadir!r}"
            )
        if not (np.all(np.isfinite(lo)) and np.all(np.isfinite(hi)) and np.all(hi > lo)):
            raise ValueError(
                f"nadir must be finite and worse (larger) than ideal in every objective, "
                f"got ideal {self.ideal!r}, nadir {self.nadir!r}"
            )

    @classmethod
    def from_front(cls, points: object, source: str, detail: str = "") -> Normalization:
        """Ideal and nadir of the non-dominated set of ``points``.

        An objective in which the front has no range (a single point) gets a
        unit range in raw units, noted in :attr:`notes`.

        Raises:
            ValueError: no point given.
        """
        front = pareto_front(points)
        if not len(front):
            raise ValueError("cannot normalize by an empty front")
        lo, hi = front.min(axis=0), front.max(axis=0)
        notes = []
        for k in np.flatnonzero(hi <= lo):
            hi[k] = lo[k] + 1.0
            notes.append(f"objective {k} has no range on the front: unit range used")
        return cls(tuple(map(float, lo)), tuple(map(float, hi)), source, detail, notes=tuple(notes))

    @property
    def m(self) -> int:
        return len(self.ideal)

    @property
    def reference(self) -> tuple[float, ...]:
        """The normalized reference point, ``1 + margin`` in every objective."""
        return (1.0 + self.margin,) * self.m

    @property
    def raw_reference(self) -> tuple[float, ...]:
        """The same reference point in raw units."""
        lo, hi = np.asarray(self.ideal), np.asarray(self.nadir)
        return tuple(map(float, lo + (1.0 + self.margin) * (hi - lo)))

    def scale(self, points: object) -> np.ndarray:
        """``n x m`` normalized objectives."""
        F = _points(points)
        if not len(F):
            return np.zeros((0, self.m))
        if F.shape[1] != self.m:
            raise ValueError(f"points have {F.shape[1]} objectives, the normalization {self.m}")
        lo, hi = np.asarray(self.ideal), np.asarray(self.nadir)
        return (F - lo) / (hi - lo)

    def describe(self, units: Sequence[str] = ()) -> str:
        """One line for reports: source, ideal, nadir, reference point."""

        def fmt(v: Sequence[float]) -> str:
            u = list(units) + [""] * (len(v) - len(units))
            pairs = zip(v, u[: len(v)], strict=True)
            return "(" + ", ".join(f"{x:.4g}{' ' + s if s else ''}" for x, s in pairs) + ")"

        text = (
            f"{self.source}{': ' + self.detail if self.detail else ''}; ideal {fmt(self.ideal)}, "
            f"nadir {fmt(self.nadir)}, reference point nadir + {self.margin:g} x range = "
            f"{fmt(self.raw_reference)} (= {1 + self.margin:g} normalized)"
        )
        return text + "".join(f"; {n}" for n in self.notes)

    def to_dict(self) -> dict[str, Any]:
        return {
            "ideal": list(self.ideal),
            "nadir": list(self.nadir),
            "source": self.source,
            "detail": self.detail,
            "margin": self.margin,
            "reference_point": list(self.raw_reference),
            "notes": list(self.notes),
        }


def hypervolume_normalized(points: object, normalization: Normalization) -> float:
    """Hypervolume of the normalized points against ``(1 + margin, ...)`` (at most ``1.1^m``)."""
    return hypervolume(normalization.scale(points), normalization.reference)


def igd_plus(points: object, reference_front: object) -> float:
    """IGD+ of ``points`` against ``reference_front`` (both ``n x m``, same units); NaN for no point.

    Normalize both first (:meth:`Normalization.scale`) for a scale-free figure.
    """
    A = _points(points)
    Z = _points(reference_front, "reference_front")
    if not len(Z):
        raise ValueError("reference_front holds no point")
    if not len(A):
        return math.nan
    if A.shape[1] != Z.shape[1]:
        raise ValueError(f"points have {A.shape[1]} objectives, the reference front {Z.shape[1]}")
    d = np.maximum(A[None, :, :] - Z[:, None, :], 0.0)  # |Z| x |A| x m
    return float(np.sqrt((d**2).sum(axis=2)).min(axis=1).mean())


def best_point_share(points: object, reference: Sequence[float]) -> float:
    """Share of :func:`hypervolume` in the box of the lowest-first-objective front point alone.

    NaN when the hypervolume is 0.
    """
    F = _points(points)
    total = hypervolume(F, reference)
    if total <= 0:
        return math.nan
    r = np.asarray(reference, dtype=float)
    front = pareto_front(F[np.all(F < r, axis=1)])
    return float(np.prod(r - front[0]) / total)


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
    """Metrics of one set of trials (its Pareto front).

    The last three are NaN when not computed (no normalization or reference
    front given) or undefined (no point, zero hypervolume).
    """

    hypervolume: float  # the paper's: raw objectives, fixed reference point
    spacing: float  # NaN when the front has < 2 points
    maximum_spread: float
    n_points: int  # completed trials considered
    n_front: int  # points on the front (duplicates once)
    hypervolume_normalized: float = math.nan
    igd_plus: float = math.nan  # on normalized objectives when a normalization is given
    best_point_share: float = math.nan  # of ``hypervolume``


def front_metrics(
    points: object,
    reference: Sequence[float],
    normalization: Normalization | None = None,
    reference_front: object | None = None,
) -> FrontMetrics:
    """The metrics of the Pareto front of ``points``.

    Args:
        points: ``n x m`` raw objectives.
        reference: the paper's fixed reference point (raw units).
        normalization: for the normalized hypervolume (and IGD+ on normalized values).
        reference_front: ``k x m`` raw objectives, for IGD+.
    """
    F = _points(points)
    front = pareto_front(F)
    hv_n = math.nan
    igd = math.nan
    if normalization is not None:
        hv_n = hypervolume_normalized(F, normalization)
    if reference_front is not None:
        Z = _points(reference_front, "reference_front")
        if normalization is not None:
            igd = igd_plus(normalization.scale(front), normalization.scale(Z))
        else:
            igd = igd_plus(front, Z)
    return FrontMetrics(
        hypervolume(F, reference),
        spacing(front),
        maximum_spread(front),
        len(F),
        len(front),
        hv_n,
        igd,
        best_point_share(F, reference),
    )


def progression(
    objectives: Sequence[Sequence[float] | None],
    reference: Sequence[float],
    normalization: Normalization | None = None,
    reference_front: object | None = None,
) -> list[FrontMetrics]:
    """Metrics after each trial, in the given (trial) order.

    Args:
        objectives: one entry per trial; ``None`` for a trial without
            objectives (failed), which leaves the metrics unchanged.
        reference, normalization, reference_front: as in :func:`front_metrics`.

    Returns:
        One :class:`FrontMetrics` per trial: entry ``k`` covers trials ``0..k``.
    """
    seen: list[Sequence[float]] = []
    out = []
    for obj in objectives:
        if obj is not None:
            seen.append(obj)
        out.append(front_metrics(seen, reference, normalization, reference_front))
    return out


def trials_to_reach(
    values: Sequence[float], target: float, rel_tol: float = 1e-9, lower_is_better: bool = False
) -> int | None:
    """The number of trials after which a metric first reaches ``target``.

    Args:
        values: the metric after each trial (e.g. hypervolumes from :func:`progression`).
        target: e.g. the grid's final hypervolume.
        rel_tol: relative tolerance for "reached" (floating-point noise).
        lower_is_better: for IGD+ (reached = at or below the target).

    Returns:
        1-based trial count, or ``None`` if never reached.
    """
    tol = rel_tol * abs(target)
    for k, v in enumerate(values, start=1):
        if (v <= target + tol) if lower_is_better else (v >= target - tol):
            return k
    return None
