"""The multiple-shooting transcription both limit fronts solve: the twin over ``n`` steps.

Decision variables, stacked in ``w``: the inputs ``u_k`` [V] (``|u_k| <= u_max``), the
states at the end of every step (the rotor speeds scaled by the steady speed at ``u_max``,
about 413 rad/s, so that every variable is of order one) and one slack ``s_k`` [rad] per
step. Constraints ``g``:

* the defects ``x_k+1 = F(x_k, u_k)``, ``F`` the twin's unsaturated step map
  (:func:`baselines.step_map.step_function` with ``saturate=False``),
* ``s_k >= theta_k+1 - r_k`` and ``s_k >= r_k - theta_k+1``: at the optimum
  ``s_k = |theta_k+1 - r_k|``, the pitch at the end of step ``k`` against the reference
  the step's input was chosen for (the env's pairing),
* ``|i_j| <= i_max`` for both armature currents at the start of every step
  (:func:`baselines.step_map.start_currents`), which keeps the twin's current clip inactive
  at every RK4 stage, so the unsaturated map is the twin's step.

The objective and any further constraint (a power bound) are the caller's, built from
:attr:`Shooting.slack`, :attr:`Shooting.energy` and :attr:`Shooting.theta`.
"""

from __future__ import annotations

from collections.abc import Sequence

import casadi as ca
import numpy as np

from twin.plant import Aero2Params, Aero2Plant

from .step_map import N_STATES, check_start_current_bound, start_currents, step_function

__all__ = ["DEFAULT_POWER_SMOOTHING_W", "Shooting", "speed_scale"]

#: ``eps`` [W] of the smoothed power ``sqrt((u i_j)^2 + eps^2)`` the optimizers use: it
#: overestimates each motor's ``|u i_j|`` by at most ``eps``, the step's power by ``2 eps``.
DEFAULT_POWER_SMOOTHING_W = 0.01


def speed_scale(params: Aero2Params) -> float:
    """The rotors' steady speed at ``u_max`` [rad/s], the scale of the speed variables."""
    return params.u_max * params.k_t / (params.R_m * params.k_d + params.k_t * params.k_m)


class Shooting:
    """The twin over ``n`` steps from state ``x0`` against references ``ref``.

    Args:
        n: number of steps.
        x0: the state at the start (4, CasADi MX: a parameter of the NLP).
        ref: the references [rad], ``1 x n`` or a scalar held over all steps (MX).
        params: plant parameters.
        dt: step [s].
        inner_step: RK4 step [s] (the twin's).
        power_smoothing_w: ``eps`` [W] of the smoothed power (see the module docstring of
            :mod:`baselines.step_map`).
    """

    def __init__(
        self,
        n: int,
        x0: ca.MX,
        ref: ca.MX,
        params: Aero2Params,
        dt: float,
        inner_step: float,
        power_smoothing_w: float,
    ):
        check_start_current_bound(params, dt, inner_step)
        self.n = n
        self.params = params
        self.dt = dt
        self.inner_step = inner_step
        self.step_map = step_function(
            params, dt, inner_step, saturate=False, power_smoothing_w=power_smoothing_w
        )
        ws = speed_scale(params)
        self._scale = np.array([1.0, 1.0, ws, ws])
        d = ca.repmat(ca.DM(self._scale), 1, n)
        self.u = ca.MX.sym("u", 1, n)
        self._xs = ca.MX.sym("x", N_STATES, n)
        self.slack = ca.MX.sym("s", 1, n)
        x_all = ca.horzcat(x0, self._xs * d)
        x_next, self.energy = self.step_map.map(n)(x_all[:, :-1], self.u)
        self.theta = x_all[0, 1:]
        err = self.theta - ref
        i0, i1 = start_currents(params, x_all[2, :-1], x_all[3, :-1], self.u)
        self.w = ca.vertcat(ca.vec(self.u), ca.vec(self._xs), ca.vec(self.slack))
        self.g = ca.vertcat(
            ca.vec((x_next - x_all[:, 1:]) / d),
            ca.vec(self.slack - err),
            ca.vec(self.slack + err),
            ca.vec(i0),
            ca.vec(i1),
        )
        inf, imax = np.inf, params.i_max
        self.lbg = np.r_[np.zeros(N_STATES * n + 2 * n), np.full(2 * n, -imax)]
        self.ubg = np.r_[np.zeros(N_STATES * n), np.full(2 * n, inf), np.full(2 * n, imax)]
        self.lbx = np.r_[np.full(n, -params.u_max), np.full((N_STATES + 1) * n, -inf)]
        self.ubx = np.r_[np.full(n, params.u_max), np.full((N_STATES + 1) * n, inf)]

    def pack(self, u: np.ndarray, x: np.ndarray, s: np.ndarray) -> np.ndarray:
        """``w`` from inputs (n) [V], states at the step ends (4 x n, SI) and slacks (n)."""
        xs = np.asarray(x, dtype=float) / self._scale[:, None]
        return np.r_[np.asarray(u, dtype=float), xs.ravel(order="F"), np.asarray(s, dtype=float)]

    def unpack(self, w: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Inverse of :meth:`pack`: ``(u, x, s)``."""
        w = np.asarray(w, dtype=float).ravel()
        n = self.n
        x = w[n : (N_STATES + 1) * n].reshape((N_STATES, n), order="F") * self._scale[:, None]
        return w[:n].copy(), x, w[(N_STATES + 1) * n :].copy()

    def rollout(
        self, u: Sequence[float], x0: Sequence[float], ref: Sequence[float] | float
    ) -> np.ndarray:
        """``w`` of inputs ``u`` played from ``x0`` on the twin (:class:`~twin.plant.Aero2Plant`):
        states simulated, slacks ``|theta - ref|``; an initial guess."""
        plant = Aero2Plant(self.params, inner_step=self.inner_step)
        plant.reset(*x0)
        u = np.asarray(u, dtype=float)
        x = np.empty((N_STATES, self.n))
        for k in range(self.n):
            plant.step(float(u[k]), self.dt)
            x[:, k] = plant.state
        r = np.broadcast_to(np.asarray(ref, dtype=float), (self.n,))
        return self.pack(u, x, np.abs(x[0] - r))

    def pid_guess(
        self, x0: Sequence[float], ref: Sequence[float] | float, pid_params: Aero2Params
    ) -> np.ndarray:
        """``w`` of the twin's PID (:class:`twin.control.PitchPID`) from ``x0``: an initial guess
        that moves the rotors (at rest with ``u = 0`` every gradient of the pitch in ``u``
        vanishes, thrust being ``k_f w |w|``, so a zero guess is a stationary point)."""
        from twin.control import PitchPID

        plant = Aero2Plant(self.params, inner_step=self.inner_step)
        plant.reset(*x0)
        pid = PitchPID(self.dt, params=pid_params)
        r = np.broadcast_to(np.asarray(ref, dtype=float), (self.n,))
        x = np.empty((N_STATES, self.n))
        u = np.empty(self.n)
        for k in range(self.n):
            u[k] = pid(plant.theta, plant.omega, float(r[k]))
            plant.step(float(u[k]), self.dt)
            x[:, k] = plant.state
        return self.pack(u, x, np.abs(x[0] - r))
