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
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from .plant import Aero2Params

__all__ = ["PIDGains", "PitchPID", "equilibrium_voltage", "rotor_gain"]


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
