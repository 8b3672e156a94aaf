"""The strategy interface, and what the per-alpha strategies share: the records by alpha, spacing.

A strategy is a pure function of the trial records on disk: :meth:`Strategy.suggest`
gets every trial so far (final or pending) and returns up to ``n`` new alpha
values, so a sweep resumed after a kill suggests what the uninterrupted one
would have.

The per-alpha strategies (``extremes``, ``ols``, ``mobo-extremes``) see the
records as an :class:`Observed`: completed ``(alpha, objectives)``, failed
alphas and pending alphas. They never put a trial within ``min_spacing`` of a
pending one (so never two running trials at the same alpha), nor, while
there is another choice, within ``min_spacing`` of any tried alpha: a failed
alpha is not retried, and the free points around it still are.
:func:`free_points` gives those candidates.
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

from ..study import TrialRecord

__all__ = [
    "EPS",
    "FRESH_SEEDS",
    "Observed",
    "Strategy",
    "Suggestion",
    "fresh_seed",
    "free_points",
    "one_at_a_time",
]

#: Two alphas closer than this are the same alpha.
EPS = 1e-9

#: Training seeds a strategy draws lie in [FRESH_SEEDS, 2**31): above any study seed in use.
FRESH_SEEDS = 2**20


def fresh_seed(seed: int, k: int) -> int:
    """A training seed of its own for draw ``k`` of a study of seed ``seed`` (a restart, a
    re-seeded trial): numpy's ``SeedSequence`` of both into [:data:`FRESH_SEEDS`, 2**31).
    ``seed + k`` would be a training of the study of seed ``seed + k``, and two studies
    would share it."""
    state = int(np.random.SeedSequence([int(seed), int(k)]).generate_state(1)[0])
    return FRESH_SEEDS + state % (2**31 - FRESH_SEEDS)


@dataclass(frozen=True)
class Suggestion:
    """New reward weights and who chose them (``grid``, ``Sobol``, ``BoTorch``, ``extremes``, ``gap``, ...).

    Attributes:
        alpha: with two objectives, the weight of the second (the paper's alpha,
            the energy weight, for the paper's objectives); the first gets ``1 - alpha``.
        weights: with ``k > 2`` objectives, the point of the simplex (one weight
            per objective, in objective order); ``alpha`` is then its second weight.
        request: fields of the trial request beyond the study's (``conditioning``,
            ``parent``; ``train`` and ``env`` entries update the study's tables).
    """

    alpha: float
    generator: str
    extra: dict[str, Any] = field(default_factory=dict)
    weights: tuple[float, ...] | None = None
    request: dict[str, Any] = field(default_factory=dict)

    @classmethod
    def at(
        cls, weights: Sequence[float], generator: str, extra: dict[str, Any] | None = None
    ) -> Suggestion:
        """A suggestion of a point of the simplex (``k >= 2`` weights)."""
        w = tuple(float(x) for x in weights)
        return cls(w[1], generator, dict(extra or {}), w)

    @property
    def point(self) -> tuple[float, ...]:
        """The weights, one per objective: ``weights``, or ``(1 - alpha, alpha)``."""
        if self.weights is not None:
            return self.weights
        a = min(1.0, max(0.0, float(self.alpha)))
        return (1.0 - a, a)


class Strategy(ABC):
    """Chooses alpha values from the records so far."""

    name: str = ""
    joint_batches: bool = False
    """Whether ``suggest(records, n)`` optimizes its ``n`` suggestions jointly, at a cost that
    grows with ``n`` (Ax), rather than one at a time, each pending for the next."""

    @abstractmethod
    def suggest(self, records: Sequence[TrialRecord], n: int) -> list[Suggestion]:
        """Up to ``n`` new alpha values (fewer, even none, if the strategy must wait for data)."""

    def finished(self, records: Sequence[TrialRecord]) -> bool:
        """Whether the strategy has no more trials to suggest (before the budget is spent):
        the sweep then ends once every trial is final. ``False`` unless a strategy says so."""
        return False


@dataclass(frozen=True)
class Observed:
    """The trial records by alpha.

    Attributes:
        done: ``(alpha, objectives)`` of each completed trial, in trial order.
        failed: alphas of failed trials.
        pending: alphas of trials without a final record (running, or about to be).
        seeded: the first ``seeded`` entries of ``done`` shape the front but are
            no trials at their alphas (the union front of a conditioned trial,
            whose alphas are still free for fine-tuning trials).
    """

    done: tuple[tuple[float, tuple[float, ...]], ...] = ()
    failed: tuple[float, ...] = ()
    pending: tuple[float, ...] = ()
    seeded: int = 0

    @classmethod
    def of(cls, records: Sequence[TrialRecord]) -> Observed:
        """Two objectives: each trial at its second weight (the paper's alpha). An
        infeasible trial (a violated constraint) counts as failed: tried, not on the front."""
        done, failed, pending = [], [], []
        for r in records:
            t = float(r.weights[1])
            if r.objectives is not None and r.feasible:
                done.append((t, tuple(map(float, r.objectives))))
            elif r.final:
                failed.append(t)
            else:
                pending.append(t)
        return cls(tuple(done), tuple(failed), tuple(pending))

    def plus_pending(self, alpha: float) -> Observed:
        """The same, with one more pending trial (a suggestion made in this call)."""
        return replace(self, pending=(*self.pending, float(alpha)))

    @property
    def tried(self) -> tuple[float, ...]:
        """Every alpha with a trial (completed, failed or pending), ascending."""
        own = self.done[self.seeded :]
        return tuple(sorted({a for a, _ in own} | set(self.failed) | set(self.pending)))

    def clearance(self, alpha: float, pending_only: bool = False) -> float:
        """Distance from ``alpha`` to the nearest tried (or pending) alpha; ``inf`` if none."""
        pool = self.pending if pending_only else self.tried
        return min((abs(alpha - a) for a in pool), default=math.inf)

    def is_tried(self, alpha: float) -> bool:
        return self.clearance(alpha) <= EPS


def free_points(taken: Sequence[float], lo: float, hi: float) -> list[tuple[float, float]]:
    """The point of each free stretch of ``[lo, hi]`` farthest from the ``taken`` alphas.

    The taken alphas inside ``[lo, hi]`` cut it into stretches; each gives its
    midpoint, or its free end where the stretch ends at ``lo`` or ``hi``
    without a taken alpha there.

    Returns:
        ``(alpha, clearance)`` pairs, clearance = distance to the nearest taken
        alpha (``inf`` when none is taken), in the order of the stretches.
    """
    taken = sorted(taken)
    cuts = [a for a in taken if lo + EPS < a < hi - EPS]

    def is_taken(x: float) -> bool:
        return any(abs(x - t) <= EPS for t in taken)

    edges = [lo, *cuts, hi]
    out = []
    for a, b in zip(edges[:-1], edges[1:], strict=True):
        if b - a <= EPS:
            continue
        left, right = is_taken(a) or a != lo, is_taken(b) or b != hi
        x = (a + b) / 2 if left == right else (b if left else a)
        if not (left or right) and not taken:
            x = a
        out.append((x, min((abs(x - t) for t in taken), default=math.inf)))
    return out


def one_at_a_time(
    obs: Any, n: int, step: Callable[[Any], Suggestion | None], pending: Callable[[Suggestion], Any]
) -> list[Suggestion]:
    """Up to ``n`` suggestions from ``step(obs)``, each then treated as pending for the next.

    ``obs`` is an observation set with ``plus_pending`` (:class:`Observed` over alpha, or
    :class:`mobo.strategies.simplex.Points` over the simplex); ``pending(s)`` is what a
    suggestion adds to it (its alpha or its point).
    """
    out: list[Suggestion] = []
    for _ in range(max(0, n)):
        s = step(obs)
        if s is None:
            break
        out.append(s)
        obs = obs.plus_pending(pending(s))
    return out
