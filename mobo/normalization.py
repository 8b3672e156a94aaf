"""What the metrics are measured against: the normalization and the IGD+ reference front.

Both are fixed before the results are seen, and every report says where they
came from (:meth:`MetricBasis.describe`):

1. the study config's ``ideal_point`` and ``nadir_point`` (normalization) and
   ``reference_front`` (a file: IGD+ front, and the normalization when no
   ideal and nadir are given);
2. in replay mode, the replay table: the non-dominated set of its completed
   records;
3. when nothing is declared, the pooled non-dominated set of the results
   being compared, which the report then says (``source = "results"``).

A reference front file is a replay table (``aero2-replay-table/1``: its
completed records' non-dominated set) or a CSV whose header names the
study's objectives (``tracking_error_deg,power_w`` by default; other columns
are ignored).
"""

from __future__ import annotations

import csv
import json
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from records import METRICS, OBJECTIVE_NAMES

from .config import StudyConfig
from .errors import MoboError
from .metrics import Normalization, pareto_front
from .replay_table import ReplayTable

__all__ = ["MetricBasis", "ReferenceFrontError", "load_front", "metric_basis"]


class ReferenceFrontError(MoboError):
    """A reference front file is missing or unreadable. ``path`` names it."""

    def __init__(self, path: str | Path, message: str):
        self.path = Path(path)
        super().__init__(f"{self.path}: {message}")


def load_front(
    path: str | Path, objectives: Sequence[str] = OBJECTIVE_NAMES
) -> tuple[np.ndarray, str]:
    """The non-dominated set of a reference front file over ``objectives``, and a description of it.

    Raises:
        ReferenceFrontError: not found, or neither a replay table nor a CSV with the objective columns.
    """
    path = Path(path)
    if not path.is_file():
        raise ReferenceFrontError(path, "reference front file not found")
    gz = path.suffix.lower() == ".gz"  # a gzip-compressed replay table (mobo.replay_table)
    text = "" if gz else path.read_text(encoding="utf-8", errors="replace")
    if gz or path.suffix.lower() == ".json" or text.lstrip().startswith("{"):
        if not gz:
            try:
                json.loads(text)
            except ValueError as exc:
                raise ReferenceFrontError(path, f"not JSON: {exc}") from None
        table = ReplayTable.load(path)
        front = table.front(objectives)
        what = (
            f"replay table {path} (rows sha256 {table.sha256[:12]}, {len(table.rows)} records): "
            f"its non-dominated set, {len(front)} points"
        )
        return front, what
    rows = list(csv.DictReader(text.splitlines()))
    names = tuple(objectives)
    if not rows or not set(names) <= set(rows[0]):
        raise ReferenceFrontError(
            path, f"a reference front CSV needs the columns {', '.join(names)} in its header"
        )
    try:
        F = np.array([[float(r[n]) for n in names] for r in rows])
    except ValueError as exc:
        raise ReferenceFrontError(path, f"not a number: {exc}") from None
    if not np.all(np.isfinite(F)):
        raise ReferenceFrontError(path, "reference front values must be finite")
    front = pareto_front(F)
    return front, f"CSV {path} ({len(F)} rows): its non-dominated set, {len(front)} points"


@dataclass(frozen=True)
class MetricBasis:
    """The normalization and the IGD+ reference front of a report, with where they came from."""

    normalization: Normalization
    front: np.ndarray | None  # None: no reference front (IGD+ undefined)
    front_source: str
    declared: bool
    objectives: tuple[str, ...] = OBJECTIVE_NAMES

    def describe(self) -> list[str]:
        """Lines for a report."""
        units = [METRICS[n].unit for n in self.objectives]
        lines = [
            f"Normalization (normalized HV, IGD+): {self.normalization.describe(units)}.",
            f"IGD+ reference front: {self.front_source}.",
        ]
        if not self.declared:
            lines.append(
                "Nothing was declared (no ideal_point / nadir_point / reference_front in the study "
                "config, no replay table), so these come from the results themselves: declare them "
                "to compare reports."
            )
        return lines

    def to_dict(self) -> dict[str, Any]:
        return {
            "objectives": list(self.objectives),
            "normalization": self.normalization.to_dict(),
            "reference_front": self.front.tolist() if self.front is not None else None,
            "reference_front_source": self.front_source,
            "declared": self.declared,
        }


def metric_basis(
    config: StudyConfig | None,
    results: Any,
    table: Any | None = None,
    what: str = "the results compared",
) -> MetricBasis | None:
    """The basis a report uses (see the module docstring for the order).

    Args:
        config: the study config (its ``ideal_point``, ``nadir_point``, ``reference_front``), or ``None``.
        results: ``n x m`` raw objectives pooled over what the report compares (the fallback).
        table: a :class:`mobo.replay.ReplayTable` (replay mode), or ``None``.
        what: names the pooled results in the fallback's description.

    Returns:
        The basis; ``None`` when nothing is declared and there is no result yet.

    Raises:
        ReferenceFrontError: the declared front file cannot be read.
    """
    front, front_source = None, ""
    names = tuple(config.objectives) if config is not None else OBJECTIVE_NAMES
    if config is not None and config.reference_front:
        front, front_source = load_front(config.reference_front, names)
    elif table is not None:
        front = table.front(names)
        where = f"{table.path}" if table.path else "the replay table"
        front_source = (
            f"replay table {where} (rows sha256 {table.sha256[:12]}, {len(table.rows)} records): "
            f"its non-dominated set, {len(front)} points"
        )
    declared = front is not None
    if front is None:
        front = pareto_front(np.asarray(results, dtype=float).reshape(-1, len(names)))
        front_source = f"the pooled non-dominated set of {what} ({len(front)} points), computed after they were seen"
    if not len(front):
        front, front_source = None, "none (no completed trial yet)"
    if config is not None and config.ideal_point is not None and config.nadir_point is not None:
        where = config.source or "the study config"
        norm = Normalization(
            tuple(config.ideal_point), tuple(config.nadir_point), "config", f"declared in {where}"
        )
        declared = True
    elif front is None:
        return None
    else:
        norm = Normalization.from_front(
            front,
            "reference front" if declared else "results",
            "ideal and nadir of the IGD+ reference front",
        )
    return MetricBasis(norm, front, front_source, declared, names)
