"""The strategy benchmark: paired sweeps of several strategies over seeds, and their statistics.

:func:`run_repeat` runs, for ``k = 0 .. R-1`` and seed ``s = config.seed + k``,
one sweep of every strategy asked for (default the paper's ``grid`` and
``mobo``) in ``root/<strategy>-s<s>``. Sweeps of the same seed are
**paired**: the seed drives the Sobol sequence, the BO and the trials'
training seed. In replay mode they also share draws (the ``k``-th visit of a
table alpha gets the same training seed in every strategy's sweep; see
:mod:`mobo.replay`), so their differences come only from the alphas chosen.

For every sweep and every trial count ``1 .. budget`` it computes (with
:mod:`mobo.metrics`) the normalized hypervolume, the paper's hypervolume and
the share of it from the lowest-error point, IGD+, spacing and maximum
spread, plus the cost so far (training env steps, trial wall time). The
normalization and the IGD+ reference front are fixed before the metrics are
computed (:mod:`mobo.normalization`: the study config, else the replay
table's non-dominated set, else the pooled results, said so).

Per strategy, the report gives the mean and a 95 % interval of the metrics
after ``early`` trials and after the full budget; against the grid, the
paired differences, the win rate and a Wilcoxon signed-rank p
(:mod:`mobo.paired`); and how often a strategy after ``early`` trials
reaches the grid's normalized HV after the budget.

Mode: ``real`` sweeps train every trial (local pool or Ray), ``replay``
sweeps answer every trial from a :class:`mobo.replay.ReplayTable`; the mode
is in every CSV row and in the report. Each sweep is a normal study folder,
so a killed benchmark resumes.

Outputs in ``root``: ``repeat_report.md``, ``repeat_runs.csv`` (one row per
sweep and trial count; ``final`` marks each sweep's last), ``repeat_summary.csv``
(strategy x metric x trial count), ``repeat_paired.csv`` (strategy vs grid),
``repeat_progression.png`` (metrics against trials, mean and 95 % band),
``repeat_basis.json`` (the normalization and reference front used), and
``repeat.json`` naming the mode, table and draw scheme: a root is never
resumed in another mode, with another table or draw scheme, unless ``fresh``.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any, TextIO

from records import utc_now, write_json_atomic

from .config import StudyConfig, comparable_train
from .cost import point_progression, study_objectives
from .executors import Executor
from .feasibility import mark_guided
from .metrics import FrontMetrics, trials_to_reach
from .normalization import MetricBasis, metric_basis
from .paired import mean_interval, paired_comparison
from .study import Study

__all__ = [
    "METRICS",
    "PAIRED_METRICS",
    "ProgressRow",
    "RepeatResult",
    "RunMetrics",
    "paired_rows",
    "progress_rows",
    "run_repeat",
    "summary_rows",
]

#: (field, label, higher is better (None: not a quality)) of the per-strategy summary.
METRICS = (
    ("hypervolume_normalized", "normalized hypervolume (reference 1.1)", True),
    ("hypervolume", "paper's hypervolume [deg W] (fixed reference point)", True),
    ("igd_plus", "IGD+ (normalized objectives)", False),
    ("best_point_share", "share of the paper's HV from the lowest-error point", None),
    ("spacing", "spacing [raw objective units]", False),
    ("maximum_spread", "maximum spread [raw objective units]", True),
)
#: The metrics compared with the grid, paired by seed.
PAIRED_METRICS = ("hypervolume_normalized", "hypervolume", "igd_plus")
#: Draw scheme of replayed benchmarks (recorded in ``repeat.json``).
REPLAY_DRAWS = "shared"


@dataclass(frozen=True)
class ProgressRow:
    """One sweep after ``trials`` trials: a row of ``repeat_runs.csv``."""

    mode: str
    strategy: str
    repeat: int
    seed: int
    study: str
    trials: int
    final: bool
    alpha: float  # of trial ``trials``
    generator: str
    status: str
    n_completed: int
    n_front: int
    hypervolume: float
    hypervolume_normalized: float
    igd_plus: float
    best_point_share: float
    spacing: float
    maximum_spread: float
    env_steps: int  # training env steps of trials 1..trials
    trial_seconds: float  # their wall time [s] (in replay: of the replayed trainings)
    weights: str = ""  # of trial ``trials``: its reward weights in objective order, "/"-separated
    feasible: bool | None = None  # of trial ``trials``; None: it did not complete
    guided: bool = False  # chosen from the data once a feasible trial was known (mobo.feasibility)


@dataclass(frozen=True)
class RunMetrics(ProgressRow):
    """A finished sweep (its last row); ``trials_to_grid_*``: trials to reach the paired grid's final value."""

    grid_hv: float | None = None
    trials_to_grid_hv: int | None = None
    trials_to_grid_hv_normalized: int | None = None


@dataclass(frozen=True)
class RepeatResult:
    mode: str
    runs: tuple[RunMetrics, ...]
    rows: tuple[ProgressRow, ...]
    summary: tuple[dict[str, Any], ...]
    paired: tuple[dict[str, Any], ...]
    basis: MetricBasis | None
    report: Path
    runs_csv: Path
    summary_csv: Path
    paired_csv: Path
    figure: Path | None


def progress_rows(
    study_dir: str | Path,
    mode: str,
    strategy: str,
    repeat: int,
    seed: int,
    basis: MetricBasis | None,
) -> list[ProgressRow]:
    """The metrics of a finished sweep after each of its trials (feasible trials only)."""
    study = Study.load(study_dir)
    recs = [r for r in study.records() if r.final]
    norm, front = (basis.normalization, basis.front) if basis is not None else (None, None)
    prog: list[FrontMetrics] = point_progression(recs, study.reference_point, norm, front)
    guided = mark_guided([r.generator for r in recs], [r.feasible for r in recs])
    rows, steps, secs, done = [], 0, 0.0, 0
    for k, (rec, m, g) in enumerate(zip(recs, prog, guided, strict=True), start=1):
        done += rec.objectives is not None
        steps += int(rec.result.training_steps or 0)
        secs += float(rec.result.wall_seconds or 0.0)
        rows.append(
            ProgressRow(
                mode,
                strategy,
                repeat,
                seed,
                study.path.name,
                k,
                k == len(recs),
                float(rec.alpha),
                rec.generator,
                rec.result.status,
                done,
                m.n_front,
                m.hypervolume,
                m.hypervolume_normalized,
                m.igd_plus,
                m.best_point_share,
                m.spacing,
                m.maximum_spread,
                steps,
                secs,
                "/".join(f"{w:.6g}" for w in rec.weights),
                rec.feasible,
                g,
            )
        )
    return rows


def _run(rows: Sequence[ProgressRow], grid: Sequence[ProgressRow] | None) -> RunMetrics:
    f = rows[-1]
    g = grid[-1] if grid else None

    def reach(attr: str) -> int | None:
        return trials_to_reach([getattr(r, attr) for r in rows], getattr(g, attr)) if g else None

    return RunMetrics(
        **asdict(f),
        grid_hv=g.hypervolume if g else None,
        trials_to_grid_hv=reach("hypervolume"),
        trials_to_grid_hv_normalized=reach("hypervolume_normalized"),
    )


def _at(rows: Sequence[ProgressRow], strategy: str, seeds: Sequence[int], trials: int, attr: str):
    """``attr`` after ``trials`` trials of each seed's sweep of ``strategy`` (NaN when missing)."""
    by = {(r.seed, r.trials): getattr(r, attr) for r in rows if r.strategy == strategy}
    return [by.get((s, trials), math.nan) for s in seeds]


def summary_rows(
    rows: Sequence[ProgressRow], strategies: Sequence[str], checkpoints: Sequence[int]
) -> list[dict[str, Any]]:
    """Mean and 95 % interval of every metric, per strategy and checkpoint (trial count)."""
    seeds = sorted({r.seed for r in rows})
    mode = rows[0].mode if rows else ""
    out = []
    for strategy in strategies:
        for name, label, _ in METRICS:
            for k in checkpoints:
                stats = mean_interval(_at(rows, strategy, seeds, k, name))
                out.append(
                    {"mode": mode, "strategy": strategy, "metric": name, "label": label}
                    | {"trials": k, **stats}
                )
    return out


def paired_rows(
    rows: Sequence[ProgressRow], strategies: Sequence[str], checkpoints: Sequence[int]
) -> list[dict[str, Any]]:
    """Each strategy against the grid over the same seeds, at each checkpoint; and the
    strategy's normalized HV after the first checkpoint against the grid's after the last."""
    if "grid" not in strategies:
        return []
    seeds = sorted({r.seed for r in rows})
    mode = rows[0].mode if rows else ""
    higher = {name: h for name, _, h in METRICS}
    out = []
    for strategy in [s for s in strategies if s != "grid"]:
        for name in PAIRED_METRICS:
            for k in checkpoints:
                cmp = paired_comparison(
                    _at(rows, strategy, seeds, k, name),
                    _at(rows, "grid", seeds, k, name),
                    bool(higher[name]),
                )
                out.append(
                    {"mode": mode, "strategy": strategy, "metric": name, "trials": k}
                    | {"grid_trials": k, **cmp}
                )
        if len(checkpoints) > 1:
            early, final = checkpoints[0], checkpoints[-1]
            cmp = paired_comparison(
                _at(rows, strategy, seeds, early, "hypervolume_normalized"),
                _at(rows, "grid", seeds, final, "hypervolume_normalized"),
            )
            out.append(
                {"mode": mode, "strategy": strategy, "metric": "hypervolume_normalized"}
                | {"trials": early, "grid_trials": final, **cmp}
            )
    return out


def _claim(root: Path, mode: dict[str, Any], fresh: bool) -> None:
    """``root/repeat.json`` records the mode: real and replayed sweeps never share a root."""
    from records import read_json

    from .errors import StudyError

    marker = root / "repeat.json"
    if marker.exists() and not fresh:
        old = read_json(marker)
        if {k: old.get(k) for k in mode} != mode:
            raise StudyError(
                root,
                f"holds a repeated study in {old.get('mode')} mode (table "
                f"{old.get('replay_table_sha256')}, draws {old.get('draws')}), not {mode['mode']} "
                f"(table {mode['replay_table_sha256']}, draws {mode['draws']}): use another --root, "
                "or --fresh",
            )
        return
    write_json_atomic(marker, {**mode, "created_at": utc_now()})


def _check_strategies(strategies: Sequence[str]) -> tuple[str, ...]:
    from .strategies import STRATEGIES

    names = tuple(strategies)
    unknown = [s for s in names if s not in STRATEGIES]
    if not names or unknown or len(set(names)) != len(names):
        raise ValueError(
            f"strategies must be distinct names of {', '.join(STRATEGIES)}, got {', '.join(names)!r}"
        )
    return names


def _check_trainings(replay: Any, config: StudyConfig) -> None:
    """The table's trainings are the ones the config asks for: the same ``[train]`` and ``[env]``.

    A replayed trial gets a table record in place of a training, so a config that trains
    otherwise (e.g. against the saturation constraint, ``train.saturation_share_limit``) would
    be answered with records of other trainings. Execution fields (progress, threads, the
    wall-time bound) may differ.

    Raises:
        ValueError: a source study of the table trained with other settings (named).
    """
    want = {"train": comparable_train(dict(config.train)), "env": dict(config.env)}
    for src in replay.sources:
        have = {
            "train": comparable_train(dict(src.get("train") or {})),
            "env": dict(src.get("env") or {}),
        }
        for table in ("train", "env"):
            if have[table] != want[table]:
                keys = sorted(
                    k
                    for k in set(have[table]) | set(want[table])
                    if have[table].get(k) != want[table].get(k)
                )
                raise ValueError(
                    f"{replay.path or 'the replay table'}: its study {src.get('study')!r} trained "
                    f"with [{table}] {have[table] or '{}'}, the config asks {want[table] or '{}'} "
                    f"(differing: {', '.join(f'{table}.{k}' for k in keys)}); a replay answers "
                    "trials with the table's trainings: build a table with this config's "
                    "settings (python -m mobo dense --config ...)"
                )


def run_repeat(
    root: str | Path,
    config: StudyConfig,
    repeats: int,
    *,
    strategies: Sequence[str] = ("grid", "mobo"),
    early: int = 6,
    replay: Any | None = None,
    executor_factory: Callable[[StudyConfig], Executor | None] = lambda c: None,
    executor_label: str = "the local process pool",
    fresh: bool = False,
    out: TextIO | None = None,
) -> RepeatResult:
    """Run (or resume) ``repeats`` paired sweeps of each strategy and write the report.

    Args:
        root: folder of the sweeps and the report.
        config: the base config; each sweep gets ``strategy`` and ``seed = config.seed + k``.
        repeats: R, sweeps per strategy.
        strategies: names of :data:`mobo.strategies.STRATEGIES`; ``grid`` is the paired baseline.
        early: the earlier checkpoint (trials) beside the full budget.
        replay: a :class:`mobo.replay.ReplayTable` for replay mode, ``None`` for real trials.
        executor_factory: the executor of a real sweep from its config (``None``: local pool).
        executor_label: where real trials ran, for the report.
        fresh: start every sweep over (moved aside, not deleted).
        out: progress lines of the sweeps (``None``: quiet).

    Raises:
        ValueError: bad ``repeats``, ``early`` or strategy names.
    """
    from .sweep import run_sweep

    if isinstance(repeats, bool) or not isinstance(repeats, int) or repeats < 1:
        raise ValueError(f"repeats must be an integer >= 1, got {repeats!r}")
    if isinstance(early, bool) or not isinstance(early, int) or early < 1:
        raise ValueError(f"early must be an integer >= 1, got {early!r}")
    strategies = _check_strategies(strategies)
    root = Path(root)
    mode = "real" if replay is None else "replay"
    if replay is not None:
        from .replay import ReplayExecutor
        from .sweep import check_executor

        probe = ReplayExecutor(replay, config.seed)  # refuses lineage unless the table has runs
        for strategy in strategies:  # before any sweep runs
            check_executor(config.replace(strategy=strategy), probe)

        if tuple(replay.objectives) != tuple(config.objectives):
            raise ValueError(
                f"{replay.path or 'the replay table'}: its objectives {list(replay.objectives)} "
                f"are not the study's {list(config.objectives)}"
            )
        _check_trainings(replay, config)
        config = config.replace(reference_point=replay.reference_point)
        if config.reference_front is None and replay.path is not None and replay.path.is_file():
            config = config.replace(reference_front=str(replay.path))
        mode_text = (
            f"Every trial result was replayed from the table `{replay.path}` (sha256 {replay.sha256[:12]}, "
            f"{len(replay.rows)} records: {replay.describe_points()}, built {replay.created_at}). "
        )
        if replay.alphas:  # one-alpha rows
            mode_text += (
                "A one-alpha trial got the nearest table point, with shared draws (the k-th visit "
                "of a table point in a sweep gets the same training seed in every strategy's sweep "
                "of that seed). "
            )
        if replay.lineage:
            mode_text += (
                "A conditioned trial got one of the table's conditioned trainings with its "
                "conditioning (drawn by the sweep's seed), and a fine-tune that training's own "
                "fine-tune from the same policy: each replayed conditioned sweep is one of the "
                "table's real runs. "
            )
        mode_text += "No policy was trained for these figures."
    else:
        mode_text = (
            f"Every trial was trained for these figures by `{' '.join(config.trial_command)}` "
            f"on {executor_label} (train config: {config.train or 'rl defaults'})."
        )
    _claim(
        root,
        {
            "mode": mode,
            "replay_table_sha256": replay.sha256 if replay is not None else None,
            "draws": REPLAY_DRAWS if replay is not None else None,
        },
        fresh,
    )
    dirs: list[tuple[str, int, int, Path]] = []
    for k in range(repeats):
        seed = config.seed + k
        for strategy in strategies:
            cfg = config.replace(strategy=strategy, seed=seed)
            d = root / f"{strategy}-s{seed}"
            ex = (
                ReplayExecutor(replay, seed, cfg.workers, shared=True)
                if replay is not None
                else executor_factory(cfg)
            )
            run_sweep(d, cfg, fresh=fresh, executor=ex, out=out)
            dirs.append((strategy, k, seed, d))
    pooled = [p for *_, d in dirs for p in study_objectives(Study.load(d).records())]
    basis = metric_basis(config, pooled, table=replay, what=f"all {len(dirs)} sweeps")
    rows = [row for s, k, seed, d in dirs for row in progress_rows(d, mode, s, k, seed, basis)]
    by_sweep: dict[tuple[str, int], list[ProgressRow]] = {}
    for r in rows:
        by_sweep.setdefault((r.strategy, r.seed), []).append(r)
    runs = [
        _run(by_sweep[s, seed], by_sweep.get(("grid", seed)) if s != "grid" else None)
        for s, _, seed, _ in dirs
    ]
    checkpoints = sorted({min(early, config.budget), config.budget})
    summary = summary_rows(rows, strategies, checkpoints)
    paired = paired_rows(rows, strategies, checkpoints)
    from .repeat_report import write_report

    paths = write_report(
        root, mode, mode_text, strategies, checkpoints, rows, runs, summary, paired, basis, config
    )
    return RepeatResult(
        mode, tuple(runs), tuple(rows), tuple(summary), tuple(paired), basis, *paths
    )
