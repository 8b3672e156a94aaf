"""studies/pitch_pairs.py: spinning trainings of two sweeps paired by weight, by hand."""

from __future__ import annotations

import pytest
from mobo_helpers import load_benchmark


@pytest.fixture(scope="module")
def pp():
    return load_benchmark("pitch_pairs")


def test_spins_fixed_new_and_errors_where_neither_spins(pp):
    out = pp.Outcome
    w = [((1.0, 0.0, 0.0), 0), ((0.5, 0.0, 0.5), 0), ((0.0, 0.1, 0.9), 0), ((0.2, 0.8, 0.0), 0)]
    a = {
        w[0]: out(30.0, 3.0, False),  # neither spins: error pair (3, 4)
        w[1]: out(400.0, 150.0, True),  # spins in A only: fixed
        w[2]: out(90.0, 20.0, True),  # exactly 90 deg is no spin; spins in B: new
        w[3]: out(95.0, 90.0, False),  # spins in both
        ((0.3, 0.3, 0.4), 1): out(1000.0, 500.0, True),  # only in A: not paired
    }
    b = {
        w[0]: out(31.0, 4.0, True),
        w[1]: out(60.0, 8.0, True),
        w[2]: out(90.01, 90.0, False),
        w[3]: out(120.0, 90.0, False),
    }
    p = pp.pair(a, b)
    assert p["pairs"] == 4 and (p["spin_a"], p["spin_b"]) == (2, 2)
    assert p["fixed"] == [w[1]] and p["new"] == [w[2]]
    assert (p["infeasible_a"], p["infeasible_b"]) == (2, 2)
    assert p["errors"] == [(3.0, 4.0)]
