"""Electrical energy and step-mean power: the integrator against closed forms and scipy.

The closed forms of the unsaturated rotor (``plant_md.rotor_power`` / ``rotor_energy``, derived
in ``plant_md.py`` from plant.md's equations) give every expected value below the current limit;
``scipy.integrate.quad`` checks them, and ``solve_ivp`` on the equations written out again
(``plant_md.rhs``) covers the current limit. Nothing is taken from :mod:`twin.plant`.
"""

from __future__ import annotations

import numpy as np
import pytest
from plant_md import GAIN, R_m, i_max, k_d, k_m, k_t
from plant_md import rhs as _rhs
from plant_md import rotor_energy as _energy
from plant_md import rotor_power as _power
from scipy.integrate import quad, solve_ivp

from twin.fmu import FMU
from twin.plant import Aero2Plant
from twin.simulator import FMUPlant, PythonPlant


def test_the_closed_form_is_the_integral_of_the_power():
    """The hand formula itself, against scipy's quadrature of P(t), and P(0) = 2 u (u - k_m w_a) / R_m."""
    for u, w_a in ((6.0, 0.0), (9.0, GAIN * 3.0), (3.0, GAIN * 9.0)):
        for t in (0.01, 0.1, 0.37, 2.0):
            area, _ = quad(lambda s, u=u, w_a=w_a: float(_power(u, w_a, s)), 0.0, t, epsabs=1e-14)
            assert _energy(u, w_a, t) == pytest.approx(area, rel=1e-12)
        assert float(_power(u, w_a, 0.0)) == pytest.approx(2 * u * (u - k_m * w_a) / R_m)
    # the unsaturated regime: below the current limit throughout
    assert (6.0 - 0.0) / R_m < i_max and (9.0 - k_m * GAIN * 3.0) / R_m < i_max


@pytest.mark.parametrize("dt", [0.1, 0.037])
def test_energy_at_a_constant_voltage_from_rest(dt):
    """6 V from rest: E at every communication point is the closed form (RK4 at 10 ms: 1e-7)."""
    u = 6.0
    plant = Aero2Plant()
    assert plant.energy == 0.0
    for k in range(1, int(round(4.0 / dt)) + 1):  # 4 s: 26 time constants
        before = plant.energy
        plant.step(u, dt)
        t = k * dt
        assert plant.energy == pytest.approx(_energy(u, 0.0, t), rel=1e-7), t
        mean = (plant.energy - before) / dt
        fine = np.linspace(t - dt, t, 20001)  # a fine-step time average of the closed-form P
        assert mean == pytest.approx(np.trapezoid(_power(u, 0.0, fine), fine) / dt, rel=1e-7)
    # late on, the rotor has settled: the step mean is the steady-state power 2 u^2 k_d / (R_m k_d + k_t k_m)
    assert mean == pytest.approx(2 * u**2 * k_d / (R_m * k_d + k_t * k_m), rel=1e-6)


def test_the_step_mean_sees_the_surge_after_a_voltage_step():
    """From steady state at 3 V, 9 V for one 0.1 s step: the current surge is in the mean, and
    the end-of-step sample misses most of it."""
    w_a = GAIN * 3.0  # rotor 0 at its 3 V steady state, rotor 1 at minus that
    plant = Aero2Plant()
    plant.reset(w0=w_a, w1=-w_a, u=3.0)
    assert plant.power == pytest.approx(2 * 3.0**2 * k_d / (R_m * k_d + k_t * k_m), rel=1e-12)
    plant.step(9.0, 0.1)
    mean = plant.energy / 0.1
    expected = _energy(9.0, w_a, 0.1) / 0.1
    assert mean == pytest.approx(expected, rel=1e-7)
    sampled = float(_power(9.0, w_a, 0.1))
    assert plant.power == pytest.approx(sampled, rel=1e-7)
    assert mean > 1.15 * sampled  # the surge: i(0+) = (9 - k_m w_a) / R_m, decaying with tau
    plant.step(9.0, 0.1)  # the next step continues from the state reached
    assert plant.energy == pytest.approx(_energy(9.0, w_a, 0.2), rel=1e-7)


@pytest.mark.parametrize(("inner_step", "rel"), [(0.01, 1e-4), (0.001, 1e-6)])
def test_energy_through_the_current_limit_agrees_with_scipy(inner_step, rel):
    """Full voltage both ways (the current limit binds), then 10 V: against DOP853 at 1e-12.
    Where the limit kinks the right-hand side RK4 loses its order: 6e-5 at 10 ms, 2e-7 at 1 ms."""
    plant = Aero2Plant(inner_step=inner_step, theta0=0.2)
    x = [0.2, 0.0, 0.0, 0.0, 0.0]
    for u in [24.0] * 5 + [-30.0] * 5 + [10.0] * 5:
        plant.step(u, 0.1)
        x = solve_ivp(
            _rhs, (0, 0.1), x, args=(u,), method="DOP853", rtol=1e-12, atol=1e-12, max_step=1e-3
        ).y[:, -1]
        assert plant.energy == pytest.approx(x[4], rel=rel)
    # saturated at -24 V the whole step: P = 2 u_max i_max exactly, E grows by 9.6 J
    assert x[4] > 80.0


def test_energy_starts_at_zero_and_restarts_on_reset():
    plant = Aero2Plant()
    plant.step(12.0, 0.5)
    assert plant.energy > 1.0
    plant.reset(theta0=0.1)
    assert plant.energy == 0.0 and plant.time == 0.0


@pytest.mark.parametrize("which", ["twin_fmu", "python_fmu"])
def test_the_fmu_outputs_the_energy(which, request):
    """Both exporters' energy output: zero at initialization, the closed form after each step,
    zero again after a reset."""
    with FMU(request.getfixturevalue(which)) as fmu:
        for _ in range(2):
            fmu.initialize()
            io = fmu.binding(["u"], ["energy", "power"])
            assert io.read() == (0.0, 0.0)
            for k in range(1, 11):
                energy, _ = io.step([6.0], 0.1)
                assert energy == pytest.approx(_energy(6.0, 0.0, 0.1 * k), rel=1e-7)


def test_plants_report_the_step_mean_and_the_sample(twin_fmu):
    """FMUPlant (from the FMU's energy) and PythonPlant: power = step mean, power_sampled = the
    end-of-step value, energy = since the reset; identical on both."""
    with FMUPlant(twin_fmu) as fp:
        py = PythonPlant()
        assert fp.power_definition == py.power_definition == "step_mean"
        for plant in (fp, py):
            s = plant.reset()
            assert (s.power, s.power_sampled, s.energy) == (0.0, 0.0, 0.0)
            for k in range(1, 4):
                s = plant.step(6.0)
                e_k, e_prev = _energy(6.0, 0.0, 0.1 * k), _energy(6.0, 0.0, 0.1 * (k - 1))
                assert s.energy == pytest.approx(e_k, rel=1e-7)
                assert s.power == pytest.approx((e_k - e_prev) / 0.1, rel=1e-7)
                assert s.power_sampled == pytest.approx(float(_power(6.0, 0.0, 0.1 * k)), rel=1e-7)
        fp.reset(theta0=0.1)
        py.reset(theta0=0.1)
        for u in (6.0, 24.0, -13.0, 0.0, 3.3):
            assert fp.step(u) == py.step(u)
