"""The plant as a stepping object: behind an FMU (:class:`FMUPlant`) or in Python (:class:`PythonPlant`).

Both offer the same small interface the environment and the classical
controller use::

    plant.reset(theta0=0.1, omega0=0.0, params={"K_sp": 0.013}) -> Signals
    plant.step(u_volts) -> Signals        # advances plant.dt seconds
    plant.close()

:class:`FMUPlant` resolves its FMU variables through a
:class:`twin.varmap.VariableMap` once, and steps through
:meth:`twin.fmu.FMU.binding`. :class:`PythonPlant` integrates
:mod:`twin.plant` directly, for benchmarks and for tests that need the
physics without an FMU.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path

from .errors import VariableMapError
from .plant import Aero2Params, Aero2Plant
from .varmap import VariableMap, map_path_for

__all__ = ["FMUPlant", "PythonPlant", "Signals", "resolve_fmu"]


@dataclass(frozen=True)
class Signals:
    """Plant signals after a step, in SI units.

    ``power`` is the measured electrical power [W] (from the FMU's power
    output, or ``|u i0| + |u i1|`` from its currents); NaN when the FMU
    reports neither.
    """

    time: float
    theta: float
    omega: float
    u: float
    power: float
    i0: float = math.nan
    i1: float = math.nan


def resolve_fmu(
    fmu: str | Path | None, variable_map: str | Path | VariableMap | None
) -> tuple[Path, VariableMap]:
    """The FMU path and its variable map.

    ``fmu=None`` means the built-in twin (built on demand) with its default
    map. For another FMU the map is ``variable_map`` if given, else the TOML
    beside the FMU, else the built-in twin's default names.
    """
    if fmu is None:
        from .build import default_fmu_path

        path = default_fmu_path()
    else:
        path = Path(fmu)
    if isinstance(variable_map, VariableMap):
        vmap = variable_map
    elif variable_map is not None:
        vmap = VariableMap.from_toml(variable_map)
    else:
        beside = map_path_for(path) if fmu is not None else None
        vmap = VariableMap.from_toml(beside) if beside else VariableMap.default()
    return path, vmap


class FMUPlant:
    """The plant behind any co-simulation FMU, through a variable map.

    Args:
        fmu: FMU path; ``None`` = the built-in twin.
        variable_map: a :class:`VariableMap` or its TOML path; default: the
            TOML beside the FMU, else the built-in names.
        dt: communication step [s].
        params: plant parameters (names of :mod:`twin.plant`) set at every
            reset; each must be mapped in ``[parameters]``.

    Raises:
        twin.errors.TwinError: bad FMU, unknown or ill-typed variables.
    """

    def __init__(
        self,
        fmu: str | Path | None = None,
        variable_map: str | Path | VariableMap | None = None,
        dt: float = 0.1,
        params: Mapping[str, float] | None = None,
    ):
        from .fmu import FMU

        if not (dt > 0 and math.isfinite(dt)):
            raise ValueError(f"dt must be a positive number of seconds, got {dt!r}")
        self.path, self.vmap = resolve_fmu(fmu, variable_map)
        self.dt = float(dt)
        self.fmu = FMU(self.path)
        try:
            m = self.vmap
            outs = [m.theta, m.omega] + [
                s for s in (m.power, m.current0, m.current1) if s is not None
            ]
            self._out_scales = [s.scale for s in outs]
            self._binding = self.fmu.binding([m.input.name], [s.name for s in outs])
            for theirs in m.parameters.values():
                self.fmu.require(theirs, ("parameter", "input", "local", "structuralParameter"))
            self._base_params = dict(params or {})
            self._check_params(self._base_params)
        except Exception:
            self.fmu.close()
            raise
        self._in_scale = m.input.scale
        self._has_power = m.power is not None
        self._has_currents = m.has_currents
        self._last: Signals | None = None

    def _check_params(self, params: Mapping[str, float]) -> None:
        for name in params:
            if name not in self.vmap.parameters:
                where = self.vmap.source or "the default variable map"
                raise VariableMapError(
                    self.vmap.source,
                    f"plant parameter '{name}' is not mapped to an FMU variable (add it to [parameters] of {where})",
                    key=f"parameters.{name}",
                )

    @property
    def power_available(self) -> bool:
        """Whether the FMU reports power or both currents."""
        return self._has_power or self._has_currents

    @property
    def supports_initial_state(self) -> bool:
        """Whether ``theta0`` and ``omega0`` are mapped (initial-state randomization)."""
        return "theta0" in self.vmap.parameters and "omega0" in self.vmap.parameters

    def reset(
        self, theta0: float = 0.0, omega0: float = 0.0, params: Mapping[str, float] | None = None
    ) -> Signals:
        """Re-initialize the FMU at ``t = 0`` with this initial state and parameters."""
        values = dict(self._base_params)
        values.update(params or {})
        self._check_params(values)
        m = self.vmap
        start = {m.parameters[k]: float(v) for k, v in values.items()}
        for name, value in (("theta0", theta0), ("omega0", omega0)):
            if name in m.parameters:
                start[m.parameters[name]] = float(value) / (
                    m.theta.scale if name == "theta0" else m.omega.scale
                )
            elif value != 0.0:
                raise VariableMapError(
                    m.source,
                    f"a non-zero {name} needs '{name}' mapped in [parameters]",
                    key=f"parameters.{name}",
                )
        start[m.input.name] = 0.0
        self.fmu.initialize(start)
        return self._signals(self._binding.read(), 0.0)

    def step(self, u: float) -> Signals:
        """Hold ``u`` [V] for one step ``dt``; the signals at the end of the step."""
        raw = self._binding.step((u / self._in_scale,), self.dt)
        return self._signals(raw, u)

    def _signals(self, raw: tuple[float, ...], u: float) -> Signals:
        vals = [r * s for r, s in zip(raw, self._out_scales, strict=True)]
        theta, omega = vals[0], vals[1]
        k = 2
        power = i0 = i1 = math.nan
        if self._has_power:
            power = vals[k]
            k += 1
        if self._has_currents:
            i0, i1 = vals[k], vals[k + 1]
            if not self._has_power:
                power = abs(u * i0) + abs(u * i1)
        return Signals(self.fmu.time, theta, omega, u, power, i0, i1)

    def close(self) -> None:
        self.fmu.close()

    def __enter__(self) -> FMUPlant:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


class PythonPlant:
    """:mod:`twin.plant` with the :class:`FMUPlant` interface (no FMU, no fmpy)."""

    power_available = True
    supports_initial_state = True

    def __init__(
        self, dt: float = 0.1, params: Mapping[str, float] | None = None, inner_step: float = 0.01
    ):
        if not (dt > 0 and math.isfinite(dt)):
            raise ValueError(f"dt must be a positive number of seconds, got {dt!r}")
        self.dt = float(dt)
        self._base_params = dict(params or {})
        self._inner_step = inner_step
        self._plant = Aero2Plant(Aero2Params(**self._base_params), inner_step=inner_step)

    def reset(
        self, theta0: float = 0.0, omega0: float = 0.0, params: Mapping[str, float] | None = None
    ) -> Signals:
        values = dict(self._base_params)
        values.update(params or {})
        self._plant = Aero2Plant(
            Aero2Params(**values), inner_step=self._inner_step, theta0=theta0, omega0=omega0
        )
        p = self._plant
        return Signals(0.0, p.theta, p.omega, 0.0, p.power, p.i0, p.i1)

    def step(self, u: float) -> Signals:
        p = self._plant
        p.step(u, self.dt)
        return Signals(p.time, p.theta, p.omega, u, p.power, p.i0, p.i1)

    def close(self) -> None:
        pass

    def __enter__(self) -> PythonPlant:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
