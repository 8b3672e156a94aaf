"""The classical pitch controller: feed-forward from the equilibrium, saturation, anti-windup, tracking."""

from __future__ import annotations

import math

import numpy as np
import pytest

from twin.closed_loop import run_profile
from twin.control import PIDGains, PitchPID, equilibrium_voltage, rotor_gain
from twin.plant import Aero2Params
from twin.references import VALIDATION_HOLD_S, VALIDATION_SETPOINTS_DEG, validation_profile
from twin.simulator import FMUPlant, PythonPlant

# plant.md's parameters, written out
K_sp, D_t, k_f = 0.0204, 0.168, 2.1e-6
GAIN = 0.042 / (8.4 * 8e-5 + 0.042 * 0.042)  # k_t / (R_m k_d + k_t k_m) = 17.24 rad/s/V


def test_rotor_gain():
    assert rotor_gain(Aero2Params()) == pytest.approx(GAIN, rel=1e-12)


@pytest.mark.parametrize("u", [2.0, 6.0, 9.0])
def test_equilibrium_voltage_inverts_gravity_equals_thrust(u):
    # K_sp sin(theta) = D_t * 2 k_f (GAIN u)^2 at the equilibrium of voltage u
    theta = math.asin(D_t * 2 * k_f * (GAIN * u) ** 2 / K_sp)
    assert equilibrium_voltage(theta) == pytest.approx(u, rel=1e-12)
    assert equilibrium_voltage(-theta) == pytest.approx(-u, rel=1e-12)
    assert equilibrium_voltage(0.0) == 0.0


def test_at_rest_on_the_reference_it_outputs_the_equilibrium_voltage():
    pid = PitchPID()
    theta = math.radians(30)
    assert pid(theta, 0.0, theta) == pytest.approx(equilibrium_voltage(theta), rel=1e-12)
    assert pid.integral == 0.0


def test_saturation_and_anti_windup():
    pid = PitchPID(dt=0.1)
    for _ in range(50):
        assert pid(math.radians(-40), 0.0, math.radians(40)) == 24.0
        assert pid(math.radians(40), 0.0, math.radians(-40)) == -24.0
    assert pid.integral == 0.0  # saturated toward the error: no integration
    small = math.radians(2)
    pid(0.0, 0.0, small)
    assert pid.integral == pytest.approx(small * 0.1)  # inside the band it integrates
    pid.reset()
    assert pid.integral == 0.0


def test_integrator_only_inside_the_band():
    pid = PitchPID(gains=PIDGains(integral_band=0.05))
    pid(0.0, 0.0, 0.2)  # error 0.2 rad > band, not saturated
    assert pid.integral == 0.0


def test_rejects_bad_sample_time():
    with pytest.raises(ValueError, match="dt must be a positive number"):
        PitchPID(dt=0.0)


def _segment_end_errors_deg(trace):
    n = int(round(VALIDATION_HOLD_S / 0.1))
    ends = trace.theta[n - 1 :: n]
    return np.degrees(np.abs(ends - np.radians(VALIDATION_SETPOINTS_DEG)))


def test_tracks_the_validation_profile_through_the_fmu(twin_fmu):
    with FMUPlant(twin_fmu) as plant:
        trace = run_profile(plant, PitchPID(0.1), validation_profile(0.1))
    # a lightly damped pendulum (zeta 0.02) under a working controller: every
    # setpoint reached and held, mean error dominated by the 8 step transients
    assert np.all(_segment_end_errors_deg(trace) < 0.05)
    assert trace.mean_abs_error_deg < 3.5
    assert 1.0 < trace.mean_power_w < 10.0
    assert np.all(np.abs(trace.u) <= 24.0)


def test_integral_action_removes_model_mismatch():
    # the controller assumes the nominal plant; the plant is plant.md's other identified set
    plant = PythonPlant(params={"K_sp": 0.0130, "D_p": 0.00172})
    trace = run_profile(plant, PitchPID(0.1), validation_profile(0.1))
    assert np.all(_segment_end_errors_deg(trace) < 0.1)
