"""The twin's step map as a CasADi function: the optimizers' model of the plant.

:func:`step_function` states :meth:`twin.plant.Aero2Plant.step` in CasADi, operation for
operation: the input clipped to ``+-u_max``, ``ceil(dt / inner_step)`` classical RK4 substeps
with the input held, the armature currents saturated at ``+-i_max`` by ``min``/``max`` in
every stage, thrust ``k_f w |w|``, gravity ``K_sp sin(theta)``, and the electrical energy
``|u| (|i0| + |i1|)`` integrated as a fifth RK4 state from 0 over the step (the step-mean
power is ``energy / dt``). ``tests/baselines/test_step_map.py`` checks it equal to the
Python plant to about 1e-12 over random states, inputs and parameter sets.

The optimizers use the *unsaturated* variant (``saturate=False``): no input clip and no
current clip. It is the twin's step wherever ``|u| <= u_max`` and both currents stay
within ``+-i_max`` at every RK4 stage, which the optimizers guarantee by bounding ``u`` and
constraining :func:`start_currents` (see :func:`start_currents` for why the step's first
current bounds them all). Optionally its power replaces ``|u i_j|`` by the smooth upper bound
``sqrt((u i_j)^2 + eps^2)`` (``power_smoothing_w = eps`` [W]), so that the power and
its derivatives are continuous where a current or the voltage crosses zero.

casadi is imported here; ``import baselines`` does not import this module.
"""

from __future__ import annotations

import math

import casadi as ca

from twin.plant import Aero2Params

from .errors import BaselineInputError

__all__ = [
    "N_STATES",
    "check_start_current_bound",
    "start_currents",
    "start_currents_function",
    "step_function",
    "substeps",
]

#: State ``(theta, omega, w0, w1)`` [rad, rad/s, rad/s, rad/s]; the energy is an output.
N_STATES = 4


def substeps(dt: float, inner_step: float) -> int:
    """RK4 substeps per step, as :meth:`twin.plant.Aero2Plant.step` counts them."""
    if not (dt > 0 and math.isfinite(dt)):
        raise BaselineInputError("dt", f"must be a positive number of seconds, got {dt!r}")
    if not (inner_step > 0 and math.isfinite(inner_step)):
        raise BaselineInputError(
            "inner_step", f"must be a positive number of seconds, got {inner_step!r}"
        )
    return max(1, math.ceil(dt / inner_step - 1e-9))


def step_function(
    params: Aero2Params | None = None,
    dt: float = 0.1,
    inner_step: float = 0.01,
    *,
    saturate: bool = True,
    power_smoothing_w: float = 0.0,
) -> ca.Function:
    """One step of the twin: ``(x, u) -> (x_next, energy)``.

    Args:
        params: plant parameters (the nominal plant by default).
        dt: step [s] (the env's communication step).
        inner_step: RK4 step [s]; ``ceil(dt / inner_step)`` equal substeps, as the twin.
        saturate: clip the input to ``+-u_max`` and the currents to ``+-i_max`` (the
            twin's step exactly); ``False``: no clip (the optimizers' model, see the module
            docstring).
        power_smoothing_w: ``eps`` [W] > 0 replaces ``|u| |i_j|`` by ``sqrt((u i_j)^2 +
            eps^2)`` (only with ``saturate=False``); 0 keeps the twin's ``|u| (|i0| + |i1|)``.

    Returns:
        A :class:`casadi.Function` ``aero2_step`` (SX inside): input ``x`` (4: theta [rad],
        omega [rad/s], w0, w1 [rad/s]) and ``u`` [V]; outputs ``x_next`` (4) and ``energy``
        [J], the electrical energy drawn over the step.
    """
    p = params or Aero2Params()
    n = substeps(dt, inner_step)
    if not (power_smoothing_w >= 0 and math.isfinite(power_smoothing_w)):
        raise BaselineInputError(
            "power_smoothing_w", f"must be a finite number >= 0 [W], got {power_smoothing_w!r}"
        )
    if saturate and power_smoothing_w:
        raise BaselineInputError(
            "power_smoothing_w", "smooths the unsaturated model only (saturate=False)"
        )
    x = ca.SX.sym("x", N_STATES)
    u_in = ca.SX.sym("u")
    h = dt / n
    # The constants exactly as Aero2Plant.step hoists them (same floats, same operations).
    km_r, inv_r, imax = p.k_m / p.R_m, 1.0 / p.R_m, p.i_max
    kt_jr, kd_jr = p.k_t / p.J_r, p.k_d / p.J_r
    thrust = p.D_t * p.k_f / p.J_p
    dp_jp, ksp_jp = p.D_p / p.J_p, p.K_sp / p.J_p
    u = ca.fmin(ca.fmax(u_in, -p.u_max), p.u_max) if saturate else u_in
    u_r = u * inv_r
    au = ca.fabs(u)
    h2, h6 = 0.5 * h, h / 6.0
    eps2 = power_smoothing_w * power_smoothing_w

    def rhs(th, om, w0, w1):
        i0 = u_r - km_r * w0
        i1 = -u_r - km_r * w1
        if saturate:
            i0 = ca.fmin(ca.fmax(i0, -imax), imax)
            i1 = ca.fmin(ca.fmax(i1, -imax), imax)
        dom = thrust * (w0 * ca.fabs(w0) - w1 * ca.fabs(w1)) - dp_jp * om - ksp_jp * ca.sin(th)
        if eps2:
            power = ca.sqrt((u * i0) ** 2 + eps2) + ca.sqrt((u * i1) ** 2 + eps2)
        else:
            power = au * (ca.fabs(i0) + ca.fabs(i1))
        return om, dom, kt_jr * i0 - kd_jr * w0, kt_jr * i1 - kd_jr * w1, power

    x0, x1, x2, x3 = x[0], x[1], x[2], x[3]
    e = 0.0
    for _ in range(n):
        a0, a1, a2, a3, a4 = rhs(x0, x1, x2, x3)
        b0, b1, b2, b3, b4 = rhs(x0 + h2 * a0, x1 + h2 * a1, x2 + h2 * a2, x3 + h2 * a3)
        c0, c1, c2, c3, c4 = rhs(x0 + h2 * b0, x1 + h2 * b1, x2 + h2 * b2, x3 + h2 * b3)
        d0, d1, d2, d3, d4 = rhs(x0 + h * c0, x1 + h * c1, x2 + h * c2, x3 + h * c3)
        x0 = x0 + h6 * (a0 + 2.0 * (b0 + c0) + d0)
        x1 = x1 + h6 * (a1 + 2.0 * (b1 + c1) + d1)
        x2 = x2 + h6 * (a2 + 2.0 * (b2 + c2) + d2)
        x3 = x3 + h6 * (a3 + 2.0 * (b3 + c3) + d3)
        e = e + h6 * (a4 + 2.0 * (b4 + c4) + d4)
    return ca.Function(
        "aero2_step", [x, u_in], [ca.vertcat(x0, x1, x2, x3), e], ["x", "u"], ["x_next", "energy"]
    )


def start_currents(params: Aero2Params, w0, w1, u):
    """The unclipped armature currents ``(i0, i1)`` [A] at the start of a step.

    ``i0 = (u - k_m w0) / R_m``, ``i1 = (-u - k_m w1) / R_m``: the currents of the step's
    first RK4 stage, with the step's input and the rotor speeds at its start. Bounding
    them by ``i_max`` keeps the twin's current clip inactive over the whole step (every RK4
    stage): with a constant ``u`` and unclipped currents each rotor is the linear system
    ``dw/dt = (w_ss - w) / tau``, and every RK4 stage state of a substep lies between the
    substep's start and ``w_ss`` (its stage factors ``1 - a``, ``1 - a + a^2``,
    ``1 - 2a + 2a^2 - 2a^3``, ``a = h / (2 tau) = 0.033``, all lie in [0, 1]), so every
    stage current lies between the step's first current and the steady current
    ``i_ss = u k_d / (R_m k_d + k_t k_m)``; :func:`check_start_current_bound` checks that
    ``|i_ss| < i_max`` at ``u_max`` and ``a <= 1/2`` (0.79 A and 0.033 for the nominal plant).

    Args:
        params: plant parameters.
        w0: speed of rotor 0 at the start of the step [rad/s] (CasADi or numbers; arrays
            of one shape with ``w1`` and ``u`` give the currents of many steps).
        w1: speed of rotor 1 at the start of the step [rad/s].
        u: the step's input [V].
    """
    return (u - params.k_m * w0) / params.R_m, (-u - params.k_m * w1) / params.R_m


def check_start_current_bound(params: Aero2Params, dt: float, inner_step: float) -> None:
    """Check the two conditions under which :func:`start_currents` bounds every stage current.

    Raises:
        BaselineInputError: ``params`` has a steady current at ``u_max`` of ``i_max`` or
            more, or the substep exceeds the rotor time constant (``h / (2 tau) > 1/2``).
    """
    i_ss = params.u_max * params.k_d / (params.R_m * params.k_d + params.k_t * params.k_m)
    if not i_ss < params.i_max:
        raise BaselineInputError(
            "params",
            f"the steady current at u_max is {i_ss:.3g} A >= i_max {params.i_max:g} A: "
            "bounding the first current of each step does not keep the current clip inactive",
        )
    tau = params.J_r * params.R_m / (params.R_m * params.k_d + params.k_t * params.k_m)
    h = dt / substeps(dt, inner_step)
    if not h / (2.0 * tau) <= 0.5:
        raise BaselineInputError(
            "inner_step",
            f"the RK4 substep {h:g} s exceeds the rotor time constant {tau:.3g} s: the stage "
            "states may overshoot and the first current no longer bounds the others",
        )


def start_currents_function(params: Aero2Params | None = None) -> ca.Function:
    """:func:`start_currents` as a :class:`casadi.Function` ``(x, u) -> i`` (2) [A]."""
    p = params or Aero2Params()
    x = ca.SX.sym("x", N_STATES)
    u = ca.SX.sym("u")
    return ca.Function(
        "start_currents", [x, u], [ca.vertcat(*start_currents(p, x[2], x[3], u))], ["x", "u"], ["i"]
    )
