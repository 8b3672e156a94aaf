"""Trials as Ray tasks: run a sweep on a Ray cluster (``pip install .[ray]``).

:class:`RayExecutor` implements :class:`mobo.executors.Executor`. One trial is
one Ray task needing ``num_cpus`` CPUs (default 1). The task runs on whichever
node Ray picks, with no shared filesystem assumed:

1. the driver sends the bytes of ``request.json`` (and, when the request names
   an FMU the worker may not have, the FMU and its variable map once per
   sweep, through Ray's object store);
2. the task writes them into a scratch folder on the worker (the FMU into a
   per-sha256 cache; the scratch copy of the request then points at it, and
   the trial still checks the FMU's sha256), runs the trial command
   (``python -m rl train <scratch>``, ``{python}`` being the worker's
   interpreter) with stdout and stderr in ``trial.log``, and returns the
   folder's content (relative path -> bytes), minus ``request.json``;
3. :meth:`RayExecutor.wait` hands that content to the driver as
   ``Completion.files``; the driver writes it into the study's trial folder,
   ``result.json`` last and atomically.

A worker that dies mid-trial (node lost, worker process killed) is a Ray
*system failure*: Ray re-runs the task up to ``max_retries`` times by itself.
When those are used up the trial ends with ``outcome="lost"`` and the driver
re-runs it (``StudyConfig.max_lost_retries``), then records it failed. A task
returns its files only once it has finished, and the driver finalizes each
trial once, so a completed trial is neither lost nor counted twice. The trial
process gets SIGTERM when its worker dies (Linux ``PR_SET_PDEATHSIG``), so a
retry never runs beside an orphan of the previous attempt.

``ray`` is imported lazily: importing this module costs nothing, and without
ray installed :class:`RayUnavailableError` says how to install it.
"""

from __future__ import annotations

import contextlib
import json
import os
import signal
import time
import traceback
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, ClassVar

from records import REQUEST_FILE, sha256_file, utc_now

from .errors import MoboError
from .executors import (
    PREEXEC,
    Completion,
    Executor,
    TrialHandle,
    TrialSpec,
    format_command,
    materialize_files,
    stop_group,
)
from .study import LOG_FILE

__all__ = ["RayExecutor", "RayUnavailableError", "import_ray"]

#: Ray errors that mean the worker or its node went away (the trial may be re-run).
_LOST_ERRORS = (
    "WorkerCrashedError",
    "NodeDiedError",
    "LocalRayletDiedError",
    "ObjectLostError",
    "OwnerDiedError",
    "ObjectReconstructionFailedError",
    "OutOfMemoryError",
)


class RayUnavailableError(MoboError):
    """Ray is not installed, or the cluster cannot be reached. ``address`` names the cluster."""

    def __init__(self, message: str, address: str | None = None):
        self.address = address
        super().__init__(message)


def import_ray() -> Any:
    """``import ray``, or a :class:`RayUnavailableError` saying how to install it."""
    try:
        import ray
    except ImportError as exc:
        raise RayUnavailableError(
            f"the Ray executor needs Ray, which is not installed ({exc}): pip install '.[ray]' "
            "(or pip install 'ray[default]')"
        ) from None
    return ray


def _probe(address: str | None, timeout_s: float = 5.0) -> None:
    """Fail fast when a cluster address does not answer: ``ray.init`` would retry for minutes,
    deaf to SIGTERM. ``None`` / ``"auto"`` / ``"local"`` are left to Ray (it fails fast itself)."""
    import socket

    address = os.environ.get("RAY_ADDRESS", "") if address in (None, "auto") else address
    if not address or address in ("auto", "local"):
        return
    hostport = address.split("://", 1)[-1]
    host, _, port = hostport.rpartition(":")
    if not host or not port.isdigit():
        raise ValueError(
            f"a Ray address is 'auto', 'host:port' or 'ray://host:port', got {address!r}"
        )
    try:
        socket.create_connection((host, int(port)), timeout=timeout_s).close()
    except OSError as exc:
        raise ConnectionError(f"nothing answers at {host}:{port} ({exc})") from None


@dataclass
class _Task:
    handle: TrialHandle
    ref: Any  # ray.ObjectRef


@dataclass
class RayExecutor(Executor):
    """Each trial a Ray task; see the module docstring.

    Args:
        address: cluster address (``"auto"``: the cluster this machine belongs
            to, started with ``ray start``; ``"ray://host:10001"``: Ray Client;
            ``None``: connect to ``ray.init()``'s default, i.e. start a local
            instance if none runs). Ignored when Ray is already initialized.
        workers: trials at once (the sweep asks the strategy for this many).
        num_cpus: CPUs one trial task reserves.
        max_retries: Ray's own re-runs of a task whose worker died.
        ship_fmu: send the request's FMU (and variable map) to the workers,
            for clusters without a shared filesystem.
        scratch_root: parent of the workers' scratch folders (``None``: the
            worker's temp dir); each scratch folder is removed after the trial, and one
            left by a killed worker by the next trial task on that node.
        init_kwargs: extra ``ray.init`` arguments (e.g. ``{"num_cpus": 2}``).
    """

    address: str | None = "auto"
    workers: int = 1
    num_cpus: float = 1.0
    max_retries: int = 3
    ship_fmu: bool = True
    scratch_root: str | None = None
    init_kwargs: dict[str, Any] = field(default_factory=dict)
    _tasks: dict[str, _Task] = field(default_factory=dict, init=False)
    _owns_ray: bool = field(default=False, init=False)
    _shipped: dict[str, Any] = field(default_factory=dict, init=False)
    _remote: Any = field(default=None, init=False)
    refuses_lineage: ClassVar[str | None] = (
        "the Ray executor runs each trial in a scratch folder on a worker, where the parent "
        "trial's folder is not: run warm starts (warm_start, strategy conditioned) with the "
        "local executor"
    )

    def __post_init__(self) -> None:
        if isinstance(self.workers, bool) or not isinstance(self.workers, int) or self.workers < 1:
            raise ValueError(f"RayExecutor: workers must be an integer >= 1, got {self.workers!r}")
        if not self.num_cpus > 0:
            raise ValueError(f"RayExecutor: num_cpus must be > 0, got {self.num_cpus!r}")
        if self.max_retries < 0:
            raise ValueError(f"RayExecutor: max_retries must be >= 0, got {self.max_retries!r}")
        self.capacity = self.workers

    # -- connection ---------------------------------------------------------------
    def connect(self) -> Any:
        """Connect to (or start) Ray once; returns the ``ray`` module."""
        ray = import_ray()
        if not ray.is_initialized():
            kwargs = {"log_to_driver": False, **self.init_kwargs}
            if self.address is not None:
                kwargs["address"] = self.address
            hint = (
                "Start one with 'ray start --head' (workers: 'ray start --address=<head>:6379'), "
                "or pass --address of a running cluster."
            )
            try:
                _probe(self.address)
                ray.init(**kwargs)
            except (ConnectionError, RuntimeError, ValueError, OSError) as exc:
                raise RayUnavailableError(
                    f"cannot connect to the Ray cluster at {self.address!r}: {exc}. {hint}",
                    self.address,
                ) from exc
            self._owns_ray = True
        if self._remote is None:
            self._remote = ray.remote(_run_trial).options(
                num_cpus=self.num_cpus,
                max_retries=self.max_retries,
                retry_exceptions=False,
            )
        return ray

    def _ship(self, ray: Any, path: str | None) -> tuple[str, str, Any] | None:
        """``(name, sha256, object ref)`` of a local file, put in the object store once."""
        if not path or not self.ship_fmu:
            return None
        p = Path(path).resolve()
        if str(p) not in self._shipped:
            if not p.is_file():
                return None
            self._shipped[str(p)] = (p.name, sha256_file(p), ray.put(p.read_bytes()))
        return self._shipped[str(p)]

    # -- Executor -----------------------------------------------------------------
    def submit(self, spec: TrialSpec) -> TrialHandle:
        if spec.trial_id in self._tasks:
            raise ValueError(f"trial {spec.trial_id} is already running")
        ray = self.connect()
        request = (spec.trial_dir / REQUEST_FILE).read_bytes()
        data = json.loads(request)
        fmu = data.get("fmu")
        vmap = data.get("variable_map") or (str(Path(fmu).with_suffix(".toml")) if fmu else None)
        shipped = {"fmu": self._ship(ray, fmu), "variable_map": self._ship(ray, vmap)}
        explicit_map = bool(data.get("variable_map"))
        handle = TrialHandle(spec, time.monotonic(), utc_now(), worker="ray")
        ref = self._remote.remote(
            spec.trial_id,
            request,
            list(spec.command),
            spec.timeout_s,
            shipped,
            explicit_map,
            self.scratch_root,
        )
        self._tasks[spec.trial_id] = _Task(handle, ref)
        return handle

    def running(self) -> list[TrialHandle]:
        return [t.handle for t in self._tasks.values()]

    def wait(self, timeout: float | None = None) -> list[Completion]:
        if not self._tasks:
            return []
        ray = self.connect()
        by_ref = {t.ref: tid for tid, t in self._tasks.items()}
        ready, _ = ray.wait(list(by_ref), num_returns=1, timeout=timeout)
        if ready:  # collect everything else that ended meanwhile too
            ready, _ = ray.wait(list(by_ref), num_returns=len(by_ref), timeout=0)
        return [self._completion(ray, self._tasks.pop(by_ref[ref])) for ref in ready]

    def _completion(self, ray: Any, task: _Task) -> Completion:
        h = task.handle
        wall = time.monotonic() - h.started
        try:
            out = ray.get(task.ref)
        except Exception as exc:  # the task did not return: a lost worker, or a bug in _run_trial
            kind = type(exc).__name__
            if kind in _LOST_ERRORS or isinstance(exc, ray.exceptions.TaskCancelledError):
                return Completion(
                    h,
                    "lost",
                    None,
                    wall,
                    message=f"Ray worker lost ({kind}): {str(exc).splitlines()[0]}",
                )
            log = f"=== {h.started_at} Ray task of trial {h.spec.trial_id} failed\n{exc}\n"
            return Completion(
                h,
                "exited",
                None,
                wall,
                files=self._with_log(h, {LOG_FILE: log.encode()}),
                message=f"Ray task failed: {kind}",
            )
        files = self._with_log(h, out["files"])
        h = TrialHandle(h.spec, h.started, h.started_at, worker=f"ray:{out['node']}")
        rc = out["returncode"]
        if out["timed_out"]:
            return Completion(
                h, "timeout", rc, wall, files=files, message=f"killed after {h.spec.timeout_s} s"
            )
        if rc is not None and rc < 0:
            return Completion(
                h, "lost", rc, wall, files=files, message=f"trial process killed by signal {-rc}"
            )
        return Completion(h, "exited", rc, wall, files=files)

    @staticmethod
    def _with_log(h: TrialHandle, files: dict[str, bytes]) -> dict[str, bytes]:
        """Append this attempt's log to the driver's ``trial.log`` (one header per attempt)."""
        old = h.spec.trial_dir / LOG_FILE
        if LOG_FILE in files and old.is_file():
            files = {**files, LOG_FILE: old.read_bytes() + files[LOG_FILE]}
        return files

    def shutdown(self, cancel: bool = True) -> None:
        if self._tasks:
            ray = import_ray()
            if ray.is_initialized():
                refs = [t.ref for t in self._tasks.values()]
                if cancel:
                    for ref in refs:
                        ray.cancel(ref, force=True)  # kills the worker; the trial gets SIGTERM
                else:  # let them finish, and keep their files where the driver would have put them
                    for task in self._tasks.values():
                        c = self._completion(ray, task)
                        if c.files is not None:
                            materialize_files(c.spec.trial_dir, c.files)
        self._tasks.clear()
        self._shipped.clear()
        if self._owns_ray:
            import_ray().shutdown()
            self._owns_ray = False
            self._remote = None


# -- the task (runs on a Ray worker) ------------------------------------------------------
def _needs(path: str | None, shipped: tuple[str, str, Any] | None) -> bool:
    """Whether the worker lacks ``path`` (or holds another file there) and a copy was shipped."""
    return shipped is not None and not (
        path and Path(path).is_file() and sha256_file(path) == shipped[1]
    )


def _place(shipped: tuple[str, str, Any], dest: Path) -> str:
    """Write a shipped file to ``dest`` on the worker (atomically, once); its path."""
    import ray

    if not (dest.is_file() and sha256_file(dest) == shipped[1]):
        dest.parent.mkdir(parents=True, exist_ok=True)
        tmp = dest.with_name(f".{dest.name}.{os.getpid()}.tmp")
        tmp.write_bytes(ray.get(shipped[2]))
        os.replace(tmp, dest)
    return str(dest)


def _scratch_request(
    request: bytes, shipped: dict[str, Any], explicit_map: bool, cache: Path
) -> bytes:
    """The request for the worker: FMU / variable map re-pointed at shipped copies where needed."""
    data = json.loads(request)
    changed = False
    fmu, vmap = shipped.get("fmu"), shipped.get("variable_map")
    if _needs(data.get("fmu"), fmu):
        data["fmu"] = _place(fmu, cache / fmu[1] / fmu[0])
        changed = True
        if vmap is not None and not explicit_map:  # the map beside the FMU: same stem, .toml
            _place(vmap, Path(data["fmu"]).with_suffix(".toml"))
    if explicit_map and _needs(data.get("variable_map"), vmap):
        data["variable_map"] = _place(vmap, cache / vmap[1] / vmap[0])
        changed = True
    return (json.dumps(data, indent=2) + "\n").encode() if changed else request


_SCRATCH_PREFIX = "aero2-trial-"
#: Seconds between SIGTERM and SIGKILL of a trial that ran past its timeout.
_GRACE_S = 10.0


def _remove_stale_scratch(root: Path) -> None:
    """Remove scratch folders left by killed workers (their pid, in the name, no longer runs)."""
    import shutil

    for d in root.glob(f"{_SCRATCH_PREFIX}*-*-*"):
        pid = d.name[len(_SCRATCH_PREFIX) :].split("-", 1)[0]
        if not pid.isdigit() or int(pid) <= 1:
            continue
        try:
            os.kill(int(pid), 0)
        except ProcessLookupError:
            shutil.rmtree(d, ignore_errors=True)
        except PermissionError:  # alive, another user's
            pass


def _run_trial(
    trial_id: str,
    request: bytes,
    command: list[str],
    timeout_s: float | None,
    shipped: dict[str, Any],
    explicit_map: bool,
    scratch_root: str | None,
) -> dict[str, Any]:
    """The Ray task: run one trial command in a scratch folder, return the folder's files."""
    import shutil
    import socket
    import subprocess
    import sys
    import tempfile

    node = socket.gethostname()
    root = Path(scratch_root or tempfile.gettempdir())
    try:
        root.mkdir(parents=True, exist_ok=True)
        _remove_stale_scratch(root)
        scratch = Path(
            tempfile.mkdtemp(prefix=f"{_SCRATCH_PREFIX}{os.getpid()}-{trial_id}-", dir=root)
        )
    except OSError as exc:
        raise RuntimeError(
            f"trial {trial_id} on {node}: cannot create a scratch folder in {root}: {exc}"
        ) from None
    try:
        (scratch / REQUEST_FILE).write_bytes(
            _scratch_request(request, shipped, explicit_map, root / "aero2-fmu-cache")
        )
        argv = format_command(command, scratch, sys.executable)
        timed_out, rc = False, None
        with open(scratch / LOG_FILE, "ab") as log:
            log.write(f"=== {utc_now()} on {node} (Ray task): {' '.join(argv)}\n".encode())
            log.flush()
            proc = subprocess.Popen(
                argv,
                stdin=subprocess.DEVNULL,
                stdout=log,
                stderr=subprocess.STDOUT,
                env={**os.environ, "PYTHONUNBUFFERED": "1"},
                start_new_session=True,
                preexec_fn=PREEXEC,
            )
            try:
                rc = proc.wait(timeout_s)
            except subprocess.TimeoutExpired:
                timed_out = True
                rc = stop_group(proc, _GRACE_S)
            except BaseException:  # cancelled: the trial ends with its task
                with contextlib.suppress(ProcessLookupError):
                    os.killpg(proc.pid, signal.SIGKILL)
                raise
        files = {
            p.relative_to(scratch).as_posix(): p.read_bytes()
            for p in sorted(scratch.rglob("*"))
            if p.is_file() and p.relative_to(scratch).as_posix() != REQUEST_FILE
        }
        return {"returncode": rc, "timed_out": timed_out, "files": files, "node": node}
    except OSError:
        raise RuntimeError(
            f"trial {trial_id} on {node} (scratch {scratch}):\n{traceback.format_exc()}"
        ) from None
    finally:
        shutil.rmtree(scratch, ignore_errors=True)
