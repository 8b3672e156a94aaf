"""Infeasible trials in the strategy benchmark: how often a strategy trains a policy that breaks a constraint.

A study's constraints (``constraints = ["current_peak_a <= 1.6"]``) make a
completed trial *infeasible* when it violates one or lacks its metric. The
benchmark counts, per strategy over all its sweeps:

* the completed trials and the infeasible ones among them;
* the **guided** trials: those a strategy chose from the data so far
  (generator ``BoTorch``, ``gap``, ``corner`` or ``reseed``; not the initial design of
  ``grid``, ``Sobol``, ``extremes``, nor ``fill``), counted once a feasible
  trial is known in their sweep (an earlier trial, in trial order, is
  feasible), and the infeasible ones among them: the share the issue's target
  asks for (a constraint that reaches the model keeps it near 0);
* the sweeps in which every such guided trial was feasible.

Only qLogNEHVI (``mobo``, ``mobo-extremes``) models the constraints; the
per-weight strategies treat an infeasible trial as failed (tried, on no
front) and the grid ignores them.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

__all__ = ["GUIDED_GENERATORS", "feasibility_lines", "feasibility_rows", "mark_guided"]

#: Generators that choose from the data so far (the rest are initial designs or filling).
GUIDED_GENERATORS = frozenset({"BoTorch", "gap", "corner", "reseed"})


def mark_guided(generators: Sequence[str], feasible: Sequence[bool | None]) -> list[bool]:
    """For each trial of one sweep (trial order): guided, and a feasible trial known before it."""
    out, known = [], False
    for g, f in zip(generators, feasible, strict=True):
        out.append(g in GUIDED_GENERATORS and known)
        known = known or f is True
    return out


def _share(k: int, n: int) -> float:
    return k / n if n else float("nan")


def feasibility_rows(rows: Sequence[Any], strategies: Sequence[str]) -> list[dict[str, Any]]:
    """Per strategy: completed, infeasible, guided (after a feasible one), infeasible guided, shares.

    Args:
        rows: :class:`mobo.repeat.ProgressRow` of every sweep and trial (``feasible``, ``guided``).
        strategies: in report order.
    """
    out = []
    for strategy in strategies:
        mine = [r for r in rows if r.strategy == strategy]
        done = [r for r in mine if r.feasible is not None]
        bad = [r for r in done if r.feasible is False]
        guided = [r for r in done if r.guided]
        guided_bad = [r for r in guided if r.feasible is False]
        sweeps = sorted({r.seed for r in mine})
        clean = [s for s in sweeps if not any(r.seed == s for r in guided_bad)]
        out.append(
            {
                "strategy": strategy,
                "completed": len(done),
                "infeasible": len(bad),
                "infeasible_share": _share(len(bad), len(done)),
                "guided": len(guided),
                "guided_infeasible": len(guided_bad),
                "guided_infeasible_share": _share(len(guided_bad), len(guided)),
                "sweeps": len(sweeps),
                "sweeps_all_guided_feasible": len(clean),
            }
        )
    return out


def feasibility_lines(stats: Sequence[dict[str, Any]], constraints: Sequence[str]) -> list[str]:
    """The report's section on infeasible trials (Markdown lines)."""

    def pct(x: float) -> str:
        return "n/a" if x != x else f"{100 * x:.1f} %"

    lines = [
        "## Infeasible trials under the constraints",
        "",
        f"Constraints: {', '.join(f'`{c}`' for c in constraints)}. A completed trial that violates "
        "one or lacks its metric is infeasible (on no front, out of every metric). Guided trials: "
        "chosen from the data (BoTorch, gap, corner) once a feasible trial was known in the sweep.",
        "",
        "| strategy | completed | infeasible | share | guided | infeasible guided | share of guided | "
        "sweeps with every guided trial feasible |",
        "|---|---:|---:|---:|---:|---:|---:|---:|",
    ]
    for s in stats:
        lines.append(
            f"| {s['strategy']} | {s['completed']} | {s['infeasible']} | {pct(s['infeasible_share'])} "
            f"| {s['guided']} | {s['guided_infeasible']} | {pct(s['guided_infeasible_share'])} "
            f"| {s['sweeps_all_guided_feasible']} of {s['sweeps']} |"
        )
    return [*lines, ""]
