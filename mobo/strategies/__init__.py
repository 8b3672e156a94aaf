"""How the next reward weights are chosen: one registry table of strategies, chosen by name.

Every strategy is a function of the trial records only (see
:class:`~mobo.strategies.base.Strategy`): a resumed sweep suggests what the
uninterrupted one would have. :data:`STRATEGIES` is the one table of them;
``--strategy`` and the study config's ``strategy`` pick an entry by name, and
:func:`make_strategy` builds it.

=================  ==========================================================
``grid``           the paper's: ``budget`` equally spaced alpha, ascending
``grid-coarse``    the same values, coarse to fine (0, 1, 0.5, ...)
``mobo``           the paper's: Ax, ``n_sobol`` Sobol then qLogNEHVI, fixed reference point
``extremes``       alpha 0 and 1, then bisect the largest normalized front gap
``ols``            alpha 0 and 1, then optimistic linear support corner weights
``mobo-extremes``  alpha 0 and 1, then qLogNEHVI on normalized objectives
``conditioned``    one alpha-conditioned training, then warm-started fine-tuning trials
=================  ==========================================================

With ``k > 2`` objectives every strategy works over the weight simplex
(``alpha 0 and 1`` become its vertices; :mod:`mobo.strategies.simplex`).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

from ..config import STRATEGY_FIELDS, StudyConfig
from ..settings import ConditionedSettings
from .ax_mobo import (
    BO_OPTIMIZER,
    BO_OPTIMIZER_ENV,
    BO_TORCH_THREADS,
    MoboExtremesStrategy,
    MoboStrategy,
    bo_optimizer,
)
from .base import Observed, Strategy, Suggestion, free_points
from .conditioned import ConditionedStrategy
from .extremes import ExtremesStrategy, front_gaps
from .grid import GridStrategy, coarse_to_fine, farthest_first
from .guard import GuardedStrategy
from .ols import OLSStrategy, corner_weights, reward_scale
from .reseed import ReseedStrategy
from .simplex import Points, corner_weights_simplex

__all__ = [
    "BO_OPTIMIZER",
    "BO_OPTIMIZER_ENV",
    "BO_TORCH_THREADS",
    "STRATEGIES",
    "ConditionedStrategy",
    "ExtremesStrategy",
    "GridStrategy",
    "GuardedStrategy",
    "MoboExtremesStrategy",
    "MoboStrategy",
    "OLSStrategy",
    "Observed",
    "Points",
    "ReseedStrategy",
    "Strategy",
    "StrategyInfo",
    "Suggestion",
    "bo_optimizer",
    "coarse_to_fine",
    "corner_weights",
    "corner_weights_simplex",
    "farthest_first",
    "free_points",
    "front_gaps",
    "make_strategy",
    "reward_scale",
]

Factory = Callable[[StudyConfig, tuple[float, ...], Path | None], Strategy]


def _snapshot(study_dir: Path | None) -> Path | None:
    return study_dir / "ax_snapshot.json" if study_dir is not None else None


@dataclass(frozen=True)
class StrategyInfo:
    """One entry of :data:`STRATEGIES`.

    Attributes:
        build: ``(config, reference_point, study_dir) -> Strategy``.
        fields: the study config fields the strategy reads beyond ``budget``
            and ``seed``; they are part of the identity of its studies only.
        summary: one line for help texts and docs.
    """

    build: Factory
    fields: tuple[str, ...]
    summary: str


#: The strategies, by name: one for each entry of :data:`mobo.config.STRATEGY_FIELDS` (the
#: names a study config may choose and the config fields each reads), in its order.
STRATEGIES: dict[str, StrategyInfo] = {
    "grid": StrategyInfo(
        lambda c, r, d: GridStrategy(
            c.budget, k=len(c.objectives), points_per_edge=c.settings.grid_points
        ),
        STRATEGY_FIELDS["grid"],
        "the paper's grid: budget equally spaced alpha in [0, 1], ascending (a simplex lattice)",
    ),
    "grid-coarse": StrategyInfo(
        lambda c, r, d: GridStrategy(
            c.budget, "coarse-to-fine", len(c.objectives), points_per_edge=c.settings.grid_points
        ),
        STRATEGY_FIELDS["grid-coarse"],
        "the same grid values, coarse to fine (0, 1, 0.5, ...)",
    ),
    "mobo": StrategyInfo(
        lambda c, r, d: MoboStrategy(c, r, _snapshot(d)),
        STRATEGY_FIELDS["mobo"],
        "the paper's MOBO: Ax, n_sobol Sobol then qLogNEHVI, the fixed reference point",
    ),
    "extremes": StrategyInfo(
        lambda c, r, d: ExtremesStrategy(c.settings.min_spacing, k=len(c.objectives)),
        STRATEGY_FIELDS["extremes"],
        "alpha 0 and 1, then bisect the largest normalized gap between front points",
    ),
    "ols": StrategyInfo(
        lambda c, r, d: OLSStrategy(
            c.settings.min_spacing, objectives=c.objectives, dt=float(c.env.get("dt", 0.1))
        ),
        STRATEGY_FIELDS["ols"],
        "alpha 0 and 1, then optimistic linear support corner weights (then gaps)",
    ),
    "mobo-extremes": StrategyInfo(
        lambda c, r, d: MoboExtremesStrategy(c, r, _snapshot(d)),
        STRATEGY_FIELDS["mobo-extremes"],
        "alpha 0 and 1, then qLogNEHVI on normalized objectives (reference from the data)",
    ),
    "conditioned": StrategyInfo(
        lambda c, r, d: _conditioned(c),
        STRATEGY_FIELDS["conditioned"],
        "one alpha-conditioned training (its union front), then warm-started fine-tuning trials",
    ),
}


def _conditioned(c: StudyConfig) -> ConditionedStrategy:
    s = c.settings
    assert isinstance(s, ConditionedSettings)
    return ConditionedStrategy(
        s.conditioning,
        s.finetune_strategy,
        s.finetune_timesteps,
        s.min_spacing,
        dt=float(c.env.get("dt", 0.1)),
        objectives=c.objectives,
        lowend_timesteps=s.lowend_timesteps,
        restarts=s.restarts,
        restart_error_deg=s.restart_error_deg,
        finetunes=s.finetunes,
    )


def make_strategy(
    config: StudyConfig, reference: tuple[float, ...], study_dir: Path | None = None
) -> Strategy:
    """The strategy a config asks for (``config.strategy``, an entry of :data:`STRATEGIES`),
    behind the feasibility guard when ``config.feasibility_guard`` asks for one, and with its
    last trials re-seeded when ``config.reseed`` asks for that."""
    strategy = STRATEGIES[config.strategy].build(config, reference, study_dir)
    own = config.settings  # the guard and re-seeding apply where the strategy's section has them
    guard = getattr(own, "feasibility_guard", "none")
    if guard != "none":
        strategy = GuardedStrategy(
            strategy, config.objectives, config.min_spacing, refute=guard == "unrefuted"
        )
    if getattr(own, "reseed", 0):
        strategy = ReseedStrategy(strategy, config)
    return strategy
