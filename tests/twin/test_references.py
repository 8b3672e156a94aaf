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


# -- the held-out test set ----------------------------------------------------------------


def test_test_set_is_sixteen_80s_episodes_of_steps_sines_and_ramps():
    from twin.references import TEST_SET_EPISODES, held_out_set

    episodes = held_out_set(0.1)
    assert TEST_SET_EPISODES == len(episodes) == 16
    for ref in episodes:
        assert ref.shape == (800,)
        assert np.all(np.abs(ref) <= np.radians(40.0) + 1e-12)  # within the training range
    for ref in episodes[:10]:  # random steps: piecewise constant, holds of 5-15 s
        switches = np.flatnonzero(np.diff(ref)) + 1
        holds = np.diff(np.concatenate(([0], switches)))
        assert np.all((holds >= 50) & (holds <= 150))
    t = np.arange(800) * 0.1
    for ref in episodes[10:13]:  # sines: a least-squares sine fit (scipy) is exact
        from scipy.optimize import curve_fit

        spectrum = np.abs(np.fft.rfft(ref, n=16 * 800))
        w0 = 2 * np.pi * np.fft.rfftfreq(16 * 800, 0.1)[np.argmax(spectrum)]
        model = lambda t, a, w, ph: a * np.sin(w * t + ph)  # noqa: E731
        p, _ = curve_fit(model, t, ref, p0=(np.max(np.abs(ref)), w0, 0.0))
        assert np.max(np.abs(model(t, *p) - ref)) < 1e-6
        assert np.radians(10) - 1e-6 <= abs(p[0]) <= np.radians(40) + 1e-6  # amplitude
        assert 10 - 1e-3 <= 2 * np.pi / abs(p[1]) <= 40 + 1e-3  # period [s]
    for ref in episodes[13:]:  # ramps: start at 0, continuous, no jumps
        assert ref[0] == 0.0
        assert np.max(np.abs(np.diff(ref))) <= np.radians(80.0) / 50 + 1e-12  # <= 16 deg/s
        assert len(np.unique(np.round(np.diff(ref), 12))) > 3  # not steps


def test_test_set_is_fixed_and_named_by_its_hash():
    from twin.references import TEST_SET_NAME, VALIDATION_NAME, held_out_set, profile_sha256

    a, b = held_out_set(), held_out_set()
    assert all(np.array_equal(x, y) for x, y in zip(a, b, strict=True))
    # pinned: a change of the episodes (or of numpy's generator) must be a new set name
    assert TEST_SET_NAME == "test-v1"
    assert profile_sha256(TEST_SET_NAME) == (
        "6ec51811ffd06df183e5f370877eb9c8df4fe65b05265c18504cfe6e72f6c135"
    )
    # the hash is of the samples themselves
    import hashlib

    h = hashlib.sha256(validation_profile(0.1).astype("<f8").tobytes() + b"|").hexdigest()
    assert profile_sha256(VALIDATION_NAME) == h


def test_test_set_draws_no_training_seeds_stream():
    from twin.references import held_out_set

    episodes = held_out_set()
    for seed in range(200):  # a training env seeds numpy with SeedSequence(seed)
        train = random_steps(np.random.default_rng(seed), 80.0, 0.1)
        assert not any(np.array_equal(train, ref) for ref in episodes[:10])


def test_test_set_differs_from_validation_and_between_episodes():
    from twin.references import held_out_set

    episodes = held_out_set()
    val = validation_profile(0.1)
    assert not any(np.array_equal(val, ref) for ref in episodes)
    assert len({ref.tobytes() for ref in episodes}) == len(episodes)


def test_make_reference_test_kind_and_bad_episode():
    from twin.references import held_out_set, make_reference

    rng = np.random.default_rng(0)
    assert np.array_equal(make_reference("test", rng, 80.0, 0.1, episode=3), held_out_set()[3])
    with pytest.raises(ValueError, match="out of range"):
        make_reference("test", rng, 80.0, 0.1, episode=16)
    with pytest.raises(ValueError, match="lasts 80 s"):
        make_reference("test", rng, 90.0, 0.1)
