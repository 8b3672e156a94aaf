"""``EnvConfig.pitch_observation = "sincos"``: the pitch observed as its sine and cosine.

Expected values: ``math.sin`` and ``math.cos`` of the pitch the env reports in
``info`` (the FMU's), and the clipped layout of docs/env.md, which the sincos
env must reproduce in every other entry, reward and ``info`` for the same seed
and actions (only what the policy sees of the pitch differs).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from twin.env import EnvConfig, EnvConfigError


def _validation(make, **kw):
    return make(alpha=0.3, reference="validation", init_theta_deg=0.0, episode_seconds=80.0, **kw)


@pytest.mark.parametrize("theta0", [45.0, 120.0, -150.0, 180.0])
def test_sine_and_cosine_of_the_initial_pitch(make, theta0):
    env = _validation(make, pitch_observation="sincos")
    obs, info = env.reset(options={"theta0_deg": theta0})
    t = math.radians(theta0)
    # the first validation reference is 10 deg (docs/plant.md), scaled by 90 deg
    np.testing.assert_allclose(obs, [math.sin(t), math.cos(t), 0.0, 10.0 / 90.0], atol=1e-7)
    assert info["theta_deg"] == pytest.approx(theta0)


def test_angles_past_90_deg_that_the_clipped_pitch_confuses_are_told_apart(make):
    clipped = _validation(make)
    sincos = _validation(make, pitch_observation="sincos")
    seen_clipped = {clipped.reset(options={"theta0_deg": a})[0][0] for a in (100.0, 135.0, 170.0)}
    seen_sincos = {
        tuple(sincos.reset(options={"theta0_deg": a})[0][:2]) for a in (100.0, 135.0, 170.0)
    }
    assert seen_clipped == {np.float32(1.0)} and len(seen_sincos) == 3


@pytest.mark.parametrize("backend", ["fmu", "python"])
def test_only_the_pitch_entries_differ_from_the_clipped_layout(make, backend):
    kw = dict(alpha=0.2, wear_weight=0.1, episode_seconds=30.0, backend=backend)
    clipped = make(**kw)
    sincos = make(**kw, pitch_observation="sincos")
    oc, ic = clipped.reset(seed=7)
    os_, is_ = sincos.reset(seed=7)
    assert ic["theta_deg"] == is_["theta_deg"]
    # full thrust for 6 s drives the beam past 90 deg, then random actions
    actions = [np.ones(1, np.float32)] * 60 + list(
        np.random.default_rng(1).uniform(-1, 1, (240, 1)).astype(np.float32)
    )
    beyond = 0
    for a in actions:
        oc, rc, _, tc, ic = clipped.step(a)
        os_, rs, _, ts, is_ = sincos.step(a)
        assert rc == rs and tc == ts
        assert {k: ic[k] for k in ic} == pytest.approx({k: is_[k] for k in is_}, nan_ok=True)
        t = math.radians(is_["theta_deg"])
        np.testing.assert_allclose(os_[:2], [math.sin(t), math.cos(t)], atol=1e-6)
        assert os_[2:].tobytes() == oc[1:].tobytes()
        beyond += abs(is_["theta_deg"]) > 90.0
    assert beyond > 0 and tc


def test_the_weights_stay_the_last_entries_and_the_checkers_pass(make):
    from gymnasium.utils.env_checker import check_env

    env = make(alpha=0.2, pitch_observation="sincos", observe_alpha=True, observe_wear=True)
    assert env.observation_space.shape == (6,)
    obs, _ = env.reset(seed=0, options={"alpha": 0.25, "wear_weight": 0.5})
    assert (obs[-2], obs[-1]) == (np.float32(-0.5), np.float32(0.0))
    check_env(env, skip_render_check=True)
    assert make(alpha=0.2, pitch_observation="sincos").observation_space.shape == (4,)


def test_an_unknown_pitch_observation_is_refused_naming_the_field():
    with pytest.raises(EnvConfigError) as exc:
        EnvConfig(alpha=0.5, pitch_observation="wrapped")
    assert exc.value.field == "pitch_observation" and "'sincos'" in str(exc.value)


def test_records_round_trip_and_older_records_mean_the_clipped_pitch():
    cfg = EnvConfig(alpha=0.5, pitch_observation="sincos")
    assert EnvConfig.from_dict(cfg.to_dict()) == cfg
    older = EnvConfig(alpha=0.5).to_dict()
    del older["pitch_observation"]
    assert EnvConfig.from_dict(older).pitch_observation == "clipped"
    assert cfg.validation_twin().pitch_observation == "sincos"
