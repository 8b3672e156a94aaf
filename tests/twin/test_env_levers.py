"""The opt-in levers of the env: extra observations (``observe_extra``) and the residual-PID
action (``action_mode``); with their defaults the env is the one before them, bit for bit."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest
from env_helpers import rollout

from twin.control import PitchPID
from twin.env import Aero2PitchEnv
from twin.env_config import (
    ERROR_INTEGRAL_SCALE_RAD_S,
    OBSERVE_EXTRA,
    ROTOR_SPEED_MAX_RAD_S,
    EnvConfig,
    EnvConfigError,
)
from twin.scoring import EpisodeTrace, score_controller

DATA = Path(__file__).parent / "data"
ALL_EXTRA = ["rotor_speed", "prev_action", "error_integral"]  # out of order on purpose


# -- defaults: the env before the levers --------------------------------------------------
@pytest.mark.parametrize("case", ["default", "actuator"])
def test_defaults_reproduce_the_recorded_rollout(case):
    """``env_default_rollout.json`` was recorded by the env before ``observe_extra`` and
    ``action_mode`` existed (python backend, seeded references and actions)."""
    want = json.loads((DATA / "env_default_rollout.json").read_text())[case]
    env = Aero2PitchEnv(EnvConfig.from_dict(want["config"]))
    try:
        obs, _ = env.reset(seed=want["seed"])
        rows = [obs.tolist()]
        rewards, volts, thetas = [], [], []
        rng = np.random.default_rng(want["action_seed"])
        for _ in range(want["steps"]):
            obs, r, _, _, info = env.step(rng.uniform(-1.2, 1.2, 1).astype(np.float32))
            rows.append(obs.tolist())
            rewards.append(r)
            volts.append(info["u_v"])
            thetas.append(info["theta_deg"])
    finally:
        env.close()
    assert rows == want["obs"]
    assert rewards == want["reward"]
    assert volts == want["u_v"]
    assert thetas == want["theta_deg"]


def test_explicit_defaults_are_the_default_env():
    base = {"alpha": 0.4, "episode_seconds": 20.0}
    a = Aero2PitchEnv(EnvConfig(**base))
    b = Aero2PitchEnv(EnvConfig(**base, observe_extra=(), action_mode="direct", residual_v=6.0))
    try:
        assert b.observation_space == a.observation_space
        assert rollout(a, seed=3, n=80) == rollout(b, seed=3, n=80)
    finally:
        a.close()
        b.close()


# -- configuration ---------------------------------------------------------------------------
def test_observe_extra_is_stored_in_the_fixed_order_and_round_trips():
    cfg = EnvConfig(alpha=0.2, observe_extra=ALL_EXTRA, action_mode="residual_pid")
    assert cfg.observe_extra == OBSERVE_EXTRA == ("error_integral", "prev_action", "rotor_speed")
    d = cfg.to_dict()
    assert d["observe_extra"] == list(OBSERVE_EXTRA)
    assert d["action_mode"] == "residual_pid" and d["residual_v"] == 6.0
    assert EnvConfig.from_dict(json.loads(json.dumps(d))) == cfg
    assert EnvConfig(alpha=0.2).to_dict()["observe_extra"] == []


@pytest.mark.parametrize(
    ("fields", "field", "words"),
    [
        ({"observe_extra": ["integral"]}, "observe_extra", "unknown entry 'integral'"),
        ({"observe_extra": ["prev_action", "prev_action"]}, "observe_extra", "more than once"),
        ({"observe_extra": "prev_action"}, "observe_extra", "must be a list"),
        ({"observe_extra": None}, "observe_extra", "must be a list"),
        ({"action_mode": "pid"}, "action_mode", "'residual_pid'"),
        ({"residual_v": 0.0}, "residual_v", "positive"),
        ({"residual_v": float("inf")}, "residual_v", "finite"),
        ({"residual_v": True}, "residual_v", "number"),
    ],
)
def test_bad_lever_values_name_the_field(fields, field, words):
    with pytest.raises(EnvConfigError) as err:
        EnvConfig.from_dict({"alpha": 0.5, **fields})
    assert err.value.field == field
    assert words in str(err.value)


# -- observe_extra -----------------------------------------------------------------------------
def _pair(extra, **kw):
    base = {"alpha": 0.3, "backend": "python", "episode_seconds": 30.0, **kw}
    return Aero2PitchEnv(EnvConfig(**base)), Aero2PitchEnv(EnvConfig(**base, observe_extra=extra))


@pytest.mark.parametrize("observe_alpha", [False, True])
def test_extra_entries_follow_the_reference_and_leave_the_rest_alone(observe_alpha):
    plain, extra = _pair(ALL_EXTRA, observe_alpha=observe_alpha)
    assert extra.observation_space.shape == (7 + observe_alpha,)
    o0, _ = plain.reset(seed=11)
    o1, _ = extra.reset(seed=11)
    rng = np.random.default_rng(2)
    integral, prev_a, top_speed = 0.0, 0.0, 0.0
    for k in range(300):
        assert np.array_equal(o1[:3], o0[:3]) and np.array_equal(o1[7:], o0[3:])
        w0, w1 = extra._prev.w0, extra._prev.w1  # the plant's rotor speeds, end of the last step
        want = [
            min(max(integral / ERROR_INTEGRAL_SCALE_RAD_S, -1.0), 1.0),
            prev_a,
            min(max(w0 / ROTOR_SPEED_MAX_RAD_S, -1.0), 1.0),
            min(max(w1 / ROTOR_SPEED_MAX_RAD_S, -1.0), 1.0),
        ]
        np.testing.assert_allclose(o1[3:7], np.float32(want), rtol=0, atol=1e-6)
        if k == 0:
            assert o1[3:5].tolist() == [0.0, 0.0]
        top_speed = max(top_speed, float(np.abs(o1[5:7]).max()))
        a = rng.uniform(-1.5, 1.5) if k % 50 < 25 else 0.05
        o0, r0, *_, i0 = plain.step(np.array([a], np.float32))
        o1, r1, *_, i1 = extra.step(np.array([a], np.float32))
        assert r1 == r0 and i1 == i0
        prev_a = min(max(float(np.float32(a)), -1.0), 1.0)
        integral += (math.radians(i1["theta_ref_deg"]) - math.radians(i1["theta_deg"])) * 0.1
    assert abs(integral) > 0.05  # the integral was exercised, not stuck at zero
    assert top_speed > 0.2  # so were the rotor speeds
    # reset clears the integral and the previous action
    o1, _ = extra.reset(seed=12, options={"alpha": 0.9})
    assert o1[3:5].tolist() == [0.0, 0.0]
    if observe_alpha:
        assert o1[7] == np.float32(0.8)  # alpha stays last
    plain.close()
    extra.close()


def test_error_integral_saturates_at_one():
    env = Aero2PitchEnv(
        EnvConfig(
            alpha=0.0, backend="python", episode_seconds=60.0, observe_extra=["error_integral"]
        )
    )
    env.reset(seed=0, options={"theta0_deg": -40.0})
    for _ in range(200):  # full thrust down: the beam hangs below any reference
        obs, *_ = env.step(np.array([-1.0], np.float32))
    assert env._integral > 2.0 * ERROR_INTEGRAL_SCALE_RAD_S
    assert obs[3] == 1.0
    env.close()


def test_prev_action_is_the_policy_action_before_the_safety_layer():
    env = Aero2PitchEnv(
        EnvConfig(
            alpha=0.3,
            backend="python",
            episode_seconds=10.0,
            voltage_rate_limit_v_per_s=10.0,
            observe_extra=["prev_action"],
        )
    )
    env.reset(seed=0)
    obs, _, _, _, info = env.step(np.array([3.0], np.float32))
    assert obs[3] == 1.0  # clipped to 1, not the rate-limited 1 V / 24 V
    assert info["u_v"] == pytest.approx(1.0)
    env.close()


def test_rotor_speed_on_the_fmu(twin_fmu):
    env = Aero2PitchEnv(
        EnvConfig(alpha=0.3, fmu=str(twin_fmu), episode_seconds=5.0, observe_extra=["rotor_speed"])
    )
    try:
        obs, _ = env.reset(seed=1)
        assert obs.shape == (5,) and obs[3:].tolist() == [0.0, 0.0]
        for _ in range(20):
            obs, *_ = env.step(np.array([0.5], np.float32))
        # 12 V held for 2 s: both rotors near 12 V x 17.2 rad/s/V, turning opposite ways
        assert obs[3] == pytest.approx(12 * 17.24 / ROTOR_SPEED_MAX_RAD_S, rel=0.05)
        assert obs[4] == pytest.approx(-obs[3], rel=1e-6)
    finally:
        env.close()


def test_rotor_speed_is_refused_on_an_fmu_that_maps_no_speeds(vendor_fmu):
    fmu, _ = vendor_fmu  # currents, no rotor speeds
    with pytest.raises(EnvConfigError) as err:
        Aero2PitchEnv(
            EnvConfig(alpha=0.5, fmu=fmu, init_theta_deg=0.0, observe_extra=["rotor_speed"])
        )
    assert err.value.field == "observe_extra"
    msg = str(err.value)
    assert "speed0" in msg and "speed1" in msg and "VendorPitch.toml" in msg
    env = Aero2PitchEnv(  # the other entries need nothing from the plant
        EnvConfig(alpha=0.5, fmu=fmu, init_theta_deg=0.0, observe_extra=["prev_action"])
    )
    env.close()


# -- action_mode="residual_pid" ------------------------------------------------------------------
def test_zero_residual_is_the_pid_closed_loop(twin_fmu):
    """a = 0 plays the PID: the same objectives and signals as PitchPID scored through the env."""
    base = EnvConfig(alpha=0.5, fmu=str(twin_fmu))
    traces: list[EpisodeTrace] = []
    want = score_controller(PitchPID(base.dt), base, "validation-v1", traces)
    env = Aero2PitchEnv(EnvConfig.validation(0.5, fmu=str(twin_fmu), action_mode="residual_pid"))
    try:
        _, info = env.reset(seed=0)
        rows = []
        for _ in range(env.config.n_steps):
            _, _, _, truncated, info = env.step(np.zeros(1, np.float32))
            assert info["u_v"] == info["u_pid_v"]
            rows.append(
                (
                    math.radians(info["theta_deg"]),
                    math.radians(info["theta_ref_deg"]),
                    info["u_v"],
                    info["power_w"],
                )
            )
        assert truncated
    finally:
        env.close()
    got = np.array(rows).T
    (trace,) = traces
    for mine, theirs in zip(got, (trace.theta, trace.theta_ref, trace.u, trace.power), strict=True):
        np.testing.assert_allclose(mine, theirs, rtol=0, atol=1e-12)
    ep = EpisodeTrace(*got)
    assert abs(ep.tracking_error_deg - want.tracking_error_deg) < 1e-12
    assert abs(ep.power_w - want.power_w) < 1e-12
    assert 1.0 < want.tracking_error_deg < 5.0  # the PID tracks (about 2.6 deg)
    assert np.ptp(trace.u) > 5.0  # and the voltage moved: not a trivial loop


def test_residual_adds_a_bounded_correction_and_clips_at_24_v():
    env = Aero2PitchEnv(
        EnvConfig(
            alpha=0.3,
            backend="python",
            episode_seconds=20.0,
            action_mode="residual_pid",
            residual_v=20.0,
        )
    )
    pid = PitchPID(0.1)
    obs, info = env.reset(seed=4)
    assert info["u_pid_v"] == 0.0
    theta, omega = math.radians(info["theta_deg"]), info["omega_rad_s"]
    rng = np.random.default_rng(0)
    saturated = 0
    ref = env.reference_rad
    for k in range(env.config.n_steps):
        a = float(np.float32(rng.uniform(-1.3, 1.3)))
        u_pid = pid(theta, omega, float(ref[k]))
        _, _, _, _, info = env.step(np.array([a], np.float32))
        assert info["u_pid_v"] == pytest.approx(u_pid, abs=1e-9)
        want = min(max(u_pid + 20.0 * min(max(a, -1.0), 1.0), -24.0), 24.0)
        assert info["u_v"] == pytest.approx(want, abs=1e-9)
        saturated += abs(want) == 24.0
        theta, omega = math.radians(info["theta_deg"]), info["omega_rad_s"]
    assert saturated > 0  # the clip at 24 V was exercised
    # the PID's integrator restarts with the episode: a second reset replays the first
    first = rollout(env, seed=4, n=60)
    assert rollout(env, seed=4, n=60) == first
    env.close()
