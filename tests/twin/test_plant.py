"""Physics of the plant, through the real FMU (fmpy) and the Python plant.

Every expected value is derived by hand in this file from the equations and
parameters of ``docs/plant.md``; the numbers below are plant.md's table,
written out again on purpose (a wrong default in ``twin/plant.py`` must fail).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from twin.fmu import FMU
from twin.plant import Aero2Params, Aero2Plant

# plant.md, "Parameters"
J_p, D_p, K_sp, D_t = 0.0232, 0.00104, 0.0204, 0.168
R_m, k_t, k_m, J_r, k_d, k_f, i_max, u_max = 8.4, 0.042, 0.042, 4.4e-5, 8e-5, 2.1e-6, 2.0, 24.0

# Rotor at steady state (dw/dt = 0, below the current limit):
#   k_t (u - k_m w) / R_m = k_d w  =>  w = k_t u / (R_m k_d + k_t k_m)
GAIN = k_t / (R_m * k_d + k_t * k_m)  # = 0.042 / 0.002436 = 17.241 rad/s/V
# Linear first-order rotor: J_r dw/dt = k_t u / R_m - (k_d + k_t k_m / R_m) w
TAU = J_r / (k_d + k_t * k_m / R_m)  # = J_r R_m / (R_m k_d + k_t k_m) = 0.15172 s

BACKENDS = ["fmu", "python"]
OUTS = ("theta", "omega", "w0", "w1", "power")


def simulate(kind, fmu_path, u, dt, n, theta0=0.0, params=None):
    """``(n+1) x 6`` array of ``t, theta, omega, w0, w1, power`` at constant ``u``."""
    params = dict(params or {})
    rows = []
    if kind == "fmu":
        with FMU(fmu_path) as f:
            f.initialize({"theta0": theta0, **params})
            io = f.binding(["u"], list(OUTS))
            rows.append((0.0, *io.read()))
            for k in range(n):
                rows.append(((k + 1) * dt, *io.step([u], dt)))
    else:
        p = Aero2Plant(Aero2Params(**params), theta0=theta0)
        rows.append((0.0, p.theta, p.omega, p.w0, p.w1, p.power))
        for k in range(n):
            p.step(u, dt)
            rows.append(((k + 1) * dt, p.theta, p.omega, p.w0, p.w1, p.power))
    return np.array(rows)


def test_hand_values_match_plant_md_checks():
    # plant.md: "rotor steady-state gain ... = 17.2 rad/s/V and time constant ... = 0.15 s",
    # "period about 6.7 s, damping ratio about 0.02".
    assert GAIN == pytest.approx(17.2, abs=0.05)
    assert TAU == pytest.approx(0.15, abs=0.005)
    assert 2 * math.pi / math.sqrt(K_sp / J_p) == pytest.approx(6.7, abs=0.05)
    assert D_p / (2 * math.sqrt(K_sp * J_p)) == pytest.approx(0.02, abs=0.005)


def test_defaults_are_plant_md():
    p = Aero2Params()
    assert p.as_dict() == dict(
        J_p=J_p,
        D_p=D_p,
        K_sp=K_sp,
        D_t=D_t,
        R_m=R_m,
        k_t=k_t,
        k_m=k_m,
        J_r=J_r,
        k_d=k_d,
        k_f=k_f,
        i_max=i_max,
        u_max=u_max,
    )


@pytest.mark.parametrize("kind", BACKENDS)
def test_rotor_steady_state_gain(kind, twin_fmu):
    u = 5.0  # i(0) = 5 / 8.4 = 0.6 A < i_max: linear rotor throughout
    x = simulate(kind, twin_fmu, u, 0.1, 30)  # 3 s = 20 time constants
    assert x[-1, 3] == pytest.approx(GAIN * u, rel=1e-6)
    assert x[-1, 4] == pytest.approx(-GAIN * u, rel=1e-6)


@pytest.mark.parametrize("kind", BACKENDS)
def test_rotor_time_constant(kind, twin_fmu):
    u = 5.0
    x = simulate(kind, twin_fmu, u, 0.01, 100)
    t, w0 = x[:, 0], x[:, 3]
    expected = GAIN * u * (1.0 - np.exp(-t / TAU))
    np.testing.assert_allclose(w0, expected, rtol=0, atol=1e-5 * GAIN * u)
    # one time constant: 1 - 1/e of the final speed
    k = int(round(0.15 / 0.01))
    assert w0[k] / (GAIN * u) == pytest.approx(1 - math.exp(-0.15 / TAU), abs=1e-6)


@pytest.mark.parametrize("kind", BACKENDS)
@pytest.mark.parametrize("stiffness", [K_sp, 0.0130])  # plant.md's two identified sets
def test_equilibrium_pitch_and_power(kind, stiffness, twin_fmu):
    u = 6.0
    w = GAIN * u  # 103.45 rad/s; rotor 1 turns at -w
    current = k_d * w / k_t  # steady state k_t i = k_d w: 0.197 A < i_max
    assert current < i_max
    # gravity torque = thrust torque: K_sp sin(theta) = D_t (k_f w^2 - (-k_f w^2))
    theta_eq = math.asin(D_t * 2 * k_f * w**2 / stiffness)
    power_eq = abs(u * current) + abs(-u * -current)  # = 2.3645 W
    # the pitch mode decays as exp(-D_p t / (2 J_p)): 600 s leave 1e-6 of the swing
    x = simulate(kind, twin_fmu, u, 0.1, 6000, params={"K_sp": stiffness})
    assert x[-1, 1] == pytest.approx(theta_eq, abs=1e-5)
    assert abs(x[-1, 2]) < 1e-5
    assert x[-1, 5] == pytest.approx(power_eq, rel=1e-6)
    assert math.degrees(theta_eq) == pytest.approx(21.72 if stiffness == K_sp else 35.51, abs=0.01)


@pytest.mark.parametrize("kind", BACKENDS)
def test_pendulum_period_and_damping(kind, twin_fmu):
    wn = math.sqrt(K_sp / J_p)  # small oscillation: J_p th'' + D_p th' + K_sp th = 0
    zeta = D_p / (2 * math.sqrt(K_sp * J_p))
    period = 2 * math.pi / (wn * math.sqrt(1 - zeta**2))  # 6.702 s
    dt = 0.02
    x = simulate(kind, twin_fmu, 0.0, dt, 2000, theta0=0.02)  # 40 s, 6 periods
    t, th = x[:, 0], x[:, 1]
    down = np.nonzero((th[:-1] > 0) & (th[1:] <= 0))[0]
    crossings = t[down] + dt * th[down] / (th[down] - th[down + 1])
    assert len(crossings) >= 5
    measured = np.diff(crossings).mean()
    assert measured == pytest.approx(period, rel=2e-3)
    # successive maxima shrink by exp(-zeta wn T_d) = 0.861 per period
    peaks = [th[(t >= k * period - 1) & (t <= k * period + 1)].max() for k in (1, 2, 3, 4)]
    ratios = np.array(peaks[1:]) / np.array(peaks[:-1])
    np.testing.assert_allclose(ratios, math.exp(-zeta * wn * period), rtol=5e-3)


@pytest.mark.parametrize("kind", BACKENDS)
def test_current_limit_and_full_power(kind, twin_fmu):
    # At 24 V from rest (24 - k_m w) / R_m > i_max while w < 171 rad/s, so the
    # rotor accelerates at the current limit: J_r dw/dt = k_t i_max - k_d w.
    dt = 0.05
    x = simulate(kind, twin_fmu, 30.0, dt, 1)  # 30 V is clipped to u_max = 24 V
    w_limit = k_t * i_max / k_d * (1 - math.exp(-k_d * dt / J_r))  # 91.2 rad/s
    assert w_limit < (u_max - R_m * i_max) / k_m
    assert x[1, 3] == pytest.approx(w_limit, rel=1e-6)
    assert x[1, 4] == pytest.approx(-w_limit, rel=1e-6)
    assert x[1, 5] == pytest.approx(2 * u_max * i_max, rel=1e-12)  # P_max = 96 W


@pytest.mark.parametrize("kind", BACKENDS)
def test_sign_convention_and_symmetry(kind, twin_fmu):
    up = simulate(kind, twin_fmu, 6.0, 0.1, 30)
    down = simulate(kind, twin_fmu, -6.0, 0.1, 30)
    assert up[-1, 1] > 0.1  # positive voltage lifts the front rotor: theta > 0
    np.testing.assert_allclose(down[:, 1], -up[:, 1], atol=1e-12)
    np.testing.assert_allclose(down[:, 5], up[:, 5], atol=1e-12)


def _rhs(t, x, u):
    """plant.md's equations, written out independently of twin/plant.py."""
    theta, omega, w0, w1 = x
    u0 = min(max(u, -u_max), u_max)
    u1 = -u0
    i0 = min(max((u0 - k_m * w0) / R_m, -i_max), i_max)
    i1 = min(max((u1 - k_m * w1) / R_m, -i_max), i_max)
    f0, f1 = k_f * w0 * abs(w0), k_f * w1 * abs(w1)
    return [
        omega,
        (D_t * (f0 - f1) - D_p * omega - K_sp * math.sin(theta)) / J_p,
        (k_t * i0 - k_d * w0) / J_r,
        (k_t * i1 - k_d * w1) / J_r,
    ]


@pytest.mark.parametrize("kind", BACKENDS)
def test_any_communication_step_is_honoured(kind, twin_fmu):
    """dt = 0.1, 2 x 0.05, 0.037 and 0.0037 (below the 10 ms inner step) agree
    with each other and with an independent adaptive integrator (scipy)."""
    from scipy.integrate import solve_ivp

    u, theta0, horizon = 7.0, 0.3, 3.7
    finals = {}
    for dt in (0.1, 0.05, 0.037, 0.0037):
        n = int(round(horizon / dt))
        x = simulate(kind, twin_fmu, u, dt, n, theta0=theta0)
        assert x[-1, 0] == pytest.approx(horizon)
        finals[dt] = x[-1, 1:5]
    ref = solve_ivp(
        _rhs,
        (0, horizon),
        [theta0, 0, 0, 0],
        args=(u,),
        method="DOP853",
        rtol=1e-11,
        atol=1e-11,
        max_step=0.005,
    ).y[:, -1]
    for dt, final in finals.items():
        np.testing.assert_allclose(final[:2], ref[:2], rtol=0, atol=2e-6, err_msg=f"dt={dt}")
        np.testing.assert_allclose(final[2:], ref[2:], rtol=1e-6, err_msg=f"dt={dt}")
    # the steps differ in size, so the agreement is not a tautology
    assert not np.array_equal(finals[0.1], finals[0.037])


def test_params_reject_nonsense():
    with pytest.raises(ValueError, match="K_sp must be a finite positive number"):
        Aero2Params(K_sp=-1.0)
    with pytest.raises(ValueError, match="inner_step"):
        Aero2Plant(inner_step=0.0)
    with pytest.raises(ValueError, match="step size must be positive"):
        Aero2Plant().step(1.0, 0.0)


def test_inlined_rk4_matches_textbook_rk4_on_derivatives():
    """Aero2Plant.step inlines the equations; a textbook RK4 over derivatives() must agree."""
    from twin.plant import derivatives

    p = Aero2Params()
    plant = Aero2Plant(p, inner_step=0.01, theta0=0.3, omega0=-0.2)
    x = [0.3, -0.2, 0.0, 0.0]
    h = 0.01
    for u in (6.0, 24.0, -30.0, 3.0, -7.5):  # includes clipping and the current limit
        plant.step(u, 0.1)
        uc = max(-24.0, min(24.0, u))
        for _ in range(10):
            k1 = derivatives(p, *x, uc)
            k2 = derivatives(p, *[xi + h / 2 * ki for xi, ki in zip(x, k1, strict=True)], uc)
            k3 = derivatives(p, *[xi + h / 2 * ki for xi, ki in zip(x, k2, strict=True)], uc)
            k4 = derivatives(p, *[xi + h * ki for xi, ki in zip(x, k3, strict=True)], uc)
            x = [
                xi + h / 6 * (a + 2 * b + 2 * c + d)
                for xi, a, b, c, d in zip(x, k1, k2, k3, k4, strict=True)
            ]
        assert plant.state == pytest.approx(tuple(x), rel=1e-12, abs=1e-12)
