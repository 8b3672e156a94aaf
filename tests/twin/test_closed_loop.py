"""The closed-loop runner and the objectives it measures, on a plant simple enough to do by hand."""

from __future__ import annotations

import math

import numpy as np
import pytest

from twin.closed_loop import run_profile
from twin.simulator import Signals


class _Servo:
    """theta follows u / 10 rad exactly; power = |u| W."""

    dt = 0.5

    def reset(self, theta0=0.0, omega0=0.0, params=None):
        self.t, self.theta = 0.0, theta0
        return Signals(0.0, theta0, 0.0, 0.0, 0.0)

    def step(self, u):
        self.t += self.dt
        self.theta = u / 10
        return Signals(self.t, self.theta, 0.0, u, abs(u))


class _Constant:
    def __init__(self, u):
        self.u, self.resets = u, 0

    def reset(self):
        self.resets += 1

    def __call__(self, theta, omega, ref):
        return self.u


def test_objectives_by_hand():
    ctrl = _Constant(2.0)  # theta = 0.2 rad after every step
    ref = [0.0, 0.2, 0.4, 0.2]
    tr = run_profile(_Servo(), ctrl, ref)
    assert ctrl.resets == 1
    np.testing.assert_allclose(tr.time, [0.5, 1.0, 1.5, 2.0])
    np.testing.assert_allclose(tr.theta, 0.2)
    # |errors| = 0.2, 0, 0.2, 0 rad -> mean 0.1 rad
    assert tr.mean_abs_error_deg == pytest.approx(math.degrees(0.1))
    assert tr.mean_power_w == pytest.approx(2.0)
    assert tr.cost_per_step_us >= 0


def test_bad_reference_and_controller():
    with pytest.raises(ValueError, match="non-empty 1-D"):
        run_profile(_Servo(), _Constant(1.0), [])
    with pytest.raises(ValueError, match="non-finite voltage nan at step 0"):
        run_profile(_Servo(), _Constant(math.nan), [0.0])
