"""Reference profiles: the validation profile, seeded training steps, sines."""

from __future__ import annotations

import math

import numpy as np
import pytest

from twin.references import (
    make_reference,
    random_sine,
    random_steps,
    sine_profile,
    validation_profile,
)


def _runs(profile: np.ndarray) -> list[tuple[float, int]]:
    """(level, length) of each constant run."""
    runs: list[tuple[float, int]] = []
    for x in profile:
        if runs and runs[-1][0] == x:
            runs[-1] = (x, runs[-1][1] + 1)
        else:
            runs.append((x, 1))
    return runs


def test_validation_profile_is_the_eight_setpoints_ten_seconds_each():
    expected_deg = (
        [10] * 100
        + [30] * 100
        + [-20] * 100
        + [0] * 100
        + [40] * 100
        + [-35] * 100
        + [15] * 100
        + [-10] * 100
    )
    got = validation_profile(0.1)
    assert got.shape == (800,)
    np.testing.assert_allclose(np.degrees(got), expected_deg, rtol=0, atol=1e-12)


def test_validation_profile_other_step():
    got = validation_profile(0.05)
    assert got.shape == (1600,)
    # sample 199 covers [9.95, 10.0): still the first setpoint; sample 200 the second
    assert math.degrees(got[199]) == pytest.approx(10.0)
    assert math.degrees(got[200]) == pytest.approx(30.0)


def test_random_steps_are_seeded():
    a = random_steps(np.random.default_rng(7), 200.0)
    b = random_steps(np.random.default_rng(7), 200.0)
    c = random_steps(np.random.default_rng(8), 200.0)
    assert a.shape == (2000,)
    assert np.array_equal(a, b)
    assert not np.array_equal(a, c)


def test_random_steps_levels_and_holds_follow_plant_md():
    rng = np.random.default_rng(0)
    holds, levels = [], []
    for _ in range(200):
        runs = _runs(random_steps(rng, 200.0, 0.1))
        for level, length in runs[:-1]:  # the last run is cut by the episode end
            holds.append(length)
            levels.append(level)
        assert runs[-1][1] <= 150
    holds_s = np.array(holds) * 0.1
    levels_deg = np.degrees(levels)
    assert holds_s.min() >= 5.0 - 1e-9 and holds_s.max() <= 15.0 + 1e-9
    assert abs(holds_s.mean() - 10.0) < 0.3  # uniform on [5, 15]
    assert np.abs(levels_deg).max() <= 40.0
    assert abs(levels_deg.std() - 40.0 / math.sqrt(3.0)) < 1.5  # uniform on [-40, 40]
    assert abs(levels_deg.mean()) < 1.5


def test_sine_profile_values():
    s = sine_profile(20.0, 0.1, amplitude_deg=30.0, period_s=20.0)
    assert s.shape == (200,)
    assert s[0] == 0.0
    assert math.degrees(s[50]) == pytest.approx(30.0)  # quarter period
    assert math.degrees(s[150]) == pytest.approx(-30.0)
    assert (
        np.abs(np.diff(s)).max() < math.radians(30.0) * 2 * math.pi / 20.0 * 0.1 * 1.001
    )  # smooth


def test_random_sine_ranges():
    for seed in range(20):
        s = random_sine(np.random.default_rng(seed), 200.0)
        assert 10.0 - 1e-9 <= np.degrees(np.abs(s)).max() <= 40.0 + 1e-9


def test_make_reference_dispatch_and_errors():
    rng = np.random.default_rng(0)
    assert np.array_equal(make_reference("validation", rng, 80.0), validation_profile())
    assert make_reference("validation", rng, 20.0).shape == (200,)
    with pytest.raises(ValueError, match="80 s"):
        make_reference("validation", rng, 81.0)
    with pytest.raises(ValueError, match="unknown reference kind"):
        make_reference("ramp", rng, 10.0)
    with pytest.raises(ValueError, match="dt"):
        make_reference("train", rng, 10.0, dt=0.0)
