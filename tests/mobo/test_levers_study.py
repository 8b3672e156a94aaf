"""studies/levers.py: the paired table's references and the verdict each row states."""

from __future__ import annotations

import math

from mobo_helpers import load_benchmark

NAN = (math.nan, math.nan, math.nan)


def test_every_lever_is_paired_with_the_grid_and_the_sac_levers_with_conditioned_ppo():
    levers = load_benchmark("levers")
    assert ("sac", "grid") in levers.PAIRS and ("sac", "cond") in levers.PAIRS
    assert ("sac-g4", "cond") in levers.PAIRS and ("grid", "grid") not in levers.PAIRS
    assert {lv for lv, _ in levers.PAIRS} == set(levers.LEVERS) - {"grid"}


def test_the_verdict_says_which_way_an_interval_excluding_zero_points():
    v = load_benchmark("levers")._verdict
    # HV lower and error higher, both intervals clear of 0: worse on both counts
    assert v((-0.19, -0.32, -0.05), (5.6, 5.0, 6.3), "cond") == (
        "lower HV than cond; higher error at 4 W than cond"
    )
    assert v((0.03, 0.01, 0.05), (-0.4, -0.6, -0.1), "grid") == (
        "higher HV than grid; lower error at 4 W than grid"
    )
    # an interval across 0 shows nothing; one seed has no interval and says so
    assert v((-0.08, -0.21, 0.04), (3.5, 1.0, 6.0), "grid") == (
        "no HV difference shown; higher error at 4 W than grid"
    )
    assert v((-0.1, math.nan, math.nan), NAN, "grid") == "lower HV than grid (one seed)"
