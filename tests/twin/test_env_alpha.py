"""Alpha per episode (``reset(options={"alpha": a})``) and the opt-in alpha observation.

Expected values: the reward formula of plant.md written out here, the scaling
``2 alpha - 1``, the one-alpha env itself (same seed, same actions), and a
digest of the one-alpha env's observations recorded from the env as it was
before alpha could change per episode (commit c0175d6, the same script as
:func:`_digest`), so the default env is pinned bit for bit.
"""

from __future__ import annotations

import hashlib
import math

import numpy as np
import pytest

from twin.env import Aero2PitchEnv, EnvConfig, EnvConfigError, ResetOptionError

P_MAX = 96.0


def _hand_reward(alpha: float, info: dict) -> float:
    e = min(abs(math.radians(info["theta_deg"] - info["theta_ref_deg"])) / (math.pi / 2), 1.0)
    p = min(info["power_w"] / P_MAX, 1.0)
    return -(1 - alpha) * e - alpha * p


def _actions(n: int, seed: int = 7) -> np.ndarray:
    return np.random.default_rng(seed).uniform(-1.2, 1.2, (n, 1)).astype(np.float32)


# -- the one-alpha env is unchanged ------------------------------------------------------------
#: sha256 over the observations, e_norm and theta_deg of 400 steps (a reset at step 300),
#: recorded with the env of commit c0175d6 (python backend, 30 s episodes).
RECORDED = {
    (0.0, "train", 3): "2f3f5406be561c36dc296899d32f37bc1b556fc8b2345a3af0fd6f102daeb963",
    (0.37, "sine", 11): "2108394e47eace28209cea649b1610b46e4a72689d9d6d5e9d1750a8ffbbff45",
    (1.0, "train", 5): "761a092c804589b6fe8ff918e26176d825991a483016bdadd319f2e23eb58d56",
}


def _digest(alpha: float, reference: str, seed: int) -> str:
    env = Aero2PitchEnv(
        EnvConfig(alpha=alpha, backend="python", reference=reference, episode_seconds=30.0)
    )
    h = hashlib.sha256()
    obs, _ = env.reset(seed=seed)
    h.update(obs.tobytes())
    for k, a in enumerate(_actions(400)):
        if k == 300:
            obs, _ = env.reset()
            h.update(obs.tobytes())
        obs, reward, _, _, info = env.step(a)
        assert reward == pytest.approx(_hand_reward(alpha, info), abs=1e-12)
        h.update(obs.tobytes())
        h.update(np.float64(info["e_norm"]).tobytes())
        h.update(np.float64(info["theta_deg"]).tobytes())
    env.close()
    return h.hexdigest()


@pytest.mark.parametrize("key", sorted(RECORDED))
def test_the_one_alpha_env_is_unchanged_bit_for_bit(key):
    assert _digest(*key) == RECORDED[key]


def test_default_observation_has_three_entries(make):
    env = make(alpha=0.5)
    assert env.observation_space.shape == (3,)
    obs, _ = env.reset(seed=0, options={"alpha": 0.2})
    assert obs.shape == (3,)  # the option sets the reward, not the layout


# -- the alpha observation ---------------------------------------------------------------------
def test_checkers_pass_with_the_alpha_observation(fmu):
    from gymnasium.utils.env_checker import check_env
    from stable_baselines3.common.env_checker import check_env as sb3_check_env

    env = Aero2PitchEnv(EnvConfig(alpha=0.3, fmu=fmu, observe_alpha=True))
    try:
        assert env.observation_space.shape == (4,)
        check_env(env, skip_render_check=True)
        sb3_check_env(env, warn=True)
    finally:
        env.close()


@pytest.mark.parametrize(("alpha", "scaled"), [(0.0, -1.0), (0.25, -0.5), (0.5, 0.0), (1.0, 1.0)])
def test_alpha_observation_is_two_alpha_minus_one(make, alpha, scaled):
    env = make(alpha=0.9, observe_alpha=True, episode_seconds=1.0)
    obs, _ = env.reset(seed=1, options={"alpha": alpha})
    assert obs[3] == np.float32(scaled) and env.observation_space.contains(obs)
    obs, *_ = env.step(np.zeros(1, np.float32))
    assert obs[3] == np.float32(scaled)


def test_config_default_alpha_is_observed_without_the_option(make):
    env = make(alpha=0.75, observe_alpha=True)
    obs, _ = env.reset(seed=0)
    assert obs[3] == np.float32(0.5) and env.alpha == 0.75


# -- per-episode alpha: the same rewards as the one-alpha env ----------------------------------
@pytest.mark.parametrize("alpha", [0.0, 0.3, 0.55, 1.0])
def test_conditioned_reward_equals_the_one_alpha_env_step_for_step(make, alpha):
    cond = make(alpha=0.5, observe_alpha=True, episode_seconds=20.0)
    single = make(alpha=alpha, episode_seconds=20.0)
    for episode, seed in enumerate((4, None)):  # a seeded episode, then the stream continues
        oc, ic = cond.reset(seed=seed, options={"alpha": alpha})
        os_, is_ = single.reset(seed=seed)
        assert oc[:3].tobytes() == os_.tobytes() and ic == is_
        trunc = False
        for a in _actions(200, seed=episode):
            oc, rc, tc, trunc, ic = cond.step(a)
            os_, rs, ts, trunc_s, is_ = single.step(a)
            assert rc == rs and ic == is_ and (tc, trunc) == (ts, trunc_s)
            assert oc[:3].tobytes() == os_.tobytes() and oc[3] == np.float32(2 * alpha - 1)
            assert rc == pytest.approx(_hand_reward(alpha, ic), abs=1e-12)
        assert trunc


def test_same_seed_same_episode_whatever_the_alpha(make):
    env = make(alpha=0.5, observe_alpha=True)
    _, i1 = env.reset(seed=9, options={"alpha": 0.1})
    ref1 = env.reference_rad
    _, i2 = env.reset(seed=9, options={"alpha": 0.9})
    assert np.array_equal(ref1, env.reference_rad) and i1 == i2


# -- alpha changes at reset, never mid-episode -------------------------------------------------
def test_alpha_takes_effect_at_reset_and_holds_for_the_whole_episode(make):
    env = make(alpha=0.2, observe_alpha=True, episode_seconds=5.0)  # 50 steps
    actions = _actions(50)
    for option, expected in ((0.9, 0.9), (None, 0.2), (0.0, 0.0)):
        obs, _ = env.reset(seed=3, options=None if option is None else {"alpha": option})
        assert env.alpha == expected
        trunc = False
        for a in actions:
            obs, reward, _, trunc, info = env.step(a)
            assert env.alpha == expected and obs[3] == np.float32(2 * expected - 1)
            assert reward == pytest.approx(_hand_reward(expected, info), abs=1e-12)
        assert trunc  # the last observation of the episode still shows its alpha


def test_a_bad_alpha_option_is_refused_before_anything_changes(make):
    env = make(alpha=0.4, observe_alpha=True)
    env.reset(seed=0, options={"alpha": 0.6})
    env.step(np.zeros(1, np.float32))
    for bad in (1.5, -0.1, float("nan"), "0.3", True, None):
        with pytest.raises(ResetOptionError) as exc:
            env.reset(options={"alpha": bad})
        assert exc.value.option == "alpha" and "alpha" in str(exc.value)
    assert env.alpha == 0.6 and env.elapsed_steps == 1  # the running episode is untouched
    env.step(np.zeros(1, np.float32))
    with pytest.raises(ResetOptionError, match="unknown reset option"):
        env.reset(options={"alpah": 0.3})


def test_observe_alpha_config_field(fmu):
    assert EnvConfig(alpha=0.1).observe_alpha is False
    cfg = EnvConfig(alpha=0.1, observe_alpha=True)
    assert EnvConfig.from_dict(cfg.to_dict()) == cfg
    old = {k: v for k, v in EnvConfig(alpha=0.1).to_dict().items() if k != "observe_alpha"}
    assert EnvConfig.from_dict(old).observe_alpha is False  # records written before the field
    with pytest.raises(EnvConfigError) as exc:
        EnvConfig(alpha=0.1, observe_alpha=1)
    assert exc.value.field == "observe_alpha"
