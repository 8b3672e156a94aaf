"""The gymnasium environment on the 2-DoF twin: joint pitch and yaw tracking with an energy cost.

::

    import gymnasium, twin.env_2dof
    env = gymnasium.make(twin.env_2dof.ENV_ID, weights=(0.4, 0.4, 0.2))
    env = Aero2PitchYawEnv(PitchYawEnvConfig(weights=(0.4, 0.4, 0.2)))

The plant is the 2-DoF FMU stepped through fmpy (``backend="fmu"``, the default: the built-in
``Aero2PitchYaw.fmu``, built on first use, or a vendor FMU through its variable map,
:mod:`twin.varmap_2dof`), or :class:`twin.plant_2dof.Aero2PitchYawPlant` in Python
(``backend="python"``; also the fallback, with a warning, where the built-in FMU cannot be built
for want of a C compiler or OpenModelica). The built-in FMU gives the Python plant's numbers
(``tests/twin/test_fmu_2dof.py``). Importing this module registers :data:`ENV_ID`; importing
:mod:`twin.env` registers it too.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Mapping
from dataclasses import asdict, dataclass, fields, replace
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from gymnasium.error import ResetNeeded

from .env_config import (
    BACKENDS,
    OMEGA_MAX_RAD_S,
    P_MAX_W,
    THETA_SCALE_RAD,
    U_MAX_V,
    WEIGHT_TOLERANCE,
    EnvConfigError,
)
from .plant_2dof import Aero2PitchYawParams, Aero2PitchYawPlant
from .references import (
    TRAIN_AMPLITUDE_DEG,
    TRAIN_HOLD_S,
    VALIDATION_DURATION_S,
    random_steps,
    validation_profile,
)
from .references_2dof import TEST_SET_2DOF_EPISODES, held_out_episode_2dof
from .simulator_2dof import PitchYawFMUPlant

__all__ = [
    "ENV_ID",
    "REFERENCES",
    "YAW_SCALE_RAD",
    "YAW_TRAIN_AMPLITUDE_DEG",
    "YAW_VALIDATION_SETPOINTS_DEG",
    "Aero2PitchYawEnv",
    "PitchYawEnvConfig",
    "yaw_validation_profile",
]

#: The gymnasium id.
ENV_ID = "twin/Aero2PitchYaw-v0"
#: Observation scale of the yaw angle and its reference [rad] (180 deg).
YAW_SCALE_RAD = math.pi
#: Training yaw steps: levels uniform in +-90 deg, held 5-15 s like the pitch steps.
YAW_TRAIN_AMPLITUDE_DEG = 90.0
#: The fixed yaw setpoints [deg] of the validation profile, 10 s each beside the pitch's.
YAW_VALIDATION_SETPOINTS_DEG: tuple[float, ...] = (30.0, -45.0, 60.0, 0.0, -90.0, 45.0, -20.0, 10.0)
#: Reference kinds.
REFERENCES = ("train", "validation", "test")
_RESET_OPTIONS = ("weights", "theta0_deg", "episode")
log = logging.getLogger(__name__)
_DEG = 180.0 / math.pi


def yaw_validation_profile(dt: float = 0.1) -> np.ndarray:
    """The validation yaw reference [rad], sampled every ``dt`` (80 s, a setpoint every 10 s)."""
    n = int(round(VALIDATION_DURATION_S / dt))
    hold = VALIDATION_DURATION_S / len(YAW_VALIDATION_SETPOINTS_DEG)
    idx = np.minimum(
        (np.arange(n) * dt / hold + 1e-9).astype(int), len(YAW_VALIDATION_SETPOINTS_DEG) - 1
    )
    return np.deg2rad(np.asarray(YAW_VALIDATION_SETPOINTS_DEG))[idx]


def _weights(name: str, value: Any) -> tuple[float, float, float]:
    """A point of the 3-simplex ``(w_pitch, w_yaw, w_power)``, checked."""
    try:
        w = tuple(float(x) for x in value)
    except (TypeError, ValueError):
        raise EnvConfigError(name, f"must be three numbers, got {value!r}") from None
    if len(w) != 3 or not all(math.isfinite(x) and x >= 0.0 for x in w):
        raise EnvConfigError(name, f"must be three finite numbers >= 0, got {value!r}")
    if abs(sum(w) - 1.0) > WEIGHT_TOLERANCE * 10:
        raise EnvConfigError(name, f"must sum to 1 (a point of the simplex), got {value!r}")
    return w


@dataclass(frozen=True)
class PitchYawEnvConfig:
    """Everything that defines a 2-DoF episode; validated at construction."""

    weights: tuple[float, float, float] = (0.4, 0.4, 0.2)
    """``(w_pitch, w_yaw, w_power)``, a point of the 3-simplex (non-negative, sum 1)."""
    dt: float = 0.1
    """Agent step [s]."""
    episode_seconds: float = 200.0
    """Episode length [s]; at most 80 s with ``reference="validation"`` or ``"test"``."""
    reference: str = "train"
    """``"train"`` (random pitch and yaw steps, seeded), ``"validation"`` (the fixed 80 s
    profiles: the 1-DoF pitch profile and :data:`YAW_VALIDATION_SETPOINTS_DEG`) or ``"test"``
    (episode ``reset(options={"episode": k})`` of the held-out set
    :data:`twin.references_2dof.TEST_SET_2DOF_NAME`)."""
    init_theta_deg: float = 0.0
    """Initial pitch drawn uniformly in +-this [deg] (0: level); the yaw always starts at 0."""
    params: Mapping[str, float] | None = None
    """Plant parameters overriding :class:`Aero2PitchYawParams`' defaults."""
    quantize_encoders: bool = False
    """Observe the angles through the encoders (2880 and 4096 counts per revolution)."""
    rate_max: float = OMEGA_MAX_RAD_S
    """Scale [rad/s] of both rate observations."""
    inner_step: float = 0.01
    """RK4 step of the plant [s] (set in the FMU where the map names ``inner_step``)."""
    backend: str = "fmu"
    """``"fmu"`` (an FMU through fmpy) or ``"python"`` (:class:`Aero2PitchYawPlant`)."""
    fmu: str | None = None
    """The 2-DoF FMU; ``None`` = the built-in ``Aero2PitchYaw.fmu``. Only with ``backend="fmu"``."""
    variable_map: str | None = None
    """Its variable map (TOML); ``None`` = the TOML beside the FMU, else the built-in names."""
    observe_weights: bool = False
    """Append the episode's power and yaw weights to the observation (``2 w_power - 1``,
    ``2 w_yaw - 1``; the pitch weight is the rest): what a policy conditioned on the weight
    simplex sees (:meth:`Aero2PitchYawEnv.conditioning_options`)."""

    def __post_init__(self) -> None:
        if self.backend not in BACKENDS:
            raise EnvConfigError("backend", f"must be one of {BACKENDS}, got {self.backend!r}")
        for name in ("fmu", "variable_map"):
            v = getattr(self, name)
            if v is not None:
                if self.backend == "python":
                    raise EnvConfigError(name, "is only used with backend='fmu'")
                object.__setattr__(self, name, str(v))
        object.__setattr__(self, "weights", _weights("weights", self.weights))
        if not isinstance(self.observe_weights, bool):
            raise EnvConfigError(
                "observe_weights", f"must be true or false, got {self.observe_weights!r}"
            )
        for name in ("dt", "episode_seconds", "rate_max", "inner_step"):
            v = getattr(self, name)
            if (
                isinstance(v, bool)
                or not isinstance(v, int | float)
                or not (v > 0 and math.isfinite(v))
            ):
                raise EnvConfigError(name, f"must be a positive number, got {v!r}")
            object.__setattr__(self, name, float(v))
        steps = self.episode_seconds / self.dt
        if abs(steps - round(steps)) > 1e-6 * max(1.0, steps):
            raise EnvConfigError(
                "episode_seconds", f"must be a whole number of steps dt = {self.dt:g} s"
            )
        if self.reference not in REFERENCES:
            raise EnvConfigError(
                "reference", f"must be one of {REFERENCES}, got {self.reference!r}"
            )
        if self.reference != "train" and self.episode_seconds > VALIDATION_DURATION_S + 1e-9:
            raise EnvConfigError(
                "episode_seconds",
                f"the {self.reference} references last {VALIDATION_DURATION_S:g} s",
            )
        if not (0.0 <= self.init_theta_deg <= 90.0):
            raise EnvConfigError(
                "init_theta_deg", f"must lie in [0, 90], got {self.init_theta_deg!r}"
            )
        if self.params is not None:
            known = {f.name for f in fields(Aero2PitchYawParams)}
            unknown = sorted(set(self.params) - known)
            if unknown:
                raise EnvConfigError("params", f"unknown plant parameter(s) {unknown}")
            try:
                Aero2PitchYawParams(**self.params)
            except ValueError as exc:
                raise EnvConfigError("params", str(exc)) from None
            object.__setattr__(self, "params", dict(self.params))

    @property
    def n_steps(self) -> int:
        """Steps per episode; the episode truncates after the last."""
        return int(round(self.episode_seconds / self.dt))

    def to_dict(self) -> dict[str, Any]:
        """Every field; ``observe_weights`` only when on (an unconditioned config's mapping is
        the one it had before the field existed)."""
        d = asdict(self)
        if not d["observe_weights"]:
            del d["observe_weights"]
        return d

    @classmethod
    def validation(cls, weights: tuple[float, float, float], **overrides: Any) -> PitchYawEnvConfig:
        """The evaluation setting: the fixed 80 s profiles from rest."""
        return cls(weights=weights, reference="validation", episode_seconds=80.0, **overrides)

    def validation_twin(self) -> PitchYawEnvConfig:
        """This config's validation episode (:meth:`validation`): the same weights, FMU, map,
        plant parameters, encoders and steps, on the fixed 80 s profiles from level."""
        return replace(self, reference="validation", episode_seconds=80.0, init_theta_deg=0.0)

    def test_twin(self) -> PitchYawEnvConfig:
        """This config on the held-out test set (``reference="test"``), otherwise as
        :meth:`validation_twin`: 80 s episodes from level."""
        return replace(self, reference="test", episode_seconds=80.0, init_theta_deg=0.0)


class Aero2PitchYawEnv(gym.Env[np.ndarray, np.ndarray]):
    """Track joint pitch and yaw references on the 2-DoF twin; the reward weighs three costs.

    Action ``Box(-1, 1, (2,), float32)``, clipped: ``u0 = 24 a[0]`` [V] on the pitch rotor
    (Quanser's ``V_p``), ``u1 = 24 a[1]`` on the yaw rotor (``V_y``).

    Observation ``Box(-1, 1, (6,), float32)``, each entry clipped to [-1, 1]:

    ===  =======================  ==========================
    idx  meaning                  scaling
    ===  =======================  ==========================
    0    pitch ``theta``          ``theta / (pi/2)``
    1    pitch rate               ``omega / rate_max`` (2 pi rad/s)
    2    yaw ``psi``              ``psi / pi``
    3    yaw rate                 ``r / rate_max``
    4    pitch reference          ``theta_ref / (pi/2)``
    5    yaw reference            ``psi_ref / pi``
    ===  =======================  ==========================

    With ``observe_weights`` the observation is ``Box(-1, 1, (8,))``: entry 6 is ``2 w_P - 1``
    (the power weight), entry 7 ``2 w_y - 1`` (the yaw weight), of the episode's weights.

    The angles are the measured ones (through the encoders with ``quantize_encoders``). The yaw
    is not wrapped: a beam that turned a full revolution is 360 deg away from its reference.

    Reward ``-(w_p e_theta + w_y e_psi + w_P p)``, in [-1, 0], with
    ``e_theta = min(|theta - theta_ref| / (pi/2), 1)``, ``e_psi = min(|psi - psi_ref| / (pi/2),
    1)``, ``p = min(P / 96 W, 1)``, ``P`` the step-mean electrical power ``|u0 i0| + |u1 i1|``
    (energy over the step / dt; at the step's end on an FMU whose map gives no energy or mean
    power, :attr:`power_definition`) and ``(w_p, w_y, w_P)`` the config's weights or the
    ``reset(options={"weights": ...})`` of the episode.

    Timing as in the 1-DoF env: step ``k`` holds the voltages on ``[k dt, (k+1) dt)`` and scores
    the angles at ``(k+1) dt`` against the references of step ``k``. ``info``: ``time_s``,
    ``theta_deg``, ``psi_deg``, ``theta_ref_deg``, ``psi_ref_deg``, ``theta_error_deg``,
    ``psi_error_deg`` (measured minus reference), ``omega_rad_s``, ``r_rad_s``, ``u0_v``, ``u1_v``,
    ``power_w``, ``e_theta``, ``e_psi``, ``p_norm``; after reset also ``weights`` and
    ``plant_params``. Episodes end by truncation after ``n_steps``.

    Seeding: ``reset(seed=s)`` draws the pitch reference, the yaw reference and the initial pitch,
    in that order, from ``self.np_random`` only; the weights draw nothing. The validation and
    test references draw nothing; with ``reference="test"``, ``reset(options={"episode": k})``
    plays test episode ``k`` (0 by default).
    """

    metadata = {"render_modes": [], "render_fps": 10}

    def __init__(
        self,
        config: PitchYawEnvConfig | Mapping[str, Any] | None = None,
        *,
        render_mode: str | None = None,
        **overrides: Any,
    ) -> None:
        if render_mode is not None:
            raise EnvConfigError(
                "render_mode", f"this environment does not render, got {render_mode!r}"
            )
        if config is None:
            config = PitchYawEnvConfig(**overrides)
        elif isinstance(config, Mapping):
            config = PitchYawEnvConfig(**{**config, **overrides})
        elif isinstance(config, PitchYawEnvConfig):
            if overrides:
                config = PitchYawEnvConfig(**{**config.to_dict(), **overrides})
        else:
            raise EnvConfigError(
                "<config>", f"expected a PitchYawEnvConfig or a mapping, got {config!r}"
            )
        self.config = config
        self.render_mode = None
        self.action_space = spaces.Box(-1.0, 1.0, shape=(2,), dtype=np.float32)
        n_obs = 8 if config.observe_weights else 6
        self.observation_space = spaces.Box(-1.0, 1.0, shape=(n_obs,), dtype=np.float32)
        self.plant_params = Aero2PitchYawParams(**(config.params or {}))
        self._plant = self._make_plant(config)
        #: What ``info["power_w"]`` (the reward's power) is: ``"step_mean"``, the step's electrical
        #: energy over ``dt`` (the Python plant; an FMU whose map names its energy or a mean
        #: power), or ``"sampled"``, the power at the step's end (a map with a sampled power or
        #: only the currents, as the FMU's :attr:`PitchYawFMUPlant.power_definition` says).
        self.power_definition: str = getattr(self._plant, "power_definition", "step_mean")
        self._weights = config.weights
        self._n = config.n_steps
        self._dt = config.dt
        self._k: int | None = None
        self._theta_ref: list[float] = []
        self._psi_ref: list[float] = []

    @property
    def weights(self) -> tuple[float, float, float]:
        """``(w_pitch, w_yaw, w_power)`` of the current episode."""
        return self._weights

    @staticmethod
    def conditioning_options(alpha: float, wear_weight: float) -> dict[str, Any]:
        """The reset options of a point ``(alpha, wear_weight)`` of the three-term weight
        simplex of a conditioned trial (:class:`records.ConditioningConfig`, drawn as the 1-DoF
        plant's tracking, energy and wear weights): ``alpha`` is the power weight,
        ``wear_weight`` the yaw weight, the pitch weight the rest:
        ``{"weights": (1 - alpha - wear_weight, wear_weight, alpha)}``."""
        pitch = max(0.0, 1.0 - alpha - wear_weight)  # no -1e-17 from rounding
        return {"weights": (pitch, float(wear_weight), float(alpha))}

    @property
    def references_rad(self) -> tuple[np.ndarray, np.ndarray]:
        """The episode's pitch and yaw references [rad], one sample per step (copies)."""
        return np.array(self._theta_ref), np.array(self._psi_ref)

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        cfg = self.config
        options = dict(options or {})
        unknown = sorted(set(options) - set(_RESET_OPTIONS))
        if unknown:
            raise EnvConfigError(
                "options", f"unknown reset option(s) {unknown}; known: {_RESET_OPTIONS}"
            )
        weights = _weights("weights", options["weights"]) if "weights" in options else cfg.weights
        super().reset(seed=seed)
        rng = self.np_random
        seconds = cfg.episode_seconds
        if "episode" in options and cfg.reference != "test":
            raise EnvConfigError("options", "'episode' is a reset option of the test references")
        if cfg.reference == "train":
            th_ref = random_steps(rng, seconds, cfg.dt, TRAIN_AMPLITUDE_DEG, TRAIN_HOLD_S)
            ps_ref = random_steps(rng, seconds, cfg.dt, YAW_TRAIN_AMPLITUDE_DEG, TRAIN_HOLD_S)
        elif cfg.reference == "test":
            k = options.get("episode", 0)
            if isinstance(k, bool) or not isinstance(k, int) or not 0 <= k < TEST_SET_2DOF_EPISODES:
                raise EnvConfigError(
                    "options", f"episode must be 0-{TEST_SET_2DOF_EPISODES - 1}, got {k!r}"
                )
            th_ref, ps_ref = (r[: self._n] for r in held_out_episode_2dof(k, cfg.dt))
        else:
            th_ref = validation_profile(cfg.dt)[: self._n]
            ps_ref = yaw_validation_profile(cfg.dt)[: self._n]
        theta0 = (
            math.radians(rng.uniform(-cfg.init_theta_deg, cfg.init_theta_deg))
            if cfg.init_theta_deg
            else 0.0
        )
        if "theta0_deg" in options:
            theta0 = math.radians(float(options["theta0_deg"]))
        self._weights = weights
        self._theta_ref, self._psi_ref = th_ref.tolist(), ps_ref.tolist()
        self._plant.reset(theta0=theta0)
        self._k = 0
        info = self._info(self._theta_ref[0], self._psi_ref[0], 0.0)
        info["weights"] = weights
        info["plant_params"] = self.plant_params.as_dict()
        return self._obs(0), info

    def step(self, action):
        k = self._k
        if k is None:
            raise ResetNeeded("call reset() before step()")
        if k >= self._n:
            raise ResetNeeded(f"the episode ended after {self._n} steps (truncated); call reset()")
        a = np.asarray(action, dtype=np.float64).reshape(-1)
        if a.shape != (2,) or not np.all(np.isfinite(a)):
            raise ValueError(f"action must be two finite numbers, got {action!r} at step {k}")
        a0 = min(max(float(a[0]), -1.0), 1.0)
        a1 = min(max(float(a[1]), -1.0), 1.0)
        plant = self._plant
        e_before = plant.energy
        plant.step(a0 * U_MAX_V, a1 * U_MAX_V, self._dt)
        power = (plant.energy - e_before) / self._dt
        info = self._info(self._theta_ref[k], self._psi_ref[k], power)
        info["time_s"] = round((k + 1) * self._dt, 9)
        wp, wy, we = self._weights
        reward = -(wp * info["e_theta"] + wy * info["e_psi"] + we * info["p_norm"])
        self._k = k = k + 1
        truncated = k >= self._n
        return self._obs(k if not truncated else k - 1), reward, False, truncated, info

    def _make_plant(self, cfg: PitchYawEnvConfig) -> Aero2PitchYawPlant | PitchYawFMUPlant:
        """The plant of ``cfg.backend``; :attr:`backend` says which one runs."""
        self.backend = cfg.backend
        if cfg.backend == "fmu":
            from .build import BuildError

            params = dict(cfg.params or {})
            if cfg.fmu is None or cfg.inner_step != 0.01:
                params["inner_step"] = cfg.inner_step
            try:
                return PitchYawFMUPlant(
                    cfg.fmu,
                    cfg.variable_map,
                    params,
                    quantize_encoders=cfg.quantize_encoders,
                    u_max=self.plant_params.u_max,
                )
            except BuildError as exc:  # only the built-in FMU is built
                log.warning("the 2-DoF twin FMU cannot be built (%s): the Python plant runs", exc)
            self.backend = "python"
        return Aero2PitchYawPlant(
            self.plant_params, cfg.inner_step, quantize_encoders=cfg.quantize_encoders
        )

    def close(self) -> None:
        """Free the FMU (nothing to free for the Python plant)."""
        plant = getattr(self, "_plant", None)
        if isinstance(plant, PitchYawFMUPlant):
            plant.close()

    def _info(self, th_ref: float, ps_ref: float, power: float) -> dict[str, Any]:
        plant = self._plant
        th, ps = plant.theta_measured, plant.psi_measured
        e_th = abs(th - th_ref) / THETA_SCALE_RAD
        e_ps = abs(ps - ps_ref) / THETA_SCALE_RAD
        p = power / P_MAX_W
        return {
            "time_s": plant.time,
            "theta_deg": th * _DEG,
            "psi_deg": ps * _DEG,
            "theta_ref_deg": th_ref * _DEG,
            "psi_ref_deg": ps_ref * _DEG,
            "theta_error_deg": (th - th_ref) * _DEG,
            "psi_error_deg": (ps - ps_ref) * _DEG,
            "omega_rad_s": plant.omega,
            "r_rad_s": plant.r,
            "u0_v": plant.u0,
            "u1_v": plant.u1,
            "power_w": power,
            "e_theta": min(e_th, 1.0),
            "e_psi": min(e_ps, 1.0),
            "p_norm": min(p, 1.0),
        }

    def _obs(self, k: int) -> np.ndarray:
        plant, rate = self._plant, self.config.rate_max
        x = np.array(
            [
                plant.theta_measured / THETA_SCALE_RAD,
                plant.omega / rate,
                plant.psi_measured / YAW_SCALE_RAD,
                plant.r / rate,
                self._theta_ref[k] / THETA_SCALE_RAD,
                self._psi_ref[k] / YAW_SCALE_RAD,
            ]
        )
        if self.config.observe_weights:
            _, w_yaw, w_power = self._weights
            x = np.concatenate([x, (2.0 * w_power - 1.0, 2.0 * w_yaw - 1.0)])
        return np.clip(x, -1.0, 1.0).astype(np.float32)


if ENV_ID not in gym.registry:
    gym.register(id=ENV_ID, entry_point="twin.env_2dof:Aero2PitchYawEnv")
