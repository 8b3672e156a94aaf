"""How an alpha-conditioned trial trains and evaluates: :class:`ConditioningConfig`.

A request whose ``conditioning`` object is set (any subset of the fields
below; the rest take their defaults) trains one policy for a whole range of
alpha: the episode's alpha is appended to the observation and drawn afresh at
every reset from :attr:`ConditioningConfig.distribution`. The resolved config
goes verbatim into the result record (``result.conditioning``). It lives
here, beside the record schema, so that the sweep can validate it without
importing torch; ``docs/records.md`` documents every field and
``docs/results/README.md`` the measurements the defaults come from.

Alpha sets are given as a list of numbers or as a ``"start:stop:step"``
string (both ends included, :func:`parse_alphas`).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

from .errors import ConditioningConfigError, config_from_mapping

__all__ = [
    "CONDITIONED_TOTAL_TIMESTEPS",
    "DEFAULT_BIN_WEIGHTS",
    "DEFAULT_CHECKPOINT_EVERY",
    "DISTRIBUTIONS",
    "REWARD_SCALES",
    "ConditioningConfig",
    "DEFAULT_EVAL_GRID_POINTS",
    "parse_alphas",
    "simplex_eval_points",
]

#: How the episode's alpha is drawn (``ConditioningConfig.distribution``).
DISTRIBUTIONS: tuple[str, ...] = ("uniform", "bins", "discrete", "simplex")
#: How rewards of different alphas are put on one scale (``ConditioningConfig.reward_scale``).
REWARD_SCALES: tuple[str, ...] = ("none", "per_alpha")

#: ``train.total_timesteps`` of a conditioned request that does not give it
#: (``docs/results/README.md``, section 4).
CONDITIONED_TOTAL_TIMESTEPS = 1_500_000
#: The bin weights of ``distribution = "bins"`` when none are given: ten equal alpha bins,
#: the lowest drawn four times and the next twice as often as the middle ones, the highest
#: half as often. The low-error end of the front (alpha near 0) is the hardest to learn
#: from a policy shared with the other alphas; ``docs/results/README.md`` (section 4) compares
#: it with uniform draws.
DEFAULT_BIN_WEIGHTS: tuple[float, ...] = (4.0, 2.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 0.5)
#: ``checkpoint_every`` when not given: checkpoint fronts widen the reported union front.
DEFAULT_CHECKPOINT_EVERY = 125_000

#: Alphas are rounded to this many decimals (they name trace files).
ALPHA_DECIMALS = 6
#: ``eval_grid_points`` of ``distribution = "simplex"`` when not given: 11 points per edge,
#: the 66 weight points of the three-objective grid.
DEFAULT_EVAL_GRID_POINTS = 11


def simplex_eval_points(points_per_edge: int) -> tuple[tuple[float, float], ...]:
    """The uniform lattice of the three-term weight simplex as ``(alpha, wear_weight)`` pairs.

    ``points_per_edge = n`` gives every ``(j, l) / (n - 1)`` with ``j + l <= n - 1``
    (``n (n + 1) / 2`` points; the tracking weight is the rest), sorted by alpha, then
    wear weight, each rounded to :data:`ALPHA_DECIMALS` decimals.
    """
    r = points_per_edge - 1
    return tuple(
        (round(j / r, ALPHA_DECIMALS) + 0.0, round(w / r, ALPHA_DECIMALS) + 0.0)
        for j in range(r + 1)
        for w in range(r + 1 - j)
    )


def parse_alphas(spec: Any, field: str = "alphas") -> tuple[float, ...]:
    """An alpha set from ``"start:stop:step"`` (ends included) or a list of numbers.

    Returns:
        The alphas, each in [0, 1], rounded to 6 decimals, sorted, no duplicates.

    Raises:
        ConditioningConfigError: not a list or range string, an alpha outside
            [0, 1], a non-positive step, a duplicate, or an empty set.
    """
    if isinstance(spec, str):
        parts = spec.split(":")
        if len(parts) != 3:
            raise ConditioningConfigError(field, f"expected 'start:stop:step', got {spec!r}")
        try:
            start, stop, step = (float(p) for p in parts)
        except ValueError:
            raise ConditioningConfigError(
                field, f"expected three numbers 'start:stop:step', got {spec!r}"
            ) from None
        if not (math.isfinite(step) and step > 0):
            raise ConditioningConfigError(field, f"the step must be positive, got {step!r}")
        if not (math.isfinite(start) and math.isfinite(stop)) or stop < start:
            raise ConditioningConfigError(field, f"needs start <= stop, got {spec!r}")
        n = int(math.floor((stop - start) / step + 1e-9))
        values: list[Any] = [start + k * step for k in range(n + 1)]
    elif isinstance(spec, Sequence) and not isinstance(spec, bytes):
        values = list(spec)
    else:
        raise ConditioningConfigError(
            field, f"must be a list of alphas or 'start:stop:step', got {spec!r}"
        )
    out: list[float] = []
    for v in values:
        if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v):
            raise ConditioningConfigError(field, f"alphas must be finite numbers, got {v!r}")
        a = round(float(v), ALPHA_DECIMALS)
        if not 0.0 <= a <= 1.0:
            raise ConditioningConfigError(field, f"alphas must lie in [0, 1], got {v!r}")
        out.append(a + 0.0)  # no -0.0
    if not out:
        raise ConditioningConfigError(field, "is empty")
    if len(set(out)) != len(out):
        dup = sorted({a for a in out if out.count(a) > 1})
        raise ConditioningConfigError(field, f"repeats alpha(s) {dup}")
    return tuple(sorted(out))


def _unit(name: str, v: Any) -> float:
    if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v):
        raise ConditioningConfigError(name, f"must be a finite number, got {v!r}")
    if not 0.0 <= v <= 1.0:
        raise ConditioningConfigError(name, f"must lie in [0, 1], got {v!r}")
    return float(v)


@dataclass(frozen=True)
class ConditioningConfig:
    """One policy for a range of alpha: how alpha is drawn, how rewards are scaled, what is evaluated."""

    alpha_low: float = 0.0
    """Lowest alpha drawn in training."""
    alpha_high: float = 1.0
    """Highest alpha drawn in training."""
    distribution: str = "bins"
    """How the episode's alpha is drawn at each reset: ``"uniform"`` on [low, high];
    ``"bins"``: [low, high] cut into ``len(weights)`` equal bins, a bin drawn with
    probability proportional to its weight, then uniform within it; ``"discrete"``: one of
    ``alphas``, each equally likely; ``"simplex"``: the three reward weights (tracking,
    energy = alpha, wear) drawn from a Dirichlet distribution with ``concentration`` (uniform
    on the simplex by default), the policy observing alpha and the wear weight (three
    objectives; needs the default [low, high] = [0, 1])."""
    weights: tuple[float, ...] | None = None
    """With ``"bins"``: the relative weight of each equal-width bin (non-negative, not all 0);
    ``None`` = :data:`DEFAULT_BIN_WEIGHTS`."""
    alphas: tuple[float, ...] | None = None
    """With ``"discrete"``: the alphas drawn from (within [low, high])."""
    concentration: tuple[float, float, float] | None = None
    """With ``"simplex"``: the Dirichlet parameters of the (tracking, energy, wear) weights, each
    > 0; ``None`` = (1, 1, 1), uniform on the simplex. A larger entry draws that term's weight
    larger more often."""
    reward_scale: str = "none"
    """``"none"``: the env's reward. ``"per_alpha"``: each reward divided by a running
    standard deviation of the discounted return of episodes in its alpha bin (``scale_bins``
    equal bins over [low, high]; with ``"simplex"``, the cells of ``scale_bins`` equal bins
    of alpha by as many of the wear weight), so that every alpha contributes advantages of
    one scale."""
    scale_bins: int = 10
    """Alpha bins of ``reward_scale = "per_alpha"`` (with ``"simplex"``: per weight axis)."""
    eval_alphas: tuple[float, ...] = tuple(round(0.05 * k, 6) for k in range(21))
    """The alphas at which the final policy and every checkpoint are evaluated (the front);
    with ``"simplex"``, ``eval_grid_points`` gives the points instead."""
    eval_grid_points: int | None = None
    """With ``"simplex"``: the front is evaluated at the simplex lattice with this many points
    per edge (:func:`simplex_eval_points`); ``None`` = :data:`DEFAULT_EVAL_GRID_POINTS`."""
    checkpoint_every: int = DEFAULT_CHECKPOINT_EVERY
    """Save the policy every this many env steps (at the first rollout boundary at or past each
    multiple) into ``checkpoints/`` and evaluate its front; 0 = the final policy only."""

    def __post_init__(self) -> None:
        set_ = object.__setattr__
        lo, hi = _unit("alpha_low", self.alpha_low), _unit("alpha_high", self.alpha_high)
        if lo > hi:
            raise ConditioningConfigError("alpha_low", f"{lo!r} is above alpha_high {hi!r}")
        set_(self, "alpha_low", lo)
        set_(self, "alpha_high", hi)
        if self.distribution not in DISTRIBUTIONS:
            raise ConditioningConfigError(
                "distribution",
                f"must be one of {', '.join(DISTRIBUTIONS)}, got {self.distribution!r}",
            )
        w = self.weights
        if self.distribution == "bins":
            if w is None:
                w = DEFAULT_BIN_WEIGHTS
            if not isinstance(w, Sequence) or isinstance(w, str) or not w:
                raise ConditioningConfigError(
                    "weights", f"'bins' needs a non-empty list of bin weights, got {w!r}"
                )
            for v in w:
                if isinstance(v, bool) or not isinstance(v, int | float) or not v >= 0:
                    raise ConditioningConfigError(
                        "weights", f"bin weights must be numbers >= 0, got {v!r}"
                    )
                if not math.isfinite(v):
                    raise ConditioningConfigError("weights", f"must be finite, got {v!r}")
            if not sum(w) > 0:
                raise ConditioningConfigError("weights", "at least one bin weight must be > 0")
            set_(self, "weights", tuple(float(v) for v in w))
        elif w is not None:
            raise ConditioningConfigError("weights", "is only used with distribution 'bins'")
        if self.distribution == "discrete":
            if self.alphas is None:
                raise ConditioningConfigError("alphas", "'discrete' needs the list of alphas")
            alphas = parse_alphas(self.alphas, "alphas")
            out = [a for a in alphas if not lo <= a <= hi]
            if out:
                raise ConditioningConfigError(
                    "alphas", f"{out} lie outside [alpha_low, alpha_high] = [{lo:g}, {hi:g}]"
                )
            set_(self, "alphas", alphas)
        elif self.alphas is not None:
            raise ConditioningConfigError("alphas", "is only used with distribution 'discrete'")
        if self.reward_scale not in REWARD_SCALES:
            raise ConditioningConfigError(
                "reward_scale",
                f"must be one of {', '.join(REWARD_SCALES)}, got {self.reward_scale!r}",
            )
        for name in ("scale_bins", "checkpoint_every"):
            v = getattr(self, name)
            least = 1 if name == "scale_bins" else 0
            if isinstance(v, bool) or not isinstance(v, int) or v < least:
                raise ConditioningConfigError(name, f"must be an integer >= {least}, got {v!r}")
        set_(self, "eval_alphas", parse_alphas(self.eval_alphas, "eval_alphas"))
        self._check_simplex()

    def _check_simplex(self) -> None:
        """The fields only ``distribution = "simplex"`` uses: given only with it, and valid."""
        set_ = object.__setattr__
        simplex = self.distribution == "simplex"
        for name in ("concentration", "eval_grid_points"):
            if not simplex and getattr(self, name) is not None:
                raise ConditioningConfigError(name, "is only used with distribution 'simplex'")
        if not simplex:
            return
        if (self.alpha_low, self.alpha_high) != (0.0, 1.0):
            raise ConditioningConfigError(
                "alpha_low" if self.alpha_low != 0.0 else "alpha_high",
                "'simplex' draws the whole weight simplex; leave alpha_low 0 and alpha_high 1",
            )
        c = (1.0, 1.0, 1.0) if self.concentration is None else self.concentration
        if not isinstance(c, Sequence) or isinstance(c, str) or len(c) != 3:
            raise ConditioningConfigError(
                "concentration", f"must be three numbers (tracking, energy, wear), got {c!r}"
            )
        for v in c:
            if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v):
                raise ConditioningConfigError("concentration", f"must be finite numbers, got {v!r}")
            if not v > 0:
                raise ConditioningConfigError("concentration", f"must be > 0, got {v!r}")
        set_(self, "concentration", tuple(float(v) for v in c))
        n = DEFAULT_EVAL_GRID_POINTS if self.eval_grid_points is None else self.eval_grid_points
        if isinstance(n, bool) or not isinstance(n, int) or n < 2:
            raise ConditioningConfigError(
                "eval_grid_points", f"must be an integer >= 2 (points per edge), got {n!r}"
            )
        set_(self, "eval_grid_points", n)

    @property
    def observes_wear(self) -> bool:
        """The policy observes (and is trained over) the wear weight too: ``"simplex"``."""
        return self.distribution == "simplex"

    def eval_points(self) -> tuple[tuple[float, float], ...]:
        """The ``(alpha, wear_weight)`` points of the front: the simplex lattice with
        ``"simplex"``, else each of ``eval_alphas`` with wear weight 0."""
        if self.observes_wear:
            assert self.eval_grid_points is not None
            return simplex_eval_points(self.eval_grid_points)
        return tuple((a, 0.0) for a in self.eval_alphas)

    @classmethod
    def from_dict(cls, data: Mapping[str, Any], prefix: str = "") -> ConditioningConfig:
        """Build from a mapping (a request's ``conditioning`` object).

        Args:
            data: any subset of the fields; the rest take their defaults.
            prefix: prepended to field names in errors (e.g. ``"conditioning."``).

        Raises:
            ConditioningConfigError: unknown field, wrong type or out of range; ``field``
                names it.
        """
        return config_from_mapping(cls, data, prefix, ConditioningConfigError, "conditioning")

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready mapping of every field (``from_dict`` inverts it)."""
        d = dataclasses.asdict(self)
        for k in ("weights", "alphas", "eval_alphas", "concentration"):
            if d[k] is not None:
                d[k] = list(d[k])
        return d
