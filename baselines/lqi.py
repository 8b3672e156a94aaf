"""The LQI controller: discrete LQR with integral action on the twin linearized in torque space.

The thrust torque is quadratic in the voltage (``2 c u |u|``), so a model linear in the voltage
loses all control authority at ``u = 0`` (the level pitch): linearized about 0 deg the input
matrix vanishes. The controller is therefore designed, as :class:`twin.control.PitchPID` is,
in torque space: the commanded pitch torque is the gravity feed-forward
``K_sp sin(theta_ref)`` plus ``J_p v``, inverted through the static thrust map. Linearized
about the reference ``r`` (the feed-forward cancels ``K_sp sin r``; rotor lag neglected):

    e' = omega,    omega' = v - (D_p / J_p) omega - (K_sp cos r / J_p) e,    e = theta - r

discretized with a zero-order hold at the env's ``dt``, and augmented with the controller's
integral ``z[k+1] = z[k] + dt e[k]`` (forward Euler, as the PID integrates). The state
``x = (e, omega, z)`` and the cost ``sum e^2 + q_omega omega^2 + q_z z^2 + r v^2`` give the gain
``K = (r + B' P B)^-1 B' P A`` of the discrete algebraic Riccati equation
(:func:`scipy.linalg.solve_discrete_are`); ``v = -K x`` is a PID with ``kp = K_e``,
``kd = K_omega``, ``ki = K_z`` (torque space, :class:`twin.control.PIDGains`), run by
:class:`twin.control.PitchPID` with its saturation and conditional-integration anti-windup
(``integral_band``). Scheduled, the gains follow ``cos(theta_ref)`` (interpolated on a 10-degree
grid of ``|theta_ref|``); else they are those of 0 deg.

:mod:`baselines.lqr` sweeps its weights into a front; this module is below it and below
:mod:`baselines.classical` (whose :func:`~baselines.classical.make_controller` builds it).
"""

from __future__ import annotations

import bisect
import functools
import math
from dataclasses import dataclass

import numpy as np

from twin.control import PIDGains, PitchPID
from twin.plant import Aero2Params

from .errors import BaselineInputError

__all__ = ["LQIController", "LQIWeights", "dlqr", "lqi_gains", "torque_space_model"]

_SCHEDULE_DEG: tuple[float, ...] = tuple(float(d) for d in range(0, 91, 10))


@dataclass(frozen=True)
class LQIWeights:
    """The cost ``sum e^2 + q_omega omega^2 + q_z z^2 + r v^2`` per step.

    ``e`` [rad], ``omega`` [rad/s], ``z`` [rad s], ``v`` [rad/s^2]; the error's weight is 1.
    """

    r: float
    """the input weight [s^4] (> 0)"""
    q_z: float
    """the integral's weight [1/s^2] (> 0: the integrator's mode must be seen by the cost)"""
    q_omega: float = 0.0
    """the pitch rate's weight [s^2] (>= 0): more damping"""

    def __post_init__(self) -> None:
        for name in ("r", "q_z", "q_omega"):
            value = getattr(self, name)
            low_ok = value >= 0 if name == "q_omega" else value > 0
            if not (isinstance(value, (int, float)) and math.isfinite(value) and low_ok):
                raise BaselineInputError(
                    f"LQIWeights.{name}",
                    f"must be {'>= 0' if name == 'q_omega' else 'positive'}, got {value!r}",
                )


def dlqr(a: np.ndarray, b: np.ndarray, q: np.ndarray, r: np.ndarray) -> np.ndarray:
    """The infinite-horizon discrete LQR gain ``K`` (``u = -K x``) of ``x+ = A x + B u``.

    ``K = (R + B' P B)^-1 B' P A`` with ``P`` the stabilizing solution of the discrete
    algebraic Riccati equation.
    """
    from scipy.linalg import solve_discrete_are

    a, b = np.atleast_2d(a), np.atleast_2d(b)
    q, r = np.atleast_2d(q), np.atleast_2d(r)
    p = solve_discrete_are(a, b, q, r)
    return np.linalg.solve(r + b.T @ p @ b, b.T @ p @ a)


def _expm(m: np.ndarray) -> np.ndarray:
    """``exp(m)`` by scaling and squaring of its Taylor series (small dense matrices)."""
    norm = float(np.max(np.sum(np.abs(m), axis=1)))
    squarings = max(0, math.ceil(math.log2(norm / 0.25))) if norm > 0.25 else 0
    x = m / 2.0**squarings
    out, term = np.eye(len(m)), np.eye(len(m))
    for n in range(1, 18):  # ||x|| <= 1/4: the remainder is below 1e-20
        term = term @ x / n
        out = out + term
    for _ in range(squarings):
        out = out @ out
    return out


def torque_space_model(
    dt: float, theta_ref: float = 0.0, params: Aero2Params | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """``(A, B)`` of ``x = (e, omega, z)`` under ``v`` [rad/s^2], linearized about ``theta_ref``.

    The ``(e, omega)`` block is the zero-order-hold discretization at ``dt`` [s]; ``z`` is the
    forward-Euler integral of ``e``.
    """
    p = params or Aero2Params()
    ac = np.array([[0.0, 1.0], [-p.K_sp * math.cos(theta_ref) / p.J_p, -p.D_p / p.J_p]])
    m = np.zeros((3, 3))
    m[:2, :2], m[1, 2] = ac * dt, dt
    phi = _expm(m)
    a = np.zeros((3, 3))
    a[:2, :2] = phi[:2, :2]
    a[2, 0], a[2, 2] = dt, 1.0
    b = np.zeros((3, 1))
    b[:2, 0] = phi[:2, 2]
    return a, b


def lqi_gains(
    weights: LQIWeights,
    dt: float,
    theta_ref: float = 0.0,
    params: Aero2Params | None = None,
    integral_band: float = 0.1,
) -> PIDGains:
    """The torque-space PID gains of the LQI design about ``theta_ref`` [rad]."""
    kp, ki, kd = _gains(weights, float(dt), float(theta_ref), params or Aero2Params())
    return PIDGains(kp=kp, ki=ki, kd=kd, integral_band=integral_band)


@functools.lru_cache(maxsize=4096)
def _gains(
    weights: LQIWeights, dt: float, theta_ref: float, params: Aero2Params
) -> tuple[float, float, float]:
    a, b = torque_space_model(dt, theta_ref, params)
    k = dlqr(a, b, np.diag([1.0, weights.q_omega, weights.q_z]), np.array([[weights.r]]))[0]
    return float(k[0]), float(k[2]), float(k[1])


class LQIController:
    """The LQI design run as a :class:`twin.control.PitchPID`, optionally gain-scheduled.

    Args:
        dt: sample time [s].
        weights: the LQI cost.
        integral_band: the PID's conditional-integration band [rad].
        scheduled: gains from the linearization about each sample's reference (interpolated
            linearly on a 10-degree grid of ``|theta_ref|`` up to 90 deg); else about 0 deg.
        params: the plant the design and the feed-forward assume (nominal by default).
    """

    def __init__(
        self,
        dt: float,
        weights: LQIWeights,
        integral_band: float = 0.1,
        scheduled: bool = True,
        params: Aero2Params | None = None,
    ):
        p = params or Aero2Params()
        self.scheduled = bool(scheduled)
        self._refs = [math.radians(d) for d in (_SCHEDULE_DEG if self.scheduled else (0.0,))]
        from threadpoolctl import threadpool_limits

        # LAPACK on 3x3 matrices: threads only cost (10x on a busy machine)
        with threadpool_limits(1, user_api="blas"):
            self._table = [_gains(weights, float(dt), r, p) for r in self._refs]
        self._band = float(integral_band)
        self.pid = PitchPID(dt, self._at(0, 0.0), p)
        self._ref = 0.0  # the reference the gains in force are for

    def _at(self, i: int, frac: float) -> PIDGains:
        lo = self._table[i]
        hi = self._table[min(i + 1, len(self._table) - 1)]
        kp, ki, kd = (a + frac * (b - a) for a, b in zip(lo, hi, strict=True))
        return PIDGains(kp, ki, kd, self._band)

    def reset(self) -> None:
        """Clear the integrator."""
        self.pid.reset()

    def gains_at(self, theta_ref: float) -> PIDGains:
        """The gains in force at reference ``theta_ref`` [rad]."""
        refs = self._refs
        r = min(abs(theta_ref), refs[-1])
        if len(refs) == 1 or r >= refs[-1]:
            return self._at(len(refs) - 1, 0.0)
        i = bisect.bisect_right(refs, r) - 1
        return self._at(i, (r - refs[i]) / (refs[i + 1] - refs[i]))

    def __call__(self, theta: float, omega: float, theta_ref: float) -> float:
        """The voltage [V] for this sample."""
        if self.scheduled and theta_ref != self._ref:
            self.pid.gains, self._ref = self.gains_at(theta_ref), theta_ref
        return self.pid(theta, omega, theta_ref)
