"""plant.md written out for the tests: parameters, the equations, closed forms of the rotor.

Imported as ``plant_md`` (the tests folder is on sys.path). Deliberately independent of
:mod:`twin.plant`: a wrong default or equation there must fail the tests that use this.

Below the current limit a rotor is a first-order linear system,
``J_r dw/dt = k_t (u - k_m w) / R_m - k_d w``, so holding ``u`` from ``w(0) = w_a``

    w(t) = w_ss + (w_a - w_ss) exp(-t / tau),  w_ss = GAIN u,  tau = J_r R_m / (R_m k_d + k_t k_m)
    i(t) = (u - k_m w(t)) / R_m

and rotor 1 (``-u``, ``w1 = -w0``) draws the same power, so ``P(t) = 2 u i(t)`` and

    E(T) = (2 u / R_m) [ (u - k_m w_ss) T - k_m (w_a - w_ss) tau (1 - exp(-T / tau)) ]   (u, i > 0)
"""

from __future__ import annotations

import math

import numpy as np

# plant.md, "Parameters"
J_p, D_p, K_sp, D_t = 0.0232, 0.00104, 0.0204, 0.168
R_m, k_t, k_m, J_r, k_d, k_f, i_max, u_max = 8.4, 0.042, 0.042, 4.4e-5, 8e-5, 2.1e-6, 2.0, 24.0
GAIN = k_t / (R_m * k_d + k_t * k_m)  # rotor steady-state gain [rad/s per V]
TAU = J_r * R_m / (R_m * k_d + k_t * k_m)  # rotor time constant [s]


def rotor_power(u: float, w_a: float, t):
    """Closed-form P(t) [W] of both rotors holding u > 0 from rotor speed w_a (unsaturated)."""
    w = GAIN * u + (w_a - GAIN * u) * np.exp(-np.asarray(t) / TAU)
    return 2.0 * u * (u - k_m * w) / R_m


def rotor_energy(u: float, w_a: float, t: float) -> float:
    """Closed-form E(t) [J]: the integral of :func:`rotor_power` from 0 to t."""
    w_ss = GAIN * u
    return (2.0 * u / R_m) * (
        (u - k_m * w_ss) * t - k_m * (w_a - w_ss) * TAU * (1.0 - math.exp(-t / TAU))
    )


def rhs(t, x, u):
    """The plant's right-hand side with the energy as a fifth state: ``(theta, omega, w0, w1, E)``."""
    theta, omega, w0, w1, _ = x
    u0 = min(max(u, -u_max), u_max)
    u1 = -u0
    i0 = min(max((u0 - k_m * w0) / R_m, -i_max), i_max)
    i1 = min(max((u1 - k_m * w1) / R_m, -i_max), i_max)
    f0, f1 = k_f * w0 * abs(w0), k_f * w1 * abs(w1)
    return [
        omega,
        (D_t * (f0 - f1) - D_p * omega - K_sp * math.sin(theta)) / J_p,
        (k_t * i0 - k_d * w0) / J_r,
        (k_t * i1 - k_d * w1) / J_r,
        abs(u0 * i0) + abs(u1 * i1),
    ]
