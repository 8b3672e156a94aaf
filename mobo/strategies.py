"""How the next alpha is chosen: a uniform grid, or Ax (5 Sobol + qLogNEHVI).

Both strategies are functions of the trial records only: :meth:`Strategy.suggest`
gets every trial so far (final or pending) and returns up to ``n`` new alpha
values. :class:`MoboStrategy` therefore rebuilds its Ax ``Client`` from the
records at every call (attach each trial, complete it with its objectives or
mark it failed, leave pending ones running) and then asks for candidates. An
uninterrupted sweep and a sweep resumed after a kill take the same path, so
they suggest the same alpha values; an Ax JSON snapshot is saved beside the
study as a cache for people who want to inspect it in Ax, never read back.

Reproducibility: ``Client(random_seed=seed)`` seeds every ``get_next_trials``
(torch, numpy, random); the Sobol step gets ``seed`` and ``init_position`` = the
number of Sobol trials so far, so a rebuilt client continues the same sequence.
"""

from __future__ import annotations

import logging
import os
import warnings
from abc import ABC, abstractmethod
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from records import OBJECTIVES

from .config import StudyConfig
from .study import TrialRecord

__all__ = [
    "BO_OPTIMIZER",
    "BO_TORCH_THREADS",
    "GridStrategy",
    "MoboStrategy",
    "Strategy",
    "Suggestion",
    "make_strategy",
]

_E, _P = (o["name"] for o in OBJECTIVES)
#: Acquisition optimizer settings. BoTorch's defaults (20 restarts, 1024 raw
#: samples) are sized for many parameters; alpha is one, and these settings cut
#: a suggestion's time about 4x (measured in docs/benchmarks.md, "## Sweep").
BO_OPTIMIZER = {"num_restarts": 8, "raw_samples": 256}
#: torch threads during a suggestion. The GP fit and the acquisition are tiny;
#: with the cores busy (trials, other jobs) two threads made a suggestion about
#: 5x slower than one (measured 5.1 s vs 0.7-0.9 s median, docs/benchmarks.md).
BO_TORCH_THREADS = 1


@dataclass(frozen=True)
class Suggestion:
    """A new alpha and who chose it (``grid``, ``Sobol``, ``BoTorch``)."""

    alpha: float
    generator: str
    extra: dict[str, Any] = field(default_factory=dict)


class Strategy(ABC):
    """Chooses alpha values from the records so far."""

    name: str = ""

    @abstractmethod
    def suggest(self, records: Sequence[TrialRecord], n: int) -> list[Suggestion]:
        """Up to ``n`` new alpha values (fewer, even none, if the strategy must wait for data)."""


class GridStrategy(Strategy):
    """``budget`` equally spaced alpha in [0, 1]; trial ``k`` gets the ``k``-th."""

    name = "grid"

    def __init__(self, budget: int):
        self.budget = budget
        self.alphas = [0.5] if budget == 1 else [k / (budget - 1) for k in range(budget)]

    def suggest(self, records: Sequence[TrialRecord], n: int) -> list[Suggestion]:
        start = len(records)
        return [
            Suggestion(a, "grid", {"grid_index": start + i})
            for i, a in enumerate(self.alphas[start : start + n])
        ]


def _ensure_torch_extensions_dir() -> None:
    """The first qLogNEHVI call compiles a C++ extension; keep it in the project cache."""
    if "TORCH_EXTENSIONS_DIR" not in os.environ:
        root = Path(__file__).resolve().parent.parent
        os.environ["TORCH_EXTENSIONS_DIR"] = str(root / ".cache" / "torch_extensions")


def _quiet_ax() -> None:
    from ax.utils.common.logger import set_ax_logger_levels

    set_ax_logger_levels(
        logging.ERROR
    )  # e.g. "2 trials requested but only 1 could be generated" is expected


class MoboStrategy(Strategy):
    """Ax ``Client``: one float parameter alpha in [0, 1], two minimized objectives.

    Generation strategy: ``n_sobol`` Sobol trials (``GenerationStep(num_trials=n_sobol,
    min_trials_observed=n_sobol)``), then BoTorch with qLogNEHVI. The objective
    thresholds are the study's fixed reference point, given explicitly.

    Args:
        config: the study config (``seed``, ``n_sobol``).
        reference: ``(tracking_error_deg, power_w)`` thresholds.
        snapshot: where to save the Ax JSON snapshot after each suggestion (a cache), or ``None``.
    """

    name = "mobo"

    def __init__(
        self, config: StudyConfig, reference: tuple[float, float], snapshot: Path | None = None
    ):
        self.seed = config.seed
        self.n_sobol = config.n_sobol
        self.reference = reference
        self.snapshot = snapshot
        _ensure_torch_extensions_dir()

    def build_client(self, records: Sequence[TrialRecord]) -> Any:
        """A fresh Ax ``Client`` holding every record (completed, failed, pending)."""
        from ax import Client, RangeParameterConfig
        from ax.adapter.registry import Generators
        from ax.generation_strategy.generation_node import GenerationStep
        from ax.generation_strategy.generation_strategy import GenerationStrategy
        from botorch.acquisition.multi_objective.logei import (
            qLogNoisyExpectedHypervolumeImprovement,
        )

        _quiet_ax()
        client = Client(random_seed=self.seed)  # not in Ax's snapshot: set on every rebuild
        client.configure_experiment(
            parameters=[
                RangeParameterConfig(name="alpha", parameter_type="float", bounds=(0.0, 1.0))
            ],
            name="alpha_sweep",
        )
        r_e, r_p = self.reference
        client.configure_optimization(
            objective=f"-{_E}, -{_P}",
            outcome_constraints=[f"{_E} <= {r_e!r}", f"{_P} <= {r_p!r}"],  # = objective thresholds
        )
        n_sobol_done = sum(1 for r in records if r.generator == "Sobol")
        gs = GenerationStrategy(
            name=f"Sobol{self.n_sobol}+qLogNEHVI",
            nodes=[
                GenerationStep(
                    generator=Generators.SOBOL,
                    num_trials=self.n_sobol,
                    min_trials_observed=self.n_sobol,
                    generator_kwargs={"seed": self.seed, "init_position": n_sobol_done},
                    use_all_trials_in_exp=True,  # count the attached (rebuilt) trials
                ),
                GenerationStep(
                    generator=Generators.BOTORCH_MODULAR,
                    num_trials=-1,
                    generator_kwargs={
                        "botorch_acqf_class": qLogNoisyExpectedHypervolumeImprovement
                    },
                    generator_gen_kwargs={
                        "model_gen_options": {"optimizer_kwargs": dict(BO_OPTIMIZER)}
                    },
                ),
            ],
        )
        client.set_generation_strategy(gs)
        for rec in records:
            index = client.attach_trial({"alpha": float(rec.alpha)})  # same alpha twice = same arm
            obj = rec.objectives
            if obj is not None:
                client.complete_trial(index, {_E: float(obj[0]), _P: float(obj[1])})
            elif rec.final:  # failed: never NaN into Ax
                msg = rec.result.error.message if rec.result and rec.result.error else "failed"
                client.mark_trial_failed(index, failed_reason=msg[:500])
            # else pending: stays RUNNING, so BO treats it as a pending point
        return client

    def suggest(self, records: Sequence[TrialRecord], n: int) -> list[Suggestion]:
        if n < 1:
            return []
        import torch
        from ax.exceptions.core import DataRequiredError
        from ax.exceptions.generation_strategy import MaxParallelismReachedException

        client = self.build_client(records)
        threads = torch.get_num_threads()
        torch.set_num_threads(BO_TORCH_THREADS)
        try:
            with (
                warnings.catch_warnings()
            ):  # botorch's optimizer restarts warn; the result is still valid
                warnings.simplefilter("ignore")
                trials = client.get_next_trials(max_trials=n)
        except (DataRequiredError, MaxParallelismReachedException):
            trials = {}
        finally:
            torch.set_num_threads(threads)
        out = []
        for index, params in sorted(trials.items()):
            gr = client._experiment.trials[index].generator_runs[0]
            node = str(getattr(gr, "_generation_node_name", "") or "")
            generator = (
                "Sobol"
                if "Sobol" in node
                else "BoTorch"
                if "BoTorch" in node
                else node or "unknown"
            )
            extra = {"ax_trial_index": index, "ax_node": node}
            if generator == "BoTorch":
                extra["acquisition"] = "qLogNoisyExpectedHypervolumeImprovement"
            out.append(Suggestion(float(params["alpha"]), generator, extra))
        if self.snapshot is not None:
            try:
                tmp = self.snapshot.with_name(f".{self.snapshot.name}.tmp")
                client.save_to_json_file(str(tmp))
                os.replace(tmp, self.snapshot)
            except Exception:  # a cache: never let it stop the sweep
                logging.getLogger(__name__).warning("could not save the Ax snapshot", exc_info=True)
        return out


def make_strategy(
    config: StudyConfig, reference: tuple[float, float], study_dir: Path | None = None
) -> Strategy:
    """The strategy a config asks for."""
    if config.strategy == "grid":
        return GridStrategy(config.budget)
    snapshot = study_dir / "ax_snapshot.json" if study_dir is not None else None
    return MoboStrategy(config, reference, snapshot)
