"""Brute force for the limit tests (imported as ``limit_grid``: the tests folder is on sys.path).

:func:`plant_steps` is the twin's step in plain numpy, vectorized over many states and
inputs at once, written from the equations of ``docs/plant.md`` (it is checked against
:class:`twin.plant.Aero2Plant` in ``test_limit_brute_force.py``). :func:`input_tree`
enumerates every input sequence of a grid that keeps the armature currents at the start
of each step within ``i_max`` -- the feasible set of the optimizers, covered exactly:
the start current ``(+-u - k_m w) / R_m`` is affine in ``u``, so at each node of the tree
the admissible inputs are an interval, gridded from end to end.
"""

from __future__ import annotations

import math

import numpy as np

from twin.plant import Aero2Params


def plant_steps(p: Aero2Params, x: np.ndarray, u: np.ndarray, dt: float = 0.1, h: float = 0.01):
    """One step of the twin for every column: states ``x`` (4 x m), inputs ``u`` (m) [V].

    Returns ``(x_next, energy)``: 4 x m states and m energies [J] over the step.
    """
    n = max(1, math.ceil(dt / h - 1e-9))
    h = dt / n
    u = np.clip(u, -p.u_max, p.u_max)

    def rhs(th, om, w0, w1):
        i0 = np.clip((u - p.k_m * w0) / p.R_m, -p.i_max, p.i_max)
        i1 = np.clip((-u - p.k_m * w1) / p.R_m, -p.i_max, p.i_max)
        f0, f1 = p.k_f * w0 * np.abs(w0), p.k_f * w1 * np.abs(w1)
        dom = (p.D_t * (f0 - f1) - p.D_p * om - p.K_sp * np.sin(th)) / p.J_p
        power = np.abs(u * i0) + np.abs(-u * i1)
        return np.array(
            [om, dom, (p.k_t * i0 - p.k_d * w0) / p.J_r, (p.k_t * i1 - p.k_d * w1) / p.J_r, power]
        )

    x = np.array(x, dtype=float)
    e = np.zeros(x.shape[1])
    for _ in range(n):
        a = rhs(*x)
        b = rhs(*(x + 0.5 * h * a[:4]))
        c = rhs(*(x + 0.5 * h * b[:4]))
        d = rhs(*(x + h * c[:4]))
        inc = h / 6.0 * (a + 2.0 * b + 2.0 * c + d)
        x = x + inc[:4]
        e = e + inc[4]
    return x, e


def admissible(p: Aero2Params, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The interval of inputs [V] whose start currents stay within ``i_max``, per column."""
    w0, w1 = x[2], x[3]
    # |u - k_m w0| <= R_m i_max and |-u - k_m w1| <= R_m i_max, and |u| <= u_max
    lo = np.maximum.reduce(
        [np.full_like(w0, -p.u_max), p.k_m * w0 - p.R_m * p.i_max, -p.k_m * w1 - p.R_m * p.i_max]
    )
    hi = np.minimum.reduce(
        [np.full_like(w0, p.u_max), p.k_m * w0 + p.R_m * p.i_max, -p.k_m * w1 + p.R_m * p.i_max]
    )
    return lo, hi


def input_tree(p: Aero2Params, x0, steps: int, points: int, dt: float = 0.1):
    """Every gridded admissible input sequence of ``steps`` steps from ``x0``.

    At every node the admissible interval is gridded with ``points`` points, ends included.

    Returns:
        ``(u, theta, power, spacing)``: inputs (steps x m) [V], the pitch at the end of
        every step (steps x m) [rad], the mean of the step-mean powers (m) [W] and the
        largest grid spacing of any node [V].
    """
    x = np.asarray(x0, dtype=float).reshape(4, 1)
    us = np.zeros((0, 1))
    thetas = np.zeros((0, 1))
    energy = np.zeros(1)
    spacing = 0.0
    t = np.linspace(0.0, 1.0, points)
    for _ in range(steps):
        lo, hi = admissible(p, x)
        assert np.all(hi >= lo), "an empty admissible interval"
        spacing = max(spacing, float(np.max(hi - lo)) / (points - 1))
        u = (lo[None, :] + (hi - lo)[None, :] * t[:, None]).T.ravel()  # m * points
        rep = np.repeat(np.arange(x.shape[1]), points)
        x, e = plant_steps(p, x[:, rep], u, dt)
        us = np.vstack([us[:, rep], u])
        thetas = np.vstack([thetas[:, rep], x[0]])
        energy = energy[rep] + e
    return us, thetas, energy / (steps * dt), spacing


def start_currents(p: Aero2Params, x: np.ndarray, u: np.ndarray) -> np.ndarray:
    """The unclipped start currents of every column, ``2 x m`` [A]."""
    return np.array([(u - p.k_m * x[2]) / p.R_m, (-u - p.k_m * x[3]) / p.R_m])
