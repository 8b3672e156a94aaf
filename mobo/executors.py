"""Where trials run: a small executor interface and the local process pool.

The sweep (the *driver*) owns the study folder. It writes a trial's
``request.json`` into ``spec.trial_dir``, then hands the trial to an executor::

    executor.submit(spec) -> TrialHandle      # start it (never blocks on the trial)
    executor.wait(timeout) -> [Completion]    # trials that ended since the last call
    executor.shutdown(cancel=True)            # stop (and by default kill) what still runs

An executor runs the command ``spec.argv(python, trial_dir)`` wherever it likes.
A :class:`Completion` says how the trial process ended; it is not the result.
The driver then reads ``result.json`` from the trial folder, so:

* a local executor (shared filesystem) leaves ``Completion.files = None``:
  the trial wrote its folder in place;
* a remote executor (no shared filesystem) runs the trial in a scratch folder
  holding a copy of ``request.json``, and returns that folder's content as
  ``Completion.files`` (relative path -> bytes). The driver writes those files
  into ``spec.trial_dir`` (``result.json`` last, atomically), exactly where the
  local executor's trial would have written them.
* ``outcome="lost"`` means the worker died (node lost, process killed by a
  signal it did not send itself): the driver re-runs the trial, up to
  ``StudyConfig.max_lost_retries`` times, then records it failed.
"""

from __future__ import annotations

import ctypes
import dataclasses
import json
import os
import signal
import subprocess
import sys
import time
from abc import ABC, abstractmethod
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Literal

from records import (
    RESULT_FILE,
    LinkedPathError,
    open_no_follow,
    refuse_links,
    utc_now,
    write_json_atomic,
)

from .errors import SweepError
from .study import LOG_FILE

__all__ = [
    "PREEXEC",
    "Completion",
    "Executor",
    "LocalExecutor",
    "TrialHandle",
    "TrialSpec",
    "die_with_parent",
    "format_command",
    "materialize_files",
    "stop_group",
]

Outcome = Literal["exited", "timeout", "lost"]


def format_command(
    template: Sequence[str], trial_dir: str | Path, python: str = sys.executable
) -> list[str]:
    """Fill ``{python}`` and ``{trial_dir}`` in a trial-command template."""
    return [a.replace("{python}", python).replace("{trial_dir}", str(trial_dir)) for a in template]


@dataclass(frozen=True)
class TrialSpec:
    """One trial to run. ``trial_dir`` is the driver's folder holding ``request.json``."""

    trial_id: str
    trial_dir: Path
    command: tuple[str, ...]
    timeout_s: float | None = None

    def argv(self, trial_dir: str | Path | None = None, python: str = sys.executable) -> list[str]:
        """The command for a trial folder (default: ``self.trial_dir``)."""
        return format_command(self.command, trial_dir or self.trial_dir, python)


@dataclass(frozen=True)
class TrialHandle:
    """A submitted trial."""

    spec: TrialSpec
    started: float  # time.monotonic() at submission
    started_at: str  # ISO 8601 UTC
    worker: str = "local"
    pid: int | None = None  # the trial process on this machine (local executor)


@dataclass(frozen=True)
class Completion:
    """How a trial process ended (its result, if any, is in the trial folder or ``files``)."""

    handle: TrialHandle
    outcome: Outcome
    returncode: int | None
    wall_seconds: float
    files: dict[str, bytes] | None = None
    message: str = ""

    @property
    def spec(self) -> TrialSpec:
        return self.handle.spec


class Executor(ABC):
    """Runs trial commands; see the module docstring for the contract."""

    #: Trials that may run at once.
    capacity: int = 1
    #: Whether trials run the trial command (``False``: answered otherwise, e.g. replayed;
    #: the sweep then does not open the plant before the first trial).
    runs_trial_command: bool = True
    #: Why this executor cannot run warm-started or conditioned trials (``None``: it can).
    #: A warm-started trial reads its parent's folder beside its own (``../<parent id>``).
    refuses_lineage: str | None = None

    @abstractmethod
    def submit(self, spec: TrialSpec) -> TrialHandle:
        """Start a trial; must not block until it ends."""

    @abstractmethod
    def running(self) -> list[TrialHandle]:
        """Trials submitted and not yet returned by :meth:`wait`."""

    @abstractmethod
    def wait(self, timeout: float | None = None) -> list[Completion]:
        """Block until at least one trial ends (or ``timeout`` s pass); return the ended ones."""

    @abstractmethod
    def shutdown(self, cancel: bool = True) -> None:
        """Release resources; with ``cancel`` stop running trials (they stay pending)."""

    @property
    def free(self) -> int:
        return max(0, self.capacity - len(self.running()))


def _libc_prctl() -> object | None:
    try:  # resolved at import, in the parent: no dlopen in a forked child
        return ctypes.CDLL(None, use_errno=True).prctl
    except (OSError, AttributeError):
        return None


_PRCTL = _libc_prctl() if sys.platform.startswith("linux") else None


def die_with_parent() -> None:  # pragma: no cover - runs in the child
    """``preexec_fn``: Linux: SIGTERM this child when its parent dies (even by SIGKILL)."""
    if _PRCTL is not None:
        _PRCTL(1, signal.SIGTERM)  # PR_SET_PDEATHSIG


#: What trial subprocesses run before ``exec``: :func:`die_with_parent` where it works, else nothing.
PREEXEC = die_with_parent if _PRCTL is not None else None


def stop_group(proc: subprocess.Popen, grace_s: float) -> int | None:
    """Stop a trial process and its process group: SIGTERM, then SIGKILL after ``grace_s`` s.

    The process must lead its own group (``start_new_session=True``).

    Returns:
        Its exit status (``None`` if it could not be reaped).
    """
    for sig in (signal.SIGTERM, signal.SIGKILL):
        try:
            os.killpg(proc.pid, sig)
        except ProcessLookupError:  # already gone
            return proc.poll()
        try:
            return proc.wait(grace_s if sig == signal.SIGTERM else None)
        except subprocess.TimeoutExpired:
            continue
    return proc.poll()


@dataclass
class _Proc:
    handle: TrialHandle
    popen: subprocess.Popen
    log: object
    killed_for_timeout: bool = False


@dataclass
class LocalExecutor(Executor):
    """Trials as subprocesses of the sweep, ``workers`` at a time.

    Each trial runs in its own session (process group); its stdout and stderr
    go to ``trial.log`` in the trial folder (appended, one header per
    attempt). Children are sent SIGTERM when the sweep dies, and the group is
    killed on :meth:`shutdown` (SIGTERM, then SIGKILL after ``grace_s``).

    Args:
        workers: trials at once.
        inherit_fds: file descriptors the children keep (the study lock: a
            resumed sweep then waits until every trial of the dead one exited).
        grace_s: seconds between SIGTERM and SIGKILL on shutdown or timeout.
        poll_s: polling interval of :meth:`wait`.
    """

    workers: int = 1
    inherit_fds: tuple[int, ...] = ()
    grace_s: float = 10.0
    poll_s: float = 0.05
    env: dict[str, str] | None = None
    _procs: dict[str, _Proc] = field(default_factory=dict, init=False)

    def __post_init__(self) -> None:
        if self.workers < 1:
            raise ValueError(f"workers must be >= 1, got {self.workers}")
        self.capacity = self.workers

    def submit(self, spec: TrialSpec) -> TrialHandle:
        if spec.trial_id in self._procs:
            raise ValueError(f"trial {spec.trial_id} is already running")
        spec.trial_dir.mkdir(parents=True, exist_ok=True)
        handle = TrialHandle(spec, time.monotonic(), utc_now())
        argv = spec.argv()
        # not through a link: the log must be the trial folder's own file
        flags = os.O_WRONLY | os.O_CREAT | os.O_APPEND
        log = os.fdopen(open_no_follow(spec.trial_dir / LOG_FILE, flags), "ab")
        log.write(f"=== {handle.started_at} {' '.join(argv)}\n".encode())
        log.flush()
        env = dict(os.environ if self.env is None else self.env)
        env.setdefault("PYTHONUNBUFFERED", "1")
        try:
            popen = subprocess.Popen(
                argv,
                stdin=subprocess.DEVNULL,
                stdout=log,
                stderr=subprocess.STDOUT,
                env=env,
                start_new_session=True,
                pass_fds=self.inherit_fds,
                preexec_fn=PREEXEC,
            )
        except OSError:
            log.close()
            raise
        handle = dataclasses.replace(handle, pid=popen.pid)
        self._procs[spec.trial_id] = _Proc(handle, popen, log)
        return handle

    def running(self) -> list[TrialHandle]:
        return [p.handle for p in self._procs.values()]

    def wait(self, timeout: float | None = None) -> list[Completion]:
        deadline = None if timeout is None else time.monotonic() + timeout
        while True:
            done = []
            now = time.monotonic()
            for tid, p in list(self._procs.items()):
                t = p.handle.spec.timeout_s
                if t is not None and not p.killed_for_timeout and now - p.handle.started > t:
                    p.killed_for_timeout = True
                    self._kill(p)
                rc = p.popen.poll()
                if rc is None:
                    continue
                del self._procs[tid]
                p.log.close()
                wall = now - p.handle.started
                if p.killed_for_timeout:
                    done.append(
                        Completion(p.handle, "timeout", rc, wall, message=f"killed after {t} s")
                    )
                elif rc < 0:
                    msg = f"killed by signal {signal.Signals(-rc).name}"
                    done.append(Completion(p.handle, "lost", rc, wall, message=msg))
                else:
                    done.append(Completion(p.handle, "exited", rc, wall))
            if done or not self._procs or (deadline is not None and time.monotonic() >= deadline):
                return done
            time.sleep(self.poll_s)

    def _kill(self, p: _Proc) -> None:
        stop_group(p.popen, self.grace_s)

    def shutdown(self, cancel: bool = True) -> None:
        for p in list(self._procs.values()):
            if cancel:
                try:
                    os.killpg(p.popen.pid, signal.SIGTERM)
                except ProcessLookupError:
                    pass
        for tid, p in list(self._procs.items()):
            if cancel:
                self._kill(p)
            else:
                p.popen.wait()
            p.log.close()
            del self._procs[tid]


def materialize_files(trial_dir: Path, files: dict[str, bytes]) -> None:
    """Write a remote trial folder's content into ``trial_dir``; ``result.json`` last, atomically
    (what the driver does with :attr:`Completion.files`)."""
    trial_dir = Path(trial_dir)
    try:
        refuse_links(trial_dir, "trial folder")
    except LinkedPathError as exc:
        raise SweepError(str(exc)) from None
    for rel in sorted(files, key=lambda r: r == RESULT_FILE):
        p = Path(rel)
        if p.is_absolute() or ".." in p.parts:
            raise SweepError(
                f"{trial_dir}: refusing to write file outside the trial folder: {rel!r}"
            )
        dest = trial_dir / p
        if rel == RESULT_FILE:
            write_json_atomic(dest, json.loads(files[rel]))
            continue
        dest.parent.mkdir(parents=True, exist_ok=True)
        tmp = dest.with_name(f".{dest.name}.tmp")
        tmp.write_bytes(files[rel])
        os.replace(tmp, dest)
