"""Classical fronts: tuned controllers scored on validation and on the held-out test set.

A classical front is a set of controllers of one kind, chosen on the validation profile
(``validation-v1``) alone and each scored on the test set (``test-v1``) through
:func:`twin.scoring.score_controller`, the same scoring as every other front:

* :class:`FrontPoint`: one controller (its kind and parameters) with its validation and test
  :class:`records.SetObjectives`.
* :class:`ClassicalFront`: the points of one front, ascending validation power, with what
  they cost (env steps of the search and of the test scoring, wall time), the budget and the
  seed of the search, and the plant they were scored on.
* :func:`make_controller`: the controller of a kind and its parameters, as the search built it.
* :func:`finish_front`: score chosen candidates on the test set and assemble the front.

The kinds (``CONTROLLER_KINDS``): ``"pid_ff"`` (:class:`twin.control.PitchPID`, PID in torque
space with gravity feed-forward), ``"pid_v"`` (:class:`twin.control.VoltagePID`), ``"lqi"``
(:class:`baselines.lqi.LQIController`) and ``"zero"`` (``u = 0``: no power, the error is the
mean ``|theta_ref|``). A parameter ``tau_prefilter`` [s] puts a PID behind a first-order
setpoint prefilter (:class:`twin.control.Prefiltered`).
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from records import ScoredOn, SetObjectives, non_dominated
from twin.control import PIDGains, PitchPID, Prefiltered, VoltagePID, VoltagePIDGains
from twin.env_config import EnvConfig
from twin.plant import Aero2Params
from twin.references import TEST_SET_NAME, VALIDATION_NAME
from twin.scoring import score_controller, scored_on_config, scoring_config

from .errors import BaselineInputError

__all__ = [
    "CONTROLLER_KINDS",
    "ClassicalFront",
    "FrontPoint",
    "finish_front",
    "make_controller",
    "plant_params",
    "zero_controller",
]

Controller = Callable[[float, float, float], float]

#: The controller kinds :func:`make_controller` builds.
CONTROLLER_KINDS: tuple[str, ...] = ("pid_ff", "pid_v", "lqi", "zero")

_PARAMS: dict[str, tuple[str, ...]] = {
    "pid_ff": ("kp", "ki", "kd", "integral_band"),
    "pid_v": ("kp", "ki", "kd"),
    "lqi": ("r", "q_omega", "q_z", "integral_band", "scheduled"),
    "zero": (),
}
_PREFILTERED = ("pid_ff", "pid_v")


def zero_controller(_theta: float, _omega: float, _theta_ref: float) -> float:
    """``u = 0`` [V]: the trivial controller, the zero-power end of every front."""
    return 0.0


def plant_params(env_config: EnvConfig) -> Aero2Params:
    """The plant a model-based controller assumes: the env's fixed parameters, else nominal."""
    return Aero2Params(**dict(env_config.params or {}))


def make_controller(kind: str, params: Mapping[str, float], env_config: EnvConfig) -> Controller:
    """The controller of ``kind`` with ``params``, at the env's step and plant.

    Args:
        kind: one of :data:`CONTROLLER_KINDS`.
        params: its parameters by name (``"pid_ff"``: ``kp`` [1/s^2], ``ki`` [1/s^3], ``kd``
            [1/s], ``integral_band`` [rad]; ``"pid_v"``: ``kp`` [V/rad], ``ki`` [V/(rad s)],
            ``kd`` [V s/rad]; ``"lqi"``: ``r``, ``q_omega``, ``q_z``, ``integral_band`` [rad], ``scheduled``
            (0 or 1), see :mod:`baselines.lqi`; ``"zero"``: none), and for a PID optionally
            ``tau_prefilter`` [s].
        env_config: the env the controller drives (its ``dt`` and fixed plant parameters).

    Raises:
        baselines.errors.BaselineInputError: an unknown kind, or missing or unknown parameters.
    """
    if kind not in _PARAMS:
        raise BaselineInputError("kind", f"unknown {kind!r}; known: {', '.join(_PARAMS)}")
    need = set(_PARAMS[kind])
    allowed = need | ({"tau_prefilter"} if kind in _PREFILTERED else set())
    given = set(params)
    if not need <= given or not given <= allowed:
        raise BaselineInputError(
            "params",
            f"{kind} takes {', '.join(sorted(allowed)) or 'no parameters'}; "
            f"got {', '.join(sorted(given)) or 'none'}",
        )
    dt, plant = env_config.dt, plant_params(env_config)
    c: Controller
    if kind == "zero":
        return zero_controller
    if kind == "pid_ff":
        gains = PIDGains(params["kp"], params["ki"], params["kd"], params["integral_band"])
        c = PitchPID(dt, gains, plant)
    elif kind == "pid_v":
        c = VoltagePID(dt, VoltagePIDGains(params["kp"], params["ki"], params["kd"]), plant.u_max)
    else:
        from .lqi import LQIController, LQIWeights

        weights = LQIWeights(params["r"], params["q_z"], params["q_omega"])
        return LQIController(dt, weights, params["integral_band"], bool(params["scheduled"]), plant)
    if "tau_prefilter" in params:
        c = Prefiltered(c, params["tau_prefilter"], dt)
    return c


@dataclass(frozen=True)
class FrontPoint:
    """One controller of a front and its scores."""

    controller: str
    """its kind (:data:`CONTROLLER_KINDS`; ``"zero"`` for the trivial ``u = 0``)"""
    params: dict[str, float]
    """its parameters (:func:`make_controller`)"""
    validation: SetObjectives
    """its objectives on ``validation-v1`` (what the selection saw)"""
    test: SetObjectives
    """its objectives on ``test-v1`` (every reported number)"""


@dataclass(frozen=True)
class ClassicalFront:
    """A classical front: controllers chosen on validation, each scored on the test set."""

    kind: str
    """the kind searched (``"pid_ff"``, ``"pid_v"``, ``"lqi"``)"""
    prefilter: bool
    """whether the search tuned a setpoint prefilter (``tau_prefilter``) too"""
    points: tuple[FrontPoint, ...]
    """the validation non-dominated set, ascending validation power (may include ``"zero"``)"""
    bounds: dict[str, tuple[float, float]]
    """the search range of each parameter, ``(low, high)`` in its unit"""
    budget: dict[str, int]
    """the search's budget (e.g. ``pop_size``, ``n_gen``, ``evaluations``)"""
    seed: int | None
    """the search's seed (``None``: a deterministic grid)"""
    search_env_steps: int
    """env steps of the search: every validation rollout"""
    test_env_steps: int
    """env steps of scoring the chosen points on the test set"""
    search_seconds: float
    """wall time of the search [s]"""
    test_seconds: float
    """wall time of the test scoring [s]"""
    scored_on: ScoredOn
    """the plant every score comes from (FMU and map sha256, power definition)"""
    extra: dict[str, Any] = field(default_factory=dict)
    """anything else the search records (e.g. the algorithm's settings)"""

    @property
    def env_steps(self) -> int:
        """All env steps: search and test scoring."""
        return self.search_env_steps + self.test_env_steps

    def objectives(self, on: str = TEST_SET_NAME) -> np.ndarray:
        """``(n, 2)`` array of ``(tracking_error_deg, power_w)`` of every point on a set."""
        return np.array([_on(p, on).as_tuple() for p in self.points], dtype=float).reshape(-1, 2)

    def error_at_power(self, power_w: float, on: str = TEST_SET_NAME) -> float:
        """Tracking error [deg] of the front at ``power_w`` [W], interpolated linearly.

        Linear interpolation between the neighbouring points of the non-dominated subset on
        ``on`` (``"test-v1"`` or ``"validation-v1"``); NaN outside its power range.
        """
        f = self.objectives(on)
        keep = non_dominated(f.tolist())
        nd = f[keep][np.argsort(f[keep][:, 1], kind="stable")]
        if not len(nd) or not nd[0, 1] <= power_w <= nd[-1, 1]:
            return math.nan
        return float(np.interp(power_w, nd[:, 1], nd[:, 0]))

    def to_dict(self) -> dict[str, Any]:
        """JSON-able fields (each :class:`records.SetObjectives` as its ``model_dump``)."""
        return {
            "kind": self.kind,
            "prefilter": self.prefilter,
            "points": [
                {
                    "controller": p.controller,
                    "params": dict(p.params),
                    "validation": p.validation.model_dump(mode="json"),
                    "test": p.test.model_dump(mode="json"),
                }
                for p in self.points
            ],
            "bounds": {k: list(v) for k, v in self.bounds.items()},
            "budget": dict(self.budget),
            "seed": self.seed,
            "search_env_steps": self.search_env_steps,
            "test_env_steps": self.test_env_steps,
            "search_seconds": self.search_seconds,
            "test_seconds": self.test_seconds,
            "scored_on": self.scored_on.model_dump(mode="json"),
            "extra": dict(self.extra),
        }


def _on(p: FrontPoint, name: str) -> SetObjectives:
    if name == TEST_SET_NAME:
        return p.test
    if name == VALIDATION_NAME:
        return p.validation
    raise BaselineInputError("on", f"unknown reference set {name!r}")


def _scored_on(env_config: EnvConfig) -> ScoredOn:
    return scored_on_config(scoring_config(env_config, TEST_SET_NAME))


def finish_front(
    kind: str,
    candidates: Sequence[tuple[str, dict[str, float], SetObjectives]],
    env_config: EnvConfig,
    *,
    prefilter: bool,
    bounds: Mapping[str, tuple[float, float]],
    budget: Mapping[str, int],
    seed: int | None,
    search_env_steps: int,
    search_seconds: float,
    extra: Mapping[str, Any] | None = None,
) -> ClassicalFront:
    """Keep the validation non-dominated candidates, score each on the test set, make the front.

    Args:
        kind: the kind searched.
        candidates: ``(controller kind, params, validation objectives)`` of every candidate
            the search returns (duplicated objective vectors are kept once).
        env_config: any config of the plant.
        prefilter, bounds, budget, seed, search_env_steps, search_seconds, extra: the
            search's record (:class:`ClassicalFront`).
    """
    keep = non_dominated([c[2].as_tuple() for c in candidates])
    chosen = sorted((candidates[i] for i in keep), key=lambda c: c[2].power_w)
    t0 = time.perf_counter()
    points = []
    for controller, params, validation in chosen:
        test = score_controller(make_controller(controller, params, env_config), env_config)
        points.append(FrontPoint(controller, dict(params), validation, test))
    test_seconds = time.perf_counter() - t0
    return ClassicalFront(
        kind=kind,
        prefilter=prefilter,
        points=tuple(points),
        bounds={k: (float(lo), float(hi)) for k, (lo, hi) in bounds.items()},
        budget={k: int(v) for k, v in budget.items()},
        seed=seed,
        search_env_steps=int(search_env_steps),
        test_env_steps=sum(p.test.env_steps for p in points),
        search_seconds=float(search_seconds),
        test_seconds=test_seconds,
        scored_on=_scored_on(env_config),
        extra=dict(extra or {}),
    )
