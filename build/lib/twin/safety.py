"""The actuator side of the environment: the motors' quasi-static armature model and the safety layer.

Both rotors are driven by DC motors through an amplifier (``docs/plant.md``).
Their armature inductance is neglected (quasi-static armature), so the
current follows the voltage at once:

    i0 = clip(( u - k_m w0) / R_m, +-i_max)        # rotor 0 gets u
    i1 = clip((-u - k_m w1) / R_m, +-i_max)        # rotor 1 gets -u

with the rotor speeds ``w0``, ``w1``. Right after a voltage step the rotor
speed has not changed yet, so the current jumps; it then relaxes towards its
steady state ``i_ss = g u`` (``g = k_d / (k_t k_m + k_d R_m)``, from
``J_r dw/dt = k_t i - k_d w``) as the rotor speeds up or slows down. The
rotor speed is the state of a first-order system held at a constant voltage,
so it moves monotonically within a step, and so does the current: the
largest ``|i|`` of a step is at its start or at its end, and never more than
``max(|i_start|, g |u|)``.

:class:`MotorModel` holds the constants of an episode's plant and computes the
start-of-step currents; :class:`SafetyLayer` limits the voltage the FMU
receives (``EnvConfig.voltage_rate_limit_v_per_s``, ``EnvConfig.current_limit_a``;
``docs/env.md``, "Safety layer").
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

from .plant import Aero2Params

__all__ = ["MotorModel", "SafetyLayer"]


@dataclass(frozen=True)
class MotorModel:
    """The constants of both motors and the amplifier (``twin/plant.py`` names and units)."""

    R_m: float
    """Armature resistance [Ohm]."""
    k_m: float
    """Back-EMF constant [V s/rad]."""
    k_t: float
    """Torque constant [N m/A]."""
    k_d: float
    """Rotor viscous drag [N m s/rad]."""
    i_max: float
    """Amplifier current limit [A]: the current saturates at +-i_max."""
    u_max: float
    """Amplifier voltage limit [V]: the plant clips its input to +-u_max."""

    @classmethod
    def of(cls, params: Mapping[str, float] | None = None) -> MotorModel:
        """The model of a plant with these parameters (the rest: :class:`twin.plant.Aero2Params`)."""
        p = Aero2Params(**dict(params or {}))
        return cls(p.R_m, p.k_m, p.k_t, p.k_d, p.i_max, p.u_max)

    @property
    def steady_amps_per_volt(self) -> float:
        """``g`` [A/V]: the steady-state current of a held voltage is ``g u`` (unsaturated)."""
        return self.k_d / (self.k_t * self.k_m + self.k_d * self.R_m)

    def currents(self, u: float, w0: float, w1: float) -> tuple[float, float]:
        """Armature currents [A] of both motors at voltage ``u`` [V] and rotor speeds [rad/s].

        The plant's own expressions (``twin.plant.outputs``), so with the speeds at
        the start of a step they are the currents right after ``u`` is applied.
        """
        u = min(max(u, -self.u_max), self.u_max)
        i0 = min(max((u - self.k_m * w0) / self.R_m, -self.i_max), self.i_max)
        i1 = min(max((-u - self.k_m * w1) / self.R_m, -self.i_max), self.i_max)
        return i0, i1


class SafetyLayer:
    """Limits the voltage before the FMU: a rate limit [V/s] and a current limit [A].

    Args:
        dt: the step [s]; the rate limit allows ``|u_k - u_k-1| <= rate dt``.
        voltage_rate_limit: [V/s], or ``None`` for no rate limit.
        current_limit: [A], or ``None`` for no current limit.

    :meth:`apply` takes the commanded voltage and returns the one the FMU
    receives. The rate limit holds exactly, always (it depends on nothing but
    the previous voltage). The current limit keeps the start-of-step current
    of both motors within ``+-current_limit`` (the speeds at the step's start
    and :class:`MotorModel`, set per episode by :meth:`reset`) and the voltage
    within ``+-current_limit / g``, so that the steady state the current
    relaxes to is within the limit too: the current then stays within it over
    the whole step. From rotors at rest the second bound never binds (the
    first keeps each rotor below the speed whose steady current is the
    limit, ``k_t current_limit / k_d``); it guards rotors that start faster.
    Where both limits cannot hold (only when the plant does not follow the
    model: the previous voltage always satisfies both), the rate limit wins.
    """

    def __init__(self, dt: float, voltage_rate_limit: float | None, current_limit: float | None):
        self._max_step = None if voltage_rate_limit is None else voltage_rate_limit * dt
        self._limit = current_limit
        self._motor = MotorModel.of()
        self._u_steady = float("inf")

    def reset(self, motor: MotorModel) -> None:
        """Use the motor constants of the episode's plant."""
        self._motor = motor
        if self._limit is not None:
            self._u_steady = self._limit / motor.steady_amps_per_volt

    def apply(self, u: float, u_prev: float, w0: float, w1: float) -> tuple[float, float, float]:
        """The voltage the FMU receives, and what each limit removed.

        Args:
            u: the commanded voltage [V].
            u_prev: the voltage of the previous step [V] (0 before the first).
            w0, w1: the rotor speeds at the start of the step [rad/s].

        Returns:
            ``(u_applied, rate_clip, current_clip)`` [V], with
            ``u_applied = u + rate_clip + current_clip``.
        """
        rate_clip = current_clip = 0.0
        step = self._max_step
        if step is not None:
            lo, hi = u_prev - step, u_prev + step
            v = lo if u < lo else (hi if u > hi else u)
            rate_clip, u = v - u, v
        if self._limit is not None:
            m = self._motor
            margin = m.R_m * self._limit
            emf0, emf1 = m.k_m * w0, -m.k_m * w1  # the voltages at which each current is zero
            lo = max(emf0, emf1) - margin
            hi = min(emf0, emf1) + margin
            if lo > hi:  # no voltage keeps both within: the one with the smaller largest excess
                lo = hi = 0.5 * (lo + hi)
            else:
                steady = self._u_steady
                s_lo, s_hi = max(lo, -steady), min(hi, steady)
                if s_lo <= s_hi:
                    lo, hi = s_lo, s_hi
                else:  # the start-of-step limit first: its voltage nearest the steady-state bound
                    lo = hi = lo if lo > steady else hi
            v = lo if u < lo else (hi if u > hi else u)
            current_clip, u = v - u, v
            if step is not None:  # the rate limit is the hard one
                lo, hi = u_prev - step, u_prev + step
                v = lo if u < lo else (hi if u > hi else u)
                rate_clip, u = rate_clip + v - u, v
        return u, rate_clip, current_clip
