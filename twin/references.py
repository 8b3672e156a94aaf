"""Reference (setpoint) profiles for the pitch angle.

The validation profile, on which every policy's objectives are measured, is
defined here and only here: :data:`VALIDATION_SETPOINTS_DEG` held
:data:`VALIDATION_HOLD_S` seconds each, 80 s in all, starting at rest.
"""

from __future__ import annotations

import math

import numpy as np

__all__ = [
    "VALIDATION_HOLD_S",
    "VALIDATION_SETPOINTS_DEG",
    "validation_profile",
]

#: The 8 setpoints [deg] of the fixed validation profile, each held 10 s.
VALIDATION_SETPOINTS_DEG: tuple[float, ...] = (10.0, 30.0, -20.0, 0.0, 40.0, -35.0, 15.0, -10.0)
VALIDATION_HOLD_S: float = 10.0


def validation_profile(dt: float = 0.1) -> np.ndarray:
    """The validation reference [rad] sampled every ``dt`` seconds.

    Returns:
        ``n`` array, ``n = round(80 / dt)``; sample ``k`` is the reference
        in force on ``[k dt, (k+1) dt)``.
    """
    if not dt > 0:
        raise ValueError(f"dt must be positive, got {dt!r}")
    total = VALIDATION_HOLD_S * len(VALIDATION_SETPOINTS_DEG)
    n = int(round(total / dt))
    t = np.arange(n) * dt
    idx = np.minimum((t / VALIDATION_HOLD_S + 1e-9).astype(int), len(VALIDATION_SETPOINTS_DEG) - 1)
    return np.deg2rad(np.asarray(VALIDATION_SETPOINTS_DEG))[idx]
