"""The error hierarchy of :mod:`mobo`: typed, carrying data, with clear messages."""

from __future__ import annotations

from pathlib import Path

__all__ = [
    "ConditionedTrialError",
    "StudyConfigError",
    "MoboError",
    "StudyError",
    "StudyLockedError",
    "StudyMismatchError",
    "SweepError",
    "SweepInterrupted",
    "WarmStartError",
]


class MoboError(Exception):
    """Base class of every error raised by :mod:`mobo`."""


class StudyConfigError(MoboError, ValueError):
    """A study config value is missing or bad.

    Attributes:
        field: dotted name of the offending field, e.g. ``study.budget``.
        path: the config file, or ``None`` for values given in code.
    """

    def __init__(self, field: str, message: str, path: str | Path | None = None):
        self.field = field
        self.path = Path(path) if path is not None else None
        where = f"{self.path}: " if self.path else ""
        super().__init__(f"{where}field '{field}': {message}")


class StudyError(MoboError):
    """A study folder is unusable (bad ``study.json``, foreign files, ...). ``path`` names it."""

    def __init__(self, path: str | Path, message: str):
        self.path = Path(path)
        super().__init__(f"{self.path}: {message}")


class StudyMismatchError(StudyError):
    """Resuming a study with a config that differs from the one it was started with.

    Attributes:
        differences: ``{field: (stored, requested)}``.
    """

    def __init__(self, path: str | Path, differences: dict[str, tuple[object, object]]):
        self.differences = differences
        lines = "\n".join(
            f"  {k}: study has {a!r}, now asked {b!r}" for k, (a, b) in differences.items()
        )
        super().__init__(
            path,
            "refusing to resume: the study was started with a different config "
            f"(its trials would not be comparable):\n{lines}\n"
            "Use the original config to resume, another --study folder, or --fresh to "
            "discard this study (it is moved aside, not deleted).",
        )


class StudyLockedError(StudyError):
    """Another sweep process (or a trial it started) holds the study's lock.

    Attributes:
        holders: ``(role, trial_id or None, pid, alive)`` of each process the
            lock file names: the sweep that took the lock and the trials it
            started (they inherit the lock).
    """

    def __init__(
        self,
        path: str | Path,
        message: str,
        holders: list[tuple[str, str | None, int, bool]] | None = None,
    ):
        self.holders = list(holders or [])
        super().__init__(path, message)


class SweepError(MoboError):
    """The sweep cannot go on (e.g. the strategy has nothing to suggest and nothing runs)."""


class SweepInterrupted(MoboError):
    """The sweep got SIGTERM / SIGINT / SIGHUP; its running trials were stopped and stay pending."""

    def __init__(self, signum: int):
        self.signum = signum
        import signal

        super().__init__(
            f"sweep interrupted by {signal.Signals(signum).name}; running trials were stopped "
            "and will be re-run when the same sweep command is run again"
        )


class ConditionedTrialError(SweepError):
    """The conditioned trial of a ``conditioned`` study failed, or left nothing to fine-tune from.

    Attributes:
        trial_id: the conditioned trial.
        error_type: its result's error type (or what is missing).
        detail: the first line of its error message.
    """

    def __init__(self, path: str | Path, trial_id: str, error_type: str, detail: str):
        self.path, self.trial_id = Path(path), trial_id
        self.error_type, self.detail = error_type, detail
        super().__init__(
            f"{self.path}: the conditioned trial {trial_id} failed ({error_type}: {detail}); "
            "its front seeds the study and its policies parent every fine-tuning trial, so the "
            "sweep stops (rerun with --fresh after fixing the cause)"
        )


class WarmStartError(SweepError):
    """A warm start cannot be set up: its parent names no policy file or sha256.

    Attributes:
        path: the parent's trial folder.
        reason: what is missing.
    """

    def __init__(self, path: str | Path, reason: str):
        self.path, self.reason = Path(path), reason
        super().__init__(f"{self.path}: cannot warm-start from this trial: {reason}")
