"""Reports: the paper's Table 1, figures and a per-trial CSV from a grid and a MOBO study.

``python -m mobo compare runs/grid runs/mobo --out runs/report`` writes::

    runs/report/report.md              Table 1 (HV, spacing, max spread, difference), sample efficiency
    runs/report/summary.csv            one row per trial of both studies
    runs/report/front.png              all sampled points, both fronts, reference point, PID
    runs/report/hv_progression.png     hypervolume after each trial
    runs/report/spread_progression.png maximum spread after each trial
    runs/report/alpha_objectives.png   alpha against each objective
    runs/report/validation_<study>.png validation time series of each front's policies

Metrics are computed on completed trials in trial order; failed trials keep
their place in the progression (the front does not change).
"""

from __future__ import annotations

import csv
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from .errors import StudyError
from .metrics import FrontMetrics, front_metrics, pareto_mask, progression, trials_to_reach
from .study import Study, TrialRecord
from .text import number as _fmt

__all__ = [
    "StudyData",
    "classical_reference",
    "compare",
    "load_study_data",
    "read_trace_csv",
    "status_text",
    "summary_rows",
    "write_summary_csv",
]

TRACE_NAMES = ("validation_trace.csv", "validation.csv")
_RAD_COLUMNS = {
    "time": "time_s",
    "theta": "theta_deg",
    "theta_ref": "theta_ref_deg",
    "u": "u_v",
    "power": "power_w",
}


@dataclass(frozen=True)
class StudyData:
    """A study's records and metrics, ready for tables and plots."""

    label: str
    strategy: str
    path: Path
    reference: tuple[float, float]
    records: list[TrialRecord]
    progression: list[FrontMetrics]

    @property
    def completed(self) -> list[TrialRecord]:
        return [r for r in self.records if r.objectives is not None]

    @property
    def points(self) -> np.ndarray:
        """``k x 2`` objectives of the completed trials, in trial order."""
        c = self.completed
        return np.array([r.objectives for r in c], dtype=float) if c else np.zeros((0, 2))

    @property
    def point_alphas(self) -> list[float]:
        return [r.alpha for r in self.completed]

    @property
    def front_records(self) -> list[TrialRecord]:
        """Completed trials on the Pareto front (duplicates once), by tracking error."""
        c = self.completed
        if not c:
            return []
        mask = pareto_mask(self.points)
        return sorted((r for r, m in zip(c, mask, strict=True) if m), key=lambda r: r.objectives)

    @property
    def final(self) -> FrontMetrics:
        return self.progression[-1] if self.progression else front_metrics([], self.reference)


def load_study_data(
    path: str | Path, label: str | None = None, reference: tuple[float, float] | None = None
) -> StudyData:
    """Read a study folder (read-only) and compute its metric progression."""
    study = Study.load(path)
    ref = reference or study.reference_point
    records = [r for r in study.records() if r.final]
    prog = progression([r.objectives for r in records], ref)
    strategy = str(study.meta.get("strategy", "?"))
    return StudyData(
        label
        or f"{'Grid' if strategy == 'grid' else 'MOBO' if strategy == 'mobo' else strategy} ({study.path.name})",
        strategy,
        study.path,
        ref,
        records,
        prog,
    )


def summary_rows(data: StudyData) -> list[dict[str, Any]]:
    """One row per final trial: alpha, objectives, status, front membership, metrics after it."""
    on_front = {r.trial_id for r in data.front_records}
    rows = []
    for rec, m in zip(data.records, data.progression, strict=True):
        res = rec.result
        obj = rec.objectives
        rows.append(
            {
                "study": data.path.name,
                "strategy": data.strategy,
                "trial_id": rec.trial_id,
                "trial": rec.number + 1,
                "alpha": rec.alpha,
                "seed": rec.request.seed,
                "generator": rec.generator,
                "status": res.status if res else "pending",
                "tracking_error_deg": obj[0] if obj else "",
                "power_w": obj[1] if obj else "",
                "on_front": rec.trial_id in on_front,
                "hv_after": m.hypervolume,
                "spacing_after": "" if math.isnan(m.spacing) else m.spacing,
                "max_spread_after": m.maximum_spread,
                "training_steps": res.training_steps if res else "",
                "wall_seconds": res.wall_seconds if res else "",
                "error": (
                    res.error.message.splitlines()[0]
                    if res and res.error and res.error.message
                    else ""
                ),
            }
        )
    return rows


def write_summary_csv(rows: list[dict[str, Any]], path: str | Path) -> Path:
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    with open(path, "w", newline="", encoding="utf-8") as f:
        if rows:
            w = csv.DictWriter(f, fieldnames=list(rows[0]))
            w.writeheader()
            w.writerows(rows)
    return path


def read_trace_csv(path: str | Path) -> dict[str, np.ndarray] | None:
    """A validation trace (``time_s, theta_deg, theta_ref_deg, u_v, power_w``; also the
    radian form ``time, theta, theta_ref, u, power``), or ``None`` if unreadable."""
    try:
        with open(path, newline="", encoding="utf-8") as f:
            rows = list(csv.DictReader(f))
    except OSError:
        return None
    if not rows:
        return None
    cols = set(rows[0])
    try:
        if {"time_s", "theta_deg", "theta_ref_deg", "u_v", "power_w"} <= cols:
            return {k: np.array([float(r[k]) for r in rows]) for k in _RAD_COLUMNS.values()}
        if set(_RAD_COLUMNS) <= cols:
            out = {
                new: np.array([float(r[old]) for r in rows]) for old, new in _RAD_COLUMNS.items()
            }
            out["theta_deg"], out["theta_ref_deg"] = (
                np.degrees(out["theta_deg"]),
                np.degrees(out["theta_ref_deg"]),
            )
            return out
    except ValueError:
        return None
    return None


def _trace_of(rec: TrialRecord) -> dict[str, np.ndarray] | None:
    names = []
    if rec.result is not None and "validation_trace" in rec.result.artifacts:
        names.append(rec.result.artifacts["validation_trace"])
    names += list(TRACE_NAMES)
    for name in names:
        if (rec.path / name).exists():
            return read_trace_csv(rec.path / name)
    return None


def classical_reference(dt: float = 0.1) -> dict[str, Any] | None:
    """Objectives of the classical PID (``twin.control.PitchPID``) on the validation profile; ``None`` if unavailable."""
    try:
        from twin.closed_loop import run_profile
        from twin.control import PitchPID
        from twin.references import validation_profile
        from twin.simulator import PythonPlant
    except ImportError:
        return None
    trace = run_profile(PythonPlant(dt=dt), PitchPID(dt=dt), validation_profile(dt))
    return {
        "tracking_error_deg": trace.mean_abs_error_deg,
        "power_w": trace.mean_power_w,
        "label": "PID (twin.control.PitchPID)",
    }


def _table(grid: StudyData, mobo: StudyData) -> str:
    g, m = grid.final, mobo.final
    rows = [
        ("Hypervolume [deg W]", g.hypervolume, m.hypervolume, True),
        ("Spacing", g.spacing, m.spacing, False),
        ("Maximum Spread", g.maximum_spread, m.maximum_spread, True),
    ]
    out = ["| Metric | Grid Search | MOBO | Difference |", "|---|---:|---:|---:|"]
    for name, a, b, higher in rows:
        if math.isnan(a) or math.isnan(b):
            out.append(f"| {name} | {_fmt(a)} | {_fmt(b)} | n/a |")
            continue
        better_b = b > a if higher else b < a
        sa, sb = _fmt(a), _fmt(b)
        if a != b:
            sa, sb = (sa, f"**{sb}**") if better_b else (f"**{sa}**", sb)
        out.append(f"| {name} | {sa} | {sb} | {b - a:+.2f} |")
    return "\n".join(out)


def compare(
    grid_dir: str | Path,
    mobo_dir: str | Path,
    out: str | Path,
    reference: tuple[float, float] | None = None,
) -> str:
    """Build the report of a grid study against a MOBO study; returns the Markdown.

    Raises:
        StudyError: the studies' reference points differ (and none is given).
    """
    from . import plots

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    sg, sm = Study.load(grid_dir), Study.load(mobo_dir)
    if reference is None:
        if sg.reference_point != sm.reference_point:
            raise StudyError(
                mobo_dir,
                f"reference point {sm.reference_point} differs from the grid study's "
                f"{sg.reference_point}: hypervolumes would not be comparable",
            )
        reference = sg.reference_point
    grid, mobo = (
        load_study_data(grid_dir, reference=reference),
        load_study_data(mobo_dir, reference=reference),
    )
    studies = [grid, mobo]
    dt = float(sg.config.env.get("dt", 0.1))
    pid = classical_reference(dt)
    plots.plot_front(studies, reference, out / "front.png", pid)
    plots.plot_progression(
        studies, "hypervolume", "hypervolume [deg W]", out / "hv_progression.png"
    )
    plots.plot_progression(
        studies, "maximum_spread", "maximum spread", out / "spread_progression.png"
    )
    plots.plot_alpha_objectives(studies, out / "alpha_objectives.png")
    trace_figs = []
    for s in studies:
        traces = [
            (f"alpha={r.alpha:.3f} ({r.objectives[0]:.1f} deg, {r.objectives[1]:.1f} W)", tr)
            for r in s.front_records
            if (tr := _trace_of(r)) is not None
        ]
        if traces:
            name = f"validation_{s.path.name}.png"
            plots.plot_validation_traces(traces, out / name, f"of {s.label}")
            trace_figs.append((s.label, name))
    write_summary_csv(summary_rows(grid) + summary_rows(mobo), out / "summary.csv")

    g_hv = [p.hypervolume for p in grid.progression]
    m_hv = [p.hypervolume for p in mobo.progression]
    k_hv = trials_to_reach(m_hv, g_hv[-1]) if g_hv else None
    k_ms = (
        trials_to_reach([p.maximum_spread for p in mobo.progression], grid.final.maximum_spread)
        if g_hv
        else None
    )
    n = len(mobo.records)
    lines = [
        f"# Grid search vs MOBO over alpha: {grid.path.name} vs {mobo.path.name}",
        "",
        f"Reference point r = ({reference[0]:.3f} deg, {reference[1]:.3f} W) "
        f"({sg.meta['reference_point'].get('derivation', sg.meta['reference_point'].get('source', ''))}).",
        "",
        "Objectives, both minimized: f1 = mean |theta - theta_ref| [deg], f2 = mean electrical power [W], "
        "on the validation profile with the deterministic policy.",
        "",
        f"## Table 1: Pareto-front quality after {len(grid.records)} (grid) and {n} (MOBO) trials",
        "",
        _table(grid, mobo),
        "",
        f"Trials: grid {len(grid.completed)} completed of {len(grid.records)}, "
        f"MOBO {len(mobo.completed)} completed of {n}; front sizes {grid.final.n_front} and {mobo.final.n_front}.",
        "",
        "## Sample efficiency",
        "",
        f"- MOBO reached the grid's final hypervolume ({_fmt(g_hv[-1] if g_hv else math.nan)}) after "
        + (
            f"**{k_hv}** trials ({100 * (1 - k_hv / len(grid.records)):.0f}% fewer than the grid's {len(grid.records)})."
            if k_hv
            else "— never, within its budget."
        ),
        f"- MOBO reached the grid's final maximum spread ({_fmt(grid.final.maximum_spread)}) after "
        + (f"**{k_ms}** trials." if k_ms else "— never, within its budget."),
        ""
        if pid is None
        else f"- Classical reference, {pid['label']}: {pid['tracking_error_deg']:.3f} deg, {pid['power_w']:.3f} W.",
        "",
        "## Figures",
        "",
        "![front](front.png)",
        "",
        "![hypervolume](hv_progression.png)",
        "",
        "![maximum spread](spread_progression.png)",
        "",
        "![alpha](alpha_objectives.png)",
        "",
    ]
    lines += [
        f"Validation time series, {label}:\n\n![{label}]({name})\n" for label, name in trace_figs
    ]
    lines += ["## Pareto fronts", ""]
    for s in studies:
        lines.append(
            f"**{s.label}**: "
            + ", ".join(
                f"alpha={r.alpha:.3f} -> ({r.objectives[0]:.3f} deg, {r.objectives[1]:.3f} W)"
                for r in s.front_records
            )
        )
        lines.append("")
    lines += ["Per-trial data: [summary.csv](summary.csv).", ""]
    md = "\n".join(lines)
    (out / "report.md").write_text(md, encoding="utf-8")
    return md


def status_text(study_dir: str | Path) -> str:
    """A study's trials and current metrics, as text."""
    study = Study.load(study_dir)
    recs = study.records()
    data = load_study_data(study_dir)
    lines = [
        f"{study.path}: strategy {study.meta.get('strategy')}, budget {study.meta.get('budget')}, "
        f"reference {study.reference_point}"
    ]
    for r in recs:
        obj = r.objectives
        st = r.result.status if r.result else "pending"
        o = f"{obj[0]:8.3f} deg {obj[1]:8.3f} W" if obj else ""
        lines.append(f"  {r.trial_id} alpha={r.alpha:.4f} {r.generator:8s} {st:10s} {o}")
    f = data.final
    lines.append(
        f"HV {f.hypervolume:.3f}, spacing {_fmt(f.spacing, 3)}, max spread {f.maximum_spread:.3f}, "
        f"front {f.n_front} of {f.n_points} completed"
    )
    return "\n".join(lines)
