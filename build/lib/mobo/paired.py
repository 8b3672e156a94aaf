"""Statistics of the strategy benchmark: means with 95 % intervals, paired comparisons with a grid.

* :func:`mean_interval`: the mean over sweeps and its 95 % confidence
  interval from Student's t (``mean +- t_{0.975, n-1} s / sqrt(n)``, scipy),
  with the sample std (``ddof = 1``), min and max. NaN values (a metric
  undefined for a sweep) are left out and counted.
* :func:`paired_comparison`: a strategy against the grid over the same seeds:
  the paired differences (strategy - grid) with their mean and 95 % interval,
  wins / ties / losses (a win is strictly better: higher hypervolume, lower
  IGD+), the win rate (wins / pairs), and the two-sided Wilcoxon signed-rank
  p-value (``scipy.stats.wilcoxon``; zero differences are dropped, as
  Wilcoxon's original test does; NaN when every difference is zero).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np

__all__ = ["CONFIDENCE", "format_interval", "mean_interval", "paired_comparison"]

#: Level of every interval.
CONFIDENCE = 0.95


def _t_halfwidth(values: np.ndarray) -> float:
    from scipy import stats

    n = len(values)
    if n < 2:
        return math.nan
    s = float(np.std(values, ddof=1))
    return float(stats.t.ppf(0.5 + CONFIDENCE / 2, n - 1) * s / math.sqrt(n))


def mean_interval(values: Sequence[float]) -> dict[str, Any]:
    """``n`` (defined values), ``of`` (all), ``mean``, ``low``, ``high``, ``std``, ``min``, ``max``."""
    all_v = np.asarray([math.nan if v is None else float(v) for v in values], dtype=float)
    v = all_v[~np.isnan(all_v)]
    n = len(v)
    mean = float(v.mean()) if n else math.nan
    h = _t_halfwidth(v)
    return {
        "n": n,
        "of": len(all_v),
        "mean": mean,
        "low": mean - h,
        "high": mean + h,
        "std": float(np.std(v, ddof=1)) if n > 1 else math.nan,
        "min": float(v.min()) if n else math.nan,
        "max": float(v.max()) if n else math.nan,
    }


def format_interval(values: Sequence[float], digits: int = 4, sign: bool = True) -> str:
    """``"mean [low, high]"`` of :func:`mean_interval` (``"mean"`` alone for one value, ``"-"``
    for none), each with ``digits`` decimals and, with ``sign``, an explicit sign."""
    m = mean_interval(values)
    f = f"{'+' if sign else ''}.{digits}f"
    if m["n"] < 2:
        return format(m["mean"], f) if m["n"] else "-"
    return f"{m['mean']:{f}} [{m['low']:{f}}, {m['high']:{f}}]"


def paired_comparison(
    strategy: Sequence[float], grid: Sequence[float], higher_is_better: bool = True
) -> dict[str, Any]:
    """A strategy's values against the grid's, paired by position (the seed).

    Returns:
        ``n`` pairs (both defined), ``mean_diff``, ``low``, ``high`` (95 % interval of the
        mean difference), ``wins``, ``ties``, ``losses``, ``win_rate``, ``wilcoxon_p``.
    """
    from scipy import stats

    a = np.asarray(strategy, dtype=float)
    b = np.asarray(grid, dtype=float)
    if a.shape != b.shape:
        raise ValueError(f"paired values differ in number: {a.shape} vs {b.shape}")
    ok = ~(np.isnan(a) | np.isnan(b))
    d = a[ok] - b[ok]
    n = len(d)
    better = d > 0 if higher_is_better else d < 0
    ties = int(np.sum(d == 0))
    wins = int(np.sum(better))
    p = math.nan
    if np.any(d != 0):
        p = float(stats.wilcoxon(d[d != 0], alternative="two-sided").pvalue)
    mean = float(d.mean()) if n else math.nan
    h = _t_halfwidth(d)
    return {
        "n": n,
        "mean_diff": mean,
        "low": mean - h,
        "high": mean + h,
        "wins": wins,
        "ties": ties,
        "losses": n - wins - ties,
        "win_rate": wins / n if n else math.nan,
        "wilcoxon_p": p,
    }
