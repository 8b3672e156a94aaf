"""Step-response metrics against responses whose values are known in closed form.

First order ``y = A (1 - exp(-t / tau))``: rise time (10-90 %) ``tau ln 9``, settling time
(2 % band) ``tau ln 50``, no overshoot. Second order, damping ``zeta < 1``: overshoot
``exp(-pi zeta / sqrt(1 - zeta^2))``, the first peak at ``pi / (wn sqrt(1 - zeta^2))``.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from deploy.steps import episode_steps, response_metrics, summarize

TAU = 0.5


def _first_order(t, size, tau=TAU):
    return size * (1.0 - np.exp(-t / tau))


def _second_order(t, zeta, wn):
    wd = wn * math.sqrt(1.0 - zeta**2)
    phi = math.acos(zeta)
    return 1.0 - np.exp(-zeta * wn * t) * np.sin(wd * t + phi) / math.sqrt(1.0 - zeta**2)


def test_a_first_order_response():
    t = np.arange(0.0, 10.0 + 1e-9, 0.001)
    m = response_metrics(t, 10.0 + _first_order(t, 20.0), start=10.0, target=30.0)
    assert m["rise_time_s"] == pytest.approx(TAU * math.log(9.0), abs=1e-4)
    assert m["settling_time_s"] == pytest.approx(TAU * math.log(50.0), abs=1e-4)
    assert m["overshoot_pct"] == 0.0
    # over the last second, |e| = 20 exp(-t / tau) averaged over t in [9, 10]
    exact = 20.0 * TAU * (math.exp(-9.0 / TAU) - math.exp(-10.0 / TAU))
    assert m["steady_state_error_deg"] == pytest.approx(exact, rel=1e-2, abs=1e-9)


def test_a_falling_step_is_measured_on_its_own_size():
    t = np.arange(0.0, 8.0 + 1e-9, 0.001)
    m = response_metrics(t, 5.0 - _first_order(t, 30.0), start=5.0, target=-25.0)
    assert m["rise_time_s"] == pytest.approx(TAU * math.log(9.0), abs=1e-4)
    assert m["settling_time_s"] == pytest.approx(TAU * math.log(50.0), abs=1e-4)


@pytest.mark.parametrize("zeta", [0.2, 0.5, 0.7])
def test_a_second_order_response_overshoots_as_its_damping_says(zeta):
    wn = 3.0
    t = np.arange(0.0, 15.0, 0.0005)
    m = response_metrics(t, 40.0 * _second_order(t, zeta, wn), start=0.0, target=40.0)
    expected = 100.0 * math.exp(-math.pi * zeta / math.sqrt(1.0 - zeta**2))
    assert m["overshoot_pct"] == pytest.approx(expected, abs=1e-3)
    # settled: the last time outside the 2 % band lies within the envelope's bound
    envelope = -math.log(0.02 * math.sqrt(1.0 - zeta**2)) / (zeta * wn)
    assert 0.0 < m["settling_time_s"] <= envelope


def test_an_offset_is_the_steady_state_error_and_never_settles():
    t = np.arange(0.0, 6.0 + 1e-9, 0.01)
    y = _first_order(t, 20.0) - 1.5  # settles 1.5 deg short of 20: outside the 0.4 deg band
    m = response_metrics(t, y, start=0.0, target=20.0)
    assert m["steady_state_error_deg"] == pytest.approx(1.5, abs=1e-3)
    assert m["settling_time_s"] is None
    slow = response_metrics(t, _first_order(t, 20.0, tau=10.0), start=0.0, target=20.0)
    assert slow["rise_time_s"] is None  # never reaches 90 % within 6 s


def test_episode_steps_finds_every_setpoint_step_of_a_sampled_trace():
    dt = 0.1
    levels = [(0.0, 20.0), (8.0, -10.0), (15.0, 30.0)]  # (onset [s], level [deg]), 25 s
    n = 250
    ref = np.empty(n)
    theta = np.empty(n)
    y0 = 0.0
    for i, (t0, level) in enumerate(levels):
        k0 = int(round(t0 / dt))
        k1 = int(round(levels[i + 1][0] / dt)) if i + 1 < len(levels) else n
        ref[k0:k1] = level
        t_end = (np.arange(k0, k1) - k0 + 1) * dt  # the pitch at the end of each step
        theta[k0:k1] = y0 + _first_order(t_end, level - y0)
        y0 = theta[k1 - 1]
    steps = episode_steps(theta, ref, dt, episode=3)
    assert [(s.start_s, s.from_deg, s.to_deg, s.hold_s) for s in steps] == [
        (0.0, 0.0, 20.0, 8.0), (8.0, 20.0, -10.0, 7.0), (15.0, -10.0, 30.0, 10.0)
    ]  # fmt: skip
    for s in steps:
        assert s.episode == 3
        # sampled every 0.1 s, interpolated linearly: within a few ms of the exact values
        assert s.rise_time_s == pytest.approx(TAU * math.log(9.0), abs=0.02)
        assert s.settling_time_s == pytest.approx(TAU * math.log(50.0), abs=0.02)
        assert s.overshoot_pct < 0.01
    summary = summarize(steps)
    assert summary["rise_time_s"]["steps"] == 3 and summary["rise_time_s"]["without_value"] == 0
    assert summary["overshoot_pct"]["max"] < 0.01
