"""The sweep driver: suggest alpha, write requests, run trials, read results, resume.

:func:`run_sweep` runs one study to its budget. It is a loop over the trial
records on disk, so it can be killed at any moment and run again:

1. pending trials (a request without a final result: the sweep died, the
   trial was interrupted, or its worker was lost) are re-run first, in the
   same folder with the same request;
2. free workers get new trials from the strategy until the folders number
   ``budget``;
3. each ended trial is finalized: its ``result.json`` is read and checked;
   a trial that crashed without one, timed out, or wrote an invalid one gets
   a ``failed`` result written by the sweep (its error says why).

Budget: ``budget`` trials with a final record, completed *or failed* (a
failed trial cost its compute, as a failed grid point does). Interrupted and
lost trials are re-run and not counted; a trial lost more than
``max_lost_retries`` times is recorded failed.
"""

from __future__ import annotations

import copy
import os
import signal
import sys
import time
from collections import Counter
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Any, TextIO

from records import (
    RESULT_FILE,
    RecordError,
    TrialError,
    TrialRequest,
    TrialResult,
    check_result_for,
    keep_aside,
    package_versions,
    read_request,
    read_result,
    utc_now,
    write_result,
)

from .config import StudyConfig
from .cost import requested_steps, study_objectives
from .errors import StudyConfigError, SweepError, SweepInterrupted
from .executors import Completion, Executor, LocalExecutor, TrialSpec, materialize_files
from .metrics import hypervolume
from .objectives import objective_specs, request_weights
from .parents import nearest_parent
from .plant import check_plant, resolve_fmu, resolve_variable_map
from .records_view import load_study_data
from .reference import derive_reference_point
from .strategies import Suggestion, make_strategy
from .study import LOG_FILE, STUDY_SCHEMA, Study, TrialRecord
from .summary import summary_rows, write_summary_csv
from .text import Progress, hms

__all__ = [
    "SweepSummary",
    "check_executor",
    "materialize_files",
    "request_fields",
    "run_sweep",
    "study_meta",
]


@dataclass(frozen=True)
class SweepSummary:
    """What a finished sweep reports."""

    study: Path
    completed: int
    failed: int
    hypervolume: float
    wall_seconds: float
    trial_seconds: float  # sum of the trials' own wall times in this run
    first_failure: str | None = (
        None  # "trial 0000: <error type>: <first line>" of the first failed trial
    )
    infeasible: int = 0
    """Completed trials that violate a constraint or lack a constrained metric (in ``completed``)."""

    @property
    def all_failed(self) -> bool:
        """No trial completed and at least one failed."""
        return self.completed == 0 and self.failed > 0


def _versions() -> dict[str, str]:
    return package_versions(("aero2-mobo-rl", "ax-platform", "botorch", "torch", "numpy"))


def study_meta(
    config: StudyConfig,
    name: str,
    reference: dict[str, Any],
    fmu: str,
    fmu_sha256: str,
    variable_map: str | None = None,
    variable_map_sha256: str | None = None,
) -> dict[str, Any]:
    """What ``study.json`` holds for a new study (the identity includes both sha256)."""
    identity = {
        **config.identity(),
        "fmu_sha256": fmu_sha256,
        "variable_map_sha256": variable_map_sha256,
    }
    return {
        "schema": STUDY_SCHEMA,
        "name": name,
        "created_at": utc_now(),
        "strategy": config.strategy,
        "budget": config.budget,
        "budget_counts": "trials with a final record (completed or failed); interrupted/lost trials are re-run",
        "seed": config.seed,
        "objectives": objective_specs(config.objectives),
        "reference_point": reference,
        "fmu": fmu,
        "fmu_sha256": fmu_sha256,
        "variable_map": variable_map,
        "variable_map_sha256": variable_map_sha256,
        "config": config.to_dict(),
        "identity": identity,
        "versions": _versions(),
    }


@contextmanager
def _signals_raise() -> Iterator[None]:
    """Turn SIGTERM / SIGINT / SIGHUP into :class:`SweepInterrupted` (once)."""
    fired: list[int] = []

    def handler(signum: int, frame: object) -> None:
        if not fired:
            fired.append(signum)
            raise SweepInterrupted(signum)

    sigs = [signal.SIGTERM, signal.SIGINT, signal.SIGHUP]
    old = {s: signal.signal(s, handler) for s in sigs}
    try:
        yield
    finally:
        for s, h in old.items():
            signal.signal(s, h)


def _failed(req: TrialRequest, kind: str, message: str, c: Completion | None) -> TrialResult:
    return TrialResult(
        trial_id=req.trial_id,
        status="failed",
        alpha=req.alpha,
        seed=req.seed,
        wall_seconds=c.wall_seconds if c else 0.0,
        started_at=c.handle.started_at if c else None,
        finished_at=utc_now(),
        fmu_sha256=req.fmu_sha256,
        variable_map=req.variable_map,
        variable_map_sha256=req.variable_map_sha256,
        error=TrialError(type=kind, message=message),
        extra={"written_by": "mobo.sweep"},
    )


def _log_tail(trial_dir: Path, n: int = 15) -> str:
    try:
        lines = (trial_dir / LOG_FILE).read_text(errors="replace").splitlines()
    except OSError:
        return ""
    return "\n".join(lines[-n:])


def request_fields(
    config: StudyConfig, number: int, s: Suggestion, records: list[TrialRecord]
) -> tuple[dict[str, Any], dict[str, Any]]:
    """The fields of trial ``number``'s request that the strategy and the config decide
    (``alpha``, ``weights``, ``seed``, ``train``, ``env`` and the suggestion's own, such as
    ``conditioning`` or ``parent``): the study's tables, then the suggestion's fields, then
    (``warm_start = "nearest"``) the nearest completed trial as its parent; and what
    ``suggestion.json`` records of that parent (empty without one)."""
    alpha, weights = request_weights(config.objectives, s.point, config.plant)
    fields = {k: copy.deepcopy(v) for k, v in s.request.items()}
    described: dict[str, Any] = {}
    if config.warm_start == "nearest" and "parent" not in fields:
        parent = nearest_parent(records, alpha)
        if parent is not None:
            fields.update(parent.request_fields(config.warm_start_timesteps))
            described = parent.describe()
    fields["train"] = {**config.train, **fields.pop("train", {})}
    fields["env"] = {**config.env, **fields.pop("env", {})}
    fields["seed"] = fields.pop("seed", config.trial_seed(number))  # a re-seeded trial's own
    return {"alpha": alpha, "weights": weights, **fields}, described


class _Driver:
    def __init__(
        self,
        study: Study,
        config: StudyConfig,
        executor: Executor,
        out: TextIO | None,
        fmu: str,
        variable_map_sha256: str,
    ):
        self.study, self.config, self.executor = study, config, executor
        # resolved now (same sha256 as the study's, checked by identity); the folder may have moved
        self.fmu, self.variable_map_sha256 = fmu, variable_map_sha256
        self.strategy = make_strategy(config, study.reference_point, study.path)
        self.progress = Progress(study, config, out)
        self.retries: Counter[str] = Counter()
        self.trial_seconds = 0.0
        self.steps_spent = False  # budget_steps leaves no room for the next suggested trial

    def _submit(self, rec: TrialRecord, records: list[TrialRecord], rerun: bool) -> None:
        if rec.result_error is not None and (rec.path / RESULT_FILE).exists():
            # unreadable, or another request's: never trained over without a word
            kept = keep_aside(rec.path / RESULT_FILE, "corrupt")
            print(
                f"{self.progress.tag} warning: trial {rec.number + 1} ({rec.trial_id}): "
                f"{rec.result_error}; kept it as {kept.name}, running the trial again",
                file=self.progress.out or sys.stderr,
                flush=True,
            )
        elif (rec.path / RESULT_FILE).exists():  # interrupted: keep it beside, run again
            n = len(list(rec.path.glob(f"{RESULT_FILE}.attempt*")))
            os.replace(rec.path / RESULT_FILE, rec.path / f"{RESULT_FILE}.attempt{n}")
        spec = TrialSpec(
            rec.trial_id,
            rec.path.resolve(),
            tuple(self.config.trial_command),
            self.config.trial_timeout_s,
        )
        self.executor.submit(spec)
        self._note_trials()
        self.progress.started(rec, records, rerun)

    def _note_trials(self) -> None:
        self.study.note_trials(
            {h.spec.trial_id: h.pid for h in self.executor.running() if h.pid is not None}
        )

    def step(self) -> bool:
        """Fill free workers, wait for ended trials; ``False`` when the study is done."""
        records = self.study.records()
        running = {h.spec.trial_id for h in self.executor.running()}
        waiting = [r for r in records if not r.final and r.trial_id not in running]
        for rec in waiting[: self.executor.free]:
            self._submit(rec, records, rerun=True)
            running.add(rec.trial_id)
        room = 0 if self.steps_spent else self.config.budget - len(records)
        suggested = 0
        if self.executor.free > 0 and room > 0 and all(r.trial_id in running for r in waiting):
            for s in self.strategy.suggest(records, min(self.executor.free, room)):
                number = len(records)
                req, parent = self._request(number, s, records)
                if not self._fits(req, records):
                    break
                suggested += 1
                extra = {"generator": s.generator, **s.extra, **parent}
                rec = self.study.new_trial(number, req, extra)
                records.append(rec)
                self._submit(rec, records, rerun=False)
        if (
            suggested
            and self.executor.free > 0
            and len(records) < self.config.budget
            and not self.steps_spent
        ):
            return True  # Ax may give fewer candidates than asked (e.g. at the Sobol -> BO switch): ask again
        if not self.executor.running():
            if all(r.final for r in records) and (
                len(records) >= self.config.budget
                or self.steps_spent
                or self.strategy.finished(records)
            ):
                return False
            raise SweepError(
                f"{self.study.path}: the strategy suggested no trial and none is running"
            )
        ended = self.executor.wait(timeout=60.0)
        for c in ended:
            self._finish(c)
        if ended:
            self._note_trials()
        if not ended:
            now = time.monotonic()
            busy = ", ".join(
                f"{h.spec.trial_id} for {hms(now - h.started)}" for h in self.executor.running()
            )
            self.progress.say(f"running: {busy} | {self.progress.status(records)}")
        return True

    def _request(
        self, number: int, s: Suggestion, records: list[TrialRecord]
    ) -> tuple[TrialRequest, dict[str, Any]]:
        """Trial ``number``'s request (:func:`request_fields`), and what ``suggestion.json``
        records of its ``warm_start`` parent."""
        fields, described = request_fields(self.config, number, s, records)
        return TrialRequest(
            trial_id=f"{number:04d}",
            fmu=self.fmu,
            fmu_sha256=self.study.meta["fmu_sha256"],
            variable_map=self.config.variable_map,
            variable_map_sha256=self.variable_map_sha256,
            study=self.study.name,
            plant=self.config.plant,  # None: a v1 request, the pitch plant
            **fields,
        ), described

    def _fits(self, req: TrialRequest, records: list[TrialRecord]) -> bool:
        """Whether ``req`` fits ``budget_steps`` beside every trial so far (by requested steps)."""
        limit = self.config.budget_steps
        if limit is None:
            return True
        spent = sum(requested_steps(r.request) for r in records)
        if spent + requested_steps(req) <= limit:
            return True
        if not records:
            raise StudyConfigError(
                "budget_steps",
                f"{limit} env steps do not cover the first trial's {requested_steps(req)}",
                self.config.source,
            )
        self.steps_spent = True
        self.progress.say(
            f"budget_steps: {spent} of {limit} env steps requested; the next trial's "
            f"{requested_steps(req)} do not fit: no more trials"
        )
        return False

    def _finish(self, c: Completion) -> None:
        d = c.spec.trial_dir
        if c.files is not None:
            materialize_files(d, c.files)
        req = read_request(d)
        number = int(d.name)
        self.trial_seconds += c.wall_seconds
        result: TrialResult | None = None
        if (d / RESULT_FILE).exists():
            try:
                result = read_result(d)
                check_result_for(req, result, d / RESULT_FILE)
            except RecordError as exc:
                os.replace(d / RESULT_FILE, d / f"{RESULT_FILE}.invalid")
                result = _failed(req, "InvalidResult", f"{exc} (kept as {RESULT_FILE}.invalid)", c)
                write_result(d, result)
        # The record is the truth: a trial whose process died after writing a
        # completed result (e.g. a crash at interpreter exit) is not re-run.
        completed = result is not None and result.status == "completed"
        retry = (c.outcome == "lost" and not completed) or (
            result is not None and result.status == "interrupted"
        )
        if retry:
            self.retries[req.trial_id] += 1
            why = c.message or "trial reported interrupted"
            if self.retries[req.trial_id] <= self.config.max_lost_retries:
                self.progress.say(f"trial {number + 1} ({req.trial_id}) {why}: re-running it")
                return
            if result is not None:
                os.replace(d / RESULT_FILE, d / f"{RESULT_FILE}.interrupted-last")
            result = _failed(req, "TrialLost", f"{why}, {self.retries[req.trial_id]} times", c)
            write_result(d, result)
        elif c.outcome == "timeout" and (result is None or result.status != "completed"):
            result = _failed(
                req, "TrialTimeout", f"trial ran longer than {c.spec.timeout_s} s and was killed", c
            )
            write_result(d, result)
        elif result is None:
            tail = _log_tail(d)
            msg = f"trial command exited with code {c.returncode} without writing {RESULT_FILE}"
            result = _failed(
                req, "TrialCommandError", msg + (f"; end of {LOG_FILE}:\n{tail}" if tail else ""), c
            )
            write_result(d, result)
        records = self.study.records()
        self.progress.finished(records[number], records, c.wall_seconds)


def check_executor(config: StudyConfig, executor: Executor | None) -> None:
    """Refuse a study whose trials the executor cannot run (warm starts, conditioned trials).

    Raises:
        StudyConfigError: naming ``warm_start`` or ``strategy`` and the executor's reason.
    """
    why = getattr(executor, "refuses_lineage", None)
    if why is None:
        return
    if config.warm_start != "none":
        raise StudyConfigError("warm_start", why, config.source)
    if config.settings.lineage:
        raise StudyConfigError("strategy", why, config.source)


def run_sweep(
    study_dir: str | Path,
    config: StudyConfig,
    *,
    fresh: bool = False,
    executor: Executor | None = None,
    out: TextIO | None = sys.stderr,
) -> SweepSummary:
    """Run (or resume) the study in ``study_dir`` until ``config.budget`` trials are final.

    Raises:
        StudyMismatchError: the study exists with another config (use ``fresh``).
        StudyLockedError: another sweep runs the study.
        SweepInterrupted: SIGTERM / SIGINT / SIGHUP; trials were stopped and stay pending.
    """
    t0 = time.monotonic()
    check_executor(config, executor)
    study_dir = Path(os.path.abspath(study_dir))  # "." gets its folder's name
    fmu, sha = resolve_fmu(config)
    vmap, vmap_sha = resolve_variable_map(config, fmu)
    if executor is None or executor.runs_trial_command:
        check_plant(config, fmu)
    if config.reference_point is not None:
        reference = {
            **{n: float(v) for n, v in zip(config.objectives, config.reference_point, strict=True)},
            "source": "config",
        }
    else:
        from twin.errors import TwinError

        try:
            reference = derive_reference_point(
                config.reference_margin,
                config.env,
                config.objectives,
                fmu=fmu,
                variable_map=config.variable_map,
                plant=config.plant,
            )
        except TwinError as exc:
            raise StudyConfigError(
                "fmu",
                f"the reference point is derived from the zero-action validation episode of the "
                f"plant, which does not run: {exc} (or give reference_point)",
                config.source,
            ) from exc
    meta = study_meta(config, study_dir.name, reference, fmu, sha, vmap, vmap_sha)
    study = Study.create_or_resume(study_dir, meta, fresh=fresh)
    if executor is None:
        executor = LocalExecutor(
            config.workers, inherit_fds=(study.lock_fd,) if study.lock_fd is not None else ()
        )
    try:
        driver = _Driver(study, config, executor, out, fmu, vmap_sha)
        with _signals_raise():
            while driver.step():
                pass
        records = study.records()
        pts = [r.objectives for r in records if r.objectives is not None]
        feasible = study_objectives([r for r in records if r.objectives is not None and r.feasible])
        failed = [r for r in records if r.final and not r.completed]
        infeasible = [r for r in records if r.completed and r.violations]
        first = None
        if failed and failed[0].result is not None and failed[0].result.error is not None:
            err = failed[0].result.error
            first = (
                f"trial {failed[0].trial_id}: {err.type}: {(err.message.splitlines() or [''])[0]}"
            )
        summary = SweepSummary(
            study.path,
            len(pts),
            len(failed),
            hypervolume(feasible, study.reference_point),
            time.monotonic() - t0,
            driver.trial_seconds,
            first,
            len(infeasible),
        )
        try:
            write_summary_csv(summary_rows(load_study_data(study.path)), study.path / "summary.csv")
        except Exception as exc:  # a convenience copy: the records are already safe
            driver.progress.say(f"could not write summary.csv: {exc}")
        driver.progress.say(
            f"done: {summary.completed} completed"
            + (f" ({summary.infeasible} infeasible)" if infeasible else "")
            + f", {summary.failed} failed, HV {summary.hypervolume:.2f}, "
            f"wall {hms(summary.wall_seconds)}"
        )
        return summary
    finally:
        executor.shutdown(cancel=True)
        study.close()
