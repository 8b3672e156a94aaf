"""A classical pitch controller: PID in torque space with gravity feed-forward.

The thrust torque of the two rotors is quadratic in the voltage: at
steady state each rotor turns at ``w = g u`` with the rotor gain
``g = k_t / (R_m k_d + k_t k_m)`` (17.2 rad/s/V), and the pitch torque is
``D_t (F_0 - F_1) = 2 D_t k_f g^2 u |u|``. A PID acting directly on the voltage
would see a loop gain that vanishes at ``u = 0``; so this controller

1. computes a desired pitch torque: the gravity torque of the reference
   ``K_sp sin(theta_ref)`` (feed-forward) plus ``J_p`` times a PID on the
   pitch error (derivative on the measured rate, so setpoint steps do not kick),
2. inverts the static thrust map to a voltage
   ``u = sign(tau) sqrt(|tau| / (2 D_t k_f g^2))``,
3. saturates to ``[-u_max, u_max]`` and stops integrating while saturated
   in the direction of the error (conditional-integration anti-windup).

At ``theta = theta_ref`` and rest the voltage is exactly the equilibrium
voltage of plant.md (gravity torque = thrust torque), so the integrator only
has to correct model error.

The default gains (``wn = 2.5 rad/s``, ``zeta = 0.9``, integrating within
0.1 rad of the setpoint) were tuned on the 80 s validation profile at
``dt = 0.1 s``: mean tracking error about 2.6 deg, mean power about 5.3 W on
the nominal plant, and no steady-state error with the alternative parameter
set of plant.md (``K_sp = 0.0130``, ``D_p = 0.00172``) or a 40 % larger
``k_f``.

Two simpler controllers to compare it with:

* :class:`VoltagePID`: a plain PID on the voltage, no feed-forward, no thrust inversion,
  the same saturation and conditional-integration anti-windup.
* :class:`Prefiltered`: any controller behind a first-order setpoint prefilter.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

from .plant import Aero2Params

__all__ = [
    "PIDGains",
    "PitchPID",
    "Prefiltered",
    "VoltagePID",
    "VoltagePIDGains",
    "equilibrium_voltage",
    "rotor_gain",
]


def rotor_gain(p: Aero2Params) -> float:
    """Steady-state rotor speed per volt ``k_t / (R_m k_d + k_t k_m)`` [rad/s/V]."""
    return p.k_t / (p.R_m * p.k_d + p.k_t * p.k_m)


def _torque_per_volt2(p: Aero2Params) -> float:
    """``2 D_t k_f g^2``: steady-state pitch torque per ``u |u|`` [N m / V^2]."""
    return 2.0 * p.D_t * p.k_f * rotor_gain(p) ** 2


def _voltage_for_torque(p: Aero2Params, tau: float) -> float:
    return math.copysign(math.sqrt(abs(tau) / _torque_per_volt2(p)), tau)


def equilibrium_voltage(theta: float, p: Aero2Params | None = None) -> float:
    """The constant voltage [V] that holds the beam at pitch ``theta`` [rad].

    From ``K_sp sin(theta) = 2 D_t k_f (g u)^2`` (below the current limit).
    """
    p = p or Aero2Params()
    return _voltage_for_torque(p, p.K_sp * math.sin(theta))


@dataclass(frozen=True)
class PIDGains:
    """Gains of the torque-space PID, as angular accelerations per unit error.

    The commanded torque is ``J_p (kp e + ki integral(e) - kd omega)``;
    with ``kp = wn^2`` and ``kd = 2 zeta wn`` the linearized loop (rotor lag
    ignored) has natural frequency ``wn`` and damping ``zeta``.
    """

    kp: float = 6.25
    """proportional gain [1/s^2] (``wn = 2.5 rad/s``)"""
    ki: float = 4.0
    """integral gain [1/s^3]"""
    kd: float = 4.5
    """derivative gain on the measured pitch rate [1/s]"""
    integral_band: float = 0.1
    """integrate only while ``|e|`` is below this [rad]: the integrator trims
    the steady state and does not wind up during large setpoint steps"""


class PitchPID:
    """Discrete PID with gravity feed-forward, anti-windup and saturation.

    Args:
        dt: sample time [s].
        gains: PID gains (torque space).
        params: the plant parameters the feed-forward and the thrust
            inversion assume (the nominal plant by default).

    Call :meth:`reset` at the start of an episode and :meth:`__call__` once
    per sample with the measured pitch, pitch rate and the reference.
    """

    def __init__(
        self, dt: float = 0.1, gains: PIDGains | None = None, params: Aero2Params | None = None
    ):
        if not (dt > 0 and math.isfinite(dt)):
            raise ValueError(f"dt must be a positive number of seconds, got {dt!r}")
        self.dt = float(dt)
        self.gains = gains or PIDGains()
        self.params = params or Aero2Params()
        self.u_max = self.params.u_max
        self.reset()

    def reset(self) -> None:
        """Clear the integrator."""
        self.integral = 0.0

    def __call__(self, theta: float, omega: float, theta_ref: float) -> float:
        """The voltage [V] for this sample."""
        p, g = self.params, self.gains
        error = theta_ref - theta
        tau_ff = p.K_sp * math.sin(theta_ref)
        tau_fb = p.J_p * (g.kp * error + g.ki * self.integral - g.kd * omega)
        u = _voltage_for_torque(p, tau_ff + tau_fb)
        if abs(u) >= self.u_max and math.copysign(1.0, u) == math.copysign(1.0, error):
            u = math.copysign(self.u_max, u)  # saturated: hold the integrator
        else:
            u = min(max(u, -self.u_max), self.u_max)
            if abs(error) < g.integral_band:
                self.integral += error * self.dt
        return u


@dataclass(frozen=True)
class VoltagePIDGains:
    """Gains of the plain voltage PID ``u = kp e + ki integral(e) - kd omega`` [V]."""

    kp: float
    """proportional gain [V/rad]"""
    ki: float
    """integral gain [V/(rad s)]"""
    kd: float
    """derivative gain on the measured pitch rate [V s/rad]"""


class VoltagePID:
    """A plain discrete PID on the voltage, saturating, with conditional-integration anti-windup.

    ``u = kp e + ki I - kd omega`` with ``e = theta_ref - theta`` [rad] and ``I`` the forward-Euler
    integral of ``e`` over the previous samples [rad s], clipped to ``[-u_max, u_max]``. While
    the unclipped ``u`` is at or beyond the limit in the direction of the error, ``I`` is held;
    otherwise ``I += e dt`` after the output is computed. No feed-forward and no thrust
    inversion: the loop gain of the quadratic thrust map vanishes at ``u = 0``.

    Args:
        dt: sample time [s].
        gains: the gains.
        u_max: the voltage limit [V] (the plant's, 24 V).
    """

    def __init__(self, dt: float, gains: VoltagePIDGains, u_max: float = 24.0):
        if not (dt > 0 and math.isfinite(dt)):
            raise ValueError(f"dt must be a positive number of seconds, got {dt!r}")
        for name in ("kp", "ki", "kd"):
            value = getattr(gains, name)
            if not (math.isfinite(value) and value >= 0):
                raise ValueError(f"VoltagePIDGains.{name} must be finite and >= 0, got {value!r}")
        if not (u_max > 0 and math.isfinite(u_max)):
            raise ValueError(f"u_max must be a positive voltage, got {u_max!r}")
        self.dt = float(dt)
        self.gains = gains
        self.u_max = float(u_max)
        self.reset()

    def reset(self) -> None:
        """Clear the integrator."""
        self.integral = 0.0

    def __call__(self, theta: float, omega: float, theta_ref: float) -> float:
        """The voltage [V] for this sample."""
        g = self.gains
        error = theta_ref - theta
        u = g.kp * error + g.ki * self.integral - g.kd * omega
        if abs(u) >= self.u_max and math.copysign(1.0, u) == math.copysign(1.0, error):
            return math.copysign(self.u_max, u)  # saturated toward the error: hold
        self.integral += error * self.dt
        return min(max(u, -self.u_max), self.u_max)


class Prefiltered:
    """A controller behind a first-order setpoint prefilter of time constant ``tau`` [s].

    The controller sees ``r_f[k] = a r_f[k-1] + (1 - a) theta_ref[k]`` with
    ``a = exp(-dt / tau)`` (the exact zero-order-hold discretization of ``tau r_f' = r - r_f``)
    instead of the reference; ``r_f[-1]`` is the pitch measured at the first sample of the
    episode, so the first setpoint step is filtered too.

    Args:
        controller: ``u = controller(theta, omega, theta_ref)`` [V]; its ``reset()``, if any,
            is called by :meth:`reset`.
        tau: prefilter time constant [s] (> 0).
        dt: sample time [s].
    """

    def __init__(self, controller: Callable[[float, float, float], float], tau: float, dt: float):
        if not (tau > 0 and math.isfinite(tau)):
            raise ValueError(f"tau must be a positive number of seconds, got {tau!r}")
        if not (dt > 0 and math.isfinite(dt)):
            raise ValueError(f"dt must be a positive number of seconds, got {dt!r}")
        self.controller = controller
        self.tau = float(tau)
        self.a = math.exp(-float(dt) / self.tau)
        self.reset()

    def reset(self) -> None:
        """Forget the filter state and reset the controller."""
        self.filtered: float | None = None
        if hasattr(self.controller, "reset"):
            self.controller.reset()

    def __call__(self, theta: float, omega: float, theta_ref: float) -> float:
        """The controller's voltage [V] for the filtered reference."""
        start = theta if self.filtered is None else self.filtered
        self.filtered = self.a * start + (1.0 - self.a) * theta_ref
        return self.controller(theta, omega, self.filtered)
