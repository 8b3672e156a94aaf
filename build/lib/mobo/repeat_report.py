"""The strategy benchmark's report: ``repeat_report.md``, its CSVs and ``repeat_progression.png``.

Written by :func:`mobo.repeat.run_repeat` from the rows it computed; see
there for what each file holds. The Markdown says the mode, what the metrics
are measured against (the paper's reference point, the normalization and the
IGD+ reference front, each with its source), the per-strategy means with 95 %
intervals, the paired comparison with the grid, and every sweep.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import asdict
from pathlib import Path
from typing import Any

import numpy as np

from records import METRICS, atomic_text_file, utc_now, write_json_atomic

from .config import StudyConfig
from .normalization import MetricBasis
from .report import write_summary_csv
from .text import number as _f

__all__ = ["write_report", "write_tables"]

_NICE = {
    "hypervolume_normalized": ("normalized HV", 4),
    "hypervolume": ("paper HV [deg W]", 1),
    "igd_plus": ("IGD+", 4),
    "best_point_share": ("share of paper HV from lowest-error point", 3),
    "spacing": ("spacing", 2),
    "maximum_spread": ("maximum spread", 2),
}


def _ci(s: dict[str, Any], nd: int) -> str:
    if s["n"] == 0:
        return "n/a"
    text = f"{_f(s['mean'], nd)} [{_f(s['low'], nd)}, {_f(s['high'], nd)}]"
    return text + (f" (n={s['n']}/{s['of']})" if s["n"] != s["of"] else "")


def _pct(x: float) -> str:
    return "n/a" if math.isnan(x) else f"{100 * x:.0f} %"


def _p(x: float) -> str:
    return "n/a" if math.isnan(x) else (f"{x:.2g}" if x < 0.01 else f"{x:.3f}")


def _bands(
    rows: Sequence[Any], strategies: Sequence[str], against: str | None = None
) -> dict[str, dict[str, Any]]:
    """metric -> strategy -> ``(trials, mean, low, high)`` over the seeds; with ``against``,
    of the paired difference ``strategy - against`` (the ``against`` strategy itself left out)."""
    from .paired import mean_interval

    out: dict[str, dict[str, Any]] = {}
    seeds = sorted({r.seed for r in rows})
    by = {(r.strategy, r.seed, r.trials): r for r in rows}
    for metric in ("hypervolume_normalized", "hypervolume", "igd_plus"):
        out[metric] = {}
        for s in strategies:
            if s == against:
                continue
            ks = sorted({r.trials for r in rows if r.strategy == s})

            def value(seed: int, k: int, s: str = s, metric: str = metric) -> float:
                r = by.get((s, seed, k))
                base = by.get((against, seed, k)) if against else None
                if r is None or (against and base is None):
                    return math.nan
                return getattr(r, metric) - (getattr(base, metric) if base is not None else 0.0)

            stats = [mean_interval([value(seed, k) for seed in seeds]) for k in ks]
            out[metric][s] = tuple(
                np.array(v, dtype=float)
                for v in (ks, *([x[f] for x in stats] for f in ("mean", "low", "high")))
            )
    return out


def write_tables(
    root: Path,
    rows: Sequence[Any],
    summary: Sequence[dict[str, Any]],
    paired: Sequence[dict[str, Any]],
    basis: MetricBasis | None,
) -> tuple[Path, Path, Path]:
    """``repeat_runs.csv``, ``repeat_summary.csv``, ``repeat_paired.csv``, ``repeat_basis.json``."""
    runs_csv = write_summary_csv([asdict(r) for r in rows], root / "repeat_runs.csv")
    summary_csv = write_summary_csv(list(summary), root / "repeat_summary.csv")
    paired_csv = write_summary_csv(list(paired), root / "repeat_paired.csv")
    if basis is not None:
        write_json_atomic(root / "repeat_basis.json", basis.to_dict())
    return runs_csv, summary_csv, paired_csv


def write_report(
    root: Path,
    mode: str,
    mode_text: str,
    strategies: Sequence[str],
    checkpoints: Sequence[int],
    rows: Sequence[Any],
    runs: Sequence[Any],
    summary: Sequence[dict[str, Any]],
    paired: Sequence[dict[str, Any]],
    basis: MetricBasis | None,
    config: StudyConfig,
) -> tuple[Path, Path, Path, Path, Path | None]:
    """Write every output; returns (report, runs CSV, summary CSV, paired CSV, figure or None)."""
    root.mkdir(parents=True, exist_ok=True)
    runs_csv, summary_csv, paired_csv = write_tables(root, rows, summary, paired, basis)
    figure = None
    if rows:
        from . import plots

        n = len({r.seed for r in rows})
        figure = plots.plot_repeat_progression(
            _bands(rows, strategies),
            {
                "hypervolume_normalized": "normalized hypervolume",
                "hypervolume": "paper's hypervolume [deg W]",
                "igd_plus": "IGD+ (normalized)",
            },
            root / "repeat_progression.png",
            f"{mode} mode, {n} paired seeds: mean and 95 % interval of the mean",
            _bands(rows, strategies, against="grid") if "grid" in strategies else None,
            from_trial=checkpoints[0],
        )
    seeds = sorted({r.seed for r in rows})
    ref = config.reference_point
    units = " ".join(METRICS[n].unit for n in config.objectives)
    lines = [
        f"# Strategy benchmark ({mode} mode): {', '.join(strategies)} x {len(seeds)} paired seeds",
        "",
        f"Written {utc_now()}. **Mode: {mode}.** {mode_text}",
        "",
        f"Seeds {seeds[0] if seeds else '-'}..{seeds[-1] if seeds else '-'}; the sweeps of one seed "
        f"are paired (the same Sobol/BO seed and training seed{', and shared replay draws' if mode == 'replay' else ''}). "
        f"Budget {config.budget} trials per sweep.",
        "",
        "## What the metrics are measured against",
        "",
        f"- Objectives, all minimized: {', '.join(config.objectives)} [{units}].",
        f"- The paper's hypervolume: fixed reference point r = {tuple(ref) if ref else 'derived from the plant (see each study.json)'}.",
    ]
    lines += [
        f"- {x}" for x in (basis.describe() if basis is not None else ["No completed trial."])
    ]
    lines += [
        "",
        f"## Per strategy ({mode} mode)",
        "",
        "Mean over the seeds and its 95 % confidence interval (Student's t); n counts the sweeps "
        "where the metric is defined when not all are.",
        "",
    ]
    header = ["strategy", "trials"] + [_NICE[m][0] for m in _NICE]
    lines += ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    idx = {(s["strategy"], s["metric"], s["trials"]): s for s in summary}
    for strategy in strategies:
        for k in checkpoints:
            cells = [_ci(idx[strategy, m, k], nd) for m, (_, nd) in _NICE.items()]
            lines.append(f"| {strategy} | {k} | " + " | ".join(cells) + " |")
    lines += ["", f"## Against the grid, paired by seed ({mode} mode)", ""]
    if not paired:
        lines += ["No `grid` among the strategies: no paired comparison.", ""]
    else:
        lines += [
            "Difference = strategy - grid over the same seeds, mean and 95 % interval; a win is a "
            "strictly better value (higher HV, lower IGD+); p = two-sided Wilcoxon signed-rank test "
            "(scipy; zero differences dropped).",
            "",
            "| strategy | metric | strategy trials | grid trials | mean difference [95 % CI] | wins / ties / losses | win rate | Wilcoxon p |",
            "|---|---|---|---|---|---|---|---|",
        ]
        for p in paired:
            nd = _NICE[p["metric"]][1]
            diff = f"{_f(p['mean_diff'], nd)} [{_f(p['low'], nd)}, {_f(p['high'], nd)}]"
            lines.append(
                f"| {p['strategy']} | {_NICE[p['metric']][0]} | {p['trials']} | {p['grid_trials']} | "
                f"{diff} | {p['wins']} / {p['ties']} / {p['losses']} | {_pct(p['win_rate'])} | "
                f"{_p(p['wilcoxon_p'])} |"
            )
        early, final = checkpoints[0], checkpoints[-1]
        lines += [
            "",
            f"The rows with strategy trials {early} and grid trials {final} answer: how often does the "
            f"strategy after {early} trials reach the grid's normalized HV after {final}? "
            f"(win rate = strictly above; ties = equal).",
            "",
        ]
    lines += ["## Trials to reach the paired grid sweep's final hypervolume", ""]
    if paired:
        lines += [
            "| strategy | paper HV: reached in | mean trials when reached | normalized HV: reached in | mean trials when reached |"
        ]
        lines += ["|---|---|---|---|---|"]
        for strategy in [s for s in strategies if s != "grid"]:
            cells = []
            for attr in ("trials_to_grid_hv", "trials_to_grid_hv_normalized"):
                ks = [getattr(r, attr) for r in runs if r.strategy == strategy]
                hit = [k for k in ks if k is not None]
                mean = sum(hit) / len(hit) if hit else math.nan
                cells += [f"{len(hit)} of {len(ks)}", _f(mean, 1)]
            lines.append(f"| {strategy} | " + " | ".join(cells) + " |")
        lines.append("")
    if config.constraints:
        from .feasibility import feasibility_lines, feasibility_rows

        lines += feasibility_lines(feasibility_rows(rows, strategies), config.constraints)
    if figure is not None:
        lines += [
            "## Metrics against trials",
            "",
            f"![metrics against trials]({figure.name})",
            "",
        ]
    lines += cost_section(root, rows, strategies, mode)
    lines += [
        f"## Every sweep ({mode} mode), after its last trial",
        "",
        "| strategy | seed | study | trials | completed | front | normalized HV | paper HV | IGD+ | share | spacing | max. spread | env steps | trial time [s] |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in runs:
        lines.append(
            f"| {r.strategy} | {r.seed} | {r.study} | {r.trials} | {r.n_completed} | {r.n_front} | "
            f"{_f(r.hypervolume_normalized, 4)} | {_f(r.hypervolume)} | {_f(r.igd_plus, 4)} | "
            f"{_f(r.best_point_share, 3)} | {_f(r.spacing)} | {_f(r.maximum_spread)} | {r.env_steps} | "
            f"{_f(r.trial_seconds, 0)} |"
        )
    lines += [
        "",
        f"CSV: `{runs_csv.name}` (one row per sweep and trial count; `final` marks the last), "
        f"`{summary_csv.name}` (per strategy), `{paired_csv.name}` (against the grid); "
        "`repeat_basis.json`: the normalization and reference front used.",
        "",
    ]
    report = root / "repeat_report.md"
    with atomic_text_file(report) as f:
        f.write("\n".join(lines))
    return report, runs_csv, summary_csv, paired_csv, figure


def cost_section(
    root: Path, rows: Sequence[Any], strategies: Sequence[str], mode: str
) -> list[str]:
    """Front quality against cost: per strategy and trial count, the mean env steps, trial wall
    time and normalized HV over the seeds (a table and ``repeat_cost.png``)."""
    series: dict[str, list[tuple[float, float, float, float]]] = {}
    lines = [
        f"## Front quality against cost ({mode} mode)",
        "",
        "Per strategy and trial count, the mean over the seeds of the training env steps so far "
        "(the sum of the trials' own `training_steps`), the trial wall time so far (summed) and "
        "the normalized and paper hypervolume.",
        "",
        "| strategy | trials | sweeps | env steps | trial time [s] | normalized HV | paper HV |",
        "|---|---:|---:|---:|---:|---:|---:|",
    ]
    for strategy in strategies:
        by: dict[int, list[Any]] = {}
        for r in rows:
            if r.strategy == strategy:
                by.setdefault(r.trials, []).append(r)
        pts = []
        for k in sorted(by):
            rs = by[k]
            mean = [
                sum(getattr(r, a) for r in rs) / len(rs)
                for a in ("env_steps", "trial_seconds", "hypervolume_normalized", "hypervolume")
            ]
            pts.append(tuple(mean))
            lines.append(
                f"| {strategy} | {k} | {len(rs)} | {mean[0]:.0f} | {mean[1]:.0f} | "
                f"{_f(mean[2], 4)} | {_f(mean[3])} |"
            )
        series[strategy] = pts
    lines.append("")
    if rows:
        from . import plots

        fig = plots.plot_cost_progression(
            series, root / "repeat_cost.png", f"{mode} mode: normalized HV against cost"
        )
        lines += [f"![normalized HV against cost]({fig.name})", ""]
    return lines
