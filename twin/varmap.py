"""Variable maps: which FMU variable plays which role.

The twin never hard-codes FMU variable names. A variable map, a small TOML
file beside a vendor FMU (``plant.fmu`` -> ``plant.toml``), names the FMU
variables that are the voltage input, the pitch, the pitch rate and,
optionally, the electrical power and the motor currents, and which FMU
parameters stand for the plant parameters of :mod:`twin.plant` (and for the
initial state ``theta0`` / ``omega0``). Format::

    [signals]
    input = "u"                                          # [V]
    theta = { name = "pitch_deg", scale = 0.0174532925 } # SI = scale * FMU value
    omega = "pitch_rate"
    power = "P_el"                                       # optional [W]
    current0 = "i0"                                      # optional [A]
    current1 = "i1"

    [parameters]
    theta0 = "phi_init"

``scale`` converts the FMU's unit to SI (rad, rad/s, V, W, A); the input is
divided by it before it is sent.
"""

from __future__ import annotations

import math
import tomllib
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from .errors import VariableMapError
from .plant import PARAMETER_DOC

__all__ = ["DEFAULT_MAP_PATH", "Signal", "VariableMap", "map_path_for"]

DEFAULT_MAP_PATH = Path(__file__).resolve().parent / "aero2pitch.toml"
_REQUIRED = ("input", "theta", "omega")
_OPTIONAL = ("power", "current0", "current1")
_PARAMETERS = (*PARAMETER_DOC, "theta0", "omega0")


@dataclass(frozen=True)
class Signal:
    """An FMU variable and the factor that converts its value to SI."""

    name: str
    scale: float = 1.0


@dataclass(frozen=True)
class VariableMap:
    """Roles of FMU variables. See the module docstring for the TOML format."""

    input: Signal
    theta: Signal
    omega: Signal
    power: Signal | None = None
    current0: Signal | None = None
    current1: Signal | None = None
    parameters: Mapping[str, str] = field(default_factory=dict)
    source: Path | None = None

    @classmethod
    def default(cls) -> VariableMap:
        """The map of the built-in twin (``twin/aero2pitch.toml``)."""
        return cls.from_toml(DEFAULT_MAP_PATH)

    @classmethod
    def from_toml(cls, path: str | Path) -> VariableMap:
        """Read and check a map file; errors name the file and the key."""
        path = Path(path)
        try:
            data = tomllib.loads(path.read_text(encoding="utf-8"))
        except FileNotFoundError:
            raise VariableMapError(path, "file not found") from None
        except tomllib.TOMLDecodeError as exc:
            raise VariableMapError(path, f"not valid TOML: {exc}") from None
        return cls.from_dict(data, source=path)

    @classmethod
    def from_dict(cls, data: Mapping[str, Any], source: Path | None = None) -> VariableMap:
        """Build from the parsed TOML structure."""
        unknown = set(data) - {"signals", "parameters"}
        if unknown:
            raise VariableMapError(
                source, f"unknown section(s) {sorted(unknown)}; expected [signals], [parameters]"
            )
        signals = data.get("signals")
        if not isinstance(signals, Mapping):
            raise VariableMapError(source, "missing [signals] table", key="signals")
        extra = set(signals) - set(_REQUIRED) - set(_OPTIONAL)
        if extra:
            raise VariableMapError(
                source,
                f"unknown signal(s) {sorted(extra)}; known: {', '.join(_REQUIRED + _OPTIONAL)}",
                key="signals",
            )
        parsed: dict[str, Signal | None] = {}
        for role in _REQUIRED + _OPTIONAL:
            if role not in signals:
                if role in _REQUIRED:
                    raise VariableMapError(
                        source, f"required signal '{role}' is missing", key=f"signals.{role}"
                    )
                parsed[role] = None
                continue
            parsed[role] = _signal(signals[role], source, f"signals.{role}")
        params = data.get("parameters", {})
        if not isinstance(params, Mapping):
            raise VariableMapError(
                source, 'must be a table of name = "FMU variable"', key="parameters"
            )
        for name, value in params.items():
            if name not in _PARAMETERS:
                raise VariableMapError(
                    source,
                    f"unknown plant parameter '{name}'; known: {', '.join(_PARAMETERS)}",
                    key=f"parameters.{name}",
                )
            if not isinstance(value, str) or not value:
                raise VariableMapError(
                    source, "must be an FMU variable name (string)", key=f"parameters.{name}"
                )
        return cls(parameters=dict(params), source=source, **parsed)  # type: ignore[arg-type]

    @property
    def has_power(self) -> bool:
        return self.power is not None

    @property
    def has_currents(self) -> bool:
        return self.current0 is not None and self.current1 is not None


def _signal(value: Any, source: Path | None, key: str) -> Signal:
    if isinstance(value, str):
        name, scale = value, 1.0
    elif isinstance(value, Mapping):
        bad = set(value) - {"name", "scale"}
        if bad or "name" not in value:
            raise VariableMapError(
                source, 'must be a name or { name = "...", scale = number }', key=key
            )
        name, scale = value["name"], value.get("scale", 1.0)
    else:
        raise VariableMapError(
            source, 'must be a name or { name = "...", scale = number }', key=key
        )
    if not isinstance(name, str) or not name:
        raise VariableMapError(source, "variable name must be a non-empty string", key=key)
    if (
        isinstance(scale, bool)
        or not isinstance(scale, (int, float))
        or not math.isfinite(scale)
        or scale == 0
    ):
        raise VariableMapError(
            source, f"scale must be a finite non-zero number, got {scale!r}", key=key
        )
    return Signal(name, float(scale))


def map_path_for(fmu_path: str | Path) -> Path | None:
    """The variable map beside an FMU (same stem, ``.toml``), if it exists."""
    candidate = Path(fmu_path).with_suffix(".toml")
    return candidate if candidate.is_file() else None
