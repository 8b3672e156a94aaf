"""Step-response metrics of a pitch trace: rise time, overshoot, settling time, steady state.

For each setpoint step of an episode (the reference changes from level ``a`` to level ``r``
at the start of a step; the first step goes from the rest at 0 to the first level), with
``A = r - a`` the step's size and ``z(t) = (y(t) - a) / A`` the response normalized to it:

* rise time: the time from ``z = 0.1`` to ``z = 0.9`` (each the first crossing, linear
  interpolation between samples); ``None`` when ``z`` never reaches 0.9 within the hold;
* overshoot [%]: ``100 max(0, max z - 1)``;
* settling time: the time after which ``|y - r|`` stays within ``2 %`` of ``|A|`` to the end of
  the hold (the crossing interpolated between samples); ``None`` when the last sample is
  outside that band;
* steady-state error [deg]: the mean ``|y - r|`` over the last second of the hold.

Times count from the step's onset; the sample at time 0 is the pitch at the onset (the end
of the previous step, or the initial pitch), sample ``j`` the pitch at the end of the
``j``-th step of the hold. numpy only.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import asdict, dataclass

import numpy as np

__all__ = [
    "SETTLING_BAND",
    "STEADY_STATE_WINDOW_S",
    "StepMetrics",
    "episode_steps",
    "response_metrics",
    "summarize",
]

#: The settling band, a share of the step's size.
SETTLING_BAND: float = 0.02
#: The window at the end of each hold over which the steady-state error is averaged [s].
STEADY_STATE_WINDOW_S: float = 1.0


def _first_crossing(t: np.ndarray, z: np.ndarray, level: float) -> float | None:
    above = np.flatnonzero(z >= level)
    if not above.size:
        return None
    j = int(above[0])
    if j == 0:
        return float(t[0])
    z0, z1 = z[j - 1], z[j]
    return float(t[j - 1] + (level - z0) / (z1 - z0) * (t[j] - t[j - 1]))


def response_metrics(
    t: Sequence[float],
    y: Sequence[float],
    start: float,
    target: float,
    band: float = SETTLING_BAND,
    window_s: float = STEADY_STATE_WINDOW_S,
) -> dict[str, float | None]:
    """The metrics of one step response (module docstring).

    Args:
        t: sample times from the onset [s], ascending, ``t[0] = 0``.
        y: the response at those times [deg].
        start: the level the reference steps from [deg].
        target: the level it steps to [deg].
        band: the settling band, a share of ``|target - start|``.
        window_s: the steady-state window at the end [s].

    Returns:
        ``rise_time_s``, ``overshoot_pct``, ``settling_time_s``, ``steady_state_error_deg``.

    Raises:
        ValueError: a zero step, or ``t`` and ``y`` of different lengths.
    """
    t = np.asarray(t, dtype=float)
    y = np.asarray(y, dtype=float)
    if t.shape != y.shape or t.ndim != 1 or len(t) < 2:
        raise ValueError("t and y must be 1-d arrays of the same length (at least 2)")
    size = target - start
    if size == 0:
        raise ValueError("a step of size 0 has no step response")
    z = (y - start) / size
    t10, t90 = _first_crossing(t, z, 0.1), _first_crossing(t, z, 0.9)
    rise = None if t10 is None or t90 is None else t90 - t10
    overshoot = 100.0 * max(0.0, float(np.max(z)) - 1.0)
    err = np.abs(y - target)
    tol = band * abs(size)
    outside = np.flatnonzero(err > tol)
    if not outside.size:
        settling: float | None = 0.0
    elif outside[-1] == len(t) - 1:
        settling = None
    else:
        j = int(outside[-1])
        frac = (err[j] - tol) / (err[j] - err[j + 1])
        settling = float(t[j] + frac * (t[j + 1] - t[j]))
    tail = t >= t[-1] - window_s + 1e-9 * max(1.0, t[-1])
    ss = float(np.mean(err[tail])) if np.any(tail) else None
    return {
        "rise_time_s": rise,
        "overshoot_pct": overshoot,
        "settling_time_s": settling,
        "steady_state_error_deg": ss,
    }


@dataclass(frozen=True)
class StepMetrics:
    """One setpoint step of an episode and its response's metrics."""

    episode: int
    start_s: float
    """the onset, from the episode's start [s]"""
    from_deg: float
    to_deg: float
    hold_s: float
    rise_time_s: float | None
    overshoot_pct: float
    settling_time_s: float | None
    steady_state_error_deg: float | None

    @property
    def size_deg(self) -> float:
        return self.to_deg - self.from_deg

    def to_dict(self) -> dict[str, float | int | None]:
        return {**asdict(self), "size_deg": self.size_deg}


def episode_steps(
    theta_deg: Sequence[float],
    ref_deg: Sequence[float],
    dt: float,
    episode: int = 0,
    theta0_deg: float = 0.0,
    rest_deg: float = 0.0,
) -> list[StepMetrics]:
    """Every setpoint step of one episode's trace and its metrics.

    Args:
        theta_deg: the pitch at the end of each step [deg].
        ref_deg: the reference each step was applied against [deg].
        dt: the step [s].
        episode: the episode's index (recorded).
        theta0_deg: the pitch at the episode's start [deg].
        rest_deg: the level before the first reference sample (the rest the episode starts
            from) [deg].
    """
    theta = np.asarray(theta_deg, dtype=float)
    ref = np.asarray(ref_deg, dtype=float)
    n = len(ref)
    onsets = [k for k in range(n) if ref[k] != (ref[k - 1] if k else rest_deg)]
    out = []
    for i, k0 in enumerate(onsets):
        k1 = onsets[i + 1] if i + 1 < len(onsets) else n
        before = theta[k0 - 1] if k0 else theta0_deg
        y = np.concatenate([[before], theta[k0:k1]])
        t = np.arange(len(y)) * dt
        start = float(ref[k0 - 1]) if k0 else rest_deg
        m = response_metrics(t, y, start, float(ref[k0]))
        out.append(
            StepMetrics(
                episode=episode,
                start_s=round(k0 * dt, 9),
                from_deg=start,
                to_deg=float(ref[k0]),
                hold_s=round((k1 - k0) * dt, 9),
                **m,
            )
        )
    return out


def summarize(
    steps: Sequence[StepMetrics], min_size_deg: float = 0.0, min_hold_s: float = 0.0
) -> dict[str, dict]:
    """Median, mean and largest of each metric over the steps at least ``min_size_deg`` in
    size and held at least ``min_hold_s``, and how many of them have no value (``None``:
    never rose to 90 %, never settled)."""
    use = [s for s in steps if abs(s.size_deg) >= min_size_deg and s.hold_s >= min_hold_s - 1e-9]
    out: dict[str, dict] = {}
    for name in ("rise_time_s", "overshoot_pct", "settling_time_s", "steady_state_error_deg"):
        vals = [getattr(s, name) for s in use]
        have = np.array([v for v in vals if v is not None and math.isfinite(v)], dtype=float)
        out[name] = {
            "steps": len(use),
            "without_value": len(vals) - len(have),
            "median": float(np.median(have)) if len(have) else None,
            "mean": float(np.mean(have)) if len(have) else None,
            "max": float(np.max(have)) if len(have) else None,
        }
    return out
