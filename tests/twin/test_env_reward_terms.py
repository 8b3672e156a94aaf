"""The reward's terms: tracking, energy and wear, weighted by a point of the simplex.

``reward = -(w_t e + alpha p + w_w d)`` with ``w_t = 1 - alpha - w_w`` and the
wear term ``d = |u_k - u_k-1| / (2 u_max)`` (``u`` before the first step = 0).
With ``w_w = 0`` the env is the paper's, bit for bit: the reward evaluates to
exactly ``-(1 - alpha) e - alpha p``, and a digest of observations, rewards and
``info`` was recorded from the env before the wear term existed (commit db6e3c4,
the same :func:`_digest`).
"""

from __future__ import annotations

import hashlib

import numpy as np
import pytest

from twin.env import Aero2PitchEnv, EnvConfig, EnvConfigError

U_MAX = 24.0
_INFO_KEYS = (
    "time_s",
    "theta_deg",
    "theta_ref_deg",
    "omega_rad_s",
    "u_v",
    "power_w",
    "power_sampled_w",
    "e_norm",
    "p_norm",
)

#: (alpha, reference, seed, backend) -> sha256, recorded at commit db6e3c4.
RECORDED = {
    (0.0, "train", 3, "python"): "c8e9b42f297862f89067592b37752953e30fc9851a47b53557800b4753c5a713",
    (0.35, "sine", 5, "python"): "cc439bdf06ff091d8ec8af9801d260f899ff930041f645d43f2d85019b361053",
    (
        1.0,
        "validation",
        0,
        "python",
    ): "d705ed20bf08eed3700d652fccf5178095bdc1a0a7d022f1a1d6226c3631cd58",
    (0.35, "train", 4, "fmu"): "eff8e8e0594f3969602ab8a464e6bdffb62846e8a5f17b9898461133f1ddabab",
}


def _actions(n: int = 400) -> np.ndarray:
    return np.random.default_rng(7).uniform(-1.2, 1.2, (n, 1)).astype(np.float32)


def _digest(env: Aero2PitchEnv, seed: int) -> str:
    h = hashlib.sha256()
    obs, _ = env.reset(seed=seed)
    h.update(obs.tobytes())
    for k, a in enumerate(_actions()):
        if k == 300:
            obs, _ = env.reset()
            h.update(obs.tobytes())
        obs, reward, _, _, info = env.step(a)
        h.update(obs.tobytes())
        h.update(np.float64(reward).tobytes())
        for key in _INFO_KEYS:
            h.update(np.float64(info[key]).tobytes())
    return h.hexdigest()


@pytest.mark.parametrize("key", sorted(RECORDED))
def test_without_wear_the_env_is_unchanged_bit_for_bit(make, key):
    alpha, reference, seed, backend = key
    env = make(alpha=alpha, reference=reference, episode_seconds=30.0, backend=backend)
    assert _digest(env, seed) == RECORDED[key]


@pytest.mark.parametrize("backend", ["fmu", "python"])
@pytest.mark.parametrize("alpha", [0.0, 0.3, 0.77, 1.0])
def test_without_wear_the_reward_is_exactly_the_two_term_formula(make, alpha, backend):
    env = make(alpha=alpha, episode_seconds=30.0, backend=backend, actuator_info=True)
    env.reset(seed=1)
    for a in _actions(300):
        _, reward, _, _, info = env.step(a)
        assert reward == -(1 - alpha) * info["e_norm"] - alpha * info["p_norm"]  # exact


@pytest.mark.parametrize(("alpha", "wear"), [(0.2, 0.3), (0.0, 1.0), (0.5, 0.5), (0.1, 0.05)])
def test_the_wear_term_by_hand(make, alpha, wear):
    env = make(alpha=alpha, wear_weight=wear, episode_seconds=10.0)
    env.reset(seed=2)
    u_prev = 0.0  # before the first step
    for k, a in enumerate(_actions(250)):
        _, reward, _, trunc, info = env.step(a)
        d = abs(info["u_v"] - u_prev) / (2 * U_MAX)
        assert info["d_norm"] == pytest.approx(d, abs=1e-15) and 0.0 <= d <= 1.0
        hand = -((1 - alpha - wear) * info["e_norm"] + alpha * info["p_norm"] + wear * d)
        assert reward == pytest.approx(hand, abs=1e-12), k
        assert -1.0 <= reward <= 0.0
        u_prev = info["u_v"]
        if trunc:
            env.reset()
            u_prev = 0.0


def test_a_full_reversal_is_the_whole_wear_term(make):
    env = make(alpha=0.0, wear_weight=1.0, init_theta_deg=0.0)
    env.reset(seed=0)
    _, first, _, _, _ = env.step(np.array([-1.0], dtype=np.float32))
    _, reversal, _, _, info = env.step(np.array([1.0], dtype=np.float32))
    _, held, _, _, _ = env.step(np.array([1.0], dtype=np.float32))
    assert (first, reversal, held) == (-0.5, -1.0, 0.0)  # 24/48, 48/48, 0
    assert info["d_norm"] == 1.0


def test_wear_needs_no_plant_signal(vendor_fmu):
    """The wear term is the voltage alone: it trains on an FMU without currents or speeds."""
    fmu, _ = vendor_fmu
    env = Aero2PitchEnv(EnvConfig(alpha=0.2, wear_weight=0.4, fmu=fmu, init_theta_deg=0.0))
    try:
        env.reset(seed=0)
        _, reward, _, _, info = env.step(np.array([0.5], dtype=np.float32))
        assert info["d_norm"] == 0.25
        assert reward == pytest.approx(-(0.4 * info["e_norm"] + 0.2 * info["p_norm"] + 0.1))
    finally:
        env.close()


@pytest.mark.parametrize(
    ("fields", "field", "words"),
    [
        ({"alpha": 0.5, "wear_weight": -0.1}, "wear_weight", "[0, 1]"),
        ({"alpha": 0.5, "wear_weight": 1.5}, "wear_weight", "[0, 1]"),
        ({"alpha": 0.6, "wear_weight": 0.5}, "wear_weight", "must not exceed 1"),
        ({"alpha": 0.5, "wear_weight": "a lot"}, "wear_weight", "number"),
        (
            {"alpha": 0.5, "voltage_rate_limit_v_per_s": 0.0},
            "voltage_rate_limit_v_per_s",
            "positive",
        ),
        ({"alpha": 0.5, "current_limit_a": -1.0}, "current_limit_a", "positive"),
        ({"alpha": 0.5, "current_limit_a": float("nan")}, "current_limit_a", "finite"),
        ({"alpha": 0.5, "actuator_info": 1}, "actuator_info", "true or false"),
    ],
)
def test_bad_actuator_fields_name_the_field(fields, field, words):
    with pytest.raises(EnvConfigError) as err:
        EnvConfig(**fields)
    assert err.value.field == field and words in str(err.value)


def test_weights_on_the_simplex_edge_are_accepted_and_round_trip():
    cfg = EnvConfig(alpha=0.3, wear_weight=0.7, voltage_rate_limit_v_per_s=120, current_limit_a=1.5)
    assert cfg.wear_weight == 0.7 and cfg.voltage_rate_limit_v_per_s == 120.0
    assert EnvConfig.from_dict(cfg.to_dict()) == cfg
    assert EnvConfig.validation(0.3).actuator_info and not EnvConfig(alpha=0.3).actuator_info
