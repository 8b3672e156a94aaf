"""The replay table: real trial records by reward weights, stored in one JSON file.

:class:`ReplayTable` holds the final trial records of some studies (a dense grid table,
:func:`mobo.replay.build_dense`, or conditioned runs and their fine-tunes) and answers which
row a trial at given weights gets (:mod:`mobo.replay`, whose :class:`~mobo.replay.ReplayExecutor`
replays sweeps from it); :mod:`mobo.normalization` reads its front as a reference front.

Table file (``aero2-replay-table/1``; ``.json.gz``: the same, gzip-compressed)::

    {"schema": ..., "created_at": ..., "reference_point": [e, p],
     "objectives": ["tracking_error_deg", "power_w"],   # what reference_point is over
     "sources": [{"study": ..., "path": ..., "fmu_sha256": ..., "train": {...}, "env": {...}}],
     "rows": [{"study": <name>, "record": <records.TrialResult as in result.json>,
               "weights": {"tracking": ..., "energy": ..., "wear": ...}}, ...]}

``objectives`` (default the paper's two) and a row's ``weights`` (default
``(1 - alpha, alpha, 0)``; written when its request had them) may be absent.
"""

from __future__ import annotations

import hashlib
import json
import zlib
from collections.abc import Sequence
from dataclasses import dataclass, field
from functools import cached_property
from pathlib import Path
from typing import Any

import numpy as np

from records import (
    METRICS,
    OBJECTIVE_NAMES,
    REWARD_TERMS,
    TrialResult,
    dump_result,
    metric_value,
    read_json,
    utc_now,
    write_json_atomic,
)

from .errors import MoboError
from .metrics import pareto_front
from .objectives import simplex_distance
from .study import Study

__all__ = [
    "TABLE_FILE",
    "TABLE_SCHEMA",
    "Point",
    "ReplayTable",
    "ReplayTableError",
    "weights_point",
]

TABLE_SCHEMA = "aero2-replay-table/1"
TABLE_FILE = "replay_table.json"


class ReplayTableError(MoboError):
    """A replay table is missing, malformed, or cannot be built. ``path`` names the file or study."""

    def __init__(self, path: str | Path, message: str):
        self.path = Path(path)
        super().__init__(f"{self.path}: {message}")


Point = tuple[float, ...]


def weights_point(weights: dict[str, float] | None, alpha: float) -> Point:
    """Reward weights as a point over :data:`records.REWARD_TERMS` (``None``: ``(1 - alpha, alpha, 0)``)."""
    if weights is None:
        return (1.0 - alpha, alpha, 0.0)
    return tuple(float(weights.get(t, 0.0)) for t in REWARD_TERMS)


@dataclass(frozen=True)
class ReplayTable:
    """Trial records by weights. ``rows[i]`` came from study ``studies[i]`` with reward weights
    ``weights[i]`` (``None``: the paper's ``(1 - alpha, alpha, 0)``)."""

    rows: tuple[TrialResult, ...]
    studies: tuple[str, ...]
    reference_point: tuple[float, ...]
    sources: tuple[dict[str, Any], ...] = ()
    created_at: str = field(default_factory=utc_now)
    path: Path | None = None
    weights: tuple[dict[str, float] | None, ...] | None = None
    objectives: tuple[str, ...] = OBJECTIVE_NAMES

    def __post_init__(self) -> None:
        where = self.path or "<replay table>"
        if not self.rows:
            raise ReplayTableError(where, "the table holds no trial record")
        if len(self.studies) != len(self.rows):
            raise ReplayTableError(where, "rows and studies differ in length")
        if self.weights is None:
            object.__setattr__(self, "weights", (None,) * len(self.rows))
        if len(self.weights) != len(self.rows):
            raise ReplayTableError(where, "rows and weights differ in length")
        if len(self.reference_point) != len(self.objectives):
            raise ReplayTableError(
                where,
                f"reference_point has {len(self.reference_point)} values for the "
                f"objectives {list(self.objectives)}",
            )
        bad = [r.trial_id for r in self.rows if r.status not in ("completed", "failed")]
        if bad:
            raise ReplayTableError(
                where, f"only final records (completed or failed) belong in a table, not {bad}"
            )

        if self.lineage:
            seen: dict[tuple[str, str], int] = {}
            for i, (s, r) in enumerate(zip(self.studies, self.rows, strict=True)):
                if (s, r.trial_id) in seen:
                    raise ReplayTableError(
                        where,
                        f"rows {seen[s, r.trial_id]} and {i} are both trial {r.trial_id} of a "
                        f"study named {s!r}: a fine-tune is found by its parent's study and "
                        "trial, so the studies of a table with conditioned runs need distinct names",
                    )
                seen[s, r.trial_id] = i

    # -- lookup -------------------------------------------------------------------
    @cached_property
    def lineage(self) -> tuple[int, ...]:
        """Rows of conditioned trainings and warm-started trials (answered as runs)."""
        return tuple(
            i for i, r in enumerate(self.rows) if r.conditioning is not None or r.parent is not None
        )

    @cached_property
    def points(self) -> list[Point]:
        """Each row's reward weights over :data:`records.REWARD_TERMS`."""
        return [weights_point(w, r.alpha) for w, r in zip(self.weights, self.rows, strict=True)]

    @cached_property
    def _plain(self) -> tuple[int, ...]:
        lineage = set(self.lineage)
        return tuple(i for i in range(len(self.rows)) if i not in lineage)

    @cached_property
    def distinct_points(self) -> list[Point]:
        """The distinct points of the table's one-alpha (cold, unconditioned) rows, ascending by
        energy, then wear weight."""
        return sorted({self.points[i] for i in self._plain}, key=lambda q: (q[1], q[2]))

    def describe_points(self) -> str:
        """``"21 alpha values"`` for a table on the paper's edge, else ``"66 points of the weight
        simplex"``; ``"30 conditioned trainings and 30 fine-tunes"`` for conditioned runs."""
        parts = []
        if self._plain:
            if all(p[2] == 0.0 for p in self.distinct_points):
                parts.append(f"{len(self.alphas)} alpha values")
            else:
                parts.append(f"{len(self.distinct_points)} points of the weight simplex")
        if self.lineage:
            n = sum(self.rows[i].conditioning is not None for i in self.lineage)
            m = len(self.lineage) - n
            parts.append(
                f"{n} conditioned training{'s' * (n != 1)} and {m} fine-tune{'s' * (m != 1)}"
            )
        return " and ".join(parts)

    @property
    def alphas(self) -> list[float]:
        """The distinct alpha values of the table's one-alpha rows, ascending."""
        return sorted({self.rows[i].alpha for i in self._plain})

    def nearest(self, point: Sequence[float]) -> Point:
        """The table point nearest to ``point`` (ties: smaller energy weight, then wear weight).

        Raises:
            ReplayTableError: the table holds no one-alpha row (conditioned runs only).
        """
        if not self.distinct_points:
            raise ReplayTableError(
                self.path or "<replay table>",
                "the table holds conditioned runs only: a cold one-alpha trial has no row to "
                "replay (replay it from a dense table, python -m mobo dense)",
            )
        q = tuple(map(float, point))
        return min(self.distinct_points, key=lambda t: (simplex_distance(t, q), t[1], t[2]))

    def nearest_alpha(self, alpha: float) -> float:
        """The alpha of the table point nearest to ``(1 - alpha, alpha, 0)`` (halfway: the smaller)."""
        return self.nearest((1.0 - alpha, alpha, 0.0))[1]

    def _point(self, at: float | Sequence[float]) -> Point:
        return (1.0 - at, at, 0.0) if isinstance(at, (int, float)) else tuple(map(float, at))

    def candidates(self, at: float | Sequence[float]) -> list[int]:
        """Row indices at the nearest table point (``at``: an alpha or reward weights over
        :data:`records.REWARD_TERMS`), ordered by training seed then study."""
        q = self.nearest(self._point(at))
        idx = [i for i in self._plain if self.points[i] == q]
        return sorted(
            idx, key=lambda i: (self.rows[i].seed, self.studies[i], self.rows[i].trial_id)
        )

    @staticmethod
    def point_key(point: Point) -> str:
        """Seeds a point's shared draws: its alpha (``"%.12g"``), then ``/wear`` off the paper's edge."""
        key = f"{point[1]:.12g}"
        return key if point[2] == 0.0 else f"{key}/{point[2]:.12g}"

    def draw_visit(self, at: float | Sequence[float], seed: int, visit: int) -> int:
        """The row of the ``visit``-th (0-based) visit of ``at``'s table point, shared draws.

        A permutation of the nearest table point's rows seeded by ``(seed,
        table point)``; visits beyond the number of rows start it over.
        """
        q = self.nearest(self._point(at))
        return self.pick_shared(self.candidates(q), self.point_key(q), seed, visit)

    @staticmethod
    def pick_shared(idx: Sequence[int], key: str, seed: int, visit: int) -> int:
        """Row ``visit`` (0-based; past the end it starts over) of a permutation of the rows
        ``idx`` seeded by ``(seed, key)``: the shared draws."""
        rng = np.random.default_rng([int(seed), zlib.crc32(key.encode())])
        return idx[int(rng.permutation(len(idx))[visit % len(idx)])]

    @staticmethod
    def pick_any(idx: Sequence[int], seed: int, key: str) -> int:
        """One of the rows ``idx``, drawn with a generator seeded by ``(seed, key)``."""
        rng = np.random.default_rng([int(seed), zlib.crc32(key.encode())])
        return idx[int(rng.integers(len(idx)))]

    def conditioned_rows(self, conditioning: dict[str, Any]) -> list[int]:
        """The conditioned trainings trained with ``conditioning`` (a request's, resolved), by
        training seed, study and trial.

        Raises:
            ReplayTableError: none (naming the conditionings the table holds).
        """
        from records import ConditioningConfig

        want = ConditioningConfig.from_dict(conditioning).to_dict()
        have = [i for i in self.lineage if self.rows[i].conditioning is not None]
        idx = [
            i
            for i in have
            if ConditioningConfig.from_dict(self.rows[i].conditioning).to_dict() == want
        ]
        if not idx:
            held = sorted({json.dumps(self.rows[i].conditioning, sort_keys=True) for i in have})
            raise ReplayTableError(
                self.path or "<replay table>",
                f"no conditioned training with the conditioning {json.dumps(want, sort_keys=True)}"
                f" to replay; the table holds {'; '.join(held) or 'none'}",
            )
        return sorted(
            idx, key=lambda i: (self.rows[i].seed, self.studies[i], self.rows[i].trial_id)
        )

    def child_rows(self, study: str, trial_id: str, policy_sha256: str) -> list[int]:
        """The warm-started rows whose parent is trial ``trial_id`` of study ``study`` and its
        policy ``policy_sha256``, in trial order."""
        idx = [
            i
            for i in self.lineage
            if (p := self.rows[i].parent) is not None
            and self.studies[i] == study
            and p.trial_id == trial_id
            and p.policy_sha256 == policy_sha256
        ]
        return sorted(idx, key=lambda i: self.rows[i].trial_id)

    def front(self, objectives: Sequence[str] | None = None) -> Any:
        """``k x m`` raw objectives: the non-dominated set of the completed rows that have them
        (of a conditioned training: every point of its fronts, as its study counts them)."""
        names = tuple(objectives or self.objectives)
        pts = []
        for r in self.rows:
            if r.status != "completed":
                continue
            if r.conditioning is not None and r.front is not None:
                holders: list[Any] = [p for f in (*r.checkpoint_fronts, r.front) for p in f.points]
            else:
                holders = [r]
            for h in holders:
                v = [metric_value(h, n) for n in names]
                if all(x is not None for x in v):
                    pts.append(v)
        return pareto_front(np.asarray(pts, dtype=float).reshape(-1, len(names)))

    def draw(self, at: float | Sequence[float], seed: int, key: str) -> int:
        """The row replayed for a trial: nearest point, one of its seeds drawn with ``(seed, key)``."""
        return self.pick_any(self.candidates(at), seed, key)

    @property
    def sha256(self) -> str:
        """Hash of the table's content (rows and reference point): names the table in reports."""
        return hashlib.sha256(
            json.dumps(self._payload()["rows"], sort_keys=True).encode()
        ).hexdigest()

    # -- files --------------------------------------------------------------------
    @classmethod
    def from_studies(cls, study_dirs: Sequence[str | Path]) -> ReplayTable:
        """A table of every final trial record of some studies (which must share a reference
        point and objectives), each row with its request's reward weights."""
        rows, names, sources, ref, weights, objectives = [], [], [], None, [], None
        for d in study_dirs:
            study = Study.load(d)
            r = study.reference_point
            if ref is not None and (tuple(r), study.objective_names) != (ref, objectives):
                raise ReplayTableError(
                    d,
                    f"reference point {r} over {list(study.objective_names)} differs from the "
                    f"other studies' {ref} over {list(objectives or ())}",
                )
            ref, objectives = tuple(r), study.objective_names
            cfg = study.meta.get("config", {})
            sources.append(
                {
                    "study": study.name,
                    "path": str(Path(d)),
                    "fmu_sha256": study.meta.get("fmu_sha256"),
                    "train": cfg.get("train", {}),
                    "env": cfg.get("env", {}),
                    "trial_command": cfg.get("trial_command"),
                }
            )
            for rec in study.records():
                if rec.final:
                    rows.append(rec.result)
                    names.append(study.name)
                    weights.append(rec.request.weights)
        if ref is None or objectives is None:
            raise ReplayTableError("<no study>", "no study given")
        return cls(
            tuple(rows),
            tuple(names),
            tuple(map(float, ref)),
            tuple(sources),
            weights=tuple(weights),
            objectives=objectives,
        )

    def _payload(self) -> dict[str, Any]:
        return {
            "schema": TABLE_SCHEMA,
            "created_at": self.created_at,
            "reference_point": list(self.reference_point),
            "objectives": list(self.objectives),
            "sources": list(self.sources),
            "rows": [
                {"study": s, "record": dump_result(r)} | ({"weights": w} if w is not None else {})
                for s, r, w in zip(self.studies, self.rows, self.weights, strict=True)
            ],
        }

    def save(self, path: str | Path) -> Path:
        """Write the table atomically (JSON)."""
        write_json_atomic(path, self._payload())
        return Path(path)

    @classmethod
    def load(cls, path: str | Path) -> ReplayTable:
        """Read and validate a table file."""
        path = Path(path)
        try:
            data = read_json(path)
        except ValueError as exc:  # RecordError: missing or not JSON
            raise ReplayTableError(path, str(exc).split(": ", 1)[-1]) from None
        if not isinstance(data, dict) or data.get("schema") != TABLE_SCHEMA:
            raise ReplayTableError(path, f"not a replay table (schema must be {TABLE_SCHEMA!r})")
        objectives = data.get("objectives") or list(OBJECTIVE_NAMES)
        if not (isinstance(objectives, list) and all(n in METRICS for n in objectives)):
            raise ReplayTableError(
                path, f"field 'objectives' must name metrics of records.METRICS, got {objectives!r}"
            )
        ref = data.get("reference_point")
        if not (
            isinstance(ref, list)
            and len(ref) == len(objectives)
            and all(isinstance(x, (int, float)) for x in ref)
        ):
            raise ReplayTableError(
                path,
                f"field 'reference_point' must be {len(objectives)} numbers (one per objective), "
                f"got {ref!r}",
            )
        rows, names, weights = [], [], []
        for i, row in enumerate(data.get("rows") or []):
            try:
                rows.append(TrialResult.model_validate(row["record"]))
                names.append(str(row["study"]))
                weights.append(_row_weights(row.get("weights")))
            except (KeyError, TypeError, ValueError) as exc:
                raise ReplayTableError(
                    path, f"row {i}: not a trial record: {str(exc).splitlines()[0]}"
                ) from None
        return cls(
            tuple(rows),
            tuple(names),
            tuple(map(float, ref)),
            tuple(data.get("sources") or ()),
            str(data.get("created_at", "")),
            path,
            weights=tuple(weights),
            objectives=tuple(objectives),
        )


def _row_weights(w: Any) -> dict[str, float] | None:
    """A row's ``weights``: ``None``, or numbers >= 0 over :data:`records.REWARD_TERMS` summing to 1."""
    if w is None:
        return None
    if not isinstance(w, dict) or not set(w) <= set(REWARD_TERMS):
        raise ValueError(f"weights must be an object over {', '.join(REWARD_TERMS)}, got {w!r}")
    if any(isinstance(x, bool) or not isinstance(x, (int, float)) or x < 0 for x in w.values()):
        raise ValueError(f"weights must be numbers >= 0, got {w!r}")
    if abs(sum(w.values()) - 1.0) > 1e-9:
        raise ValueError(f"weights must sum to 1, got {w!r}")
    return {t: float(x) for t, x in w.items()}
