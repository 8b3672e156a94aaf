"""Pareto metrics on fronts computed by hand, and hypervolume against pymoo."""

from __future__ import annotations

import math

import numpy as np
import pytest

from mobo.metrics import (
    front_metrics,
    hypervolume,
    maximum_spread,
    pareto_front,
    pareto_mask,
    progression,
    spacing,
    trials_to_reach,
)

# Front (1,5), (2,3), (4,1); (3,4) and (5,5) dominated; (2,3) twice; (2,4) weakly dominated by (2,3).
POINTS = [(1, 5), (3, 4), (2, 3), (4, 1), (5, 5), (2, 3), (2, 4)]
FRONT = [(1, 5), (2, 3), (4, 1)]


def test_pareto_mask_dominated_duplicates_and_weak_dominance():
    assert pareto_mask(POINTS).tolist() == [True, False, True, True, False, False, False]


def test_pareto_front_sorted_unique():
    np.testing.assert_array_equal(pareto_front(POINTS), np.array(FRONT, dtype=float))


def test_hypervolume_by_hand():
    # slabs along f1 to r = (6, 6): [1,2) x (6-5) + [2,4) x (6-3) + [4,6) x (6-1) = 1 + 6 + 10
    assert hypervolume(POINTS, (6, 6)) == pytest.approx(17.0, abs=1e-12)
    assert hypervolume(FRONT, (6, 6)) == pytest.approx(17.0, abs=1e-12)


def test_hypervolume_single_point_and_outside_reference():
    assert hypervolume([(2, 3)], (6, 6)) == pytest.approx(12.0)
    assert hypervolume([(2, 3), (2, 3)], (6, 6)) == pytest.approx(12.0)
    assert hypervolume([(7, 1), (6, 1), (1, 6)], (6, 6)) == 0.0  # on or beyond r: nothing
    assert hypervolume([(7, 1), (2, 3)], (6, 6)) == pytest.approx(12.0)
    assert hypervolume([], (6, 6)) == 0.0


def test_spacing_by_hand():
    # nearest-neighbour distances: sqrt5, sqrt5, sqrt8; S = (sqrt8 - sqrt5) / sqrt3 (worked out in closed form)
    assert spacing(FRONT) == pytest.approx((math.sqrt(8) - math.sqrt(5)) / math.sqrt(3), rel=1e-12)
    assert spacing(FRONT) == pytest.approx(0.3419987, abs=1e-7)
    assert spacing([(1, 5), (4, 1)]) == pytest.approx(0.0)  # two points: equal distances
    assert math.isnan(spacing([(2, 3)]))
    assert math.isnan(spacing([]))


def test_maximum_spread_by_hand():
    assert maximum_spread(FRONT) == pytest.approx(5.0)  # ranges 3 and 4
    assert maximum_spread([(2, 3)]) == 0.0


def test_front_metrics_use_the_front_only():
    m = front_metrics(POINTS, (6, 6))
    assert (m.hypervolume, m.maximum_spread, m.n_points, m.n_front) == (
        pytest.approx(17.0),
        pytest.approx(5.0),
        7,
        3,
    )
    assert m.spacing == pytest.approx(spacing(FRONT))
    single = front_metrics([(2, 3), (2, 3)], (6, 6))
    assert single.n_front == 1 and math.isnan(single.spacing) and single.maximum_spread == 0.0


def test_progression_keeps_failed_trials_in_place():
    prog = progression([(1, 5), None, (4, 1)], (6, 6))
    # (1,5) alone: 5 x 1 = 5; then + (4,1): [1,4) x 1 + [4,6) x 5 = 13
    assert [p.hypervolume for p in prog] == [
        pytest.approx(5.0),
        pytest.approx(5.0),
        pytest.approx(13.0),
    ]
    assert [p.n_points for p in prog] == [1, 1, 2]


def test_trials_to_reach():
    assert trials_to_reach([1.0, 2.0, 3.0, 3.0, 5.0], 3.0) == 3
    assert trials_to_reach([1.0, 2.0], 3.0) is None
    assert trials_to_reach([3.0 - 1e-12], 3.0) == 1  # float noise counts as reached


def test_bad_input_is_an_error():
    with pytest.raises(ValueError, match="finite"):
        hypervolume([(1.0, math.nan)], (6, 6))
    with pytest.raises(ValueError, match="reference"):
        hypervolume([(1.0, 2.0)], (6,))
    with pytest.raises(ValueError, match="2 objectives"):
        hypervolume([(1.0, 2.0, 3.0)], (6, 6))


@pytest.mark.parametrize("seed", range(5))
def test_hypervolume_matches_pymoo(seed):
    from pymoo.indicators.hv import HV

    rng = np.random.default_rng(seed)
    F = rng.uniform(0, 10, size=(int(rng.integers(1, 40)), 2))
    F = np.vstack([F, F[:3]])  # duplicates too
    ref = np.array([9.0, 9.5])  # some points lie beyond it
    inside = F[np.all(F < ref, axis=1)]
    expected = HV(ref_point=ref)(inside) if len(inside) else 0.0
    assert hypervolume(F, ref) == pytest.approx(expected, rel=1e-12, abs=1e-12)


def test_pareto_front_matches_pymoo():
    from pymoo.util.nds.non_dominated_sorting import NonDominatedSorting

    rng = np.random.default_rng(7)
    F = np.round(rng.uniform(0, 5, size=(60, 2)), 1)  # rounding makes ties and duplicates
    first = NonDominatedSorting().do(F, only_non_dominated_front=True)
    expected = np.unique(F[first], axis=0)
    np.testing.assert_array_equal(pareto_front(F), expected[np.lexsort(expected.T[::-1])])
