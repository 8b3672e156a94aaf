"""The study folder: ``study.json``, one folder per trial, a lock, resume checks.

Layout (names are the constants below)::

    runs/<study>/study.json           config, identity, reference point, FMU, versions
    runs/<study>/.lock                held (flock) by the sweep that runs the study
    runs/<study>/trials/0003/suggestion.json   mobo: which generator chose alpha
    runs/<study>/trials/0003/request.json      mobo (records.TrialRequest)
    runs/<study>/trials/0003/result.json       the trial (records.TrialResult)
    runs/<study>/trials/0003/trial.log         the trial command's stdout + stderr

The trial records are the truth. A trial exists once its ``request.json``
exists (``suggestion.json`` is written first, so a folder without a request
is a suggestion cut short by a kill, and is reused). A trial is *final* when
its result is ``completed`` or ``failed``; otherwise (no result, or
``interrupted``) it is *pending* and is run again on resume.
"""

from __future__ import annotations

import fcntl
import os
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from records import (
    OBJECTIVE_NAMES,
    REQUEST_FILE,
    RESULT_FILE,
    LinkedPathError,
    RecordError,
    TrialRequest,
    TrialResult,
    check_result_for,
    open_no_follow,
    read_json,
    read_request,
    read_result,
    refuse_links,
    utc_now,
    write_json_atomic,
    write_request,
)

from .config import StudyConfig, comparable_train
from .errors import StudyError, StudyLockedError, StudyMismatchError
from .objectives import Constraint, objective_values, parse_constraint, scored_view, weights_of

__all__ = [
    "LOCK_FILE",
    "LOG_FILE",
    "SCORINGS",
    "STUDY_FILE",
    "STUDY_SCHEMA",
    "SUGGESTION_FILE",
    "TRIALS_DIR",
    "Study",
    "TrialRecord",
]

STUDY_FILE = "study.json"
STUDY_SCHEMA = "aero2-study/1"
TRIALS_DIR = "trials"
SUGGESTION_FILE = "suggestion.json"
LOCK_FILE = ".lock"
LOG_FILE = "trial.log"
#: What a record's objectives are scored on: the validation profile, or the held-out test set.
SCORINGS = ("validation", "test")


@dataclass(frozen=True)
class TrialRecord:
    """One trial folder as read from disk."""

    number: int
    path: Path
    request: TrialRequest
    result: TrialResult | None
    suggestion: dict[str, Any]
    result_error: str | None = None
    """Why ``result.json`` exists but could not be read (the trial is then pending)."""
    objective_names: tuple[str, ...] = OBJECTIVE_NAMES
    """The study's objectives (:mod:`mobo.objectives`): what :attr:`objectives` holds."""
    constraints: tuple[Constraint, ...] = ()
    """The study's constraints: what :attr:`feasible` checks."""
    scoring: str = "validation"
    """Which objectives :attr:`objectives` holds: ``"validation"`` (the profile selection
    sees: what strategies read) or ``"test"`` (the held-out test set: what reports show;
    ``None`` objectives for a record scored before the test set existed)."""

    @property
    def trial_id(self) -> str:
        return self.request.trial_id

    @property
    def alpha(self) -> float:
        return self.request.alpha

    @property
    def generator(self) -> str:
        """Who chose alpha: ``grid``, ``Sobol``, ``BoTorch`` (or ``unknown``)."""
        return str(self.suggestion.get("generator", "unknown"))

    @property
    def final(self) -> bool:
        return self.result is not None and self.result.status in ("completed", "failed")

    @property
    def completed(self) -> bool:
        return self.result is not None and self.result.status == "completed"

    @property
    def objectives(self) -> tuple[float, ...] | None:
        """The study's objectives of a completed trial (``(tracking_error_deg, power_w)`` by
        default) on the record's :attr:`scoring` set, else ``None``; also ``None`` when the
        result lacks one of them."""
        if not (self.completed and self.result is not None and self.result.objectives is not None):
            return None
        if self.scoring == "test":
            test = self.result.test
            if test is None:
                return None
            if self.objective_names == OBJECTIVE_NAMES:
                return test.as_tuple()
            return objective_values(scored_view(test), self.objective_names)
        if self.objective_names == OBJECTIVE_NAMES:
            return self.result.objectives.as_tuple()
        return objective_values(self.result, self.objective_names)

    @property
    def has_test(self) -> bool:
        """Completed and scored on the held-out test set (a v3 record)."""
        return self.completed and self.result is not None and self.result.test is not None

    @property
    def weights(self) -> tuple[float, ...]:
        """The reward weights in objective order, a point of the simplex (``(1 - alpha, alpha)``)."""
        return weights_of(self.request, self.objective_names)

    @property
    def violations(self) -> tuple[str, ...]:
        """The constraints a completed trial violates, in words (empty for other trials)."""
        if not self.completed or self.result is None:
            return ()
        return tuple(v for c in self.constraints if (v := c.violation(self.result)) is not None)

    @property
    def feasible(self) -> bool | None:
        """Completed with every objective and no violated constraint; ``None`` if not completed."""
        if not self.completed:
            return None
        return self.objectives is not None and not self.violations


class Study:
    """A study folder. Use :meth:`create_or_resume` for a sweep, :meth:`load` to read one."""

    def __init__(self, path: str | Path, meta: dict[str, Any]):
        self.path = Path(path)
        self.meta = meta
        self._lock_fd: int | None = None

    # -- opening ----------------------------------------------------------------------
    @classmethod
    def load(cls, path: str | Path) -> Study:
        """Open an existing study read-only (no lock)."""
        path = Path(path)
        file = path / STUDY_FILE
        if not file.exists():
            raise StudyError(path, f"not a study folder (no {STUDY_FILE})")
        try:
            meta = read_json(file)
        except RecordError as exc:  # its message names the file already: once is enough
            raise StudyError(file, str(exc).removeprefix(f"{exc.path}: ")) from None
        if not isinstance(meta, dict) or meta.get("schema") != STUDY_SCHEMA:
            raise StudyError(file, f"not a study record (schema must be {STUDY_SCHEMA!r})")
        return cls(path, meta)

    @classmethod
    def create_or_resume(
        cls, path: str | Path, meta: dict[str, Any], fresh: bool = False, lock_wait_s: float = 30.0
    ) -> Study:
        """Lock the study folder and create it, or resume it if ``meta['identity']`` matches.

        Args:
            path: the study folder.
            meta: what ``study.json`` would hold for a new study (see
                :func:`mobo.sweep.study_meta`); its ``identity`` is compared
                with the stored one on resume.
            fresh: move an existing study aside (``<name>.discarded-<time>``) first.
            lock_wait_s: how long to wait for the lock (trials of a killed sweep
                hold it until they have exited).

        Raises:
            StudyLockedError: another sweep runs this study.
            StudyMismatchError: the study exists with another identity.
        """
        path = Path(os.path.abspath(path))  # "." has no name to move aside or to record
        if fresh and path.exists():
            probe = cls(path, meta)
            probe._lock(0.0)  # never move a study away under a running sweep
            aside = path.with_name(f"{path.name}.discarded-{time.strftime('%Y%m%d-%H%M%S')}")
            os.replace(path, aside)
            probe.close()
        path.mkdir(parents=True, exist_ok=True)
        _refuse_links(path)  # nothing a sweep writes may land outside the study
        study = cls(path, meta)
        study._lock(lock_wait_s)
        try:
            if (path / STUDY_FILE).exists():
                stored = cls.load(path).meta
                diff = _differences(stored.get("identity", {}), meta["identity"])
                if diff:
                    raise StudyMismatchError(path, diff)
                study.meta = stored
            elif any((path / TRIALS_DIR).glob("*/" + REQUEST_FILE)):
                raise StudyError(
                    path, f"has trial folders but no {STUDY_FILE}: not resuming a foreign folder"
                )
            else:
                write_json_atomic(path / STUDY_FILE, meta)
        except BaseException:
            study.close()
            raise
        return study

    def _lock(self, wait_s: float) -> None:
        """Take the study lock (flock on ``.lock``), waiting up to ``wait_s`` seconds.

        The lock taken must be on the file that *is* the study's ``.lock``
        once it is held: a sweep that waited on the lock of a study that
        ``--fresh`` has since moved aside gets that old file's lock, sees that
        it is no longer the study's, and waits for the new one instead.
        """
        lock = self.path / LOCK_FILE
        deadline = time.monotonic() + wait_s
        while True:
            fd = None
            try:
                fd = open_no_follow(lock, os.O_RDWR | os.O_CREAT, 0o644)
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
                held, now = os.fstat(fd), os.stat(lock)
                if (held.st_dev, held.st_ino) == (now.st_dev, now.st_ino):
                    break  # the study's own lock file, still in place
            except (BlockingIOError, FileNotFoundError):
                pass  # held by another process, or the folder is being moved aside
            except LinkedPathError as exc:
                raise StudyError(exc.path, str(exc).split(": ", 1)[1]) from None
            if fd is not None:
                os.close(fd)
            if time.monotonic() >= deadline:
                holders = _lock_holders(lock)
                raise StudyLockedError(self.path, _locked_message(holders, wait_s), holders)
            time.sleep(0.1)
        self._lock_fd = fd
        self.note_trials({})

    def note_trials(self, pids: dict[str, int]) -> None:
        """Write into the lock file who holds the lock: this sweep and its running trials.

        Trials inherit the lock, so after a sweep is killed its trials hold it;
        a sweep that finds the study locked names them from this file.

        Args:
            pids: ``{trial_id: pid}`` of the trials running now.
        """
        if self._lock_fd is None:
            return
        lines = [f"sweep {os.getpid()}"] + [f"trial {t} {p}" for t, p in sorted(pids.items())]
        text = ("\n".join(lines) + "\n").encode()
        os.ftruncate(self._lock_fd, 0)
        os.pwrite(self._lock_fd, text, 0)

    @property
    def lock_fd(self) -> int | None:
        """The lock's file descriptor (local trials inherit it, see :class:`mobo.executors.LocalExecutor`)."""
        return self._lock_fd

    def close(self) -> None:
        """Release the lock (also released by the OS if the process dies)."""
        if self._lock_fd is not None:
            os.close(self._lock_fd)
            self._lock_fd = None

    # -- reading ------------------------------------------------------------------------
    @property
    def name(self) -> str:
        return str(self.meta.get("name", self.path.name))

    @property
    def config(self) -> StudyConfig:
        return StudyConfig.from_dict(self.meta["config"], source=self.path / STUDY_FILE)

    @property
    def objective_names(self) -> tuple[str, ...]:
        """The study's objectives (the paper's two for a study made before they could be chosen)."""
        return tuple(self.meta.get("config", {}).get("objectives") or OBJECTIVE_NAMES)

    @property
    def constraints(self) -> tuple[Constraint, ...]:
        return tuple(
            parse_constraint(t) for t in self.meta.get("config", {}).get("constraints") or ()
        )

    @property
    def reference_point(self) -> tuple[float, ...]:
        """The fixed hypervolume reference point, one value per objective."""
        r = self.meta["reference_point"]
        return tuple(float(r[n]) for n in self.objective_names)

    def trial_dir(self, number: int) -> Path:
        return self.path / TRIALS_DIR / f"{number:04d}"

    def records(self, scoring: str = "validation") -> list[TrialRecord]:
        """All trials (folders with a request), by number, their objectives on ``scoring``
        (:attr:`TrialRecord.scoring`).

        An unreadable ``result.json`` leaves the trial pending (``result_error``
        says why); a bad ``request.json`` raises :class:`RecordError`.
        """
        out = []
        root = self.path / TRIALS_DIR
        if scoring not in SCORINGS:
            raise ValueError(f"scoring must be one of {SCORINGS}, got {scoring!r}")
        setup = (self.objective_names, self.constraints, scoring)
        for d in sorted(root.iterdir()) if root.exists() else []:
            if not (d.is_dir() and d.name.isdigit() and (d / REQUEST_FILE).exists()):
                continue
            for p in (d, d / REQUEST_FILE, d / RESULT_FILE):
                if p.is_symlink():  # it would be followed out of the study
                    raise StudyError(
                        p,
                        f"is a link to {p.resolve()}: a study's trial folders and records "
                        "must be its own files, not links",
                    )
            request = read_request(d / REQUEST_FILE)
            if request.trial_id != d.name:
                raise StudyError(
                    d / REQUEST_FILE,
                    f"request is for trial {request.trial_id!r}, but lies in folder {d.name!r}",
                )
            result, bad = None, None
            if (d / RESULT_FILE).exists():
                try:
                    result = read_result(d / RESULT_FILE)
                    check_result_for(request, result, d / RESULT_FILE)
                except RecordError as exc:
                    # e.g. junk, or a result for another request, left by a trial whose
                    # sweep died before checking it: the trial is pending
                    result, bad = None, str(exc)
            sugg = read_json(d / SUGGESTION_FILE) if (d / SUGGESTION_FILE).exists() else {}
            out.append(TrialRecord(int(d.name), d, request, result, sugg, bad, *setup))
        numbers = [r.number for r in out]
        if numbers != list(range(len(numbers))):
            raise StudyError(
                root, f"trial folders must be numbered 0000.. without gaps, found {numbers}"
            )
        return out

    # -- writing ------------------------------------------------------------------------
    def new_trial(
        self, number: int, request: TrialRequest, suggestion: dict[str, Any]
    ) -> TrialRecord:
        """Create trial ``number``: ``suggestion.json`` first, then ``request.json`` (atomic)."""
        d = self.trial_dir(number)
        if (d / REQUEST_FILE).exists():
            raise StudyError(d, "trial already exists")
        d.mkdir(parents=True, exist_ok=True)
        _refuse_links(d.parent)  # trials/ and the trial's folder: made since the sweep began
        for stale in (RESULT_FILE,):  # a folder cut short before its request holds nothing final
            if (d / stale).exists():
                os.replace(d / stale, d / f"{stale}.stale")
        suggestion = {**suggestion, "suggested_at": utc_now()}
        write_json_atomic(d / SUGGESTION_FILE, suggestion)
        write_request(d, request)
        return TrialRecord(
            number, d, request, None, suggestion, None, self.objective_names, self.constraints
        )


def _refuse_links(path: Path) -> None:
    """:func:`records.refuse_links` as a :class:`StudyError` naming the link."""
    try:
        if path.name == TRIALS_DIR and path.is_symlink():
            raise LinkedPathError(path, f"is a symbolic link (to {os.readlink(path)})")
        refuse_links(path, "study folder")
    except LinkedPathError as exc:
        raise StudyError(exc.path, str(exc).split(": ", 1)[1]) from None


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # another user's process
        return True
    return True


def _lock_holders(lock: Path) -> list[tuple[str, str | None, int, bool]]:
    """``(role, trial_id, pid, alive)`` of the processes a lock file names."""
    try:
        text = lock.read_text(errors="replace")
    except OSError:
        return []
    out: list[tuple[str, str | None, int, bool]] = []
    for line in text.splitlines():
        parts = line.split()
        if len(parts) == 1 and parts[0].isdigit():  # a lock file of an older sweep: its pid only
            parts = ["sweep", parts[0]]
        if len(parts) == 2 and parts[0] == "sweep" and parts[1].isdigit():
            out.append(("sweep", None, int(parts[1]), _alive(int(parts[1]))))
        elif len(parts) == 3 and parts[0] == "trial" and parts[2].isdigit():
            out.append(("trial", parts[1], int(parts[2]), _alive(int(parts[2]))))
    return out


def _locked_message(holders: list[tuple[str, str | None, int, bool]], waited_s: float) -> str:
    """Who holds a study lock, in words."""
    alive = [h for h in holders if h[3]]
    sweep = next((h for h in holders if h[0] == "sweep"), None)
    if not alive:
        who = "a process the lock file does not name"
    else:
        who = ", ".join(
            f"sweep pid {pid}" if role == "sweep" else f"trial {tid} (pid {pid})"
            for role, tid, pid, _ in alive
        )
    more = ""
    if sweep is not None and not sweep[3] and any(h[0] == "trial" for h in alive):
        more = (
            f", started by sweep pid {sweep[2]}, which is no longer running (its trials stop "
            "within their grace period; try again then)"
        )
    return f"the study lock is held by {who}{more} (waited {waited_s:g} s)"


#: Identity entries newer than some stored studies: absent from a stored identity, they are
#: not compared (such a study resumes; it is checked on everything it recorded).
IDENTITY_ADDED_LATER = ("variable_map_sha256",)


def _differences(stored: dict[str, Any], new: dict[str, Any]) -> dict[str, tuple[object, object]]:
    """``{key: (stored, new)}`` of the identity entries that differ.

    ``train`` is compared without its execution fields on both sides (a
    stored identity may predate their exclusion).
    """
    stored, new = dict(stored), dict(new)
    for side in (stored, new):
        if isinstance(side.get("train"), dict):
            side["train"] = comparable_train(side["train"])
    keys = sorted(set(stored) | set(new))
    return {
        k: (stored.get(k), new.get(k))
        for k in keys
        if stored.get(k) != new.get(k) and (k in stored or k not in IDENTITY_ADDED_LATER)
    }
