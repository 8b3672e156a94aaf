"""The error hierarchy of :mod:`twin`: typed, carrying data, with clear messages."""

from __future__ import annotations

from pathlib import Path

__all__ = [
    "BuildError",
    "FMUCallError",
    "FMUError",
    "ModelDescriptionError",
    "NonFiniteSignalError",
    "NotAnFMUError",
    "PlatformError",
    "TwinError",
    "UnsupportedFMUError",
    "VariableKindError",
    "VariableMapError",
    "VariableNotFoundError",
]


class TwinError(Exception):
    """Base class of every error raised by :mod:`twin`."""


class BuildError(TwinError, RuntimeError):
    """The twin FMU could not be built. ``exporter`` names the exporter (if one was chosen);
    the message says why, with the tool's own output."""

    def __init__(self, message: str, exporter: str | None = None):
        self.exporter = exporter
        super().__init__(message)


class FMUError(TwinError):
    """Something is wrong with an FMU file. ``path`` names it."""

    def __init__(self, path: str | Path, message: str):
        self.path = Path(path)
        super().__init__(f"{self.path}: {message}")


class NotAnFMUError(FMUError):
    """The file does not exist or is not an FMU (zip) archive."""


class ModelDescriptionError(FMUError):
    """``modelDescription.xml`` is missing or cannot be parsed."""


class UnsupportedFMUError(FMUError):
    """The FMU is of a kind the adapter does not run (model exchange only, FMI 1.0)."""


class PlatformError(FMUError):
    """The FMU has no binary for this platform; ``available`` lists what it has."""

    def __init__(self, path: str | Path, platform: str, available: list[str]):
        self.platform = platform
        self.available = available
        have = ", ".join(available) or "none"
        super().__init__(path, f"no binary for platform '{platform}' (the FMU has: {have})")


def _named_by(map_path: str | Path | None, key: str | None, note: str | None) -> str:
    """`` (named by m.toml [signals.theta]; note)`` or ``""``."""
    if key is None and note is None:
        return ""
    parts = []
    if key is not None:
        parts.append(f"named by {map_path or 'the variable map'} [{key}]")
    if note:
        parts.append(note)
    return " (" + "; ".join(parts) + ")"


class VariableNotFoundError(TwinError, KeyError):
    """A variable name is not in the FMU.

    Attributes:
        fmu: the FMU's label (model name and file).
        name: the name asked for.
        available: ``(name, causality)`` of every variable of the FMU.
        map_path: the variable map that named it, if one did.
        key: where in that map (``"signals.theta"``, ``"parameters.K_sp"``).
        note: how the map was found (e.g. which file was looked for), if worth saying.
    """

    def __init__(
        self,
        fmu: str,
        name: str,
        available: list[tuple[str, str]],
        map_path: str | Path | None = None,
        key: str | None = None,
        note: str | None = None,
    ):
        self.fmu = fmu
        self.name = name
        self.available = available
        self.map_path = Path(map_path) if map_path is not None else None
        self.key = key
        self.note = note
        listing = ", ".join(f"{n} ({c})" for n, c in available[:60])
        if len(available) > 60:
            listing += f", ... ({len(available) - 60} more)"
        super().__init__(
            f"{fmu}: no variable named '{name}'{_named_by(map_path, key, note)}. "
            f"Available: {listing}"
        )

    def __str__(self) -> str:  # KeyError would quote the message
        return self.args[0]


class VariableKindError(TwinError):
    """A variable exists but has the wrong causality or type for its use.

    Attributes:
        fmu, name: the FMU's label and the variable.
        detail: what is wrong (``"has causality 'output', expected input"``).
        map_path, key, note: as for :class:`VariableNotFoundError`.
    """

    def __init__(
        self,
        fmu: str,
        name: str,
        message: str,
        map_path: str | Path | None = None,
        key: str | None = None,
        note: str | None = None,
    ):
        self.fmu = fmu
        self.name = name
        self.detail = message
        self.map_path = Path(map_path) if map_path is not None else None
        self.key = key
        self.note = note
        super().__init__(f"{fmu}: variable '{name}'{_named_by(map_path, key, note)} {message}")


class NonFiniteSignalError(TwinError, RuntimeError):
    """A plant signal is NaN or infinite.

    Attributes:
        time: simulation time [s] of the signal.
        variable: the FMU variable (or, for the Python plant, the signal's name).
        value: the value it had.
        fmu: the FMU's label, ``None`` for the Python plant.
        map_path, key: the variable map and its key that named the variable, if any.
    """

    def __init__(
        self,
        time: float,
        variable: str,
        value: float,
        fmu: str | None = None,
        map_path: str | Path | None = None,
        key: str | None = None,
    ):
        self.time = time
        self.variable = variable
        self.value = value
        self.fmu = fmu
        self.map_path = Path(map_path) if map_path is not None else None
        self.key = key
        where = f"{fmu}: output '{variable}'" if fmu else f"the Python plant's {variable}"
        super().__init__(
            f"non-finite plant signal at t = {time:.6g} s: "
            f"{where}{_named_by(map_path, key, None)} = {value!r}"
        )


class VariableMapError(TwinError):
    """A variable map (TOML) is malformed. ``path`` and ``key`` say where."""

    def __init__(self, path: str | Path | None, message: str, key: str | None = None):
        self.path = Path(path) if path is not None else None
        self.key = key
        where = str(self.path) if self.path else "variable map"
        if key:
            where += f" [{key}]"
        super().__init__(f"{where}: {message}")


class FMUCallError(TwinError):
    """An FMI call failed.

    Attributes:
        fmu: model name (and file) of the FMU.
        call: the FMI function, e.g. ``fmi2DoStep``.
        time: simulation time [s] of the call.
        status: the FMI status code (3 = error, 4 = fatal), if known.
    """

    def __init__(
        self, fmu: str, call: str, time: float, status: int | None = None, detail: str = ""
    ):
        self.fmu = fmu
        self.call = call
        self.time = time
        self.status = status
        labels = {1: "warning", 2: "discard", 3: "error", 4: "fatal", 5: "pending"}
        stat = f" with status {status} ({labels.get(status, '?')})" if status is not None else ""
        more = f": {detail}" if detail else ""
        super().__init__(f"{fmu}: {call} failed{stat} at t = {time:.6g} s{more}")
