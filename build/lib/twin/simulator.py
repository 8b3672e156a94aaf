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
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import NamedTuple

from .errors import NonFiniteSignalError, VariableKindError, VariableMapError, VariableNotFoundError
from .plant import Aero2Params, Aero2Plant
from .varmap import DEFAULT_MAP_PATH, VariableMap, map_path_for

__all__ = ["FMUPlant", "PythonPlant", "Signals", "resolve_fmu"]

_isfinite = math.isfinite
_NAN = math.nan


# A NamedTuple, not a frozen dataclass: one is built per plant step, and a
# frozen dataclass's __init__ (object.__setattr__ per field) costs several
# times more, a sizeable part of a C FMU step.
class Signals(NamedTuple):
    """Plant signals after a step, in SI units.

    ``power`` [W] is the electrical power over the step, as the plant's
    ``power_definition`` says: ``"step_mean"``, the mean over the step
    (``(energy(t) - energy(t - dt)) / dt`` from an energy output, or an FMU
    power output of kind ``"mean"``), or ``"sampled"``, the value at the end of
    the step (a sampled power output, or ``|u i0| + |u i1|`` from the
    currents); NaN when the FMU reports none of these. After a reset (no
    step yet) it is the sampled value at ``t = 0`` where one is known, else
    0 (no energy drawn yet). ``power_sampled`` [W] is the value at the end
    of the step (NaN if unknown), ``energy`` [J] the energy drawn since the
    reset (NaN if unknown). ``i0``, ``i1`` [A] are the armature currents and
    ``w0``, ``w1`` [rad/s] the rotor speeds at the end of the step (NaN
    where the plant does not report them). Every value the plant read is
    finite: a NaN or infinite one raises
    :class:`twin.errors.NonFiniteSignalError` instead.
    """

    time: float
    theta: float
    omega: float
    u: float
    power: float
    i0: float = _NAN
    i1: float = _NAN
    power_sampled: float = _NAN
    energy: float = _NAN
    w0: float = _NAN
    w1: float = _NAN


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


def _map_note(fmu: str | Path | None, variable_map: object, path: Path) -> str | None:
    """What to say about the map's origin in an error: the file looked for, when none was found."""
    if fmu is None or variable_map is not None or map_path_for(path) is not None:
        return None
    return (
        f"no variable map beside the FMU: {path.with_suffix('.toml')} was looked for, "
        f"so the built-in twin's names ({DEFAULT_MAP_PATH.name}) were used"
    )


#: Causalities a mapped plant parameter may have.
_PARAMETER_CAUSALITIES = ("parameter", "input", "local", "structuralParameter")


class FMUPlant:
    """The plant behind any co-simulation FMU, through a variable map.

    Args:
        fmu: FMU path; ``None`` = the built-in twin.
        variable_map: a :class:`VariableMap` or its TOML path; default: the
            TOML beside the FMU, else the built-in names.
        dt: communication step [s].
        params: plant parameters (names of :mod:`twin.plant`) set at every
            reset; each must be mapped in ``[parameters]``.
        speeds: read the rotor speeds where the map names them (``False``
            leaves them NaN and saves their reading, for callers that do not
            use them).

    Raises:
        twin.errors.TwinError: bad FMU, unknown or ill-typed variables (the
            error names the map file and its key, e.g. ``[signals.theta]``,
            besides the FMU).

    Every output read from the FMU is checked: a NaN or infinite value
    raises :class:`twin.errors.NonFiniteSignalError` naming the FMU, the
    variable, the map key and the simulation time.
    """

    def __init__(
        self,
        fmu: str | Path | None = None,
        variable_map: str | Path | VariableMap | None = None,
        dt: float = 0.1,
        params: Mapping[str, float] | None = None,
        speeds: bool = True,
    ):
        from .fmu import FMU

        if not (dt > 0 and math.isfinite(dt)):
            raise ValueError(f"dt must be a positive number of seconds, got {dt!r}")
        self.path, self.vmap = resolve_fmu(fmu, variable_map)
        self.dt = float(dt)
        self._note = _map_note(fmu, variable_map, self.path)
        self.fmu = FMU(self.path)
        try:
            m = self.vmap
            roles = [("theta", m.theta), ("omega", m.omega)]
            roles += [
                (role, sig)
                for role, sig in (
                    ("power", m.power),
                    ("energy", m.energy),
                    ("current0", m.current0),
                    ("current1", m.current1),
                    ("speed0", m.speed0 if speeds else None),
                    ("speed1", m.speed1 if speeds else None),
                )
                if sig is not None
            ]
            self._require(m.input.name, ("input",), "signals.input")
            for role, sig in roles:
                self._require(sig.name, ("output", "local"), f"signals.{role}")
            self._roles = [role for role, _ in roles]
            self._names = [sig.name for _, sig in roles]
            self._out_scales = [sig.scale for _, sig in roles]
            self._binding = self.fmu.binding([m.input.name], self._names)
            for ours, theirs in m.parameters.items():
                self._require(theirs, _PARAMETER_CAUSALITIES, f"parameters.{ours}")
            self._base_params = dict(params or {})
            self._check_params(self._base_params)
        except Exception:
            self.fmu.close()
            raise
        self._in_scale = m.input.scale
        self._unscaled = all(sc == 1.0 for sc in self._out_scales)
        index = {role: k for k, role in enumerate(self._roles)}
        self._i_power = index.get("power", -1)
        self._power_is_mean = m.power is not None and m.power.kind == "mean"
        self._i_energy = index.get("energy", -1)
        self._i_current = index.get("current0", -1) if m.has_currents else -1
        self._i_speed = index.get("speed0", -1) if m.has_speeds and speeds else -1
        self._definition = m.power_definition
        self._energy = 0.0  # [J] at the last communication point

    def _require(self, name: str, causalities: tuple[str, ...], key: str) -> None:
        """``fmu.require``, its error naming the map file and key that named the variable."""
        try:
            self.fmu.require(name, causalities)
        except VariableNotFoundError as exc:
            raise VariableNotFoundError(
                exc.fmu, exc.name, exc.available, self.vmap.source, key, self._note
            ) from None
        except VariableKindError as exc:
            raise VariableKindError(
                exc.fmu, exc.name, exc.detail, self.vmap.source, key, self._note
            ) from None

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
        """Whether the FMU reports power, energy or both currents."""
        return self._definition is not None

    @property
    def power_definition(self) -> str | None:
        """What :attr:`Signals.power` is: ``"step_mean"``, ``"sampled"`` or ``None`` (no power)."""
        return self._definition

    @property
    def sampled_power_available(self) -> bool:
        """Whether :attr:`Signals.power_sampled` is known (a sampled power or both currents)."""
        return self.vmap.has_sampled_power

    @property
    def supports_initial_state(self) -> bool:
        """Whether ``theta0`` and ``omega0`` are mapped (initial-state randomization)."""
        return "theta0" in self.vmap.parameters and "omega0" in self.vmap.parameters

    @property
    def currents_available(self) -> bool:
        """Whether :attr:`Signals.i0` and :attr:`Signals.i1` are known (both currents mapped)."""
        return self.vmap.has_currents

    @property
    def speeds_available(self) -> bool:
        """Whether :attr:`Signals.w0` and :attr:`Signals.w1` are known (both speeds mapped and read)."""
        return self._i_speed >= 0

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
        return self._signals(self._binding.read(), 0.0, reset=True)

    def step(self, u: float) -> Signals:
        """Hold ``u`` [V] for one step ``dt``; the signals at the end of the step."""
        raw = self._binding.step((u / self._in_scale,), self.dt)
        return self._signals(raw, u)

    def _signals(self, raw: tuple[float, ...], u: float, reset: bool = False) -> Signals:
        vals = (
            raw if self._unscaled else [r * s for r, s in zip(raw, self._out_scales, strict=True)]
        )
        # One check for all: a NaN or an infinity anywhere makes the sum non-finite.
        if not _isfinite(sum(vals)):
            self._raise_non_finite(vals)
        sampled = mean = energy = i0 = i1 = w0 = w1 = _NAN
        if self._i_current >= 0:
            i0, i1 = vals[self._i_current], vals[self._i_current + 1]
            sampled = abs(u * i0) + abs(u * i1)
        if self._i_speed >= 0:
            w0, w1 = vals[self._i_speed], vals[self._i_speed + 1]
        if self._i_power >= 0:
            if self._power_is_mean:
                mean = vals[self._i_power]
            else:
                sampled = vals[self._i_power]
        if self._i_energy >= 0:
            energy = vals[self._i_energy]
            mean = (energy - self._energy) / self.dt
            self._energy = energy
        if self._definition != "step_mean":
            power = sampled
        elif reset:  # no step yet: the power at t = 0 where known, else none drawn
            power = sampled if sampled == sampled else 0.0
        else:
            power = mean
        return Signals(self.fmu.time, vals[0], vals[1], u, power, i0, i1, sampled, energy, w0, w1)

    def _raise_non_finite(self, vals: Sequence[float]) -> None:
        """Raise for the first non-finite value (a sum of finite values may overflow: then none)."""
        for k, v in enumerate(vals):
            if not _isfinite(v):
                raise NonFiniteSignalError(
                    self.fmu.time,
                    self._names[k],
                    v,
                    f"{self.fmu.model_name} ({self.path.name})",
                    self.vmap.source,
                    f"signals.{self._roles[k]}",
                )

    def close(self) -> None:
        self.fmu.close()

    def __enter__(self) -> FMUPlant:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


class PythonPlant:
    """:mod:`twin.plant` with the :class:`FMUPlant` interface (no FMU, no fmpy)."""

    power_available = True
    sampled_power_available = True
    power_definition = "step_mean"
    supports_initial_state = True
    currents_available = True
    speeds_available = True

    def __init__(
        self, dt: float = 0.1, params: Mapping[str, float] | None = None, inner_step: float = 0.01
    ):
        if not (dt > 0 and math.isfinite(dt)):
            raise ValueError(f"dt must be a positive number of seconds, got {dt!r}")
        self.dt = float(dt)
        self._base_params = dict(params or {})
        self._inner_step = inner_step
        self._plant = Aero2Plant(Aero2Params(**self._base_params), inner_step=inner_step)
        self._energy = 0.0

    def reset(
        self, theta0: float = 0.0, omega0: float = 0.0, params: Mapping[str, float] | None = None
    ) -> Signals:
        values = dict(self._base_params)
        values.update(params or {})
        self._plant = Aero2Plant(
            Aero2Params(**values), inner_step=self._inner_step, theta0=theta0, omega0=omega0
        )
        p = self._plant
        self._energy = p.energy
        return self._checked(
            Signals(0.0, p.theta, p.omega, 0.0, p.power, p.i0, p.i1, p.power, p.energy, p.w0, p.w1)
        )

    def step(self, u: float) -> Signals:
        p = self._plant
        p.step(u, self.dt)
        energy = p.energy
        mean = (energy - self._energy) / self.dt  # as FMUPlant computes it from the FMU's energy
        self._energy = energy
        return self._checked(
            Signals(p.time, p.theta, p.omega, u, mean, p.i0, p.i1, p.power, energy, p.w0, p.w1)
        )

    @staticmethod
    def _checked(s: Signals) -> Signals:
        total = s.theta + s.omega + s.power + s.power_sampled + s.energy + s.i0 + s.i1
        if not _isfinite(total + s.w0 + s.w1):
            for name in (
                "theta",
                "omega",
                "power",
                "power_sampled",
                "energy",
                "i0",
                "i1",
                "w0",
                "w1",
            ):
                value = getattr(s, name)
                if not _isfinite(value):
                    raise NonFiniteSignalError(s.time, name, value)
        return s

    def close(self) -> None:
        pass

    def __enter__(self) -> PythonPlant:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
