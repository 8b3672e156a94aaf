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

Objectives and weights (:mod:`mobo.objectives`): for the paper's two
objectives one float parameter ``alpha`` in [0, 1]; for another pair the
weight of the second objective, ``w_<term>``; for ``k > 2`` objectives the
simplex as ``k - 1`` float parameters ``w_<term>`` in [0, 1] (the weights of
objectives 2..k) with the parameter constraint ``sum <= 1`` (the first
objective's weight is the rest). Sobol draws inside the simplex by rejection
(Ax), so a Sobol suggestion records the engine's position after it
(``sobol_position``) and the next continues from there. The study's
constraints are Ax outcome constraints; one on an objective tightens its
threshold. A completed trial is attached with its objectives and the
constrained metrics; one that lacks a constrained metric (its feasibility is
unknown) is marked failed in Ax, as is one that lacks an objective: Ax counts a
trial as observed only with data for every metric of the optimization config,
so a trial completed without one would hold the Sobol step forever.

Before the first qLogNEHVI suggestion of a process, BoTorch's C++ kernel is
built or loaded (:func:`mobo.strategies.torch_extensions.prepare_kernel`: in
the user's cache, announced on stderr when it compiles).
"""

from __future__ import annotations

import logging
import os
import warnings
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from records import METRICS, OBJECTIVE_NAMES, metric_value

from ..config import StudyConfig
from ..objectives import parse_constraint, simplex_distance
from ..study import TrialRecord
from . import simplex
from .base import EPS, Observed, Strategy, Suggestion
from .extremes import select_extreme, select_fill
from .torch_extensions import prepare_kernel

__all__ = [
    "BO_EXTRA_KEYS",
    "BO_OPTIMIZER",
    "BO_OPTIMIZER_ENV",
    "BO_TORCH_THREADS",
    "MoboExtremesStrategy",
    "MoboStrategy",
    "bo_optimizer",
]

#: Acquisition optimizer settings. BoTorch's defaults (20 restarts, 1024 raw
#: samples) are sized for many parameters; alpha is one, and these settings
#: give the same candidates faster (docs/benchmarks.md, "## Sweep").
BO_OPTIMIZER = {"num_restarts": 8, "raw_samples": 256}
#: The environment variable that overrides :data:`BO_OPTIMIZER` (:func:`bo_optimizer`).
BO_OPTIMIZER_ENV = "AERO2_BO_OPTIMIZER"
#: Settings ``$AERO2_BO_OPTIMIZER`` may add, left to BoTorch otherwise: the burn-in of the
#: hit-and-run sampler drawing the raw samples inside the weight simplex (``k > 2``; 10000),
#: and the MC samples of qLogNEHVI (128; each one decomposes the baseline's front into boxes).
BO_EXTRA_KEYS = ("n_burnin", "mc_samples")
#: torch threads during a suggestion. The GP fit and the acquisition are tiny;
#: with the cores busy (trials, other jobs) more threads made a suggestion
#: slower, not faster (docs/benchmarks.md, "## Sweep").
BO_TORCH_THREADS = 1


def bo_optimizer(environ: dict[str, str] | None = None) -> dict[str, int]:
    """The acquisition settings: :data:`BO_OPTIMIZER`, with the keys given in
    ``$AERO2_BO_OPTIMIZER`` (``"num_restarts=2,raw_samples=32"``; a key left out keeps its
    default; empty or unset: the defaults), and any of :data:`BO_EXTRA_KEYS` it sets.

    Other settings give other candidates: a study suggests the same weights only under the
    same settings (the test suite sets lighter ones, see ``tests/conftest.py``).

    Raises:
        ValueError: an unknown key, a value that is not a positive integer, or fewer raw
            samples than restarts.
    """
    env = os.environ if environ is None else environ
    out = dict(BO_OPTIMIZER)
    text = env.get(BO_OPTIMIZER_ENV, "").strip()
    for item in filter(None, (x.strip() for x in text.split(","))):
        key, sep, value = (x.strip() for x in item.partition("="))
        if not sep or key not in (*BO_OPTIMIZER, *BO_EXTRA_KEYS):
            raise ValueError(
                f"{BO_OPTIMIZER_ENV}: {item!r} is not <key>=<int> with a key of "
                f"{', '.join((*BO_OPTIMIZER, *BO_EXTRA_KEYS))}"
            )
        try:
            n = int(value)
        except ValueError:
            n = 0
        if n < 1:
            raise ValueError(f"{BO_OPTIMIZER_ENV}: {key} must be a positive integer, got {value!r}")
        out[key] = n
    if out["raw_samples"] < out["num_restarts"]:  # the restarts start from raw samples
        raise ValueError(
            f"{BO_OPTIMIZER_ENV}: raw_samples must be at least num_restarts, got {out}"
        )
    return out


def parameter_names(objectives: Sequence[str]) -> tuple[str, ...]:
    """Ax's parameters: ``("alpha",)`` for the paper's objectives, else ``w_<term>`` of objectives 2..k."""
    if tuple(objectives) == OBJECTIVE_NAMES:
        return ("alpha",)
    return tuple(f"w_{METRICS[n].reward_term}" for n in objectives[1:])


def _quiet_ax() -> None:
    from ax.utils.common.logger import set_ax_logger_levels

    set_ax_logger_levels(
        logging.ERROR
    )  # e.g. "2 trials requested but only 1 could be generated" is expected


class MoboStrategy(Strategy):
    """Ax ``Client``: the weights as float parameters, the study's objectives minimized.

    Generation strategy: ``n_sobol`` Sobol trials (``GenerationStep(num_trials=n_sobol,
    min_trials_observed=n_sobol)``), then BoTorch with qLogNEHVI. The objective
    thresholds are the study's fixed reference point, given explicitly; the
    study's constraints are outcome constraints (see the module docstring).

    Args:
        config: the study config (``seed``, ``n_sobol``, ``objectives``, ``constraints``).
        reference: the thresholds, one per objective.
        snapshot: where to save the Ax JSON snapshot after each suggestion (a cache), or ``None``.
    """

    joint_batches = True  # a qLogNEHVI batch is optimized jointly

    name = "mobo"

    def __init__(
        self, config: StudyConfig, reference: tuple[float, ...], snapshot: Path | None = None
    ):
        self.seed = config.seed
        self.n_sobol = config.n_sobol
        self.reference = tuple(reference)
        self.snapshot = snapshot
        self.objectives = tuple(config.objectives)
        self.k = len(self.objectives)
        self.constraints = tuple(parse_constraint(c) for c in config.constraints)
        self.params = parameter_names(self.objectives)
        self.optimizer = bo_optimizer()  # read once: every suggestion of a sweep uses the same

    def build_client(self, records: Sequence[TrialRecord]) -> Any:
        """A fresh Ax ``Client`` holding every record (completed, failed, pending)."""
        from ax import Client, RangeParameterConfig

        _quiet_ax()
        client = Client(random_seed=self.seed)  # not in Ax's snapshot: set on every rebuild
        client.configure_experiment(
            parameters=[
                RangeParameterConfig(name=p, parameter_type="float", bounds=(0.0, 1.0))
                for p in self.params
            ],
            parameter_constraints=[" + ".join(self.params) + " <= 1.0"] if self.k > 2 else None,
            name="alpha_sweep" if self.k == 2 else "weight_sweep",
        )
        self._configure(client, records)
        for rec in records:
            # same weights twice = same arm
            index = client.attach_trial(
                dict(zip(self.params, map(float, rec.weights[1:]), strict=True))
            )
            obj = rec.objectives
            missing = self._missing(rec)
            if obj is not None and not missing:
                client.complete_trial(index, self._outcomes(rec))
            elif rec.final:  # failed, or an unknown metric: never NaN into Ax
                msg = rec.result.error.message if rec.result and rec.result.error else "failed"
                if rec.completed:
                    msg = f"completed without {', '.join(missing) or 'an objective'}"
                client.mark_trial_failed(index, failed_reason=msg[:500])
            # else pending: stays RUNNING, so BO treats it as a pending point
        return client

    def _configure(self, client: Any, records: Sequence[TrialRecord]) -> None:
        """Objectives with the fixed reference point as thresholds; Sobol then qLogNEHVI."""
        from ax.adapter.registry import Generators
        from ax.generation_strategy.generation_node import GenerationStep
        from ax.generation_strategy.generation_strategy import GenerationStrategy

        client.configure_optimization(
            objective=", ".join(f"-{n}" for n in self.objectives),
            outcome_constraints=self._outcome_constraints(
                dict(zip(self.objectives, self.reference, strict=True))
            ),
        )
        sobol = [r for r in records if r.generator == "Sobol"]
        n_sobol_done = len(sobol)
        if self.k > 2:  # rejection sampling in the simplex skips draws: continue after the last
            n_sobol_done = max(
                (int(r.suggestion.get("sobol_position", 0)) for r in sobol), default=0
            )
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
                _bo_step(self.optimizer),
            ],
        )
        client.set_generation_strategy(gs)

    def _outcome_constraints(self, thresholds: dict[str, float], suffix: str = "") -> list[str]:
        """Objective thresholds (``<name><suffix> <= t``), tightened by constraints on objectives,
        then the constraints on other metrics (raw units)."""
        t = dict(thresholds)
        others = []
        for c in self.constraints:
            if c.metric in t:  # a minimized objective: only an upper bound is allowed
                t[c.metric] = min(t[c.metric], self._scaled(c.metric, c.bound))
            else:
                others.append(c.text)
        return [f"{n}{suffix} <= {v!r}" for n, v in t.items()] + others  # = objective thresholds

    def _scaled(self, name: str, value: float) -> float:
        """An objective's value as Ax sees it (raw here)."""
        return float(value)

    def _missing(self, rec: TrialRecord) -> list[str]:
        """The constrained metrics (not objectives) a completed trial's result lacks."""
        if not rec.completed or rec.result is None:
            return []
        return [
            c.metric
            for c in self.constraints
            if c.metric not in self.objectives and metric_value(rec.result, c.metric) is None
        ]

    def _outcomes(self, rec: TrialRecord) -> dict[str, float]:
        out = {n: float(v) for n, v in zip(self.objectives, rec.objectives, strict=True)}
        for c in self.constraints:
            if c.metric not in out:
                out[c.metric] = float(metric_value(rec.result, c.metric))
        return out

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
            state = getattr(gr, "_generator_state_after_gen", None) or {}
            if self.k > 2 and generator == "Sobol" and "init_position" in state:
                extra["sobol_position"] = int(state["init_position"])
            if self.k == 2:
                out.append(Suggestion(float(params[self.params[0]]), generator, extra))
            else:
                rest = [min(1.0, max(0.0, float(params[p]))) for p in self.params]
                if sum(rest) > 1.0:  # Ax's tolerance on the parameter constraint
                    rest = [x / sum(rest) for x in rest]
                out.append(Suggestion.at((max(0.0, 1.0 - sum(rest)), *rest), generator, extra))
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
        if sum(r.generator == "Sobol" for r in records) >= self.n_sobol:
            prepare_kernel()  # the candidates are qLogNEHVI's: its C++ kernel first
        out = self._ask(client, n)
        self._save_snapshot(client)
        return out


def _bo_step(settings: dict[str, int]) -> Any:
    """The qLogNEHVI generation step with the acquisition settings of :func:`bo_optimizer`."""
    from ax.adapter.registry import Generators
    from ax.generation_strategy.generation_node import GenerationStep
    from botorch.acquisition.multi_objective.logei import qLogNoisyExpectedHypervolumeImprovement

    optimizer: dict[str, Any] = {k: settings[k] for k in BO_OPTIMIZER}
    if "n_burnin" in settings:
        optimizer["options"] = {"n_burnin": settings["n_burnin"]}
    generator: dict[str, Any] = {"botorch_acqf_class": qLogNoisyExpectedHypervolumeImprovement}
    if "mc_samples" in settings:
        generator["botorch_acqf_options"] = {"mc_samples": settings["mc_samples"]}
    return GenerationStep(
        generator=Generators.BOTORCH_MODULAR,
        num_trials=-1,
        generator_kwargs=generator,
        generator_gen_kwargs={"model_gen_options": {"optimizer_kwargs": optimizer}},
    )


class MoboExtremesStrategy(MoboStrategy):
    """``mobo-extremes``: alpha 0 and 1 (the simplex's vertices), then qLogNEHVI on normalized objectives.

    After the extremes (suggested directly, generator ``extremes``), Ax
    runs qLogNEHVI alone (no Sobol step) on the objectives scaled by the
    completed trials' own ideal and nadir, with the reference point inferred
    from the data: nadir + 10 % of the range, i.e. 1.1 in normalized units,
    as the thresholds. The scaling is recomputed from the records at every
    suggestion (the client is rebuilt anyway), so it is a function of the
    records like everything else. Constraints stay in raw units (one on an
    objective is scaled like it).

    Candidates within ``min_spacing`` of a pending or failed (or infeasible)
    trial are dropped (a failed alpha is not retried; BO may otherwise ask
    for it again); when nothing is left and nothing is pending, the widest free
    stretch of [0, 1] (the simplex's farthest point) is filled (generator ``fill``).

    Args:
        config: the study config (``seed``, ``min_spacing``, ``objectives``, ``constraints``).
        reference: the study's fixed reference point (not used for the acquisition).
        snapshot: the Ax JSON snapshot cache, or ``None``.
    """

    name = "mobo-extremes"
    #: Normalized thresholds: nadir + this share of the range.
    MARGIN = 0.1

    def __init__(
        self, config: StudyConfig, reference: tuple[float, ...], snapshot: Path | None = None
    ):
        super().__init__(config, reference, snapshot)
        self.min_spacing = float(config.min_spacing)
        self._lo: tuple[float, ...] = (0.0,) * self.k
        self._span: tuple[float, ...] = (1.0,) * self.k

    def _scaling(self, records: Sequence[TrialRecord]) -> None:
        pts = [r.objectives for r in records if r.objectives is not None]
        if not pts:
            self._lo, self._span = (0.0,) * self.k, (1.0,) * self.k
            return
        lo = [min(p[k] for p in pts) for k in range(self.k)]
        hi = [max(p[k] for p in pts) for k in range(self.k)]
        self._lo = tuple(lo)
        self._span = tuple(h - low if h > low else 1.0 for low, h in zip(lo, hi, strict=True))

    def _configure(self, client: Any, records: Sequence[TrialRecord]) -> None:
        from ax.generation_strategy.generation_strategy import GenerationStrategy

        t = 1.0 + self.MARGIN
        client.configure_optimization(
            objective=", ".join(f"-{n}_norm" for n in self.objectives),
            outcome_constraints=self._outcome_constraints(
                dict.fromkeys(self.objectives, t), suffix="_norm"
            ),
        )
        client.set_generation_strategy(
            GenerationStrategy(name="qLogNEHVI", nodes=[_bo_step(self.optimizer)])
        )

    def _scaled(self, name: str, value: float) -> float:
        i = self.objectives.index(name)
        return (float(value) - self._lo[i]) / self._span[i]

    def _outcomes(self, rec: TrialRecord) -> dict[str, float]:
        out = {
            f"{n}_norm": (float(v) - lo) / span
            for n, v, lo, span in zip(
                self.objectives, rec.objectives, self._lo, self._span, strict=True
            )
        }
        for c in self.constraints:
            if c.metric not in self.objectives:
                out[c.metric] = float(metric_value(rec.result, c.metric))
        return out

    def suggest(self, records: Sequence[TrialRecord], n: int) -> list[Suggestion]:
        if n < 1:
            return []
        if self.k > 2:
            return self._suggest_simplex(records, n)
        obs = Observed.of(records)
        out: list[Suggestion] = []
        while len(out) < n and (s := select_extreme(obs, self.min_spacing)) is not None:
            out.append(s)
            obs = obs.plus_pending(s.alpha)
        if out:  # the driver asks again for its other free workers, with these pending
            return out
        self._scaling(records)
        client = self.build_client(records)
        prepare_kernel()  # qLogNEHVI from here on: its C++ kernel first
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

    def _suggest_simplex(self, records: Sequence[TrialRecord], n: int) -> list[Suggestion]:
        """The same over the simplex of ``k > 2`` objectives (vertices, then BO, then fill)."""
        obs = simplex.Points.of(records)
        out: list[Suggestion] = []
        while len(out) < n and (s := simplex.select_vertex(obs, self.k, self.min_spacing)):
            out.append(s)
            obs = obs.plus_pending(s.point)
        if out:
            return out
        self._scaling(records)
        client = self.build_client(records)
        prepare_kernel()  # qLogNEHVI from here on: its C++ kernel first
        blocked = [*obs.pending, *obs.failed]
        for s in self._ask(client, n):
            near = min((simplex_distance(s.point, b) for b in blocked), default=1.0)
            if near >= self.min_spacing - EPS:
                out.append(s)
                blocked.append(s.point)
        self._save_snapshot(client)
        if not out and not obs.pending:
            fill = simplex.select_fill(obs, self.k, self.min_spacing)
            return [fill] if fill is not None else []
        return out
