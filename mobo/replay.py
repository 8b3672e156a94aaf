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

The replayed ``result.json`` is the table record's status, objectives and
error, re-labelled with the request's trial id, alpha and seed, and names the
table row it came from under ``extra["replay"]``. Replay is an approximation:
alpha values between table points get a neighbour's result, so a strategy's
fine placement of alpha is worth at most the table's resolution.

Table file (``aero2-replay-table/1``)::

    {"schema": ..., "created_at": ..., "reference_point": [e, p],
     "sources": [{"study": ..., "path": ..., "fmu_sha256": ..., "train": {...}, "env": {...}}],
     "rows": [{"study": <name>, "record": <records.TrialResult as in result.json>}, ...]}
"""

from __future__ import annotations

import hashlib
import json
import zlib
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, TextIO

from records import (
    REQUEST_FILE,
    RESULT_FILE,
    TrialResult,
    dump_result,
    read_json,
    read_request,
    utc_now,
    write_json_atomic,
)

from .config import StudyConfig
from .errors import MoboError
from .executors import Completion, Executor, TrialHandle, TrialSpec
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


@dataclass(frozen=True)
class ReplayTable:
    """Trial records by alpha. ``rows[i]`` came from study ``studies[i]``."""

    rows: tuple[TrialResult, ...]
    studies: tuple[str, ...]
    reference_point: tuple[float, float]
    sources: tuple[dict[str, Any], ...] = ()
    created_at: str = field(default_factory=utc_now)
    path: Path | None = None

    def __post_init__(self) -> None:
        where = self.path or "<replay table>"
        if not self.rows:
            raise ReplayTableError(where, "the table holds no trial record")
        if len(self.studies) != len(self.rows):
            raise ReplayTableError(where, "rows and studies differ in length")
        bad = [r.trial_id for r in self.rows if r.status not in ("completed", "failed")]
        if bad:
            raise ReplayTableError(
                where, f"only final records (completed or failed) belong in a table, not {bad}"
            )

    # -- lookup -------------------------------------------------------------------
    @property
    def alphas(self) -> list[float]:
        """The distinct alpha values of the table, ascending."""
        return sorted({r.alpha for r in self.rows})

    def nearest_alpha(self, alpha: float) -> float:
        """The table alpha nearest to ``alpha`` (halfway: the smaller one)."""
        return min(self.alphas, key=lambda a: (abs(a - alpha), a))

    def candidates(self, alpha: float) -> list[int]:
        """Row indices at the nearest table alpha, ordered by training seed then study."""
        a = self.nearest_alpha(alpha)
        idx = [i for i, r in enumerate(self.rows) if r.alpha == a]
        return sorted(
            idx, key=lambda i: (self.rows[i].seed, self.studies[i], self.rows[i].trial_id)
        )

    def draw_visit(self, alpha: float, seed: int, visit: int) -> int:
        """The row of the ``visit``-th (0-based) visit of ``alpha``'s table alpha, shared draws.

        A permutation of the nearest table alpha's rows seeded by ``(seed,
        table alpha)``; visits beyond the number of rows start it over.
        """
        import numpy as np

        a = self.nearest_alpha(alpha)
        idx = self.candidates(a)
        rng = np.random.default_rng([int(seed), zlib.crc32(f"{a:.12g}".encode())])
        return idx[int(rng.permutation(len(idx))[visit % len(idx)])]

    def front(self) -> Any:
        """``k x 2`` raw objectives: the non-dominated set of the completed rows."""
        from .metrics import pareto_front

        return pareto_front([r.objectives.as_tuple() for r in self.rows if r.objectives])

    def draw(self, alpha: float, seed: int, key: str) -> int:
        """The row replayed for a trial: nearest alpha, one of its seeds drawn with ``(seed, key)``."""
        import numpy as np

        idx = self.candidates(alpha)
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
        """A table of every final trial record of some studies (which must share a reference point)."""
        rows, names, sources, ref = [], [], [], None
        for d in study_dirs:
            study = Study.load(d)
            r = study.reference_point
            if ref is not None and tuple(r) != tuple(ref):
                raise ReplayTableError(
                    d, f"reference point {r} differs from the other studies' {ref}"
                )
            ref = tuple(r)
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
        if ref is None:
            raise ReplayTableError("<no study>", "no study given")
        return cls(tuple(rows), tuple(names), (float(ref[0]), float(ref[1])), tuple(sources))

    def _payload(self) -> dict[str, Any]:
        return {
            "schema": TABLE_SCHEMA,
            "created_at": self.created_at,
            "reference_point": list(self.reference_point),
            "sources": list(self.sources),
            "rows": [
                {"study": s, "record": dump_result(r)}
                for s, r in zip(self.studies, self.rows, strict=True)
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
        ref = data.get("reference_point")
        if not (
            isinstance(ref, list)
            and len(ref) == 2
            and all(isinstance(x, (int, float)) for x in ref)
        ):
            raise ReplayTableError(
                path, f"field 'reference_point' must be two numbers, got {ref!r}"
            )
        rows, names = [], []
        for i, row in enumerate(data.get("rows") or []):
            try:
                rows.append(TrialResult.model_validate(row["record"]))
                names.append(str(row["study"]))
            except (KeyError, TypeError, ValueError) as exc:
                raise ReplayTableError(
                    path, f"row {i}: not a trial record: {str(exc).splitlines()[0]}"
                ) from None
        return cls(
            tuple(rows),
            tuple(names),
            (float(ref[0]), float(ref[1])),
            tuple(data.get("sources") or ()),
            str(data.get("created_at", "")),
            path,
        )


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

    def _visit(self, trial_dir: Path, alpha: float) -> int:
        """Earlier trials of this sweep (lower folder numbers) at the same table alpha."""
        a = self.table.nearest_alpha(alpha)
        n = 0
        for d in trial_dir.parent.iterdir():
            if d.name.isdigit() and int(d.name) < int(trial_dir.name):
                if (d / REQUEST_FILE).exists():
                    n += self.table.nearest_alpha(read_request(d / REQUEST_FILE).alpha) == a
        return n

    def submit(self, spec: TrialSpec) -> TrialHandle:
        if spec.trial_id in self._pending:
            raise ValueError(f"trial {spec.trial_id} is already running")
        handle = TrialHandle(spec, 0.0, utc_now(), worker="replay")
        req = read_request(spec.trial_dir / REQUEST_FILE)
        if self.shared:
            visit = self._visit(Path(spec.trial_dir), req.alpha)
            i = self.table.draw_visit(req.alpha, self.seed, visit)
        else:
            visit, i = None, self.table.draw(req.alpha, self.seed, f"{self.salt}/{req.trial_id}")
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

    ``config`` gives the training and env settings (``strategy``, ``budget``, ``seed`` are set here).
    """
    from .sweep import run_sweep

    if alphas < 2 or seeds < 1:
        raise ReplayTableError(
            root, f"need alphas >= 2 and seeds >= 1, got alphas={alphas}, seeds={seeds}"
        )
    root = Path(root)
    dirs = []
    for s in range(seeds):
        cfg = config.replace(strategy="grid", budget=alphas, seed=s, seed_per_trial=False)
        run_sweep(root / f"seed{s}", cfg, fresh=fresh, executor=executor_factory(cfg), out=out)
        dirs.append(root / f"seed{s}")
    table = ReplayTable.from_studies(dirs)
    table.save(root / TABLE_FILE)
    return ReplayTable.load(root / TABLE_FILE)
