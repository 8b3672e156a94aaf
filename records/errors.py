"""The error hierarchy of :mod:`records`: typed, carrying data, with clear messages."""

from __future__ import annotations

import os
from pathlib import Path

__all__ = ["ConditioningConfigError", "RecordError", "RecordsError", "TrainConfigError"]


class RecordsError(Exception):
    """Base class of every error raised by :mod:`records`."""


class RecordError(RecordsError, ValueError):
    """A record file is missing, not JSON, or does not match its schema.

    Attributes:
        path: the file.
        field: dotted name of the offending field, or ``None``.
    """

    def __init__(self, path: str | os.PathLike[str], message: str, field: str | None = None):
        self.path = Path(path)
        self.field = field
        where = f" (field '{field}')" if field else ""
        super().__init__(f"{self.path}{where}: {message}")


class TrainConfigError(RecordsError, ValueError):
    """A training configuration (:class:`records.TrainConfig`) is invalid.

    Attributes:
        field: dotted name of the bad field, e.g. ``"train.batch_size"``.
        reason: what is wrong with it, without the field name.
    """

    def __init__(self, field: str, message: str):
        self.field = field
        self.reason = message
        super().__init__(f"field '{field}': {message}")


class ConditioningConfigError(RecordsError, ValueError):
    """A conditioning configuration (:class:`records.ConditioningConfig`) is invalid.

    Attributes:
        field: dotted name of the bad field, e.g. ``"conditioning.weights"``.
        reason: what is wrong with it, without the field name.
    """

    def __init__(self, field: str, message: str):
        self.field = field
        self.reason = message
        super().__init__(f"field '{field}': {message}")
