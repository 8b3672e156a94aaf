"""``ols``: optimistic linear support (Roijers et al.) over the reward weight.

The env's reward is ``-(1-alpha) e - alpha p`` with ``e = err_deg / 90`` (the
error in units of ``pi/2``) and ``p = P / 96 W``, so the weight
``w = (1-alpha, alpha)`` acts on ``z = (err_deg / 90, power_w / 96)``: a trial's
scalarized cost is ``c(alpha) = w . z`` (minimized). The scale is read from
:mod:`twin.env_config` (``THETA_SCALE_RAD``, ``P_MAX_W``), the env's own.

Of the completed trials, those minimizing ``c`` at some alpha form the convex
coverage set (CCS); ``f(alpha) = min_k c_k(alpha)`` is concave and piecewise
linear. Its **corner weights** are the alphas where the minimizing trial
changes, the intersection of two neighbouring CCS lines:
``alpha = (e_j - e_i) / ((e_j - e_i) + (p_i - p_j))``. Each corner gets the
**optimistic improvement bound** of OLS: the true optimum is concave and
agrees with ``f`` at the evaluated weights (the completed alphas), so at a
corner it can be at best the chord between the nearest evaluated weights on
either side (a side without one counts as cost 0 at alpha 0 or 1, as costs are
never negative); the bound is ``f(corner)`` minus that chord. The corner with
the largest bound is trained next.

Order: alpha 0 and 1 (the corners of the weight simplex), then corners by
bound, skipping corners within ``min_spacing`` of a tried or pending alpha
and corners with nothing to gain; when no corner is left, the largest-gap
bisection of ``extremes``, then filling [0, 1].
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from records import OBJECTIVE_NAMES

from ..study import TrialRecord
from . import simplex
from .base import EPS, Observed, Strategy, Suggestion
from .extremes import select_extreme, select_fill, select_gap, suggest_sequentially

__all__ = ["Corner", "OLSStrategy", "corner_weights", "reward_scale"]

#: A corner whose improvement bound is below this (in reward units) has nothing to gain.
MIN_IMPROVEMENT = 1e-12


def reward_scale(objectives: Sequence[str] = OBJECTIVE_NAMES, dt: float = 0.1) -> tuple[float, ...]:
    """Raw units per unit of each objective's reward term: ``(90 deg, 96 W)`` for the paper's.

    ``tracking_error_deg``: ``pi/2`` in degrees; ``power_w``: ``P_max``;
    ``voltage_tv_v_per_s``: ``twin.env_config.WEAR_SCALE_V_PER_S`` where the
    env defines it, else ``2 u_max / dt`` (a wear term of 1 per step being a
    voltage change across the whole range, ``2 u_max``).
    """
    import twin.env_config as ec

    wear = getattr(ec, "WEAR_SCALE_V_PER_S", None)
    scale = {
        "tracking_error_deg": math.degrees(ec.THETA_SCALE_RAD),
        "power_w": float(ec.P_MAX_W),
        "voltage_tv_v_per_s": float(wear) if wear is not None else 2.0 * ec.U_MAX_V / dt,
    }
    return tuple(scale[n] for n in objectives)


@dataclass(frozen=True)
class Corner:
    """A corner weight: alpha, its optimistic improvement bound, the two CCS trials' alphas."""

    alpha: float
    improvement: float
    between: tuple[float, float]


def corner_weights(
    done: Sequence[tuple[float, Sequence[float]]], scale: Sequence[float]
) -> list[Corner]:
    """The corner weights of the completed trials' CCS, largest improvement bound first.

    Args:
        done: ``(alpha, (err_deg, power_w))`` of the completed trials.
        scale: ``(deg, W)`` per reward unit (:func:`reward_scale`).
    """
    if not done:
        return []
    alphas = np.array([a for a, _ in done], dtype=float)
    Z = np.array([z for _, z in done], dtype=float) / np.asarray(scale, dtype=float)

    def f(a: float) -> float:
        return float(np.min(Z[:, 0] + a * (Z[:, 1] - Z[:, 0])))

    evaluated = sorted(set(alphas.tolist()))
    known = {a: f(a) for a in evaluated}

    def chord(c: float) -> float:
        left = [a for a in evaluated if a <= c]
        right = [a for a in evaluated if a >= c]
        lo, flo = (left[-1], known[left[-1]]) if left else (0.0, 0.0)
        hi, fhi = (right[0], known[right[0]]) if right else (1.0, 0.0)
        return flo if hi - lo <= EPS else flo + (c - lo) / (hi - lo) * (fhi - flo)

    corners: dict[float, Corner] = {}
    n = len(Z)
    for i in range(n):
        for j in range(i + 1, n):
            de, dp = Z[j, 0] - Z[i, 0], Z[i, 1] - Z[j, 1]
            if de * dp <= 0 or de + dp == 0:  # not a trade-off: the lines do not cross inside
                continue
            c = float(de / (de + dp))
            if not 0.0 < c < 1.0:
                continue
            cost = Z[i, 0] + c * (Z[i, 1] - Z[i, 0])
            if cost > f(c) + 1e-12 * max(1.0, abs(cost)):  # not on the envelope: no CCS corner
                continue
            gain = f(c) - chord(c)
            key = round(c, 12)
            if gain > MIN_IMPROVEMENT and key not in corners:
                lo_hi = tuple(sorted((float(alphas[i]), float(alphas[j]))))
                corners[key] = Corner(c, float(gain), lo_hi)
    return sorted(corners.values(), key=lambda k: (-k.improvement, k.alpha))


class OLSStrategy(Strategy):
    """Optimistic linear support (see the module docstring).

    With ``k > 2`` objectives the same over the weight simplex
    (:mod:`mobo.strategies.simplex`): its vertices, then the CCS's corner
    weights by their optimistic improvement bound, then the gap step, then filling.

    Args:
        min_spacing: no suggestion within this distance of a pending
            trial's weights, nor (while avoidable) of any tried weights.
        scale: raw units per reward unit, one per objective; default :func:`reward_scale`.
        objectives: the study's objectives (their number is ``k``).
        dt: the env's step [s] (the wear term's scale).
    """

    name = "ols"

    def __init__(
        self,
        min_spacing: float,
        scale: Sequence[float] | None = None,
        objectives: Sequence[str] = OBJECTIVE_NAMES,
        dt: float = 0.1,
    ):
        self.min_spacing = float(min_spacing)
        self.k = len(objectives)
        self.scale = tuple(scale) if scale is not None else reward_scale(objectives, dt)

    def step_simplex(self, obs: simplex.Points) -> Suggestion | None:
        d, k = self.min_spacing, self.k
        return (
            simplex.select_vertex(obs, k, d)
            or simplex.select_corner(obs, self.scale, d)
            or simplex.select_gap(obs, d)
            or simplex.select_fill(obs, k, d)
        )

    def step(self, obs: Observed) -> Suggestion | None:
        d = self.min_spacing
        s = select_extreme(obs, d)
        if s is not None:
            return s
        for c in corner_weights(obs.done, self.scale):
            if obs.clearance(c.alpha) >= d - EPS:
                extra = {"improvement_bound": c.improvement, "between": list(c.between)}
                return Suggestion(c.alpha, "corner", extra)
        return select_gap(obs, d) or select_fill(obs, d)

    def suggest(self, records: Sequence[TrialRecord], n: int) -> list[Suggestion]:
        if self.k > 2:
            return simplex.suggest_points(simplex.Points.of(records), n, self.step_simplex)
        return suggest_sequentially(Observed.of(records), n, self.step)
