"""Objectives, weights, constraints and the simplex lattice (mobo.objectives), against hand calculation and scipy."""

from __future__ import annotations

import math
from fractions import Fraction
from itertools import product

import numpy as np
import pytest

from mobo.objectives import (
    DEFAULT_OBJECTIVES,
    check_objectives,
    lattice,
    lattice_size,
    objective_specs,
    objective_values,
    parse_constraint,
    request_weights,
    simplex_distance,
    weights_of,
)
from records import ActuatorMetrics, Objectives, TrialRequest, TrialResult

THREE = ("tracking_error_deg", "power_w", "voltage_tv_v_per_s")


# -- the lattice ----------------------------------------------------------------------------


def test_lattice_of_three_objectives_at_resolution_ten_is_66_exact_points():
    pts = lattice(3, 10)
    assert len(pts) == 66 == math.comb(12, 2) == lattice_size(3, 11)
    assert all(isinstance(x, Fraction) for p in pts for x in p)
    assert all(sum(p) == 1 for p in pts)  # exactly, in rationals
    # every (i, j, 10 - i - j) / 10 once, nothing else
    expected = {
        (Fraction(i, 10), Fraction(j, 10), Fraction(10 - i - j, 10))
        for i, j in product(range(11), repeat=2)
        if i + j <= 10
    }
    assert set(pts) == expected and len(set(pts)) == 66


def test_the_first_eleven_lattice_points_are_the_papers_grid():
    pts = lattice(3, 10)
    assert pts[:11] == [(1 - Fraction(j, 10), Fraction(j, 10), Fraction(0)) for j in range(11)]
    # then ascending in the last weight: 10 points with w3 = 1/10, ..., one with w3 = 1
    assert [p[2] for p in pts] == [Fraction(c, 10) for c in range(11) for _ in range(11 - c)]
    assert pts[-1] == (0, 0, 1)


def test_lattice_of_two_objectives_is_the_alpha_grid():
    assert lattice(2, 10) == [(1 - Fraction(j, 10), Fraction(j, 10)) for j in range(11)]
    assert lattice_size(2, 11) == 11
    assert lattice_size(3, 21) == 231  # the dense table over the simplex: C(22, 2)
    with pytest.raises(ValueError, match="k >= 2"):
        lattice(1, 10)


# -- distance -------------------------------------------------------------------------------


def test_simplex_distance_on_the_edge_is_the_alpha_distance():
    rng = np.random.default_rng(0)
    for a, b in rng.uniform(0, 1, size=(200, 2)):
        assert simplex_distance((1 - a, a), (1 - b, b)) == abs(a - b)
        assert simplex_distance((1 - a, a, 0.0), (1 - b, b, 0.0)) == pytest.approx(abs(a - b))
    assert simplex_distance((0.7, 0.3), (0.3, 0.7)) == pytest.approx(0.4)


def test_simplex_distance_is_the_total_variation_distance():
    from scipy.spatial.distance import cityblock

    # vertices are 1 apart; the centre is 2/3 from each vertex; an edge midpoint 1/2 from its ends
    assert simplex_distance((1, 0, 0), (0, 0, 1)) == pytest.approx(1.0)
    assert simplex_distance((1 / 3, 1 / 3, 1 / 3), (1, 0, 0)) == pytest.approx(2 / 3)
    assert simplex_distance((0.5, 0.5, 0), (0, 1, 0)) == pytest.approx(0.5)
    rng = np.random.default_rng(1)
    for _ in range(100):
        u, v = rng.dirichlet(np.ones(3)), rng.dirichlet(np.ones(3))
        assert simplex_distance(u, v) == pytest.approx(0.5 * cityblock(u, v), abs=1e-12)


# -- objectives and weights -----------------------------------------------------------------


def test_objectives_are_trained_metrics():
    assert check_objectives(list(THREE)) == THREE
    assert DEFAULT_OBJECTIVES == ("tracking_error_deg", "power_w")
    with pytest.raises(ValueError, match="cannot be objectives"):
        check_objectives(["tracking_error_deg", "current_peak_a"])  # no reward term trains it
    with pytest.raises(ValueError, match="2 to 3 distinct"):
        check_objectives(["power_w"])
    with pytest.raises(ValueError, match="2 to 3 distinct"):
        check_objectives(["power_w", "power_w"])
    with pytest.raises(ValueError, match="list of metric names"):
        check_objectives("power_w")
    specs = objective_specs(THREE)
    assert [s["name"] for s in specs] == list(THREE)
    assert [s["unit"] for s in specs] == ["deg", "W", "V/s"]


def test_request_weights_put_each_objective_weight_on_its_reward_term():
    alpha, w = request_weights(DEFAULT_OBJECTIVES, (0.75, 0.25))
    assert alpha == 0.25 and w == {"tracking": 0.75, "energy": 0.25, "wear": 0.0}
    alpha, w = request_weights(THREE, (0.5, 0.2, 0.3))
    assert alpha == 0.2 and w == {"tracking": 0.5, "energy": 0.2, "wear": 0.3}
    # another pair: tracking and wear; the energy term gets 0, so alpha is 0
    alpha, w = request_weights(("tracking_error_deg", "voltage_tv_v_per_s"), (0.4, 0.6))
    assert alpha == 0.0 and w == {"tracking": 0.4, "energy": 0.0, "wear": 0.6}
    assert request_weights(THREE, (1.0, -1e-17, 1e-17))[1]["energy"] == 0.0  # rounding noise
    with pytest.raises(ValueError, match="2 weights for 3 objectives"):
        request_weights(THREE, (0.5, 0.5))
    weights = {"tracking": 0.4, "energy": 0.2, "wear": 0.4}
    req = TrialRequest(trial_id="0000", alpha=0.2, seed=0, weights=weights)
    assert weights_of(req, THREE) == (0.4, 0.2, 0.4)
    old = TrialRequest(trial_id="0000", alpha=0.3, seed=0)  # a request without weights
    assert weights_of(old, DEFAULT_OBJECTIVES) == pytest.approx((0.7, 0.3))
    assert weights_of(old, THREE) == pytest.approx((0.7, 0.3, 0.0))


def _result(**actuator) -> TrialResult:
    return TrialResult(
        trial_id="0000",
        status="completed",
        alpha=0.5,
        seed=0,
        objectives=Objectives(tracking_error_deg=4.0, power_w=6.0),
        actuator=ActuatorMetrics(**actuator) if actuator else None,
    )


def test_objective_values_read_the_actuator_metrics():
    r = _result(voltage_tv_v_per_s=12.5, current_peak_a=1.2)
    assert objective_values(r, THREE) == (4.0, 6.0, 12.5)
    assert objective_values(_result(), THREE) is None  # no actuator metrics: not known
    assert objective_values(_result(), DEFAULT_OBJECTIVES) == (4.0, 6.0)


# -- constraints ----------------------------------------------------------------------------


def test_constraints_parse_and_check():
    c = parse_constraint("  current_peak_a<=1.8 ")
    assert (c.metric, c.op, c.bound) == ("current_peak_a", "<=", 1.8)
    assert c.text == "current_peak_a <= 1.8"
    assert c.violation(_result(current_peak_a=1.8)) is None  # the bound itself is feasible
    assert c.violation(_result(current_peak_a=1.9)) == "current_peak_a = 1.9 (needs <= 1.8)"
    assert c.violation(_result()) == "current_peak_a missing"
    lo = parse_constraint("max_abs_pitch_deg >= 5")
    assert lo.violation(_result(max_abs_pitch_deg=4.0)) is not None
    assert lo.violation(_result(max_abs_pitch_deg=5.0)) is None
    assert parse_constraint("power_w <= 8").violation(_result()) is None  # an objective metric


@pytest.mark.parametrize(
    "text, message",
    [
        ("current_peak_a < 1.8", "must read"),
        ("current_peak <= 1.8", "unknown metric 'current_peak'"),
        ("current_peak_a <= lots", "bound 'lots' is not a number"),
        ("current_peak_a <= inf", "must be finite"),
        (1.8, "must be a string"),
    ],
)
def test_bad_constraints_say_what_is_wrong(text, message):
    with pytest.raises(ValueError, match=message):
        parse_constraint(text)
