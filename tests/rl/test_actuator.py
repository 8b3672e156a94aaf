"""rl.actuator: the actuator metrics of a validation trace.

On a hand-made trace every value is computed by hand. On real traces the
current metrics are checked against physics: the voltages the env applied
are replayed through the Python plant at 1 ms (an integration ten times finer
than the FMU's, sampled a hundred times per step, the start of each step
included), whose largest current, time at the current limit and RMS current
bound or match the trace's figures; the end-of-step samples alone miss the
surge.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from records import TRACE_COLUMNS, TRACE_OPTIONAL_COLUMNS, ActuatorMetrics
from rl.actuator import actuator_metrics
from rl.evaluate import ValidationTrace, read_trace, rollout, validation_env_config
from twin.control import PitchPID
from twin.env import Aero2PitchEnv, EnvConfig
from twin.plant import Aero2Plant, outputs

I_MAX, U_MAX, DT = 2.0, 24.0, 0.1


def _hand_trace(**over) -> ValidationTrace:
    cols = dict(
        time_s=np.array([0.1, 0.2, 0.3, 0.4]),
        theta_deg=np.array([5.0, -30.0, 12.0, 1.0]),
        theta_ref_deg=np.zeros(4),
        u_v=np.array([24.0, 24.0, -12.0, 0.0]),
        power_w=np.ones(4),
        i0_start_a=np.array([2.0, 0.9, -2.0, 1.0]),
        i0_a=np.array([1.0, 0.8, -1.5, 0.5]),
        i1_start_a=np.array([-2.0, -0.9, 2.0, -1.0]),
        i1_a=np.array([-1.0, -0.8, 1.5, -0.4]),
    )
    cols.update(over)
    return ValidationTrace(**cols)


def test_metrics_of_a_hand_made_trace():
    m = actuator_metrics(_hand_trace(), u_max_v=U_MAX, i_max_a=I_MAX)
    # |24 - 0| + |24 - 24| + |-12 - 24| + |0 + 12| = 72 V over 0.4 s
    assert m["voltage_tv_v_per_s"] == pytest.approx(180.0, rel=1e-15)
    assert m["saturation_share"] == 0.5  # steps 0 and 1 at 24 V
    assert m["max_abs_pitch_deg"] == 30.0
    assert m["current_peak_a"] == 2.0
    # steps 0 and 2 start at 2 A and end below: half a step each
    assert m["current_limit_s"] == pytest.approx(0.1, rel=1e-15)
    # motor 0, sum over steps of s^2 + s e + e^2: 7 + 2.17 + 9.25 + 1.75 = 20.17, over 3 n = 12
    # motor 1: the last step 1 + 0.4 + 0.16 gives 19.98, the smaller
    assert m["current_rms_a"] == pytest.approx(math.sqrt(20.17 / 12), rel=1e-14)
    ActuatorMetrics(**m)  # a valid record


def test_the_rms_is_exact_for_a_current_linear_within_each_step():
    """2 A falling linearly to 0 within each step: mean of i^2 = 4/3 A^2."""
    n = 10
    s, e = np.full(n, 2.0), np.zeros(n)
    t = _hand_trace(
        time_s=np.arange(1, n + 1) * DT,
        theta_deg=np.zeros(n),
        theta_ref_deg=np.zeros(n),
        u_v=np.zeros(n),
        power_w=np.zeros(n),
        i0_start_a=s,
        i0_a=e,
        i1_start_a=-s,
        i1_a=e,
    )
    m = actuator_metrics(t, u_max_v=U_MAX, i_max_a=I_MAX)
    assert m["current_rms_a"] == pytest.approx(math.sqrt(4 / 3), rel=1e-14)
    assert m["current_limit_s"] == pytest.approx(n * DT / 2) and m["saturation_share"] == 0.0


def test_limits_are_parameters():
    m = actuator_metrics(_hand_trace(), u_max_v=12.0, i_max_a=2.5)
    assert m["saturation_share"] == 0.75 and m["current_limit_s"] == 0.0


def test_current_metrics_are_none_without_currents_or_speeds():
    for missing in ({"i0_start_a": None, "i1_start_a": None}, {"i0_a": None, "i1_a": None}):
        m = actuator_metrics(_hand_trace(**missing), u_max_v=U_MAX, i_max_a=I_MAX)
        assert m["current_rms_a"] is m["current_peak_a"] is m["current_limit_s"] is None
        assert m["voltage_tv_v_per_s"] == pytest.approx(180.0)  # from the voltage alone
    nan = _hand_trace(i1_start_a=np.full(4, np.nan))  # a plant without rotor speeds
    assert actuator_metrics(nan, u_max_v=U_MAX, i_max_a=I_MAX)["current_peak_a"] is None


def test_csv_round_trip_with_the_optional_columns(tmp_path):
    t = _hand_trace()
    path = t.to_csv(tmp_path / "trace.csv")
    header = path.read_text().splitlines()[0].split(",")
    assert header == [*TRACE_COLUMNS, "i0_a", "i1_a", "i0_start_a", "i1_start_a"]
    back = read_trace(path)
    for c in back.columns:
        np.testing.assert_array_equal(getattr(back, c), getattr(t, c))
    assert back.u_cmd_v is None and set(back.columns) <= set(TRACE_COLUMNS + TRACE_OPTIONAL_COLUMNS)
    old = ValidationTrace(**{c: getattr(t, c) for c in TRACE_COLUMNS})  # a trace before them
    old.to_csv(tmp_path / "old.csv")
    assert read_trace(tmp_path / "old.csv").columns == TRACE_COLUMNS


# -- real traces against a fine replay ------------------------------------------------------------
class _Controller:
    """A policy for :func:`rl.evaluate.rollout`: the classical PID, or bang-bang on the error."""

    policy = None  # not an SB3 policy: rollout uses predict

    def __init__(self, env: Aero2PitchEnv, bang_bang: bool):
        self.env, self.bang_bang = env, bang_bang
        self.pid = PitchPID(dt=DT)

    def predict(self, obs, deterministic=True):
        theta, omega, ref = obs[0] * math.pi / 2, obs[1] * 2 * math.pi, obs[2] * math.pi / 2
        if self.bang_bang:
            return np.array([1.0 if ref > theta else -1.0], dtype=np.float32), None
        return np.array([self.pid(theta, omega, ref) / U_MAX], dtype=np.float32), None


def _fine_replay(volts: np.ndarray, fine: float = 1e-3) -> dict[str, float]:
    """Peak, time at the limit and RMS (per motor, the larger) of a 1 ms replay."""
    plant = Aero2Plant(inner_step=fine)
    n = round(DT / fine)
    peak, at_limit, sq = 0.0, 0.0, np.zeros(2)
    for u in volts:
        _, s0, s1 = outputs(plant.params, plant.w0, plant.w1, u)  # the jump at the step's start
        prev = np.array([s0, s1])
        peak = max(peak, *np.abs(prev))
        for _ in range(n):
            plant.step(u, fine)
            cur = np.array([plant.i0, plant.i1])
            peak = max(peak, *np.abs(cur))
            sq += fine * (prev**2 + cur**2) / 2  # trapezoid of i^2
            if max(abs(prev).max(), abs(cur).max()) >= I_MAX:
                at_limit += fine
            prev = cur
    return {"peak": peak, "at_limit": at_limit, "rms": math.sqrt(sq.max() / (len(volts) * DT))}


@pytest.mark.parametrize("bang_bang", [False, True])
def test_current_metrics_against_a_fine_replay(bang_bang):
    env = Aero2PitchEnv(validation_env_config(EnvConfig(alpha=0.5, backend="python")))
    try:
        trace = rollout(_Controller(env, bang_bang), env)
    finally:
        env.close()
    assert len(trace) == 800 and trace.i0_start_a is not None and trace.u_cmd_v is None
    m = actuator_metrics(trace, u_max_v=U_MAX, i_max_a=I_MAX)
    fine = _fine_replay(trace.u_v)
    # the largest current is at an end of a step, so the trace finds the fine replay's peak
    assert m["current_peak_a"] == pytest.approx(fine["peak"], rel=1e-6)
    # the trapezoidal rule over the steps' ends: off by at most half a step per stretch at the
    # limit (each starts with a step at the limit at its start, as the current jumps)
    stretches = np.count_nonzero(np.diff(np.r_[0, (np.abs(trace.i0_start_a) >= I_MAX) * 1]) > 0)
    assert stretches > 5
    assert abs(m["current_limit_s"] - fine["at_limit"]) <= stretches * DT / 2
    sampled_limit = DT * np.count_nonzero(np.abs(trace.i0_a) >= I_MAX)
    assert abs(m["current_limit_s"] - fine["at_limit"]) < abs(sampled_limit - fine["at_limit"])
    if bang_bang:
        assert m["current_limit_s"] > 1.0 and m["saturation_share"] == 1.0
    # linear within each step: close to the fine RMS (measured figures: docs/benchmarks.md)
    assert m["current_rms_a"] == pytest.approx(fine["rms"], rel=0.05)
    sampled_rms = math.sqrt(np.mean(trace.i0_a**2))
    assert abs(m["current_rms_a"] - fine["rms"]) < abs(sampled_rms - fine["rms"])


def test_the_mean_wear_term_is_the_voltage_total_variation():
    """The episode mean of d times 2 u_max / dt is voltage_tv_v_per_s: the reward term trains
    the metric."""
    env = Aero2PitchEnv(
        validation_env_config(EnvConfig(alpha=0.2, wear_weight=0.3, backend="python"))
    )
    try:
        env.reset(seed=0)
        ds, us, times, thetas = [], [], [], []
        rng = np.random.default_rng(5)
        for _ in range(800):
            _, _, _, _, info = env.step(rng.uniform(-1, 1, 1).astype(np.float32))
            ds.append(info["d_norm"])
            us.append(info["u_v"])
            times.append(info["time_s"])
            thetas.append(info["theta_deg"])
    finally:
        env.close()
    z = np.zeros(800)
    trace = ValidationTrace(np.array(times), np.array(thetas), z, np.array(us), z)
    tv = actuator_metrics(trace, u_max_v=U_MAX, i_max_a=I_MAX)["voltage_tv_v_per_s"]
    assert np.mean(ds) * 2 * U_MAX / DT == pytest.approx(tv, rel=1e-12)
