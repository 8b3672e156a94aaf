"""One trial: read the request, train, evaluate, write the result record.

:func:`run_trial` is what ``python -m rl train <trial_dir>`` runs. The result record is
written last and atomically, also when the trial fails (``failed``, with the
error and its traceback) or receives SIGTERM/SIGINT (``interrupted``). A
completed trial is not run again unless ``force=True``.
"""

from __future__ import annotations

import contextlib
import logging
import os
import resource
import sys
import time
import traceback
from pathlib import Path
from typing import Any

from records import (
    DEFAULT_PLANT,
    TRACE_FILE,
    ActuatorMetrics,
    RecordError,
    TrialError,
    TrialRequest,
    TrialResult,
    check_result_for,
    read_request,
    read_result,
    refuse_links,
    sha256_file,
    utc_now,
    write_result,
)

from .errors import (
    FMUChecksumError,
    TrialInterrupted,
    VariableMapChecksumError,
)
from .stopping import StopFlag
from .trial_config import (
    _fmu_file,
    _variable_map_file,
    build_env_config,
    build_train_config,
    describe_objectives,
    numeric_kernels,
    package_versions,
)
from .trial_plan import plan_trial

# build_env_config, build_train_config, package_versions and numeric_kernels live in
# rl/trial_config.py (below rl.trial, rl.trial_plan and rl.front) and are re-exported here
__all__ = [
    "build_env_config",
    "build_train_config",
    "exit_code",
    "numeric_kernels",
    "package_versions",
    "run_trial",
]

log = logging.getLogger("rl")


def _peak_rss_mb() -> float:
    return round(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0, 1)  # Linux: KiB


def _error(exc: BaseException) -> TrialError:
    return TrialError(
        type=type(exc).__name__,
        message=str(exc) or type(exc).__name__,
        traceback="".join(traceback.format_exception(exc)),
        signal=exc.signal_name if isinstance(exc, TrialInterrupted) else None,
    )


def _existing_result(trial_dir: Path, request: TrialRequest) -> TrialResult | None:
    """The result already in the folder, if it is readable and answers ``request``.

    One that is not (truncated, invalid, or another request's) is never trained
    over: it is kept beside as ``result.json.corrupt-<UTC time>``, a warning
    names both files, and ``None`` is returned (the trial runs again).
    """
    from records import RESULT_FILE, keep_aside, record_lock

    path = trial_dir / RESULT_FILE

    def usable() -> TrialResult:
        result = read_result(path)
        check_result_for(request, result, path)
        return result

    if not path.exists():
        return None
    try:
        return usable()
    except RecordError:
        pass
    with record_lock(path):  # read again under the lock: another process may have fixed it
        try:
            return usable() if path.exists() else None
        except RecordError as exc:
            kept = keep_aside(path, "corrupt")
            log.warning("%s; kept it as %s, running the trial again", exc, kept.name)
            return None


def run_trial(
    trial_dir: str | os.PathLike[str],
    force: bool = False,
    show_bar: bool | None = None,
    progress: str | None = None,
    stop: StopFlag | None = None,
    trainer: Any = None,
) -> TrialResult:
    """Run the trial in ``trial_dir`` and write its ``result.json``.

    Args:
        trial_dir: folder holding ``request.json``.
        force: run even if a completed result exists (it is replaced).
        show_bar: progress bar instead of log lines with ``progress="auto"``;
            default: stderr is a TTY.
        progress: replaces the request's ``train.progress`` (how progress is
            shown is not part of the trial); ``None`` keeps it.
        stop: an installed :class:`rl.stopping.StopFlag` (``python -m rl train``
            installs one before its imports); default: one installed here.
        trainer: called instead of :func:`rl.train.train_policy`, with its arguments, to
            produce the :class:`rl.train.TrainOutcome` (e.g.
            :func:`rl.distill.cloned_trainer`: a policy fitted by behaviour cloning);
            everything after training is the same.

    Returns:
        The result written (or the existing completed one).

    Raises:
        RecordError: the request is missing or invalid (no result can be
            written without its trial id, alpha and seed), or the folder holds a symbolic
            link (:class:`records.LinkedPathError`: nothing is written through it).
    """
    t_start = time.perf_counter()
    started_at = utc_now()
    d = Path(trial_dir)
    refuse_links(d, "trial folder")  # every file a trial writes stays in its folder
    request = read_request(d)
    existing = _existing_result(d, request)
    if existing is not None and existing.status == "completed" and not force:
        log.info("%s: already completed, nothing to do (use --force to re-run)", d)
        return existing
    if show_bar is None:
        show_bar = sys.stderr.isatty()
    base: dict[str, Any] = dict(
        trial_id=request.trial_id,
        alpha=request.alpha,
        seed=request.seed,
        started_at=started_at,
        versions=package_versions(),
        fmu_sha256=None,
    )
    if request.plant is not None:  # a v4 result: the plant named, its own objectives
        base["plant"] = request.plant
    installed = contextlib.nullcontext(stop) if stop is not None else StopFlag().installed()
    with installed as stop:
        try:
            from .actuator import amplifier_limits
            from .evaluate import rollout, validation_env_config
            from .plant_trial import plant_rollout
            from .train import CURVE_FILE, LOG_DIR, load_policy, save_policy, train_policy

            cfg = build_train_config(request)
            if progress is not None:
                cfg = cfg.replace(progress=progress)
            base["train_config"] = cfg.to_dict()
            env_cfg = build_env_config(request)
            base["env_config"] = env_cfg.to_dict()
            plan = plan_trial(request, d, cfg, env_cfg)  # conditioning, warm start (or none)
            cfg, env_cfg = plan.train_config, plan.env_config
            base["train_config"] = cfg.to_dict()
            base["env_config"] = env_cfg.to_dict()
            base.update(plan.record_fields())
            fmu = _fmu_file(env_cfg)
            if fmu is not None:
                if fmu.is_dir():
                    raise FileNotFoundError(f"{fmu}: is a folder, not an FMU: give the .fmu file")
                if not fmu.is_file():
                    raise FileNotFoundError(f"FMU not found: {fmu}")
                base["fmu_sha256"] = sha256_file(fmu)
                if request.fmu_sha256 and request.fmu_sha256.lower() != base["fmu_sha256"]:
                    raise FMUChecksumError(fmu, request.fmu_sha256, base["fmu_sha256"])
                vmap = _variable_map_file(env_cfg, fmu)
                base["variable_map"], base["variable_map_sha256"] = str(vmap), sha256_file(vmap)
                want = request.variable_map_sha256
                if want and want.lower() != base["variable_map_sha256"]:
                    raise VariableMapChecksumError(vmap, want, base["variable_map_sha256"])
            log.info(
                "%s: alpha=%g seed=%d, %d steps (%d envs x %d)",
                d,
                request.alpha,
                request.seed,
                cfg.trained_timesteps,
                cfg.n_envs,
                cfg.rollout_size // cfg.n_envs,
            )
            outcome = (trainer or train_policy)(
                cfg, env_cfg, request.seed, d, stop, show_bar=show_bar, **plan.train_kwargs()
            )
            base["training_steps"] = outcome.timesteps
            base["total_training_steps"] = plan.total_training_steps(outcome.timesteps)
            base["train_seconds"] = round(outcome.train_seconds, 3)
            if stop():
                raise TrialInterrupted(stop() or "signal")
            artifacts = save_policy(outcome, d)
            base["policy_sha256"] = sha256_file(d / artifacts["policy"])
            t_eval = time.perf_counter()
            from twin.plants import plant
            from twin.scoring import scored_on

            desc = plant(request.plant)  # the 1-DoF: twin.env.Aero2PitchEnv, its own trace
            val_env = desc.make_env(validation_env_config(env_cfg))
            try:
                model, normalizer = load_policy(d, val_env)  # evaluate what was saved
                if desc.name == DEFAULT_PLANT:
                    trace = rollout(model, val_env, normalizer, stop)
                    limits = amplifier_limits(val_env)
                else:
                    trace = plant_rollout(model, val_env, desc, normalizer, stop)
                base["power_definition"] = val_env.power_definition
                base["scored_on"] = scored_on(val_env)
            finally:
                val_env.close()
            objectives = trace.objectives()
            actuator = (
                ActuatorMetrics(**trace.actuator_metrics(**limits))
                if desc.name == DEFAULT_PLANT
                else None  # rl/plant_trial.py: no actuator metrics on another plant yet
            )
            trace.to_csv(d / TRACE_FILE)
            base["eval_seconds"] = round(time.perf_counter() - t_eval, 3)
            artifacts.update(validation_trace=TRACE_FILE, learning_curve=f"{LOG_DIR}/progress.csv")
            if cfg.eval_every > 0:
                with open(d / CURVE_FILE, "a", encoding="utf-8") as f:
                    f.write(
                        f"{outcome.timesteps},{outcome.train_seconds:.3f},"
                        f"{objectives['tracking_error_deg']!r},{objectives['power_w']!r}\n"
                    )
                artifacts["validation_curve"] = CURVE_FILE
            fronts = plan.evaluate_fronts(d, outcome, stop)
            front_eval = fronts.pop("front_eval_seconds", None)
            base.update(fronts)
            # the trial's policy (a conditioned trial's: the one chosen on validation) at its
            # own weights on the held-out test set: what reports show
            base["test"] = plan.score_on_test(d, env_cfg, fronts.get("selected_policy"), stop)
            base["evaluation_steps"] = evaluation_steps(len(trace), outcome, base)
            stop.deferred = True  # the work is done: a signal now must not lose the record
            result = TrialResult(
                status="completed",
                objectives=objectives,
                actuator=actuator,
                artifacts=artifacts,
                finished_at=utc_now(),
                wall_seconds=round(time.perf_counter() - t_start, 3),
                extra={
                    "peak_rss_mb": _peak_rss_mb(),
                    "curve_eval_seconds": round(outcome.curve_eval_seconds, 3),
                    **({"front_eval_seconds": front_eval} if front_eval is not None else {}),
                },
                **base,
            )
            log.info(
                "%s: completed: %s (train %.1f s, eval %.1f s)",
                d,
                describe_objectives(objectives),
                base["train_seconds"],
                base["eval_seconds"],
            )
        except BaseException as exc:  # noqa: BLE001 - every failure becomes a record
            stop.deferred = True  # from here on a signal must not cut the record short
            exc_in = exc
            interrupted = stop() is not None or isinstance(
                exc, TrialInterrupted | KeyboardInterrupt
            )
            if interrupted and not isinstance(exc, TrialInterrupted):
                exc = TrialInterrupted(stop() or "SIGINT")
            status = "interrupted" if interrupted else "failed"
            if "training_steps" not in base and hasattr(exc_in, "rl_timesteps"):
                base["training_steps"] = exc_in.rl_timesteps  # steps done before the failure
            result = TrialResult(
                status=status,
                error=_error(exc),
                finished_at=utc_now(),
                wall_seconds=round(time.perf_counter() - t_start, 3),
                extra={"peak_rss_mb": _peak_rss_mb()},
                **base,
            )
            (log.warning if interrupted else log.error)(
                "%s: %s: %s: %s", d, status, type(exc).__name__, exc
            )
            if not isinstance(exc, Exception | TrialInterrupted):
                _write_locked(d, result)
                raise
        _write_locked(d, result)
        stop.deferred = False
    return result


def _write_locked(trial_dir: Path, result: TrialResult) -> None:
    """``write_result`` under the record's lock: an ``rl evaluate`` adding its entry at the same
    time works on the record before or after this one, never on a copy this one replaces."""
    from records import RESULT_FILE, record_lock

    with record_lock(trial_dir / RESULT_FILE):
        write_result(trial_dir, result)


def evaluation_steps(validation_steps: int, outcome: Any, fields: dict[str, Any]) -> int:
    """Env steps of every evaluation rollout of a trial: its validation, the learning curve's
    validations (``outcome.curve``, one validation each), every front point's validation
    (final and checkpoints), the test front's and its own test scoring."""
    steps = validation_steps * (1 + len(outcome.curve))
    fronts = [f for f in [fields.get("front"), *fields.get("checkpoint_fronts", [])] if f]
    steps += validation_steps * sum(len(f.points) for f in fronts)
    test_front = fields.get("test_front")
    if test_front is not None:
        steps += sum(p.test.env_steps for p in test_front.points if p.test is not None)
    if fields.get("test") is not None:
        steps += fields["test"].env_steps
    return steps


def exit_code(result: TrialResult) -> int:
    """Process exit status for a result: 0 completed, 1 failed, 128 + signal when interrupted
    (the signal the record names; SIGINT for a record without one)."""
    if result.status == "completed":
        return 0
    if result.status == "interrupted":
        name = result.error.signal if result.error is not None else None
        return 128 + TrialInterrupted(name or "SIGINT").signum
    return 1
