"""rl.evaluate: objectives from the raw trace, CSV round trip, atomic writes, NaN."""

from __future__ import annotations

import os

import numpy as np
import pytest

from records import TRACE_COLUMNS
from rl.errors import NonFiniteError
from rl.evaluate import ValidationTrace, read_trace


def _trace(n: int = 5) -> ValidationTrace:
    rng = np.random.default_rng(3)
    return ValidationTrace(
        time_s=np.arange(1, n + 1) * 0.1,
        theta_deg=rng.normal(size=n) * 10,
        theta_ref_deg=np.full(n, 10.0),
        u_v=rng.normal(size=n),
        power_w=rng.uniform(0, 5, size=n),
    )


def test_objectives_are_means_of_the_raw_signals():
    t = ValidationTrace(
        time_s=np.array([0.1, 0.2]),
        theta_deg=np.array([12.0, 7.0]),
        theta_ref_deg=np.array([10.0, 10.0]),
        u_v=np.array([1.0, -2.0]),
        power_w=np.array([0.5, 1.5]),
    )
    assert t.objectives() == {"tracking_error_deg": 2.5, "power_w": 1.0}


def test_csv_round_trip(tmp_path):
    t = _trace()
    path = t.to_csv(tmp_path / "trace.csv")
    assert path.read_text().splitlines()[0] == ",".join(TRACE_COLUMNS)
    back = read_trace(path)
    for c in TRACE_COLUMNS:
        np.testing.assert_array_equal(getattr(back, c), getattr(t, c))


@pytest.mark.parametrize("column", ["theta_deg", "power_w"])
def test_nan_in_trace_raises(column):
    t = _trace()
    getattr(t, column)[2] = np.nan
    with pytest.raises(NonFiniteError) as err:
        t.objectives()
    assert err.value.step == 2 and column in err.value.what


def test_trace_write_is_atomic(tmp_path, monkeypatch):
    path = tmp_path / "trace.csv"
    _trace().to_csv(path)
    before = path.read_bytes()

    def boom(*a, **k):
        raise OSError("disk full")

    monkeypatch.setattr(os, "replace", boom)
    with pytest.raises(OSError):
        _trace(7).to_csv(path)
    assert path.read_bytes() == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["trace.csv"]  # no temp file left


@pytest.mark.parametrize(("n_obs", "arch"), [(3, [64, 64]), (4, [128, 128]), (4, [16])])
def test_deterministic_actor_is_predict_bit_for_bit(n_obs, arch):
    """The rollout's fast action path against SB3's own ``predict(deterministic=True)``."""
    import gymnasium as gym
    from stable_baselines3 import PPO

    from rl.evaluate import deterministic_actor

    class Spaces(gym.Env):
        observation_space = gym.spaces.Box(-1.0, 1.0, (n_obs,), np.float32)
        action_space = gym.spaces.Box(-1.0, 1.0, (1,), np.float32)

    model = PPO("MlpPolicy", Spaces(), policy_kwargs={"net_arch": arch}, seed=7, device="cpu")
    with __import__("torch").no_grad():  # large output weights: many actions get clipped
        model.policy.action_net.weight.mul_(300.0)
    act = deterministic_actor(model)
    rng = np.random.default_rng(0)
    clipped = 0
    for _ in range(200):
        for obs in (
            rng.uniform(-1.2, 1.2, n_obs).astype(np.float32),
            rng.normal(size=n_obs),  # float64, as VecNormalize returns
        ):
            want = model.predict(obs, deterministic=True)[0]
            got = act(obs)
            assert got.dtype == want.dtype and got.shape == want.shape
            assert got.tobytes() == want.tobytes()
            clipped += abs(float(want[0])) == 1.0
    assert 20 < clipped < 380  # both the clipped and the interior branch are exercised
