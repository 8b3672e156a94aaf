"""How mobo writes numbers and time in text: NaN-safe numbers (:func:`mobo.labels.number`),
``h:mm:ss`` durations, and the sweep's progress lines."""

from __future__ import annotations

import time
from typing import TYPE_CHECKING, TextIO

from .cost import study_objectives
from .labels import number
from .metrics import hypervolume
from .objectives import DEFAULT_OBJECTIVES, describe_point

if TYPE_CHECKING:
    from .config import StudyConfig
    from .study import Study, TrialRecord

__all__ = ["Progress", "hms", "number", "weights_text"]


def hms(seconds: float) -> str:
    """A duration as ``h:mm:ss``."""
    s = int(round(seconds))
    return f"{s // 3600}:{s % 3600 // 60:02d}:{s % 60:02d}"


def weights_text(rec: TrialRecord) -> str:
    """``alpha=0.2500`` for the paper's objectives, else ``w=(0.500, 0.250, 0.250)``."""
    if rec.objective_names == DEFAULT_OBJECTIVES:
        return f"alpha={rec.alpha:.4f}"
    return "w=(" + ", ".join(f"{w:.3f}" for w in rec.weights) + ")"


class Progress:
    """One line per event: trial k of n, alpha, elapsed / remaining time, current hypervolume."""

    def __init__(self, study: Study, config: StudyConfig, out: TextIO | None):
        self.out, self.budget, self.workers = out, config.budget, config.workers
        self.tag = f"[{config.strategy} {study.path.name}]"
        self.ref = study.reference_point
        self.t0 = time.monotonic()
        self.walls: list[float] = []

    def status(self, records: list[TrialRecord]) -> str:
        elapsed = time.monotonic() - self.t0
        left = self.budget - sum(r.final for r in records)
        walls = self.walls or [
            r.result.wall_seconds for r in records if r.final and r.result.wall_seconds > 0
        ]
        remaining = (
            f"~{hms(left * (sum(walls) / len(walls)) / self.workers)}"
            if walls and left
            else "?"
            if left
            else "0:00:00"
        )
        pts = study_objectives([r for r in records if r.objectives is not None and r.feasible])
        return (
            f"elapsed {hms(elapsed)}, remaining {remaining} | HV {hypervolume(pts, self.ref):.2f}"
        )

    def say(self, text: str) -> None:
        if self.out is not None:
            print(f"{self.tag} {text}", file=self.out, flush=True)

    def started(self, rec: TrialRecord, records: list[TrialRecord], rerun: bool) -> None:
        what = "re-run" if rerun else "started"
        self.say(
            f"trial {rec.number + 1}/{self.budget} {weights_text(rec)} ({rec.generator}) {what} | {self.status(records)}"
        )

    def finished(self, rec: TrialRecord, records: list[TrialRecord], wall: float) -> None:
        self.walls.append(wall)
        res = rec.result
        if rec.objectives is not None and rec.objective_names == DEFAULT_OBJECTIVES:
            e, p = rec.objectives
            what = f"completed in {hms(wall)}: error {e:.3f} deg, power {p:.3f} W"
        elif rec.objectives is not None:
            what = (
                f"completed in {hms(wall)}: {describe_point(rec.objective_names, rec.objectives)}"
            )
        else:
            msg = (
                res.error.message.splitlines()[0]
                if res and res.error and res.error.message
                else "a study objective is missing from the result"
            )
            what = f"{res.status if res else '?'} in {hms(wall)}: {msg}"
        if rec.violations:
            what += f" (infeasible: {'; '.join(rec.violations)})"
        self.say(
            f"trial {rec.number + 1}/{self.budget} {weights_text(rec)} {what} | {self.status(records)}"
        )
