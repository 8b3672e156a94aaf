"""The fronts report: every front on the held-out test set, beside the classical controller
and the optimal-control limit.

``python -m mobo fronts SOURCE... --out DIR`` reads study folders (their points on the
test set, :attr:`mobo.study.TrialRecord.scoring`) and baseline front records
(:class:`records.BaselineFront`: tuned PIDs, LQR, causal MPC, the open-loop limit) and
writes ``fronts.md``, ``fronts.png`` and ``fronts.json``:

* the tracking error at mean powers of 1, 2, 4 and 6 W, linearly interpolated between the
  two front points around that power (``None`` below the front's least power; above its
  largest power, the least error of the front);
* each front's hypervolume as a share of the open-loop limit's (the limit's HV is 1);
* each front's normalized HV under three normalizations (the paper's fixed reference point;
  ideal and nadir of the RL fronts of the table; ideal and nadir of every front of the
  table, PID, MPC and limit included), and whether the choice changes a verdict;
* for each RL front against the best classical front: how much adding that front raises
  the RL front's normalized HV (0 when the RL front weakly dominates it);
* every front's cost in env steps (training and every evaluation rollout; for a baseline,
  its selection and its test scoring).

Fronts compare only when scored on the same plant and reference set: a table that mixes
them is refused, unless ``mix=True``, which labels every row with its plant.
"""

from __future__ import annotations

import json
import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from records import (
    DEFAULT_PLANT,
    PLANT_OBJECTIVES,
    BaselineFront,
    ScoredOn,
    atomic_text_file,
    comparability_key,
    read_baseline,
    utc_now,
)

from .errors import MoboError
from .metrics import Normalization, hypervolume, pareto_front

__all__ = [
    "FRONT_POWERS_W",
    "PAPER_REFERENCE",
    "Front",
    "FrontsError",
    "add_raises_hv",
    "compare_section",
    "error_at_power",
    "fronts_report",
    "load_front",
    "load_plant_front",
    "table_normalizations",
]

#: The mean powers [W] at which every front's tracking error is read off.
FRONT_POWERS_W: tuple[float, ...] = (1.0, 2.0, 4.0, 6.0)
#: The paper's fixed hypervolume reference point (tracking error [deg], power [W]).
PAPER_REFERENCE: tuple[float, float] = (22.0, 105.6)
#: How much adding a classical front may raise an RL front's normalized HV for the RL
#: front to count as weakly dominating it.
DOMINATES_TOLERANCE = 0.005


class FrontsError(MoboError):
    """A fronts report cannot be made (a source unreadable, fronts that do not compare)."""


@dataclass(frozen=True)
class Front:
    """One front of the report: its test-set points and what it cost.

    Attributes:
        name: short name (table rows).
        title: the front in words (legend).
        kind: ``"rl"`` (a study), or a baseline kind (``pid``, ``lqr``, ``mpc``,
            ``open_loop``).
        points: ``n x k`` test objectives of every point, in ``objectives``' order (for
            the fronts report ``n x 2``: tracking error [deg], power [W]).
        env_steps: every env step it cost (training and evaluation; selection and test).
        eval_steps: the part of ``env_steps`` spent on evaluation or test scoring.
        scored_on: the plant (``None``: a record that does not say).
        reference_set: the set the points were scored on.
        source: the folder or file it was read from.
        objectives: the names of the columns of ``points``.
        plant: the plant it ran on (:data:`records.PLANT_OBJECTIVES`).
    """

    name: str
    title: str
    kind: str
    points: np.ndarray
    env_steps: int
    eval_steps: int
    scored_on: ScoredOn | None
    reference_set: str | None
    source: str = ""
    notes: tuple[str, ...] = field(default=())
    objectives: tuple[str, ...] = PLANT_OBJECTIVES[DEFAULT_PLANT]
    plant: str = DEFAULT_PLANT

    @property
    def front(self) -> np.ndarray:
        """The non-dominated points, ascending power (the last objective)."""
        f = pareto_front(self.points)
        return f[np.argsort(f[:, -1], kind="stable")] if len(f) else f

    @property
    def plant_key(self) -> tuple[Any, ...]:
        return comparability_key(self.scored_on, self.reference_set)


def error_at_power(front: np.ndarray, power_w: float) -> float | None:
    """The tracking error of ``front`` at mean power ``power_w``, linearly interpolated.

    Args:
        front: ``n x 2`` points (error, power); only the non-dominated ones are used.
        power_w: the power [W].

    Returns:
        ``None`` when every point draws more than ``power_w``; the least error of the
        front when every point draws less; else the error on the segment between the two
        front points around ``power_w``.
    """
    f = pareto_front(front)
    if not len(f):
        return None
    f = f[np.argsort(f[:, 1], kind="stable")]
    err, pw = f[:, 0], f[:, 1]
    if power_w < pw[0]:
        return None
    if power_w >= pw[-1]:
        return float(err[-1])
    return float(np.interp(power_w, pw, err))


def table_normalizations(fronts: Sequence[Front]) -> dict[str, Normalization]:
    """The three normalizations of a report.

    ``paper``: ideal 0, the reference point at the paper's (22 deg, 105.6 W); ``rl``: ideal
    and nadir of the union of the RL fronts; ``union``: of every front, baselines included.
    Each puts the reference point at nadir + 10 % of the range.
    """
    out = {
        "paper": Normalization(
            (0.0, 0.0),
            tuple(v / 1.1 for v in PAPER_REFERENCE),
            "paper",
            "the paper's fixed reference point (22 deg, 105.6 W), ideal 0",
        )
    }
    rl = [f.points for f in fronts if f.kind == "rl" and len(f.points)]
    if rl:
        out["rl"] = Normalization.from_front(
            np.vstack(rl), "rl fronts", "ideal and nadir of the union of the RL fronts"
        )
    every = [f.points for f in fronts if len(f.points)]
    if every:
        out["union"] = Normalization.from_front(
            np.vstack(every), "union", "ideal and nadir of every front, PID and limit included"
        )
    return out


def _hv(points: np.ndarray, norm: Normalization) -> float:
    if not len(points):
        return 0.0
    return hypervolume(norm.scale(points), norm.reference)


def add_raises_hv(front: np.ndarray, other: np.ndarray, norm: Normalization) -> float:
    """How much the normalized HV of ``front`` grows when ``other``'s points are added (0 when
    ``front`` weakly dominates every point of ``other`` within the reference box)."""
    if not len(other):
        return 0.0
    both = np.vstack([front, other]) if len(front) else other
    return _hv(both, norm) - _hv(front, norm)


# -- sources ----------------------------------------------------------------------------------
def _study_front(path: Path) -> Front:
    from .study import Study

    study = Study.load(path)
    recs = [r for r in study.records("test") if r.final]
    completed = [r for r in recs if r.completed]
    missing = [r.trial_id for r in completed if not r.has_test]
    if missing:
        raise FrontsError(
            f"{path}: trials {', '.join(missing)} have no test-set objectives (records made "
            "before the held-out test set); re-run them (mobo sweep --fresh) to report them"
        )
    from .cost import trial_points

    names = tuple(study.objective_names)
    pts = [p.objectives for r in completed for p in trial_points(r)]
    train = sum(int(r.result.training_steps or 0) for r in recs if r.result is not None)
    evals = sum(int(r.result.evaluation_steps or 0) for r in recs if r.result is not None)
    plants = {r.result.scored_on for r in completed if r.result is not None}
    if len(plants) > 1:
        raise FrontsError(f"{path}: its trials were scored on {len(plants)} different plants")
    sets = {r.result.test.reference_set for r in completed if r.result and r.result.test}
    strategy = str(study.meta.get("strategy", "?"))
    return Front(
        name=path.name,
        title=f"{strategy} ({path.name})",
        kind="rl",
        points=np.array(pts, dtype=float).reshape(-1, len(names)),
        env_steps=train + evals,
        eval_steps=evals,
        scored_on=next(iter(plants)) if plants else None,
        reference_set=next(iter(sets)) if len(sets) == 1 else None,
        source=str(path),
        objectives=names,
        plant=str(study.meta.get("config", {}).get("plant") or DEFAULT_PLANT),
    )


def _baseline_front(path: Path, record: BaselineFront) -> Front:
    sets = {p.test.reference_set for p in record.points}
    names = PLANT_OBJECTIVES[record.plant_name]
    return Front(
        name=record.name,
        title=record.title,
        kind=record.kind,
        points=np.array(record.test_values, dtype=float).reshape(-1, len(names)),
        env_steps=record.env_steps,
        eval_steps=record.test_env_steps,
        scored_on=record.scored_on,
        reference_set=next(iter(sets)) if len(sets) == 1 else None,
        source=str(path),
        objectives=names,
        plant=record.plant_name,
    )


def load_plant_front(path: str | Path) -> Front:
    """A study folder or a baseline front record as a :class:`Front` in its plant's
    objectives (three for the 2-DoF plant: pitch error, yaw error, power).

    Raises:
        FrontsError: neither, or a study with records scored before the test set.
    """
    path = Path(path)
    if path.is_dir():
        return _study_front(path)
    if path.is_file():
        from records import RecordError

        try:
            return _baseline_front(path, read_baseline(path))
        except RecordError as exc:
            raise FrontsError(str(exc)) from None
    raise FrontsError(f"{path}: neither a study folder nor a baseline front record")


def load_front(path: str | Path) -> Front:
    """A study folder or a baseline front record as a :class:`Front` of the fronts report's
    two objectives (tracking error, power).

    Raises:
        FrontsError: neither, a study with records scored before the test set, or a front of
            other objectives (the 2-DoF plant's three: :func:`load_plant_front`).
    """
    front = load_plant_front(path)
    if front.kind != "rl" and front.plant != DEFAULT_PLANT:
        raise FrontsError(
            f"{path}: a baseline front of plant {front.plant!r} ({len(front.objectives)} "
            f"objectives); the fronts report and mobo compare draw the {DEFAULT_PLANT} "
            "plant's two"
        )
    if len(front.objectives) != 2:
        raise FrontsError(f"{path}: a fronts report has two objectives; the study has "
                          f"{len(front.objectives)}")  # fmt: skip
    return front


def _check_comparable(fronts: Sequence[Front], mix: bool) -> None:
    keys = {f.plant_key for f in fronts}
    if len(keys) <= 1 or mix:
        return
    first = fronts[0]
    for f in fronts[1:]:
        if f.plant_key != first.plant_key:
            raise FrontsError(
                f"{f.source}: scored on another plant or reference set than {first.source} "
                f"({_plant_text(f)} against {_plant_text(first)}); fronts would not compare "
                "(pass --mix to tabulate them anyway, each row labelled with its plant)"
            )


def _plant_text(f: Front) -> str:
    s = f.scored_on
    if s is None:
        return f"unknown plant, {f.reference_set}"
    fmu = s.fmu_sha256[:10] if s.fmu_sha256 else "python plant"
    params = f", params {s.plant_params}" if s.plant_params else ""
    return f"FMU {fmu}, power {s.power_definition}{params}, {f.reference_set}"


# -- the report -------------------------------------------------------------------------------
def _summary(fronts: Sequence[Front]) -> dict[str, Any]:
    norms = table_normalizations(fronts)
    limit = next((f for f in fronts if f.kind == "open_loop"), None)
    classical = [f for f in fronts if f.kind in ("pid", "lqr")]
    rows = []
    for f in fronts:
        row: dict[str, Any] = {
            "name": f.name,
            "title": f.title,
            "kind": f.kind,
            "points": len(f.points),
            "front_points": len(f.front),
            "env_steps": f.env_steps,
            "eval_steps": f.eval_steps,
            "error_at_power_deg": {f"{p:g}": error_at_power(f.points, p) for p in FRONT_POWERS_W},
            "hv": {k: _hv(f.points, n) for k, n in norms.items()},
        }
        if limit is not None:
            row["limit_share"] = {
                k: (_hv(f.points, n) / _hv(limit.points, n)) if _hv(limit.points, n) > 0 else None
                for k, n in norms.items()
            }
        if f.kind == "rl" and classical:
            row["classical_raises_hv"] = {
                c.name: {k: add_raises_hv(f.points, c.points, n) for k, n in norms.items()}
                for c in classical
            }
        rows.append(row)
    return {
        "normalizations": {k: n.to_dict() for k, n in norms.items()},
        "fronts": rows,
    }


def _cell(v: float | None, nd: int = 2) -> str:
    return "—" if v is None or (isinstance(v, float) and math.isnan(v)) else f"{v:.{nd}f}"


def _verdicts(summary: dict[str, Any]) -> list[str]:
    lines = []
    for row in summary["fronts"]:
        for c, by_norm in (row.get("classical_raises_hv") or {}).items():
            held = {k: v <= DOMINATES_TOLERANCE for k, v in by_norm.items()}
            text = ", ".join(f"{k} +{v:.4f}" for k, v in by_norm.items())
            if all(held.values()):
                verdict = f"weakly dominates {c} (adding it raises its HV by at most "
                verdict += f"{DOMINATES_TOLERANCE}) under every normalization"
            elif not any(held.values()):
                verdict = f"does not dominate {c} under any normalization"
            else:
                yes = [k for k, v in held.items() if v]
                verdict = f"dominates {c} only under the {', '.join(yes)} normalization: the "
                verdict += "normalization changes the verdict"
            lines.append(f"- **{row['name']}** {verdict} (adding {c}: {text}).")
    return lines


def compare_section(
    grid_dir: str | Path,
    mobo_dir: str | Path,
    baselines: Sequence[str | Path],
    out: str | Path,
    mix: bool = False,
) -> list[str]:
    """``mobo compare --baselines``: the two studies beside the baseline fronts on the test set,
    as report lines (the fronts report goes into ``out/fronts/``).

    Raises:
        FrontsError: a study scored on validation only, or fronts that do not compare.
    """
    md, _ = fronts_report([grid_dir, mobo_dir, *baselines], Path(out) / "fronts", mix=mix)
    body = md.split("\n", 2)[2].replace("](fronts.png)", "](fronts/fronts.png)")
    return ["## Beside the classical controllers and the optimal-control limit", "", body]


def fronts_report(
    sources: Sequence[str | Path], out: str | Path, mix: bool = False
) -> tuple[str, Path]:
    """Write ``fronts.md``, ``fronts.png`` and ``fronts.json`` into ``out``.

    Args:
        sources: study folders and baseline front records.
        out: the report folder (created).
        mix: tabulate fronts scored on different plants, each row labelled.

    Returns:
        The Markdown and the report's path.

    Raises:
        FrontsError: an unreadable source, or fronts that do not compare (without ``mix``).
    """
    if not sources:
        raise FrontsError("no front given: pass study folders and baseline front records")
    fronts = [load_front(s) for s in sources]
    _check_comparable(fronts, mix)
    summary = _summary(fronts)
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    from .plots import plot_test_fronts

    plot_test_fronts(fronts, out / "fronts.png")
    powers = " | ".join(f"{p:g} W" for p in FRONT_POWERS_W)
    head = "| front | points | " + powers + " | HV share of the limit | env steps |"
    lines = [
        "# Fronts on the held-out test set",
        "",
        f"Made {utc_now()} by `python -m mobo fronts`. Every objective is the mean over the "
        "16 episodes of the test set test-v1, which nothing trains or selects on; the "
        "tracking error [deg] is read off each front at each mean power (linear "
        "interpolation between front points; — where the front draws more).",
        "",
        head,
        "|---|---:|" + "---:|" * len(FRONT_POWERS_W) + "---:|---:|",
    ]
    for f, row in zip(fronts, summary["fronts"], strict=True):
        share = (row.get("limit_share") or {}).get("union")
        errs = " | ".join(_cell(row["error_at_power_deg"][f"{p:g}"]) for p in FRONT_POWERS_W)
        name = f"{f.title}" + (f" [{_plant_text(f)}]" if mix else "")
        lines.append(
            f"| {name} | {row['front_points']} | {errs} | {_cell(share, 3)} | {f.env_steps:,} |"
        )
    lines += ["", "Normalized hypervolume (reference 1.1) under each normalization:", ""]
    keys = list(summary["normalizations"])
    lines += ["| front | " + " | ".join(keys) + " |", "|---|" + "---:|" * len(keys)]
    for row in summary["fronts"]:
        lines.append(
            f"| {row['name']} | " + " | ".join(_cell(row["hv"][k], 4) for k in keys) + " |"
        )
    lines += ["", *(f"- {k}: {n['detail']}" for k, n in summary["normalizations"].items()), ""]
    verdicts = _verdicts(summary)
    if verdicts:
        lines += ["## Against the classical controller", "", *verdicts, ""]
    lines += ["![fronts](fronts.png)", "", "Sources: " + ", ".join(f"`{f.source}`" for f in fronts)]
    md = "\n".join(lines) + "\n"
    with atomic_text_file(out / "fronts.md") as fh:
        fh.write(md)
    data = {"sources": [f.source for f in fronts], **summary}
    with atomic_text_file(out / "fronts.json") as fh:
        fh.write(json.dumps(data, indent=2, allow_nan=False) + "\n")
    return md, out / "fronts.md"
