"""An LQI front: discrete LQR with integral action on the twin linearized in torque space.

The controller and its design are in :mod:`baselines.lqi` (re-exported here).

:func:`lqi_front` sweeps the input weight ``r`` (and ``q_omega``, ``q_z``, the band) on a grid, scores
every design on validation and the non-dominated ones on the test set.
"""

from __future__ import annotations

import time
from collections.abc import Sequence

import numpy as np

from twin.env_config import EnvConfig
from twin.references import VALIDATION_NAME
from twin.scoring import score_controller

from .classical import ClassicalFront, finish_front, make_controller, zero_controller
from .errors import BaselineInputError
from .lqi import LQIController, LQIWeights, dlqr, lqi_gains, torque_space_model

__all__ = [
    "LQIController",
    "LQIWeights",
    "R_VALUES",
    "dlqr",
    "lqi_front",
    "lqi_gains",
    "torque_space_model",
]

#: The input weights :func:`lqi_front` sweeps by default: ``r = wn^-4`` of a double integrator's
#: LQR, ``wn`` from about 0.3 to 6 rad/s (as the PID's search range).
R_VALUES: tuple[float, ...] = tuple(float(x) for x in np.logspace(-3, 2, 21))


def lqi_front(
    env_config: EnvConfig,
    *,
    scheduled: bool = True,
    r_values: Sequence[float] = R_VALUES,
    q_omega_values: Sequence[float] = (0.0, 0.1, 1.0),
    q_z_values: Sequence[float] = (0.01, 0.1, 1.0),
    integral_bands: Sequence[float] = (0.05, 0.2),
    include_zero: bool = True,
) -> ClassicalFront:
    """Sweep the LQI's weights on a grid, score each design on validation, the front on test.

    Args:
        env_config: any config of the plant.
        scheduled: gain-schedule on the reference (else the 0-deg design).
        r_values: the input weights swept [s^4].
        q_omega_values: the pitch-rate weights swept [s^2].
        q_z_values: the integral weights swept [1/s^2].
        integral_bands: the anti-windup bands swept [rad].
        include_zero: ``u = 0`` is a candidate too.

    Returns:
        The validation non-dominated designs, each scored on ``test-v1`` (``seed`` None: the
        grid is deterministic).
    """
    grid = [
        (r, qw, qz, band)
        for r in r_values
        for qw in q_omega_values
        for qz in q_z_values
        for band in integral_bands
    ]
    if not grid:
        raise BaselineInputError("r_values", "the grid is empty")
    t0 = time.perf_counter()
    candidates, steps = [], 0
    for r, qw, qz, band in grid:
        params = {
            "r": float(r),
            "q_omega": float(qw),
            "q_z": float(qz),
            "integral_band": float(band),
            "scheduled": float(scheduled),
        }
        s = score_controller(
            make_controller("lqi", params, env_config), env_config, VALIDATION_NAME
        )
        steps += s.env_steps
        candidates.append(("lqi", params, s))
    if include_zero:
        s = score_controller(zero_controller, env_config, VALIDATION_NAME)
        steps += s.env_steps
        candidates.append(("zero", {}, s))
    search_seconds = time.perf_counter() - t0
    return finish_front(
        "lqi",
        candidates,
        env_config,
        prefilter=False,
        bounds={
            "r": (min(r_values), max(r_values)),
            "q_omega": (min(q_omega_values), max(q_omega_values)),
            "q_z": (min(q_z_values), max(q_z_values)),
            "integral_band": (min(integral_bands), max(integral_bands)),
        },
        budget={"evaluations": len(grid)},
        seed=None,
        search_env_steps=steps,
        search_seconds=search_seconds,
        extra={"scheduled": scheduled, "grid": "r x q_omega x q_z x integral_band"},
    )
