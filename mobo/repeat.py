"""The repeated study: R grid and R MOBO sweeps with different seeds, and the spread of their metrics.

The paper's comparison rests on one grid and one MOBO sweep. :func:`run_repeat`
runs ``R`` of each (seeds ``seed, seed + 1, ...``; the seed drives the Sobol
sequence, the BO and the trials' training), in ``root/grid-s<seed>`` and
``root/mobo-s<seed>``, then computes with :mod:`mobo.metrics`, per sweep, the
hypervolume, spacing and maximum spread of its front and, for each MOBO sweep,
the number of trials it needed to reach the final hypervolume of the grid
sweep with the same seed (paired: same training seed). The report gives mean,
sample standard deviation (``ddof = 1``), min and max over the sweeps.

Mode: ``real`` sweeps train every trial (on the local pool or a Ray cluster);
``replay`` sweeps answer every trial from a :class:`mobo.replay.ReplayTable`.
The mode is in every CSV row and in the report's heading and table captions.
Each sweep is a normal study folder, so a killed repeated study resumes.

Outputs in ``root``: ``repeat_report.md``, ``repeat_runs.csv`` (one row per
sweep), ``repeat_summary.csv`` (one row per strategy and metric), and
``repeat.json`` naming the mode (and table): a root of replayed sweeps is
never resumed as a real one, nor with another table, unless ``fresh``.
"""

from __future__ import annotations

import csv
import math
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any, TextIO

from records import utc_now

from .config import StudyConfig
from .executors import Executor
from .metrics import front_metrics, progression, trials_to_reach
from .study import Study
from .text import number as _f

__all__ = [
    "METRICS",
    "RepeatResult",
    "RunMetrics",
    "run_metrics",
    "run_repeat",
    "summarize",
    "write_outputs",
]

#: (field of :class:`RunMetrics`, label with unit) reported per strategy.
METRICS = (
    ("hypervolume", "hypervolume [deg W]"),
    ("spacing", "spacing [raw objective units]"),
    ("maximum_spread", "maximum spread [raw objective units]"),
    ("trials_to_grid_hv", "trials MOBO needed to reach the grid's final HV"),
)


@dataclass(frozen=True)
class RunMetrics:
    """One sweep of a repeated study. ``trials_to_grid_hv`` is MOBO only (``None``: never reached)."""

    mode: str
    strategy: str
    repeat: int
    seed: int
    study: str
    n_trials: int
    n_completed: int
    n_front: int
    hypervolume: float
    spacing: float  # NaN when the front has < 2 points
    maximum_spread: float
    grid_hv: float | None = None
    trials_to_grid_hv: int | None = None


@dataclass(frozen=True)
class RepeatResult:
    mode: str
    runs: tuple[RunMetrics, ...]
    summary: tuple[dict[str, Any], ...]
    report: Path
    runs_csv: Path
    summary_csv: Path


def run_metrics(
    study_dir: str | Path,
    mode: str,
    strategy: str,
    repeat: int,
    seed: int,
    grid_hv: float | None = None,
) -> RunMetrics:
    """Metrics of one finished study; with ``grid_hv``, the trials it needed to reach it."""
    study = Study.load(study_dir)
    ref = study.reference_point
    objs = [r.objectives for r in study.records()]
    pts = [o for o in objs if o is not None]
    fm = front_metrics(pts, ref)
    reach = None
    if grid_hv is not None:
        reach = trials_to_reach([m.hypervolume for m in progression(objs, ref)], grid_hv)
    return RunMetrics(
        mode,
        strategy,
        repeat,
        seed,
        study.path.name,
        len(objs),
        len(pts),
        fm.n_front,
        fm.hypervolume,
        fm.spacing,
        fm.maximum_spread,
        grid_hv,
        reach,
    )


def summarize(runs: Sequence[RunMetrics]) -> list[dict[str, Any]]:
    """Mean, sample std, min, max of each metric per strategy (NaN values and ``None`` left out, counted)."""
    out = []
    for strategy in ("grid", "mobo"):
        rs = [r for r in runs if r.strategy == strategy]
        for name, label in METRICS:
            if name == "trials_to_grid_hv" and strategy == "grid":
                continue
            vals = [getattr(r, name) for r in rs]
            ok = [float(v) for v in vals if v is not None and not math.isnan(v)]
            n = len(ok)
            mean = sum(ok) / n if n else math.nan
            std = math.sqrt(sum((v - mean) ** 2 for v in ok) / (n - 1)) if n > 1 else math.nan
            out.append(
                {
                    "mode": rs[0].mode if rs else "",
                    "strategy": strategy,
                    "metric": name,
                    "label": label,
                    "n": n,
                    "of": len(vals),
                    "mean": mean,
                    "std": std,
                    "min": min(ok) if ok else math.nan,
                    "max": max(ok) if ok else math.nan,
                }
            )
    return out


def write_outputs(
    root: str | Path, runs: Sequence[RunMetrics], mode_text: str
) -> tuple[Path, Path, Path]:
    """``repeat_report.md``, ``repeat_runs.csv``, ``repeat_summary.csv`` in ``root``."""
    root = Path(root)
    root.mkdir(parents=True, exist_ok=True)
    summary = summarize(runs)
    mode = runs[0].mode if runs else "?"
    runs_csv, summary_csv, report = (
        root / "repeat_runs.csv",
        root / "repeat_summary.csv",
        root / "repeat_report.md",
    )
    for path, rows in ((runs_csv, [asdict(r) for r in runs]), (summary_csv, summary)):
        with open(path, "w", newline="") as f:
            w = csv.DictWriter(f, fieldnames=list(rows[0]))
            w.writeheader()
            w.writerows(rows)
    n_grid = sum(r.strategy == "grid" for r in runs)
    lines = [
        f"# Repeated study ({mode} mode): {n_grid} grid and {len(runs) - n_grid} MOBO sweeps",
        "",
        f"Written {utc_now()}. **Mode: {mode}.** {mode_text}",
        "",
        f"## Mean and spread over the sweeps ({mode} mode)",
        "",
        "std is the sample standard deviation (ddof = 1); n counts the sweeps where the metric is defined "
        "(spacing needs 2 front points; the trials-to-reach count is undefined when MOBO never reached the "
        "grid's hypervolume). MOBO sweep k is paired with grid sweep k (same seed).",
        "",
        "| strategy | metric | n | mean | std | min | max |",
        "|---|---|---|---|---|---|---|",
    ]
    for s in summary:
        lines.append(
            f"| {s['strategy']} | {s['label']} | {s['n']}/{s['of']} | {_f(s['mean'])} | {_f(s['std'])} | "
            f"{_f(s['min'])} | {_f(s['max'])} |"
        )
    lines += [
        "",
        f"## Every sweep ({mode} mode)",
        "",
        "| strategy | seed | study | trials | completed | front | HV | spacing | max. spread | grid HV | trials to grid HV |",
        "|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in runs:
        reach = (
            ""
            if r.strategy == "grid"
            else ("never" if r.trials_to_grid_hv is None else str(r.trials_to_grid_hv))
        )
        lines.append(
            f"| {r.strategy} | {r.seed} | {r.study} | {r.n_trials} | {r.n_completed} | {r.n_front} | "
            f"{_f(r.hypervolume)} | {_f(r.spacing)} | {_f(r.maximum_spread)} | {_f(r.grid_hv)} | {reach} |"
        )
    lines += [
        "",
        f"CSV: `{runs_csv.name}` (one row per sweep), `{summary_csv.name}` (the first table).",
        "",
    ]
    report.write_text("\n".join(lines))
    return report, runs_csv, summary_csv


def _claim(root: Path, mode: dict[str, Any], fresh: bool) -> None:
    """``root/repeat.json`` records the mode: real and replayed sweeps never share a root."""
    from records import read_json, write_json_atomic

    from .errors import StudyError

    marker = root / "repeat.json"
    if marker.exists() and not fresh:
        old = read_json(marker)
        if {k: old.get(k) for k in mode} != mode:
            raise StudyError(
                root,
                f"holds a repeated study in {old.get('mode')} mode (table "
                f"{old.get('replay_table_sha256')}), not {mode['mode']} (table "
                f"{mode['replay_table_sha256']}): use another --root, or --fresh",
            )
        return
    write_json_atomic(marker, {**mode, "created_at": utc_now()})


def run_repeat(
    root: str | Path,
    config: StudyConfig,
    repeats: int,
    *,
    replay: Any | None = None,
    executor_factory: Callable[[StudyConfig], Executor | None] = lambda c: None,
    executor_label: str = "the local process pool",
    fresh: bool = False,
    out: TextIO | None = None,
) -> RepeatResult:
    """Run (or resume) ``repeats`` grid and MOBO sweeps and write the report.

    Args:
        root: folder of the sweeps and the report.
        config: the base config; each sweep gets ``strategy`` and ``seed = config.seed + k``.
        repeats: R, sweeps per strategy.
        replay: a :class:`mobo.replay.ReplayTable` for replay mode, ``None`` for real trials.
        executor_factory: the executor of a real sweep from its config (``None``: local pool).
        executor_label: where real trials ran, for the report.
        fresh: start every sweep over (moved aside, not deleted).
        out: progress lines of the sweeps (``None``: quiet).
    """
    from .sweep import run_sweep

    if isinstance(repeats, bool) or not isinstance(repeats, int) or repeats < 1:
        raise ValueError(f"repeats must be an integer >= 1, got {repeats!r}")
    root = Path(root)
    mode = "real" if replay is None else "replay"
    if replay is not None:
        from .replay import ReplayExecutor

        config = config.replace(reference_point=replay.reference_point)
        mode_text = (
            f"Every trial result was replayed from the table `{replay.path}` (sha256 {replay.sha256[:12]}, "
            f"{len(replay.rows)} records at {len(replay.alphas)} alpha values, built {replay.created_at}): "
            "nearest table alpha, one of its seeds drawn at random (seeded). No policy was trained for "
            "these figures."
        )
    else:
        mode_text = (
            f"Every trial was trained for these figures by `{' '.join(config.trial_command)}` "
            f"on {executor_label} (train config: {config.train or 'rl defaults'})."
        )
    _claim(
        root,
        {"mode": mode, "replay_table_sha256": replay.sha256 if replay is not None else None},
        fresh,
    )
    runs: list[RunMetrics] = []
    for k in range(repeats):
        seed = config.seed + k
        hv = {}
        for strategy in ("grid", "mobo"):
            cfg = config.replace(strategy=strategy, seed=seed)
            d = root / f"{strategy}-s{seed}"
            ex = (
                ReplayExecutor(replay, seed, cfg.workers, salt=strategy)
                if replay is not None
                else executor_factory(cfg)
            )
            run_sweep(d, cfg, fresh=fresh, executor=ex, out=out)
            m = run_metrics(d, mode, strategy, k, seed, hv.get("grid"))
            hv[strategy] = m.hypervolume
            runs.append(m)
    report, runs_csv, summary_csv = write_outputs(root, runs, mode_text)
    return RepeatResult(mode, tuple(runs), tuple(summarize(runs)), report, runs_csv, summary_csv)
