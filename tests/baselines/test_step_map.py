"""The CasADi step map is the twin's step: equal to :meth:`twin.plant.Aero2Plant.step`."""

from __future__ import annotations

import math

import numpy as np
import pytest

from baselines.errors import BaselineInputError
from baselines.step_map import (
    check_start_current_bound,
    start_currents,
    start_currents_function,
    step_function,
    substeps,
)
from twin.plant import Aero2Params, Aero2Plant


def _param_sets(rng: np.random.Generator, n: int) -> list[Aero2Params]:
    """The nominal plant, plant.md's other identified set, and random ones (+-40 %)."""
    nominal = Aero2Params()
    sets = [nominal, nominal.with_values(K_sp=0.0130, D_p=0.00172)]
    for _ in range(n):
        sets.append(
            Aero2Params(**{k: v * rng.uniform(0.6, 1.4) for k, v in nominal.as_dict().items()})
        )
    return sets


def _plant_step(p: Aero2Params, x, u: float, dt: float, inner: float) -> np.ndarray:
    plant = Aero2Plant(p, inner_step=inner)
    plant.reset(*x)
    plant.step(u, dt)
    return np.array([*plant.state, plant.energy])


def _random_state(rng: np.random.Generator) -> list[float]:
    # speeds up to 600 rad/s (beyond the 413 rad/s of 24 V): currents saturate often
    return [rng.uniform(-3, 3), rng.uniform(-6, 6), rng.uniform(-600, 600), rng.uniform(-600, 600)]


@pytest.mark.parametrize(("dt", "inner"), [(0.1, 0.01), (0.05, 0.01), (0.1, 0.03), (0.037, 0.01)])
def test_exact_map_equals_the_plant(dt, inner):
    rng = np.random.default_rng(11)
    saturated = clipped = 0
    for p in _param_sets(rng, 4):
        f = step_function(p, dt, inner)
        for _ in range(60):
            x = _random_state(rng)
            u = rng.uniform(-1.6, 1.6) * p.u_max  # |u| > u_max a third of the time
            clipped += abs(u) > p.u_max
            i0, i1 = start_currents(p, x[2], x[3], min(max(u, -p.u_max), p.u_max))
            saturated += max(abs(i0), abs(i1)) > p.i_max
            x_next, energy = f(x, u)
            got = np.r_[np.array(x_next).ravel(), float(energy)]
            want = _plant_step(p, x, u, dt, inner)
            np.testing.assert_allclose(got, want, rtol=1e-12, atol=1e-12)
    assert saturated > 50 and clipped > 50  # both limits were exercised


def test_unsaturated_map_is_the_twin_where_the_start_currents_are_within_the_limit():
    """Bounding the first current of a step keeps the twin's clip inactive at every RK4
    stage (start_currents' argument): then the map without any clip is the twin's step,
    even with the start current at the limit itself."""
    rng = np.random.default_rng(5)
    for p in _param_sets(rng, 3):
        check_start_current_bound(p, 0.1, 0.01)
        f = step_function(p, 0.1, 0.01, saturate=False)
        for _ in range(80):
            x = _random_state(rng)
            x[2] = rng.uniform(-1, 1) * speed(p)
            x[3] = rng.uniform(-1, 1) * speed(p)
            # u on the boundary of (or inside) the admissible interval of both currents
            lo = max(-p.u_max, p.k_m * x[2] - p.R_m * p.i_max, -p.k_m * x[3] - p.R_m * p.i_max)
            hi = min(p.u_max, p.k_m * x[2] + p.R_m * p.i_max, -p.k_m * x[3] + p.R_m * p.i_max)
            if lo > hi:
                continue
            u = rng.choice([lo, hi, rng.uniform(lo, hi)])
            x_next, energy = f(x, u)
            got = np.r_[np.array(x_next).ravel(), float(energy)]
            np.testing.assert_allclose(got, _plant_step(p, x, u, 0.1, 0.01), rtol=1e-12, atol=1e-12)


def speed(p: Aero2Params) -> float:
    """The steady rotor speed at u_max [rad/s]."""
    return p.u_max * p.k_t / (p.R_m * p.k_d + p.k_t * p.k_m)


def test_unsaturated_map_differs_where_the_twin_saturates():
    p = Aero2Params()
    x = [0.0, 0.0, -300.0, 300.0]  # rotors spinning backwards: u = 20 V drives 3.9 A
    x_next, _ = step_function(p, saturate=False)(x, 20.0)
    assert abs(float(x_next[2]) - _plant_step(p, x, 20.0, 0.1, 0.01)[2]) > 1.0


def test_smoothed_power_is_an_upper_bound_within_two_eps():
    """sqrt(y^2 + eps^2) lies in [|y|, |y| + eps] and RK4's weights are positive and sum to
    one, so the smoothed step energy lies within [E, E + 2 eps dt]."""
    rng = np.random.default_rng(2)
    p, eps, dt = Aero2Params(), 0.01, 0.1
    exact = step_function(p, dt, saturate=False)
    smooth = step_function(p, dt, saturate=False, power_smoothing_w=eps)
    for _ in range(200):
        x = [0.0, 0.0, rng.uniform(-300, 300), rng.uniform(-300, 300)]
        u = rng.uniform(-12, 12)
        e = float(exact(x, u)[1])
        es = float(smooth(x, u)[1])
        assert e - 1e-15 <= es <= e + 2 * eps * dt + 1e-15
    assert float(smooth([0, 0, 0, 0], 0.0)[1]) == pytest.approx(2 * eps * dt, rel=1e-12)


def test_start_currents_function():
    p = Aero2Params()
    i = start_currents_function(p)([0.1, 0.2, 100.0, -50.0], 12.0)
    assert float(i[0]) == pytest.approx((12.0 - 0.042 * 100.0) / 8.4, rel=1e-14)
    assert float(i[1]) == pytest.approx((-12.0 + 0.042 * 50.0) / 8.4, rel=1e-14)


def test_substeps_as_the_plant():
    assert substeps(0.1, 0.01) == 10  # not 11: 0.1 / 0.01 = 10.000000000000002
    assert substeps(0.037, 0.01) == 4
    assert substeps(0.005, 0.01) == 1


def test_bad_arguments_name_themselves():
    with pytest.raises(BaselineInputError, match="dt"):
        step_function(dt=0.0)
    with pytest.raises(BaselineInputError, match="inner_step"):
        step_function(inner_step=math.nan)
    with pytest.raises(BaselineInputError, match="power_smoothing_w"):
        step_function(power_smoothing_w=0.01)  # the exact map is never smoothed
    with pytest.raises(BaselineInputError, match="steady current"):
        check_start_current_bound(Aero2Params(k_d=1e-3), 0.1, 0.01)
    with pytest.raises(BaselineInputError, match="inner_step"):
        check_start_current_bound(Aero2Params(), 1.0, 0.5)
