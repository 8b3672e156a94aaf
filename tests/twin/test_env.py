"""The gymnasium environment: contract, spaces, scaling, reward arithmetic, episodes, seeding, plant parameters.

Expected values come from plant.md and hand calculation:

* at rest at theta = 0 with u = 0 the beam stays exactly at 0 (sin 0 = 0);
* a rotor held at voltage u settles (time constant 0.15 s) at
  ``w = k_t u / (R_m k_d + k_t k_m)``, drawing ``i = k_d w / k_t``, so both
  motors draw ``P = 2 u^2 k_d / (R_m k_d + k_t k_m)``;
* the stall bound is ``P = 2 u^2 / R_m``.
"""

from __future__ import annotations

import math
import subprocess
import sys

import gymnasium
import numpy as np
import pytest
from env_helpers import rollout
from gymnasium.error import ResetNeeded

from twin.env import ENV_ID, Aero2PitchEnv
from twin.errors import TwinError

# plant.md parameters, written out (not imported) so the test is independent
R_M, K_T, K_M, K_D, K_SP, J_P = 8.4, 0.042, 0.042, 8e-5, 0.0204, 0.0232
P_MAX = 96.0
VALIDATION_DEG = [10, 30, -20, 0, 40, -35, 15, -10]


def _validation(make, alpha=0.5, **kw) -> Aero2PitchEnv:
    return make(alpha=alpha, reference="validation", init_theta_deg=0.0, episode_seconds=80.0, **kw)


def _hand_reward(alpha, info):
    e = min(abs(math.radians(info["theta_deg"] - info["theta_ref_deg"])) / (math.pi / 2), 1.0)
    p = min(info["power_w"] / P_MAX, 1.0)
    return -(1 - alpha) * e - alpha * p


# -- contract -------------------------------------------------------------------
def test_gymnasium_and_sb3_env_checkers(fmu):
    from gymnasium.utils.env_checker import check_env
    from stable_baselines3.common.env_checker import check_env as sb3_check_env

    env = gymnasium.make(ENV_ID, alpha=0.3, fmu=fmu)
    try:
        check_env(env.unwrapped, skip_render_check=True)
        sb3_check_env(env.unwrapped, warn=True)
    finally:
        env.close()


def test_make_by_id_and_by_module_string(fmu):
    for env_id in (ENV_ID, "twin.env:twin/Aero2Pitch-v0"):
        env = gymnasium.make(env_id, alpha=0.25, fmu=fmu, episode_seconds=1.0)
        try:
            assert env.unwrapped.config.alpha == 0.25
            env.reset(seed=0)
            steps, trunc = 0, False
            while not trunc:
                _, _, term, trunc, _ = env.step(env.action_space.sample())
                assert not term
                steps += 1
            assert steps == 10
        finally:
            env.close()


def test_import_twin_env_does_not_import_torch():
    code = "import sys, twin, twin.env; print('torch' in sys.modules, 'ax' in sys.modules)"
    out = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, check=True
    ).stdout
    assert out.split() == ["False", "False"]


def test_spaces(make):
    env = make(alpha=0.5)
    assert env.action_space.shape == (1,) and env.action_space.dtype == np.float32
    assert env.observation_space.shape == (3,) and env.observation_space.dtype == np.float32
    assert np.all(env.action_space.low == -1) and np.all(env.action_space.high == 1)
    assert np.all(env.observation_space.low == -1) and np.all(env.observation_space.high == 1)
    obs, _ = env.reset(seed=3)
    assert obs.dtype == np.float32 and obs.shape == (3,)


# -- scaling ----------------------------------------------------------------------
def test_observation_scaling_and_clipping(make):
    env = _validation(make)
    obs, info = env.reset(options={"theta0_deg": 45.0})
    np.testing.assert_allclose(obs, [0.5, 0.0, 10.0 / 90.0], rtol=1e-6)
    assert info["theta_deg"] == pytest.approx(45.0)
    obs, _ = env.reset(options={"theta0_deg": 120.0})
    assert obs[0] == 1.0
    obs, _ = env.reset(options={"theta0_deg": -150.0})
    assert obs[0] == -1.0


def test_pitch_rate_scale_is_omega_max(make):
    env = _validation(make, omega_max=2.0)
    env.reset(options={"theta0_deg": 40.0})
    for _ in range(5):  # free swing back towards 0: omega < 0
        obs, _, _, _, info = env.step(np.zeros(1, np.float32))
    assert info["omega_rad_s"] < -0.05
    assert obs[1] == pytest.approx(info["omega_rad_s"] / 2.0, rel=1e-6)


@pytest.mark.parametrize(
    ("action", "volts"), [(0.5, 12.0), (-0.25, -6.0), (3.0, 24.0), (-7.0, -24.0)]
)
def test_action_scaling_and_clipping(make, action, volts):
    env = _validation(make)
    env.reset()
    _, _, _, _, info = env.step(np.array([action], np.float32))
    assert info["u_v"] == pytest.approx(volts)


# -- reward arithmetic --------------------------------------------------------------
@pytest.mark.parametrize("alpha", [0.0, 0.3, 1.0])
def test_reward_at_rest_is_the_tracking_term_only(make, alpha):
    env = _validation(make, alpha=alpha)
    env.reset()
    _, reward, _, _, info = env.step(np.zeros(1, np.float32))
    assert info["theta_deg"] == 0.0 and info["theta_ref_deg"] == pytest.approx(10.0)
    assert info["e_norm"] == pytest.approx(1.0 / 9.0)  # 10 deg of 90
    assert info["power_w"] == 0.0 and info["p_norm"] == 0.0
    assert reward == pytest.approx(-(1 - alpha) / 9.0)


@pytest.mark.parametrize("alpha", [0.0, 0.4, 1.0])
def test_reward_stall_power_with_saturated_error(make, alpha):
    env = _validation(make, alpha=alpha, power_model="stall")
    env.reset(options={"theta0_deg": 180.0})  # 170 deg from the 10 deg reference
    _, reward, _, _, info = env.step(np.array([0.5], np.float32))
    assert info["power_w"] == pytest.approx(2 * 12.0**2 / R_M)  # 34.2857 W
    assert info["e_norm"] == 1.0
    assert info["p_norm"] == pytest.approx(2 * 144 / R_M / 96)  # 0.357142857
    assert reward == pytest.approx(-(1 - alpha) - alpha * 2 * 144 / R_M / 96)
    _, reward, _, _, info = env.step(np.array([1.0], np.float32))
    assert info["power_w"] == pytest.approx(2 * 24.0**2 / R_M)  # 137 W > P_max: p saturates
    assert info["p_norm"] == 1.0
    assert reward == pytest.approx(-1.0)


def test_measured_power_at_rotor_steady_state(make):
    u = 6.0
    expected_w = 2 * u**2 * K_D / (R_M * K_D + K_T * K_M)  # 2.3645 W
    env = _validation(make, alpha=0.7)
    env.reset()
    for _ in range(30):  # 3 s = 20 rotor time constants
        _, reward, _, _, info = env.step(np.array([u / 24.0], np.float32))
    assert info["power_w"] == pytest.approx(expected_w, rel=1e-6)
    assert info["p_norm"] == pytest.approx(expected_w / 96.0, rel=1e-6)
    assert reward == pytest.approx(_hand_reward(0.7, info), rel=1e-6)


@pytest.mark.parametrize("alpha", [0.0, 0.3, 1.0])
@pytest.mark.parametrize("backend", ["fmu", "python"])
def test_reward_uses_the_step_mean_power(make, alpha, backend):
    """6 V from rest on the validation episode: p is the mean power over each step, from the
    rotor's closed-form energy (plant_md), e from scipy's solution of the equations; both
    derived here. The end-of-step sample would give another reward (by 24 % in p on step 1)."""
    from plant_md import rhs, rotor_energy, rotor_power
    from scipy.integrate import solve_ivp

    env = _validation(make, alpha=alpha, backend=backend)
    _, info = env.reset()
    assert env.power_definition == info["power_definition"] == "step_mean"
    x = [0.0] * 5
    for k in range(1, 8):
        _, reward, _, _, info = env.step(np.array([0.25], np.float32))
        x = solve_ivp(
            rhs, (0, 0.1), x, args=(6.0,), method="DOP853", rtol=1e-12, atol=1e-13, max_step=1e-3
        ).y[:, -1]
        e = abs(x[0] - math.radians(10.0)) / (math.pi / 2)
        mean_w = (rotor_energy(6.0, 0.0, 0.1 * k) - rotor_energy(6.0, 0.0, 0.1 * (k - 1))) / 0.1
        sampled_w = float(rotor_power(6.0, 0.0, 0.1 * k))
        assert info["power_w"] == pytest.approx(mean_w, rel=1e-7)
        assert info["power_sampled_w"] == pytest.approx(sampled_w, rel=1e-7)
        assert info["p_norm"] == pytest.approx(mean_w / P_MAX, rel=1e-7)
        assert info["e_norm"] == pytest.approx(e, abs=1e-8)  # RK4 at 10 ms vs DOP853
        assert reward == pytest.approx(
            -(1 - alpha) * e - alpha * mean_w / P_MAX, rel=1e-7, abs=1e-12
        )
        if k == 1:
            assert mean_w > 1.2 * sampled_w


def test_sampled_power_model_takes_the_end_of_step_value(make):
    from plant_md import rotor_power

    env = _validation(make, alpha=1.0, power_model="sampled")
    _, info = env.reset()
    assert env.power_definition == info["power_definition"] == "sampled"
    _, reward, _, _, info = env.step(np.array([0.25], np.float32))
    sampled_w = float(rotor_power(6.0, 0.0, 0.1))
    assert info["power_w"] == info["power_sampled_w"] == pytest.approx(sampled_w, rel=1e-7)
    assert reward == pytest.approx(-sampled_w / P_MAX, rel=1e-7)


@pytest.mark.parametrize("alpha", [0.0, 0.25, 0.8])
def test_reward_matches_the_formula_over_a_training_episode(make, alpha):
    env = make(alpha=alpha, episode_seconds=30.0)
    env.reset(seed=11)
    rng = np.random.default_rng(0)
    for _ in range(300):
        _, reward, _, _, info = env.step(rng.uniform(-1, 1, 1).astype(np.float32))
        assert -1.0 <= reward <= 0.0
        assert reward == pytest.approx(_hand_reward(alpha, info), abs=1e-12)


def test_beam_past_90_degrees_is_not_an_early_end(make):
    env = make(alpha=0.2, reference="validation", init_theta_deg=0.0, episode_seconds=20.0)
    env.reset()
    past, steps, trunc = False, 0, False
    while not trunc:
        obs, reward, term, trunc, info = env.step(np.ones(1, np.float32))
        steps += 1
        assert not term
        if abs(info["theta_deg"]) > 100.0:
            past = True
            assert info["e_norm"] == 1.0 and abs(obs[0]) == 1.0
            assert reward <= -(1 - 0.2)
    assert past and steps == 200


# -- episodes and seeding --------------------------------------------------------------
def test_validation_episode_is_exactly_the_800_step_profile(make):
    env = _validation(make)
    obs, info = env.reset(seed=123)
    assert obs[0] == 0.0 and obs[1] == 0.0 and info["theta_deg"] == 0.0
    refs, times, trunc, steps = [], [], False, 0
    while not trunc:
        _, _, term, trunc, info = env.step(np.array([0.1], np.float32))
        assert not term
        refs.append(info["theta_ref_deg"])
        times.append(info["time_s"])
        steps += 1
    assert steps == 800
    np.testing.assert_allclose(refs, np.repeat(VALIDATION_DEG, 100), atol=1e-12)
    assert times[0] == pytest.approx(0.1) and times[-1] == pytest.approx(80.0)
    with pytest.raises(ResetNeeded):
        env.step(np.zeros(1, np.float32))


@pytest.mark.parametrize("reference", ["train", "sine"])
def test_same_seed_same_episode_bit_for_bit(make, reference):
    ranges = {"K_sp": (0.013, 0.025), "k_f": (2.0e-6, 4.0e-6)}
    a = make(alpha=0.5, reference=reference, param_ranges=ranges)
    b = make(alpha=0.5, reference=reference, param_ranges=ranges)
    assert rollout(a, 5) == rollout(b, 5)
    assert rollout(a, 5) == rollout(a, 5)  # re-seeding the same instance
    assert rollout(a, 6) != rollout(b, 5)


def test_unseeded_resets_continue_the_seeded_stream(make):
    a, b = make(alpha=0.5), make(alpha=0.5)
    a.reset(seed=1)
    b.reset(seed=1)
    ref_a1, ref_b1 = a.reference_rad, b.reference_rad
    a.reset()
    b.reset()
    assert np.array_equal(a.reference_rad, b.reference_rad)
    assert not np.array_equal(a.reference_rad, ref_a1) and np.array_equal(ref_a1, ref_b1)


def test_random_initial_pitch_within_range(make):
    env = make(alpha=0.5, init_theta_deg=40.0)
    thetas = [env.reset(seed=s)[1]["theta_deg"] for s in range(40)]
    assert max(map(abs, thetas)) <= 40.0 and np.std(thetas) > 10.0


# -- plant parameters ---------------------------------------------------------------------
def _first_drop(env) -> float:
    env.reset(options={"theta0_deg": 20.0})
    _, _, _, _, info = env.step(np.zeros(1, np.float32))
    return 20.0 - info["theta_deg"]


def test_fixed_and_randomized_parameters_reach_the_fmu(make):
    # free fall from 20 deg over 0.1 s: drop ~ K_sp sin(20 deg) / J_p * dt^2 / 2, proportional to K_sp
    base = _first_drop(_validation(make))
    hand = math.degrees(K_SP * math.sin(math.radians(20)) / J_P * 0.1**2 / 2)
    assert base == pytest.approx(hand, rel=0.02)
    half = _first_drop(_validation(make, params={"K_sp": K_SP / 2}))
    assert half == pytest.approx(base / 2, rel=0.01)
    drawn = _validation(make, param_ranges={"K_sp": (K_SP / 4, K_SP / 4)})
    assert _first_drop(drawn) == pytest.approx(base / 4, rel=0.01)
    assert drawn.plant_params == {"K_sp": K_SP / 4}


def test_parameter_draws_lie_in_their_ranges(make):
    env = make(alpha=0.5, param_ranges={"J_p": (0.02, 0.03)})
    draws = [env.reset(seed=s)[1]["plant_params"]["J_p"] for s in range(30)]
    assert min(draws) >= 0.02 and max(draws) <= 0.03 and len(set(draws)) == 30


def test_python_backend_matches_the_fmu(make):
    kw = dict(alpha=0.4, episode_seconds=20.0, param_ranges={"K_sp": (0.013, 0.025)})
    a, b = make(**kw), make(backend="python", **kw)
    ra, rb = rollout(a, 3, 190), rollout(b, 3, 190)
    assert ra == rb  # same plant code, same floating-point operations


def test_kwargs_override_a_config(make):
    env = make(alpha=0.9)
    env2 = Aero2PitchEnv(env.config, alpha=0.1)
    try:
        assert env2.config.alpha == 0.1 and env2.config.fmu == env.config.fmu
    finally:
        env2.close()


def test_close_is_idempotent_and_stepping_a_closed_env_fails(make):
    env = _validation(make)
    env.reset()
    env.close()
    env.close()
    with pytest.raises(TwinError):
        env.step(np.zeros(1, np.float32))


def test_pickling_says_to_build_the_env_in_the_worker(make):
    import pickle

    with pytest.raises(TypeError, match="inside each worker"):
        pickle.dumps(make(alpha=0.5))


@pytest.mark.slow
def test_thousands_of_resets_reuse_one_fmu_instance_without_growing(make):
    import psutil

    env = make(alpha=0.5, episode_seconds=0.1)
    proc = psutil.Process()
    env.reset(seed=0)
    for _ in range(500):
        env.reset()
        env.step(np.zeros(1, np.float32))
    rss = proc.memory_info().rss
    for _ in range(2500):
        env.reset()
        _, _, _, trunc, _ = env.step(np.zeros(1, np.float32))
        assert trunc
    assert proc.memory_info().rss - rss < 8e6  # bytes: no per-episode leak


def test_step_before_reset_fails(make):
    with pytest.raises(ResetNeeded):
        make(alpha=0.5).step(np.zeros(1, np.float32))


# -- test episodes ---------------------------------------------------------------
def test_test_env_plays_the_episode_asked_for(make):
    from twin.env_config import EnvConfig
    from twin.references import held_out_set

    env = make(**{**EnvConfig(alpha=0.2).test_twin().to_dict(), "fmu": None})
    try:
        for k in (0, 11, 15):
            obs, _ = env.reset(options={"episode": k})
            refs = [obs[2] * (math.pi / 2)]
            done = False
            while not done:
                obs, _, term, trunc, info = env.step(np.zeros(1, dtype=np.float32))
                refs.append(math.radians(info["theta_ref_deg"]))
                done = term or trunc
            # info carries the reference each action was applied against: episode k, all 800
            assert np.allclose(refs[1:], held_out_set()[k], atol=1e-12)
        with pytest.raises(ValueError, match="episode.*out of range"):
            env.reset(options={"episode": 16})
        with pytest.raises(ValueError, match="episode.*must be an integer"):
            env.reset(options={"episode": 1.5})
    finally:
        env.close()
    val = _validation(make)
    try:
        with pytest.raises(ValueError, match="picks a test episode"):
            val.reset(options={"episode": 0})
    finally:
        val.close()
