"""Configuration of :class:`twin.env.Aero2PitchEnv`: a frozen, validated, JSON-able dataclass.

:class:`EnvConfig` goes verbatim into trial records (:meth:`EnvConfig.to_dict`)
and comes back with :meth:`EnvConfig.from_dict`; every invalid value raises
:class:`EnvConfigError` naming the field. Defaults are the RL problem of
``docs/plant.md``.
"""

from __future__ import annotations

import math
import os
from collections.abc import Mapping
from dataclasses import dataclass, fields, replace
from typing import Any

from .errors import TwinError
from .plant import PARAMETER_DOC
from .references import REFERENCE_KINDS, VALIDATION_DURATION_S

__all__ = [
    "ACTION_MODES",
    "BACKENDS",
    "ERROR_INTEGRAL_SCALE_RAD_S",
    "EnvConfig",
    "EnvConfigError",
    "I_MAX_A",
    "OBSERVE_EXTRA",
    "OMEGA_MAX_RAD_S",
    "PITCH_OBSERVATIONS",
    "POWER_MODELS",
    "P_MAX_W",
    "RESIDUAL_V",
    "ROTOR_SPEED_MAX_RAD_S",
    "THETA_SCALE_RAD",
    "U_MAX_V",
    "VALIDATION_SETTINGS",
    "WEIGHT_TOLERANCE",
]

#: Action scale: action 1.0 is this voltage [V] (plant.md, Quanser maximum).
U_MAX_V: float = 24.0
#: Amplifier current limit [A] used for the power normalization.
I_MAX_A: float = 2.0
#: Power normalization ``P_max = 2 u_max i_max`` [W]: both motors at the limits.
P_MAX_W: float = 2.0 * U_MAX_V * I_MAX_A
#: Angle scale [rad] of the observation and of the tracking error (90 deg).
THETA_SCALE_RAD: float = math.pi / 2.0
#: Default pitch-rate scale [rad/s]: about the largest rate full thrust builds up
#: between -90 and +90 deg (5.3 rad/s), rounded up to one turn per second.
OMEGA_MAX_RAD_S: float = 2.0 * math.pi

#: How far ``alpha + wear_weight`` may exceed 1 (rounding of a point of the weight simplex).
WEIGHT_TOLERANCE: float = 1e-9

#: The validation episode (docs/plant.md): the fixed 80 s profile from rest at 0, with the
#: actuator signals in ``info`` (what every trial's objectives are measured on).
VALIDATION_SETTINGS: dict[str, Any] = {
    "reference": "validation",
    "init_theta_deg": 0.0,
    "episode_seconds": 80.0,
    "actuator_info": True,
}

#: How the env's power ``P`` is obtained (``EnvConfig.power_model``).
POWER_MODELS: tuple[str, ...] = ("measured", "step_mean", "sampled", "stall")
BACKENDS: tuple[str, ...] = ("fmu", "python")
#: How the env observes the pitch (``EnvConfig.pitch_observation``).
PITCH_OBSERVATIONS: tuple[str, ...] = ("clipped", "sincos")
#: The optional observation entries (``EnvConfig.observe_extra``), in the order the observation
#: holds them whatever order the config names them in; ``"rotor_speed"`` is two entries.
OBSERVE_EXTRA: tuple[str, ...] = ("error_integral", "prev_action", "rotor_speed")
#: The observed error integral is ``integral(theta_ref - theta) dt / this``, clipped [rad s]:
#: 1 rad s is e.g. a 0.1 rad (5.7 deg) error held for 10 s.
ERROR_INTEGRAL_SCALE_RAD_S: float = 1.0
#: The observed rotor speeds are ``w / this``, clipped [rad/s]: above the steady speed of the
#: nominal rotor at 24 V (``rotor_gain * 24 V`` = 414 rad/s, :func:`twin.control.rotor_gain`).
ROTOR_SPEED_MAX_RAD_S: float = 450.0
#: What the action means (``EnvConfig.action_mode``): ``"direct"`` (``u = 24 a``) or
#: ``"residual_pid"`` (``u = clip(u_pid + residual_v a, -24, 24)``).
ACTION_MODES: tuple[str, ...] = ("direct", "residual_pid")
#: Default ``EnvConfig.residual_v`` [V]: the bound of the policy's correction to the PID.
RESIDUAL_V: float = 6.0


class EnvConfigError(TwinError, ValueError):
    """An invalid environment configuration. ``field`` names the culprit, ``reason`` says why."""

    def __init__(self, field_name: str, message: str):
        self.field = field_name
        self.reason = message
        super().__init__(f"EnvConfig.{field_name}: {message}")


def _real(name: str, value: Any) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise EnvConfigError(name, f"must be a number, got {type(value).__name__} {value!r}")
    value = float(value)
    if not math.isfinite(value):
        raise EnvConfigError(name, f"must be finite, got {value!r}")
    return value


def _positive(name: str, value: Any) -> float:
    value = _real(name, value)
    if value <= 0:
        raise EnvConfigError(name, f"must be positive, got {value!r}")
    return value


def _path_or_none(name: str, value: Any) -> str | None:
    if value is None:
        return None
    if isinstance(value, os.PathLike):
        value = os.fspath(value)
    if not isinstance(value, str) or not value:
        raise EnvConfigError(name, f"must be a path (string) or None, got {value!r}")
    return value


def _choice(name: str, value: Any, choices: tuple[str, ...]) -> str:
    if value not in choices:
        raise EnvConfigError(name, f"must be one of {', '.join(map(repr, choices))}, got {value!r}")
    return value


def _plant_param_name(name: str, key: Any) -> str:
    if key not in PARAMETER_DOC:
        raise EnvConfigError(
            name, f"unknown plant parameter {key!r}; known: {', '.join(PARAMETER_DOC)}"
        )
    return key


@dataclass(frozen=True)
class EnvConfig:
    """Everything that defines an :class:`~twin.env.Aero2PitchEnv`.

    Frozen; build variants with :func:`dataclasses.replace`. Invalid values
    raise :class:`EnvConfigError` (a ``ValueError``) naming the field.
    """

    alpha: float
    """Reward weight in [0, 1]: 0 = tracking only, 1 = energy only."""
    wear_weight: float = 0.0
    """Weight of the wear term ``d`` (the normalized voltage change per step), in [0, 1 - alpha];
    the tracking weight is ``1 - alpha - wear_weight``. 0 = the paper's two-term reward."""
    fmu: str | None = None
    """FMU path; ``None`` = the built-in twin (built on first use). Only with ``backend="fmu"``."""
    variable_map: str | None = None
    """Variable-map TOML of the FMU; ``None`` = the TOML beside the FMU, else the built-in names."""
    backend: str = "fmu"
    """``"fmu"`` (through fmpy) or ``"python"`` (:class:`twin.simulator.PythonPlant`, for benchmarks)."""
    dt: float = 0.1
    """Agent step = FMU communication step [s] (10 Hz)."""
    episode_seconds: float = 200.0
    """Episode length [s]; a multiple of ``dt``. At most 80 s with ``reference="validation"``."""
    reference: str = "train"
    """``"train"`` (random steps, seeded), ``"validation"`` (the fixed 80 s profile), ``"sine"``,
    or ``"test"`` (the held-out test set; ``reset(options={"episode": k})`` picks episode k)."""
    init_theta_deg: float = 40.0
    """Initial pitch drawn uniformly in +-this [deg] each episode; 0 = start at rest at 0."""
    param_ranges: dict[str, tuple[float, float]] | None = None
    """Plant parameters (:mod:`twin.plant` names) drawn uniformly in ``(low, high)`` each episode."""
    params: dict[str, float] | None = None
    """Fixed plant parameter values (a calibrated twin), applied every episode."""
    power_model: str = "measured"
    """Where ``P`` comes from. ``"measured"``: the FMU's power, the mean over each step where it
    reports energy (or a step-mean power), else sampled at the end of each step (a sampled power
    output, or ``|u0 i0| + |u1 i1|`` from its currents). ``"step_mean"``: the mean over each step,
    an error if the FMU cannot give it. ``"sampled"``: the value at the end of each step even if
    the mean is known. ``"stall"``: ``(u0^2 + u1^2) / R_m``, constant over a step (zero-order hold)."""
    voltage_rate_limit_v_per_s: float | None = None
    """Safety layer: the largest voltage change the FMU receives, [V/s] (``|u_k - u_k-1| <=
    this * dt``, from ``u = 0`` before the first step); ``None`` = no limit."""
    current_limit_a: float | None = None
    """Safety layer: the voltage is clipped so that both armature currents stay within +-this
    [A] over each step (needs the rotor speeds in the variable map); ``None`` = no limit."""
    actuator_info: bool = False
    """Add the actuator signals to every step's ``info``: ``d_norm`` and the armature currents at
    the start and at the end of the step (``EnvConfig.validation`` and the trial's validation env
    turn it on; off, training pays nothing for them)."""
    omega_max: float = OMEGA_MAX_RAD_S
    """Pitch-rate scale of the observation [rad/s]; faster rates are clipped to +-1."""
    pitch_observation: str = "clipped"
    """How the observation holds the pitch. ``"clipped"``: ``theta / (pi/2)`` clipped to [-1, 1],
    one entry (the paper's; every pitch beyond +-90 deg looks the same). ``"sincos"``:
    ``sin theta`` and ``cos theta``, two entries that tell every angle apart (a beam driven past
    90 deg, or spinning, still sees where it is); the observation then has one entry more."""
    observe_alpha: bool = False
    """Append the episode's alpha to the observation, scaled to [-1, 1] as ``2 alpha - 1``
    (for alpha-conditioned policies); the observation then has 4 entries instead of 3."""
    observe_wear: bool = False
    """Also append the episode's wear weight, as ``2 wear_weight - 1``, after alpha (for policies
    conditioned on a point of the weight simplex; needs ``observe_alpha``): 5 entries."""
    observe_extra: tuple[str, ...] = ()
    """Extra observation entries, any of :data:`OBSERVE_EXTRA`, each at most once; they follow
    the reference (before alpha) in the order of :data:`OBSERVE_EXTRA` whatever order they are
    given in (stored in that order). ``"error_integral"``: the integral of
    ``theta_ref - theta`` over the episode [rad s] (the pairs the reward scores, 0 at reset) over
    :data:`ERROR_INTEGRAL_SCALE_RAD_S`, clipped to [-1, 1]. ``"prev_action"``: the previous
    action after clipping to [-1, 1] (before the safety layer and, with ``"residual_pid"``, the
    policy's action, not the voltage), 0 after reset. ``"rotor_speed"``: both rotor speeds at the
    end of the step over :data:`ROTOR_SPEED_MAX_RAD_S`, clipped (two entries; needs the speeds
    in the variable map)."""
    action_mode: str = "direct"
    """``"direct"``: the voltage is ``u = 24 a``. ``"residual_pid"``: ``u = clip(u_pid + residual_v
    a, -24, 24)`` with ``u_pid`` the voltage of a :class:`twin.control.PitchPID` (default gains,
    nominal plant, reset at every env reset) fed with the pitch, rate and reference at the start
    of the step; ``a = 0`` reproduces the PID's closed loop. The safety layer acts on ``u``."""
    residual_v: float = RESIDUAL_V
    """``action_mode="residual_pid"``: the bound of the policy's correction [V] (> 0)."""

    def __post_init__(self) -> None:
        set_ = object.__setattr__
        alpha = _real("alpha", self.alpha)
        if not 0.0 <= alpha <= 1.0:
            raise EnvConfigError("alpha", f"must lie in [0, 1], got {alpha!r}")
        set_(self, "alpha", alpha)
        self._check_actuator_fields()
        set_(self, "fmu", _path_or_none("fmu", self.fmu))
        set_(self, "variable_map", _path_or_none("variable_map", self.variable_map))
        _choice("backend", self.backend, BACKENDS)
        if self.backend == "python":
            for name in ("fmu", "variable_map"):
                if getattr(self, name) is not None:
                    raise EnvConfigError(
                        name, "is only used with backend='fmu' (the python backend has no FMU)"
                    )
        dt = _positive("dt", self.dt)
        set_(self, "dt", dt)
        seconds = _positive("episode_seconds", self.episode_seconds)
        set_(self, "episode_seconds", seconds)
        steps = seconds / dt
        if abs(steps - round(steps)) > 1e-6 * max(1.0, steps) or round(steps) < 1:
            raise EnvConfigError(
                "episode_seconds",
                f"must be a whole number of steps dt = {dt:g} s, got {seconds:g} s",
            )
        _choice("reference", self.reference, REFERENCE_KINDS)
        if self.reference in ("validation", "test") and round(steps) > round(
            VALIDATION_DURATION_S / dt
        ):
            raise EnvConfigError(
                "episode_seconds",
                f"the {self.reference} profile lasts {VALIDATION_DURATION_S:g} s; got {seconds:g} s "
                "(use episode_seconds=80.0, or EnvConfig.validation(alpha))",
            )
        theta = _real("init_theta_deg", self.init_theta_deg)
        if not 0.0 <= theta <= 180.0:
            raise EnvConfigError("init_theta_deg", f"must lie in [0, 180] deg, got {theta!r}")
        set_(self, "init_theta_deg", theta)
        set_(self, "param_ranges", self._check_ranges(self.param_ranges))
        set_(self, "params", self._check_params(self.params))
        if self.param_ranges and self.params:
            both = sorted(set(self.param_ranges) & set(self.params))
            if both:
                raise EnvConfigError(
                    "param_ranges", f"{both} also fixed in params; give each parameter once"
                )
        _choice("power_model", self.power_model, POWER_MODELS)
        set_(self, "omega_max", _positive("omega_max", self.omega_max))
        _choice("pitch_observation", self.pitch_observation, PITCH_OBSERVATIONS)
        if not isinstance(self.observe_alpha, bool):
            raise EnvConfigError(
                "observe_alpha", f"must be true or false, got {self.observe_alpha!r}"
            )
        if not isinstance(self.observe_wear, bool):
            raise EnvConfigError(
                "observe_wear", f"must be true or false, got {self.observe_wear!r}"
            )
        if self.observe_wear and not self.observe_alpha:
            raise EnvConfigError(
                "observe_wear",
                "needs observe_alpha (the observed weights are alpha, then the wear weight)",
            )
        self._check_levers()

    def _check_levers(self) -> None:
        """``observe_extra``, ``action_mode`` and ``residual_v``."""
        extra = self.observe_extra
        if isinstance(extra, (str, bytes)) or not isinstance(extra, (list, tuple)):
            raise EnvConfigError(
                "observe_extra",
                f"must be a list of names out of {', '.join(map(repr, OBSERVE_EXTRA))}, got "
                f"{extra!r}",
            )
        for name in extra:
            if name not in OBSERVE_EXTRA:
                raise EnvConfigError(
                    "observe_extra",
                    f"unknown entry {name!r}; known: {', '.join(map(repr, OBSERVE_EXTRA))}",
                )
        if len(set(extra)) != len(extra):
            twice = sorted({n for n in extra if list(extra).count(n) > 1})
            raise EnvConfigError("observe_extra", f"names {twice} more than once")
        object.__setattr__(self, "observe_extra", tuple(n for n in OBSERVE_EXTRA if n in extra))
        _choice("action_mode", self.action_mode, ACTION_MODES)
        object.__setattr__(self, "residual_v", _positive("residual_v", self.residual_v))

    def _check_actuator_fields(self) -> None:
        """The wear weight (with alpha) and the safety-layer limits."""
        set_ = object.__setattr__
        wear = _real("wear_weight", self.wear_weight)
        if not 0.0 <= wear <= 1.0:
            raise EnvConfigError("wear_weight", f"must lie in [0, 1], got {wear!r}")
        if self.alpha + wear > 1.0 + WEIGHT_TOLERANCE:
            raise EnvConfigError(
                "wear_weight",
                f"alpha + wear_weight must not exceed 1 (the tracking weight is 1 - alpha - "
                f"wear_weight), got alpha {self.alpha!r} + wear_weight {wear!r}",
            )
        set_(self, "wear_weight", wear)
        for name in ("voltage_rate_limit_v_per_s", "current_limit_a"):
            value = getattr(self, name)
            if value is not None:
                set_(self, name, _positive(name, value))
        if not isinstance(self.actuator_info, bool):
            raise EnvConfigError(
                "actuator_info", f"must be true or false, got {self.actuator_info!r}"
            )

    @staticmethod
    def _check_ranges(ranges: Any) -> dict[str, tuple[float, float]] | None:
        if ranges is None:
            return None
        if not isinstance(ranges, Mapping):
            raise EnvConfigError(
                "param_ranges", f"must be a mapping name -> (low, high), got {ranges!r}"
            )
        out: dict[str, tuple[float, float]] = {}
        for key, bounds in ranges.items():
            where = f"param_ranges[{key!r}]"
            _plant_param_name("param_ranges", key)
            if (
                isinstance(bounds, (str, bytes))
                or not hasattr(bounds, "__len__")
                or len(bounds) != 2
            ):
                raise EnvConfigError(where, f"must be (low, high), got {bounds!r}")
            lo, hi = _positive(where, bounds[0]), _positive(where, bounds[1])
            if lo > hi:
                raise EnvConfigError(where, f"low {lo!r} is above high {hi!r}")
            out[key] = (lo, hi)
        return out

    @staticmethod
    def _check_params(params: Any) -> dict[str, float] | None:
        if params is None:
            return None
        if not isinstance(params, Mapping):
            raise EnvConfigError("params", f"must be a mapping name -> value, got {params!r}")
        return {
            _plant_param_name("params", k): _positive(f"params[{k!r}]", v)
            for k, v in params.items()
        }

    # -- derived values -------------------------------------------------------
    @property
    def n_steps(self) -> int:
        """Steps per episode, ``episode_seconds / dt``; the episode truncates after the last."""
        return int(round(self.episode_seconds / self.dt))

    @property
    def p_max_w(self) -> float:
        """Power normalization [W]: ``p = min(P / p_max_w, 1)``."""
        return P_MAX_W

    @property
    def u_max_v(self) -> float:
        """Voltage of action 1.0 [V]."""
        return U_MAX_V

    # -- records --------------------------------------------------------------
    @classmethod
    def validation(cls, alpha: float, **overrides: Any) -> EnvConfig:
        """The evaluation setting: the 80 s validation profile, from rest at 0."""
        return cls.from_dict({"alpha": alpha, **VALIDATION_SETTINGS, **overrides})

    def test_twin(self) -> EnvConfig:
        """This config's test episodes (:func:`twin.references.held_out_set`): as
        :meth:`validation_twin`, with ``reference="test"``; ``reset(options={"episode": k})``
        plays episode ``k``."""
        return replace(self.validation_twin(), reference="test")

    def validation_twin(self) -> EnvConfig:
        """This config's validation episode: the same FMU, map, plant, power model, safety layer
        and observation, with :data:`VALIDATION_SETTINGS` and the nominal plant
        (``param_ranges=None``), so that objectives compare across trials."""
        return replace(self, **VALIDATION_SETTINGS, param_ranges=None)

    def to_dict(self) -> dict[str, Any]:
        """JSON-able ``{field: value}`` (ranges as ``[low, high]`` lists)."""
        out: dict[str, Any] = {f.name: getattr(self, f.name) for f in fields(self)}
        if self.param_ranges is not None:
            out["param_ranges"] = {k: [lo, hi] for k, (lo, hi) in self.param_ranges.items()}
        if self.params is not None:
            out["params"] = dict(self.params)
        out["observe_extra"] = list(self.observe_extra)
        return out

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> EnvConfig:
        """Inverse of :meth:`to_dict`; unknown or missing fields raise :class:`EnvConfigError`."""
        if not isinstance(data, Mapping):
            raise EnvConfigError(
                "<config>", f"must be a mapping of field -> value, got {type(data).__name__}"
            )
        known = {f.name for f in fields(cls)}
        for key in data:
            if key not in known:
                raise EnvConfigError(str(key), f"unknown field; known: {', '.join(sorted(known))}")
        if "alpha" not in data:
            raise EnvConfigError("alpha", "is required (the reward weight in [0, 1])")
        return cls(**dict(data))
