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

Table file (``aero2-replay-table/1``)::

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

    # -- lookup -------------------------------------------------------------------
    @cached_property
    def points(self) -> list[Point]:
        """Each row's reward weights over :data:`records.REWARD_TERMS`."""
        return [weights_point(w, r.alpha) for w, r in zip(self.weights, self.rows, strict=True)]

    @cached_property
    def distinct_points(self) -> list[Point]:
        """The distinct points of the table, ascending by energy, then wear weight."""
        return sorted(set(self.points), key=lambda q: (q[1], q[2]))

    def describe_points(self) -> str:
        """``"21 alpha values"`` for a table on the paper's edge, else ``"66 points of the weight simplex"``."""
        if all(p[2] == 0.0 for p in self.distinct_points):
            return f"{len(self.alphas)} alpha values"
        return f"{len(self.distinct_points)} points of the weight simplex"

    @property
    def alphas(self) -> list[float]:
        """The distinct alpha values of the table, ascending."""
        return sorted({r.alpha for r in self.rows})

    def nearest(self, point: Sequence[float]) -> Point:
        """The table point nearest to ``point`` (ties: smaller energy weight, then wear weight)."""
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
        idx = [i for i, p in enumerate(self.points) if p == q]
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
        idx = self.candidates(q)
        rng = np.random.default_rng([int(seed), zlib.crc32(self.point_key(q).encode())])
        return idx[int(rng.permutation(len(idx))[visit % len(idx)])]

    def front(self, objectives: Sequence[str] | None = None) -> Any:
        """``k x m`` raw objectives: the non-dominated set of the completed rows that have them."""
        from .metrics import pareto_front

        names = tuple(objectives or self.objectives)
        pts = []
        for r in self.rows:
            if r.status == "completed":
                v = [metric_value(r, n) for n in names]
                if all(x is not None for x in v):
                    pts.append(v)
        return pareto_front(np.asarray(pts, dtype=float).reshape(-1, len(names)))

    def draw(self, at: float | Sequence[float], seed: int, key: str) -> int:
        """The row replayed for a trial: nearest point, one of its seeds drawn with ``(seed, key)``."""
        idx = self.candidates(at)
        rng = np.random.default_rng([int(seed), zlib.crc32(key.encode())])
        return idx[int(rng.integers(len(idx)))]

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
    refuses_lineage = (
        "a replay table holds cold one-alpha trainings: a conditioned or warm-started trial "
        "has no row to replay (run it for real, without --replay)"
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
        self._pending: dict[str, Completion] = {}

    def _visit(self, trial_dir: Path, point: Point) -> int:
        """Earlier trials of this sweep (lower folder numbers) at the same table point."""
        a = self.table.nearest(point)
        n = 0
        for d in trial_dir.parent.iterdir():
            if d.name.isdigit() and int(d.name) < int(trial_dir.name):
                if (d / REQUEST_FILE).exists():
                    req = read_request(d / REQUEST_FILE)
                    n += self.table.nearest(weights_point(req.weights, req.alpha)) == a
        return n

    def submit(self, spec: TrialSpec) -> TrialHandle:
        if spec.trial_id in self._pending:
            raise ValueError(f"trial {spec.trial_id} is already running")
        handle = TrialHandle(spec, 0.0, utc_now(), worker="replay")
        req = read_request(spec.trial_dir / REQUEST_FILE)
        if req.conditioning is not None or req.parent is not None:
            raise ReplayTableError(self.table.path or "<table>", self.refuses_lineage)
        point = weights_point(req.weights, req.alpha)
        if self.shared:
            visit = self._visit(Path(spec.trial_dir), point)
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
        res = TrialResult(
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
        body = json.dumps(dump_result(res), allow_nan=False).encode()
        self._pending[spec.trial_id] = Completion(
            handle, "exited", 0, 0.0, files={RESULT_FILE: body}
        )
        return handle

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
