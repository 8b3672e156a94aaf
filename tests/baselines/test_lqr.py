"""The LQI front: the Riccati gain against the scalar closed form, the torque-space model
against scipy's zero-order-hold discretization, the controller against the thrust inversion
by hand, and the sweep's front on a tiny grid."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.signal import cont2discrete

from baselines.classical import make_controller
from baselines.errors import BaselineInputError
from baselines.lqr import (
    R_VALUES,
    LQIController,
    LQIWeights,
    dlqr,
    lqi_front,
    lqi_gains,
    torque_space_model,
)
from twin.env_config import EnvConfig
from twin.plant import Aero2Params
from twin.references import TEST_SET_NAME, VALIDATION_NAME
from twin.scoring import score_controller

# plant.md's parameters, written out
J_p, D_p, K_sp, D_t, k_f = 0.0232, 0.00104, 0.0204, 0.168, 2.1e-6
GAIN = 0.042 / (8.4 * 8e-5 + 0.042 * 0.042)  # rotor speed per volt [rad/s/V]


def _scalar_dare_gain(a: float, b: float, q: float, r: float) -> float:
    # p = q + a^2 p - a^2 b^2 p^2 / (r + b^2 p)  <=>  b^2 p^2 + (r (1 - a^2) - q b^2) p - q r = 0
    c1 = r * (1 - a * a) - q * b * b
    p = (-c1 + math.sqrt(c1 * c1 + 4 * b * b * q * r)) / (2 * b * b)
    return a * b * p / (r + b * b * p)


def test_dlqr_of_two_decoupled_states_is_the_scalar_closed_form():
    a, b, q, r = (1.1, 0.7), (0.5, 2.0), (1.0, 3.0), (0.2, 4.0)
    k = dlqr(np.diag(a), np.diag(b), np.diag(q), np.diag(r))
    want = [_scalar_dare_gain(*args) for args in zip(a, b, q, r, strict=True)]
    assert k == pytest.approx(np.diag(want), abs=1e-10)


def test_the_torque_space_model_is_the_zero_order_hold_of_the_linearized_pitch():
    dt, ref = 0.1, math.radians(30)
    a, b = torque_space_model(dt, ref)
    ac = np.array([[0.0, 1.0], [-K_sp * math.cos(ref) / J_p, -D_p / J_p]])
    ad, bd, *_ = cont2discrete((ac, np.array([[0.0], [1.0]]), np.eye(2), np.zeros((2, 1))), dt)
    assert a[:2, :2] == pytest.approx(ad, abs=1e-12)
    assert b[:2] == pytest.approx(bd, abs=1e-12)
    assert a[2].tolist() == [dt, 0.0, 1.0] and b[2, 0] == 0.0  # z+ = z + dt e
    assert a[:2, 2].tolist() == [0.0, 0.0]


@pytest.mark.parametrize("r", [R_VALUES[0], 0.1, R_VALUES[-1]])
def test_the_lqi_closes_a_stable_loop_on_its_model(r):
    a, b = torque_space_model(0.1, 0.0)
    g = lqi_gains(LQIWeights(r, 0.1), 0.1)
    k = np.array([[g.kp, g.kd, g.ki]])  # v = -K (e, omega, z)
    assert g.kp > 0 and g.kd > 0 and g.ki > 0
    assert np.max(np.abs(np.linalg.eigvals(a - b @ k))) < 1.0


def test_the_controller_is_the_feed_forward_plus_the_lqi_torque_through_the_thrust_map():
    w = LQIWeights(0.05, 0.3)
    for scheduled in (False, True):
        c = LQIController(0.1, w, integral_band=0.2, scheduled=scheduled)
        # 30 deg: a point of the schedule's grid
        ref, theta, omega, integral = math.radians(30), math.radians(24), 0.3, 0.02
        g = lqi_gains(w, 0.1, ref if scheduled else 0.0)
        c.reset()
        c.pid.integral = integral
        e, z = theta - ref, -integral
        v = -(g.kp * e + g.kd * omega + g.ki * z)
        tau = K_sp * math.sin(ref) + J_p * v
        want = math.copysign(math.sqrt(abs(tau) / (2 * D_t * k_f * GAIN**2)), tau)
        assert c(theta, omega, ref) == pytest.approx(want, rel=1e-9)


def test_the_schedule_interpolates_between_its_grid_points():
    w = LQIWeights(0.1, 0.1)
    c = LQIController(0.1, w, scheduled=True)
    g20, g30 = (lqi_gains(w, 0.1, math.radians(d)) for d in (20, 30))
    mid = c.gains_at(math.radians(-25.0))  # symmetric in the reference
    assert mid.kp == pytest.approx((g20.kp + g30.kp) / 2, rel=1e-12)
    assert mid.ki == pytest.approx((g20.ki + g30.ki) / 2, rel=1e-12)
    assert c.gains_at(math.radians(20)).kd == pytest.approx(g20.kd, rel=1e-12)
    fixed = LQIController(0.1, w, scheduled=False)
    assert fixed.gains_at(math.radians(40)).kp == pytest.approx(lqi_gains(w, 0.1).kp, rel=1e-12)


def test_bad_weights_are_named():
    with pytest.raises(BaselineInputError, match="LQIWeights.r: must be positive"):
        LQIWeights(0.0, 1.0)
    with pytest.raises(BaselineInputError, match="LQIWeights.q_omega: must be >= 0"):
        LQIWeights(1.0, 1.0, -0.1)


def test_a_tiny_grid_gives_a_scored_front(twin_fmu):
    cfg = EnvConfig(alpha=0.0, fmu=str(twin_fmu))
    front = lqi_front(
        cfg, r_values=(0.01, 1.0), q_omega_values=(0.0,), q_z_values=(0.1,), integral_bands=(0.1,)
    )
    assert front.kind == "lqi" and front.seed is None and front.budget == {"evaluations": 2}
    assert front.search_env_steps == 3 * 800  # two designs and u = 0
    f = front.objectives(VALIDATION_NAME)
    for i, a in enumerate(f):
        assert not any(np.all(b <= a) and np.any(b < a) for j, b in enumerate(f) if j != i)
    assert front.points[0].controller == "zero"
    for p in front.points:
        c = make_controller(p.controller, p.params, cfg)
        assert score_controller(c, cfg, VALIDATION_NAME) == p.validation
        assert p.test.reference_set == TEST_SET_NAME and len(p.test.episodes) == 16
    assert front.test_env_steps == len(front.points) * 16 * 800
    assert Aero2Params().J_p == J_p  # the constants above are the plant's
