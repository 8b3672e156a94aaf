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

The table file's format: :mod:`mobo.replay_table`.
"""

from __future__ import annotations

import json
from collections.abc import Callable, Sequence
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
)

from .config import StudyConfig
from .executors import Completion, Executor, TrialHandle, TrialSpec
from .objectives import lattice_size, simplex_distance
from .replay_table import (
    TABLE_FILE,
    TABLE_SCHEMA,
    Point,
    ReplayTable,
    ReplayTableError,
    weights_point,
)
from .sweep import run_sweep

__all__ = [
    "TABLE_FILE",
    "TABLE_SCHEMA",
    "ReplayExecutor",
    "ReplayTable",
    "ReplayTableError",
    "build_dense",
]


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
