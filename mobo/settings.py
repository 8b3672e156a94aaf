"""Each strategy's own settings: one typed section per strategy, which validates itself.

A study config (:class:`mobo.config.StudyConfig`) keeps the fields every strategy shares
(budget, seed, objectives, the trial tables, ...). What only some strategies read lives in
the section of those strategies:

=================  ===================================================================
section            strategies and fields
=================  ===================================================================
GridSettings       ``grid``, ``grid-coarse``: ``grid_points``
MoboSettings       ``mobo``: ``feasibility_guard``, ``reseed``, ``n_sobol``
PerAlphaSettings   ``extremes``, ``ols``, ``mobo-extremes``: ``feasibility_guard``,
                   ``reseed``, ``min_spacing``
ConditionedSettings ``conditioned``: ``min_spacing``, ``conditioning``, ``finetune_strategy``,
                   ``finetune_timesteps``, ``lowend_timesteps``, ``restarts``,
                   ``restart_error_deg``, ``finetunes``
=================  ===================================================================

A TOML config may give a strategy's fields at top level or in a table named by the
strategy (``[conditioned]``, ``[mobo]``, ...); ``study.json`` stores them flat, so studies
made before the sections resume unchanged. Every section checks its own fields' values
whichever strategy the study runs (a typo fails also in a config whose ``--strategy`` is
overridden), and its checks against the rest of the study only when it is the study's
strategy (:meth:`Settings.validate`).

This module is below :mod:`mobo.config` and imports nothing of it: a section reads the
study's shared fields through the :class:`Study` protocol.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, ClassVar, Protocol

from records import DEFAULT_PLANT

from .objectives import lattice_size

__all__ = [
    "FEASIBILITY_GUARDS",
    "FINETUNE_STRATEGIES",
    "STRATEGY_FIELDS",
    "STRATEGY_SETTINGS",
    "ConditionedSettings",
    "GridSettings",
    "MoboSettings",
    "PerAlphaSettings",
    "Settings",
    "section_fields",
]

#: Per-alpha strategies that can choose the fine-tuning alphas of the ``conditioned`` strategy.
FINETUNE_STRATEGIES = ("extremes", "ols")
#: ``feasibility_guard`` values: ``"none"`` (suggestions as the strategy makes them),
#: ``"monotone"`` or ``"unrefuted"`` (:mod:`mobo.strategies.guard`).
FEASIBILITY_GUARDS = ("none", "monotone", "unrefuted")

Bad = Callable[[str, str], None]
"""``bad(field, reason)`` raises the config's error naming the field and the file."""


class Study(Protocol):
    """The shared fields of a study config that the sections' checks read."""

    strategy: str
    budget: int
    objectives: tuple[str, ...]
    constraints: tuple[str, ...]
    budget_steps: int | None
    warm_start: str
    plant: str | None


def _integer(bad: Bad, name: str, v: Any, lo: int, what: str = "") -> None:
    if isinstance(v, bool) or not isinstance(v, int) or v < lo:
        bad(name, f"must be an integer >= {lo}{what}, got {v!r}")


@dataclass(frozen=True)
class Settings:
    """The base of the sections: built from a study config's fields of the same names."""

    #: Whether the strategy's trials start from one another's policies (an executor that
    #: cannot carry a policy between trials refuses the strategy).
    lineage: ClassVar[bool] = False

    @classmethod
    def from_study(cls, study: Any) -> Settings:
        """The section of ``study``'s values of its fields."""
        return cls(**{f.name: getattr(study, f.name) for f in dataclasses.fields(cls)})

    def validate(self, study: Study, bad: Bad, *, chosen: bool) -> None:
        """Check the fields' values; with ``chosen`` (the study runs a strategy of this
        section) also against the rest of the study. Raises through ``bad``."""

    def warm_starts(self, study: Study) -> bool:
        """Whether the strategy itself starts trials from other trials' policies."""
        return self.lineage and study.budget > 1


@dataclass(frozen=True)
class GridSettings(Settings):
    """``grid`` and ``grid-coarse``: the lattice of the weight simplex."""

    grid_points: int | None
    """Lattice points per edge of the weight simplex; ``None`` = from the budget."""

    def validate(self, study: Study, bad: Bad, *, chosen: bool) -> None:
        g, k = self.grid_points, len(study.objectives)
        if g is not None:
            _integer(bad, "grid_points", g, 2, " (points per edge)")
        if not chosen:
            return
        if g is not None and study.budget > lattice_size(k, g):
            bad("budget", f"exceeds the {lattice_size(k, g)} points of the grid ({g} per edge)")
        sizes = [lattice_size(k, n) for n in range(2, 40)]
        if g is None and k > 2 and study.budget not in sizes:
            bad(
                "budget",
                f"{study.budget} is not the size of a lattice over {k} objectives "
                f"({', '.join(map(str, sizes[:10]))}, ...): set grid_points, or budget to one of them",
            )


@dataclass(frozen=True)
class _Guided(Settings):
    """The fields of the strategies that choose weights from the data."""

    feasibility_guard: str
    """``"none"``, ``"monotone"`` or ``"unrefuted"`` (:mod:`mobo.strategies.guard`)."""
    reseed: int
    """The last ``reseed`` trials of the budget train the best weights again with new seeds."""

    def validate(self, study: Study, bad: Bad, *, chosen: bool) -> None:
        # checked whichever the strategy, as the guard and re-seeding were before the sections
        g = self.feasibility_guard
        if g not in FEASIBILITY_GUARDS:
            bad("feasibility_guard", f"must be one of {', '.join(FEASIBILITY_GUARDS)}, got {g!r}")
        if g != "none":
            if not study.constraints:
                bad("feasibility_guard", f"{g!r} keeps trials feasible under constraints: set some")
            if "tracking_error_deg" not in study.objectives:
                bad(
                    "feasibility_guard",
                    "needs tracking_error_deg among the objectives: the guard raises the "
                    "weights of the others",
                )
        r = self.reseed
        _integer(bad, "reseed", r, 0, " (trials)")
        if r and r >= study.budget:
            bad(
                "reseed",
                f"{r} re-seeded trials leave none of the budget of {study.budget} to choose",
            )
        if r and study.budget_steps is not None:
            bad(
                "reseed",
                "counts the last trials of budget; it cannot be combined with budget_steps",
            )
        if r and study.warm_start != "none":
            bad(
                "reseed",
                "re-seeded trials train from scratch; it cannot be combined with warm_start",
            )


@dataclass(frozen=True)
class _Spaced(Settings):
    """The fields of the strategies that place new weights away from tried ones."""

    min_spacing: float
    """No new alpha within this distance of a pending (or, if avoidable, any tried) one."""

    def validate(self, study: Study, bad: Bad, *, chosen: bool) -> None:
        d = self.min_spacing
        if isinstance(d, bool) or not isinstance(d, (int, float)) or not (0 < d <= 0.5):
            bad("min_spacing", f"must be a number in (0, 0.5], got {d!r}")


@dataclass(frozen=True)
class MoboSettings(_Guided):
    """``mobo``: the paper's Ax loop, Sobol trials then qLogNEHVI."""

    n_sobol: int
    """Quasi-random Sobol trials before the qLogNEHVI trials."""

    def validate(self, study: Study, bad: Bad, *, chosen: bool) -> None:
        _integer(bad, "n_sobol", self.n_sobol, 1)
        if chosen and self.n_sobol > study.budget:
            bad("n_sobol", f"must not exceed budget ({study.budget}), got {self.n_sobol}")
        super().validate(study, bad, chosen=chosen)


@dataclass(frozen=True)
class PerAlphaSettings(_Guided, _Spaced):
    """``extremes``, ``ols`` and ``mobo-extremes``: the vertices first, then the data's gaps."""

    def validate(self, study: Study, bad: Bad, *, chosen: bool) -> None:
        _Spaced.validate(self, study, bad, chosen=chosen)
        _Guided.validate(self, study, bad, chosen=chosen)


@dataclass(frozen=True)
class ConditionedSettings(_Spaced):
    """``conditioned``: one weight-conditioned training, then warm-started fine-tunings."""

    lineage: ClassVar[bool] = True

    conditioning: dict[str, Any] | None
    """The conditioned trial's ``conditioning`` table; ``None`` = rl's defaults."""
    finetune_strategy: str
    """The per-alpha strategy choosing the fine-tuning alphas (:data:`FINETUNE_STRATEGIES`)."""
    finetune_timesteps: int
    """Training steps of each fine-tuning trial."""
    lowend_timesteps: int | None
    """Training steps of the first fine-tuning trial; ``None`` = ``finetune_timesteps``."""
    restarts: int
    """Retrainings, with new seeds, of a conditioned trial none of whose rollouts tracks."""
    restart_error_deg: float
    """The tracking error [deg] below which a rollout tracks (``restarts``)."""
    finetunes: int | None
    """At most this many fine-tuning trials; ``None`` = the rest of the budget."""

    def validate(self, study: Study, bad: Bad, *, chosen: bool) -> None:
        super().validate(study, bad, chosen=chosen)
        _integer(bad, "finetune_timesteps", self.finetune_timesteps, 1, " (training env steps)")
        if self.lowend_timesteps is not None:
            _integer(bad, "lowend_timesteps", self.lowend_timesteps, 1, " (training env steps)")
        r, f = self.restarts, self.finetunes
        _integer(bad, "restarts", r, 0, " (conditioned trainings)")
        e = self.restart_error_deg
        if isinstance(e, bool) or not isinstance(e, (int, float)) or not (0 < e < math.inf):
            bad("restart_error_deg", f"must be a number > 0 (deg), got {e!r}")
        if f is not None:
            _integer(bad, "finetunes", f, 0, " (fine-tuning trials)")
        if self.finetune_strategy not in FINETUNE_STRATEGIES:
            bad(
                "finetune_strategy",
                f"must be one of {', '.join(FINETUNE_STRATEGIES)}, got {self.finetune_strategy!r}",
            )
        if chosen:
            self._validate_in(study, bad)
        self._validate_conditioning(study, bad, chosen)

    def _validate_in(self, study: Study, bad: Bad) -> None:
        """The checks against the rest of a study that runs this strategy."""
        k, r, f = len(study.objectives), self.restarts, self.finetunes
        if study.plant is not None and study.plant != DEFAULT_PLANT and f != 0:
            bad(
                "finetunes",
                f"must be 0 on plant {study.plant!r}: its trials do not warm-start, so its "
                "conditioned study is the conditioned trial alone",
            )
        if study.warm_start != "none":
            bad("warm_start", "the conditioned strategy warm-starts its fine-tuning trials itself")
        if k == 2 and study.constraints:
            bad(
                "constraints",
                "the two-objective conditioned strategy's union front is not filtered by "
                "constraints; use three objectives, or no constraints",
            )
        if k > 2 and self.conditioning:
            dist = self.conditioning.get("distribution", "simplex")
            if dist != "simplex":  # (three objectives are the three reward terms' metrics)
                bad(
                    "conditioning.distribution",
                    f"three objectives need distribution 'simplex', got {dist!r}",
                )
        if r and "tracking_error_deg" not in study.objectives:
            bad("restarts", "needs tracking_error_deg among the objectives (what tracks)")
        if f is not None and 1 + r + f > study.budget:
            bad(
                "budget",
                f"{study.budget} has no room for the conditioned trial, its {r} restart(s) "
                f"and {f} fine-tuning trial(s): {1 + r + f} trials",
            )

    def _validate_conditioning(self, study: Study, bad: Bad, chosen: bool) -> None:
        """The ``conditioning`` table, as the strategy's conditioned trial will read it."""
        c = self.conditioning
        if c is None:
            return
        from records import ConditioningConfig, ConditioningConfigError

        if chosen and len(study.objectives) > 2:
            c = {"distribution": "simplex", **c}  # what the strategy's trial 1 asks
        try:
            ConditioningConfig.from_dict(c, prefix="conditioning.")
        except ConditioningConfigError as exc:
            bad(exc.field, exc.reason)


#: The strategies by name, each with its section; ``strategy`` must be one of these names and
#: :data:`mobo.strategies.STRATEGIES` builds one strategy for each, in this order.
STRATEGY_SETTINGS: dict[str, type[Settings]] = {
    "grid": GridSettings,
    "grid-coarse": GridSettings,
    "mobo": MoboSettings,
    "extremes": PerAlphaSettings,
    "ols": PerAlphaSettings,
    "mobo-extremes": PerAlphaSettings,
    "conditioned": ConditionedSettings,
}


def section_fields(section: type[Settings]) -> tuple[str, ...]:
    """The study config fields a section holds, in their order."""
    return tuple(f.name for f in dataclasses.fields(section))


#: Each strategy's own study config fields (beyond ``budget`` and ``seed``): part of the
#: identity of its studies only (:meth:`mobo.config.StudyConfig.identity`).
STRATEGY_FIELDS: dict[str, tuple[str, ...]] = {
    name: section_fields(section) for name, section in STRATEGY_SETTINGS.items()
}
