"""The error hierarchy of :mod:`records`: typed, carrying data, with clear messages."""

from __future__ import annotations

import dataclasses
import os
from collections.abc import Mapping
from pathlib import Path
from typing import Any, TypeVar

T = TypeVar("T")

__all__ = [
    "ConditioningConfigError",
    "ConfigFieldError",
    "RecordError",
    "RecordsError",
    "TrainConfigError",
]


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


class ConfigFieldError(RecordsError, ValueError):
    """A field of a configuration carried by a request is invalid.

    Attributes:
        field: dotted name of the bad field, e.g. ``"train.batch_size"``.
        reason: what is wrong with it, without the field name.
    """

    def __init__(self, field: str, message: str):
        self.field = field
        self.reason = message
        super().__init__(f"field '{field}': {message}")


class TrainConfigError(ConfigFieldError):
    """A training configuration (:class:`records.TrainConfig`) is invalid."""


class ConditioningConfigError(ConfigFieldError):
    """A conditioning configuration (:class:`records.ConditioningConfig`) is invalid."""


def config_from_mapping(
    cls: type[T], data: Any, prefix: str, error: type[ConfigFieldError], name: str
) -> T:
    """``cls(**data)`` for a frozen config dataclass, with every error naming its dotted field.

    Raises:
        error: ``data`` is not a mapping, has a field ``cls`` does not know, or a value
            ``cls`` refuses; ``field`` is prefixed with ``prefix`` (e.g. ``"train."``), or is
            ``name`` for a ``data`` that is not a mapping and no prefix.
    """
    if not isinstance(data, Mapping):
        raise error(prefix.rstrip(".") or name, f"must be an object, got {type(data).__name__}")
    names = {f.name for f in dataclasses.fields(cls)}
    for key in data:
        if key not in names:
            raise error(f"{prefix}{key}", f"unknown field (known: {', '.join(sorted(names))})")
    try:
        return cls(**dict(data))
    except error as exc:
        raise error(f"{prefix}{exc.field}", exc.reason) from None
