"""The error hierarchy of :mod:`rl`: typed, carrying data, with clear messages."""

from __future__ import annotations

from pathlib import Path

__all__ = [
    "ChecksumError",
    "TrialConfigError",
    "FMUChecksumError",
    "NonFiniteError",
    "NotConditionedError",
    "ParentPolicyError",
    "PickledPolicyError",
    "PolicyFileError",
    "PolicyNotFoundError",
    "RLError",
    "TrainingTimeoutError",
    "TrialInterrupted",
    "VariableMapChecksumError",
]


class RLError(Exception):
    """Base class of every error raised by :mod:`rl`."""


class TrialConfigError(RLError, ValueError):
    """A training or env configuration is invalid.

    Attributes:
        field: dotted name of the bad field, e.g. ``"train.batch_size"``.
    """

    def __init__(self, field: str, message: str):
        self.field = field
        super().__init__(f"field '{field}': {message}")


class ChecksumError(RLError):
    """A file's sha256 differs from the one the request names (``path``, ``expected``, ``actual``)."""

    def __init__(self, path: str | Path, expected: str, actual: str):
        self.path = Path(path)
        self.expected = expected
        self.actual = actual
        super().__init__(f"{self.path}: sha256 is {actual}, the request expects {expected}")


class FMUChecksumError(ChecksumError):
    """The FMU file's sha256 differs from the request's ``fmu_sha256``."""


class VariableMapChecksumError(ChecksumError):
    """The variable map's sha256 differs from the request's ``variable_map_sha256``."""


class NonFiniteError(RLError):
    """Training or evaluation produced NaN or infinity.

    Attributes:
        what: which quantity (``"reward"``, ``"observation"``, ``"power_w"``...).
        step: the environment step (training timesteps or validation step).
    """

    def __init__(self, what: str, step: int):
        self.what = what
        self.step = step
        super().__init__(f"non-finite {what} at step {step}")


class TrainingTimeoutError(RLError):
    """Training exceeded ``TrainConfig.max_train_seconds``."""

    def __init__(self, limit_s: float, steps: int):
        self.limit_s = limit_s
        self.steps = steps
        super().__init__(f"training exceeded its {limit_s:g} s wall-time limit after {steps} steps")


class TrialInterrupted(RLError):
    """The trial received SIGTERM or SIGINT. ``signal_name`` says which (e.g. ``"SIGTERM"``)."""

    def __init__(self, signal_name: str):
        self.signal_name = signal_name
        super().__init__(f"interrupted by {signal_name}")

    @property
    def signum(self) -> int:
        """The signal's number (SIGINT's for a name that is not a signal)."""
        import signal

        try:
            return int(signal.Signals[self.signal_name])
        except KeyError:
            return int(signal.SIGINT)


class PolicyNotFoundError(RLError):
    """``rl evaluate`` found no saved policy in the trial folder."""

    def __init__(self, path: str | Path):
        self.path = Path(path)
        super().__init__(f"{self.path}: no saved policy (train the trial first)")


class PolicyFileError(RLError):
    """A saved policy's file is missing beside its partner, damaged, or not of this format.

    Attributes:
        path: the file (or the policy's folder).
        reason: what is wrong, and what to do.
    """

    def __init__(self, path: str | Path, reason: str):
        self.path = Path(path)
        self.reason = reason
        super().__init__(f"{self.path}: {reason}")


class PickledPolicyError(PolicyFileError):
    """A policy saved in the old, pickled format (``policy.zip``, ``vecnormalize.pkl``).

    It is never loaded: unpickling runs whatever code the file names.
    ``python -m rl convert`` rewrites it once, on the user's word.

    Attributes:
        path: the policy's folder.
        files: the pickled files found there.
        trial_dir: the trial folder to convert.
    """

    def __init__(self, path: str | Path, files: list[str], trial_dir: str | Path):
        self.files = list(files)
        self.trial_dir = Path(trial_dir)
        super().__init__(
            path,
            f"a policy saved as pickle ({', '.join(self.files)}) is not loaded, since unpickling "
            f"runs code; if you trust this folder, convert it once with "
            f"`python -m rl convert {self.trial_dir}`",
        )


class NotConditionedError(RLError):
    """A front was asked of a policy that does not observe alpha.

    Attributes:
        path: the policy's folder.
        reason: why it cannot be evaluated across alphas.
    """

    def __init__(self, path: str | Path, reason: str):
        self.path = Path(path)
        self.reason = reason
        super().__init__(f"{self.path}: {reason}")


class ParentPolicyError(RLError):
    """A warm start's parent policy is missing, altered or does not fit this trial.

    Attributes:
        path: the parent's policy file.
        problem: ``"missing"``, ``"sha256"``, ``"format"`` (a damaged or pickled policy
            file), ``"observation"``, ``"action"``, ``"network"``, ``"normalize"`` or ``"record"``.
        expected, actual: what the request or this trial needs, and what the parent has
            (sha256 digests, observation shapes, network widths; ``None`` when not applicable).
    """

    def __init__(
        self,
        path: str | Path,
        problem: str,
        message: str,
        expected: object = None,
        actual: object = None,
    ):
        self.path = Path(path)
        self.problem = problem
        self.expected = expected
        self.actual = actual
        super().__init__(f"parent policy {self.path}: {message}")
