"""The Ax strategies: ``mobo`` (the paper's 5 Sobol + qLogNEHVI) and ``mobo-extremes``.

Both are functions of the trial records only, so :class:`MoboStrategy`
rebuilds its Ax ``Client`` from the records at every call (attach each trial,
complete it with its objectives or mark it failed, leave pending ones
running) and then asks for candidates. An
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
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from records import OBJECTIVES

from ..config import StudyConfig
from ..study import TrialRecord
from .base import EPS, Observed, Strategy, Suggestion
from .extremes import select_extreme, select_fill

__all__ = ["BO_OPTIMIZER", "BO_TORCH_THREADS", "MoboExtremesStrategy", "MoboStrategy"]

_E, _P = (o["name"] for o in OBJECTIVES)
#: Acquisition optimizer settings. BoTorch's defaults (20 restarts, 1024 raw
#: samples) are sized for many parameters; alpha is one, and these settings
#: give the same candidates faster (docs/benchmarks.md, "## Sweep").
BO_OPTIMIZER = {"num_restarts": 8, "raw_samples": 256}
#: torch threads during a suggestion. The GP fit and the acquisition are tiny;
#: with the cores busy (trials, other jobs) more threads made a suggestion
#: slower, not faster (docs/benchmarks.md, "## Sweep").
BO_TORCH_THREADS = 1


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

        _quiet_ax()
        client = Client(random_seed=self.seed)  # not in Ax's snapshot: set on every rebuild
        client.configure_experiment(
            parameters=[
                RangeParameterConfig(name="alpha", parameter_type="float", bounds=(0.0, 1.0))
            ],
            name="alpha_sweep",
        )
        self._configure(client, records)
        for rec in records:
            index = client.attach_trial({"alpha": float(rec.alpha)})  # same alpha twice = same arm
            obj = rec.objectives
            if obj is not None:
                client.complete_trial(index, self._outcomes(obj))
            elif rec.final:  # failed: never NaN into Ax
                msg = rec.result.error.message if rec.result and rec.result.error else "failed"
                client.mark_trial_failed(index, failed_reason=msg[:500])
            # else pending: stays RUNNING, so BO treats it as a pending point
        return client

    def _configure(self, client: Any, records: Sequence[TrialRecord]) -> None:
        """Objectives with the fixed reference point as thresholds; Sobol then qLogNEHVI."""
        from ax.adapter.registry import Generators
        from ax.generation_strategy.generation_node import GenerationStep
        from ax.generation_strategy.generation_strategy import GenerationStrategy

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
                _bo_step(),
            ],
        )
        client.set_generation_strategy(gs)

    def _outcomes(self, obj: Sequence[float]) -> dict[str, float]:
        return {_E: float(obj[0]), _P: float(obj[1])}

    def _ask(self, client: Any, n: int) -> list[Suggestion]:
        """Up to ``n`` candidates from the client (none when Ax must wait for data)."""
        import torch
        from ax.exceptions.core import DataRequiredError
        from ax.exceptions.generation_strategy import MaxParallelismReachedException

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
        return out

    def _save_snapshot(self, client: Any) -> None:
        if self.snapshot is not None:
            try:
                tmp = self.snapshot.with_name(f".{self.snapshot.name}.tmp")
                client.save_to_json_file(str(tmp))
                os.replace(tmp, self.snapshot)
            except Exception:  # a cache: never let it stop the sweep
                logging.getLogger(__name__).warning("could not save the Ax snapshot", exc_info=True)

    def suggest(self, records: Sequence[TrialRecord], n: int) -> list[Suggestion]:
        if n < 1:
            return []
        client = self.build_client(records)
        out = self._ask(client, n)
        self._save_snapshot(client)
        return out


def _bo_step() -> Any:
    """The qLogNEHVI generation step, with :data:`BO_OPTIMIZER`."""
    from ax.adapter.registry import Generators
    from ax.generation_strategy.generation_node import GenerationStep
    from botorch.acquisition.multi_objective.logei import qLogNoisyExpectedHypervolumeImprovement

    return GenerationStep(
        generator=Generators.BOTORCH_MODULAR,
        num_trials=-1,
        generator_kwargs={"botorch_acqf_class": qLogNoisyExpectedHypervolumeImprovement},
        generator_gen_kwargs={"model_gen_options": {"optimizer_kwargs": dict(BO_OPTIMIZER)}},
    )


class MoboExtremesStrategy(MoboStrategy):
    """``mobo-extremes``: alpha 0 and 1, then qLogNEHVI on normalized objectives.

    After the two extremes (suggested directly, generator ``extremes``), Ax
    runs qLogNEHVI alone (no Sobol step) on the objectives scaled by the
    completed trials' own ideal and nadir, with the reference point inferred
    from the data: nadir + 10 % of the range, i.e. 1.1 in normalized units,
    as the thresholds. The scaling is recomputed from the records at every
    suggestion (the client is rebuilt anyway), so it is a function of the
    records like everything else.

    Candidates within ``min_spacing`` of a pending or failed trial are
    dropped (a failed alpha is not retried; BO may otherwise ask for it
    again); when nothing is left and nothing is pending, the widest free
    stretch of [0, 1] is filled (generator ``fill``).

    Args:
        config: the study config (``seed``, ``min_spacing``).
        reference: the study's fixed reference point (not used for the acquisition).
        snapshot: the Ax JSON snapshot cache, or ``None``.
    """

    name = "mobo-extremes"
    #: Normalized thresholds: nadir + this share of the range.
    MARGIN = 0.1

    def __init__(
        self, config: StudyConfig, reference: tuple[float, float], snapshot: Path | None = None
    ):
        super().__init__(config, reference, snapshot)
        self.min_spacing = float(config.min_spacing)
        self._lo: tuple[float, float] = (0.0, 0.0)
        self._span: tuple[float, float] = (1.0, 1.0)

    def _scaling(self, records: Sequence[TrialRecord]) -> None:
        pts = [r.objectives for r in records if r.objectives is not None]
        if not pts:
            self._lo, self._span = (0.0, 0.0), (1.0, 1.0)
            return
        lo = [min(p[k] for p in pts) for k in range(2)]
        hi = [max(p[k] for p in pts) for k in range(2)]
        self._lo = (lo[0], lo[1])
        self._span = tuple(h - low if h > low else 1.0 for low, h in zip(lo, hi, strict=True))

    def _configure(self, client: Any, records: Sequence[TrialRecord]) -> None:
        from ax.generation_strategy.generation_strategy import GenerationStrategy

        t = 1.0 + self.MARGIN
        client.configure_optimization(
            objective=f"-{_E}_norm, -{_P}_norm",
            outcome_constraints=[f"{_E}_norm <= {t!r}", f"{_P}_norm <= {t!r}"],
        )
        client.set_generation_strategy(GenerationStrategy(name="qLogNEHVI", nodes=[_bo_step()]))

    def _outcomes(self, obj: Sequence[float]) -> dict[str, float]:
        (le, lp), (se, sp) = self._lo, self._span
        return {f"{_E}_norm": (float(obj[0]) - le) / se, f"{_P}_norm": (float(obj[1]) - lp) / sp}

    def suggest(self, records: Sequence[TrialRecord], n: int) -> list[Suggestion]:
        if n < 1:
            return []
        obs = Observed.of(records)
        out: list[Suggestion] = []
        while len(out) < n and (s := select_extreme(obs, self.min_spacing)) is not None:
            out.append(s)
            obs = obs.plus_pending(s.alpha)
        if out:  # the driver asks again for its other free workers, with these pending
            return out
        self._scaling(records)
        client = self.build_client(records)
        blocked = [*obs.pending, *obs.failed]
        for s in self._ask(client, n):
            if min((abs(s.alpha - a) for a in blocked), default=1.0) >= self.min_spacing - EPS:
                out.append(s)
                blocked.append(s.alpha)
        self._save_snapshot(client)
        if not out and not obs.pending:
            fill = select_fill(obs, self.min_spacing)
            return [fill] if fill is not None else []
        return out
