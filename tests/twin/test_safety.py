"""The safety layer (``twin.safety``) and the env's actuator signals.

Expected values by hand from plant.md's motor constants (written out, not
imported): ``i = (u - k_m w) / R_m`` clipped to +-i_max; the steady-state
current of a held voltage ``u`` is ``g u`` with ``g = k_d / (k_t k_m + k_d R_m)``.
The limits are checked on what the FMU itself received and reports (its input
``u`` and its currents ``i0``, ``i1`` read back through the adapter), and inside
each step on a 1 ms replay of the applied voltages through the Python plant.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from twin.env import Aero2PitchEnv, EnvConfig, EnvConfigError
from twin.plant import Aero2Params, Aero2Plant, outputs
from twin.safety import MotorModel, SafetyLayer

R_M, K_M, K_T, K_D, I_MAX = 8.4, 0.042, 0.042, 8e-5, 2.0
G = K_D / (K_T * K_M + K_D * R_M)  # [A/V]: 0.0328 A per volt, 0.79 A at 24 V


def _actions(n: int, seed: int = 0) -> np.ndarray:
    """Random actions beyond the box, with bang-bang stretches (the hardest on both limits)."""
    rng = np.random.default_rng(seed)
    a = rng.uniform(-1.5, 1.5, n)
    for start in range(0, n, 100):
        a[start : start + 30] = np.sign(rng.uniform(-1, 1, 30))
    return a.reshape(-1, 1).astype(np.float32)


# -- the motor model and the layer, by hand -------------------------------------------------------
def test_motor_model_currents_and_steady_state_by_hand():
    m = MotorModel.of()
    assert (m.R_m, m.k_m, m.i_max, m.u_max) == (R_M, K_M, I_MAX, 24.0)
    assert m.currents(12.0, 100.0, -100.0) == pytest.approx(((12 - 4.2) / 8.4, -(12 - 4.2) / 8.4))
    assert m.currents(24.0, 0.0, 0.0) == (2.0, -2.0)  # 2.86 A asked, clipped at i_max
    assert m.currents(30.0, 0.0, 0.0) == (2.0, -2.0)  # the amplifier clips u to 24 V first
    assert m.steady_amps_per_volt == pytest.approx(G, rel=1e-14)
    assert MotorModel.of({"R_m": 10.0, "i_max": 1.5}).currents(12.0, 0.0, 0.0) == (1.2, -1.2)


def test_rate_limit_by_hand():
    layer = SafetyLayer(dt=0.1, voltage_rate_limit=50.0, current_limit=None)  # 5 V per step
    assert layer.apply(24.0, 0.0, 0.0, 0.0) == pytest.approx((5.0, -19.0, 0.0))
    assert layer.apply(-3.0, 4.0, 0.0, 0.0) == pytest.approx((-1.0, 2.0, 0.0))
    assert layer.apply(2.0, 4.0, 0.0, 0.0) == (2.0, 0.0, 0.0)


def test_current_limit_by_hand():
    layer = SafetyLayer(dt=0.1, voltage_rate_limit=None, current_limit=1.0)
    layer.reset(MotorModel.of())
    # at rest: |u| / R_m <= 1 A, so |u| <= 8.4 V
    assert layer.apply(24.0, 0.0, 0.0, 0.0) == pytest.approx((8.4, 0.0, -15.6))
    # rotors spinning with the voltage (w0 = 200, w1 = -200: back-EMF 8.4 V): u in [0, 16.8] V
    assert layer.apply(24.0, 20.0, 200.0, -200.0) == pytest.approx((16.8, 0.0, -7.2))
    assert layer.apply(-24.0, 0.0, 200.0, -200.0) == pytest.approx((0.0, 0.0, 24.0))
    assert layer.apply(10.0, 0.0, 200.0, -200.0) == (10.0, 0.0, 0.0)


def test_a_limit_below_the_steady_state_current_also_bounds_the_voltage():
    """0.5 A < g * 24 V: holding more than 0.5 / g = 15.2 V would let the current rise past the
    limit within the step, as the rotor slows to its steady state."""
    layer = SafetyLayer(dt=0.1, voltage_rate_limit=None, current_limit=0.5)
    layer.reset(MotorModel.of())
    u_steady = 0.5 * (K_T * K_M + K_D * R_M) / K_D  # 15.225 V
    # back-EMF 12.6 V: the start-of-step limit alone would allow up to 12.6 + 4.2 = 16.8 V
    assert layer.apply(24.0, 15.0, 300.0, -300.0) == pytest.approx((u_steady, 0.0, u_steady - 24))


def test_both_limits_and_the_rate_limit_wins_a_conflict():
    layer = SafetyLayer(dt=0.1, voltage_rate_limit=50.0, current_limit=1.0)
    layer.reset(MotorModel.of())
    assert layer.apply(24.0, 0.0, 0.0, 0.0) == pytest.approx((5.0, -19.0, 0.0))
    # u_prev = 20 V with rotors at rest (a plant that does not follow the model): the rate
    # interval [15, 25] V and the current interval [-8.4, 8.4] V are disjoint
    u, rate, current = layer.apply(24.0, 20.0, 0.0, 0.0)
    assert (u, rate, current) == pytest.approx((15.0, 6.6, -15.6))
    assert u == pytest.approx(24.0 + rate + current)


def test_rotors_whose_intervals_are_disjoint_get_the_middle_voltage():
    layer = SafetyLayer(dt=0.1, voltage_rate_limit=None, current_limit=1.0)
    layer.reset(MotorModel.of())
    # both rotors at +400 rad/s: u must be in [8.4, 25.2] for rotor 0, [-25.2, -8.4] for rotor 1
    u, _, _ = layer.apply(24.0, 0.0, 400.0, 400.0)
    assert u == 0.0
    i0, i1 = MotorModel.of().currents(u, 400.0, 400.0)
    assert i0 == i1 == -2.0  # equal excess on both


# -- in the env: what the FMU received and reports ------------------------------------------------
def test_the_fmu_never_sees_a_voltage_step_beyond_the_rate_limit(make):
    rate = 40.0  # V/s: 4 V per 0.1 s step
    env = make(alpha=0.3, episode_seconds=30.0, voltage_rate_limit_v_per_s=rate)
    fmu = env.unwrapped._plant.fmu
    env.reset(seed=0)
    u_before = fmu.get("u")
    assert u_before == 0.0
    clipped = 0
    for k, a in enumerate(_actions(700)):
        _, _, _, trunc, info = env.step(a)
        got = fmu.get("u")  # the FMU's own input, as it received it
        assert abs(got - u_before) <= rate * 0.1 * (1 + 1e-12), k
        assert got == info["u_v"]
        assert info["u_cmd_v"] == 24.0 * float(np.clip(a[0], -1, 1))
        assert info["u_v"] == pytest.approx(info["u_cmd_v"] + info["rate_clip_v"], abs=1e-12)
        assert info["current_clip_v"] == 0.0
        clipped += info["rate_clip_v"] != 0.0
        u_before = got
        if trunc:  # the next episode starts from u = 0 again
            env.reset()
            u_before = 0.0
    assert clipped > 300  # the limit acted


def _fine_currents(params: dict, volts: list[float], dt: float = 0.1, fine: float = 1e-3):
    """Largest |current| of each step: at its start (the plant's output for the new voltage at
    the step's rotor speeds) and every ``fine`` s within it, on a fine replay of the voltages."""
    plant = Aero2Plant(Aero2Params(**params), inner_step=fine)
    out = []
    n = round(dt / fine)
    for u in volts:
        _, s0, s1 = outputs(plant.params, plant.w0, plant.w1, u)
        peak = max(abs(s0), abs(s1))
        for _ in range(n):
            plant.step(u, fine)
            peak = max(peak, abs(plant.i0), abs(plant.i1))
        out.append(peak)
    return np.array(out)


@pytest.mark.parametrize("limit", [1.0, 0.5])
def test_the_current_limit_holds_on_the_fmus_currents_and_within_every_step(make, limit):
    """The FMU's own end-of-step currents stay within the limit, and so does a 1 ms replay of
    the voltages it received (start of each step included); without the layer the same actions
    hit the amplifier's 2 A."""
    actions = _actions(600, seed=1)
    peaks = {}
    for name, kw in (("limited", {"current_limit_a": limit}), ("free", {})):
        env = make(
            alpha=0.3, reference="validation", init_theta_deg=0.0, episode_seconds=60.0, **kw
        )
        fmu = env.unwrapped._plant.fmu
        env.reset(seed=0)
        volts, ends = [], []
        for a in actions:
            _, _, _, _, info = env.step(a)
            volts.append(fmu.get("u"))
            ends.append(max(abs(fmu.get("i0")), abs(fmu.get("i1"))))
            if name == "limited":
                assert info["u_v"] == pytest.approx(info["u_cmd_v"] + info["current_clip_v"])
        fine = _fine_currents({}, volts)
        peaks[name] = fine.max()
        if name == "limited":
            assert max(ends) <= limit * (1 + 1e-12)
            assert fine.max() <= limit * (1 + 1e-6)
            assert fine.max() >= 0.99 * limit  # it drives up to the limit, not far below
    assert peaks["free"] == 2.0


def test_the_current_limit_is_refused_without_rotor_speeds(vendor_fmu):
    fmu, vmap = vendor_fmu  # currents, no rotor speeds
    with pytest.raises(EnvConfigError) as err:
        Aero2PitchEnv(EnvConfig(alpha=0.5, fmu=fmu, init_theta_deg=0.0, current_limit_a=1.0))
    assert err.value.field == "current_limit_a"
    assert "speed0" in str(err.value) and "VendorPitch.toml" in str(err.value)
    env = Aero2PitchEnv(  # the rate limit needs nothing from the plant
        EnvConfig(alpha=0.5, fmu=fmu, init_theta_deg=0.0, voltage_rate_limit_v_per_s=30.0)
    )
    try:
        env.reset(seed=0)
        _, _, _, _, info = env.step(np.array([1.0], dtype=np.float32))
        assert info["u_v"] == pytest.approx(3.0)
    finally:
        env.close()


def test_python_backend_limits_like_the_fmu(make):
    cfg = dict(
        alpha=0.3, episode_seconds=20.0, voltage_rate_limit_v_per_s=60.0, current_limit_a=1.2
    )
    envs = [make(**cfg), make(backend="python", **cfg)]
    rows = []
    for env in envs:
        env.reset(seed=4)
        rows.append([env.step(a)[4] for a in _actions(200, seed=2)])
    for a, b in zip(*rows, strict=True):
        assert a == b


def test_no_safety_keys_without_a_limit(make):
    env = make(alpha=0.3)
    _, info = env.reset(seed=0)
    assert not {"u_cmd_v", "rate_clip_v", "current_clip_v"} & set(info)
    _, _, _, _, info = env.step(np.array([0.5], dtype=np.float32))
    assert not {"u_cmd_v", "rate_clip_v", "current_clip_v", "i0_start_a", "d_norm"} & set(info)


# -- the actuator signals in info -----------------------------------------------------------------
def test_start_of_step_currents_by_hand_and_equal_to_the_end_when_the_voltage_is_held(make):
    """From rest, 12 V gives 12 / 8.4 A at once; the rotor then spins up and the current falls.
    Holding the voltage, the next step starts with exactly the current the last one ended with."""
    for backend in ("fmu", "python"):
        env = make(alpha=0.3, backend=backend, init_theta_deg=0.0, actuator_info=True)
        _, info = env.reset(seed=0)
        assert (info["i0_start_a"], info["i1_start_a"], info["d_norm"]) == (0.0, 0.0, 0.0)
        _, _, _, _, first = env.step(np.array([0.5], dtype=np.float32))
        assert first["i0_start_a"] == pytest.approx(12.0 / R_M, rel=1e-15)
        assert first["i1_start_a"] == pytest.approx(-12.0 / R_M, rel=1e-15)
        assert 0 < first["i0_a"] < 0.8 * first["i0_start_a"]  # the surge has decayed by the end
        assert first["d_norm"] == 12.0 / 48.0
        _, _, _, _, held = env.step(np.array([0.5], dtype=np.float32))
        assert (held["i0_start_a"], held["i1_start_a"]) == (first["i0_a"], first["i1_a"])
        assert held["d_norm"] == 0.0
        _, _, _, _, full = env.step(np.array([-1.0], dtype=np.float32))
        assert full["i0_start_a"] == -I_MAX and full["d_norm"] == 36.0 / 48.0


def test_actuator_signals_on_fmus_without_speeds_or_currents(vendor_fmu, fmi3_fmu, pitchdeg_map):
    fmu, _ = vendor_fmu
    cases = [
        (dict(fmu=fmu), True),
        (dict(fmu=str(fmi3_fmu), variable_map=str(pitchdeg_map)), False),
    ]
    for where, has_currents in cases:
        env = Aero2PitchEnv(EnvConfig(alpha=0.5, init_theta_deg=0.0, actuator_info=True, **where))
        try:
            env.reset(seed=0)
            _, _, _, _, info = env.step(np.array([0.5], dtype=np.float32))
        finally:
            env.close()
        assert math.isnan(info["i0_start_a"]) and math.isnan(info["i1_start_a"])
        assert math.isfinite(info["i0_a"]) == has_currents
        assert info["d_norm"] == 0.25
