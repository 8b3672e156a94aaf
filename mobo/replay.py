"""Replay mode: run the strategies many times against a table of real trial records.

A real repeated study (R grid and R MOBO sweeps of real PPO trials) costs
hours. Instead, a *dense table* is trained once: ``S`` grid sweeps of ``A``
alpha values with seeds ``0..S-1`` (e.g. 21 x 3 = 63 real trials, see
:func:`build_dense`), and its trial records are stored in one JSON file
(:class:`ReplayTable`). The sweeps of a repeated study then run through the
regular driver and the real strategies, but with a :class:`ReplayExecutor`
that answers each trial from the table instead of training:

* the trial's alpha is mapped to the **nearest alpha of the table** (a tie,
  alpha exactly halfway, goes to the smaller table alpha);
* among that alpha's records (one per training seed, completed or failed),
  one is **drawn at random**, with a generator seeded by the study seed and
  the trial id, so a replayed sweep is reproducible (also when resumed) and
  sweeps with different seeds draw differently;
* or, with **shared draws** (``ReplayExecutor(shared=True)``, what the
  strategy benchmark uses), the ``k``-th visit of a table alpha within a
  sweep gets the ``k``-th row of a permutation of that alpha's records seeded
  by the sweep seed and the table alpha alone: sweeps of different strategies
  with the same seed that visit a table alpha get the same training seeds in
  the same order, so their differences come only from the alphas they chose.
  Visits are counted over the sweep's earlier trial folders (their
  requests), so a resumed sweep counts the same.

The replayed ``result.json`` is the table record's status, objectives,
actuator metrics and error, re-labelled with the request's trial id, alpha
and seed, and names the table row it came from under ``extra["replay"]``.
Replay is an approximation: alpha values between table points get a
neighbour's result, so a strategy's fine placement of alpha is worth at most
the table's resolution.

**Over the simplex** (studies of ``k > 2`` objectives, or of other reward
terms): a row's point is its request's reward weights over
:data:`records.REWARD_TERMS` (the paper's ``(1 - alpha, alpha, 0)`` for a
row without them), and a trial gets the **nearest table point** in
:func:`mobo.objectives.simplex_distance` (ties: the smaller energy weight,
then the smaller wear weight). On the paper's edge this is the nearest alpha,
exactly as above. :func:`build_dense` trains a simplex lattice x seeds.

**Conditioned runs and their fine-tunes** (a table built from studies of the
``conditioned`` strategy, :meth:`ReplayTable.from_studies`; ``python -m mobo
table``). A conditioned or warm-started trial cannot be answered by the
nearest point: its record is a whole training (fronts at every saved
policy) or the continuation of one. Such *lineage rows* are answered as a
run:

* a conditioned request gets one of the table's conditioned records with the
  same conditioning (resolved, :class:`records.ConditioningConfig`), drawn as
  above with the point ``"conditioned"`` and the visit counted over the
  sweep's earlier conditioned requests (a restart is the next visit);
* a warm-started request gets the table's child **of the record its parent
  trial was answered with** (``extra["replay"]`` of the parent's replayed
  result: the same study and trial), started from the same policy (its
  sha256), at the same weights and with the same training steps. A sweep
  that asks for a fine-tune the table's runs never trained is refused
  (:class:`ReplayTableError`, naming what the table holds), not answered
  with another training.

So a replayed conditioned sweep is one of the table's real runs, trial for
trial, with its fronts, policies' sha256 and lineage. One-alpha requests
never get a lineage row.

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
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from functools import cached_property
from pathlib import Path
from typing import Any, TextIO

import numpy as np

from records import (
    METRICS,
    OBJECTIVE_NAMES,
    REQUEST_FILE,
    RESULT_FILE,
    REWARD_TERMS,
    TrialResult,
    dump_result,
    metric_value,
    read_json,
    read_request,
    utc_now,
    write_json_atomic,
)

from .config import StudyConfig
from .errors import MoboError
from .executors import Completion, Executor, TrialHandle, TrialSpec
from .objectives import lattice_size, simplex_distance
from .study import Study

__all__ = [
    "TABLE_FILE",
    "TABLE_SCHEMA",
    "ReplayExecutor",
    "ReplayTable",
    "ReplayTableError",
    "build_dense",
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
        from .metrics import pareto_front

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


class ReplayExecutor(Executor):
    """Answers trials from a :class:`ReplayTable` instead of running them (see the module docstring).

    Args:
        table: the table.
        seed: seeds the draws over each alpha's seeds (use the study seed).
        workers: trials "running" at once (MOBO asks for this many candidates at a time).
        salt: mixed into each draw's key with the trial id (e.g. the strategy, so a grid and a
            MOBO sweep of the same seed do not draw the same seed for their trial 0000).
        shared: shared draws instead (see the module docstring; ``salt`` is then unused).
    """

    runs_trial_command = False
    #: Set on an instance whose table holds conditioned runs (then ``None``).
    refuses_lineage: str | None = (
        "the replay table holds cold one-alpha trainings only: a conditioned or warm-started "
        "trial has no row to replay (run it for real, without --replay, or replay it from a "
        "table of conditioned runs: python -m mobo table)"
    )

    def __init__(
        self,
        table: ReplayTable,
        seed: int,
        workers: int = 1,
        salt: str = "",
        shared: bool = False,
    ):
        if workers < 1:
            raise ValueError(f"workers must be >= 1, got {workers}")
        self.table, self.seed, self.capacity, self.salt = table, int(seed), workers, salt
        self.shared = bool(shared)
        if table.lineage:
            self.refuses_lineage = None
        self._pending: dict[str, Completion] = {}

    @staticmethod
    def _earlier(trial_dir: Path) -> list[Any]:
        """The requests of this sweep's earlier trials (lower folder numbers)."""
        out = []
        for d in sorted(trial_dir.parent.iterdir()):
            if d.name.isdigit() and int(d.name) < int(trial_dir.name):
                if (d / REQUEST_FILE).exists():
                    out.append(read_request(d / REQUEST_FILE))
        return out

    def _visit(self, trial_dir: Path, point: Point) -> int:
        """Earlier trials of this sweep (lower folder numbers) at the same table point."""
        a = self.table.nearest(point)
        return sum(
            req.conditioning is None
            and req.parent is None
            and self.table.nearest(weights_point(req.weights, req.alpha)) == a
            for req in self._earlier(trial_dir)
        )

    def _pick(self, idx: Sequence[int], key: str, visit: int, trial_id: str) -> int:
        if self.shared:
            return self.table.pick_shared(idx, key, self.seed, visit)
        return self.table.pick_any(idx, self.seed, f"{self.salt}/{key}/{trial_id}")

    def _conditioned_row(self, req: Any, trial_dir: Path) -> tuple[int, int]:
        """The conditioned training replayed for a conditioned request, and its visit."""
        idx = self.table.conditioned_rows(req.conditioning)
        visit = sum(r.conditioning is not None for r in self._earlier(trial_dir))
        return self._pick(idx, "conditioned", visit, req.trial_id), visit

    def _child_row(self, req: Any, trial_dir: Path) -> tuple[int, int]:
        """The fine-tune replayed for a warm-started request: the child of the row its parent
        trial was answered with, from the same policy, at the same weights and steps."""
        where = self.table.path or "<replay table>"
        parent_dir = (trial_dir / req.parent.trial).resolve()
        try:
            parent = read_json(parent_dir / RESULT_FILE)
            src = parent["extra"]["replay"]
            study, trial = str(src["study"]), str(src["trial_id"])
        except (ValueError, KeyError, TypeError):
            raise ReplayTableError(
                where,
                f"trial {req.trial_id} starts from {parent_dir}, which has no replayed result "
                "(extra.replay): a replayed fine-tune needs a replayed parent",
            ) from None
        children = self.table.child_rows(study, trial, req.parent.policy_sha256)
        point = weights_point(req.weights, req.alpha)
        steps = req.train.get("total_timesteps")
        idx = [
            i
            for i in children
            if simplex_distance(self.table.points[i], point) < 1e-9
            and (steps is None or self.table.rows[i].training_steps == int(steps))
        ]
        if not idx:
            held = "; ".join(
                f"trial {self.table.rows[i].trial_id} at weights "
                f"{[round(x, 6) for x in self.table.points[i]]} for "
                f"{self.table.rows[i].training_steps} steps"
                for i in children
            )
            raise ReplayTableError(
                where,
                f"trial {req.trial_id} fine-tunes {study!r} trial {trial}'s policy "
                f"{req.parent.policy} at weights {[round(x, 6) for x in point]} for {steps} "
                f"steps, which that run never trained (from that policy it trained: "
                f"{held or 'nothing'}); a replay answers only the fine-tunes the table's runs "
                "trained (same strategy and budget)",
            )
        visit = sum(
            r.parent is not None
            and r.parent.policy_sha256 == req.parent.policy_sha256
            and simplex_distance(weights_point(r.weights, r.alpha), point) < 1e-9
            for r in self._earlier(trial_dir)
        )
        return self._pick(idx, f"child/{study}/{trial}", visit, req.trial_id), visit

    def submit(self, spec: TrialSpec) -> TrialHandle:
        if spec.trial_id in self._pending:
            raise ValueError(f"trial {spec.trial_id} is already running")
        handle = TrialHandle(spec, 0.0, utc_now(), worker="replay")
        trial_dir = Path(spec.trial_dir)
        req = read_request(trial_dir / REQUEST_FILE)
        lineage = req.conditioning is not None or req.parent is not None
        if lineage and self.refuses_lineage is not None:
            raise ReplayTableError(self.table.path or "<table>", self.refuses_lineage)
        point = weights_point(req.weights, req.alpha)
        if req.conditioning is not None:
            i, visit = self._conditioned_row(req, trial_dir)
        elif req.parent is not None:
            i, visit = self._child_row(req, trial_dir)
        elif self.shared:
            visit = self._visit(trial_dir, point)
            i = self.table.draw_visit(point, self.seed, visit)
        else:
            visit, i = None, self.table.draw(point, self.seed, f"{self.salt}/{req.trial_id}")
        row = self.table.rows[i]
        replay = {
            "table": str(self.table.path) if self.table.path else None,
            "table_sha256": self.table.sha256,
            "study": self.table.studies[i],
            "trial_id": row.trial_id,
            "alpha": row.alpha,
            "seed": row.seed,
            "draws": "shared" if self.shared else "independent",
            "visit": visit,
        }
        if self.table.weights[i] is not None:
            replay["weights"] = dict(self.table.weights[i])
        if lineage:
            res = self._run_record(row, req, handle, replay, trial_dir)
        else:
            res = self._trial_record(row, req, handle, replay)
        body = json.dumps(dump_result(res), allow_nan=False).encode()
        self._pending[spec.trial_id] = Completion(
            handle, "exited", 0, 0.0, files={RESULT_FILE: body}
        )
        return handle

    @staticmethod
    def _run_record(
        row: TrialResult, req: Any, handle: TrialHandle, replay: dict[str, Any], trial_dir: Path
    ) -> TrialResult:
        """A lineage row as this trial's record: the whole training (fronts, policies' sha256,
        conditioning, lineage), relabelled; no files (``artifacts`` empty)."""
        parent = row.parent
        if parent is not None and req.parent is not None:
            parent = parent.model_copy(
                update={
                    "trial": str((trial_dir / req.parent.trial).resolve()),
                    "trial_id": Path(req.parent.trial).name,
                }
            )
        return row.model_copy(
            update={
                "trial_id": req.trial_id,
                "alpha": req.alpha,
                "seed": req.seed,
                "started_at": handle.started_at,
                "finished_at": utc_now(),
                "artifacts": {},
                "parent": parent,
                "extra": {**row.extra, "replay": replay},
            }
        )

    @staticmethod
    def _trial_record(
        row: TrialResult, req: Any, handle: TrialHandle, replay: dict[str, Any]
    ) -> TrialResult:
        """A one-alpha row as this trial's record: objectives, metrics and error, relabelled."""
        return TrialResult(
            trial_id=req.trial_id,
            status=row.status,
            alpha=req.alpha,
            seed=req.seed,
            objectives=row.objectives,
            training_steps=row.training_steps,
            train_seconds=row.train_seconds,
            eval_seconds=row.eval_seconds,
            wall_seconds=row.wall_seconds,
            started_at=handle.started_at,
            finished_at=utc_now(),
            fmu_sha256=row.fmu_sha256,
            versions=row.versions,
            error=row.error,
            extra={"replay": replay},
            schema=row.schema_,  # the row's version: its power_w means what it meant
            power_definition=row.power_definition,
            actuator=row.actuator,
        )

    def running(self) -> list[TrialHandle]:
        return [c.handle for c in self._pending.values()]

    def wait(self, timeout: float | None = None) -> list[Completion]:
        done, self._pending = list(self._pending.values()), {}
        return done

    def shutdown(self, cancel: bool = True) -> None:
        self._pending.clear()


def build_dense(
    root: str | Path,
    config: StudyConfig,
    alphas: int = 21,
    seeds: int = 3,
    *,
    executor_factory: Callable[[StudyConfig], Executor | None] = lambda c: None,
    fresh: bool = False,
    out: TextIO | None = None,
) -> ReplayTable:
    """Train the dense table: ``seeds`` grid sweeps of ``alphas`` values (``root/seed<k>``), then
    write ``root/replay_table.json``. Resumable like any sweep (run it again after a kill).

    ``config`` gives the training and env settings and the objectives; its ``seed`` is the
    first training seed (seeds ``config.seed`` .. ``config.seed + seeds - 1``, one sweep each;
    ``strategy`` and ``budget`` are set here). With ``k > 2`` objectives each sweep is the
    simplex lattice with ``alphas`` points per edge (21 and 3 objectives: 231 trials).
    """
    from .sweep import run_sweep

    if alphas < 2 or seeds < 1:
        raise ReplayTableError(
            root, f"need alphas >= 2 and seeds >= 1, got alphas={alphas}, seeds={seeds}"
        )
    root = Path(root)
    dirs = []
    k = len(config.objectives)
    grid = (
        {"budget": alphas} if k == 2 else {"budget": lattice_size(k, alphas), "grid_points": alphas}
    )
    for s in range(config.seed, config.seed + seeds):
        cfg = config.replace(strategy="grid", seed=s, seed_per_trial=False, **grid)
        run_sweep(root / f"seed{s}", cfg, fresh=fresh, executor=executor_factory(cfg), out=out)
        dirs.append(root / f"seed{s}")
    table = ReplayTable.from_studies(dirs)
    table.save(root / TABLE_FILE)
    return ReplayTable.load(root / TABLE_FILE)
