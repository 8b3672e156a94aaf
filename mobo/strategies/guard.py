"""The feasibility guard: guided trials only at weights that a feasible trial vouches for.

A study's constraints bound what the actuator does (the share of steps at the
voltage limit, the peak current, ...). Those figures shrink as the reward
weighs the actuator's costs more, so the guard (``feasibility_guard =
"monotone"``) takes this as its one assumption: **each constrained metric is
non-increasing in the weight of every objective other than the tracking
error**. Under it, a completed feasible trial at weights ``f`` *certifies*
every point ``w`` of the simplex with ``w_j >= f_j`` for each of those
objectives ``j``: such a ``w`` asks for no more actuator effort than ``f`` did.

Once a feasible trial is known, a guided suggestion (a generator of
:data:`mobo.feasibility.GUIDED_GENERATORS`: ``BoTorch``, ``gap``, ``corner``)
at weights no feasible trial certifies is refused. The strategy is asked for
``lookahead`` more suggestions than needed (each treated as pending for the
next, as its own batches are), and its certified ones are taken in its order
of preference. When they are too few, its first refused suggestion is moved
to the nearest certified point (:func:`mobo.objectives.simplex_distance`) that is at least
``min_spacing`` from every tried or pending trial. The candidates are the
suggestion raised onto each feasible trial's certified set and the lattice of
step ``min_spacing``. When no candidate is free (the certified set is a
sliver near the simplex's far side), the nearest certified point is taken even
if it repeats a trial's weights: a repeat is wasted training, not an
infeasible policy. A moved suggestion keeps its generator and records
``extra["guard"] = {"from": <its weights>, "certified_by": <trial id>,
"free": <whether it keeps the spacing>}``.

``feasibility_guard = "unrefuted"`` also reads the infeasible trials. Under
the same assumption an infeasible trial at ``g`` *refutes* every ``w`` with
``w_j <= g_j`` on each effort axis (such a ``w`` asks for at least as much
effort as ``g``). Where the training noise makes the assumption fail, a
point can be both certified and refuted; ``"unrefuted"`` then refuses it as
well, and moves suggestions only to points that are certified and not
refuted (to the nearest certified one when every certified point is
refuted). It gives up part of the certified set, mostly next to the
constraint's boundary, for fewer infeasible trials
(``studies/certification_rules.py`` measures both on a replay table).

Initial designs, vertices and fills are never moved: they are how a study
finds its first feasible trials. The guard is a wrapper, so every strategy
keeps its own rule for choosing, and it is a function of the records like
they are. It changes nothing where the assumption holds and the strategy's
choice is certified already. Where the assumption fails (a training that
happens to break a constraint at certified weights) a guided trial can still
be infeasible; the strategy benchmark reports how often.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

from records import METRICS

from ..feasibility import GUIDED_GENERATORS
from ..objectives import lattice, simplex_distance
from ..study import TrialRecord
from .base import EPS, Strategy, Suggestion

__all__ = ["LOOKAHEAD", "GuardedStrategy", "certifies", "effort_axes", "raise_onto"]

#: Suggestions beyond those needed that a guarded strategy with cheap suggestions is asked for.
LOOKAHEAD = 8

Weights = tuple[float, ...]


def effort_axes(objectives: Sequence[str]) -> tuple[int, ...]:
    """Indices of the objectives whose reward term is an actuator cost (not ``tracking``)."""
    return tuple(i for i, n in enumerate(objectives) if METRICS[n].reward_term != "tracking")


def certifies(f: Sequence[float], w: Sequence[float], axes: Sequence[int]) -> bool:
    """Whether feasible weights ``f`` vouch for ``w``: ``w_j >= f_j`` on every effort axis."""
    return all(float(w[j]) >= float(f[j]) - EPS for j in axes)


def raise_onto(w: Sequence[float], f: Sequence[float], axes: Sequence[int]) -> Weights:
    """The point of ``f``'s certified set reached from ``w`` by raising its effort weights.

    Each effort weight becomes ``max(w_j, f_j)``. Where that takes their sum
    past 1, the weights that were not raised give back the excess in
    proportion to what they hold above ``f`` (``f``'s own effort weights sum
    to at most 1, so this is always possible). The tracking weight, the one
    weight off ``axes``, is what is left.
    """
    x = {j: max(float(w[j]), float(f[j])) for j in axes}
    excess = sum(x.values()) - 1.0
    if excess > 0:
        slack = {j: x[j] - float(f[j]) for j in axes}
        total = sum(slack.values())
        for j in axes:
            x[j] -= excess * slack[j] / total if total > 0 else 0.0
    out = [max(0.0, x[i]) if i in x else 0.0 for i in range(len(w))]
    (tracking,) = (i for i in range(len(w)) if i not in x)
    out[tracking] = max(0.0, 1.0 - sum(out))
    return tuple(out)


class GuardedStrategy(Strategy):
    """A strategy whose guided suggestions are kept where a feasible trial certifies them.

    Args:
        inner: the strategy that chooses.
        objectives: the study's objectives (the weights' order).
        min_spacing: the study's ``min_spacing``: a moved suggestion keeps this
            far from every tried or pending trial.
        lookahead: how many more suggestions than asked for the strategy is asked
            for, so that a certified later choice of its own can replace a refused
            one before any is moved; ``None``: :data:`LOOKAHEAD` for a strategy
            whose extra suggestions are cheap (:attr:`Strategy.joint_batches`
            false), 0 (move at once) for one that optimizes a batch jointly (Ax).
        refute: infeasible trials refute the points they would certify as
            infeasible (``feasibility_guard = "unrefuted"``).
    """

    def __init__(
        self,
        inner: Strategy,
        objectives: Sequence[str],
        min_spacing: float,
        lookahead: int | None = None,
        refute: bool = False,
    ):
        self.inner = inner
        self.refute = bool(refute)
        if lookahead is None:
            lookahead = 0 if inner.joint_batches else LOOKAHEAD
        self.lookahead = int(lookahead)
        self.name = inner.name
        self.k = len(objectives)
        self.axes = effort_axes(objectives)
        self.min_spacing = float(min_spacing)
        steps = max(1, math.ceil(1.0 / self.min_spacing - EPS))
        self._lattice = [tuple(float(x) for x in p) for p in lattice(self.k, steps)]

    def suggest(self, records: Sequence[TrialRecord], n: int) -> list[Suggestion]:
        if n < 1:
            return []
        feasible = [(tuple(map(float, r.weights)), r.trial_id) for r in records if r.feasible]
        if not feasible:
            return self.inner.suggest(records, n)
        refuting = (
            [tuple(map(float, r.weights)) for r in records if r.feasible is False]
            if self.refute
            else []
        )
        known = _Known(feasible, refuting, self.axes)
        out = self.inner.suggest(records, n + self.lookahead)
        keep = [s for s in out if not self._refused(s, known)][:n]
        taken = [tuple(map(float, r.weights)) for r in records] + [s.point for s in keep]
        for s in out:  # too few certified: the strategy's first refused choices, moved
            if len(keep) >= n:
                break
            if self._refused(s, known):
                keep.append(m := self._move(s, known, taken))
                taken.append(m.point)
        return keep

    def _refused(self, s: Suggestion, known: _Known) -> bool:
        return s.generator in GUIDED_GENERATORS and not known.allows(s.point)

    def _move(self, s: Suggestion, known: _Known, taken: Sequence[Weights]) -> Suggestion:
        """``s`` at the nearest free allowed point (the nearest allowed one if none is free;
        with every certified point refuted, the nearest certified one)."""
        w = s.point
        candidates = [raise_onto(w, f, self.axes) for f, _ in known.feasible]
        candidates += [p for p in self._lattice if known.certified(p)]
        candidates = [c for c in candidates if not known.refuted(c)] or candidates
        free = [
            c
            for c in candidates
            if min((simplex_distance(c, t) for t in taken), default=math.inf)
            >= self.min_spacing - EPS
        ]
        best = min(free or candidates, key=lambda c: (simplex_distance(c, w), c[::-1]))
        by = next(tid for f, tid in known.feasible if certifies(f, best, self.axes))
        extra = {**s.extra, "guard": {"from": list(w), "certified_by": by, "free": bool(free)}}
        if self.k == 2:
            return Suggestion(best[1], s.generator, extra, request=dict(s.request))
        return Suggestion(best[1], s.generator, extra, best, dict(s.request))


class _Known:
    """The certifying feasible trials (weights, id) and the refuting infeasible trials' weights."""

    def __init__(
        self,
        feasible: Sequence[tuple[Weights, str]],
        refuting: Sequence[Weights],
        axes: Sequence[int],
    ):
        self.feasible, self.refuting, self.axes = feasible, refuting, axes

    def certified(self, w: Sequence[float]) -> bool:
        return any(certifies(f, w, self.axes) for f, _ in self.feasible)

    def refuted(self, w: Sequence[float]) -> bool:
        """An infeasible trial at ``g`` with ``g_j >= w_j`` on every effort axis."""
        return any(certifies(w, g, self.axes) for g in self.refuting)

    def allows(self, w: Sequence[float]) -> bool:
        return self.certified(w) and not self.refuted(w)
