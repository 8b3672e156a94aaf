"""Reports: the paper's Table 1, figures and a per-trial CSV from a grid and another study.

``python -m mobo compare runs/grid runs/mobo --out runs/report`` writes::

    runs/report/report.md              Table 1 (HV and its lowest-error share, normalized HV, IGD+,
                                       spacing, max spread, difference), sample efficiency
    runs/report/summary.csv            one row per trial of both studies
    runs/report/front.png              all sampled points, both fronts, reference points, PID
    runs/report/hv_progression.png     both hypervolumes (paper's, normalized) after each trial
    runs/report/spread_progression.png maximum spread after each trial
    runs/report/alpha_objectives.png   alpha against each objective
    runs/report/validation_<study>.png validation time series of each front's policies

Metrics are computed on completed trials in trial order; failed trials keep
their place in the progression (the front does not change). The normalized
hypervolume and IGD+ use the studies' declared normalization and reference
front (:mod:`mobo.normalization`); when none is declared, the pooled front of
the two studies, and the report says so.
"""

from __future__ import annotations

import csv
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from records import atomic_text_file

from .cost import cost_lines, cost_progression, point_progression, study_objectives, trial_points
from .errors import StudyError
from .metrics import FrontMetrics, front_metrics, pareto_mask, trials_to_reach
from .normalization import MetricBasis, metric_basis
from .study import Study, TrialRecord
from .text import number as _fmt
from .traces import classical_reference, read_trace_csv, trace_of

__all__ = [
    "StudyData",
    "classical_reference",
    "compare",
    "compare_basis",
    "load_study_data",
    "read_trace_csv",
    "status_text",
    "strategy_label",
    "summary_rows",
    "write_summary_csv",
]


@dataclass(frozen=True)
class StudyData:
    """A study's records and metrics, ready for tables and plots."""

    label: str
    strategy: str
    path: Path
    reference: tuple[float, float]
    records: list[TrialRecord]
    progression: list[FrontMetrics]
    basis: MetricBasis | None = None

    @property
    def completed(self) -> list[TrialRecord]:
        return [r for r in self.records if r.objectives is not None]

    @property
    def points(self) -> np.ndarray:
        """``k x 2`` objectives of the completed trials' points (:mod:`mobo.cost`: a
        conditioned trial's whole union front), in trial order."""
        pts = study_objectives(self.completed)
        return np.array(pts, dtype=float) if pts else np.zeros((0, 2))

    @property
    def point_alphas(self) -> list[float]:
        """The alpha of each of :attr:`points`."""
        return [p.alpha for r in self.completed for p in trial_points(r)]

    @property
    def front_records(self) -> list[TrialRecord]:
        """Completed trials with a point on the Pareto front (duplicates once), by tracking error."""
        owners = [r for r in self.completed for _ in trial_points(r)]
        if not owners:
            return []
        ids = {r.trial_id for r, m in zip(owners, pareto_mask(self.points), strict=True) if m}
        return sorted((r for r in self.completed if r.trial_id in ids), key=lambda r: r.objectives)

    @property
    def final(self) -> FrontMetrics:
        return self.progression[-1] if self.progression else front_metrics([], self.reference)


def strategy_label(strategy: str) -> str:
    """``Grid``, ``MOBO``, or the registry name."""
    return {"grid": "Grid", "mobo": "MOBO"}.get(strategy, strategy)


def _final_objectives(study: Study) -> list[tuple[float, float]]:
    """Every point of the completed trials (a conditioned trial's whole union front)."""
    return study_objectives(study.records())


def load_study_data(
    path: str | Path,
    label: str | None = None,
    reference: tuple[float, float] | None = None,
    basis: MetricBasis | None = None,
) -> StudyData:
    """Read a study folder (read-only) and compute its metric progression.

    Args:
        basis: normalization and IGD+ front; default the study's declared one,
            else its own trials' front (said so in :attr:`MetricBasis.front_source`).
    """
    study = Study.load(path)
    ref = reference or study.reference_point
    records = [r for r in study.records() if r.final]
    if basis is None:
        basis = metric_basis(
            study.config, _final_objectives(study), what=f"study {study.path.name}'s own trials"
        )
    norm, front = (basis.normalization, basis.front) if basis is not None else (None, None)
    prog = point_progression(records, ref, norm, front)
    strategy = str(study.meta.get("strategy", "?"))
    return StudyData(
        label or f"{strategy_label(strategy)} ({study.path.name})",
        strategy,
        study.path,
        ref,
        records,
        prog,
        basis,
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
                "hv_normalized_after": m.hypervolume_normalized,
                "igd_plus_after": "" if math.isnan(m.igd_plus) else m.igd_plus,
                "best_point_share_after": ""
                if math.isnan(m.best_point_share)
                else m.best_point_share,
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
    with atomic_text_file(path, newline="") as f:
        if rows:
            w = csv.DictWriter(f, fieldnames=list(rows[0]))
            w.writeheader()
            w.writerows(rows)
    return path


#: Table 1 rows: (label, FrontMetrics field, higher is better (None: not a quality), decimals).
TABLE_ROWS = (
    ("Hypervolume [deg W] (paper: fixed reference point)", "hypervolume", True, 2),
    ("  share of it from the lowest-error point alone", "best_point_share", None, 3),
    ("Normalized hypervolume (reference 1.1)", "hypervolume_normalized", True, 4),
    ("IGD+ (normalized)", "igd_plus", False, 4),
    ("Spacing", "spacing", False, 2),
    ("Maximum Spread", "maximum_spread", True, 2),
)


def _table(grid: StudyData, other: StudyData) -> str:
    g, m = grid.final, other.final
    name = "MOBO" if other.strategy == "mobo" else strategy_label(other.strategy)
    out = [f"| Metric | Grid Search | {name} | Difference |", "|---|---:|---:|---:|"]
    for label, attr, higher, nd in TABLE_ROWS:
        a, b = getattr(g, attr), getattr(m, attr)
        if math.isnan(a) or math.isnan(b):
            out.append(f"| {label} | {_fmt(a, nd)} | {_fmt(b, nd)} | n/a |")
            continue
        sa, sb = _fmt(a, nd), _fmt(b, nd)
        if higher is not None and a != b:
            better_b = b > a if higher else b < a
            sa, sb = (sa, f"**{sb}**") if better_b else (f"**{sa}**", sb)
        out.append(f"| {label} | {sa} | {sb} | {b - a:+.{nd}f} |")
    return "\n".join(out)


def _declared(config: Any) -> tuple[Any, Any, Any]:
    return config.ideal_point, config.nadir_point, config.reference_front


def compare_basis(studies: list[Study], points: list[Any]) -> MetricBasis | None:
    """The one basis of a comparison: the studies' declared one, or their pooled front.

    Raises:
        StudyError: the studies declare different normalizations or reference fronts.
    """
    first = studies[0]
    for other in studies[1:]:
        if _declared(other.config) != _declared(first.config):
            raise StudyError(
                other.path,
                f"declares ideal/nadir/reference front {_declared(other.config)}, "
                f"{first.path} declares {_declared(first.config)}: normalized metrics would not be comparable",
            )
    names = " and ".join(s.path.name for s in studies)
    return metric_basis(first.config, points, what=f"studies {names}")


def compare(
    grid_dir: str | Path,
    mobo_dir: str | Path,
    out: str | Path,
    reference: tuple[float, float] | None = None,
) -> str:
    """Build the report of a grid study against another study (MOBO or any strategy); returns the Markdown.

    Raises:
        StudyError: the studies' reference points (or declared normalizations) differ
            (and no reference point is given).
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
    basis = compare_basis([sg, sm], _final_objectives(sg) + _final_objectives(sm))
    grid, mobo = (
        load_study_data(grid_dir, reference=reference, basis=basis),
        load_study_data(mobo_dir, reference=reference, basis=basis),
    )
    other = "MOBO" if mobo.strategy == "mobo" else strategy_label(mobo.strategy)
    studies = [grid, mobo]
    dt = float(sg.config.env.get("dt", 0.1))
    pid = classical_reference(dt)
    norm = basis.normalization if basis is not None else None
    plots.plot_front(studies, reference, out / "front.png", pid, norm)
    plots.plot_hv_progression(studies, out / "hv_progression.png")
    plots.plot_progression(
        studies, "maximum_spread", "maximum spread", out / "spread_progression.png"
    )
    plots.plot_alpha_objectives(studies, out / "alpha_objectives.png")
    trace_figs = []
    for s in studies:
        traces = [
            (f"alpha={r.alpha:.3f} ({r.objectives[0]:.1f} deg, {r.objectives[1]:.1f} W)", tr)
            for r in s.front_records
            if (tr := trace_of(r)) is not None
        ]
        if traces:
            name = f"validation_{s.path.name}.png"
            plots.plot_validation_traces(traces, out / name, f"of {s.label}")
            trace_figs.append((s.label, name))
    write_summary_csv(summary_rows(grid) + summary_rows(mobo), out / "summary.csv")
    cost_md = _cost_section(studies, out, norm, basis.front if basis is not None else None)

    def reach(attr: str) -> int | None:
        if not grid.progression:
            return None
        return trials_to_reach(
            [getattr(p, attr) for p in mobo.progression], getattr(grid.final, attr)
        )

    k_hv, k_hvn, k_ms = (
        reach("hypervolume"),
        reach("hypervolume_normalized"),
        reach("maximum_spread"),
    )
    n = len(mobo.records)
    ng = len(grid.records)

    def reached(k: int | None, what: str, value: float, nd: int = 2) -> str:
        text = f"- {other} reached the grid's final {what} ({_fmt(value, nd)}) after "
        if not k:
            return text + "— never, within its budget."
        return text + f"**{k}** trials ({100 * (1 - k / ng):.0f}% fewer than the grid's {ng})."

    lines = [
        f"# Grid search vs {other} over alpha: {grid.path.name} vs {mobo.path.name}",
        "",
        f"Reference point of the paper's hypervolume r = ({reference[0]:.3f} deg, {reference[1]:.3f} W) "
        f"({sg.meta['reference_point'].get('derivation', sg.meta['reference_point'].get('source', ''))}).",
        "",
        *(basis.describe() if basis is not None else ["No completed trial: no normalization."]),
        "",
        "Objectives, both minimized: f1 = mean |theta - theta_ref| [deg], f2 = mean electrical power [W], "
        "on the validation profile with the deterministic policy.",
        "",
        f"## Table 1: Pareto-front quality after {ng} (grid) and {n} ({other}) trials",
        "",
        _table(grid, mobo),
        "",
        f"Trials: grid {len(grid.completed)} completed of {ng}, "
        f"{other} {len(mobo.completed)} completed of {n}; front sizes {grid.final.n_front} and {mobo.final.n_front}. "
        "The share is the part of the paper's hypervolume in the box that the lowest-error front point "
        "dominates alone (up to r): with a far reference point it is most of the figure.",
        "",
        "## Sample efficiency",
        "",
        reached(k_hv, "hypervolume", grid.final.hypervolume),
        reached(k_hvn, "normalized hypervolume", grid.final.hypervolume_normalized, 4),
        reached(k_ms, "maximum spread", grid.final.maximum_spread),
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
    lines += cost_md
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
    with atomic_text_file(out / "report.md") as f:
        f.write(md)
    return md


def status_text(study_dir: str | Path) -> str:
    """A study's trials and current metrics (the paper's HV, normalized HV, IGD+), as text."""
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
        if r.result is not None and r.result.union_front:
            o += f" (conditioned: {len(r.result.union_front)} union points)"
        lines.append(f"  {r.trial_id} alpha={r.alpha:.4f} {r.generator:8s} {st:10s} {o}")
    f = data.final
    lines.append(
        f"HV {f.hypervolume:.3f} (lowest-error point alone: {_fmt(100 * f.best_point_share, 1)} %), "
        f"normalized HV {_fmt(f.hypervolume_normalized, 4)}, IGD+ {_fmt(f.igd_plus, 4)}, "
        f"spacing {_fmt(f.spacing, 3)}, max spread {f.maximum_spread:.3f}, "
        f"front {f.n_front} of {f.n_points} completed"
    )
    if data.basis is not None:
        lines += data.basis.describe()
    norm, front = (
        (data.basis.normalization, data.basis.front) if data.basis is not None else (None, None)
    )
    cost = cost_progression(data.records, data.reference, norm, front)
    if cost:
        lines += [
            "",
            *cost_lines(cost, "Front quality against cost (env steps: sum of training_steps):"),
        ]
    return "\n".join(lines)


def _cost_section(studies: list[StudyData], out: Path, norm: Any, front: Any) -> list[str]:
    """The report's "Front quality against cost" section and its figure ``hv_cost.png``."""
    from . import plots

    lines = [
        "## Front quality against cost",
        "",
        "Env steps = the sum of the trials' own `training_steps` (a warm-started trial's "
        "ancestors are counted once, in their own trials); wall time = the sum of the trials' "
        "`wall_seconds`. A conditioned trial adds its whole union front at once.",
        "",
    ]
    series = {}
    for s in studies:
        cost = cost_progression(s.records, s.reference, norm, front)
        series[s.label] = [
            (c.env_steps, c.wall_seconds, c.metrics.hypervolume_normalized, c.metrics.hypervolume)
            for c in cost
        ]
        lines += [*cost_lines(cost, f"**{s.label}**"), ""]
    plots.plot_cost_progression(series, out / "hv_cost.png", "front quality against cost")
    return lines + ["![cost](hv_cost.png)", ""]
