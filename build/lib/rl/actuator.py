"""Actuator metrics of a validation trace: what a policy asks of the motors and the amplifier.

Over the ``n`` rows of a trace (row ``k`` holds the voltage ``u_k`` on
``[k dt, (k+1) dt)``; ``T`` = the last row's ``time_s`` = ``n dt``), with
``s_jk`` and ``e_jk`` the armature current of motor ``j`` at the start and at
the end of step ``k`` (``i<j>_start_a``, ``i<j>_a``):

==========================  ==================================================================
``voltage_tv_v_per_s``      ``sum_k |u_k - u_k-1| / T``, with ``u_-1 = 0`` [V/s]
``saturation_share``        share of the rows with ``|u_k| >= u_max``
``current_rms_a``           ``max_j sqrt(sum_k (s_jk^2 + s_jk e_jk + e_jk^2) / (3 n))`` [A]
``current_peak_a``          ``max_jk max(|s_jk|, |e_jk|)`` [A]
``current_limit_s``         ``dt / 2`` for each start and each end of a step at which a
                            motor's current is at ``i_max`` (the trapezoidal rule) [s]
``max_abs_pitch_deg``       ``max_k |theta_deg_k|`` [deg]
==========================  ==================================================================

Why these (``docs/records.md``, "Actuator metrics"): the current jumps when
the voltage steps and relaxes over the step, monotonically (``twin.safety``),
so the step's largest current is at one of its ends; the end-of-step sample
alone misses the surge. ``current_rms_a`` integrates the current as linear
within each step (exact for a linear current), per motor, and reports the
larger (the motor whose winding heats more). ``current_limit_s`` is the time
at the limit at the step's resolution: a step at the limit at both ends
counts whole (the current is monotone within it), at one end half, so it is
off by at most ``dt / 2`` per stretch at the limit. The three current metrics are
``None`` unless the trace has all four current columns, finite (the start
currents need the rotor speeds).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

__all__ = ["LIMIT_TOLERANCE", "actuator_metrics", "amplifier_limits"]

#: A value counts as at a limit when within this relative distance of it (the plant clips
#: to exactly the limit; the tolerance only absorbs a vendor FMU's unit scaling).
LIMIT_TOLERANCE = 1e-9

_CURRENTS = ("i0_start_a", "i0_a", "i1_start_a", "i1_a")


def _column(trace: Any, name: str) -> np.ndarray | None:
    value = getattr(trace, name, None)
    if value is None:
        return None
    value = np.asarray(value, dtype=np.float64)
    return value if value.size and np.all(np.isfinite(value)) else None


def actuator_metrics(trace: Any, *, u_max_v: float, i_max_a: float) -> dict[str, float | None]:
    """The :class:`records.ActuatorMetrics` fields of a validation trace (definitions above).

    Args:
        trace: a :class:`rl.evaluate.ValidationTrace` (or anything with its
            column attributes, each an ``(n,)`` array; the current columns may
            be ``None``).
        u_max_v: the amplifier's voltage limit [V] (``saturation_share``).
        i_max_a: the amplifier's current limit [A] (``current_limit_s``).

    Returns:
        ``{field: value}``; the current metrics ``None`` where the trace lacks
        a current column or holds a non-finite current.
    """
    u = np.asarray(trace.u_v, dtype=np.float64)
    n = len(u)
    if n == 0:
        raise ValueError("an empty trace has no actuator metrics")
    duration = float(trace.time_s[-1])
    if not duration > 0:
        raise ValueError(f"the trace's last time_s must be positive (its duration), got {duration}")
    dt = duration / n
    tv = float(np.sum(np.abs(np.diff(u, prepend=0.0))))
    out: dict[str, float | None] = {
        "voltage_tv_v_per_s": tv / duration,
        "saturation_share": float(np.mean(np.abs(u) >= u_max_v * (1.0 - LIMIT_TOLERANCE))),
        "current_rms_a": None,
        "current_peak_a": None,
        "current_limit_s": None,
        "max_abs_pitch_deg": float(np.max(np.abs(np.asarray(trace.theta_deg, dtype=np.float64)))),
    }
    cols = [_column(trace, c) for c in _CURRENTS]
    if any(c is None or len(c) != n for c in cols):
        return out
    s0, e0, s1, e1 = cols
    # mean of i^2 over a step for a current linear from s to e: (s^2 + s e + e^2) / 3
    rms = [
        math.sqrt(float(np.mean((s * s + s * e + e * e) / 3.0))) for s, e in ((s0, e0), (s1, e1))
    ]
    limit = i_max_a * (1.0 - LIMIT_TOLERANCE)
    starts = np.maximum(np.abs(s0), np.abs(s1))  # (n,): the larger |i| of the motors
    ends = np.maximum(np.abs(e0), np.abs(e1))
    out["current_rms_a"] = max(rms)
    out["current_peak_a"] = float(max(np.max(starts), np.max(ends)))
    ends_at_limit = np.count_nonzero(starts >= limit) + np.count_nonzero(ends >= limit)
    out["current_limit_s"] = 0.5 * dt * int(ends_at_limit)
    return out


def amplifier_limits(env: Any) -> dict[str, float]:
    """``{"u_max_v", "i_max_a"}`` of a :class:`twin.env.Aero2PitchEnv`'s current episode.

    The voltage limit is the smaller of the action's scale (24 V) and the
    plant's amplifier limit ``u_max``; the current limit is the plant's
    ``i_max`` (the episode's parameters, else the twin's defaults).
    """
    motor = env.motor
    return {"u_max_v": min(env.config.u_max_v, motor.u_max), "i_max_a": motor.i_max}
