"""ConditioningConfig and alpha sets: validation by field, hand-written alpha ranges."""

from __future__ import annotations

import numpy as np
import pytest

from records import ConditioningConfig, ConditioningConfigError, parse_alphas, simplex_eval_points


def test_alpha_range_strings_include_both_ends():
    assert parse_alphas("0:1:0.25") == (0.0, 0.25, 0.5, 0.75, 1.0)
    a = parse_alphas("0:1:0.01")
    assert len(a) == 101 and a[1] == 0.01 and a[-1] == 1.0 and a[57] == 0.57
    assert parse_alphas("0.2:0.3:0.04") == (0.2, 0.24, 0.28)  # stop not on the grid
    assert parse_alphas([0.5, 0, 1]) == (0.0, 0.5, 1.0)  # sorted
    assert parse_alphas("0.5:0.5:0.1") == (0.5,)


@pytest.mark.parametrize(
    ("spec", "says"),
    [
        ("0:1", "start:stop:step"),
        ("a:1:0.1", "three numbers"),
        ("0:1:0", "step must be positive"),
        ("0:1:-0.1", "step must be positive"),
        ("1:0:0.1", "start <= stop"),
        ("0:1.5:0.5", "[0, 1]"),
        ([0.1, 0.1], "repeats"),
        ([0.1, 0.1000000001], "repeats"),  # equal after rounding to 6 decimals
        ([], "empty"),
        ([float("nan")], "finite"),
        ([True], "finite numbers"),
        (0.5, "list of alphas"),
    ],
)
def test_bad_alpha_sets_say_what_is_wrong(spec, says):
    with pytest.raises(ConditioningConfigError) as exc:
        parse_alphas(spec, "eval_alphas")
    assert exc.value.field == "eval_alphas" and says in str(exc.value)


def test_defaults_and_round_trip():
    cfg = ConditioningConfig()
    assert (cfg.alpha_low, cfg.alpha_high, cfg.distribution) == (0.0, 1.0, "bins")
    # ten equal bins over [0, 1]: P(alpha < 0.1) = 4 / 13.5, P(alpha > 0.9) = 0.5 / 13.5
    w = np.asarray(cfg.weights)
    assert len(w) == 10 and w[0] / w.sum() == pytest.approx(4 / 13.5)
    assert w[-1] / w.sum() == pytest.approx(0.5 / 13.5)
    assert cfg.checkpoint_every == 125_000
    assert ConditioningConfig(distribution="uniform").weights is None
    assert cfg.eval_alphas == parse_alphas("0:1:0.05")
    d = cfg.to_dict()
    assert ConditioningConfig.from_dict(d) == cfg
    bins = ConditioningConfig(distribution="bins", weights=[1, 0, 2])
    assert bins.weights == (1.0, 0.0, 2.0)
    assert ConditioningConfig.from_dict(bins.to_dict()) == bins
    disc = ConditioningConfig.from_dict({"distribution": "discrete", "alphas": "0:1:0.5"})
    assert disc.alphas == (0.0, 0.5, 1.0)


@pytest.mark.parametrize(
    ("fields", "field"),
    [
        ({"alpha_low": 0.6, "alpha_high": 0.5}, "conditioning.alpha_low"),
        ({"alpha_high": 1.2}, "conditioning.alpha_high"),
        ({"distribution": "beta"}, "conditioning.distribution"),
        ({"distribution": "bins", "weights": []}, "conditioning.weights"),
        ({"distribution": "bins", "weights": [0, 0]}, "conditioning.weights"),
        ({"distribution": "bins", "weights": [1, -1]}, "conditioning.weights"),
        ({"distribution": "uniform", "weights": [1, 2]}, "conditioning.weights"),
        ({"distribution": "discrete"}, "conditioning.alphas"),
        (
            {"distribution": "discrete", "alphas": [0.1, 0.9], "alpha_high": 0.5},
            "conditioning.alphas",
        ),
        ({"alphas": [0.1]}, "conditioning.alphas"),
        ({"reward_scale": "std"}, "conditioning.reward_scale"),
        ({"scale_bins": 0}, "conditioning.scale_bins"),
        ({"checkpoint_every": -1}, "conditioning.checkpoint_every"),
        ({"checkpoint_every": 1.5}, "conditioning.checkpoint_every"),
        ({"eval_alphas": "0:2:1"}, "conditioning.eval_alphas"),
        ({"typo": 1}, "conditioning.typo"),
        ({"concentration": [1, 1, 1]}, "conditioning.concentration"),
        ({"eval_grid_points": 11}, "conditioning.eval_grid_points"),
        ({"distribution": "simplex", "alpha_low": 0.1}, "conditioning.alpha_low"),
        ({"distribution": "simplex", "alpha_high": 0.9}, "conditioning.alpha_high"),
        ({"distribution": "simplex", "concentration": [1, 1]}, "conditioning.concentration"),
        ({"distribution": "simplex", "concentration": [1, 0, 1]}, "conditioning.concentration"),
        ({"distribution": "simplex", "concentration": [1, "a", 1]}, "conditioning.concentration"),
        ({"distribution": "simplex", "eval_grid_points": 1}, "conditioning.eval_grid_points"),
        ({"distribution": "simplex", "eval_grid_points": 2.0}, "conditioning.eval_grid_points"),
    ],
)
def test_bad_fields_are_named(fields, field):
    with pytest.raises(ConditioningConfigError) as exc:
        ConditioningConfig.from_dict(fields, prefix="conditioning.")
    assert exc.value.field == field


# -- the weight simplex ------------------------------------------------------------------------
@pytest.mark.parametrize("n", [2, 3, 6, 11])
def test_the_simplex_lattice_is_every_multiple_of_one_over_n_minus_1(n):
    """n points per edge: all (j, l) / (n - 1) with j + l <= n - 1, n (n + 1) / 2 of them."""
    pts = simplex_eval_points(n)
    assert len(pts) == n * (n + 1) // 2 == len(set(pts))
    r = n - 1
    for a, w in pts:
        j, m = round(a * r), round(w * r)
        assert (a, w) == (round(j / r, 6), round(m / r, 6)) and j + m <= r
    assert pts == tuple(sorted(pts))
    assert {(0.0, 0.0), (1.0, 0.0), (0.0, 1.0)} <= set(pts)  # the three vertices


def test_simplex_defaults_evaluate_the_66_point_grid_and_round_trip():
    c = ConditioningConfig.from_dict({"distribution": "simplex"})
    assert c.concentration == (1.0, 1.0, 1.0) and c.eval_grid_points == 11 and c.observes_wear
    pts = c.eval_points()
    assert len(pts) == 66 and (0.3, 0.2) in pts and (0.1, 0.9) in pts
    assert ConditioningConfig.from_dict(c.to_dict()) == c
    two = ConditioningConfig(eval_alphas="0:1:0.5")
    assert not two.observes_wear and two.eval_points() == ((0.0, 0.0), (0.5, 0.0), (1.0, 0.0))
