"""``twin.env.observation_layout``: one named entry per observation entry, in the env's order."""

from __future__ import annotations

import math

import numpy as np
import pytest

from twin.env import Aero2PitchEnv, EnvConfig, observation_layout


@pytest.mark.parametrize("pitch", ["clipped", "sincos"])
@pytest.mark.parametrize("observed", [(False, False), (True, False), (True, True)])
def test_layout_names_each_entry(pitch, observed):
    alpha, wear = observed
    cfg = EnvConfig(
        backend="python",
        pitch_observation=pitch,
        observe_alpha=alpha,
        observe_wear=wear,
        alpha=0.2,
        wear_weight=0.1 if wear else 0.0,
        init_theta_deg=0.0,
    )
    env = Aero2PitchEnv(cfg)
    try:
        obs, _ = env.reset(seed=0, options={"theta0_deg": 30.0})
    finally:
        env.close()
    names = [n for n, _ in observation_layout(cfg)]
    assert len(names) == obs.shape[0]
    head = ["sin_pitch", "cos_pitch"] if pitch == "sincos" else ["pitch"]
    tail = ["alpha"] * alpha + ["wear_weight"] * wear
    assert names == [*head, "pitch_rate", "reference", *tail]
    at = dict(zip(names, obs.tolist(), strict=True))
    if pitch == "sincos":
        assert at["sin_pitch"] == pytest.approx(math.sin(math.radians(30.0)), abs=1e-7)
    else:
        assert at["pitch"] == pytest.approx(30.0 / 90.0, abs=1e-7)
    if alpha:
        assert at["alpha"] == np.float32(2 * 0.2 - 1)
    if wear:
        assert at["wear_weight"] == np.float32(2 * 0.1 - 1)
